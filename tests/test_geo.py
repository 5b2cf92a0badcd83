"""Georeferenced DEMs (docs/real-terrain.md): the local frame, lat/lon points, DEMs in any CRS,
bad DEM inputs, fire outlines, the DEM reference in mission.json, the built-in jacksboro.

Every GeoTIFF is written here, in tmp_path, with rasterio."""

import json

import numpy as np
import pyproj
import pytest
import rasterio
from rasterio.transform import Affine, from_origin
from rasterio.warp import Resampling, calculate_default_transform, reproject

import swarm
from swarm.exports.export import mission_route, to_geodetic
from swarm.fires.fire import FireError, assess
from swarm.strategy.mission import plan_mission
from trajopt import Heightmap, check
from trajopt.terrains.geo import LocalFrame

LAT0, LON0 = 46.50, 7.50  # the synthetic DEM's centre (UTM zone 32N)
ARCSEC = 1.0 / 3600.0
GEOD = pyproj.Geod(ellps="WGS84")


def _ground(frame, lat, lon):
    """A smooth mountain (metres AMSL) defined in true metres about the DEM's centre."""
    p = frame.from_latlon(lat, lon)
    x, y = p[..., 0], p[..., 1]
    return (800.0 + 300.0 * np.exp(-((x - 300.0) / 900.0) ** 2 - (y / 1400.0) ** 2)
            + 120.0 * np.exp(-((x + 1500.0) / 500.0) ** 2 - ((y - 1500.0) / 700.0) ** 2))


def _write(path, z, transform, crs="EPSG:4326", nodata=None, dtype="float32"):
    ny, nx = z.shape
    kw = {} if crs is None else {"crs": crs}
    with rasterio.open(path, "w", driver="GTiff", height=ny, width=nx, count=1, dtype=dtype,
                       transform=transform, nodata=nodata, **kw) as dst:
        dst.write(z.astype(dtype), 1)
    return path


def _latlon_dem(tmp_path, n=181, name="ll.tif", south_up=False):
    """A 1-arc-second EPSG:4326 DEM of n x n cells centred on (LAT0, LON0)."""
    frame = LocalFrame((LAT0, LON0, 0.0))
    west, north = LON0 - n / 2 * ARCSEC, LAT0 + n / 2 * ARCSEC
    lon = west + (np.arange(n) + 0.5) * ARCSEC
    lat = north - (np.arange(n) + 0.5) * ARCSEC
    z = _ground(frame, lat[:, None], lon[None, :])
    tr = from_origin(west, north, ARCSEC, ARCSEC)
    if south_up:  # rows stored south first: positive row step
        z, tr = z[::-1], Affine(ARCSEC, 0.0, west, 0.0, ARCSEC, north - n * ARCSEC)
    return _write(tmp_path / name, z, tr)


def _to_utm(src_path, dst_path, crs="EPSG:32632"):
    with rasterio.open(src_path) as src:
        tr, w, h = calculate_default_transform(src.crs, crs, src.width, src.height, *src.bounds)
        out = np.full((h, w), np.nan, dtype="float32")
        reproject(rasterio.band(src, 1), out, dst_transform=tr, dst_crs=crs,
                  resampling=Resampling.cubic, dst_nodata=np.nan)
    return _write(dst_path, out, tr, crs, nodata=np.nan)


START = (46.4995, 7.4880)
FIRES = ((46.5030, 7.5040), (46.4960, 7.5060))


def _scenario(tmp_path, dem, name="s.toml", extra="", fires=FIRES, origin=True, start=START):
    geo = f"[geo]\norigin = [{LAT0}, {LON0}, 0.0]\n" if origin else ""
    body = f"""name = "syn"
[terrain]
kind = "geotiff"
file = "{dem.name}"
{extra}
{geo}
[planner]
clearance = 30.0
preset = "constriction"
particles = 30
iterations = 60

[start]
latlon = [{start[0]}, {start[1]}]
"""
    for i, (la, lo) in enumerate(fires):
        body += f"""
[[fires]]
name = "F{i + 1}"
latlon = [{la}, {lo}]
agl = 30.0
"""
    p = tmp_path / name
    p.write_text(body)
    return p


def _dist_m(lat1, lon1, lat2, lon2):
    return float(GEOD.inv(lon1, lat1, lon2, lat2)[2])


# --------------------------------------------------------------------------------------------
# the frame


def test_local_frame_aeqd_is_true_metres_and_round_trips():
    f = LocalFrame((36.5, -84.2, 0.0))
    p = np.array([[1000.0, 0.0, 5.0], [-3000.0, 4000.0, 800.0], [0.0, 0.0, 0.0]])
    g = f.to_latlon(p)
    np.testing.assert_allclose(f.from_latlon(g[:, 0], g[:, 1], g[:, 2]), p, atol=1e-6)
    # azimuthal equidistant: the geodesic distance from the origin is the local radius
    assert _dist_m(36.5, -84.2, g[1, 0], g[1, 1]) == pytest.approx(5000.0, abs=1e-3)
    assert g[1, 2] == pytest.approx(800.0) and np.allclose(g[2, :2], [36.5, -84.2])
    assert f.to_latlon(p[0]).shape == (3,)


def test_local_frame_enu_matches_pymap3d():
    import pymap3d  # the test extra's independent geodesy
    f = LocalFrame((46.25, 7.1, 900.0), "enu")
    e, n, u = 1234.0, -567.0, 89.0
    want = pymap3d.enu2geodetic(e, n, u, 46.25, 7.1, 900.0)
    got = f.to_latlon([e, n, u])
    np.testing.assert_allclose(got[:2], want[:2], rtol=0, atol=1e-9)
    assert got[2] == pytest.approx(want[2], abs=1e-6)
    np.testing.assert_allclose(f.from_latlon(*want), [e, n, u], atol=1e-6)


# --------------------------------------------------------------------------------------------
# DEMs in any CRS, either row order


def test_latlon_dem_is_read_in_true_metres(tmp_path):
    dem = _latlon_dem(tmp_path)
    sc = swarm.load_scenario(_scenario(tmp_path, dem))
    hm = sc.terrain
    assert isinstance(hm, Heightmap) and sc.frame.kind == "aeqd"
    assert sc.geo_origin == (LAT0, LON0, 0.0)
    assert 20.0 < hm.cell < 22.0  # 1" of longitude at 46.5 N is 21.3 m
    # the ground is the mountain's, at the right place (the 1" posts read bilinearly
    # through the frame's transform), and the planning surface is above their envelope
    pts = np.array([[300.0, 0.0], [-1500.0, 1500.0], [900.0, -900.0]])
    ll = sc.frame.to_latlon(np.column_stack([pts, np.zeros(3)]))
    np.testing.assert_allclose(hm.ground(pts[:, 0], pts[:, 1]),
                               _ground(sc.frame, ll[:, 0], ll[:, 1]), atol=1.0)
    assert np.all(hm.height(pts[:, 0], pts[:, 1]) >= hm.envelope.height(pts[:, 0], pts[:, 1]))
    # the start and the fires: where their lat/lon says, agl above the posts around them
    # (what clear is measured from), lifted onto the planning surface where that is higher
    for f, (la, lo) in zip(sc.fires, FIRES):
        g = sc.frame.to_latlon(f.position)
        assert _dist_m(la, lo, g[0], g[1]) < 1e-3
        x, y = f.position[:2]
        assert f.position[2] == pytest.approx(max(float(hm.envelope.height(x, y)) + 30.0,
                                                  float(hm.height(x, y))))
    assert sc.start[2] == pytest.approx(float(hm.height(*sc.start[:2])))
    # the workspace is the mission's box plus a margin, inside the DEM, up to 1000 m above
    ws = sc.workspace
    assert ws.upper[2] >= hm.heights.max() + 999 and ws.lower[2] <= hm.heights.min()
    assert hm.x[0] <= ws.lower[0] and ws.upper[0] <= hm.x[-1]


def test_south_up_raster_reads_the_same(tmp_path):
    a = swarm.load_scenario(_scenario(tmp_path, _latlon_dem(tmp_path), "a.toml"))
    b = swarm.load_scenario(_scenario(tmp_path, _latlon_dem(tmp_path, name="su.tif",
                                                            south_up=True), "b.toml"))
    np.testing.assert_allclose(a.terrain.heights, b.terrain.heights, atol=1e-3)


def test_latlon_and_utm_dems_give_the_same_mission(tmp_path):
    """The same ground as EPSG:4326 and as UTM 32N: same frame, same points, same legs
    within interpolation error."""
    ll = _latlon_dem(tmp_path)
    utm = _to_utm(ll, tmp_path / "utm.tif")
    a = swarm.load_scenario(_scenario(tmp_path, ll, "a.toml"))
    b = swarm.load_scenario(_scenario(tmp_path, utm, "b.toml"))
    assert b.frame.crs == a.frame.crs
    for fa, fb in zip(a.fires, b.fires):
        np.testing.assert_allclose(fa.position[:2], fb.position[:2], atol=1e-6)
        assert fa.position[2] == pytest.approx(fb.position[2], abs=2.0)
    lo, hi = np.maximum(a.workspace.lo, b.workspace.lo), np.minimum(a.workspace.hi,
                                                                      b.workspace.hi)
    lo, hi = 0.9 * lo + 0.1 * hi, 0.1 * lo + 0.9 * hi  # the UTM raster's corners are nodata
    g = np.meshgrid(np.linspace(lo[0], hi[0], 25), np.linspace(lo[1], hi[1], 25))
    assert np.abs(a.terrain.ground(*g) - b.terrain.ground(*g)).max() < 0.5
    ma = plan_mission(a, seed=1, refine="nlp")
    mb = plan_mission(b, seed=1, refine="nlp")
    assert ma.feasible and mb.feasible
    for la, lb in zip(ma.legs, mb.legs):
        assert la.best_path.length == pytest.approx(lb.best_path.length, rel=2e-3)


def test_exported_fire_waypoints_land_on_the_given_latlon(tmp_path):
    sc = swarm.load_scenario(_scenario(tmp_path, _latlon_dem(tmp_path)))
    m = plan_mission(sc, seed=0, refine="none")
    d = json.loads(m.to_json())
    assert d["geo"]["origin"] == [LAT0, LON0, 0.0] and "aeqd" in d["geo"]["crs"]
    route = mission_route(d)  # no origin given: the DEM's frame
    ends = {leg.name: leg.waypoints[-1] for leg in route.legs}
    pts = np.array([ends[f"F{i + 1}"] for i in range(2)])
    got = to_geodetic(route.scenario, pts)
    for (la, lo), g in zip(FIRES, got):
        assert _dist_m(la, lo, g[0], g[1]) < 5.0
        x, y = sc.frame.from_latlon(la, lo)[:2]
        want = max(float(sc.terrain.envelope.height(x, y)) + 30.0,
                   float(sc.terrain.height(x, y)))
        assert g[2] == pytest.approx(want, abs=0.5)
    with pytest.raises(ValueError, match="georeferenced by its DEM"):
        to_geodetic(sc, pts[:1], (46.0, 7.0, 0.0))


# --------------------------------------------------------------------------------------------
# mission.json: a reference to the DEM, samples by the grid


def test_mission_json_references_the_dem_and_reloads_it(tmp_path):
    dem = _latlon_dem(tmp_path)
    sc = swarm.load_scenario(_scenario(tmp_path, dem))
    m = plan_mission(sc, seed=0, refine="none")
    d = json.loads(m.to_json())
    t = d["scenario"]["terrain"]
    assert t["kind"] == "geotiff" and "heights" not in t
    assert t["file"] == str(dem.resolve()) and len(t["sha256"]) == 64
    again = swarm.load_scenario(d["scenario"])
    np.testing.assert_array_equal(again.terrain.heights, sc.terrain.heights)
    np.testing.assert_allclose(again.fires[0].position, sc.fires[0].position)
    for leg in d["legs"]:
        s = np.asarray(leg["pso"]["samples"])
        assert 200 <= len(s) <= 50_000
        assert np.linalg.norm(np.diff(s, axis=0), axis=1).max() <= sc.terrain.cell / 4 + 1e-9
    # the DEM changed since: refused by its hash
    with rasterio.open(dem, "r+") as f:
        z = f.read(1)
        f.write(z + 1.0, 1)
    with pytest.raises(swarm.ScenarioError, match="terrain.sha256"):
        swarm.load_scenario(d["scenario"])


# --------------------------------------------------------------------------------------------
# bad DEM inputs: one line naming the key


def test_no_crs_is_refused_unless_units_are_stated(tmp_path):
    z = np.full((20, 20), 5.0)
    dem = _write(tmp_path / "nocrs.tif", z, from_origin(0, 20, 1, 1), crs=None)
    p = tmp_path / "n.toml"
    base = f"""[terrain]\nkind = "geotiff"\nfile = "{dem.name}"\n[start]\nposition = [1, 1, 5]
[[fires]]\nposition = [10, 10, 6]\n"""
    p.write_text(base)
    with pytest.raises(swarm.ScenarioError, match="terrain.file: nocrs.tif has no CRS") as e:
        swarm.load_scenario(p)
    assert "\n" not in str(e.value)
    p.write_text('units = "px"\n' + base + "[workspace]\nlower = [0, 0, 0]\nupper = [19, 19, 30]\n")
    sc = swarm.load_scenario(p)
    assert sc.frame is None and sc.terrain.x[0] == 0.0
    d = sc.to_dict()  # a reference to the file, read back the same
    assert d["terrain"]["kind"] == "geotiff" and "heights" not in d["terrain"]
    np.testing.assert_array_equal(swarm.load_scenario(d).terrain.heights, sc.terrain.heights)
    from trajopt import terrain_from_dict

    np.testing.assert_array_equal(terrain_from_dict(d["terrain"]).heights, sc.terrain.heights)
    p.write_text('units = "px"\n' + base.replace("position = [10, 10, 6]",
                                                  "latlon = [46.5, 7.5]"))
    with pytest.raises(swarm.ScenarioError, match=r"fires\[0\].latlon: needs a georeference"):
        swarm.load_scenario(p)


def test_rotated_raster_is_refused(tmp_path):
    tr = Affine(ARCSEC, 0.2 * ARCSEC, LON0, 0.1 * ARCSEC, -ARCSEC, LAT0)
    dem = _write(tmp_path / "rot.tif", np.full((30, 30), 100.0), tr)
    with pytest.raises(swarm.ScenarioError, match="rot.tif is a rotated raster"):
        swarm.load_scenario(_scenario(tmp_path, dem, origin=False))


def test_all_nodata_is_refused(tmp_path):
    dem = _write(tmp_path / "nd.tif", np.full((60, 60), -9999.0),
                 from_origin(LON0 - 30 * ARCSEC, LAT0 + 30 * ARCSEC, ARCSEC, ARCSEC),
                 nodata=-9999.0)
    p = _scenario(tmp_path, dem, fires=((LAT0 + 0.001, LON0),), start=(LAT0, LON0))
    with pytest.raises(swarm.ScenarioError, match="no valid height"):
        swarm.load_scenario(p)


def test_nodata_fill_error_and_bad_value(tmp_path):
    dem = _latlon_dem(tmp_path)
    with rasterio.open(dem, "r+") as f:
        z = f.read(1)
        z[90, 90] = -32768
        f.write(z, 1)
    sc = swarm.load_scenario(_scenario(tmp_path, dem, extra="nodata_value = -32768"))
    assert sc.terrain.heights.min() > 700  # filled from the neighbours
    # a void is unknown ground: the highest valid post around it plus 100 m, everywhere its
    # cells reach (read back here with rasterio, the void's centre through pyproj)
    with rasterio.open(dem) as f:
        z = f.read(1).astype(float)
        lon, lat = f.xy(90, 90)
    ring = np.concatenate([z[89:92, 89], z[89:92, 91], z[[89, 91], 90]])
    x, y = sc.frame.from_latlon(lat, lon)[:2]
    assert float(sc.terrain.envelope.height(x, y)) == pytest.approx(ring.max() + 100.0)
    assert float(sc.terrain.height(x, y)) >= ring.max() + 100.0
    with pytest.raises(swarm.ScenarioError, match="terrain.nodata: ll.tif has 1 nodata"):
        swarm.load_scenario(_scenario(tmp_path, dem, extra='nodata_value = -32768\n'
                                                          'nodata = "error"'))
    with pytest.raises(swarm.ScenarioError, match='terrain.nodata: must be "fill" or "error"'):
        swarm.load_scenario(_scenario(tmp_path, dem, extra='nodata = "zero"'))
    with pytest.raises(swarm.ScenarioError, match="terrain.nodata_value: must be a number"):
        swarm.load_scenario(_scenario(tmp_path, dem, extra='nodata_value = "x"'))


def test_points_off_the_raster_or_given_twice(tmp_path):
    dem = _latlon_dem(tmp_path)
    with pytest.raises(swarm.ScenarioError, match=r"fires\[1\].latlon: lies off the DEM"):
        swarm.load_scenario(_scenario(tmp_path, dem, fires=(FIRES[0], (46.6, 7.5))))
    with pytest.raises(swarm.ScenarioError, match=r"start.latlon: lies off the DEM") as e:
        swarm.load_scenario(_scenario(tmp_path, dem, start=(46.4, 7.5)))
    assert "\n" not in str(e.value)
    p = _scenario(tmp_path, dem)
    p.write_text(p.read_text().replace("[start]\n", "[start]\nposition = [0, 0, 900]\n", 1))
    with pytest.raises(swarm.ScenarioError, match=r"start.latlon: give `position` or `latlon`"):
        swarm.load_scenario(p)
    p = _scenario(tmp_path, dem)
    p.write_text(p.read_text().replace("agl = 30.0", "agl = 30.0\nposition = [0, 0, 900]", 1))
    with pytest.raises(swarm.ScenarioError, match=r"fires\[0\].latlon: give `position` or "
                                                  "`latlon`, not both"):
        swarm.load_scenario(p)
    p.write_text(_scenario(tmp_path, dem).read_text().replace("agl = 30.0", "agl = -3", 1))
    with pytest.raises(swarm.ScenarioError, match=r"fires\[0\].agl: must be >= 0"):
        swarm.load_scenario(p)


def test_dem_smaller_than_the_workspace_is_refused(tmp_path):
    dem = _latlon_dem(tmp_path)
    ws = "\n[workspace]\nlower = [-5000, -5000, 0]\nupper = [5000, 5000, 3000]\n"
    p = _scenario(tmp_path, dem)
    p.write_text(p.read_text() + ws)
    with pytest.raises(swarm.ScenarioError, match="workspace: extends beyond the DEM ll.tif"):
        swarm.load_scenario(p)
    # and an inline heightmap smaller than its workspace
    d = {"workspace": {"lower": [0, 0, 0], "upper": [20, 10, 10]},
         "terrain": {"kind": "heightmap", "x": list(range(10)), "y": list(range(10)),
                     "heights": [[0.0] * 10] * 10},
         "start": {"position": [1, 1, 1]}, "fires": [{"position": [5, 5, 1]}]}
    with pytest.raises(swarm.ScenarioError, match="workspace: extends beyond the heightmap"):
        swarm.load_scenario(d)


def test_latlon_with_a_hand_given_origin_and_scale():
    d = swarm.load_scenario("yan2024").to_dict()
    d["scale"], d["units"] = 20.0, "unit"
    d["geo"] = {"origin": [46.25, 7.1, 900.0]}
    f = LocalFrame((46.25, 7.1, 900.0), "enu")
    ll = f.to_latlon([20.0 * 40.0, 20.0 * 60.0, 0.0])
    d["fires"][0] = {"name": "F1", "latlon": [float(ll[0]), float(ll[1])], "agl": 100.0}
    sc = swarm.load_scenario(d)
    x, y, z = sc.fires[0].position
    assert (x, y) == pytest.approx((40.0, 60.0), abs=1e-5)
    assert z == pytest.approx(float(sc.terrain.height(x, y)) + 5.0)  # 100 m = 5 units
    d["geo"] = {"origin": [46.25, 7.1, 900.0]}
    del d["geo"]
    with pytest.raises(swarm.ScenarioError, match=r"fires\[0\].latlon: needs a georeference"):
        swarm.load_scenario(d)


def test_geo_frame_and_crs_must_name_the_scenarios_frame(tmp_path):
    """``[geo] frame``/``crs`` (mission.json writes them) round-trip, and a frame other than
    the scenario's is refused in one line, not ignored."""
    sc = swarm.load_scenario(_scenario(tmp_path, _latlon_dem(tmp_path)))
    d = sc.to_dict()
    assert d["geo"]["frame"] == "aeqd"
    again = swarm.load_scenario(d)  # frame and crs as written: accepted
    assert again.frame.crs == sc.frame.crs
    bad = {**d, "geo": {**d["geo"], "frame": "enu"}}
    with pytest.raises(swarm.ScenarioError, match=r"geo.frame: the scenario's frame is 'aeqd' "
                                                  r"\(from its DEM\)") as e:
        swarm.load_scenario(bad)
    assert "\n" not in str(e.value)
    bad = {**d, "geo": {**d["geo"], "crs": "EPSG:32632"}}
    with pytest.raises(swarm.ScenarioError, match="geo.crs: is not the scenario's frame"):
        swarm.load_scenario(bad)
    h = swarm.load_scenario("yan2024").to_dict()
    h["geo"] = {"origin": [46.25, 7.1, 900.0], "frame": "aeqd"}
    with pytest.raises(swarm.ScenarioError, match="geo.frame: the scenario's frame is 'enu'"):
        swarm.load_scenario(h)
    h["geo"]["frame"] = "enu"
    assert swarm.load_scenario(h).frame.kind == "enu"


def test_fleet_base_latlon_goes_through_the_dems_frame(tmp_path):
    """On a DEM, ``fleet.base_latlon`` lands where the same lat/lon as ``start.latlon`` lands
    (one conversion: the DEM's azimuthal-equidistant frame, not an ENU tangent plane)."""
    p = _scenario(tmp_path, _latlon_dem(tmp_path))
    p.write_text(p.read_text() + f"\n[fleet]\nbase_latlon = [[{START[0]}, {START[1]}], "
                 f"[{FIRES[1][0]}, {FIRES[1][1]}]]\n")
    sc = swarm.load_scenario(p)
    np.testing.assert_allclose(sc.fleet.base[0], sc.start, atol=1e-9)
    fx, fy = sc.frame.from_latlon(*FIRES[1])[:2]
    bx, by, bz = sc.fleet.base[1]
    assert (bx, by) == pytest.approx((fx, fy), abs=1e-9)
    assert bz == pytest.approx(float(sc.terrain.height(bx, by)))


# --------------------------------------------------------------------------------------------
# fire assessment of real fires


def test_fire_outlines_give_areas_in_square_metres(tmp_path):
    dem = _latlon_dem(tmp_path)
    p = _scenario(tmp_path, dem)
    # a 200 m x 100 m rectangle about F1, built with pyproj's geodesic forward problem
    la, lo = FIRES[0]
    e_lo, _, _ = GEOD.fwd(lo, la, 90.0, 100.0)
    w_lo, _, _ = GEOD.fwd(lo, la, 270.0, 100.0)
    _, n_la, _ = GEOD.fwd(lo, la, 0.0, 50.0)
    _, s_la, _ = GEOD.fwd(lo, la, 180.0, 50.0)
    corners = [[s_la, w_lo], [s_la, e_lo], [n_la, e_lo], [n_la, w_lo]]
    text = p.read_text().replace(
        "agl = 30.0", f"agl = 30.0\nseverity = 3.0\nperimeter_latlon = {corners}", 1)
    text = text.replace('name = "F2"', 'name = "F2"\nperimeter = [[0, 0], [300, 0], [0, 200]]')
    p.write_text(text)
    sc = swarm.load_scenario(p)
    a1 = assess(sc, "F1")
    assert a1.method == "outline" and a1.severity == 3.0
    assert a1.area == pytest.approx(200.0 * 100.0, rel=2e-3)
    assert a1.control == pytest.approx(a1.area * 3.0)
    assert np.hypot(*(np.subtract(a1.peak, sc.fires[0].position[:2]))) < 1.0
    a2 = assess(sc, "F2")
    assert a2.area == pytest.approx(30000.0) and a2.severity == 1.0
    again = swarm.load_scenario(sc.to_dict())
    assert assess(again, "F1").area == pytest.approx(a1.area)


def test_dem_fire_without_outline_is_not_assessed(tmp_path, capsys):
    from swarm.cli import main

    p = _scenario(tmp_path, _latlon_dem(tmp_path))
    sc = swarm.load_scenario(p)
    with pytest.raises(FireError, match="needs its outline"):
        assess(sc, "F1")
    assert main(["assess", "--scenario", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("fireswarm: error: fire: a fire on a georeferenced DEM needs") and (
        "\n" not in err)
    m = plan_mission(sc, seed=0, refine="none")
    assert all(f["assessed"] is False and "outline" in f["reason"] for f in m.fires)


def test_bad_fire_outlines_are_refused(tmp_path):
    p = _scenario(tmp_path, _latlon_dem(tmp_path))
    for bad, msg in (("perimeter = [[0, 0], [1, 1]]", "at least 3"),
                     ("perimeter = [[0, 0], [1, 1], [1, 0], [0, 1]]", "not a simple polygon"),
                     ("perimeter_latlon = [[95, 0], [1, 1], [0, 1]]", r"perimeter_latlon\[0\]"),
                     ("severity = -1", "severity: must be positive"),
                     ("area = 0", "area: must be positive")):
        q = tmp_path / "bad.toml"
        q.write_text(p.read_text().replace("agl = 30.0", f"agl = 30.0\n{bad}", 1))
        with pytest.raises(swarm.ScenarioError, match=msg):
            swarm.load_scenario(q)


# --------------------------------------------------------------------------------------------
# the heightmap's evaluators agree


def test_heightmap_derivatives_are_fitpacks_to_second_order():
    """Z and its first and second derivatives on a non-uniform grid (the compiled kernel's
    Cox-de Boor derivatives against FITPACK), zero across a clamped edge."""
    rng = np.random.default_rng(8)
    x, y = np.cumsum(rng.uniform(0.5, 2.0, 30)), np.cumsum(rng.uniform(0.5, 2.0, 22))
    hm = Heightmap(x, y, rng.normal(0, 10, (22, 30)))
    px, py = rng.uniform(x[0], x[-1], 400), rng.uniform(y[0], y[-1], 400)
    d = hm.derivatives(px, py)
    for row, (a, b) in enumerate([(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)]):
        np.testing.assert_allclose(d[row], hm._spline.ev(px, py, dx=a, dy=b), atol=1e-8)
    edge = hm.derivatives([x[0] - 1.0], [y[5]])
    assert edge[0, 0] == pytest.approx(float(hm.height(x[0], y[5])))
    assert edge[1, 0] == 0.0 and edge[3, 0] == 0.0 and edge[4, 0] == 0.0  # d/dx across it
    assert edge[2, 0] == pytest.approx(float(hm._spline.ev(x[0], y[5], dy=1)))


def test_fast_bicubic_and_casadi_see_the_fitpack_spline():
    import casadi
    rng = np.random.default_rng(3)
    x, y = np.linspace(0, 70, 36), np.linspace(-5, 40, 24)
    hm = Heightmap(x, y, rng.normal(0, 10, (24, 36)))
    px, py = rng.uniform(-3, 73, 500), rng.uniform(-8, 43, 500)
    xc, yc = np.clip(px, 0, 70), np.clip(py, -5, 40)
    np.testing.assert_allclose(hm.height(px, py), hm._spline.ev(xc, yc), atol=1e-9)
    gx, gy = hm.gradient(xc, yc)
    np.testing.assert_allclose(gx, hm._spline.ev(xc, yc, dx=1), atol=1e-9)
    np.testing.assert_allclose(gy, hm._spline.ev(xc, yc, dy=1), atol=1e-9)
    # CasADi's form: values, exact first and second derivatives (what IPOPT's Hessian uses)
    X, Y = casadi.MX.sym("x", 1, 500), casadi.MX.sym("y", 1, 500)
    z = hm.casadi(X, Y)
    v = casadi.vertcat(casadi.vec(X), casadi.vec(Y))
    lam = casadi.MX.sym("l", 500)
    J = casadi.jacobian(casadi.vec(z), v)
    H = casadi.hessian(casadi.dot(lam, casadi.vec(z)), v)[0]
    got, jac, hess = casadi.Function("f", [X, Y, lam], [z, J, H])(px[None], py[None],
                                                                np.ones(500))
    np.testing.assert_allclose(np.asarray(got).ravel(), hm._spline.ev(xc, yc), atol=1e-8)
    jac, hess = np.asarray(jac), np.asarray(hess)
    k = np.arange(500)
    inside = (px == xc) & (py == yc)
    for (row, col), (a, b) in [((k, k), (1, 0)), ((k, 500 + k), (0, 1))]:
        np.testing.assert_allclose(jac[row, col][inside], hm._spline.ev(xc, yc, dx=a, dy=b)[
            inside], atol=1e-8)
    for (row, col), (a, b) in [((k, k), (2, 0)), ((k, 500 + k), (1, 1)),
                               ((500 + k, 500 + k), (0, 2))]:
        np.testing.assert_allclose(hess[row, col][inside], hm._spline.ev(
            xc, yc, dx=a, dy=b)[inside], atol=1e-7)
    assert np.count_nonzero(jac) <= 1000  # one x and one y entry per point: diagonal blocks
    np.testing.assert_array_equal(jac[k, k][px != xc], 0.0)  # clamped: flat across the edge
    ev = hm.evaluator(500)
    np.testing.assert_allclose(ev(px, py), hm.height(px, py))
    assert hm.hillshade().shape == hm.heights.shape
    # the CasADi callbacks stay behind when the heightmap goes to a worker process
    import pickle

    again = pickle.loads(pickle.dumps(hm))
    assert "_callbacks" in hm.__dict__ and "_callbacks" not in again.__dict__
    f2 = casadi.Function("f2", [X, Y], [again.casadi(X, Y)])
    np.testing.assert_allclose(np.asarray(f2(px[None], py[None])).ravel(),
                               np.asarray(got).ravel(), atol=1e-12)


# --------------------------------------------------------------------------------------------
# the built-in real-terrain scenario


def test_jacksboro_builtin_is_georeferenced():
    sc = swarm.load_scenario("jacksboro")
    assert "jacksboro" in swarm.builtin_names()
    hm = sc.terrain
    assert sc.frame.kind == "aeqd" and 70 < hm.cell < 80
    assert 230 < hm.heights.min() < 320 and 1000 < hm.heights.max() < 1080
    assert sc.planner.clearance == 40.0
    g = sc.frame.to_latlon(np.array([f.position for f in sc.fires]))
    assert np.all((36.44 < g[:, 0]) & (g[:, 0] < 36.74) & (-84.42 < g[:, 1]) & (g[:, 1] < -84.07))
    for f in sc.fires:  # assessed from 40 m above the posts, or from the planning surface
        x, y = f.position[:2]
        assert f.position[2] == pytest.approx(max(float(hm.envelope.height(x, y)) + 40.0,
                                                  float(hm.height(x, y))))
        assert f.perimeter_latlon is not None and f.severity is not None
    assert len(json.dumps(sc.to_dict())) < 20_000


@pytest.mark.slow
def test_jacksboro_mission_plans_clear_with_refinement(tmp_path):
    sc = swarm.load_scenario("jacksboro")
    m = plan_mission(sc, seed=0, refine="nlp")
    assert m.feasible
    for leg in m.legs:
        assert leg.refined.success and leg.refined.report.feasible, leg.refined.message
        assert check(sc.environment, leg.best_path, spacing=sc.terrain.cell / 8).feasible
    path = m.save(tmp_path)
    assert path.stat().st_size < 5_000_000
    assert all(f["method"] == "outline" for f in m.fires)


def test_decimated_grid_is_an_envelope():
    rng = np.random.default_rng(5)
    x, y = np.arange(0.0, 400.0, 4.0), np.arange(0.0, 300.0, 4.0)
    hm = Heightmap(x, y, rng.normal(0, 5, (len(y), len(x))).cumsum(axis=1))
    c = hm.decimated(5, envelope=True)
    assert len(c.x) == len(x[::5]) and np.allclose(np.diff(c.x), 20.0)
    # every coarse node holds the block maximum around it: never below the fine ground there
    assert np.all(c.heights >= hm.height(*np.meshgrid(c.x, c.y)) - 1e-9)


def test_a_grid_coarser_than_the_dems_cells_is_refused(tmp_path):
    dem = _latlon_dem(tmp_path)
    with pytest.raises(swarm.ScenarioError, match="terrain.cell: 60 m is coarser than the "
                                                  "DEM's own cells"):
        swarm.load_scenario(_scenario(tmp_path, dem, extra="cell = 60.0"))
    finer = swarm.load_scenario(_scenario(tmp_path, dem, extra="cell = 15.0"))
    assert finer.terrain.cell == pytest.approx(15.0)

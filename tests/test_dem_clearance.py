"""Clear means clear of the user's own DEM (docs/model.md, "Clear on a DEM"): the exported
QGroundControl ``.plan``, read back and sampled every 5 m with rasterio and pyproj only
(tests/dem_readings.py, nothing of trajopt), keeps the clearance above the DEM file under
three readings - bilinear between cell centres, the nearest post, the highest of the four
posts around - outside the take-off and arrival region (the clearance ramp, 4 x the
clearance, around the start and every fire): on Jacksboro at its own 90 m cells, the tile
at every third post (~270 m), a knife-edge ridge of 250 m cells in EPSG:4326 and in UTM, a
DEM across the antimeridian and one at 89 N. And the rule before the posts (a bilinear warp
fitted with a bicubic spline, proven against that copy) does not keep it on the coarse tile.
"""

import json
import math

import dem_readings
import dem_worlds
import numpy as np
import pyproj
import pytest
import rasterio

from swarm.cli import main

GEOD = pyproj.Geod(ellps="WGS84")
SLACK = 0.5  # metres the readings may come short of the clearance (the rule)


def _plan(tmp_path, scenario, name):
    out = tmp_path / name
    args = ["-q", "mission", "--scenario", str(scenario), "--out", str(out), "--refine",
            "nlp", "--no-figures", "--no-dispatch"]
    assert main(args) == 0
    plan = out / "route.plan"
    assert main(["-q", "export", str(out / "mission.json"), "--format", "plan", "--out",
                 str(plan)]) == 0
    return out / "mission.json", plan


def _assert_clear(tmp_path, scenario, name, dem=None):
    mission, plan = _plan(tmp_path, scenario, name)
    dem = dem or dem_worlds.dem_of(scenario)
    c = json.loads(mission.read_text())["scenario"]["planner"]["clearance"]
    got = dem_readings.clearance_minima(plan, dem, dem_worlds.points(scenario), 4.0 * c)
    print(name, {k: round(v, 2) if isinstance(v, float) else v for k, v in got.items()})
    assert got["samples"] > 100
    for reading in ("bilinear", "nearest", "max4"):
        assert got[reading] >= c - SLACK, (reading, got)
    return mission, plan, got


@pytest.mark.slow
def test_jacksboro_at_its_own_cells_keeps_the_clearance_of_the_file(tmp_path):
    scen = dem_worlds.JACKSBORO
    _assert_clear(tmp_path, scen, "jacksboro", scen.with_suffix(".tif"))


@pytest.mark.slow
def test_coarse_jacksboro_keeps_the_clearance_of_the_file(tmp_path):
    _assert_clear(tmp_path, dem_worlds.coarse_jacksboro(tmp_path), "coarse")


@pytest.mark.slow
@pytest.mark.parametrize("crs", ["EPSG:4326", "EPSG:32632"])
def test_knife_edge_ridge_keeps_the_clearance_of_the_file(tmp_path, crs):
    scen = dem_worlds.knife_edge(tmp_path, crs)
    mission, plan, got = _assert_clear(tmp_path, scen, "knife")
    # the route crosses the wall: the highest post under it is the ridge's
    route = dem_readings.sample(dem_readings.route_of_plan(plan))
    top = dem_readings.readings(dem_worlds.dem_of(scen), route[:, 0], route[:, 1])["max4"]
    assert np.nanmax(top) >= 900.0


def _old_surface(scenario):
    """The terrain as the pipeline read a DEM before the posts rule, rebuilt with rasterio
    and scipy only: the raster warped bilinearly (rasterio.warp.reproject) into the
    azimuthal equidistant frame of the points' centre at the DEM's own finer cell side,
    fitted with an interpolating bicubic spline (scipy RectBivariateSpline)."""
    from rasterio.crs import CRS
    from rasterio.transform import Affine
    from rasterio.warp import Resampling, reproject
    from scipy.interpolate import RectBivariateSpline

    pts = np.array(dem_worlds.points(scenario))
    lat0 = 0.5 * (pts[:, 0].min() + pts[:, 0].max())
    lon0 = 0.5 * (pts[:, 1].min() + pts[:, 1].max())
    frame = f"+proj=aeqd +lat_0={lat0} +lon_0={lon0} +datum=WGS84 +units=m +no_defs"
    fwd = pyproj.Transformer.from_crs("EPSG:4326", frame, always_xy=True)
    with rasterio.open(dem_worlds.dem_of(scenario)) as src:
        z = src.read(1).astype(float)
        tr, crs = src.transform, src.crs
    cx, cy = tr.c + tr.a * z.shape[1] / 2, tr.f + tr.e * z.shape[0] / 2
    (x0, x1), (y0, y1) = fwd.transform([cx, cx + tr.a], [cy, cy])
    (_, x2), (_, y2) = fwd.transform([cx, cx], [cy, cy + tr.e])
    cell = min(math.hypot(x1 - x0, y1 - y0), math.hypot(x2 - x0, y2 - y0))
    xy = np.array(fwd.transform(pts[:, 1], pts[:, 0])).T
    lo, hi = xy.min(axis=0) - 1500.0, xy.max(axis=0) + 1500.0
    xs = cell * np.arange(math.floor(lo[0] / cell), math.ceil(hi[0] / cell) + 1)
    ys = cell * np.arange(math.floor(lo[1] / cell), math.ceil(hi[1] / cell) + 1)
    out = np.full((len(ys), len(xs)), np.nan)
    reproject(z, out, src_transform=tr, src_crs=crs,
              dst_transform=Affine(cell, 0, xs[0] - cell / 2, 0, -cell, ys[-1] + cell / 2),
              dst_crs=CRS.from_proj4(frame), resampling=Resampling.bilinear,
              dst_nodata=np.nan)
    spline = RectBivariateSpline(xs, ys, out[::-1].T, s=0)
    return spline, frame


def test_the_old_rule_is_under_the_clearance_of_the_coarse_file(tmp_path):
    """Before the posts rule the check proved a path clear when it kept the clearance above
    the warped, smoothed copy. On the coarse tile the lowest path that proof allows (the
    copy plus the clearance, along the legs' straight lines and a line across the main
    ridge) comes under the clearance of the file itself, by all three readings."""
    scen = dem_worlds.coarse_jacksboro(tmp_path)
    spline, frame = _old_surface(scen)
    back = pyproj.Transformer.from_crs(frame, "EPSG:4326", always_xy=True)
    fwd = pyproj.Transformer.from_crs("EPSG:4326", frame, always_xy=True)
    pts = dem_worlds.points(scen)
    xy = np.array(fwd.transform([p[1] for p in pts], [p[0] for p in pts])).T
    c = dem_worlds.CLEARANCE
    worst = {}
    for a, b in zip(xy[:-1], xy[1:]):
        t = np.linspace(0.0, 1.0, int(np.linalg.norm(b - a) / 5.0) + 2)[:, None]
        q = a + t * (b - a)
        far = np.min([np.linalg.norm(q - p, axis=1) for p in xy], axis=0) > 4.0 * c
        z = spline.ev(q[:, 0], q[:, 1]) + c  # what the old check called clear
        lon, lat = back.transform(q[:, 0], q[:, 1])
        r = dem_readings.readings(dem_worlds.dem_of(scen), np.asarray(lat), np.asarray(lon))
        for k, v in r.items():
            worst[k] = min(worst.get(k, np.inf), float(np.nanmin((z - v)[far])))
    print("old rule, least height above each reading:", worst)
    for k in ("bilinear", "nearest", "max4"):
        assert worst[k] < c - SLACK, (k, worst)


@pytest.mark.slow
def test_antimeridian_legs_are_their_geodesics_and_clear(tmp_path):
    scen = dem_worlds.antimeridian(tmp_path)
    mission, plan, _ = _assert_clear(tmp_path, scen, "dateline")
    m = json.loads(mission.read_text())
    origin = m["geo"]["origin"]
    assert abs(abs(origin[1]) - 180.0) < 0.05  # the centre of the points, not lon 0
    pts = dem_worlds.points(scen)
    for leg, (a, b) in zip(m["legs"], zip(pts[:-1], pts[1:])):
        _, _, geo = GEOD.inv(a[1], a[0], b[1], b[0])
        za, zb = leg["from"][2], leg["to"][2]
        length = leg["refined"]["length"] if leg["refined"]["feasible"] else leg["pso"][
            "length"]
        climb = abs(zb - za)
        assert geo - 1.0 <= length <= 1.005 * (geo + climb), (geo, climb, length)
        assert abs(leg["straight"] - math.hypot(geo, zb - za)) < 1e-3 * geo


@pytest.mark.slow
def test_a_dem_at_89_north_plans_and_keeps_the_clearance(tmp_path):
    _assert_clear(tmp_path, dem_worlds.polar(tmp_path), "polar")

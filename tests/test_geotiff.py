"""Heightmap.from_geotiff and GeoTIFF scenarios, on small rasters the test writes itself."""

import numpy as np
import pytest
import rasterio
from rasterio.transform import from_origin

import swarm
from swarm.planning.planner import plan_leg
from trajopt import GaussianHills, Heightmap, Hill, check


def _write(path, z, nodata=None, cell=2.0):
    ny, nx = z.shape
    with rasterio.open(path, "w", driver="GTiff", height=ny, width=nx, count=1,
                       dtype="float32", crs="EPSG:32632",
                       transform=from_origin(600000.0, 5100000.0 + ny * cell, cell, cell),
                       nodata=nodata) as dst:
        dst.write(z.astype("float32"), 1)


@pytest.fixture()
def hill_dem(tmp_path):
    """A 2 m DEM of one Gaussian hill, north row first as rasters are stored."""
    g = GaussianHills((Hill((40, 30), 25, (8, 6)),), base=3.0)
    x = 1.0 + 2.0 * np.arange(40)  # cell centres
    y = 1.0 + 2.0 * np.arange(30)
    z = g.height(*np.meshgrid(x, y))[::-1]  # north first
    path = tmp_path / "hill.tif"
    _write(path, z)
    return path, g


def test_geotiff_axes_orientation_and_heights(hill_dem):
    path, g = hill_dem
    hm = Heightmap.from_geotiff(str(path))
    assert hm.heights.shape == (30, 40)
    np.testing.assert_allclose(hm.x[:2], [0, 2]) and np.testing.assert_allclose(hm.y[:2], [0, 2])
    # local (0, 0) is the south-west cell centre (1, 1) of the original grid: the posts
    assert float(hm.ground(38.0, 28.0)) == pytest.approx(float(g.height(39.0, 29.0)), abs=1e-4)
    # the planning surface is above the highest of the 4 posts around each point
    rng = np.random.default_rng(1)
    x, y = rng.uniform(0, 78, 2000), rng.uniform(0, 58, 2000)
    assert np.all(hm.height(x, y) >= hm.envelope.height(x, y) - 1e-9)
    crs = Heightmap.from_geotiff(str(path), local=False)
    assert crs.x[0] == pytest.approx(600001.0) and crs.y[0] == pytest.approx(5100001.0)


def test_nodata_filled_or_refused(tmp_path):
    z = np.arange(36.0).reshape(6, 6)
    z[2, 3] = -9999
    p = tmp_path / "nd.tif"
    _write(p, z, nodata=-9999)
    hm = Heightmap.from_geotiff(str(p))
    assert np.all(np.isfinite(hm.heights)) and hm.heights.min() >= 0
    with pytest.raises(ValueError, match="1 nodata cells"):
        Heightmap.from_geotiff(str(p), nodata="error")
    _write(p, np.full((6, 6), -9999.0), nodata=-9999)
    with pytest.raises(ValueError, match="no valid height"):
        Heightmap.from_geotiff(str(p))


def test_geotiff_scenario_plans_a_clear_leg(hill_dem, tmp_path):
    """A projected (UTM) DEM is read into the local frame of its centre: metres east/north
    (azimuthal equidistant), so the hill's centre cell is at about (0, 0)."""
    path, g = hill_dem
    (tmp_path / "s.toml").write_text(f"""
name = "dem"
[terrain]
kind = "geotiff"
file = "{path.name}"
[start]
position = [-36, -26, 3]
[[fires]]
position = [31, 21, 3.5]
""")
    sc = swarm.load_scenario(tmp_path / "s.toml")
    assert isinstance(sc.terrain, Heightmap) and sc.frame.kind == "aeqd"
    # the hill's top, (40, 30) of the original grid, is the raster's centre: local (0, 0),
    # a corner of the four cells (39..41, 29..31): the bilinear reading averages their posts
    assert float(sc.terrain.ground(0.0, 0.0)) == pytest.approx(float(g.height(39, 29)), abs=0.05)
    ws = sc.workspace
    assert ws.lower[0] >= sc.terrain.x[0] and ws.upper[0] <= sc.terrain.x[-1]
    plan = plan_leg(sc.environment, sc.start, sc.fires[0].position, "constriction", seed=0)
    assert plan.feasible == check(sc.environment, plan.path).feasible
    assert plan.feasible, plan.report.summary()
    # and the refinement works on it (CasADi sees the same upper spline); from the PSO's path
    # it may keep that path (already shorter than the local optimum on the upper surface)
    from trajopt import lifted_line, make_refiner

    refiner = make_refiner("nlp", sc.environment)
    ref = refiner.solve(plan.path)
    assert ref.feasible and (ref.success or ref.kept_seed), ref.message
    assert ref.length <= plan.length + 1e-9
    line = refiner.solve(lifted_line(sc.environment, sc.start, sc.fires[0].position))
    assert line.success and line.feasible, line.message
    assert check(sc.environment, line.path, spacing=0.01).feasible


def test_bad_geotiff_scenarios(tmp_path):
    base = """[workspace]\nlower=[0,0,0]\nupper=[10,10,10]\n[start]\nposition=[0,0,5]\n
[[fires]]\nposition=[5,5,5]\n"""
    (tmp_path / "a.toml").write_text(base + '[terrain]\nkind="geotiff"\nfile="none.tif"\n')
    with pytest.raises(swarm.ScenarioError, match="terrain.file: no such file"):
        swarm.load_scenario(tmp_path / "a.toml")
    (tmp_path / "junk.tif").write_text("not a tiff")
    (tmp_path / "b.toml").write_text(base + '[terrain]\nkind="geotiff"\nfile="junk.tif"\n')
    with pytest.raises(swarm.ScenarioError, match="terrain.file: cannot read junk.tif"):
        swarm.load_scenario(tmp_path / "b.toml")


def test_bad_nodata_is_named_as_such(hill_dem, tmp_path):
    """issue 8: a bad terrain.nodata was reported as "terrain.file: cannot read"."""
    path, _ = hill_dem
    (tmp_path / "c.toml").write_text(f"""[terrain]\nkind = "geotiff"\nfile = "{path.name}"
nodata = "nan"\n[start]\nposition = [0, 0, 30]\n[[fires]]\nposition = [5, 5, 30]\n""")
    with pytest.raises(swarm.ScenarioError, match=r"terrain.nodata: must be \"fill\" or "
                                                  r"\"error\".*got 'nan'"):
        swarm.load_scenario(tmp_path / "c.toml")


def test_workspace_larger_than_the_dem_is_refused(hill_dem, tmp_path):
    """issue 8: a DEM smaller than the workspace was silently extrapolated from its edges."""
    path, _ = hill_dem
    (tmp_path / "d.toml").write_text(f"""[workspace]\nlower = [-60, -40, 0]\nupper = [60, 40, 60]
[terrain]\nkind = "geotiff"\nfile = "{path.name}"\n[start]\nposition = [0, 0, 30]
[[fires]]\nposition = [5, 5, 30]\n""")
    with pytest.raises(swarm.ScenarioError, match="workspace: extends beyond the DEM hill.tif"):
        swarm.load_scenario(tmp_path / "d.toml")

"""GeoTIFF DEMs within bounds (issue 20): only the window the mission needs is read, at a
bounded resolution (a grid of at most trajopt.terrains.geo.MAX_CELLS cells; a finer source window is
read in strips as block maxima, never lower ground), a cell that would exceed it is refused
naming terrain.cell, and a truncated or damaged file is one line naming the file. The
rasters are written here; heights are compared with rasterio's own reading of them."""

import json
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rasterio
from pyproj import Transformer
from rasterio.transform import from_origin
from rasterio.windows import Window

import trajopt.terrains.geo
from swarm.cli import main
from swarm.scenarios.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parents[1]
E0, N0, CRS = 700000.0, 4000000.0, "EPSG:32616"
TO_LL = Transformer.from_crs(CRS, "EPSG:4326", always_xy=True).transform


def _latlon(x, y):
    lon, lat = TO_LL(E0 + x, N0 + y)
    return [lat, lon]


def _dem(path, n=400, cell=50.0, seed=0):
    """An ``n x n`` DEM of rough ground (UTM 16N), north row first; the heights."""
    rng = np.random.default_rng(seed)
    z = (300 + 40 * rng.random((n, n))).astype("float32")
    z[n // 3, n // 2] = 900.0  # one needle peak
    with rasterio.open(path, "w", driver="GTiff", height=n, width=n, count=1, dtype="float32",
                       crs=CRS, transform=from_origin(E0, N0 + n * cell, cell, cell)) as dst:
        dst.write(z, 1)
    return z


def _scenario(folder, tif, a=(5000.0, 5000.0), b=(12000.0, 12000.0), extra=""):
    text = (f'name = "t"\nunits = "m"\n[terrain]\nkind = "geotiff"\nfile = "{tif}"\n{extra}'
            f'[planner]\nclearance = 20.0\n[start]\nlatlon = {_latlon(*a)}\n'
            f'[[fires]]\nname = "F1"\nlatlon = {_latlon(*b)}\nagl = 20.0\narea = 1e4\n')
    p = Path(folder) / "s.toml"
    p.write_text(text)
    return p


def test_a_cell_too_fine_is_refused_naming_the_key_and_the_limit(tmp_path):
    # issue 20: terrain.cell = 0.01 on a DEM -> _ArrayMemoryError 3.92 TiB
    _dem(tmp_path / "d.tif")
    s = _scenario(tmp_path, "d.tif", extra="cell = 0.01\n")
    with pytest.raises(ScenarioError, match=r"terrain\.cell: 0\.01 m makes a grid of .* cells "
                       r"over the mission's .* more than the 16,777,216 a DEM may have; use a "
                       r"cell of at least"):
        load_scenario(s)


def test_a_default_cell_is_made_coarser_to_fit(tmp_path, monkeypatch,
                                                                     caplog):
    z = _dem(tmp_path / "d.tif")
    s = _scenario(tmp_path, "d.tif")
    fine = load_scenario(s).terrain
    monkeypatch.setattr(trajopt.terrains.geo, "MAX_CELLS", 4000)  # a small budget, the same logic
    coarse = load_scenario(s).terrain
    assert coarse.heights.size <= 4000 < fine.heights.size
    assert coarse.cell > fine.cell
    assert "read at" in caplog.text and "set terrain.cell to choose" in caplog.text
    assert float(z.min()) - 1e-3 <= coarse.heights.min() <= coarse.heights.max() <= float(
        z.max()) + 1e-3


def test_block_maxima_read_in_strips_match_rasterio(tmp_path, monkeypatch):
    z = _dem(tmp_path / "d.tif", n=97)
    z[5, 7] = -9999.0
    monkeypatch.setattr(trajopt.terrains.geo, "MAX_CELLS", 500)  # strips of a few rows
    with rasterio.open(tmp_path / "d.tif") as src:
        w = Window(3, 2, 90, 91)
        got = trajopt.terrains.geo._read_block_max(src, 1, w, 4, nodata_value=-9999.0)
        full = src.read(1, window=w).astype(float)
    full[full == -9999.0] = np.nan
    pad = np.full((92, 92), np.nan)
    pad[:91, :90] = full
    want = np.nanmax(pad.reshape(23, 4, 23, 4), axis=(1, 3))
    np.testing.assert_array_equal(np.ma.filled(got, np.nan), want)


def _truncated(tmp_path, fraction):
    _dem(tmp_path / "full.tif")
    data = (tmp_path / "full.tif").read_bytes()
    (tmp_path / "d.tif").write_bytes(data[:int(len(data) * fraction)])


def test_a_truncated_geotiff_names_the_file(tmp_path, capsys):
    # issue 20: "Read failed. See previous exception for details."
    _truncated(tmp_path, 0.5)
    s = _scenario(tmp_path, "d.tif")
    out = tmp_path / "o"
    assert main(["mission", "--scenario", str(s), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("fireswarm: error: s.toml: terrain.file: cannot read the heights of "
                          "d.tif (rows ") and "the file is truncated or damaged" in err
    assert "See previous exception" not in err and not out.exists()


def test_a_huge_truncated_geotiff_names_the_file(tmp_path, capsys):
    """A header that claims 100000 x 100000 pixels over a file cut short (issue 20: the same
    "Read failed" line): the tiles under the mission are missing."""
    n = 100_000
    with rasterio.open(tmp_path / "big.tif", "w", driver="GTiff", height=n, width=n, count=1,
                       dtype="float32", crs=CRS, transform=from_origin(E0, N0 + n, 1.0, 1.0),
                       tiled=True, blockxsize=256, blockysize=256, sparse_ok=True,
                       nodata=-9999) as dst:
        z = 300 + 10 * np.random.default_rng(0).random((2048, 2048))
        dst.write(z.astype("float32"), 1, window=Window(49000, 49000, 2048, 2048))
    data = (tmp_path / "big.tif").read_bytes()
    (tmp_path / "d.tif").write_bytes(data[:int(len(data) * 0.6)])
    s = _scenario(tmp_path, "d.tif", a=(49500.0, n - 50500.0), b=(50500.0, n - 49500.0))
    assert main(["mission", "--scenario", str(s), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "terrain.file: cannot read the heights of d.tif" in err
    assert "of 100000 x 100000): the file is truncated or damaged" in err
    assert not (tmp_path / "o").exists()


def test_a_pixel_dem_beyond_the_limit_is_refused(tmp_path, monkeypatch):
    with rasterio.open(tmp_path / "p.tif", "w", driver="GTiff", height=80, width=80, count=1,
                       dtype="float32") as dst:
        dst.write(np.zeros((80, 80), "float32"), 1)
    s = tmp_path / "p.toml"
    s.write_text('units = "cell"\n[workspace]\nlower = [0, 0, 0]\nupper = [70, 70, 50]\n'
                 '[terrain]\nkind = "geotiff"\nfile = "p.tif"\n[start]\nposition = [1, 1, 0]\n'
                 '[[fires]]\nposition = [60, 60, 0]\narea = 100.0\n')
    assert load_scenario(s).terrain.heights.shape == (80, 80)
    monkeypatch.setattr(trajopt.terrains.geo, "MAX_CELLS", 4000)
    with pytest.raises(ScenarioError, match=r"terrain\.file: p\.tif has 80 x 80 pixels, more "
                       r"than the 4,000 a DEM without a CRS may have"):
        load_scenario(s)


@pytest.mark.slow
def test_a_huge_sparse_tiled_geotiff_is_read_by_window_within_3_gb(tmp_path):
    """A 100000 x 100000 sparse tiled GeoTIFF (1 m cells, heights only around the fires):
    the mission's window at a bounded resolution, under a 3 GiB address-space cap (issue 20:
    over 3 GB before)."""
    n = 100_000
    with rasterio.open(tmp_path / "big.tif", "w", driver="GTiff", height=n, width=n, count=1,
                       dtype="float32", crs=CRS, transform=from_origin(E0, N0 + n, 1.0, 1.0),
                       tiled=True, blockxsize=256, blockysize=256, sparse_ok=True,
                       nodata=-9999, compress="deflate") as dst:
        yy, xx = np.mgrid[0:4096, 0:4096]
        z = 300 + 100 * np.exp(-((xx - 2048) ** 2 + (yy - 2048) ** 2) / 800 ** 2)
        dst.write(z.astype("float32"), 1, window=Window(48000, 48000, 4096, 4096))
    s = _scenario(tmp_path, "big.tif", a=(48500.0, n - 51500.0), b=(50000.0, n - 50000.0))
    code = ("import json, sys\nfrom swarm.scenarios.scenario import load_scenario\n"
            f"t = load_scenario({str(s)!r}).terrain\n"
            "print(json.dumps([t.heights.size, t.cell, float(t.heights.max())]))")

    def cap():
        resource.setrlimit(resource.RLIMIT_AS, (3 * 2 ** 30, 3 * 2 ** 30))

    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       preexec_fn=cap, cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stderr[-2000:]
    size, cell, top = json.loads(r.stdout)
    assert size <= trajopt.terrains.geo.MAX_CELLS and cell > 1.0  # coarser than the 1 m native cell
    with rasterio.open(tmp_path / "big.tif") as src:  # the written hill's top, by rasterio
        peak = float(src.read(1, window=Window(48000 + 2047, 48000 + 2047, 2, 2)).max())
    assert top == pytest.approx(peak, abs=0.5)


def test_a_decimated_read_is_still_above_every_source_post(tmp_path, monkeypatch):
    """A window of more than MAX_CELLS posts is read as k x k block maxima. The envelope the
    check proves against (the highest of the 4 read posts around a point) must stay at or
    above the highest of the 4 *source* posts around it, read here with rasterio at full
    resolution (tests/dem_readings.py), needle peak included."""
    import dem_readings

    z = _dem(tmp_path / "d.tif")
    s = _scenario(tmp_path, "d.tif")
    monkeypatch.setattr(trajopt.terrains.geo, "MAX_CELLS", 4000)  # forces k > 1 on this window
    sc = load_scenario(s)
    t = sc.terrain
    env = t.envelope
    assert env is not None and env.posts.size < z.size // 4  # decimated, not the file  # decimated, not the whole file
    rng = np.random.default_rng(3)
    x = rng.uniform(t.x[0], t.x[-1], 20000)
    y = rng.uniform(t.y[0], t.y[-1], 20000)
    ll = t.frame.to_latlon(np.column_stack([x, y, np.zeros_like(x)]))
    lat, lon = ll[:, 0], ll[:, 1]
    want = dem_readings.readings(tmp_path / "d.tif", lat, lon)["max4"] - t.frame.origin[2]
    got = env.height(x, y)
    ok = np.isfinite(want)
    assert ok.sum() > 15000
    assert np.all(got[ok] >= want[ok] - 1e-6), float(np.min(got[ok] - want[ok]))
    peak = np.argmax(np.where(ok, want, -np.inf))
    assert want[peak] > 500 and got[peak] >= want[peak] - 1e-6  # the needle is kept

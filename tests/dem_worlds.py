"""DEM worlds written on the fly for the clearance tests (docs/model.md, "Clear on a DEM"):
GeoTIFFs written with rasterio and scenario files beside them, nothing of fireswarm used to
make them. Each function returns the scenario's path; :func:`points` reads back the start
and the fires (lat, lon) from it.

* :func:`coarse_jacksboro`: the Jacksboro tile with every third post (~270 m cells: steep
  and coarse), the built-in fires;
* :func:`knife_edge`: a plain with a ridge one post wide (250 m cells) between the start and
  the fires, in EPSG:4326 or UTM 32N;
* :func:`antimeridian`: gentle hills on a 3-arc-second grid from 179.95 E to 179.95 W;
* :func:`polar`: hills on a grid about 89 N.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
JACKSBORO = ROOT / "swarm" / "data" / "jacksboro.toml"
CLEARANCE = 40.0


def _scenario(folder: Path, name: str, dem: Path, start, fires, clearance=CLEARANCE,
              start_agl: float = 0.0) -> Path:
    lines = [f'name = "{name}"', 'units = "m"', "", "[terrain]", 'kind = "geotiff"',
             f'file = "{dem.name}"', "", "[planner]", f"clearance = {clearance}",
             'preset = "constriction"', "", "[start]", f"latlon = [{start[0]}, {start[1]}]",
             f"agl = {start_agl}", ""]
    for i, (la, lo) in enumerate(fires):
        lines += ["[[fires]]", f'name = "F{i + 1}"', f"latlon = [{la}, {lo}]",
                  f"agl = {clearance}", "area = 40000.0", "severity = 2.0", ""]
    p = Path(folder) / f"{name}.toml"
    p.write_text("\n".join(lines))
    return p


def points(scenario: Path) -> list[tuple[float, float]]:
    """The start and the fires of a scenario file, (lat, lon)."""
    d = tomllib.loads(Path(scenario).read_text())
    return [tuple(d["start"]["latlon"])] + [tuple(f["latlon"]) for f in d["fires"]]


def dem_of(scenario: Path) -> Path:
    d = tomllib.loads(Path(scenario).read_text())
    f = Path(d["terrain"]["file"])
    return f if f.is_absolute() else Path(scenario).parent / f


def _write(path: Path, z: np.ndarray, transform, crs: str, nodata=None) -> Path:
    import rasterio

    with rasterio.open(path, "w", driver="GTiff", height=z.shape[0], width=z.shape[1],
                       count=1, dtype="float32", crs=crs, transform=transform,
                       nodata=nodata) as dst:
        dst.write(z.astype("float32"), 1)
    return path


def coarse_jacksboro(folder: Path, k: int = 3) -> Path:
    """Jacksboro with every ``k``-th post (the same posts, cells ``k`` times as large)."""
    import rasterio
    from rasterio.transform import Affine

    with rasterio.open(JACKSBORO.with_suffix(".tif")) as s:
        z = s.read(1)[::k, ::k].astype(float)
        tr = s.transform
    # post (r, c) of the new grid is post (k r, k c) of the old: its centre stays put
    t2 = Affine(tr.a * k, 0.0, tr.c + tr.a * (0.5 - k / 2), 0.0, tr.e * k,
                tr.f + tr.e * (0.5 - k / 2))
    dem = _write(Path(folder) / "jacksboro_coarse.tif", z, t2, "EPSG:4326")
    d = tomllib.loads(JACKSBORO.read_text())
    return _scenario(folder, "jacksboro-coarse", dem, d["start"]["latlon"],
                     [f["latlon"] for f in d["fires"]], d["planner"]["clearance"])


def _ridge_heights(ny: int, nx: int, col: int) -> np.ndarray:
    """A plain rising gently to the east, a ridge one post wide at column ``col`` (900-1200
    m, highest in the middle), a knoll west of it; rows north first."""
    r, c = np.mgrid[0:ny, 0:nx].astype(float)
    z = 400.0 + 2.0 * c + 60.0 * np.exp(-((c - col / 3) ** 2 + (r - ny / 3) ** 2) / 18.0)
    z[:, col] = 900.0 + 300.0 * np.sin(np.pi * (r[:, col] + 0.5) / ny)
    return z


LAT0, LON0 = 46.52, 7.30  # the knife-edge worlds' south-west corner (UTM zone 32N)


def knife_edge(folder: Path, crs: str = "EPSG:4326", cell: float = 250.0) -> Path:
    """A knife-edge ridge of 250 m cells, north-south through the middle of a 60 x 40 cell
    grid (15 x 10 km), in ``crs`` (EPSG:4326: 250 m cells at 46.5 N; else a projected CRS in
    metres); the start west of it, two fires east of it and one back west."""
    from pyproj import Transformer
    from rasterio.transform import from_origin

    ny, nx, col = 40, 60, 31
    z = _ridge_heights(ny, nx, col)
    if crs == "EPSG:4326":
        dlat = cell / 111_132.0
        dlon = cell / (111_320.0 * np.cos(np.radians(LAT0 + ny * dlat / 2)))
        tr = from_origin(LON0, LAT0 + ny * dlat, dlon, dlat)

        def ll(c, r):  # cell centre (column c, row r from the north) -> lat, lon
            return LAT0 + (ny - r - 0.5) * dlat, LON0 + (c + 0.5) * dlon
    else:
        to = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
        e0, n0 = to.transform(LON0, LAT0)
        tr = from_origin(e0, n0 + ny * cell, cell, cell)
        back = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)

        def ll(c, r):
            lo, la = back.transform(e0 + (c + 0.5) * cell, n0 + (ny - r - 0.5) * cell)
            return la, lo
    name = "knife" + ("-ll" if crs == "EPSG:4326" else "-utm")
    dem = _write(Path(folder) / f"{name}.tif", z, tr, crs)
    start = ll(10.2, 24.3)
    fires = [ll(47.6, 20.1), ll(52.3, 8.7), ll(14.1, 9.4)]
    return _scenario(folder, name, dem, start, fires)


def antimeridian(folder: Path) -> Path:
    """Gentle hills (0-160 m, under the clearance above the start's ground) on 3-arc-second
    cells from 179.95 E to 179.95 W (the raster runs from 179.95 to 180.05), lat -16.95 to
    -16.85; the start at 179.99 E, a fire at 179.99 W and one back east."""
    from rasterio.transform import from_origin

    n = 120
    d = 0.1 / n
    r, c = np.mgrid[0:n, 0:n].astype(float)
    z = 20.0 + 60.0 * np.exp(-((c - 30) ** 2 + (r - 80) ** 2) / 300.0) + 0.3 * c
    dem = _write(Path(folder) / "dateline.tif", z, from_origin(179.95, -16.85, d, d),
                 "EPSG:4326")
    return _scenario(folder, "dateline", dem, (-16.90, 179.99), [(-16.89, -179.99),
                                                                  (-16.87, 179.975)])


def polar(folder: Path) -> Path:
    """Hills on cells of 0.002 deg of latitude by 0.1 deg of longitude (222 x 194 m) from
    88.95 N to 89.05 N and 10 E to 16 E; the start and two fires."""
    from rasterio.transform import from_origin

    ny, nx = 50, 60
    r, c = np.mgrid[0:ny, 0:nx].astype(float)
    z = (300.0 + 250.0 * np.exp(-((c - 30) ** 2 + (r - 25) ** 2) / 40.0)
         + 120.0 * np.exp(-((c - 15) ** 2 + (r - 10) ** 2) / 25.0))
    dem = _write(Path(folder) / "polar.tif", z, from_origin(10.0, 89.05, 0.1, 0.002),
                 "EPSG:4326")
    return _scenario(folder, "polar", dem, (88.975, 11.2), [(89.03, 14.8), (88.99, 15.3)])

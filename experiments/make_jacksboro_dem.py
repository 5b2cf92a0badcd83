"""Write swarm/data/jacksboro.tif: matplotlib's sample SRTM DEM of the Jacksboro fault with its
real georeference (WGS84, 3 arc-seconds, north row first), as the built-in `jacksboro` uses.

    python experiments/make_jacksboro_dem.py [OUT.tif]

The npz (``matplotlib.cbook.get_sample_data('jacksboro_fault_dem.npz')``) holds ``elevation``
(344 x 403 int16 metres), the cell size ``dx``/``dy`` in degrees and the raster's edges
``xmin``/``xmax`` (longitude) and ``ymin``/``ymax`` (latitude of the first and the last row:
36.733 N is the northern edge, so rows run north to south).
"""

import sys
from pathlib import Path

import numpy as np


def write_jacksboro(out: str | Path) -> Path:
    import rasterio
    from matplotlib.cbook import get_sample_data
    from rasterio.transform import from_origin

    d = get_sample_data("jacksboro_fault_dem.npz")
    z = np.asarray(d["elevation"], dtype=np.int16)
    ny, nx = z.shape
    north = float(max(d["ymin"], d["ymax"]))
    assert abs(nx * float(d["dx"]) - (float(d["xmax"]) - float(d["xmin"]))) < 1e-9
    assert abs(ny * float(d["dy"]) - abs(float(d["ymax"]) - float(d["ymin"]))) < 1e-9
    tr = from_origin(float(d["xmin"]), north, float(d["dx"]), float(d["dy"]))
    out = Path(out)
    with rasterio.open(out, "w", driver="GTiff", height=ny, width=nx, count=1, dtype="int16",
                       crs="EPSG:4326", transform=tr, compress="deflate", predictor=2) as dst:
        dst.write(z, 1)
        dst.update_tags(SOURCE="matplotlib sample_data jacksboro_fault_dem.npz (SRTM 3\")",
                        AREA_OR_POINT="Area")
    return out


if __name__ == "__main__":
    here = Path(__file__).resolve().parents[1]
    print(write_jacksboro(sys.argv[1] if len(sys.argv) > 1 else here / "swarm/data/jacksboro.tif"))

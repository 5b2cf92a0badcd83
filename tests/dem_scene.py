"""A small georeferenced DEM scenario written on the fly (for the view and figure tests):
a projected GeoTIFF (UTM 16N, 50 m cells, a north-south ridge, a knoll and ripples), a
valley start and three fires on the ridge, the knoll and the far slope, with the
scenario's ``[geo] origin`` at the south-west cell centre (from pyproj)."""

from pathlib import Path

import numpy as np

CELL = 50.0
NX, NY = 80, 64
E0, N0 = 740000.0, 4045000.0  # UTM 16N south-west corner (Cumberland Mountains)


def dem_heights() -> np.ndarray:
    """Heights ``(NY, NX)``, south row first, at the cell centres."""
    x = (np.arange(NX) + 0.5) * CELL
    y = (np.arange(NY) + 0.5) * CELL
    X, Y = np.meshgrid(x, y)
    z = 350 + 0.03 * X + 260 * np.exp(-((X - 2200 - 0.25 * (Y - 1600)) / 450) ** 2)
    z += 170 * np.exp(-((X - 800) ** 2 + (Y - 2300) ** 2) / 320 ** 2)
    return z + 20 * np.sin(X / 230) * np.cos(Y / 190)


def write_dem_scenario(folder: Path) -> Path:
    """Write ``dem.tif`` and ``ridges.toml`` into ``folder``; returns the scenario path."""
    import rasterio
    from pyproj import Transformer
    from rasterio.transform import from_origin

    folder = Path(folder)
    z = dem_heights()
    with rasterio.open(folder / "dem.tif", "w", driver="GTiff", height=NY, width=NX, count=1,
                       dtype="float32", crs="EPSG:32616",
                       transform=from_origin(E0, N0 + NY * CELL, CELL, CELL)) as dst:
        dst.write(z[::-1].astype("float32"), 1)  # north row first, as rasters are stored
    to_ll = Transformer.from_crs("EPSG:32616", "EPSG:4326", always_xy=True).transform
    lon, lat = to_ll(E0 + CELL / 2, N0 + CELL / 2)

    def latlon(x: float, y: float) -> str:  # metres east/north of the raster's SW corner
        lo, la = to_ll(E0 + x, N0 + y)
        return f"[{la:.9f}, {lo:.9f}]"

    fires = {"F1": (2050, 900), "F2": (800, 2300), "F3": (3600, 700)}
    # points in lat/lon (the loader puts them into its local frame); the workspace is the
    # raster's footprint, which the loader works out
    text = ['name = "ridges"\nunits = "m"\n'
            '[terrain]\nkind = "geotiff"\nfile = "dem.tif"\n'
            f"[start]\nlatlon = {latlon(250, 300)}\nagl = 0.0\n"]
    for name, (x, y) in fires.items():
        text.append(f'[[fires]]\nname = "{name}"\nlatlon = {latlon(x, y)}\nagl = 40.0\n'
                    "area = 20000.0\nseverity = 3.0\n")
    text.append(f"[planner]\nclearance = 30.0\n[geo]\norigin = [{lat:.9f}, {lon:.9f}, 0.0]\n")
    path = folder / "ridges.toml"
    path.write_text("".join(text))
    return path


def add_timing(mission: dict, speed: float = 10.0, n_uavs: int = 3) -> dict:
    """Add the format-2 keys a timed mission carries (the shapes of docs/mission-json.md), computed plainly:
    each leg's ``trajectory`` at constant ``speed`` (m/s) along its flown samples (leg clocks
    chained), the fleet's base at the start, and ``n_uavs`` UAVs dispatched in a straight
    line from the base to a station 20 m above each fire in turn after the locator arrives."""
    m = dict(mission)
    scale = float(m["scenario"].get("scale", 1.0))
    t0 = 0.0
    legs = []
    for leg in m["legs"]:
        r = leg.get("refined")
        p = np.asarray(r["samples"] if r and r.get("feasible") else leg["pso"]["samples"], float)
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
        t = t0 + s * scale / speed
        v = np.gradient(p * scale, t, axis=0)
        legs.append({**leg, "trajectory": {"duration": float(t[-1] - t0), "t": t.tolist(),
                                           "position": p.tolist(), "velocity": v.tolist(),
                                           "acceleration": np.zeros_like(p).tolist()}})
        t0 = float(t[-1])
    m["legs"] = legs
    base = list(m["legs"][0]["from"])
    m["scenario"] = {**m["scenario"], "fleet": {"size": n_uavs, "base": [base],
                                                "separation": 3.0, "assess_time": 30.0}}
    dispatch = []
    arrive = 0.0
    for k in range(n_uavs):
        leg = m["legs"][k % len(m["legs"])]
        arrive_locator = leg["trajectory"]["t"][-1]
        station = np.asarray(leg["to"], float) + [0, 0, 20.0]
        a = np.asarray(base, float)
        dist = float(np.linalg.norm(station - a)) * scale
        t = np.linspace(arrive_locator, arrive_locator + dist / speed, 60)
        pos = a + np.linspace(0, 1, 60)[:, None] * (station - a)
        arrive = float(t[-1])
        dispatch.append({"uav": k, "fire": leg["target"], "base": base,
                         "station": station.tolist(), "depart": float(t[0]), "arrive": arrive,
                         "trajectory": {"t": t.tolist(), "position": pos.tolist()}})
    m["dispatch"] = dispatch
    m["schema"] = 2
    m["duration"] = t0
    return m

"""Reading an exported QGroundControl ``.plan`` against the GeoTIFF it was planned on, with
rasterio and pyproj only (nothing of trajopt): the three readings of the DEM a ground station
or a reviewer would use (docs/model.md, "Clear on a DEM").

:func:`route_of_plan` turns the ``.plan`` into the polyline the vehicle flies: home, straight
up to the take-off altitude, the waypoints, and after ``RETURN_TO_LAUNCH`` straight home at
the altitude it is at, then down. :func:`sample` puts a point every few metres along it
(geodesics, altitude linear). :func:`readings` gives, at each point, the DEM's

* ``bilinear``: bilinear between the four cell centres around it,
* ``nearest``: the nearest cell centre,
* ``max4``: the highest of the four cell centres around it,

and :func:`clearance_minima` the least height of the route above each, outside the take-off
and arrival region (a horizontal distance ``region`` from the start or a fire).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

NAV_WAYPOINT, NAV_LOITER, RTL, TAKEOFF, LAND = 16, 19, 20, 22, 21


def route_of_plan(plan: str | Path) -> np.ndarray:
    """``(N, 3)`` of (lat, lon, alt AMSL): the straight segments the vehicle flies."""
    d = json.loads(Path(plan).read_text())
    m = d["mission"]
    home = [float(v) for v in m["plannedHomePosition"]]
    pts = [home]
    for it in m["items"]:
        cmd, p = it["command"], it["params"]
        if cmd == TAKEOFF:
            pts.append([home[0], home[1], home[2] + float(p[6])])
        elif cmd in (NAV_WAYPOINT, NAV_LOITER, LAND):
            pts.append([float(p[4]), float(p[5]), home[2] + float(p[6])])
        elif cmd == RTL:
            pts.append([home[0], home[1], pts[-1][2]])
            pts.append(home)
    return np.asarray(pts, float)


def sample(route: np.ndarray, step: float = 5.0) -> np.ndarray:
    """Points every ``step`` metres (or closer) along the route: ``(K, 3)`` lat, lon, alt."""
    from pyproj import Geod

    geod = Geod(ellps="WGS84")
    out = [route[:1]]
    for a, b in zip(route[:-1], route[1:]):
        _, _, dist = geod.inv(a[1], a[0], b[1], b[0])
        n = max(1, int(math.ceil(max(dist, abs(b[2] - a[2])) / step)))
        if n > 1 and dist > 0:
            mid = np.asarray(geod.npts(a[1], a[0], b[1], b[0], n - 1), float).reshape(-1, 2)
            ll = np.column_stack([mid[:, 1], mid[:, 0]])
        else:
            ll = a[None, :2] + np.linspace(0, 1, n + 1)[1:-1, None] * (b[:2] - a[:2])
        z = a[2] + np.linspace(0, 1, n + 1)[1:, None] * (b[2] - a[2])
        seg = np.vstack([ll, b[None, :2]])
        out.append(np.column_stack([seg, z[:, 0]]))
    return np.vstack(out)


def readings(tif: str | Path, lat: np.ndarray, lon: np.ndarray) -> dict[str, np.ndarray]:
    """The three readings of band 1 of ``tif`` at WGS84 points (NaN off the posts)."""
    import rasterio
    from pyproj import CRS, Transformer

    with rasterio.open(tif) as src:
        z = src.read(1, masked=True).astype(float).filled(np.nan)
        tr, crs = src.transform, src.crs
    X, Y = Transformer.from_crs("EPSG:4326", crs, always_xy=True).transform(lon, lat)
    X, Y = np.asarray(X, float), np.asarray(Y, float)
    if CRS.from_user_input(crs).is_geographic:  # a raster across the antimeridian runs past 180
        west = min(tr.c, tr.c + tr.a * z.shape[1])
        X = west + np.mod(X - west, 360.0)
    inv = ~tr
    u = inv.a * X + inv.b * Y + inv.c - 0.5  # column, row of the cell centres
    v = inv.d * X + inv.e * Y + inv.f - 0.5
    ny, nx = z.shape
    ok = (u >= 0) & (u <= nx - 1) & (v >= 0) & (v <= ny - 1)
    c = np.clip(np.floor(u).astype(int), 0, nx - 2)
    r = np.clip(np.floor(v).astype(int), 0, ny - 2)
    su, sv = u - c, v - r
    z00, z01, z10, z11 = z[r, c], z[r, c + 1], z[r + 1, c], z[r + 1, c + 1]
    bil = (z00 * (1 - su) + z01 * su) * (1 - sv) + (z10 * (1 - su) + z11 * su) * sv
    near = z[np.clip(np.rint(v).astype(int), 0, ny - 1), np.clip(np.rint(u).astype(int), 0,
                                                                  nx - 1)]
    top = np.maximum(np.maximum(z00, z01), np.maximum(z10, z11))
    nan = np.where(ok, 0.0, np.nan)
    return {"bilinear": bil + nan, "nearest": near + nan, "max4": top + nan}


def clearance_minima(plan: str | Path, tif: str | Path, points: list[tuple[float, float]],
                     region: float, step: float = 5.0) -> dict[str, float]:
    """The least height of the ``.plan``'s route above each reading of ``tif``, sampled every
    ``step`` m, farther than ``region`` m (horizontally) from every one of ``points`` (the
    start and the fires, lat/lon): ``{"bilinear": .., "nearest": .., "max4": .., "samples":
    .., "route_m": ..}``. A sample off the DEM's posts counts as -inf."""
    from pyproj import Geod

    geod = Geod(ellps="WGS84")
    route = route_of_plan(plan)
    p = sample(route, step)
    far = np.ones(len(p), bool)
    for la, lo in points:
        _, _, d = geod.inv(np.full(len(p), lo), np.full(len(p), la), p[:, 1], p[:, 0])
        far &= np.asarray(d) > region
    rd = readings(tif, p[far, 0], p[far, 1])
    out = {k: float(np.min(np.nan_to_num(p[far, 2] - v, nan=-np.inf))) if far.any()
           else math.inf for k, v in rd.items()}
    _, _, seg = geod.inv(route[:-1, 1], route[:-1, 0], route[1:, 1], route[1:, 0])
    out["samples"] = int(far.sum())
    out["route_m"] = float(np.sum(seg))
    return out

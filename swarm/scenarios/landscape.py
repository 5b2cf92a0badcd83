"""The grid a scenario's fires burn on: a :class:`swarm.spread.inputs.Landscape` built from the
scenario's terrain and its ``[spread]`` table, and the conversions between that grid's local
metres, scenario units and WGS84 (docs/monitor.md).

- **The grid.** Cells of ``[spread] cell`` metres (default: the DEM's own cell; on analytic
  terrain 1/100 of the workspace's wider side) over the fires' bounding box widened by
  ``[spread] window`` metres (default: the whole workspace), clipped to the workspace.
- **The ground** is the terrain's ground at each cell centre (:func:`trajopt.terrains.terrain.
  terrain_ground`: a DEM's bilinear reading between its posts), in metres.
- **The fuel** is ``[spread] fuel`` everywhere, or ``fuel_file``: a GeoTIFF of fuel model
  numbers on the DEM's own grid (same CRS, transform and size, :func:`check_fuel_file`),
  read at each cell centre (the cell of the file holding it: fuel classes are not
  interpolated).

The grid's coordinates are the scenario's local frame in metres (scenario units x
``scale``), so a perimeter maps onto the scenario by dividing by ``scale`` and onto WGS84
through the scenario's :class:`trajopt.terrains.geo.LocalFrame`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from trajopt.terrains.terrain import terrain_ground

__all__ = ["check_fuel_file", "geodesic_area", "mission_landscape", "to_geojson_latlon"]


def check_fuel_file(fuel_path: str, dem_path: str) -> None:
    """``ValueError`` unless the GeoTIFF ``fuel_path`` lies on ``dem_path``'s grid (same CRS,
    transform and size) and holds known fuel model numbers."""
    import rasterio

    from ..spread.fuels import fuel_number

    with rasterio.open(fuel_path) as f, rasterio.open(dem_path) as d:
        if f.crs != d.crs:
            raise ValueError(f"its CRS {f.crs} is not the DEM's {d.crs} (warp it onto the DEM's "
                             "grid first)")
        if (f.width, f.height) != (d.width, d.height):
            raise ValueError(f"its size {f.width} x {f.height} is not the DEM's {d.width} x "
                             f"{d.height}")
        if not f.transform.almost_equals(d.transform, precision=1e-9):
            raise ValueError("its transform is not the DEM's (the cells must coincide)")
        data = f.read(1)
    for v in np.unique(data):
        if int(v) != v:
            raise ValueError(f"holds {v}, not a whole fuel model number")
        try:
            fuel_number(int(v))
        except ValueError:
            raise ValueError(f"holds {int(v)}, not a fuel model number (Anderson 1-13, Scott & "
                             "Burgan 101-204, non-burnable 91-93, 98, 99)") from None


def _fuel_from_file(scenario: Any, X: NDArray, Y: NDArray, path: str) -> NDArray[np.int32]:
    """The fuel numbers of the file's cells holding the local points (metres)."""
    import rasterio
    from pyproj import Transformer

    frame = scenario.frame
    with rasterio.open(path) as f:
        data = f.read(1)
        ll = frame.to_latlon(np.stack([X, Y, np.zeros_like(X)], axis=-1))
        tr = Transformer.from_crs("EPSG:4326", f.crs, always_xy=True)
        fx, fy = tr.transform(ll[..., 1].ravel(), ll[..., 0].ravel())
        rows, cols = rasterio.transform.rowcol(f.transform, fx, fy, op=math.floor)
    rows = np.clip(np.asarray(rows), 0, data.shape[0] - 1)
    cols = np.clip(np.asarray(cols), 0, data.shape[1] - 1)
    return data[rows, cols].reshape(X.shape).astype(np.int32)


def mission_landscape(scenario: Any) -> Any:
    """The :class:`swarm.spread.inputs.Landscape` the scenario's fires burn on (module text)."""
    from ..spread import Landscape

    sp = scenario.spread
    if sp is None:
        raise ValueError("spread: the scenario has no [spread] table")
    k = scenario.scale
    ws = scenario.workspace
    lo = np.asarray(ws.lo[:2], float) * k
    hi = np.asarray(ws.hi[:2], float) * k
    terrain = scenario.terrain
    cell = sp.cell
    if cell is None:
        gx = getattr(terrain, "x", None)
        cell = (float(gx[1] - gx[0]) * k if gx is not None and len(gx) > 1
                else float(max(hi - lo)) / 100.0)
    if sp.window is not None:
        pts = np.array([f.position[:2] for f in scenario.fires], float) * k
        lo = np.maximum(lo, pts.min(axis=0) - sp.window)
        hi = np.minimum(hi, pts.max(axis=0) + sp.window)
    n = np.maximum(np.floor((hi - lo) / cell).astype(int), 3)
    x = lo[0] + (np.arange(n[0]) + 0.5) * cell
    y = lo[1] + (np.arange(n[1]) + 0.5) * cell
    X, Y = np.meshgrid(x, y)
    z = np.asarray(terrain_ground(terrain, X / k, Y / k), float).reshape(X.shape) * k
    fuel = (sp.fuel if sp.fuel_file is None else _fuel_from_file(scenario, X, Y, sp.fuel_file))
    return Landscape(x, y, z, fuel)


def _rings(geom: BaseGeometry) -> list[Polygon]:
    if geom.is_empty:
        return []
    if isinstance(geom, Polygon):
        return [geom]
    return [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon)]


def geodesic_area(scenario: Any, geom: BaseGeometry) -> float:
    """The area (m^2) of a perimeter in local metres: geodesic on WGS84 (``pyproj.Geod``)
    where the scenario is georeferenced, else planar."""
    frame = scenario.frame
    if frame is None:
        return float(geom.area)
    from pyproj import Geod

    geod = Geod(ellps="WGS84")
    total = 0.0
    for poly in _rings(_latlon_geom(frame, geom)):
        a, _ = geod.geometry_area_perimeter(poly)
        total += abs(float(a))
    return total


def _latlon_geom(frame: Any, geom: BaseGeometry) -> MultiPolygon:
    """A local-metre (Multi)Polygon as (lon, lat) polygons."""
    def conv(coords):
        c = np.asarray(coords, float)
        ll = frame.to_latlon(np.column_stack([c[:, 0], c[:, 1], np.zeros(len(c))]))
        return np.column_stack([ll[:, 1], ll[:, 0]])

    polys = [Polygon(conv(p.exterior.coords), [conv(r.coords) for r in p.interiors])
             for p in _rings(geom)]
    return MultiPolygon(polys)


def to_geojson_latlon(scenario: Any, geom: BaseGeometry) -> dict[str, Any]:
    """A perimeter in local metres as a GeoJSON MultiPolygon: ``[lon, lat]`` positions
    (RFC 7946) where the scenario is georeferenced, else local metres."""
    from shapely.geometry import mapping

    frame = scenario.frame
    g = MultiPolygon(_rings(geom)) if frame is None else _latlon_geom(frame, geom)
    d = dict(mapping(g))
    d["coordinates"] = _plain(d["coordinates"])
    return d


def _plain(x: Any) -> Any:
    if isinstance(x, (list, tuple)):
        return [_plain(e) for e in x]
    return float(x)

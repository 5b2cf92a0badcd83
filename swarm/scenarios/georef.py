"""Scenarios on real ground: GeoTIFF DEMs in their local frame, and points given in lat/lon.

Called by the scenario loader (:mod:`swarm.scenarios.scenario`); see ``docs/real-terrain.md``.

*Frame.* A DEM with a CRS is read in the azimuthal-equidistant frame of an origin
(:class:`trajopt.terrains.geo.LocalFrame`; its posts seen through the frame's transform, nothing
warped): ``[geo] origin`` when the file gives one, else the centre of the lat/lon box of the
start and the fires when all of them are given by ``latlon`` (longitudes on the shortest arc:
across the antimeridian the centre is near 180, not 0), else the raster's centre; its
altitude is 0 unless given, so local z is the DEM's height above mean sea level. Lengths are
metres (``scale`` must be 1).

*Crop.* The grid covers the ``[workspace]`` when the file gives one (it must lie inside
the raster: a workspace larger than the DEM is an error, never an extrapolation); else the
box of the start and the fires plus a margin (a quarter of the box's diagonal, at least
:data:`MIN_MARGIN` metres), cut to the raster; the workspace is then that box, from the
lowest ground to :data:`CEILING` metres above the highest.

*Points.* ``latlon = [lat, lon]`` (WGS84 degrees) with an optional ``agl`` (metres above
ground, default 0) may replace ``position`` for the start and each fire in any scenario
with a georeference (a DEM's frame, or a hand-given ``[geo] origin``: then the frame is the
origin's east-north-up tangent plane and ``agl`` is divided by ``scale``). On a DEM ``agl``
is above the highest of the 4 posts around the point (what "clear" is measured from), and a
point under the surface the legs are planned on is lifted onto it (docs/real-terrain.md).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from trajopt.feasibility.environment import checked_terrain
from trajopt.terrains.geo import DemFile, GeoError, LocalFrame, load_dem, lon_centre

__all__ = ["CEILING", "MIN_MARGIN", "DEM_KEYS", "load_dem_scenario", "resolve_latlon",
           "scenario_frame"]

#: Height of the default workspace's ceiling above the highest ground (metres).
CEILING = 1000.0
#: Smallest margin (metres) around the mission's points when the DEM is cropped for it.
MIN_MARGIN = 1500.0
#: Keys of a ``[terrain] kind = "geotiff"`` table (``sha256``, ``origin``, ``bounds`` are
#: written by fireswarm into mission.json so that the same grid is read back).
DEM_KEYS = ("kind", "file", "band", "nodata", "nodata_value", "cell", "sha256", "origin",
            "bounds")


def _err(v: Any, e: Any) -> ValueError:
    from .errors import ScenarioError

    return ScenarioError(f"{v.source}: {e}")


def scenario_frame(scenario: Any, origin: Any = None) -> LocalFrame | None:
    """The frame that turns ``scenario``'s local coordinates into lat/lon.

    A DEM's own frame; else the east-north-up frame of ``origin`` (if given) or of the
    scenario's ``[geo] origin``; None without a georeference. An ``origin`` that differs
    from a DEM's is refused (the DEM fixes the frame)."""
    dem = scenario.terrain.frame
    if dem is not None:
        if origin is not None and not np.allclose(np.asarray(origin, float), dem.origin,
                                                  rtol=0.0, atol=1e-9):
            raise GeoError(f"origin: the scenario is georeferenced by its DEM (origin "
                           f"{list(dem.origin)}); drop the explicit origin {list(origin)}")
        return dem
    o = origin if origin is not None else scenario.geo_origin
    return None if o is None else LocalFrame(tuple(o), "enu")


def _points(v: Any, d: Mapping[str, Any]) -> list[tuple[str, Mapping[str, Any]]]:
    out = [("start", d["start"])] if isinstance(d.get("start"), Mapping) else []
    fires = d.get("fires")
    if isinstance(fires, list):
        out += [(f"fires[{i}]", f) for i, f in enumerate(fires) if isinstance(f, Mapping)]
    return out


def _latlon(v: Any, p: Mapping[str, Any], key: str) -> tuple[float, float] | None:
    has_pos, has_ll = "position" in p, "latlon" in p
    if has_pos and has_ll:
        raise v.fail(f"{key}.latlon", "give `position` or `latlon`, not both", p["latlon"])
    if not has_pos and not has_ll:
        raise v.fail(f"{key}.position", "is required (or `latlon = [lat, lon]`)")
    if "agl" in p and not has_ll:
        raise v.fail(f"{key}.agl", "goes with `latlon` (a `position` has its own z)", p["agl"])
    if not has_ll:
        return None
    lat, lon = v.vector(p["latlon"], f"{key}.latlon", 2)
    if not -90 <= lat <= 90:
        raise v.fail(f"{key}.latlon[0]", "latitude must be in [-90, 90]", lat)
    if not -180 <= lon <= 180:
        raise v.fail(f"{key}.latlon[1]", "longitude must be in [-180, 180]", lon)
    return lat, lon


def resolve_latlon(v: Any, d: Mapping[str, Any], terrain: Any, frame: LocalFrame | None,
                   scale: float = 1.0) -> dict[str, Any]:
    """``d`` with every ``latlon``/``agl`` point turned into a local ``position``.

    ``z`` is the ground there plus ``agl`` (metres, divided by ``scale``). A lat/lon point
    without a georeference, off the terrain's grid, or next to a ``position``, is an error.
    """
    out = dict(d)
    if isinstance(d.get("fires"), list):
        out["fires"] = [dict(f) if isinstance(f, Mapping) else f for f in d["fires"]]
    if isinstance(d.get("start"), Mapping):
        out["start"] = dict(d["start"])
    for key, p in _points(v, out):
        ll = _latlon(v, p, key)
        if ll is None:
            continue
        if frame is None:
            raise v.fail(f"{key}.latlon", "needs a georeference: a GeoTIFF DEM with a CRS, or "
                         "`[geo] origin = [lat, lon, alt]`", list(ll))
        agl = v.number(p.get("agl", 0.0), f"{key}.agl", nonneg=True)
        x, y = (float(c) for c in frame.from_latlon(ll[0], ll[1], frame.origin[2])[:2])
        x, y = x / scale, y / scale
        xs, ys = getattr(terrain, "x", None), getattr(terrain, "y", None)
        if xs is not None and not (xs[0] <= x <= xs[-1] and ys[0] <= y <= ys[-1]):
            raise v.fail(f"{key}.latlon", "lies off the DEM", list(ll))
        # above the ground (on a DEM: above its posts, the highest of the 4 around the
        # point, what "clear" is measured from), and never under the surface the legs are
        # planned on (a DEM's upper spline: lifted onto it)
        z = max(float(checked_terrain(terrain).height(x, y)) + agl / scale,
                float(terrain.height(x, y)))
        target = out["start"] if key == "start" else out["fires"][int(key[6:-1])]
        target.pop("latlon")
        target.pop("agl", None)
        target["position"] = [x, y, z]
    return out


def load_dem_scenario(v: Any, d: Mapping[str, Any], base_dir: str | FilePath | None
                      ) -> tuple[Any, dict[str, Any]]:
    """A ``kind = "geotiff"`` scenario: its heightmap and ``d`` with positions and workspace
    resolved (see the module text). ``v`` is the loader's validator."""
    t = d["terrain"]
    v.table(t, "terrain", DEM_KEYS, ("file",))
    f = FilePath(v.string(t["file"], "terrain.file"))
    if not f.is_absolute() and base_dir is not None:
        f = FilePath(base_dir) / f
    if not f.exists():
        raise v.fail("terrain.file", "no such file", str(f))
    band = v.integer(t.get("band", 1), "terrain.band", 1)
    nodata = t.get("nodata", "fill")
    if nodata not in ("fill", "error"):
        raise v.fail("terrain.nodata", "must be \"fill\" or \"error\" (a nodata value goes in "
                     "terrain.nodata_value)", nodata)
    nodata_value = (None if "nodata_value" not in t
                    else v.number(t["nodata_value"], "terrain.nodata_value"))
    cell = None if "cell" not in t else v.number(t["cell"], "terrain.cell", positive=True)
    sha = None if "sha256" not in t else v.string(t["sha256"], "terrain.sha256")
    try:
        dem = DemFile(str(f), band, allow_no_crs="units" in d)
    except GeoError as e:
        raise _err(v, e) from None
    except Exception as e:  # rasterio's own errors on a file it cannot parse
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise v.fail("terrain.file", f"cannot read {f.name}: {msg}") from None
    if dem.crs is None:
        return _pixel_dem(v, d, dem, nodata, nodata_value, sha)
    scale = d.get("scale", 1.0)
    if scale != 1.0:
        raise v.fail("scale", "a georeferenced DEM's frame is in metres; use scale = 1", scale)
    if d.get("units", "m") != "m":  # a named unit would set scale (km: 1000) over metres
        raise v.fail("units", "a georeferenced DEM's frame is in metres; use units = \"m\" "
                     "or leave it out", d["units"])
    # the origin
    g = d.get("geo") or {}
    if not isinstance(g, Mapping):
        raise v.fail("geo", "must be a table", g)
    o = t.get("origin", g.get("origin"))
    pts = _points(v, d)
    lls = [_latlon(v, p, key) for key, p in pts]
    if o is None:
        if lls and all(ll is not None for ll in lls):
            a = np.array(lls, float)
            # the centre of the points' box, longitudes on the shortest arc (one that
            # crosses the antimeridian is centred near 180, not 0)
            o = [0.5 * (a[:, 0].min() + a[:, 0].max()), lon_centre(a[:, 1]), 0.0]
        else:
            o = [*dem.center_latlon(), 0.0]
    try:
        frame = LocalFrame(tuple(v.vector(o, "geo.origin", 3)), "aeqd")
    except GeoError as e:
        raise _err(v, e) from None
    foot = dem.footprint(frame)
    tol = 1e-6 * max(1.0, *map(abs, foot))
    # a default box stays two cells inside the raster, so that the grid (one cell beyond the
    # box) reads no cell outside it
    c2 = 2.0 * (cell if cell is not None else dem.native_cell(frame))
    inner = (foot[0] + c2, foot[1] + c2, foot[2] - c2, foot[3] - c2)
    # the box to read
    xy = []
    for (key, p), ll in zip(pts, lls):
        if ll is not None:
            x, y = (float(c) for c in frame.from_latlon(*ll)[:2])
            if not (foot[0] - tol <= x <= foot[2] + tol and foot[1] - tol <= y <= foot[3] + tol):
                raise v.fail(f"{key}.latlon", f"lies off the DEM {dem.name}", list(ll))
            xy.append((x, y))
        elif isinstance(p.get("position"), (list, tuple)) and len(p["position"]) == 3:
            xy.append(tuple(v.vector(p["position"], f"{key}.position", 3))[:2])
    ws = d.get("workspace")
    if "bounds" in t:
        box = v.vector(t["bounds"], "terrain.bounds", 4)
    elif ws is not None:
        v.table(ws, "workspace", ("lower", "upper"), ("lower", "upper"))
        lo = v.vector(ws["lower"], "workspace.lower", 3)
        hi = v.vector(ws["upper"], "workspace.upper", 3)
        box = (lo[0], lo[1], hi[0], hi[1])
    else:
        if not xy:
            box = inner
        else:
            a = np.array(xy, float)
            lo, hi = a.min(axis=0), a.max(axis=0)
            m = max(0.25 * float(np.linalg.norm(hi - lo)), MIN_MARGIN)
            box = (max(lo[0] - m, min(inner[0], lo[0])), max(lo[1] - m, min(inner[1], lo[1])),
                   min(hi[0] + m, max(inner[2], hi[0])), min(hi[1] + m, max(inner[3], hi[1])))
    if (box[0] < foot[0] - tol or box[1] < foot[1] - tol or box[2] > foot[2] + tol
            or box[3] > foot[3] + tol):
        raise v.fail("workspace", f"extends beyond the DEM {dem.name}: x, y must lie in "
                     f"[{foot[0]:.1f}, {foot[2]:.1f}] x [{foot[1]:.1f}, {foot[3]:.1f}] m of "
                     f"the origin {list(frame.origin)}", [round(b, 1) for b in box])
    if box[2] <= box[0] or box[3] <= box[1]:
        raise v.fail("workspace", "is empty", list(box))
    try:
        hm = load_dem(str(f), frame, box, cell, band, nodata, nodata_value, sha)
    except GeoError as e:
        raise _err(v, e) from None
    out = resolve_latlon(v, d, hm, frame, 1.0)
    if ws is None:
        inside = ((hm.x >= box[0]) & (hm.x <= box[2]))[None, :] & (
            (hm.y >= box[1]) & (hm.y <= box[3]))[:, None]
        zs = hm.heights[inside] if inside.any() else hm.heights
        zlo, zhi = float(zs.min()), float(zs.max())
        zpts = [float(p["position"][2]) for _, p in _points(v, out)
                if isinstance(p.get("position"), (list, tuple)) and len(p["position"]) == 3
                and not isinstance(p["position"][2], bool)
                and isinstance(p["position"][2], (int, float))]
        out["workspace"] = {"lower": [box[0], box[1], math.floor(min([zlo, *zpts]) - 1.0)],
                            "upper": [box[2], box[3], math.ceil(max([zhi, *zpts]) + CEILING)]}
    return hm, out


def _pixel_dem(v: Any, d: Mapping[str, Any], dem: DemFile, nodata: str,
               nodata_value: float | None, sha: str | None) -> tuple[Any, dict[str, Any]]:
    """A DEM without CRS in a scenario that states its ``units``: the pixel grid as is (at
    most :data:`trajopt.terrains.geo.MAX_CELLS` pixels: without a georeference it cannot be cropped
    to the mission's window)."""
    import rasterio

    from trajopt.terrains.geo import MAX_CELLS, read_error, sha256_of
    from trajopt.terrains.terrain import Heightmap

    if dem.width * dem.height > MAX_CELLS:
        raise v.fail("terrain.file", f"{dem.name} has {dem.width:,} x {dem.height:,} pixels, "
                     f"more than the {MAX_CELLS:,} a DEM without a CRS may have (it is read "
                     "whole); give it a CRS (gdal_edit.py -a_srs), then only the mission's "
                     "window is read, or crop it (gdal_translate -srcwin)")

    digest = sha256_of(dem.path)
    if sha is not None and sha != digest:
        raise v.fail("terrain.sha256", f"{dem.name} has changed since the scenario was written",
                     sha)
    if "geo" in d:
        raise v.fail("geo", f"{dem.name} has no CRS, so a [geo] origin cannot place it")
    try:
        hm = Heightmap.from_geotiff(dem.path, dem.band, nodata, nodata_value=nodata_value)
    except rasterio.errors.RasterioIOError as e:
        raise _err(v, read_error(dem.name, e)) from None
    except ValueError as e:
        raise _err(v, f"terrain.file: {e}") from None
    src = {"kind": "geotiff", "file": str(FilePath(dem.path).resolve()), "sha256": digest,
           "band": dem.band, "nodata": nodata}
    if nodata_value is not None:
        src["nodata_value"] = nodata_value
    hm = Heightmap(hm.x, hm.y, hm.heights, source=src, envelope=hm.envelope)
    out = resolve_latlon(v, d, hm, None, 1.0)
    if "workspace" not in out:  # no georeference to crop by: the scenario must say its box
        raise v.fail("workspace", f"is required: {dem.name} has no CRS, so the loader cannot "
                     "work out the region the mission needs")
    return hm, out

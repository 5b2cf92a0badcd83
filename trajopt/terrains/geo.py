"""Georeference: the one place where local coordinates meet latitude and longitude.

A :class:`LocalFrame` maps local metres ``(x east, y north, z up)`` of an origin
``(lat, lon, alt)`` to WGS84 and back, with pyproj (PROJ) doing every conversion; there is
no degree arithmetic anywhere in fireswarm. Two kinds of frame exist:

``"aeqd"`` (every georeferenced DEM)
    x, y are the azimuthal equidistant projection centred on the origin
    (``+proj=aeqd +lat_0 +lon_0 +datum=WGS84``): distances and bearings from the origin are
    true, and the scale error stays below 1e-5 within 50 km of it (it grows as
    ``(d / R)^2 / 6``). z is the altitude above mean sea level of the DEM's vertical datum
    minus the origin's altitude (the loader sets the origin's altitude to 0, so z is the
    DEM's own height). A DEM in any CRS is read in this frame without resampling: local
    points are mapped into its grid (:func:`load_dem`, :mod:`trajopt.terrains.posts`).
``"enu"`` (a Gaussian-hill scenario with a hand-given ``[geo] origin``)
    The local east-north-up tangent plane of the origin (PROJ's ``topocentric``
    conversion on the WGS84 ellipsoid, exact, the same as ``pymap3d.enu2geodetic``); z is
    along the origin's vertical.

:func:`load_dem` reads a GeoTIFF with rasterio, refuses what it cannot place (no CRS,
rotated rasters, no valid cell, a grid coarser than its cells), reads the window of posts
under a local box and sees them through the frame's pyproj transform
(:func:`read_posts`: nothing is warped or resampled, so no peak is lowered; longitudes are
wrapped into the raster's own range, so a DEM across the antimeridian reads as one), rows of
either order. The heightmap it returns plans on an upper spline of the posts and is judged
against the posts themselves (docs/model.md, "Clear on a DEM").
"""

from __future__ import annotations

import hashlib
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path as FilePath
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.errors import InputError
from .terrain import GaussianHills, Heightmap

__all__ = ["GeoError", "LocalFrame", "DemFile", "MAX_CELLS", "load_dem", "read_error",
           "read_posts", "sha256_of", "lon_centre", "terrain_from_dict", "wrap_lon"]

Array = NDArray[np.float64]
log = logging.getLogger(__name__)

#: Frames :class:`LocalFrame` knows.
FRAMES = ("aeqd", "enu")
#: Most cells of a DEM grid read for a mission (and most source pixels read at once): 4096^2
#: (the measured 3601 x 3601 tile, 13 million cells, peaks at 1.4 GB with the dispatch).
#: A default cell is made coarser to fit; a given ``terrain.cell`` that does not fit is
#: refused (docs/real-terrain.md, "Limits").
MAX_CELLS = 4096 * 4096


class GeoError(InputError):
    """A georeference or DEM that cannot be used; the message names the key and the value."""


def _check_origin(origin: Sequence[float], key: str = "geo.origin") -> tuple[float, float, float]:
    try:
        o = tuple(float(v) for v in origin)
    except (TypeError, ValueError):
        raise GeoError(f"{key}: need [lat, lon, alt], got {origin!r}") from None
    if len(o) != 3 or not all(math.isfinite(v) for v in o):
        raise GeoError(f"{key}: need three finite numbers [lat, lon, alt], got {list(origin)}")
    if not -90.0 <= o[0] <= 90.0:
        raise GeoError(f"{key}[0]: latitude must be in [-90, 90], got {o[0]}")
    if not -180.0 <= o[1] <= 180.0:
        raise GeoError(f"{key}[1]: longitude must be in [-180, 180], got {o[1]}")
    return o  # type: ignore[return-value]


@dataclass(frozen=True, eq=False)
class LocalFrame:
    """Local metres about ``origin = (lat deg, lon deg, alt m)``; ``kind`` "aeqd" or "enu".

    ``to_latlon`` / ``from_latlon`` are the only conversions fireswarm uses (see the module
    text for what each kind means).
    """

    origin: tuple[float, float, float]
    kind: str = "aeqd"

    def __post_init__(self) -> None:
        object.__setattr__(self, "origin", _check_origin(self.origin))
        if self.kind not in FRAMES:
            raise GeoError(f"geo.frame: must be one of {', '.join(FRAMES)}, got {self.kind!r}")

    @property
    def crs(self) -> str:
        """The PROJ definition of the local frame."""
        lat, lon, alt = self.origin
        if self.kind == "aeqd":
            return (f"+proj=aeqd +lat_0={lat!r} +lon_0={lon!r} +x_0=0 +y_0=0 +datum=WGS84 "
                    "+units=m +no_defs")
        return (f"+proj=topocentric +lat_0={lat!r} +lon_0={lon!r} +h_0={alt!r} "
                "+ellps=WGS84")

    @cached_property
    def _transformer(self) -> Any:
        """lon, lat (deg), h -> local x, y, z (aeqd: h passes through)."""
        from pyproj import Transformer

        if self.kind == "aeqd":
            return Transformer.from_crs("EPSG:4326", self.crs, always_xy=True)
        lat, lon, alt = self.origin
        return Transformer.from_pipeline(
            "+proj=pipeline +step +proj=unitconvert +xy_in=deg +xy_out=rad "
            "+step +proj=cart +ellps=WGS84 "
            f"+step +proj=topocentric +lat_0={lat!r} +lon_0={lon!r} +h_0={alt!r} "
            "+ellps=WGS84")

    def to_latlon(self, points: ArrayLike) -> Array:
        """Local ``points (..., 3)`` in metres -> ``(..., 3)`` of (lat deg, lon deg, alt m)."""
        p = np.asarray(points, float)
        if p.shape[-1:] != (3,):
            raise GeoError(f"points: need (..., 3) local coordinates, got shape {p.shape}")
        shape = p.shape[:-1]
        x, y, z = (np.ascontiguousarray(p[..., k]).ravel() for k in range(3))
        if self.kind == "aeqd":
            lon, lat = self._transformer.transform(x, y, direction="INVERSE")
            alt = z + self.origin[2]
        else:
            lon, lat, alt = self._transformer.transform(x, y, z, direction="INVERSE")
        out = np.stack([np.asarray(lat, float), np.asarray(lon, float),
                        np.asarray(alt, float)], axis=-1)
        return out.reshape(*shape, 3)

    def from_latlon(self, lat: ArrayLike, lon: ArrayLike, alt: ArrayLike = 0.0) -> Array:
        """(lat, lon, alt) -> local ``(..., 3)`` metres (broadcast over the inputs)."""
        la, lo, al = np.broadcast_arrays(np.asarray(lat, float), np.asarray(lon, float),
                                         np.asarray(alt, float))
        shape = la.shape
        la, lo, al = (np.ascontiguousarray(a).ravel() for a in (la, lo, al))
        if self.kind == "aeqd":
            x, y = self._transformer.transform(lo, la)
            z = al - self.origin[2]
        else:
            x, y, z = self._transformer.transform(lo, la, al)
        out = np.stack([np.asarray(x, float), np.asarray(y, float), np.asarray(z, float)],
                       axis=-1)
        return out.reshape(*shape, 3)

    def to_dict(self) -> dict[str, Any]:
        """``mission.json``'s ``geo`` block: origin, frame kind and its PROJ definition."""
        return {"origin": list(self.origin), "frame": self.kind, "crs": self.crs}


def wrap_lon(lon: float) -> float:
    """A longitude in degrees brought into [-180, 180)."""
    return float((lon + 180.0) % 360.0 - 180.0)


def lon_centre(lons: ArrayLike) -> float:
    """The centre of the shortest arc of longitude holding every one of ``lons`` (degrees,
    in [-180, 180)): 180 for points on both sides of the antimeridian, not 0."""
    a = np.sort(np.mod(np.asarray(lons, float).ravel(), 360.0))
    if a.size == 0:
        raise InputError("lon_centre: need at least one longitude")
    gaps = np.diff(np.concatenate([a, a[:1] + 360.0]))
    k = int(np.argmax(gaps))  # the arc runs from a[k + 1] round to a[k]
    first = a[(k + 1) % a.size]
    width = 360.0 - float(gaps[k])
    return wrap_lon(first + 0.5 * width)


def sha256_of(path: str | FilePath) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


# --------------------------------------------------------------------------------------------
# DEM files


@dataclass(frozen=True, eq=False)
class DemFile:
    """An open look at a GeoTIFF DEM: CRS, affine transform, size, nodata (no pixels read).

    Refuses (:class:`GeoError`) a rotated or sheared raster, and a raster without a CRS
    unless ``allow_no_crs`` (a scenario that states its own ``units``).
    """

    path: str
    band: int = 1
    allow_no_crs: bool = False
    crs: Any = field(init=False)
    transform: Any = field(init=False)
    width: int = field(init=False)
    height: int = field(init=False)
    nodata: float | None = field(init=False)

    def __post_init__(self) -> None:
        import rasterio

        try:
            with rasterio.open(self.path) as src:
                if not 1 <= self.band <= src.count:
                    raise GeoError(f"terrain.band: {self.path} has bands 1..{src.count}, got "
                                   f"{self.band}")
                crs, tr = src.crs, src.transform
                w, h, nd = src.width, src.height, src.nodatavals[self.band - 1]
        except rasterio.errors.RasterioIOError as e:
            msg = str(e).splitlines()[0] if str(e) else type(e).__name__
            raise GeoError(f"terrain.file: cannot read {FilePath(self.path).name}: {msg}") from None
        name = FilePath(self.path).name
        if tr.b != 0 or tr.d != 0:
            raise GeoError(f"terrain.file: {name} is a rotated raster (transform terms b={tr.b}"
                           f", d={tr.d}); warp it north-up first (gdalwarp)")
        if tr.a == 0 or tr.e == 0:
            raise GeoError(f"terrain.file: {name} has a degenerate transform {tuple(tr)[:6]}")
        if crs is None and not self.allow_no_crs:
            raise GeoError(f"terrain.file: {name} has no CRS; give the raster one (gdal_edit.py"
                           " -a_srs) or state the scenario's `units` to use its pixel grid as is")
        object.__setattr__(self, "crs", crs)
        object.__setattr__(self, "transform", tr)
        object.__setattr__(self, "width", int(w))
        object.__setattr__(self, "height", int(h))
        object.__setattr__(self, "nodata", None if nd is None else float(nd))

    @property
    def name(self) -> str:
        return FilePath(self.path).name

    @cached_property
    def _to_latlon(self) -> Any:
        from pyproj import Transformer

        return Transformer.from_crs(self.crs, "EPSG:4326", always_xy=True)

    def _edge_points(self, n: int = 64) -> tuple[Array, Array]:
        """Source-CRS coordinates of the outline of the cell-centre grid, ``n`` per side."""
        tr = self.transform
        c = np.linspace(0.5, self.width - 0.5, n)
        r = np.linspace(0.5, self.height - 0.5, n)
        cols = np.concatenate([c, np.full(n, self.width - 0.5), c[::-1], np.full(n, 0.5)])
        rows = np.concatenate([np.full(n, 0.5), r, np.full(n, self.height - 0.5), r[::-1]])
        return tr.c + tr.a * cols, tr.f + tr.e * rows

    def center_latlon(self) -> tuple[float, float]:
        tr = self.transform
        x, y = tr.c + tr.a * self.width / 2, tr.f + tr.e * self.height / 2
        lon, lat = self._to_latlon.transform(x, y)
        return float(lat), wrap_lon(float(lon))

    def index_transform(self, frame: LocalFrame) -> Any:
        """``f(x, y) -> (u, v)``: local points of ``frame`` (flat arrays, metres) to the
        raster's post index (u = column, v = row of the cell centres: the centre of pixel
        ``(row, col)`` is ``(u, v) = (col, row)``), through pyproj and the inverse affine
        transform. A geographic raster's longitudes are wrapped into its own range (one
        that crosses the antimeridian may run past 180)."""
        from pyproj import CRS, Transformer

        tr = self.transform
        t = Transformer.from_crs(CRS.from_proj4(frame.crs), self.crs, always_xy=True)
        inv = ~tr
        geographic = bool(CRS.from_user_input(self.crs).is_geographic)
        west = min(tr.c, tr.c + tr.a * self.width)

        def f(x: Array, y: Array) -> tuple[Array, Array]:
            X, Y = t.transform(np.asarray(x, float), np.asarray(y, float))
            X, Y = np.asarray(X, float), np.asarray(Y, float)
            if geographic:
                X = west + np.mod(X - west, 360.0)
            col = inv.a * X + inv.b * Y + inv.c
            row = inv.d * X + inv.e * Y + inv.f
            return col - 0.5, row - 0.5

        return f

    def footprint(self, frame: LocalFrame) -> tuple[float, float, float, float]:
        """The largest local box ``(xmin, ymin, xmax, ymax)`` inside the raster's cell centres
        (their outline, mapped into ``frame``, shrunk to an axis-aligned inscribed box)."""
        ex, ey = self._edge_points()
        lon, lat = self._to_latlon.transform(ex, ey)
        p = frame.from_latlon(lat, lon)
        n = len(ex) // 4
        top, right, bottom, left = (p[k * n:(k + 1) * n] for k in range(4))
        ys = sorted([top[:, 1].min(), bottom[:, 1].max()])  # rows of either order
        xs = sorted([left[:, 0].max(), right[:, 0].min()])
        if self.transform.a < 0:
            xs = sorted([right[:, 0].max(), left[:, 0].min()])
        if self.transform.e > 0:
            ys = sorted([bottom[:, 1].min(), top[:, 1].max()])
        return float(xs[0]), float(ys[0]), float(xs[1]), float(ys[1])

    def contains(self, frame: LocalFrame, x: float, y: float) -> bool:
        x0, y0, x1, y1 = self.footprint(frame)
        return bool(x0 <= x <= x1 and y0 <= y <= y1)

    def native_cell(self, frame: LocalFrame) -> float:
        """The raster's finer cell side in metres, measured in ``frame`` at the raster centre."""
        tr = self.transform
        cx, cy = tr.c + tr.a * self.width / 2, tr.f + tr.e * self.height / 2
        xs = np.array([cx, cx + tr.a, cx])
        ys = np.array([cy, cy, cy + tr.e])
        lon, lat = self._to_latlon.transform(xs, ys)
        p = frame.from_latlon(lat, lon)
        return float(min(np.linalg.norm(p[1, :2] - p[0, :2]), np.linalg.norm(p[2, :2] - p[0, :2])))


def grid_axes(box: Sequence[float], cell: float) -> tuple[Array, Array]:
    """Cell-centre axes on multiples of ``cell`` covering ``box = (xmin, ymin, xmax, ymax)``
    (one cell beyond each side, so that the box lies inside the interpolated grid)."""
    x0, y0, x1, y1 = (float(v) for v in box)
    i0, i1 = math.floor(x0 / cell) - 1, math.ceil(x1 / cell) + 1
    j0, j1 = math.floor(y0 / cell) - 1, math.ceil(y1 / cell) + 1
    return cell * np.arange(i0, i1 + 1, dtype=float), cell * np.arange(j0, j1 + 1, dtype=float)


def grid_cells(box: Sequence[float], cell: float, key: str = "terrain.cell") -> int:
    """Cells of the :func:`grid_axes` grid of ``box`` at ``cell``, computed without building
    it; :class:`GeoError` naming ``key`` when more than :data:`MAX_CELLS`."""
    x0, y0, x1, y1 = (float(v) for v in box)
    nx = math.ceil(x1 / cell) - math.floor(x0 / cell) + 3
    ny = math.ceil(y1 / cell) - math.floor(y0 / cell) + 3
    if nx * ny > MAX_CELLS:
        fit = fitting_cell(box)
        raise GeoError(f"{key}: {cell:g} m makes a grid of {nx:,} x {ny:,} cells over the "
                       f"mission's {x1 - x0:.0f} x {y1 - y0:.0f} m, more than the "
                       f"{MAX_CELLS:,} a DEM may have; use a cell of at least {fit:.4g} m "
                       "or a smaller workspace")
    return nx * ny


def fitting_cell(box: Sequence[float], cell: float = 0.0) -> float:
    """The smallest cell (at least ``cell``) whose grid over ``box`` has at most
    :data:`MAX_CELLS` cells."""
    x0, y0, x1, y1 = (float(v) for v in box)
    c = max(float(cell), math.sqrt((x1 - x0) * (y1 - y0) / MAX_CELLS), 1e-9)
    while True:  # the sqrt bound, then up by 1 % for the grid's margin cells
        nx = math.ceil(x1 / c) - math.floor(x0 / c) + 3
        ny = math.ceil(y1 / c) - math.floor(y0 / c) + 3
        if nx * ny <= MAX_CELLS:
            return c
        c *= 1.01


def read_error(name: str, e: BaseException, where: str = "") -> GeoError:
    """The one-line error for pixels rasterio could not read from ``name`` (GDAL's own
    message, "Read failed. See previous exception for details.", names no file)."""
    cause = e.__cause__ or e.__context__ or e
    why = str(cause).splitlines()[0] if str(cause) else type(cause).__name__
    at = f" ({where})" if where else ""
    return GeoError(f"terrain.file: cannot read the heights of {name}{at}: the file is "
                    f"truncated or damaged ({why}); write or download it again")


def _read_block_max(src: Any, band: int, w: Any, k: int,
                    nodata_value: float | None = None) -> np.ma.MaskedArray:
    """Window ``w`` of ``band`` decimated by ``k``: each pixel the highest valid height of
    its ``k x k`` block (the raster's nodata, ``nodata_value`` and NaN left out; masked
    where the block has none), read in strips of ``k`` rows so that no more than
    :data:`MAX_CELLS` source pixels are held at once."""
    from rasterio.windows import Window

    rows, cols = math.ceil(w.height / k), math.ceil(w.width / k)
    kind = np.float64 if np.dtype(src.dtypes[band - 1]).itemsize > 4 else np.float32
    out = np.full((rows, cols), -np.inf, kind)
    nodata = [v for v in (src.nodatavals[band - 1], nodata_value) if v is not None]
    strip = max(1, MAX_CELLS // max(w.width * k, 1))  # output rows per read
    for i0 in range(0, rows, strip):
        i1 = min(rows, i0 + strip)
        r0 = w.row_off + i0 * k
        h = min(w.row_off + w.height, w.row_off + i1 * k) - r0
        a = src.read(band, window=Window(w.col_off, r0, w.width, h)).astype(kind, copy=False)
        bad = ~np.isfinite(a)
        for v in nodata:
            bad |= a == v
        a[bad] = -np.inf
        pad = ((0, (i1 - i0) * k - a.shape[0]), (0, cols * k - a.shape[1]))
        if pad[0][1] or pad[1][1]:
            a = np.pad(a, pad, constant_values=-np.inf)
        out[i0:i1] = a.reshape(i1 - i0, k, cols, k).max(axis=(1, 3))
    return np.ma.masked_equal(out.astype(np.float64), -np.inf)


def read_posts(dem: DemFile, frame: LocalFrame, box: Sequence[float], cell: float,
               nodata: str = "fill", nodata_value: float | None = None):
    """The posts of ``dem`` under local ``box``, seen from ``frame``, and the grid to plan on.

    Returns axes ``x (nx,)``, ``y (ny,)`` (increasing, ``cell`` apart, covering ``box``) and
    a :class:`trajopt.terrains.posts.PostEnvelope` of the raster window under them: nothing is
    resampled; local points are mapped into the raster's grid through ``frame``'s pyproj
    transform (:meth:`DemFile.index_transform`). Posts equal to the raster's nodata (or
    ``nodata_value``) or NaN are voids: ``"fill"`` gives each void the highest valid post
    around it plus :data:`trajopt.terrains.posts.VOID_MARGIN` metres, ``"error"`` refuses them; a
    window without a valid post is refused either way.
    """
    import rasterio
    from rasterio.windows import Window

    from .posts import TRANSFORM_STEP, VOID_MARGIN, PostEnvelope, fill_voids, transform_grid

    grid_cells(box, cell)  # refused before anything is allocated if it is too fine
    xs, ys = grid_axes(box, cell)
    # the transform over the planning grid; its footprint in the raster gives the window
    gx, gy, tu, tv, eps = transform_grid(dem.index_transform(frame),
                                         (xs[0], ys[0], xs[-1], ys[-1]), TRANSFORM_STEP * cell)
    pad = eps + 2.0
    c0 = max(math.floor(tu.min() - pad), 0)
    r0 = max(math.floor(tv.min() - pad), 0)
    c1 = min(math.ceil(tu.max() + pad) + 1, dem.width)
    r1 = min(math.ceil(tv.max() + pad) + 1, dem.height)
    if c1 - c0 < 2 or r1 - r0 < 2:
        raise GeoError(f"terrain.file: {dem.name} does not cover the workspace")
    with rasterio.open(dem.path) as src:
        w = Window(c0, r0, c1 - c0, r1 - r0)
        # a window of more than MAX_CELLS posts (a fine raster under a wide workspace) is read
        # at a whole-number decimation k, each read post the highest valid height of its
        # k x k block: the 4-post maximum of the coarser grid bounds the fine one's at every
        # point (the fine posts around a point lie in the two blocks around it on each axis),
        # so the read never lowers the ground (docs/real-terrain.md)
        k = max(1, math.ceil(math.sqrt(w.width * w.height / MAX_CELLS)))
        try:
            z = (src.read(dem.band, window=w, masked=True) if k == 1
                 else _read_block_max(src, dem.band, w, k, nodata_value)).astype(np.float64)
        except rasterio.errors.RasterioIOError as e:
            raise read_error(dem.name, e, f"rows {r0}-{r1}, columns {c0}-{c1} of "
                             f"{src.height} x {src.width}") from None
    bad = np.ma.getmaskarray(z) | ~np.isfinite(z.filled(np.nan))
    if nodata_value is not None:
        bad |= np.ma.getdata(z) == nodata_value
    z = np.where(bad, np.nan, np.ma.getdata(z)) - frame.origin[2]
    if bad.all():
        raise GeoError(f"terrain.file: {dem.name} band {dem.band} has no valid height "
                       "(all nodata) under the workspace")
    if bad.any() and nodata == "error":
        raise GeoError(f"terrain.nodata: {dem.name} has {int(bad.sum())} nodata cells under "
                       "the workspace (use nodata = \"fill\")")
    if bad.any():
        z = fill_voids(z, bad, VOID_MARGIN)
    # post indices of the window as read: pixel (i, j) of a k-decimated read is the block
    # whose centre is fine index (c0 + j k + (k - 1) / 2, r0 + i k + (k - 1) / 2)
    h = (k - 1) / 2.0
    env = PostEnvelope.through(z, (gx, gy, (tu - c0 - h) / k, (tv - r0 - h) / k, eps / k),
                               int(bad.sum()))
    return xs, ys, env


def load_dem(path: str | FilePath, frame: LocalFrame, box: Sequence[float],
             cell: float | None = None, band: int = 1, nodata: str = "fill",
             nodata_value: float | None = None, sha256: str | None = None):
    """A :class:`trajopt.Heightmap` of the GeoTIFF ``path`` under local ``box``, in ``frame``:
    its posts (:func:`read_posts`), the upper spline over a grid of ``cell`` metres (by
    default, and at most, the raster's finer native cell side) and the bilinear reading of
    the posts at the grid's nodes as ``heights``. ``sha256`` (when given) must match the
    file. The heightmap remembers its frame and its file (``Heightmap.source``), so
    ``to_dict`` writes a reference, not the grid.
    """
    path = str(FilePath(path).resolve())
    digest = sha256_of(path)
    if sha256 is not None and sha256 != digest:
        raise GeoError(f"terrain.sha256: {FilePath(path).name} has changed since the scenario "
                       f"was written (sha256 {digest[:12]}..., expected {sha256[:12]}...)")
    dem = DemFile(path, band)
    native = dem.native_cell(frame)
    if not (math.isfinite(native) and native > 0):
        raise GeoError(f"terrain.file: {dem.name}: its cell size cannot be measured in metres "
                       f"about the origin (got {native}); is its georeference (CRS, transform) "
                       "right?")
    c = native if cell is None else float(cell)
    if not (math.isfinite(c) and c > 0):
        raise GeoError(f"terrain.cell: must be a positive number of metres, got {cell}")
    bounded = fitting_cell(box, native)  # the finest grid of at most MAX_CELLS over the box
    if cell is None and bounded > c:
        log.warning("terrain.cell: the DEM's native %.4g m cells over the mission's %.0f x "
                    "%.0f m would be more than %s cells; read at %.4g m (set terrain.cell "
                    "to choose)", c, box[2] - box[0], box[3] - box[1], f"{MAX_CELLS:,}", bounded)
        c = bounded
    if c > max(native, bounded) * (1.0 + 1e-6):  # never coarser than the DEM's own cells
        raise GeoError(f"terrain.cell: {c:g} m is coarser than the DEM's own cells "
                       f"({native:.4g} m in the local frame); leave it out or give a finer one")
    x, y, posts = read_posts(dem, frame, box, c, nodata, nodata_value)
    source = {"kind": "geotiff", "file": path, "sha256": digest, "band": int(band),
              "nodata": nodata, "cell": c, "origin": list(frame.origin),
              "bounds": [float(v) for v in box]}
    if nodata_value is not None:
        source["nodata_value"] = float(nodata_value)
    ground = posts.ground(*np.meshgrid(x, y))
    return Heightmap(x, y, ground, frame=frame, source=source, envelope=posts)


def dem_from_dict(d: Mapping[str, Any]):
    """Reload a DEM heightmap from the reference ``Heightmap.to_dict`` wrote."""
    if "file" in d and "origin" not in d:  # a raster without CRS, read as it is
        digest = sha256_of(d["file"])
        if d.get("sha256") not in (None, digest):
            raise GeoError(f"terrain.sha256: {FilePath(d['file']).name} has changed")
        hm = Heightmap.from_geotiff(d["file"], int(d.get("band", 1)),
                                    str(d.get("nodata", "fill")),
                                    nodata_value=d.get("nodata_value"))
        return Heightmap(hm.x, hm.y, hm.heights, source=dict(d), envelope=hm.envelope)
    for k in ("file", "origin", "bounds"):
        if k not in d:
            raise GeoError(f"terrain.{k}: a geotiff reference needs it")
    frame = LocalFrame(tuple(d["origin"]), "aeqd")
    return load_dem(d["file"], frame, d["bounds"], d.get("cell"), int(d.get("band", 1)),
                    str(d.get("nodata", "fill")), d.get("nodata_value"), d.get("sha256"))


def terrain_from_dict(d: Mapping[str, Any]) -> GaussianHills | Heightmap:
    """Build a terrain from a scenario's ``[terrain]`` table (already validated)."""
    kind = d.get("kind", "gaussian_hills")
    if kind == "gaussian_hills":
        return GaussianHills.from_dict(d)
    if kind == "heightmap":
        return Heightmap.from_dict(d)
    if kind == "geotiff":
        return dem_from_dict(d)
    raise InputError(f"terrain.kind: unknown kind {kind!r} (use 'gaussian_hills' or 'heightmap')")

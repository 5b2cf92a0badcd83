"""A DEM's posts: the ground clearance is proven against, and the smooth surface above it.

A DEM file gives heights at *posts*: its cell centres. Between them it says nothing, so
fireswarm reads it the most cautious way a reader could (docs/model.md, "Clear on a DEM"):

    E(p) = the highest of the 4 posts around p in the source grid
           (the posts of the source cell p is over)

The bilinear reading between cell centres and the nearest post are both at most E, so a
point ``clearance`` above E is ``clearance`` above either. E is piecewise constant and
upper semicontinuous: on a cell edge it is the higher of the cells that meet there.

:class:`PostEnvelope` holds the posts and evaluates E in the *local* frame without warping
the DEM: a local point is mapped into the source grid's index space (u = column, v = row of
the post grid, post ``(r, c)`` at ``(u, v) = (c, r)``) by the frame's pyproj transform,
which is read bilinearly between the nodes of a *transform grid* (at most
:data:`TRANSFORM_STEP` planning cells apart) where pyproj was evaluated. The bilinear
reading of a smooth map ``T`` is within ``(gx^2 |T_xx| + gy^2 |T_yy|) / 8`` of it (``gx, gy``
the node spacing); that bound, with the second derivatives measured by the second
differences of ``T`` over the grid and doubled, widens every footprint (:attr:`eps`, in
index units: 1e-6 of a cell to 1e-3 on the DEMs measured, poles included). So:

* :meth:`height` is E at points (the posts of every cell within ``eps`` of the point);
* :meth:`box_max` is an upper bound of E over axis-aligned local boxes (every source cell
  the box's footprint can touch; within one transform cell the bilinear map's extremes over
  a box are at its corners);
* :func:`upper_spline` builds the planning surface: a cubic B-spline whose coefficients
  are at least E over every knot cell they support. B-spline basis functions are
  non-negative and sum to one, so the surface over a knot cell is a convex combination of
  the 16 coefficients supporting it, each at least E there: the surface lies above E
  everywhere (the convex-hull property; Piegl & Tiller, The NURBS Book, section 3.2).

Nodata posts (``nodata = "fill"``) are unknown ground: each void (a connected set of nodata
posts) takes the highest valid post bordering it plus :data:`VOID_MARGIN` metres.

The kernels are compiled with numba on first use (``cache=True``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.errors import InputError

__all__ = ["PostEnvelope", "upper_spline", "knots_per_cell", "fill_voids", "transform_grid",
           "VOID_MARGIN", "TRANSFORM_STEP", "KNOT_SPACING"]

Array = NDArray[np.float64]

#: Metres above the highest valid post bordering a void that the void's posts are given.
VOID_MARGIN = 100.0
#: Transform-grid spacing, in planning cells (the pyproj transform is evaluated at its nodes).
TRANSFORM_STEP = 8
#: The planning surface's knot cells are at most this long (metres; fewer knots on a grid
#: already that fine): it rises above a high cell within 3 knot cells of it (a cubic
#: B-spline's coefficient acts over 4), so this is how far it spills beyond the posts.
KNOT_SPACING = 30.0
#: Passes of :func:`upper_spline` that raise the middle coefficients of the knot cells its
#: certificate finds short (then one that raises all of theirs).
TIGHTEN_PASSES = 4
#: The tighter set of :func:`upper_spline` is tried on at most this many knot cells (beyond,
#: on a 1-arc-second tile, its passes cost seconds and gigabytes for a few metres).
MAX_TIGHTEN = 4_000_000
#: At most this many knot cells per grid cell (per axis), and this many coefficients.
MAX_KNOTS_PER_CELL = 8
MAX_COEFFICIENTS = 8_000_000
#: The measured curvature of the transform is doubled to bound it (see the module text).
CURVATURE_SAFETY = 2.0
#: Round-off allowance in index units added to every footprint.
EPS_FLOOR = 1e-6


# --------------------------------------------------------------------------------------------
# compiled kernels (module-level, so numba's disk cache works)


def _bisect_cell(a, x):  # pragma: no cover - compiled
    # the cell i of increasing axis a with a[i] <= x < a[i + 1], clamped to 0 .. len(a) - 2
    n = a.shape[0]
    if x <= a[0]:
        return 0
    if x >= a[n - 1]:
        return n - 2
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if x < a[mid]:
            hi = mid
        else:
            lo = mid
    return lo


def _bilin(gx, gy, t, i, j, x, y):  # pragma: no cover - compiled
    # bilinear reading of t (ny, nx) in transform cell (i, j) at (x, y)
    sx = (x - gx[i]) / (gx[i + 1] - gx[i])
    sy = (y - gy[j]) / (gy[j + 1] - gy[j])
    a = t[j, i] + sx * (t[j, i + 1] - t[j, i])
    b = t[j + 1, i] + sx * (t[j + 1, i + 1] - t[j + 1, i])
    return a + sy * (b - a)


def _box_reduce(gx, gy, tu, tv, eps, cells, xlo, ylo, xhi, yhi, out):  # pragma: no cover
    # out[k] = max of cells[r, c] over every source cell the local box k can touch
    nr = cells.shape[0]
    nc = cells.shape[1]
    for k in range(xlo.shape[0]):
        x0 = min(max(xlo[k], gx[0]), gx[gx.shape[0] - 1])
        x1 = min(max(xhi[k], gx[0]), gx[gx.shape[0] - 1])
        y0 = min(max(ylo[k], gy[0]), gy[gy.shape[0] - 1])
        y1 = min(max(yhi[k], gy[0]), gy[gy.shape[0] - 1])
        if not (x0 <= x1 and y0 <= y1):  # NaN
            out[k] = np.nan
            continue
        i0 = _bisect_cell(gx, x0)
        i1 = _bisect_cell(gx, x1)
        j0 = _bisect_cell(gy, y0)
        j1 = _bisect_cell(gy, y1)
        best = -np.inf
        for i in range(i0, i1 + 1):
            cx0 = max(x0, gx[i])
            cx1 = min(x1, gx[i + 1])
            for j in range(j0, j1 + 1):
                cy0 = max(y0, gy[j])
                cy1 = min(y1, gy[j + 1])
                umin = np.inf
                umax = -np.inf
                vmin = np.inf
                vmax = -np.inf
                for q in range(4):
                    px = cx0 if q % 2 == 0 else cx1
                    py = cy0 if q < 2 else cy1
                    u = _bilin(gx, gy, tu, i, j, px, py)
                    v = _bilin(gx, gy, tv, i, j, px, py)
                    umin = min(umin, u)
                    umax = max(umax, u)
                    vmin = min(vmin, v)
                    vmax = max(vmax, v)
                c0 = min(max(int(math.floor(umin - eps)), 0), nc - 1)
                c1 = min(max(int(math.floor(umax + eps)), 0), nc - 1)
                r0 = min(max(int(math.floor(vmin - eps)), 0), nr - 1)
                r1 = min(max(int(math.floor(vmax + eps)), 0), nr - 1)
                for r in range(r0, r1 + 1):
                    for c in range(c0, c1 + 1):
                        w = cells[r, c]
                        if w > best:
                            best = w
        out[k] = best


def _readings(gx, gy, tu, tv, posts, x, y, bil, near):  # pragma: no cover - compiled
    # the bilinear reading between posts and the nearest post at local points
    nr = posts.shape[0]
    nc = posts.shape[1]
    for k in range(x.shape[0]):
        px = min(max(x[k], gx[0]), gx[gx.shape[0] - 1])
        py = min(max(y[k], gy[0]), gy[gy.shape[0] - 1])
        i = _bisect_cell(gx, px)
        j = _bisect_cell(gy, py)
        u = min(max(_bilin(gx, gy, tu, i, j, px, py), 0.0), nc - 1.0)
        v = min(max(_bilin(gx, gy, tv, i, j, px, py), 0.0), nr - 1.0)
        c = min(int(math.floor(u)), nc - 2)
        r = min(int(math.floor(v)), nr - 2)
        su = u - c
        sv = v - r
        a = posts[r, c] + su * (posts[r, c + 1] - posts[r, c])
        b = posts[r + 1, c] + su * (posts[r + 1, c + 1] - posts[r + 1, c])
        bil[k] = a + sv * (b - a)
        near[k] = posts[min(int(math.floor(v + 0.5)), nr - 1), min(int(math.floor(u + 0.5)),
                                                                   nc - 1)]


def _slide(a, first, last, out):  # pragma: no cover - compiled
    # along the last axis: out[j, i] = max(a[j, q]) over q in [i - 3 + first, i - 3 + last]
    # within 0 .. n - 1 (coefficient i of a cubic B-spline acts on knot cells i - 3 .. i);
    # when that range holds no cell, over i - 3 .. i
    n = a.shape[1]
    for j in range(a.shape[0]):
        for i in range(n + 3):
            lo = max(i - 3 + first, 0)
            hi = min(i - 3 + last, n - 1)
            if lo > hi:
                lo = max(i - 3, 0)
                hi = min(i, n - 1)
            m = -np.inf
            for q in range(lo, hi + 1):
                if a[j, q] > m:
                    m = a[j, q]
            out[j, i] = m


def _bezier_short(C, U, out):  # pragma: no cover - compiled
    # out[j, i] = U[j, i] - the least Bezier ordinate of knot cell (j, i)'s piece of the
    # uniform bicubic B-spline with coefficients C (rows y), i.e. how far it falls short
    t = np.empty((4, 4))
    for j in range(U.shape[0]):
        for i in range(U.shape[1]):
            for r in range(4):
                c0 = C[j + r, i]
                c1 = C[j + r, i + 1]
                c2 = C[j + r, i + 2]
                c3 = C[j + r, i + 3]
                t[r, 0] = (c0 + 4.0 * c1 + c2) / 6.0
                t[r, 1] = (2.0 * c1 + c2) / 3.0
                t[r, 2] = (c1 + 2.0 * c2) / 3.0
                t[r, 3] = (c1 + 4.0 * c2 + c3) / 6.0
            m = np.inf
            for q in range(4):
                d0 = t[0, q]
                d1 = t[1, q]
                d2 = t[2, q]
                d3 = t[3, q]
                m = min(m, (d0 + 4.0 * d1 + d2) / 6.0, (2.0 * d1 + d2) / 3.0,
                        (d1 + 2.0 * d2) / 3.0, (d1 + 4.0 * d2 + d3) / 6.0)
            out[j, i] = U[j, i] - m


_COMPILED = False


def _compile() -> None:
    global _bisect_cell, _bilin, _box_reduce, _readings, _slide, _bezier_short, _COMPILED
    import numba

    _bisect_cell = numba.njit(cache=True, inline="always")(_bisect_cell)
    _bilin = numba.njit(cache=True, inline="always")(_bilin)
    _box_reduce = numba.njit(cache=True)(_box_reduce)
    _readings = numba.njit(cache=True)(_readings)
    _slide = numba.njit(cache=True)(_slide)
    _bezier_short = numba.njit(cache=True)(_bezier_short)
    _COMPILED = True


def _flat(*a: ArrayLike) -> tuple[list[Array], tuple[int, ...]]:
    b = np.broadcast_arrays(*(np.asarray(v, float) for v in a))
    return [np.ascontiguousarray(v).ravel() for v in b], b[0].shape


# --------------------------------------------------------------------------------------------
# voids


def fill_voids(posts: Array, bad: NDArray[np.bool_], margin: float = VOID_MARGIN) -> Array:
    """``posts`` with every void (a connected set of ``bad`` posts, 8-neighbours) set to the
    highest valid post bordering it plus ``margin``. A void with no valid border post (the
    whole grid) is refused (ValueError)."""
    if not bad.any():
        return posts
    from scipy import ndimage

    eight = np.ones((3, 3), bool)
    lab, _ = ndimage.label(bad, structure=eight)
    out = posts.copy()
    ny, nx = bad.shape
    for k, sl in enumerate(ndimage.find_objects(lab), start=1):
        # the void's box grown by one post: its border ring lies inside
        r0, r1 = max(sl[0].start - 1, 0), min(sl[0].stop + 1, ny)
        c0, c1 = max(sl[1].start - 1, 0), min(sl[1].stop + 1, nx)
        mine = lab[r0:r1, c0:c1] == k
        ring = ndimage.binary_dilation(mine, structure=eight) & ~bad[r0:r1, c0:c1]
        if not ring.any():
            raise InputError("a void has no valid post around it")
        top = float(posts[r0:r1, c0:c1][ring].max())
        out[r0:r1, c0:c1][mine] = top + float(margin)
    return out


# --------------------------------------------------------------------------------------------
# the envelope


@dataclass(frozen=True, eq=False)
class PostEnvelope:
    """E, the highest of the 4 posts around a point, in local coordinates (module text).

    ``posts (nr, nc)`` are the source grid's posts (voids filled), ``(u, v) = (c, r)`` in
    index space; ``gx (nx,)``, ``gy (ny,)`` the transform grid's increasing local axes and
    ``tu, tv (ny, nx)`` the index coordinates of its nodes; ``eps`` the bound (index units)
    on the bilinear reading's error of the transform. ``voids`` counts the filled posts.
    """

    posts: Array
    gx: Array
    gy: Array
    tu: Array
    tv: Array
    eps: float
    voids: int = 0

    def __post_init__(self) -> None:
        p = np.ascontiguousarray(self.posts, float)
        if p.ndim != 2 or min(p.shape) < 2 or not np.all(np.isfinite(p)):
            raise InputError(f"posts: need a finite grid of at least 2 x 2, got {p.shape}")
        object.__setattr__(self, "posts", p)
        for k in ("gx", "gy", "tu", "tv"):
            object.__setattr__(self, k, np.ascontiguousarray(getattr(self, k), float))
        cmax = np.maximum(np.maximum(p[:-1, :-1], p[1:, :-1]), np.maximum(p[:-1, 1:], p[1:, 1:]))
        cmin = np.minimum(np.minimum(p[:-1, :-1], p[1:, :-1]), np.minimum(p[:-1, 1:], p[1:, 1:]))
        object.__setattr__(self, "cmax", np.ascontiguousarray(cmax))
        object.__setattr__(self, "cmin_neg", np.ascontiguousarray(-cmin))

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def on_grid(cls, x: ArrayLike, y: ArrayLike, heights: ArrayLike, voids: int = 0
                ) -> PostEnvelope:
        """The posts of a grid given in local coordinates (``heights[j, i]`` at
        ``(x[i], y[j])``, axes increasing, any spacing): the transform is the grid's own
        index, exact (piecewise linear along each axis)."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        tu, tv = np.meshgrid(np.arange(len(x), dtype=float), np.arange(len(y), dtype=float))
        return cls(np.asarray(heights, float), x, y, tu, tv, EPS_FLOOR, voids)

    @classmethod
    def through(cls, posts: Array, grid: tuple[Array, Array, Array, Array, float],
                voids: int = 0) -> PostEnvelope:
        """Posts read through a smooth map, given as its :func:`transform_grid`."""
        gx, gy, tu, tv, eps = grid
        return cls(posts, gx, gy, tu, tv, eps, voids)

    # -- readings ----------------------------------------------------------------------------
    def box_max(self, xlo: ArrayLike, ylo: ArrayLike, xhi: ArrayLike, yhi: ArrayLike) -> Array:
        """An upper bound of E over each local box ``[xlo, xhi] x [ylo, yhi]``: the highest
        post of every source cell the box can be over. Shape: broadcast of the inputs."""
        if not _COMPILED:
            _compile()
        (a, b, c, d), shape = _flat(xlo, ylo, xhi, yhi)
        out = np.empty(a.shape)
        _box_reduce(self.gx, self.gy, self.tu, self.tv, self.eps, self.cmax, a, b, c, d, out)
        return out.reshape(shape)

    def height(self, x: ArrayLike, y: ArrayLike) -> Array:
        """E at points: the highest post of the cell (every cell within ``eps``) there."""
        return self.box_max(x, y, x, y)

    def lowest(self, x: ArrayLike, y: ArrayLike) -> Array:
        """The lowest post of the cell(s) under each point (the lowest ground the DEM allows
        there: the reference a home altitude is safe to take)."""
        if not _COMPILED:
            _compile()
        (a, b), shape = _flat(x, y)
        out = np.empty(a.shape)
        _box_reduce(self.gx, self.gy, self.tu, self.tv, self.eps, self.cmin_neg, a, b, a, b,
                    out)
        return -out.reshape(shape)

    def readings(self, x: ArrayLike, y: ArrayLike) -> tuple[Array, Array]:
        """The bilinear reading between the posts and the nearest post at each point."""
        if not _COMPILED:
            _compile()
        (a, b), shape = _flat(x, y)
        bil, near = np.empty(a.shape), np.empty(a.shape)
        _readings(self.gx, self.gy, self.tu, self.tv, self.posts, a, b, bil, near)
        return bil.reshape(shape), near.reshape(shape)

    def ground(self, x: ArrayLike, y: ArrayLike) -> Array:
        """The ground at points: the bilinear reading between the posts (what a ground
        station shows; at most E)."""
        return self.readings(x, y)[0]

    def cell_max(self, x: ArrayLike, y: ArrayLike) -> Array:
        """The bound of E over each cell of the grid ``x (nx,) by y (ny,)`` (local, any
        increasing axes): ``(ny - 1, nx - 1)``."""
        x, y = np.asarray(x, float), np.asarray(y, float)
        X0, Y0 = np.meshgrid(x[:-1], y[:-1])
        X1, Y1 = np.meshgrid(x[1:], y[1:])
        return self.box_max(X0, Y0, X1, Y1)

    def segment_max(self, a: ArrayLike, b: ArrayLike, step: float) -> float:
        """An upper bound of E under the horizontal segment ``a -> b`` (points ``(2+,)``):
        the segment cut into pieces at most ``step`` long, each piece's bounding box."""
        a, b = np.asarray(a, float)[:2], np.asarray(b, float)[:2]
        n = max(1, int(math.ceil(float(np.linalg.norm(b - a)) / step)))
        t = np.linspace(0.0, 1.0, n + 1)[:, None]
        q = a + t * (b - a)
        lo, hi = np.minimum(q[:-1], q[1:]), np.maximum(q[:-1], q[1:])
        return float(self.box_max(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]).max())


def transform_grid(to_index: Any, box: Sequence[float], step: float
                   ) -> tuple[Array, Array, Array, Array, float]:
    """A smooth map ``to_index(x, y) -> (u, v)`` (flat arrays of local coordinates to the
    post index, e.g. pyproj and a raster's inverse affine transform) evaluated on a grid over
    ``box = (xmin, ymin, xmax, ymax)`` at most ``step`` apart (at least 3 nodes a side):
    ``(gx, gy, tu, tv, eps)``, ``eps`` the bound on its bilinear reading's error from the
    second differences (module text)."""
    x0, y0, x1, y1 = (float(v) for v in box)
    nx = max(3, int(math.ceil((x1 - x0) / step)) + 1)
    ny = max(3, int(math.ceil((y1 - y0) / step)) + 1)
    gx, gy = np.linspace(x0, x1, nx), np.linspace(y0, y1, ny)
    X, Y = np.meshgrid(gx, gy)
    u, v = to_index(X.ravel(), Y.ravel())
    tu, tv = np.asarray(u, float).reshape(ny, nx), np.asarray(v, float).reshape(ny, nx)
    if not (np.all(np.isfinite(tu)) and np.all(np.isfinite(tv))):
        raise InputError("the transform into the DEM's grid is not finite over the box")
    hx, hy = gx[1] - gx[0], gy[1] - gy[0]
    dxx = max(np.abs(np.diff(t, 2, axis=1)).max() for t in (tu, tv)) / hx ** 2
    dyy = max(np.abs(np.diff(t, 2, axis=0)).max() for t in (tu, tv)) / hy ** 2
    eps = CURVATURE_SAFETY * (hx ** 2 * dxx + hy ** 2 * dyy) / 8.0 + EPS_FLOOR
    return gx, gy, tu, tv, float(eps)


# --------------------------------------------------------------------------------------------
# the planning surface


def _refined(axis: Array, k: int) -> Array:
    """``axis`` with every interval split into ``k`` equal knot cells."""
    if k <= 1:
        return axis
    s = np.linspace(0.0, 1.0, k + 1)[:-1]
    inner = (axis[:-1, None] + s[None, :] * np.diff(axis)[:, None]).ravel()
    return np.concatenate([inner, axis[-1:]])


def _knots(kappa: Array) -> Array:
    """Cubic knots over the knot points ``kappa``: three more at each end, spaced like the
    end cells (the spline's domain is ``[kappa[0], kappa[-1]]``)."""
    d0, d1 = kappa[1] - kappa[0], kappa[-1] - kappa[-2]
    return np.concatenate([kappa[0] - d0 * np.arange(3, 0, -1), kappa,
                           kappa[-1] + d1 * np.arange(1, 4)])


def _window(a: Array, first: int, last: int) -> Array:
    """Coefficients from knot-cell values ``a (ny, nx)``: ``(ny + 3, nx + 3)``, each the
    largest ``a`` over the knot cells ``first .. last`` (of 0 .. 3) of its support along
    each axis (:func:`_slide`, compiled)."""
    if not _COMPILED:
        _compile()
    a = np.ascontiguousarray(a, float)
    rows = np.empty((a.shape[0], a.shape[1] + 3))
    _slide(a, first, last, rows)
    out = np.empty((a.shape[1] + 3, a.shape[0] + 3))
    _slide(np.ascontiguousarray(rows.T), first, last, out)
    return np.ascontiguousarray(out.T)


def bezier_short(C: Array, U: Array) -> Array:
    """How far each knot cell's piece of the uniform bicubic B-spline with coefficients
    ``C (ny + 3, nx + 3)`` (rows y) falls short of ``U (ny, nx)`` at its least Bezier
    ordinate, a lower bound of the piece (Bernstein's convex hull; Piegl & Tiller, The NURBS
    Book, sections 5.6 and 6.1): ``(ny, nx)``, <= 0 where the piece is at least ``U``."""
    if not _COMPILED:
        _compile()
    out = np.empty(U.shape)
    _bezier_short(np.ascontiguousarray(C, float), np.ascontiguousarray(U, float), out)
    return out


def knots_per_cell(cell: float, n_cells: int, unit: float = 1.0) -> int:
    """Knot cells per grid cell (per axis) for a grid of ``n_cells`` cells ``cell`` long
    (``unit`` metres per length unit): knot cells of at most :data:`KNOT_SPACING` metres,
    within :data:`MAX_KNOTS_PER_CELL` and :data:`MAX_COEFFICIENTS`."""
    k = max(1, int(math.ceil(float(cell) * float(unit) / KNOT_SPACING - 1e-9)))
    cap = max(1, int(math.sqrt(MAX_COEFFICIENTS / max(int(n_cells), 1))))
    return int(min(k, MAX_KNOTS_PER_CELL, cap))


def _uniform(a: Array) -> bool:
    d = np.diff(a)
    return bool(np.allclose(d, d[0], rtol=1e-9, atol=0.0))


def upper_spline(env: PostEnvelope, x: ArrayLike, y: ArrayLike, k: int
                 ) -> tuple[Array, Array, Array]:
    """The planning surface over the grid ``x (nx,) by y (ny,)``: the ``tck = (tx, ty, c)``
    of a bicubic B-spline (FITPACK's layout, ``c[a * n_y + b]``) with ``k`` knot cells per
    grid cell and each axis, at least E everywhere on the grid.

    The safe rule: each coefficient is the largest :meth:`PostEnvelope.box_max` of the 4 x 4
    knot cells it acts on, which the convex-hull property certifies alone (module text). On
    uniform knots (and at most :data:`MAX_TIGHTEN` knot cells) a tighter surface is tried:
    each coefficient starts as the largest bound
    of the 2 x 2 knot cells in the middle of its support (a linear slope of E is then met one
    cell above it: B-splines reproduce linear functions), every knot cell's piece is
    certified by its 16 Bezier ordinates (:func:`bezier_short`: each at least the cell's
    bound of E), and where one falls short by ``d`` the coefficients in the middle of that
    cell's support are raised by ``36 d / 25``, never above the safe rule's value
    (:data:`TIGHTEN_PASSES` times), then the 16 coefficients of each cell still short take
    the safe rule's values (raising a coefficient raises every ordinate it enters: that pass
    certifies every cell); the result is kept only when certified."""
    kx, ky = _refined(np.asarray(x, float), int(k)), _refined(np.asarray(y, float), int(k))
    U = env.cell_max(kx, ky)  # (ny cells, nx cells)
    tx, ty = _knots(kx), _knots(ky)
    C = _window(U, 0, 3)  # (ny cells + 3, nx cells + 3), rows y: certified alone
    if U.size <= MAX_TIGHTEN and _uniform(kx) and _uniform(ky):
        tol = 1e-9 * (1.0 + np.abs(U))  # round-off of the ordinates' arithmetic
        T = _window(U, 1, 2)  # never above C
        for p in range(TIGHTEN_PASSES + 1):
            short = bezier_short(T, U) - tol
            if not (short > 0).any():
                C = T
                break
            if p < TIGHTEN_PASSES:
                # the coefficients in the middle of a short cell's support carry at least
                # 25/36 of each of its ordinates: raise them by 36/25 of the shortfall, but
                # never above the safe rule's
                lift = np.where(short > 0, short + 2.0 * tol, 0.0) * (36.0 / 25.0)
                T = np.minimum(T + _window(lift, 1, 2), C)
            else:
                # the 16 coefficients of every cell still short take the safe rule's value,
                # each at least the cell's bound: those cells are certified, no other lost
                T = np.where(_window((short > 0).astype(float), 0, 3) > 0, C, T)
        else:
            if not (bezier_short(T, U) - tol > 0).any():
                C = T
    c = np.ascontiguousarray(C.T).ravel()
    return (np.ascontiguousarray(tx), np.ascontiguousarray(ty), c)

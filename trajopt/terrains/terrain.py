"""Terrain height fields Z(x, y): the paper's Gaussian hills (Eq. 1) and gridded heightmaps.

Every terrain answers the same four questions, on arrays of any shape:

* ``height(x, y)``           -> Z, same shape as the broadcast of x and y;
* ``gradient(x, y)``         -> (dZ/dx, dZ/dy);
* ``casadi(x, y)``           -> Z as a CasADi expression (for the NLP refinement);
* ``to_dict()``/``from_dict`` -> the ``[terrain]`` table of a scenario file.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.errors import InputError
from ._bicubic import HAVE_NUMBA, bicubic_eval
from ._hills import hills_gradient, hills_height, hills_slope_near

__all__ = ["Hill", "GaussianHills", "Heightmap", "LARGE", "Terrain", "is_dem", "sample_spacing",
           "terrain_ground"]

Array = NDArray[np.float64]

#: Grids with more nodes than this are planned coarse-to-fine (:attr:`Terrain.is_large`).
LARGE = 1_000_000


@runtime_checkable
class Terrain(Protocol):
    """What path optimisation needs of the ground."""

    def height(self, x: ArrayLike, y: ArrayLike) -> Array: ...

    def gradient(self, x: ArrayLike, y: ArrayLike) -> tuple[Array, Array]: ...

    def casadi(self, x: Any, y: Any) -> Any: ...

    def evaluator(self, n: int) -> Callable[[Array, Array], Array]: ...

    @property
    def feature_size(self) -> float: ...

    @property
    def slope_bound(self) -> float: ...

    def to_dict(self) -> dict[str, Any]: ...

    # -- capabilities: every terrain class has them (these defaults are an analytic
    # surface's; :class:`Heightmap` gives a grid's), so no caller probes for them

    @property
    def cell(self) -> float | None:
        """The grid's finest step (length units); None on an analytic surface."""
        return None

    @property
    def check_spacing(self) -> float | None:
        """The dense check's spacing the terrain asks for (a grid: a quarter cell); None
        when the check's own rule (:func:`trajopt.feasibility.constraints.check_spacing`)
        decides."""
        return None

    def slope_bound_near(self, x: ArrayLike, y: ArrayLike, radius: ArrayLike) -> Array:
        """An upper bound on |grad Z| within ``radius`` of each point: by default
        :attr:`slope_bound` everywhere (shape: broadcast of the inputs)."""
        shape = np.broadcast_shapes(np.shape(x), np.shape(y), np.shape(radius))
        return np.full(shape, float(self.slope_bound))

    @property
    def frame(self) -> Any:
        """The :class:`trajopt.terrains.geo.LocalFrame` of a georeferenced DEM; None otherwise."""
        return None

    @property
    def envelope(self) -> Any:
        """A DEM's posts (:class:`trajopt.terrains.posts.PostEnvelope`); None otherwise."""
        return None

    @property
    def is_large(self) -> bool:
        """A grid of more than :data:`LARGE` nodes (planned coarse-to-fine,
        :mod:`swarm.planning.coarse`); never an analytic surface."""
        return False

    def ground(self, x: ArrayLike, y: ArrayLike) -> Array:
        """The ground under points (a DEM: the bilinear reading between its posts); by
        default the height itself."""
        return self.height(x, y)


@dataclass(frozen=True)
class Hill:
    """One mountain of Eq. 1: ``h * exp(-((x-xc)/xs)^2 - ((y-yc)/ys)^2)``.

    ``center`` = (x_i, y_i), ``height`` = h_i, ``spread`` = (xs_i, ys_i), all in length units.
    """

    center: tuple[float, float]
    height: float
    spread: tuple[float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", (float(self.center[0]), float(self.center[1])))
        object.__setattr__(self, "spread", (float(self.spread[0]), float(self.spread[1])))
        object.__setattr__(self, "height", float(self.height))
        if not all(math.isfinite(v) for v in (*self.center, *self.spread, self.height)):
            raise InputError(f"hill: values must be finite, got {self}")
        if self.spread[0] <= 0 or self.spread[1] <= 0:
            raise InputError(f"hill: spread must be positive, got {list(self.spread)}")

    def term(self, x: ArrayLike, y: ArrayLike) -> Array:
        """This hill's own height term of Eq. 1 at (x, y) (any broadcastable shapes)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        u = (x - self.center[0]) / self.spread[0]
        v = (y - self.center[1]) / self.spread[1]
        return self.height * np.exp(-(u * u) - v * v)

    def to_dict(self) -> dict[str, Any]:
        return {"center": list(self.center), "height": self.height, "spread": list(self.spread)}


@dataclass(frozen=True, eq=False)
class GaussianHills(Terrain):
    """Eq. 1: ``Z(x, y) = z0 + sum_i h_i exp(-((x - x_i)/xs_i)^2 - ((y - y_i)/ys_i)^2)``.

    Heights, gradients and the local slope bound take inputs of any shape and are compiled
    (:mod:`trajopt.terrains._hills`: one pass over the points, the loop over the hills inside it).
    """

    hills: tuple[Hill, ...]
    base: float = 0.0
    _c: Array = field(init=False, repr=False)
    _s: Array = field(init=False, repr=False)
    _h: Array = field(init=False, repr=False)
    _inv: Array = field(init=False, repr=False)
    _off: Array = field(init=False, repr=False)
    _smin: Array = field(init=False, repr=False)

    def __post_init__(self) -> None:
        hills = tuple(h if isinstance(h, Hill) else Hill(**h) for h in self.hills)
        object.__setattr__(self, "hills", hills)
        object.__setattr__(self, "base", float(self.base))
        if not math.isfinite(self.base):
            raise InputError(f"terrain.base: must be finite, got {self.base}")
        n = len(hills)
        object.__setattr__(self, "_c", np.array([h.center for h in hills], float).reshape(n, 2))
        object.__setattr__(self, "_s", np.array([h.spread for h in hills], float).reshape(n, 2))
        object.__setattr__(self, "_h", np.array([h.height for h in hills], float).reshape(n))
        object.__setattr__(self, "_inv", 1.0 / self._s)
        object.__setattr__(self, "_off", self._c / self._s)
        object.__setattr__(self, "_smin", self._s.min(axis=1))

    # -- evaluation -------------------------------------------------------------------------
    # terms() loops over the hills on flat arrays of the points, in place. Measured: one
    # (n_hills, N) broadcast with temporaries is 2-4x slower here, because glibc hands the
    # large temporaries back to the OS and page-faults them in again on every call.
    def _flat(self, x: ArrayLike, y: ArrayLike) -> tuple[Array, Array, tuple[int, ...]]:
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        return x.ravel(), y.ravel(), x.shape

    def _term(self, k: int, x: Array, y: Array) -> tuple[Array, Array, Array]:
        """Hill k's term ``h exp(-(u^2 + v^2))`` with its u, v, for flat x, y."""
        u = x * self._inv[k, 0]
        u -= self._off[k, 0]
        v = y * self._inv[k, 1]
        v -= self._off[k, 1]
        e = u * u
        e += v * v
        # exp(-e) underflows for e > ~708, where numpy's SIMD exp takes a slow path;
        # clamping at 700 changes a term by < 1e-300.
        np.minimum(e, 700.0, out=e)
        np.negative(e, out=e)
        np.exp(e, out=e)
        e *= self._h[k]
        return e, u, v

    def height(self, x: ArrayLike, y: ArrayLike) -> Array:
        """Z(x, y) of Eq. 1; output shape = broadcast shape of x and y.

        Compiled (:mod:`trajopt.terrains._hills`: one pass over the points; a hill with ``q > 40``
        at a point counts as 0 there, below the round-off of the sum)."""
        xf, yf, shape = self._flat(x, y)
        return hills_height(xf, yf, self.base, self._inv, self._off, self._h).reshape(shape)

    def terms(self, x: ArrayLike, y: ArrayLike) -> Array:
        """Each hill's own term at (x, y): shape ``broadcast(x, y).shape + (n_hills,)``."""
        xf, yf, shape = self._flat(x, y)
        out = np.empty((xf.size, len(self.hills)))
        for k in range(len(self.hills)):
            out[:, k] = self._term(k, xf, yf)[0]
        return out.reshape(*shape, len(self.hills))

    def gradient(self, x: ArrayLike, y: ArrayLike) -> tuple[Array, Array]:
        """Analytic (dZ/dx, dZ/dy) of Eq. 1; each shaped like the broadcast of x and y
        (compiled, as :meth:`height`)."""
        xf, yf, shape = self._flat(x, y)
        gx, gy = hills_gradient(xf, yf, self._inv, self._off, self._h)
        return gx.reshape(shape), gy.reshape(shape)

    @property
    def feature_size(self) -> float:
        """The smallest horizontal scale of the relief: the narrowest spread (inf if flat).

        Samplers use it to space their points finely enough not to step over a peak."""
        return float(self._s.min()) if len(self.hills) else math.inf

    @property
    def sample_spacing(self) -> float:
        """Spacing of exported samples on analytic terrain: 0.25 units (docs/real-terrain.md)."""
        return 0.25

    @property
    def slope_bound(self) -> float:
        """An upper bound on |grad Z| everywhere (a Lipschitz constant of Eq. 1).

        Hill i's gradient has norm ``2 |h_i| r exp(-r^2) / s`` at most, with ``r^2 = u^2 + v^2``
        and ``s`` its narrower spread; ``2 r exp(-r^2) <= sqrt(2 / e)``. The sum over hills
        bounds the whole. The dense check uses it to certify the path between its samples.
        """
        return float((np.abs(self._h) * math.sqrt(2.0 / math.e) / self._s.min(axis=1)).sum())

    def slope_bound_near(self, x: ArrayLike, y: ArrayLike, radius: ArrayLike) -> Array:
        """An upper bound on |grad Z| within ``radius`` (horizontal) of each point (x, y).

        Hill i contributes at most ``|h_i| / s_i * max 2 r exp(-r^2)`` over the normalised
        distances ``r`` the disc can reach (``r_q +- radius / s_i``, ``s_i`` its narrower
        spread); far hills contribute almost nothing, so this is much tighter than
        :attr:`slope_bound` away from the steepest hill. Shape: broadcast of the inputs.
        """
        xf, yf, shape = self._flat(x, y)
        rad = np.broadcast_to(np.asarray(radius, float), shape).ravel()
        return hills_slope_near(xf, yf, rad, self._inv, self._off, self._h,
                                self._smin).reshape(shape)

    def evaluator(self, n: int) -> Callable[[Array, Array], Array]:
        """A height function for flat ``(n,)`` inputs that reuses preallocated buffers.

        For hot loops (the PSO objective): no allocation per call, all hills in one
        ``(n_hills, n)`` pass. The returned array is overwritten by the next call; the
        evaluator is not thread-safe (make one per thread).
        """
        return _HillsEvaluator(self, int(n))

    def casadi(self, x: Any, y: Any) -> Any:
        """Eq. 1 as a CasADi expression of the (SX or MX) symbols x and y (the numbers of
        :meth:`casadi_parameters` in :meth:`casadi_parametric`: one formula)."""
        return self.casadi_parametric(x, y, self.casadi_parameters().tolist())

    def casadi_parameters(self) -> Array:
        """Eq. 1's numbers as one vector ``[z0, (x_i, y_i, 1/xs_i, 1/ys_i, h_i) per hill]``,
        length ``1 + 5 n``: the values of :meth:`casadi_parametric`'s ``T``."""
        per = np.column_stack([self._c, self._inv, self._h]).ravel()
        return np.concatenate([[self.base], per])

    @staticmethod
    def casadi_parametric(x: Any, y: Any, T: Any) -> Any:
        """Eq. 1 with the hills as data: ``T`` is :meth:`casadi_parameters`' layout, numbers
        or a CasADi symbol of length ``1 + 5 n`` (then one graph serves every terrain of
        ``n`` hills: the refiners' parametric NLP, :mod:`trajopt.refinement.casadi_model`)."""
        import casadi as ca

        n = (int(T.numel()) if hasattr(T, "numel") else len(T)) - 1
        if n < 0 or n % 5:
            raise InputError(f"terrain parameters: need 1 + 5 n values, got {n + 1}")
        z = T[0]
        for i in range(1, n + 1, 5):
            u = (x - T[i]) * T[i + 2]
            v = (y - T[i + 1]) * T[i + 3]
            z = z + T[i + 4] * ca.exp(-(u * u) - v * v)
        return z

    # -- serialisation ----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": "gaussian_hills",
            "base": self.base,
            "hills": [h.to_dict() for h in self.hills],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> GaussianHills:
        return cls(hills=tuple(Hill(**h) for h in d.get("hills", ())), base=d.get("base", 0.0))


class _HillsEvaluator:
    """Eq. 1 on flat inputs of a fixed size with reused buffers (see ``evaluator``)."""

    def __init__(self, hills: GaussianHills, n: int) -> None:
        k = len(hills.hills)
        self.n, self.base, self.h = n, hills.base, hills._h
        self.i0, self.i1 = hills._inv[:, :1].copy(), hills._inv[:, 1:].copy()
        self.o0, self.o1 = hills._off[:, :1].copy(), hills._off[:, 1:].copy()
        self.u, self.v, self.z = np.empty((k, n)), np.empty((k, n)), np.empty(n)

    def __call__(self, x: Array, y: Array) -> Array:
        u, v = self.u, self.v
        np.multiply(np.reshape(x, self.n), self.i0, out=u)
        np.subtract(u, self.o0, out=u)
        np.multiply(u, u, out=u)
        np.multiply(np.reshape(y, self.n), self.i1, out=v)
        np.subtract(v, self.o1, out=v)
        np.multiply(v, v, out=v)
        np.add(u, v, out=u)
        np.minimum(u, 700.0, out=u)  # see GaussianHills._term
        np.negative(u, out=u)
        np.exp(u, out=u)
        np.dot(self.h, u, out=self.z)
        self.z += self.base
        return self.z


@dataclass(frozen=True, eq=False)
class Heightmap(Terrain):
    """Heights on a rectilinear grid and the bicubic spline every method plans on.

    ``heights[j, i]`` is the height at ``(x[i], y[j])`` (image/row-major layout, shape
    ``(len(y), len(x))``, as a DEM raster is read). Both axes must be strictly increasing
    with at least 4 points (cubic). Outside the grid the height of the nearest edge is used.
    One bicubic spline is what :meth:`height`, :meth:`gradient` and CasADi
    (:meth:`casadi`) see, so every method plans on one surface. Two kinds:

    * a **DEM** (``envelope`` given: :meth:`of_posts`, :func:`trajopt.terrains.geo.load_dem`, every
      scenario's ``heightmap`` and ``geotiff`` terrain): the ground is the DEM's posts and
      a point is clear of it when it clears :attr:`envelope`, the highest of the 4 posts
      around it (:mod:`trajopt.terrains.posts`); the spline is the upper surface
      :func:`trajopt.terrains.posts.upper_spline` (at least that envelope everywhere, with
      ``knots`` knot cells per grid cell, by default knot cells of at most 30 length units,
      :func:`trajopt.terrains.posts.knots_per_cell`), and ``heights`` is the ground read at the
      grid's nodes (:meth:`ground`). The dense check proves against the envelope, never the spline;
    * a **sampled field** (no ``envelope``, ``Heightmap(x, y, z)`` in code, e.g.
      :meth:`from_function`): the interpolating spline of the nodes (scipy
      ``RectBivariateSpline``, kx = ky = 3, s = 0) is the terrain itself.
    """

    x: Array
    y: Array
    heights: Array
    frame: Any = None  # trajopt.terrains.geo.LocalFrame of a georeferenced DEM
    source: Mapping[str, Any] | None = None  # the file reference to_dict writes instead
    envelope: Any = None  # trajopt.terrains.posts.PostEnvelope: the DEM's posts
    knots: int | None = None  # knot cells per grid cell of a DEM's upper spline

    def __post_init__(self) -> None:
        x = np.asarray(self.x, dtype=float).copy()
        y = np.asarray(self.y, dtype=float).copy()
        z = np.asarray(self.heights, dtype=float).copy()
        if x.ndim != 1 or y.ndim != 1 or len(x) < 4 or len(y) < 4:
            raise InputError("terrain.x/terrain.y: need 1-D axes of at least 4 points each")
        if np.any(np.diff(x) <= 0) or np.any(np.diff(y) <= 0):
            raise InputError("terrain.x/terrain.y: axes must be strictly increasing")
        if z.shape != (len(y), len(x)):
            raise InputError(
                f"terrain.heights: shape {z.shape} does not match (len(y), len(x)) = "
                f"({len(y)}, {len(x)})"
            )
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.isfinite(z))):
            raise InputError("terrain.heights: values must be finite (fill nodata cells first)")
        for a in (x, y, z):
            a.setflags(write=False)
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)
        object.__setattr__(self, "heights", z)
        if self.envelope is not None:
            from .posts import knots_per_cell, upper_spline

            cell = float(min(np.diff(x).min(), np.diff(y).min()))
            k = (knots_per_cell(cell, (len(x) - 1) * (len(y) - 1)) if self.knots is None
                 else int(self.knots))
            if k < 1:
                raise InputError(f"knots: need at least 1 knot cell per grid cell, got {k}")
            object.__setattr__(self, "knots", k)
            tck = upper_spline(self.envelope, x, y, k)
            if not np.all(np.isfinite(tck[2])):
                raise InputError("terrain: the DEM's posts do not cover the grid")
        else:
            from scipy.interpolate import RectBivariateSpline

            tck = RectBivariateSpline(x, y, z.T, kx=3, ky=3, s=0).tck
        object.__setattr__(self, "_tck", tuple(np.ascontiguousarray(a, dtype=float)
                                               for a in tck))

    @property
    def _spline(self) -> Any:
        """The spline as a scipy object (FITPACK's evaluator; used without numba)."""
        cached = self.__dict__.get("_fitpack")
        if cached is None:
            from scipy.interpolate import BivariateSpline

            cached = BivariateSpline._from_tck((*self._tck, 3, 3))
            object.__setattr__(self, "_fitpack", cached)
        return cached

    def _clip(self, x: ArrayLike, y: ArrayLike) -> tuple[Array, Array]:
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        return np.clip(x, self.x[0], self.x[-1]), np.clip(y, self.y[0], self.y[-1])

    def height(self, x: ArrayLike, y: ArrayLike) -> Array:
        """Bicubic-interpolated height; output shape = broadcast shape of x and y.

        Evaluated by :mod:`trajopt.terrains._bicubic` (the same spline as FITPACK's, compiled with
        numba, ~10x faster) when numba is installed."""
        xc, yc = self._clip(x, y)
        if HAVE_NUMBA:
            return bicubic_eval(self._tck, np.ascontiguousarray(xc).ravel(),
                                np.ascontiguousarray(yc).ravel()).reshape(xc.shape)
        return self._spline.ev(xc.ravel(), yc.ravel()).reshape(xc.shape)

    def gradient(self, x: ArrayLike, y: ArrayLike) -> tuple[Array, Array]:
        """(dZ/dx, dZ/dy) of the bicubic spline (zero across the clamped edges)."""
        x0, y0 = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        xc, yc = self._clip(x0, y0)
        if HAVE_NUMBA:
            _, gx, gy = bicubic_eval(self._tck, np.ascontiguousarray(xc).ravel(),
                                     np.ascontiguousarray(yc).ravel(), gradient=True)
            gx, gy = gx.reshape(xc.shape), gy.reshape(xc.shape)
        else:
            gx = self._spline.ev(xc.ravel(), yc.ravel(), dx=1).reshape(xc.shape)
            gy = self._spline.ev(xc.ravel(), yc.ravel(), dy=1).reshape(xc.shape)
        gx = np.where((x0 < self.x[0]) | (x0 > self.x[-1]), 0.0, gx)
        gy = np.where((y0 < self.y[0]) | (y0 > self.y[-1]), 0.0, gy)
        return gx, gy

    @classmethod
    def of_posts(cls, x: ArrayLike, y: ArrayLike, posts: ArrayLike, frame: Any = None,
                 source: Mapping[str, Any] | None = None, knots: int | None = None
                 ) -> Heightmap:
        """A DEM whose posts are the grid's own nodes (``posts[j, i]`` at ``(x[i], y[j])``):
        a scenario's ``heightmap`` terrain, a raster read as it is."""
        from .posts import PostEnvelope

        x, y, z = (np.asarray(a, float) for a in (x, y, posts))
        if x.ndim == 1 and y.ndim == 1 and z.shape == (len(y), len(x)) and np.all(
                np.isfinite(z)) and np.all(np.diff(x) > 0) and np.all(np.diff(y) > 0):
            env = PostEnvelope.on_grid(x, y, z)
        else:
            env = None  # the constructor says what is wrong
        return cls(x, y, z, frame=frame, source=source, envelope=env, knots=knots)

    @property
    def is_dem(self) -> bool:
        """Whether the heights are a DEM's posts (module text of :class:`Heightmap`)."""
        return self.envelope is not None

    def ground(self, x: ArrayLike, y: ArrayLike) -> Array:
        """The ground at points: on a DEM the bilinear reading between its posts (what a
        ground station shows; at most the envelope, at most the planning spline); on a
        sampled field the spline itself. Shape: broadcast of x and y."""
        if self.envelope is None:
            return self.height(x, y)
        return self.envelope.ground(x, y)

    @property
    def knot_spacing(self) -> float:
        """The finest knot cell of the spline (length units): a DEM's upper spline has
        ``knots`` per grid cell; a sampled field's interpolant has its knots at the nodes."""
        return self.cell / (self.knots or 1)

    @property
    def feature_size(self) -> float:
        """The smallest horizontal scale the grid resolves: twice its finest step."""
        return 2.0 * float(min(np.diff(self.x).min(), np.diff(self.y).min()))

    @property
    def cell(self) -> float:
        """The grid's finest step (length units)."""
        return float(min(np.diff(self.x).min(), np.diff(self.y).min()))

    @property
    def sample_spacing(self) -> float:
        """Spacing of exported samples and of the dense check: a quarter of a grid cell
        (docs/real-terrain.md); the interpolant cannot hold a feature narrower than a cell."""
        return 0.25 * self.cell

    def decimated(self, k: int, envelope: bool = False) -> Heightmap:
        """A coarser grid for planning (coarse-to-fine): every k-th node from the first. On
        a DEM the coarse grid keeps the posts, so its spline is again an upper surface of
        their envelope (over the coarse cells: higher, never lower). On a sampled field
        the node heights as they are, or with ``envelope`` the highest height within k/2
        nodes of each (a block maximum: an upper envelope of the fine nodes, up to the
        interpolant's overshoot). No file reference: a working copy, never written."""
        from scipy.ndimage import maximum_filter

        k = int(k)
        if k <= 1:
            return self
        # a uniform coarse grid (it may end up to k - 1 nodes short of the fine grid's last
        # node: beyond it, heights are clamped as outside any grid)
        xi, yi = np.arange(0, len(self.x), k), np.arange(0, len(self.y), k)
        if self.envelope is not None:
            return Heightmap(self.x[xi], self.y[yi], self.heights[np.ix_(yi, xi)],
                             frame=self.frame, envelope=self.envelope, knots=self.knots)
        z = maximum_filter(self.heights, size=k + 1, mode="nearest") if envelope else (
            self.heights)
        return Heightmap(self.x[xi], self.y[yi], z[np.ix_(yi, xi)], frame=self.frame)

    @property
    def check_spacing(self) -> float:
        """Spacing of the independent dense check on this grid (= :attr:`sample_spacing`)."""
        return self.sample_spacing

    @property
    def is_large(self) -> bool:
        """More than :data:`LARGE` nodes (planned coarse-to-fine, :mod:`swarm.planning.coarse`)."""
        return self.heights.size > LARGE

    def hillshade(self, azdeg: float = 315.0, altdeg: float = 45.0,
                  vert_exag: float = 1.0) -> Array:
        """Hillshade ``(ny, nx)`` in [0, 1] of the grid, rows as ``heights`` (y increasing),
        by matplotlib's ``LightSource`` (illumination from ``azdeg`` clockwise from north)."""
        from matplotlib.colors import LightSource

        # LightSource expects image rows (north first): flip in and out
        ls = LightSource(azdeg=azdeg, altdeg=altdeg)
        dx, dy = float(np.diff(self.x).mean()), float(np.diff(self.y).mean())
        return ls.hillshade(self.heights[::-1], vert_exag=vert_exag, dx=dx, dy=dy)[::-1]

    @property
    def slope_bound(self) -> float:
        """An upper bound on |grad Z| everywhere: the partial derivatives of a tensor B-spline
        are B-splines whose coefficients are the scaled differences of its own, so their
        largest magnitudes bound them (convex hull property); the norm of the pair bounds
        the gradient. Zero slope outside the grid (the edges are clamped)."""
        cached = self.__dict__.get("_slope_bound")
        if cached is None:
            tx, ty, c = self._tck
            kx, ky = 3, 3
            c = np.asarray(c).reshape(len(tx) - kx - 1, len(ty) - ky - 1)
            dx = kx * np.diff(c, axis=0) / (tx[kx + 1:-1] - tx[1:-kx - 1])[:, None]
            dy = ky * np.diff(c, axis=1) / (ty[ky + 1:-1] - ty[1:-ky - 1])[None, :]
            cached = float(math.hypot(np.abs(dx).max(), np.abs(dy).max()))
            object.__setattr__(self, "_slope_bound", cached)
        return cached

    def evaluator(self, n: int) -> Callable[[Array, Array], Array]:
        """A height function for flat ``(n,)`` inputs (same interface as GaussianHills')."""
        if not HAVE_NUMBA:
            return self.height
        x0, x1, y0, y1 = self.x[0], self.x[-1], self.y[0], self.y[-1]
        tck = self._tck
        bx, by = np.empty(int(n)), np.empty(int(n))

        def ev(x: Array, y: Array) -> Array:
            np.clip(np.reshape(x, -1), x0, x1, out=bx)
            np.clip(np.reshape(y, -1), y0, y1, out=by)
            return bicubic_eval(tck, bx, by)

        return ev

    def derivatives(self, x: ArrayLike, y: ArrayLike) -> Array:
        """``(6, n)``: Z, Z_x, Z_y, Z_xx, Z_xy, Z_yy of the spline at the flat points (x, y),
        clamped like :meth:`height` (derivatives across a clamped edge are zero, as in
        :meth:`gradient`)."""
        x0 = np.ascontiguousarray(np.asarray(x, float).ravel())
        y0 = np.ascontiguousarray(np.asarray(y, float).ravel())
        xc, yc = np.clip(x0, self.x[0], self.x[-1]), np.clip(y0, self.y[0], self.y[-1])
        if HAVE_NUMBA:
            out = bicubic_eval(self._tck, xc, yc, hessian=True)
        else:
            out = np.stack([self._spline.ev(xc, yc, dx=a, dy=b) for a, b in _ORDERS])
        outx = (x0 < self.x[0]) | (x0 > self.x[-1])
        outy = (y0 < self.y[0]) | (y0 > self.y[-1])
        for k, (a, b) in enumerate(_ORDERS):
            if a and outx.any():
                out[k, outx] = 0.0
            if b and outy.any():
                out[k, outy] = 0.0
        return out

    def casadi(self, x: Any, y: Any) -> Any:
        """Z as a CasADi (MX) expression of ``x``, ``y`` (same shape, or one a scalar): the
        very spline of :meth:`height`, evaluated by :meth:`derivatives` (the compiled
        bicubic) through ``casadi.Callback`` functions with exact first and second
        derivatives, so the NLP sees the surface the dense check sees, to round-off.

        Why not CasADi's own ``bspline`` node with FITPACK's coefficients (what this was):
        differentiating it computes derivative coefficients over the whole grid (1.3 s per
        10^6 coefficients for the Hessian, per leg, on a 1-arc-second tile's corridor), and
        evaluating it cost 5-11 us per point for the constraint Jacobian and the Hessian of
        the Lagrangian, 5x the rest of an IPOPT iteration at K = 1024 samples. Here nothing
        is built per grid, and one call evaluates all K points (measured in
        ``experiments/bench_dem.py``). MX only: an SX graph cannot call back into Python (the
        callers fall back to MX).
        """
        import casadi as ca

        x, y = ca.MX(x), ca.MX(y)
        if x.shape != y.shape:
            if x.is_scalar():
                x = ca.repmat(x, *y.shape)
            elif y.is_scalar():
                y = ca.repmat(y, *x.shape)
            else:
                raise InputError(f"casadi: x and y need the same shape, got {x.shape}, {y.shape}")
        shape, n = x.shape, int(x.numel())
        z = self._callback(n, (0, 0))(ca.reshape(x, 1, n), ca.reshape(y, 1, n))
        return ca.reshape(z, *shape)

    def _callback(self, n: int, order: tuple[int, int]) -> Any:
        """The CasADi function of the spline's derivative ``order`` at n points (cached: the
        Python objects must outlive every graph that calls them)."""
        cache = self.__dict__.get("_callbacks")
        if cache is None:
            cache = {}
            object.__setattr__(self, "_callbacks", cache)
        key = (int(n), order)
        f = cache.get(key)
        if f is None:
            f = _spline_callback()(self, int(n), order)
            cache[key] = f
        return f

    def _memo(self) -> dict[int, Any]:
        """This thread's last evaluation of :meth:`derivatives` per point count (for the
        callbacks of :meth:`casadi`)."""
        local = self.__dict__.get("_local")
        if local is None:
            import threading

            local = threading.local()
            object.__setattr__(self, "_local", local)
        if not hasattr(local, "memo"):
            local.memo = {}
        return local.memo

    def __getstate__(self) -> dict[str, Any]:
        # CasADi callbacks (Python objects behind C++ functions) and the per-thread memo are
        # rebuilt, not pickled
        return {k: v for k, v in self.__dict__.items() if k not in ("_callbacks", "_local")}

    def to_dict(self) -> dict[str, Any]:
        """The grid itself, or for a DEM read from a file the reference to it (path, sha256,
        band, cell, origin, bounds): ``mission.json`` stays small and reloads the same grid."""
        if self.source is not None:
            return dict(self.source)
        return {
            "kind": "heightmap",
            "x": self.x.tolist(),
            "y": self.y.tolist(),
            "heights": self.heights.tolist(),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Heightmap:
        """A ``heightmap`` table: in a file, heights on a grid are always a DEM's posts."""
        return cls.of_posts(np.asarray(d["x"]), np.asarray(d["y"]), np.asarray(d["heights"]))

    @classmethod
    def from_geotiff(cls, path: str, band: int = 1, nodata: str = "fill",
                     local: bool = True, nodata_value: float | None = None,
                     void_margin: float | None = None) -> Heightmap:
        """A DEM heightmap of a GeoTIFF's own pixel grid (needs rasterio).

        Cell centres become the grid's nodes, and the posts (:meth:`of_posts`); rows are
        flipped so that y increases (rasters store north first). ``local=True`` shifts the
        axes so that the south-west cell centre is (0, 0) (x east, y north, in the raster's
        CRS units, usually metres); ``False`` keeps the CRS coordinates. Only axis-aligned
        rasters (no rotation terms) are accepted.

        ``nodata``: cells equal to the raster's nodata value or NaN are unknown ground:
        ``"fill"`` gives each void the highest valid post around it plus ``void_margin``
        (default :data:`trajopt.terrains.posts.VOID_MARGIN`, in the raster's height units;
        :func:`trajopt.terrains.posts.fill_voids`), ``"error"`` refuses them; a raster with no valid
        cell is always refused. ``nodata_value`` marks cells of that value as nodata too.

        This reads the raster's own grid and CRS units as they are (no georeference); a DEM
        with a CRS is better read by :func:`trajopt.terrains.geo.load_dem`, which warps it into a
        local metric frame with an exact lat/lon conversion.
        """
        try:
            import rasterio
        except ImportError:  # pragma: no cover - exercised without the extra
            raise ImportError("Heightmap.from_geotiff needs rasterio: pip install "
                              "'fireswarm[geo]'") from None
        if nodata not in ("fill", "error"):
            raise InputError(f"nodata: use 'fill' or 'error', got {nodata!r}")
        with rasterio.open(path) as src:
            z = src.read(band, masked=True).astype(float)
            tr = src.transform
        if tr.b != 0 or tr.d != 0:
            raise InputError(f"{path}: rotated rasters are not supported (transform {tr})")
        bad = np.ma.getmaskarray(z) | ~np.isfinite(z.filled(np.nan))
        if nodata_value is not None:
            bad |= np.ma.getdata(z) == nodata_value
        z = np.where(bad, np.nan, np.asarray(z.filled(np.nan), float))
        if bad.all():
            raise InputError(f"{path}: band {band} has no valid height")
        if bad.any():
            if nodata == "error":
                raise InputError(f"{path}: {int(bad.sum())} nodata cells (use nodata='fill')")
            from .posts import VOID_MARGIN, fill_voids

            z = fill_voids(z, bad, VOID_MARGIN if void_margin is None else void_margin)
        ny, nx = z.shape
        x = tr.c + tr.a * (np.arange(nx) + 0.5)
        y = tr.f + tr.e * (np.arange(ny) + 0.5)
        if tr.a < 0:
            x, z = x[::-1], z[:, ::-1]
        if tr.e < 0:
            y, z = y[::-1], z[::-1, :]
        if local:
            x, y = x - x[0], y - y[0]
        return cls.of_posts(x, y, z)

    @classmethod
    def from_function(
        cls, terrain: Terrain, x: Sequence[float] | Array, y: Sequence[float] | Array
    ) -> Heightmap:
        """Sample another terrain on the grid ``x`` by ``y`` (e.g. to test against Eq. 1)."""
        xx, yy = np.meshgrid(np.asarray(x, float), np.asarray(y, float))
        return cls(x=np.asarray(x, float), y=np.asarray(y, float), heights=terrain.height(xx, yy))


#: Derivative orders (d/dx, d/dy) of :meth:`Heightmap.derivatives`' rows.
_ORDERS = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2))
_CALLBACK: Any = None


def _spline_callback() -> Any:
    """The ``casadi.Callback`` class of :meth:`Heightmap.casadi` (made on first use, so
    that importing trajopt does not import casadi)."""
    global _CALLBACK
    if _CALLBACK is not None:
        return _CALLBACK
    import casadi as ca

    class SplineCallback(ca.Callback):
        """One derivative ``order`` of a heightmap's spline at n points: ``f(x (1, n), y (1, n))
        -> (1, n)``. Point j depends on (x_j, y_j) only, so each Jacobian block is diagonal:
        the Jacobian is built from the next derivatives' callbacks (up to the second, what
        IPOPT's exact Hessian needs)."""

        def __init__(self, hm: Heightmap, n: int, order: tuple[int, int]) -> None:
            ca.Callback.__init__(self)
            self.hm, self.n, self.order = hm, n, order
            self.row = _ORDERS.index(order)
            self.construct(f"Z{order[0]}{order[1]}_{n}_{id(self):x}", {"enable_fd": False})

        def get_n_in(self) -> int:
            return 2

        def get_n_out(self) -> int:
            return 1

        def get_sparsity_in(self, i: int) -> Any:
            return ca.Sparsity.dense(1, self.n)

        def get_sparsity_out(self, i: int) -> Any:
            return ca.Sparsity.dense(1, self.n)

        def has_eval_buffer(self) -> bool:
            return True

        def eval_buffer(self, arg: Any, res: Any) -> int:
            x = np.frombuffer(arg[0], dtype=np.float64)
            y = np.frombuffer(arg[1], dtype=np.float64)
            # one evaluation gives all six rows; IPOPT's Hessian asks for five of them at the
            # same points in a row: keep the last points' rows (per thread)
            memo = self.hm._memo()
            last = memo.get(self.n)
            if last is None or not (np.array_equal(last[0], x) and np.array_equal(last[1], y)):
                last = (x.copy(), y.copy(), self.hm.derivatives(x, y))
                memo[self.n] = last
            np.frombuffer(res[0], dtype=np.float64)[:] = last[2][self.row]
            return 0

        def has_jac_sparsity(self, oind: int, iind: int) -> bool:
            return True

        def get_jac_sparsity(self, oind: int, iind: int, symmetric: bool) -> Any:
            return ca.Sparsity.diag(self.n)

        def has_jacobian(self) -> bool:
            return sum(self.order) < 2

        def get_jacobian(self, name: str, inames: Any, onames: Any, opts: Any) -> Any:
            a, b = self.order
            fx = self.hm._callback(self.n, (a + 1, b))
            fy = self.hm._callback(self.n, (a, b + 1))
            x, y = ca.MX.sym("x", 1, self.n), ca.MX.sym("y", 1, self.n)
            out = ca.MX.sym("out", 1, self.n)
            return ca.Function(name, [x, y, out], [ca.diag(ca.vec(fx(x, y))),
                                                   ca.diag(ca.vec(fy(x, y)))],
                               inames, onames, opts)

    _CALLBACK = SplineCallback
    return _CALLBACK


def terrain_ground(terrain: Any, x: ArrayLike, y: ArrayLike) -> Array:
    """The ground under points: a DEM's bilinear reading between its posts
    (:meth:`Heightmap.ground`), else the terrain's height."""
    return terrain.ground(x, y)


def is_dem(terrain: Any) -> bool:
    """Whether ``terrain`` is a gridded terrain (a :class:`Heightmap`: a DEM read from a
    GeoTIFF, or a grid given in the scenario), with its ``cell``, ``check_spacing``,
    ``knot_spacing`` and ``heights``; else an analytic surface (Gaussian hills). The one
    test of it."""
    return isinstance(terrain, Heightmap)


def sample_spacing(terrain: Any) -> float | None:
    """The spacing flown paths are sampled at: a DEM's check spacing (a quarter cell), else
    None (each path's own dense samples). The one rule of mission.json's samples, the
    dispatch's routes and their time step."""
    return float(terrain.check_spacing) if is_dem(terrain) else None


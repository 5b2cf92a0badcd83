"""A DEM leg's last refinement, on a finer upper surface along the leg.

A DEM's planning surface (:func:`trajopt.terrains.posts.upper_spline`) lies above the posts'
envelope E by up to ``slope x`` a knot cell or so, on steep slopes tens of metres: a path
refined on it is clear of E with that much to spare where it climbs over a crest or drops
into a valley. Finer knots everywhere cost memory and constraint samples on every leg and
every start; along one path they cost little. :func:`refine_along` takes a leg's kept
result and refines it once more in the leg's own frame (x along the chord, y across it,
z as it is: a rigid motion, so lengths and clearances are the same), on an upper surface
with knot cells of :data:`KNOT_SPACING` over the corridor the path sweeps plus a margin,
proven against the same posts (:class:`LocalView`: every box of the leg's frame is bounded
by the posts under its bounding box in the DEM's frame). The result replaces the kept one
only when the dense check in the DEM's own environment proves it clear and it is shorter.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.path import Path
from ..feasibility.constraints import check
from ..feasibility.environment import Environment, Workspace

__all__ = ["LocalView", "corridor_environment", "refine_along", "room", "KNOT_SPACING",
           "CORRIDOR_MARGIN"]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]

#: Knot cells of the surface along the leg (length units, metres on a georeferenced DEM).
KNOT_SPACING = 10.0
#: The step is taken only where the path is within this share of the clearance of the
#: planning surface at a point where that surface is at least :data:`MIN_GAP` of the
#: clearance above the posts' envelope (elsewhere a finer surface could not lower it).
TIGHT = 0.05
MIN_GAP = 0.05
#: A path within this share of its chord's length is not refined along its leg.
STRAIGHT = 1e-4
#: The refiner's options for the step (a path that is nearly there: three rounds, no
#: polish, IPOPT to 1e-6) and its constraint samples, this many knot cells apart (measured
#: on the five Jacksboro legs in one run: 4, 6, 8 knot cells -> the step's CPU 2.9, 2.5,
#: 2.1 s and F4 -> F5 3839.5, 3839.6, 3843.1 m; two rounds instead of three 3843.1 m)
OPTIONS = {"max_rounds": 3, "polish": False, "tol": 1e-6}
SAMPLES_EVERY = 6.0
#: The corridor reaches this far beyond the path on every side (length units; at least two
#: grid cells).
CORRIDOR_MARGIN = 150.0


@dataclass(frozen=True, eq=False)
class LocalView:
    """A :class:`trajopt.terrains.posts.PostEnvelope` seen from a frame turned and moved in the
    horizontal plane: local ``(x, y)`` is ``origin + x u + y n`` of the DEM's frame (``u``
    a unit vector, ``n`` it turned left). Heights and boxes are the base envelope's, a box
    of this frame bounded by the posts under its bounding box in the base frame."""

    base: Any
    origin: tuple[float, float]
    u: tuple[float, float]

    def to_base(self, x: ArrayLike, y: ArrayLike) -> tuple[Array, Array]:
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        (ox, oy), (ux, uy) = self.origin, self.u
        return ox + ux * x - uy * y, oy + uy * x + ux * y

    def height(self, x: ArrayLike, y: ArrayLike) -> Array:
        return self.base.height(*self.to_base(x, y))

    def ground(self, x: ArrayLike, y: ArrayLike) -> Array:
        return self.base.ground(*self.to_base(x, y))

    def lowest(self, x: ArrayLike, y: ArrayLike) -> Array:
        return self.base.lowest(*self.to_base(x, y))

    def box_max(self, xlo: ArrayLike, ylo: ArrayLike, xhi: ArrayLike, yhi: ArrayLike) -> Array:
        cx = [self.to_base(a, b) for a, b in ((xlo, ylo), (xhi, ylo), (xlo, yhi), (xhi, yhi))]
        X = np.stack([c[0] for c in cx])
        Y = np.stack([c[1] for c in cx])
        return self.base.box_max(X.min(axis=0), Y.min(axis=0), X.max(axis=0), Y.max(axis=0))

    def cell_max(self, x: ArrayLike, y: ArrayLike) -> Array:
        x, y = np.asarray(x, float), np.asarray(y, float)
        X0, Y0 = np.meshgrid(x[:-1], y[:-1])
        X1, Y1 = np.meshgrid(x[1:], y[1:])
        return self.box_max(X0, Y0, X1, Y1)


def _turn(p: Array, origin: Array, u: Array, inverse: bool = False) -> Array:
    """Points ``(..., 3)`` into the leg's frame (or back, ``inverse``); z unchanged."""
    q = np.array(p, float, copy=True)
    if inverse:
        x, y = q[..., 0].copy(), q[..., 1].copy()
        q[..., 0] = origin[0] + u[0] * x - u[1] * y
        q[..., 1] = origin[1] + u[1] * x + u[0] * y
    else:
        dx, dy = q[..., 0] - origin[0], q[..., 1] - origin[1]
        q[..., 0] = u[0] * dx + u[1] * dy
        q[..., 1] = -u[1] * dx + u[0] * dy
    return q


def corridor_environment(env: Environment, path: Path, knot_spacing: float | None = None,
                         margin: float = CORRIDOR_MARGIN) -> tuple[Environment, Array, Array]:
    """The environment of ``path``'s leg in its own frame over the corridor the path sweeps
    (plus ``margin``): the DEM's posts seen through :class:`LocalView`, an upper surface with
    knot cells of at most ``knot_spacing``. Returns it, the frame's origin and ``u``."""
    from ..terrains.terrain import Heightmap

    hm = env.terrain
    a, b = path.start, path.end
    d = (b - a)[:2]
    u = d / float(np.linalg.norm(d))
    o = a[:2].copy()
    q = _turn(path.dense(hm.check_spacing), o, u)
    cell = float(hm.cell)
    m = max(float(margin), 2.0 * cell)
    x0, x1 = float(q[:, 0].min()) - m, float(q[:, 0].max()) + m
    y0, y1 = float(q[:, 1].min()) - m, float(q[:, 1].max()) + m
    xs = np.linspace(x0, x1, max(4, int(math.ceil((x1 - x0) / cell)) + 1))
    ys = np.linspace(y0, y1, max(4, int(math.ceil((y1 - y0) / cell)) + 1))
    view = LocalView(hm.envelope, (float(o[0]), float(o[1])), (float(u[0]), float(u[1])))
    ks = KNOT_SPACING if knot_spacing is None else float(knot_spacing)
    k = max(1, int(math.ceil(float(np.diff(xs).max()) / ks - 1e-9)))
    local = Heightmap(xs, ys, view.ground(*np.meshgrid(xs, ys)), envelope=view, knots=k)
    ws = env.workspace
    cenv = Environment(local, Workspace((x0, y0, ws.lower[2]), (x1, y1, ws.upper[2])),
                       env.clearance, env.ramp, env.envelope)
    return cenv, o, u


def room(env: Environment, path: Path) -> bool:
    """Whether a finer surface could shorten ``path``: it is longer than its chord by more
    than :data:`STRAIGHT` of it, and somewhere within :data:`TIGHT` of the clearance of the
    planning surface where that surface is :data:`MIN_GAP` of the clearance or more above
    the posts' envelope."""
    a, b = path.start, path.end
    chord = float(np.linalg.norm(b - a))
    if path.length <= chord * (1.0 + STRAIGHT):
        return False
    p = path.dense(env.terrain.check_spacing)
    s = env.terrain.height(p[:, 0], p[:, 1])
    tight = p[:, 2] - s - env.margin(p, a, b) <= TIGHT * env.clearance
    if not tight.any():
        return False
    gap = s[tight] - env.checked_terrain.height(p[tight, 0], p[tight, 1])
    return bool(gap.max() >= MIN_GAP * env.clearance)


def refine_along(env: Environment, result: Any, method: str = "nlp",
                 knot_spacing: float | None = None, **options: Any) -> Any:
    """``result`` (a :class:`trajopt.RefineResult` of a leg on ``env``, a DEM) refined once
    more along its leg (module text), or ``result`` itself when that is not shorter, not
    proven clear in ``env``, or does not apply (no DEM, a leg with no horizontal extent, a
    result that is not clear). ``options`` go to the refiner. The returned result's
    ``time_s`` includes this step; ``info["along"]`` says whether it changed the path."""
    import time

    from .refiner import solver_failure
    from .registry import make_refiner

    t0 = time.perf_counter()
    hm = env.terrain
    path = result.path
    if (hm.envelope is None or not hasattr(hm.envelope, "box_max")
            or path is None or not result.report.feasible
            or float(np.linalg.norm((path.end - path.start)[:2])) <= 1e-9
            or not room(env, path)):
        return result
    try:
        cenv, o, u = corridor_environment(env, path, knot_spacing)
        seed = Path(*(_turn(p, o, u) for p in (path.start, path.end, path.waypoints)),
                    path.kind)
        opts = {"constraint_spacing": SAMPLES_EVERY * cenv.terrain.knot_spacing, **OPTIONS,
                **options}
        r = make_refiner(method, cenv, **opts).solve(seed)
    except Exception as e:  # a solver's failure is data: the kept result stands
        if not solver_failure(e):
            raise
        log.warning("refine_along failed: %s: %s", type(e).__name__, e)
        return replace(result, time_s=result.time_s + time.perf_counter() - t0)
    if r.success and not r.kept_seed and r.length < result.length:
        back = Path(path.start, path.end, _turn(r.path.waypoints, o, u, inverse=True),
                    r.path.kind)
        rep = check(env, back)
        if rep.feasible and back.length < result.length:
            ok = bool(result.success)
            return replace(
                result, path=back, report=rep, length=float(back.length), candidate=back,
                candidate_report=rep, improved=True, kept_seed=False, success=True,
                status=result.status if ok else r.status,
                message=(result.message if ok else r.message)
                + f"; refined along the leg to {back.length:.6g}",
                iterations=result.iterations + r.iterations,
                rounds=result.rounds + r.rounds,
                time_s=result.time_s + time.perf_counter() - t0,
                info={**result.info, "along": True})
    return replace(result, time_s=result.time_s + time.perf_counter() - t0,
                   iterations=result.iterations + r.iterations,
                   info={**result.info, "along": False})

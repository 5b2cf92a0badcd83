"""Initial paths for the refiners that need no PSO: the straight line lifted over the terrain
and lines bowed to either side of it (cheap, deterministic starts in other basins)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.defaults import N_POINTS
from ..base.path import Path
from ..feasibility.environment import Environment
from ..feasibility.margin import ClearanceMargin
from .discretisation import fine_matrix

__all__ = ["lifted_line", "homotopy_signature"]

Array = NDArray[np.float64]


def lifted_line(
    env: Environment,
    start: ArrayLike,
    end: ArrayLike,
    n_points: int = N_POINTS,
    lateral: float = 0.0,
    lift: float | None = None,
    max_iter: int = 40,
) -> Path:
    """The straight line ``start -> end`` lifted above the terrain: a seed without PSO.

    A clamped cubic B-spline with ``n_points`` control points (incl. the endpoints): the
    segment (or, with ``lateral != 0``, the polyline through its midpoint moved sideways in
    the horizontal plane by ``lateral`` times the leg's horizontal length) is sampled,
    each sample raised to ``Z + margin + lift`` where it is lower, the samples fitted, and
    control points raised where the curve still dips below ``Z + margin + lift``. Clipped
    to the workspace. Shape of the returned points: ``(n_points, 3)``. Not guaranteed
    feasible (under a low ceiling it cannot be); it is an initial path for a refiner.
    """
    s = np.asarray(start, float).reshape(3)
    e = np.asarray(end, float).reshape(3)
    lo, hi = env.workspace.lo, env.workspace.hi
    lift = max(0.25 * env.clearance, 1e-3) if lift is None else float(lift)
    n = 400
    u = np.linspace(0.0, 1.0, n)[:, None]
    q = s + u * (e - s)
    if lateral:
        dxy = (e - s)[:2]
        h = float(np.linalg.norm(dxy))
        perp = np.array([-dxy[1], dxy[0]]) / h if h > 1e-12 else np.array([0.0, 1.0])
        bump = np.minimum(u, 1.0 - u)[:, 0] * 2.0  # tent: 0 at the ends, 1 at the middle
        q[:, :2] += lateral * max(h, 1.0) * bump[:, None] * perp
    q[:, :2] = np.clip(q[:, :2], lo[:2], hi[:2])
    # the margin, plus ``lift`` ramped like it (one definition: trajopt.feasibility.margin)
    lifted = ClearanceMargin(env.clearance + lift, env.ramp)
    need = env.height(q[:, 0], q[:, 1]) + lifted.exact(q, s, e)
    q[1:-1, 2] = np.maximum(q[1:-1, 2], need[1:-1])
    q[:, 2] = np.minimum(q[:, 2], hi[2])
    path = Path.fit(q, int(n_points) - 2, "bspline", s, e)
    pts = path.points.copy()
    B = fine_matrix(int(n_points), 2048)
    inner = B[:, 1:-1].sum(axis=1)
    for _ in range(int(max_iter)):
        p = B @ pts
        need = env.height(p[:, 0], p[:, 1]) + lifted.exact(p, s, e)
        deficit = need - p[:, 2]
        bad = deficit > 0
        if not bad.any():
            break
        raise_by = np.zeros(len(pts))
        scaled = deficit[bad] / np.maximum(inner[bad], 1e-3)
        support = B[bad] > 1e-9
        raise_by = np.max(np.where(support, scaled[:, None], 0.0), axis=0)
        raise_by[[0, -1]] = 0.0
        if not raise_by.any():  # only the fixed endpoints' neighbourhood is short: no
            break  # control point can help, further passes would change nothing
        before = pts.copy()
        pts[:, 2] += raise_by
        pts[1:-1] = np.clip(pts[1:-1], lo, hi)
        if np.array_equal(pts, before):  # pinned at the ceiling: no pass can raise it more
            break
    return Path(s, e, pts[1:-1], "bspline")


def homotopy_signature(env: Environment, path: Path, reach: float = 3.0) -> tuple[str, ...]:
    """Which way ``path`` goes round each hill: a cheap homotopy-class label (one character
    per hill of a :class:`trajopt.GaussianHills` terrain).

    For hill ``i`` with centre ``c_i`` the path's closest horizontal approach ``q`` (over 128
    samples) decides: ``"-"`` when the path stays farther than ``reach`` spreads from the
    centre (the hill does not matter), ``"O"`` when the path is above the hill's peak there
    (it goes over), else ``"L"``/``"R"``, the side of the path the centre lies on. Two paths
    with one label go the same way round every hill that matters; a local refiner from
    either lands, as a rule, in the same basin, so one start per label suffices. Terrains
    without hills (heightmaps) give every path the empty label.
    """
    hills = getattr(env.terrain, "hills", None)
    if not hills:
        return ()
    p = path.sample(128)
    d = np.diff(p[:, :2], axis=0)
    mid = 0.5 * (p[1:, :2] + p[:-1, :2])
    out = []
    for h in hills:
        c = np.asarray(h.center)
        k = int(np.argmin(((mid - c) ** 2).sum(axis=1)))
        off = c - mid[k]
        if np.linalg.norm(off / np.asarray(h.spread)) > reach:
            out.append("-")
        elif p[k:k + 2, 2].min() > env.terrain.height(c[0], c[1]):
            out.append("O")
        else:
            out.append("L" if d[k, 0] * off[1] - d[k, 1] * off[0] > 0 else "R")
    return tuple(out)

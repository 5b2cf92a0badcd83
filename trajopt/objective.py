"""The leg objective for population optimisers: length (Eq. 4) plus a constraint penalty (Eqs. 5-7).

:class:`LegObjective` maps a whole population of waypoint vectors ``(P, 3n)`` to fitness
``(P,)`` in one array expression: smooth all paths with the fixed spline basis (Eqs. 8-10,
one ``matmul``), measure each polyline (Eq. 4), and add the penalty of
:func:`trajopt.constraints.violations` on the same samples. It knows nothing of swarms.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .constraints import TOL
from .environment import Environment
from .path import Path
from .spline import SplineKind, basis

__all__ = ["LegObjective"]

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class LegObjective:
    """``f(W) = length(W) + depth_weight * depth(W) + count_weight * count(W)``.

    ``W`` holds ``n`` free waypoints per row, flattened ``(P, 3n)`` (or ``(P, n, 3)``). The
    path through ``{start, W, end}`` is sampled at ``n_samples`` uniform parameters. ``depth``
    is the summed depth below the clearance margin plus distance out of the box; ``count``
    the number of violating samples, so that even a shallow violation costs more than any
    length it could save (``count_weight`` is in length units per violating sample).
    """

    env: Environment
    start: Array
    end: Array
    n_waypoints: int = 3
    n_samples: int = 100
    kind: SplineKind = "interp"
    depth_weight: float = 100.0
    count_weight: float = 10.0
    _b_free: Array = field(init=False, repr=False)
    _offset: Array = field(init=False, repr=False)

    def __post_init__(self) -> None:
        s = np.asarray(self.start, float).reshape(3)
        e = np.asarray(self.end, float).reshape(3)
        object.__setattr__(self, "start", s)
        object.__setattr__(self, "end", e)
        b = basis(self.n_waypoints + 2, self.kind).matrix(self.n_samples)
        object.__setattr__(self, "_b_free", np.ascontiguousarray(b[:, 1:-1]))
        object.__setattr__(self, "_offset", np.outer(b[:, 0], s) + np.outer(b[:, -1], e))

    @property
    def dim(self) -> int:
        return 3 * self.n_waypoints

    def bounds(self) -> tuple[Array, Array]:
        """Box for the flattened waypoints: the workspace, repeated ``n`` times."""
        ws = self.env.workspace
        return np.tile(ws.lo, self.n_waypoints), np.tile(ws.hi, self.n_waypoints)

    def samples(self, w: ArrayLike) -> Array:
        """Smoothed samples of every path: ``(P, S, 3)`` for ``w`` ``(P, 3n)`` or ``(P, n, 3)``."""
        w = np.asarray(w, float).reshape(-1, self.n_waypoints, 3)
        return self._b_free @ w + self._offset

    def _planes(self, w: ArrayLike) -> list[Array]:
        """x, y, z of all samples as three ``(S, P)`` arrays (one small GEMM each)."""
        w = np.asarray(w, float).reshape(-1, self.n_waypoints, 3)
        return [self._b_free @ w[:, :, k].T + self._offset[:, k : k + 1] for k in range(3)]

    def parts(self, w: ArrayLike) -> tuple[Array, Array, Array]:
        """``(length, depth, count)`` per path, each ``(P,)``.

        Same quantities as :func:`trajopt.polyline_length` and
        :func:`trajopt.constraints.violations` on :meth:`samples` (a test holds them equal),
        computed on coordinate planes with few temporaries: this is the PSO's inner loop.
        """
        env = self.env
        x, y, z = self._planes(w)
        dx, dy, dz = np.diff(x, axis=0), np.diff(y, axis=0), np.diff(z, axis=0)
        dx *= dx
        dy *= dy
        dz *= dz
        dx += dy
        dx += dz
        length = np.sqrt(dx, out=dx).sum(axis=0)
        # endpoint-ramped clearance margin (Environment.margin)
        ds = (x - self.start[0]) ** 2 + (y - self.start[1]) ** 2 + (z - self.start[2]) ** 2
        de = (x - self.end[0]) ** 2 + (y - self.end[1]) ** 2 + (z - self.end[2]) ** 2
        np.minimum(ds, de, out=ds)
        np.sqrt(ds, out=ds)
        ds *= env.clearance / env.ramp
        np.minimum(ds, env.clearance, out=ds)
        # depth below the margin (Eq. 7) ...
        below = env.terrain.height(x, y)
        below += ds
        below -= z
        np.maximum(below, 0.0, out=below)
        # ... plus distance out of the box (Eqs. 5-7)
        lo, hi = env.workspace.lower, env.workspace.upper
        for k, c in enumerate((x, y, z)):
            below += np.abs(c - np.clip(c, lo[k], hi[k]))
        count = (below > TOL).sum(axis=0).astype(float)
        return length, below.sum(axis=0), count

    def __call__(self, w: ArrayLike) -> Array:
        """Fitness of each row of ``w``: ``(P,)``."""
        length, depth, count = self.parts(w)
        return length + self.depth_weight * depth + self.count_weight * count

    def path(self, w: ArrayLike) -> Path:
        """The :class:`Path` of one flattened waypoint vector ``(3n,)``."""
        return Path(self.start, self.end, np.asarray(w, float).reshape(-1, 3), self.kind)

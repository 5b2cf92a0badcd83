"""The leg objective for population optimisers: length (Eq. 4) plus a constraint penalty (Eqs. 5-7).

:class:`LegObjective` maps a whole population of waypoint vectors ``(P, 3n)`` to fitness
``(P,)`` in one array expression: smooth all paths with the fixed spline basis (Eqs. 8-10,
one ``matmul``), measure each polyline (Eq. 4), and add the penalty of
:func:`trajopt.feasibility.constraints.violations` on the same samples. It knows nothing of swarms.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..base.defaults import PSO_ENGINE
from ..base.errors import InputError
from ..base.path import Path
from ..base.spline import SplineKind, basis
from ..feasibility.constraints import TOL
from ..feasibility.environment import Environment
from ..terrains.terrain import GaussianHills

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
    The penalty asks ``(1 + safety)`` times the clearance margin, so that the optimum, which
    sits on the margin at its samples, stays clear between them too (the dense check asks
    the plain margin).

    ``engine``: ``"numpy"`` evaluates in buffered array passes; ``"numba"`` in one compiled
    pass (:mod:`trajopt.cost.objective_kernel`, Gaussian-hill terrains: a ceiling grid on the
    terrain skips the exponentials wherever a sample is clear of it, exactly), which also
    exposes :attr:`kernel` for the PSO's compiled loop; ``"auto"`` picks numba where it
    applies (the default, :data:`trajopt.base.defaults.PSO_ENGINE`). Both give the same numbers
    to round-off (tests hold them to 1e-12); a plan is bit-identical for a seed within one
    engine. Measured on the paper's legs (experiments/benchmark.py, PSO section): one PSO
    leg ~4.5x faster with numba.

    An instance reuses work buffers between calls (one set per population size): it is
    not thread-safe; make one per thread or process.
    """

    env: Environment
    start: Array
    end: Array
    n_waypoints: int = 3
    n_samples: int = 100
    kind: SplineKind = "interp"
    depth_weight: float = 100.0
    count_weight: float = 10.0
    safety: float = 0.05
    engine: str = PSO_ENGINE
    _b_free: Array = field(init=False, repr=False)
    _offset: Array = field(init=False, repr=False)
    _lo: tuple[float, ...] = field(init=False, repr=False)
    _hi: tuple[float, ...] = field(init=False, repr=False)
    _ramp: float = field(init=False, repr=False)
    _cache: dict[int, _Work] = field(init=False, repr=False, default_factory=dict)
    _fast: dict[str, Any] = field(init=False, repr=False, default_factory=dict)

    def __post_init__(self) -> None:
        s = np.asarray(self.start, float).reshape(3)
        e = np.asarray(self.end, float).reshape(3)
        object.__setattr__(self, "start", s)
        object.__setattr__(self, "end", e)
        b = basis(self.n_waypoints + 2, self.kind).matrix(self.n_samples)
        object.__setattr__(self, "_b_free", np.ascontiguousarray(b[:, 1:-1]))
        object.__setattr__(self, "_offset", np.outer(b[:, 0], s) + np.outer(b[:, -1], e))
        object.__setattr__(self, "_lo", self.env.workspace.lower)
        object.__setattr__(self, "_hi", self.env.workspace.upper)
        object.__setattr__(self, "_ramp", self.env.ramp_length(s, e))
        if self.engine not in ("auto", "numpy", "numba"):
            raise InputError(f"engine: use 'auto', 'numpy' or 'numba', got {self.engine!r}")
        hills = isinstance(self.env.terrain, GaussianHills)
        if self.engine == "numba" and not hills:
            raise InputError("engine: 'numba' needs a GaussianHills terrain")
        from .objective_kernel import available

        fused = self.engine == "numba" or (self.engine == "auto" and hills and available())
        object.__setattr__(self, "_fused", bool(fused))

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

    def _work(self, p: int) -> _Work:
        wk = self._cache.get(p)
        if wk is None:
            wk = self._cache[p] = _Work(self, p)
        return wk

    def parts(self, w: ArrayLike) -> tuple[Array, Array, Array]:
        """``(length, depth, count)`` per path, each ``(P,)``.

        Same quantities as :func:`trajopt.polyline_length` and
        :func:`trajopt.feasibility.constraints.violations` on :meth:`samples` (a test holds them
        equal), computed on ``(S, P)`` coordinate planes in preallocated buffers: this is the PSO's
        inner loop, so nothing is allocated per call beyond the three results.
        """
        w = np.asarray(w, float).reshape(-1, self.n_waypoints, 3)
        if self._fused:  # type: ignore[attr-defined]
            from .objective_kernel import fused_parts

            return fused_parts(self, w)
        wk = self._work(w.shape[0])
        env = self.env
        x, y, z = wk.xyz
        for k, plane in enumerate(wk.xyz):  # Eqs. 8-10: samples = B @ points, per coordinate
            np.matmul(self._b_free, w[:, :, k].T, out=plane)
            plane += self._offset[:, k : k + 1]
        # Eq. 4: polyline length
        d, acc = wk.seg, wk.seg2
        np.subtract(x[1:], x[:-1], out=d)
        np.multiply(d, d, out=acc)
        for c in (y, z):
            np.subtract(c[1:], c[:-1], out=d)
            d *= d
            acc += d
        np.sqrt(acc, out=acc)
        length = acc.sum(axis=0)
        # depth below the margin (Eq. 7): max(Z + margin - z, 0), with the endpoint-ramped
        # margin of trajopt.feasibility.margin (Environment.margin). The ramp only lowers the
        # margin, so it is computed only where the full margin is violated (usually a small fraction
        # of the samples).
        c = env.clearance * (1.0 + self.safety)
        below = wk.below
        np.add(wk.height(x, y).reshape(below.shape), c, out=below)
        below -= z
        hit = np.greater(below, 0.0, out=wk.bad)
        if c > 0 and hit.any():
            idx = np.nonzero(hit)
            px, py = x[idx], y[idx]
            ds = (px - self.start[0]) ** 2 + (py - self.start[1]) ** 2  # horizontal distances
            de = (px - self.end[0]) ** 2 + (py - self.end[1]) ** 2
            ramp = (1.0 + self.safety) * env.margin_model.of_distance(
                np.sqrt(np.minimum(ds, de)), self._ramp)
            below[idx] -= c - ramp
        np.maximum(below, 0.0, out=below)
        # ... plus distance out of the box (Eqs. 5-7); most populations are inside it, and two
        # reductions per coordinate say so for far less than the full test.
        t = wk.t
        for k, c in enumerate((x, y, z)):
            if c.min() < self._lo[k]:
                np.subtract(self._lo[k], c, out=t)
                np.maximum(t, 0.0, out=t)
                below += t
            if c.max() > self._hi[k]:
                np.subtract(c, self._hi[k], out=t)
                np.maximum(t, 0.0, out=t)
                below += t
        np.greater(below, TOL, out=wk.bad)
        count = wk.bad.sum(axis=0, dtype=float)
        return length, below.sum(axis=0), count

    @property
    def kernel(self) -> Any:
        """The compiled fitness ``f(X (P, 3n), out (P,)) -> None`` (C-contiguous float64;
        writes the same values as ``self(X)`` into ``out``), or ``None`` where the numpy
        engine is in use. :func:`swarm.optimisers.pso.minimize` takes it as its fast path."""
        if not self._fused:  # type: ignore[attr-defined]
            return None
        k = self._fast.get("kernel")
        if k is None:
            from .objective_kernel import fitness_kernel

            k = self._fast["kernel"] = fitness_kernel(self)
        return k

    def __call__(self, w: ArrayLike) -> Array:
        """Fitness of each row of ``w``: ``(P,)``."""
        length, depth, count = self.parts(w)
        return length + self.depth_weight * depth + self.count_weight * count

    def path(self, w: ArrayLike) -> Path:
        """The :class:`Path` of one flattened waypoint vector ``(3n,)``."""
        return Path(self.start, self.end, np.asarray(w, float).reshape(-1, 3), self.kind)


class _Work:
    """Preallocated ``(S, P)`` buffers for one population size."""

    def __init__(self, obj: LegObjective, p: int) -> None:
        s = obj.n_samples
        self.xyz = [np.empty((s, p)) for _ in range(3)]
        self.seg, self.seg2 = np.empty((s - 1, p)), np.empty((s - 1, p))
        self.t, self.below = np.empty((s, p)), np.empty((s, p))
        self.bad = np.empty((s, p), dtype=bool)
        ev = obj.env.terrain.evaluator(s * p)
        self.height = lambda x, y: ev(x.reshape(-1), y.reshape(-1))

"""Particle swarm optimisation over a box (Eqs. 2-3), vectorised over particles, ask/tell.

The swarm knows nothing of paths: it minimises any ``f(X) -> (P,)`` that evaluates a whole
population ``X (P, D)`` at once (the pymoo convention), inside ``lower <= x <= upper``.

Each iteration (Eqs. 2-3, with ``p_g`` where the paper's Eq. 2 misprints ``x_g``)::

    v <- w v + c1 r1 (p_i - x) + c2 r2 (p_g - x)        r1, r2 ~ U(0, 1) per dimension
    v <- clip(v, -vmax, vmax)                          vmax = vmax_fraction * (upper - lower)
    x <- x + v ;  x outside the box is put back on it and that velocity component zeroed

Two engines give the same bits: ``numpy`` (array expressions, in :meth:`PSO.tell`) and
``numba`` (the same update compiled, one call per iteration; :func:`minimize` also takes an
objective's compiled ``kernel`` attribute, ``f(X, out)``, so that a whole run makes no numpy
call of its own). ``auto`` picks numba where it is installed (the default,
:data:`trajopt.base.defaults.PSO_ENGINE`). The random numbers
come from the same ``numpy.random.Generator`` in the same order either way.

The velocity clamp is what keeps the paper's ``w = 1.2 > 1`` from diverging: with ``w > 1``
plain PSO's velocities grow geometrically. The ``paper`` preset keeps Table 2's numbers
(M = 50, k = 100, w = 1.2, c1 = c2 = 2) with ``vmax = 0.1 * span`` (:data:`PRESETS`; a
velocity clamp of a fraction of the span is the common choice in the PSO literature,
Eberhart & Shi 2000; the other presets keep the default 0.2). Beside it: ``constriction``
(Clerc & Kennedy 2002, chi = 0.7298, c1 = c2 = 1.49618, the convergent standard) and
``inertia`` (Shi & Eberhart 1998, w falling linearly from 0.9 to 0.4).
"""

from __future__ import annotations

import importlib.util
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.base.defaults import PRESET, PSO_ENGINE
from trajopt.base.errors import InputError
from trajopt.base.result import SolverResult
from trajopt.base.status import Status

__all__ = ["ENGINES", "PSOParams", "PRESETS", "PSO", "PSOResult", "minimize", "preset",
           "settled_at"]

Array = NDArray[np.float64]
Objective = Callable[[Array], ArrayLike]


ENGINES = ("auto", "numpy", "numba")
#: numba is there: the compiled engine is used by default (imported on the first run).
HAVE_NUMBA = importlib.util.find_spec("numba") is not None


def _step(x, v, f, pbest, pbest_f, gbest, g, r1, r2, w, c1, c2, vmax, lo,
          hi):  # pragma: no cover - compiled
    # PSO.tell + PSO._move, element by element in the order numpy evaluates them
    n_p, n_d = x.shape
    for p in range(n_p):
        fp = f[p]
        if np.isnan(fp):
            fp = np.inf
        if fp < pbest_f[p]:
            pbest_f[p] = fp
            for d in range(n_d):
                pbest[p, d] = x[p, d]
    i = np.argmin(pbest_f)
    if pbest_f[i] < g[0]:
        g[0] = pbest_f[i]
        for d in range(n_d):
            gbest[d] = pbest[i, d]
    clamp = vmax.shape[0] > 0
    for p in range(n_p):
        for d in range(n_d):
            xv = x[p, d]
            u = w * v[p, d]
            u = u + c1 * r1[p, d] * (pbest[p, d] - xv)
            u = u + c2 * r2[p, d] * (gbest[d] - xv)
            if clamp:
                u = min(max(u, -vmax[d]), vmax[d])
            xn = xv + u
            if xn < lo[d] or xn > hi[d]:
                xn = min(max(xn, lo[d]), hi[d])
                u = 0.0
            x[p, d] = xn
            v[p, d] = u


_STEP: Any = None


def _kernels() -> Any:
    """The compiled swarm step (numba, cached on disk; imported on first use)."""
    global _STEP
    if _STEP is None:
        try:
            import numba
        except ImportError:  # PSO() refuses engine='numba' without it
            raise ImportError("pso.engine 'numba' needs numba") from None
        _STEP = numba.njit(cache=True, nogil=True, error_model="numpy")(_step)
    return _STEP


@dataclass(frozen=True)
class PSOParams:
    """Swarm settings. ``w_end`` set -> inertia falls linearly from ``w`` to ``w_end``.

    ``vmax_fraction`` is the velocity clamp as a fraction of the box span per dimension
    (``None``: no clamp; only safe with ``w < 1``).
    """

    particles: int = 50
    iterations: int = 100
    w: float = 1.2
    c1: float = 2.0
    c2: float = 2.0
    vmax_fraction: float | None = 0.2
    w_end: float | None = None
    name: str = "custom"

    def __post_init__(self) -> None:
        if int(self.particles) < 2:
            raise InputError(f"pso.particles: need at least 2, got {self.particles}")
        if int(self.iterations) < 1:
            raise InputError(f"pso.iterations: need at least 1, got {self.iterations}")
        for key in ("w", "c1", "c2"):
            v = getattr(self, key)
            if not math.isfinite(v) or v < 0:
                raise InputError(f"pso.{key}: must be a finite number >= 0, got {v}")
        if self.vmax_fraction is not None and not (0 < self.vmax_fraction <= 1):
            raise InputError(f"pso.vmax_fraction: must be in (0, 1], got {self.vmax_fraction}")

    def inertia(self, k: int) -> float:
        """Inertia weight at iteration ``k`` (0-based)."""
        if self.w_end is None or self.iterations <= 1:
            return self.w
        return self.w + (self.w_end - self.w) * k / (self.iterations - 1)

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


PRESETS: dict[str, PSOParams] = {
    "paper": PSOParams(50, 100, w=1.2, c1=2.0, c2=2.0, vmax_fraction=0.1, name="paper"),
    "constriction": PSOParams(
        50, 100, w=0.7298, c1=1.49618, c2=1.49618, vmax_fraction=0.5, name="constriction"
    ),
    "inertia": PSOParams(
        50, 100, w=0.9, w_end=0.4, c1=2.0, c2=2.0, vmax_fraction=0.2, name="inertia"
    ),
}


def preset(p: str | PSOParams | None, **overrides: Any) -> PSOParams:
    """A preset by name (``paper``, ``constriction``, ``inertia``) or the given params."""
    if p is None:
        p = PRESET
    if isinstance(p, str):
        if p not in PRESETS:
            raise InputError(f"pso.preset: unknown preset {p!r} (choose from {sorted(PRESETS)})")
        p = PRESETS[p]
    return replace(p, **overrides) if overrides else p


def settled_at(history: ArrayLike, rtol: float = 1e-9) -> int:
    """First iteration (1-based) from which the best value stays within ``rtol`` of the final."""
    h = np.asarray(history, float)
    if h.size == 0:
        return 0
    final = h[-1]
    if not math.isfinite(final):
        return int(h.size)
    tol = rtol * max(1.0, abs(final))
    far = np.nonzero(~(np.abs(h - final) <= tol))[0]  # inf entries count as far
    return int(far[-1] + 2) if far.size else 1


@dataclass(frozen=True)
class PSOResult(SolverResult):
    """PSO outcome: best ``x (D,)``, ``fun``, best-per-iteration ``history (k,)``, ``nfev``,
    ``converged_at``, the iteration from which the best no longer changed, and the swarm's
    personal bests ``pbest (P, D)`` with their values ``pbest_f (P,)`` (candidate seeds for a
    local refiner: the swarm remembers more than one basin)."""

    x: Array
    fun: float
    nfev: int
    history: Array
    converged_at: int
    pbest: Array = field(default_factory=lambda: np.empty((0, 0)), repr=False)
    pbest_f: Array = field(default_factory=lambda: np.empty(0), repr=False)


@dataclass(eq=False)
class PSO:
    """The swarm as an ask/tell optimiser (Eqs. 2-3).

    ``ask()`` returns the positions to evaluate, ``(P, D)``; ``tell(f)`` takes their values
    ``(P,)``, updates personal and global bests and moves the swarm. ``seed`` may be an int
    or a ``numpy.random.Generator``; the same seed gives bit-identical runs.
    """

    lower: ArrayLike
    upper: ArrayLike
    params: PSOParams = field(default_factory=lambda: PRESETS[PRESET])
    seed: int | np.random.Generator | None = None
    x0: ArrayLike | None = None
    engine: str = PSO_ENGINE

    def __post_init__(self) -> None:
        if self.engine not in ENGINES:
            raise InputError(f"pso.engine: use one of {ENGINES}, got {self.engine!r}")
        if self.engine == "numba" and not HAVE_NUMBA:
            raise InputError("pso.engine: 'numba' needs numba installed")
        self.compiled = self.engine == "numba" or (self.engine == "auto" and HAVE_NUMBA)
        lo = np.asarray(self.lower, float).ravel()
        hi = np.asarray(self.upper, float).ravel()
        if lo.shape != hi.shape or not np.all(np.isfinite(lo)) or not np.all(np.isfinite(hi)):
            raise InputError("pso.bounds: lower and upper must be finite and of one shape")
        if np.any(hi <= lo):
            raise InputError("pso.bounds: need lower < upper in every dimension")
        self.lower, self.upper = lo, hi
        self.rng = np.random.default_rng(self.seed)
        p, d = int(self.params.particles), lo.size
        span = hi - lo
        self.vmax = None if self.params.vmax_fraction is None else self.params.vmax_fraction * span
        self.x = lo + self.rng.random((p, d)) * span
        if self.x0 is not None:
            seeds = np.atleast_2d(np.asarray(self.x0, float))[:p]
            self.x[: len(seeds)] = np.clip(seeds, lo, hi)
        vlim = span if self.vmax is None else self.vmax
        self.v = (2.0 * self.rng.random((p, d)) - 1.0) * vlim
        self.pbest = self.x.copy()
        self.pbest_f = np.full(p, np.inf)
        self.gbest = self.x[0].copy()
        self.gbest_f = math.inf
        self.x = np.ascontiguousarray(self.x)
        self.k = 0
        self.nfev = 0
        self.history: list[float] = []

    @property
    def dim(self) -> int:
        return int(self.lower.size)

    def ask(self) -> Array:
        """Positions to evaluate next: ``(P, D)`` (a copy; changing it changes nothing)."""
        return self.x.copy()

    def tell(self, f: ArrayLike) -> None:
        """Values ``(P,)`` of the last ``ask()``; NaN counts as +inf. Then Eqs. 2-3."""
        f = np.asarray(f, float).reshape(-1)
        if f.shape[0] != self.x.shape[0]:
            raise InputError(f"pso.tell: expected {self.x.shape[0]} values, got {f.shape[0]}")
        if self.compiled:
            self._tell_compiled(np.array(f, dtype=float), self.rng.random((2, *self.x.shape)))
            return
        f = np.where(np.isnan(f), np.inf, f)
        self.nfev += f.size
        better = f < self.pbest_f
        self.pbest[better] = self.x[better]
        self.pbest_f[better] = f[better]
        i = int(np.argmin(self.pbest_f))
        if self.pbest_f[i] < self.gbest_f:
            self.gbest_f = float(self.pbest_f[i])
            self.gbest = self.pbest[i].copy()
        self.history.append(self.gbest_f)
        self._move()
        self.k += 1

    def _move(self) -> None:
        """Eqs. 2-3 with the velocity clamp and absorbing walls."""
        prm = self.params
        r1 = self.rng.random(self.x.shape)
        r2 = self.rng.random(self.x.shape)
        v = prm.inertia(self.k) * self.v
        v += prm.c1 * r1 * (self.pbest - self.x)
        v += prm.c2 * r2 * (self.gbest - self.x)
        if self.vmax is not None:
            np.clip(v, -self.vmax, self.vmax, out=v)
        x = self.x + v
        out = (x < self.lower) | (x > self.upper)
        np.clip(x, self.lower, self.upper, out=x)
        v[out] = 0.0
        self.x, self.v = x, v

    def _tell_compiled(self, f: Array, r: Array) -> None:
        """:meth:`tell` and :meth:`_move` in one compiled call (the same arithmetic), with
        the iteration's random numbers ``r (2, P, D)`` drawn by the caller."""
        g = np.array([self.gbest_f])
        vmax = self.vmax if self.vmax is not None else np.empty(0)
        prm = self.params
        _kernels()(self.x, self.v, f, self.pbest, self.pbest_f, self.gbest, g, r[0], r[1],
                   float(prm.inertia(self.k)), float(prm.c1), float(prm.c2), vmax,
                   self.lower, self.upper)
        self.gbest_f = float(g[0])
        self.nfev += f.size
        self.history.append(self.gbest_f)
        self.k += 1

    def run(self, f: Objective, iterations: int | None = None) -> None:
        """``iterations`` (default: the preset's) rounds of ask, evaluate, tell, with the
        least Python in between: with the compiled engine the random numbers of the whole
        run are drawn at once (the same stream as one draw per iteration), and an objective
        with a compiled ``kernel`` attribute (``f(X, out)``) is called without numpy."""
        n = self.params.iterations if iterations is None else int(iterations)
        if not self.compiled:
            for _ in range(n):
                self.tell(f(self.x))
            return
        kern = getattr(f, "kernel", None)
        p = self.x.shape[0]
        r = self.rng.random((n, 2, *self.x.shape))
        fb = np.empty(p)
        g = np.array([self.gbest_f])
        vmax = self.vmax if self.vmax is not None else np.empty(0)
        prm = self.params
        w = [float(prm.inertia(self.k + it)) for it in range(n)]
        c1, c2 = float(prm.c1), float(prm.c2)
        step = _kernels()
        x, v, pb, pf, gb, lo, hi = (self.x, self.v, self.pbest, self.pbest_f, self.gbest,
                                    self.lower, self.upper)
        hist = self.history
        for it in range(n):
            if kern is not None:
                kern(x, fb)
            else:
                val = np.asarray(f(x), float).reshape(-1)
                if val.shape[0] != p:
                    raise InputError(f"pso.tell: expected {p} values, got {val.shape[0]}")
                fb[:] = val
            step(x, v, fb, pb, pf, gb, g, r[it, 0], r[it, 1], w[it], c1, c2, vmax, lo, hi)
            hist.append(float(g[0]))
        self.gbest_f = float(g[0])
        self.nfev += n * p
        self.k += n

    def result(self, t0: float | None = None, message: str | None = None) -> PSOResult:
        h = np.asarray(self.history, float)
        ok = math.isfinite(self.gbest_f)
        return PSOResult(
            success=ok,
            status=Status.MAX_ITERATIONS if ok else Status.NO_FINITE_VALUE,
            message=message
            or (
                f"{self.k} iterations of {self.params.particles} particles"
                if ok
                else "no particle had a finite objective value"
            ),
            iterations=self.k,
            time_s=0.0 if t0 is None else time.perf_counter() - t0,
            x=self.gbest.copy(),
            fun=self.gbest_f,
            nfev=self.nfev,
            history=h,
            converged_at=settled_at(h),
            pbest=self.pbest.copy(),
            pbest_f=self.pbest_f.copy(),
        )


def minimize(
    f: Objective,
    lower: ArrayLike,
    upper: ArrayLike,
    params: str | PSOParams | None = PRESET,
    seed: int | np.random.Generator | None = None,
    x0: ArrayLike | None = None,
    callback: Callable[[PSO], Any] | None = None,
    engine: str = PSO_ENGINE,
) -> PSOResult:
    """Minimise the vectorised ``f(X (P, D)) -> (P,)`` over the box (Eqs. 2-3).

    ``x0`` (``(D,)`` or ``(K, D)``) replaces the first K random particles. ``callback(pso)``
    runs after every iteration; returning True stops early. Never raises for a bad objective
    value: NaN counts as +inf and a run without any finite value has ``success=False``.
    ``engine``: ``"numpy"``, ``"numba"`` or ``"auto"`` (module docstring; the same bits).
    """
    t0 = time.perf_counter()
    pso = PSO(lower, upper, preset(params), seed, x0, engine)
    stopped = None
    if callback is None:
        pso.run(f)
        return pso.result(t0)
    for _ in range(pso.params.iterations):
        pso.tell(f(pso.x))
        if callback is not None and callback(pso):
            stopped = f"stopped by callback after {pso.k} iterations"
            break
    return pso.result(t0, stopped)

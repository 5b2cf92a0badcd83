"""Artificial bee colony over a box (Karaboga 2005; Eqs. 11-13), vectorised, ask/tell.

Like :mod:`swarm.optimisers.pso`, the colony knows nothing of fires or paths: it minimises any
``f(X) -> (P,)`` that evaluates a whole batch ``X (P, D)`` at once, inside
``lower <= x <= upper``. A colony holds ``SN`` food sources (candidate solutions). One cycle:

* **employed phase** (Eq. 11) - one bee per source changes one random dimension ``d`` toward
  or away from a random other source ``k != i``::

      v_id = x_id + phi (x_id - x_kd),     phi ~ U(-1, 1)

  and the source keeps ``v`` only if it is better (greedy selection);
* **onlooker phase** (Eq. 12) - onlookers pick sources by roulette on the fitness
  ``fit = 1 / (1 + f)`` for ``f >= 0`` and ``1 + |f|`` otherwise, with probability
  ``p_i = fit_i / sum fit``, and search around them by Eq. 11 (greedy again);
* **scout phase** (Eq. 13) - a source not improved for more than ``limit`` trials is
  abandoned and replaced by a uniform random point ``x_min + r (x_max - x_min)``.

The best point ever evaluated is memorised, so abandoning a source never loses it.

Vectorisation. Every phase is one batch: the employed bees of a cycle all move at once from
the sources as they stood when the phase began, and so do the onlookers. (Karaboga's
reference code updates the sources one after another, so a later bee may start from an
earlier bee's move; the batch form is the synchronous variant that parallel ABCs use.)
Where several onlookers chose one source, the source takes the best of their candidates if
it improves, and otherwise its trial counter grows by the number of failed onlookers. One
scout per cycle at most (the source with the most trials), as in the original algorithm.
Defaults: 25 sources (a colony of 50 bees), as many onlookers as sources, and
``limit = SN * D``, the choice of Karaboga & Basturk (2008).

Stated tolerances (tests/test_abc.py, defaults, about 50 evaluations per cycle): sphere in
10-D below 1e-15 in 500 cycles; Rastrigin in 5-D at its global minimum (below 1e-8) in 500
cycles; Rosenbrock in 2-D below 1e-2 in 1,000 cycles (ABC is slow along curved valleys).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.base.errors import InputError
from trajopt.base.result import SolverResult
from trajopt.base.status import Status

from .pso import settled_at

__all__ = [
    "ABC",
    "ABCParams",
    "ABCResult",
    "fitness",
    "minimize",
    "selection_probabilities",
]

Array = NDArray[np.float64]
Objective = Callable[[Array], ArrayLike]

def fitness(f: ArrayLike) -> Array:
    """Eq. 12's fitness of objective values ``f (...)``: ``1/(1+f)`` if ``f >= 0``, else ``1+|f|``.

    Larger is better; ``+inf`` and NaN get fitness 0. Same shape as ``f``.
    """
    f = np.asarray(f, float)
    f = np.where(np.isnan(f), np.inf, f)
    with np.errstate(divide="ignore", over="ignore"):
        return np.where(f >= 0, 1.0 / (1.0 + np.abs(f)), 1.0 + np.abs(f))


def selection_probabilities(fit: ArrayLike) -> Array:
    """Eq. 12: ``p_i = fit_i / sum_j fit_j`` for non-negative weights ``fit (n,)``.

    The same rule sends onlooker bees to food sources and member UAVs to fires (with
    ``fit_i = F_contrl``, see :mod:`swarm.fires.allocation`). All-zero weights give the uniform
    distribution. Returns ``(n,)`` summing to 1.
    """
    w = np.asarray(fit, float).reshape(-1)
    if w.size == 0 or np.any(~np.isfinite(w)) or np.any(w < 0):
        raise InputError(f"abc.fit: need finite weights >= 0, got {w.tolist()[:6]}")
    s = w.sum()
    return np.full(w.size, 1.0 / w.size) if s <= 0 else w / s


@dataclass(frozen=True)
class ABCParams:
    """Colony settings (Karaboga & Basturk 2007 defaults).

    ``sources`` = SN food sources (= employed bees); ``onlookers`` onlooker bees per cycle
    (``None``: SN); ``iterations`` cycles; ``limit`` failed trials before a source is
    abandoned (``None``: ``SN * D``, resolved when the colony knows D).
    """

    sources: int = 25
    iterations: int = 200
    limit: int | None = None
    onlookers: int | None = None
    name: str = "karaboga"

    def __post_init__(self) -> None:
        if isinstance(self.sources, bool) or int(self.sources) < 2:
            raise InputError(f"abc.sources: need at least 2, got {self.sources}")
        if int(self.iterations) < 1:
            raise InputError(f"abc.iterations: need at least 1, got {self.iterations}")
        if self.limit is not None and int(self.limit) < 1:
            raise InputError(f"abc.limit: need at least 1, got {self.limit}")
        if self.onlookers is not None and int(self.onlookers) < 1:
            raise InputError(f"abc.onlookers: need at least 1, got {self.onlookers}")

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class ABCResult(SolverResult):
    """ABC outcome, shaped like :class:`swarm.optimisers.pso.PSOResult`: best ``x (D,)``, ``fun``,
    ``nfev``, best-per-cycle ``history (k,)``, ``converged_at`` (the cycle from which the
    best no longer changed), plus ``scouts``, the number of abandoned sources."""

    x: Array
    fun: float
    nfev: int
    history: Array
    converged_at: int
    scouts: int


@dataclass(eq=False)
class ABC:
    """The colony as an ask/tell optimiser (Eqs. 11-13).

    ``ask()`` returns the points the current phase needs evaluated, ``(B, D)``: the SN
    initial sources first, then per cycle the employed candidates ``(SN, D)``, the onlooker
    candidates ``(onlookers, D)`` and, when a source is abandoned, the scout's new source
    ``(1, D)``. ``tell(f)`` takes their values ``(B,)`` (NaN counts as +inf) and advances;
    ``k`` counts completed cycles and ``phase`` names the next batch. ``seed`` may be an int
    or a ``numpy.random.Generator``; the same seed gives bit-identical runs. ``x0``
    (``(D,)`` or ``(K, D)``) replaces the first K random sources.
    """

    lower: ArrayLike
    upper: ArrayLike
    params: ABCParams = field(default_factory=ABCParams)
    seed: int | np.random.Generator | None = None
    x0: ArrayLike | None = None

    def __post_init__(self) -> None:
        lo = np.asarray(self.lower, float).ravel()
        hi = np.asarray(self.upper, float).ravel()
        if lo.shape != hi.shape or not np.all(np.isfinite(lo)) or not np.all(np.isfinite(hi)):
            raise InputError("abc.bounds: lower and upper must be finite and of one shape")
        if lo.size == 0 or np.any(hi <= lo):
            raise InputError("abc.bounds: need lower < upper in every dimension")
        if self.params is None:
            self.params = ABCParams()
        self.lower, self.upper = lo, hi
        self.rng = np.random.default_rng(self.seed)
        sn, d = int(self.params.sources), lo.size
        self.limit = sn * d if self.params.limit is None else int(self.params.limit)
        self.n_onlookers = sn if self.params.onlookers is None else int(self.params.onlookers)
        self.x = self._random(sn)  # Eq. 13 for every source
        if self.x0 is not None:
            seeds = np.atleast_2d(np.asarray(self.x0, float))[:sn]
            if seeds.shape[1] != d:
                raise InputError(f"abc.x0: need rows of {d} numbers, got shape {seeds.shape}")
            self.x[: len(seeds)] = np.clip(seeds, lo, hi)
        self.f = np.full(sn, np.inf)
        self.trials = np.zeros(sn, dtype=np.int64)
        self.best_x = self.x[0].copy()
        self.best_f = math.inf
        self.phase = "init"
        self.k = 0
        self.nfev = 0
        self.scouts = 0
        self.history: list[float] = []
        self._pending: Array = self.x.copy()
        self._owner = np.arange(sn)

    # -- the colony -------------------------------------------------------------------------
    @property
    def dim(self) -> int:
        return int(self.lower.size)

    @property
    def sources(self) -> int:
        return int(self.x.shape[0])

    def _random(self, n: int) -> Array:
        """Eq. 13: ``x_min + r (x_max - x_min)``, r ~ U(0, 1); shape ``(n, D)``."""
        return self.lower + self.rng.random((n, self.dim)) * (self.upper - self.lower)

    def _neighbours(self, owner: NDArray[np.int64]) -> Array:
        """Eq. 11 for the sources ``owner (B,)``: one dimension moved by phi toward/away from
        a random other source; clipped to the box. Returns ``(B, D)``."""
        sn, b = self.sources, owner.size
        other = (owner + self.rng.integers(1, sn, size=b)) % sn  # k != i
        dim = self.rng.integers(0, self.dim, size=b)
        phi = self.rng.uniform(-1.0, 1.0, size=b)
        v = self.x[owner].copy()
        xi = v[np.arange(b), dim]
        v[np.arange(b), dim] = np.clip(
            xi + phi * (xi - self.x[other, dim]), self.lower[dim], self.upper[dim]
        )
        return v

    def probabilities(self) -> Array:
        """Eq. 12: onlookers' choice probabilities over the current sources, ``(SN,)``."""
        return selection_probabilities(fitness(self.f))

    # -- ask / tell -------------------------------------------------------------------------
    def ask(self) -> Array:
        """Points to evaluate next, ``(B, D)`` (a copy; changing it changes nothing)."""
        return self._pending.copy()

    def tell(self, f: ArrayLike) -> None:
        """Values ``(B,)`` of the last ``ask()``; then greedy selection and the next phase."""
        f = np.asarray(f, float).reshape(-1)
        x = self._pending
        if f.shape[0] != x.shape[0]:
            raise InputError(f"abc.tell: expected {x.shape[0]} values, got {f.shape[0]}")
        f = np.where(np.isnan(f), np.inf, f)
        self.nfev += f.size
        i = int(np.argmin(f))
        if f[i] < self.best_f:
            self.best_f = float(f[i])
            self.best_x = x[i].copy()
        if self.phase == "init":
            self.f = f.copy()
        elif self.phase in ("employed", "onlooker"):
            self._greedy(self._owner, x, f)
        else:  # scout (Eq. 13): the new source is taken whatever its value
            j = self._owner
            self.x[j] = x
            self.f[j] = f
            self.trials[j] = 0
        self._advance()

    def _greedy(self, owner: NDArray[np.int64], v: Array, fv: Array) -> None:
        """Greedy selection of Eq. 11 candidates ``v (B, D)`` for sources ``owner (B,)``."""
        order = np.lexsort((fv, owner))  # by source, best candidate first
        own = owner[order]
        first = np.ones(own.size, dtype=bool)
        first[1:] = own[1:] != own[:-1]
        best = order[first]  # each source's best candidate
        src = owner[best]
        tries = np.bincount(owner, minlength=self.sources)
        better = fv[best] < self.f[src]
        won = src[better]
        self.x[won] = v[best[better]]
        self.f[won] = fv[best[better]]
        self.trials += tries
        self.trials[won] = 0

    def _advance(self) -> None:
        sn = self.sources
        if self.phase in ("init", "scout") or (
            self.phase == "onlooker" and not self._abandon()
        ):
            if self.phase != "init":
                self._end_cycle()
            self.phase = "employed"
            self._owner = np.arange(sn)
        elif self.phase == "employed":
            self.phase = "onlooker"
            self._owner = self.rng.choice(sn, size=self.n_onlookers, p=self.probabilities())
        else:  # onlooker phase found an abandoned source
            self.phase = "scout"
            self._owner = np.array([int(np.argmax(self.trials))])
            self._pending = self._random(1)
            return
        self._pending = self._neighbours(self._owner)

    def _abandon(self) -> bool:
        return bool(self.trials.max() > self.limit)

    def _end_cycle(self) -> None:
        if self.phase == "scout":
            self.scouts += 1
        self.history.append(self.best_f)
        self.k += 1

    def result(self, t0: float | None = None, message: str | None = None,
               status: str | None = None) -> ABCResult:
        h = np.asarray(self.history, float)
        ok = math.isfinite(self.best_f)
        return ABCResult(
            success=ok,
            status=(status or Status.MAX_ITERATIONS) if ok else Status.NO_FINITE_VALUE,
            message=message
            or (
                f"{self.k} cycles of {self.sources} sources, {self.scouts} scouts"
                if ok
                else "no evaluated point had a finite objective value"
            ),
            iterations=self.k,
            time_s=0.0 if t0 is None else time.perf_counter() - t0,
            x=self.best_x.copy(),
            fun=self.best_f,
            nfev=self.nfev,
            history=h,
            converged_at=settled_at(h) if ok else 0,
            scouts=self.scouts,
        )


def minimize(
    f: Objective,
    lower: ArrayLike,
    upper: ArrayLike,
    params: ABCParams | None = None,
    seed: int | np.random.Generator | None = None,
    x0: ArrayLike | None = None,
    callback: Callable[[ABC], Any] | None = None,
    max_nfev: int | None = None,
) -> ABCResult:
    """Minimise the vectorised ``f(X (B, D)) -> (B,)`` over the box (Eqs. 11-13).

    Runs ``params.iterations`` cycles, or fewer: ``callback(abc)`` runs after every cycle
    and returning True stops the run; ``max_nfev`` stops it once that many points have been
    evaluated (checked after every batch, so the last batch may overshoot it by less than
    one batch; ``history`` holds completed cycles only, ``fun`` the best of all). Never
    raises for a bad objective value: NaN counts as +inf and a run without any finite value
    has ``success=False``.
    """
    t0 = time.perf_counter()
    abc = ABC(lower, upper, params or ABCParams(), seed, x0)
    if max_nfev is not None and int(max_nfev) < 1:
        raise InputError(f"abc.max_nfev: need at least 1, got {max_nfev}")
    stopped, status = None, None
    while abc.k < abc.params.iterations:
        k = abc.k
        abc.tell(f(abc.ask()))
        if max_nfev is not None and abc.nfev >= max_nfev:
            stopped, status = f"evaluation budget of {max_nfev} reached", Status.MAX_NFEV
            break
        if abc.k > k and callback is not None and callback(abc):
            stopped, status = f"stopped by callback after {abc.k} cycles", Status.CALLBACK
            break
    return abc.result(t0, stopped, status)

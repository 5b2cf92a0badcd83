"""Allocating UAVs to fires (Eq. 12 over Eq. 16's F_contrl), cross-checked by integer programmes.

The paper sends member UAVs (onlooker bees) to fire i with the probability of Eq. 12,
``p_i = F_i / sum_j F_j`` (F = F_contrl of Eq. 16). Four readings of that rule live here:

* :func:`proportional` - the deterministic reading: quotas ``q_i = N p_i`` rounded by
  Hamilton's largest-remainder method (each fire gets ``floor(q_i)``, the UAVs left over go
  to the largest fractional parts), extended to a minimum per fire;
* :func:`milp` - the same allocation as an exact integer programme on HiGHS (highspy):
  integers ``n_i >= m``, ``sum n_i = N``, minimise ``sum |n_i - q_i|``. Hamilton's method is
  an exact minimiser of that objective, so the two agree on every instance up to ties;
* :func:`simulate_following` - the stochastic reading: every member UAV picks fire i with
  probability ``p_i`` (a multinomial draw), whose mean converges to the quotas;
* :func:`assign` - an extended allocation the proportional rule cannot do: which UAV goes
  where (binary ``x_uf``), with travel costs, an endurance limit, a minimum per fire and the
  proportional counts as a soft goal.

:func:`fire_table` joins assessment and allocation into the rows of the paper's Table 3 with
both UAV counts (the ``fireswarm assess`` table and ``mission.json``'s ``fires`` list).

Tie rule (proportional). Leftover UAVs go to the largest remainders ``q_i - floor(q_i)``;
exactly equal remainders go to the larger F, then to the fire listed first. ``tied`` is set
when the instance has more than one allocation of minimal ``sum |n_i - q_i|`` (remainders
within 1e-9 at the cut, or the degenerate minimum-binding case below); there, and only
there, the MILP may legitimately return another optimum.

Minimum per fire. Every fire first gets ``m``; then the rule keeps minimising
``sum |n_i - q_i|`` (the MILP's objective, so the cross-check stays exact): each fire is
filled up to ``max(m, floor(q_i))`` and the rest goes by largest remainder among the fires
still below their quota. If the minimum absorbs more UAVs than that filling leaves (many
small fires), every allocation with ``m <= n_i <= max(m, floor(q_i))`` is optimal; the rule
then shares the ``N - k m`` UAVs above the minimum in proportion to the whole units
``floor(q_i) - m`` of each fire, by largest remainder again.

Bad input (empty, NaN/inf, negative or all-zero F, ``n_uavs < 1``, an unknown solver) raises
:class:`AllocationError`, a ``ValueError`` naming the argument and value. An infeasible
instance (``n_uavs < fires x min_per_fire``) is a result with ``success=False``, status
``"infeasible"`` and empty ``counts``. A successful allocation always sums to ``n_uavs``.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt.base.defaults import N_UAVS
from trajopt.base.errors import InputError
from trajopt.base.result import SolverResult

from ..optimisers.abc import selection_probabilities
from ..scenarios.scenario import Scenario
from .fire import FireAssessment, assess_all

__all__ = [
    "Allocation",
    "AllocationError",
    "Assignment",
    "FireTable",
    "Following",
    "assign",
    "fire_table",
    "milp",
    "proportional",
    "quotas",
    "simulate_following",
    "travel_costs",
]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]

#: Remainders closer than this at the rounding cut count as a tie.
TIE_TOL = 1e-9


class AllocationError(InputError):
    """Bad input to an allocation; the one-line message names the argument and the value."""


# --------------------------------------------------------------------------------------------
# input checks


def _control(control: ArrayLike | Sequence[FireAssessment]) -> Array:
    """F_contrl values ``(k,)`` from numbers or :class:`FireAssessment` s, checked."""
    if isinstance(control, (str, bytes)):
        raise AllocationError(f"control: need numbers, got {control!r}")
    items = control if isinstance(control, np.ndarray) else list(control)
    if isinstance(items, list) and items and all(hasattr(c, "control") for c in items):
        items = [c.control for c in items]
    try:
        f = np.asarray(items, dtype=float)
    except (TypeError, ValueError):
        raise AllocationError(f"control: need a 1-D list of numbers, got {control!r}") from None
    if f.ndim != 1:
        raise AllocationError(f"control: need a 1-D list of numbers, got shape {f.shape}")
    if f.size == 0:
        raise AllocationError("control: needs at least one fire, got []")
    bad = np.nonzero(~np.isfinite(f))[0]
    if bad.size:
        raise AllocationError(f"control: values must be finite, got {f[bad[0]]} at index "
                              f"{int(bad[0])}")
    neg = np.nonzero(f < 0)[0]
    if neg.size:
        raise AllocationError(f"control: values must be >= 0, got {f[neg[0]]} at index "
                              f"{int(neg[0])}")
    if not np.any(f > 0):
        raise AllocationError(f"control: at least one value must be positive, got all zeros "
                              f"({f.size} fires)")
    return f


def _int(v: Any, name: str, lo: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or int(v) < lo:
        raise AllocationError(f"{name}: must be an integer >= {lo}, got {v!r}")
    return int(v)


def quotas(control: ArrayLike | Sequence[FireAssessment], n_uavs: int) -> tuple[Array, Array]:
    """Eq. 12 and the quotas: ``(p, q)``, ``p_i = F_i / sum F`` and ``q_i = N p_i``, each (k,)."""
    f = _control(control)
    n = _int(n_uavs, "n_uavs", 1)
    p = selection_probabilities(f)
    return p, n * p


# --------------------------------------------------------------------------------------------
# results


@dataclass(frozen=True)
class Allocation(SolverResult):
    """How many UAVs go to each fire: ``counts (k,)`` ints summing to ``n_uavs`` (empty when
    ``success`` is False), ``quotas`` ``q = N p (k,)``, ``probabilities`` p of Eq. 12,
    ``method`` (``"proportional"`` or ``"milp"``), ``objective`` ``sum |n_i - q_i|`` and
    ``tied`` (the instance has several optimal allocations; see the module text)."""

    counts: tuple[int, ...]
    quotas: tuple[float, ...]
    probabilities: tuple[float, ...]
    method: str
    n_uavs: int
    min_per_fire: int
    objective: float
    tied: bool


    def check(self) -> Allocation:
        """``self`` if successful, else raise :class:`AllocationError` with the message."""
        if not self.success:
            raise AllocationError(f"{self.method}: {self.message}")
        return self


def _failure(method: str, status: str, message: str, p: Array, q: Array, n: int, m: int,
             t0: float, iterations: int = 0) -> Allocation:
    log.info("%s allocation failed (%s): %s", method, status, message)
    return Allocation(False, status, message, iterations, time.perf_counter() - t0, (),
                      tuple(q.tolist()), tuple(p.tolist()), method, n, m, math.nan, False)


def _infeasible_message(k: int, n: int, m: int) -> str:
    return (f"infeasible: n_uavs={n} is fewer than {k} fires x min_per_fire={m} = {k * m}")


# --------------------------------------------------------------------------------------------
# Hamilton's largest remainder, with a minimum per fire


def _largest_remainder(q: Array, seats: int, f: Array, eligible: NDArray[np.bool_]
                       ) -> tuple[NDArray[np.int64], bool]:
    """Pick ``seats`` of the eligible fires by largest fractional part of ``q``.

    Order: larger remainder, then larger ``f``, then lower index. Returns the 0/1 picks
    ``(k,)`` and whether the cut fell within :data:`TIE_TOL` of an unpicked remainder.
    """
    k = q.size
    picks = np.zeros(k, dtype=np.int64)
    if seats <= 0:
        return picks, False
    r = q - np.floor(q)
    idx = np.nonzero(eligible)[0]
    order = idx[np.lexsort((idx, -f[idx], -r[idx]))]
    if seats > order.size:  # only through rounding noise: give the rest by larger quota
        extra = np.argsort(-q, kind="stable")
        order = np.concatenate([order, np.resize(extra, seats - order.size)])
    np.add.at(picks, order[:seats], 1)
    tied = seats < order.size and r[order[seats - 1]] - r[order[seats]] <= TIE_TOL
    return picks, bool(tied)


def _hamilton(q: Array, n: int, m: int, f: Array) -> tuple[NDArray[np.int64], bool]:
    """The L1-closest integer allocation ``n_i >= m`` summing to ``n`` (module text)."""
    fl = np.floor(q).astype(np.int64)
    base = np.maximum(m, fl)
    left = n - int(base.sum())
    if left >= 0:
        eligible = (fl >= m) & (q - fl > 0)
        picks, tied = _largest_remainder(q, left, f, eligible)
        return base + picks, tied
    # The minimum binds hard: all allocations m <= n_i <= max(m, floor q_i) are optimal.
    d = np.maximum(fl - m, 0)
    seats = n - m * q.size
    q2 = seats * d / d.sum()
    fl2 = np.floor(q2).astype(np.int64)
    picks, _ = _largest_remainder(q2, seats - int(fl2.sum()), f, (d > 0) & (q2 - fl2 > 0))
    counts = m + fl2 + picks
    tied = seats > 0 and int(np.count_nonzero(d)) >= 2
    return counts, tied


def proportional(
    control: ArrayLike | Sequence[FireAssessment], n_uavs: int, min_per_fire: int = 0
) -> Allocation:
    """Eq. 12 made deterministic: Hamilton's largest remainder on ``q_i = N F_i / sum F``.

    ``control``: F_contrl per fire ``(k,)`` (numbers or :class:`FireAssessment` s). Tie rule
    and minimum per fire as in the module text. Returns an :class:`Allocation`; infeasible
    ``min_per_fire`` gives ``success=False``.
    """
    t0 = time.perf_counter()
    f = _control(control)
    n = _int(n_uavs, "n_uavs", 1)
    m = _int(min_per_fire, "min_per_fire", 0)
    p, q = quotas(f, n)
    if n < m * f.size:
        return _failure("proportional", "infeasible", _infeasible_message(f.size, n, m),
                        p, q, n, m, t0)
    counts, tied = _hamilton(q, n, m, f)
    obj = float(np.abs(counts - q).sum())
    msg = f"{n} UAVs over {f.size} fires by largest remainder" + (" (a tie was broken)"
                                                                   if tied else "")
    return Allocation(True, "optimal", msg, 0, time.perf_counter() - t0,
                      tuple(int(c) for c in counts), tuple(q.tolist()), tuple(p.tolist()),
                      "proportional", n, m, obj, tied)


# --------------------------------------------------------------------------------------------
# the integer programme (HiGHS directly; cvxpy for the other solvers)

_HIGHS_QUIET = False
_CACHE_LOCK = threading.Lock()


def _quiet_highs() -> None:
    """highspy prints a copyright banner on stdout the first time a solver is made; the
    library never prints, so make that first instance with stdout pointed at /dev/null."""
    global _HIGHS_QUIET
    if _HIGHS_QUIET:
        return
    _HIGHS_QUIET = True
    try:
        import highspy
    except ImportError:  # pragma: no cover - highspy is a dependency
        return
    with contextlib.suppress(OSError, ValueError):
        sys.stdout.flush()
        fd = os.dup(1)
        try:
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 1)
                highspy.Highs()
        finally:
            os.dup2(fd, 1)
            os.close(fd)


def _highs_counts(q: Array, n: int, m: int, tight: bool, time_limit: float | None
                  ) -> tuple[str, Array | None, int]:
    """The counts MILP of :class:`_CountsMILP` posed to HiGHS directly (highspy), without
    cvxpy's import and canonicalisation: columns ``n (k,)`` integer in ``[m, inf)`` and
    ``t (k,)``; rows ``sum n = N``, ``t - n >= -q``, ``t + n >= q`` and, when ``tight``, the
    chord ``t - (1 - 2 r) n >= r - (1 - 2 r) floor q``. Returns ``(status, n, iterations)``
    in cvxpy's status words."""
    import highspy

    k = q.size
    fl = np.floor(q)
    r = q - fl
    a = 1.0 - 2.0 * r
    rows = [(np.ones(k), np.zeros(k), float(n), float(n)),  # sum n = N
            (-np.ones(k), np.ones(k), -q, np.inf),          # t - n >= -q
            (np.ones(k), np.ones(k), q, np.inf)]            # t + n >= q
    if tight:
        rows.append((-a, np.ones(k), r - a * fl, np.inf))
    # column-wise: column j < k is n_j, column k + j is t_j; row 0 is the sum, row 1 + i*k + j
    # the i-th family's row of fire j
    idx, val, start = [], [], [0]
    nfam = len(rows) - 1
    for j in range(k):  # n_j
        idx.append(0)
        val.append(1.0)
        for i in range(nfam):
            idx.append(1 + i * k + j)
            val.append(float(rows[1 + i][0][j]))
        start.append(len(idx))
    for j in range(k):  # t_j
        for i in range(nfam):
            idx.append(1 + i * k + j)
            val.append(1.0)
        start.append(len(idx))
    lp = highspy.HighsLp()
    lp.num_col_ = 2 * k
    lp.num_row_ = 1 + nfam * k
    lp.col_cost_ = np.r_[np.zeros(k), np.ones(k)]
    lp.col_lower_ = np.r_[np.full(k, float(m)), np.full(k, -np.inf)]
    lp.col_upper_ = np.full(2 * k, np.inf)
    lp.row_lower_ = np.concatenate([[float(n)], *[np.broadcast_to(rw[2], k) for rw in rows[1:]]])
    lp.row_upper_ = np.concatenate([[float(n)], *[np.broadcast_to(rw[3], k) for rw in rows[1:]]])
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = np.asarray(start, np.int32)
    lp.a_matrix_.index_ = np.asarray(idx, np.int32)
    lp.a_matrix_.value_ = np.asarray(val, float)
    lp.a_matrix_.num_col_ = 2 * k
    lp.a_matrix_.num_row_ = 1 + nfam * k
    lp.integrality_ = [highspy.HighsVarType.kInteger] * k + [highspy.HighsVarType.kContinuous] * k
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("mip_rel_gap", 0.0)
    h.setOptionValue("mip_abs_gap", 1e-9)
    h.setOptionValue("threads", 1)
    if time_limit is not None:
        h.setOptionValue("time_limit", float(time_limit))
    h.passModel(lp)
    h.run()
    ms = h.getModelStatus()
    info = h.getInfo()
    iters = int(max(getattr(info, "simplex_iteration_count", 0), 0))
    S = highspy.HighsModelStatus
    if ms == S.kOptimal:
        return "optimal", np.asarray(h.getSolution().col_value[:k], float), iters
    if ms == S.kInfeasible:
        return "infeasible", None, iters
    if ms == S.kUnboundedOrInfeasible:
        return "infeasible_or_unbounded", None, iters
    return h.modelStatusToString(ms).lower().replace(" ", "_"), None, iters


def _highs_assign(cost: Array, a_uav: Any, a_fire: Any, m: int, tgt: Array, lam: float,
                  time_limit: float | None) -> tuple[str, Array | None, int]:
    """:func:`assign`'s MILP posed to HiGHS directly (:func:`scipy.optimize.milp`), without
    cvxpy's import and canonicalisation: columns ``x`` (one binary per allowed pair, costs
    ``cost``) and ``d (F,)`` (cost ``lam``); rows ``a_uav x = 1``, ``a_fire x >= m``,
    ``d - a_fire x >= -tgt``, ``d + a_fire x >= tgt``. Returns ``(status, x, branch-and-bound
    nodes)`` in cvxpy's status words."""
    import scipy.sparse as sp
    from scipy.optimize import Bounds, LinearConstraint, milp

    npairs, f_n, n_u = cost.size, a_fire.shape[0], a_uav.shape[0]
    eye, zu = sp.identity(f_n, format="csr"), sp.csr_matrix((n_u, f_n))
    a = sp.vstack([sp.hstack([a_uav, zu]), sp.hstack([a_fire, sp.csr_matrix((f_n, f_n))]),
                   sp.hstack([-a_fire, eye]), sp.hstack([a_fire, eye])], format="csr")
    t = np.asarray(tgt, float)
    lo = np.r_[np.ones(n_u), np.full(f_n, float(m)), -t, t]
    hi = np.r_[np.ones(n_u), np.full(3 * f_n, np.inf)]
    opts: dict[str, Any] = {"mip_rel_gap": 1e-9, "disp": False}
    if time_limit is not None:
        opts["time_limit"] = float(time_limit)
    res = milp(np.r_[np.asarray(cost, float), np.full(f_n, float(lam))],
               constraints=LinearConstraint(a, lo, hi),
               integrality=np.r_[np.ones(npairs), np.zeros(f_n)],
               bounds=Bounds(np.r_[np.zeros(npairs), np.full(f_n, -np.inf)],
                             np.r_[np.ones(npairs), np.full(f_n, np.inf)]), options=opts)
    nodes = int(getattr(res, "mip_node_count", 0) or 0)
    if res.status == 0 and res.x is not None:
        return "optimal", np.asarray(res.x[:npairs], float), nodes
    if res.status == 2:
        return "infeasible", None, nodes
    return {1: "user_limit", 3: "unbounded"}.get(int(res.status), "solver_error"), None, nodes


def _mi_solver(solver: Any) -> str:
    if isinstance(solver, str) and solver.upper() == "HIGHS":
        return "HIGHS"  # posed to highspy directly (a core dependency): no cvxpy needed
    import cvxpy as cp
    from cvxpy.reductions.solvers.defines import INSTALLED_MI_SOLVERS

    if not isinstance(solver, str) or solver.upper() not in INSTALLED_MI_SOLVERS:
        raise AllocationError(
            f"solver: {solver!r} is not an installed mixed-integer solver of cvxpy "
            f"(installed: {', '.join(INSTALLED_MI_SOLVERS)}; cvxpy {cp.__version__})"
        )
    return solver.upper()


@dataclass(eq=False)
class _CountsMILP:
    """The counts MILP for ``k`` fires, built once with cvxpy parameters (DPP), re-solved.

    Variables ``n (k,)`` integer and ``t (k,)``; ``t_i >= |n_i - q_i|`` and, when
    ``tight``, the chord ``t_i >= r_i + (1 - 2 r_i)(n_i - floor q_i)`` through the integer
    points around ``q_i``. The chord is valid for every integer ``n_i`` (``|n - q|`` is
    convex), so it changes no integer solution; it makes the LP relaxation the convex hull
    of the integer epigraph, so HiGHS closes the gap at the root (measured: 15x faster with
    1,000 fires and 10,000 UAVs).
    """

    k: int
    tight: bool

    def __post_init__(self) -> None:
        import cvxpy as cp

        k = self.k
        self.q = cp.Parameter(k, name="q")
        self.a = cp.Parameter(k, name="slope")
        self.b = cp.Parameter(k, name="offset")
        self.N = cp.Parameter(nonneg=True, name="N")
        self.m = cp.Parameter(nonneg=True, name="m")
        self.n = cp.Variable(k, integer=True, name="n")
        self.t = cp.Variable(k, name="t")
        cons = [
            self.n >= self.m,  # minimum per fire
            cp.sum(self.n) == self.N,  # every UAV goes somewhere
            self.t >= self.n - self.q,  # t >= |n - q|
            self.t >= self.q - self.n,
        ]
        if self.tight:
            cons.append(self.t >= self.b + cp.multiply(self.a, self.n))
        self.problem = cp.Problem(cp.Minimize(cp.sum(self.t)), cons)
        self.lock = threading.Lock()

    def solve(self, q: Array, n: int, m: int, solver: str, options: dict[str, Any]) -> Any:
        fl = np.floor(q)
        r = q - fl
        with self.lock:
            self.q.value = q
            self.a.value = 1.0 - 2.0 * r
            self.b.value = r - (1.0 - 2.0 * r) * fl
            self.N.value = float(n)
            self.m.value = float(m)
            self.problem.solve(solver=solver, **options)
            val = None if self.n.value is None else np.array(self.n.value, float)
            stats = self.problem.solver_stats
            return self.problem.status, val, stats


_MILPS: dict[tuple[int, bool], _CountsMILP] = {}
_MAX_CACHED = 64


def _counts_milp(k: int, tight: bool) -> _CountsMILP:
    with _CACHE_LOCK:
        prob = _MILPS.get((k, tight))
        if prob is None:
            if len(_MILPS) >= _MAX_CACHED:
                _MILPS.pop(next(iter(_MILPS)))
            prob = _MILPS[(k, tight)] = _CountsMILP(k, tight)
        return prob


def milp(
    control: ArrayLike | Sequence[FireAssessment],
    n_uavs: int,
    min_per_fire: int = 0,
    solver: str = "HIGHS",
    *,
    tight: bool = True,
    time_limit: float | None = None,
) -> Allocation:
    """The allocation as an exact integer programme (HiGHS by default, else cvxpy)::

        minimise  sum_i |n_i - q_i|      q_i = N F_i / sum F   (Eq. 12 quotas)
        s.t.      sum_i n_i = N,  n_i >= min_per_fire,  n_i integer

    linearised with ``t_i >= +-(n_i - q_i)`` (HiGHS takes no MIQP); ``tight`` adds the valid
    chord cut of :class:`_CountsMILP`. ``solver="HIGHS"`` poses it to highspy directly
    (:func:`_highs_counts`: no cvxpy import, ~0.5 s less at start-up); any other
    mixed-integer solver cvxpy knows gets the cvxpy problem, built once per fire count and
    re-solved with new parameters. ``iterations`` is the solver's simplex iteration count.
    An infeasible instance, a solver error or limit, or a returned point that is not an
    integral allocation summing to N is a result with ``success=False``, never an answer.
    ``tied`` is the instance's tie flag (as in :func:`proportional`): only then may the two
    differ, and always with equal ``objective``.
    """
    t0 = time.perf_counter()
    f = _control(control)
    n = _int(n_uavs, "n_uavs", 1)
    m = _int(min_per_fire, "min_per_fire", 0)
    name = _mi_solver(solver)
    if time_limit is not None and not (math.isfinite(time_limit) and time_limit > 0):
        raise AllocationError(f"time_limit: must be a finite number > 0, got {time_limit!r}")
    p, q = quotas(f, n)
    options: dict[str, Any] = {}
    if name == "HIGHS":
        _quiet_highs()
        options = {"mip_rel_gap": 0.0, "mip_abs_gap": 1e-9}
        if time_limit is not None:
            options["time_limit"] = float(time_limit)
    elif name == "SCIPY":
        # scipy.optimize.milp stops at a relative gap of 1e-4 by default, which leaves a
        # near-tie (F = 689615 vs 689616) on the wrong side: ask it for the optimum too
        options = {"scipy_options": {"mip_rel_gap": 0.0}}
        if time_limit is not None:
            options["scipy_options"]["time_limit"] = float(time_limit)
    elif time_limit is not None:
        options = {"scipy_options": {"time_limit": float(time_limit)}}
    if name == "HIGHS":
        status, val, iters = _highs_counts(q, n, m, bool(tight), time_limit)
    else:
        import cvxpy as cp

        try:
            status, val, stats = _counts_milp(f.size, bool(tight)).solve(q, n, m, name, options)
        except cp.SolverError as e:
            return _failure("milp", "solver_error", f"{name}: {e}".splitlines()[0], p, q, n, m,
                            t0)
        iters = int(getattr(stats, "num_iters", 0) or 0)
    if status in ("infeasible", "infeasible_inaccurate"):
        msg = (_infeasible_message(f.size, n, m) if n < m * f.size
               else f"infeasible: {name} found no allocation")
        return _failure("milp", "infeasible", f"{msg} ({name})", p, q, n, m, t0, iters)
    if status not in ("optimal",) or val is None:
        return _failure("milp", str(status), f"{name} stopped with status {status!r}",
                        p, q, n, m, t0, iters)
    counts = np.rint(val).astype(np.int64)
    if (np.max(np.abs(val - counts)) > 1e-6 or int(counts.sum()) != n
            or np.any(counts < m)):
        return _failure("milp", "inconsistent",
                        f"{name} returned a point that is not an integral allocation of {n} "
                        f"(sum {val.sum():.6g})", p, q, n, m, t0, iters)
    _, tied = _hamilton(q, n, m, f)
    obj = float(np.abs(counts - q).sum())
    return Allocation(True, "optimal", f"{name} optimal: {n} UAVs over {f.size} fires", iters,
                      time.perf_counter() - t0, tuple(int(c) for c in counts),
                      tuple(q.tolist()), tuple(p.tolist()), "milp", n, m, obj, tied)


# --------------------------------------------------------------------------------------------
# the stochastic reading of Eq. 12


@dataclass(frozen=True)
class Following:
    """``trials`` independent draws of the ABC rule: each of ``n_uavs`` member UAVs follows
    fire i with probability ``p_i`` (Eq. 12). ``counts (trials, k)`` per draw; ``mean`` and
    ``std`` ``(k,)`` over draws; ``quotas`` ``N p``; ``standard_error`` of the mean,
    ``sqrt(N p (1 - p) / trials)``; ``max_z`` the largest ``|mean - q| / standard_error``;
    ``hamilton_rate`` the share of draws equal to the :func:`proportional` counts;
    ``mean_deviation`` the mean ``sum |counts - q|`` of a draw, against Hamilton's
    ``hamilton_deviation`` (the least possible)."""

    n_uavs: int
    trials: int
    probabilities: Array
    quotas: Array
    mean: Array
    std: Array
    standard_error: Array
    max_z: float
    hamilton_rate: float
    mean_deviation: float
    hamilton_deviation: float
    counts: NDArray[np.int64] = field(repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {
            "n_uavs": self.n_uavs,
            "trials": self.trials,
            "probabilities": self.probabilities.tolist(),
            "quotas": self.quotas.tolist(),
            "mean": self.mean.tolist(),
            "std": self.std.tolist(),
            "standard_error": self.standard_error.tolist(),
            "max_z": self.max_z,
            "hamilton_rate": self.hamilton_rate,
            "mean_deviation": self.mean_deviation,
            "hamilton_deviation": self.hamilton_deviation,
        }


def simulate_following(
    control: ArrayLike | Sequence[FireAssessment],
    n_uavs: int,
    trials: int = 10_000,
    seed: int | np.random.Generator | None = None,
) -> Following:
    """Eq. 12 as the paper's onlookers use it: every UAV draws its fire independently.

    The counts of one draw are multinomial(N, p); over ``trials`` draws their mean tends to
    the quotas ``N p`` (law of large numbers) with standard error ``sqrt(N p (1-p)/trials)``.
    A single draw need not sum to the proportional counts fire by fire (it always sums to
    N): ``hamilton_rate`` and ``mean_deviation`` say how far it strays.
    """
    f = _control(control)
    n = _int(n_uavs, "n_uavs", 1)
    t = _int(trials, "trials", 1)
    p, q = quotas(f, n)
    rng = np.random.default_rng(seed)
    counts = rng.multinomial(n, p, size=t)
    mean = counts.mean(axis=0)
    se = np.sqrt(n * p * (1.0 - p) / t)
    z = np.where(se > 0, np.abs(mean - q) / np.where(se > 0, se, 1.0), 0.0)
    ham = np.asarray(proportional(f, n).counts)
    return Following(
        n, t, p, q, mean, counts.std(axis=0), se, float(z.max()),
        float(np.mean(np.all(counts == ham, axis=1))),
        float(np.abs(counts - q).sum(axis=1).mean()), float(np.abs(ham - q).sum()), counts,
    )


# --------------------------------------------------------------------------------------------
# per-UAV assignment


def travel_costs(
    uav_positions: ArrayLike, fire_positions: ArrayLike, lengths: ArrayLike | None = None
) -> Array:
    """Travel cost of each UAV to each fire, ``(U, F)``.

    Straight-line 3-D distance from ``uav_positions (U, 3)`` to ``fire_positions (F, 3)``;
    where ``lengths (U, F)`` (e.g. planned path lengths, Eq. 4) is finite it replaces the
    distance. A straight line is a lower bound on any flyable path over terrain.
    """
    u = np.asarray(uav_positions, float)
    v = np.asarray(fire_positions, float)
    if u.ndim != 2 or u.shape[1] != 3 or not np.all(np.isfinite(u)):
        raise AllocationError(f"uav_positions: need finite (U, 3) points, got shape {u.shape}")
    if v.ndim != 2 or v.shape[1] != 3 or not np.all(np.isfinite(v)):
        raise AllocationError(f"fire_positions: need finite (F, 3) points, got shape {v.shape}")
    c = np.linalg.norm(u[:, None, :] - v[None, :, :], axis=-1)
    if lengths is not None:
        ln = np.asarray(lengths, float)
        if ln.shape != c.shape:
            raise AllocationError(f"lengths: need shape {c.shape}, got {ln.shape}")
        c = np.where(np.isfinite(ln), ln, c)
    return c


@dataclass(frozen=True)
class Assignment(SolverResult):
    """Which UAV flies to which fire: ``fire_of (U,)`` fire index per UAV (-1: idle, no fire
    in reach); ``counts (F,)``; ``targets (F,)`` the proportional counts aimed at; ``travel``
    the total cost; ``deviation`` ``sum |counts - targets|``; ``weight`` the price of one UAV
    of deviation in cost units; ``objective`` ``travel + weight * deviation``; ``reachable
    (F,)`` how many UAVs can reach each fire; ``notes`` where and why the counts differ from
    the targets."""

    fire_of: tuple[int, ...]
    counts: tuple[int, ...]
    targets: tuple[int, ...]
    travel: float
    deviation: int
    weight: float
    objective: float
    reachable: tuple[int, ...]
    notes: tuple[str, ...]
    method: str = "assignment"



def assign(
    costs: ArrayLike,
    control: ArrayLike | Sequence[FireAssessment],
    *,
    endurance: float | ArrayLike = math.inf,
    min_per_fire: int = 0,
    weight: float | None = None,
    solver: str = "HIGHS",
    time_limit: float | None = None,
) -> Assignment:
    """Per-UAV assignment (binary ``x_uf``) with travel costs, endurance and the Eq. 12 goal.

    Model, for UAVs u = 1..U and fires f = 1..F, with ``c_uf = costs[u, f]`` (``(U, F)``;
    the planned path length where available, see :func:`travel_costs`) and endurance
    ``e_u`` (a scalar or ``(U,)``, in cost units)::

        minimise   sum_uf c_uf x_uf  +  weight * sum_f d_f
        s.t.       sum_f x_uf = 1              every UAV that can reach some fire flies
                   x_uf = 0  if c_uf > e_u     (or c_uf not finite): endurance
                   n_f = sum_u x_uf >= m       minimum per fire (hard)
                   d_f >= |n_f - t_f|          the proportional target, a soft goal
                   x_uf in {0, 1}

    The targets ``t = proportional(control, U', m)`` are the Hamilton counts for the U'
    UAVs that can reach at least one fire (the others stay idle). ``weight`` prices one UAV
    of deviation in cost units; the default, the spread ``max c - min c`` of the usable
    costs (1 if they are all equal), exceeds half of any travel saving one UAV can make, so
    the counts then equal the targets whenever the endurance allows it and the solver
    picks the cheapest UAVs for them; a smaller weight lets travel win. The answer differs
    from :func:`proportional` where endurance leaves a fire fewer reachable UAVs than its
    target (their share moves to the fires they can reach), or where a user weight makes
    a closer fire worth more than the goal; ``notes`` say which, per fire.

    Infeasible (a fire reachable by fewer than ``min_per_fire`` UAVs, too few UAVs in
    reach) -> ``success=False`` and the reason; bad input -> :class:`AllocationError`.
    """
    import scipy.sparse as sp

    t0 = time.perf_counter()
    c = np.asarray(costs, float)
    f = _control(control)
    if c.ndim != 2 or c.shape[1] != f.size or c.shape[0] < 1:
        raise AllocationError(f"costs: need shape (U, {f.size}) for {f.size} fires, got "
                              f"{c.shape}")
    if np.any(np.isnan(c)) or np.any(c < 0):
        raise AllocationError("costs: values must be >= 0 (inf for unreachable), got NaN or "
                              "a negative value")
    u_n, f_n = c.shape
    e = np.broadcast_to(np.asarray(endurance, float), (u_n,)) if np.ndim(endurance) == 0 \
        else np.asarray(endurance, float)
    if e.shape != (u_n,) or np.any(np.isnan(e)) or np.any(e < 0):
        raise AllocationError(f"endurance: need a number >= 0 or {u_n} of them, got "
                              f"{np.asarray(endurance).tolist()!r:.60}")
    m = _int(min_per_fire, "min_per_fire", 0)
    name = _mi_solver(solver)
    if weight is not None and not (math.isfinite(weight) and weight >= 0):
        raise AllocationError(f"weight: must be a finite number >= 0, got {weight!r}")

    ok = np.isfinite(c) & (c <= e[:, None])
    reach = ok.sum(axis=0)
    active = np.nonzero(ok.any(axis=1))[0]
    idle = np.setdiff1d(np.arange(u_n), active)

    def fail(status: str, msg: str) -> Assignment:
        log.info("assignment failed (%s): %s", status, msg)
        return Assignment(False, status, msg, 0, time.perf_counter() - t0, (), (), (),
                          math.nan, 0, math.nan, math.nan, tuple(int(r) for r in reach), ())

    if active.size == 0:
        return fail("infeasible", "infeasible: no UAV can reach any fire within its endurance")
    short = np.nonzero(reach < m)[0]
    if short.size:
        j = int(short[0])
        return fail("infeasible", f"infeasible: fire {j} is within reach of {int(reach[j])} "
                                  f"UAVs, fewer than min_per_fire={m}")
    target = proportional(f, int(active.size), m)
    if not target.success:
        return fail("infeasible", f"infeasible: {target.message} (UAVs in reach)")
    tgt = np.asarray(target.counts)
    usable = c[ok]
    span = float(usable.max() - usable.min())
    lam = float(weight) if weight is not None else (span if span > 0 else 1.0)

    pu, pf = np.nonzero(ok)  # one binary per allowed (UAV, fire) pair
    npairs = pu.size
    rows = np.searchsorted(active, pu)
    a_uav = sp.csr_matrix((np.ones(npairs), (rows, np.arange(npairs))),
                          shape=(active.size, npairs))
    a_fire = sp.csr_matrix((np.ones(npairs), (pf, np.arange(npairs))), shape=(f_n, npairs))
    if name == "HIGHS":  # posed to HiGHS directly (scipy.optimize.milp): no cvxpy needed
        status, xval, iters = _highs_assign(c[pu, pf], a_uav, a_fire, m, tgt, lam, time_limit)
    else:
        import cvxpy as cp

        x = cp.Variable(npairs, boolean=True)
        d = cp.Variable(f_n)
        nf = a_fire @ x
        prob = cp.Problem(
            cp.Minimize(c[pu, pf] @ x + lam * cp.sum(d)),
            [a_uav @ x == 1, nf >= m, d >= nf - tgt, d >= tgt - nf],
        )
        try:
            prob.solve(solver=name)
        except cp.SolverError as err:
            return fail("solver_error", f"{name}: {err}".splitlines()[0])
        iters = int(getattr(prob.solver_stats, "num_iters", 0) or 0)
        status, xval = str(prob.status), x.value
    if status in ("infeasible", "infeasible_inaccurate"):
        return fail("infeasible", f"infeasible: {name} found no assignment meeting "
                                  f"min_per_fire={m} within the endurance")
    if status != "optimal" or xval is None:
        return fail(status, f"{name} stopped with status {status!r}")
    xval = np.asarray(xval, float)
    xv = np.rint(xval).astype(np.int64)
    if np.max(np.abs(xval - xv)) > 1e-6 or np.any(a_uav @ xv != 1):
        return fail("inconsistent", f"{name} returned a point that is not an assignment")
    fire_of = np.full(u_n, -1, dtype=np.int64)
    fire_of[pu[xv == 1]] = pf[xv == 1]
    counts = np.bincount(fire_of[fire_of >= 0], minlength=f_n)
    travel = float(c[pu, pf][xv == 1].sum())
    dev = int(np.abs(counts - tgt).sum())
    single = ok.sum(axis=1) == 1  # UAVs with exactly one fire in reach
    only = np.bincount(np.argmax(ok[single], axis=1), minlength=f_n)
    notes = []
    for j in np.nonzero(counts != tgt)[0]:
        if counts[j] < tgt[j] and counts[j] >= reach[j]:
            why = f"only {int(reach[j])} UAVs can reach it within endurance"
        elif counts[j] > tgt[j] and only[j] >= counts[j]:
            why = f"{int(only[j])} UAVs can reach no other fire"
        elif weight is not None and lam < span:
            why = f"travel saved outweighs the weight {lam:.6g} per UAV of deviation"
        else:
            why = "endurance limits at other fires shift UAVs here"
        notes.append(f"fire {int(j)}: {int(counts[j])} UAVs, target {int(tgt[j])}: {why}")
    if idle.size:
        notes.append(f"{idle.size} UAVs can reach no fire and stay idle: {idle.tolist()[:10]}")
    msg = (f"{name} optimal: {active.size} UAVs to {f_n} fires, travel {travel:.6g}, "
           f"deviation {dev}")
    return Assignment(True, "optimal", msg, iters, time.perf_counter() - t0,
                      tuple(int(v) for v in fire_of), tuple(int(v) for v in counts),
                      tuple(int(v) for v in tgt), travel, dev, lam, travel + lam * dev,
                      tuple(int(r) for r in reach), tuple(notes))


# --------------------------------------------------------------------------------------------
# Table 3 with both allocations


@dataclass(frozen=True)
class FireTable:
    """Table 3 with the UAV counts: the :class:`FireAssessment` s of the scenario's fires and
    their :func:`proportional` and :func:`milp` :class:`Allocation` s for ``n_uavs``."""

    n_uavs: int
    assessments: tuple[FireAssessment, ...]
    proportional: Allocation
    milp: Allocation

    def rows(self) -> list[dict[str, Any]]:
        """One flat dict per fire, in mission order: ``{"name": str, "hill": int | None,
        "area": A_f, "severity": S_f, "control": F, "probability": p_i (Eq. 12),
        "proportional": int | None, "milp": int | None}`` (None where an allocation
        failed)."""
        out = []
        for i, a in enumerate(self.assessments):
            d = a.to_dict()
            out.append({
                "name": a.name, "hill": a.hill, "area": d["area"], "severity": d["severity"],
                "control": d["control"], "probability": self.proportional.probabilities[i],
                "proportional": (self.proportional.counts[i] if self.proportional.success
                                 else None),
                "milp": self.milp.counts[i] if self.milp.success else None,
            })
        return out

    def to_dict(self) -> list[dict[str, Any]]:
        """``mission.json``'s ``fires`` list (``docs/mission-json.md``): per fire ``name, hill,
        area, severity, control, probability, uavs: {proportional, milp}`` plus ``method``."""
        out = []
        for a, r in zip(self.assessments, self.rows()):
            out.append({
                "name": r["name"], "hill": r["hill"], "area": r["area"],
                "severity": r["severity"], "control": r["control"],
                "probability": r["probability"],
                "uavs": {"proportional": r["proportional"], "milp": r["milp"]},
                "method": a.method,
            })
        return out

    def to_text(self) -> str:
        """The table as aligned plain text (for the command to print)."""
        head = ["fire", "hill", "A_f", "S_f", "F_contrl", "p", "UAVs prop", "UAVs MILP"]
        body = []
        for r in self.rows():
            body.append([
                r["name"], "-" if r["hill"] is None else f"M{r['hill'] + 1}",
                f"{r['area']:.6g}", f"{r['severity']:.6g}", f"{r['control']:.7g}",
                f"{r['probability']:.4f}",
                "-" if r["proportional"] is None else str(r["proportional"]),
                "-" if r["milp"] is None else str(r["milp"]),
            ])
        w = [max(len(h), *(len(b[i]) for b in body)) for i, h in enumerate(head)]
        lines = ["  ".join(h.rjust(w[i]) if i else h.ljust(w[i]) for i, h in enumerate(head))]
        lines += ["  ".join(v.rjust(w[i]) if i else v.ljust(w[i]) for i, v in enumerate(b))
                  for b in body]
        for a in (self.proportional, self.milp):
            if not a.success:
                lines.append(f"{a.method}: {a.message}")
        if self.proportional.success and self.milp.success and (
                self.proportional.counts != self.milp.counts):
            lines.append("proportional and MILP differ on a tie; both have sum |n - q| = "
                         f"{self.milp.objective:.6g}")
        return "\n".join(lines)


def _check_controls(scenario: Scenario, assessments: Sequence[FireAssessment]) -> None:
    """Refuse, naming the fire, F_contrl values that Eq. 12 cannot use (NaN/inf, or all 0)."""
    from .fire import FireError

    for i, a in enumerate(assessments):
        if not math.isfinite(a.control):
            raise FireError(f"fires[{i}] ({a.name}): F_contrl = A_f x S_f is {a.control} "
                            f"(A_f {a.area}, S_f {a.severity}); check the terrain around it")
    if assessments and not any(a.control > 0 for a in assessments):
        hills = getattr(scenario.terrain, "hills", None)
        why = ("terrain.hills is empty" if hills is not None and not hills
               else "no ground rises above the lowest ground around any fire")
        raise FireError(f"fires: F_contrl = A_f x S_f is 0 for all {len(assessments)} fires "
                        f"({why}); the allocation of Eq. 12 needs a fire with F > 0")


def fire_table(
    scenario: Scenario,
    n_uavs: int = N_UAVS,
    min_per_fire: int = 0,
    *,
    solver: str = "HIGHS",
    **assess_kwargs: Any,
) -> FireTable:
    """Assess every fire (Eqs. 14-16, :func:`swarm.fires.fire.assess_all` with ``assess_kwargs``)
    and allocate ``n_uavs`` by both :func:`proportional` and :func:`milp`.

    Returns a :class:`FireTable`; ``.rows()`` gives the Table 3 rows with both counts,
    ``.to_dict()`` ``mission.json``'s ``fires`` list, ``.to_text()`` the printed table.
    """
    assessments = assess_all(scenario, **assess_kwargs)
    _check_controls(scenario, assessments)
    return FireTable(
        _int(n_uavs, "n_uavs", 1),
        assessments,
        proportional(assessments, n_uavs, min_per_fire),
        milp(assessments, n_uavs, min_per_fire, solver),
    )

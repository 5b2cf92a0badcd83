"""The refinement driver shared by the CasADi/IPOPT refiner (:mod:`trajopt.refinement.nlp`) and the
convex SCP (:mod:`trajopt.refinement.scp`): fit, rounds of (solve, verify, re-sample), the verdict.

Both refiners solve the same problem over the ``m`` control points ``P (m, 3)`` of a clamped
uniform cubic B-spline (Eqs. 8-10, :mod:`trajopt.base.spline`), whose first and last rows are the
leg's fixed endpoints ``a`` and ``b``::

    minimise    J(P) = (S - 1) * sum_i |p_{i+1} - p_i|^2,   p_i = (B_S P)_i, S uniform samples
    subject to  g_j(P) = z_j - Z(x_j, y_j) - m_j(P) >= beta_j    at K constraint samples (Eq. 7)
                lower <= P <= upper                                 (Eqs. 5-7, incl. zmax)

*Objective.* Arc length (Eq. 4) is the quantity reported, but as an objective it is
degenerate: the control points can slide along the curve without changing it, and IPOPT
then wanders to its iteration limit. ``J`` is the discrete energy ``~ int_0^1 |r'(t)|^2 dt``
which, by Cauchy-Schwarz, is ``>= length^2`` with equality exactly at constant speed: it
has the same minimiser as length (over curves; within the spline space up to the
parametrisation freedom the basis allows) and is a *convex quadratic* in ``P`` with a
constant Hessian, so both refiners converge in a few iterations. ``RefineResult.length``
is always the true arc length of the returned path (:attr:`trajopt.Path.length`).

*Bounds.* B-spline basis functions are non-negative and sum to one, so the curve lies in the
convex hull of its control points: bounding the control points by the workspace box keeps
the whole curve inside it (Eqs. 5-6 and ``z <= zmax``), with plain variable bounds.

*Clearance margin.* One definition, :class:`trajopt.feasibility.margin.ClearanceMargin`:
``c * min(1, min(|p - a|, |p - b|) / r)`` with ``r = min(ramp, |b - a| / 4)``. The refiners
use its smooth branch form (the endpoint on each sample's side and one branch of the outer
``min`` per sample, ``w_j``), which is at least the exact margin, so it is conservative; the
branch is re-chosen from the current path after every round. The CasADi graph of the
sampled constraint is built once, by :mod:`trajopt.refinement.casadi_model`, for both refiners.

*Extra path constraints.* ``NLPRefiner(..., path_constraints=[builder, ...])`` adds
constraints to the NLP: each builder is called as ``builder(env, P, disc)`` with the
symbolic control points ``P (m, 3)`` (CasADi) and the :class:`Discretisation`, and returns
``(g, lower, upper)`` (``lower <= g <= upper``; numbers or arrays for the bounds), e.g. a
curvature bound for a fixed-wing vehicle. They are part of the graph, built once.

*Rounds: constraint samples and back-off.* Constraints at K samples can be cheated between
samples (a chord of the curve cuts into a curved hillside). After each solve the path is
verified on a fine grid (spacing ``fine_spacing``, default 0.005 units per 100 of workspace)
against ``g >= safety * min(1, d / ramp) - tol`` (``safety`` default 1e-3 per 100 units,
ramped like the margin so an endpoint on the ground is allowed). Where it fails between
samples ``j`` and ``j + 1``, their back-offs ``beta`` grow by the deficit found; where the
deficit is large (a narrow peak between samples), the samples are doubled instead
(``K -> 2K``, a new graph, cached). At most ``max_rounds`` solves. The independent dense
check :func:`trajopt.check` then gives the verdict; it is the only ``feasible`` reported.

*Failure is data.* If the solver fails, or its path fails the verification or the dense
check, or is longer than a feasible seed, the result has ``success=False``, a ``status``
saying which, and keeps the seed path (the refined attempt stays in ``candidate``).
``solve`` never raises on solver trouble or a NaN-producing terrain
(:func:`solver_failure`: what CasADi/IPOPT, OSQP and the linear algebra raise); any other
exception is a bug and propagates.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..base.errors import InputError
from ..base.path import Path
from ..base.spline import basis
from ..base.status import Status
from ..feasibility.constraints import TOL, FeasibilityReport, check
from ..feasibility.environment import Environment
from ..terrains.terrain import is_dem
from .discretisation import (
    SAMPLE_LADDER,
    Discretisation,
    deriv_matrix,
    discretisation,
    fine_matrix,
    round_up,
)
from .options import RefinerOptions
from .refine_result import RefineResult

__all__ = ["Refiner", "RoundOutcome", "ResumeState", "PathConstraint", "solver_failure"]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]

#: ``builder(env, P, disc) -> (g, lower, upper)``: an extra NLP path constraint (CasADi).
PathConstraint = Callable[[Environment, Any, Discretisation], tuple[Any, Any, Any]]

#: A deficit below this fraction of ``safety`` is accepted (the fine grid still guarantees
#: ``g >= (1 - _ACCEPT) * safety * ramp - tol``, which covers the dips between its points).
_ACCEPT = 0.25

#: A verified round whose largest back-off exceeds this many times the safety is polished
#: (:meth:`Refiner._polish`; the back-offs start at the safety).
POLISH_BACKOFF = 2.0

#: Constraint samples at most this many knot cells of a heightmap's spline apart.
SAMPLES_PER_KNOT_SPACING = 2.0

#: Lifts :meth:`Refiner._repair` tries on a solved path that misses by a little.
REPAIR_ATTEMPTS = 4

#: A round's path at least ``beat * (1 - _NOT_SHORTER)`` long cannot win (``solve``'s beat).
_NOT_SHORTER = 1e-7

#: Relative (and absolute, in length units) tolerance under which a refined path "equals"
#: its seed; the absolute part keeps a zero-length leg (start = end) from failing on round-off.
_SAME_LENGTH = 1e-9
_SAME_ABS = 1e-9


def solver_failure(error: BaseException) -> bool:
    """Whether ``error`` is a numerical solver's failure, which a refinement reports as
    data (status ``Solver_Error``): CasADi/IPOPT's ``RuntimeError`` (an evaluation error, a
    graph it cannot build), floating-point and linear-algebra errors. Anything else (a
    ``TypeError``, ``KeyError``, ``AttributeError``, a plain ``ValueError``, a
    ``NotImplementedError`` or ``RecursionError``) is a bug and must propagate."""
    if isinstance(error, (NotImplementedError, RecursionError)):
        return False
    return isinstance(error, (RuntimeError, ArithmeticError, np.linalg.LinAlgError))


@dataclass
class RoundOutcome:
    """What one inner solve hands back to :meth:`Refiner.solve`."""

    points: Array | None  # (m, 3) control points incl. endpoints, or None if nothing usable
    ok: bool  # the solver's own notion of success
    status: str
    message: str
    iterations: int
    history: list[float]
    objective: float = float("nan")
    state: Any = None  # method-specific warm-start data (multipliers, trust radius, ...)


@dataclass(frozen=True, eq=False)
class ResumeState:
    """What :meth:`Refiner.polish` needs to take a verified refinement one round further:
    the ``seed`` with its ``seed_report`` and ``seed_length``, the ``last`` round's outcome
    and its ``verdict``, the discretisation ``disc`` and back-offs ``beta`` it ended on, the
    objective ``history``, and the ``iterations`` and ``rounds`` spent. Set by
    :meth:`Refiner.solve` on a verified success only (``RefineResult._resume``), used once."""

    seed: Path
    seed_report: FeasibilityReport
    seed_length: float
    last: RoundOutcome
    verdict: Any  # _Verdict
    disc: Discretisation
    beta: Array
    history: tuple[float, ...]
    iterations: int
    rounds: int


@dataclass(frozen=True)
class _Verdict:
    ok: bool
    deficits: Array  # (K + 1,) per interval between constraint samples
    worst: float
    finite: bool


class Refiner:
    """Shared driver: fit, rounds of (solve, verify, re-sample), the dense check, the verdict.

    Subclasses implement :meth:`_solve_round`. Options (all keyword):

    ``n_points``            control points m incl. both endpoints (default 24; 4..64);
    ``n_samples``           constraint samples K; default: the smallest rung of
                            :data:`SAMPLE_LADDER` giving at most ``constraint_spacing``
                            (default 0.75 units per 100 of workspace) along the seed;
    ``max_rounds``          solves at most (default 6);
    ``max_samples``         cap on K when densifying (default 2048);
    ``safety``, ``fine_spacing``   of the verification (see the module docstring);
    ``densify_above``       a deficit above this (default ``0.1 * clearance`` or 0.05 per 100
                            units of workspace, the smaller) doubles
                            K instead of backing off;
    ``polish``              (default True) after a verified round whose back-offs grew, one
                            more round at twice the samples with the back-offs cut to a
                            quarter, kept when it verifies and is shorter (:meth:`polish`).

    A refiner keeps its built problems (one per K) and is reused across legs; the numerics
    of one ``solve`` never depend on earlier calls (same inputs, same result).
    """

    method = "?"

    def __init__(
        self,
        env: Environment,
        n_points: int = RefinerOptions.n_points,
        n_samples: int | None = None,
        constraint_spacing: float | None = None,
        max_rounds: int = RefinerOptions.max_rounds,
        max_samples: int = RefinerOptions.max_samples,
        safety: float | None = None,
        fine_spacing: float | None = None,
        densify_above: float | None = None,
        objective_samples: int = RefinerOptions.objective_samples,
        polish: bool = RefinerOptions.polish,
    ) -> None:
        if not isinstance(env, Environment):
            raise InputError(f"env: need a trajopt.Environment, got {type(env).__name__}")
        m = int(n_points)
        if not 4 <= m <= 64:
            raise InputError(f"n_points: need 4..64 control points, got {n_points!r}")
        if n_samples is not None and int(n_samples) < 8:
            raise InputError(f"n_samples: need at least 8 constraint samples, got {n_samples!r}")
        if int(max_rounds) < 1:
            raise InputError(f"max_rounds: need at least 1, got {max_rounds!r}")
        scale = float(np.max(env.workspace.span)) / 100.0
        # a heightmap's spline holds nothing finer than its knot cells (a grid cell, or a
        # fraction of one on a DEM's upper spline): constraint samples at most two knot cells
        # apart, verification at a quarter of one (docs/real-terrain.md)
        if is_dem(env.terrain):
            cell = env.terrain.knot_spacing
            if constraint_spacing is None:
                constraint_spacing = min(0.75 * scale, SAMPLES_PER_KNOT_SPACING * float(cell))
            if fine_spacing is None:
                fine_spacing = 0.25 * float(cell)
        self.env = env
        self.n_points = m
        self.n_samples = None if n_samples is None else int(n_samples)
        self.constraint_spacing = (
            0.75 * scale if constraint_spacing is None else float(constraint_spacing)
        )
        self.max_rounds = int(max_rounds)
        self.max_samples = int(max_samples)
        self.safety = 1e-3 * scale if safety is None else float(safety)
        self.fine_spacing = 5e-3 * scale if fine_spacing is None else float(fine_spacing)
        self.densify_above = (
            min(0.1 * env.clearance, 0.05 * scale) if densify_above is None
            else float(densify_above)
        )
        self.objective_samples = int(objective_samples)
        self.auto_polish = bool(polish)  # the option (``polish`` is the method)
        for name in ("constraint_spacing", "safety", "fine_spacing", "densify_above"):
            v = getattr(self, name)
            if not math.isfinite(v) or v <= 0:
                raise InputError(f"{name}: must be a positive number, got {v!r}")
        ws = env.workspace
        self._lo = ws.lo
        self._hi = ws.hi

    # -- to be provided by the method ------------------------------------------------------
    def _solve_round(
        self, disc: Discretisation, points: Array, beta: Array, w: Array,
        previous: RoundOutcome | None,
    ) -> RoundOutcome:
        """One solve from ``points (m, 3)`` with back-offs ``beta (K,)`` and branches ``w (K,)``.

        ``previous`` is the last round's outcome on the same discretisation (for warm starts),
        or None.
        """
        raise NotImplementedError

    def _resampled(self, last: RoundOutcome, old: Discretisation, new: Discretisation
                   ) -> RoundOutcome | None:
        """``last`` carried over to the denser ``new`` discretisation as the next round's
        ``previous`` (a warm start), or None (the next round starts cold; the default)."""
        return None

    # -- helpers ----------------------------------------------------------------------------
    def initial_points(self, seed: Path) -> Array:
        """Least-squares fit of the m control points to the seed's dense samples: ``(m, 3)``.

        Endpoints are kept exactly; interior points are clipped into the workspace box.
        """
        fit = Path.fit(seed.dense(), self.n_points - 2, "bspline", seed.start, seed.end)
        p = fit.points.copy()
        p[1:-1] = np.clip(p[1:-1], self._lo, self._hi)
        return p

    def _pick_samples(self, seed_length: float) -> int:
        if self.n_samples is not None:
            return self.n_samples
        need = seed_length / self.constraint_spacing
        for k in SAMPLE_LADDER:
            if k >= need or k >= self.max_samples:
                return k
        return min(SAMPLE_LADDER[-1], self.max_samples)

    def _branches(self, disc: Discretisation, points: Array) -> Array:
        """``w_j = 1`` where sample j is at least ``ramp`` from its side's endpoint: ``(K,)``."""
        p = disc.B @ points
        e = np.where(disc.side[:, None], points[0], points[-1])
        r = self.env.ramp_length(points[0], points[-1])
        return self.env.margin_model.branches(p, e, r)

    def _verify(self, disc: Discretisation, points: Array) -> _Verdict:
        """Fine-grid check of ``g >= need = safety * min(1, d / ramp)`` per constraint interval.

        ``d`` is the distance to the nearer endpoint; the two endpoints themselves (which may
        sit on the ground) only need ``g >= -tol``. A shortfall up to ``_ACCEPT * need`` is
        accepted; ``deficits (K + 1,)`` are the largest shortfalls per interval.
        """
        env = self.env
        bas = basis(self.n_points, "bspline")
        if not np.all(np.isfinite(points)):
            return _Verdict(False, np.full(disc.n_samples + 1, np.inf), np.inf, False)
        vmax = float(np.linalg.norm(deriv_matrix(self.n_points) @ points, axis=1).max())
        n = int(min(max(math.ceil(1.25 * vmax / self.fine_spacing) + 1, 4 * disc.n_samples),
                    100_000))
        n = round_up(n)
        p = fine_matrix(bas.n_points, n) @ points
        a, b = points[0], points[-1]
        with np.errstate(invalid="ignore", over="ignore"):
            slack = env.clearance_of(p, a, b)
            d = env.margin_model.distance(p, a, b)
            need = self.safety * np.minimum(1.0, d / env.ramp_length(a, b))
            need[[0, -1]] = -TOL
            short = need - slack
            excess = short - _ACCEPT * np.maximum(need, 0.0)  # > 0: not accepted
        if not (np.all(np.isfinite(short)) and np.all(np.isfinite(excess))):
            return _Verdict(False, np.full(disc.n_samples + 1, np.inf), np.inf, False)
        # maxima over each interval between constraint samples (t and idx are sorted)
        idx = np.searchsorted(disc.t, np.linspace(0.0, 1.0, n))
        first = np.flatnonzero(np.diff(idx, prepend=-1))
        deficits = np.zeros(disc.n_samples + 1)
        deficits[idx[first]] = np.maximum(np.maximum.reduceat(short, first), 0.0)
        worst = float(deficits.max())
        return _Verdict(bool(excess.max() <= 0.0), deficits, worst, True)

    def _repair(self, seed: Path, points: Array, attempts: int = REPAIR_ATTEMPTS
                ) -> tuple[Array, FeasibilityReport] | None:
        """A solved path that misses the clearance by a little (between constraint samples,
        or in the dense check), lifted until the dense check passes: the control points
        that act where the path is short of ``need`` (the safety ramped like the margin,
        doubled on every attempt; against :attr:`Environment.checked_terrain`, what the
        verdict is about) are raised by the shortfall over the share of the interior
        control points there, the most any short point asks of each; z only, so the
        terrain and the margin under the path stay as they were and the slack grows by the
        lift itself. Clipped to the workspace. Returns the points and their dense check, or
        None when ``attempts`` lifts do not make it clear."""
        env = self.env
        m = self.n_points
        bas = basis(m, "bspline")
        a, b = points[0], points[-1]
        r = env.ramp_length(a, b)
        pts = np.array(points, float)
        for k in range(int(attempts) + 1):
            path = Path(seed.start, seed.end, pts[1:-1], "bspline")
            rep = check(env, path)
            if rep.feasible:
                return pts, rep
            if k == attempts:
                break
            t = path.dense_params(self.fine_spacing, 4 * m)
            B = bas.at(t)
            p = B @ pts
            with np.errstate(invalid="ignore"):
                slack = env.checked_slack(p, a, b)
            d = env.margin_model.distance(p, a, b)
            need = (2.0 ** k) * self.safety * np.minimum(1.0, d / r) if r > 0 else np.zeros(
                len(p))
            short = need - slack
            if math.isfinite(rep.min_slack) and rep.min_slack < 0:  # the check's own worst
                w = int(np.argmin(np.linalg.norm(p - np.asarray(rep.where), axis=1)))
                short[w] = max(short[w], need[w] - rep.min_slack)
            short[[0, -1]] = 0.0  # the endpoints are fixed
            if not np.all(np.isfinite(short)):
                return None
            bad = short > 0
            if not bad.any():
                return None
            inner = B[bad][:, 1:-1].sum(axis=1)
            scaled = short[bad] / np.maximum(inner, 1e-3)
            support = B[bad][:, 1:-1] > 1e-9
            lift = np.max(np.where(support, scaled[:, None], 0.0), axis=0)
            before = pts.copy()
            pts[1:-1, 2] += lift
            pts[1:-1] = np.clip(pts[1:-1], self._lo, self._hi)
            if np.array_equal(pts, before):
                return None
        return None

    def _back_off(self, disc: Discretisation, points: Array, beta: Array, hits: Array,
                  deficits: Array) -> tuple[Array, Array]:
        """The back-offs after a round whose path dips below the need between samples
        (``deficits (K + 1,)`` per interval): a sample next to a deficit ``d`` backs off by
        ``1.5 d`` (and a tenth of the safety) the first time; each further time, from where
        the path is now (its slack there, when above the back-off: a constraint that is not
        active does not lift the path until its back-off passes it) by ``1.5 * 2^(n - 1)``
        times the deficit, ``n`` the sample's misses so far. So a miss that repeats is met by
        a lift that grows until it is gone. Returns ``(beta, hits)``."""
        dj = np.maximum(deficits[:-1], deficits[1:])
        miss = dj > 0
        hits = hits + miss
        grow = 1.5 * np.exp2(np.maximum(hits - 1, 0))
        base = beta
        if (hits > 1).any():
            p = disc.B @ points
            with np.errstate(invalid="ignore"):
                g = self.env.clearance_of(p, points[0], points[-1])
            again = (hits > 1) & np.isfinite(g)
            base = np.where(again, np.maximum(beta, g), beta)
        return base + grow * dj + np.where(miss, 0.1 * self.safety, 0.0), hits

    def _polish(self, seed: Path, disc: Discretisation, points: Array, beta: Array,
                last: RoundOutcome
                ) -> tuple[int, list[float], tuple[Any, ...] | None] | None:
        """The final round (``polish``): after a verified round whose back-offs grew above
        :data:`POLISH_BACKOFF` times the safety, solve once more at twice the samples with
        the back-offs cut to a quarter (as a densifying round does), warm-started
        (:meth:`_resampled`). The back-offs bridged the dips between samples conservatively
        (1.5 times each deficit found), which lengthens the path; twice the samples need
        less of them. Measured: the paper's F2 -> F3 52.639673 -> 52.639494 (96 -> 192
        samples); on 43 random legs 17 shorter (by up to 7e-5), none longer, 9 % more CPU.
        Returns None when not tried, else ``(iterations, history, better)`` with ``better =
        (disc, beta, outcome, verdict)`` when the polished path verifies and is shorter, else
        None (the verified path stands)."""
        if (float(beta.max()) <= POLISH_BACKOFF * self.safety
                or 2 * disc.n_samples > self.max_samples):
            return None
        new = discretisation(self.n_points, 2 * disc.n_samples, self.objective_samples)
        beta2 = self.safety + 0.25 * (np.interp(new.t, disc.t, beta) - self.safety)
        out = self._solve_round(new, points.copy(), beta2, self._branches(new, points),
                                self._resampled(last, disc, new))
        better = None
        if out.ok and out.points is not None and np.all(np.isfinite(out.points)):
            pts = out.points
            pts[1:-1] = np.clip(pts[1:-1], self._lo, self._hi)
            v = self._verify(new, pts)
            length = Path(seed.start, seed.end, pts[1:-1], "bspline").length
            if v.ok and length < Path(seed.start, seed.end, points[1:-1], "bspline").length:
                better = (new, beta2, out, v)
        return out.iterations, list(out.history), better

    # -- the driver -------------------------------------------------------------------------
    def solve(self, seed: Path, seed_report: FeasibilityReport | None = None,
              beat: float | None = None, polish: bool | None = None) -> RefineResult:
        """Refine ``seed`` (any :class:`Path` of the leg ``seed.start -> seed.end``).

        Returns a :class:`RefineResult`; never raises on solver trouble (see the module
        docstring). The seed need not be feasible. ``seed_report``: the seed's
        :func:`trajopt.check` if the caller has it already (not checked again).

        ``beat``: a length the result must beat to be of use (a multi-start's best so far).
        When a solved round's path is already at least ``beat * (1 - 1e-7)`` long, the
        refinement stops there with status ``Not_Competitive`` (``success=False``, the seed
        kept, the round's path in ``candidate``, not dense-checked): later rounds only
        tighten the constraints around it (back-offs, more samples), which lengthens a
        local optimum, so it could not win. Measured: the rounds and dense checks of the
        losing starts were a third of a mission's refinement time. The constraint samples
        are then chosen for a path of length ``min(seed length, beat)`` (the longest result
        that can win), not for a long seed.

        ``polish``: polish a verified result (:meth:`polish`; default: the refiner's
        ``polish`` option). A multi-start passes False and polishes only the result it
        keeps.
        """
        if not isinstance(seed, Path):
            raise InputError(f"seed: need a trajopt.Path, got {type(seed).__name__}")
        if seed_report is not None and not isinstance(seed_report, FeasibilityReport):
            raise InputError("seed_report: need a trajopt.FeasibilityReport, got "
                             f"{type(seed_report).__name__}")
        t0 = time.perf_counter()
        if seed_report is None:
            seed_report = check(self.env, seed)
        seed_length = float(seed.length) if np.all(np.isfinite(seed.points)) else float("inf")
        history: list[float] = []
        iterations = 0
        rounds = 0
        pruned = False
        last: RoundOutcome | None = None
        disc: Discretisation | None = None
        beta = np.zeros(0)
        verdict: _Verdict | None = None
        if (np.all(np.isfinite(seed.points)) and seed_report.feasible
                and float(np.linalg.norm(seed.end - seed.start)) <= _SAME_ABS
                and seed_length <= _SAME_ABS):
            # the leg is a point (start = end) and the seed stays on it: nothing to refine
            return RefineResult(
                success=True, status=Status.TRIVIAL, message=f"{self.method}: start and end "
                "coincide; the seed is the point itself", iterations=0,
                time_s=time.perf_counter() - t0, method=self.method, path=seed,
                seed_length=seed_length, length=seed_length, report=seed_report,
                seed_report=seed_report, history=np.zeros(0), rounds=0,
                n_points=self.n_points, n_samples=0, improved=False, kept_seed=True,
                solver_status=Status.TRIVIAL, objective=0.0)
        try:
            if not np.all(np.isfinite(seed.points)):
                raise _Abort(Status.INVALID_SEED, "the seed path has non-finite points")
            points = self.initial_points(seed)
            # the samples resolve a path as long as the seed; with a length to beat, one
            # as long as that: a longer result is not competitive anyway (a lifted line that
            # climbs over the hills is long, the path it refines into, if it wins, is not)
            sized = seed_length if beat is None else min(seed_length, float(beat))
            disc = discretisation(self.n_points, self._pick_samples(sized),
                                  self.objective_samples)
            beta = np.full(disc.n_samples, self.safety)
            hits = np.zeros(disc.n_samples, int)
            w = self._branches(disc, points)
            previous: RoundOutcome | None = None
            for rounds in range(1, self.max_rounds + 1):  # noqa: B007 (used after the loop)
                last = self._solve_round(disc, points, beta, w, previous)
                previous = last
                history += last.history
                iterations += last.iterations
                if last.points is None or not np.all(np.isfinite(last.points)):
                    break
                points = last.points
                points[1:-1] = np.clip(points[1:-1], self._lo, self._hi)
                if beat is not None and last.ok and (
                        Path(seed.start, seed.end, points[1:-1], "bspline").length
                        >= float(beat) * (1.0 - _NOT_SHORTER)):
                    pruned = True
                    break
                verdict = self._verify(disc, points)
                if not verdict.finite:
                    break
                w = self._branches(disc, points)
                if verdict.ok:
                    break
                if rounds == self.max_rounds:
                    break
                if verdict.worst > self.densify_above and 2 * disc.n_samples <= self.max_samples:
                    old = disc
                    disc = discretisation(self.n_points, 2 * old.n_samples,
                                          self.objective_samples)
                    beta = np.interp(disc.t, old.t, beta)
                    beta = self.safety + 0.25 * (beta - self.safety)
                    hits = np.zeros(disc.n_samples, int)
                    w = self._branches(disc, points)
                    previous = self._resampled(last, old, disc)
                    log.debug("%s: deficit %.3g between samples; K %d -> %d", self.method,
                              verdict.worst, old.n_samples, disc.n_samples)
                else:
                    beta, hits = self._back_off(disc, points, beta, hits, verdict.deficits)
                    log.debug("%s: back-off round, worst deficit %.3g", self.method,
                              verdict.worst)
        except _Abort as e:
            last = RoundOutcome(None, False, e.status, e.message, iterations, [])
        except Exception as e:
            if not solver_failure(e):  # a bug of ours is not a failed solve
                raise
            log.warning("%s refinement failed: %s: %s", self.method, type(e).__name__, e)
            last = RoundOutcome(None, False, Status.SOLVER_ERROR, f"{type(e).__name__}: {e}",
                                iterations, [])
        cand_rep, repaired = None, False
        if (not pruned and last is not None and last.ok and last.points is not None
                and np.all(np.isfinite(last.points)) and verdict is not None and verdict.finite
                and verdict.worst <= self.densify_above):
            cand_rep = check(self.env, Path(seed.start, seed.end, last.points[1:-1], "bspline"))
            if not (verdict.ok and cand_rep.feasible):
                fixed = self._repair(seed, last.points)
                if fixed is not None:
                    last = replace(last, points=fixed[0])
                    cand_rep, repaired = fixed[1], True
                    verdict = replace(verdict, ok=True)
        res = self._conclude(seed, seed_report, seed_length, last, verdict, disc, beta,
                             history, iterations, rounds, t0, pruned, cand_rep)
        if repaired and res.success and not res.kept_seed:
            res = replace(res, message=res.message + "; lifted clear of a small miss")
        res.info["polished"] = False
        res.info["repaired"] = repaired
        if (res.success and not res.kept_seed and verdict is not None and verdict.ok
                and disc is not None and last is not None and last.points is not None):
            res = replace(res, _resume=ResumeState(seed, seed_report, seed_length, last,
                                                   verdict, disc, beta, tuple(history),
                                                   iterations, rounds))
            if self.auto_polish if polish is None else polish:
                res = self.polish(res)
        return res

    def polish(self, result: RefineResult) -> RefineResult:
        """``result`` polished (:meth:`_polish`, one more round at twice the samples with
        the back-offs cut to a quarter, warm-started) when it is a verified refinement of
        this refiner whose back-offs grew above :data:`POLISH_BACKOFF` times the safety and
        the rounds allow one more; else ``result`` itself. The polished result replaces the
        path only when it verifies, passes the dense check and is shorter; its ``time_s``,
        ``rounds`` and ``iterations`` include the polish (``info["polished"]`` says whether
        the path changed). A multi-start polishes only the result it keeps
        (:func:`trajopt.refinement.restarts.refine_starts`)."""
        state = result._resume  # set by solve on a verified success only, used once
        if state is None:
            return result
        seed, seed_report, seed_length = state.seed, state.seed_report, state.seed_length
        last, verdict, disc, beta = state.last, state.verdict, state.disc, state.beta
        history, its, rounds = state.history, state.iterations, state.rounds
        t0 = time.perf_counter()
        pol = None
        if rounds < self.max_rounds:
            try:
                pol = self._polish(seed, disc, last.points, beta, last)
            except Exception as e:  # a solver failure is data: the verified result stands
                if not solver_failure(e):
                    raise
                log.warning("%s polish failed: %s: %s", self.method, type(e).__name__, e)
        if pol is None:
            return replace(result, _resume=None)
        n_its, hist, better = pol
        history = [*history, *hist]
        if better is not None:
            disc, beta, last, verdict = better
            res = self._conclude(seed, seed_report, seed_length, last, verdict, disc, beta,
                                 history, its + n_its, rounds + 1, t0 - result.time_s, False)
            if res.success and res.report.feasible and res.length < result.length:
                res.info["polished"] = True
                return res
        # the polished path did not verify, failed the dense check or is not shorter: the
        # verified result stands, with the polish's work counted
        return replace(result, iterations=its + n_its, rounds=rounds + 1,
                       history=np.asarray(history, float),
                       time_s=result.time_s + time.perf_counter() - t0, _resume=None)

    def _conclude(
        self, seed: Path, seed_report: FeasibilityReport, seed_length: float,
        last: RoundOutcome | None, verdict: _Verdict | None, disc: Discretisation | None,
        beta: Array, history: list[float], iterations: int, rounds: int, t0: float,
        pruned: bool = False, checked: FeasibilityReport | None = None,
    ) -> RefineResult:
        """The result; ``checked``: the dense check of the candidate, when already made."""
        cand: Path | None = None
        cand_rep: FeasibilityReport | None = None
        solver_status = Status.of(last.status) if last is not None else Status.NOT_RUN
        solver_msg = last.message if last is not None else "no solve was run"
        if last is not None and last.points is not None and np.all(np.isfinite(last.points)):
            cand = Path(seed.start, seed.end, last.points[1:-1], "bspline")
            if not pruned:
                cand_rep = checked if checked is not None else check(self.env, cand)
        status, msg = solver_status, solver_msg
        ok = False
        if pruned:
            assert cand is not None
            status = Status.NOT_COMPETITIVE
            msg = (f"{self.method}: round {rounds} already gives length {cand.length:.6g}, "
                   "no shorter than the length to beat; stopped")
        elif last is None or not last.ok or cand is None:
            msg = f"{self.method}: solver did not succeed ({solver_status}: {solver_msg})"
            if cand_rep is not None and verdict is not None and not verdict.finite:
                status, msg = Status.INVALID_NUMBER, f"{self.method}: non-finite terrain or path"
        elif verdict is None or not verdict.ok:
            worst = verdict.worst if verdict is not None else float("nan")
            if cand_rep is not None and not cand_rep.feasible:
                status = Status.DENSE_CHECK_FAILED
                msg = f"{self.method}: refined path fails the dense check: {cand_rep.summary()}"
            else:
                status = Status.NOT_VERIFIED
                msg = (f"{self.method}: clearance between samples still short by {worst:.3g} "
                       f"after {rounds} rounds")
        elif cand_rep is None or not cand_rep.feasible:
            status = Status.DENSE_CHECK_FAILED
            msg = f"{self.method}: refined path fails the dense check: {cand_rep.summary()}"
        elif seed_report.feasible and cand.length > seed_length * (1 + _SAME_LENGTH) + _SAME_ABS:
            status = Status.WORSE_THAN_SEED
            msg = (f"{self.method}: refined length {cand.length:.6g} exceeds the feasible "
                   f"seed's {seed_length:.6g}")
        else:
            ok = True
        assert pruned or cand is None or cand_rep is not None
        if ok:
            assert cand is not None and cand_rep is not None
            same = seed_report.feasible and cand.length > seed_length
            if same:  # equal within _SAME_LENGTH: the seed is already optimal; keep it
                path, rep, kept = seed, seed_report, True
                msg = f"{self.method}: the seed is already locally optimal; kept"
            else:
                path, rep, kept = cand, cand_rep, False
                msg = (f"{self.method}: {solver_msg or solver_status}; length "
                       f"{seed_length:.6g} -> {cand.length:.6g} in {rounds} round(s)")
        else:
            path, rep, kept = seed, seed_report, True
            # a pruned start is routine in a multi-start, not news
            (log.debug if pruned else log.info)("%s", msg)
        length = float(path.length) if np.all(np.isfinite(path.points)) else float("inf")
        improved = (not kept) and (length < seed_length or not seed_report.feasible)
        return RefineResult(
            success=ok,
            status=status,
            message=msg,
            iterations=int(iterations),
            time_s=time.perf_counter() - t0,
            method=self.method,
            path=path,
            seed_length=seed_length,
            length=length,
            report=rep,
            seed_report=seed_report,
            history=np.asarray(history, float),
            rounds=int(rounds),
            n_points=self.n_points,
            n_samples=disc.n_samples if disc is not None else 0,
            improved=bool(improved),
            kept_seed=kept,
            solver_status=solver_status,
            objective=last.objective if last is not None else float("nan"),
            max_backoff=float(beta.max()) if beta.size else 0.0,
            candidate=cand,
            candidate_report=cand_rep,
            info=self._info(disc, last),
        )

    def _info(self, disc: Discretisation | None, last: RoundOutcome | None) -> dict[str, Any]:
        """Method-specific details for :attr:`RefineResult.info` (JSON-ready)."""
        return {}


class _Abort(Exception):
    def __init__(self, status: str, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message

"""Refinement of a seed path into a locally optimal, verified one: the result type and the logic
shared by the CasADi/IPOPT refiner (:mod:`trajopt.nlp`) and the convex SCP (:mod:`trajopt.scp`).

Both refiners solve the same problem over the ``m`` control points ``P (m, 3)`` of a clamped
uniform cubic B-spline (Eqs. 8-10, :mod:`trajopt.spline`), whose first and last rows are the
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

*Clearance margin.* :meth:`trajopt.Environment.margin` is
``c * min(1, min(|p - a|, |p - b|) / ramp)``, non-smooth in two places. The refiners use,
at sample ``j``, the *endpoint on its side* (``a`` for ``t_j < 1/2``, else ``b``) and one
branch of the outer ``min`` chosen per sample, ``w_j`` in {0, 1}::

    m_j = c * (w_j + (1 - w_j) * sqrt(|p_j - e_j|^2 + eps^2) / ramp)

Each choice is smooth and *at least* the exact margin (``min(u, v) <= u``), so every point
that meets it meets the exact one: the smooth form is conservative, never optimistic. The
branch is the exact one at the current path (``w_j = 1`` iff ``|p_j - e_j| >= ramp``),
re-chosen after every round; only samples within ``ramp`` of an endpoint ever use the ramp.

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
``solve`` never raises on solver trouble or a NaN-producing terrain.
"""

from __future__ import annotations

import logging
import math
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .constraints import TOL, FeasibilityReport, check
from .environment import Environment
from .path import Path
from .result import SolverResult
from .spline import basis

__all__ = [
    "RefineResult",
    "Refiner",
    "RoundOutcome",
    "Discretisation",
    "make_refiner",
    "lifted_line",
    "METHODS",
]

log = logging.getLogger(__name__)
Array = NDArray[np.float64]

#: Refinement methods known to :func:`make_refiner`.
METHODS = ("nlp", "scp")

#: Ladder of constraint-sample counts K (graphs are built once per rung and cached).
SAMPLE_LADDER = (64, 128, 256, 512, 1024, 2048)

#: A deficit below this fraction of ``safety`` is accepted (the fine grid still guarantees
#: ``g >= (1 - _ACCEPT) * safety * ramp - tol``, which covers the dips between its points).
_ACCEPT = 0.25

#: Relative (and absolute, in length units) tolerance under which a refined path "equals"
#: its seed; the absolute part keeps a zero-length leg (start = end) from failing on round-off.
_SAME_LENGTH = 1e-9
_SAME_ABS = 1e-9


# --------------------------------------------------------------------------------------------
# the result


@dataclass(frozen=True, eq=False)
class RefineResult(SolverResult):
    """Outcome of refining one leg (after ``scipy.optimize.OptimizeResult``).

    ``success``      the solver converged, the path passed the fine verification and the
                     dense check, and it is no longer than a feasible seed;
    ``status``       the solver's own status (IPOPT's return status, e.g. ``Solve_Succeeded``;
                     the SCP's ``Converged``/...) or, when our checks refused the path,
                     ``Dense_Check_Failed``, ``Not_Verified``, ``Worse_Than_Seed``,
                     ``Solver_Error``; ``solver_status`` always holds the solver's own word;
    ``path``         the refined :class:`Path` (kind ``"bspline"``), or the seed when kept;
    ``length``       arc length of ``path`` (Eq. 4); ``seed_length`` that of the seed;
    ``report``       dense-check :class:`FeasibilityReport` of ``path`` (the only verdict);
    ``history``      objective ``J`` per solver iteration, over all rounds ``(n_iter,)``;
    ``rounds``       solves done (1 + resampling / back-off rounds);
    ``n_points``     control points ``m`` (incl. both endpoints); ``n_samples`` constraint
                     samples ``K`` of the last round; ``max_backoff`` largest ``beta_j``;
    ``improved``     the returned path is the refined one and shorter than the seed, or
                     feasible where the seed was not;
    ``kept_seed``    ``path`` is the seed; ``candidate``/``candidate_report`` the refined
                     attempt and its dense check (None if the solver produced nothing);
    ``info``         method details (NLP: the graph's symbolics; SCP: final trust radius and
                     penalty).
    """

    method: str
    path: Path
    seed_length: float
    length: float
    report: FeasibilityReport
    seed_report: FeasibilityReport
    history: Array
    rounds: int
    n_points: int
    n_samples: int
    improved: bool
    kept_seed: bool
    solver_status: str = ""
    objective: float = float("nan")
    max_backoff: float = 0.0
    candidate: Path | None = None
    candidate_report: FeasibilityReport | None = None
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def feasible(self) -> bool:
        """The dense check's verdict on :attr:`path`."""
        return self.report.feasible

    @property
    def min_clearance(self) -> float:
        return self.report.min_clearance

    @property
    def gap_to_seed(self) -> float:
        """Relative length change ``(length - seed_length) / seed_length`` (negative = shorter)."""
        return (self.length - self.seed_length) / self.seed_length if self.seed_length else 0.0

    def to_dict(self, samples: bool = True) -> dict[str, Any]:
        """The ``refined`` block of a ``mission.json`` leg (``docs/mission-json.md``), plus details.

        ``samples`` (when asked) are :meth:`Path.dense` of :attr:`path`: at least 1,000 points,
        spacing <= 0.2 units; ``length`` is the arc length of that same path.
        """
        d: dict[str, Any] = {
            "method": self.method,
            "status": self.status,
            "length": self.length,
            "time_s": self.time_s,
            "feasible": self.report.feasible,
            "min_clearance": self.report.min_clearance,
            "success": self.success,
            "message": self.message,
            "solver_status": self.solver_status,
            "iterations": self.iterations,
            "rounds": self.rounds,
            "seed_length": self.seed_length,
            "seed_feasible": self.seed_report.feasible,
            "improved": self.improved,
            "kept_seed": self.kept_seed,
            "n_points": self.n_points,
            "constraint_samples": self.n_samples,
            "max_backoff": self.max_backoff,
            "objective": self.objective,
            "history": [float(v) for v in self.history],
            "control_points": self.path.points.tolist(),
            "spline": self.path.kind,
            "check": self.report.to_dict(),
            "info": dict(self.info),
        }
        if samples:
            d["samples"] = self.path.dense().tolist()
        return d


# --------------------------------------------------------------------------------------------
# discretisation shared by both refiners


@dataclass(frozen=True, eq=False)
class Discretisation:
    """Fixed matrices of one (m control points, K constraint samples) problem.

    ``t`` constraint-sample parameters ``(K,)`` (uniform, interior: ``j / (K + 1)``);
    ``B`` their basis rows ``(K, m)``; ``side`` True where a sample's margin is measured from
    the start (``t < 1/2``), ``(K,)``; ``Q`` the objective's Hessian ``(m, m)``:
    ``J(P) = sum_k P[:, k] @ Q @ P[:, k]``.
    """

    n_points: int
    n_samples: int
    t: Array
    B: Array
    side: NDArray[np.bool_]
    Q: Array


@lru_cache(maxsize=64)
def discretisation(n_points: int, n_samples: int, objective_samples: int = 512) -> Discretisation:
    """The (cached) :class:`Discretisation` for ``n_points`` control points and K samples."""
    bas = basis(n_points, "bspline")
    t = np.arange(1, n_samples + 1) / (n_samples + 1.0)
    B = bas.at(t)
    S = int(objective_samples)
    DB = np.diff(bas.matrix(S), axis=0)
    Q = (S - 1) * (DB.T @ DB)
    for a in (t, B, Q):
        a.setflags(write=False)
    side = t < 0.5
    side.setflags(write=False)
    return Discretisation(n_points, n_samples, t, B, side, Q)


def energy(Q: Array, points: Array) -> float:
    """``J(P) = sum_k P[:, k] @ Q @ P[:, k]`` for control points ``(m, 3)``."""
    return float(np.einsum("ik,ij,jk->", points, Q, points))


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


@dataclass(frozen=True)
class _Verdict:
    ok: bool
    deficits: Array  # (K + 1,) per interval between constraint samples
    worst: float
    finite: bool


# --------------------------------------------------------------------------------------------
# the shared refiner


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
    ``densify_above``       a deficit above this (default ``0.1 * clearance`` or 0.05) doubles
                            K instead of backing off.

    A refiner keeps its built problems (one per K) and is reused across legs; the numerics
    of one ``solve`` never depend on earlier calls (same inputs, same result).
    """

    method = "?"

    def __init__(
        self,
        env: Environment,
        n_points: int = 24,
        n_samples: int | None = None,
        constraint_spacing: float | None = None,
        max_rounds: int = 6,
        max_samples: int = 2048,
        safety: float | None = None,
        fine_spacing: float | None = None,
        densify_above: float | None = None,
        objective_samples: int = 512,
    ) -> None:
        if not isinstance(env, Environment):
            raise ValueError(f"env: need a trajopt.Environment, got {type(env).__name__}")
        m = int(n_points)
        if not 4 <= m <= 64:
            raise ValueError(f"n_points: need 4..64 control points, got {n_points!r}")
        if n_samples is not None and int(n_samples) < 8:
            raise ValueError(f"n_samples: need at least 8 constraint samples, got {n_samples!r}")
        if int(max_rounds) < 1:
            raise ValueError(f"max_rounds: need at least 1, got {max_rounds!r}")
        scale = float(np.max(env.workspace.span)) / 100.0
        # a heightmap resolves nothing finer than its cell: constraint samples at most two
        # cells apart, verification at the dense check's quarter cell (docs/real-terrain.md)
        cell = getattr(env.terrain, "cell", None)
        if cell is not None:
            if constraint_spacing is None:
                constraint_spacing = min(0.75 * scale, 2.0 * float(cell))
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
            max(0.1 * env.clearance, 0.05 * scale) if densify_above is None
            else float(densify_above)
        )
        self.objective_samples = int(objective_samples)
        for name in ("constraint_spacing", "safety", "fine_spacing", "densify_above"):
            v = getattr(self, name)
            if not math.isfinite(v) or v <= 0:
                raise ValueError(f"{name}: must be a positive number, got {v!r}")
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
        d = np.linalg.norm(p - e, axis=1)
        return (d >= self.env.ramp).astype(float)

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
        vmax = float(np.linalg.norm(_deriv_matrix(self.n_points) @ points, axis=1).max())
        n = int(min(max(math.ceil(1.25 * vmax / self.fine_spacing) + 1, 4 * disc.n_samples),
                    100_000))
        n = _round_up(n)
        p = _fine_matrix(bas.n_points, n) @ points
        a, b = points[0], points[-1]
        with np.errstate(invalid="ignore", over="ignore"):
            slack = env.clearance_of(p, a, b)
            d = np.minimum(np.linalg.norm(p - a, axis=1), np.linalg.norm(p - b, axis=1))
            need = self.safety * np.minimum(1.0, d / env.ramp)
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

    # -- the driver -------------------------------------------------------------------------
    def solve(self, seed: Path) -> RefineResult:
        """Refine ``seed`` (any :class:`Path` of the leg ``seed.start -> seed.end``).

        Returns a :class:`RefineResult`; never raises on solver trouble (see the module
        docstring). The seed need not be feasible.
        """
        if not isinstance(seed, Path):
            raise ValueError(f"seed: need a trajopt.Path, got {type(seed).__name__}")
        t0 = time.perf_counter()
        seed_report = check(self.env, seed)
        seed_length = float(seed.length) if np.all(np.isfinite(seed.points)) else float("inf")
        history: list[float] = []
        iterations = 0
        rounds = 0
        last: RoundOutcome | None = None
        disc: Discretisation | None = None
        beta = np.zeros(0)
        verdict: _Verdict | None = None
        if (np.all(np.isfinite(seed.points)) and seed_report.feasible
                and float(np.linalg.norm(seed.end - seed.start)) <= _SAME_ABS
                and seed_length <= _SAME_ABS):
            # the leg is a point (start = end) and the seed stays on it: nothing to refine
            return RefineResult(
                success=True, status="Trivial", message=f"{self.method}: start and end "
                "coincide; the seed is the point itself", iterations=0,
                time_s=time.perf_counter() - t0, method=self.method, path=seed,
                seed_length=seed_length, length=seed_length, report=seed_report,
                seed_report=seed_report, history=np.zeros(0), rounds=0,
                n_points=self.n_points, n_samples=0, improved=False, kept_seed=True,
                solver_status="Trivial", objective=0.0)
        try:
            if not np.all(np.isfinite(seed.points)):
                raise _Abort("Invalid_Seed", "the seed path has non-finite points")
            points = self.initial_points(seed)
            disc = discretisation(self.n_points, self._pick_samples(seed_length),
                                  self.objective_samples)
            beta = np.full(disc.n_samples, self.safety)
            w = self._branches(disc, points)
            previous: RoundOutcome | None = None
            for rounds in range(1, self.max_rounds + 1):
                last = self._solve_round(disc, points, beta, w, previous)
                previous = last
                history += last.history
                iterations += last.iterations
                if last.points is None or not np.all(np.isfinite(last.points)):
                    break
                points = last.points
                points[1:-1] = np.clip(points[1:-1], self._lo, self._hi)
                verdict = self._verify(disc, points)
                if not verdict.finite:
                    break
                w = self._branches(disc, points)
                if verdict.ok or rounds == self.max_rounds:
                    break
                if verdict.worst > self.densify_above and 2 * disc.n_samples <= self.max_samples:
                    old = disc
                    disc = discretisation(self.n_points, 2 * old.n_samples,
                                          self.objective_samples)
                    beta = np.interp(disc.t, old.t, beta)
                    beta = self.safety + 0.25 * (beta - self.safety)
                    w = self._branches(disc, points)
                    previous = None
                    log.debug("%s: deficit %.3g between samples; K %d -> %d", self.method,
                              verdict.worst, old.n_samples, disc.n_samples)
                else:
                    dj = np.maximum(verdict.deficits[:-1], verdict.deficits[1:])
                    beta = beta + 1.5 * dj + np.where(dj > 0, 0.1 * self.safety, 0.0)
                    log.debug("%s: back-off round, worst deficit %.3g", self.method,
                              verdict.worst)
        except _Abort as e:
            last = RoundOutcome(None, False, e.status, e.message, iterations, [])
        except Exception as e:  # failure is data: a solver or terrain error must not escape
            log.warning("%s refinement failed: %s: %s", self.method, type(e).__name__, e)
            last = RoundOutcome(None, False, "Solver_Error", f"{type(e).__name__}: {e}",
                                iterations, [])
        return self._conclude(seed, seed_report, seed_length, last, verdict, disc, beta,
                              history, iterations, rounds, t0)

    def _conclude(
        self, seed: Path, seed_report: FeasibilityReport, seed_length: float,
        last: RoundOutcome | None, verdict: _Verdict | None, disc: Discretisation | None,
        beta: Array, history: list[float], iterations: int, rounds: int, t0: float,
    ) -> RefineResult:
        cand: Path | None = None
        cand_rep: FeasibilityReport | None = None
        solver_status = last.status if last is not None else "Not_Run"
        solver_msg = last.message if last is not None else "no solve was run"
        if last is not None and last.points is not None and np.all(np.isfinite(last.points)):
            cand = Path(seed.start, seed.end, last.points[1:-1], "bspline")
            cand_rep = check(self.env, cand)
        status, msg = solver_status, solver_msg
        ok = False
        if last is None or not last.ok or cand is None:
            msg = f"{self.method}: solver did not succeed ({solver_status}: {solver_msg})"
            if cand_rep is not None and verdict is not None and not verdict.finite:
                status, msg = "Invalid_Number", f"{self.method}: non-finite terrain or path"
        elif verdict is None or not verdict.ok:
            worst = verdict.worst if verdict is not None else float("nan")
            if cand_rep is not None and not cand_rep.feasible:
                status = "Dense_Check_Failed"
                msg = f"{self.method}: refined path fails the dense check: {cand_rep.summary()}"
            else:
                status = "Not_Verified"
                msg = (f"{self.method}: clearance between samples still short by {worst:.3g} "
                       f"after {rounds} rounds")
        elif cand_rep is None or not cand_rep.feasible:
            status = "Dense_Check_Failed"
            msg = f"{self.method}: refined path fails the dense check: {cand_rep.summary()}"
        elif seed_report.feasible and cand.length > seed_length * (1 + _SAME_LENGTH) + _SAME_ABS:
            status = "Worse_Than_Seed"
            msg = (f"{self.method}: refined length {cand.length:.6g} exceeds the feasible "
                   f"seed's {seed_length:.6g}")
        else:
            ok = True
        assert cand is None or cand_rep is not None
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
            log.info("%s", msg)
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


def _round_up(n: int, q: int = 1024) -> int:
    return int(q * math.ceil(n / q))


@lru_cache(maxsize=6)
def _fine_matrix(m: int, n: int) -> Array:
    a = basis(m, "bspline").at(np.linspace(0.0, 1.0, n))
    a.setflags(write=False)
    return a


@lru_cache(maxsize=16)
def _deriv_matrix(m: int, n: int = 257) -> Array:
    a = basis(m, "bspline").derivative_at(np.linspace(0.0, 1.0, n), 1)
    a.setflags(write=False)
    return a


# --------------------------------------------------------------------------------------------
# initial paths without PSO


def lifted_line(
    env: Environment,
    start: ArrayLike,
    end: ArrayLike,
    n_points: int = 24,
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
    need = env.height(q[:, 0], q[:, 1]) + env.margin(q, s, e) + lift * np.minimum(
        1.0, np.minimum(np.linalg.norm(q - s, axis=1), np.linalg.norm(q - e, axis=1)) / env.ramp
    )
    q[1:-1, 2] = np.maximum(q[1:-1, 2], need[1:-1])
    q[:, 2] = np.minimum(q[:, 2], hi[2])
    path = Path.fit(q, int(n_points) - 2, "bspline", s, e)
    pts = path.points.copy()
    B = _fine_matrix(int(n_points), 2048)
    inner = B[:, 1:-1].sum(axis=1)
    for _ in range(int(max_iter)):
        p = B @ pts
        need = env.height(p[:, 0], p[:, 1]) + env.margin(p, s, e) + lift * np.minimum(
            1.0, np.minimum(np.linalg.norm(p - s, axis=1), np.linalg.norm(p - e, axis=1))
            / env.ramp)
        deficit = need - p[:, 2]
        bad = deficit > 0
        if not bad.any():
            break
        raise_by = np.zeros(len(pts))
        scaled = deficit[bad] / np.maximum(inner[bad], 1e-3)
        support = B[bad] > 1e-9
        raise_by = np.max(np.where(support, scaled[:, None], 0.0), axis=0)
        raise_by[[0, -1]] = 0.0
        pts[:, 2] += raise_by
        pts[1:-1] = np.clip(pts[1:-1], lo, hi)
    return Path(s, e, pts[1:-1], "bspline")


# --------------------------------------------------------------------------------------------
# factory


_CACHE: weakref.WeakKeyDictionary[Environment, dict[tuple[Any, ...], Refiner]] = (
    weakref.WeakKeyDictionary()
)


def make_refiner(method: str, env: Environment, **options: Any) -> Refiner:
    """A refiner for ``method`` (``"nlp"``: :class:`trajopt.nlp.NLPRefiner`, ``"scp"``:
    :class:`trajopt.scp.SCPRefiner`) on ``env``; ``.solve(seed) -> RefineResult``.

    Refiners are cached per environment and options, so calling this once per leg reuses
    the problems already built. Unknown method -> ``ValueError`` naming it.
    """
    factories: dict[str, Callable[..., Refiner]] = {}
    if method == "nlp":
        from .nlp import NLPRefiner

        factories["nlp"] = NLPRefiner
    elif method == "scp":
        from .scp import SCPRefiner

        factories["scp"] = SCPRefiner
    else:
        raise ValueError(f"refine method: unknown method {method!r} (use one of {METHODS})")
    key = (method, tuple(sorted(options.items())))
    try:
        hash(key)
    except TypeError:
        return factories[method](env, **options)
    per_env = _CACHE.setdefault(env, {})
    ref = per_env.get(key)
    if ref is None:
        ref = factories[method](env, **options)
        per_env[key] = ref
    return ref

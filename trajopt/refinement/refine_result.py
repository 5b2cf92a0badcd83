"""The result of refining one leg (:class:`RefineResult`), shared by every refiner."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..base.path import Path
from ..base.result import SolverResult
from ..feasibility.constraints import FeasibilityReport

__all__ = ["RefineResult"]

Array = NDArray[np.float64]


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
    #: the refiner's state after its last verified round, for :meth:`Refiner.polish` (not
    #: part of the result's data: never compared, printed or written)
    _resume: Any = field(default=None, repr=False, compare=False)

    @property
    def feasible(self) -> bool:
        """The dense check's verdict on :attr:`path`."""
        return self.report.feasible

    @property
    def samples(self) -> Array:
        """Dense samples of :attr:`path` (:meth:`Path.dense`; the planned-path interface,
        :class:`trajopt.base.planned.PlannedPath`)."""
        return self.path.dense()

    @property
    def min_clearance(self) -> float:
        return self.report.min_clearance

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

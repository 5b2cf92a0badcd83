"""The PSO leg planner: three (or n) waypoints between two points, judged by the dense check.

Particles are the free waypoints ``T1..Tn`` of a cubic-spline path (Eqs. 8-10), flattened to
``3n`` numbers inside the workspace box; fitness is the path length (Eq. 4) plus the
constraint penalty (Eqs. 5-7) on ``samples`` points (:class:`trajopt.LegObjective`).

A sparse penalty can be cheated: a path can slip through a narrow peak between samples, and
PSO finds such paths, speeding the spline through the peak where samples (uniform in the
spline parameter) are far apart. So:

* the penalty samples are at least ``SAMPLES_PER_FEATURE`` per terrain feature size
  (:attr:`GaussianHills.feature_size`, the narrowest spread) of straight-line distance,
  and never fewer than ``samples`` (the paper's scenario keeps its 100);
* the returned path is judged by :func:`trajopt.check` alone; if that dense check fails,
  the planner runs again with three times the samples and the previous best among the
  particles (``max_rounds`` rounds in all), and keeps the best path: the shortest clear
  one, else the least violating one, with ``feasible = False`` said plainly.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trajopt import Environment, FeasibilityReport, LegObjective, Path, check
from trajopt.base.defaults import N_WAYPOINTS, PRESET, PSO_SAMPLES
from trajopt.base.status import Status

from ..optimisers.pso import PSOParams, PSOResult, minimize, preset

__all__ = ["LegPlan", "plan_leg", "penalty_samples", "SAMPLES_PER_FEATURE", "MAX_SAMPLES"]

#: Penalty samples per terrain feature size of straight-line distance, and the cap.
SAMPLES_PER_FEATURE = 4.0
MAX_SAMPLES = 2000

log = logging.getLogger(__name__)
Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class LegPlan:
    """A PSO-planned leg: the :class:`Path`, the optimiser's :class:`PSOResult` (of the kept
    round), the dense-check :class:`FeasibilityReport`, arc ``length``, total ``time_s`` over
    all ``rounds``, and the ``penalty_samples`` of the kept round."""

    path: Path
    result: PSOResult
    report: FeasibilityReport
    length: float
    time_s: float
    rounds: int
    penalty_samples: int
    preset: str

    @property
    def feasible(self) -> bool:
        return self.report.feasible

    @property
    def success(self) -> bool:
        return self.result.success and self.report.feasible

    # the planned-path interface (trajopt.base.planned.PlannedPath)
    @property
    def method(self) -> str:
        return "pso"

    @property
    def status(self) -> str:
        """The PSO's own status (of the kept round)."""
        return self.result.status

    @property
    def samples(self) -> np.ndarray:
        """Dense samples of :attr:`path` (:meth:`trajopt.Path.dense`)."""
        return self.path.dense()

    def seeds(self, k: int = 4, spread: float = 0.05) -> list[Path]:
        """Up to ``k`` distinct seed paths for a local refiner, best first: the returned
        path, then the swarm's personal bests in order of fitness, skipping any whose path
        lies within ``spread`` x the leg's straight length (RMS over 64 samples) of one
        already taken. Distinct personal bests are the other basins the swarm found."""
        out = [self.path]
        res = self.result
        if k <= 1 or res.pbest.size == 0:
            return out
        d = float(np.linalg.norm(self.path.end - self.path.start)) or 1.0
        taken = [self.path.sample(64)]
        for i in np.argsort(res.pbest_f, kind="stable"):
            if len(out) >= k or not np.isfinite(res.pbest_f[i]):
                break
            cand = self.path.with_waypoints(res.pbest[i].reshape(-1, 3))
            s = cand.sample(64)
            if all(np.sqrt(((s - t) ** 2).sum(axis=1).mean()) > spread * d for t in taken):
                out.append(cand)
                taken.append(s)
        return out

    def to_dict(self, samples: bool = True) -> dict[str, Any]:
        """The ``pso`` block of a ``mission.json`` leg (``docs/mission-json.md``), plus details."""
        d: dict[str, Any] = {
            "waypoints": self.path.waypoints.tolist(),
            "length": self.length,
            "time_s": self.time_s,
            "iterations": self.result.iterations,
            "converged_at": self.result.converged_at,
            "history": self.result.history.tolist(),
            "feasible": self.report.feasible,
            "min_clearance": self.report.min_clearance,
            "success": self.success,
            "status": self.result.status if self.report.feasible else Status.INFEASIBLE,
            "message": self.result.message if self.report.feasible else self.report.summary(),
            "preset": self.preset,
            "fitness": self.result.fun,
            "nfev": self.result.nfev,
            "rounds": self.rounds,
            "penalty_samples": self.penalty_samples,
            "spline": self.path.kind,
            "check": self.report.to_dict(),
        }
        if samples:
            d["samples"] = self.path.dense().tolist()
        return d


def _rank(plan: tuple[Path, FeasibilityReport]) -> tuple[int, float]:
    path, rep = plan
    return (0, path.length) if rep.feasible else (1, -rep.min_slack)


def penalty_samples(env: Environment, start: ArrayLike, end: ArrayLike, samples: int) -> int:
    """Penalty samples for the first round of a leg (see the module docstring)."""
    d = float(np.linalg.norm(np.subtract(end, start)))
    scale = env.terrain.feature_size
    need = 0 if not np.isfinite(scale) or scale <= 0 else SAMPLES_PER_FEATURE * d / scale
    return int(min(max(int(samples), int(np.ceil(need))), max(MAX_SAMPLES, int(samples))))


def plan_leg(
    env: Environment,
    start: ArrayLike,
    end: ArrayLike,
    params: str | PSOParams | None = PRESET,
    n_waypoints: int = N_WAYPOINTS,
    samples: int = PSO_SAMPLES,
    seed: int | np.random.Generator | None = None,
    max_rounds: int = 3,
    **overrides: Any,
) -> LegPlan:
    """Plan one leg ``start -> end`` with PSO (Eqs. 2-10); see the module docstring.

    ``params`` is a preset name or :class:`PSOParams`; ``overrides`` (e.g. ``particles=30``)
    change its fields. The same ``seed`` gives a bit-identical plan.
    """
    prm = preset(params, **overrides)
    rng = np.random.default_rng(seed)
    s = np.asarray(start, float)
    e = np.asarray(end, float)
    t0 = time.perf_counter()
    if np.linalg.norm(e - s) <= 1e-9:  # already there: the leg is a point, nothing to search
        path = Path.straight(s, e, n_waypoints)
        obj = LegObjective(env, s, e, n_waypoints, int(samples))
        f = float(obj(path.waypoints.reshape(1, -1))[0])
        res = PSOResult(True, Status.TRIVIAL_LEG, "start and end coincide: the leg has length 0", 0,
                        0.0, path.waypoints.ravel().copy(), f, 1, np.array([f]), 0)
        return LegPlan(path, res, check(env, path), 0.0, time.perf_counter() - t0, 0,
                       int(samples), prm.name)
    best: tuple[Path, FeasibilityReport, PSOResult, int] | None = None
    x0 = None
    n = penalty_samples(env, s, e, samples)
    rounds = 0
    while rounds < max(1, int(max_rounds)):
        rounds += 1
        obj = LegObjective(env, s, e, n_waypoints, n)
        lo, hi = obj.bounds()
        res = minimize(obj, lo, hi, prm, seed=rng, x0=x0)
        path = obj.path(res.x)
        rep = check(env, path)
        if best is None or _rank((path, rep)) < _rank((best[0], best[1])):
            best = (path, rep, res, n)
        if rep.feasible:
            break
        log.info("leg %s -> %s: dense check failed with %d penalty samples (%s); retrying",
                 s.tolist(), e.tolist(), n, rep.summary())
        x0 = res.x
        n = min(3 * n, max(MAX_SAMPLES, n))
    assert best is not None
    path, rep, res, n_used = best
    return LegPlan(path, res, rep, path.length, time.perf_counter() - t0, rounds, n_used,
                   prm.name)

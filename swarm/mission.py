"""The whole strategy of Fig. 6: locate each fire in turn, assess it, allocate UAVs, go on.

:func:`plan_mission` flies start -> F1 -> ... -> Fn in the scenario's order. Each leg is
planned by PSO (Eqs. 2-10, :func:`swarm.planner.plan_leg`) and, if asked, refined by the
CasADi/IPOPT NLP or the convex SCP (:mod:`trajopt.refine`); every path is judged by the
independent dense check. At each fire the member UAVs assess it (Eqs. 14-16) and the fleet
is allocated in proportion to F_contrl (Eq. 12), cross-checked by an exact integer
programme. The :class:`MissionResult` writes ``mission.json`` (DESIGN.md).
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from trajopt.defaults import LINE_OFFSETS, N_UAVS, PSO_SEEDS

from .allocation import fire_table
from .planner import LegPlan, plan_leg
from .scenario import Scenario

__all__ = ["Leg", "MissionResult", "plan_mission", "REFINE_METHODS"]

log = logging.getLogger(__name__)

#: Values accepted by ``plan_mission(refine=...)`` and ``fireswarm mission --refine``.
REFINE_METHODS = ("nlp", "scp", "none")
#: Where refinement starts from: the PSO seeds, and a fan of lines lifted over the terrain.
REFINE_STARTS = ("pso", "lines")
#: How many distinct PSO seeds (the best path and distinct personal bests) are refined, and
#: the lateral offsets of the lifted lines (fractions of the leg's horizontal length; 0 is
#: the straight line, the others bow out to either side), see :func:`trajopt.lifted_line`.
#: Defined once in :mod:`trajopt.defaults`; re-exported here.
__all__ += ["LINE_OFFSETS", "PSO_SEEDS"]


@dataclass(frozen=True, eq=False)
class Leg:
    """One leg: from ``source`` at ``start`` to fire ``target`` at ``end``; its PSO plan and,
    when refinement was asked, the refiner's result (a :class:`trajopt.refine.RefineResult`):
    the best of ``attempts``, one per refinement start, ``refined_from`` naming its start."""

    source: str
    target: str
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    pso: LegPlan
    refined: Any = None
    refined_from: str = "pso"
    attempts: tuple[Any, ...] = ()

    @property
    def straight(self) -> float:
        """Straight-line distance start -> end (a lower bound on any path's length)."""
        return float(np.linalg.norm(np.subtract(self.end, self.start)))

    @property
    def best_path(self):
        """The refined path when refinement succeeded and is clear, else the PSO path."""
        r = self.refined
        if r is not None and r.report.feasible:
            return r.path
        return self.pso.path

    def to_dict(self, samples: bool = True) -> dict[str, Any]:
        d: dict[str, Any] = {
            "from": list(self.start),
            "to": list(self.end),
            "source": self.source,
            "target": self.target,
            "straight": self.straight,
            "pso": self.pso.to_dict(samples),
        }
        if self.refined is not None:
            d["refined"] = self.refined.to_dict(samples)
            d["refined"]["start"] = self.refined_from
            d["refined"]["attempts"] = [
                {"start": name, "status": r.status, "success": r.success, "length": r.length,
                 "feasible": r.report.feasible, "time_s": r.time_s}
                for name, r in self.attempts]
            d["refined"]["time_s"] = sum(r.time_s for _, r in self.attempts)
        return d


@dataclass(frozen=True, eq=False)
class MissionResult:
    """The planned mission: legs in order, fire assessments/allocations, settings used."""

    scenario: Scenario
    seed: int
    legs: tuple[Leg, ...]
    table: Any = None  # swarm.allocation.FireTable: assessments and both allocations
    uavs: int = N_UAVS
    preset: str = "paper"
    refine: str = "none"
    time_s: float = 0.0

    @property
    def fires(self) -> list[dict[str, Any]]:
        """``mission.json``'s ``fires`` list: A_f, S_f, F, probability, both UAV counts."""
        return [] if self.table is None else self.table.to_dict()

    @property
    def feasible(self) -> bool:
        """Every leg's flown path (refined if clear, else PSO) passes the dense check."""
        return all(leg.refined is not None and leg.refined.report.feasible
                   or leg.pso.report.feasible for leg in self.legs)

    @property
    def length(self) -> float:
        """Total length of the flown paths."""
        return float(sum(leg.best_path.length for leg in self.legs))

    def to_dict(self, samples: bool = True) -> dict[str, Any]:
        """``mission.json`` per DESIGN.md (scenario, seed, legs, fires, uavs) plus settings."""
        return {
            "scenario": self.scenario.to_dict(),
            "seed": self.seed,
            "preset": self.preset,
            "refine": self.refine,
            "uavs": self.uavs,
            "feasible": self.feasible,
            "length": self.length,
            "time_s": self.time_s,
            "legs": [leg.to_dict(samples) for leg in self.legs],
            "fires": self.fires,
        }

    def to_json(self, samples: bool = True) -> str:
        return json.dumps(self.to_dict(samples), indent=1)

    def save(self, out_dir: str | FilePath, name: str = "mission.json") -> FilePath:
        """Write ``out_dir/mission.json`` atomically; returns its path."""
        out = FilePath(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        target = out / name
        tmp = target.with_suffix(".json.tmp")
        tmp.write_text(self.to_json())
        tmp.replace(target)
        return target


def _refine(leg: Leg, refiner: Any, env: Any, a: np.ndarray, b: np.ndarray,
            starts: tuple[str, ...], pso_seeds: int) -> Leg:
    """Refine the leg from its starts by the one multi-start driver's rules
    (:func:`trajopt.restarts.refine_starts`: the PSO's best path always, further starts
    only when clear and going round the hills another way than every start refined so far
    (one start per homotopy class), the PSO's result kept unless another is clear and
    shorter)."""
    from trajopt.restarts import line_starts, refine_starts

    labelled = []
    for name in starts:
        if name == "pso":
            labelled += [("pso" if i == 0 else f"pso#{i}", seed)
                         for i, seed in enumerate(leg.pso.seeds(pso_seeds))]
        else:
            labelled += line_starts(env, a, b, refiner.n_points, LINE_OFFSETS)
    ms = refine_starts(refiner, labelled, distinct=True)
    return replace(leg, refined=ms.best, refined_from=ms.best_label, attempts=ms.attempts)


def _leg_seeds(seed: int, n: int) -> list[np.random.Generator]:
    return [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(n)]


def plan_mission(
    scenario: Scenario,
    seed: int = 0,
    preset: str | None = None,
    refine: str | None = None,
    n_uavs: int = N_UAVS,
    refine_options: dict[str, Any] | None = None,
    refine_starts: tuple[str, ...] = REFINE_STARTS,
    pso_seeds: int = PSO_SEEDS,
    progress: Callable[[str], None] | None = None,
    **pso_overrides: Any,
) -> MissionResult:
    """Plan the whole mission of Fig. 6 on ``scenario``.

    ``preset`` defaults to the scenario's ``[planner] preset``; ``refine`` is ``"nlp"``,
    ``"scp"`` or ``None``/``"none"``. The refiner starts from each of ``refine_starts``:
    ``"pso"``, the PSO seeds (the best path and up to ``pso_seeds - 1`` distinct personal
    bests of the swarm: the basins it found, :meth:`LegPlan.seeds`), and ``"lines"``, the
    straight line lifted over the terrain and lines bowed to either side of it
    (:data:`LINE_OFFSETS`, :func:`trajopt.lifted_line`): cheap deterministic starts in the
    other basins a leg may have (a line that cannot clear the terrain under the ceiling is
    not tried, nor a start that goes round the hills the same way as one already refined:
    :func:`trajopt.restarts.refine_starts`). The leg keeps the shortest clear result (ties go to the
    PSO's best path) and records every attempt. ``experiments/pso_vs_refined.py`` measures
    what each kind of start contributes. ``n_uavs`` is the fleet to allocate. Each leg gets its own
    random stream spawned from ``seed``: the same seed gives a bit-identical mission.
    ``progress(message)`` is called as each leg finishes (the command shows it).
    Never raises for an optimiser failure: a leg that cannot be made clear says so
    (``feasible = False``) and a refiner that fails keeps the seed with ``success = False``.
    """
    method = "none" if refine in (None, "none") else str(refine)
    if method not in REFINE_METHODS:
        raise ValueError(f"refine: unknown method {refine!r} (use nlp, scp or none)")
    if isinstance(n_uavs, bool) or not isinstance(n_uavs, (int, np.integer)) or n_uavs < 1:
        raise ValueError(f"uavs: need a whole number >= 1, got {n_uavs!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: need a whole number >= 0, got {seed!r}")
    t0 = time.perf_counter()
    pl = scenario.planner
    prm_name = preset or pl.preset
    overrides = {k: v for k, v in (("particles", pl.particles), ("iterations", pl.iterations))
                 if v is not None}
    overrides.update(pso_overrides)
    env = scenario.environment
    seq = scenario.waypoints_sequence()
    rngs = _leg_seeds(int(seed), len(seq) - 1)
    refiner = None
    if method != "none":
        from trajopt.refine import make_refiner

        refiner = make_refiner(method, env, **(refine_options or {}))
        bad = [s for s in refine_starts if s not in REFINE_STARTS]
        if bad or not refine_starts or refine_starts[0] != "pso":
            raise ValueError(f"refine_starts: need 'pso' first, then any of {REFINE_STARTS}, "
                             f"got {refine_starts!r}")
    legs = []
    for (src, a), (dst, b), rng in zip(seq[:-1], seq[1:], rngs):
        plan = plan_leg(env, a, b, prm_name, n_waypoints=pl.waypoints, samples=pl.samples,
                        seed=rng, **overrides)
        leg = Leg(src, dst, tuple(map(float, a)), tuple(map(float, b)), plan)
        if refiner is not None:
            leg = _refine(leg, refiner, env, a, b, refine_starts, pso_seeds)
        legs.append(leg)
        if progress is not None:
            progress(f"{src} -> {dst}")
    # Eqs. 12, 14-16 at every fire: assessment, probability, both allocations
    table = fire_table(scenario, int(n_uavs))
    if not (table.proportional.success and table.milp.success):
        log.warning("allocation: %s / %s", table.proportional.message, table.milp.message)
    return MissionResult(scenario, int(seed), tuple(legs), table, int(n_uavs), prm_name, method,
                         time.perf_counter() - t0)

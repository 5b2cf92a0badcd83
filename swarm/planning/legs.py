"""The one leg pipeline: a leg planned from its start to its fire, and the leg it gives.

:func:`plan_one_leg` plans one leg: the environment legs are planned in
(:func:`planning_environment`: the tracking margin, a fixed wing's envelope) -> PSO (Eqs.
2-10, :func:`swarm.planning.planner.plan_leg`; coarse-to-fine on a large DEM,
:mod:`swarm.planning.coarse`) -> the refinement starts -> the refiner (CasADi/IPOPT NLP or
convex SCP, :func:`solving_refiner`, every solve Ctrl-C-deferred) -> the independent dense
check; :func:`plan_mission <swarm.strategy.mission.plan_mission>` then times the legs it flies
(:func:`_timed`). The mission (:mod:`swarm.strategy.mission`), the visiting order
(:mod:`swarm.planning.order`) and the members' dispatch (:mod:`swarm.fleet.dispatch`) all call
it; it never calls back up (docs/architecture.md). A :class:`Leg` is what it gives, with the
one flown-path rule (:func:`flown`).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from trajopt.base.defaults import LINE_OFFSETS, PSO_SEEDS, REFINE_STARTS
from trajopt.base.errors import InputError
from trajopt.base.planned import PlannedPath
from trajopt.refinement.options import RefinerOptions
from trajopt.refinement.registry import METHODS, make_refiner
from trajopt.terrains.terrain import is_dem, sample_spacing

from ..runtime.interrupt import deferring_solves, sigint_deferred
from ..scenarios.scenario import Scenario
from . import coarse
from .planner import LegPlan, plan_leg

__all__ = ["DISPATCH_NEEDS_HOVER", "EXPORT_DT", "FlownPath", "Leg", "LINE_OFFSETS", "PSO_SEEDS",
           "REFINE_STARTS", "export_dt", "flown", "flown_clear", "flown_plan",
           "plan_one_leg", "planning_environment", "solving_refiner"]

log = logging.getLogger(__name__)

#: Time step (s) of the tracks written to mission.json: at most 0.5 s apart, dense enough to
#: check speed, acceleration and separation by finite differences (docs/mission-json.md);
#: a denser grid (0.1 s) made the jacksboro mission.json 30 MB. On a DEM the step may be
#: longer, as long as no UAV moves more than one sample spacing (a quarter cell) in it:
#: :func:`export_dt`.
EXPORT_DT = 0.5

#: ``plan_mission(refine=...)`` and ``fireswarm mission --refine`` take the registered
#: refiners (:data:`trajopt.refinement.registry.METHODS`) and ``"none"``.
#: :data:`REFINE_STARTS` (where refinement starts from: the PSO seeds, and a fan of lines
#: lifted over the terrain) is defined once in :mod:`trajopt.base.defaults`; re-exported here.
#: How many distinct PSO seeds (the best path and distinct personal bests) are refined, and
#: the lateral offsets of the lifted lines (fractions of the leg's horizontal length; 0 is
#: the straight line, the others bow out to either side), see :func:`trajopt.lifted_line`.
#: Defined once in :mod:`trajopt.base.defaults`; re-exported here.
#: Why a fixed-wing fleet is not dispatched (docs/swarm.md).
DISPATCH_NEEDS_HOVER = ("the members take off vertically and hover on station: a fixed_wing "
                        "vehicle cannot, so its fleet is not dispatched")


def export_dt(scenario: Any) -> float:
    """The tracks' time step in mission.json: :data:`EXPORT_DT`, or on a DEM the time the
    vehicle takes at full speed (the ground speed bound in the wind,
    :attr:`swarm.scenarios.scenario.Scenario.ground_speed_max`) to cross one sample spacing (a
    quarter cell), if longer."""
    spacing = sample_spacing(scenario.terrain)
    if spacing is None:
        return EXPORT_DT
    return max(EXPORT_DT, spacing * scenario.scale / scenario.ground_speed_max)



@dataclass(frozen=True, eq=False)
class FlownPath:
    """A leg's flown path (:meth:`Leg.flown_path`): ``samples (K, 3)`` (scenario units), which path
    they are (``kind``: "refined" or "pso"), and, when the refined path was passed over, the
    check that refused it (``refused``: a :class:`trajopt.FeasibilityReport`, else None)."""

    kind: str
    samples: np.ndarray
    refused: Any = None


def _samples_of(p: PlannedPath) -> np.ndarray:
    """Dense samples of a planned path (LegPlan, RefineResult or a loaded PathRecord)."""
    return np.asarray(p.samples, float)


def _stored_verdict(p: PlannedPath) -> bool:
    return bool(p.report.feasible)


def flown(leg: Any) -> str:
    """Which path ``leg`` flies, by the verdicts stored with its paths: ``"refined"`` when
    it has a refined path and that path is clear, else ``"pso"`` (docs/exports.md, "The
    flown path"). The one rule: :attr:`Leg.flown`, :attr:`Leg.best_path`,
    :attr:`MissionResult.feasible`, the command's "not clear" list, the order's leg costs
    and the view all apply it; :meth:`Leg.flown_path` applies it with "clear" judged again."""
    r = leg.refined
    return "refined" if r is not None and _stored_verdict(r) else "pso"


def flown_plan(leg: Any) -> Any:
    """The planned path ``leg`` flies (:func:`flown`): its refined result or its PSO plan."""
    return leg.refined if flown(leg) == "refined" else leg.pso


def flown_clear(leg: Any) -> bool:
    """Whether the path ``leg`` flies (:func:`flown`) is clear by its stored verdict."""
    return _stored_verdict(flown_plan(leg))


@dataclass(frozen=True, eq=False)
class Leg:
    """One leg: from ``source`` at ``start`` to fire ``target`` at ``end``; its PSO plan and,
    when refinement was asked, the refiner's result (a
    :class:`trajopt.refinement.refine_result.RefineResult`): the best of ``attempts``, one per
    refinement start, ``refined_from`` naming its start."""

    source: str
    target: str
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    pso: LegPlan
    refined: Any = None
    refined_from: str = "pso"
    attempts: tuple[Any, ...] = ()
    trajectory: Any = None  # trajopt.Trajectory of the flown path (best_path); or, read
    #                         back from mission.json, a swarm.strategy.missionfile.TimedPath
    limits: Any = None      # trajopt.LimitReport: the finite-difference check of it
    refine_time_s: float | None = None  # the whole refinement: starts built, checked, refined
    energy_wh: float | None = None  # Wh to fly the trajectory (swarm.planning.endurance.leg_energy)

    @property
    def flown(self) -> str:
        """Which path is flown by the verdicts stored with the paths (:func:`flown`)."""
        return flown(self)

    @property
    def refine_seconds(self) -> float:
        """Seconds the leg's refinement took: every start built, checked and refined (the
        attempts' own times leave out the building and the first check of each start)."""
        if self.refine_time_s is not None:
            return float(self.refine_time_s)
        return float(sum(r.time_s for _, r in self.attempts))

    @property
    def duration(self) -> float:
        """Seconds to fly the leg (0 when it was not timed)."""
        return 0.0 if self.trajectory is None else self.trajectory.duration

    def flown_path(self, env: Any = None) -> FlownPath:
        """The flown path: the refined path when there is one and it is clear, else the PSO
        path (docs/exports.md, "The flown path").

        With ``env`` (an :class:`trajopt.Environment`) "clear" is judged here, by the dense
        check of the straight segments between the samples
        (:func:`trajopt.feasibility.route.check_polyline`, spacing following the terrain), never by
        the verdict stored with the path; without it, by the stored verdict (:attr:`flown`).
        """
        r = self.refined
        if env is None or r is None:
            return FlownPath(flown(self), _samples_of(flown_plan(self)))
        s = _samples_of(r)
        from trajopt.feasibility.route import check_polyline

        rep, _ = check_polyline(env, s, self.start, self.end)
        if rep.feasible:
            return FlownPath("refined", s)
        return FlownPath("pso", _samples_of(self.pso), rep)

    @property
    def straight(self) -> float:
        """Straight-line distance start -> end (a lower bound on any path's length)."""
        return float(np.linalg.norm(np.subtract(self.end, self.start)))

    @property
    def best_path(self):
        """The flown path (:func:`flown`): the refined path when it is clear, else the PSO
        path."""
        return flown_plan(self).path

    def to_dict(self, samples: bool = True, spacing: float | None = None) -> dict[str, Any]:
        """``spacing``: the samples' spacing (a heightmap's quarter cell, via
        :func:`trajopt.base.path.export_samples`); None keeps each path's own default."""
        from trajopt.base.path import export_samples

        own = samples and spacing is None
        d: dict[str, Any] = {
            "from": list(self.start),
            "to": list(self.end),
            "source": self.source,
            "target": self.target,
            "straight": self.straight,
            "pso": self.pso.to_dict(own),
        }
        if samples and not own:
            d["pso"]["samples"] = export_samples(self.pso.path, spacing).tolist()
        if self.refined is not None:
            d["refined"] = self.refined.to_dict(own)
            if samples and not own:
                d["refined"]["samples"] = export_samples(self.refined.path, spacing).tolist()
            d["refined"]["start"] = self.refined_from
            d["refined"]["attempts"] = [
                {"start": name, "status": r.status, "success": r.success, "length": r.length,
                 "feasible": r.report.feasible, "time_s": r.time_s}
                for name, r in self.attempts]
            d["refined"]["time_s"] = self.refine_seconds
        if self.trajectory is not None:
            d["flown"] = self.flown
            d["duration"] = self.duration
            d["trajectory"] = self.trajectory.to_dict()
            if self.limits is not None:
                d["trajectory"]["check"] = self.limits.to_dict()
        if self.energy_wh is not None:
            d["energy_wh"] = self.energy_wh
        return d


def _refine(leg: Leg, refiner: Any, env: Any, a: np.ndarray, b: np.ndarray,
            starts: tuple[str, ...], pso_seeds: int) -> Leg:
    """Refine the leg from its starts by the one multi-start driver's rules
    (:func:`trajopt.refinement.restarts.refine_starts`: the PSO's best path always, further starts
    only when clear and going round the hills another way than every start refined so far
    (one start per homotopy class), the PSO's result kept unless another is clear and
    shorter)."""
    from trajopt.refinement.restarts import line_starts, refine_starts

    t0 = time.perf_counter()
    seeds: list[tuple[str, Any]] = []
    offsets: tuple[float, ...] = ()
    for name in starts:
        if name == "pso":
            seeds += [("pso" if i == 0 else f"pso#{i}", seed)
                      for i, seed in enumerate(leg.pso.seeds(pso_seeds))]
        else:
            offsets = LINE_OFFSETS
    # on a heightmap the lifted lines are the fallback for a leg whose PSO seeds did not
    # refine clear: each costs a full NLP on rough ground (docs/real-terrain.md). Built
    # lazily: most legs never need them.
    near, wide = ((), offsets) if is_dem(env.terrain) else (offsets, ())

    def fallback():
        yield from line_starts(env, a, b, refiner.n_points, wide)

    # on a large DEM (swarm.planning.coarse) the one corridor refinement is the leg's; elsewhere the
    # kept path is finished along the leg
    along = (is_dem(env.terrain) and env.terrain.envelope is not None
             and not coarse.is_large(env))
    ms = refine_starts(refiner, seeds + line_starts(env, a, b, refiner.n_points, near),
                       distinct=True, fallback=fallback(), polish=not along)
    best, label, attempts = ms.best, ms.best_label, tuple(ms.attempts)
    if best is not None and along:
        # on a DEM the kept path is finished on a finer upper surface along the leg instead
        # of the polish (trajopt.refinement.alongtrack; kept when proven clear here and shorter)
        from trajopt.refinement.alongtrack import refine_along

        with sigint_deferred():  # its solves, like the refiner's (swarm.runtime.interrupt)
            best = refine_along(env, best, refiner.method, n_points=refiner.n_points)
        attempts = tuple((lab, best if r is ms.best else r) for lab, r in attempts)
    if env.envelope is not None:
        # a fixed wing: the straight chord keeps any turn and climb limit, so the NLP starts
        # inside the envelope and only has to lift the path clear (measured: from the
        # lifted lines, which climb steeply, IPOPT often ends at its iteration limit)
        from trajopt.base.path import Path

        r = refiner.solve(Path.straight(a, b, refiner.n_points - 2, kind="bspline"))
        attempts = (("straight", r), *attempts)
        if r.report.feasible and (best is None or not best.report.feasible
                                  or r.length < best.length * (1 - 1e-7)):
            best, label = r, "straight"
    return replace(leg, refined=best, refined_from=label, attempts=attempts,
                   refine_time_s=time.perf_counter() - t0)


def planning_environment(scenario: Scenario, tracking_margin: bool = True):
    """The environment legs are planned in: the scenario's, with the clearance raised by the
    vehicle's ``tracking_margin`` (metres, / ``scale`` in units) when ``tracking_margin``, so
    that the flown vehicle, off the plan by up to that much, still keeps the nominal
    clearance. The ramp at the endpoints follows the scenario's ``clearance_ramp`` rule.
    A fixed wing's turn radius and climb angle come with it (:mod:`trajopt.feasibility.envelope`):
    the NLP refinement keeps them and the dense check reports them."""
    from trajopt.feasibility.envelope import FlightEnvelope
    from trajopt.feasibility.environment import Environment

    env = scenario.environment
    extra = scenario.vehicle.tracking_margin / scenario.scale if tracking_margin else 0.0
    envelope = FlightEnvelope.from_vehicle(scenario.vehicle, scenario.scale)
    if extra == 0.0 and envelope is None:
        return env
    ramp = scenario.planner.clearance_ramp if extra else env.ramp
    return Environment(env.terrain, env.workspace, env.clearance + extra, ramp, envelope)


def _timed(leg: Leg, scenario: Scenario) -> Leg:
    from trajopt.base.path import export_samples
    from trajopt.motion.timing import time_parametrize

    # the flown path at the spacing of mission.json's own samples (MissionResult.to_dict):
    # path.dense() on analytic terrain, a quarter cell on a DEM (path.dense()'s absolute
    # 0.2 units there gave 31,000 knots on a 6 km leg, 58 MB of mission.json)
    path = leg.best_path
    spacing = sample_spacing(scenario.terrain)
    samples = path.dense() if spacing is None else export_samples(path, spacing)
    # knots at most 0.5 s apart, or on a DEM at most one sample spacing (the same rule as
    # the dispatch's tracks)
    # in the scenario's wind, the airspeed limit (ground velocity = air velocity + wind)
    traj = time_parametrize(samples, scenario.vehicle, scenario.scale,
                            max_dt=export_dt(scenario), **scenario.in_wind)
    if not traj.solver.success:
        log.warning("leg %s -> %s: %s", leg.source, leg.target, traj.solver.message)
    from .endurance import leg_energy

    return replace(leg, trajectory=traj, limits=traj.check(scenario.vehicle,
                                                           **scenario.in_wind),
                   energy_wh=leg_energy(traj, scenario))


def _leg_seeds(seed: int, n: int) -> list[np.random.Generator]:
    return [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(n)]


def plan_one_leg(
    scenario: Scenario,
    source: str,
    start: Any,
    target: str,
    end: Any,
    seed: int | np.random.Generator | np.random.SeedSequence = 0,
    preset: str | None = None,
    refine: str | None = None,
    refine_options: Mapping[str, Any] | RefinerOptions | None = None,
    refine_starts: tuple[str, ...] = REFINE_STARTS,
    pso_seeds: int = PSO_SEEDS,
    env: Any = None,
    tracking_margin: bool = True,
    **pso_overrides: Any,
) -> Leg:
    """One leg ``start -> end`` planned exactly as :func:`plan_mission` plans each of its legs
    (PSO by :func:`swarm.planning.planner.plan_leg` with the scenario's ``[planner]`` settings, then
    the same refinement from the same starts); for callers that need legs the mission does not
    fly (the visiting order's leg matrix, the members' dispatch). The environment is the
    mission's, :func:`planning_environment` (``tracking_margin`` as there), unless ``env``
    is given. The leg is not timed (:func:`plan_mission` times the legs it flies)."""
    method = _method(refine)
    _check_starts(refine_starts, method)
    pl = scenario.planner
    overrides = {k: v for k, v in (("particles", pl.particles), ("iterations", pl.iterations))
                 if v is not None}
    overrides.update(pso_overrides)
    env = planning_environment(scenario, tracking_margin) if env is None else env
    a = np.asarray(start, float)
    b = np.asarray(end, float)
    rng = np.random.default_rng(seed)
    # large DEMs (swarm.planning.coarse): PSO on a decimated grid, judged on the full one
    large = coarse.is_large(env)
    plan = plan_leg(coarse.pso_environment(env), a, b, preset or pl.preset,
                    n_waypoints=pl.waypoints, samples=pl.samples, seed=rng, **overrides)
    if large:
        plan = coarse.recheck(env, plan)
    leg = Leg(source, target, tuple(map(float, a)), tuple(map(float, b)), plan)
    if method == "none":
        return leg
    if large:
        # one start (the PSO's best path), refined in the leg's corridor: each NLP in a
        # corridor of ~10^6 nodes costs 5-15 s here; the other starts never won on the
        # measured tile. The verdict is the dense check on the full grid again.
        cenv = coarse.corridor_environment(env, plan.seeds(1))
        leg = _refine(leg, solving_refiner(method, cenv, refine_options), cenv, a, b,
                      refine_starts, 1)
        return replace(leg, refined=coarse.recheck(env, leg.refined))
    return _refine(leg, solving_refiner(method, env, refine_options), env, a, b,
                   refine_starts, pso_seeds)


def _method(refine: str | None) -> str:
    method = "none" if refine in (None, "none") else str(refine)
    if method != "none" and method not in METHODS:
        raise InputError(f"refine: unknown method {refine!r} "
                         f"(use {', '.join(METHODS)} or none)")
    return method


def _check_starts(refine_starts: tuple[str, ...], method: str) -> None:
    bad = [s for s in refine_starts if s not in REFINE_STARTS]
    if method != "none" and (bad or not refine_starts or refine_starts[0] != "pso"):
        raise InputError(f"refine_starts: need 'pso' first, then any of {REFINE_STARTS}, "
                         f"got {refine_starts!r}")


def solving_refiner(method: str, env: Any,
                    refine_options: Mapping[str, Any] | RefinerOptions | None = None) -> Any:
    """The refiner every leg is refined with (:func:`trajopt.refinement.registry.make_refiner`,
    cached per environment and options), each of its solves and polishes run with Ctrl-C deferred
    (:class:`swarm.runtime.interrupt.deferring_solves`): the mission's legs, the order's leg matrix
    and the dispatch's routes all come here through :func:`plan_one_leg`."""
    return deferring_solves(make_refiner(method, env, refine_options))

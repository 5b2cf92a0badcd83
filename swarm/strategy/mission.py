"""The whole strategy of Fig. 6: locate each fire in turn, assess it, allocate UAVs, go on.

:func:`plan_mission` flies start -> F1 -> ... -> Fn in the scenario's order. Each leg is
planned by :func:`plan_one_leg`, the one leg pipeline the order and the dispatch also use:
PSO (Eqs. 2-10, :func:`swarm.planning.planner.plan_leg`; coarse-to-fine on a large DEM,
:mod:`swarm.planning.coarse`) and, if asked, refinement by the CasADi/IPOPT NLP or the convex SCP
(:mod:`trajopt.refinement.nlp`, :mod:`trajopt.refinement.scp`, driven by
:mod:`trajopt.refinement.refiner`); every path is
judged by the independent dense check. At each fire the member UAVs assess it (Eqs.
14-16) and the fleet is allocated in proportion to F_contrl (Eq. 12), cross-checked by an
exact integer programme. Each leg's flown path is then timed under the scenario's
``[vehicle]`` limits (:func:`trajopt.motion.timing.time_parametrize`;
docs/vehicle-and-trajectories.md). The :class:`MissionResult` writes ``mission.json``
(schema 3; ``docs/mission-json.md``).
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

from trajopt.base.defaults import LINE_OFFSETS, N_UAVS, PSO_SEEDS
from trajopt.base.errors import InputError
from trajopt.terrains.terrain import is_dem, sample_spacing

from ..fires.allocation import fire_table
from ..planning import coarse
from ..planning.planner import LegPlan, plan_leg
from ..runtime.interrupt import deferring_solves, sigint_deferred
from ..scenarios.scenario import Scenario
from .missionfile import MISSION_SCHEMA

__all__ = ["FlownPath", "Leg", "MissionResult", "flown", "flown_clear", "flown_plan",
           "plan_mission", "plan_one_leg",
           "planning_environment",
           "REFINE_METHODS"]

log = logging.getLogger(__name__)

#: Values accepted by ``plan_mission(refine=...)`` and ``fireswarm mission --refine``.
REFINE_METHODS = ("nlp", "scp", "none")
#: Where refinement starts from: the PSO seeds, and a fan of lines lifted over the terrain.
REFINE_STARTS = ("pso", "lines")
#: How many distinct PSO seeds (the best path and distinct personal bests) are refined, and
#: the lateral offsets of the lifted lines (fractions of the leg's horizontal length; 0 is
#: the straight line, the others bow out to either side), see :func:`trajopt.lifted_line`.
#: Defined once in :mod:`trajopt.base.defaults`; re-exported here.
__all__ += ["LINE_OFFSETS", "PSO_SEEDS"]
#: Why a fixed-wing fleet is not dispatched (docs/swarm.md).
DISPATCH_NEEDS_HOVER = ("the members take off vertically and hover on station: a fixed_wing "
                        "vehicle cannot, so its fleet is not dispatched")


@dataclass(frozen=True, eq=False)
class FlownPath:
    """A leg's flown path (:meth:`Leg.flown_path`): ``samples (K, 3)`` (scenario units), which path
    they are (``kind``: "refined" or "pso"), and, when the refined path was passed over, the
    check that refused it (``refused``: a :class:`trajopt.FeasibilityReport`, else None)."""

    kind: str
    samples: np.ndarray
    refused: Any = None


def _samples_of(p: Any) -> np.ndarray:
    """Dense samples of a planned path (LegPlan / RefineResult) or a loaded PathRecord."""
    s = getattr(p, "samples", None)
    return np.asarray(s if s is not None else p.path.dense(), float)


def _stored_verdict(p: Any) -> bool:
    rep = getattr(p, "report", None)
    return bool(rep.feasible if rep is not None else getattr(p, "feasible", False))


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
    :class:`trajopt.refinement.refine_result.RefineResult`):
    the best of ``attempts``, one per refinement start, ``refined_from`` naming its start."""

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
        the
        verdict stored with the path; without it, by the stored verdict (:attr:`flown`).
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


@dataclass(frozen=True, eq=False)
class MissionResult:
    """The planned mission: legs in order, fire assessments/allocations, settings used."""

    scenario: Scenario
    seed: int
    legs: tuple[Leg, ...]
    table: Any = None  # swarm.fires.allocation.FireTable: assessments and both allocations
    uavs: int = N_UAVS
    preset: str = "paper"
    refine: str = "none"
    time_s: float = 0.0
    planning_clearance: float | None = None  # clearance the legs were planned with (units)
    flights: tuple[Any, ...] = ()  # read back: mission.json's dispatch entries
    #                                (swarm.strategy.missionfile.DispatchRecord)
    schema: int = MISSION_SCHEMA  # the schema it was written in (read back: 1, 2 or 3)
    min_per_fire: int = 0
    order: Any = None  # swarm.planning.order.Order: the locator's visiting order
    dispatch: Any = None  # swarm.fleet.dispatch.Dispatch: the members' flights, deconflicted
    cycles: tuple[dict[str, Any], ...] = ()  # read back (schema 3): mission.json's cycles

    @property
    def duration(self) -> float:
        """Seconds from the locator's take-off to its arrival at the last fire (Fig. 6): its
        legs' flight times plus, at every fire before the last, the ``[fleet] assess_time``
        it spends assessing that fire before it flies on (the dispatch's locator timeline
        is the same clock; docs/swarm.md)."""
        if not self.legs:
            return 0.0
        return self.leg_starts[-1] + self.legs[-1].duration

    @property
    def leg_starts(self) -> list[float]:
        """Seconds from the locator's take-off at which each leg starts (the mission clock):
        the legs before it flown, and the ``[fleet] assess_time`` hover at each fire they
        reached. The dispatch's tracks and ``locator`` in mission.json keep this clock."""
        at = self.scenario.fleet.assess_time
        out, t = [], 0.0
        for leg in self.legs:
            out.append(t)
            t += leg.duration + at
        return out

    @classmethod
    def from_dict(cls, d: Any, source: str = "mission.json",
                  base_dir: Any = None) -> MissionResult:
        """A mission from ``mission.json``'s object (schema 1, 2 or 3), every field it uses
        validated: :class:`swarm.strategy.missionfile.MissionFormatError` (a ValueError) names the
        field path and value otherwise. Loaded legs hold
        :class:`swarm.strategy.missionfile.PathRecord` paths (samples and stored verdicts); ask
        :meth:`Leg.flown_path` for the flown path. ``table`` is not rebuilt (None);
        ``base_dir`` (the file's folder) resolves a DEM file the scenario names relatively."""
        from .missionfile import mission_from_dict

        return mission_from_dict(d, source, base_dir)

    not_assessed: str | None = None  # why the fires could not be assessed (a DEM fire
    # without outline): mission.json then marks every fire "assessed": false


    @property
    def fires(self) -> list[dict[str, Any]]:
        """``mission.json``'s ``fires`` list: A_f, S_f, F, probability, both UAV counts."""
        if self.table is None and self.not_assessed is not None:
            return [{"name": f.name, "assessed": False, "reason": self.not_assessed}
                    for f in self.scenario.fires]
        return [] if self.table is None else self.table.to_dict()

    @property
    def feasible(self) -> bool:
        """Every leg's flown path (refined if clear, else PSO) passes the dense check."""
        return all(flown_clear(leg) for leg in self.legs)

    @property
    def length(self) -> float:
        """Total length of the flown paths."""
        return float(sum(leg.best_path.length for leg in self.legs))

    def to_dict(self, samples: bool = True) -> dict[str, Any]:
        """``mission.json`` (``docs/mission-json.md``: scenario, seed, legs, fires, uavs) plus
        settings."""
        frame = self.scenario.frame
        d = {
            "schema": MISSION_SCHEMA,
            "scenario": self.scenario.to_dict(),
            **({} if frame is None else {"geo": frame.to_dict()}),
            "seed": self.seed,
            "preset": self.preset,
            "refine": self.refine,
            "uavs": self.uavs,
            "min_per_fire": self.min_per_fire,
            "feasible": self.feasible,
            "length": self.length,
            "time_s": self.time_s,
            "legs": self._legs_dict(samples),
            "fires": self.fires,
            **self._swarm_dict(),
        }
        if any(leg.trajectory is not None for leg in self.legs):
            d["duration"] = self.duration
        if any(leg.energy_wh is not None for leg in self.legs):
            from ..planning.endurance import locator_energy

            d["energy"] = {"locator": locator_energy(self)[1]}
        if self.planning_clearance is not None:
            d["planning"] = {"clearance": self.planning_clearance,
                             "nominal_clearance": self.scenario.environment.clearance,
                             "tracking_margin_m": self.scenario.vehicle.tracking_margin}
        return d

    def _legs_dict(self, samples: bool) -> list[dict[str, Any]]:
        """``legs``, each with its ``energy_wh`` and the locator's ``battery_arrive`` (the
        state of charge on arrival at its fire, docs/mission-json.md) when timed."""
        out = [leg.to_dict(samples, sample_spacing(self.scenario.terrain)) for leg in self.legs]
        if any(leg.energy_wh is not None for leg in self.legs):
            from ..planning.endurance import locator_energy

            for d, e in zip(out, locator_energy(self)[0]):
                d.update(e)
        return out

    def _swarm_dict(self) -> dict[str, Any]:
        """``order``, ``order_detail`` and, when dispatched, ``dispatch``, ``covered``,
        ``locator``, ``separation`` (docs/swarm.md)."""
        names = [leg.target for leg in self.legs]
        d: dict[str, Any] = {"order": names}
        if self.order is not None:
            d["order_detail"] = self.order.to_dict()
        if self.dispatch is not None:
            from ..fleet.dispatch import export_dt

            d.update(self.dispatch.to_dict(export_dt(self.scenario)))
        return d

    def to_json(self, samples: bool = True) -> str:
        return json_text(self.to_dict(samples))

    def save(self, out_dir: str | FilePath, name: str = "mission.json") -> FilePath:
        """Write ``out_dir/mission.json`` atomically; returns its path.

        The text goes to a temporary file of a unique name in the same folder, which then
        replaces the target in one step (``os.replace``): a reader sees the old file or the
        new one, never half of one; two runs writing at once each replace it whole; an
        interrupt leaves the old file and no temporary behind."""
        from ..runtime.fileio import write_atomic

        out = FilePath(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        return write_atomic(out / name, self.to_json())


def _leaf(x: Any) -> bool:
    """A number, string, bool or None, or a list of them: written on one line."""
    if isinstance(x, (list, tuple)):
        return all(not isinstance(y, (dict, list, tuple)) for y in x)
    return not isinstance(x, dict)


def json_text(obj: Any, level: int = 0) -> str:
    """``obj`` as JSON text, indented one space per level like ``json.dumps(obj, indent=1)``
    except that a list of numbers, or of short lists of numbers (a point, a track of
    samples), is one line. The same values, written with the same ``repr`` of each float
    (NaN and infinities as ``json`` writes them); those lines go through ``json``'s C
    encoder, which an ``indent`` turns off: a paper mission's ``mission.json`` is 1.7 MB
    instead of 2.5 and takes 90 ms to write instead of 145 (measured)."""
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        pad = "\n" + " " * (level + 1)
        body = ("," + pad).join(
            # a key as json writes it (a number or None becomes a string)
            f"{json.dumps(k) if isinstance(k, str) else json.dumps({k: 0})[1:-4]}: "
            f"{json_text(v, level + 1)}" for k, v in obj.items())
        return "{" + pad + body + "\n" + " " * level + "}"
    if isinstance(obj, (list, tuple)):
        if not obj:
            return "[]"
        if all(_leaf(x) for x in obj):
            return json.dumps(obj)
        pad = "\n" + " " * (level + 1)
        return "[" + pad + ("," + pad).join(json_text(v, level + 1) for v in obj) + "\n" + \
            " " * level + "]"
    return json.dumps(obj)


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
    if getattr(env, "envelope", None) is not None:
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
    the
    NLP refinement keeps them and the dense check reports them."""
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
    from ..fleet.dispatch import export_dt

    spacing = sample_spacing(scenario.terrain)
    samples = path.dense() if spacing is None else export_samples(path, spacing)
    # knots at most 0.5 s apart, or on a DEM at most one sample spacing (the same rule as
    # the dispatch's tracks)
    # in the scenario's wind, the airspeed limit (ground velocity = air velocity + wind)
    traj = time_parametrize(samples, scenario.vehicle, scenario.scale,
                            max_dt=export_dt(scenario), **scenario.in_wind)
    if not traj.solver.success:
        log.warning("leg %s -> %s: %s", leg.source, leg.target, traj.solver.message)
    from ..planning.endurance import leg_energy

    return replace(leg, trajectory=traj, limits=traj.check(scenario.vehicle,
                                                           **scenario.in_wind),
                   energy_wh=leg_energy(traj, scenario))


def _prefetch_shared(scenario: Scenario, n_uavs: int, seed: int, method: str, n_jobs: int,
                     dask: str | None, refine_options: dict[str, Any] | None,
                     leg_s: float) -> Any:
    """The dispatch's shared routes (:func:`swarm.fleet.dispatch.start_shared`) started on the
    workers now, so that they are planned while the locator's other legs are, when at the
    pace of its first leg (``leg_s`` seconds) they would take more than
    :data:`swarm.runtime.parallel.POOL_WORTH`; else None (the dispatch plans them, in this process
    if they are few)."""
    from ..fleet.dispatch import _shared_jobs, start_shared
    from ..runtime.parallel import POOL_WORTH, n_workers

    routes = sum(len(b) for b in _shared_jobs(scenario, n_uavs))
    if not dask and (n_workers(n_jobs) == 1 or leg_s * routes < POOL_WORTH):
        return None
    return start_shared(scenario, n_uavs, seed, method, n_jobs=n_jobs, dask=dask,
                        refine_options=refine_options)


def _leg_summary(leg: Leg, i: int, n: int, method: str) -> str:
    """One line on a planned leg, for the log and the command's progress."""
    p = leg.pso
    text = f"leg {i}/{n} {leg.source} -> {leg.target}: PSO {p.length:.2f}"
    if leg.refined is not None:
        r = leg.refined
        text += (f", {method} {r.length:.2f} (from {leg.refined_from}, "
                 f"{len(leg.attempts)} starts)")
    clear = flown_clear(leg)
    t = p.time_s + leg.refine_seconds
    return text + (", clear" if clear else ", NOT CLEAR") + f" ({t:.2f} s)"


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
    refine_options: dict[str, Any] | None = None,
    refine_starts: tuple[str, ...] = REFINE_STARTS,
    pso_seeds: int = PSO_SEEDS,
    env: Any = None,
    tracking_margin: bool = True,
    **pso_overrides: Any,
) -> Leg:
    """One leg ``start -> end`` planned exactly as :func:`plan_mission` plans each of its legs
    (PSO by :func:`swarm.planning.planner.plan_leg` with the scenario's ``[planner]`` settings, then
    the
    same refinement from the same starts); for callers that need legs the mission does not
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
    if method not in REFINE_METHODS:
        raise InputError(f"refine: unknown method {refine!r} (use nlp, scp or none)")
    return method


def _check_starts(refine_starts: tuple[str, ...], method: str) -> None:
    bad = [s for s in refine_starts if s not in REFINE_STARTS]
    if method != "none" and (bad or not refine_starts or refine_starts[0] != "pso"):
        raise InputError(f"refine_starts: need 'pso' first, then any of {REFINE_STARTS}, "
                         f"got {refine_starts!r}")


def solving_refiner(method: str, env: Any, refine_options: dict[str, Any] | None = None
                    ) -> Any:
    """The refiner every leg is refined with (:func:`trajopt.refinement.registry.make_refiner`,
    cached
    per environment and options), each of its solves and polishes run with Ctrl-C deferred
    (:class:`swarm.runtime.interrupt.deferring_solves`): the mission's legs, the order's leg matrix
    and the dispatch's routes all come here through :func:`plan_one_leg`."""
    from trajopt.refinement.registry import make_refiner

    return deferring_solves(make_refiner(method, env, **(refine_options or {})))


def plan_mission(
    scenario: Scenario,
    seed: int = 0,
    preset: str | None = None,
    refine: str | None = None,
    n_uavs: int | None = None,
    refine_options: dict[str, Any] | None = None,
    refine_starts: tuple[str, ...] = REFINE_STARTS,
    pso_seeds: int = PSO_SEEDS,
    progress: Callable[[str], None] | None = None,
    tracking_margin: bool = True,
    timing: bool = True,
    min_per_fire: int = 0,
    order: str = "given",
    dispatch: bool = False,
    n_jobs: int = -1,
    dask: str | None = None,
    energy: bool = True,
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
    :func:`trajopt.refinement.restarts.refine_starts`). The leg keeps the shortest clear result
    (ties go to the
    PSO's best path) and records every attempt. ``experiments/pso_vs_refined.py`` measures
    what each kind of start contributes. ``n_uavs`` is the fleet to allocate. Each leg gets its own
    random stream spawned from ``seed``: the same seed gives a bit-identical mission.
    ``progress(message)`` is called as each leg finishes (the command shows it).
    With ``tracking_margin`` (default) legs are planned and refined in
    :func:`planning_environment`: clearance + the vehicle's tracking margin; ``False`` plans
    at the scenario's own clearance (the paper's numbers). With ``timing`` (default) each
    leg's flown path gets its minimum-time :class:`trajopt.Trajectory` under the
    scenario's vehicle and the finite-difference check of its limits.
    ``progress(message)`` is called once the fires are assessed and as each leg finishes,
    with a one-line summary (``"leg 2/5 F1 -> F2: PSO 43.63, nlp 39.37 (from pso), clear"``;
    the command shows it). ``min_per_fire`` is the allocation's minimum of UAVs per fire.
    The fires are assessed and the fleet allocated before any leg is planned, so a
    scenario whose fires cannot be allocated fails at once (:class:`swarm.fires.fire.FireError`).
    Never raises for an optimiser failure: a leg that cannot be made clear says so
    (``feasible = False``) and a refiner that fails keeps the seed with ``success = False``.

    ``n_uavs`` defaults to the scenario's ``[fleet] size``. ``order`` is the locator's
    visiting order (:mod:`swarm.planning.order`): ``"given"`` (file order, the paper's) or
    ``"shortest"`` (the open TSP path over the planned leg lengths; its legs are the ones
    flown). ``dispatch=True`` then plans every member's timed, deconflicted flight from its
    base to its station (:func:`swarm.fleet.dispatch.dispatch`, docs/swarm.md). ``n_jobs`` /
    ``dask`` parallelise the leg matrix and the dispatch's plans (joblib; a dask scheduler
    address). ``energy`` (default) dispatches under the battery: a member is sent only if
    it can fly out, hold station and come back with the reserve, the assignment minimising
    the sorties' energies (:func:`swarm.fleet.dispatch.dispatch`); ``False`` is energy-blind.
    """
    if n_uavs is None:
        n_uavs = scenario.fleet.size
    method = _method(refine)
    if isinstance(n_uavs, bool) or not isinstance(n_uavs, (int, np.integer)) or n_uavs < 1:
        raise InputError(f"uavs: need a whole number >= 1, got {n_uavs!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed: need a whole number >= 0, got {seed!r}")
    from ..planning.order import ORDERS, plan_order
    from .preflight import check_mission

    if order not in ORDERS:
        raise InputError(f"order: unknown order {order!r} (use given or shortest)")

    # what the mission will need, estimated before anything is allocated (swarm.strategy.preflight)
    check_mission(scenario, int(n_uavs), dispatch, order, timing, tracking_margin)
    _check_starts(refine_starts, method)
    t0 = time.perf_counter()
    prm_name = preset or scenario.planner.preset
    env = planning_environment(scenario, tracking_margin)
    seq = scenario.waypoints_sequence()
    rngs = _leg_seeds(int(seed), len(seq) - 1)
    # Eqs. 12, 14-16 at every fire: assessment, probability, both allocations (first: an
    # assessment that cannot be allocated is an input error, found before the planning)
    table, not_assessed = None, None
    dem_fires = [f.name for f in scenario.fires if getattr(scenario.terrain, "frame", None)
                 is not None and not any(getattr(f, k, None) is not None
                                         for k in ("perimeter", "perimeter_latlon", "area"))]
    if dem_fires:  # a DEM fire without outline: planned, but not assessed (never a height sum)
        not_assessed = (f"fires {', '.join(dem_fires)} on a georeferenced DEM have no outline: "
                        "give them `perimeter_latlon`, `perimeter` or `area` "
                        "(docs/real-terrain.md)")
        log.warning("fires not assessed: %s", not_assessed)
    else:
        table = fire_table(scenario, int(n_uavs), min_per_fire)
    if table is not None and not (table.proportional.success and table.milp.success):
        log.warning("allocation: %s / %s", table.proportional.message, table.milp.message)
    if progress is not None:
        progress(f"assessed {len(scenario.fires)} fires, allocated {int(n_uavs)} UAVs")
    visit, matrix = plan_order(scenario, order, int(seed), n_jobs=n_jobs, dask=dask,
                               preset=prm_name, refine=method, refine_options=refine_options,
                               refine_starts=refine_starts, pso_seeds=pso_seeds,
                               tracking_margin=tracking_margin, **pso_overrides)
    if matrix is not None:  # the legs were planned for the order: fly those (below)
        seq, rngs = [], []
    legs = []
    n_legs = len(seq) - 1
    prefetched = None  # the dispatch's shared routes, started on the workers after one leg
    dispatching = dispatch and table is not None and not scenario.vehicle.fixed_wing
    for (src, a), (dst, b), rng in zip(seq[:-1], seq[1:], rngs):
        t_leg = time.perf_counter()
        leg = plan_one_leg(scenario, src, a, dst, b, seed=rng, preset=prm_name, refine=method,
                           refine_options=refine_options, refine_starts=refine_starts,
                           pso_seeds=pso_seeds, env=env, **pso_overrides)
        if timing:
            leg = _timed(leg, scenario)
        legs.append(leg)
        if dispatching and len(legs) == 1:
            prefetched = _prefetch_shared(scenario, int(n_uavs), int(seed), method, n_jobs,
                                          dask, refine_options, time.perf_counter() - t_leg)
        msg = _leg_summary(leg, len(legs), n_legs, method)
        log.debug("%s", msg)
        if progress is not None:
            progress(msg)
    if matrix is not None:  # the order's legs, planned in its matrix
        idx = {name: i for i, name in enumerate(matrix.names)}
        names = ["start", *visit.names]
        legs = [matrix.legs[(idx[a], idx[b])] for a, b in zip(names[:-1], names[1:])]
        if timing:
            legs = [_timed(leg, scenario) for leg in legs]
    result = MissionResult(scenario, int(seed), tuple(legs), table, int(n_uavs), prm_name,
                           method, time.perf_counter() - t0, env.clearance,
                           min_per_fire=int(min_per_fire), not_assessed=not_assessed,
                           order=visit)
    if dispatch and table is None:
        log.warning("dispatch skipped: the fires are not assessed (%s)", not_assessed)
    elif dispatch and scenario.vehicle.fixed_wing:
        log.warning("dispatch skipped: %s", DISPATCH_NEEDS_HOVER)
    elif dispatch:
        from ..fleet.dispatch import dispatch as plan_dispatch

        if progress is not None:
            progress(f"dispatching {int(n_uavs)} UAVs")
        fleet = plan_dispatch(result, n_jobs=n_jobs, dask=dask, refine_options=refine_options,
                              prefetched=prefetched, energy=energy)
        result = replace(result, dispatch=fleet, time_s=time.perf_counter() - t0)
    return result

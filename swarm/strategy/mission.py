"""The whole strategy of Fig. 6: locate each fire in turn, assess it, allocate UAVs, go on.

:func:`plan_mission` flies start -> F1 -> ... -> Fn in the scenario's order. Each leg is
planned by :func:`swarm.planning.legs.plan_one_leg`, the one leg pipeline the order and the
dispatch also use: PSO (Eqs. 2-10, :func:`swarm.planning.planner.plan_leg`; coarse-to-fine on
a large DEM, :mod:`swarm.planning.coarse`) and, if asked, refinement by the CasADi/IPOPT NLP
or the convex SCP (:mod:`trajopt.refinement.nlp`, :mod:`trajopt.refinement.scp`, driven by
:mod:`trajopt.refinement.refiner`); every path is judged by the independent dense check.
At each fire the member UAVs assess it (Eqs. 14-16) and the fleet is allocated in proportion
to F_contrl (Eq. 12), cross-checked by an exact integer programme. Each leg's flown path is
then timed under the scenario's ``[vehicle]`` limits
(:func:`trajopt.motion.timing.time_parametrize`; docs/vehicle-and-trajectories.md). The
:class:`swarm.strategy.missionfile.MissionResult` writes ``mission.json`` (schema 3;
``docs/mission-json.md``).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from trajopt.refinement.options import RefinerOptions

from ..fires.allocation import fire_table
from ..planning.legs import (
    DISPATCH_NEEDS_HOVER,
    Leg,
    _leg_seeds,
    _timed,
    flown_clear,
    plan_one_leg,
    planning_environment,
)
from ..scenarios.scenario import Scenario
from .missionfile import MissionResult
from .options import MissionOptions

__all__ = ["plan_mission"]

log = logging.getLogger(__name__)


def _prefetch_shared(scenario: Scenario, n_uavs: int, seed: int, method: str, n_jobs: int,
                     dask: str | None, refine_options: RefinerOptions | None,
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


def plan_mission(
    scenario: Scenario,
    options: MissionOptions | None = None,
    *,
    progress: Callable[[str], None] | None = None,
    **kwargs: Any,
) -> MissionResult:
    """Plan the whole mission of Fig. 6 on ``scenario`` as ``options`` say
    (:class:`swarm.strategy.options.MissionOptions`, the one set of options the command also
    builds). The keywords are a convenience: ``plan_mission(sc, seed=0, refine="nlp",
    particles=30)`` is ``plan_mission(sc, MissionOptions.from_kwargs(...))`` (with
    ``options`` too, they change it); an unknown keyword is an
    :class:`trajopt.base.errors.InputError` naming it.

    ``preset`` defaults to the scenario's ``[planner] preset``; ``refine`` is ``"nlp"``,
    ``"scp"`` or ``None``/``"none"``. The refiner starts from each of ``refine_starts``:
    ``"pso"``, the PSO seeds (the best path and up to ``pso_seeds - 1`` distinct personal
    bests of the swarm: the basins it found, :meth:`LegPlan.seeds`), and ``"lines"``, the
    straight line lifted over the terrain and lines bowed to either side of it
    (:data:`LINE_OFFSETS`, :func:`trajopt.lifted_line`): cheap deterministic starts in the
    other basins a leg may have (a line that cannot clear the terrain under the ceiling is
    not tried, nor a start that goes round the hills the same way as one already refined:
    :func:`trajopt.refinement.restarts.refine_starts`). The leg keeps the shortest clear result
    (ties go to the PSO's best path) and records every attempt. ``experiments/pso_vs_refined.py``
    measures what each kind of start contributes. ``n_uavs`` is the fleet to allocate. Each leg gets
    its own random stream spawned from ``seed``: the same seed gives a bit-identical mission.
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
    o = (MissionOptions.from_kwargs(**kwargs) if options is None
         else options.updated(**kwargs))
    n_uavs = scenario.fleet.size if o.n_uavs is None else o.n_uavs
    method = o.refine
    from ..planning.order import plan_order
    from .preflight import check_mission

    # what the mission will need, estimated before anything is allocated (swarm.strategy.preflight)
    check_mission(scenario, int(n_uavs), o.dispatch, o.order, o.timing, o.tracking_margin)
    t0 = time.perf_counter()
    prm_name = o.preset or scenario.planner.preset
    env = planning_environment(scenario, o.tracking_margin)
    seq = scenario.waypoints_sequence()
    rngs = _leg_seeds(int(o.seed), len(seq) - 1)
    # Eqs. 12, 14-16 at every fire: assessment, probability, both allocations (first: an
    # assessment that cannot be allocated is an input error, found before the planning)
    table, not_assessed = None, None
    dem_fires = [f.name for f in scenario.fires if scenario.terrain.frame is not None
                 and not any(getattr(f, k, None) is not None
                             for k in ("perimeter", "perimeter_latlon", "area"))]
    if dem_fires:  # a DEM fire without outline: planned, but not assessed (never a height sum)
        not_assessed = (f"fires {', '.join(dem_fires)} on a georeferenced DEM have no outline: "
                        "give them `perimeter_latlon`, `perimeter` or `area` "
                        "(docs/real-terrain.md)")
        log.warning("fires not assessed: %s", not_assessed)
    else:
        table = fire_table(scenario, int(n_uavs), o.min_per_fire)
    if table is not None and not (table.proportional.success and table.milp.success):
        log.warning("allocation: %s / %s", table.proportional.message, table.milp.message)
    if progress is not None:
        progress(f"assessed {len(scenario.fires)} fires, allocated {int(n_uavs)} UAVs")
    visit, matrix = plan_order(scenario, o.order, int(o.seed), n_jobs=o.n_jobs, dask=o.dask,
                               preset=prm_name, refine=method, refine_options=o.refine_options,
                               refine_starts=o.refine_starts, pso_seeds=o.pso_seeds,
                               tracking_margin=o.tracking_margin, **dict(o.pso))
    if matrix is not None:  # the legs were planned for the order: fly those (below)
        seq, rngs = [], []
    legs = []
    n_legs = len(seq) - 1
    prefetched = None  # the dispatch's shared routes, started on the workers after one leg
    dispatching = o.dispatch and table is not None and not scenario.vehicle.fixed_wing
    for (src, a), (dst, b), rng in zip(seq[:-1], seq[1:], rngs):
        t_leg = time.perf_counter()
        leg = plan_one_leg(scenario, src, a, dst, b, seed=rng, preset=prm_name, refine=method,
                           refine_options=o.refine_options, refine_starts=o.refine_starts,
                           pso_seeds=o.pso_seeds, env=env, **dict(o.pso))
        if o.timing:
            leg = _timed(leg, scenario)
        legs.append(leg)
        if dispatching and len(legs) == 1:
            prefetched = _prefetch_shared(scenario, int(n_uavs), int(o.seed), method, o.n_jobs,
                                          o.dask, o.refine_options, time.perf_counter() - t_leg)
        msg = _leg_summary(leg, len(legs), n_legs, method)
        log.debug("%s", msg)
        if progress is not None:
            progress(msg)
    if matrix is not None:  # the order's legs, planned in its matrix
        idx = {name: i for i, name in enumerate(matrix.names)}
        names = ["start", *visit.names]
        legs = [matrix.legs[(idx[a], idx[b])] for a, b in zip(names[:-1], names[1:])]
        if o.timing:
            legs = [_timed(leg, scenario) for leg in legs]
    result = MissionResult(scenario, int(o.seed), tuple(legs), table, int(n_uavs), prm_name,
                           method, time.perf_counter() - t0, env.clearance,
                           min_per_fire=int(o.min_per_fire), not_assessed=not_assessed,
                           order=visit)
    if o.dispatch and table is None:
        log.warning("dispatch skipped: the fires are not assessed (%s)", not_assessed)
    elif o.dispatch and scenario.vehicle.fixed_wing:
        log.warning("dispatch skipped: %s", DISPATCH_NEEDS_HOVER)
    elif o.dispatch:
        from ..fleet.dispatch import dispatch as plan_dispatch

        if progress is not None:
            progress(f"dispatching {int(n_uavs)} UAVs")
        fleet = plan_dispatch(result, n_jobs=o.n_jobs, dask=o.dask,
                              refine_options=o.refine_options, prefetched=prefetched,
                              energy=o.energy)
        result = replace(result, dispatch=fleet, time_s=time.perf_counter() - t0)
    return result

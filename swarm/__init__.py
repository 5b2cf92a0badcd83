"""swarm: swarm intelligence and the fire mission of Yan & Chen (2024).

Modules, in the order of the paper:

* :mod:`swarm.scenarios.scenario` scenarios (Tables 1-2 built in as ``yan2024``; TOML/JSON
  files; :func:`random_scenario`), validated with one-line errors naming the key;
* :mod:`swarm.optimisers.pso` particle swarm optimisation (Eqs. 2-3), ask/tell and
  ``minimize``, presets ``paper`` (with its velocity clamp), ``constriction``, ``inertia``;
* :mod:`swarm.planning.planner` the PSO leg planner (Eqs. 2-10), judged by
  :func:`trajopt.check`;
* :mod:`swarm.optimisers.abc` the artificial bee colony (Eqs. 11-13), ask/tell and
  ``minimize``;
* :mod:`swarm.fires.fire` fire assessment A_f, S_f, F = A_f x S_f (Eqs. 14-16, Table 3) and
  the colony's identification of a fire from UAV readings;
* :mod:`swarm.fires.allocation` UAVs to fires in proportion to F (Eq. 12): largest remainder,
  the exact MILP cross-check, the onlookers' stochastic reading, per-UAV assignment;
* :mod:`swarm.strategy.mission` the whole strategy of Fig. 6, :func:`plan_mission` ->
  ``mission.json``;
* :mod:`swarm.show.figures` the paper's figures (3, 7-11); :mod:`swarm.exports.export`
  ground-station files;
* :mod:`swarm.cli` the ``fireswarm`` command.

Imports :mod:`trajopt`, never the reverse. The subpackages, in layer order (each imports
only those before it; docs/architecture.md): ``optimisers``, ``runtime``, ``spread``,
``scenarios``, ``fires``, ``planning``, ``fleet``, ``strategy``, ``exports``, ``show``, then
:mod:`swarm.cli`. The names below load through the same lazy façade as :mod:`trajopt`'s.
"""

from __future__ import annotations

from trajopt.base.lazy import lazy_exports

#: Public names and the module defining each: loaded on first use, so that
#: ``import swarm`` (and ``fireswarm --help``) costs nothing until something is planned.
_LAZY = {
    "Leg": "planning.legs", "MissionResult": "strategy.missionfile",
    "plan_mission": "strategy.mission", "MissionOptions": "strategy.options",
    "LegPlan": "planning.planner", "plan_leg": "planning.planner",
    "PRESETS": "optimisers.pso", "PSO": "optimisers.pso", "PSOParams": "optimisers.pso",
    "PSOResult": "optimisers.pso", "minimize": "optimisers.pso",
    "Fire": "scenarios.scenario", "PlannerSettings": "scenarios.scenario",
    "Scenario": "scenarios.scenario", "ScenarioError": "scenarios.scenario",
    "builtin_names": "scenarios.scenario", "load_scenario": "scenarios.scenario",
    "random_scenario": "scenarios.scenario",
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY)


__all__ = [
    "PRESETS",
    "PSO",
    "PSOParams",
    "PSOResult",
    "Fire",
    "Leg",
    "MissionOptions",
    "LegPlan",
    "MissionResult",
    "PlannerSettings",
    "Scenario",
    "ScenarioError",
    "builtin_names",
    "load_scenario",
    "minimize",
    "plan_leg",
    "plan_mission",
    "random_scenario",
]

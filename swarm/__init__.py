"""swarm: swarm intelligence and the fire mission of Yan & Chen (2024).

Scenarios (Tables 1-2, TOML/JSON, random), PSO (Eqs. 2-3), the PSO leg planner, and the
whole locate -> assess -> allocate strategy (Fig. 6) with its figures and command.
Imports :mod:`trajopt`, never the reverse.
"""

from .pso import PRESETS, PSO, PSOParams, PSOResult, minimize
from .scenario import (
    Fire,
    PlannerSettings,
    Scenario,
    ScenarioError,
    builtin_names,
    load_scenario,
    random_scenario,
)

__all__ = [
    "PRESETS",
    "PSO",
    "PSOParams",
    "PSOResult",
    "Fire",
    "PlannerSettings",
    "Scenario",
    "ScenarioError",
    "builtin_names",
    "load_scenario",
    "minimize",
    "random_scenario",
]

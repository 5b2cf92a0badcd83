"""trajopt: geometry and continuous optimisation for terrain-following UAV paths.

Terrains (Eq. 1), workspace and clearance (Eqs. 5-7), cubic B-spline paths (Eqs. 8-10) and
their length (Eq. 4), the independent dense feasibility check, and the refiners that turn a
seed path into a locally optimal one: CasADi/IPOPT (:mod:`trajopt.refinement.nlp`) and a convex SCP
on
cvxpy/OSQP (:mod:`trajopt.refinement.scp`). Knows nothing of fires or swarms.

Imports are lazy: ``import trajopt`` loads numpy and scipy only; CasADi and cvxpy are
loaded when a refiner is first used.
"""

from __future__ import annotations

import importlib
from typing import Any

from .base.path import Path, polyline_length
from .base.result import SolverResult
from .base.spline import SplineBasis, basis
from .base.status import Status
from .cost.objective import LegObjective
from .feasibility.constraints import FeasibilityReport, check, check_samples, violations
from .feasibility.environment import Environment, Workspace
from .motion.timing import TimingResult, time_parametrize
from .motion.trajectory import LimitReport, Trajectory, check_limits
from .motion.vehicle import Vehicle, VehicleError
from .terrains.terrain import GaussianHills, Heightmap, Hill, Terrain, terrain_from_dict

#: Public names loaded on first use (module that defines each).
_LAZY = {
    "NLPRefiner": "refinement.nlp",
    "SCPRefiner": "refinement.scp",
    "multistart": "refinement.restarts",
    "MultiStartResult": "refinement.restarts",
    "refine_starts": "refinement.restarts",
    "Refiner": "refinement.refiner",
    "RefineResult": "refinement.refine_result",
    "lifted_line": "refinement.starts",
    "make_refiner": "refinement.registry",
    "ClearanceMargin": "feasibility.margin",
    "Wind": "motion.wind",
    "energy_wh": "motion.energy",
}


def __getattr__(name: str) -> Any:
    mod = _LAZY.get(name)
    if mod is None:
        raise AttributeError(f"module 'trajopt' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{mod}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "ClearanceMargin",
    "Environment",
    "FeasibilityReport",
    "GaussianHills",
    "Heightmap",
    "Hill",
    "LimitReport",
    "LegObjective",
    "MultiStartResult",
    "NLPRefiner",
    "Path",
    "RefineResult",
    "Refiner",
    "SCPRefiner",
    "SolverResult",
    "SplineBasis",
    "Status",
    "Terrain",
    "TimingResult",
    "Trajectory",
    "Vehicle",
    "VehicleError",
    "Wind",
    "Workspace",
    "basis",
    "check",
    "check_limits",
    "check_samples",
    "energy_wh",
    "lifted_line",
    "make_refiner",
    "multistart",
    "polyline_length",
    "refine_starts",
    "terrain_from_dict",
    "time_parametrize",
    "violations",
]

"""trajopt: geometry and continuous optimisation for terrain-following UAV paths.

Terrains (Eq. 1), workspace and clearance (Eqs. 5-7), cubic B-spline paths (Eqs. 8-10) and
their length (Eq. 4), the independent dense feasibility check, and the refiners that turn a
seed path into a locally optimal one: CasADi/IPOPT (:mod:`trajopt.refinement.nlp`) and a convex SCP
on cvxpy/OSQP (:mod:`trajopt.refinement.scp`). Knows nothing of fires or swarms.

Imports are lazy (:func:`trajopt.base.lazy.lazy_exports`, the one mechanism of both
packages' façades): ``import trajopt`` loads nothing heavy; a name loads the module defining
it when first used, CasADi and cvxpy when a refiner is first used. The subpackages, in layer
order (each imports only those before it; docs/architecture.md): ``base``, ``terrains``,
``feasibility``, ``cost``, ``refinement``, ``motion``.
"""

from __future__ import annotations

from .base.lazy import lazy_exports

#: Public names and the module defining each (relative to this package).
_LAZY = {
    "FeasibilityReport": "feasibility.constraints", "check": "feasibility.constraints",
    "check_samples": "feasibility.constraints", "violations": "feasibility.constraints",
    "Environment": "feasibility.environment", "Workspace": "feasibility.environment",
    "ClearanceMargin": "feasibility.margin",
    "LegObjective": "cost.objective",
    "Path": "base.path", "polyline_length": "base.path",
    "SolverResult": "base.result",
    "SplineBasis": "base.spline", "basis": "base.spline",
    "Status": "base.status",
    "GaussianHills": "terrains.terrain", "Heightmap": "terrains.terrain",
    "Hill": "terrains.terrain", "Terrain": "terrains.terrain",
    "terrain_from_dict": "terrains.geo",
    "TimingResult": "motion.timing", "time_parametrize": "motion.timing",
    "LimitReport": "motion.trajectory", "Trajectory": "motion.trajectory",
    "check_limits": "motion.trajectory",
    "Vehicle": "motion.vehicle", "VehicleError": "motion.vehicle",
    "Wind": "motion.wind", "energy_wh": "motion.energy",
    "NLPRefiner": "refinement.nlp", "SCPRefiner": "refinement.scp",
    "multistart": "refinement.restarts", "MultiStartResult": "refinement.restarts",
    "refine_starts": "refinement.restarts",
    "Refiner": "refinement.refiner", "RefineResult": "refinement.refine_result",
    "lifted_line": "refinement.starts", "make_refiner": "refinement.registry",
    "register_refiner": "refinement.registry", "NlpOptions": "refinement.options",
    "ScpOptions": "refinement.options",
}

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)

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
    "NlpOptions",
    "Path",
    "RefineResult",
    "Refiner",
    "SCPRefiner",
    "ScpOptions",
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
    "register_refiner",
    "multistart",
    "polyline_length",
    "refine_starts",
    "terrain_from_dict",
    "time_parametrize",
    "violations",
]

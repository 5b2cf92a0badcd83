"""trajopt: geometry and continuous optimisation for terrain-following UAV paths.

Terrains (Eq. 1), workspace and clearance (Eqs. 5-7), cubic B-spline paths (Eqs. 8-10) and
their length (Eq. 4), the independent dense feasibility check, and the refiners that turn a
seed path into a locally optimal one: CasADi/IPOPT (:mod:`trajopt.nlp`) and a convex SCP on
cvxpy/OSQP (:mod:`trajopt.scp`). Knows nothing of fires or swarms.
"""

from .constraints import FeasibilityReport, check, check_samples, violations
from .environment import Environment, Workspace
from .objective import LegObjective
from .path import Path, polyline_length
from .result import SolverResult
from .spline import SplineBasis, basis
from .terrain import GaussianHills, Heightmap, Hill, Terrain, terrain_from_dict

__all__ = [
    "Environment",
    "FeasibilityReport",
    "GaussianHills",
    "Heightmap",
    "Hill",
    "LegObjective",
    "Path",
    "SolverResult",
    "SplineBasis",
    "Terrain",
    "Workspace",
    "basis",
    "check",
    "check_samples",
    "polyline_length",
    "terrain_from_dict",
    "violations",
]

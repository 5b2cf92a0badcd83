"""trajopt: geometry and continuous optimisation for terrain-following UAV paths.

Terrains (Eq. 1), workspace and clearance (Eqs. 5-7), cubic B-spline paths (Eqs. 8-10) and
their length (Eq. 4), the independent dense feasibility check, and the refiners that turn a
seed path into a locally optimal one: CasADi/IPOPT (:mod:`trajopt.nlp`) and a convex SCP on
cvxpy/OSQP (:mod:`trajopt.scp`). Knows nothing of fires or swarms.
"""

from .constraints import FeasibilityReport, check, check_samples, violations
from .environment import Environment, Workspace
from .nlp import NLPRefiner, multistart
from .objective import LegObjective
from .path import Path, polyline_length
from .refine import Refiner, RefineResult, lifted_line, make_refiner
from .result import SolverResult
from .scp import SCPRefiner
from .spline import SplineBasis, basis
from .terrain import GaussianHills, Heightmap, Hill, Terrain, terrain_from_dict
from .timing import TimingResult, time_parametrize
from .trajectory import LimitReport, Trajectory, check_limits
from .vehicle import Vehicle, VehicleError

__all__ = [
    "Environment",
    "FeasibilityReport",
    "GaussianHills",
    "Heightmap",
    "Hill",
    "LimitReport",
    "LegObjective",
    "NLPRefiner",
    "Path",
    "RefineResult",
    "Refiner",
    "SCPRefiner",
    "SolverResult",
    "SplineBasis",
    "Terrain",
    "TimingResult",
    "Trajectory",
    "Vehicle",
    "VehicleError",
    "Workspace",
    "basis",
    "check",
    "check_limits",
    "check_samples",
    "lifted_line",
    "make_refiner",
    "multistart",
    "polyline_length",
    "terrain_from_dict",
    "time_parametrize",
    "violations",
]

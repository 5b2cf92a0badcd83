"""Refinement of a seed path into a locally optimal, verified one (kept for its public names).

The pieces now live in modules that each do one job:

* :mod:`trajopt.refinement.refine_result` - :class:`RefineResult`, the result type;
* :mod:`trajopt.refinement.discretisation` - the fixed matrices of one problem and the objective
  scale;
* :mod:`trajopt.refinement.refiner` - :class:`Refiner`, the driver shared by the methods (the
  problem and its rounds are documented there);
* :mod:`trajopt.refinement.casadi_model` - the sampled clearance constraint as one CasADi graph;
* :mod:`trajopt.refinement.starts` - initial paths without PSO (:func:`lifted_line`);
* :mod:`trajopt.refinement.registry` - :func:`make_refiner` by name, above the methods
  (:mod:`trajopt.refinement.nlp`, :mod:`trajopt.refinement.scp`), which never import it;
* :mod:`trajopt.refinement.restarts` - the one multi-start driver (:func:`multistart`).
"""

from __future__ import annotations

from .discretisation import Discretisation, discretisation, energy, objective_scale
from .refine_result import RefineResult
from .refiner import PathConstraint, Refiner, RoundOutcome
from .registry import METHODS, make_refiner, refine
from .starts import lifted_line

__all__ = [
    "RefineResult",
    "Refiner",
    "RoundOutcome",
    "Discretisation",
    "PathConstraint",
    "discretisation",
    "energy",
    "objective_scale",
    "make_refiner",
    "refine",
    "lifted_line",
    "METHODS",
]

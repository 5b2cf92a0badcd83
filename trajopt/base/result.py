"""The result shape shared by every optimiser here (after scipy's ``OptimizeResult``)."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from .status import Status

__all__ = ["SolverResult"]


@dataclass(frozen=True)
class SolverResult:
    """Core fields of every optimiser's result: PSO, ABC, NLP, SCP and MILP alike.

    ``success`` says whether the method reached its own notion of a solution; ``status`` is a
    short machine-readable word from the one vocabulary :class:`trajopt.base.status.Status` (a
    ``str`` enum: it compares equal to, and serialises as, its word; IPOPT's return status
    for the NLP, cvxpy's for the MILP), coerced on construction; ``message`` a sentence
    for people; ``iterations`` and ``time_s`` (wall clock) what it cost. Failure is data in
    the result, never an exception.
    """

    success: bool
    status: str
    message: str
    iterations: int
    time_s: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "status", Status.of(self.status))

    def to_dict(self) -> dict[str, Any]:
        """Every field as plain JSON data (tuples and arrays as lists, numpy scalars as
        Python numbers); results with nested objects override this."""
        return {f.name: _plain(getattr(self, f.name)) for f in fields(self)}


def _plain(v: Any) -> Any:
    if isinstance(v, Status):
        return v.value
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v

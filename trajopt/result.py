"""The result shape shared by every optimiser here (after scipy's ``OptimizeResult``)."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["SolverResult"]


@dataclass(frozen=True)
class SolverResult:
    """Core fields of every optimiser's result: PSO, ABC, NLP, SCP and MILP alike.

    ``success`` says whether the method reached its own notion of a solution; ``status`` is a
    short machine-readable word (IPOPT's return status for the NLP); ``message`` a sentence
    for people; ``iterations`` and ``time_s`` (wall clock) what it cost. Failure is data in
    the result, never an exception.
    """

    success: bool
    status: str
    message: str
    iterations: int
    time_s: float

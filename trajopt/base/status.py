"""One status vocabulary for every optimiser here: PSO, ABC, NLP, SCP, multi-start and MILP.

:class:`Status` is a ``str`` enum: a member *is* its string (``Status.CONVERGED ==
"Converged"``, ``json.dumps`` writes the plain word), so ``mission.json`` and code comparing
``result.status`` with a literal keep working. Solver-native words (IPOPT's
``Solve_Succeeded``, cvxpy/HiGHS's ``optimal``) are members too, so that the word a user sees
is the solver's own and still one of a known set; :meth:`Status.of` maps any other string
to a member when it can and otherwise keeps the string (failure is data, never an error).
"""

from __future__ import annotations

from enum import Enum

__all__ = ["Status", "SUCCESS"]


class Status(str, Enum):  # noqa: UP042 - StrEnum would change str(status)
    """Every ``status`` an optimiser result of this project can carry."""

    # population optimisers (PSO, ABC)
    MAX_ITERATIONS = "max_iterations"
    MAX_NFEV = "max_nfev"
    CALLBACK = "callback"
    NO_FINITE_VALUE = "no_finite_value"
    TRIVIAL_LEG = "trivial"
    INFEASIBLE = "infeasible"
    # IPOPT's return statuses (the NLP refiner)
    SOLVE_SUCCEEDED = "Solve_Succeeded"
    SOLVED_TO_ACCEPTABLE_LEVEL = "Solved_To_Acceptable_Level"
    INFEASIBLE_PROBLEM_DETECTED = "Infeasible_Problem_Detected"
    MAXIMUM_ITERATIONS_EXCEEDED = "Maximum_Iterations_Exceeded"
    RESTORATION_FAILED = "Restoration_Failed"
    # the SCP refiner
    CONVERGED = "Converged"
    SCP_MAX_ITERATIONS = "Max_Iterations"
    TRUST_REGION_COLLAPSED = "Trust_Region_Collapsed"
    INFEASIBLE_POINT = "Infeasible_Point"
    QP_FAILED = "QP_Failed"
    # the refiners' shared driver (our checks refused the path, or nothing to do)
    TRIVIAL = "Trivial"
    DENSE_CHECK_FAILED = "Dense_Check_Failed"
    NOT_VERIFIED = "Not_Verified"
    WORSE_THAN_SEED = "Worse_Than_Seed"
    SOLVER_ERROR = "Solver_Error"
    INVALID_NUMBER = "Invalid_Number"
    INVALID_SEED = "Invalid_Seed"
    NOT_RUN = "Not_Run"
    NO_FEASIBLE_START = "No_Feasible_Start"
    BEST_OF_STARTS = "Best_Of_Starts"  # a multi-start kept a clear result (any method)
    NOT_COMPETITIVE = "Not_Competitive"  # a multi-start's refinement that could not win
    # convex / integer programmes (cvxpy words)
    OPTIMAL = "optimal"
    OPTIMAL_INACCURATE = "optimal_inaccurate"
    INFEASIBLE_INACCURATE = "infeasible_inaccurate"
    UNBOUNDED = "unbounded"
    UNBOUNDED_INACCURATE = "unbounded_inaccurate"
    USER_LIMIT = "user_limit"
    CVX_SOLVER_ERROR = "solver_error"
    UNKNOWN = "unknown"
    # the speed-profile programme (trajopt.motion.timing): the profile stops inside the path
    DEGENERATE = "degenerate"

    def __str__(self) -> str:  # f"{status}" prints the word, not "Status.X"
        return self.value

    @classmethod
    def of(cls, word: object) -> Status | str:
        """The member whose value is ``word``; an unknown word is returned unchanged."""
        try:
            return cls(str(word))
        except ValueError:
            return str(word)


#: Statuses that mean the method reached its own notion of a solution.
SUCCESS = frozenset({Status.MAX_ITERATIONS, Status.MAX_NFEV, Status.CALLBACK,
                     Status.TRIVIAL_LEG, Status.SOLVE_SUCCEEDED,
                     Status.SOLVED_TO_ACCEPTABLE_LEVEL, Status.CONVERGED, Status.TRIVIAL,
                     Status.OPTIMAL, Status.BEST_OF_STARTS})

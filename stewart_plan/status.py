"""How a numerical solve ended: one status enum for the planner, the banded QP and the smoother.

Like ruckig's ``Result``, a :class:`SolverStatus` names the outcome; its ``value`` is the
status string ``report.json`` carries, in IPOPT's spelling (``"Solve_Succeeded"``,
``"Maximum_Iterations_Exceeded"``, ...).  IPOPT's
return statuses map onto the same members (:meth:`SolverStatus.from_ipopt`; one that
has no member of its own is :attr:`SolverStatus.OTHER`, its text kept by the caller),
and so do ruckig's results (:meth:`SolverStatus.from_ruckig`).
"""
from __future__ import annotations

from enum import Enum

__all__ = ["SolverStatus"]


class SolverStatus(str, Enum):
    """The outcome of a solve; ``value`` is its status string in reports.

    A ``str`` too (equal to its value, and printed as it), so code and files that
    compare or print the status strings keep working."""

    #: converged (every solver)
    SUCCESS = "Solve_Succeeded"
    #: the plan is the reference itself: exact inversion keeps every limit, nothing solved
    REFERENCE_FEASIBLE = "reference_feasible"
    #: IPOPT: converged to its "acceptable" tolerance only
    ACCEPTABLE = "Solved_To_Acceptable_Level"
    #: the iteration limit was reached (SQP, IPOPT, banded QP)
    ITERATION_LIMIT = "Maximum_Iterations_Exceeded"
    #: banded QP: a Newton system was not positive definite
    FACTORIZATION_FAILED = "Factorization_Failed"
    #: banded QP: the solution held NaN or inf
    NON_FINITE = "Non_Finite"
    #: SQP: the constraint values or Jacobian at an iterate held NaN or inf
    NON_FINITE_CONSTRAINTS = "Non_Finite_Constraints"
    #: SQP: the QP of a step reached its iteration limit
    QP_ITERATION_LIMIT = "QP_Maximum_Iterations_Exceeded"
    #: SQP: the QP of a step failed to factorise its Newton system
    QP_FACTORIZATION_FAILED = "QP_Factorization_Failed"
    #: SQP: the QP returned a non-finite step
    QP_NON_FINITE = "QP_Non_Finite"
    #: SQP: the QP step held NaN or inf although the QP reported success
    QP_NON_FINITE_STEP = "QP_Non_Finite_Step"
    #: SQP: no step length kept the limits and lowered the merit function
    LINE_SEARCH_FAILED = "Line_Search_Failed"
    #: IPOPT: the selected rows have no feasible point
    INFEASIBLE = "Infeasible_Problem_Detected"
    #: no solver converged; the answer is the best limit-keeping iterate
    BEST_ITERATE = "best_limit_keeping_iterate"
    #: no solver converged and no iterate kept every limit
    NO_FEASIBLE_ITERATE = "no_limit_keeping_iterate"
    #: no solver found a plan within the force and power limits: the answer is the best
    #: compromise, the candidate that keeps the kinematic limits and breaks the force
    #: and power limits least
    BEST_COMPROMISE = "best_force_compromise"
    #: ruckig: the input (a target, a limit) was rejected
    INVALID_INPUT = "ErrorInvalidInput"
    #: ruckig: the target cannot be reached within the position limits
    POSITION_LIMITS = "ErrorPositionalLimits"
    #: ruckig: the profile calculation failed (execution time or synchronisation)
    CALCULATION_FAILED = "ErrorCalculation"
    #: any other failure (e.g. an IPOPT status without a member here)
    OTHER = "other"

    def __str__(self) -> str:
        return self.value

    def __format__(self, spec: str) -> str:
        return format(self.value, spec)

    @property
    def succeeded(self) -> bool:
        """True for the statuses that mean a usable, converged answer."""
        return self in (SolverStatus.SUCCESS, SolverStatus.REFERENCE_FEASIBLE)

    def qp(self) -> "SolverStatus":
        """The SQP status for a banded-QP status (``Maximum_Iterations_Exceeded`` ->
        ``QP_Maximum_Iterations_Exceeded``)."""
        return _QP_OF.get(self, SolverStatus.OTHER)

    @classmethod
    def from_ipopt(cls, text: str) -> "SolverStatus":
        """The member for an IPOPT ``return_status`` string (``OTHER`` when none)."""
        try:
            return cls(text)
        except ValueError:
            return cls.OTHER

    @classmethod
    def from_ruckig(cls, result) -> "SolverStatus":
        """The member for a ``ruckig.Result`` (Working and Finished are success)."""
        name = getattr(result, "name", str(result).split(".")[-1])
        return {"Working": cls.SUCCESS, "Finished": cls.SUCCESS,
                "ErrorInvalidInput": cls.INVALID_INPUT,
                "ErrorPositionalLimits": cls.POSITION_LIMITS,
                "ErrorExecutionTimeCalculation": cls.CALCULATION_FAILED,
                "ErrorSynchronizationCalculation": cls.CALCULATION_FAILED}.get(name, cls.OTHER)


_QP_OF = {SolverStatus.ITERATION_LIMIT: SolverStatus.QP_ITERATION_LIMIT,
          SolverStatus.FACTORIZATION_FAILED: SolverStatus.QP_FACTORIZATION_FAILED,
          SolverStatus.NON_FINITE: SolverStatus.QP_NON_FINITE}

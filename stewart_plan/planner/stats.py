"""What a planner solve reports: :class:`SolverStats` and its ``report.json`` form, and what
one receding-horizon step reports: :class:`MPCStepStats`."""
from __future__ import annotations

from dataclasses import dataclass, field

from ..status import SolverStatus

__all__ = ["SolverStats", "SolverStatus", "MPCStepStats"]

# report keys in the order of the fields (None-valued optional fields are left out)
_OPTIONAL = ("initial", "fallback", "sqp_fallback", "control_every_fallback", "qp_iterations",
             "wall_time_s", "rows", "variables", "rounds", "windows", "windows_solved",
             "windows_not_converged", "window_answers", "step_times_s", "solver", "coarse")


@dataclass(eq=False)
class SolverStats:
    """Statistics of one planner solve (a window, a receding horizon or a whole plan).

    ``status`` how it ended; ``message`` the full status text of the report when it says
    more than ``status.value`` (which solvers failed, what answer was used instead);
    ``success`` converged; ``feasible`` the answer keeps every limit (also when not
    converged); ``iterations`` SQP or IPOPT iterations (summed over fallbacks and
    windows); ``qp_iterations`` interior-point iterations of the SQP's QPs;
    ``solve_time_s``/``setup_time_s``/``wall_time_s`` s; ``rows``/``variables`` of the
    last NLP or QP; ``rounds`` row-generation rounds; ``windows`` [t_start_s, t_end_s]
    of the optimised windows; ``initial`` how the initial state was chosen;
    ``fallbacks`` (solver, status) of each solver that failed, in order (e.g.
    ``[("sqp", ITERATION_LIMIT), ("ipopt", ITERATION_LIMIT)]``); ``fallback`` the plan of
    last resort when one was used (``"ride_base_at_home"``); ``control_every_fallback``
    ``"m -> 1"`` when the planner planned again with one control point per knot;
    ``windows_solved``/``windows_not_converged``/``window_answers``/``step_times_s`` of a
    receding horizon;
    ``solver`` the solver that converged when it was the SQP (``"sqp+bandqp"``);
    ``coarse`` the SQP's first solve on one knot per control interval, when it ran.
    """

    status: SolverStatus
    success: bool
    feasible: bool = True
    iterations: int = 0
    solve_time_s: float = 0.0
    setup_time_s: float = 0.0
    message: str | None = None
    initial: dict | None = None
    fallbacks: list = field(default_factory=list)
    fallback: str | None = None
    control_every_fallback: str | None = None
    qp_iterations: int | None = None
    wall_time_s: float | None = None
    rows: int | None = None
    variables: int | None = None
    rounds: int | None = None
    windows: list | None = None
    windows_solved: int | None = None
    windows_not_converged: int | None = None
    #: a receding horizon's windows, in order: which strategy gave each one's plan
    #: ("reference_feasible", "sqp", "ipopt", or the best limit-keeping iterate's
    #: source: "sqp iteration 12", "ipopt round 2", "initial guess", "coarse plan",
    #: "known-future MPC")
    window_answers: list | None = None
    step_times_s: list | None = None
    solver: str | None = None
    #: the SQP's first solve on one knot per control interval (windows.plan_window):
    #: knots, iterations, qp_iterations, status, solve_time_s (its effort is also in
    #: the totals above)
    coarse: dict | None = None
    #: the rows the SQP ended with (knot mask (K, n_knot), interval mask (K-1,
    #: n_interval)): where the next receding-horizon window starts its row generation
    #: over the overlap; not part of the report
    selection: tuple | None = field(default=None, repr=False)
    #: where a window's answer came from when no solver converged (the best iterate's
    #: source, see window_answers); not part of the report
    answer: str | None = field(default=None, repr=False)
    #: the SQP stopped after one full, limit-keeping step at its ``probe`` (an easy
    #: problem: see :func:`.sqp.solve_sqp`); not part of the report
    easy: bool = field(default=False, repr=False)

    @property
    def text(self) -> str:
        """The status text of the report: ``message``, else the status string."""
        return self.message if self.message is not None else self.status.value

    @property
    def sqp_fallback(self) -> str | None:
        """The SQP's status string when it failed and another answer was used."""
        for solver, status in self.fallbacks:
            if solver == "sqp":
                return status.value
        return None

    def failed(self, solver: str, status: SolverStatus) -> None:
        """Record that ``solver`` failed with ``status`` (a fallback follows)."""
        self.fallbacks.append((solver, status))

    def to_dict(self) -> dict:
        """The ``solver`` dict of ``report.json``: ``status`` (text), ``success``,
        ``feasible``, ``iterations``, times, and each optional key that is set."""
        out = {"status": self.text, "success": bool(self.success),
               "feasible": bool(self.feasible), "iterations": int(self.iterations),
               "solve_time_s": float(self.solve_time_s),
               "setup_time_s": float(self.setup_time_s)}
        for key in _OPTIONAL:
            v = getattr(self, key)
            if v is not None:
                out[key] = v
        return out


@dataclass(frozen=True)
class MPCStepStats:
    """Statistics of one window of :meth:`.mpc.RecedingHorizonMPC.step`.

    ``status`` the QP solver's last exit (daqp's exit flag, or the CasADi QP's return
    status); ``success`` the last QP was solved (the window's control points are its
    answer); ``rows`` linearised limit rows of the last QP; ``qp_iterations`` active-set
    iterations (daqp only, else 0); ``qp_time_s``/``step_time_s`` s in the QPs and in the
    whole step.
    """

    status: str
    success: bool
    rows: int
    qp_time_s: float
    qp_iterations: int
    step_time_s: float

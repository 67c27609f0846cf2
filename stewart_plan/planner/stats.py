"""What a planner solve reports: :class:`SolverStats` (with :class:`InitialState` and
:class:`CoarseSolve`/:class:`CoarseTotal`) and its ``report.json`` form, and what one
receding-horizon step reports: :class:`MPCStepStats`.

All are frozen: a solver builds its statistics once (``dataclasses.replace`` makes the
next from the last), so a plan's statistics never change after it is returned."""
from __future__ import annotations

from dataclasses import dataclass, field, replace

from ..status import SolverStatus

__all__ = ["SolverStats", "SolverStatus", "MPCStepStats", "InitialState", "CoarseSolve",
           "CoarseTotal"]


@dataclass(frozen=True)
class InitialState:
    """How the plan's initial state was chosen.

    ``mode`` the ``[planner] initial`` asked for (``"auto"``, ``"reference"``,
    ``"home"``, ``"given"``); ``used`` the start the plan has (``"reference"``,
    ``"optimized"``, ``"home"``, ``"given"``); ``reason`` why, in words.
    """

    mode: str
    used: str
    reason: str

    def to_report(self) -> dict:
        """``report.json``'s ``solver.initial``."""
        return {"mode": self.mode, "used": self.used, "reason": self.reason}


@dataclass(frozen=True)
class CoarseSolve:
    """One coarse solve of a window (:mod:`.coarse`): ``knots`` of its level,
    ``iterations``/``qp_iterations`` (SQP and interior-point, including its ``coarser``
    level's), ``status`` how it ended (the SQP's status string, or ``"easy: ..."`` when
    the first step was taken whole), ``solve_time_s`` s including its set-up (None for
    a ``coarser`` level, whose time is in its parent's), ``coarser`` the level one
    coarser still that started it (a free start's), or None; ``violation`` the coarse
    plan's worst excess over a limit on its own knots (a fraction of the row's half
    range, <= 0: every limit kept), ``breaks`` that limit in words (only when lost) and
    ``lost`` whether it is beyond ``SQPSettings.coarse_lost`` (its start found no
    limit-keeping way there); these three are not part of the report."""

    knots: int
    iterations: int
    qp_iterations: int
    status: str
    solve_time_s: float | None = None
    coarser: CoarseSolve | None = None
    violation: float | None = field(default=None, repr=False, compare=False)
    breaks: str | None = field(default=None, repr=False, compare=False)
    lost: bool = field(default=False, repr=False, compare=False)

    @property
    def easy(self) -> bool:
        """The first coarse step was taken whole (the window went on to every knot)."""
        return self.status.startswith("easy")

    def to_report(self) -> dict:
        """``report.json``'s ``solver.coarse`` of a single window (keys in this order;
        ``coarser`` and ``solve_time_s`` only when set)."""
        out = {"knots": self.knots, "iterations": self.iterations,
               "qp_iterations": self.qp_iterations, "status": self.status}
        if self.coarser is not None:
            out["coarser"] = self.coarser.to_report()
        if self.solve_time_s is not None:
            out["solve_time_s"] = self.solve_time_s
        return out


@dataclass(frozen=True)
class CoarseTotal:
    """The coarse solves of a receding horizon's windows, summed: ``windows`` that ran
    one, ``easy`` how many of them went on to every knot after one step, their
    ``iterations``, ``qp_iterations`` and ``solve_time_s`` (s), and ``coarser`` the first
    window's coarser level (a free start's), or None."""

    windows: int = 0
    easy: int = 0
    iterations: int = 0
    qp_iterations: int = 0
    solve_time_s: float = 0.0
    coarser: CoarseSolve | None = None

    def add(self, one: CoarseSolve) -> CoarseTotal:
        """These totals with the window's coarse solve ``one`` added."""
        return CoarseTotal(windows=self.windows + 1, easy=self.easy + int(one.easy),
                           iterations=self.iterations + one.iterations,
                           qp_iterations=self.qp_iterations + one.qp_iterations,
                           solve_time_s=self.solve_time_s + one.solve_time_s,
                           coarser=one.coarser if one.coarser is not None else self.coarser)

    def to_report(self) -> dict:
        """``report.json``'s ``solver.coarse`` of a receding horizon."""
        out = {"windows": self.windows, "easy": self.easy, "iterations": self.iterations,
               "qp_iterations": self.qp_iterations, "solve_time_s": self.solve_time_s}
        if self.coarser is not None:
            out["coarser"] = self.coarser.to_report()
        return out

# report keys in the order of the fields (None-valued optional fields are left out)
_OPTIONAL = ("initial", "fallback", "sqp_fallback", "control_every_fallback", "qp_iterations",
             "wall_time_s", "rows", "variables", "rounds", "windows", "windows_solved",
             "windows_not_converged", "window_answers", "step_times_s", "solver", "coarse")


@dataclass(frozen=True, eq=False)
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
    initial: InitialState | None = None
    fallbacks: tuple[tuple[str, SolverStatus], ...] = ()
    fallback: str | None = None
    control_every_fallback: str | None = None
    qp_iterations: int | None = None
    wall_time_s: float | None = None
    rows: int | None = None
    variables: int | None = None
    rounds: int | None = None
    windows: tuple[tuple[float, float], ...] | None = None
    windows_solved: int | None = None
    windows_not_converged: int | None = None
    #: a receding horizon's windows, in order: which strategy gave each one's plan
    #: ("reference_feasible", "sqp", "ipopt", or the best limit-keeping iterate's
    #: source: "sqp iteration 12", "ipopt round 2", "initial guess", "coarse plan",
    #: "known-future MPC")
    window_answers: tuple[str, ...] | None = None
    step_times_s: tuple[float, ...] | None = None
    solver: str | None = None
    #: the SQP's first solve on one knot per control interval (windows.plan_window),
    #: summed over the windows of a receding horizon (its effort is also in the totals
    #: above)
    coarse: CoarseSolve | CoarseTotal | None = None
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

    def failed(self, solver: str, status: SolverStatus) -> SolverStats:
        """These statistics with ``solver`` recorded as failed with ``status`` (a fallback
        follows)."""
        return replace(self, fallbacks=self.fallbacks + ((solver, status),))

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
                out[key] = _report_value(v)
        return out


def _report_value(v):
    """A field's ``report.json`` form: typed parts by their ``to_report``, tuples as
    lists."""
    if hasattr(v, "to_report"):
        return v.to_report()
    if isinstance(v, tuple):
        return [_report_value(x) for x in v]
    return v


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

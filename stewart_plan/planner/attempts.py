"""The plan: its attempts around the windows, the start ``initial = "auto"`` chooses,
the answer of last resort, and a tool point's second plan.

:func:`plan_motion` is the planner's entry point.  :data:`PLAN_CHAIN` orders the plan's
attempts (the SQP on coarse control intervals, then one control point per knot) around
:func:`.windows.plan_window` and the receding horizon of :mod:`.windows`; a plan that no
attempt gives rides the base at home.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .. import bandqp
from ..files import knot_period, series6
from ..kinematics import Kinematics
from ..status import SolverStatus
from .between_rows import between_knot_rows
from .best_iterate import first_break
from .cost import lever_about
from .fallback import Strategy, run_chain
from .force_check import breaks_force_margins, far_from_force_limits, ride_force_check
from .initial import resolve_initial, ride_states
from .options import PlannerOptions, check_options
from .plan import Plan, judged_at, plan_from_states
from .reference import SI_TO_FILE, Reference, check_plan_arguments
from .rows import knot_model, planning_model
from .sqp import exact_problem
from .stats import InitialState, SolverStats
from .spline import initial_control_points
from .transcription import Transcription, stack_base
from .windows import StartLost, plan_window, receding

__all__ = ["plan_motion", "PLAN_CHAIN"]

# --------------------------------------------------------------------------- the plan

def _finish(kin: Kinematics, ref: Reference, base, d: np.ndarray, solver: SolverStats,
            m: int) -> Plan:
    """The plan of the control points ``d`` (ncp, 6), m knots per control interval."""
    dt = knot_period(ref.t)
    prob = Transcription(knot_model(kin.platform, forces=False), PlannerOptions(), dt, ref,
                         stack_base(base),
                         d, np.zeros(d.shape[0], bool), m)
    return plan_from_states(kin, ref, base, prob.states(d), solver, d)


def _plan_breaks(kin: Kinematics, ref: Reference, base, d, m: int,
                 opts: PlannerOptions) -> str | None:
    """The worst limit the plan of control points ``d`` (ncp, 6), m knots per control
    interval, breaks at its knots and knot intervals (:func:`.best_iterate.first_break`),
    or None when it keeps every limit (or has no finite points: the plan rides the base)."""
    if d is None or not np.all(np.isfinite(d)):
        return None
    dt = knot_period(ref.t)
    model = planning_model(kin.platform, opts)
    prob = Transcription(model, opts, dt, ref, stack_base(base), d,
                         np.zeros(d.shape[0], bool), m,
                         between=between_knot_rows(model.platform, opts, dt))
    exact = exact_problem(prob)
    return first_break(exact, exact.evaluate(d, jacobian=False)[1])


def _ride_plan(kin: Kinematics, ref: Reference, base, solver: SolverStats,
               opts: PlannerOptions | None = None) -> Plan:
    """The plan of last resort: ride the base at home (every leg at mid-stroke, at rest),
    which keeps every kinematic limit whatever the base does.  The base's accelerations
    load the locked legs, so it is checked against the force and power limits: when it
    breaks them, nothing kept them and ``feasible`` is False."""
    Y = ride_states(kin, base)
    broken = None if opts is None else ride_force_check(kin, base, Y, opts, ref.t)
    message = f"{solver.text}; fell back to riding the base at home (legs at mid-stroke)"
    if broken is not None:
        message += f", which breaks {broken}: no plan keeps the force limits"
    solver = replace(solver, success=False, feasible=broken is None, message=message,
                     fallback="ride_base_at_home")
    return plan_from_states(kin, ref, base, Y, solver, None)


def _plan_once(kin, base, reference: Reference, opts: PlannerOptions, dev0: np.ndarray,
               free_start: bool, m: int, ipopt_fallback: bool, last_resort: bool = True,
               abandon: bool = False):
    """One attempt with m knots per control interval: (control points or None, stats, m);
    ``last_resort``: the known-future MPC is a candidate answer of windows no solver
    converges on (the last attempt's); ``abandon``: a lost fixed start raises
    :class:`.windows.StartLost` (:func:`.windows.plan_window`)."""
    o = replace(opts, control_every=m, ipopt_fallback=ipopt_fallback)
    dt = knot_period(reference.t)
    d_init = initial_control_points(dev0, m * dt)
    if o.horizon and o.horizon < (reference.t.size - 1) * dt:
        d, st = receding(kin, base, reference, o, d_init, free_start, last_resort, abandon)
    else:
        d, st = plan_window(kin, reference, base, o, d_init, free_start=free_start,
                            last_resort=last_resort, abandon=abandon)
    return d, st, m


@dataclass
class _Planning:
    """The state of one plan's attempts (:data:`PLAN_CHAIN`); ``m`` the options' knots
    per control interval; ``abandon`` see :func:`.windows.plan_window`."""

    kin: Kinematics
    base: Any
    reference: Reference
    opts: PlannerOptions
    dev0: np.ndarray
    free_start: bool
    m: int
    abandon: bool = False
    free_tried: bool = False        # the optimizer's start was tried (and broke a limit)
    tried: list = field(default_factory=list)
    first: tuple | None = None      # the attempt on the control intervals (d, stats, m)
    answer: tuple | None = None     # (control points (ncp, 6) or None, statistics, m)

    def attempt(self, m: int, ipopt_fallback: bool, last_resort: bool = True):
        return _plan_once(self.kin, self.base, self.reference, self.opts, self.dev0,
                          self.free_start, m, ipopt_fallback, last_resort, self.abandon)


def _on_intervals(p: _Planning) -> bool:
    """The SQP on the options' control intervals, without IPOPT or the known-future MPC:
    its plan when it converges."""
    p.first = p.attempt(p.m, False, False)
    if p.first[1].success:
        p.answer = p.first
        return True
    return False


def _on_every_knot(p: _Planning) -> bool:
    """Coarse control intervals react late to a limit met a few knots into a window;
    when the SQP cannot cope, plan again with one control point per knot (IPOPT and the
    known-future MPC its windows' fallbacks).  Should that give no answer, the first
    attempt's limit-keeping one, and why the second gave none."""
    first = p.first
    d, stats, m = p.attempt(1, p.opts.ipopt_fallback)
    stats = replace(stats, control_every_fallback=f"{first[2]} -> 1",
                    solve_time_s=stats.solve_time_s + first[1].solve_time_s)  # both attempts
    if (d is None or not stats.feasible) and first[0] is not None and first[1].feasible:
        # the coarse attempt kept the limits
        d, m = first[0], first[2]
        stats = replace(stats, status=first[1].status, feasible=True,
                        message=f"{first[1].text}; with one control point per knot: "
                                f"{stats.text}")
    p.answer = d, stats, m
    return True


def _as_configured(p: _Planning) -> bool:
    """The options' control intervals and solvers, every fallback of the windows'."""
    p.answer = p.attempt(p.m, p.opts.ipopt_fallback)
    return True


#: the plan's attempts in order (:func:`plan_motion`): with coarse control intervals
#: under the SQP, the SQP alone on them, then one control point per knot with every
#: window fallback (:data:`WINDOW_CHAIN`); otherwise the options as they are.  When no
#: attempt gives finite control points, or the plan holds NaN, the plan rides the base
#: at home (:func:`_ride_plan`), which keeps every limit
PLAN_CHAIN = (
    Strategy("sqp on the control intervals", lambda p: p.m > 1 and p.opts.solver == "sqp",
             _on_intervals),
    Strategy("one control point per knot", lambda p: p.first is not None, _on_every_knot),
    Strategy("as configured", lambda p: p.first is None, _as_configured),
)


def plan_motion(kin: Kinematics, base, reference: Reference, options: PlannerOptions | None = None,
                initial="auto", source=None) -> Plan:
    """Plan the upper world trajectory over the horizon.

    ``base``: the lower platform on the knot grid, with ``pose``, ``rate``, ``acc``
    (K, 6) (e.g. ``motion.Trajectory``); ``reference``: :class:`Reference` on the
    same grid; ``initial``: the upper state at the first knot, ``"auto"`` (default:
    the reference's own state when it and the plan from it keep every limit, otherwise
    the optimizer chooses it), ``"reference"`` (strict), ``"home"`` (legs at mid-stroke at rest,
    riding the base) or an (18,) state (pose, rate, acc); ``source`` names the problem
    file in errors.  Runs single-shot, or receding-horizon when ``options.horizon`` > 0
    (overlapping windows sharing control points).

    Always answers with a plan that keeps every limit: when the solvers do not converge
    it is their best limit-keeping iterate, else the platform riding the base at home;
    ``plan.solver.success`` is then False and its status says what happened.  A plan
    the solver ends beyond a limit (from a fixed start, or under ``"auto"`` when a start
    the optimizer chooses does no better) has ``plan.solver.feasible`` False, and its
    status names the limit.  Raises
    :class:`StewartInputError` only for bad input (shapes, NaN, a strict start that
    breaks a limit).

    BLAS runs on one thread meanwhile: the planner's BLAS calls are small, and an idle
    OpenBLAS thread spins on another core (two planners run at once took 1.6x as long
    each, 1.03-1.18x on one thread; the MPC and the operability records do the same).
    """
    from threadpoolctl import threadpool_limits
    try:
        with threadpool_limits(limits=1, user_api="blas"):
            return _plan_motion(kin, base, reference, options, initial, source)
    finally:
        bandqp.release_workspace()     # the QPs' arrays, kept between their solves


def _plan_motion(kin, base, reference: Reference, options, initial, source) -> Plan:
    check_plan_arguments(base, reference, options, source)
    opts = options or PlannerOptions()
    check_options(opts, kin.platform, source)
    K = reference.t.size
    for name, arr in (("base.pose", base.pose), ("base.rate", base.rate), ("base.acc", base.acc),
                      ("reference.pose", reference.pose), ("reference.rate", reference.rate),
                      ("reference.acc", reference.acc)):
        series6(arr, K, name, source, row_name="knot")
    judged = reference
    if reference.tool_point is not None or opts.tool_point is not None:
        # plan the centre's reference; the cost acts at the reference's tool point
        opts = replace(opts, tool_point=None if reference.tool_point is None
                       else tuple(float(v) for v in reference.tool_point))
        reference = reference.centre()
    plan = judged_at(_plan_centre(kin, base, reference, opts, initial, source), judged)
    if opts.tool_point is not None:
        plan = _about_the_plan(kin, base, reference, judged, opts, initial, source, plan)
    return plan


def _about_the_plan(kin, base, centre: Reference, judged: Reference, opts, initial, source,
                    first: Plan) -> Plan:
    """Plan a tool point once more with its cost linearised about the first plan's angles
    (so the cost sees the point's second-order motion, ``c (1 - cos Δθ)``, where the plan
    gives way in rotation); the second plan is kept when it keeps the limits as well and
    holds the point better (its weighted residual's sum of squares is lower)."""
    if first.solver.status is SolverStatus.REFERENCE_FEASIBLE:
        return first
    lever = lever_about(centre.pose[:, 3:6], first.upper[:, 3:6], opts.tool_point)
    if not np.all(np.isfinite(lever)) or np.abs(lever[:, 3:]).max() < 1e-7:
        return first
    about = Reference(centre.t, centre.pose, centre.rate, centre.acc, lever=lever)
    second = judged_at(_plan_centre(kin, base, about, opts, initial, source), judged)
    W = np.asarray(opts.weights, float) * SI_TO_FILE

    def cost(p: Plan) -> float:
        return float(np.sum((p.residual * W) ** 2))
    both = {name: (getattr(second.solver, name) or 0.0) + (getattr(first.solver, name) or 0.0)
            for name in ("solve_time_s", "wall_time_s")}      # the work of both plans
    keep = second if (second.solver.feasible or not first.solver.feasible) \
        and cost(second) < cost(first) else first
    return replace(keep, solver=replace(keep.solver, **both))


def _plan_good(p: _Planning, opts) -> bool:
    """The attempts of ``p`` gave finite control points that keep every limit."""
    d, st, m = p.answer
    return d is not None and bool(np.all(np.isfinite(d))) and st.feasible \
        and _plan_breaks(p.kin, p.reference, p.base, d, m, opts) is None


def _with_effort(stats: SolverStats, *others) -> SolverStats:
    """``stats`` with the iterations and solve time of ``others`` (statistics or coarse
    solves) added."""
    return replace(stats, solve_time_s=stats.solve_time_s + sum(o.solve_time_s or 0.0
                                                                for o in others),
                   iterations=stats.iterations + sum(o.iterations for o in others),
                   qp_iterations=(stats.qp_iterations or 0)
                   + sum(o.qp_iterations or 0 for o in others))


def _free_start(p: _Planning) -> _Planning:
    """The attempts of ``p``'s plan from a start the optimizer chooses, run."""
    q = _Planning(p.kin, p.base, p.reference, p.opts, np.zeros(18), True, p.m)
    run_chain(PLAN_CHAIN, q)
    return q


def _optimized(reference: Reference, broken: str) -> InitialState:
    """The report's initial state when ``"auto"`` left the reference's state because the
    plan from it breaks ``broken``."""
    return InitialState(
        mode="auto", used="optimized",
        reason=f"the reference's state at t = {float(reference.t[0]):g} s keeps every "
               f"limit, but the plan from it breaks {broken}; the planner chose the start")


def _after_lost_start(p: _Planning, lost: StartLost, init_info: InitialState, opts):
    """Under ``initial = "auto"`` the coarse plan from the reference's state broke a limit,
    so the plan from it would too (random__r098: 356 interior-point iterations on every
    knot to a plan 0.5 deg beyond a joint limit): the optimizer chooses the start at
    once, and only should that plan break a limit is the reference's state planned in
    full.  (The attempts whose answer is the plan's, with ``abandon`` off; the initial
    state's report.)"""
    q = _free_start(p)
    if _plan_good(q, opts):
        d, st, m = q.answer
        q.answer = d, _with_effort(st, lost.coarse), m
        return q, _optimized(p.reference, lost.coarse.breaks or "a limit")
    fixed = _Planning(p.kin, p.base, p.reference, p.opts, p.dev0, False, p.m)
    run_chain(PLAN_CHAIN, fixed)
    d, st, m = fixed.answer
    fixed.answer = d, _with_effort(st, lost.coarse, q.answer[1]), m
    fixed.free_tried = True
    return fixed, init_info


def _plan_centre(kin, base, reference: Reference, opts, initial, source) -> Plan:
    dt = knot_period(reference.t)
    y0, init_info = resolve_initial(kin, base, reference, initial, source, opts)
    free_start = y0 is None
    dev0 = np.zeros(18) if free_start else y0 - reference.state(0)
    t_start = time.perf_counter()
    # Far from the force limits the plan is solved without force rows (their values and
    # Jacobians are most of a knot's work), then checked against them: a plan that
    # breaks their margins is solved again with them
    lazy = opts.force_rows and far_from_force_limits(kin, base, reference, opts)
    auto_fixed = not free_start and init_info.mode == "auto"
    p = _Planning(kin, base, reference, replace(opts, force_rows=not lazy), dev0,
                  free_start, opts.knots_per_interval(dt), abandon=auto_fixed)
    try:
        run_chain(PLAN_CHAIN, p)
    except StartLost as lost:
        p, init_info = _after_lost_start(p, lost, init_info, opts)
    d, stats, m = p.answer
    if lazy and d is not None and np.all(np.isfinite(d)) and breaks_force_margins(
            kin, reference, base, d, m, opts):
        first = stats
        p = _Planning(kin, base, reference, opts, p.dev0, p.free_start,
                      opts.knots_per_interval(dt), free_tried=p.free_tried)
        run_chain(PLAN_CHAIN, p)
        d, stats, m = p.answer
        stats = replace(stats, solve_time_s=stats.solve_time_s + first.solve_time_s)
    broken = _plan_breaks(kin, reference, base, d, m, opts) if stats.feasible and \
        stats.status is not SolverStatus.REFERENCE_FEASIBLE else None
    if broken is not None and auto_fixed and not p.free_start and not p.free_tried:
        # The SQP can end on a vanishing step within its line search's slack beyond a
        # limit: from a start that keeps every limit but heads out of one (a joint angle)
        # faster than the plan from it turns back.  "auto" promises a start from which
        # the plan keeps every limit, so the optimizer chooses one
        q = _free_start(p)
        if _plan_good(q, opts):
            init_info = _optimized(reference, broken)
            d, st2, m = q.answer
            stats, broken = _with_effort(st2, stats), None
    if broken is not None:
        stats = replace(stats, feasible=False,
                        message=f"{stats.text}; the plan breaks {broken}" + (
                            f" (from the {init_info.used} start; [planner] initial = "
                            f"\"auto\" lets the planner choose it)"
                            if init_info.mode != "auto" else ""))
    stats = replace(stats, initial=init_info, wall_time_s=time.perf_counter() - t_start)
    if d is None or not np.all(np.isfinite(d)):
        return _ride_plan(kin, reference, base, stats, opts)
    if not stats.feasible and broken is None and ride_force_check(
            kin, base, ride_states(kin, base), opts, reference.t) is None:
        # a compromise beyond the force limits, where riding the base keeps every limit
        stats = replace(stats, message=f"{stats.text}; riding the base at home keeps the "
                                       f"force limits")
        return _ride_plan(kin, reference, base, stats, opts)
    plan = _finish(kin, reference, base, d, stats, m)
    if not (np.all(np.isfinite(plan.upper)) and np.all(np.isfinite(plan.legs.acceleration))):
        stats = replace(stats, message=f"{stats.text}; the plan held NaN")
        return _ride_plan(kin, reference, base, stats, opts)
    return plan

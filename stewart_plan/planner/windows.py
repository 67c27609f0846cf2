"""Planning: exact inversion where it keeps the limits, optimised windows where it does
not, the receding horizon, and the answer of last resort.

:func:`plan_motion` is the entry point; :func:`plan_window` solves one window (the whole
horizon single-shot, or one receding-horizon window): it finds where exact inversion
breaks a limit, frees the control points there (plus buffers), builds the initial
guess, and runs the window's solver chain (:data:`.fallback.WINDOW_CHAIN`: SQP, IPOPT,
the known-future MPC, the best limit-keeping candidate); :data:`PLAN_CHAIN` orders the
plan's attempts around it.  The problem itself is stated in
:mod:`stewart_plan.planner.transcription`.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .. import bandqp
from ..files import knot_period, series6
from ..intervals import dilate, run_bounds
from ..kinematics import Kinematics
from ..status import SolverStatus
from .coarse import coarse_solve
from .initial import base_window, resolve_initial, ride_states
from .fallback import WINDOW_CHAIN, Strategy, WindowRun, run_chain
from .known_future import mpc_through_window
from .options import PlannerOptions, check_options
from .plan import Plan, judged_at, plan_from_states
from .cost import lever_about
from .reference import SI_TO_FILE, Reference, check_plan_arguments
from .between_rows import between_knot_rows
from .force_check import breaks_force_margins, far_from_force_limits, ride_force_check
from .guess import initial_guess
from .rows import KNOT_CP, knot_model, planning_model
from .sqp import BestIterate, exact_problem, violation_mask
from .best_iterate import first_break
from .stats import CoarseTotal, InitialState, SolverStats
from .spline import initial_control_points, n_control_points
from .transcription import Transcription, stack_base

__all__ = ["plan_motion", "plan_window"]

# --------------------------------------------------------------------------- one window

def _free_points(probe: Transcription, g0, opts: PlannerOptions, free_start: bool):
    """(knots exact inversion breaks a limit at (K,), free knots (K,), free control
    points (ncp,)): windows around the bad knots plus ``buffer`` s each side."""
    knot_v, jerk_v = violation_mask(probe, g0, 1.0)
    bad_knots = knot_v.any(axis=1)
    bad_knots[:-1] |= jerk_v.any(axis=1)
    if probe.stop is not None:      # no limit-keeping stop from an end: free it
        bad_knots[probe.stop.k[probe.stop_violation(g0) > 1.0]] = True
    if free_start:
        bad_knots[0] = True
    if opts.windows:
        free_knots = dilate(bad_knots, int(round(opts.buffer / probe.dt)))
    else:
        free_knots = np.ones(probe.K, bool)
    free_cp = np.zeros(probe.ncp, bool)
    for i in range(KNOT_CP):
        free_cp[probe.cps[free_knots, i]] = True
    free_cp[:3] = free_start
    return bad_knots, free_knots, free_cp


def run_solvers(prob: Transcription, g0, x, sel_k, sel_j, level: float,
                 stats: SolverStats, guess: np.ndarray | None = None, known_future=None,
                 restart=None):
    """The window's solver chain (:data:`WINDOW_CHAIN`): (control points (ncp, 6) or
    None, statistics).  ``x`` the start (the coarse plan, when there is one; ``guess``
    then the initial guess, a candidate answer too); ``known_future``: a callable
    returning control points (ncp, 6) or None, and statistics
    (:func:`.known_future.mpc_through_window`), or None; ``restart``: a callable
    returning the SQP's second start (x, sel_k, sel_j), or None."""
    opts = prob.opts
    half = prob.with_options(opts.scaled_margins(0.5))
    best = BestIterate(prob, exact_problem(prob))
    if guess is not None:
        best.offer(guess, "initial guess")
    best.offer(x, "initial guess" if guess is None else "coarse plan")
    run = WindowRun(prob, half, best, g0, x, sel_k, sel_j, level, stats, known_future,
                    restart)
    run_chain(WINDOW_CHAIN, run)
    return run.answer


def plan_window(kin: Kinematics, ref: Reference, base, opts: PlannerOptions,
                d_init: np.ndarray, guess: np.ndarray | None = None,
                free_start: bool = False, selection: tuple | None = None,
                last_resort: bool = False,
                final: bool = True) -> tuple[np.ndarray | None, SolverStats]:
    """Solve one window; ``d_init`` (3, 6) fixes its first three control points, or,
    with ``free_start``, is only their initial guess and the optimizer chooses the
    initial state (the start of the reference is out of reach).

    ``guess`` (ncp, 6): a start for the free control points (e.g. the overlap of the
    previous receding-horizon window; NaN rows are filled), default the initial guess of
    :func:`_initial_guess`.  ``selection`` (knot mask, interval mask) over the first
    knots: rows the row generation starts with besides its own (the previous window's
    final rows over the overlap, :attr:`SolverStats.selection`).  ``last_resort``: when
    no solver converges, the receding-horizon MPC run through the window with its known
    future is a candidate answer too (:mod:`.known_future`).  ``final``: the window ends
    the horizon, so its last knot keeps a limit-keeping stop (the parking move's; a free
    start keeps the homing move's, :mod:`.stop_rows`).

    Returns the control points (ncp, 6), or None when no limit-keeping answer was found,
    and statistics: ``success`` (converged), ``feasible`` (the returned points keep
    every limit, also when not converged).
    """
    model = planning_model(kin.platform, opts)
    K = ref.t.size
    dt = knot_period(ref.t)
    m = opts.knots_per_interval(dt)
    ncp = n_control_points(K, m)
    B = stack_base(base)
    d_fixed = np.zeros((ncp, 6))
    d_fixed[:3] = d_init
    # exact inversion after the initial transient: which rows break a limit?
    stops = (free_start, final)
    between = between_knot_rows(model.platform, opts, dt)     # on coarse knots
    probe = Transcription(model, opts, dt, ref, B, d_fixed, np.zeros(ncp, bool), m, stops,
                          between)
    _, g0, _ = probe.evaluate(d_fixed, jacobian=False)
    bad_knots, free_knots, free_cp = _free_points(probe, g0, opts, free_start)
    stats = SolverStats(status=SolverStatus.REFERENCE_FEASIBLE, success=True, feasible=True,
                        rows=0, variables=0, rounds=0, windows=())
    if not bad_knots.any():             # (a free start counts as a bad first knot)
        return d_fixed, stats
    stats = replace(stats, windows=tuple((float(ref.t[s]), float(ref.t[e]))
                                         for s, e in zip(*run_bounds(free_knots))))
    prob = Transcription(model, opts, dt, ref, B, d_fixed, free_cp, m, stops, between)
    off_start = bool(np.any(d_init != 0) or free_start)
    given_guess = guess
    guess = initial_guess(kin, ref, base, opts, probe, g0, bad_knots, free_cp, off_start,
                           guess)
    # short windows under IPOPT: every row at once is cheaper than rounds of row generation
    level = opts.active_threshold if (K > opts.all_rows_below or opts.solver == "sqp") \
        else -1.0
    s0k, s0j = violation_mask(prob, g0, level)      # the rows exact inversion breaks
    carried = None
    if selection is not None and level > 0:
        # rows at their bounds in the last plan (value just under 1) would otherwise be
        # found only by screens (10 % of the QP work on seven receding-horizon cases)
        n = min(selection[0].shape[0], K)
        carried = np.zeros((K, s0k.shape[1]), bool), np.zeros((K - 1, s0j.shape[1]), bool)
        carried[0][:n] = selection[0][:n]
        carried[1][:n - 1] = selection[1][:n - 1]
    coarse_ok = opts.coarse_start and m > 1 and opts.solver == "sqp" and level > 0 \
        and bandqp.available()

    def solver_start(g: np.ndarray):
        """The solvers' start from the initial guess ``g`` (ncp, 6): (x, the rows
        selected (knot, interval masks), the guess's x when the start is the coarse
        plan (else None), the coarse solve's statistics or None)."""
        x = np.asarray(g, float)[free_cp].ravel()
        _, g_guess, _ = prob.evaluate(prob.control_points(x), jacobian=False)
        sel_k, sel_j = violation_mask(prob, np.where(np.isfinite(g_guess), g_guess, 1e9),
                                      level)
        sel_k, sel_j = sel_k | s0k, sel_j | s0j
        if carried is not None:
            sel_k, sel_j = sel_k | carried[0], sel_j | carried[1]
        coarse = coarse_solve(model, opts, dt, ref, B, d_fixed, free_cp, m, x, level) \
            if coarse_ok else None
        if coarse is None or coarse[0] is None:
            return x, sel_k, sel_j, None, None if coarse is None else coarse[1]
        # from the coarse plan, with the rows it comes near on every knot besides the
        # first selection; the guess stays a candidate answer (it may keep every limit
        # on every knot where the coarse plan does not)
        xc = coarse[0]
        _, g_c, _ = prob.evaluate(prob.control_points(xc), jacobian=False)
        sel_k, sel_j = violation_mask(prob, np.where(np.isfinite(g_c), g_c, 1e9),
                                      opts.sqp.fine_select * level,
                                      opts.sqp.fine_force_select * level)
        if carried is not None:
            sel_k, sel_j = sel_k | carried[0], sel_j | carried[1]
        return xc, sel_k, sel_j, x, coarse[1]

    x, sel_k, sel_j, guess_x, coarse = solver_start(guess)
    start = np.asarray(guess, float)[:3] if free_start else d_init
    known = (lambda: mpc_through_window(kin, ref, base, opts, start, m, ncp)) \
        if last_resort else None
    restart = None
    if given_guess is not None and np.isfinite(given_guess).all(axis=1).any():
        # a receding window from the previous window's plan: should the SQP fail from
        # it, the SQP again from riding the base over the new stretch
        restart = lambda: solver_start(initial_guess(       # noqa: E731
            kin, ref, base, opts, probe, g0, bad_knots, free_cp, off_start, None))
    d, st = run_solvers(prob, g0, x, sel_k, sel_j, level, stats, guess_x, known, restart)
    if coarse is not None:      # its effort counts (the time includes its set-up)
        st = replace(st, iterations=st.iterations + coarse.iterations,
                     qp_iterations=(st.qp_iterations or 0) + coarse.qp_iterations,
                     solve_time_s=st.solve_time_s + coarse.solve_time_s, coarse=coarse)
    return d, st


# --------------------------------------------------------------------------- the horizon

def _answer_of(st: SolverStats) -> str:
    """Which strategy gave a window's plan (:attr:`SolverStats.window_answers`)."""
    if st.status is SolverStatus.REFERENCE_FEASIBLE:
        return SolverStatus.REFERENCE_FEASIBLE.value
    if st.success:
        return "sqp" if st.solver == "sqp+bandqp" else "ipopt"
    return st.answer or "none"


def _receding(kin, base, ref: Reference, opts: PlannerOptions, d_init: np.ndarray,
              free_start: bool = False, last_resort: bool = False):
    """Overlapping windows of ``horizon`` s every ``step`` s, sharing control points.

    Window starts are whole control intervals apart, so a window's first three control
    points are the previous window's: position, speed and acceleration are continuous.
    A window that does not converge still hands on its best limit-keeping answer
    (``last_resort``: the known-future MPC's too, see :func:`plan_window`); one with
    none ends the horizon (no control points: the caller falls back).
    """
    dt = knot_period(ref.t)
    K = ref.t.size
    m = opts.knots_per_interval(dt)
    H = max(4 * m, int(round(opts.horizon / dt)))
    S = max(m, int(round((opts.step or opts.horizon / 2) / dt)) // m * m)
    S = min(S, (H - 3 * m) // m * m) or m
    d_all = np.zeros((n_control_points(K, m), 6))
    d_all[:3] = d_init
    agg = _HorizonTotals()
    starts = list(range(0, max(K - H, 0) + 1, S))
    if starts[-1] + H < K:
        starts.append(starts[-1] + S)
    bar = None
    if opts.progress:
        from tqdm import tqdm
        bar = tqdm(total=len(starts), desc="receding horizon", unit="window", leave=False)
    d_last = sel_last = None
    try:
        for i, k0 in enumerate(starts):
            k1 = min(k0 + H, K)
            sl = slice(k0, k1)
            c0 = k0 // m
            ncp_w = n_control_points(k1 - k0, m)
            guess = carried = None
            if sel_last is not None:   # and the rows it ended with there
                off = k0 - starts[i - 1]
                if sel_last[0].shape[0] > off:
                    carried = (sel_last[0][off:], sel_last[1][off:])
            if d_last is not None:  # the previous window's plan over the overlap
                c_prev = starts[i - 1] // m
                n_over = min(ncp_w, d_last.shape[0] - (c0 - c_prev))
                guess = np.full((ncp_w, 6), np.nan)     # NaN rows: plan_window fills them
                guess[:n_over] = d_last[c0 - c_prev:c0 - c_prev + n_over]
            d_w, st = plan_window(kin, ref.window(sl), base_window(base, sl), opts,
                                  d_all[c0:c0 + 3], guess, free_start=free_start and i == 0,
                                  selection=carried, last_resort=last_resort,
                                  final=i == len(starts) - 1)
            agg.add(st)
            where = f"window {i + 1} at t = {ref.t[k0]:g} s: {st.text}"
            if d_w is None:
                agg.success = agg.feasible = False
                agg.status, agg.message = st.status, where
                return None, agg.stats()
            if not st.success:
                agg.windows_not_converged += 1
                agg.success = False
                agg.status, agg.message = st.status, where
            if not st.feasible:         # a best compromise beyond the force limits
                agg.feasible = False
            if free_start and i == 0:
                d_all[:3] = d_w[:3]
            d_last, sel_last = d_w, st.selection
            last = i == len(starts) - 1
            c_end = d_all.shape[0] if last else starts[i + 1] // m + 3
            d_all[c0 + 3:c_end] = d_w[3:c_end - c0]
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    if not agg.success:
        agg.message += "; the windows' plans: " + ", ".join(agg.window_answers)
    return d_all, agg.stats()


@dataclass
class _HorizonTotals:
    """A receding horizon's statistics while its windows are solved (the windows' sums;
    :meth:`stats` the frozen :class:`SolverStats` of the horizon)."""

    status: SolverStatus = SolverStatus.SUCCESS
    success: bool = True
    feasible: bool = True
    message: str | None = None
    iterations: int = 0
    solve_time_s: float = 0.0
    setup_time_s: float = 0.0
    windows_solved: int = 0
    windows_not_converged: int = 0
    step_times_s: list = field(default_factory=list)
    window_answers: list = field(default_factory=list)
    coarse: CoarseTotal | None = None

    def add(self, st: SolverStats) -> None:
        """Count the window whose statistics are ``st``."""
        self.iterations += st.iterations
        self.solve_time_s += st.solve_time_s
        if st.coarse is not None:   # the windows' coarse solves, summed
            self.coarse = (self.coarse or CoarseTotal()).add(st.coarse)
        self.setup_time_s += st.setup_time_s
        self.step_times_s.append(st.solve_time_s + st.setup_time_s)
        self.windows_solved += 1
        self.window_answers.append(_answer_of(st))

    def stats(self) -> SolverStats:
        return SolverStats(status=self.status, success=self.success, feasible=self.feasible,
                           iterations=self.iterations, solve_time_s=self.solve_time_s,
                           setup_time_s=self.setup_time_s, message=self.message,
                           windows_solved=self.windows_solved,
                           windows_not_converged=self.windows_not_converged,
                           step_times_s=tuple(self.step_times_s),
                           window_answers=tuple(self.window_answers), coarse=self.coarse)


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
               free_start: bool, m: int, ipopt_fallback: bool, last_resort: bool = True):
    """One attempt with m knots per control interval: (control points or None, stats, m);
    ``last_resort``: the known-future MPC is a candidate answer of windows no solver
    converges on (the last attempt's)."""
    o = replace(opts, control_every=m, ipopt_fallback=ipopt_fallback)
    dt = knot_period(reference.t)
    d_init = initial_control_points(dev0, m * dt)
    if o.horizon and o.horizon < (reference.t.size - 1) * dt:
        d, st = _receding(kin, base, reference, o, d_init, free_start, last_resort)
    else:
        d, st = plan_window(kin, reference, base, o, d_init, free_start=free_start,
                            last_resort=last_resort)
    return d, st, m


@dataclass
class _Planning:
    """The state of one plan's attempts (:data:`PLAN_CHAIN`); ``m`` the options' knots
    per control interval."""

    kin: Kinematics
    base: Any
    reference: Reference
    opts: PlannerOptions
    dev0: np.ndarray
    free_start: bool
    m: int
    tried: list = field(default_factory=list)
    first: tuple | None = None      # the attempt on the control intervals (d, stats, m)
    answer: tuple | None = None     # (control points (ncp, 6) or None, statistics, m)

    def attempt(self, m: int, ipopt_fallback: bool, last_resort: bool = True):
        return _plan_once(self.kin, self.base, self.reference, self.opts, self.dev0,
                          self.free_start, m, ipopt_fallback, last_resort)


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
    p = _Planning(kin, base, reference, replace(opts, force_rows=not lazy), dev0,
                  free_start, opts.knots_per_interval(dt))
    run_chain(PLAN_CHAIN, p)
    d, stats, m = p.answer
    if lazy and d is not None and np.all(np.isfinite(d)) and breaks_force_margins(
            kin, reference, base, d, m, opts):
        first = stats
        p = _Planning(kin, base, reference, opts, dev0, free_start,
                      opts.knots_per_interval(dt))
        run_chain(PLAN_CHAIN, p)
        d, stats, m = p.answer
        stats = replace(stats, solve_time_s=stats.solve_time_s + first.solve_time_s)
    broken = _plan_breaks(kin, reference, base, d, m, opts) if stats.feasible and \
        stats.status is not SolverStatus.REFERENCE_FEASIBLE else None
    if broken is not None and not free_start and init_info.mode == "auto":
        # The SQP can end on a vanishing step within its line search's slack beyond a
        # limit: from a start that keeps every limit but heads out of one (a joint angle)
        # faster than the plan from it turns back.  "auto" promises a start from which
        # the plan keeps every limit, so the optimizer chooses one
        q = _Planning(kin, base, reference, p.opts, np.zeros(18), True, p.m)
        run_chain(PLAN_CHAIN, q)
        d2, st2, m2 = q.answer
        if d2 is not None and np.all(np.isfinite(d2)) and st2.feasible \
                and _plan_breaks(kin, reference, base, d2, m2, opts) is None:
            init_info = InitialState(
                mode="auto", used="optimized",
                reason=f"the reference's state at t = {float(reference.t[0]):g} s keeps "
                       f"every limit, but the plan from it breaks {broken}; the planner "
                       f"chose the start")
            d, m, broken = d2, m2, None
            stats = replace(st2, solve_time_s=st2.solve_time_s + stats.solve_time_s,
                            iterations=st2.iterations + stats.iterations,
                            qp_iterations=(st2.qp_iterations or 0)
                            + (stats.qp_iterations or 0))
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

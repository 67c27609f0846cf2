"""The windows: exact inversion where it keeps the limits, optimised windows where it
does not, and the receding horizon.

:func:`plan_window` solves one window (the whole horizon single-shot, or one
receding-horizon window of :func:`receding`): it finds where exact inversion breaks a
limit, frees the control points there (plus buffers), builds the initial guess, and runs
the window's solver chain (:data:`.fallback.WINDOW_CHAIN`: SQP, IPOPT, the known-future
MPC, the best limit-keeping candidate); :data:`.attempts.PLAN_CHAIN` orders the plan's
attempts around it (:func:`.attempts.plan_motion`).  The problem itself is stated in
:mod:`stewart_plan.planner.transcription`.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .. import bandqp
from ..files import knot_period
from ..intervals import dilate, run_bounds
from ..kinematics import Kinematics
from ..status import SolverStatus
from .coarse import coarse_solve
from .initial import base_window
from .fallback import WINDOW_CHAIN, WindowRun, run_chain
from .known_future import mpc_through_window
from .options import PlannerOptions
from .reference import Reference
from .between_rows import between_knot_rows
from .guess import initial_guess
from .rows import KNOT_CP, planning_model
from .sqp import BestIterate, exact_problem, violation_mask
from .stats import CoarseTotal, SolverStats
from .spline import n_control_points
from .transcription import Transcription, stack_base

__all__ = ["plan_window", "receding", "run_solvers", "StartLost"]

# --------------------------------------------------------------------------- one window

class StartLost(Exception):
    """A fixed start whose coarse plan breaks a limit (:func:`plan_window` with
    ``abandon``): ``coarse`` its :class:`~.stats.CoarseSolve` (the effort spent, and the
    limit broken in words)."""

    def __init__(self, coarse):
        super().__init__("the coarse plan from the fixed start breaks a limit")
        self.coarse = coarse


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
                 restart=None, restart_name: str = "sqp from riding the base"):
    """The window's solver chain (:data:`WINDOW_CHAIN`): (control points (ncp, 6) or
    None, statistics).  ``x`` the start (the coarse plan, when there is one; ``guess``
    then the initial guess, a candidate answer too); ``known_future``: a callable
    returning control points (ncp, 6) or None, and statistics
    (:func:`.known_future.mpc_through_window`), or None; ``restart``: a callable
    returning the SQP's second start (x, sel_k, sel_j), or None, ``restart_name`` how
    failures name it."""
    opts = prob.opts
    half = prob.with_options(opts.scaled_margins(0.5))
    best = BestIterate(prob, exact_problem(prob))
    if guess is not None:
        best.offer(guess, "initial guess")
    best.offer(x, "initial guess" if guess is None else "coarse plan")
    run = WindowRun(prob, half, best, g0, x, sel_k, sel_j, level, stats, known_future,
                    restart, restart_name)
    run_chain(WINDOW_CHAIN, run)
    return run.answer


def plan_window(kin: Kinematics, ref: Reference, base, opts: PlannerOptions,
                d_init: np.ndarray, guess: np.ndarray | None = None,
                free_start: bool = False, selection: tuple | None = None,
                last_resort: bool = False, final: bool = True,
                abandon: bool = False) -> tuple[np.ndarray | None, SolverStats]:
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
    start keeps the homing move's, :mod:`.stop_rows`).  ``abandon``: the caller has a
    free start to turn to (``initial = "auto"``), so a fixed start whose coarse plan is
    lost (:attr:`.stats.CoarseSolve.lost`) raises :class:`StartLost` instead of the SQP
    on every knot from that plan.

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
    if abandon and not free_start and coarse is not None and coarse.lost:
        raise StartLost(coarse)
    start = np.asarray(guess, float)[:3] if free_start else d_init
    known = (lambda: mpc_through_window(kin, ref, base, opts, start, m, ncp)) \
        if last_resort else None
    restart = None
    restart_name = "sqp from riding the base"
    if given_guess is not None and np.isfinite(given_guess).all(axis=1).any():
        # a receding window from the previous window's plan: should the SQP fail from
        # it, the SQP again from riding the base over the new stretch
        restart = lambda: solver_start(initial_guess(       # noqa: E731
            kin, ref, base, opts, probe, g0, bad_knots, free_cp, off_start, None))
        if coarse is not None and coarse.lost:
            # the coarse solve from that plan found no limit-keeping way, and the SQP on
            # every knot from it none either (receding__log_level4_w5's sixth window: 286
            # wasted interior-point iterations): riding the base first, that plan second
            first = x, sel_k, sel_j, guess_x, None
            x, sel_k, sel_j, guess_x, second = restart()
            coarse = coarse if second is None else replace(
                second, iterations=second.iterations + coarse.iterations,
                qp_iterations=second.qp_iterations + coarse.qp_iterations,
                solve_time_s=second.solve_time_s + coarse.solve_time_s)
            restart, restart_name = (lambda: first), "sqp from the previous window's plan"
    d, st = run_solvers(prob, g0, x, sel_k, sel_j, level, stats, guess_x, known, restart,
                        restart_name)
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


def receding(kin, base, ref: Reference, opts: PlannerOptions, d_init: np.ndarray,
             free_start: bool = False, last_resort: bool = False, abandon: bool = False):
    """Overlapping windows of ``horizon`` s every ``step`` s, sharing control points.

    Window starts are whole control intervals apart, so a window's first three control
    points are the previous window's: position, speed and acceleration are continuous.
    A window that does not converge still hands on its best limit-keeping answer
    (``last_resort``: the known-future MPC's too, see :func:`plan_window`); one with
    none ends the horizon (no control points: the caller falls back).  ``abandon``:
    the first window's, :func:`plan_window`.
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
                                  final=i == len(starts) - 1, abandon=abandon and i == 0)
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

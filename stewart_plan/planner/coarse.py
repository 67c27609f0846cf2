"""The coarse start: a window solved first on one knot per control interval.

A hard case spends most of its SQP iterations far from the solution, finding which rows
bind; on every m-th knot (the same control points, a third of the rows at m = 3) those
iterations cost half as much, and the SQP on every knot then starts from that plan
(:func:`.windows.plan_window`, docs/design.md §4).  A free start begins one level
coarser still, on a spline of twice the control interval, subdivided exactly onto the
window's spline.
"""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from .options import PlannerOptions
from .reference import Reference
from .best_iterate import first_break, worst_violation
from .between_rows import between_knot_rows
from .sqp import BestIterate, exact_problem, solve_sqp, violation_mask
from .spline import n_control_points, subdivision
from .stats import CoarseSolve
from .transcription import Transcription


def coarse_solve(model, opts: PlannerOptions, dt: float, ref: Reference, B, d_fixed,
                 free_cp, m: int, x: np.ndarray, level: float):
    """The window on one knot per control interval (every m-th knot, where the spline
    is at the start of an interval: the same control points, a third of the rows at
    m = 3), solved by the SQP from ``x``: (its free control points, or None when it
    gave no finite answer; what it did, for :attr:`SolverStats.coarse`), or None when
    the coarse knots do not give the same control points.

    The knots in between are left out, so the coarse plan may break a limit there by a
    little; the SQP on every knot starts from it.  A hard case spends most of its SQP
    iterations far from the solution, finding which rows bind (20-45 of them on a
    disturbance 4x beyond the envelope); on the coarse knots they cost half as much,
    and the SQP on every knot then converges in 5-10.  An easy problem, whose first
    coarse step is taken whole and breaks no limit by more than ``coarse_probe`` of a
    half range (:class:`~.settings.SQPSettings`), goes on to every knot from that step:
    there a coarse solve would only add work (the benchmark's 5 iterations, 10 with it).
    Its rows only ever join the selection: rows let go after a step came back by screens
    at the next (279 -> 207 QPs on the worst corpus case, 0.9 of its time, the same QP
    work)."""
    t0 = time.perf_counter()
    ks = np.arange(0, ref.t.size, m)
    # the plan's rows on the coarse knots: the between-knot rows as its knots need them
    between = between_knot_rows(model.platform, opts, dt)
    prob_c = Transcription(model, opts, dt * m, ref.window(ks), B[ks], d_fixed, free_cp, 1,
                           between=between)
    if prob_c.ncp != d_fixed.shape[0]:      # (the same control points by construction)
        return None
    coarser = _coarser_solve(model, opts, dt, ref, B, free_cp, m, x, level) \
        if free_cp.all() else None
    if coarser is not None and coarser[0] is not None:
        x = coarser[0]
    x_c, st, info = _solve_level(prob_c, x, level, opts.sqp.coarse_select * level,
                                 opts.sqp.force_select * level)
    if st.easy and coarser is not None and coarser[0] is not None:
        # (not an easy problem: the coarser plan was near enough)
        info = replace(info, status="every knot after one step from the coarser plan")
    elif st.easy:
        info = replace(info, status="easy: every knot at once")
    if coarser is not None:     # its effort counts in the coarse solve's
        info = replace(info, coarser=coarser[1],
                       iterations=info.iterations + coarser[1].iterations,
                       qp_iterations=info.qp_iterations + coarser[1].qp_iterations)
    info = replace(info, solve_time_s=time.perf_counter() - t0)
    if not np.all(np.isfinite(x_c)):
        x_c = None
    return x_c, info


def _coarser_solve(model, opts: PlannerOptions, dt: float, ref: Reference, B, free_cp,
                   m: int, x: np.ndarray, level: float):
    """A free start's coarse solve begins one level coarser: on a spline of twice the
    control interval, on every 2m-th knot, whose plan, subdivided exactly onto the
    spline of the window (the same curve), starts the coarse solve.  (The free control
    points (ncp * 6,) or None when that solve did not converge or found the problem
    easy; what it did), or None when it does not apply.

    A free start rides the base from t = 0 in its initial guess and the optimizer also
    chooses the initial state: the SQP travels farthest there (the worst corpus case's
    first window: 34 coarse iterations), and at the coarser level
    those iterations cost less.  On fixed starts it did not pay: the 2h spline cannot
    always leave a given state within the jerk limits (its SQP failed on a receding
    window), and elsewhere its smaller QPs cost more time than they saved."""
    K = ref.t.size
    ks = np.arange(0, K, 2 * m)
    ncp = free_cp.size
    ncp2 = n_control_points(ks.size, 1)
    if ks.size < opts.sqp.coarser_min_knots or ncp2 != ncp // 2 + 2:
        return None
    P = subdivision(ncp)
    d = np.asarray(x, float).reshape(ncp, 6)
    D0 = np.linalg.lstsq(P, d, rcond=None)[0]       # the guess on the 2h spline
    prob2 = Transcription(model, opts, dt * 2 * m, ref.window(ks), B[ks],
                          np.zeros((ncp2, 6)), np.ones(ncp2, bool), 1,
                          between=between_knot_rows(model.platform, opts, dt))
    x2, st, info = _solve_level(prob2, D0.ravel(), level, level)
    if st.easy:
        info = replace(info, status="easy")
    if st.easy or not st.success or not np.all(np.isfinite(x2)):
        return None, info
    return (P @ x2.reshape(ncp2, 6)).ravel(), info


def _solve_level(prob: Transcription, x: np.ndarray, level: float, select: float,
                 force_select: float | None = None):
    """One level of the coarse start: the SQP on ``prob`` from ``x``, starting with the
    rows beyond ``select`` (normalised) there (the force and power rows beyond
    ``force_select``, when given), to ``coarse_flat_rel``, stopping after an
    easy first step (``coarse_probe``), its rows only ever joining (the settings
    ``prob.opts.sqp``).  (x, statistics, the level's :class:`~.stats.CoarseSolve`:
    knots, iterations, qp_iterations, status)."""
    half = prob.with_options(prob.opts.scaled_margins(0.5))
    best = BestIterate(prob, exact_problem(prob))
    _, g, _ = prob.evaluate(prob.control_points(x), jacobian=False)
    sel_k, sel_j = violation_mask(prob, np.where(np.isfinite(g), g, 1e9), select,
                                  force_select)
    s = prob.opts.sqp
    x, st = solve_sqp(prob, half, x, sel_k, sel_j, level, best, max_sqp=prob.opts.max_iter,
                      flat_rel=s.coarse_flat_rel, probe=s.coarse_probe, drop=False,
                      settings=s, stall=(s.coarse_stall, s.coarse_stall_rel),
                      prox=s.coarse_prox_start, prox_rise=False)
    g_end = prob.evaluate_at(x)[1] if np.all(np.isfinite(x)) else np.full(1, np.nan)
    viol = worst_violation(best.exact, g_end)
    lost = not st.easy and viol > s.coarse_lost
    info = CoarseSolve(knots=int(prob.K), iterations=int(st.iterations),
                       qp_iterations=int(st.qp_iterations or 0), status=st.status.value,
                       violation=viol, lost=lost,
                       breaks=first_break(best.exact, g_end) if lost else None)
    return x, st, info

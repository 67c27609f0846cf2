"""The Gauss-Newton SQP on the banded QP, and what both solvers share: row generation,
the limit check and the best limit-keeping iterate.

The problem and how the SQP treats it (row generation, step screening, elastic QP rows,
the limit-keeping line search) are stated in :mod:`stewart_plan.planner.transcription`.
"""
from __future__ import annotations

import logging
import math
import time

import numpy as np

from .. import bandqp
from ..intervals import dilate
from ..status import SolverStatus
from .settings import SQPSettings
from .stats import SolverStats
from .row_selection import known_ids
from .transcription import Transcription, carried_by_id
from .best_iterate import BestIterate, exact_problem, keeps_limits, worst_violation

__all__ = ["solve_sqp", "BestIterate", "grow_selection", "violation_mask", "worst_violation",
           "keeps_limits", "exact_problem"]

logger = logging.getLogger(__name__)

#: row ids of the dead band's QP rows (after every limit row's id), for the warm start
_BAND_IDS = 1 << 40
#: the row-generation test: beyond half the margin (normalised, margins halved)
_BEYOND_HALF = 1.0 + 1e-9


def violation_mask(prob: Transcription, g: np.ndarray, level: float,
                   force_level: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Rows (knot (K, n_knot), interval (K-1, n_interval) masks) beyond ``level``; the
    force and power rows beyond ``force_level`` instead, when given."""
    knot, jerk = prob.all_row_values(g)
    mask = knot > level
    if force_level is not None and prob.model.rows.forces:
        fc = prob.model.force_cols
        mask[:, fc] = knot[:, fc] > force_level
    return mask, jerk > level


def grow_selection(prob: Transcription, g: np.ndarray, sel_k, sel_j, new_k, new_j,
                   level: float, near: float = 0.5):
    """Add the rows found beyond half their margin and, within 0.1 s of them, the rows
    of the same column whose normalised value exceeds ``near`` x ``level`` (the
    row-generation step of both solvers; the SQP, which drops rows again, takes them
    all: ``near`` 0)."""
    grow = int(round(0.1 / prob.dt))
    kvals, jvals = prob.all_row_values(g)
    sel_k = sel_k | new_k | (dilate(new_k, grow) & (kvals > level * near))
    sel_j = sel_j | new_j | (dilate(new_j, grow) & (jvals > level * near))
    return sel_k, sel_j


def missing_rows(half: Transcription, g: np.ndarray, sel_k, sel_j):
    """Rows beyond half their margin at ``g`` that are not selected (NaN counts as far
    beyond)."""
    kv, jv = violation_mask(half, np.where(np.isfinite(g), g, 1e9), _BEYOND_HALF)
    return kv & ~sel_k, jv & ~sel_j


def local_rows(c0: np.ndarray, Ar: np.ndarray, v: np.ndarray, a: int, e: int):
    """The QP rows (first columns ``c0`` (m,), windows ``Ar`` (m, W)) that reach into
    columns [a, e), as rows of the QP on those columns alone with the step ``v`` (n,)
    held outside them (zero inside): (their indices, local first columns, local windows
    (each row's entries inside [a, e), its first nonzero at its window's start unless
    the window would run past e - a), the held part's value A v (their bounds move by
    it)).  A row wholly inside [a, e) (most of them) keeps its entries and holds nothing."""
    n, W = v.size, Ar.shape[1]
    ns = e - a
    span = np.arange(W)[None, :]
    cand = np.flatnonzero((c0 < e) & (c0 + W > a))
    inner = (c0[cand] >= a) & (c0[cand] + W <= e)
    m = cand.size
    keep = np.zeros(m, bool)
    c0s = np.zeros(m, np.int64)
    As = np.zeros((m, W))
    shift = np.zeros(m)
    # rows inside: their nonzeros moved left by their leading zeros (mostly none)
    ii = np.flatnonzero(inner)
    Ai = Ar[cand[ii]]
    nz = Ai != 0.0
    keep[ii] = nz.any(axis=1)
    lead = np.argmax(nz, axis=1)
    cs = np.minimum(c0[cand[ii]] - a + lead, ns - W)
    sh = cs - (c0[cand[ii]] - a)                    # >= 0
    c0s[ii] = cs
    Ai = np.where(nz, Ai, 0.0)
    moved = np.flatnonzero(sh > 0)
    if moved.size:
        src = span + sh[moved, None]
        Ai[moved] = np.where(src < W, np.take_along_axis(
            Ai[moved], np.minimum(src, W - 1), axis=1), 0.0)
    As[ii] = Ai
    # rows reaching outside: their entries inside, and the held part's value
    bi = np.flatnonzero(~inner)
    Cc = c0[cand[bi], None] + span                  # their global columns
    Ab = Ar[cand[bi]]
    Ic = (Cc >= a) & (Cc < e) & (Ab != 0.0)
    keep[bi] = Ic.any(axis=1)
    shift[bi] = np.einsum("rw,rw->r", np.where(Ic, 0.0, Ab), v[np.minimum(Cc, n - 1)])
    loc = np.where(Ic, Cc - a, ns)
    cs = np.minimum(loc.min(axis=1), ns - W)
    c0s[bi] = cs
    # each row's entries inside [a, e) moved by one shift per row into its local
    # window (a gather: the scatter through np.nonzero cost as much as the rest)
    src = span - (Cc[:, :1] - a - cs[:, None])
    As[bi] = np.where((src >= 0) & (src < W), np.take_along_axis(
        np.where(Ic, Ab, 0.0), np.clip(src, 0, W - 1), axis=1), 0.0)
    return cand[keep], c0s[keep], As[keep], shift[keep]


class SQPSolve:
    """The state of one SQP solve (see :func:`solve_sqp`)."""

    def __init__(self, prob: Transcription, half: Transcription, best: BestIterate,
                 level: float, settings: SQPSettings, flat_rel: float,
                 probe: float | None = None, drop: bool = True,
                 stall: tuple[int, float] | None = None, prox: float | None = None,
                 prox_rise: bool = True):
        self.prob, self.half, self.best, self.level = prob, half, best, level
        self.s = settings
        self.exact = best.exact
        self.cost = best.tracking      # the same TrackingCost
        self.qp_iters = 0
        self.rho = 10.0
        # Elastic QP rows (an l1 penalty per unit of normalised violation, far above the
        # multipliers): a linearisation with no feasible point still gives a step that
        # reduces the violation, instead of an interior point diverging for 200
        # iterations.  The penalty follows the multipliers (10x the largest seen); a much
        # larger one makes the interior point's Newton systems lose their digits.
        self.elastic = settings.elastic_min
        self.give_prev, self.strikes = None, 0      # (see _penalty_evidence)
        # inexact SQP: QPs to 1e-4 while the steps are large, 1e-8 near the end
        self.qp_tol = settings.qp_tol_first
        self.tol_floor = 0.0    # raised when a QP failed at a tighter tolerance
        # the dead band's proximal weight (Levenberg-Marquardt-like): up when the line
        # search cuts the step (the band let the QP jump further than the
        # linearisation holds) or, with prox_rise, when a taken step raises the cost
        # (the steps swing across the band), down when full steps are taken
        self.prox = settings.prox_start if prox is None else prox
        self.prox_rise = prox_rise
        self.z_prev = None
        self.band_rows = None  # the dead band's residuals the QP holds (mask over band_ids)
        self.grow_knots = int(round(0.1 / prob.dt))
        self.warm_ok = False  # a warm start pays only once the steps are small, rows settled
        self.screen_dx = None  # at a screen: the last step (the next QP may be solved locally)
        self.flat_rel, self.probe = flat_rel, probe     # (see solve_sqp)
        self.drop_below = settings.drop_below if drop else None
        self.stall = (settings.stall, settings.stall_rel) if stall is None else stall
        self.probed_easy = False
        self.sel = None        # the rows of the current QP (RowSelection)

    def qp_step(self, x: np.ndarray, g: np.ndarray, c0: np.ndarray, Ar: np.ndarray):
        """Solve the QP of the selected rows linearised at ``x`` (values ``g``, Jacobian
        windows ``c0``, ``Ar``: :meth:`Transcription.band_rows`), with the spec's dead
        band as quadratically elastic rows (:class:`~.cost.TrackingCost`): (step,
        z_lower, z_upper of the limit rows, QP status, QP info)."""
        prob = self.prob
        if self.cost.has_band and self.band_rows is None:
            # the band's rows where the deviation comes near its band (and around)
            self.band_rows = self.cost.grow(None, self.cost.missing(x, None, self.s.band_near),
                                            self.grow_knots)
        grad, Hb, band = self.cost.model(x, self.prox, self.band_rows)
        lo, hi, reg = self.sel.lbg - g, self.sel.ubg - g, None
        ids = prob.row_ids(self.sel)
        m = ids.size
        if band is not None:
            bc0, bAr, blo, bhi, breg = band
            c0, Ar = np.concatenate([c0, bc0]), np.vstack([Ar, bAr])
            lo, hi = np.concatenate([lo, blo]), np.concatenate([hi, bhi])
            reg = np.concatenate([np.zeros(m), breg])
            ids = np.concatenate([ids, _BAND_IDS + self.cost.band_ids[self.band_rows]])
        z0 = None
        if self.z_prev is not None and self.warm_ok:  # nearly the last QP: its multipliers
            z0 = (carried_by_id(self.z_prev[0], self.z_prev[1], ids),
                  carried_by_id(self.z_prev[0], self.z_prev[2], ids))
        qinfo = {}
        args = (Hb, grad, c0, Ar, lo, hi, np.zeros(prob.nx))
        kw = dict(tol=self.qp_tol, max_iter=self.s.qp_max_iter, elastic=self.elastic,
                  info=qinfo, reg=reg)
        local = self.local_screen(args, kw, ids) if self.screen_dx is not None else None
        if local is not None:
            dx, zl, zu, qst, qit = local
        else:
            dx, zl, zu, qst, qit = bandqp.solve(*args, z0=z0, **kw)
            if qst is not SolverStatus.SUCCESS and z0 is not None:   # a warm start can stall
                dx, zl, zu, qst, qit2 = bandqp.solve(*args, **kw)
                qit += qit2
            if qst is not SolverStatus.SUCCESS and kw["tol"] < self.s.qp_tol_retry:
                # A QP whose rows give way at the penalty (a linearisation without a
                # limit-keeping point) can stall at a tight tolerance: the normal
                # matrix loses its digits before the dual residual is down (at 1e-8
                # on a start the limits cannot be kept from, at every penalty from
                # 1e5 to 1e7; at 1e-4 it converged in 19-31 iterations).  The SQP is
                # inexact anyway: the step at qp_tol_retry, and no tighter QPs from here on
                # (each would spend its 200 iterations first).
                dx, zl, zu, qst, qit2 = bandqp.solve(*args, **dict(kw, tol=self.s.qp_tol_retry))
                qit += qit2
                self.tol_floor = self.s.qp_tol_retry
        self.screen_dx = None
        order = np.argsort(ids)
        self.z_prev = (ids[order], zl[order], zu[order])
        self.qp_iters += qit
        qinfo["iterations"] = qit
        self._last_qp = (args, kw, m, c0, Ar, zl, zu)
        return dx, zl[:m], zu[:m], qst, qinfo

    def local_screen(self, args, kw, ids):
        """A screen's QP (the last QP at the same point with a few rows more) solved
        only around the new rows: the step stays the last one's elsewhere.  (dx, zl,
        zu, status, iterations), or None when the new rows are too many or too spread
        (then the whole QP is solved).

        The QP's work is its rows times its iterations, and a screen that adds a few
        dozen rows to 24k solved the whole QP again.  The banded QP's solution moves
        little far from a change (its sensitivity decays along the band), so each
        stretch of columns the new rows touch, widened by ``local_pad_s`` s each side, is
        solved with the last step held outside it (rows reaching outside carry that
        part into their bounds).  With force rows, after a step below ``local_warm_step``,
        each stretch starts from the last QP's multipliers (its new rows' at zero)."""
        Hb, grad, c0, Ar, lo, hi, _ = args
        reg = kw["reg"]
        dx_prev = self.screen_dx
        old_ids = self.z_prev[0]
        new = ~known_ids(old_ids, ids)
        n, W = dx_prev.size, Ar.shape[1]
        if not new.any() or new.sum() > self.s.local_max_new * ids.size or n < 4 * W:
            return None
        cols = np.zeros(n + 1, np.int64)            # columns the new rows touch
        np.add.at(cols, np.minimum(c0[new], n), 1)
        np.add.at(cols, np.minimum(c0[new] + W, n), -1)
        touched = np.cumsum(cols[:n]) > 0
        pad = 6 * max(1, int(round(self.s.local_pad_s / self.prob.h)))
        seg = dilate(touched, pad)
        if seg.sum() > self.s.local_max_cols * n:
            return None
        # segments closer than a row's width are one (H and the rows couple them)
        edges = np.flatnonzero(np.diff(np.concatenate([[0], seg.astype(np.int8), [0]])))
        starts, ends = list(edges[0::2]), list(edges[1::2])
        merged = [[starts[0], ends[0]]]
        for a, e in zip(starts[1:], ends[1:]):
            if a - merged[-1][1] < W:
                merged[-1][1] = e
            else:
                merged.append([a, e])
        zl = carried_by_id(self.z_prev[0], self.z_prev[1], ids)
        zu = carried_by_id(self.z_prev[0], self.z_prev[2], ids)
        # with force rows, after a small step: from the last QP's multipliers
        # (SQPSettings.local_warm_step)
        warm = bool(self.prob.model.rows.forces) and \
            float(np.max(np.abs(dx_prev), initial=0.0)) < self.s.local_warm_step
        dx = dx_prev.copy()
        qit, viol = 0, 0.0
        b = Hb.shape[0] - 1
        for a, e in merged:
            ns = e - a
            if ns < W:
                return None
            v = dx_prev.copy()
            v[a:e] = 0.0
            # H v on [a, e) reads v within the band's half width of it
            s0, s1 = max(a - b, 0), min(e + b, n)
            Hv = np.zeros(n)
            Hv[s0:s1] = bandqp.band_matvec(Hb[:, s0:s1], v[s0:s1])
            Hs = Hb[:, a:e].copy()
            for d in range(1, b + 1):
                Hs[d, max(ns - d, 0):] = 0.0
            # the rows reaching into [a, e) (their (m, W) masks only for those that can)
            rows, c0s, As, shift = local_rows(c0, Ar, v, a, e)
            info = {}
            kws = dict(kw, info=info, reg=None if reg is None else reg[rows])
            ds, zls, zus, qst, it = bandqp.solve(Hs, grad[a:e] + Hv[a:e], c0s, As,
                                                 lo[rows] - shift, hi[rows] - shift,
                                                 np.zeros(ns),
                                                 z0=(zl[rows], zu[rows]) if warm else None,
                                                 **kws)
            qit += it
            if qst is not SolverStatus.SUCCESS or not np.all(np.isfinite(ds)):
                self.qp_iters += qit
                return None
            dx[a:e] = ds
            zl[rows], zu[rows] = zls, zus
            viol = max(viol, info.get("violation", 0.0))
        kw["info"]["violation"] = viol
        return dx, zl, zu, SolverStatus.SUCCESS, qit

    def _penalty_evidence(self, zabs: np.ndarray, dx: np.ndarray, g: np.ndarray,
                          c0: np.ndarray, Ar: np.ndarray) -> float:
        """The multiplier the elastic penalty is raised to 10x of, from the limit rows'
        multipliers ``zabs`` (m,) of the QP whose step is ``dx``.

        A multiplier cannot exceed the penalty, so rows at the penalty give way: either
        their multipliers are larger, and a tenfold penalty holds them (on the corpus),
        or the linearisation has no point that keeps them (from a start the limits
        cannot be kept from, the same 0.015 of the stroke at every penalty).  Raising
        the penalty helps only the first; counting the second runs it up tenfold per
        iteration (to 1e10 in five, where the banded QP's normal matrix needs a
        diagonal shift of 1e22 and the QP stops at its iteration limit).  So once two tenfold raises
        in a row have not halved how far the rows give way, the penalty is not raised
        until they do (the held rows beside those that give way sit at the penalty too)."""
        cols = c0[:, None] + np.arange(Ar.shape[1])
        lin = g + np.einsum("rw,rw->r", Ar, dx[cols])
        give = np.maximum(np.maximum(self.sel.lbg - lin, lin - self.sel.ubg), 0.0)
        held = give <= self.s.held
        gmax = float(give.max(initial=0.0))
        zmax = float(zabs.max(initial=0.0))
        if held.all() or 10.0 * zmax <= self.elastic:
            return zmax                       # no row gives way, or no raise anyway
        if self.give_prev is not None and gmax > 0.5 * self.give_prev:
            self.strikes += 1
        else:
            self.strikes = 0
        logger.debug("elastic %.3g: %d rows give way, by up to %.3g (%d raises without "
                     "halving that)", self.elastic, int((~held).sum()), gmax, self.strikes)
        if self.strikes >= self.s.penalty_strikes:
            # no raise: counting the held rows alone still ran it up tenfold per
            # iteration (to 5e13 in ten, each QP then at its iteration limit, on a
            # receding window started near a singular pose)
            return 0.0
        self.give_prev = gmax
        return zmax

    def _band_missing(self, x: np.ndarray, level: float) -> np.ndarray:
        """The dead band's residuals beyond ``level`` x their band at ``x`` that the QP
        does not hold (an empty mask without a band)."""
        if not self.cost.has_band or self.band_rows is None:
            return np.zeros(0, bool)
        return self.cost.missing(x, self.band_rows, level)

    def _band_grow(self, new: np.ndarray) -> None:
        if new.any():
            self.band_rows = self.cost.grow(self.band_rows, new, self.grow_knots)

    def second_order_correction(self, x: np.ndarray, dx: np.ndarray, g: np.ndarray):
        """The step of the last QP with its rows' bounds shifted by their linearisation
        error at ``x + dx`` (a second-order correction: the full step then lands on the
        rows' curved bounds instead of beyond them); None when that QP fails.

        It starts cold, as a first QP does: started from the last QP's multipliers
        (re-centred to a complementarity of 0.1 each) it took 30 interior-point
        iterations on the hard corpus cases, where a cold start takes 15; the bounds
        move by the linearisation error alone, so the step lands within the QP's
        tolerance of the same solution either way."""
        args, kw, m, c0, Ar, _, _ = self._last_qp
        prob = self.prob
        cols = np.minimum(c0[:m, None] + np.arange(Ar.shape[1]), prob.nx - 1)
        lin = g + np.einsum("rw,rw->r", Ar[:m], dx[cols])
        err = prob.g_values(x + dx, self.sel) - lin
        if not np.all(np.isfinite(err)):
            return None
        lo, hi = args[4].copy(), args[5].copy()
        lo[:m] -= err
        hi[:m] -= err
        kw = dict(kw, info={})
        ds, _, _, qst, qit = bandqp.solve(*args[:4], lo, hi, args[6], **kw)
        self.qp_iters += qit
        if qst is not SolverStatus.SUCCESS or not np.all(np.isfinite(ds)):
            return None
        return ds

    def line_search(self, x: np.ndarray, dx: np.ndarray, g: np.ndarray):
        """Backtracking on the l1 merit that never lets the worst violation of any row
        grow beyond the current one or ``violation_slack``, then bisecting back towards the
        last refused step (``ls_refine`` times): (step length, new point, its worst
        violation), or None when it fails."""
        prob, sel = self.prob, self.sel

        def merit(xv, gv):
            viol = np.maximum(sel.lbg - gv, 0) + np.maximum(gv - sel.ubg, 0)
            v = self.cost.value(xv) + self.rho * viol.sum()
            return v if np.isfinite(v) else math.inf   # a NaN trial point is rejected

        m0 = merit(x, g)
        v0 = worst_violation(self.exact, prob.evaluate_at(x)[1])
        allowed = max(v0, self.s.violation_slack)

        def keeps(v, mv):         # within the violation allowed, the merit not raised
            return v <= allowed + 1e-9 and mv <= m0 + 1e-12 * abs(m0)
        alpha = 1.0
        for _ in range(self.s.max_halvings):
            xn = x + alpha * dx
            mn = merit(xn, prob.g_values(xn, sel))
            # Keep the iterates from breaking the limits further than they already do
            # (every row, not only the selected ones; beyond a slack a margin absorbs):
            # a full Gauss-Newton step from a limit-keeping point can land far outside,
            # where the next linearisation has no feasible QP.
            vn = worst_violation(self.exact, prob.evaluate_at(xn)[1])
            if keeps(vn, mn) or (vn <= allowed + 1e-9 and alpha < 0.02):
                if alpha < 1.0:
                    # the step was refused at 2 alpha: bisect for a longer one
                    lo_a, hi_a = alpha, 2.0 * alpha
                    for _ in range(self.s.ls_refine):
                        a = 0.5 * (lo_a + hi_a)
                        xa = x + a * dx
                        va = worst_violation(self.exact, prob.evaluate_at(xa)[1])
                        if keeps(va, merit(xa, prob.g_values(xa, sel))):
                            lo_a, xn, vn = a, xa, va
                        else:
                            hi_a = a
                    alpha = lo_a
                return alpha, xn, vn
            logger.debug("line search: alpha %.3g refused (%s)", alpha,
                         "violation %.3g > %.3g" % (vn, allowed) if vn > allowed + 1e-9
                         else "merit %.9g > %.9g" % (mn, m0))
            if alpha == 1.0 and vn - max(v0, 0.0) <= self.s.soc_max_break:
                # the full step refused for the rows' curvature: correct it once
                ds = self.second_order_correction(x, dx, g)
                if ds is not None:
                    xs = x + ds
                    ms = merit(xs, prob.g_values(xs, sel))
                    vs = worst_violation(self.exact, prob.evaluate_at(xs)[1])
                    # Taken when it keeps the limits and lowers the merit, or the cost:
                    # on bounds held for seconds (a disturbance far beyond the envelope)
                    # the correction lands on them with a lower cost but inside a few
                    # more rows' margins, which the merit's penalty (2x the largest
                    # multiplier) refused, leaving quarter steps (log__level4_4_home:
                    # 1,492 -> 785 interior-point iterations, its plan's speed margin
                    # 0.98 -> 0.85 mm/s of the 1 mm/s asked; every limit still kept)
                    ok = vs <= max(v0, 0.0) + 1e-9 and (
                        ms <= m0 + 1e-12 * abs(m0) or self.cost.value(xs) < self.cost.value(x))
                    logger.debug("line search: second-order correction %s (merit %.9g, "
                                 "violation %.3g)", "taken" if ok else "refused", ms, vs)
                    if ok:
                        return 1.0, xs, vs
            alpha *= 0.5
        return None

    def run(self, x: np.ndarray, sel_k, sel_j, max_sqp: int, step_tol: float):
        """The SQP iterations from ``x``: (last iterate, status, iterations, the rows
        selected at the end (knot mask, interval mask)).  Each ``continue``
        re-linearises at the same or the new point with more rows."""
        prob, half = self.prob, self.half
        status = SolverStatus.ITERATION_LIMIT
        it = screens = 0
        history: list[float] = []      # the cost after each accepted step
        viols: list[float] = []        # and the worst violation
        for it in range(max_sqp):
            self.sel = prob.select(sel_k, sel_j)
            g, c0, Ar = prob.band_rows(x, self.sel)
            if not (np.all(np.isfinite(g)) and np.all(np.isfinite(Ar))):
                status = SolverStatus.NON_FINITE_CONSTRAINTS
                break
            f0 = self.cost.value(x)
            dx, zl, zu, qst, qinfo = self.qp_step(x, g, c0, Ar)
            if qst is not SolverStatus.SUCCESS:
                status = qst.qp()
                break
            if not np.all(np.isfinite(dx)):
                status = SolverStatus.QP_NON_FINITE_STEP
                break
            # Rows the full step would break that the QP did not hold: add them and solve
            # the QP again at the same point (a few times at most), so the step is not
            # cut to nothing by the line search for want of a row.
            if screens < self.s.max_screens:
                gstep = prob.evaluate_at(x + dx)[1]
                new_k, new_j = missing_rows(half, gstep, sel_k, sel_j)
                new_b = self._band_missing(x + dx, self.s.band_step)
                if new_k.any() or new_j.any() or new_b.any():
                    screens += 1
                    sel_k, sel_j = grow_selection(prob, gstep, sel_k, sel_j, new_k, new_j,
                                                  self.level, self.s.grow_near)
                    self._band_grow(new_b)
                    self.screen_dx = dx
                    continue
            screens = 0
            zabs = np.abs(zl - zu)
            zmax = float(np.max(zabs, initial=0.0))
            self.rho = max(self.rho, 2.0 * zmax)
            self.elastic = max(self.elastic, 10.0 * self._penalty_evidence(zabs, dx, g, c0, Ar))
            found = self.line_search(x, dx, g)
            if found is None:
                status = SolverStatus.LINE_SEARCH_FAILED
                break
            alpha, x, vn = found
            rose = self.prox_rise and self.cost.has_band and self.cost.value(x) > f0
            self.prox = min(self.prox * 4, 1.0) if alpha < 1 or rose \
                else max(self.prox / 2, 1e-6)
            step = float(np.max(np.abs(alpha * dx), initial=0.0))
            self.qp_tol = max(next(tol for above, tol in self.s.qp_tol_schedule if step > above),
                              self.tol_floor)
            # rows missing from the selection? (every row is in the cached evaluation)
            gfull = prob.evaluate_at(x)[1]
            self.best.offer(x, f"sqp iteration {it + 1}", gfull)
            if self.probe is not None and not history and alpha == 1.0 and vn <= self.probe:
                self.probed_easy = True
                break
            kv, jv = prob.all_row_values(gfull)
            if self.drop_below is not None:
                sel_k, sel_j = sel_k & ~(kv < self.drop_below), sel_j & ~(jv < self.drop_below)
            new_k, new_j = missing_rows(half, gfull, sel_k, sel_j)
            new_b = self._band_missing(x, self.s.band_near)
            self._band_grow(new_b)
            self.warm_ok = step < self.s.warm_step and not (
                new_k.any() or new_j.any() or new_b.any())
            logger.debug("sqp %d: alpha %.3g step %.3g qp %s %d zmax %.3g qviol %.3g rows %d "
                         "new %d viol %.3g cost %.6g", it, alpha, step, qst,
                         qinfo["iterations"], zmax, qinfo.get("violation", 0), self.sel.ng,
                         int(new_k.sum() + new_j.sum()), vn, f0)
            if new_k.any() or new_j.any():
                sel_k, sel_j = grow_selection(prob, gfull, sel_k, sel_j, new_k, new_j,
                                              self.level, self.s.grow_near)
                continue
            f1 = self.cost.value(x)
            history.append(f1)
            viols.append(vn)
            if vn > 0 and len(viols) > self.s.stuck and min(viols[-self.s.stuck:]) > \
                    (1 - self.s.stuck_rel) * viols[-1 - self.s.stuck] and \
                    history[-1 - self.s.stuck] - f1 <= self.s.stuck_cost * abs(f1):
                # still breaking a limit, by as much as ``stuck`` iterations ago, and the cost
                # no lower: a point the linearisations cannot lead out of (from a start the
                # limits cannot be kept from: otherwise all 200 iterations, of 0.1-3 s
                # each, the cost creeping up)
                status = SolverStatus.INFEASIBLE
                break
            # converged: a negligible step, or, keeping every limit (a step may break
            # one by violation_slack), a small step that no longer lowers the cost (the
            # Gauss-Newton SQP converges linearly; its last digits are not worth it), a
            # cost change below 1e-8 of the cost or 1e-7 mm^2 per knot, or below
            # stall_rel of it over the last stall iterations (flat valleys, of a dead
            # band or of rows held at their bounds: the iterates crawl along them at no
            # gain)
            flat = max(self.s.flat_cost * prob.K, self.flat_rel * abs(f1))
            n_stall, stall_rel = self.stall
            stalled = len(history) > n_stall and \
                history[-1 - n_stall] - f1 <= stall_rel * abs(f1)
            if step < step_tol or vn <= 0 and (
                    abs(f1 - f0) <= flat or stalled
                    or (step < 2e-5 and abs(f1 - f0) <= 1e-8 * max(abs(f1), 1.0))):
                status = SolverStatus.SUCCESS
                break
        return x, status, it + 1, (sel_k, sel_j)


def solve_sqp(prob: Transcription, half: Transcription, x: np.ndarray, sel_k: np.ndarray,
              sel_j: np.ndarray, level: float, best: BestIterate, max_sqp: int = 30,
              step_tol: float = 1e-7, flat_rel: float | None = None,
              probe: float | None = None, drop: bool = True,
              settings: SQPSettings | None = None, stall: tuple[int, float] | None = None,
              prox: float | None = None, prox_rise: bool = True
              ) -> tuple[np.ndarray, SolverStats]:
    """Gauss-Newton SQP with the banded interior-point QP solver (:mod:`bandqp`).

    Each iteration linearises the selected rows (masks ``sel_k``, ``sel_j``), solves the
    elastic QP for the step, screens it for rows it would break, takes it with the
    limit-keeping line search, and adds the rows that use up more than half their
    margin (``half``: the transcription with halved margins); it ends when the step is
    negligible and no row is missing.  Every accepted iterate is offered to ``best``
    (the limit-keeping answer should the iterations run out).

    ``settings``: the SQP's settings (default ``prob.opts.sqp``,
    :class:`~.settings.SQPSettings`).  ``flat_rel``: the relative cost change below which
    a limit-keeping iterate has converged (default the settings' ``flat_rel``).
    ``probe``: stop after the first accepted step when it is a full step that breaks no
    limit by more than this (normalised, of a half range); the statistics'
    ``easy`` then says so (the coarse start of :func:`.windows.plan_window`).
    ``drop``: rows an accepted step leaves below the settings' ``drop_below``
    (normalised) leave the selection (False: rows only ever join).
    ``stall``: (iterations, relative cost change) of the stall test (default the
    settings' ``stall``, ``stall_rel``).
    ``prox``: the dead band's proximal weight at the start (default the settings'
    ``prox_start``); ``prox_rise``: a taken step that raises the cost raises it too,
    as a cut step does.
    """
    t0 = time.perf_counter()
    s = settings if settings is not None else prob.opts.sqp
    prob.force_jacobian_selected = True      # its QPs hold its selected rows only
    sqp = SQPSolve(prob, half, best, level, s, s.flat_rel if flat_rel is None else flat_rel,
               probe, drop, stall, prox, prox_rise)
    x, status, iterations, selection = sqp.run(x, sel_k, sel_j, max_sqp, step_tol)
    logger.debug("sqp end: %s after %d iterations, %d QP iterations", status, iterations,
                 sqp.qp_iters)
    stats = SolverStats(status=status, success=status is SolverStatus.SUCCESS,
                        iterations=iterations, qp_iterations=sqp.qp_iters,
                        solve_time_s=time.perf_counter() - t0, setup_time_s=0.0,
                        rows=sqp.sel.ng if sqp.sel is not None else 0,
                        variables=int(prob.nx), rounds=iterations,
                        solver="sqp+bandqp", selection=selection, easy=sqp.probed_easy)
    return x, stats

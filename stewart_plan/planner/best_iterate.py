"""The lowest-cost limit-keeping answer seen so far (:class:`BestIterate`), and what
"keeps every limit" means (:func:`exact_problem`, :func:`worst_violation`,
:func:`keeps_limits`): shared by the SQP, IPOPT and the last resorts of
:mod:`.windows`."""
from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..status import SolverStatus
from .cost import TrackingCost
from .stats import SolverStats
from .transcription import Transcription

__all__ = ["BestIterate", "exact_problem", "worst_violation", "keeps_limits", "first_break"]


def exact_problem(prob: Transcription) -> Transcription:
    """The same transcription with every margin zero: what 'keeps every limit' means."""
    return prob.with_options(prob.opts.scaled_margins(0.0))


def worst_violation(exact: Transcription, g: np.ndarray) -> float:
    """Largest excess over a limit, as a fraction of the row's half range (<= 0: every
    limit kept; inf for NaN)."""
    if not np.all(np.isfinite(g)):
        return math.inf
    kv, jv = exact.all_row_values(g)
    sv = exact.stop_violation(g)
    return max(float(kv.max(initial=0.0)), float(jv.max(initial=0.0)),
               float(sv.max(initial=0.0))) - 1.0


def keeps_limits(exact: Transcription, g: np.ndarray) -> bool:
    return worst_violation(exact, g) <= 1e-9


def first_break(exact: Transcription, g: np.ndarray) -> str | None:
    """The worst limit the knot rows ``g`` (K, n_knot) of ``exact`` break, in words and
    file units with its time (None when they keep every limit, as :func:`keeps_limits`)."""
    if not np.all(np.isfinite(g)):
        return "a limit (the plan's rows hold NaN)"
    if keeps_limits(exact, g):
        return None
    kv, jv = exact.all_row_values(g)
    sv = exact.stop_violation(g)
    t = exact.ref.t
    worst = (float(kv.max(initial=0.0)), float(jv.max(initial=0.0)),
             float(sv.max(initial=0.0)))
    if worst[0] >= max(worst[1:]):
        k, c = np.unravel_index(int(np.argmax(kv)), kv.shape)
        c = int(c)
        name, (v, lo, hi), unit = exact.rows.in_file_units(
            c, (g[k, c], exact.glo[c], exact.ghi[c]), exact.model.platform.min_length)
        bound = f">= {lo:.4g}" if exact.rows.block_of(c).lower_only or hi >= 1e20 else \
            f"<= {hi:.4g}" if lo <= -1e20 else f"within [{lo:.4g}, {hi:.4g}]"
        return f"{name} {v:.4g} {unit} at t = {t[k]:.6g} s (limit: {bound} {unit})"
    if worst[1] >= worst[2]:
        k, c = np.unravel_index(int(np.argmax(jv)), jv.shape)
        b = exact.rows.block_of(int(c), interval=True)
        return (f"the {b.label or b.name} limit by {worst[1] - 1.0:.3g} of its bound between "
                f"t = {t[k]:.6g} and {t[k + 1]:.6g} s")
    return f"the stop at the end of the horizon, by {worst[2] - 1.0:.3g} of a half range"


def force_columns(rows) -> np.ndarray:
    """(n_knot,) bool: the knot-row columns of the force and power blocks."""
    cols = np.zeros(rows.n_knot, bool)
    for name in rows.forces:
        cols[rows[name].cols] = True
    return cols


def split_violation(exact: Transcription, g: np.ndarray) -> tuple[float, float]:
    """(worst violation of the kinematic limits, of the force and power limits), as
    :func:`worst_violation` (<= 0: kept)."""
    if not np.all(np.isfinite(g)):
        return math.inf, math.inf
    kv, jv = exact.all_row_values(g)
    fc = force_columns(exact.rows)
    sv = exact.stop_violation(g)
    kin = max(float(kv[:, ~fc].max(initial=0.0)), float(jv.max(initial=0.0)),
              float(sv.max(initial=0.0))) - 1.0
    return kin, float(kv[:, fc].max(initial=0.0)) - 1.0


class BestIterate:
    """The lowest-cost limit-keeping iterate seen so far (the answer when no solver
    converges: iterations running out must not lose a plan that keeps every limit).

    With force rows it also keeps the *best compromise*: of the candidates that keep
    every kinematic limit but break a force or power limit, the one that breaks them
    least (then the cheaper): the answer when no candidate keeps every limit."""

    def __init__(self, prob: Transcription, exact: Transcription):
        self.prob, self.exact = prob, exact
        self.x, self.cost, self.source = None, math.inf, None
        self.d = None           # the best one's control points (ncp, 6)
        self.tracking = TrackingCost(prob)
        #: (force violation, cost, control points, source) of the best compromise
        self.compromise = None

    def _offer_compromise(self, g: np.ndarray, cost_of, d_of, source: str) -> None:
        if not self.prob.rows.forces or self.d is not None:
            return
        kin, force = split_violation(self.exact, g)
        if kin > 1e-9 or not math.isfinite(force):
            return
        key = (round(force, 9), cost_of())
        if self.compromise is None or key < self.compromise[:2]:
            self.compromise = key + (d_of(), source)

    def cost_of(self, x: np.ndarray) -> float:
        return self.tracking.value(x)

    def offer(self, x: np.ndarray, source: str, g: np.ndarray | None = None) -> None:
        """Keep ``x`` if it keeps every limit and costs less; ``g`` its knot rows
        (K, n_knot) when the caller has them."""
        if not np.all(np.isfinite(x)):
            return
        if g is None:
            _, g, _ = self.exact.evaluate(self.prob.control_points(x), jacobian=False)
        if not keeps_limits(self.exact, g):
            self._offer_compromise(g, lambda: self.cost_of(x),
                                   lambda: self.prob.control_points(np.array(x, float)), source)
            return
        c = self.cost_of(x)
        if c < self.cost:
            self.x, self.cost, self.source = np.array(x, float), c, source
            self.d = self.prob.control_points(self.x)

    def offer_points(self, d: np.ndarray, source: str) -> bool:
        """Keep the control points ``d`` (ncp, 6) if they keep every limit and cost less;
        unlike :meth:`offer` they may also move the points the transcription holds fixed
        (all but the first three, whose state is the window's start): checked and costed
        on the same window with every later point free.  True when kept."""
        prob = self.prob
        if not np.all(np.isfinite(d)):
            return False
        free = np.ones(prob.ncp, bool)
        free[:3] = prob.free_cp[:3]
        if not np.array_equal(d[~free], prob.d_fixed[~free]):
            return False                # another start: not an answer of this window
        wide = Transcription(prob.model, prob.opts, prob.dt, prob.ref, prob.B, prob.d_fixed,
                             free, prob.m, between=prob.between)
        exact = exact_problem(wide)
        _, g, _ = exact.evaluate(d, jacobian=False)
        if not keeps_limits(exact, g):
            self._offer_compromise(g, lambda: TrackingCost(wide).value(d[free].ravel()),
                                   lambda: np.array(d, float), source)
            return False
        c = TrackingCost(wide).value(d[free].ravel())
        if c >= self.cost:
            return False
        self.x, self.cost, self.source, self.d = None, c, source, np.array(d, float)
        return True

    def answer(self, stats: SolverStats, failures: list[str]):
        """The best iterate (not converged, every limit kept) and ``stats`` updated to say
        so, or no answer (None) and ``stats`` updated to say there was none.  ``failures`` "solver:
        status" texts of the solvers that failed, in order."""
        if self.d is None and self.compromise is not None:
            force, _, d, source = self.compromise
            return d.copy(), replace(
                stats, success=False, feasible=False, status=SolverStatus.BEST_COMPROMISE,
                message="; ".join(failures) + (
                    f"; no plan keeps the force and power limits: the best compromise "
                    f"({source}) keeps the kinematic limits and breaks them by "
                    f"{force:.3g} of a half range"),
                answer=f"best compromise ({source})")
        if self.d is None:
            return None, replace(stats, success=False, feasible=False,
                                 status=SolverStatus.NO_FEASIBLE_ITERATE,
                                 message="; ".join(failures) + "; no limit-keeping iterate")
        return self.d.copy(), replace(
            stats, success=False, feasible=True, status=SolverStatus.BEST_ITERATE,
            message="; ".join(failures) + f"; best limit-keeping iterate ({self.source})",
            answer=self.source)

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

__all__ = ["BestIterate", "exact_problem", "worst_violation", "keeps_limits"]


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


class BestIterate:
    """The lowest-cost limit-keeping iterate seen so far (the answer when no solver
    converges: iterations running out must not lose a plan that keeps every limit)."""

    def __init__(self, prob: Transcription, exact: Transcription):
        self.prob, self.exact = prob, exact
        self.x, self.cost, self.source = None, math.inf, None
        self.d = None           # the best one's control points (ncp, 6)
        self.tracking = TrackingCost(prob)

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
        if self.d is None:
            return None, replace(stats, success=False, feasible=False,
                                 status=SolverStatus.NO_FEASIBLE_ITERATE,
                                 message="; ".join(failures) + "; no limit-keeping iterate")
        return self.d.copy(), replace(
            stats, success=False, feasible=True, status=SolverStatus.BEST_ITERATE,
            message="; ".join(failures) + f"; best limit-keeping iterate ({self.source})",
            answer=self.source)

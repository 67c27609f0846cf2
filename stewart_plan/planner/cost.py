r"""The tracking cost with the user's tolerance spec as a dead band.

The transcription's cost is a sparse least-squares term :math:`|A x + c|^2`
(:meth:`~.transcription.Transcription.cost_terms`): weighted deviations at the knots
and the deviation jerk per control interval.  With a tolerance spec (``[spec]``,
:attr:`~.options.PlannerOptions.dead_band`, SI per DOF) a deviation inside the band
costs nothing and one beyond it costs as without the spec, from the band's edge:

.. math::  J(x) = \sum_r h_r(A_r x + c_r)^2, \qquad
           h_r(e) = \mathrm{sign}(e)\, \max(|e| - \beta_r, 0)

with :math:`\beta_r = W_j s_j` for the deviation residuals of DOF j (0 for the jerk
residuals, which the spec does not concern).  J is continuously differentiable and
piecewise quadratic.  The SQP hands it to the QP exactly: the residuals of the DOFs
with a band become *quadratically elastic* QP rows (:func:`stewart_plan.bandqp.solve`'s
``reg``: a row may leave :math:`[-\beta_r, \beta_r]` at the cost of the distance
squared), the others stay in the QP's Hessian.  So the QP's model of J is J itself
(the residuals are linear in x) and the SQP converges as fast as without a spec.
Without a spec J is the plain quadratic and its Hessian is constant.
"""
from __future__ import annotations

import math

import numpy as np

from ..intervals import dilate
from ..rotations import rot_upper_np
from ..tool_point import lever_map
from .reference import SI_TO_FILE
from .rows import ROW_WIDTH, row_windows
from .spline import JERK_STENCIL

__all__ = ["TrackingCost", "PROX_WEIGHT", "lever_terms", "lever_about"]

#: smallest weight of the banded residuals' change in the QP's Hessian: a proximal
#: term that keeps the Hessian positive definite where the deviation has a band and no
#: other cost, and changes the steps but not the solution
PROX_WEIGHT = 1e-6


def lever_terms(tool_point, ref, interval_knots: np.ndarray):
    """Which deviations make up each DOF's cost residual: ``(terms, offset)``, ``terms``
    a pair (the knots', the control intervals') of six lists of ``(DOF i, multiplier
    (n,) or None for 1)``, ``offset`` (K, 3) m or None, a constant added to the knots'
    translation residuals.

    Without a tool point DOF j's residual is its own deviation.  At a tool point c the
    translation residuals are the point's deviation, ``δp + M δθ + o``, with ``M`` of
    :func:`stewart_plan.tool_point.lever_map` at the angles of the reference ``ref``
    (:class:`~.reference.Reference`; o = 0: exact to first order in the rotation's
    deviation) or, with ``ref.lever``, at a first plan's angles with the second-order
    remainder o there (:func:`lever_about`); the jerk's at the knots ``interval_knots``
    that start each interval.
    """
    plain = [[(j, None)] for j in range(6)]
    if tool_point is None:
        return (plain, plain), None
    theta = ref.pose[:, 3:6] if ref.lever is None else ref.lever[:, :3]
    out = []
    for M in (lever_map(theta, tool_point), lever_map(theta[interval_knots], tool_point)):
        out.append([[(j, None)] + [(3 + i, M[:, j, i]) for i in range(3)] for j in range(3)]
                   + plain[3:])
    return (out[0], out[1]), None if ref.lever is None else ref.lever[:, 3:]


def lever_about(theta_ref: np.ndarray, theta: np.ndarray, tool_point) -> np.ndarray:
    """``Reference.lever`` (K, 6) for linearising the tool point's cost about the angles
    ``theta`` (K, 3) rad of a plan instead of the reference's ``theta_ref`` (K, 3): those
    angles and the remainder ``o = (R(θ) - R(θ_r)) c - M(θ) (θ - θ_r)`` (K, 3) m, so
    that the point's deviation is ``δp + M(θ) δθ + o`` to second order about ``θ``."""
    c = np.asarray(tool_point, float)
    M = lever_map(theta, c)
    o = (rot_upper_np(theta) @ c - rot_upper_np(theta_ref) @ c
         - np.einsum("kri,ki->kr", M, theta - theta_ref))
    return np.hstack([theta, o])


class TrackingCost:
    """J(x) of a transcription, its gradient, and the QP model of it.

    ``x`` (nx,) the free control points (SI); a Hessian is given as its lower band
    ``Hb`` (b + 1, nx) with ``Hb[d, i] = H[i + d, i]`` and b >= ROW_WIDTH - 1 (the band
    the QP's rows need)."""

    def __init__(self, prob):
        self.nres, self.rows, self.cols, self.vals, self.c = prob.cost_terms()
        self._values: list[tuple[np.ndarray, float]] = []
        nx = prob.nx
        self.nx = nx
        self.K = prob.K
        W = np.asarray(prob.opts.weights, float) * SI_TO_FILE
        band = np.asarray(prob.opts.dead_band, float) * W
        # the deviation residuals come first, DOF by DOF, K each (cost_terms' order)
        self.beta = np.zeros(self.nres)
        self.beta[:6 * prob.K] = np.repeat(band, prob.K)
        banded = self.beta > 0
        # only residuals that a free control point moves (the others are constants)
        moved = np.zeros(self.nres, bool)
        moved[self.rows] = True
        self.band_ids = np.flatnonzero(banded & moved)
        self.has_band = bool(self.band_ids.size)
        starts = np.searchsorted(self.rows, np.arange(self.nres))
        pos = np.arange(self.rows.size) - starts[self.rows]
        width = max(int(pos.max(initial=-1)) + 1, 1)
        C = np.full((self.nres, width), -1, dtype=np.int64)
        V = np.zeros((self.nres, width))
        C[self.rows, pos] = self.cols
        V[self.rows, pos] = self.vals
        # every residual's pairs of nonzeros (i >= j) -> flat index into the band array
        pi, pj = np.tril_indices(width)
        ci, cj = C[:, pi], C[:, pj]
        ok = (ci >= 0) & (cj >= 0)
        lo, hi = np.minimum(ci, cj), np.maximum(ci, cj)
        self.b = max(ROW_WIDTH - 1, int((hi - lo)[ok].max(initial=0)))
        res = np.broadcast_to(np.arange(self.nres)[:, None], ci.shape)[ok]
        idx, prod = ((hi - lo) * nx + lo)[ok], 2.0 * (V[:, pi] * V[:, pj])[ok]

        def band_of(weight):
            flat = np.bincount(idx, prod * weight[res], minlength=(self.b + 1) * nx)
            return flat.reshape(self.b + 1, nx)
        # the unbanded residuals' Hessian, constant; the banded ones are the QP's rows,
        # their Hessian (Hb_band) only for the proximal term
        self.Hb = band_of(np.where(banded, 0.0, 1.0))
        self.Hb_band = band_of(banded.astype(float)) if banded.any() else None
        self._plain = np.where(banded, 0.0, 1.0)
        if self.has_band:
            # the banded residuals as QP rows
            row_of = np.full(self.nres, -1, dtype=np.int64)
            row_of[self.band_ids] = np.arange(self.band_ids.size)
            mine = row_of[self.rows] >= 0
            self.band_c0, self.band_Ar = row_windows(
                self.band_ids.size, nx, row_of[self.rows[mine]], self.cols[mine],
                self.vals[mine])

    def residual(self, x: np.ndarray) -> np.ndarray:
        """A x + c (nres,), before the dead band."""
        return self.c + np.bincount(self.rows, self.vals * x[self.cols], minlength=self.nres)

    def _hinge(self, e: np.ndarray) -> np.ndarray:
        if not self.has_band:
            return e
        return np.sign(e) * np.maximum(np.abs(e) - self.beta, 0.0)

    def value(self, x: np.ndarray) -> float:
        """J(x) (the last two points' values kept: an SQP iteration asks at the same
        points for its start, its merit, the best iterate and its convergence test)."""
        for cx, v in self._values:
            if np.array_equal(cx, x):
                return v
        h = self._hinge(self.residual(x))
        v = float(h @ h)
        self._values = [(np.array(x, float, copy=True), v)] + self._values[:1]
        return v

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """dJ/dx (nx,)."""
        h = self._hinge(self.residual(x))
        return 2.0 * np.bincount(self.cols, self.vals * h[self.rows], minlength=self.nx)

    def model(self, x: np.ndarray, prox: float = PROX_WEIGHT, rows: np.ndarray | None = None):
        """The QP's model of J at ``x``: (gradient of the unbanded part (nx,), the band
        Hb of its Hessian plus ``prox`` times the banded residuals' (a proximal term on
        the step: the band leaves directions where nothing else bounds it), banded rows
        or None).  The banded rows are (c0 (mb,), Ar (mb, ROW_WIDTH), lo (mb,), hi (mb,),
        reg (mb,)) for :func:`bandqp.solve`: the step dx keeps residual r within its
        band for free, beyond it at a cost of the distance squared (reg = 1/2).  ``rows``
        (mask over ``band_ids``) keeps only some of them: the model is then exact as
        long as the step keeps the others within their band (:meth:`missing`)."""
        e = self.residual(x)
        grad = 2.0 * np.bincount(self.cols, self.vals * (e * self._plain)[self.rows],
                                 minlength=self.nx)
        if not self.has_band:
            return grad, self.Hb, None
        keep = slice(None) if rows is None else rows
        ids = self.band_ids[keep]
        eb, bb = e[ids], self.beta[ids]
        Hb = self.Hb + max(prox, PROX_WEIGHT) * self.Hb_band
        return grad, Hb, (self.band_c0[keep], self.band_Ar[keep], -bb - eb, bb - eb,
                          np.full(eb.size, 0.5))

    def missing(self, x: np.ndarray, rows: np.ndarray | None, level: float) -> np.ndarray:
        """Mask over ``band_ids`` of the banded residuals beyond ``level`` x their band
        at ``x`` that ``rows`` (a mask, or None for none yet) leaves out."""
        e = self.residual(x)[self.band_ids]
        far = np.abs(e) > level * self.beta[self.band_ids]
        return far if rows is None else far & ~rows

    def grow(self, rows: np.ndarray | None, new: np.ndarray, knots: int) -> np.ndarray:
        """``rows`` with ``new`` and, in the same DOF, the residuals within ``knots``
        knots of them (a band is left over stretches, not at single knots)."""
        grid = np.zeros((self.K, 6), bool)
        j, k = np.divmod(self.band_ids[new], self.K)
        grid[k, j] = True
        grid = dilate(grid, knots)
        j, k = np.divmod(self.band_ids, self.K)
        near = grid[k, j]
        return near if rows is None else rows | near


def cost_terms_of(tr):
    """Sparse A (as triplets) and b of the transcription ``tr``'s weighted deviation and
    jerk residuals: (number of residuals, rows, cols, values, b)."""
    W = np.asarray(tr.opts.weights, float) * SI_TO_FILE   # per SI unit
    tau3 = tr.opts.jerk_weight ** 3
    rows, cols, vals, b = [], [], [], []
    nres = 0
    nint = tr.ncp - 3
    jerk_cps = np.arange(nint)[:, None] + np.arange(4)[None, :]
    # the jerk of one control interval stands for its m knots
    jerk_coef = np.broadcast_to(JERK_STENCIL * tau3 / tr.h ** 3 * math.sqrt(tr.m), (nint, 4))
    # at a tool point, DOF j's residual is the point's deviation (lever_terms)
    levers, offset = lever_terms(tr.opts.tool_point, tr.ref,
                                 np.minimum(np.arange(nint) * tr.m, tr.K - 1))
    for n, (cp, coef0) in enumerate(((tr.cps, tr.w0), (jerk_cps, jerk_coef))):
        free = tr.free_cp[cp]
        rr = nres + np.broadcast_to(np.arange(cp.shape[0])[:, None], cp.shape)
        for j in range(6):
            bj = W[j] * offset[:, j] if n == 0 and j < 3 and offset is not None else 0.0
            for i, mult in levers[n][j]:
                coef = coef0 * W[j] if mult is None else coef0 * (W[j] * mult)[:, None]
                rows.append(rr[free])
                cols.append(tr.cp_index[cp[free]] * 6 + i)
                vals.append(coef[free])
                bj = bj + (coef * np.where(free, 0.0, tr.d_fixed[cp, i])).sum(axis=1)
            b.append(bj)
            rr = rr + cp.shape[0]
            nres += cp.shape[0]
    rows, cols, vals = (np.concatenate(a) for a in (rows, cols, vals))
    if tr.opts.tool_point is not None:    # TrackingCost wants them row by row
        order = np.argsort(rows, kind="stable")
        rows, cols, vals = rows[order], cols[order], vals[order]
    return nres, rows, cols, vals, np.concatenate(b)

r"""The rows that keep the limits between a plan's knots, where its knots are coarse.

Ruckig moves each leg from knot to knot jerk-limited (:mod:`stewart_plan.smoothing`).
The knot rows keep every limit at the knots; inside a knot interval the leg passes them
by up to J dt^2 / 8 in speed and J dt / 4 in acceleration (J = ``max_jerk``), which the
margins hold on knots up to 10 ms apart.  On coarser knots (:func:`between_knot_rows`)
the row table (:class:`~.rows.RowTable` with ``between``) adds:

===========  ============================================================================
block        rows
===========  ============================================================================
turn_up,     at every knot, per leg: :math:`|\dot l| + \ddot l^2 / 2 j_{max} \le
turn_down    (1 - \mu_v)\, v_{max}`, the fastest a jerk-limited move through the knot
             state goes just before or just after it (else ruckig refuses the knot, or
             passes the speed limit after it); it implies the speed row, which is left
             out
length_mid,  on every knot interval, per leg: the quintic through the two knot states
speed_mid,   (the jerk rows' curve) within the stroke and the speed limit at the middle
accel_q1,    of the interval, within the acceleration limit at a quarter, the middle and
accel_mid,   three quarters, and within the jerk limit at the middle (the plan's own
accel_q3,    path inside the interval: where it passes a limit, ruckig's move either
jerk_mid     does or reaches the knot late)
===========  ============================================================================

Every interval row is linear in the two knots' (l, v, a), scaled to the jerk rows'
bounds, so it shares their machinery (the C of ``_rows.c`` reads its knot columns from
:func:`interval_columns`); the length row reads the helper column length_off.
"""
from __future__ import annotations

import numpy as np

from ..geometry import Platform
from .options import PlannerOptions
from .rows import RowTable

__all__ = ["FINE_KNOT_S", "between_knot_rows", "with_between_rows", "between_coefficients",
           "TurnCurvature",
           "interval_columns", "MID_LENGTH", "MID_SPEED", "QUARTER_ACCELS", "JERK_MID"]

#: Inside a knot interval, from the same quintic (the between-knot rows,
#: :func:`between_knot_rows`): the leg length at its middle, coefficients on (l_k, v_k,
#: a_k, l_k+1, v_k+1, a_k+1) times (1, h, h^2, ...) ...
MID_LENGTH = np.array([0.5, 5.0 / 32.0, 1.0 / 64.0, 0.5, -5.0 / 32.0, 1.0 / 64.0])
#: ... the leg speed there, times (h^-1, 1, h, ...) ...
MID_SPEED = np.array([-15.0 / 8.0, -7.0 / 16.0, -1.0 / 32.0, 15.0 / 8.0, -7.0 / 16.0,
                      1.0 / 32.0])
#: ... the acceleration at a quarter, the middle and three quarters of it, times (h^-2,
#: h^-1, 1, ...) ...
QUARTER_ACCELS = np.array([[-5.625, -3.9375, -0.28125, 5.625, -1.6875, 0.15625],
                           [0.0, -1.5, -0.25, 0.0, 1.5, -0.25],
                           [5.625, 1.6875, 0.15625, -5.625, 3.9375, -0.28125]])
#: ... and its jerk there, times (h^-3, h^-2, h^-1, ...) as JERK_ENDS
JERK_MID = np.array([30.0, 15.0, 1.5, -30.0, 15.0, -1.5])

#: knot period (s) up to which the knot rows keep the limits between the knots too
FINE_KNOT_S = 0.01


def between_knot_rows(platform: Platform, opts: PlannerOptions, dt: float) -> bool:
    """Whether a plan on knots ``dt`` s apart needs the rows that keep the limits
    between its knots (this module's rows).

    Between two knots ruckig moves the legs jerk-limited, and a jerk-limited move
    through a knot state (v, a) reaches the speed |v| + a^2 / 2J just before or just
    after it (J = ``max_jerk``); inside an interval of length dt the speed passes the
    values at its ends by up to J dt^2 / 8, the acceleration by up to J dt / 4.  On
    knots up to ``FINE_KNOT_S`` apart the knot rows and their margins keep ruckig's
    setpoints within the limits and on time (the robustness corpus's random problems,
    whose jerk limits reach 60 m/s^3), unless J dt^2 / 8 passes the speed margin; on
    coarser knots ruckig would refuse a knot, pass a limit or reach a knot late
    unless each knot's turn speed and the plan's path inside each interval are
    bounded too.
    """
    return (dt > FINE_KNOT_S * (1.0 + 1e-9)
            or platform.max_jerk * dt * dt / 8.0 > opts.speed_margin * platform.max_speed)


def with_between_rows(tr, g: np.ndarray, J: np.ndarray | None):
    """The knot model's rows g (K, n) and Jacobian J (K, n, 18) or None of the
    transcription ``tr``, with the turn speed rows and the helper column appended
    (K, n + 18), (K, n + 18, 18).

    turn_up = 1 - (v + a^2 / 2 j_max) / v_max and turn_down = 1 + (v - a^2 / 2 j_max)
    / v_max per leg, from its speed v and acceleration a rows: both >= mu_v is
    |v| + a^2 / 2 j_max <= (1 - mu_v) v_max, the fastest a jerk-limited leg moves
    just before or just after the knot (smooth, unlike v -+ a|a| / 2 j_max, and it
    implies the speed row, which the turn table leaves out).  The helper length_off
    = l - (l_min + l_max) / 2 carries the mid-interval length row (a row is
    homogeneous in the columns it reads)."""
    p = tr.model.platform
    n = g.shape[1]
    V, A = g[:, tr.rows["speed"].cols], g[:, tr.rows["accel"].cols]
    q = A * A / (2.0 * p.max_jerk)
    up, dn = tr.rows["turn_up"].cols, tr.rows["turn_down"].cols
    gt = np.empty((g.shape[0], tr.rows.n_knot))
    gt[:, :n] = g
    gt[:, up] = 1.0 - (V + q) / p.max_speed
    gt[:, dn] = 1.0 + (V - q) / p.max_speed
    L, off = tr.rows["length"].cols, tr.rows["length_off"].cols
    gt[:, off] = g[:, L] - 0.5 * (p.min_length + p.max_length)
    if J is None:
        return gt, None
    Jt = np.empty((g.shape[0], tr.rows.n_knot, J.shape[2]))
    Jt[:, :n] = J
    dV = J[:, tr.rows["speed"].cols]
    dq = J[:, tr.rows["accel"].cols] * (A / p.max_jerk)[:, :, None]
    Jt[:, up] = -(dV + dq) / p.max_speed
    Jt[:, dn] = (dV - dq) / p.max_speed
    Jt[:, off] = J[:, L]
    return gt, Jt


def between_coefficients(tr) -> np.ndarray:
    """(6, 6) coefficients of the between-knot interval rows of ``tr``
    (``RowTable.BETWEEN_INTERVAL``) on the columns of :func:`interval_columns` at knots
    k and k + 1, scaled by (1 - mu_j) j_max over the half width of the row's own bound
    with its margin (the jerk rows' bounds; jerk_mid is a jerk row)."""
    p, h = tr.model.platform, tr.dt
    vlim = tr.rows.limits("speed", p, tr.opts)[1]
    alim = tr.rows.limits("accel", p, tr.opts)[1]
    llo, lhi, _ = tr.rows.limits("length", p, tr.opts)
    return np.vstack([MID_LENGTH * np.array([1.0, h, h * h, 1.0, h, h * h])
                      * (tr.jmax / (0.5 * (lhi - llo))),
                      MID_SPEED / np.array([h, 1.0, 1.0 / h, h, 1.0, 1.0 / h])
                      * (tr.jmax / vlim),
                      QUARTER_ACCELS / np.array([h * h, h, 1.0, h * h, h, 1.0])
                      * (tr.jmax / alim),
                      JERK_MID / np.array([h ** 3, h ** 2, h, h ** 3, h ** 2, h])])


def interval_columns(rows: RowTable) -> np.ndarray:
    """(n_interval / 6, 6) the knot-row columns (of leg 1; leg i adds i - 1) each kind of
    interval row combines at knot k (three) and k + 1 (three): length, speed and
    acceleration, the helper length_off in place of the length for length_mid."""
    lva = [rows["length"].start, rows["speed"].start, rows["accel"].start]
    table = [lva + lva] * (rows.n_interval // 6)
    if rows.between:
        k = 2 + rows.BETWEEN_INTERVAL.index("length_mid")
        off = [rows["length_off"].start] + lva[1:]
        table[k] = off + off
    return np.array(table, np.int64)


class TurnCurvature:
    r"""The curvature of the selected turn rows, for IPOPT's Hessian of the Lagrangian
    (the SQP's line search and second-order correction follow it; IPOPT, whose
    Gauss-Newton Hessian would hold the cost's alone, cycles around the curved
    bounds without it).

    A turn row is :math:`1 - (v \pm a^2 / 2 j_{max}) / v_{max}`; with the IK's own
    curvature left out (as in the cost's Gauss-Newton Hessian) its Hessian in the free
    control points x is :math:`-\nabla a\, \nabla a^T / (j_{max} v_{max})`, and the
    Lagrangian's term :math:`-\lambda \nabla a \nabla a^T / (j_{max} v_{max})`
    (IPOPT's multiplier lambda of a lower bound is <= 0) is positive semidefinite: with
    lambda clipped at 0 the Hessian stays convex.  ``tr`` a transcription with the
    between-knot rows, ``sel`` its row selection; :attr:`rows`, :attr:`cols` (n,) the
    upper-triangle entries (row <= col, duplicates summed by the caller) that
    :meth:`values` fills."""

    def __init__(self, tr, sel):
        self.tr = tr
        rows = tr.rows
        up, dn = rows["turn_up"], rows["turn_down"]
        cc = sel.cc
        turn = ((cc >= up.start) & (cc < up.start + 6)) | ((cc >= dn.start) & (cc < dn.start + 6))
        #: the selected rows (indices into the selection's rows) that are turn rows
        self.idx = np.flatnonzero(turn)
        self.kk = sel.kk[self.idx]
        leg = np.where(cc[self.idx] >= dn.start, cc[self.idx] - dn.start, cc[self.idx] - up.start)
        self.acol = rows["accel"].start + leg
        cps = tr.cps[self.kk]                                            # (n, 4)
        ok = cps < tr.ncp
        ok[ok] &= tr.free_cp[cps[ok]]
        col = np.where(ok, tr.cp_index[np.minimum(cps, tr.ncp - 1)], -1)
        col = (col[:, :, None] * 6 + np.arange(6)[None, None, :]).reshape(-1, col.shape[1] * 6)
        col[np.repeat(~ok, 6, axis=1)] = -1                               # (n, 24)
        r = np.broadcast_to(col[:, :, None], col.shape + (col.shape[1],))
        c = np.broadcast_to(col[:, None, :], r.shape)
        #: (n, 24, 24) entries of each row's outer product that are kept
        self.keep = (r >= 0) & (c >= 0) & (r <= c)
        self.rows, self.cols = r[self.keep], c[self.keep]
        p = tr.model.platform
        self.scale = 1.0 / (p.max_jerk * p.max_speed * tr.gsc[cc[self.idx]])

    @property
    def size(self) -> int:
        """Number of selected turn rows."""
        return int(self.idx.size)

    def values(self, x: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """Values (as :attr:`rows`, :attr:`cols`) of the turn rows' Lagrangian curvature
        at the free control points ``x`` with the selection's multipliers ``lam``
        (sel.ng,)."""
        w = np.maximum(-np.asarray(lam)[self.idx], 0.0) * self.scale      # (n,)
        if not self.size:
            return np.zeros(0)
        _, _, J = self.tr.evaluate_at(x, jacobian=True)
        G = self.tr._blocks(self.kk, J[self.kk, self.acol, :]).reshape(self.size, -1)
        return (w[:, None, None] * G[:, :, None] * G[:, None, :])[self.keep]

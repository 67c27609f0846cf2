r"""The stop rows: from the last knot (and a free first knot, in reversed time) the legs
can stop within every limit.

After the horizon the parking move stops each leg the fastest way
(:mod:`stewart_plan.stopping`); before a free start the homing move plays that stop
backwards from the first knot state with its speed reversed.  No stop travels less, so
the rows below are what a limit-keeping parking (homing) move needs, and all it needs:

=========  ===================================================================
row        at the knot k, per leg, with :math:`\sigma` = +1 (last knot) or -1 (first)
=========  ===================================================================
stop_up    :math:`l_{min} + \mu_s \le l_k + e_{up}(\sigma \dot l_k, \ddot l_k)
           \le l_{max} - \mu_s`
stop_down  :math:`l_{min} + \mu_s \le l_k + e_{down}(\sigma \dot l_k, \ddot l_k)
           \le l_{max} - \mu_s`
stop_turn  :math:`|\sigma \dot l_k + \ddot l_k |\ddot l_k| / 2 j_{max}|
           \le (1 - \mu_v)\, v_{max}`
=========  ===================================================================

with half the margins :math:`\mu_s, \mu_v` of the knot rows (at rest a stop row is
its knot's stroke row to first order: two copies of an active row).
``e_up`` >= 0 and ``e_down`` <= 0 are the stop's excursions, under the platform's
``max_accel`` and ``max_jerk`` (the limits the smoother's ruckig is given).  Their
derivatives are exact (:func:`~stewart_plan.stopping.stop_extremes`), so each row's
Jacobian is the chain rule through the knot's length, speed and acceleration rows.
The rows are few (18 per end) and always in the NLP once their knot can move.
"""
from __future__ import annotations

import numpy as np

from ..stopping import stop_extremes
from .rows import row_windows

__all__ = ["StopRows", "STOP_KINDS", "stop_blocks", "stop_band_rows"]

#: the rows of one end, per leg: excursion up, excursion down, turn speed
STOP_KINDS = ("stop_up", "stop_down", "stop_turn")


class StopRows:
    """The stop rows of a transcription ``tr`` at its first knot (``first``: a free
    start) and its last knot (``last``: the end of the horizon).

    Row r sits at knot ``k[r]`` with sign ``sign[r]``, of kind ``kind[r]``
    (:data:`STOP_KINDS`) and leg ``leg[r]``; ``lo``, ``hi``, ``scale`` (n,) are its
    bounds and scale with the transcription's margins (SI).
    """

    def __init__(self, tr, first: bool, last: bool):
        ends = ([(0, -1.0)] if first else []) + ([(tr.K - 1, 1.0)] if last else [])
        n_end = 6 * len(STOP_KINDS)
        self.k = np.repeat([k for k, _ in ends], n_end).astype(np.int64)
        self.sign = np.repeat([s for _, s in ends], n_end)
        self.kind = np.tile(np.repeat(np.arange(len(STOP_KINDS)), 6), len(ends))
        self.leg = np.tile(np.arange(6), len(STOP_KINDS) * len(ends))
        self.n = self.k.size
        rows, p = tr.rows, tr.model.platform
        # half the margins: where the stop is short (at rest) a row is its knot's stroke
        # (speed) row to first order, and two copies of an active row have no unique
        # multipliers (IPOPT then wanders); the rows themselves keep the limits
        half = tr.opts.scaled_margins(0.5)
        llo, lhi, lsc = rows.limits("length", p, half)
        vlo, vhi, vsc = rows.limits("speed", p, half)
        turn = self.kind == 2
        self.lo = np.where(turn, vlo, llo)
        self.hi = np.where(turn, vhi, lhi)
        self.scale = np.where(turn, vsc, lsc)
        self.amax, self.jmax = p.max_accel, p.max_jerk
        self._cols = [rows[b].start + self.leg for b in ("length", "speed", "accel")]

    def _stops(self, g: np.ndarray):
        """Lengths (n,), the excursions' values and derivatives on (v, a) (n,) each.

        Beyond the acceleration limit (an iterate on its way) the excursions continue
        linearly in the acceleration from the limit, their derivative on the speed the
        one at the limit: the stop's own formulas there (a jerk phase of negative
        length) sent IPOPT's iterates astray.  Within it, values and derivatives are
        exact."""
        L, V, A = (g[self.k, c] for c in self._cols)
        Ac = np.clip(A, -self.amax, self.amax)
        st = stop_extremes(self.sign * V, Ac, self.amax, self.jmax, gradient=True)
        up, down = self.kind == 0, self.kind == 1
        val = np.select([up, down], [L + st.up, L + st.down], st.turn)
        cv = np.select([up, down], [st.d_up[0], st.d_down[0]], st.d_turn[0]) * self.sign
        ca = np.select([up, down], [st.d_up[1], st.d_down[1]], st.d_turn[1])
        over = np.where(up | down, A - Ac, 0.0)
        turn = ~(up | down)
        val = val + ca * over + np.where(turn, (A * np.abs(A) - Ac * np.abs(Ac)) / (2 * self.jmax), 0.0)
        ca = np.where(turn, np.abs(A) / self.jmax, ca)
        return val, cv, ca

    def values(self, g: np.ndarray) -> np.ndarray:
        """(n,) row values (m, m/s) from the knot rows ``g`` (K, n_knot)."""
        return self._stops(g)[0]

    def jacobian(self, g: np.ndarray, J: np.ndarray) -> np.ndarray:
        """(n, 18) d(row)/d(upper state at the row's knot) from the knot rows ``g`` and
        their Jacobian ``J`` (K, n_knot, 18)."""
        _, cv, ca = self._stops(g)
        dL, dV, dA = (J[self.k, c, :] for c in self._cols)
        cl = (self.kind != 2).astype(float)
        return cl[:, None] * dL + cv[:, None] * dV + ca[:, None] * dA

    def violation(self, g: np.ndarray) -> np.ndarray:
        """(n,) normalised violations (1 at the margin's bound, > 1 beyond; NaN -> inf)."""
        val = self.values(g)
        mid, half = 0.5 * (self.lo + self.hi), 0.5 * (self.hi - self.lo)
        out = np.abs(val - mid) / half
        return np.where(np.isfinite(out), out, np.inf)


def stop_blocks(tr, sel, g: np.ndarray, J: np.ndarray) -> np.ndarray:
    """d(row)/d(control points j_k .. j_k+3) (n, 4, 6) of the stop rows of ``tr`` in the
    selection ``sel``, scaled (as its other rows), from the knot rows ``g`` and their
    Jacobian ``J``."""
    st, sr = tr.stop, sel.stop
    Js = st.jacobian(g, J)[sr] / st.scale[sr][:, None]                      # (n, 18)
    return tr._blocks(st.k[sr], Js)


def stop_band_rows(tr, sel, g: np.ndarray, J: np.ndarray, vals: np.ndarray,
                   c0: np.ndarray, Ar: np.ndarray):
    """The banded QP's (values, c0, Ar) of the rows of ``tr`` in ``sel``, given those of the
    knot and interval rows (``vals`` and ``Ar`` sized for every selected row, ``c0`` for
    those before the stop rows), with the stop rows' filled in."""
    st, sr = tr.stop, sel.stop
    n = sr.size
    n0 = sel.ng - n
    vals[n0:] = st.values(g)[sr] / st.scale[sr]
    cps = tr.cps[st.k[sr]]                                                   # (n, 4)
    cols = tr.cp_index[cps][:, :, None] * 6 + np.arange(6)                   # (n, 4, 6)
    free = np.broadcast_to(tr.free_cp[cps][:, :, None], cols.shape)
    rows = np.broadcast_to(np.arange(n)[:, None, None], cols.shape)
    c0s, Ars = row_windows(n, tr.nx, rows[free], cols[free], stop_blocks(tr, sel, g, J)[free])
    Ar[n0:] = 0.0
    Ar[n0:, :Ars.shape[1]] = Ars
    return vals, np.concatenate([c0[:n0], c0s]), Ar

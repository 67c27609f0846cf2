r"""The fastest stop of one jerk-limited actuator, and how far it travels (SI).

From a speed ``v`` and an acceleration ``a`` (``|a| <= A``), the time-optimal move to
rest (speed and acceleration zero) under ``|jerk| <= J`` and ``|acceleration| <= A`` is
what ruckig's velocity interface computes for a target speed of zero: jerk
:math:`-\sigma J` until the acceleration reaches :math:`a_1 = -\sigma\sqrt{J \sigma v +
a^2/2}` (or :math:`-\sigma A`, then held), then :math:`+\sigma J` back to zero, where
:math:`\sigma` is the sign of the *turn speed*

.. math::  v_\mathrm{turn} = v + \frac{a\,|a|}{2J},

the speed at which the acceleration is back to zero the fastest way; every stop
passes through it, so the stop keeps the speed limit exactly when
:math:`|v_\mathrm{turn}| \le v_{max}`.  Without a hold the stop travels

.. math::  p_\mathrm{end} = \frac{(s^2 - a^2/2)\,u + a u^2/2 - u^3/6 + s^3/6}{J^2},
           \qquad s = \sqrt{Jv + a^2/2},\ u = a + s

(for :math:`\sigma = 1`; the other sign by symmetry), with the gradient
:math:`\partial p/\partial v = (2a + 3s)/2J`, :math:`\partial p/\partial a = v/J +
a(2a + 3s)/2J^2`, which has no singularity at rest.  With a hold (:math:`s > A`) the
three phases are integrated, their durations' derivatives carried along.  When the
speed starts against :math:`v_\mathrm{turn}` the position first turns where the speed
crosses zero, at :math:`t_c = (a - \sqrt{a^2 + 2Jv})/J` (:math:`\sigma = 1`): that turn
is the stop's other extreme.

:func:`stop_extremes` gives the stop's farthest excursions up and down (each at
least 0, the start) and the turn speed, with their derivatives: the planner's stop rows
(:mod:`stewart_plan.planner.transcription`) hold the last knot (and a free first knot,
in reversed time) to a stop within the stroke, and the smoother's parking and homing
moves brake this way (:mod:`stewart_plan.smoothing.moves`).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["Stop", "stop_extremes", "turn_speed"]


class Stop(NamedTuple):
    """The fastest stop's extremes (arrays of the shape of ``v``), SI.

    ``up`` >= 0 and ``down`` <= 0: its largest excursions above and below the start (m);
    ``turn``: the turn speed (m/s, the extreme speed on the way); ``duration`` (s).
    ``d_up``, ``d_down``, ``d_turn``: their derivatives, each (2, ...) with respect to
    (v, a) (None unless asked for).
    """

    up: np.ndarray
    down: np.ndarray
    turn: np.ndarray
    duration: np.ndarray
    d_up: np.ndarray | None = None
    d_down: np.ndarray | None = None
    d_turn: np.ndarray | None = None


def turn_speed(v, a, jmax: float) -> np.ndarray:
    """``v + a|a| / (2 jmax)`` (m/s): the speed when the acceleration is back at zero the
    fastest way (see the module docstring)."""
    v, a = np.asarray(v, float), np.asarray(a, float)
    return v + a * np.abs(a) / (2.0 * jmax)


def stop_extremes(v, a, amax: float, jmax: float, gradient: bool = False) -> Stop:
    """The fastest stop from speed ``v`` (m/s) and acceleration ``a`` (m/s²,
    ``|a| <= amax``) under ``amax`` and ``jmax`` (m/s³): see :class:`Stop`.  Arrays
    broadcast.  Beyond ``amax`` the same formulas continue smoothly (the planner's
    iterates may pass the acceleration limit on their way, and need the rows'
    derivatives there too); a real stop starts within it."""
    v, a = np.broadcast_arrays(np.asarray(v, float), np.asarray(a, float))
    J, A = float(jmax), float(amax)
    vt = turn_speed(v, a, J)
    sg = np.where(vt >= 0, 1.0, -1.0)
    V, Aa = sg * v, sg * a                      # mirrored: the stop brakes downwards
    q = np.maximum(J * V + 0.5 * Aa * Aa, 0.0)
    s = np.sqrt(q)
    hold = s > A
    # without a hold: the closed form and its gradient
    u = Aa + s
    p_a = ((q - 0.5 * Aa * Aa) * u + 0.5 * Aa * u * u - u ** 3 / 6 + s ** 3 / 6) / J ** 2
    gv_a = (2 * Aa + 3 * s) / (2 * J)
    ga_a = V / J + Aa * (2 * Aa + 3 * s) / (2 * J ** 2)
    dur_a = (Aa + 2 * s) / J
    # with a hold at -A: the three phases, the durations' gradients carried along
    t1 = (Aa + A) / J
    t2 = np.maximum(q - A * A, 0.0) / (J * A)
    t3 = np.full_like(V, A / J)
    z = np.zeros_like(V)
    p, vv, aa = z.copy(), V.copy(), Aa.copy()
    gp = [z.copy(), z.copy()]
    gvv = [np.ones_like(V), z.copy()]
    gaa = [z.copy(), np.ones_like(V)]
    for t, j, gt in ((t1, -J, (z, np.full_like(V, 1.0 / J))),
                     (t2, 0.0, (np.full_like(V, 1.0 / A), Aa / (J * A))),
                     (t3, J, (z, z))):
        p_n = p + vv * t + aa * t * t / 2 + j * t ** 3 / 6
        v_n = vv + aa * t + j * t * t / 2
        a_n = aa + j * t
        gp = [gp[i] + gvv[i] * t + gaa[i] * t * t / 2 + v_n * gt[i] for i in range(2)]
        gvv = [gvv[i] + gaa[i] * t + a_n * gt[i] for i in range(2)]
        gaa = [gaa[i] + j * gt[i] for i in range(2)]
        p, vv, aa = p_n, v_n, a_n
    p_end = np.where(hold, p, p_a)
    g_end = (np.where(hold, gp[0], gv_a), np.where(hold, gp[1], ga_a))
    duration = np.where(hold, t1 + t2 + t3, dur_a)
    # a speed against the stop's direction: the position turns where it crosses zero
    cross = V < 0
    r = np.sqrt(np.maximum(Aa * Aa + 2 * J * V, 0.0))
    tc = np.where(cross, (Aa - r) / J, 0.0)
    p_c = V * tc + Aa * tc * tc / 2 - J * tc ** 3 / 6
    g_c = (tc, tc * tc / 2)
    # extremes in the mirrored frame: the end (and the turn), or the start (0)
    hi_end = p_end > 0
    lo_c = cross & (p_c < 0)
    lo_end = ~lo_c & (p_end < 0)
    P_hi = np.where(hi_end, p_end, 0.0)
    P_lo = np.where(lo_c, p_c, np.where(lo_end, p_end, 0.0))
    up = np.where(sg > 0, P_hi, -P_lo)
    down = np.where(sg > 0, P_lo, -P_hi)
    if not gradient:
        return Stop(up, down, vt, duration)
    # d/d(v, a) of sg * P(sg v, sg a) is P's gradient at the mirrored point
    G_hi = np.stack([np.where(hi_end, g, 0.0) for g in g_end])
    G_lo = np.stack([np.where(lo_c, gc, np.where(lo_end, ge, 0.0)) for gc, ge in zip(g_c, g_end)])
    d_up = np.where(sg > 0, G_hi, G_lo)
    d_down = np.where(sg > 0, G_lo, G_hi)
    d_turn = np.stack([np.ones_like(V), np.abs(a) / J])
    return Stop(up, down, vt, duration, d_up, d_down, d_turn)

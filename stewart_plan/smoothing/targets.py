"""What ruckig is asked to reach, and with how much jerk (SI; docs/design.md §5).

:func:`check_targets` clamps the planner's round-off beyond the actuator limits on the
knot targets and refuses knots ruckig would reject; :func:`interval_jerk_budget` gives the
first jerk limit to try per knot interval and leg (ruckig's profiles are bang-bang in jerk, see
:mod:`stewart_plan.smoothing`).
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..errors import StewartInputError, input_error
from .setpoints import KnotStates

__all__ = ["DEFAULT_TARGET_TOLERANCE", "DEFAULT_JERK_BUDGET", "DEFAULT_JERK_FLOOR", "INSIDE",
           "UnreachableTarget", "check_targets", "interval_jerk_budget"]

#: relative tolerance on a knot's speed/acceleration beyond the limits that is treated as
#: round-off of the planner's solver and clamped (anything larger is an input error)
DEFAULT_TARGET_TOLERANCE = 1e-6
#: Targets are clamped a hair inside the limits: ruckig rejects a target exactly on a
#: limit after its own round-off.
INSIDE = 1.0 - 1e-12
#: per-interval jerk budget (see smooth): factor on the plan's jerk, floor as a
#: fraction of max_jerk
DEFAULT_JERK_BUDGET = 2.0
DEFAULT_JERK_FLOOR = 0.02


class UnreachableTarget(StewartInputError):
    """A knot state no jerk-limited move within the actuator limits reaches: the plan
    itself breaks a limit there (an input error to :func:`~stewart_plan.smoothing.smooth`,
    a limit finding to the command line, which reports it and exits 1).

    ``knot`` (index), ``t_s`` (its time, s), ``leg`` (1..6) and ``limit`` (``"speed"`` or
    ``"accel"``, the names of :data:`stewart_plan.feasibility.LIMITS`) say where;
    ``detail`` says why (the message is the location and the detail)."""

    def __init__(self, message: str, *, knot: int, t_s: float, leg: int, limit: str,
                 detail: str):
        super().__init__(message)
        self.knot, self.t_s, self.leg, self.limit = knot, t_s, leg, limit
        self.detail = detail

    def to_dict(self) -> dict:
        return {"knot": self.knot, "t_s": self.t_s, "leg": self.leg, "limit": self.limit,
                "reason": self.detail}


def check_targets(knots: KnotStates, vmax: float, amax: float, jmax: float,
                  tol: float, first: int = 1) -> tuple[np.ndarray, np.ndarray, int]:
    """Clamp round-off beyond the limits; raise for knots ruckig would reject.

    Ruckig rejects a target whose speed or acceleration is beyond the limits, and one
    from which the speed *before* the target would inevitably have exceeded the limit:
    arriving with acceleration ``a`` the speed ``a|a|/(2 j_max)`` earlier was
    ``v - a|a|/(2 j_max)``.  Knots ``first``..K-1 are targets (knot 0 too when a
    homing move leads to it).  The homing move reaches knot 0 by a stop played
    backwards, which ruckig never rejects: a speed before it beyond the limit is only
    clamped when it is round-off, and otherwise left to the setpoint check (the homing
    move breaks the speed limit).  Returns the (possibly clamped) velocity and
    acceleration and the number of clamped values.
    """
    v = knots.velocity.copy()
    a = knots.acceleration.copy()
    tgt = slice(first, None)
    checks = (("speed", np.abs(v[tgt]), vmax, "m/s", "max_speed"),
              ("acceleration", np.abs(a[tgt]), amax, "m/s^2", "max_accel"))
    for what, x, lim, unit, key in checks:
        # describe is called inside _refuse_first, while the loop variables are current
        _refuse_first(knots, x > lim * (1 + tol), first,
                      f"knots.{'velocity' if what == 'speed' else 'acceleration'}",
                      "speed" if what == "speed" else "accel",
                      lambda k, i: f"target {what} {x[k, i]:.6g} {unit} exceeds the limit "
                                   f"{lim:.6g} {unit}; ruckig cannot reach it (the plan "
                                   f"breaks the actuator limit; re-plan, or raise {key} if "
                                   f"the actuator allows it)")
    n_clamped = int(np.count_nonzero(np.abs(v[tgt]) > vmax * INSIDE)
                    + np.count_nonzero(np.abs(a[tgt]) > amax * INSIDE))
    v[tgt] = np.clip(v[tgt], -vmax * INSIDE, vmax * INSIDE)
    a[tgt] = np.clip(a[tgt], -amax * INSIDE, amax * INSIDE)
    vb = v[tgt] - a[tgt] * np.abs(a[tgt]) / (2 * jmax)
    beyond = np.abs(vb) > vmax * (1 + tol)
    homing_knot = np.zeros_like(beyond)
    homing_knot[:1] = first == 0
    _refuse_first(knots, beyond & ~homing_knot, first, "knots.velocity", "speed",
                  lambda k, i: f"target speed {v[k + first, i]:.6g} m/s with acceleration "
                               f"{a[k + first, i]:.6g} m/s^2 means a speed of {vb[k, i]:.6g} "
                               f"m/s just before the knot, beyond the limit {vmax:.6g} m/s "
                               f"at max_jerk {jmax:.6g} m/s^3; ruckig cannot reach it")
    # round-off: shrink |a| until the speed before the knot is inside the limit
    near = (np.abs(vb) > vmax * INSIDE) & ~beyond
    if np.any(near):
        vt, at = v[tgt], a[tgt]
        # arriving with a > 0 the speed before was lower: room down to -vmax, and vice versa
        room = np.maximum(vmax * INSIDE + np.sign(at) * vt, 0.0)
        at[near] = np.sign(at[near]) * np.sqrt(2 * jmax * room[near]) * INSIDE
        a[tgt] = at
        n_clamped += int(np.count_nonzero(near))
    return v, a, n_clamped


def _refuse_first(knots: KnotStates, over: np.ndarray, first: int, key: str, limit: str,
                  describe: Callable[[int, int], str]) -> None:
    """Raise :class:`UnreachableTarget` for the first (knot, leg) flagged in ``over``.

    ``over`` (K - first, 6) bool over the target knots ``first``..K-1; ``describe(k, i)``
    gives the reason for row ``k`` of ``over`` and leg index ``i``.  The message names
    the knot, its time and the leg; ``key`` is the error's key, ``limit`` the limit
    broken.
    """
    if np.any(over):
        k, i = (int(n) for n in np.argwhere(over)[0])
        t_k = float(knots.t[k + first])
        detail = describe(k, i)
        msg = input_error(f"knot {k + first} (t = {t_k:g} s), leg {i + 1}: {detail}",
                          key=key)
        raise UnreachableTarget(str(msg), knot=k + first, t_s=t_k, leg=i + 1, limit=limit,
                                detail=detail)


def interval_jerk_budget(V, A, dt, vmax, jmax, factor, floor):
    """(K-1, 6) first jerk limit to try per interval and leg, or None (always max_jerk).

    ``factor · |a_{k+1} - a_k| / dt + floor · jmax``, capped at ``jmax``.  Where a lower
    jerk limit would make ruckig brake from the start state (``v + a|a|/(2j)`` beyond
    the speed limit) or reject the target (``v - a|a|/(2j)`` beyond it), the full
    ``jmax`` is used.  Arrays in SI.
    """
    if factor is None:
        return None
    if not (factor >= 0 and 0 < floor <= 1):
        raise input_error(f"jerk_budget must be >= 0 and jerk_floor in (0, 1], got "
                          f"{factor!r}, {floor!r}", key="jerk_budget")
    j = np.minimum(jmax, factor * np.abs(np.diff(A, axis=0)) / dt + floor * jmax)
    fwd = V[:-1] + A[:-1] * np.abs(A[:-1]) / (2 * j)
    bwd = V[1:] - A[1:] * np.abs(A[1:]) / (2 * j)
    unsafe = (np.abs(fwd) > vmax * INSIDE) | (np.abs(bwd) > vmax * INSIDE)
    j[unsafe] = jmax
    return j

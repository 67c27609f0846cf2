"""The force headroom of a catch-up: how fast the legs may leave their target's
accelerations and keep the force limits (the causal controller's catch-up,
:class:`.controller.CausalController`)."""
from __future__ import annotations

import numpy as np

from ..planner import PlannerOptions

__all__ = ["CATCH_UP_MIN_HEADROOM", "catch_up_force_limits", "catch_up_headroom"]

#: the smallest acceleration headroom, as a share of the acceleration limit, that a
#: catch-up is slowed to (:func:`catch_up_headroom`)
CATCH_UP_MIN_HEADROOM = 0.02


def catch_up_force_limits(platform, opts: PlannerOptions):
    """(push, pull) N the catch-up keeps with the margins of ``opts`` (inf where a side
    has no limit), or None when the platform sets no force limit or nothing has mass."""
    from ..planner.force_rows import force_blocks, force_limits
    if "force" not in force_blocks(platform, opts.payload):
        return None
    lim = force_limits(platform)
    f = 1.0 - opts.force_margin
    return tuple(np.inf if lim[k] is None else lim[k] * f for k in ("push", "pull"))


def catch_up_headroom(dyn, force_limits, a_max: float, up, ur, ua, qb, rb, ab,
                      JU) -> float | None:
    """The leg acceleration (m/s^2), off the target's own, up to which a move off
    the target's path (a catch-up) keeps the force limits (the guard's margins), at
    a target (upper pose, rate, acc; base pose, rate, acc (6,) each; J_U (6, 6));
    None where the acceleration limit binds first, or where the target leaves less
    than ``CATCH_UP_MIN_HEADROOM`` of it.

    The leg forces are affine in the leg accelerations at a given state:
    F = F_0 + M (l'' - l''_0), M = dF/dq_U'' J_U^-1 (the mass matrix in the legs'
    coordinates; column j the forces per m/s^2 of leg j, exact from seven inverse
    dynamics, the forces being linear in the accelerations).  With every leg's
    acceleration within c of the target's, |F_i - F_0,i| <= c sum_j |M_ij|, so
    c = min_i room_i / sum_j |M_ij| (room_i: F_0,i to the nearer limit).  The legs
    each catch up on their own, so the bound takes the accelerations' worst signs.
    A catch-up slowed below ``CATCH_UP_MIN_HEADROOM`` leaves the top riding the
    deck for seconds, which loads the legs more than the time-optimal catch-up (40
    kg on the paper platform, a push limit at 95 % of exact inversion's peak: 172 N
    over it slowed to 1 % of the acceleration limit, 69 N time-optimal); the
    time-optimal one then stays, no engage keeps the limit, and the check of the
    applied motion reports it.

    ``dyn`` the :class:`~stewart_plan.dynamics.Dynamics`, ``force_limits`` (push, pull) N
    (:func:`catch_up_force_limits`), ``a_max`` the legs' acceleration limit, m/s^2."""
    push, pull = force_limits
    dq = np.linalg.solve(JU, np.eye(6)).T            # row j: q_U'' per unit l_j''
    n = 7
    acc = np.vstack([ua, ua + dq])
    F = np.asarray(dyn.leg_forces(np.tile(up, (n, 1)), np.tile(qb, (n, 1)),
                                  np.tile(ur, (n, 1)), np.tile(rb, (n, 1)),
                                  acc, np.tile(ab, (n, 1))))
    M = (F[1:] - F[0]).T                             # (leg i, acceleration of leg j)
    room = np.minimum(push - F[0], F[0] + pull)
    c = float(np.min(np.maximum(room, 0.0) / np.maximum(np.abs(M).sum(1), 1e-12)))
    if c >= a_max or c < CATCH_UP_MIN_HEADROOM * a_max:
        return None
    return c

"""The planner's force and power rows: which exist, their limits, and their expressions.

Three row blocks join the knot rows when the platform sets the limit (an absent limit
builds no row, and a platform without mass builds none: its forces are zero):

=============  ===========================================================================
block          rows at every knot k
=============  ===========================================================================
force          :math:`-(1 - \\mu_F) F_{pull} \\le F_k \\le (1 - \\mu_F) F_{push}` (6: the
               leg forces of the inverse dynamics, positive pushing)
leg_power      :math:`|F_k \\dot l_k| \\le (1 - \\mu_P) P_{leg}` (6)
total_power    :math:`\\sum_i s(F_{k,i} \\dot l_{k,i}) \\le (1 - \\mu_P) P_{total}` (1)
=============  ===========================================================================

:math:`s(p) = (p + \\sqrt{p^2 + \\epsilon^2}) / 2` is a smooth upper bound of
max(p, 0) (above it by at most :math:`\\epsilon / 2`, by :math:`\\epsilon^2 / 4|p|` at
a leg's power p), with :math:`\\epsilon` = ``TOTAL_POWER_SMOOTHING`` of the limit: the
row stays one differentiable function of the knot state, so it keeps the QP banded
(an epigraph slack per leg would add 6 variables per knot), and keeping it keeps the
true sum (conservative by at most 3 :math:`\\epsilon`).  The forces are those of
:mod:`stewart_plan.dynamics` (the payload's and the legs' inverse dynamics on the
moving base), so every row depends on the knot's upper and base state (pose, rate,
acceleration) only: a force row touches the same control points as an acceleration
row.  With one of the push and pull limits absent, the force rows bound the other
side only (a one-sided row, normalised as ``F / F_push`` or ``-F / F_pull``).
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np

__all__ = ["FORCE_BLOCKS", "force_blocks", "force_limits", "dynamics_vector",
           "force_row_expressions", "TOTAL_POWER_SMOOTHING", "n_dynamics_parameters"]

#: the force blocks in their order among the knot rows
FORCE_BLOCKS = ("force", "leg_power", "total_power")
#: epsilon of the total power's smooth max(p, 0), as a fraction of the total power limit
TOTAL_POWER_SMOOTHING = 2e-3


def force_limits(platform) -> dict[str, float | None]:
    """The platform's force and power limits (N, W; None where absent): ``push``,
    ``pull``, ``leg_power``, ``total_power``."""
    def get(name):
        v = getattr(platform, name, None)
        return None if v is None or not math.isfinite(float(v)) else float(v)
    return {"push": get("max_push_force"), "pull": get("max_pull_force"),
            "leg_power": get("max_leg_power"), "total_power": get("max_total_power")}


def _dynamics():
    from .. import dynamics       # the inverse dynamics (its kernels' parameters)
    return dynamics


def dynamics_vector(platform, payload, gravity: float) -> np.ndarray:
    """The dynamics parameters ``d`` (masses, centres, inertias, gravity) of the
    kernels (:func:`stewart_plan.dynamics.dynamics_parameters`)."""
    return np.asarray(_dynamics().dynamics_parameters(platform, payload, gravity), float)


def n_dynamics_parameters() -> int:
    """How many dynamics parameters the force kernels read."""
    return int(_dynamics().N_DYNAMICS)


def _has_mass(platform, payload) -> bool:
    sl = _dynamics().dynamics_slices()
    d = dynamics_vector(platform, payload, 1.0)
    return bool(d[sl["payload_mass"]].any() or d[sl["cylinder"]][:1].any()
                or d[sl["rod"]][:1].any())


def force_blocks(platform, payload) -> tuple[str, ...]:
    """The force blocks (of ``FORCE_BLOCKS``) a platform carrying ``payload`` (a
    :class:`~stewart_plan.dynamics.Payload` or None) has rows for: those whose limit is
    set, none when nothing has mass."""
    lim = force_limits(platform)
    want = []
    if lim["push"] is not None or lim["pull"] is not None:
        want.append("force")
    if lim["leg_power"] is not None:
        want.append("leg_power")
    if lim["total_power"] is not None:
        want.append("total_power")
    if not want or not _has_mass(platform, payload):
        return ()
    return tuple(want)


def force_row_expressions(blocks: tuple[str, ...], p, pd, y, b, velocity) -> list:
    """SX expressions of the force blocks ``blocks`` at knot state y (18) over base
    state b (18): the geometry parameters ``p`` (or a platform), the dynamics
    parameters ``pd`` (the last entry: epsilon of the total power's smooth max, W), and
    the leg speeds ``velocity`` (6, the knot rows' own)."""
    if not isinstance(p, (ca.SX, ca.MX)):        # a platform: its geometry as numbers
        p = ca.DM(_dynamics().platform_parameters(p))
    F = _dynamics().force_function()(y[0:6], b[0:6], y[6:12], b[6:12], y[12:18],
                                     b[12:18], p, pd[:-1])     # one output: the forces
    P = F * velocity
    out = []
    for name in blocks:
        if name == "force":
            out.append(F)
        elif name == "leg_power":
            out.append(P)
        else:
            eps = pd[-1]
            out.append(ca.sum1(0.5 * (P + ca.sqrt(P * P + eps * eps))))
    return out


class _Placeholder:      # PROTOTYPE ONLY: replaced by stewart_plan.dynamics
    N_DYNAMICS = 2

    @staticmethod
    def dynamics_slices():
        return {"payload_mass": slice(0, 1), "cylinder": slice(1, 1), "rod": slice(1, 1)}

    @staticmethod
    def dynamics_parameters(platform, payload, gravity):
        return [0.0 if payload is None else float(payload.mass_kg), gravity]

    @staticmethod
    def platform_parameters(platform):
        from ..kinematics import platform_parameters
        return platform_parameters(platform)

    @staticmethod
    def force_function():
        from ..kinematics import leg_expressions, N_PARAMETERS
        xs = [ca.SX.sym("x", 6) for _ in range(6)]
        p, d = ca.SX.sym("p", N_PARAMETERS), ca.SX.sym("d", 2)
        qU, qB, ddqU = xs[0], xs[1], xs[4]
        l = leg_expressions(p, qU, qB)["length"]
        JU = ca.jacobian(l, qU)
        W = ca.vertcat(d[0] * (ddqU[0:3] + ca.vertcat(0, 0, d[1])), ca.SX.zeros(3))
        return ca.Function("f", xs + [p, d], [ca.solve(JU.T, W)])


def _dynamics():  # noqa: F811
    try:
        from .. import dynamics
        return dynamics
    except ImportError:
        return _Placeholder

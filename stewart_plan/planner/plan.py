"""The planner's answer: :class:`Plan`, the upper-platform trajectory over the knots with
its leg states and the solvers' statistics."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..files import knot_period
from ..geometry import Platform
from ..kinematics import Kinematics, LegStates
from ..tool_point import tool_position
from .reference import Reference, ResidualStats, residual_stats
from .rows import Y_ACC, Y_POSE, Y_RATE
from .stats import SolverStats

__all__ = ["Plan", "plan_from_states", "judged_at"]


@dataclass(frozen=True)
class Plan:
    """A planned upper-platform trajectory over the knots (SI, time first).

    ``upper``/``upper_rate``/``upper_acc`` (K, 6) world pose of the upper platform;
    ``base*`` the lower platform; ``reference*`` the reference; ``legs`` the leg states
    from :class:`Kinematics` (length, stroke, velocity, acceleration, psi, gamma,
    tilt, Jacobians); ``leg_jerk`` (K, 6) m/s^3 between knots (last row repeats);
    ``residual`` = upper - reference (K, 6), at the tool point when there is one;
    ``solver`` the :class:`SolverStats` (its ``report.json`` form ``to_dict()``);
    ``control_points`` (ncp, 6) of the deviation spline (None when the plan rides the
    base); ``tool_point`` (3,) m in {U} or None: the reference (and the residual) is
    that point's pose (:attr:`tool`: its world position).
    """

    t: np.ndarray
    upper: np.ndarray
    upper_rate: np.ndarray
    upper_acc: np.ndarray
    base: np.ndarray
    base_rate: np.ndarray
    base_acc: np.ndarray
    reference: np.ndarray
    legs: LegStates
    leg_jerk: np.ndarray
    residual: np.ndarray
    solver: SolverStats
    control_points: np.ndarray
    platform: Platform
    tool_point: np.ndarray | None = None

    @property
    def tool(self) -> np.ndarray:
        """(K, 3) m: the world position of the tool point (of the centre without one)."""
        return tool_position(self.upper, np.zeros(3) if self.tool_point is None
                             else self.tool_point)

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0]) if self.t.size > 1 else 0.0

    def residual_stats(self, tol_m: float = 1e-6, tol_rad: float = 1e-5) -> ResidualStats:
        """The residual per DOF against the reference (tolerances m, rad)."""
        return residual_stats(self.t, self.residual, tol_m, tol_rad)

    @property
    def compensated(self) -> bool:
        """True when the reference is met everywhere (to 1e-6 m, 1e-5 rad)."""
        return not self.residual_stats().partial


def plan_from_states(kin: Kinematics, ref: Reference, base, Y: np.ndarray,
                     solver: SolverStats, d: np.ndarray | None) -> Plan:
    """A :class:`Plan` from upper states (K, 18) on the knots."""
    dt = knot_period(ref.t)
    K = ref.t.size
    legs = kin.inverse(Y[:, Y_POSE], base.pose, Y[:, Y_RATE], base.rate, Y[:, Y_ACC], base.acc)
    a = legs.acceleration
    jerk = np.zeros((K, 6))
    if K > 1:
        jerk[:-1] = np.diff(a, axis=0) / dt
        jerk[-1] = jerk[-2]
    return Plan(t=ref.t, upper=Y[:, Y_POSE], upper_rate=Y[:, Y_RATE], upper_acc=Y[:, Y_ACC],
                base=np.asarray(base.pose), base_rate=np.asarray(base.rate),
                base_acc=np.asarray(base.acc), reference=ref.pose, legs=legs, leg_jerk=jerk,
                residual=Y[:, Y_POSE] - ref.pose, solver=solver, control_points=d,
                platform=kin.platform)


def judged_at(plan: Plan, ref: Reference) -> Plan:
    """``plan`` measured against ``ref`` (a tool point's reference: its reference pose,
    residual and tool point); ``plan`` itself when ``ref`` has no tool point."""
    if ref.tool_point is None:
        return plan
    return replace(plan, reference=ref.pose, residual=ref.residual(plan.upper),
                   tool_point=ref.tool_point)

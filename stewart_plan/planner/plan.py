"""The planner's answer: :class:`Plan`, the upper-platform trajectory over the knots with
its leg states and the solvers' statistics."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..files import knot_period
from ..geometry import Platform
from ..kinematics import Kinematics, LegStates
from .reference import Reference, ResidualStats, residual_stats
from .rows import Y_ACC, Y_POSE, Y_RATE
from .stats import SolverStats

__all__ = ["Plan", "plan_from_states"]


@dataclass(frozen=True)
class Plan:
    """A planned upper-platform trajectory over the knots (SI, time first).

    ``upper``/``upper_rate``/``upper_acc`` (K, 6) world pose of the upper platform;
    ``base*`` the lower platform; ``reference*`` the reference; ``legs`` the leg states
    from :class:`Kinematics` (length, stroke, velocity, acceleration, psi, gamma,
    tilt, Jacobians); ``leg_jerk`` (K, 6) m/s^3 between knots (last row repeats);
    ``residual`` = upper - reference (K, 6); ``solver`` the :class:`SolverStats`
    (its ``report.json`` form ``to_dict()``); ``control_points`` (ncp, 6) of the deviation
    spline (None when the plan rides the base).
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

"""The controller's view of :class:`~stewart_plan.planner.RecedingHorizonMPC`: the upper
platform's state from the applied legs, where the MPC re-anchors its plan on them."""
from __future__ import annotations

import numpy as np

from ..kinematics import Kinematics
from ..planner import RecedingHorizonMPC
from .legs import LegState
from .predictors import Prediction

__all__ = ["MPCAdapter"]


class MPCAdapter:
    """What the controller needs from :class:`RecedingHorizonMPC` beyond its public API
    (``step``, ``state_at``, ``initial_points``): upper states from leg states."""

    def __init__(self, kin: Kinematics, mpc: RecedingHorizonMPC):
        self.kin = kin
        self.mpc = mpc
        self._upper_guess = None

    def upper_state(self, legs: LegState, base: Prediction, k: int = 0):
        """Upper world pose, rate, acc (6,) each from the leg state on the base at knot k.

        FK for the pose; l' = J_U q_U' + J_B q_B' and l'' = J_U q_U'' + (the rest at
        q_U'' = 0) give the rate and acceleration (two IK evaluations).
        """
        qB, rB, aB = base.pose[k], base.rate[k], base.acc[k]
        q = self.kin.forward(legs.length, qB, guess=self._upper_guess)
        self._upper_guess = q
        z = np.zeros(6)
        s0 = self.kin.inverse(q, qB, z, rB, z, z)
        JU = s0.jacobian_upper
        rate = np.linalg.solve(JU, legs.velocity - s0.velocity)
        s1 = self.kin.inverse(q, qB, rate, rB, z, aB)
        acc = np.linalg.solve(JU, legs.acceleration - s1.acceleration)
        return q, rate, acc

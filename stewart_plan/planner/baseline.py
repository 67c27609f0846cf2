"""The comparison the planner is measured against: exact inversion with the legs clipped."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..files import knot_period
from ..kinematics import Kinematics, LegStates
from .reference import Reference

__all__ = ["Baseline", "baseline"]


@dataclass(frozen=True)
class Baseline:
    """Exact inversion with legs clipped to the stroke, and the pose it really gives."""

    t: np.ndarray
    commanded_stroke: np.ndarray   # (K, 6) m, clipped
    upper: np.ndarray              # (K, 6) world pose the clipped legs produce (FK)
    reference: np.ndarray
    residual: np.ndarray           # upper - reference (at the reference's tool point)
    legs: LegStates                # at the real pose, rates by finite differences
    clipped: np.ndarray            # (K, 6) bool: leg clipped at that knot


def baseline(kin: Kinematics, base, reference: Reference) -> Baseline:
    """Exact inversion with the legs clipped to the stroke, then FK for the real pose."""
    p = kin.platform
    t = reference.t
    centre = reference.centre()        # exact inversion of the tool point's reference
    legs = kin.legs(centre.pose, base.pose)
    L = np.clip(legs.length, p.min_length, p.max_length)
    clipped = (legs.length < p.min_length) | (legs.length > p.max_length)
    upper = kin.forward(L, base.pose, guess=centre.pose)
    dt = knot_period(t)
    rate = np.gradient(upper, dt, axis=0)
    acc = np.gradient(rate, dt, axis=0)
    real = kin.inverse(upper, base.pose, rate, base.rate, acc, base.acc)
    return Baseline(t=t, commanded_stroke=L - p.min_length, upper=upper, reference=reference.pose,
                    residual=reference.residual(upper), legs=real, clipped=clipped)

"""Sums of sines per DOF, with analytic rates and accelerations."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import files
from .trajectory import DOF_INDEX, DOFS, BaseMotion, Trajectory, dof_index, pose6, readonly, times

__all__ = ["SineComponent", "Sines"]


@dataclass(frozen=True)
class SineComponent:
    """One term ``amplitude * sin(2 pi t / period_s + phase_rad)`` on one DOF.

    ``dof`` is a name (x, y, z, rx, ry, rz) or index 0..5; amplitude in m for
    x, y, z and rad for rx, ry, rz (>= 0); period in s (> 0).
    """

    dof: str
    amplitude: float
    period_s: float
    phase_rad: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "dof", DOFS[dof_index(self.dof)])
        object.__setattr__(self, "amplitude", files.finite_number(
            self.amplitude, "amplitude", nonnegative=True, what="an amplitude (m or rad)"))
        object.__setattr__(self, "period_s", files.finite_number(
            self.period_s, "period_s", positive=True, what="a period in s"))
        object.__setattr__(self, "phase_rad", files.finite_number(
            self.phase_rad, "phase_rad", what="a phase in rad"))


@dataclass(frozen=True, eq=False)
class Sines(BaseMotion):
    """Sum of sines per DOF plus a constant offset.

    ``q_j(t) = offset_j + sum over components c on DOF j of
    A_c sin(2 pi t / T_c + phi_c)``, with the exact first and second
    derivatives.  ``components`` holds :class:`SineComponent` or tuples
    ``(dof, amplitude, period_s, phase_rad)``.
    """

    components: tuple = ()
    offset: np.ndarray | None = None
    duration_s: float | None = None

    def __post_init__(self):
        comps = tuple(c if isinstance(c, SineComponent) else SineComponent(*c)
                      for c in self.components)
        object.__setattr__(self, "components", comps)
        object.__setattr__(self, "offset", readonly(pose6(self.offset, "offset")))

    def evaluate(self, t) -> Trajectory:
        t = times(t)
        pose = np.zeros((t.size, 6)) + self.offset
        rate = np.zeros((t.size, 6))
        acc = np.zeros((t.size, 6))
        for c in self.components:
            j = DOF_INDEX[c.dof]
            w = 2 * math.pi / c.period_s
            arg = w * t + c.phase_rad
            s, co = np.sin(arg), np.cos(arg)
            pose[:, j] += c.amplitude * s
            rate[:, j] += c.amplitude * w * co
            acc[:, j] -= c.amplitude * w * w * s
        return Trajectory(t, pose, rate, acc, self)

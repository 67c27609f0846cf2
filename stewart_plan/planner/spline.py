"""The deviation's spline: a uniform cubic B-spline per DOF over the knots.

One control interval spans m knots (h = m dt); the basis, the control points' count,
the three points that give a start state, and the exact subdivision of a spline of
interval 2h onto one of interval h (the coarse start's coarser level).  The spline's
role in the problem is stated in :mod:`stewart_plan.planner.transcription`.
"""
from __future__ import annotations

import numpy as np

from .rows import Y_ACC, Y_POSE, Y_RATE

__all__ = ["spline_weights", "n_control_points", "initial_control_points", "subdivision",
           "JERK_STENCIL"]

# B-spline stencils (value, rate, acceleration, jerk) on control points k .. k+3 at u = 0
_C0 = np.array([1.0, 4.0, 1.0]) / 6.0
_C1 = np.array([-1.0, 0.0, 1.0]) / 2.0      # / h
_C2 = np.array([1.0, -2.0, 1.0])            # / h^2
JERK_STENCIL = np.array([-1.0, 3.0, -3.0, 1.0])  # / h^3: the jerk on control interval i


def spline_weights(m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Uniform cubic B-spline basis at the m knots inside one control interval.

    Returns (m, 4) weights of value, first and second derivative (per unit
    parameter: divide by h and h^2) on control points j .. j+3 at u = 0, 1/m, ...
    With m = 1 this is the stencil (1, 4, 1)/6 of the transcription's docstring.
    """
    u = np.arange(m) / m
    w0 = np.stack([(1 - u) ** 3, 3 * u ** 3 - 6 * u ** 2 + 4,
                   -3 * u ** 3 + 3 * u ** 2 + 3 * u + 1, u ** 3], axis=1) / 6
    w1 = np.stack([-(1 - u) ** 2, 3 * u ** 2 - 4 * u, -3 * u ** 2 + 2 * u + 1, u ** 2],
                  axis=1) / 2
    w2 = np.stack([1 - u, 3 * u - 2, 1 - 3 * u, u], axis=1)
    return w0, w1, w2


def n_control_points(K: int, m: int) -> int:
    """Control points of a spline over K knots with one control interval per m knots."""
    return (K - 1) // m + 4


def initial_control_points(dev0: np.ndarray, h: float) -> np.ndarray:
    """The three control points (3, 6) that give the deviation state ``dev0`` (18,) =
    (delta, delta', delta'') at the first knot; ``h`` the control interval, s (the basis
    at u = 0 has no fourth point)."""
    M = np.array([_C0, _C1 / h, _C2 / h ** 2])
    return np.linalg.solve(M, np.vstack([dev0[Y_POSE], dev0[Y_RATE], dev0[Y_ACC]]))


def subdivision(ncp: int) -> np.ndarray:
    """(ncp, ncp // 2 + 2): the control points of a uniform cubic B-spline of interval h
    (point j at (j - 1) h) from those of the same curve at interval 2h (point i at
    (i - 1) 2h): c_j = (C_i-1 + 6 C_i + C_i+1) / 8 at j = 2i - 1, (C_i + C_i+1) / 2 at
    j = 2i (Lane-Riesenfeld subdivision)."""
    P = np.zeros((ncp, ncp // 2 + 2))
    for j in range(ncp):
        i = (j + 1) // 2
        if j % 2:
            P[j, i - 1:i + 2] = (1 / 8, 6 / 8, 1 / 8)
        else:
            P[j, i:i + 2] = 0.5
    return P

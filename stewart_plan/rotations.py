"""Rotation matrices of the two platforms, in numpy (vectorized).

The orders are those of docs/design.md, "Conventions": ``R_U = Rx Ry Rz`` for the upper
platform, ``R_B = Rz Ry Rx`` for the lower one.  Used where numbers, not symbols, are
needed (initial guesses, plots).  The CasADi versions used by the IK are in :mod:`stewart_plan.kinematics`;
the tests check both against ``scipy.spatial.transform.Rotation``.
"""
from __future__ import annotations

import numpy as np


def _elem(axis: int, a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, float)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros(a.shape + (3, 3))
    i, j = [(1, 2), (0, 2), (0, 1)][axis]
    R[..., axis, axis] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    if axis == 1:
        R[..., 0, 2] = s
        R[..., 2, 0] = -s
    else:
        R[..., i, j] = -s
        R[..., j, i] = s
    return R


def rot_upper_np(theta: np.ndarray) -> np.ndarray:
    """``Rx(thx) Ry(thy) Rz(thz)`` for angles (..., 3) -> (..., 3, 3)."""
    t = np.asarray(theta, float)
    return _elem(0, t[..., 0]) @ _elem(1, t[..., 1]) @ _elem(2, t[..., 2])


def rot_lower_np(theta: np.ndarray) -> np.ndarray:
    """``Rz(thz) Ry(thy) Rx(thx)`` for angles (..., 3) -> (..., 3, 3)."""
    t = np.asarray(theta, float)
    return _elem(2, t[..., 2]) @ _elem(1, t[..., 1]) @ _elem(0, t[..., 0])


def euler_upper_from_matrix(R: np.ndarray) -> np.ndarray:
    """Angles (thx, thy, thz) with ``Rx Ry Rz = R`` (|thy| < 90 deg), (..., 3)."""
    R = np.asarray(R, float)
    thy = np.arcsin(np.clip(R[..., 0, 2], -1.0, 1.0))
    thx = np.arctan2(-R[..., 1, 2], R[..., 2, 2])
    thz = np.arctan2(-R[..., 0, 1], R[..., 0, 0])
    return np.stack([thx, thy, thz], axis=-1)

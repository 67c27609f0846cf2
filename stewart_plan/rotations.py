"""Rotation matrices and Cardan-rate maps of DESIGN.md §2, in numpy (vectorized).

Used where numbers, not symbols, are needed (motion generation, initial guesses,
plots).  The CasADi versions used by the IK are in :mod:`stewart_plan.kinematics`;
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


def euler_lower_from_matrix(R: np.ndarray) -> np.ndarray:
    """Angles (roll, pitch, yaw) with ``Rz Ry Rx = R`` (|pitch| < 90 deg), (..., 3)."""
    R = np.asarray(R, float)
    thy = -np.arcsin(np.clip(R[..., 2, 0], -1.0, 1.0))
    thx = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    thz = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return np.stack([thx, thy, thz], axis=-1)


def omega_upper(theta: np.ndarray, dtheta: np.ndarray) -> np.ndarray:
    """Angular velocity in {abs} of the upper frame: ``E_U(theta) dtheta`` (DESIGN.md §2)."""
    t = np.asarray(theta, float)
    d = np.asarray(dtheta, float)
    sx, cx = np.sin(t[..., 0]), np.cos(t[..., 0])
    sy, cy = np.sin(t[..., 1]), np.cos(t[..., 1])
    wx = d[..., 0] + sy * d[..., 2]
    wy = cx * d[..., 1] - sx * cy * d[..., 2]
    wz = sx * d[..., 1] + cx * cy * d[..., 2]
    return np.stack([wx, wy, wz], axis=-1)


def omega_lower(theta: np.ndarray, dtheta: np.ndarray) -> np.ndarray:
    """Angular velocity in {abs} of the lower frame ``Rz Ry Rx``: z dthz + Rz y dthy + Rz Ry x dthx."""
    t = np.asarray(theta, float)
    d = np.asarray(dtheta, float)
    sy, cy = np.sin(t[..., 1]), np.cos(t[..., 1])
    sz, cz = np.sin(t[..., 2]), np.cos(t[..., 2])
    wx = cz * cy * d[..., 0] - sz * d[..., 1]
    wy = sz * cy * d[..., 0] + cz * d[..., 1]
    wz = -sy * d[..., 0] + d[..., 2]
    return np.stack([wx, wy, wz], axis=-1)

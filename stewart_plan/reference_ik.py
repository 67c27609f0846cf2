"""The leg quantities of the inverse kinematics in plain vectorized numpy.

An implementation independent of :mod:`stewart_plan.kinematics` (no CasADi, explicit
component formulas of docs/design.md §1): the baseline of the IK benchmark
(``stewart-plan bench``) and the cross-check of the robustness corpus
(:mod:`stewart_plan.robustness`).
"""
from __future__ import annotations

import numpy as np

from .geometry import Platform

#: the quantities :func:`numpy_legs` returns, each (N, 6)
IK_FIELDS = ("length", "stroke", "psi", "gamma", "tilt")

__all__ = ["IK_FIELDS", "numpy_legs", "numpy_legs_blocked"]


def numpy_legs(platform: Platform, upper: np.ndarray, lower: np.ndarray) -> dict[str, np.ndarray]:
    """The fast-path IK in plain vectorized numpy: the benchmark's baseline.

    ``upper``, ``lower``: (N, 6) poses (m, rad; docs/design.md §1).  Returns (N, 6) arrays
    ``length``, ``stroke`` (m), ``psi``, ``gamma``, ``tilt`` (rad).  Written with
    explicit component formulas on (6, 1) x (N,) broadcasts: no Python loop over
    samples or legs, no einsum, no (N, 3, 3) matrices.
    """
    P = platform.upper_points
    O = platform.lower_points
    aB = np.asarray(platform.anchors_lower)
    # legs on axis 0, samples on axis 1: (6, 1) constants times contiguous (N,) rows
    # vectorize well (the (N, 1) x (6,) layout is several times slower in numpy)
    ca_, sa_ = np.cos(aB)[:, None], np.sin(aB)[:, None]
    Px, Py = P[:, 0:1], P[:, 1:2]
    Ox, Oy = O[:, 0:1], O[:, 1:2]
    qu = np.ascontiguousarray(upper.T)   # (6, N): one contiguous row per pose component
    ql = np.ascontiguousarray(lower.T)
    # upper rotation Rx Ry Rz: columns 0, 1 (anchors lie in z = 0) and 2 (normal)
    cx, sx = np.cos(qu[3]), np.sin(qu[3])
    cy, sy = np.cos(qu[4]), np.sin(qu[4])
    cz, sz = np.cos(qu[5]), np.sin(qu[5])
    u00, u01, u02 = cy * cz, -cy * sz, sy
    u10, u11, u12 = cx * sz + sx * sy * cz, cx * cz - sx * sy * sz, -sx * cy
    u20, u21, u22 = sx * sz - cx * sy * cz, sx * cz + cx * sy * sz, cx * cy
    # lower rotation Rz Ry Rx: all nine entries (the leg direction goes back to the lower frame)
    bcx, bsx = np.cos(ql[3]), np.sin(ql[3])
    bcy, bsy = np.cos(ql[4]), np.sin(ql[4])
    bcz, bsz = np.cos(ql[5]), np.sin(ql[5])
    b00, b01, b02 = bcz * bcy, bcz * bsy * bsx - bsz * bcx, bcz * bsy * bcx + bsz * bsx
    b10, b11, b12 = bsz * bcy, bsz * bsy * bsx + bcz * bcx, bsz * bsy * bcx - bcz * bsx
    b20, b21, b22 = -bsy, bcy * bsx, bcy * bcx
    # leg vectors r = pU + R_U P - pB - R_B O, (6, N) per component
    rx = (qu[0] - ql[0]) + Px * u00 + Py * u01 - Ox * b00 - Oy * b01
    ry = (qu[1] - ql[1]) + Px * u10 + Py * u11 - Ox * b10 - Oy * b11
    rz = (qu[2] - ql[2]) + Px * u20 + Py * u21 - Ox * b20 - Oy * b21
    length = np.sqrt(rx * rx + ry * ry + rz * rz)
    inv = 1.0 / length
    ex, ey, ez = rx * inv, ry * inv, rz * inv
    # universal joint: leg direction in the lower frame, e_b = R_B^T e
    ebx = b00 * ex + b10 * ey + b20 * ez
    eby = b01 * ex + b11 * ey + b21 * ez
    ebz = b02 * ex + b12 * ey + b22 * ez
    gamma = np.arcsin(ebx * ca_ + eby * sa_)
    psi = np.arctan2(ebx * sa_ - eby * ca_, ebz)
    # spherical joint: angle between e and the upper normal, atan2(|e x n|, e . n)
    cxn = ey * u22 - ez * u12
    cyn = ez * u02 - ex * u22
    czn = ex * u12 - ey * u02
    tilt = np.arctan2(np.sqrt(cxn * cxn + cyn * cyn + czn * czn),
                      ex * u02 + ey * u12 + ez * u22)
    # (N, 6) views of the (6, N) results: no copy, in the baseline's favour
    length, psi, gamma, tilt = length.T, psi.T, gamma.T, tilt.T
    return {"length": length, "stroke": length - platform.min_length, "psi": psi,
            "gamma": gamma, "tilt": tilt}


def numpy_legs_blocked(platform: Platform, upper: np.ndarray, lower: np.ndarray,
                       block: int = 8192) -> dict[str, np.ndarray]:
    """:func:`numpy_legs` over blocks of ``block`` samples, so temporaries stay in cache.

    Not the straightforward form, but the strongest plain-numpy variant we know; the
    benchmark reports it beside the straightforward baseline so the ratio is honest.
    """
    n = upper.shape[0]
    out = {k: np.empty((n, 6)) for k in IK_FIELDS}
    for s in range(0, n, block):
        part = numpy_legs(platform, upper[s:s + block], lower[s:s + block])
        for k in IK_FIELDS:
            out[k][s:s + block] = part[k]
    return out

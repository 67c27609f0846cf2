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


# generators K of the elementary rotations: dE(a)/da = E(a) K, d²E/da² = E(a) K²
_GEN = np.zeros((3, 3, 3))
_GEN[0, 2, 1], _GEN[0, 1, 2] = 1.0, -1.0          # about x
_GEN[1, 0, 2], _GEN[1, 2, 0] = 1.0, -1.0          # about y
_GEN[2, 1, 0], _GEN[2, 0, 1] = 1.0, -1.0          # about z


def rot_lower_derivatives(theta, rate, acc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``R_B = Rz Ry Rx`` and its exact first and second time derivatives.

    Args: the angles ``theta = (rx, ry, rz)`` (rad), their rates (rad/s) and their
    accelerations (rad/s²), each (..., 3).  Returns ``(R, dR/dt, d²R/dt²)``, each
    (..., 3, 3), by the chain rule on the three factors (so ``p = R r`` has
    ``p' = R' r`` and ``p'' = R'' r`` for a vector r fixed in the body):

    ``R' = sum_i (dR/dθ_i) θ̇_i``,
    ``R'' = sum_i (dR/dθ_i) θ̈_i + sum_ij (d²R/dθ_i dθ_j) θ̇_i θ̇_j``.
    """
    return _chained_derivatives(theta, rate, acc, (2, 1, 0))


def rot_upper_derivatives(theta, rate, acc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``R_U = Rx Ry Rz`` and its exact first and second time derivatives, as
    :func:`rot_lower_derivatives` (angles, rates, accelerations (..., 3) in rad, rad/s,
    rad/s²; each result (..., 3, 3))."""
    return _chained_derivatives(theta, rate, acc, (0, 1, 2))


def _chained_derivatives(theta, rate, acc, order):
    """R = E_{o0} E_{o1} E_{o2} (the elementary rotations about the axes ``order``) and
    its first and second time derivatives by the chain rule; sums run in ``order``."""
    t = np.asarray(theta, float)
    w = np.asarray(rate, float)
    a = np.asarray(acc, float)
    # E[k][i]: i-th derivative of the elementary rotation about axis k
    E = []
    for k in range(3):
        e0 = _elem(k, t[..., k])
        e1 = e0 @ _GEN[k]
        E.append((e0, e1, e1 @ _GEN[k]))

    def prod(**d):          # the product with axis k differentiated d.get(k) times
        i = [d.get("xyz"[k], 0) for k in range(3)]
        return E[order[0]][i[order[0]]] @ E[order[1]][i[order[1]]] @ E[order[2]][i[order[2]]]

    s = (..., None, None)
    n = "xyz"
    W = [w[..., k][s] for k in range(3)]
    A = [a[..., k][s] for k in range(3)]
    o0, o1, o2 = order
    D = {k: prod(**{n[k]: 1}) for k in order}
    R1 = D[o0] * W[o0] + D[o1] * W[o1] + D[o2] * W[o2]
    R2 = (D[o0] * A[o0] + D[o1] * A[o1] + D[o2] * A[o2]
          + prod(**{n[o0]: 2}) * W[o0] ** 2 + prod(**{n[o1]: 2}) * W[o1] ** 2
          + prod(**{n[o2]: 2}) * W[o2] ** 2
          + 2 * (prod(**{n[o0]: 1, n[o1]: 1}) * W[o0] * W[o1]
                 + prod(**{n[o0]: 1, n[o2]: 1}) * W[o0] * W[o2]
                 + prod(**{n[o1]: 1, n[o2]: 1}) * W[o1] * W[o2]))
    return prod(), R1, R2


def rot_upper_partials(theta) -> np.ndarray:
    """The partial derivatives ``dR_U/dθ_i`` (..., 3, 3, 3), i the leading of the last
    three axes (i, row, column), for angles (..., 3) rad."""
    t = np.asarray(theta, float)
    X, Y, Z = (_elem(k, t[..., k]) for k in range(3))
    return np.stack([X @ _GEN[0] @ Y @ Z, X @ Y @ _GEN[1] @ Z, X @ Y @ Z @ _GEN[2]], axis=-3)

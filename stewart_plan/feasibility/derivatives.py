"""Time derivatives of sampled data, on any (also irregular) time grid.

``gradient`` and ``second_difference`` for leg setpoints and the jerk; five-sample
Lagrange stencils (``stencil_weights``, ``stencil_derivative``) for pose rates and
accelerations.  Why these and not others: see the docstring of
:mod:`stewart_plan.feasibility`.
"""
from __future__ import annotations

import numpy as np


def gradient(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """dy/dt along axis 0 on a non-uniform grid (second-order interior, first-order ends)."""
    if t.size < 2:
        return np.zeros_like(y)
    return np.gradient(y, t, axis=0, edge_order=1)


def second_difference(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """d2y/dt2 along axis 0: three-point difference on a non-uniform grid.

    Interior ``2 (s_r - s_l) / (h_l + h_r)`` with the chord slopes ``s_l``, ``s_r``;
    the two end samples copy their neighbour (fewer than 3 samples: zeros).
    """
    out = np.zeros_like(y)
    if t.size < 3:
        return out
    h = np.diff(t)
    s = np.diff(y, axis=0) / h.reshape((-1,) + (1,) * (y.ndim - 1))
    w = (h[:-1] + h[1:]).reshape((-1,) + (1,) * (y.ndim - 1))
    out[1:-1] = 2.0 * (s[1:] - s[:-1]) / w
    out[0] = out[1]
    out[-1] = out[-2]
    return out


def stencil_weights(t: np.ndarray, chunk: int = 65536):
    """Indices (N, 5) and weights (N, 5, 2) of 5-sample Lagrange first/second derivatives.

    Sample k uses samples k-2..k+2 (shifted to 0..4 / N-5..N-1 at the ends); the weights
    solve the Vandermonde system in offsets scaled by the window width, so an irregular
    grid is handled exactly (exact for quartics; error O(h^(5-order)) for smooth data).
    On a regular grid only the five distinct windows are solved.
    """
    n = t.size
    start = np.clip(np.arange(n) - 2, 0, n - 5)
    idx = start[:, None] + np.arange(5)
    powers = np.arange(5)

    def solve(rows):
        d = t[idx[rows]] - t[rows, None]                   # (m, 5) offsets, s
        h = np.abs(d).max(axis=1, keepdims=True)
        V = (d / h)[:, None, :] ** powers[None, :, None]   # V[k, p, j] = s_j^p
        rhs = np.zeros((d.shape[0], 5, 2))
        rhs[:, 1, 0] = 1.0
        rhs[:, 2, 1] = 2.0
        w = np.linalg.solve(V, rhs)
        return w / np.stack([h, h ** 2], axis=2)

    dt = np.diff(t)
    if np.ptp(dt) <= 1e-9 * np.abs(dt).max():
        ends = np.array([0, 1, 2, n - 2, n - 1])
        w5 = solve(ends)
        w = np.broadcast_to(w5[2], (n, 5, 2)).copy()
        w[[0, 1]] = w5[[0, 1]]
        w[[n - 2, n - 1]] = w5[[3, 4]]
        return idx, w
    w = np.empty((n, 5, 2))
    for a in range(0, n, chunk):
        rows = np.arange(a, min(n, a + chunk))
        w[rows] = solve(rows)
    return idx, w


def stencil_derivative(y: np.ndarray, t: np.ndarray, order: int, weights=None) -> np.ndarray:
    """Derivative of ``order`` (1 or 2) along axis 0 from 5-sample Lagrange polynomials.

    ``weights`` = ``stencil_weights(t)`` may be passed to reuse them.  Fewer than 5
    samples fall back to ``gradient`` / ``second_difference``.
    """
    if t.size < 5:
        return gradient(y, t) if order == 1 else second_difference(y, t)
    idx, w = stencil_weights(t) if weights is None else weights
    w = w[:, :, order - 1]
    n = t.size
    shape = (-1,) + (1,) * (y.ndim - 1)
    out = np.empty(y.shape, dtype=np.result_type(y, w))
    # the inner samples use k-2..k+2: five shifted slices instead of a gather of (N, 5, ...)
    inner = slice(2, n - 2)
    out[inner] = w[inner, 0].reshape(shape) * y[0:n - 4]
    for j in range(1, 5):
        out[inner] += w[inner, j].reshape(shape) * y[j:n - 4 + j]
    ends = np.array([0, 1, n - 2, n - 1])
    out[ends] = np.einsum("kj,kj...->k...", w[ends], y[idx[ends]])
    return out


def unwrap_angles(q: np.ndarray) -> np.ndarray:
    # rotations that wrap at +-180 deg would otherwise look like huge rates
    q = q.copy()
    q[:, 3:6] = np.unwrap(q[:, 3:6], axis=0)
    return q


"""A control loop's kinematics on the compiled IK kernel, its buffers allocated once.

:class:`TickKinematics` is what :meth:`.kinematics.Kinematics.tick_inverse` and
:meth:`~.kinematics.Kinematics.tick_forward` run when the kernels are compiled: the
inverse kinematics is the kernel ``sp_full`` on buffers bound once per sample count and
thread (:meth:`.cbuild.BatchKernel.bind`: a call costs the C function's own time and a
few microseconds, against about 25 through the checked call), and the forward
kinematics is Newton's method on the same kernel (its leg lengths and their Jacobian
J_U at each iterate), from the caller's guess.
"""
from __future__ import annotations

import math
import threading

import numpy as np
from numpy.linalg import _umath_linalg
from scipy.linalg.lapack import dgesv

__all__ = ["TickKinematics", "scaled_conditioning", "FK_ABSTOL", "FK_STEPTOL", "FK_MAX_ITER"]

#: Newton's stopping rule (the rootfinder's of :meth:`.kinematics.Kinematics.forward`):
#: a leg-length residual of at most FK_ABSTOL m, or a step of at most FK_STEPTOL, or
#: FK_MAX_ITER iterations
FK_ABSTOL, FK_STEPTOL, FK_MAX_ITER = 1e-13, 1e-15, 50
#: the singular values of (..., m, n) matrices: the gufunc behind np.linalg.svd's
#: ``compute_uv=False``
_svd_values = _umath_linalg.svd


def scaled_conditioning(J: np.ndarray, radius_upper: float) -> np.ndarray:
    """Inverse condition number of J_U (..., 6, 6), its rotation columns divided by the
    upper radius ``radius_upper`` m (``J`` is scaled in place: pass a copy)."""
    J[..., 3:] /= radius_upper
    s = np.linalg.svd(J, compute_uv=False)
    with np.errstate(invalid="ignore", divide="ignore"):  # degenerate poses give NaN
        return s[..., -1] / s[..., 0]


class TickKinematics:
    """``sp_full`` (a :class:`~.cbuild.BatchKernel` of the IK's nine outputs: length,
    psi, gamma, tilt, velocity, acceleration, unit, J_U, J_B) with its ``shared`` inputs
    (the platform's parameter row, or none); ``radius_upper`` m scales the rotations in
    the conditioning (as :meth:`.kinematics.Kinematics.conditioning_of`)."""

    def __init__(self, kernel, shared: tuple, radius_upper: float):
        self._kernel = kernel
        self._shared = shared
        self._radius = radius_upper
        self._bound: dict[tuple[int, int], object] = {}
        # LAPACK's first solve sets up its library's buffers: here, not in a tick (12 ms
        # inside the first tick of a loop whose memory is locked, which faults them in)
        dgesv(np.eye(6), np.zeros(6))

    def _bind(self, n: int):
        # one set of buffers per thread and sample count: the loop's and any other
        # caller's calls never share them
        key = (threading.get_ident(), n)
        b = self._bound.get(key)
        if b is None:
            b = self._bound[key] = self._kernel.bind(n, *self._shared)
        return b

    def inverse(self, upper, lower, upper_rate, lower_rate, upper_acc, lower_acc):
        """Length, psi, gamma, tilt, velocity, acceleration (N, 6) each (new arrays) of
        (N, 6) poses, rates and accelerations (m, rad; upper in {abs})."""
        args = (upper, lower, upper_rate, lower_rate, upper_acc, lower_acc)
        n = np.shape(upper)[0]
        b = self._bind(n)
        for buf, a in zip(b.inputs, args):
            buf[...] = a
        out = b()
        return tuple(o.copy() for o in out[:6])

    def forward(self, length, guess, tol: float = 1e-10):
        """The upper pose (6,) whose leg lengths on the base at rest are ``length`` (6,)
        m, by Newton from ``guess`` (6,), with its psi, gamma, tilt (6,) and conditioning:
        (pose, psi, gamma, tilt, conditioning), or None where the leg-length residual
        stays above ``tol`` m (or an iterate is not finite, or J_U is singular)."""
        b = self._bind(1)
        L = np.asarray(length, dtype=np.float64)
        q = np.array(guess, dtype=np.float64).reshape(6)
        for buf in b.inputs[1:]:
            buf[...] = 0.0
        qin = b.inputs[0]
        l, JU = b.outputs[0], b.outputs[7]
        l0, JT = l[0], JU[0].reshape(6, 6).T     # views of the outputs, made once
        for it in range(FK_MAX_ITER + 1):
            qin[0] = q
            b()
            r = l0 - L
            err = np.abs(r).max()
            if not err > FK_ABSTOL or it == FK_MAX_ITER:
                break               # converged, not finite, or out of iterations
            # LAPACK's solve itself (numpy's solve: four times its cost in checks)
            _, _, step, info = dgesv(JT, r)
            if info != 0:                    # J_U singular
                return None
            q = q - step
            if np.abs(step).max() <= FK_STEPTOL:
                qin[0] = q
                b()
                err = np.abs(l0 - L).max()
                break
        if not (np.isfinite(q).all() and err <= tol):
            return None
        out = b.outputs
        J = JU[0].reshape(6, 6).T.copy()
        J[:, 3:] /= self._radius
        # scaled_conditioning of one matrix: numpy's own SVD (the gufunc np.linalg.svd
        # calls, the same bits) without the wrapper's checks, a third of its cost; a
        # matrix LAPACK cannot decompose (NaN) is no pose, as np.linalg.svd's error is
        s = _svd_values(J, signature="d->d").tolist()
        if not (math.isfinite(s[0]) and math.isfinite(s[5])):
            return None
        cond = s[5] / s[0] if s[0] != 0.0 else math.nan
        return q, out[1][0].copy(), out[2][0].copy(), out[3][0].copy(), cond

"""Recorded base motions: logs smoothed by a least-squares quintic B-spline.

The spline's knot spacing sets a sharp low-pass cut-off (``cutoff_hz``, default 5 Hz);
pose, rate and acceleration are the spline and its first two derivatives, so they are
consistent by construction.  This is the package's one way of differentiating sampled
poses (:func:`trajectory_from_samples` for poses already in memory).
"""
from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solveh_banded

from .. import files
from ..errors import input_error
from .trajectory import DEFAULT_CUTOFF_HZ, DOFS, BaseMotion, Trajectory, readonly, times

__all__ = ["RecordedMotion", "load_base_csv", "QuinticBSpline", "trajectory_from_samples"]


_DEG = 5            # quintic: acceleration is C², jerk continuous


def _piece_coeffs(k: int) -> np.ndarray:
    """P[m, :] = coefficients in u of the uniform B-spline basis j = i + m on interval i."""
    C = np.zeros((k + 1, k + 1))                  # C[p, q]: N_k(p + u) = sum_q C[p,q] u^q
    for p in range(k + 1):
        for r in range(p + 1):
            a = p - r
            for q in range(k + 1):
                C[p, q] += (-1) ** r * math.comb(k + 1, r) * math.comb(k, q) * a ** (k - q)
    return C[::-1] / math.factorial(k)            # basis i + m uses piece k - m


_PIECES = _piece_coeffs(_DEG)


@dataclass(frozen=True, eq=False)
class QuinticBSpline:
    """Uniform quintic B-spline: knots every h (s) from t0 (s), ``nint`` intervals, coef (n, C).

    ``n = nint + 5`` control points; ``spline(x, deriv)`` gives the value (or a
    derivative, per s^deriv) at x (M,) as (M, C)."""

    t0: float
    h: float
    nint: int
    coef: np.ndarray

    def basis(self, x: np.ndarray, deriv: int = 0):
        s = (x - self.t0) / self.h
        i = np.clip(np.floor(s).astype(int), 0, self.nint - 1)
        u = s - i
        P = _PIECES
        for _ in range(deriv):
            P = P[:, 1:] * np.arange(1, P.shape[1])
        U = u[:, None] ** np.arange(P.shape[1])[None, :]
        return i, (U @ P.T) / self.h ** deriv

    def __call__(self, x: np.ndarray, deriv: int = 0) -> np.ndarray:
        i, V = self.basis(x, deriv)
        out = np.zeros((x.size, self.coef.shape[1]))
        for m in range(_DEG + 1):
            out += V[:, m:m + 1] * self.coef[i + m]
        return out

    @classmethod
    def fit(cls, x: np.ndarray, y: np.ndarray, h: float,
            ridge: float = 1e-10) -> "QuinticBSpline":
        """Least squares on uniform knots, plus a tiny third-difference penalty.

        ``x`` (M,) increasing, ``y`` (M, C), ``h`` the largest knot spacing (same unit
        as x).  The knots span exactly [x[0], x[-1]].  The penalty (``ridge`` x mean
        diagonal of B^T B) changes a well-posed fit by ~1e-5 of the data scale at most
        (at the ends); it matters where knot intervals hold no samples (gaps, or a log
        sampled slower than the knots), where it bridges with the smoothest curve.
        The banded normal equations are solved by LAPACK (``scipy.linalg.solveh_banded``,
        a banded Cholesky).
        """
        spl, ab, rhs = cls.normal_equations(x, y, h, ridge)
        coef = solveh_banded(ab, rhs, lower=True)
        coef.setflags(write=False)
        return cls(spl.t0, spl.h, spl.nint, coef)

    @classmethod
    def normal_equations(cls, x: np.ndarray, y: np.ndarray, h: float, ridge: float = 1e-10):
        """``(spline with zero coefficients, ab, rhs)`` of the fit's normal equations.

        ``ab`` (6, n) is the symmetric band of ``B^T B + penalty`` in LAPACK's lower form
        (``ab[d, j] = A[j + d, j]``), ``rhs`` (n, C) is ``B^T y``."""
        t0 = float(x[0])
        span = float(x[-1]) - t0
        nint = max(1, int(math.ceil(span / h - 1e-9)))
        h = span / nint
        n = nint + _DEG
        spl = cls(t0, h, nint, np.zeros((n, y.shape[1])))
        i, V = spl.basis(x)
        p = _DEG
        ab = np.zeros((p + 1, n))
        for d in range(p + 1):
            for a in range(p + 1 - d):
                ab[d] += np.bincount(i + a, weights=V[:, a] * V[:, a + d], minlength=n)
        lam = ridge * float(np.mean(ab[0]))
        w3 = np.array([-1.0, 3.0, -3.0, 1.0])
        rows = np.arange(n - 3)
        for d in range(4):
            for a in range(4 - d):
                ab[d] += lam * np.bincount(rows + a, weights=np.full(rows.size, w3[a] * w3[a + d]),
                                           minlength=n)
        rhs = np.zeros((n, y.shape[1]))
        for a in range(p + 1):
            for c in range(y.shape[1]):
                rhs[:, c] += np.bincount(i + a, weights=V[:, a] * y[:, c], minlength=n)
        return spl, ab, rhs


#: the fewest samples a recorded log (or a path file) may hold: the quintic smoothing
#: spline needs three to give a rate and an acceleration (two give a singular fit)
MIN_LOG_SAMPLES = 3


@dataclass(frozen=True, eq=False)
class RecordedMotion(BaseMotion):
    """A recorded base motion, smoothed so that pose, rate and acceleration agree.

    Args:
        t_log: (N,) s, strictly increasing log times (any spacing).
        pose_log: (N, 6) m / rad.  Angle columns are unwrapped first (a jump
            of more than 180 deg between samples is taken as a wrap of a
            ±180 deg sensor), so yaw through ±180 stays continuous.
        cutoff_hz: smoothing cut-off f_c.
        source: file name for messages.
        t0_s: the log time that becomes time 0 of :meth:`evaluate`.
        duration_s: horizon used by :meth:`grid`; default: to the log's end.

    Smoothing method: a least-squares fit of a quintic B-spline with uniform
    knots spanning the log, spacing h = span / ceil(2 f_c span) <= 1 / (2 f_c)
    (plus a negligible third-difference penalty that bridges gaps).  Pose, rate and acceleration are the spline and its
    first two derivatives, so they are consistent by construction.  Measured
    on long sine records (see the tests): periods >= 1.5 / f_c pass with gain
    within 0.1% of 1; periods <= 0.75 / f_c are attenuated to < 5%; the
    transition is near 1 / f_c.  White noise of RMS s on the positions leaves
    roughly s * sqrt(2 f_c dt) on the pose, and amplified by (2 pi f_c)² on
    the acceleration, so choose f_c just above the motion's highest frequency.
    Within about one knot spacing of the log's ends the fit is one-sided.
    """

    t_log: np.ndarray
    pose_log: np.ndarray
    cutoff_hz: float = DEFAULT_CUTOFF_HZ
    source: str | None = None
    t0_s: float | None = None
    duration_s: float | None = None
    spline: QuinticBSpline = field(init=False, repr=False)

    def __post_init__(self):
        src = self.source
        t = files.time_axis(self.t_log, "t_s", src, min_size=1, what="log times")
        if t.size < MIN_LOG_SAMPLES:
            raise input_error(f"too short to differentiate: a log needs at least "
                              f"{MIN_LOG_SAMPLES} samples for its rates and accelerations, "
                              f"got {t.size}", src, key="t_s")
        q = np.asarray(self.pose_log, float)
        if q.shape != (t.size, 6):
            raise input_error(f"pose shape {q.shape}, expected ({t.size}, 6)", src, key="pose")
        bad = ~np.isfinite(q)
        if np.any(bad):
            k, j = map(int, np.argwhere(bad)[0])
            raise input_error(f"{DOFS[j]} of sample {k} (t = {t[k]:g} s) is {q[k, j]}; "
                              f"a log must be NaN/inf-free (fill or cut the gap)", src,
                              key=files.POSE_COLUMNS[j])
        fc = files.finite_number(self.cutoff_hz, "cutoff_hz", src, positive=True,
                                 what="a cut-off frequency in Hz")
        q = q.copy()
        q[:, 3:] = np.unwrap(q[:, 3:], axis=0)
        t0 = float(t[0]) if self.t0_s is None else float(self.t0_s)
        object.__setattr__(self, "t_log", readonly(t))
        object.__setattr__(self, "pose_log", readonly(q))
        object.__setattr__(self, "cutoff_hz", float(fc))
        object.__setattr__(self, "t0_s", t0)
        # fit on times relative to the first sample (conditioning of the basis)
        try:
            spl = QuinticBSpline.fit(t - t[0], q, 1.0 / (2.0 * float(fc)))
        except np.linalg.LinAlgError:  # e.g. samples bunched far closer than the cut-off
            raise input_error(f"cannot fit the smoothing spline to these {t.size} samples "
                              f"(cut-off {fc:g} Hz); give more samples or a higher "
                              "cutoff_hz", src, key="t_s") from None
        object.__setattr__(self, "spline", spl)
        lo, hi = self.span
        if self.duration_s is None:
            object.__setattr__(self, "duration_s", hi)

    def _with_duration(self, duration_s: float) -> "RecordedMotion":
        # a shallow copy keeps the fitted spline (refitting a long log is wasted work)
        out = copy.copy(self)
        object.__setattr__(out, "duration_s", duration_s)
        return out

    @property
    def span(self) -> tuple[float, float]:
        """(first, last) time of the log on the evaluate() clock, s."""
        return float(self.t_log[0] - self.t0_s), float(self.t_log[-1] - self.t0_s)

    @property
    def fit_residual(self) -> np.ndarray:
        """(6,) RMS of smoothed minus logged pose (m, rad): what the filter removed."""
        fit = self.spline(self.t_log - self.t_log[0])
        return np.sqrt(np.mean((fit - self.pose_log) ** 2, axis=0))

    def evaluate(self, t) -> Trajectory:
        """Smoothed pose, rate and acceleration at t (s, (N,)), inside :attr:`span`."""
        t = times(t)
        lo, hi = self.span
        tol = 1e-9 * max(1.0, hi - lo)
        if t[0] < lo - tol or t[-1] > hi + tol:
            raise input_error(f"requested times {t[0]:g}..{t[-1]:g} s are outside the log's "
                              f"span {lo:g}..{hi:g} s", self.source)
        x = np.clip(t + self.t0_s - self.t_log[0], 0.0, self.t_log[-1] - self.t_log[0])
        return Trajectory(t, self.spline(x), self.spline(x, 1), self.spline(x, 2), self)


def trajectory_from_samples(t, pose, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                            source: str | None = None) -> Trajectory:
    """Smooth sampled poses and estimate rates and accelerations.

    Args:
        t: (N,) s, strictly increasing (any spacing).
        pose: (N, 6) m / rad.
        cutoff_hz: smoothing cut-off; see :class:`RecordedMotion`.
    Returns the smoothing spline at ``t``: its pose (which differs from the
    input by the filtered-out content), rate and acceleration; ``sample``
    evaluates the same spline elsewhere in the span.
    """
    rec = RecordedMotion(t, pose, cutoff_hz=cutoff_hz, source=source, t0_s=0.0)
    return rec.evaluate(rec.t_log)


def load_base_csv(path: str | os.PathLike, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                  time_offset_s: float = 0.0) -> RecordedMotion:
    """Read a base-motion log ``t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg`` (docs/design.md §6).

    Other unit suffixes (``_mm``, ``_rad``, ``t_ms``) are converted.  Time 0 of
    the result is the log's first time plus ``time_offset_s`` (>= 0, inside the
    log), i.e. the offset skips into the log.  See :class:`RecordedMotion` for
    the smoothing.
    """
    tab = files.read_numeric_csv(path)
    files.check_unknown_columns(tab, [""])
    t = files.time_column(tab)
    pose = files.pose_columns(tab)
    if t.size < MIN_LOG_SAMPLES:
        raise input_error(f"too short to differentiate: a log needs at least "
                          f"{MIN_LOG_SAMPLES} samples for its rates and accelerations, got "
                          f"{t.size}", tab.path)
    off = files.finite_number(time_offset_s, "time_offset_s", tab.path, what="an offset in s")
    if not 0 <= off < t[-1] - t[0]:
        raise input_error(f"time_offset_s = {off:g} s is not inside the log "
                          f"(span {t[0]:g}..{t[-1]:g} s)", tab.path, key="time_offset_s")
    return RecordedMotion(t, pose, cutoff_hz=cutoff_hz, source=tab.path,
                          t0_s=float(t[0]) + off)

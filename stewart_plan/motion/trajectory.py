"""Sampled motion: the :class:`Trajectory` container and the :class:`BaseMotion` interface.

A base pose is ``q_B = (x, y, z, roll, pitch, yaw)`` in metres and radians, with
``R_B = Rz(yaw) Ry(pitch) Rx(roll)`` (docs/design.md, "Conventions").  Every motion
gives, at any times ``t`` (s, shape (N,)), a :class:`Trajectory` holding the pose
(N, 6), its rate d q/dt (N, 6) and its acceleration d² q/dt² (N, 6), and the three
are always mutually consistent: the rate *is* the time derivative of the pose and the
acceleration that of the rate.

Sampled poses are differentiated one way only: by the smoothing spline of
:mod:`stewart_plan.motion.recorded` (``trajectory_from_samples``).  This module also
holds the motions that wrap others (:class:`Rest`, :class:`RampedIn`) and the
small validators every motion shares.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .. import files
from ..errors import input_error
from ..rotations import rot_lower_derivatives

DOFS = files.POSE_DOFS                     # ("x", "y", "z", "rx", "ry", "rz")
DOF_INDEX = {d: i for i, d in enumerate(DOFS)}
LINEAR = np.array([True, True, True, False, False, False])   # x, y, z are lengths
DEFAULT_CUTOFF_HZ = 5.0                    # smoothing cut-off of recorded logs

__all__ = ["Trajectory", "BaseMotion", "Rest", "RampedIn", "DeckPoint", "DOFS", "DOF_INDEX",
           "DEFAULT_CUTOFF_HZ"]


def times(t, name: str = "t") -> np.ndarray:
    """Times as a strictly increasing finite (N,) float array (a scalar gives (1,))."""
    return files.time_axis(t, name)


def pose6(v, name: str) -> np.ndarray:
    """A (6,) finite pose offset (m, rad); None gives zeros."""
    if v is None:
        return np.zeros(6)
    a = np.asarray(v, dtype=float)
    if a.shape != (6,) or not np.all(np.isfinite(a)):
        raise input_error(f"expected 6 finite numbers (x, y, z in m; rx, ry, rz in rad), "
                          f"got {np.shape(v)}", key=name)
    return a


def dof_index(dof, name: str = "dof") -> int:
    """Index 0..5 of a DOF given by name (x ... rz) or index."""
    if isinstance(dof, (int, np.integer)) and not isinstance(dof, bool) and 0 <= dof < 6:
        return int(dof)
    if isinstance(dof, str) and dof in DOF_INDEX:
        return DOF_INDEX[dof]
    raise input_error(f"{dof!r} is not a DOF; expected one of {', '.join(DOFS)}", key=name)


def readonly(a: np.ndarray) -> np.ndarray:
    """A read-only float copy (so freezing it never touches the caller's array)."""
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Sampled base motion: times and pose with its first two time derivatives.

    Attributes (SI; arrays are read-only):
        t: (N,) s, strictly increasing.
        pose: (N, 6) m, m, m, rad, rad, rad.
        rate: (N, 6) d pose/dt, m/s and rad/s.
        acc: (N, 6) d² pose/dt², m/s² and rad/s².
        source: the motion that produced it (not compared); :meth:`sample`
            re-evaluates it, which is exact for analytic motions.
    """

    t: np.ndarray
    pose: np.ndarray
    rate: np.ndarray
    acc: np.ndarray
    source: object = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        t = times(self.t, "Trajectory.t")
        object.__setattr__(self, "t", readonly(t))
        for name in ("pose", "rate", "acc"):
            a = files.series6(getattr(self, name), t.size, f"Trajectory.{name}",
                              row_name="sample")
            object.__setattr__(self, name, readonly(a))

    @property
    def n(self) -> int:
        """Number of samples N."""
        return int(self.t.size)

    @property
    def span(self) -> tuple[float, float]:
        """(first, last) time in s."""
        return float(self.t[0]), float(self.t[-1])

    def sample(self, t_new) -> "Trajectory":
        """The motion at other times (s, (M,)).

        With a ``source`` the motion is re-evaluated (exact for analytic
        motions; for logs, the smoothing spline).  Without one, each interval
        is a quintic Hermite polynomial matching pose, rate and acceleration at
        both ends, so the result is twice continuously differentiable and its
        rate and acceleration are the interpolant's own derivatives.  Times
        outside the span raise :class:`StewartInputError`.
        """
        t_new = times(t_new, "t_new")
        if self.source is not None:
            return self.source.evaluate(t_new)
        lo, hi = self.span
        tol = 1e-9 * max(1.0, abs(hi - lo))
        if t_new[0] < lo - tol or t_new[-1] > hi + tol:
            raise input_error(f"times {t_new[0]:g}..{t_new[-1]:g} s are outside the "
                              f"trajectory's span {lo:g}..{hi:g} s", key="t_new")
        if self.n == 1:
            return Trajectory(t_new, np.repeat(self.pose, t_new.size, 0),
                              np.repeat(self.rate, t_new.size, 0),
                              np.repeat(self.acc, t_new.size, 0))
        k = np.clip(np.searchsorted(self.t, t_new, side="right") - 1, 0, self.n - 2)
        h = (self.t[k + 1] - self.t[k])[:, None]
        s = (t_new[:, None] - self.t[k][:, None]) / h
        p0, p1 = self.pose[k], self.pose[k + 1]
        v0, v1 = self.rate[k] * h, self.rate[k + 1] * h
        a0, a1 = self.acc[k] * h * h, self.acc[k + 1] * h * h
        d = p1 - p0
        c = [p0, v0, 0.5 * a0,
             10 * d - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1,
             -15 * d + 8 * v0 + 7 * v1 + 1.5 * a0 - a1,
             6 * d - 3 * v0 - 3 * v1 - 0.5 * a0 + 0.5 * a1]
        pos = ((((c[5] * s + c[4]) * s + c[3]) * s + c[2]) * s + c[1]) * s + c[0]
        vel = (((5 * c[5] * s + 4 * c[4]) * s + 3 * c[3]) * s + 2 * c[2]) * s + c[1]
        acc = ((20 * c[5] * s + 12 * c[4]) * s + 6 * c[3]) * s + 2 * c[2]
        return Trajectory(t_new, pos, vel / h, acc / (h * h))

    def slice(self, t0: float, t1: float) -> "Trajectory":
        """The samples with ``t0 <= t <= t1`` (s); at least one must remain."""
        m = (self.t >= t0) & (self.t <= t1)
        if not np.any(m):
            raise input_error(f"no samples in {t0:g}..{t1:g} s (span {self.span[0]:g}.."
                              f"{self.span[1]:g} s)", key="slice")
        return Trajectory(self.t[m], self.pose[m], self.rate[m], self.acc[m], self.source)

    def shift(self, offset_pose) -> "Trajectory":
        """Add a constant (6,) offset (m, rad) to every pose component.

        This is an offset of the pose *vector* (Euler angles add), not a
        composition of frames; rates and accelerations are unchanged.
        """
        off = pose6(offset_pose, "offset_pose")
        src = _Shifted(self.source, off) if self.source is not None else None
        return Trajectory(self.t, self.pose + off, self.rate, self.acc, src)


@dataclass(frozen=True, eq=False)
class _Shifted:
    motion: object
    offset: np.ndarray

    def evaluate(self, t) -> Trajectory:
        return self.motion.evaluate(t).shift(self.offset)


class BaseMotion:
    """Interface of every base motion: ``evaluate(t)`` and an optional duration."""

    duration_s: float | None = None

    def evaluate(self, t) -> Trajectory:  # pragma: no cover - abstract
        raise NotImplementedError

    def grid(self, dt_s: float) -> np.ndarray:
        """Times 0, dt, 2 dt, ... up to ``duration_s`` (inclusive when it is a multiple)."""
        if self.duration_s is None:
            raise input_error("this motion has no duration; pass times to evaluate()",
                              key="duration_s")
        dt_s = files.finite_number(dt_s, "dt_s", positive=True, what="a time step in s")
        n = int(math.floor(self.duration_s / dt_s + 1e-9))
        return np.arange(n + 1) * dt_s

    def trajectory(self, dt_s: float) -> Trajectory:
        """``evaluate(grid(dt_s))``."""
        return self.evaluate(self.grid(dt_s))


@dataclass(frozen=True, eq=False)
class Rest(BaseMotion):
    """The base standing still at ``offset`` ((6,), m / rad; default zero)."""

    offset: np.ndarray | None = None
    duration_s: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "offset", readonly(pose6(self.offset, "offset")))

    def evaluate(self, t) -> Trajectory:
        t = times(t)
        z = np.zeros((t.size, 6))
        return Trajectory(t, z + self.offset, z, z, self)



@dataclass(frozen=True, eq=False)
class RampedIn(BaseMotion):
    """A motion faded in from its offset over ``ramp_s`` seconds.

    ``q(t) = offset + s(t) (q_m(t) - offset)`` with the quintic smoothstep
    ``s = 10u^3 - 15u^4 + 6u^5``, ``u = t / ramp_s`` (clipped to [0, 1]), so the
    motion starts at rest at its offset, exactly: real compensation runs start from a
    calm platform.  Rates and accelerations follow by the product rule.
    """

    motion: BaseMotion
    ramp_s: float
    offset: np.ndarray
    duration_s: float | None = None

    def evaluate(self, t) -> Trajectory:
        t = times(t)
        tr = self.motion.evaluate(t)
        u = np.clip(t / self.ramp_s, 0.0, 1.0)
        inside = (t > 0) & (t < self.ramp_s)
        s = u ** 3 * (10 - 15 * u + 6 * u ** 2)
        ds = np.where(inside, 30 * u ** 2 * (1 - u) ** 2 / self.ramp_s, 0.0)
        dds = np.where(inside, 60 * u * (1 - u) * (1 - 2 * u) / self.ramp_s ** 2, 0.0)
        e = tr.pose - self.offset
        s_, ds_, dds_ = s[:, None], ds[:, None], dds[:, None]
        return Trajectory(t, self.offset + s_ * e, s_ * tr.rate + ds_ * e,
                          s_ * tr.acc + 2 * ds_ * tr.rate + dds_ * e, self)


@dataclass(frozen=True, eq=False)
class DeckPoint(BaseMotion):
    """The motion of a point fixed on the vessel, from the motion of its reference point.

    ``motion`` gives the pose of the vessel's reference point (for a sea state, the RAO
    reference point: the centre of gravity for ``stewart-plan rao`` tables);
    ``position_m`` (3,) is the platform base's origin relative to that point, in the
    vessel frame (x forward, y to port, z up), m.  The base keeps the vessel's
    orientation, and its origin moves as

    ``p_B = p_ref + (R(θ) - I) r``,  ``p_B' = p_ref' + R' r``,  ``p_B'' = p_ref'' + R'' r``

    with ``R = Rz Ry Rx`` (docs/design.md §1) and R', R'' its exact derivatives from the
    angle rates and accelerations (:func:`stewart_plan.rotations.rot_lower_derivatives`).
    The constant ``- r`` puts {abs} at the point's calm position (vessel upright, at
    rest), so the base pose is the point's displacement, as for every other motion.
    """

    motion: BaseMotion
    position_m: np.ndarray
    duration_s: float | None = None

    def __post_init__(self):
        r = np.asarray(self.position_m, dtype=float)
        if r.shape != (3,) or not np.all(np.isfinite(r)):
            raise input_error(f"expected 3 finite numbers x, y, z in m, got {np.shape(r)}",
                              key="platform_position_m")
        object.__setattr__(self, "position_m", readonly(r))
        if self.duration_s is None:
            object.__setattr__(self, "duration_s", getattr(self.motion, "duration_s", None))

    @property
    def span(self) -> tuple[float, float]:
        """The wrapped motion's span (s), or 0 .. duration_s."""
        if hasattr(self.motion, "span"):
            return self.motion.span
        return (0.0, float(self.duration_s if self.duration_s is not None else math.inf))

    def evaluate(self, t) -> Trajectory:
        t = times(t)
        tr = self.motion.evaluate(t)
        r = self.position_m
        R, R1, R2 = rot_lower_derivatives(tr.pose[:, 3:], tr.rate[:, 3:], tr.acc[:, 3:])
        pose, rate, acc = tr.pose.copy(), tr.rate.copy(), tr.acc.copy()
        pose[:, :3] += R @ r - r
        rate[:, :3] += R1 @ r
        acc[:, :3] += R2 @ r
        return Trajectory(t, pose, rate, acc, self)

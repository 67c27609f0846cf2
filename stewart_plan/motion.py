"""Motions of the lower platform (the base) in {abs}.

A base pose is ``q_B = (x, y, z, roll, pitch, yaw)`` in metres and radians, with
``R_B = Rz(yaw) Ry(pitch) Rx(roll)`` (DESIGN.md §2).  Every motion here gives,
at any times ``t`` (s, shape (N,)), a :class:`Trajectory` holding the pose
(N, 6), its rate d q/dt (N, 6) and its acceleration d² q/dt² (N, 6), and the
three are always mutually consistent: the rate *is* the time derivative of the
pose and the acceleration that of the rate.

Kinds of motion (each has ``evaluate(t) -> Trajectory``):

* :class:`Rest` — the base stands still at an offset pose.
* :class:`Sines` — a sum of sines per DOF,
  ``q_j(t) = offset_j + sum_c A_c sin(2 pi t / T_c + phi_c)``; rates and
  accelerations are analytic.
* :class:`SeaState` — an irregular sea: a JONSWAP spectrum (:func:`jonswap`)
  discretised into M components with seeded random phases, times a per-DOF
  response amplitude operator (RAO; :class:`ParametricRAO` or a table from CSV,
  :func:`load_rao_csv`), optionally Froude-scaled for model tests
  (:func:`froude_scale`).  Analytic rates and accelerations.
* :class:`RecordedMotion` (:func:`load_base_csv`) — a log, smoothed by a
  least-squares quintic B-spline whose knot spacing sets a sharp low-pass
  cut-off (``cutoff_hz``, default 5 Hz); pose, rate and acceleration are the
  spline and its derivatives.
* :class:`FroudeScaled` wraps any motion to model scale.

:func:`base_from_config` builds one of them from a problem file's ``[base]``
table; :data:`BASE_KEYS` documents its keys.
"""
from __future__ import annotations

import copy
import math
import os
import re
import warnings
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from . import files
from .errors import input_error

DOFS = files.POSE_DOFS                     # ("x", "y", "z", "rx", "ry", "rz")
DOF_INDEX = {d: i for i, d in enumerate(DOFS)}
_LINEAR = np.array([True, True, True, False, False, False])
G = 9.80665                                # standard gravity, m/s²
DEFAULT_CUTOFF_HZ = 5.0                    # smoothing cut-off of recorded logs
DEFAULT_DURATION_S = 20.0                  # horizon of analytic motions in problem files

__all__ = [
    "Trajectory", "BaseMotion", "Rest", "SineComponent", "Sines", "jonswap",
    "ParametricRAO", "DEFAULT_RAO", "RAOTable", "load_rao_csv", "FroudeScale",
    "froude_scale", "FroudeScaled", "SeaState", "RecordedMotion", "load_base_csv",
    "base_from_config", "BASE_KEYS", "DOFS", "RampedIn",
]


# --------------------------------------------------------------------------- helpers

def _times(t, name: str = "t") -> np.ndarray:
    """Times as a strictly increasing finite (N,) float array (a scalar gives (1,))."""
    t = np.atleast_1d(files.float_array(t, name, "an array of times in s"))
    if t.ndim != 1 or t.size == 0:
        raise input_error(f"expected a non-empty 1-D array of times in s, got shape {t.shape}",
                          key=name)
    if not np.all(np.isfinite(t)):
        raise input_error("times must be finite", key=name)
    if t.size > 1 and np.any(np.diff(t) <= 0):
        k = int(np.nonzero(np.diff(t) <= 0)[0][0]) + 1
        raise input_error(f"times must be strictly increasing (t[{k}] = {t[k]:g} s "
                          f"after {t[k-1]:g} s)", key=name)
    return t


def _pose6(v, name: str) -> np.ndarray:
    if v is None:
        return np.zeros(6)
    a = np.asarray(v, dtype=float)
    if a.shape != (6,) or not np.all(np.isfinite(a)):
        raise input_error(f"expected 6 finite numbers (x, y, z in m; rx, ry, rz in rad), "
                          f"got {np.shape(v)}", key=name)
    return a


def _dof_index(dof, name: str = "dof") -> int:
    if isinstance(dof, (int, np.integer)) and not isinstance(dof, bool) and 0 <= dof < 6:
        return int(dof)
    if isinstance(dof, str) and dof in DOF_INDEX:
        return DOF_INDEX[dof]
    raise input_error(f"{dof!r} is not a DOF; expected one of {', '.join(DOFS)}", key=name)


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)            # own copy, so freezing it is safe
    a.setflags(write=False)
    return a


# --------------------------------------------------------------------------- Trajectory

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
        t = _times(self.t, "Trajectory.t")
        object.__setattr__(self, "t", _readonly(t))
        for name in ("pose", "rate", "acc"):
            a = files.series6(getattr(self, name), t.size, f"Trajectory.{name}",
                              row_name="sample")
            object.__setattr__(self, name, _readonly(a))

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
        t_new = _times(t_new, "t_new")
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
        off = _pose6(offset_pose, "offset_pose")
        src = _Shifted(self.source, off) if self.source is not None else None
        return Trajectory(self.t, self.pose + off, self.rate, self.acc, src)

    @classmethod
    def from_arrays(cls, t, pose, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                    source: str | None = None) -> "Trajectory":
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


@dataclass(frozen=True, eq=False)
class _Shifted:
    motion: object
    offset: np.ndarray

    def evaluate(self, t) -> Trajectory:
        return self.motion.evaluate(t).shift(self.offset)


# --------------------------------------------------------------------------- base class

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
        if not (isinstance(dt_s, (int, float)) and math.isfinite(dt_s) and dt_s > 0):
            raise input_error(f"expected a positive time step in s, got {dt_s!r}", key="dt_s")
        n = int(math.floor(self.duration_s / dt_s + 1e-9))
        return np.arange(n + 1) * float(dt_s)

    def trajectory(self, dt_s: float) -> Trajectory:
        """``evaluate(grid(dt_s))``."""
        return self.evaluate(self.grid(dt_s))


@dataclass(frozen=True, eq=False)
class Rest(BaseMotion):
    """The base standing still at ``offset`` ((6,), m / rad; default zero)."""

    offset: np.ndarray | None = None
    duration_s: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "offset", _readonly(_pose6(self.offset, "offset")))

    def evaluate(self, t) -> Trajectory:
        t = _times(t)
        z = np.zeros((t.size, 6))
        return Trajectory(t, z + self.offset, z, z, self)


# --------------------------------------------------------------------------- sines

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
        object.__setattr__(self, "dof", DOFS[_dof_index(self.dof)])
        for name, lo in (("amplitude", 0.0), ("period_s", None), ("phase_rad", None)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.number)) \
                    or not math.isfinite(v):
                raise input_error(f"expected a finite number, got {v!r}", key=name)
            object.__setattr__(self, name, float(v))
        if self.amplitude < 0:
            raise input_error(f"expected an amplitude >= 0, got {self.amplitude:g}",
                              key="amplitude")
        if self.period_s <= 0:
            raise input_error(f"expected a period > 0 s, got {self.period_s:g}", key="period_s")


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
        object.__setattr__(self, "offset", _readonly(_pose6(self.offset, "offset")))

    def evaluate(self, t) -> Trajectory:
        t = _times(t)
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


# --------------------------------------------------------------------------- spectrum

_SHAPE_CACHE: dict[float, float] = {}


def _jonswap_shape(x: np.ndarray, gamma: float) -> np.ndarray:
    """Unnormalised JONSWAP shape in x = omega / omega_p (PM shape times peak enhancement)."""
    x = np.asarray(x, float)
    out = np.zeros_like(x)
    pos = x > 0
    xp = x[pos]
    sigma = np.where(xp <= 1.0, 0.07, 0.09)
    r = np.exp(-((xp - 1.0) ** 2) / (2 * sigma ** 2))
    out[pos] = xp ** -5 * np.exp(-1.25 * xp ** -4) * gamma ** r
    return out


def _jonswap_shape_integral(gamma: float) -> float:
    """Integral over x in (0, inf) of the shape, by fine quadrature plus the analytic tail."""
    if gamma not in _SHAPE_CACHE:
        # below x = 0.3 the shape is < exp(-154): nothing; above x = 20 it is the
        # PM tail x^-5 (gamma^r = 1 to double precision there), integral 20^-4 / 4.
        x = np.linspace(0.3, 20.0, 400_001)
        y = _jonswap_shape(x, gamma)
        core = float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x)))
        _SHAPE_CACHE[gamma] = core + 20.0 ** -4 / 4.0
    return _SHAPE_CACHE[gamma]


def jonswap(omega, hs_m: float, tp_s: float, gamma: float = 3.3) -> np.ndarray:
    """JONSWAP wave spectrum S(omega) in m²·s/rad at angular frequencies omega (rad/s).

    ``S = C * omega^-5 * exp(-5/4 (omega_p/omega)^4) * gamma^r``,
    ``r = exp(-(omega - omega_p)² / (2 sigma² omega_p²))``, sigma = 0.07 for
    omega <= omega_p and 0.09 above, omega_p = 2 pi / Tp; C is chosen
    numerically so that the zeroth moment m0 = integral of S satisfies
    4 sqrt(m0) = Hs exactly (to quadrature accuracy, ~1e-9), for any gamma >= 1
    (gamma = 1 is Pierson-Moskowitz).
    """
    if not (hs_m > 0 and tp_s > 0 and gamma >= 1):
        raise input_error(f"need hs_m > 0, tp_s > 0, gamma >= 1; got {hs_m}, {tp_s}, {gamma}",
                          key="jonswap")
    wp = 2 * math.pi / tp_s
    x = np.asarray(omega, float) / wp
    # S(omega) d omega = (Hs²/16) * shape(x) / I dx  with dx = d omega / wp
    return (hs_m ** 2 / 16.0) * _jonswap_shape(x, gamma) / (_jonswap_shape_integral(gamma) * wp)


# --------------------------------------------------------------------------- RAOs

@dataclass(frozen=True)
class ParametricRAO:
    """A second-order response amplitude operator for one DOF.

    ``H(omega, beta) = gain * f_dof(beta) * E_dof(omega)
    * omega_n² / (omega_n² - omega² + 2 i zeta omega_n omega) * exp(i phase)``

    * omega_n = 2 pi / natural_period_s, zeta = damping_ratio (> 0);
    * E = 1 for x, y, z: ``gain`` is in m per m of wave amplitude (long waves:
      heave follows the surface, surge/sway the orbital motion);
    * E = k = omega²/g (the wave slope per m of amplitude, deep water) for rx,
      ry, rz: ``gain`` is in rad per rad of wave slope, so in long waves the
      hull follows the slope and the response falls to zero like omega²;
    * heading factor f (beta = direction of wave travel relative to the
      vessel's x axis, 0 = following seas, 90 = waves travelling to +y,
      180 = head seas): x cos beta, y sin beta, z 1, rx |sin beta|,
      ry |cos beta|, rz sin 2 beta.

    Units of the response: m/m (x, y, z) and rad/m (rx, ry, rz).
    """

    gain: float
    natural_period_s: float
    damping_ratio: float
    phase_deg: float = 0.0

    def __post_init__(self):
        for name in ("gain", "natural_period_s", "damping_ratio", "phase_deg"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.number)) \
                    or not math.isfinite(v):
                raise input_error(f"expected a finite number, got {v!r}", key=name)
            object.__setattr__(self, name, float(v))
        if self.gain < 0:
            raise input_error(f"expected a gain >= 0, got {self.gain:g}", key="gain")
        if self.natural_period_s <= 0:
            raise input_error(f"expected a period > 0 s, got {self.natural_period_s:g}",
                              key="natural_period_s")
        if self.damping_ratio <= 0:
            raise input_error(f"expected a damping ratio > 0, got {self.damping_ratio:g}",
                              key="damping_ratio")

    def response(self, dof, omega, heading_rad: float) -> np.ndarray:
        """Complex H (M,) of DOF ``dof`` at omega (rad/s, (M,)) and heading (rad)."""
        j = _dof_index(dof)
        w = np.asarray(omega, float)
        wn = 2 * math.pi / self.natural_period_s
        h2 = wn ** 2 / (wn ** 2 - w ** 2 + 2j * self.damping_ratio * wn * w)
        b = heading_rad
        f = (math.cos(b), math.sin(b), 1.0, abs(math.sin(b)), abs(math.cos(b)),
             math.sin(2 * b))[j]
        excite = np.ones_like(w) if j < 3 else w ** 2 / G
        return self.gain * f * excite * h2 * np.exp(1j * math.radians(self.phase_deg))


#: Generic RAOs of a mid-size vessel (~80 m), full scale; not any particular ship.
#: Roll lightly damped (resonance about 9 deg/m in beam seas at 10 s),
#: pitch and heave well damped, surge/sway/yaw low-pass.
DEFAULT_RAO: dict[str, ParametricRAO] = {
    "x": ParametricRAO(0.8, 12.0, 0.7, 90.0),
    "y": ParametricRAO(0.8, 12.0, 0.7, 90.0),
    "z": ParametricRAO(1.0, 8.0, 0.3, 0.0),
    "rx": ParametricRAO(0.8, 10.0, 0.1, -90.0),
    "ry": ParametricRAO(0.5, 7.0, 0.3, -90.0),
    "rz": ParametricRAO(0.2, 10.0, 0.5, 0.0),
}


@dataclass(frozen=True, eq=False)
class RAOTable:
    """Tabulated RAOs (one heading), linearly interpolated in frequency.

    ``omega``: (K,) rad/s increasing; ``amp``: (6, K) m/m or rad/m;
    ``phase``: (6, K) rad, unwrapped along frequency.  DOFs absent from the
    table have zero amplitude.  Outside the table's frequency range the
    response is zero.  The sea state's heading is *not* applied: the table is
    the vessel's response at that heading.
    """

    omega: np.ndarray
    amp: np.ndarray
    phase: np.ndarray
    source: str | None = None

    def response(self, omega, heading_rad: float = 0.0) -> np.ndarray:
        """Complex H (6, M) at omega (rad/s, (M,))."""
        w = np.asarray(omega, float)
        out = np.zeros((6, w.size), complex)
        inside = (w >= self.omega[0]) & (w <= self.omega[-1])
        for j in range(6):
            a = np.interp(w[inside], self.omega, self.amp[j])
            p = np.interp(w[inside], self.omega, self.phase[j])
            out[j, inside] = a * np.exp(1j * p)
        return out


_RAO_AMP = re.compile(r"^(x|y|z|rx|ry|rz)_amp_(m|mm|cm|deg|rad)_m$")
_RAO_PHASE = re.compile(r"^(x|y|z|rx|ry|rz)_phase_(deg|rad)$")


def load_rao_csv(path: str | os.PathLike) -> RAOTable:
    """Load an RAO table from CSV.

    Columns: ``period_s`` or ``freq_hz`` (one of them, strictly monotonic),
    then for any DOFs ``<dof>_amp_<unit>_m`` (response per m of wave
    amplitude: ``m_m``/``mm_m`` for x, y, z; ``deg_m``/``rad_m`` for rx, ry,
    rz; >= 0) together with ``<dof>_phase_deg`` (or ``_rad``), e.g.
    ``period_s,z_amp_m_m,z_phase_deg,rx_amp_deg_m,rx_phase_deg``.
    Errors name the file, line and column.
    """
    tab = files.read_numeric_csv(path)
    p = tab.path
    hline = int(tab.lines[0]) - 1 if tab.lines.size else None
    xcols = [c for c in ("period_s", "freq_hz") if tab.has(c)]
    if len(xcols) != 1:
        raise input_error("expected exactly one of the columns 'period_s' or 'freq_hz', found "
                          + (" and ".join(f"'{c}'" for c in xcols) or "neither"), p, hline)
    xname = xcols[0]
    x = tab.column(xname)
    for k, v in enumerate(x):
        if v <= 0:
            raise input_error(f"column '{xname}': {v:g} is not > 0", p, int(tab.lines[k]))
    omega = 2 * math.pi / x if xname == "period_s" else 2 * math.pi * x
    d = np.diff(omega)
    if omega.size > 1 and not (np.all(d > 0) or np.all(d < 0)):
        k = int(np.nonzero(np.sign(d) != np.sign(d[0]))[0][0]) + 1 if np.any(d != 0) else 1
        if np.any(d == 0):
            k = int(np.nonzero(d == 0)[0][0]) + 1
        raise input_error(f"column '{xname}': values must be strictly increasing or strictly "
                          f"decreasing ({x[k]:g} after {x[k-1]:g})", p, int(tab.lines[k]))
    if omega.size < 2:
        raise input_error("an RAO table needs at least two frequencies", p)
    amp = np.zeros((6, omega.size))
    phase = np.zeros((6, omega.size))
    have_amp, have_phase = {}, {}
    for j, name in enumerate(tab.columns):
        if name == xname:
            continue
        m, mp = _RAO_AMP.match(name), _RAO_PHASE.match(name)
        if m:
            dof, unit = m.group(1), m.group(2)
            kind = files.POSE_KIND[dof]
            if files.UNIT_KIND[unit] != kind:
                good = "m_m or mm_m" if kind == "length" else "deg_m or rad_m"
                raise input_error(f"column '{name}': unit '{unit}/m' is not a {kind} per m of "
                                  f"wave (expected {dof}_amp_{good})", p, hline)
            col = tab.data[:, j]
            neg = np.nonzero(col < 0)[0]
            if neg.size:
                raise input_error(f"column '{name}': amplitude {col[neg[0]]:g} is negative",
                                  p, int(tab.lines[neg[0]]))
            have_amp[dof] = name
            amp[DOF_INDEX[dof]] = col * files.UNIT_FACTORS[unit]
        elif mp:
            dof = mp.group(1)
            have_phase[dof] = name
            phase[DOF_INDEX[dof]] = tab.data[:, j] * files.UNIT_FACTORS[mp.group(2)]
        else:
            raise input_error(f"unexpected column '{name}'; expected '{xname}', "
                              f"'<dof>_amp_<unit>_m' (e.g. z_amp_m_m, rx_amp_deg_m) and "
                              f"'<dof>_phase_deg' with dof in {', '.join(DOFS)}", p, hline)
    for dof in DOFS:
        if (dof in have_amp) != (dof in have_phase):
            missing = f"'{dof}_phase_deg'" if dof in have_amp else f"'{dof}_amp_..._m'"
            present = have_amp.get(dof) or have_phase.get(dof)
            raise input_error(f"column '{present}' needs its partner column {missing}", p, hline)
    if not have_amp:
        raise input_error("no RAO columns; expected e.g. 'z_amp_m_m,z_phase_deg'", p, hline)
    order = np.argsort(omega)
    phase = np.unwrap(phase[:, order], axis=1)
    return RAOTable(_readonly(omega[order]), _readonly(amp[:, order]), _readonly(phase), p)


def _rao_matrix(rao, omega: np.ndarray, heading_rad: float) -> np.ndarray:
    """Complex (6, M) response of a table or a mapping dof -> ParametricRAO."""
    if isinstance(rao, RAOTable):
        return rao.response(omega, heading_rad)
    table = dict(DEFAULT_RAO)
    if rao is not None:
        if not isinstance(rao, Mapping):
            raise input_error("expected an RAOTable or a mapping of DOF -> ParametricRAO",
                              key="rao")
        for k, v in rao.items():
            if not isinstance(v, ParametricRAO):
                raise input_error(f"expected a ParametricRAO, got {type(v).__name__}",
                                  key=f"rao[{k!r}]")
            table[DOFS[_dof_index(k, f"rao[{k!r}]")]] = v
    return np.stack([table[d].response(d, omega, heading_rad) for d in DOFS])


# --------------------------------------------------------------------------- Froude

@dataclass(frozen=True)
class FroudeScale:
    """Factors that take full-scale quantities to a 1:lam model (multiply by them).

    Froude similarity keeps g: lengths x 1/lam, times x 1/sqrt(lam),
    frequencies x sqrt(lam), angles x 1, linear speeds x 1/sqrt(lam), linear
    accelerations x 1, angular rates x sqrt(lam), angular accelerations x lam.
    """

    lam: float
    length: float
    time: float
    frequency: float
    angle: float = 1.0

    @property
    def pose(self) -> np.ndarray:
        """(6,) factors on a pose (length, length, length, 1, 1, 1)."""
        return np.where(_LINEAR, self.length, self.angle)


def froude_scale(lam: float) -> FroudeScale:
    """Froude factors for a 1:lam model (lam > 0; lam = 1 is full scale)."""
    if isinstance(lam, bool) or not isinstance(lam, (int, float, np.number)) \
            or not math.isfinite(lam) or lam <= 0:
        raise input_error(f"expected a scale 1:lam with lam > 0, got {lam!r}", key="scale")
    lam = float(lam)
    return FroudeScale(lam, 1.0 / lam, 1.0 / math.sqrt(lam), math.sqrt(lam))


def _froude_apply(fs: FroudeScale, t: np.ndarray, full_eval) -> tuple:
    """Model-scale pose, rate, acc at model times t from full-scale ``full_eval(t_full)``.

    q_m(t) = P q_f(t / T) with T = fs.time, so q_m' = P q_f' / T, q_m'' = P q_f'' / T².
    """
    pose, rate, acc = full_eval(t / fs.time)
    P = fs.pose
    return pose * P, rate * (P / fs.time), acc * (P / fs.time ** 2)


@dataclass(frozen=True, eq=False)
class FroudeScaled(BaseMotion):
    """Any full-scale motion shown at model scale 1:lam (see :class:`FroudeScale`)."""

    motion: BaseMotion
    lam: float
    duration_s: float | None = None

    def evaluate(self, t) -> Trajectory:
        t = _times(t)
        fs = froude_scale(self.lam)

        def full(tf):
            tr = self.motion.evaluate(tf)
            return tr.pose, tr.rate, tr.acc
        return Trajectory(t, *_froude_apply(fs, t, full), self)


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
        t = _times(t)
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


# --------------------------------------------------------------------------- sea state

_BAND = (0.4, 5.0)   # discretised band, in units of omega_p


@dataclass(frozen=True, eq=False)
class SeaState(BaseMotion):
    """Irregular-sea base motion: JONSWAP spectrum x RAOs, seeded, optionally Froude-scaled.

    Args (full-scale values):
        hs_m: significant wave height (m, > 0).
        tp_s: peak period (s, > 0).
        gamma: JONSWAP peak enhancement (>= 1; 1 = Pierson-Moskowitz).
        heading_deg: direction of wave travel relative to the vessel's x axis
            (0 following, 90 beam seas travelling to +y, 180 head seas).
        rao: None (the generic :data:`DEFAULT_RAO`), a mapping dof ->
            :class:`ParametricRAO` overriding some DOFs, or an :class:`RAOTable`.
        seed: seed of ``numpy.random.default_rng``.
        scale: Froude scale 1:lam of the output (1 = full scale).
        n_components: number M of wave components.
        offset: (6,) mean pose (m, rad), added at model scale.
        duration_s: horizon used by :meth:`grid` (model-scale s).

    Discretisation: the band 0.4..5 omega_p (it holds all but ~0.2% of the
    energy) is cut into M equal bins of width dw; component k sits at a
    uniformly random point of its bin (seeded jitter, which keeps the record
    from repeating every 2 pi / dw) with amplitude a_k = sqrt(2 S(omega_k) dw)
    and a uniformly random phase phi_k.  Draw order: M jitters, then M
    phases.  Wave elevation eta(t) = sum_k a_k cos(omega_k t + phi_k); DOF j
    responds with q_j(t) = offset_j + sum_k a_k |H_j| cos(omega_k t + phi_k +
    arg H_j) (zero forward speed: omega is also the encounter frequency).
    """

    hs_m: float
    tp_s: float
    gamma: float = 3.3
    heading_deg: float = 150.0
    rao: object = None
    seed: int = 0
    scale: float = 1.0
    n_components: int = 200
    offset: np.ndarray | None = None
    duration_s: float | None = None
    omega: np.ndarray = field(init=False, repr=False)       # (M,) rad/s, full scale
    amplitude: np.ndarray = field(init=False, repr=False)   # (M,) m, full scale
    phase: np.ndarray = field(init=False, repr=False)       # (M,) rad
    response: np.ndarray = field(init=False, repr=False)    # (6, M) complex a_k H_j

    def __post_init__(self):
        for name, ok, what in (("hs_m", lambda v: v > 0, "> 0 m"),
                               ("tp_s", lambda v: v > 0, "> 0 s"),
                               ("gamma", lambda v: v >= 1, ">= 1"),
                               ("heading_deg", lambda v: True, "finite")):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.number)) \
                    or not math.isfinite(v) or not ok(v):
                raise input_error(f"expected a number {what}, got {v!r}", key=name)
        if not isinstance(self.n_components, (int, np.integer)) or self.n_components < 1:
            raise input_error(f"expected an integer >= 1, got {self.n_components!r}",
                              key="n_components")
        fs = froude_scale(self.scale)
        object.__setattr__(self, "offset", _readonly(_pose6(self.offset, "offset")))
        rng = np.random.default_rng(self.seed)
        m = int(self.n_components)
        wp = 2 * math.pi / self.tp_s
        lo, hi = _BAND[0] * wp, _BAND[1] * wp
        dw = (hi - lo) / m
        w = lo + (np.arange(m) + rng.uniform(size=m)) * dw
        phi = rng.uniform(0.0, 2 * math.pi, size=m)
        a = np.sqrt(2.0 * jonswap(w, self.hs_m, self.tp_s, self.gamma) * dw)
        H = _rao_matrix(self.rao, w, math.radians(self.heading_deg))
        if isinstance(self.rao, RAOTable):
            s = jonswap(w, self.hs_m, self.tp_s, self.gamma)
            outside = (w < self.rao.omega[0]) | (w > self.rao.omega[-1])
            frac = float(s[outside].sum() / s.sum())
            if frac > 0.05:
                warnings.warn(f"{self.rao.source}: {100 * frac:.0f}% of the wave energy lies "
                              f"outside the RAO table's frequency range, where the response "
                              f"is taken as zero", stacklevel=2)
        object.__setattr__(self, "omega", _readonly(w))
        object.__setattr__(self, "amplitude", _readonly(a))
        object.__setattr__(self, "phase", _readonly(phi))
        resp = a * H * np.exp(1j * phi)
        resp.setflags(write=False)
        object.__setattr__(self, "response", resp)
        object.__setattr__(self, "_fs", fs)

    def _full(self, tf: np.ndarray):
        """Full-scale pose, rate, acc (N, 6) at full-scale times tf (N,), without offset."""
        pose = np.empty((tf.size, 6))
        rate = np.empty((tf.size, 6))
        acc = np.empty((tf.size, 6))
        C = self.response.T                              # (M, 6) complex
        w = self.omega
        for s in range(0, tf.size, 4096):                # bounded memory: N x M blocks
            E = np.exp(1j * np.outer(tf[s:s + 4096], w))
            pose[s:s + 4096] = (E @ C).real
            rate[s:s + 4096] = (E @ (1j * w[:, None] * C)).real
            acc[s:s + 4096] = (E @ (-(w ** 2)[:, None] * C)).real
        return pose, rate, acc

    def evaluate(self, t) -> Trajectory:
        """Pose, rate, acc at model-scale times t (s, (N,))."""
        t = _times(t)
        pose, rate, acc = _froude_apply(self._fs, t, self._full)
        return Trajectory(t, pose + self.offset, rate, acc, self)

    def elevation(self, t) -> np.ndarray:
        """Wave elevation (N,) in m at the vessel's origin, at model scale and model times."""
        t = _times(t)
        tf = t / self._fs.time
        return self._fs.length * (np.cos(np.outer(tf, self.omega) + self.phase)
                                  @ self.amplitude)


# --------------------------------------------------------------------------- smoothing spline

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


def _chol_banded(ab: list[list[float]]) -> np.ndarray:
    """Cholesky of a symmetric positive definite band matrix.

    ``ab[d][j] = A[j, j + d]`` (d = 0..p).  Returns L as (n, p + 1) with
    ``L[i, d] = L(i, i - d)``.  Plain loops: n * p² flops with p = 5.
    """
    p = len(ab) - 1
    n = len(ab[0])
    L = [[0.0] * (p + 1) for _ in range(n)]
    for i in range(n):
        Li = L[i]
        for d in range(min(p, i), 0, -1):
            j = i - d
            Lj = L[j]
            s = ab[d][j]
            for k in range(max(0, i - p), j):
                s -= Li[i - k] * Lj[j - k]
            Li[d] = s / Lj[0]
        s = ab[0][i] - sum(Li[d] * Li[d] for d in range(1, min(p, i) + 1))
        if not s > 0:
            raise np.linalg.LinAlgError("band matrix is not positive definite")
        Li[0] = math.sqrt(s)
    return np.array(L)


def _solve_chol_banded(L: np.ndarray, b: np.ndarray) -> np.ndarray:
    n, p1 = L.shape
    p = p1 - 1
    y = np.array(b, float)
    for i in range(n):                                  # L y = b
        lo = max(0, i - p)
        if i > lo:
            y[i] -= L[i, i - lo:0:-1] @ y[lo:i]
        y[i] /= L[i, 0]
    for i in range(n - 1, -1, -1):                      # L^T x = y
        hi = min(n, i + p + 1)
        if hi > i + 1:
            # L^T[i, k] = L(k, i) = L[k, k - i]
            y[i] -= L[np.arange(i + 1, hi), np.arange(1, hi - i)] @ y[i + 1:hi]
        y[i] /= L[i, 0]
    return y


@dataclass(frozen=True, eq=False)
class _BSpline:
    """Uniform quintic B-spline: knots every h from t0, ``nint`` intervals, coef (n, 6)."""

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
    def fit(cls, x: np.ndarray, y: np.ndarray, h: float, ridge: float = 1e-10) -> "_BSpline":
        """Least squares on uniform knots, plus a tiny third-difference penalty.

        The knots span exactly [x[0], x[-1]] with the largest spacing <= h.
        The penalty (``ridge`` x mean diagonal of B^T B) changes a well-posed
        fit by ~1e-5 of the data scale at most (at the ends); it matters where
        knot intervals hold no samples (gaps, or a log sampled slower than the
        knots), where it bridges with the smoothest curve.
        """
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
        L = _chol_banded(ab.tolist())
        coef = _solve_chol_banded(L, rhs)
        coef.setflags(write=False)
        return cls(t0, h, nint, coef)


# --------------------------------------------------------------------------- recorded logs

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
    spline: _BSpline = field(init=False, repr=False)

    def __post_init__(self):
        src = self.source
        t = np.atleast_1d(np.asarray(self.t_log, float))
        q = np.asarray(self.pose_log, float)
        if t.ndim != 1 or t.size < MIN_LOG_SAMPLES:
            raise input_error(f"too short to differentiate: a log needs at least "
                              f"{MIN_LOG_SAMPLES} samples for its rates and accelerations, "
                              f"got {t.size}", src, key="t_s")
        if q.shape != (t.size, 6):
            raise input_error(f"pose shape {q.shape}, expected ({t.size}, 6)", src, key="pose")
        if not np.all(np.isfinite(t)):
            k = int(np.nonzero(~np.isfinite(t))[0][0])
            raise input_error(f"time of sample {k} is {t[k]} (NaN or inf)", src, key="t_s")
        bad = ~np.isfinite(q)
        if np.any(bad):
            k, j = map(int, np.argwhere(bad)[0])
            raise input_error(f"{DOFS[j]} of sample {k} (t = {t[k]:g} s) is {q[k, j]}; "
                              f"a log must be NaN/inf-free (fill or cut the gap)", src,
                              key=files.POSE_COLUMNS[j])
        dt = np.diff(t)
        if np.any(dt <= 0):
            k = int(np.nonzero(dt <= 0)[0][0]) + 1
            raise input_error(f"time {t[k]:g} s does not increase (previous {t[k-1]:g} s); "
                              f"times must be strictly increasing", src, key="t_s")
        fc = self.cutoff_hz
        if isinstance(fc, bool) or not isinstance(fc, (int, float, np.number)) \
                or not math.isfinite(fc) or fc <= 0:
            raise input_error(f"expected a cut-off frequency > 0 Hz, got {fc!r}", src,
                              key="cutoff_hz")
        q = q.copy()
        q[:, 3:] = np.unwrap(q[:, 3:], axis=0)
        t0 = float(t[0]) if self.t0_s is None else float(self.t0_s)
        object.__setattr__(self, "t_log", _readonly(t))
        object.__setattr__(self, "pose_log", _readonly(q))
        object.__setattr__(self, "cutoff_hz", float(fc))
        object.__setattr__(self, "t0_s", t0)
        # fit on times relative to the first sample (conditioning of the basis)
        try:
            spl = _BSpline.fit(t - t[0], q, 1.0 / (2.0 * float(fc)))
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
        t = _times(t)
        lo, hi = self.span
        tol = 1e-9 * max(1.0, hi - lo)
        if t[0] < lo - tol or t[-1] > hi + tol:
            raise input_error(f"requested times {t[0]:g}..{t[-1]:g} s are outside the log's "
                              f"span {lo:g}..{hi:g} s", self.source)
        x = np.clip(t + self.t0_s - self.t_log[0], 0.0, self.t_log[-1] - self.t_log[0])
        return Trajectory(t, self.spline(x), self.spline(x, 1), self.spline(x, 2), self)


def load_base_csv(path: str | os.PathLike, cutoff_hz: float = DEFAULT_CUTOFF_HZ,
                  time_offset_s: float = 0.0) -> RecordedMotion:
    """Read a base-motion log ``t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg`` (DESIGN.md §7).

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
    off = float(time_offset_s)
    if not (math.isfinite(off) and 0 <= off < t[-1] - t[0]):
        raise input_error(f"time_offset_s = {off:g} s is not inside the log "
                          f"(span {t[0]:g}..{t[-1]:g} s)", tab.path, key="time_offset_s")
    return RecordedMotion(t, pose, cutoff_hz=cutoff_hz, source=tab.path,
                          t0_s=float(t[0]) + off)


# --------------------------------------------------------------------------- problem files

#: Keys of the problem file's ``[base]`` table: name -> unit, default, kinds, meaning.
BASE_KEYS: dict[str, dict] = {
    "kind": dict(unit="", default="rest", kinds="all",
                 meaning='"rest" | "sines" | "sea_state" | "csv"'),
    "duration_s": dict(unit="s", default=f"{DEFAULT_DURATION_S:g} (csv: to the log's end)",
                       kinds="all", meaning="planning horizon, from t = 0"),
    "ramp_s": dict(unit="s", default="0 (no ramp)", kinds="sines, sea_state",
                   meaning="fade the motion in from its offset (at rest) over this time"),
    "offset_mm_deg": dict(unit="mm, deg", default="[0, 0, 0, 0, 0, 0]",
                          kinds="rest, sines, sea_state",
                          meaning="mean base pose x, y, z (mm), rx, ry, rz (deg)"),
    "sines": dict(unit="", default="[]", kinds="sines",
                  meaning="array of tables [[base.sines]], one sine each"),
    "sines.dof": dict(unit="", default="(required)", kinds="sines",
                      meaning="x, y, z, rx, ry or rz"),
    "sines.amplitude_mm": dict(unit="mm", default="(required for x, y, z)", kinds="sines",
                               meaning="amplitude of a translation (or amplitude_m in m)"),
    "sines.amplitude_deg": dict(unit="deg", default="(required for rx, ry, rz)",
                                kinds="sines",
                                meaning="amplitude of a rotation (or amplitude_rad in rad)"),
    "sines.period_s": dict(unit="s", default="(required)", kinds="sines", meaning="period > 0"),
    "sines.phase_deg": dict(unit="deg", default="0", kinds="sines",
                            meaning="phase: q = A sin(2 pi t / T + phase)"),
    "hs_m": dict(unit="m", default="(required)", kinds="sea_state",
                 meaning="significant wave height (full scale)"),
    "tp_s": dict(unit="s", default="(required)", kinds="sea_state",
                 meaning="spectral peak period (full scale)"),
    "gamma": dict(unit="", default="3.3", kinds="sea_state",
                  meaning="JONSWAP peak enhancement, >= 1 (1 = Pierson-Moskowitz)"),
    "heading_deg": dict(unit="deg", default="150", kinds="sea_state",
                        meaning="direction of wave travel relative to the vessel's x axis "
                                "(0 following, 90 beam, 180 head seas)"),
    "seed": dict(unit="", default="0", kinds="sea_state",
                 meaning="seed of the random phases and frequency jitter"),
    "scale": dict(unit="", default="1", kinds="sea_state",
                  meaning="Froude scale 1:lambda (lengths / lambda, times / sqrt(lambda))"),
    "n_components": dict(unit="", default="200", kinds="sea_state",
                         meaning="number of wave components"),
    "rao": dict(unit="", default='"default"', kinds="sea_state",
                meaning='"default" (generic parametric RAOs) or per-DOF override tables '
                        '[base.rao.<dof>]'),
    "rao.<dof>.gain": dict(unit="m/m (x, y, z); rad per rad of wave slope (rx, ry, rz)",
                           default="see DEFAULT_RAO", kinds="sea_state",
                           meaning="low-frequency gain of the parametric RAO"),
    "rao.<dof>.natural_period_s": dict(unit="s", default="see DEFAULT_RAO", kinds="sea_state",
                                       meaning="natural period of the 2nd-order response"),
    "rao.<dof>.damping": dict(unit="", default="see DEFAULT_RAO", kinds="sea_state",
                              meaning="damping ratio zeta > 0"),
    "rao.<dof>.phase_deg": dict(unit="deg", default="see DEFAULT_RAO", kinds="sea_state",
                                meaning="extra phase of the response"),
    "rao_file": dict(unit="", default="(none)", kinds="sea_state",
                     meaning="RAO table CSV (period_s or freq_hz, <dof>_amp_<unit>_m, "
                             "<dof>_phase_deg), relative to the problem file"),
    "file": dict(unit="", default="(required)", kinds="csv",
                 meaning="base log CSV t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg, relative to "
                         "the problem file"),
    "time_offset_s": dict(unit="s", default="0", kinds="csv",
                          meaning="skip this much of the log: t = 0 is the log's first time "
                                  "plus this"),
    "cutoff_hz": dict(unit="Hz", default=f"{DEFAULT_CUTOFF_HZ:g}", kinds="csv",
                      meaning="smoothing cut-off for rates and accelerations"),
}

_KIND_KEYS = {
    "rest": {"kind", "duration_s", "offset_mm_deg"},
    "sines": {"kind", "duration_s", "offset_mm_deg", "sines", "ramp_s"},
    "sea_state": {"kind", "duration_s", "offset_mm_deg", "hs_m", "tp_s", "gamma",
                  "heading_deg", "seed", "scale", "n_components", "rao", "rao_file",
                  "ramp_s"},
    "csv": {"kind", "duration_s", "file", "time_offset_s", "cutoff_hz"},
}
_ALL_KEYS = [k for k in BASE_KEYS if "." not in k]
_RAO_KEYS = ("gain", "natural_period_s", "damping", "phase_deg")


def _offset(table, src, section) -> np.ndarray:
    v = files.get_numbers(table, "offset_mm_deg", None, src, section, length=6)
    if v is None:
        return np.zeros(6)
    return np.where(_LINEAR, v * 1e-3, np.radians(v))


def _sines_from_config(entries, src, section) -> list[SineComponent]:
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise input_error(f"expected an array of tables [[{section}.sines]]", src,
                          key=f"[{section}] sines")
    if not entries:
        what = "kind 'path' with sines" if section == "reference" else "kind 'sines'"
        raise input_error(f"{what} needs at least one [[{section}.sines]] entry", src,
                          key=f"[{section}] sines")
    out = []
    for n, e in enumerate(entries, start=1):
        sec = f"{section}.sines #{n}"
        files.reject_unknown(e, ["dof", "amplitude_mm", "amplitude_m", "amplitude_deg",
                                 "amplitude_rad", "period_s", "phase_deg"], src, sec)
        if "dof" not in e:
            raise input_error("missing key 'dof' (x, y, z, rx, ry or rz)", src, key=f"[{sec}]")
        dof = files.get_string(e, "dof", None, src, sec, choices=DOFS)
        lin = files.POSE_KIND[dof] == "length"
        good = ("amplitude_mm", "amplitude_m") if lin else ("amplitude_deg", "amplitude_rad")
        wrong = ("amplitude_deg", "amplitude_rad") if lin else ("amplitude_mm", "amplitude_m")
        for w in wrong:
            if w in e:
                raise input_error(f"dof '{dof}' is a {'translation' if lin else 'rotation'}: "
                                  f"give {good[0]} (or {good[1]}), not {w}", src,
                                  key=f"[{sec}] {w}")
        given = [g for g in good if g in e]
        if len(given) != 1:
            raise input_error(f"give exactly one of {good[0]} or {good[1]}", src,
                              key=f"[{sec}]")
        amp = files.get_number(e, given[0], None, src, sec, nonnegative=True)
        amp *= {"amplitude_mm": 1e-3, "amplitude_m": 1.0, "amplitude_deg": math.pi / 180,
                "amplitude_rad": 1.0}[given[0]]
        if "period_s" not in e:
            raise input_error("missing key 'period_s'", src, key=f"[{sec}]")
        period = files.get_number(e, "period_s", None, src, sec, positive=True)
        phase = math.radians(files.get_number(e, "phase_deg", 0.0, src, sec))
        out.append(SineComponent(dof, amp, period, phase))
    return out


def _rao_from_config(table, src, section, base_dir):
    has_rao, has_file = "rao" in table, "rao_file" in table
    if has_file:
        if has_rao:
            raise input_error("give either rao (parametric) or rao_file (a table), not both",
                              src, key=f"[{section}] rao_file")
        name = files.get_string(table, "rao_file", None, src, section)
        path = os.path.join(base_dir, name)
        return load_rao_csv(path)
    if not has_rao:
        return None
    r = table["rao"]
    if isinstance(r, str):
        if r != "default":
            raise input_error(f"'{r}' is not 'default' (use rao_file for a table)", src,
                              key=f"[{section}] rao")
        return None
    if not isinstance(r, dict):
        raise input_error('expected "default" or tables [base.rao.<dof>]', src,
                          key=f"[{section}] rao")
    over = {}
    for dof, t in r.items():
        sec = f"{section}.rao.{dof}"
        if dof not in DOF_INDEX:
            raise input_error(f"'{dof}' is not a DOF (x, y, z, rx, ry, rz)", src,
                              key=f"[{section}.rao] {dof}")
        if not isinstance(t, dict):
            raise input_error(f"expected a table [{sec}] with keys {', '.join(_RAO_KEYS)}",
                              src, key=f"[{section}.rao] {dof}")
        files.reject_unknown(t, _RAO_KEYS, src, sec)
        d = DEFAULT_RAO[dof]
        over[dof] = ParametricRAO(
            files.get_number(t, "gain", d.gain, src, sec, nonnegative=True),
            files.get_number(t, "natural_period_s", d.natural_period_s, src, sec,
                             positive=True),
            files.get_number(t, "damping", d.damping_ratio, src, sec, positive=True),
            files.get_number(t, "phase_deg", d.phase_deg, src, sec))
    return over


def base_from_config(table: Mapping, source_path, section: str = "base") -> BaseMotion:
    """Build the base motion of a problem file's ``[base]`` table.

    ``source_path`` is the problem file (for messages and for resolving
    ``file``/``rao_file``).  Keys: :data:`BASE_KEYS`.  Keys that do not belong
    to the chosen kind, unknown keys, wrong units and impossible values raise
    :class:`StewartInputError` naming the file and key.  The result has
    ``duration_s`` set.
    """
    src = None if source_path is None else str(source_path)
    base_dir = os.path.dirname(os.path.abspath(src)) if src else os.getcwd()
    if table is None:
        table = {}
    if not isinstance(table, Mapping):
        raise input_error("expected a table", src, key=f"[{section}]")
    files.reject_unknown(table, _ALL_KEYS, src, section)
    kind = files.get_string(table, "kind", "rest", src, section, choices=tuple(_KIND_KEYS))
    for k in table:
        if k not in _KIND_KEYS[kind]:
            users = [n for n, ks in _KIND_KEYS.items() if k in ks]
            raise input_error(f"key is not used by kind '{kind}' (it belongs to "
                              f"{' / '.join(users)})", src, key=f"[{section}] {k}")
    duration = files.get_number(table, "duration_s", None, src, section, positive=True)

    if kind == "csv":
        if "file" not in table:
            raise input_error("kind 'csv' needs key 'file' (the base log)", src,
                              key=f"[{section}] file")
        name = files.get_string(table, "file", None, src, section)
        off = files.get_number(table, "time_offset_s", 0.0, src, section, nonnegative=True)
        fc = files.get_number(table, "cutoff_hz", DEFAULT_CUTOFF_HZ, src, section,
                              positive=True)
        path = os.path.join(base_dir, name)
        rec = load_base_csv(path, cutoff_hz=fc, time_offset_s=off)
        lo, hi = rec.span
        if duration is None:
            duration = hi
        elif duration > hi * (1 + 1e-9):
            raise input_error(f"duration_s = {duration:g} s is longer than the log "
                              f"{rec.source} provides after time_offset_s = {off:g} s "
                              f"({hi:g} s; log span {rec.t_log[0]:g}..{rec.t_log[-1]:g} s)",
                              src, key=f"[{section}] duration_s")
        return rec._with_duration(float(duration))

    if duration is None:
        duration = DEFAULT_DURATION_S
    offset = _offset(table, src, section)
    if kind == "rest":
        return Rest(offset, duration)
    ramp = files.get_number(table, "ramp_s", 0.0, src, section, nonnegative=True)

    def ramped(m):
        return RampedIn(m, ramp, offset, duration) if ramp > 0 else m
    if kind == "sines":
        comps = _sines_from_config(table.get("sines", []), src, section)
        return ramped(Sines(tuple(comps), offset, duration))
    # sea_state
    for req in ("hs_m", "tp_s"):
        if req not in table:
            raise input_error(f"kind 'sea_state' needs key '{req}'", src,
                              key=f"[{section}] {req}")
    hs = files.get_number(table, "hs_m", None, src, section, positive=True)
    tp = files.get_number(table, "tp_s", None, src, section, positive=True)
    gamma = files.get_number(table, "gamma", 3.3, src, section)
    if gamma < 1:
        raise input_error(f"expected gamma >= 1, got {gamma:g}", src, key=f"[{section}] gamma")
    heading = files.get_number(table, "heading_deg", 150.0, src, section)
    seed = files.get_number(table, "seed", 0, src, section, integer=True, nonnegative=True)
    scale = files.get_number(table, "scale", 1.0, src, section, positive=True)
    ncomp = files.get_number(table, "n_components", 200, src, section, integer=True,
                             positive=True)
    rao = _rao_from_config(table, src, section, base_dir)
    return ramped(SeaState(hs, tp, gamma, heading, rao, seed, scale, ncomp, offset, duration))

"""The smoother's containers: knot states in, setpoints out (SI; docs/design.md §5).

:class:`KnotStates` holds the plan's leg states at its knots, :class:`Setpoints` the
sampled actuator profile at the controller rate, with its phases (:data:`PHASES`) and
decimation to a lower rate.  :func:`check_rate` validates a controller rate and
:func:`mean_jerk` is the jerk both the smoother and the decimation report.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import input_error
from ..files import knot_period, series6

__all__ = ["KnotStates", "Setpoints", "PHASES", "PHASE_HOMING", "PHASE_COMPENSATION",
           "PHASE_PARKING", "check_rate", "mean_jerk"]

#: phase labels of the samples (``Setpoints.phase`` holds the index into this tuple)
PHASES = ("homing", "compensation", "parking")
PHASE_HOMING, PHASE_COMPENSATION, PHASE_PARKING = 0, 1, 2


@dataclass(frozen=True)
class KnotStates:
    """Leg states at the plan's knots (SI).

    ``t`` (K,) knot times, s, uniformly spaced (the knot period ``dt``), K >= 2;
    ``length`` (K, 6) leg lengths, m; ``velocity`` (K, 6) m/s; ``acceleration`` (K, 6)
    m/s².  The planner computes these exactly from the AD Jacobians.
    """

    t: np.ndarray
    length: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    def __post_init__(self):
        t = np.asarray(self.t, dtype=float)
        knot_period(t, "knots.t")
        object.__setattr__(self, "t", t)
        for name in ("length", "velocity", "acceleration"):
            a = series6(getattr(self, name), t.size, f"knots.{name}", row_name="knot")
            object.__setattr__(self, name, a)
        if np.any(self.length <= 0):
            raise input_error("leg lengths must be positive", key="knots.length")

    @property
    def dt(self) -> float:
        """Knot period, s."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @classmethod
    def from_leg_states(cls, t, legs) -> "KnotStates":
        """From a :class:`~stewart_plan.kinematics.LegStates` with velocity and acceleration."""
        if legs.velocity is None or legs.acceleration is None:
            raise input_error("leg states need velocity and acceleration (give the pose "
                              "rates to Kinematics.inverse)", key="legs")
        return cls(t, legs.length, legs.velocity, legs.acceleration)


@dataclass(frozen=True)
class Setpoints:
    """Actuator setpoints at the controller rate (SI).

    ``t`` (M,) s, uniformly spaced at ``rate_hz``; problem time (compensation starts at
    the first knot time, homing has earlier, usually negative, times).  ``stroke`` (M, 6)
    ``D = l - l_min`` in m; ``velocity`` m/s; ``acceleration`` m/s²; ``jerk`` m/s³ (mean
    jerk over the control period following the sample).  ``phase`` (M,) int8 index into
    :data:`PHASES`.  ``knot_t`` (K,) knot times; ``knot_error`` (K,) max over legs of
    |l(t_k) - l_k| in m; ``lateness`` (K,) s by which ruckig would have reached knot k
    after its time (0 when on time).  ``ruckig_cycles`` number of ruckig ``calculate``
    calls, ``ruckig_time_s`` time spent in them.  ``summary`` is a JSON-ready dict.
    """

    t: np.ndarray
    stroke: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray
    rate_hz: float
    phase: np.ndarray
    knot_t: np.ndarray
    knot_error: np.ndarray
    lateness: np.ndarray
    min_length: float
    ruckig_cycles: int = 0
    ruckig_time_s: float = 0.0
    summary: dict = field(default_factory=dict)

    @property
    def length(self) -> np.ndarray:
        """(M, 6) leg lengths, m."""
        return self.stroke + self.min_length

    @property
    def n_samples(self) -> int:
        return int(self.t.size)

    def phase_slice(self, name: str) -> slice:
        """Index range of one phase (``'homing'``, ``'compensation'``, ``'parking'``)."""
        idx = np.nonzero(self.phase == PHASES.index(name))[0]
        return slice(0, 0) if idx.size == 0 else slice(int(idx[0]), int(idx[-1]) + 1)

    def decimated(self, rate_hz: float) -> "Setpoints":
        """The same profile sampled at a lower rate that divides the controller rate.

        Keeps every ``f``-th sample counted from the first knot time (so ``t = t_0``
        stays a sample); speeds and accelerations are the exact profile values there, and
        the jerk is recomputed as the mean over the new period.  When the motion starts
        or ends at rest (homing / parking) the rest state is held to the next coarse tick
        so the coarse profile still starts and ends at rest; otherwise samples beyond the
        last coarse tick are dropped.
        """
        rate_hz = check_rate(rate_hz, "rate_hz")
        f = self.rate_hz / rate_hz
        if abs(f - round(f)) > 1e-9 * max(1.0, f) or round(f) < 1:
            raise input_error(f"{rate_hz:g} Hz does not divide the controller rate "
                              f"{self.rate_hz:g} Hz (expected rate_hz = "
                              f"{self.rate_hz:g}/n for a whole n, or smooth again at the "
                              f"rate you need)", key="rate_hz")
        f = int(round(f))
        if f == 1:
            return self
        n = self.n_samples
        i0 = int(np.searchsorted(self.t, self.knot_t[0] - 0.5 / self.rate_hz))
        h = 1.0 / self.rate_hz
        # extended index range on the coarse grid (relative to i0)
        lo = -((i0 + f - 1) // f) * f if _at_rest(self, 0) else -(i0 // f) * f
        last = n - 1 - i0
        hi = ((last + f - 1) // f) * f if _at_rest(self, n - 1) else (last // f) * f
        rel = np.arange(lo, hi + 1, f)
        src = np.clip(rel + i0, 0, n - 1)
        t = self.knot_t[0] + rel * h
        acc = self.acceleration[src]
        s = dict(self.summary)
        s["rate_hz"] = rate_hz
        s["decimated_from_hz"] = self.rate_hz
        return Setpoints(t=t, stroke=self.stroke[src], velocity=self.velocity[src],
                         acceleration=acc, jerk=mean_jerk(acc, rate_hz), rate_hz=float(rate_hz),
                         phase=self.phase[src], knot_t=self.knot_t, knot_error=self.knot_error,
                         lateness=self.lateness, min_length=self.min_length,
                         ruckig_cycles=self.ruckig_cycles, ruckig_time_s=self.ruckig_time_s,
                         summary=s)


def mean_jerk(acc: np.ndarray, rate_hz: float) -> np.ndarray:
    """(M, 6) mean jerk over the control period after each sample, m/s³ (0 for the last).

    ``acc`` (M, 6) accelerations in m/s² sampled at ``rate_hz``:
    ``(a[n+1] - a[n]) · rate``.
    """
    jerk = np.zeros_like(acc)
    jerk[:-1] = np.diff(acc, axis=0) * rate_hz
    return jerk


def _at_rest(sp: Setpoints, i: int) -> bool:
    return bool(np.all(np.abs(sp.velocity[i]) < 1e-12) and np.all(np.abs(sp.acceleration[i]) < 1e-12))


def check_rate(rate_hz, key: str) -> float:
    """A positive, finite controller rate in Hz as a float; ``key`` names it in errors."""
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, float, np.integer, np.floating)):
        raise input_error(f"expected a number of Hz, got {rate_hz!r}", key=key)
    rate_hz = float(rate_hz)
    if not math.isfinite(rate_hz) or rate_hz <= 0:
        raise input_error(f"expected a positive controller rate in Hz, got {rate_hz:g}", key=key)
    return rate_hz

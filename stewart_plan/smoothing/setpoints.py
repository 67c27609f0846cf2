"""The smoother's containers: knot states in, setpoints out (SI; docs/design.md §5).

:class:`KnotStates` holds the plan's leg states at its knots, :class:`Setpoints` the
sampled actuator profile at the controller rate, with its phases (:data:`PHASES`) and
decimation to a lower rate, and :class:`SmoothingSummary` (with a :class:`MoveSummary`
of the homing and of the parking) what the smoother reports of it.  :func:`check_rate`
validates a controller rate and :func:`mean_jerk` is the jerk both the smoother and the
decimation report.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from ..errors import input_error
from ..files import knot_period, series6

__all__ = ["KnotStates", "Setpoints", "SmoothingSummary", "MoveSummary", "PHASES",
           "PHASE_HOMING", "PHASE_COMPENSATION", "PHASE_PARKING", "check_rate", "mean_jerk"]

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
class MoveSummary:
    """A homing or parking move of the setpoints (SI).

    ``move`` ``"homing"`` or ``"parking"``; ``duration_s`` the whole move, s;
    ``state_length_m`` (6,) the leg lengths of the home state it starts from (homing) or
    of the park state it ends in (parking), m; ``brake_duration_s`` and
    ``brake_length_m`` (6,) its fastest-stop part (homing: from rest into the first knot
    state; parking: stopping the legs after the last knot) and the lengths at rest at
    that part's far end; ``ruckig_duration_s`` the move between rest and the home or park
    state and ``end_error_m`` its largest end error, m; ``stroke_reached_m`` (lowest,
    highest) stroke and ``max_abs_velocity_m_s`` the largest leg speed its samples reach;
    ``within_limits`` they keep the stroke and the speed limit.
    """

    move: str
    duration_s: float
    state_length_m: tuple[float, ...]
    brake_duration_s: float
    brake_length_m: tuple[float, ...]
    ruckig_duration_s: float
    end_error_m: float
    stroke_reached_m: tuple[float, float]
    max_abs_velocity_m_s: float
    within_limits: bool

    def to_report(self) -> dict:
        """The move in ``report.json`` (``start_length_m``, ``start_duration_s``,
        ``rest_length_m`` of a homing; ``end_length_m``, ``stop_duration_s``,
        ``stop_length_m`` of a parking)."""
        names = (("start_length_m", "start_duration_s", "rest_length_m")
                 if self.move == "homing" else
                 ("end_length_m", "stop_duration_s", "stop_length_m"))
        return {"duration_s": self.duration_s, names[0]: list(self.state_length_m),
                names[1]: self.brake_duration_s, names[2]: list(self.brake_length_m),
                "ruckig_duration_s": self.ruckig_duration_s, "end_error_m": self.end_error_m,
                "stroke_reached_m": list(self.stroke_reached_m),
                "max_abs_velocity_m_s": self.max_abs_velocity_m_s,
                "within_limits": self.within_limits}


@dataclass(frozen=True)
class SmoothingSummary:
    """What the smoother reports of its setpoints (SI; the ``summary`` of
    ``report.json`` in the same names and order, :meth:`to_report`).

    ``rate_hz`` the setpoint rate; ``knot_period_s``, ``n_knots`` of the plan;
    ``n_samples``, ``t_start_s``, ``t_end_s`` of the setpoints; ``phases`` (name, first
    sample, one past the last) of each phase present; ``max_knot_error_m`` the largest
    |l(t_k) - l_k|; ``n_late_knots``, ``max_lateness_s``, ``first_late_knot_t_s`` (None
    when on time) and ``on_time`` of ruckig reaching the knots; ``clamped_targets``
    knot speeds or accelerations clamped onto their limit; ``jerk_budget`` the budget
    asked for and ``jerk_escalations`` how often an interval's was raised;
    ``stroke_reached_m`` (lowest, highest) and ``stroke_within_limits``; the largest
    |speed|, |acceleration| and |jerk| (m/s, m/s², m/s³); ``homing``/``parking`` their
    :class:`MoveSummary` (None without); ``ruckig_cycles``, ``ruckig_time_s`` and
    ``us_per_ruckig_cycle`` (µs) of the ruckig calls; ``decimated_from_hz`` the rate
    the setpoints were smoothed at when decimated since (None: not decimated).
    """

    rate_hz: float
    knot_period_s: float
    n_knots: int
    n_samples: int
    t_start_s: float
    t_end_s: float
    phases: tuple[tuple[str, int, int], ...]
    max_knot_error_m: float
    n_late_knots: int
    max_lateness_s: float
    first_late_knot_t_s: float | None
    on_time: bool
    clamped_targets: int
    jerk_budget: float | None
    jerk_escalations: int
    stroke_reached_m: tuple[float, float]
    stroke_within_limits: bool
    max_abs_velocity_m_s: float
    max_abs_acceleration_m_s2: float
    max_abs_jerk_m_s3: float
    homing: MoveSummary | None
    parking: MoveSummary | None
    ruckig_cycles: int
    ruckig_time_s: float
    us_per_ruckig_cycle: float
    decimated_from_hz: float | None = None

    def to_report(self) -> dict:
        """``report.json``'s ``summary`` (JSON-ready; ``decimated_from_hz`` only when
        decimated)."""
        out = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "decimated_from_hz" and v is None:
                continue
            if f.name == "phases":
                v = {name: [start, stop] for name, start, stop in v}
            elif isinstance(v, MoveSummary):
                v = v.to_report()
            elif isinstance(v, tuple):
                v = list(v)
            out[f.name] = v
        return out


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
    calls, ``ruckig_time_s`` time spent in them.  ``summary`` the smoother's
    :class:`SmoothingSummary` of them (None when not made by the smoother).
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
    summary: SmoothingSummary | None = None

    @property
    def length(self) -> np.ndarray:
        """(M, 6) leg lengths, m."""
        return self.stroke + self.min_length

    @property
    def n_samples(self) -> int:
        return int(self.t.size)

    def phase_slice(self, name: str) -> slice:
        """Index range of one phase (``'homing'``, ``'compensation'``, ``'parking'``)."""
        if name not in PHASES:
            raise input_error(f"{name!r} is not a phase; expected one of "
                              f"{', '.join(PHASES)}", key="name")
        idx = np.nonzero(self.phase == PHASES.index(name))[0]
        return slice(0, 0) if idx.size == 0 else slice(int(idx[0]), int(idx[-1]) + 1)

    def decimated(self, rate_hz: float, key: str = "rate_hz") -> "Setpoints":
        """The same profile sampled at a lower rate that divides the controller rate.

        Keeps every ``f``-th sample counted from the first knot time (so ``t = t_0``
        stays a sample); speeds and accelerations are the exact profile values there, and
        the jerk is recomputed as the mean over the new period.  When the motion starts
        or ends at rest (homing / parking) the rest state is held to the next coarse tick
        so the coarse profile still starts and ends at rest; otherwise samples beyond the
        last coarse tick are dropped.  An error names ``key`` (the caller's name of the
        rate).
        """
        rate_hz = check_rate(rate_hz, key)
        f = self.rate_hz / rate_hz
        if abs(f - round(f)) > 1e-9 * max(1.0, f) or round(f) < 1:
            raise input_error(f"{rate_hz:g} Hz does not divide the controller rate "
                              f"{self.rate_hz:g} Hz (expected {key} = "
                              f"{self.rate_hz:g}/n for a whole n, or smooth again at the "
                              f"rate you need)", key=key)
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
        s = None if self.summary is None else \
            replace(self.summary, rate_hz=rate_hz, decimated_from_hz=self.rate_hz)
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

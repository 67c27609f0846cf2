"""Jerk-limited actuator profiles at the controller rate, with ruckig (DESIGN.md §6).

The planner gives the six leg states (length, speed, acceleration) at uniformly spaced
knots (:class:`KnotStates`).  :func:`smooth` moves the actuators from knot to knot with
ruckig (community edition, offline ``calculate``; intermediate waypoints would need
ruckig's cloud service and are never used):

* one ruckig ``calculate`` per knot interval: current state = the state at the knot,
  target = the next knot's length, speed and acceleration, ``minimum_duration`` = the
  knot period ``dt``, limits = the platform's ``max_speed``, ``max_accel``, ``max_jerk``;
  ruckig's time synchronisation makes all six legs take the same time;
* when ruckig's profile is no longer than ``dt`` (the plan respects the limits) the knot
  is reached on time, and the next interval starts from the knot state itself (so the
  error cannot accumulate); the knot error recorded is ruckig's own end-state error
  (~1e-14 m);
* when the profile is longer than ``dt`` the knot is *late*: the profile is cut at the
  knot time, the lateness ``duration - dt`` and the position error at the knot time are
  recorded, and the next interval starts from the state actually reached (the profile
  re-synchronises: it heads for the next knot, catching up when the limits allow);
* ruckig's profiles are bang-bang in jerk: given the full ``max_jerk`` every interval
  would switch between ±max_jerk even for a gentle plan (acceleration ripple of several
  % of the limit at the knot rate).  So each interval first gets a per-leg *jerk budget*
  near what the plan needs, ``2 |a_{k+1} - a_k| / dt + 2 % max_jerk``, raised ×4 until
  the knot is reached on time, at most ``max_jerk`` (``jerk_budget=None`` disables it);
* the profile is sampled at the controller rate with ``Trajectory.at_time`` (about
  1 µs per sample from Python; ``rate·dt`` samples per interval).  Ruckig has no
  vectorised sampler, so a Python loop over intervals is unavoidable; the per-sample work
  is one ``at_time`` call in a list comprehension.  (ruckig's online mode,
  ``Ruckig(6, 1/rate).update()`` per control cycle, was measured at the same speed and
  gives the same knot errors; the offline form is kept because it exposes each
  interval's duration, which is the lateness.)

Homing (from a given leg state, default mid-stroke at rest, to the first knot state) and
parking (from the last knot state to a given state, default mid-stroke at rest) are single
time-synchronised ruckig motions whose durations are rounded up to whole controller
ticks, so all legs finish together on a tick.  Homing occupies negative times (relative
to the first knot time): compensation starts at the first knot time, where the homing's
last sample is exactly the first knot state.

Ruckig ignores position limits in state-to-state motion, so nothing here assumes the
stroke holds; the result records the stroke range reached and the feasibility check must
verify the setpoints.

Jerk: ruckig's at_time gives position, speed and acceleration; the ``jerk`` of the
setpoints is the mean jerk over the control period that follows each sample,
``(a[n+1] - a[n]) · rate`` (0 for the last sample).  As ruckig's jerk is piecewise
constant and bounded by ``max_jerk``, so is this mean.

Units: SI throughout (m, m/s, m/s², m/s³, s); stroke ``D = l - l_min``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import SolverError, input_error
from .status import SolverStatus
from .files import knot_period, series6
from .geometry import Platform

__all__ = ["KnotStates", "Setpoints", "smooth", "benchmark_smoothing", "PHASES",
           "PHASE_HOMING", "PHASE_COMPENSATION", "PHASE_PARKING"]

#: phase labels of the samples (``Setpoints.phase`` holds the index into this tuple)
PHASES = ("homing", "compensation", "parking")
PHASE_HOMING, PHASE_COMPENSATION, PHASE_PARKING = 0, 1, 2

#: relative tolerance on a knot's speed/acceleration beyond the limits that is treated as
#: round-off of the planner's solver and clamped (anything larger is an input error)
DEFAULT_TARGET_TOLERANCE = 1e-6
# Targets are clamped a hair inside the limits: ruckig rejects a target exactly on a
# limit after its own round-off.
_INSIDE = 1.0 - 1e-12
#: per-interval jerk budget (see smooth): factor on the plan's jerk, floor as a
#: fraction of max_jerk
DEFAULT_JERK_BUDGET = 2.0
DEFAULT_JERK_FLOOR = 0.02
#: ruckig's unit of length: mm (see _Mover)
_MM = 1e3


# --------------------------------------------------------------------------- containers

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
        rate_hz = _check_rate(rate_hz, "rate_hz")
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
        jerk = np.zeros_like(acc)
        jerk[:-1] = np.diff(acc, axis=0) * rate_hz
        s = dict(self.summary)
        s["rate_hz"] = rate_hz
        s["decimated_from_hz"] = self.rate_hz
        return Setpoints(t=t, stroke=self.stroke[src], velocity=self.velocity[src],
                         acceleration=acc, jerk=jerk, rate_hz=float(rate_hz),
                         phase=self.phase[src], knot_t=self.knot_t, knot_error=self.knot_error,
                         lateness=self.lateness, min_length=self.min_length,
                         ruckig_cycles=self.ruckig_cycles, ruckig_time_s=self.ruckig_time_s,
                         summary=s)


def _at_rest(sp: Setpoints, i: int) -> bool:
    return bool(np.all(np.abs(sp.velocity[i]) < 1e-12) and np.all(np.abs(sp.acceleration[i]) < 1e-12))


def _check_rate(rate_hz, key: str) -> float:
    if isinstance(rate_hz, bool) or not isinstance(rate_hz, (int, float, np.integer, np.floating)):
        raise input_error(f"expected a number of Hz, got {rate_hz!r}", key=key)
    rate_hz = float(rate_hz)
    if not math.isfinite(rate_hz) or rate_hz <= 0:
        raise input_error(f"expected a positive controller rate in Hz, got {rate_hz:g}", key=key)
    return rate_hz


# --------------------------------------------------------------------------- limit checks

def _check_targets(knots: KnotStates, vmax: float, amax: float, jmax: float,
                   tol: float, first: int = 1) -> tuple[np.ndarray, np.ndarray, int]:
    """Clamp round-off beyond the limits; raise for knots ruckig would reject.

    Ruckig rejects a target whose speed or acceleration is beyond the limits, and one
    from which the speed *before* the target would inevitably have exceeded the limit:
    arriving with acceleration ``a`` the speed ``a|a|/(2 j_max)`` earlier was
    ``v - a|a|/(2 j_max)``.  Knots ``first``..K-1 are targets (knot 0 too when a
    homing move leads to it).  Returns the (possibly clamped)
    velocity and acceleration and the number of clamped values.
    """
    v = knots.velocity.copy()
    a = knots.acceleration.copy()
    tgt = slice(first, None)
    checks = (("speed", np.abs(v[tgt]), vmax, "m/s", "max_speed"),
              ("acceleration", np.abs(a[tgt]), amax, "m/s^2", "max_accel"))
    for what, x, lim, unit, key in checks:
        over = x > lim * (1 + tol)
        if np.any(over):
            k, i = np.argwhere(over)[0]
            val = x[k, i]
            k += first
            raise input_error(
                f"knot {k} (t = {knots.t[k]:g} s), leg {i + 1}: target {what} "
                f"{val:.6g} {unit} exceeds the limit {lim:.6g} {unit}; ruckig cannot "
                f"reach it (the plan breaks the actuator limit; re-plan, or raise "
                f"{key} if the actuator allows it)", key=f"knots.{'velocity' if what == 'speed' else 'acceleration'}")
    n_clamped = int(np.count_nonzero(np.abs(v[tgt]) > vmax * _INSIDE)
                    + np.count_nonzero(np.abs(a[tgt]) > amax * _INSIDE))
    v[tgt] = np.clip(v[tgt], -vmax * _INSIDE, vmax * _INSIDE)
    a[tgt] = np.clip(a[tgt], -amax * _INSIDE, amax * _INSIDE)
    vb = v[tgt] - a[tgt] * np.abs(a[tgt]) / (2 * jmax)
    over = np.abs(vb) > vmax * (1 + tol)
    if np.any(over):
        k, i = np.argwhere(over)[0]
        vb_ki = vb[k, i]
        k += first
        raise input_error(
            f"knot {k} (t = {knots.t[k]:g} s), leg {i + 1}: target speed "
            f"{v[k, i]:.6g} m/s with acceleration {a[k, i]:.6g} m/s^2 means a speed "
            f"of {vb_ki:.6g} m/s just before the knot, beyond the limit {vmax:.6g} m/s "
            f"at max_jerk {jmax:.6g} m/s^3; ruckig cannot reach it", key="knots.velocity")
    # round-off: shrink |a| until the speed before the knot is inside the limit
    near = np.abs(vb) > vmax * _INSIDE
    if np.any(near):
        vt, at = v[tgt], a[tgt]
        # arriving with a > 0 the speed before was lower: room down to -vmax, and vice versa
        room = np.maximum(vmax * _INSIDE + np.sign(at) * vt, 0.0)
        at[near] = np.sign(at[near]) * np.sqrt(2 * jmax * room[near]) * _INSIDE
        a[tgt] = at
        n_clamped += int(np.count_nonzero(near))
    return v, a, n_clamped


def _jerk_budget(L, V, A, dt, vmax, jmax, factor, floor):
    """(K-1, 6) first jerk limit to try per interval and leg, or None (always max_jerk).

    ``factor · |a_{k+1} - a_k| / dt + floor · jmax``, capped at ``jmax``.  Where a lower
    jerk limit would make ruckig brake from the start state (``v + a|a|/(2j)`` beyond
    the speed limit) or reject the target (``v - a|a|/(2j)`` beyond it), the full
    ``jmax`` is used.  Arrays in SI.
    """
    if factor is None:
        return None
    if not (factor >= 0 and 0 < floor <= 1):
        raise input_error(f"jerk_budget must be >= 0 and jerk_floor in (0, 1], got "
                          f"{factor!r}, {floor!r}", key="jerk_budget")
    j = np.minimum(jmax, factor * np.abs(np.diff(A, axis=0)) / dt + floor * jmax)
    fwd = V[:-1] + A[:-1] * np.abs(A[:-1]) / (2 * j)
    bwd = V[1:] - A[1:] * np.abs(A[1:]) / (2 * j)
    unsafe = (np.abs(fwd) > vmax * _INSIDE) | (np.abs(bwd) > vmax * _INSIDE)
    j[unsafe] = jmax
    return j


# --------------------------------------------------------------------------- ruckig helpers

def _ruckig():
    try:
        import ruckig
    except ImportError:  # pragma: no cover - ruckig is a dependency
        raise RuntimeError("the ruckig package is needed for smoothing (pip install ruckig)")
    return ruckig


class _Mover:
    """One reusable 6-DOF ruckig instance with the actuator limits set.

    Ruckig works here in *stroke millimetres* (position = (l - l_min)·1000, mm/s, ...):
    its solver tolerances are absolute (about 1e-8 in position), so in metres a nearly
    time-optimal interval could end up to ~1e-8 m off its target; in mm that is 1e-11 m.
    (Micrometres overflow ruckig's step-2 solver on fast motions.)
    """

    def __init__(self, platform: Platform):
        rk = _ruckig()
        self.rk = rk
        self.otg = rk.Ruckig(6)
        self.inp = rk.InputParameter(6)
        self.traj = rk.Trajectory(6)
        self.inp.max_velocity = [platform.max_speed * _MM] * 6
        self.inp.max_acceleration = [platform.max_accel * _MM] * 6
        self.jmax6 = [platform.max_jerk * _MM] * 6
        self.inp.max_jerk = self.jmax6
        self.inp.synchronization = rk.Synchronization.Time
        self.cycles = 0
        self.time = 0.0

    def move(self, p0, v0, a0, p1, v1, a1, min_duration: float, where: str, jerk=None):
        """One ruckig ``calculate``; ``jerk`` (6,) per-leg jerk limits (default the max)."""
        inp = self.inp
        inp.current_position = p0
        inp.current_velocity = v0
        inp.current_acceleration = a0
        inp.target_position = p1
        inp.target_velocity = v1
        inp.target_acceleration = a1
        inp.minimum_duration = min_duration
        inp.max_jerk = self.jmax6 if jerk is None else jerk
        c0 = time.perf_counter()
        try:
            res = self.otg.calculate(inp, self.traj)
        except self.rk.RuckigError as exc:  # invalid input that slipped past our checks
            self.time += time.perf_counter() - c0
            self.cycles += 1
            if jerk is not None:
                return None  # the caller retries with a higher jerk limit
            raise input_error(f"{where}: ruckig rejected the target: "
                              f"{' '.join(str(exc).split())}", key="knots") from None
        self.time += time.perf_counter() - c0
        self.cycles += 1
        status = SolverStatus.from_ruckig(res)
        if status is not SolverStatus.SUCCESS:
            if jerk is not None:
                return None
            raise SolverError(f"{where}: ruckig failed ({res})", status=status)
        return self.traj


def _leg_state(value, platform: Platform, key: str):
    """``None`` -> mid-stroke at rest; (6,) lengths (m) at rest; or (3, 6) l, v, a."""
    if value is None:
        l = np.full(6, platform.min_length + 0.5 * platform.stroke)
        return l, np.zeros(6), np.zeros(6)
    arr = np.asarray(value, dtype=float)
    if arr.shape == (6,):
        arr = np.stack([arr, np.zeros(6), np.zeros(6)])
    if arr.shape != (3, 6) or not np.all(np.isfinite(arr)):
        raise input_error(f"expected 6 leg lengths in m, or a (3, 6) array of lengths, "
                          f"speeds and accelerations, got shape {np.shape(value)}", key=key)
    if np.any(np.abs(arr[1]) > platform.max_speed) or np.any(np.abs(arr[2]) > platform.max_accel):
        raise input_error("speed or acceleration beyond the actuator limits", key=key)
    return arr[0], arr[1], arr[2]


def _sample(traj, taus) -> np.ndarray:
    """(n, 3, 6) positions, speeds, accelerations at the local times ``taus``."""
    return np.array([traj.at_time(s) for s in taus])


def _transfer(mover: _Mover, start, end, rate_hz: float, where: str, lmin: float):
    """Synchronised move start -> end rounded up to whole ticks; samples (n+1, 3, 6).

    ``start``/``end`` are (length m, speed m/s, acceleration m/s²) triples of (6,).
    """
    start = (np.asarray(start[0]) - lmin, start[1], start[2])
    end_len = np.asarray(end[0])
    end = (end_len - lmin, end[1], end[2])
    # round-off (|v| ~ 1e-14 mm/s, |a| ~ 1e-11 mm/s^2 on a state that is at rest) makes
    # ruckig's step 2 fail on an otherwise empty move: snap it to exact zeros
    vals = [np.asarray(x, dtype=float) * _MM for x in (*start, *end)]
    for i in (1, 2, 4, 5):
        vals[i] = np.where(np.abs(vals[i]) < 1e-9, 0.0, vals[i])
    if np.all(np.abs(vals[3] - vals[0]) < 1e-9) and all(np.all(vals[i] == 0) for i in (1, 2, 4, 5)):
        smp = np.stack(end)[None].copy()            # already there, at rest: no move
        smp[:, 0] += lmin
        return smp, 0.0, 0.0
    args = [v.tolist() for v in vals]
    traj = mover.move(*args, 0.0, where)
    n = int(math.ceil(traj.duration * rate_hz - 1e-9))
    if n > 0 and abs(n / rate_hz - traj.duration) > 1e-12:
        # stretch to a whole number of ticks so the move ends exactly on a sample
        traj = mover.move(*args, n / rate_hz, where)
    n = max(n, 0)
    taus = np.arange(n + 1) / rate_hz
    smp = _sample(traj, taus) / _MM
    # the end state exactly (ruckig's own end error is ~1e-14)
    err = float(np.max(np.abs(smp[-1, 0] - np.asarray(end[0])))) if n > 0 else 0.0
    smp[-1] = np.stack(end)
    smp[:, 0] += lmin
    return smp, err, traj.duration


# --------------------------------------------------------------------------- smoothing

def smooth(platform: Platform, knots: KnotStates, rate_hz: float = 1000.0, home=None,
           park=None, *, homing: bool = True, parking: bool = True,
           target_tolerance: float = DEFAULT_TARGET_TOLERANCE,
           jerk_budget: float | None = DEFAULT_JERK_BUDGET,
           jerk_floor: float = DEFAULT_JERK_FLOOR) -> Setpoints:
    """Jerk-limited setpoints through the plan's knots, sampled at ``rate_hz``.

    Parameters
    ----------
    platform : Platform
        Supplies ``max_speed`` (m/s), ``max_accel`` (m/s²), ``max_jerk`` (m/s³) and
        ``min_length`` (m, for the stroke).
    knots : KnotStates
        Leg states at uniformly spaced knots; ``dt · rate_hz`` must be a whole number.
    rate_hz : float
        Controller rate, Hz (default 1 kHz).
    home, park : None, (6,) lengths in m (at rest), or (3, 6) lengths/speeds/accelerations
        Start state of the homing move and end state of the parking move; None = every
        leg at mid-stroke at rest.
    homing, parking : bool
        Whether to add the homing (before the first knot) and parking (after the last).
    target_tolerance : float
        Relative excess of a knot's speed/acceleration over the limits that counts as
        solver round-off and is clamped to the limit (counted in
        ``summary['clamped_targets']``); larger excesses raise.
    jerk_budget, jerk_floor : float
        Per-interval jerk limit given to ruckig first: ``min(max_jerk, jerk_budget ·
        |a_{k+1} - a_k| / dt + jerk_floor · max_jerk)`` per leg, multiplied by 4 until
        the knot is reached on time (at most ``max_jerk``).  Ruckig's profiles are
        bang-bang in jerk, so with the full limit every interval would chatter at
        ±max_jerk even for a gentle plan; the budget keeps the jerk near what the plan
        needs.  ``jerk_budget=None`` gives ruckig the full ``max_jerk`` everywhere.

    Raises
    ------
    StewartInputError
        rate not fitting the knot period; a knot speed/acceleration ruckig cannot reach
        (message names the knot, leg and limit); bad home/park states.
    """
    if not isinstance(platform, Platform):
        raise input_error(f"expected a Platform, got {type(platform).__name__}", key="platform")
    if not isinstance(knots, KnotStates):
        raise input_error(f"expected KnotStates, got {type(knots).__name__}", key="knots")
    rate_hz = _check_rate(rate_hz, "rate_hz")
    dt = knots.dt
    r = dt * rate_hz
    R = int(round(r))
    if R < 1 or abs(r - R) > 1e-9 * max(1.0, r):
        raise input_error(f"controller rate {rate_hz:g} Hz does not fit the knot period "
                          f"{dt:g} s: dt x rate = {r:.9g} must be a whole number of "
                          f"samples per knot (e.g. rate_hz = {max(1, round(r)) / dt:g})",
                          key="rate_hz")
    vmax, amax, jmax = platform.max_speed, platform.max_accel, platform.max_jerk
    V, A, n_clamped = _check_targets(knots, vmax, amax, jmax, target_tolerance,
                                     first=0 if homing else 1)
    L = knots.length
    K = knots.t.size
    mover = _Mover(platform)
    h = 1.0 / rate_hz
    taus = (np.arange(R) * h).tolist()
    lmin = platform.min_length
    # ruckig in stroke mm (see _Mover)
    Lt, Vt, At = ((L - lmin) * _MM).tolist(), (V * _MM).tolist(), (A * _MM).tolist()

    knot_error = np.zeros(K)
    lateness = np.zeros(K)
    chunks = []
    state = (Lt[0], Vt[0], At[0])
    budget = _jerk_budget(L, V, A, dt, vmax, jmax, jerk_budget, jerk_floor)
    escalations = 0
    after_late = False
    for k in range(K - 1):
        where = f"knot {k + 1} (t = {knots.t[k + 1]:g} s)"
        traj = None
        if budget is not None and not after_late:
            # smallest jerk budget that still reaches the knot on time (see _jerk_budget)
            j = budget[k]
            while True:
                traj = mover.move(state[0], state[1], state[2], Lt[k + 1], Vt[k + 1],
                                  At[k + 1], dt, where, jerk=(j * _MM).tolist())
                if (traj is not None and traj.duration <= dt + 1e-12) or np.all(j >= jmax):
                    break
                j = np.minimum(j * 4.0, jmax)
                escalations += 1
        if traj is None:  # no budget, or even the full jerk limit failed: plain ruckig
            traj = mover.move(state[0], state[1], state[2], Lt[k + 1], Vt[k + 1], At[k + 1],
                              dt, where)
        chunks.append([traj.at_time(s) for s in taus])
        end = traj.at_time(dt)
        knot_error[k + 1] = max(abs(x - y) for x, y in zip(end[0], Lt[k + 1])) / _MM
        late = traj.duration - dt
        if late > 1e-12:
            # cut at the knot time and continue from where the legs really are
            lateness[k + 1] = late
            state = end
            after_late = True
        else:
            state = (Lt[k + 1], Vt[k + 1], At[k + 1])
            after_late = False
    comp = np.array(chunks).reshape(-1, 3, 6) if chunks else np.empty((0, 3, 6))
    comp = np.concatenate([comp, np.array([state])]) / _MM  # (K-1)·R + 1 samples, last at t_{K-1}
    comp[:, 0] += lmin  # back to leg lengths, m

    parts = []
    phases = []
    home_info = park_info = None
    if homing:
        start = _leg_state(home, platform, "home")
        smp, err, dur = _transfer(mover, start, (L[0], V[0], A[0]), rate_hz, "homing", lmin)
        parts.append(smp[:-1])
        phases.append(np.full(len(smp) - 1, PHASE_HOMING, np.int8))
        home_info = {"duration_s": (len(smp) - 1) * h, "ruckig_duration_s": dur,
                     "end_error_m": err, "start_length_m": np.asarray(start[0]).tolist()}
    parts.append(comp)
    phases.append(np.full(len(comp), PHASE_COMPENSATION, np.int8))
    if parking:
        end_state = _leg_state(park, platform, "park")
        smp, err, dur = _transfer(mover, tuple(comp[-1]), end_state, rate_hz, "parking", lmin)
        parts.append(smp[1:])
        phases.append(np.full(len(smp) - 1, PHASE_PARKING, np.int8))
        park_info = {"duration_s": (len(smp) - 1) * h, "ruckig_duration_s": dur,
                     "end_error_m": err, "end_length_m": np.asarray(end_state[0]).tolist()}
    data = np.concatenate(parts)
    phase = np.concatenate(phases)
    n_home = len(parts[0]) if homing else 0
    t = knots.t[0] + (np.arange(len(data)) - n_home) * h
    acc = data[:, 2]
    jerk = np.zeros_like(acc)
    jerk[:-1] = np.diff(acc, axis=0) * rate_hz
    # floating-point round-off (ruckig's phase times, the difference quotient) can put a
    # value a few 1e-13 beyond a limit it sits on; clamp only that, keep real overshoots
    for x, lim in ((data[:, 1], vmax), (acc, amax), (jerk, jmax)):
        tiny = (np.abs(x) > lim) & (np.abs(x) <= lim * (1 + 1e-9))
        x[tiny] = np.sign(x[tiny]) * lim
    stroke = data[:, 0] - platform.min_length

    late_idx = np.nonzero(lateness > 0)[0]
    summary: dict[str, Any] = {
        "rate_hz": rate_hz,
        "knot_period_s": dt,
        "n_knots": int(K),
        "n_samples": int(len(t)),
        "t_start_s": float(t[0]),
        "t_end_s": float(t[-1]),
        "phases": {name: [int(np.argmax(phase == i)), int(len(phase) - np.argmax(phase[::-1] == i))]
                   for i, name in enumerate(PHASES) if np.any(phase == i)},
        "max_knot_error_m": float(np.max(knot_error)),
        "n_late_knots": int(late_idx.size),
        "max_lateness_s": float(np.max(lateness)),
        "first_late_knot_t_s": float(knots.t[late_idx[0]]) if late_idx.size else None,
        "on_time": bool(late_idx.size == 0),
        "clamped_targets": n_clamped,
        "jerk_budget": jerk_budget,
        "jerk_escalations": escalations,
        "stroke_reached_m": [float(stroke.min()), float(stroke.max())],
        "stroke_within_limits": bool(stroke.min() >= 0 and stroke.max() <= platform.stroke),
        "max_abs_velocity_m_s": float(np.max(np.abs(data[:, 1]))),
        "max_abs_acceleration_m_s2": float(np.max(np.abs(acc))),
        "max_abs_jerk_m_s3": float(np.max(np.abs(jerk))),
        "homing": home_info,
        "parking": park_info,
        "ruckig_cycles": mover.cycles,
        "ruckig_time_s": mover.time,
        "us_per_ruckig_cycle": 1e6 * mover.time / max(mover.cycles, 1),
    }
    return Setpoints(t=t, stroke=stroke, velocity=np.ascontiguousarray(data[:, 1]),
                     acceleration=np.ascontiguousarray(acc), jerk=jerk, rate_hz=rate_hz,
                     phase=phase, knot_t=knots.t.copy(), knot_error=knot_error,
                     lateness=lateness, min_length=platform.min_length,
                     ruckig_cycles=mover.cycles, ruckig_time_s=mover.time, summary=summary)


# --------------------------------------------------------------------------- benchmark

def sine_knots(platform: Platform, seconds: float = 60.0, knot_hz: float = 100.0,
               fraction: float = 0.5, seed: int = 0) -> KnotStates:
    """Knots of smooth leg motions (one sine per leg) within ``fraction`` of each limit.

    Leg ``i`` follows ``l_mid + c sin(w t + phi)`` with ``w`` and ``c`` chosen so the
    amplitude (≤ a quarter stroke), speed, acceleration and jerk stay within
    ``fraction`` of the platform's limits; states are the exact derivatives.
    """
    rng = np.random.default_rng(seed)
    K = int(round(seconds * knot_hz)) + 1
    t = np.arange(K) / knot_hz
    w = 2 * np.pi * rng.uniform(0.2, 1.0, 6)
    c = np.minimum.reduce([np.full(6, 0.25 * platform.stroke),
                           fraction * platform.max_speed / w,
                           fraction * platform.max_accel / w ** 2,
                           fraction * platform.max_jerk / w ** 3])
    phi = rng.uniform(0, 2 * np.pi, 6)
    arg = w * t[:, None] + phi
    mid = platform.min_length + 0.5 * platform.stroke
    return KnotStates(t, mid + c * np.sin(arg), c * w * np.cos(arg), -c * w ** 2 * np.sin(arg))


def benchmark_smoothing(seconds: float = 60.0, rate_hz: float = 1000.0,
                        knot_hz: float = 100.0, platform: Platform | None = None) -> dict:
    """Time :func:`smooth` on ``seconds`` of six sine-moving actuators.

    Returns a dict: ``seconds``, ``rate_hz``, ``knot_hz``, ``n_samples``,
    ``ruckig_cycles``, ``us_per_ruckig_cycle`` (time inside ``calculate`` only),
    ``ruckig_time_s``, ``total_s`` (whole call, including sampling), ``us_per_sample``,
    ``max_knot_error_m``.
    """
    platform = platform or Platform.paper()
    knots = sine_knots(platform, seconds, knot_hz)
    t0 = time.perf_counter()
    sp = smooth(platform, knots, rate_hz, homing=False, parking=False)
    total = time.perf_counter() - t0
    return {
        "seconds": float(seconds), "rate_hz": float(rate_hz), "knot_hz": float(knot_hz),
        "n_samples": sp.n_samples, "ruckig_cycles": sp.ruckig_cycles,
        "us_per_ruckig_cycle": 1e6 * sp.ruckig_time_s / max(sp.ruckig_cycles, 1),
        "ruckig_time_s": sp.ruckig_time_s, "total_s": total,
        "us_per_sample": 1e6 * total / max(sp.n_samples, 1),
        "max_knot_error_m": float(np.max(sp.knot_error)),
    }

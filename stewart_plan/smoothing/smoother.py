"""The smoother: ruckig through the plan's knots, homing and parking (docs/design.md §5).

The method is described in :mod:`stewart_plan.smoothing`.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..errors import input_error
from ..geometry import Platform
from .moves import MM, Mover, homing_move, leg_state, parking_move
from .setpoints import (PHASE_COMPENSATION, PHASE_HOMING, PHASE_PARKING, PHASES, KnotStates,
                        MoveSummary, Setpoints, SmoothingSummary, check_rate, mean_jerk)
from .targets import (DEFAULT_JERK_BUDGET, DEFAULT_JERK_FLOOR, DEFAULT_TARGET_TOLERANCE,
                      check_targets, interval_jerk_budget)

__all__ = ["smooth"]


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
        ``summary.clamped_targets``); larger excesses raise.
    jerk_budget, jerk_floor : float
        Per-interval jerk limit given to ruckig first: ``min(max_jerk, jerk_budget ·
        |a_{k+1} - a_k| / dt + jerk_floor · max_jerk)`` per leg, multiplied by 4 until
        the knot is reached on time (at most ``max_jerk``).  Ruckig's profiles are
        bang-bang in jerk, so with the full limit every interval would chatter at
        ±max_jerk even for a gentle plan; the budget keeps the jerk near what the plan
        needs.  ``jerk_budget=None`` gives ruckig the full ``max_jerk`` everywhere.

    Raises
    ------
    UnreachableTarget
        (a :class:`StewartInputError`) a knot speed/acceleration ruckig cannot reach
        within the limits; the message names the knot, leg and limit.
    StewartInputError
        rate not fitting the knot period; bad home/park states.
    """
    if not isinstance(platform, Platform):
        raise input_error(f"expected a Platform, got {type(platform).__name__}", key="platform")
    if not isinstance(knots, KnotStates):
        raise input_error(f"expected KnotStates, got {type(knots).__name__}", key="knots")
    rate_hz = check_rate(rate_hz, "rate_hz")
    R = samples_per_knot(knots.dt, rate_hz)
    vmax, amax, jmax = platform.max_speed, platform.max_accel, platform.max_jerk
    V, A, n_clamped = check_targets(knots, vmax, amax, jmax, target_tolerance,
                                    first=0 if homing else 1)
    mover = Mover(platform)
    budget = interval_jerk_budget(V, A, knots.dt, vmax, jmax, jerk_budget, jerk_floor)
    comp = _compensate(mover, knots, V, A, platform.min_length, R, rate_hz, budget, jmax)
    data, phase, n_home, home_info, park_info = _add_homing_parking(
        mover, platform, comp.samples, (knots.length[0], V[0], A[0]),
        home, park, homing, parking, rate_hz)
    h = 1.0 / rate_hz
    t = knots.t[0] + (np.arange(len(data)) - n_home) * h
    acc = data[:, 2]
    jerk = mean_jerk(acc, rate_hz)
    # floating-point round-off (ruckig's phase times, the difference quotient) can put a
    # value a few 1e-13 beyond a limit it sits on; clamp only that, keep real overshoots
    for x, lim in ((data[:, 1], vmax), (acc, amax), (jerk, jmax)):
        tiny = (np.abs(x) > lim) & (np.abs(x) <= lim * (1 + 1e-9))
        x[tiny] = np.sign(x[tiny]) * lim
    stroke = data[:, 0] - platform.min_length
    summary = _summary(platform, knots, rate_hz, t, phase, stroke, data[:, 1], acc, jerk, comp,
                       mover, clamped_targets=n_clamped, jerk_budget=jerk_budget,
                       homing=home_info, parking=park_info)
    return Setpoints(t=t, stroke=stroke, velocity=np.ascontiguousarray(data[:, 1]),
                     acceleration=np.ascontiguousarray(acc), jerk=jerk, rate_hz=rate_hz,
                     phase=phase, knot_t=knots.t.copy(), knot_error=comp.knot_error,
                     lateness=comp.lateness, min_length=platform.min_length,
                     ruckig_cycles=mover.cycles, ruckig_time_s=mover.time, summary=summary)


def samples_per_knot(dt: float, rate_hz: float, key: str = "rate_hz") -> int:
    """Controller samples per knot period ``dt`` (s) at ``rate_hz``; raises unless whole
    (the error names ``key``)."""
    r = dt * rate_hz
    R = int(round(r))
    if R < 1 or abs(r - R) > 1e-9 * max(1.0, r):
        raise input_error(f"controller rate {rate_hz:g} Hz does not fit the knot period "
                          f"{dt:g} s: dt x rate = {r:.9g} must be a whole number of "
                          f"samples per knot (e.g. {key} = {max(1, round(r)) / dt:g})",
                          key=key)
    return R


class _Compensation(NamedTuple):
    """The compensation phase: ``samples`` ((K-1)·R + 1, 3, 6) lengths m, speeds m/s,
    accelerations m/s², the last at the last knot time; ``knot_error`` (K,) m and
    ``lateness`` (K,) s per knot; ``escalations`` how often a jerk budget was raised."""

    samples: np.ndarray
    knot_error: np.ndarray
    lateness: np.ndarray
    escalations: int


def _compensate(mover: Mover, knots: KnotStates, V, A, lmin: float, R: int, rate_hz: float,
                budget, jmax: float) -> _Compensation:
    """One ruckig move per knot interval, from the state reached to the next knot.

    ``V``, ``A`` (K, 6) the checked knot speeds (m/s) and accelerations (m/s²);
    ``budget`` (K-1, 6) first jerk limits to try (m/s³) or None; ``lmin`` m.
    """
    dt = knots.dt
    K = knots.t.size
    taus = (np.arange(R) * (1.0 / rate_hz)).tolist()
    # ruckig in stroke mm (see Mover)
    Lt = ((knots.length - lmin) * MM).tolist()
    Vt, At = (V * MM).tolist(), (A * MM).tolist()
    knot_error = np.zeros(K)
    lateness = np.zeros(K)
    chunks = []
    state = (Lt[0], Vt[0], At[0])
    escalations = 0
    after_late = False
    for k in range(K - 1):
        where = f"knot {k + 1} (t = {knots.t[k + 1]:g} s)"
        target = (Lt[k + 1], Vt[k + 1], At[k + 1])
        traj = None
        if budget is not None and not after_late:
            traj, raised = _budgeted_move(mover, state, target, dt, where, budget[k], jmax)
            escalations += raised
        if traj is None:  # no budget, or even the full jerk limit failed: plain ruckig
            traj = mover.move(*state, *target, dt, where)
        chunks.append([traj.at_time(s) for s in taus])
        end = traj.at_time(dt)
        knot_error[k + 1] = max(abs(x - y) for x, y in zip(end[0], target[0])) / MM
        late = traj.duration - dt
        if late > 1e-12:
            # cut at the knot time and continue from where the legs really are
            lateness[k + 1] = late
            state = end
            after_late = True
        else:
            state = target
            after_late = False
    comp = np.array(chunks).reshape(-1, 3, 6) if chunks else np.empty((0, 3, 6))
    comp = np.concatenate([comp, np.array([state])]) / MM  # (K-1)·R + 1 samples, last at t_{K-1}
    comp[:, 0] += lmin  # back to leg lengths, m
    return _Compensation(comp, knot_error, lateness, escalations)


def _budgeted_move(mover: Mover, state, target, dt: float, where: str, j, jmax: float):
    """The smallest jerk budget, from ``j`` (6,) m/s³ up ×4 to ``jmax``, that reaches the
    knot on time (see :func:`interval_jerk_budget`); returns (trajectory or None, raises).

    ``state`` and ``target`` in stroke mm (see Mover); the trajectory is None when ruckig
    failed even at the full jerk limit, and may be late when ``j`` reached ``jmax``.
    """
    raises = 0
    while True:
        traj = mover.move(*state, *target, dt, where, jerk=(j * MM).tolist())
        if (traj is not None and traj.duration <= dt + 1e-12) or np.all(j >= jmax):
            return traj, raises
        j = np.minimum(j * 4.0, jmax)
        raises += 1


def _add_homing_parking(mover: Mover, platform: Platform, comp: np.ndarray, first, home, park,
                        homing: bool, parking: bool, rate_hz: float):
    """The compensation samples with the homing before and the parking after them.

    ``comp`` (n, 3, 6) compensation samples (m, m/s, m/s²); ``first`` the first knot's
    (length, speed, acceleration); ``home``, ``park``, ``homing``, ``parking`` as
    :func:`smooth` takes them.  Returns the samples (M, 3, 6), their phases (M,) int8,
    the number of homing samples and the homing and parking summaries (None without).
    """
    h = 1.0 / rate_hz
    lmin = platform.min_length
    parts = []
    phases = []
    home_info = park_info = None
    if homing:
        home = leg_state(home, platform, "home")
        smp, info = homing_move(mover, home, first, rate_hz, lmin)
        parts.append(smp[:-1])
        phases.append(np.full(len(smp) - 1, PHASE_HOMING, np.int8))
        home_info = MoveSummary(
            "homing", (len(smp) - 1) * h, tuple(np.asarray(home[0]).tolist()),
            info["start_duration_s"], tuple(info["rest_length_m"]),
            info["ruckig_duration_s"], info["end_error_m"], *_move_range(platform, smp))
    parts.append(comp)
    phases.append(np.full(len(comp), PHASE_COMPENSATION, np.int8))
    if parking:
        park = leg_state(park, platform, "park")
        smp, info = parking_move(mover, tuple(comp[-1]), park, rate_hz, lmin)
        parts.append(smp[1:])
        phases.append(np.full(len(smp) - 1, PHASE_PARKING, np.int8))
        park_info = MoveSummary(
            "parking", (len(smp) - 1) * h, tuple(np.asarray(park[0]).tolist()),
            info["stop_duration_s"], tuple(info["stop_length_m"]),
            info["ruckig_duration_s"], info["end_error_m"], *_move_range(platform, smp))
    n_home = len(parts[0]) if homing else 0
    return np.concatenate(parts), np.concatenate(phases), n_home, home_info, park_info


def _move_range(platform: Platform, smp: np.ndarray) -> tuple:
    """The stroke (lowest, highest; m) and the largest speed (m/s) a homing or parking
    move's samples ``smp`` (n, 3, 6) reach, and whether they keep the stroke and the
    speed limit."""
    D = smp[:, 0] - platform.min_length
    lo, hi = float(D.min()), float(D.max())
    vmax = float(np.max(np.abs(smp[:, 1])))
    return ((lo, hi), vmax, bool(lo >= 0 and hi <= platform.stroke
                                 and vmax <= platform.max_speed * (1 + 1e-9)))


def _summary(platform: Platform, knots: KnotStates, rate_hz: float, t, phase, stroke, vel,
             acc, jerk, comp: _Compensation, mover: Mover, *, clamped_targets: int,
             jerk_budget, homing, parking) -> SmoothingSummary:
    """``Setpoints.summary`` (SI).

    ``t`` (M,) s, ``phase`` (M,), ``stroke``/``vel``/``acc``/``jerk`` (M, 6) m, m/s,
    m/s², m/s³; ``homing`` / ``parking`` the moves' summaries or None.
    """
    late_idx = np.nonzero(comp.lateness > 0)[0]
    return SmoothingSummary(
        rate_hz=rate_hz,
        knot_period_s=knots.dt,
        n_knots=int(knots.t.size),
        n_samples=int(len(t)),
        t_start_s=float(t[0]),
        t_end_s=float(t[-1]),
        phases=tuple((name, int(np.argmax(phase == i)),
                      int(len(phase) - np.argmax(phase[::-1] == i)))
                     for i, name in enumerate(PHASES) if np.any(phase == i)),
        max_knot_error_m=float(np.max(comp.knot_error)),
        n_late_knots=int(late_idx.size),
        max_lateness_s=float(np.max(comp.lateness)),
        first_late_knot_t_s=float(knots.t[late_idx[0]]) if late_idx.size else None,
        on_time=bool(late_idx.size == 0),
        clamped_targets=clamped_targets,
        jerk_budget=jerk_budget,
        jerk_escalations=comp.escalations,
        stroke_reached_m=(float(stroke.min()), float(stroke.max())),
        stroke_within_limits=bool(stroke.min() >= 0 and stroke.max() <= platform.stroke),
        max_abs_velocity_m_s=float(np.max(np.abs(vel))),
        max_abs_acceleration_m_s2=float(np.max(np.abs(acc))),
        max_abs_jerk_m_s3=float(np.max(np.abs(jerk))),
        homing=homing,
        parking=parking,
        ruckig_cycles=mover.cycles,
        ruckig_time_s=mover.time,
        us_per_ruckig_cycle=1e6 * mover.time / max(mover.cycles, 1),
    )

"""The smoother: ruckig through the plan's knots, homing and parking (docs/design.md §5).

The method is described in :mod:`stewart_plan.smoothing`.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import input_error
from ..geometry import Platform
from .moves import MM, Mover, leg_state, transfer
from .setpoints import (PHASE_COMPENSATION, PHASE_HOMING, PHASE_PARKING, PHASES, KnotStates,
                        Setpoints, check_rate)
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
    rate_hz = check_rate(rate_hz, "rate_hz")
    dt = knots.dt
    r = dt * rate_hz
    R = int(round(r))
    if R < 1 or abs(r - R) > 1e-9 * max(1.0, r):
        raise input_error(f"controller rate {rate_hz:g} Hz does not fit the knot period "
                          f"{dt:g} s: dt x rate = {r:.9g} must be a whole number of "
                          f"samples per knot (e.g. rate_hz = {max(1, round(r)) / dt:g})",
                          key="rate_hz")
    vmax, amax, jmax = platform.max_speed, platform.max_accel, platform.max_jerk
    V, A, n_clamped = check_targets(knots, vmax, amax, jmax, target_tolerance,
                                    first=0 if homing else 1)
    L = knots.length
    K = knots.t.size
    mover = Mover(platform)
    h = 1.0 / rate_hz
    taus = (np.arange(R) * h).tolist()
    lmin = platform.min_length
    # ruckig in stroke mm (see Mover)
    Lt, Vt, At = ((L - lmin) * MM).tolist(), (V * MM).tolist(), (A * MM).tolist()

    knot_error = np.zeros(K)
    lateness = np.zeros(K)
    chunks = []
    state = (Lt[0], Vt[0], At[0])
    budget = interval_jerk_budget(V, A, dt, vmax, jmax, jerk_budget, jerk_floor)
    escalations = 0
    after_late = False
    for k in range(K - 1):
        where = f"knot {k + 1} (t = {knots.t[k + 1]:g} s)"
        traj = None
        if budget is not None and not after_late:
            # smallest jerk budget that still reaches the knot on time (see interval_jerk_budget)
            j = budget[k]
            while True:
                traj = mover.move(state[0], state[1], state[2], Lt[k + 1], Vt[k + 1],
                                  At[k + 1], dt, where, jerk=(j * MM).tolist())
                if (traj is not None and traj.duration <= dt + 1e-12) or np.all(j >= jmax):
                    break
                j = np.minimum(j * 4.0, jmax)
                escalations += 1
        if traj is None:  # no budget, or even the full jerk limit failed: plain ruckig
            traj = mover.move(state[0], state[1], state[2], Lt[k + 1], Vt[k + 1], At[k + 1],
                              dt, where)
        chunks.append([traj.at_time(s) for s in taus])
        end = traj.at_time(dt)
        knot_error[k + 1] = max(abs(x - y) for x, y in zip(end[0], Lt[k + 1])) / MM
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
    comp = np.concatenate([comp, np.array([state])]) / MM  # (K-1)·R + 1 samples, last at t_{K-1}
    comp[:, 0] += lmin  # back to leg lengths, m

    parts = []
    phases = []
    home_info = park_info = None
    if homing:
        start = leg_state(home, platform, "home")
        smp, err, dur = transfer(mover, start, (L[0], V[0], A[0]), rate_hz, "homing", lmin)
        parts.append(smp[:-1])
        phases.append(np.full(len(smp) - 1, PHASE_HOMING, np.int8))
        home_info = {"duration_s": (len(smp) - 1) * h, "ruckig_duration_s": dur,
                     "end_error_m": err, "start_length_m": np.asarray(start[0]).tolist()}
    parts.append(comp)
    phases.append(np.full(len(comp), PHASE_COMPENSATION, np.int8))
    if parking:
        end_state = leg_state(park, platform, "park")
        smp, err, dur = transfer(mover, tuple(comp[-1]), end_state, rate_hz, "parking", lmin)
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

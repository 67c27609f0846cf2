"""Ruckig moves of the six actuators (SI outside, stroke millimetres inside; docs/design.md §5).

:class:`Mover` wraps one reusable 6-DOF ruckig instance with the actuator limits;
:func:`leg_state` reads a homing/parking state; :func:`transfer` is a
time-synchronised move rounded up to whole controller ticks, :func:`brake` each leg's
fastest stop, and :func:`parking_move` / :func:`homing_move` put them together.

Ruckig's state-to-state moves ignore position limits (the community edition has none),
so the parking and homing moves are made of moves whose stroke is known: from a moving
state, each leg's fastest stop (:mod:`stewart_plan.stopping`: no stop travels less, and
the planner keeps that stop within the stroke), then a move between states at rest,
whose profile is monotone, so it stays between its two ends.  Homing is the same in
reversed time: the fastest stop from the first knot state with its speed reversed,
played backwards, reached from the start state by a move at rest.
"""
from __future__ import annotations

import math
import time

import numpy as np

from ..errors import SolverError, input_error
from ..geometry import Platform
from ..status import SolverStatus

__all__ = ["MM", "Mover", "leg_state", "transfer", "brake", "parking_move", "homing_move"]

#: ruckig's unit of length: mm (see Mover)
MM = 1e3


def _ruckig():
    try:
        import ruckig
    except ImportError:  # pragma: no cover - ruckig is a dependency
        raise RuntimeError("the ruckig package is needed for smoothing (pip install ruckig)")
    return ruckig


class Mover:
    """One reusable 6-DOF ruckig instance with the actuator limits set.

    Ruckig works here in *stroke millimetres* (position = (l - l_min)·1000, mm/s, ...):
    its solver tolerances are absolute (about 1e-8 in position), so in metres a nearly
    time-optimal interval could end up to ~1e-8 m off its target; in mm that is 1e-11 m.
    (Micrometres overflow ruckig's step-2 solver on fast motions.)  ``cycles`` counts the
    ``calculate`` calls, ``time`` the seconds spent in them.
    """

    def __init__(self, platform: Platform):
        rk = _ruckig()
        self.rk = rk
        self.otg = rk.Ruckig(6)
        self.inp = rk.InputParameter(6)
        self.traj = rk.Trajectory(6)
        self.inp.max_velocity = [platform.max_speed * MM] * 6
        self.inp.max_acceleration = [platform.max_accel * MM] * 6
        self.jmax6 = [platform.max_jerk * MM] * 6
        self.inp.max_jerk = self.jmax6
        self.inp.synchronization = rk.Synchronization.Time
        # each leg's fastest stop: a target speed of zero, every leg on its own
        self.stop_inp = rk.InputParameter(6)
        self.stop_inp.control_interface = rk.ControlInterface.Velocity
        self.stop_inp.synchronization = rk.Synchronization.No
        self.stop_inp.max_velocity = self.inp.max_velocity
        self.stop_inp.max_acceleration = self.inp.max_acceleration
        self.stop_inp.max_jerk = self.jmax6
        self.stop_inp.target_velocity = [0.0] * 6
        self.stop_inp.target_acceleration = [0.0] * 6
        self.cycles = 0
        self.time = 0.0

    def move(self, p0, v0, a0, p1, v1, a1, min_duration: float, where: str, jerk=None):
        """One ruckig ``calculate``; ``jerk`` (6,) per-leg jerk limits (default the max).

        States in stroke mm, mm/s, mm/s² (6 each); ``min_duration`` s.  Returns the
        (reused) ruckig ``Trajectory``; with ``jerk`` given, None when ruckig rejects or
        fails (the caller retries with a higher jerk limit), else it raises.
        """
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


    def stop(self, p0, v0, a0, where: str):
        """Each leg's fastest stop from (p0, v0, a0) (stroke mm, mm/s, mm/s², 6 each):
        the (reused) ruckig ``Trajectory``, every leg at rest from its own stop on."""
        inp = self.stop_inp
        inp.current_position = p0
        inp.current_velocity = v0
        inp.current_acceleration = a0
        c0 = time.perf_counter()
        try:
            res = self.otg.calculate(inp, self.traj)
        except self.rk.RuckigError as exc:
            raise SolverError(f"{where}: ruckig cannot stop the legs: "
                              f"{' '.join(str(exc).split())}",
                              status=SolverStatus.CALCULATION_FAILED) from None
        finally:
            self.time += time.perf_counter() - c0
            self.cycles += 1
        status = SolverStatus.from_ruckig(res)
        if status is not SolverStatus.SUCCESS:
            raise SolverError(f"{where}: ruckig failed to stop the legs ({res})", status=status)
        return self.traj


def leg_state(value, platform: Platform, key: str):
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


def transfer(mover: Mover, start, end, rate_hz: float, where: str, lmin: float):
    """Synchronised move start -> end rounded up to whole ticks; samples (n+1, 3, 6).

    ``start``/``end`` are (length m, speed m/s, acceleration m/s²) triples of (6,).
    Returns the samples (SI, lengths in m), the end-position error before it is set
    exactly (m) and ruckig's duration (s).
    """
    start = (np.asarray(start[0]) - lmin, start[1], start[2])
    end_len = np.asarray(end[0])
    end = (end_len - lmin, end[1], end[2])
    # round-off (|v| ~ 1e-14 mm/s, |a| ~ 1e-11 mm/s^2 on a state that is at rest) makes
    # ruckig's step 2 fail on an otherwise empty move: snap it to exact zeros
    vals = [np.asarray(x, dtype=float) * MM for x in (*start, *end)]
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
    smp = _sample(traj, taus) / MM
    # the end state exactly (ruckig's own end error is ~1e-14)
    err = float(np.max(np.abs(smp[-1, 0] - np.asarray(end[0])))) if n > 0 else 0.0
    smp[-1] = np.stack(end)
    smp[:, 0] += lmin
    return smp, err, traj.duration


def brake(mover: Mover, state, rate_hz: float, where: str, lmin: float) -> np.ndarray:
    """Each leg's fastest stop from ``state`` (length m, speed m/s, acceleration m/s²,
    (6,) each) on the controller ticks: samples (n+1, 3, 6) (SI, lengths in m), the
    first ``state``, the last at rest on the tick at or after the slowest leg's stop."""
    vals = [np.asarray(state[0], float) - lmin, np.asarray(state[1], float),
            np.asarray(state[2], float)]
    vals = [x * MM for x in vals]
    for i in (1, 2):   # round-off on a state at rest (see transfer)
        vals[i] = np.where(np.abs(vals[i]) < 1e-9, 0.0, vals[i])
    first = np.stack([np.asarray(x, float) for x in state])[None].copy()
    if all(np.all(vals[i] == 0) for i in (1, 2)):
        return first                                   # at rest already
    # within the limits (a state on them, after the planner's round-off)
    vals[2] = np.clip(vals[2], -np.asarray(mover.inp.max_acceleration),
                      np.asarray(mover.inp.max_acceleration))
    traj = mover.stop(*(v.tolist() for v in vals), where)
    dur = traj.duration
    n = int(math.ceil(dur * rate_hz - 1e-9))
    taus = np.minimum(np.arange(n + 1) / rate_hz, dur)
    smp = _sample(traj, taus) / MM
    smp[-1, 1:] = 0.0                  # at rest exactly (ruckig's own error ~1e-14)
    smp[:, 0] += lmin
    smp[0] = first[0]
    return smp


def parking_move(mover: Mover, last, park, rate_hz: float, lmin: float):
    """The parking move from the last knot state ``last`` to ``park`` (each (length m,
    speed m/s, acceleration m/s²) of (6,)): each leg's fastest stop, then a move to
    ``park``.  Returns the samples (n+1, 3, 6), the first ``last``, the last ``park``,
    and the move's summary (durations s, end error m)."""
    stop = brake(mover, last, rate_hz, "parking (stopping the legs)", lmin)
    rest = (stop[-1, 0], np.zeros(6), np.zeros(6))
    smp, err, dur = transfer(mover, rest, park, rate_hz, "parking", lmin)
    h = 1.0 / rate_hz
    info = {"stop_duration_s": (len(stop) - 1) * h, "stop_length_m": stop[-1, 0].tolist(),
            "ruckig_duration_s": dur, "end_error_m": err}
    return np.concatenate([stop, smp[1:]]), info


def homing_move(mover: Mover, home, first, rate_hz: float, lmin: float):
    """The homing move from ``home`` to the first knot state ``first`` (as
    :func:`parking_move` takes them): a move from ``home`` to rest where the fastest
    stop from ``first`` in reversed time ends, then that stop played forwards (each leg
    speeds up from rest the fastest way into ``first``).  Returns the samples (n+1, 3, 6),
    the first ``home``, the last ``first``, and the move's summary."""
    reverse = (first[0], -np.asarray(first[1], float), first[2])
    stop = brake(mover, reverse, rate_hz, "homing (the first knot state from rest)", lmin)
    start = stop[::-1].copy()
    start[:, 1] *= -1.0                # time reversed: speeds change sign, not accelerations
    start[-1] = np.stack([np.asarray(x, float) for x in first])
    rest = (start[0, 0], np.zeros(6), np.zeros(6))
    smp, err, dur = transfer(mover, home, rest, rate_hz, "homing", lmin)
    h = 1.0 / rate_hz
    info = {"start_duration_s": (len(stop) - 1) * h, "rest_length_m": start[0, 0].tolist(),
            "ruckig_duration_s": dur, "end_error_m": err}
    return np.concatenate([smp, start[1:]]), info

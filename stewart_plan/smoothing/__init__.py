"""Jerk-limited actuator profiles at the controller rate, with ruckig (docs/design.md §5,
"Smoothing and verification").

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

Parking (from the last knot state to a given state, default mid-stroke at rest) first
stops each leg the fastest way (ruckig's velocity interface, every leg on its own: no
stop travels less, :mod:`stewart_plan.stopping`), then moves the legs at rest to the
parking state in one time-synchronised ruckig motion.  Homing (from a given leg state,
default mid-stroke at rest, to the first knot state) is the same in reversed time: a
synchronised move to where the fastest stop from the first knot state, its speed
reversed, comes to rest, then that stop played backwards.  Ruckig ignores position
limits in state-to-state motion; a move between states at rest is monotone, so its
stroke stays between its ends, and the stops' stroke and peak speed are what the
planner holds within the limits at the ends of the horizon (its stop rows).  Durations
are rounded up to whole controller ticks.  Homing occupies negative times (relative to
the first knot time): compensation starts at the first knot time, where the homing's
last sample is exactly the first knot state.  Nothing here assumes the limits hold: the
summary records the stroke and speed each move reaches, and the feasibility check
verifies the setpoints.

Jerk: ruckig's at_time gives position, speed and acceleration; the ``jerk`` of the
setpoints is the mean jerk over the control period that follows each sample,
``(a[n+1] - a[n]) · rate`` (0 for the last sample).  As ruckig's jerk is piecewise
constant and bounded by ``max_jerk``, so is this mean.

Units: SI throughout (m, m/s, m/s², m/s³, s); stroke ``D = l - l_min``.

The package, one idea per module: :mod:`~stewart_plan.smoothing.setpoints` (the
containers :class:`KnotStates`, :class:`Setpoints` and its :class:`SmoothingSummary`,
phases, decimation),
:mod:`~stewart_plan.smoothing.targets` (clamping or refusing knot targets, the per-interval
jerk budget), :mod:`~stewart_plan.smoothing.moves` (the ruckig wrapper, homing/parking
transfers), :mod:`~stewart_plan.smoothing.smoother` (:func:`smooth`); the benchmark
:mod:`~stewart_plan.smoothing.benchmark` is imported by ``stewart-plan bench`` only.
"""
from __future__ import annotations

from .setpoints import (PHASE_COMPENSATION, PHASE_HOMING, PHASE_PARKING, PHASES, KnotStates,
                        MoveSummary, Setpoints, SmoothingSummary)
from .smoother import smooth
from .targets import (DEFAULT_JERK_BUDGET, DEFAULT_JERK_FLOOR, DEFAULT_TARGET_TOLERANCE,
                      UnreachableTarget)

__all__ = ["KnotStates", "Setpoints", "SmoothingSummary", "MoveSummary", "smooth",
           "UnreachableTarget", "PHASES", "PHASE_HOMING", "PHASE_COMPENSATION", "PHASE_PARKING"]

"""Feasibility verifier: check any motion against every limit of a platform.

A motion is given either as **poses** (times, upper pose and optionally lower pose, SI)
or as **leg setpoints** (times, strokes ``D = l - l_min`` and optionally leg speeds and
accelerations).  Every limit is checked at every sample:

==============  =====================================  ========  ===========
limit           condition                              SI unit   report unit
==============  =====================================  ========  ===========
``stroke_min``  ``D >= 0``                             m         mm
``stroke_max``  ``D <= stroke``                        m         mm
``psi``         ``|psi| <= platform.psi_limit``        rad       deg
``gamma``       ``|gamma| <= platform.gamma_limit``    rad       deg
``tilt``        ``tilt <= platform.tilt_limit``        rad       deg  (``hardware`` model only)
``speed``       ``|dl/dt| <= max_speed``               m/s       mm/s
``accel``       ``|d2l/dt2| <= max_accel``             m/s^2     mm/s^2
``jerk``        ``|d3l/dt3| <= max_jerk``              m/s^3     mm/s^3
``singularity`` ``conditioning >= min_conditioning``   1         1 (dimensionless)
``push_force``  ``F <= max_push_force``                N         N
``pull_force``  ``F >= -max_pull_force``               N         N
``leg_power``   ``|F dl/dt| <= max_leg_power``         W         W
``total_power`` ``sum(max(P, 0)) <= max_total_power``  W         W  (whole platform, P = F dl/dt)
==============  =====================================  ========  ===========

The :class:`Margin` and :class:`Violation` results carry SI (their ``unit``,
:data:`SI_UNITS`); ``report.json`` and the table carry the report unit (their
``report_unit``, :data:`UNITS`), applied in their ``to_dict`` alone.

The forces ``F`` (positive pushing the joints apart) are those of
:class:`~stewart_plan.dynamics.Dynamics` (payload, legs, gravity, the base's motion in
full) at the poses, their rates and accelerations; a force or power limit the platform
does not set is not checked.  Leg setpoints give them only with the base's motion
(:func:`check_setpoints` ``lower=``): the upper poses are then their forward kinematics.

How derivatives are obtained (rates "come from the data consistently"):

* poses: pose rates and accelerations are derivatives of the five-sample Lagrange
  polynomial through each sample and its neighbours (``stencil_derivative``: exact for
  quartics on any, also irregular, time grid; centred inside, shifted at the two ends),
  rotational DOFs unwrapped first.  Leg speeds and accelerations then come from the
  exact AD Jacobians of :meth:`Kinematics.inverse` applied to those rates.  Callers
  that know the exact rates (the planner) may pass them instead, and a pose CSV may
  carry them (``x_m_s`` … ``base_rz_deg_s2``, :mod:`.pose_rates`; ``plan.csv`` does):
  the stencils' one-sided windows at the two ends err by a fraction of the jerk.
* setpoints: given speeds/accelerations are used as they are; absent ones are
  differences of what is given (speed = ``np.gradient`` of stroke, acceleration = the
  three-point second difference of stroke, or the gradient of the given speed).
* jerk (both kinds): ``np.gradient`` of the leg acceleration.  Of exact accelerations
  (a plan's) it is, at each end, the mean jerk of the end interval and, inside, the mean
  of the two intervals' means: each the leg's jerk somewhere in its interval, so it
  never exceeds the leg's largest jerk over them, also at a knot where a cubic
  B-spline's jerk jumps.

``np.gradient`` (second-order inside, first-order at the ends) is a convex combination
of the chord slopes of the two neighbouring intervals, so by the mean-value theorem it
never exceeds the true extreme of the derivative: on setpoints and for the jerk, finite
differences cannot invent a violation (e.g. at the kinks of a jerk-limited profile);
they can only smooth a sharp peak by O(h^2).  Pose data is usually smooth, and there the
higher-order stencil matters more (the jerk is a third derivative of the positions).

Violation intervals: one :class:`Violation` per maximal run of consecutive samples in
which one leg breaks one limit.  ``t_start_s``/``t_end_s`` are where the margin crosses
zero, linearly interpolated between the last good and the first bad sample (the first /
last sample time when the run touches the start / end of the record).
A margin within ``tolerance`` x (the limit's scale) below zero is not a violation (so
a plan that rides a limit to solver accuracy is not rejected), but its margin is still
reported as computed.
"""
from __future__ import annotations

from .checks import DEFAULT_TOLERANCE, evaluate
from .csv import check_csv, csv_kind, load_motion_csv, load_setpoints_csv
from .poses import check_poses, pose_derivatives
from .report import (LIMITS, SI_UNITS, UNITS, FeasibilityReport, LegTrajectory, Margin, Margins,
                     Violation)
from .setpoints import (check_setpoints, check_setpoints_on_base, compensation_poses,
                        pose_rates_from_legs)

__all__ = ["LIMITS", "SI_UNITS", "UNITS", "LegTrajectory", "Violation", "Margin", "Margins",
           "FeasibilityReport",
           "check_poses", "check_setpoints", "check_setpoints_on_base", "compensation_poses",
           "pose_rates_from_legs",
           "check_csv", "load_motion_csv",
           "load_setpoints_csv", "csv_kind", "pose_derivatives", "evaluate",
           "DEFAULT_TOLERANCE"]

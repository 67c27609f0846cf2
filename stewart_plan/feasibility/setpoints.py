"""Check leg setpoints (strokes, optional speeds and accelerations) against the actuator
limits."""
from __future__ import annotations

from ..files import series6, time_axis
from ..geometry import Platform
from .checks import DEFAULT_TOLERANCE, evaluate, samples_needed
from .derivatives import gradient, second_difference
from .report import FeasibilityReport, LegTrajectory


def check_setpoints(platform: Platform, t, stroke, velocity=None, acceleration=None, *,
                    source=None, tolerance: float = DEFAULT_TOLERANCE) -> FeasibilityReport:
    """Check leg setpoints against the stroke and actuator limits of ``platform``.

    ``t`` (N,) s; ``stroke`` (N, 6) ``D = l - l_min`` in m; ``velocity`` (N, 6) m/s and
    ``acceleration`` (N, 6) m/s^2 optional (absent: differences of what is given).
    Joint angles, tilt and the singularity guard need poses: they are "not checked",
    as is a rate the samples are too few to derive (e.g. any rate of one sample).
    """
    t = time_axis(t, "t", source)
    n = t.size
    D = series6(stroke, n, "stroke", source)
    v = None if velocity is None else series6(velocity, n, "velocity", source)
    a = None if acceleration is None else series6(acceleration, n, "acceleration", source)
    acc_order = 0 if a is not None else (1 if v is not None else 2)
    short = samples_needed(n, {"speed": 0 if v is not None else 1, "accel": acc_order,
                               "jerk": acc_order + 1})
    if n >= 2:
        if a is None:
            a = second_difference(D, t) if v is None else gradient(v, t)
        if v is None:
            v = gradient(D, t)
        jerk = gradient(a, t)
    else:
        jerk = None
    v, a, jerk = (None if k in short else q for k, q in
                  (("speed", v), ("accel", a), ("jerk", jerk)))
    traj = LegTrajectory(t=t, stroke=D, velocity=v, acceleration=a, jerk=jerk,
                         kind="setpoints", samples_needed=tuple(short.items()))
    return evaluate(traj, platform, source=source, tolerance=tolerance)

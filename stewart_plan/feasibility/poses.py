"""Check a motion given as poses: leg quantities from the inverse kinematics."""
from __future__ import annotations

import numpy as np

from ..errors import input_error
from ..files import series6, time_axis
from .checks import DEFAULT_TOLERANCE, evaluate, samples_needed
from .derivatives import gradient, stencil_derivative, stencil_weights, unwrap_angles
from .report import FeasibilityReport, LegTrajectory


def _rates(q, t, rate, acc, name, source, weights, where=None):
    """Pose rate and acceleration: the given ones, else stencil derivatives of the data.

    ``where`` = (lines (N,), the six column names) of a CSV: a derived rate beyond what
    the kinematics takes is then an error naming the line and the column."""
    n = t.size
    if rate is not None:
        rate = series6(rate, n, name + "_rate", source)
    if acc is not None:
        acc = series6(acc, n, name + "_acc", source)
    if rate is None or acc is None:
        u = unwrap_angles(q)
        if rate is None:
            rate = stencil_derivative(u, t, 1, weights)
            _derived_in_range(rate, 1, source, where)
        if acc is None:
            acc = stencil_derivative(u, t, 2, weights)
            _derived_in_range(acc, 2, source, where)
    return rate, acc


def _derived_in_range(d: np.ndarray, order: int, source, where) -> None:
    """Refuse a derivative (N, 6) of CSV poses that the kinematics would refuse, naming
    the line and the column (the samples jump: a unit or a value is wrong)."""
    if where is None:
        return
    from ..kinematics import MAX_POSE_VALUE
    big = np.abs(d) > MAX_POSE_VALUE
    if not big.any():
        return
    lines, names = where
    k, j = map(int, np.argwhere(big)[0])
    what = "rate" if order == 1 else "acceleration"
    unit = ("m" if j < 3 else "rad") + ("/s" if order == 1 else "/s^2")
    raise input_error(f"column '{names[j]}': the samples around this line give "
                      f"{'a' if order == 1 else 'an'} {what} of "
                      f"{d[k, j]:.3g} {unit}, out of range (|{what}| <= {MAX_POSE_VALUE:g} "
                      f"{unit}): the motion jumps", source, int(lines[k]))


def pose_derivatives(t, pose, *, source=None, lines=None, columns=None
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Rate and acceleration (N, 6) of sampled poses (N, 6) on times (N,), by 5-sample
    Lagrange stencils (angles unwrapped first); what :func:`check_poses` uses.

    ``lines`` (N,) and ``columns`` (6 names) of a CSV make a rate beyond the
    kinematics' range an error naming ``source``, the line and the column."""
    t = np.asarray(t, float)
    q = np.asarray(pose, float)
    w = stencil_weights(t) if t.size >= 5 else None
    where = None if lines is None else (lines, columns)
    return _rates(q, t, None, None, "pose", source, w, where)


def check_poses(kin, t, upper, lower=None, *, upper_rate=None, upper_acc=None,
                lower_rate=None, lower_acc=None, source=None,
                tolerance: float = DEFAULT_TOLERANCE, lines=None,
                columns=None) -> FeasibilityReport:
    """Check a motion given as poses against every limit of ``kin.platform``.

    Parameters
    ----------
    kin : Kinematics
    t : (N,) strictly increasing times, s
    upper : (N, 6) upper-platform poses in {abs} (m, rad)
    lower : (N, 6) lower-platform poses, or None for the base at rest at the origin
    upper_rate, upper_acc, lower_rate, lower_acc : optional exact (N, 6) pose rates
        (m/s, rad/s) and accelerations; absent ones are derivatives of the poses
    source : a name for messages and the report (e.g. the CSV path)
    tolerance : margins above ``-tolerance * scale`` count as satisfied (scale = the
        limit value; the stroke for ``stroke_min``)
    lines, columns : of a CSV, for messages: the (N,) line of each sample and the names
        of the upper (then lower) pose columns (6 or 12); a derived rate beyond the
        kinematics' range then names the line and the column
    """
    t = time_axis(t, "t", source)
    n = t.size
    qU = series6(upper, n, "upper", source)
    qB = None if lower is None else series6(lower, n, "lower", source)
    platform = kin.platform
    exact_rate = upper_rate is not None and (qB is None or lower_rate is not None)
    exact_acc = upper_acc is not None and (qB is None or lower_acc is not None)
    orders = {"speed": 0 if exact_rate else 1, "accel": 0 if exact_acc else 2,
              "jerk": 1 if exact_acc else 3}
    short = samples_needed(n, orders)
    if n >= 2:
        weights = stencil_weights(t) if n >= 5 else None
        whereU = whereB = None
        if lines is not None:
            whereU, whereB = (lines, columns[:6]), (lines, columns[6:12])
        rU, aU = _rates(qU, t, upper_rate, upper_acc, "upper", source, weights, whereU)
        if qB is not None:
            rB, aB = _rates(qB, t, lower_rate, lower_acc, "lower", source, weights, whereB)
        else:
            rB = aB = None
            if lower_rate is not None or lower_acc is not None:
                raise input_error("lower-platform rates given without lower poses", source,
                                  key="lower_rate")
        st = kin.inverse(qU, qB, rU, rB, aU, aB)
        vel, acc = st.velocity, st.acceleration
        jerk = gradient(acc, t)
    else:   # one sample: no rate at all (given rates too: the jerk needs two)
        st = kin.inverse(qU, qB)
        vel = acc = jerk = None
        short = {k: max(2, d + 1) for k, d in orders.items()}
    vel, acc, jerk = (None if k in short else q for k, q in
                      (("speed", vel), ("accel", acc), ("jerk", jerk)))
    traj = LegTrajectory(t=t, stroke=st.stroke, velocity=vel, acceleration=acc, jerk=jerk,
                         psi=st.psi, gamma=st.gamma, tilt=st.tilt,
                         conditioning=st.conditioning, kind="poses",
                         samples_needed=tuple(short.items()))
    return evaluate(traj, platform, source=source, tolerance=tolerance)

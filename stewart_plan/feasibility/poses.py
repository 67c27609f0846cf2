"""Check a motion given as poses: leg quantities from the inverse kinematics."""
from __future__ import annotations

import numpy as np

from ..errors import input_error
from ..files import series6, time_axis
from .checks import DEFAULT_TOLERANCE, evaluate, samples_needed
from .derivatives import gradient, stencil_derivative, stencil_weights, unwrap_angles
from .report import FeasibilityReport, LegTrajectory


def _rates(q, t, rate, acc, name, source, weights):
    """Pose rate and acceleration: the given ones, else stencil derivatives of the data."""
    n = t.size
    if rate is not None:
        rate = series6(rate, n, name + "_rate", source)
    if acc is not None:
        acc = series6(acc, n, name + "_acc", source)
    if rate is None or acc is None:
        u = unwrap_angles(q)
        if rate is None:
            rate = stencil_derivative(u, t, 1, weights)
        if acc is None:
            acc = stencil_derivative(u, t, 2, weights)
    return rate, acc


def pose_derivatives(t, pose) -> tuple[np.ndarray, np.ndarray]:
    """Rate and acceleration (N, 6) of sampled poses (N, 6) on times (N,), by 5-sample
    Lagrange stencils (angles unwrapped first); what :func:`check_poses` uses."""
    t = np.asarray(t, float)
    q = np.asarray(pose, float)
    w = stencil_weights(t) if t.size >= 5 else None
    return _rates(q, t, None, None, "pose", None, w)


def check_poses(kin, t, upper, lower=None, *, upper_rate=None, upper_acc=None,
                lower_rate=None, lower_acc=None, source=None,
                tolerance: float = DEFAULT_TOLERANCE) -> FeasibilityReport:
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
        rU, aU = _rates(qU, t, upper_rate, upper_acc, "upper", source, weights)
        if qB is not None:
            rB, aB = _rates(qB, t, lower_rate, lower_acc, "lower", source, weights)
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
                         conditioning=st.conditioning, kind="poses", samples_needed=short)
    return evaluate(traj, platform, source=source, tolerance=tolerance)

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


def dynamics_for(platform, dynamics=None):
    """The :class:`~stewart_plan.dynamics.Dynamics` a check computes forces with:
    ``dynamics`` when given, else one of ``platform`` without payload when it sets a
    force or power limit, else None (no forces: those limits are not checked)."""
    if dynamics is not None:
        if dynamics.platform != platform:
            raise input_error("the dynamics belong to another platform than the "
                              "kinematics", key="dynamics")
        return dynamics
    if all(getattr(platform, k) is None for k in ("max_push_force", "max_pull_force",
                                                  "max_leg_power", "max_total_power")):
        return None
    from ..dynamics import Dynamics
    return Dynamics(platform)


def loads_of(dyn, qU, qB, rU, rB, aU, aB) -> dict:
    """``force``, ``power``, ``total_power`` of a trajectory (None without ``dyn``)."""
    if dyn is None:
        return {}
    ld = dyn.loads(qU, qB, rU, rB, aU, aB)
    return {"force": ld.force, "power": ld.power, "total_power": ld.total_power}


def dynamics_info(dyn) -> dict | None:
    """What the forces of a check were computed with, for ``report.json``."""
    if dyn is None:
        return None
    return {"payload": dyn.payload.to_dict(), "gravity_m_s2": dyn.gravity}


def check_poses(kin, t, upper, lower=None, *, upper_rate=None, upper_acc=None,
                lower_rate=None, lower_acc=None, source=None,
                tolerance: float = DEFAULT_TOLERANCE, lines=None,
                columns=None, dynamics=None) -> FeasibilityReport:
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
    dynamics : a :class:`~stewart_plan.dynamics.Dynamics` of ``kin.platform`` (its
        payload and gravity) for the force and power limits; None: the platform's legs
        without payload when it sets such a limit (:func:`dynamics_for`)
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
    for k in ("push_force", "pull_force", "leg_power", "total_power"):
        orders[k] = orders["accel"]     # the forces need the pose accelerations
    short = samples_needed(n, orders)
    dyn = dynamics_for(platform, dynamics)
    loads = {}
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
        if "accel" not in short:
            loads = loads_of(dyn, qU, qB, rU, rB, aU, aB)
    else:   # one sample: no rate at all (given rates too: the jerk needs two)
        st = kin.inverse(qU, qB)
        vel = acc = jerk = None
        short = {k: max(2, d + 1) for k, d in orders.items()}
    vel, acc, jerk = (None if k in short else q for k, q in
                      (("speed", vel), ("accel", acc), ("jerk", jerk)))
    traj = LegTrajectory(t=t, stroke=st.stroke, velocity=vel, acceleration=acc, jerk=jerk,
                         psi=st.psi, gamma=st.gamma, tilt=st.tilt,
                         conditioning=st.conditioning, kind="poses", samples_needed=short,
                         **loads)
    return evaluate(traj, platform, source=source, tolerance=tolerance,
                    dynamics=dynamics_info(dyn) if loads else None)

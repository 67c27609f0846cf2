"""Check leg setpoints (strokes, optional speeds and accelerations) against the actuator
limits, and, given the base's motion, against every limit: the forward kinematics gives
the upper poses, their rates and accelerations follow exactly from the leg speeds and
accelerations."""
from __future__ import annotations

import numpy as np

from ..errors import SolverError, input_error
from ..files import series6, time_axis
from ..geometry import Platform
from .checks import DEFAULT_TOLERANCE, evaluate, samples_needed
from .derivatives import gradient, second_difference
from .poses import dynamics_for, dynamics_info, loads_of
from .report import FeasibilityReport, LegTrajectory


def check_setpoints(platform: Platform, t, stroke, velocity=None, acceleration=None, *,
                    source=None, tolerance: float = DEFAULT_TOLERANCE, lower=None,
                    lower_rate=None, lower_acc=None, pose_index=None, upper=None,
                    kin=None, dynamics=None) -> FeasibilityReport:
    """Check leg setpoints against the limits of ``platform``.

    ``t`` (N,) s; ``stroke`` (N, 6) ``D = l - l_min`` in m; ``velocity`` (N, 6) m/s and
    ``acceleration`` (N, 6) m/s^2 optional (absent: differences of what is given).

    Without ``lower`` the joint angles, tilt, singularity guard and forces need poses:
    they are "not checked", as is a rate the samples are too few to derive.

    With the base's motion, ``lower`` (M, 6) poses in {abs} (m, rad) and optionally
    ``lower_rate``, ``lower_acc`` (M, 6) (absent: zero) at the samples ``pose_index``
    (M,) (None: all N), those limits are checked at those samples: the upper poses are
    the forward kinematics of the lengths (or ``upper`` (M, 6) when the caller has them),
    their rates ``J_U^-1 (v - J_B q_B')`` and accelerations
    ``J_U^-1 (a - J_B q_B'' - J' q')`` from the leg speeds and accelerations, and the
    forces those of ``dynamics`` (:func:`~stewart_plan.feasibility.poses.dynamics_for`).
    ``kin``: a :class:`~stewart_plan.kinematics.Kinematics` of ``platform`` (built when
    absent).
    """
    t = time_axis(t, "t", source)
    n = t.size
    D = series6(stroke, n, "stroke", source)
    v = None if velocity is None else series6(velocity, n, "velocity", source)
    a = None if acceleration is None else series6(acceleration, n, "acceleration", source)
    acc_order = 0 if a is not None else (1 if v is not None else 2)
    orders = {"speed": 0 if v is not None else 1, "accel": acc_order, "jerk": acc_order + 1}
    if lower is not None:
        for k in ("push_force", "pull_force", "leg_power", "total_power"):
            orders[k] = acc_order
    short = samples_needed(n, orders)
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
    poses, dyn = {}, None
    if lower is not None:
        poses, dyn = _pose_quantities(platform, t, D, v, a, lower, lower_rate, lower_acc,
                                      pose_index, upper, kin, dynamics, source)
    traj = LegTrajectory(t=t, stroke=D, velocity=v, acceleration=a, jerk=jerk,
                         kind="setpoints", samples_needed=tuple(short.items()), **poses)
    return evaluate(traj, platform, source=source, tolerance=tolerance,
                    dynamics=dynamics_info(dyn) if "force" in poses else None)


def _pose_quantities(platform, t, D, v, a, lower, lower_rate, lower_acc, pose_index, upper,
                     kin, dynamics, source) -> tuple[dict, object]:
    """The LegTrajectory fields of the poses (joint angles, conditioning, forces) at the
    samples ``pose_index``, and the dynamics used."""
    n = t.size
    if pose_index is None:
        idx = np.arange(n)
    else:
        idx = np.asarray(pose_index)
        if idx.ndim != 1 or idx.size == 0 or idx.dtype.kind not in "iu" \
                or idx.min() < 0 or idx.max() >= n or np.any(np.diff(idx) <= 0):
            raise input_error("expected increasing sample indices within the setpoints",
                              source, key="pose_index")
    m = idx.size
    qB = series6(lower, m, "lower", source)
    rB = np.zeros((m, 6)) if lower_rate is None else series6(lower_rate, m, "lower_rate",
                                                              source)
    aB = np.zeros((m, 6)) if lower_acc is None else series6(lower_acc, m, "lower_acc", source)
    if kin is None:
        from ..kinematics import Kinematics
        kin = Kinematics(platform)
    elif kin.platform != platform:
        raise input_error("the kinematics belong to another platform", key="kin")
    if upper is None:
        try:
            qU = kin.forward(D[idx] + platform.min_length, qB)
        except SolverError as exc:
            raise input_error(f"the leg lengths and the base's motion give no upper pose "
                              f"({exc})", source) from None
    else:
        qU = series6(upper, m, "upper", source)
    st = kin.inverse(qU, qB)
    out = {"psi": st.psi, "gamma": st.gamma, "tilt": st.tilt,
           "conditioning": st.conditioning}
    if pose_index is not None and m < n:
        out["pose_index"] = idx
    dyn = dynamics_for(platform, dynamics)
    if dyn is not None and v is not None and a is not None:
        rU, aU = pose_rates_from_legs(kin, qU, qB, rB, aB, v[idx], a[idx], states=st)
        out.update(loads_of(dyn, qU, qB, rU, rB, aU, aB))
    return out, dyn


def pose_rates_from_legs(kin, upper, lower, lower_rate, lower_acc, velocity, acceleration,
                         states=None) -> tuple[np.ndarray, np.ndarray]:
    """The upper pose's rates and accelerations (M, 6) SI that the legs' speeds
    ``velocity`` and accelerations ``acceleration`` (M, 6) m/s, m/s² give at the poses
    ``upper`` over the base at ``lower`` moving at ``lower_rate``, ``lower_acc`` (M, 6):
    J_U q_U' = l' - J_B q_B', and l'' = J_U q_U'' + J_B q_B'' + (J' q')(q'), the last
    term the legs' accelerations at zero pose accelerations.  NaN at a singular pose.
    ``states``: ``kin.inverse(upper, lower)`` when already computed."""
    st = kin.inverse(upper, lower) if states is None else states
    m = np.shape(upper)[0]
    JU, JB = st.jacobian_upper, st.jacobian_lower
    rU = _solve(JU, velocity - np.einsum("nij,nj->ni", JB, lower_rate))
    jdq = kin.inverse(upper, lower, rU, lower_rate, np.zeros((m, 6)),
                      np.zeros((m, 6))).acceleration
    aU = _solve(JU, acceleration - np.einsum("nij,nj->ni", JB, lower_acc) - jdq)
    return rU, aU


def compensation_poses(kin, t, stroke, knot_t, knot_upper, base_at):
    """The setpoints' poses over the compensation phase ``knot_t[0] <= t <= knot_t[-1]``
    (homing and parking lie outside it, where the base's motion is not given).

    ``t`` (N,) s and ``stroke`` (N, 6) m: the setpoints; ``knot_t`` (K,) s and
    ``knot_upper`` (K, 6) the plan's knots, interpolated as the forward kinematics'
    starting guess; ``base_at(ts)`` the base's motion at times (M,) s, an object with
    ``pose``, ``rate`` and ``acc`` (M, 6) SI.  Returns (``idx`` (M,) the setpoints'
    indices, the base's motion there, the upper world poses (M, 6) the strokes give on
    it by forward kinematics)."""
    t = np.asarray(t, float)
    inside = (t >= knot_t[0] - 1e-12) & (t <= knot_t[-1] + 1e-12)
    idx = np.flatnonzero(inside)
    base = base_at(t[idx])
    guess = np.column_stack([np.interp(t[idx], knot_t, knot_upper[:, j]) for j in range(6)])
    length = np.asarray(stroke)[idx] + kin.platform.min_length
    return idx, base, kin.forward(length, base.pose, guess=guess)


def check_setpoints_on_base(kin, t, stroke, velocity, acceleration, knot_t, knot_upper,
                            base_at, dynamics=None):
    """:func:`check_setpoints` of setpoints at the controller rate with the base's motion:
    the joint angles, the singularity guard and the forces at every tick of the
    compensation phase, through the forward kinematics of the strokes on the base
    (:func:`compensation_poses`, same arguments).  ``dynamics`` as in
    :func:`check_setpoints`.  Returns (``t`` (M,) s of those ticks, the upper poses there
    (M, 6), the :class:`FeasibilityReport`)."""
    idx, base, upper = compensation_poses(kin, t, stroke, knot_t, knot_upper, base_at)
    report = check_setpoints(kin.platform, t, stroke, velocity, acceleration,
                             source="setpoints", lower=base.pose, lower_rate=base.rate,
                             lower_acc=base.acc, pose_index=idx, upper=upper, kin=kin,
                             dynamics=dynamics)
    return np.asarray(t, float)[idx], upper, report


def _solve(J: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x (M, 6) with J x = b for (M, 6, 6) J; NaN at a singular J (the singularity guard
    reports that sample, and a NaN force counts as breaking its limits)."""
    cond = np.linalg.cond(J)
    ok = np.isfinite(cond) & (cond < 1e14)
    x = np.full(b.shape, np.nan)
    if ok.any():
        x[ok] = np.linalg.solve(J[ok], b[ok][..., None])[..., 0]
    return x

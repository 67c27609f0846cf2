"""Independent tests of the motion-compensation planner.

Every figure is checked against something the planner does not compute itself: the
analytic heave range of the paper's platform (l = sqrt(z^2 + chord^2)), a per-knot
projection of the reference onto the pose constraints (scipy SLSQP), recomputed leg
states from ``Kinematics.inverse``, ``feasibility.check_poses`` and finite differences.
Horizons are short (8-10 s at dt = 0.02 s) so the file runs in well under a minute.
"""
from __future__ import annotations

import logging
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import minimize

from stewart_plan import feasibility, motion, planner
from stewart_plan.errors import StewartInputError
from stewart_plan.geometry import DEG, Platform
from stewart_plan.kinematics import Kinematics
from stewart_plan.planner import PlannerOptions

DT = 0.02
#: SI -> the planner's cost units (mm, deg), where the default weights are 1
TO_MM_DEG = np.array([1e3, 1e3, 1e3, 1 / DEG, 1 / DEG, 1 / DEG])


# --------------------------------------------------------------------------- helpers

def grid(duration: float, dt: float = DT) -> np.ndarray:
    return np.arange(int(round(duration / dt)) + 1) * dt


def smoothstep(t: np.ndarray, t_ramp: float):
    """Quintic ramp 0 -> 1 over [0, t_ramp] with its exact first two derivatives."""
    s = np.clip(t / t_ramp, 0.0, 1.0)
    inside = t < t_ramp
    r = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
    dr = (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / t_ramp * inside
    ddr = (60 * s - 180 * s ** 2 + 120 * s ** 3) / t_ramp ** 2 * inside
    return r[:, None], dr[:, None], ddr[:, None]


def ramped(traj, t_ramp: float):
    """A base motion faded in over ``t_ramp`` s (product rule), so the start is at rest."""
    r, dr, ddr = smoothstep(traj.t, t_ramp)
    return SimpleNamespace(t=np.asarray(traj.t), pose=r * traj.pose,
                           rate=dr * traj.pose + r * traj.rate,
                           acc=ddr * traj.pose + 2 * dr * traj.rate + r * traj.acc)


def sine(t, dof, amplitude, period, phase=0.0):
    return motion.Sines(((dof, amplitude, period, phase),)).evaluate(t)


def hold(t, platform):
    return planner.hold_reference(t, platform.home_pose())


def assert_every_limit(kin: Kinematics, plan, base) -> None:
    """Every limit, checked three ways: check_poses with the plan's exact rates, check_poses
    with rates from finite differences of the poses only, and direct comparisons of the
    leg states recomputed here with Kinematics.inverse."""
    p = kin.platform
    t = plan.t
    dt = t[1] - t[0]
    exact = feasibility.check_poses(kin, t, plan.upper, base.pose, upper_rate=plan.upper_rate,
                                    upper_acc=plan.upper_acc, lower_rate=base.rate,
                                    lower_acc=base.acc)
    assert exact.feasible, exact.table()
    fd = feasibility.check_poses(kin, t, plan.upper, base.pose)
    # the third derivative by one-sided stencils is unreliable at the two ends, where a
    # start transient has jerk near the limit: only there may the estimate overshoot
    edge = 3 * dt
    bad = [v for v in fd.violations if not (v.limit == "jerk" and (v.t_end_s <= t[0] + edge
                                                                   or v.t_start_s >= t[-1] - edge))]
    # A fitted second derivative of a C2 spline whose jerk jumps by up to 2 max_jerk at a
    # knot is off by up to about dt * max_jerk / 3: an acceleration riding its limit (minus
    # the 1 % margin) can read a little beyond it.  Anything more is a real break.
    acc_tol = dt * p.max_jerk / 3                                    # m/s^2
    bad = [v for v in bad if not (v.limit == "accel"
                                  and abs(v.worst) <= p.max_accel + acc_tol)]
    assert not bad, fd.table()
    st = kin.inverse(plan.upper, base.pose, plan.upper_rate, base.rate, plan.upper_acc,
                     base.acc)
    eps = 1e-9
    assert st.stroke.min() >= -eps and st.stroke.max() <= p.stroke + eps
    assert np.abs(st.psi).max() <= p.psi_limit + eps
    assert np.abs(st.gamma).max() <= p.gamma_limit + eps
    if p.tilt_limit is not None:
        assert st.tilt.max() <= p.tilt_limit + eps
    assert st.conditioning.min() >= p.min_conditioning
    assert np.abs(st.velocity).max() <= p.max_speed * (1 + eps)
    assert np.abs(st.acceleration).max() <= p.max_accel * (1 + eps)
    # the spline's leg jerk between knots: difference of the exact accelerations
    assert np.abs(np.diff(st.acceleration, axis=0)).max() / dt <= p.max_jerk * (1 + 1e-6)
    # the plan's own leg states are the ones recomputed here
    np.testing.assert_allclose(plan.legs.length, st.length, atol=1e-12)
    np.testing.assert_allclose(plan.legs.velocity, st.velocity, atol=1e-10)
    # leg speeds include the base's own motion: compare with d(length)/dt by differences
    fd_speed = np.gradient(st.length, dt, axis=0)[1:-1]
    scale = np.abs(st.acceleration).max() + p.max_accel
    assert np.abs(fd_speed - st.velocity[1:-1]).max() <= scale * dt


def assert_c2(plan) -> None:
    """upper_rate / upper_acc are the derivatives of upper (hold references only).

    For a C2 piecewise cubic with jerk J per interval, the central difference of the pose
    differs from the rate by at most J dt^2 / 6 and that of the rate from the acceleration
    by at most J dt / 2; a jump anywhere (e.g. at a receding-horizon join) breaks this.
    """
    dt = plan.t[1] - plan.t[0]
    J = np.abs(np.diff(plan.upper_acc, axis=0)).max(axis=0) / dt + 1e-12   # per DOF
    fd_rate = (plan.upper[2:] - plan.upper[:-2]) / (2 * dt)
    fd_acc = (plan.upper_rate[2:] - plan.upper_rate[:-2]) / (2 * dt)
    assert np.all(np.abs(fd_rate - plan.upper_rate[1:-1]) <= J * dt ** 2 / 6 * (1 + 1e-6) + 1e-12)
    assert np.all(np.abs(fd_acc - plan.upper_acc[1:-1]) <= J * dt / 2 * (1 + 1e-6) + 1e-12)


def heave_clip_bound(platform: Platform, base_z: np.ndarray) -> np.ndarray:
    """Pointwise lower bound (m) of the heave residual, upper held at home, base heaving.

    At zero rotation every leg i spans the horizontal chord c_i between its anchors, so
    leg length l_i = sqrt(h^2 + c_i^2) at relative height h: h is reachable with every
    leg in [l_min, l_min + S] for h in [max_i sqrt(l_min^2 - c_i^2), min_i sqrt(l_max^2 -
    c_i^2)].  The bound is how far the needed h = z_home - z_base lies outside.
    """
    def pts(r, a):
        a = np.asarray(a)
        return r * np.stack([np.cos(a), np.sin(a)], axis=1)
    c = np.linalg.norm(pts(platform.radius_upper, platform.anchors_upper)
                       - pts(platform.radius_lower, platform.anchors_lower), axis=1)
    lmin, lmax = platform.min_length, platform.min_length + platform.stroke
    h_lo = np.max(np.sqrt(lmin ** 2 - c ** 2))
    h_hi = np.min(np.sqrt(lmax ** 2 - c ** 2))
    h = platform.home_pose()[2] - base_z
    return np.maximum(0.0, np.maximum(h_lo - h, h - h_hi))


def projection_bound(kin: Kinematics, ref_pose: np.ndarray, base_pose: np.ndarray) -> np.ndarray:
    """Per knot, the least weighted squared deviation (mm^2 + deg^2, default weights) from
    the reference that brings stroke, psi and gamma within limits (no margins), by SLSQP.

    Any plan keeping those limits at the knots costs at least this at each knot, so the
    sum is a lower bound of the plan's deviation cost (speed limits make it loose).
    """
    p = kin.platform
    lo = np.r_[np.zeros(6), -p.psi_limit * np.ones(6), -p.gamma_limit * np.ones(6)]
    hi = np.r_[p.stroke * np.ones(6), p.psi_limit * np.ones(6), p.gamma_limit * np.ones(6)]
    legs = kin.legs(ref_pose, base_pose)
    g_all = np.hstack([legs.stroke, legs.psi, legs.gamma])
    bad = np.any((g_all < lo) | (g_all > hi), axis=1)
    out = np.zeros(ref_pose.shape[0])
    for k in np.flatnonzero(bad):
        r, b = ref_pose[k], base_pose[k]

        def g(x):
            s = kin.legs(r + x / TO_MM_DEG, b)
            v = np.r_[s.stroke, s.psi, s.gamma]
            return np.r_[v - lo, hi - v]

        x0 = np.zeros(6)
        for attempt in range(3):   # SLSQP's line search sometimes stalls: restart there
            # bounds (500 mm, 500 deg: far beyond any answer) keep SLSQP's first step on
            # the platform: scipy >= 1.16 (the C SLSQP) jumped to 1e9 mm here without
            res = minimize(lambda x: x @ x, x0, jac=lambda x: 2 * x,
                           constraints=[{"type": "ineq", "fun": g}], method="SLSQP",
                           bounds=[(-500.0, 500.0)] * 6,
                           options={"ftol": 1e-10, "maxiter": 300})
            if res.success:
                break
            x0 = res.x
        assert res.success, res.message
        assert g(res.x).min() >= -1e-7
        out[k] = res.fun
    return out


def deviation_cost(plan) -> np.ndarray:
    """Per-knot weighted squared deviation of a plan (default weights)."""
    return np.sum((plan.residual * TO_MM_DEG) ** 2, axis=1)


def assert_optimal(kin: Kinematics, plan, base, ref) -> None:
    """``plan`` (the SQP's) is the optimum of its problem: IPOPT, an independent solver,
    converges on the same problem to a plan that keeps every limit too, and the two
    deviation costs agree within a relative 1e-4 (both solvers converge to a relative
    cost change far below that)."""
    other = planner.plan_motion(kin, base, ref, PlannerOptions(solver="ipopt", max_iter=200))
    assert plan.solver.success and other.solver.success, other.solver.text
    assert_every_limit(kin, other, base)
    a, b = deviation_cost(plan).sum(), deviation_cost(other).sum()
    assert abs(a - b) <= 1e-4 * b, (a, b)


# --------------------------------------------------------------------------- fixtures

@pytest.fixture(scope="module")
def heave_case(kin):
    """Heave 100 mm at 6 s (beyond the +-76 mm stroke range), faded in over 2.5 s."""
    t = grid(8.0)
    base = ramped(sine(t, "z", 0.100, 6.0), 2.5)
    ref = hold(t, kin.platform)
    return SimpleNamespace(t=t, base=base, ref=ref, plan=planner.plan_motion(kin, base, ref))


# --------------------------------------------------------------------------- 1. exact

@pytest.mark.parametrize("case", ["heave_roll_sines", "sea_state"])
def test_within_reach_is_exact_cancellation(kin, case):
    p = kin.platform
    t = grid(6.0, 0.01)
    if case == "heave_roll_sines":
        base = motion.Sines((("z", 0.020, 4.0, 0.0), ("rx", 3 * DEG, 5.0, 0.3),
                             ("ry", 2 * DEG, 7.0, 1.0))).evaluate(t)
    else:   # the default problem's small model-scale sea
        base = motion.SeaState(0.35, 9.0, heading_deg=150.0, seed=7, scale=10.0).evaluate(t)
    ref = hold(t, p)
    # within reach: the exact inversion keeps every limit (independent premise)
    pre = feasibility.check_poses(kin, t, ref.pose, base.pose, upper_rate=ref.rate,
                                  upper_acc=ref.acc, lower_rate=base.rate, lower_acc=base.acc)
    assert pre.feasible
    plan = planner.plan_motion(kin, base, ref)
    assert np.abs(plan.upper[:, :3] - ref.pose[:, :3]).max() <= 1e-6
    assert np.abs(plan.upper[:, 3:] - ref.pose[:, 3:]).max() <= 1e-5
    assert np.abs(plan.upper_rate - ref.rate).max() <= 1e-6
    assert plan.compensated
    stats = plan.residual_stats()
    assert [d.key for d in stats.dofs] == ["x_mm", "y_mm", "z_mm", "rx_deg", "ry_deg", "rz_deg"]
    assert not stats.partial and not any(d.intervals for d in stats.dofs)
    # the legs are the exact inversion of the reference on the moving base
    np.testing.assert_allclose(plan.legs.length, kin.legs(ref.pose, base.pose).length,
                               atol=1e-9)
    assert_every_limit(kin, plan, base)


def test_initial_state_is_honoured_then_reference_met(kin):
    """A given start (5 mm below home, at rest) is the plan's first state exactly, and the
    plan joins the reference once the start transient is over."""
    p = kin.platform
    t = grid(6.0)
    base = sine(t, "z", 0.010, 4.0)
    ref = hold(t, p)
    y0 = np.concatenate([p.home_pose() - np.array([0, 0, 0.005, 0, 0, 0]), np.zeros(12)])
    plan = planner.plan_motion(kin, base, ref, initial=y0)
    np.testing.assert_allclose(plan.upper[0], y0[:6], atol=1e-12)
    np.testing.assert_allclose(plan.upper_rate[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(plan.upper_acc[0], 0.0, atol=1e-12)
    late = plan.t > 3.0
    assert np.abs(plan.residual[late]).max() <= 1e-6
    assert not plan.compensated   # the start itself is off the reference
    assert_every_limit(kin, plan, base)
    assert_c2(plan)


def test_infeasible_start_is_a_clear_input_error(kin):
    p = kin.platform
    t = grid(2.0)
    base = sine(t, "z", 0.100, 4.0, phase=math.pi / 2)   # 100 mm up at t = 0
    with pytest.raises(StewartInputError, match=r"initial.*out of reach.*leg \d"):
        planner.plan_motion(kin, base, hold(t, p), initial="reference")


def test_iteration_limit_still_answers_with_a_limit_keeping_plan(kin, heave_case, caplog):
    """Iterations running out is not an error: the answer is the best limit-keeping
    iterate (or riding the base at home), with the solvers' statuses in the report."""
    c = heave_case
    with caplog.at_level(logging.DEBUG, logger="stewart_plan.planner.sqp"):
        plan = planner.plan_motion(kin, c.base, c.ref, PlannerOptions(dt=DT, max_iter=1))
    assert "sqp end: Maximum_Iterations_Exceeded" in caplog.text   # debug lines by logging
    # the fallback layers say which solver failed and why, in order
    limit = planner.SolverStatus.ITERATION_LIMIT
    assert plan.solver.fallbacks == (("sqp", limit), ("ipopt", limit))
    assert plan.solver.status in (planner.SolverStatus.BEST_ITERATE,
                                  planner.SolverStatus.NO_FEASIBLE_ITERATE)
    s = plan.solver
    assert s.success is False and s.feasible is True
    assert "Maximum_Iterations" in s.text or "Iterations" in s.text, s.text
    assert "sqp" in s.text and "ipopt" in s.text
    assert np.all(np.isfinite(plan.upper)) and np.all(np.isfinite(plan.legs.acceleration))
    assert_every_limit(kin, plan, c.base)


def test_bad_arrays_are_input_errors(kin):
    t = grid(1.0)
    base = sine(t, "z", 0.01, 2.0)
    ref = hold(t, kin.platform)
    short = SimpleNamespace(pose=base.pose[:-1], rate=base.rate[:-1], acc=base.acc[:-1])
    with pytest.raises(StewartInputError, match="shape"):
        planner.plan_motion(kin, short, ref)
    nan = SimpleNamespace(pose=base.pose.copy(), rate=base.rate, acc=base.acc)
    nan.pose[3, 2] = np.nan
    with pytest.raises(StewartInputError, match="NaN"):
        planner.plan_motion(kin, nan, ref)
    with pytest.raises(StewartInputError, match="two knots"):
        planner.plan_motion(kin, SimpleNamespace(pose=base.pose[:1], rate=base.rate[:1],
                                                 acc=base.acc[:1]), hold(t[:1], kin.platform))


# --------------------------------------------------------------------------- 2. beyond

def test_heave_beyond_stroke_keeps_limits_near_clip_bound(kin, heave_case):
    c = heave_case
    p = kin.platform
    plan = c.plan
    assert plan.solver.success and plan.solver.iterations > 0
    assert not plan.compensated
    assert_every_limit(kin, plan, c.base)
    assert_c2(plan)
    bound = heave_clip_bound(p, c.base.pose[:, 2])
    assert bound.max() > 0.020          # premise: really beyond the stroke (> 20 mm)
    rms_plan = math.sqrt(np.mean(plan.residual[:, 2] ** 2))
    rms_bound = math.sqrt(np.mean(bound ** 2))
    assert rms_plan >= rms_bound * (1.0 - 1e-9)       # no plan keeps the stroke with less
    assert_optimal(kin, plan, c.base, c.ref)
    # the residual is where the bound is: nowhere far from it
    assert np.abs(plan.residual[:, 2]).max() <= bound.max() + 0.005
    # and no other DOF is used for pure heave beyond 1 um / 1e-3 deg
    assert np.abs(plan.residual[:, [0, 1]]).max() <= 1e-6
    assert np.abs(plan.residual[:, 3:]).max() <= 1e-3 * DEG
    # the SLSQP projection bound (all six DOFs free) agrees with the analytic clip bound
    proj = projection_bound(kin, c.ref.pose, c.base.pose)
    np.testing.assert_allclose(np.sqrt(proj), bound * 1e3, atol=1e-3)


def test_roll_beyond_joint_limits_keeps_psi_gamma(kin):
    p = kin.platform
    t = grid(8.0)
    base = ramped(sine(t, "rx", 18 * DEG, 6.0), 2.5)      # envelope is ~13.76 deg
    ref = hold(t, p)
    pre = kin.legs(ref.pose, base.pose)
    assert max(np.abs(pre.psi).max(), np.abs(pre.gamma).max()) > p.psi_limit + 2 * DEG
    plan = planner.plan_motion(kin, base, ref)
    assert not plan.compensated
    assert_every_limit(kin, plan, base)
    assert_c2(plan)
    # the best possible: no less than the per-knot projection lower bound, and the
    # optimum an independent solver finds
    lb = projection_bound(kin, ref.pose, base.pose)
    assert deviation_cost(plan).sum() >= lb.sum() * (1.0 - 1e-6)
    assert_optimal(kin, plan, base, ref)


@pytest.mark.slow
def test_sea_state_beyond_envelope_keeps_every_limit(kin):
    """6-DOF irregular sea (JONSWAP Hs 0.45 m, Tp 12 s, 1:2 model scale): the exact
    inversion breaks the stroke by ~44 mm and the leg speed by ~20 %."""
    p = kin.platform
    t = grid(10.0)
    base = ramped(motion.SeaState(0.45, 12.0, seed=6, scale=2.0).evaluate(t), 2.0)
    ref = hold(t, p)
    pre = kin.inverse(ref.pose, base.pose, ref.rate, base.rate, ref.acc, base.acc)
    assert pre.stroke.min() < -0.02 and pre.stroke.max() > p.stroke + 0.02
    assert np.abs(pre.velocity).max() > p.max_speed
    assert np.all(np.abs(base.pose[:, :3]).max(axis=0) > 0.002)    # all six DOFs move
    plan = planner.plan_motion(kin, base, ref)
    assert not plan.compensated
    assert_every_limit(kin, plan, base)
    assert_c2(plan)
    lb = projection_bound(kin, ref.pose, base.pose)
    assert deviation_cost(plan).sum() >= lb.sum() * (1.0 - 1e-6)
    assert_optimal(kin, plan, base, ref)


def test_hardware_joint_model_keeps_tilt(kin):
    """Under the hardware model the spherical-joint tilt is a limit too."""
    p = Platform.paper().with_joint_model("hardware")
    k = Kinematics(p)
    t = grid(6.0)
    base = ramped(sine(t, "x", 0.160, 6.0), 2.0)     # surge envelope: +126 / -158 mm
    ref = hold(t, p)
    pre = k.legs(ref.pose, base.pose)
    assert pre.tilt.max() > p.tilt_limit + 2 * DEG       # premise: tilt is what breaks
    assert np.abs(pre.psi).max() < p.psi_limit and np.abs(pre.gamma).max() < p.gamma_limit
    plan = planner.plan_motion(k, base, ref)
    assert_every_limit(k, plan, base)


def test_singularity_guard_is_kept(kin):
    """Yaw of the base up to 60 deg: the conditioning of exact inversion falls to 0.087
    (0.132 at home); with a guard of 0.10 the plan must give up some yaw compensation."""
    t = grid(8.0)
    base = ramped(sine(t, "rz", 60 * DEG, 8.0), 2.0)
    ref = hold(t, kin.platform)
    cond = kin.inverse(ref.pose, base.pose).conditioning
    guard = 0.10
    assert cond.min() < guard < cond[0]          # exact inversion breaks it, the start not
    p = Platform.paper(min_conditioning=guard)
    k = Kinematics(p)
    plan = planner.plan_motion(k, base, ref)
    assert_every_limit(k, plan, base)
    assert k.inverse(plan.upper, plan.base).conditioning.min() >= guard
    assert not plan.compensated


# --------------------------------------------------------------------------- 3. receding

def test_receding_horizon_matches_single_shot(kin, heave_case):
    """4 s windows every 2 s against the single 8 s solve.

    Tolerance 1e-3 mm on the pose (measured ~3e-5 mm): the look-ahead (>= 2 s) is far
    longer than the time over which a deviation affects the cost (the jerk weight's
    tau = 0.02 s and the 1.5 s buffers), so the windows see the same optimum; what
    remains is IPOPT's tolerance (1e-8) in each window.
    """
    c = heave_case
    rh = planner.plan_motion(kin, c.base, c.ref, PlannerOptions(dt=DT, horizon=4.0, step=2.0))
    assert rh.solver.windows_solved >= 3
    np.testing.assert_allclose(rh.upper, c.plan.upper, atol=1e-6)
    np.testing.assert_allclose(rh.upper_rate, c.plan.upper_rate, atol=1e-4)
    r1 = math.sqrt(np.mean(rh.residual[:, 2] ** 2))
    r0 = math.sqrt(np.mean(c.plan.residual[:, 2] ** 2))
    assert abs(r1 - r0) <= 1e-3 * r0
    assert_every_limit(kin, rh, c.base)
    # continuity everywhere, so also at the joins (t = 2, 4, 6 s)
    assert_c2(rh)
    joins = [int(round(s / DT)) for s in (2.0, 4.0, 6.0)]
    J = rh.platform.max_jerk
    legs_a = rh.legs.acceleration
    for k in joins:
        for s in range(k - 1, k + 4):
            assert np.abs(legs_a[s + 1] - legs_a[s]).max() <= J * DT * (1 + 1e-6)


def test_receding_horizon_window_shorter_than_buffers(kin, heave_case):
    """A 3 s window with the default 1.5 s buffers (2 x 75 + 1 knots > 150 knots)."""
    c = heave_case
    rh = planner.plan_motion(kin, c.base, c.ref, PlannerOptions(dt=DT, horizon=3.0, step=1.0))
    assert_every_limit(kin, rh, c.base)
    assert_c2(rh)


def test_receding_window_starts_with_the_last_windows_rows(kin, heave_case, monkeypatch):
    """Each receding-horizon window's row generation starts with the rows the previous
    window's SQP ended with over their overlap (those at their bounds would otherwise
    be found again by screens)."""
    from stewart_plan.planner import windows
    seen = []
    real = windows.run_solvers

    def spy(prob, g0, x, sel_k, sel_j, level, stats, *rest):
        got = real(prob, g0, x, sel_k.copy(), sel_j.copy(), level, stats, *rest)
        seen.append((sel_k.copy(), sel_j.copy(), got[1].selection))
        return got

    monkeypatch.setattr(windows, "run_solvers", spy)
    c = heave_case
    opts = PlannerOptions(dt=DT, horizon=4.0, step=2.0)
    rh = planner.plan_motion(kin, c.base, c.ref, opts)
    assert len(seen) >= 3
    off = int(round(2.0 / DT))
    for (_, _, last), (start_k, start_j, _) in zip(seen, seen[1:]):
        lk, lj = last
        assert lk[off:].any()
        n = min(lk.shape[0] - off, start_k.shape[0])
        assert np.all(start_k[:n][lk[off:off + n]])
        assert np.all(start_j[:n - 1][lj[off:off + n - 1]])
    assert_every_limit(kin, rh, c.base)


# --------------------------------------------------------------------------- 4. washout

def test_washout_follows_slow_drift(kin):
    """Surge drift of 0.3 m and yaw drift of 120 deg over 10 s (with a small heave): held
    still, the legs would saturate; with washout on x and rz the plan is compensated
    against the washed-out reference."""
    p = kin.platform
    T = 10.0
    t = grid(T)
    r, dr, ddr = (a[:, 0] for a in smoothstep(t, T + 1e-9))
    base = sine(t, "z", 0.020, 3.0)
    pose, rate, acc = base.pose.copy(), base.rate.copy(), base.acc.copy()
    for j, amp in ((0, 0.30), (5, 120 * DEG)):
        pose[:, j] += amp * r
        rate[:, j] += amp * dr
        acc[:, j] += amp * ddr
    drift = SimpleNamespace(pose=pose, rate=rate, acc=acc)
    held = hold(t, p)
    raw = kin.legs(held.pose, pose)
    assert raw.stroke.max() > p.stroke + 0.05          # premise: saturates without washout
    ref = planner.apply_washout(held, pose, ["x", "rz"], 3.0)
    # the washed-out reference: DOFs not washed out untouched, its rates consistent
    np.testing.assert_array_equal(ref.pose[:, [1, 2, 3, 4]], held.pose[:, [1, 2, 3, 4]])
    for j in (0, 5):
        fd = np.gradient(ref.pose[:, j], DT)[1:-1]
        assert np.abs(fd - ref.rate[1:-1, j]).max() <= 1e-3 * np.abs(ref.rate[:, j]).max()
        fda = np.gradient(ref.rate[:, j], DT)[1:-1]
        assert np.abs(fda - ref.acc[1:-1, j]).max() <= 1e-2 * np.abs(ref.acc[:, j]).max()
    # it follows the drift: within 0.1 m and 30 deg of the base at the end
    assert abs(ref.pose[-1, 0] - pose[-1, 0]) < 0.1
    assert abs(ref.pose[-1, 5] - pose[-1, 5]) < 30 * DEG
    plan = planner.plan_motion(kin, drift, ref)
    assert plan.compensated
    np.testing.assert_allclose(plan.upper, ref.pose, atol=1e-6)
    st = plan.legs
    assert st.stroke.min() > 0 and st.stroke.max() < p.stroke
    assert_every_limit(kin, plan, drift)


# --------------------------------------------------------------------------- 5. baseline

def test_baseline_clips_and_breaks_what_the_plan_keeps(kin, heave_case):
    c = heave_case
    p = kin.platform
    bl = planner.baseline(kin, c.base, c.ref)
    assert bl.commanded_stroke.min() >= 0.0 and bl.commanded_stroke.max() <= p.stroke
    assert bl.clipped.any()
    # clipped exactly where the exact inversion leaves the stroke
    raw = kin.legs(c.ref.pose, c.base.pose).stroke
    np.testing.assert_array_equal(bl.clipped, (raw < 0) | (raw > p.stroke))
    np.testing.assert_allclose(bl.commanded_stroke[~bl.clipped], raw[~bl.clipped], atol=1e-12)
    # the forward-kinematics pose reproduces the clipped lengths
    legs = kin.legs(bl.upper, c.base.pose)
    np.testing.assert_allclose(legs.stroke, bl.commanded_stroke, atol=1e-9)
    # pure heave at zero rotation: the baseline residual is the analytic clip bound
    bound = heave_clip_bound(p, c.base.pose[:, 2])
    np.testing.assert_allclose(np.abs(bl.residual[:, 2]), bound, atol=1e-9)
    # the baseline breaks rate limits (kinks at the clip) where the plan keeps them all
    chk = feasibility.check_poses(kin, bl.t, bl.upper, c.base.pose, lower_rate=c.base.rate,
                                  lower_acc=c.base.acc)
    assert not chk.feasible
    assert {"jerk", "accel"} & {v.limit for v in chk.violations}
    plan_chk = feasibility.check_poses(kin, c.t, c.plan.upper, c.base.pose,
                                       lower_rate=c.base.rate, lower_acc=c.base.acc)
    assert plan_chk.feasible

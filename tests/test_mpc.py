"""The planner as an MPC (real-time iterations) and the base-motion ramp-in."""
import math

import numpy as np

from stewart_plan import Kinematics, Platform, motion
from stewart_plan.planner import RecedingHorizonMPC, hold_reference, mpc_step_benchmark


def test_ramped_in_motion_is_consistent_and_starts_at_rest():
    m = motion.RampedIn(motion.Sines((motion.SineComponent("z", 0.1, 6.0),), np.zeros(6)),
                        2.0, np.zeros(6))
    t = np.linspace(0, 6, 60001)
    tr = m.evaluate(t)
    assert np.all(tr.pose[0] == 0) and np.all(tr.rate[0] == 0) and np.all(tr.acc[0] == 0)
    # rates and accelerations are the derivatives of the positions (central differences)
    h = t[1] - t[0]
    fd_v = (tr.pose[2:, 2] - tr.pose[:-2, 2]) / (2 * h)
    fd_a = (tr.rate[2:, 2] - tr.rate[:-2, 2]) / (2 * h)
    assert np.max(np.abs(fd_v - tr.rate[1:-1, 2])) < 1e-8
    assert np.max(np.abs(fd_a - tr.acc[1:-1, 2])) < 1e-4
    # after the ramp it is the plain sine
    after = t > 2.0
    assert np.allclose(tr.pose[after, 2], 0.1 * np.sin(2 * math.pi * t[after] / 6.0))


def test_ramp_key_in_problem_file():
    m = motion.base_from_config({"kind": "sines", "ramp_s": 1.0, "duration_s": 2.0,
                                 "sines": [{"dof": "x", "amplitude_mm": 5, "period_s": 1.0}]},
                                None)
    assert isinstance(m, motion.RampedIn)


def test_mpc_closed_loop_keeps_limits_and_tracks():
    r = mpc_step_benchmark(steps=120)
    assert r["qp_success"] == r["steps"]
    assert r["closed_loop_worst_violation"] <= 1e-6
    # heave beyond the stroke: the residual is bounded by the disturbance itself
    assert 0 < r["z_rms_mm"] < 100


def test_mpc_within_reach_is_the_reference():
    kin = Kinematics(Platform.paper())
    mpc = RecedingHorizonMPC(kin, 2.0, 0.02)
    t = np.arange(mpc.K) * 0.02
    b = motion.Sines((motion.SineComponent("z", 0.01, 4.0),), np.zeros(6)).evaluate(t)
    ref = hold_reference(t, kin.platform.home_pose())
    d, st = mpc.step(ref, b, np.zeros((3, 6)))
    assert st["success"]
    assert np.max(np.abs(d)) < 1e-9   # zero deviation: exact cancellation


def test_lead_weighting_only_lightens_the_far_cost():
    """lead_tau_s weights knot k's deviation cost by 1/(1 + (t_k/tau)^2) <= 1: the cost
    Hessian can only lose (H_flat - H_tau is positive semidefinite, and nonzero), and a
    huge tau is the flat cost."""
    kin = Kinematics(Platform.paper())
    flat = RecedingHorizonMPC(kin, 1.0, 0.02)
    tau = RecedingHorizonMPC(kin, 1.0, 0.02, lead_tau_s=0.3)
    huge = RecedingHorizonMPC(kin, 1.0, 0.02, lead_tau_s=1e9)
    np.testing.assert_allclose(huge.H, flat.H, rtol=1e-12, atol=1e-12 * np.abs(flat.H).max())
    diff = flat.H - tau.H
    ev = np.linalg.eigvalsh(0.5 * (diff + diff.T))
    assert ev.min() > -1e-9 * np.abs(flat.H).max()
    assert ev.max() > 1e-3 * np.abs(flat.H).max()


def test_far_rows_thinned_to_every_other_knot():
    """thin_after_s/thin_every: past 0.3 s only the rows of every 2nd knot (and the last)
    enter the QP, before it all near rows; the plan stays a solved QP."""
    kin = Kinematics(Platform.paper())
    p = kin.platform
    mpc = RecedingHorizonMPC(kin, 1.0, 0.02, thin_after_s=0.3, thin_every=2,
                             active_threshold=0.3)
    t = np.arange(mpc.K) * 0.02
    b = motion.Sines((motion.SineComponent(2, 0.02, 3.0, 0.0),), np.zeros(6), None).evaluate(t)
    d, st = mpc.step(hold_reference(t, p.home_pose()), b, mpc.initial_points(np.zeros(18)))
    assert st["success"] and st["rows"] < mpc.max_rows      # nothing trimmed but thinning
    pr = mpc._prob
    far = pr.kk * 0.02 > 0.3 + 1e-9
    assert far.any() and (~far).any()
    assert np.all((pr.kk[far] % 2 == 0) | (pr.kk[far] == mpc.K - 1))
    assert np.any(pr.kk[~far] % 2 == 1)          # near knots: every one
    jfar = pr.jk * 0.02 > 0.3 + 1e-9
    assert np.all(pr.jk[jfar] % 2 == 0)

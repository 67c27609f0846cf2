"""The planner as an MPC (real-time iterations) and the base-motion ramp-in."""
import math

import numpy as np
import pytest

from stewart_plan import Kinematics, Platform, motion
from stewart_plan.bench import mpc_step_benchmark
from stewart_plan.planner import RecedingHorizonMPC, hold_reference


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
    assert st.success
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
    assert st.success and st.rows < mpc.max_rows      # nothing trimmed but thinning
    kk, _, jk, _ = mpc.selected
    far = kk * 0.02 > 0.3 + 1e-9
    assert far.any() and (~far).any()
    assert np.all((kk[far] % 2 == 0) | (kk[far] == mpc.K - 1))
    assert np.any(kk[~far] % 2 == 1)          # near knots: every one
    jfar = jk * 0.02 > 0.3 + 1e-9
    assert np.all(jk[jfar] % 2 == 0)


def _saturating_window(mpc, p):
    """A base ramped in from rest to beyond the envelope within the window (heave, roll,
    surge) and the platform's home as the reference: hundreds of rows near their bounds,
    jerk rows among them."""
    t = np.arange(mpc.K) * mpc.dt
    sines = motion.Sines((motion.SineComponent(2, 0.08, 1.5, 0.0),
                          motion.SineComponent(3, math.radians(8), 1.7, 0.5),
                          motion.SineComponent(0, 0.056, 1.3, 1.0)), np.zeros(6), None)
    b = motion.RampedIn(sines, 0.6, np.zeros(6)).evaluate(t)
    return hold_reference(t, p.home_pose()), b


def test_compiled_rows_are_the_transcriptions_rows():
    """The MPC's compiled row assembly (_rows.c) gives the linearised rows (matrix
    in u = R x, and bounds) that the transcription's select / g_values /
    jacobian_triplets and a dense product give, on a window with knot rows, jerk rows
    and thinning; and a whole step is the same plan."""
    from stewart_plan.planner.compiled_rows import rows_lib
    if rows_lib() is None:
        pytest.skip("no C compiler")
    kin = Kinematics(Platform.paper())
    p = kin.platform
    mpcs = [RecedingHorizonMPC(kin, 2.0, 0.02, thin_after_s=0.5, thin_every=3,
                               max_rows=350, row_path=path) for path in ("c", "numpy")]
    ref, b = _saturating_window(mpcs[0], p)
    out = []
    for mpc in mpcs:
        d, st = mpc.step(ref, b, mpc.initial_points(np.zeros(18)))
        assert st.success
        out.append(d)
    np.testing.assert_allclose(out[0], out[1], rtol=0, atol=1e-9)
    mpc = mpcs[0]
    x = np.ascontiguousarray(out[0][3:].ravel())
    got = []
    for fill in (lambda: mpc.rows_c(x, rows_lib()), lambda: mpc.rows_numpy(x)):
        mpc.lba[:] = -np.inf
        mpc.uba[:] = np.inf
        n = fill()
        got.append((n, mpc.Au.copy(), mpc.lba.copy(), mpc.uba.copy(),
                    [a.copy() for a in mpc.selected]))
    (n1, A1, l1, u1, s1), (n2, A2, l2, u2, s2) = got
    assert n1 == n2 and n1 > 100
    assert s1[2].size > 0 and s1[0].size > 0                   # knot and jerk rows
    for a, c in zip(s1, s2):
        np.testing.assert_array_equal(a, c)
    scale = np.abs(A2).max()
    np.testing.assert_allclose(A1, A2, rtol=0, atol=1e-12 * scale)
    # the jerk rows sum terms of 1/h^3: compare to rounding of the largest bound
    tol = 1e-10 * max(np.abs(l2[:n2]).max(), np.abs(u2[:n2]).max())
    np.testing.assert_allclose(l1[:n1], l2[:n2], rtol=0, atol=tol)
    np.testing.assert_allclose(u1[:n1], u2[:n2], rtol=0, atol=tol)
    assert np.all(np.isinf(l1[n1:])) and np.all(np.isinf(u1[n1:]))
    # every row's normalised value, from which the near rows are picked
    mpc.near_row_ids(x)
    kv, jv = mpc.transcription.all_row_values(mpc.transcription.evaluate_at(x)[1])
    want = np.concatenate([kv.ravel(), jv.ravel()])
    np.testing.assert_allclose(mpc.row_values, want, rtol=1e-12, atol=1e-12)
    assert np.sum(want > 1.0) > 10                # rows beyond their bounds among them


def test_least_distance_form_solves_the_plain_qp():
    """The MPC hands daqp its QP with x = R^-1 u (H = R'R): the step's solution is the
    one a QP solver finds for the plain QP (H, G d_init, the same rows) in x."""
    import casadi as ca
    kin = Kinematics(Platform.paper())
    mpc = RecedingHorizonMPC(kin, 2.0, 0.02, thin_after_s=0.5, thin_every=3, max_rows=350)
    ref, b = _saturating_window(mpc, kin.platform)
    d0 = mpc.initial_points(np.zeros(18))
    d, st = mpc.step(ref, b, d0)
    assert st.success and st.rows > 100
    n = mpc.n
    # the step linearised at its warm start, zeros here (no guess): the same rows in x,
    # through the transcription's own Jacobian
    mpc.rows_numpy(np.zeros(n))
    A = mpc.A[:n].T                                   # (max_rows, n), the rows in x
    g = mpc.R.T @ mpc.qp_inputs["g"]                        # back from u: g_x = R' g_u
    x0 = d[3:].ravel()
    qp = ca.conic("plain", "qpoases", {"h": ca.Sparsity.dense(n, n),
                                       "a": ca.Sparsity.dense(*A.shape)},
                  {"printLevel": "none", "error_on_fail": True})
    sol = qp(h=mpc.H, g=g, a=A, lba=mpc.lba, uba=mpc.uba)
    x = np.asarray(sol["x"]).ravel()
    np.testing.assert_allclose(x0, x, rtol=0, atol=1e-7 * max(1.0, np.abs(x).max()))


def test_warm_started_daqp_is_the_cold_solution():
    """daqp's package gets the last step's multipliers as its warm start: in closed loop
    on the saturating heave (as ``mpc_step_benchmark``) every plan is the one a cold
    solve finds, in fewer active-set iterations over the run."""
    kin = Kinematics(Platform.paper())
    p = kin.platform
    warm = RecedingHorizonMPC(kin, 2.0, 0.02)
    cold = RecedingHorizonMPC(kin, 2.0, 0.02)
    base = motion.RampedIn(motion.Sines((motion.SineComponent(2, 0.1, 6.0, 0.0),),
                                        np.zeros(6), None), 1.5, np.zeros(6))
    its = {"warm": 0, "cold": 0}
    active = 0
    dev, guess = np.zeros(18), None
    worst = 0.0
    for k in range(150):
        t = (k + np.arange(warm.K)) * warm.dt       # the window one knot on each tick
        ref, b = hold_reference(t, p.home_pose()), base.evaluate(t)
        d0 = warm.initial_points(dev)
        dw, sw = warm.step(ref, b, d0, guess)
        cold.warm_start = None
        dc, sc = cold.step(ref, b, d0, guess)
        assert sw.success and sc.success, k
        worst = max(worst, float(np.abs(dw - dc).max()))
        its["warm"] += sw.qp_iterations
        its["cold"] += sc.qp_iterations
        active += int(np.count_nonzero(warm.warm_start[1]))
        guess, dev = dw, warm.state_at(dw, 1)     # the plan's state one tick on
    # the same plans to daqp's tolerance (its rows hold to 1e-6 of their scales; measured
    # 0.65 um here), a third of the iterations (measured 8,308 against 25,172)
    assert worst < 1e-5
    assert active > 500                 # rows on their bounds: the warm start has work
    assert its["warm"] < 0.5 * its["cold"]


def test_a_casadi_qp_plugin_gives_the_same_step():
    """``qp`` other than daqp goes through ``casadi.conic`` (cold): the same plan."""
    kin = Kinematics(Platform.paper())
    a = RecedingHorizonMPC(kin, 2.0, 0.02, thin_after_s=0.5, thin_every=3, max_rows=350)
    b_ = RecedingHorizonMPC(kin, 2.0, 0.02, thin_after_s=0.5, thin_every=3, max_rows=350,
                            qp="qpoases")
    ref, b = _saturating_window(a, kin.platform)
    d0 = a.initial_points(np.zeros(18))
    da, sa = a.step(ref, b, d0)
    db, sb = b_.step(ref, b, d0)
    assert sa.success and sb.success and sa.rows > 100
    np.testing.assert_allclose(da, db, rtol=0, atol=1e-7 * max(1.0, np.abs(da).max()))


def test_warm_start_across_ticks_with_and_without_rows():
    """A tick with no row near its bound between ticks with many (the warm start has
    nothing to start from, then nothing to match): every step solves."""
    kin = Kinematics(Platform.paper())
    mpc = RecedingHorizonMPC(kin, 2.0, 0.02, thin_after_s=0.5, thin_every=3, max_rows=350)
    ref, b = _saturating_window(mpc, kin.platform)
    d0 = mpc.initial_points(np.zeros(18))
    rows = []
    for threshold in (10.0, 0.5, 10.0, 0.5, 0.5):   # 10: no row is that near its bound
        mpc.threshold = threshold
        d, st = mpc.step(ref, b, d0)
        assert st.success, st
        rows.append(st.rows)
    assert rows[0] == rows[2] == 0 and min(rows[1], rows[3]) > 100


def test_a_row_no_free_point_moves_is_left_out_or_infeasible():
    """A QP row with no nonzero (its value is a constant) is left out of daqp's QP when
    its bounds hold that value, and makes the QP infeasible when they exclude it."""
    kin = Kinematics(Platform.paper())
    mpc = RecedingHorizonMPC(kin, 2.0, 0.02, thin_after_s=0.5, thin_every=3, max_rows=350)
    ref, b = _saturating_window(mpc, kin.platform)
    d, st = mpc.step(ref, b, mpc.initial_points(np.zeros(18)))
    n = st.rows
    assert st.success and n > 100
    a_u = mpc.qp_inputs["a"].reshape(mpc.nq, -1)
    a_u[:, 0] = 0.0                           # row 0 now depends on no variable
    mpc.qp_inputs["lba"][0], mpc.qp_inputs["uba"][0] = -1.0, 1.0
    u, ok, _ = mpc.solve_daqp(n)
    assert ok and np.all(np.isfinite(u))
    mpc.qp_inputs["lba"][0] = 0.5                   # 0 outside [0.5, 1]: infeasible
    u, ok, status = mpc.solve_daqp(n)
    assert not ok and status == "-1"


def _window_cost(mpc, d):
    """The MPC's cost |A d|^2 of control points d (ncp, 6) (its first three included)."""
    nres, rows, cols, vals, _ = mpc._cost_tr.cost_terms()
    A = np.zeros((nres, mpc.ncp * 6))
    A[rows, cols] = vals
    return float(np.sum((A @ d.ravel()) ** 2))


def test_finer_control_intervals_give_way_less_where_the_speed_limit_binds():
    """A cubic spline of 0.2 s intervals is one of 0.1 s intervals too (knot insertion),
    and one QP linearised at zero deviation has the same rows at every knot for both:
    the finer QP's optimum costs at most the coarser one's, and on a heave faster than
    the legs (126 mm/s peak against 100 mm/s; from rest at its crest) less."""
    kin = Kinematics(Platform.paper())
    p = kin.platform
    out = {}
    for m in (10, 5):
        mpc = RecedingHorizonMPC(kin, 2.0, 0.02, control_every=m, max_rows=2000)
        t = np.arange(mpc.K) * 0.02
        b = motion.Sines((motion.SineComponent(2, 0.06, 3.0, math.pi / 2),), np.zeros(6),
                         None).evaluate(t)
        d, st = mpc.step(hold_reference(t, p.home_pose()), b,
                         mpc.initial_points(np.zeros(18)))
        assert st.success and st.rows < mpc.max_rows
        out[m] = (_window_cost(mpc, d), mpc.transcription.states(d))
    (c10, s10), (c5, s5) = out[10], out[5]
    assert c5 <= c10 * (1 + 1e-9)
    assert c5 < 0.95 * c10       # 9 % less
    # the deviation is where the legs cannot follow: the same sign of heave offset
    assert np.max(np.abs(s5[:, 2])) > 1e-4 and np.max(np.abs(s10[:, 2])) > 1e-4


def test_the_controllers_mpc_has_tenth_of_a_second_control_intervals():
    """The MPC's control interval is MPC_CONTROL_INTERVAL_S in whole MPC periods, whatever
    the MPC's rate."""
    from stewart_plan.control.controller import MPC_CONTROL_INTERVAL_S, CausalController
    from stewart_plan.control.predictors import Hold
    kin = Kinematics(Platform.paper())
    p = kin.platform
    for mpc_hz, m in ((50.0, 5), (100.0, 10), (20.0, 2)):
        c = CausalController(kin, lambda t: hold_reference(t, p.home_pose()), Hold(),
                             rate_hz=100.0, mpc_rate_hz=mpc_hz, setpoint_rate_hz=100.0)
        try:
            assert c.mpc.m == m
            assert abs(c.mpc.m * c.dt_mpc - MPC_CONTROL_INTERVAL_S) < 1e-12
        finally:
            c.close()

"""The planner always answers: elastic QP rows, NaN rejection, free and home starts.

Every plan here is checked independently of the planner's own constraint evaluation:
leg states recomputed with Kinematics.inverse and compared with the limits.
"""
from pathlib import Path

import numpy as np
import pytest

from stewart_plan import Kinematics, Platform, bandqp
from stewart_plan import planner
from stewart_plan.errors import StewartInputError
from stewart_plan.motion import Sines
from stewart_plan.status import SolverStatus

pytestmark = pytest.mark.skipif(not bandqp.available(), reason="no C compiler")

DT = 0.02


@pytest.fixture(scope="module")
def kin():
    return Kinematics(Platform.paper())


def grid(duration, dt=DT):
    return np.arange(int(round(duration / dt)) + 1) * dt


def keeps_every_limit(kin, plan, base, eps=1e-9):
    p = kin.platform
    st = kin.inverse(plan.upper, base.pose, plan.upper_rate, base.rate, plan.upper_acc,
                     base.acc)
    assert np.all(np.isfinite(st.length)) and np.all(np.isfinite(st.acceleration))
    assert st.stroke.min() >= -eps and st.stroke.max() <= p.stroke + eps
    assert np.abs(st.psi).max() <= p.psi_limit + eps
    assert np.abs(st.gamma).max() <= p.gamma_limit + eps
    assert np.abs(st.velocity).max() <= p.max_speed * (1 + eps)
    assert np.abs(st.acceleration).max() <= p.max_accel * (1 + eps)
    assert st.conditioning.min() >= p.min_conditioning


def out_of_reach_start(kin):
    """Heave 100 mm (beyond the +-76 mm the stroke allows) at its crest at t = 0, moving."""
    t = grid(3.0)
    base = Sines((("z", 0.100, 4.0, np.pi / 2), ("rx", np.radians(2), 5.0, 0.0))).evaluate(t)
    return t, base, planner.hold_reference(t, kin.platform.home_pose())


# --------------------------------------------------------------------------- banded QP

def test_elastic_rows_equal_hard_rows_on_a_feasible_qp():
    rng = np.random.default_rng(3)
    n, b, W, m = 60, 5, 4, 40
    Hb = np.zeros((b + 1, n))
    Hb[0] = 2.0
    Hb[1, :-1] = -0.5
    q = rng.normal(size=n)
    c0 = rng.integers(0, n - W, size=m).astype(np.int64)
    Ar = rng.normal(size=(m, W))
    lo, hi = -0.1 * np.ones(m), 0.1 * np.ones(m)
    x1, *_, st1, _ = bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(n), tol=1e-10)
    info = {}
    x2, *_, st2, _ = bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(n), tol=1e-10,
                                  elastic=1e4, info=info)
    assert st1 == st2 == SolverStatus.SUCCESS
    assert info["violation"] <= 1e-8
    np.testing.assert_allclose(x2, x1, atol=1e-6)


def test_elastic_rows_solve_an_infeasible_qp_and_the_hard_one_says_so():
    """x3 >= 1 and x3 <= 0 at once: the hard QP cannot succeed (and never hands on NaN);
    with elastic rows the answer splits the difference as the l1 penalty and the cost
    dictate, and reports how far the rows give way."""
    n, b, W = 10, 2, 3
    Hb = np.zeros((b + 1, n))
    Hb[0] = 1.0
    q = np.zeros(n)
    c0 = np.array([3, 3], dtype=np.int64)
    Ar = np.array([[1.0, 0, 0], [1.0, 0, 0]])
    lo, hi = np.array([1.0, -np.inf]), np.array([np.inf, 0.0])
    x, _, _, st, _ = bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(n), max_iter=100)
    assert st != SolverStatus.SUCCESS
    info = {}
    x, _, _, st, _ = bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(n), max_iter=100,
                                  elastic=10.0, info=info)
    assert st == SolverStatus.SUCCESS and np.all(np.isfinite(x))
    assert 0.0 < x[3] < 1.0
    assert info["violation"] == pytest.approx(max(1 - x[3], x[3]), rel=1e-6)


# --------------------------------------------------------------------------- initial state

def test_auto_start_out_of_reach_is_optimized_and_keeps_every_limit(kin):
    t, base, ref = out_of_reach_start(kin)
    with pytest.raises(StewartInputError, match="out of reach"):
        planner.plan_motion(kin, base, ref, initial="reference")
    plan = planner.plan_motion(kin, base, ref)               # "auto" is the default
    init = plan.solver.initial
    assert init.mode == "auto" and init.used == "optimized"
    assert "stroke" in init.reason and "mm" in init.reason   # file units
    keeps_every_limit(kin, plan, base)
    assert not plan.compensated


def test_auto_start_within_reach_uses_the_reference_state(kin):
    t = grid(3.0)
    base = Sines((("z", 0.030, 4.0, 0.4),)).evaluate(t)        # moving at t = 0, in reach
    ref = planner.hold_reference(t, kin.platform.home_pose())
    plan = planner.plan_motion(kin, base, ref)
    assert plan.solver.initial.used == "reference"
    assert plan.compensated
    keeps_every_limit(kin, plan, base)


def test_receding_horizon_from_an_out_of_reach_start(kin):
    t, base, ref = out_of_reach_start(kin)
    opts = planner.PlannerOptions(dt=DT, horizon=1.5, step=0.75)
    plan = planner.plan_motion(kin, base, ref, opts)
    assert plan.solver.initial.used == "optimized"
    assert (plan.solver.windows_solved or 0) >= 2
    keeps_every_limit(kin, plan, base)


def test_home_start_rides_the_base_then_meets_the_reference(kin):
    t = grid(4.0)
    base = Sines((("z", 0.020, 3.0, 1.0), ("ry", np.radians(1.5), 4.0, 0.0))).evaluate(t)
    ref = planner.hold_reference(t, kin.platform.home_pose() + [0, 0, 0.01, 0, 0, 0])
    plan = planner.plan_motion(kin, base, ref, initial="home")
    st = kin.inverse(plan.upper[:1], base.pose[:1], plan.upper_rate[:1], base.rate[:1],
                     plan.upper_acc[:1], base.acc[:1])
    np.testing.assert_allclose(st.stroke, 0.5 * kin.platform.stroke, atol=1e-9)
    np.testing.assert_allclose(st.velocity, 0.0, atol=1e-9)
    np.testing.assert_allclose(st.acceleration, 0.0, atol=1e-7)
    assert np.abs(plan.residual[t > 3.0]).max() <= 1e-6
    keeps_every_limit(kin, plan, base)


# --------------------------------------------------------------------------- no NaN leaves

def test_a_qp_that_returns_nan_is_rejected_and_the_plan_stays_finite(kin, monkeypatch):
    t, base, ref = out_of_reach_start(kin)
    real = bandqp.solve
    calls = {"n": 0}

    def first_returns_nan(*args, **kw):
        out = list(real(*args, **kw))
        calls["n"] += 1
        if calls["n"] == 1:
            out[0] = np.full_like(out[0], np.nan)      # as if the C solver had blown up
            out[3] = SolverStatus.SUCCESS
        return tuple(out)

    monkeypatch.setattr(bandqp, "solve", first_returns_nan)
    plan = planner.plan_motion(kin, base, ref)
    assert calls["n"] >= 1
    assert np.all(np.isfinite(plan.upper)) and np.all(np.isfinite(plan.control_points))
    keeps_every_limit(kin, plan, base)
    assert plan.solver.feasible is True


def test_no_limit_keeping_iterate_falls_back_to_riding_the_base(kin, monkeypatch):
    """Every solver failing without a limit-keeping iterate, and the known-future MPC
    too, still gives a plan: the legs at mid-stroke, riding the base, with the status
    saying so."""
    t = grid(3.0)
    # heave a little beyond the stroke from a start in reach: the SQP starts from exact
    # inversion, which breaks the stroke, so no iterate keeps every limit
    base = Sines((("z", 0.085, 4.0, 0.0),)).evaluate(t)
    ref = planner.hold_reference(t, kin.platform.home_pose())

    def broken(Hb, q, c0, Ar, *a, **k):
        m = Ar.shape[0]
        return np.full(q.size, np.nan), np.zeros(m), np.zeros(m), SolverStatus.NON_FINITE, 0

    monkeypatch.setattr(bandqp, "solve", broken)
    from stewart_plan.planner import windows
    monkeypatch.setattr(windows, "mpc_through_window",
                        lambda *a, **k: (None, {"ticks": 0, "qp_failures": 1, "time_s": 0.0}))
    opts = planner.PlannerOptions(dt=DT, ipopt_fallback=False)
    plan = planner.plan_motion(kin, base, ref, opts)
    assert plan.solver.success is False and plan.solver.fallback == "ride_base_at_home"
    assert "known-future MPC: a QP failed" in plan.solver.text
    assert "riding the base" in plan.solver.text
    st = kin.legs(plan.upper, base.pose)
    np.testing.assert_allclose(st.stroke, 0.5 * kin.platform.stroke, atol=1e-9)
    keeps_every_limit(kin, plan, base)


def test_an_initial_guess_leaves_a_fixed_start_without_a_jerk_spike():
    """The guess's control points after a fixed start (or the previous receding window's
    plan) meet the fill over the join by a quintic: the third differences of the control
    points (the spline's jerk x h^3) stay within the quintic's own third derivative,
    where an offset that only kept the positions continuous leaves a spike as large as
    the slope's mismatch."""
    from stewart_plan.planner.guess import fade_join
    ncp, n, F = 60, 3, 16.0
    j = np.arange(ncp, dtype=float)[:, None]
    given = np.hstack([1.0 * j + 0.05 * j**2, -0.3 * j, np.zeros((ncp, 4))])
    fill = np.full((ncp, 6), 2.0)
    out = fade_join(given, fill, n, F)
    np.testing.assert_array_equal(out[:n], given[:n])
    np.testing.assert_allclose(out[n + int(F):], fill[n + int(F):])
    jerk = np.abs(np.diff(out, 3, axis=0)).max(axis=0)             # per DOF
    # the mismatch at the seam (value, slope, curvature per control interval, by backward
    # differences) and the bound of the third derivative of the quintic that fades it out
    # over F intervals (the third derivatives of h0, h1, h2 on [0, 1] are at most 60, 36
    # and 9 in magnitude)
    e = given[n - 3:n] - fill[n - 3:n]
    e0, e1, e2 = e[2], e[2] - e[1], e[2] - 2 * e[1] + e[0]
    bound = 60 * np.abs(e0) / F**3 + 36 * np.abs(e1) / F**2 + 9 * np.abs(e2) / F
    assert np.all(jerk <= bound), (jerk, bound)
    # a join that keeps only the positions continuous: an offset faded by a smoothstep
    s = np.clip(1.0 - np.arange(ncp - n) / F, 0.0, 1.0)
    old = fill.copy()
    old[:n] = given[:n]
    old[n:] += (given[n - 1] - fill[n - 1]) * (s * s * (3 - 2 * s))[:, None]
    old_jerk = np.abs(np.diff(old, 3, axis=0)).max(axis=0)
    # it leaves the slope's mismatch as a spike, beyond the quintic's bound
    assert old_jerk[0] >= 0.9 * abs(e1[0]) and old_jerk[0] > bound[0], (old_jerk, bound)


def test_the_planner_runs_blas_on_one_thread(kin, monkeypatch):
    """An idle multi-threaded BLAS spins on another core: two planners at once each
    took 1.6x as long.  plan_motion limits BLAS to one thread while it plans, and
    gives the caller's setting back."""
    from threadpoolctl import threadpool_info, threadpool_limits
    from stewart_plan.planner import attempts

    def blas_threads():
        return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]
    if not blas_threads():
        pytest.skip("numpy reports no BLAS library")
    seen = []
    real = attempts.plan_window

    def spy(*a, **k):
        seen.append(blas_threads())
        return real(*a, **k)
    monkeypatch.setattr(attempts, "plan_window", spy)
    t, base, ref = out_of_reach_start(kin)
    with threadpool_limits(limits=2, user_api="blas"):
        before = blas_threads()
        planner.plan_motion(kin, base, ref)
        after = blas_threads()
    assert seen and all(n == [1] * len(n) for n in seen), seen
    assert after == before


def test_a_sea_states_base_motion_is_the_same_on_any_number_of_blas_threads():
    """A sea state's base motion is a sum of wave components (a matrix product): with
    two OpenBLAS threads its last bits differed from one thread's (a Dask worker runs
    one), and so did the plans.  The wave synthesis runs BLAS on one thread, for every
    caller (the planner, the independent check, the simulator)."""
    from threadpoolctl import threadpool_info, threadpool_limits
    from stewart_plan.problem import load_problem
    if not any(i["user_api"] == "blas" for i in threadpool_info()):
        pytest.skip("numpy reports no BLAS library")
    pr = load_problem(Path(__file__).parents[1] / "problems" / "sea_state_beyond_envelope.toml")
    got = []
    for n in (1, 2):
        with threadpool_limits(limits=n, user_api="blas"):
            b = pr.base.evaluate(pr.knot_times())
        got.append(np.concatenate([b.pose, b.rate, b.acc], axis=1))
    assert np.array_equal(got[0], got[1])

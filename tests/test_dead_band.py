"""The tolerance spec as the planner's dead band: the cost, the QP's quadratically
elastic rows, and plans that use the band."""
import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import minimize

from stewart_plan import Kinematics, Platform, bandqp, motion
from stewart_plan.feasibility import check_poses
from stewart_plan.planner import PlannerOptions, hold_reference, plan_motion
from stewart_plan.planner.cost import TrackingCost
from stewart_plan.planner.rows import knot_model
from stewart_plan.planner.spline import n_control_points
from stewart_plan.planner.transcription import Transcription, stack_base

pytestmark = pytest.mark.skipif(not bandqp.available(), reason="no C compiler")


# ------------------------------------------------------------------ the QP's soft rows

def _soft_qp(seed, n=14, m=20, W=4):
    rng = np.random.default_rng(seed)
    b = W - 1
    H = np.diag(0.5 + rng.random(n))
    for d in range(1, b + 1):
        v = 0.05 * rng.normal(size=n - d)
        H += np.diag(v, -d) + np.diag(v, d)
    Hb = np.zeros((b + 1, n))
    for d in range(b + 1):
        Hb[d, :n - d] = np.diag(H, -d)
    q = rng.normal(size=n)
    c0 = rng.integers(0, n - W + 1, size=m)
    Ar = rng.normal(size=(m, W))
    A = np.zeros((m, n))
    for r in range(m):
        A[r, c0[r]:c0[r] + W] = Ar[r]
    lo, hi = -0.2 - rng.random(m), 0.2 + rng.random(m)
    reg = np.where(np.arange(m) % 3 == 0, 0.0, 0.25 + rng.random(m))   # a third hard
    return H, Hb, q, c0, Ar, A, lo, hi, reg


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_quadratically_elastic_rows_solve_the_dead_band_qp(seed):
    """Rows with reg > 0 cost dist(a'x, [lo, hi])^2 / (2 reg); the others are hard.  The
    reference is scipy's SLSQP on that smooth objective with the hard rows."""
    H, Hb, q, c0, Ar, A, lo, hi, reg = _soft_qp(seed)
    x, zl, zu, st, it = bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(q.size), tol=1e-10,
                                     reg=reg)
    assert st == "Solve_Succeeded"
    soft = reg > 0

    def f(v):
        a = A @ v
        d = np.maximum(a - hi, 0) + np.maximum(lo - a, 0)
        return 0.5 * v @ H @ v + q @ v + np.sum(d[soft] ** 2 / (2 * reg[soft]))

    hard = ~soft
    cons = [{"type": "ineq", "fun": lambda v: hi[hard] - A[hard] @ v},
            {"type": "ineq", "fun": lambda v: A[hard] @ v - lo[hard]}]
    ref = minimize(f, np.zeros(q.size), constraints=cons, method="SLSQP",
                   options={"ftol": 1e-14, "maxiter": 500})
    assert ref.success
    assert f(x) <= ref.fun + 1e-8
    np.testing.assert_allclose(x, ref.x, atol=1e-5)
    a = A @ x
    assert np.all(a[hard] <= hi[hard] + 1e-8) and np.all(a[hard] >= lo[hard] - 1e-8)
    # a soft row beyond its band gives way by reg * z: its multiplier is the cost's slope
    over = soft & (a > hi + 1e-6)
    np.testing.assert_allclose(a[over] - hi[over], reg[over] * zu[over], rtol=1e-4, atol=1e-8)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_a_warm_start_of_rows_beyond_their_band_starts_on_their_residual(seed, capfd,
                                                                          monkeypatch):
    """Warm-started from its own solution, an elastic dead-band QP whose soft rows give
    way starts with (almost) no primal residual: a soft row's give-way reg z is part of
    its residual, so its slack and elastic variable must not count the violation again.
    The first iterate's largest primal residual (BANDQP_DEBUG's ``rp``) stays within
    the warm start's slack cap of 0.01 instead of reg z; the warm solve ends at the cold
    one's solution in fewer iterations."""
    H, Hb, q, c0, Ar, A, lo, hi, reg = _soft_qp(seed)
    q = 3 * q                                    # push soft rows beyond their bands
    kw = dict(tol=1e-8, elastic=1e3, reg=reg)
    x, zl, zu, st, it = bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(q.size), **kw)
    assert st == "Solve_Succeeded"
    a = A @ x
    soft = reg > 0
    give = np.maximum(a - hi, lo - a)[soft]
    assert np.max(give) > 0.3                    # soft rows give way: reg z is large
    capfd.readouterr()
    monkeypatch.setenv("BANDQP_DEBUG", "1")
    xw, _, _, stw, itw = bandqp.solve(Hb, q, c0, Ar, lo, hi, x, z0=(zl, zu), **kw)
    err = capfd.readouterr().err
    first = next(line for line in err.splitlines() if line.startswith("it 0 "))
    rp = float(first.split()[5])
    assert rp <= 1e-2 + 1e-12, first
    assert stw == "Solve_Succeeded" and itw < it
    np.testing.assert_allclose(xw, x, atol=1e-6)


def test_reg_is_validated():
    H, Hb, q, c0, Ar, A, lo, hi, reg = _soft_qp(0)
    with pytest.raises(ValueError, match="reg"):
        bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(q.size), reg=-reg - 1)


# ------------------------------------------------------------------ the cost

def _transcription(band, K=120, m=3, seed=0):
    kin = Kinematics(Platform.paper())
    t = np.arange(K) * 0.01
    ref = hold_reference(t, kin.platform.home_pose())
    base = motion.Rest(np.zeros(6)).evaluate(t)
    ncp = n_control_points(K, m)
    free = np.ones(ncp, bool)
    free[:3] = False
    opts = PlannerOptions(dead_band=tuple(band), weights=(1, 2, 1, 1, 3, 1))
    prob = Transcription(knot_model(kin.platform), opts, 0.01, ref, stack_base(base),
                         np.zeros((ncp, 6)), free, m)
    x = np.random.default_rng(seed).normal(scale=[2e-3, 2e-3, 2e-3, 0.01, 0.01, 0.01],
                                           size=(free.sum(), 6)).ravel()
    return prob, x


BAND = (1e-3, 0.0, 2e-3, math.radians(0.3), 0.0, math.radians(1.0))


def test_cost_is_the_weighted_deviation_beyond_the_band():
    """J from the states the transcription produces, computed here directly."""
    prob, x = _transcription(BAND)
    cost = TrackingCost(prob)
    dev = prob.states(prob.control_points(x))[:, :6] - prob.ref.pose
    W = np.array([1, 2, 1, 1, 3, 1]) * np.array([1e3] * 3 + [180 / math.pi] * 3)
    beyond = np.maximum(np.abs(dev) - np.array(BAND), 0) * W
    d = prob.control_points(x)
    jerk = (-d[:-3] + 3 * d[1:-2] - 3 * d[2:-1] + d[3:]) / prob.h ** 3
    tau3 = prob.opts.jerk_weight ** 3
    J = np.sum(beyond ** 2) + prob.m * np.sum((jerk * tau3 * W) ** 2)
    assert cost.value(x) == pytest.approx(J, rel=1e-10)
    plain = TrackingCost(_transcription((0,) * 6)[0])
    assert plain.value(x) > cost.value(x) and not plain.has_band and cost.has_band


def test_cost_gradient_matches_finite_differences():
    prob, x = _transcription(BAND, seed=3)
    cost = TrackingCost(prob)
    g = cost.gradient(x)
    rng = np.random.default_rng(1)
    for _ in range(5):
        v = rng.normal(size=x.size) * 1e-3
        h = 1e-6
        fd = (cost.value(x + h * v) - cost.value(x - h * v)) / (2 * h)
        assert fd == pytest.approx(g @ v, rel=1e-5, abs=1e-9)


def test_qp_model_rows_and_hessian_give_the_cost():
    """The QP's model at x (unbanded gradient and Hessian, banded rows at reg = 1/2) is
    J itself: J(x + dx) - J(x) for any dx, the residuals being linear in x."""
    prob, x = _transcription(BAND, seed=4)
    cost = TrackingCost(prob)
    grad, Hb, (c0, Ar, lo, hi, reg) = cost.model(x, prox=0.0)
    dx = np.random.default_rng(2).normal(size=x.size) * 1e-3
    n = x.size
    H = np.zeros((n, n))
    for d in range(Hb.shape[0]):
        H += np.diag(Hb[d, :n - d], -d) + (np.diag(Hb[d, :n - d], d) if d else 0)
    a = np.array([Ar[r] @ dx[c0[r]:c0[r] + Ar.shape[1]] for r in range(c0.size)])
    out = np.maximum(a - hi, 0) + np.maximum(lo - a, 0)
    beyond_now = np.maximum(-hi, 0) + np.maximum(lo, 0)
    model = grad @ dx + 0.5 * dx @ H @ dx + np.sum(out ** 2 / (2 * reg)) \
        - np.sum(beyond_now ** 2 / (2 * reg))
    true = cost.value(x + dx) - cost.value(x)
    # the proximal term (PROX_WEIGHT on the banded residuals) is the only difference
    assert model == pytest.approx(true, rel=1e-5, abs=1e-9)


# ------------------------------------------------------------------ plans

@pytest.fixture(scope="module")
def heave_case():
    kin = Kinematics(Platform.paper())
    t = np.arange(0, 6.0 + 1e-9, 0.01)
    m = motion.RampedIn(motion.Sines((motion.SineComponent("z", 0.1, 3.0),), np.zeros(6)),
                        1.0, np.zeros(6))
    return kin, m.evaluate(t), hold_reference(t, kin.platform.home_pose())


def test_dead_band_plan_keeps_every_limit_and_uses_the_band(heave_case):
    """A heave the legs cannot follow: without a spec the plan gives way in z at a cost;
    with a loose band in x, y, rx, ry, rz and a z band, the deviation stays within the
    band where the exact-spec plan left it, and the SQP agrees with IPOPT."""
    kin, base, ref = heave_case
    band = (20e-3, 20e-3, 8e-3, math.radians(2), math.radians(2), math.radians(5))
    exact = plan_motion(kin, base, ref, PlannerOptions())
    sqp = plan_motion(kin, base, ref, PlannerOptions(dead_band=band))
    ipo = plan_motion(kin, base, ref, PlannerOptions(dead_band=band, solver="ipopt", max_iter=100))
    for p in (exact, sqp, ipo):
        rep = check_poses(kin, p.t, p.upper, p.base, upper_rate=p.upper_rate,
                          upper_acc=p.upper_acc, lower_rate=p.base_rate, lower_acc=p.base_acc)
        assert rep.feasible
    # IPOPT (the fallback) need not reach its tolerance on the band's flat valleys; its
    # answer is then its best limit-keeping iterate, an independent plan to compare with
    assert sqp.solver.success and ipo.solver.feasible
    zmax_exact = np.abs(exact.residual[:, 2]).max()
    assert zmax_exact > 8e-3                    # the heave is out of reach by more
    # the band is used, and what goes beyond it (mm, deg weighted) is the same optimum
    # for both solvers
    W = np.array([1e3] * 3 + [180 / math.pi] * 3)
    beyond = {name: np.maximum(np.abs(p.residual) - np.array(band), 0) * W
              for name, p in (("sqp", sqp), ("ipopt", ipo))}
    assert np.abs(sqp.residual[:, 2]).max() >= 0.9 * band[2]
    rms = {k: float(np.sqrt(np.mean(v ** 2))) for k, v in beyond.items()}
    assert rms["sqp"] <= 1.02 * rms["ipopt"] + 1e-3, rms
    # and less goes beyond the band than the exact-spec plan's deviation
    exact_beyond = np.maximum(np.abs(exact.residual) - np.array(band), 0) * W
    assert np.sum(beyond["sqp"] ** 2) < np.sum(exact_beyond ** 2)


def test_zero_spec_is_the_exact_problem(heave_case):
    kin, base, ref = heave_case
    a = plan_motion(kin, base, ref, PlannerOptions())
    b = plan_motion(kin, base, ref, replace(PlannerOptions(), dead_band=(0.0,) * 6))
    np.testing.assert_array_equal(a.upper, b.upper)

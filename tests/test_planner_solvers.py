"""The two planner solvers (SQP on the banded QP, and IPOPT) reach the same optimum."""
import math
from dataclasses import replace

import numpy as np
import pytest

from stewart_plan import Kinematics, Platform, motion
from stewart_plan.feasibility import check_poses
from stewart_plan.geometry import DEG
from stewart_plan.planner import PlannerOptions, hold_reference, plan_motion


@pytest.fixture(scope="module")
def case():
    kin = Kinematics(Platform.paper())
    t = np.arange(0, 8.0 + 1e-9, 0.01)
    m = motion.RampedIn(motion.Sines((motion.SineComponent("z", 0.1, 6.0),
                                      motion.SineComponent("rx", math.radians(4), 4.0)),
                                     np.zeros(6)), 2.0, np.zeros(6))
    return kin, m.evaluate(t), hold_reference(t, kin.platform.home_pose())


def tracking_cost(plan, opts: PlannerOptions) -> float:
    """The planner's cost of a plan, from its samples alone: the weighted squared
    deviation at every knot (mm, deg) plus, per control interval of m knots, m times the
    weighted squared deviation jerk scaled by tau^3, the jerk taken as the change of the
    deviation's acceleration over the interval (the reference here is at rest, so that
    acceleration is the platform's)."""
    W = np.asarray(opts.weights) * np.array([1e3] * 3 + [1 / DEG] * 3)
    m = int(round(opts.control_interval / plan.dt))
    jerk = (plan.upper_acc[m::m] - plan.upper_acc[:-m:m]) / (m * plan.dt)
    return float(np.sum((plan.residual * W) ** 2)
                 + m * np.sum((W * opts.jerk_weight ** 3 * jerk) ** 2))


@pytest.mark.slow
def test_sqp_and_ipopt_agree(case):
    """Both solvers end optimal within their own tolerances, both plans keep every limit
    by the independent check, and the two costs agree to a relative 1e-4.  (Where the
    plans themselves stop along the rows held at their bounds depends on each solver's
    path, since the cost is flat there to the solvers' tolerances.)"""
    kin, base, ref = case
    opts = PlannerOptions()
    a = plan_motion(kin, base, ref, replace(opts, solver="sqp"))
    b = plan_motion(kin, base, ref, replace(opts, solver="ipopt"))
    assert a.solver.solver == "sqp+bandqp"
    assert b.solver.solver != "sqp+bandqp"
    for p in (a, b):
        assert p.solver.success, p.solver.status
        rep = check_poses(kin, p.t, p.upper, p.base, upper_rate=p.upper_rate,
                          upper_acc=p.upper_acc, lower_rate=p.base_rate, lower_acc=p.base_acc)
        assert rep.feasible
    ca, cb = tracking_cost(a, opts), tracking_cost(b, opts)
    assert ca > 0 and abs(ca - cb) <= 1e-4 * max(ca, cb), (ca, cb)


@pytest.mark.slow
def test_sqp_and_ipopt_agree_on_coarse_knots():
    """On 20 ms knots (the between-knot rows: turn speed rows curved in the leg
    acceleration, and the quintic inside each interval) both solvers end optimal, keep
    every limit by the independent check, and their costs agree to a relative 1e-4."""
    from test_planner import grid, hold, ramped, sine
    kin = Kinematics(Platform.paper())
    t = grid(8.0, 0.02)
    base, ref = ramped(sine(t, "z", 0.1, 6.0), 2.5), hold(t, kin.platform)
    opts = PlannerOptions()
    a = plan_motion(kin, base, ref, replace(opts, solver="sqp"))
    b = plan_motion(kin, base, ref, replace(opts, solver="ipopt"))
    assert b.solver.solver != "sqp+bandqp"
    for p in (a, b):
        assert p.dt == pytest.approx(0.02)
        assert p.solver.success and not p.solver.fallbacks, p.solver.text
        rep = check_poses(kin, p.t, p.upper, p.base, upper_rate=p.upper_rate,
                          upper_acc=p.upper_acc, lower_rate=p.base_rate, lower_acc=p.base_acc)
        assert rep.feasible
    ca, cb = tracking_cost(a, opts), tracking_cost(b, opts)
    assert ca > 0 and abs(ca - cb) <= 1e-4 * max(ca, cb), (ca, cb)


def _toy_line_search(settings):
    """The SQP's line search on one row curving out of its bound (g = x^2 <= 1, cost
    (x - 3)^2, the step 0 -> 3) with the settings ``settings``: (alpha, x, violation)."""
    from types import SimpleNamespace
    from stewart_plan.planner import sqp

    def rows(x):
        return np.asarray(x, float) ** 2
    sel = SimpleNamespace(lbg=np.array([-np.inf]), ubg=np.array([1.0]))
    prob = SimpleNamespace(g_values=lambda x, sel: rows(x),
                           evaluate_at=lambda x: (None, rows(x), None))
    exact = SimpleNamespace(all_row_values=lambda g: (np.reshape(g, (1, 1)),
                                                      np.zeros((0, 1))),
                            stop_violation=lambda g: np.zeros(0))
    state = SimpleNamespace(prob=prob, exact=exact, rho=10.0, s=settings, sel=sel,
                            cost=SimpleNamespace(value=lambda x: float((x[0] - 3.0) ** 2)))
    return sqp.SQPSolve.line_search(state, np.zeros(1), np.array([3.0]), rows(np.zeros(1)))


def test_line_search_bisects_back_towards_the_refused_step():
    """After halving to an acceptable step, the line search bisects between it and the
    refused one: on a row curving out of its bound (g = x^2 <= 1, cost (x - 3)^2, the
    step 0 -> 3), halving alone stops at alpha 0.25 (x = 0.75); the longest step within
    the 0.02 slack is alpha = sqrt(1.02) / 3 = 0.3367, and three bisections reach 0.3125."""
    from stewart_plan.planner.settings import SQPSettings
    s = SQPSettings()
    alpha, xn, vn = _toy_line_search(s)
    longest = math.sqrt(1.0 + s.violation_slack) / 3.0
    assert 0.25 < alpha <= longest
    assert alpha > longest - 0.25 / 2 ** s.ls_refine
    assert vn <= s.violation_slack + 1e-12
    assert xn[0] == pytest.approx(3.0 * alpha)


def test_line_search_halves_only_without_refinement():
    """With ``ls_refine = 0`` the same line search stops where halving does: alpha 0.25
    (x = 0.75, g = 0.5625 within the bound 1), the refused 0.5 giving g = 2.25."""
    from stewart_plan.planner.settings import SQPSettings
    alpha, xn, vn = _toy_line_search(SQPSettings(ls_refine=0))
    assert alpha == 0.25 and xn[0] == 0.75 and vn == 0.5625 - 1.0   # (its worst violation)


def test_the_solvers_settings_reach_them_through_the_options(case):
    """``PlannerOptions.sqp`` and ``.known_future`` are the settings the planner runs
    with: no step halvings leave every SQP line search failed, which the report says;
    and a known-future MPC without a horizon plans no tick, so the answer is the best
    iterate with that failure named."""
    from stewart_plan.planner import KnownFutureSettings, SQPSettings
    from stewart_plan.status import SolverStatus
    kin, base, ref = case
    opts = PlannerOptions(sqp=SQPSettings(max_halvings=0), ipopt_fallback=False,
                          known_future=KnownFutureSettings(horizon_s=0.0))
    p = plan_motion(kin, base, ref, opts)
    assert plan_motion(kin, base, ref).solver.success
    assert not p.solver.success
    assert p.solver.fallbacks[0] == ("sqp", SolverStatus.LINE_SEARCH_FAILED)
    assert "known-future MPC: a QP failed after 0 ticks" in p.solver.message
    rep = check_poses(kin, p.t, p.upper, p.base, upper_rate=p.upper_rate,
                      upper_acc=p.upper_acc, lower_rate=p.base_rate, lower_acc=p.base_acc)
    assert rep.feasible


def test_settings_are_checked_documented_and_in_the_manual():
    """Every setting is documented exactly once in its class's docstring, the generated
    docs/sqp_settings.md is up to date, and bad values are refused."""
    from dataclasses import fields
    from pathlib import Path
    from stewart_plan.planner.settings import KnownFutureSettings, SQPSettings
    from stewart_plan.planner.settings_doc import documented, settings_markdown
    for cls in (SQPSettings, KnownFutureSettings):
        names = [n for _, ns, _ in documented(cls) for n in ns]
        assert sorted(names) == sorted(f.name for f in fields(cls))
    manual = Path(__file__).resolve().parents[1] / "docs" / "sqp_settings.md"
    assert manual.read_text(encoding="utf-8") == settings_markdown()
    with pytest.raises(ValueError, match="ls_refine"):
        SQPSettings(ls_refine=-1)
    with pytest.raises(ValueError, match="qp_tol_schedule"):
        SQPSettings(qp_tol_schedule=((1e-2, 1e-2),))
    with pytest.raises(ValueError, match="max_rows"):
        KnownFutureSettings(max_rows=math.nan)
    with pytest.raises(AttributeError):
        SQPSettings().flat_rel = 1.0


def test_local_rows_are_the_rows_on_their_columns_with_the_rest_held():
    """The rows of a local QP on columns [a, e) (the step held outside them): every row
    reaching into [a, e) with a nonzero there, and each local row plus its held part is
    the row's value at the whole step (dense products)."""
    from stewart_plan.planner.sqp import local_rows
    rng = np.random.default_rng(11)
    n, W, m = 300, 24, 400
    c0 = np.sort(rng.integers(0, n - W + 1, m))
    Ar = rng.normal(size=(m, W)) * (rng.random((m, W)) < 0.7)
    Ar[::7, :3] = 0.0                                   # leading zeros
    Ar[5] = 0.0                                         # a row without entries
    a, e = 100, 180
    v = rng.normal(size=n)
    v[a:e] = 0.0
    rows, c0s, As, shift = local_rows(c0, Ar, v, a, e)
    dense = np.zeros((m, n))
    for r in range(m):
        dense[r, c0[r]:c0[r] + W] = Ar[r]
    reach = np.flatnonzero(np.any(dense[:, a:e] != 0.0, axis=1))
    assert np.array_equal(rows, reach) and rows.size > 20
    assert np.all((c0s >= 0) & (c0s + W <= e - a))
    xl = rng.normal(size=e - a)
    x = v.copy()
    x[a:e] = xl
    local = np.zeros((rows.size, e - a))
    for i in range(rows.size):
        local[i, c0s[i]:c0s[i] + W] = As[i]
    np.testing.assert_allclose(local @ xl + shift, dense[rows] @ x, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(shift, dense[rows] @ v, rtol=1e-12, atol=1e-12)

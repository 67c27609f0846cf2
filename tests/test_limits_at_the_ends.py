"""Limits at the two ends of a plan.

* A start that keeps every limit but heads out of one: under ``initial = "auto"`` the
  optimizer chooses the start when the plan from the reference's own state breaks a
  limit, and the plan keeps every limit by the independent check; under
  ``initial = "reference"`` the report says which limit the plan breaks and why.
* The independent check's one-sided finite differences at an end: a jerk that changes
  on the last knot interval (a horizon that ends inside a control interval) moves them
  by up to (4/3) h max_jerk, which their tolerance covers; on a sea state whose last knot
  brakes near the acceleration limit, the plan keeps that limit at the knot, by the
  legs' acceleration computed independently from its pose, rate and acceleration there.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from helpers import spy_window_solves
from stewart_plan import bandqp
from stewart_plan.cli import main
from stewart_plan.problem import load_problem
from stewart_plan.reference_ik import numpy_legs
from stewart_plan.robustness import fd_rates, independent_check, run_case

pytestmark = pytest.mark.skipif(not bandqp.available(), reason="no C compiler")

DATA = Path(__file__).parent / "data"
HEADING_OUT = DATA / "sway_start_heading_out_of_joint_limit.toml"
SHORT_LAST = DATA / "sea_horizon_ends_in_a_short_control_interval.toml"


def _report(path: Path):
    import json
    return json.loads(path.read_text())


# --------------------------------------------------------------------------- the start

def test_auto_start_heading_out_of_a_joint_limit_is_chosen_by_the_optimizer(tmp_path):
    """psi of leg 3 keeps its limit at t = 0 and rises through it within 50 ms when
    the plan starts on the reference: the planner chooses the start instead, and the
    plan keeps every limit (the report's check and the independent one)."""
    pb = load_problem(HEADING_OUT)
    base = pb.base_trajectory()
    ref = pb.reference(base)
    legs0 = numpy_legs(pb.platform, ref.pose[:1], np.asarray(base.pose)[:1])
    assert np.degrees(np.abs(legs0["psi"][0]).max()) < 24.25       # the start keeps it
    rc = main(["plan", str(HEADING_OUT), "-o", str(tmp_path / "o"), "--quiet"])
    rep = _report(tmp_path / "o" / "report.json")
    init = rep["solver"]["initial"]
    assert init["mode"] == "auto" and init["used"] == "optimized"
    assert "keeps every limit, but the plan from it breaks leg 3 psi" in init["reason"]
    assert "deg" in init["reason"]
    assert rep["feasible"] is True and rep["violations"] == []
    assert rep["solver"]["feasible"] is True
    assert rc == 1 and rep["compensated"] is False        # the transition is partial
    res = run_case(HEADING_OUT, setpoints=True)
    assert res.check["breaks"] == [] and res.row["sp_feasible"] == 1
    # the chosen start is not the reference's: the top gives way from t = 0
    assert np.abs(res.result.plan.residual[0]).max() > 1e-4


def test_reference_start_heading_out_of_a_joint_limit_is_reported(tmp_path):
    """With ``initial = "reference"`` the start stays fixed: the plan breaks psi, and the
    report's solver table says so (not feasible, the limit named, ``auto`` suggested)."""
    text = HEADING_OUT.read_text().replace('initial = "auto"', 'initial = "reference"')
    path = tmp_path / "ref.toml"
    path.write_text(text)
    rc = main(["plan", str(path), "-o", str(tmp_path / "o"), "--quiet"])
    rep = _report(tmp_path / "o" / "report.json")
    assert rc == 1
    assert rep["solver"]["initial"]["used"] == "reference"
    assert rep["feasible"] is False
    assert {v["limit"] for v in rep["violations"]} == {"psi"}
    assert rep["solver"]["feasible"] is False
    msg = rep["solver"]["status"]
    assert "the plan breaks leg 3 psi" in msg and 'initial = "auto"' in msg


def test_auto_start_whose_coarse_plan_breaks_a_limit_is_left_before_every_knot(
        monkeypatch):
    """The coarse plan from the reference's state already breaks psi on its own knots
    (by 1.6 % of the half range), so under ``"auto"`` the optimizer chooses the start
    at once: the only SQP on every knot is the free start's, the reason names the
    coarse plan's break, and the plan keeps every limit by the independent check."""
    coarse, fine = spy_window_solves(monkeypatch)
    res = run_case(HEADING_OUT)
    s = res.result.plan.solver
    assert coarse[0].lost and coarse[0].violation > 1e-3          # the fixed start's
    assert not any(c.lost for c in coarse[1:])
    assert fine == ["Solve_Succeeded"]
    assert s.initial.used == "optimized"
    assert "but the plan from it breaks leg 3 psi" in s.initial.reason
    assert res.check["breaks"] == [] and s.feasible


def test_a_lost_start_whose_free_start_fails_too_is_planned_in_full(monkeypatch):
    """Should the optimizer's start give no limit-keeping plan, the reference's state is
    planned in full after all: the plan is the one ``initial = "reference"`` gives, bit
    for bit, and the report says which limit it breaks."""
    from stewart_plan.planner import attempts
    real_good = attempts._plan_good
    monkeypatch.setattr(attempts, "_plan_good",
                        lambda p, opts: False if p.free_start else real_good(p, opts))
    pb = load_problem(HEADING_OUT)
    base = pb.base_trajectory()
    ref = pb.reference(base)
    from stewart_plan.kinematics import Kinematics
    from stewart_plan.planner import plan_motion
    kin = Kinematics(pb.platform)
    auto = plan_motion(kin, base, ref, pb.planner, initial="auto")
    strict = plan_motion(kin, base, ref, pb.planner, initial="reference")
    assert auto.solver.initial.used == "reference"
    assert np.array_equal(auto.upper, strict.upper)
    assert not auto.solver.feasible and "the plan breaks leg 3 psi" in auto.solver.text
    # its effort counts the lost coarse solve's and the free start's too
    assert auto.solver.qp_iterations > strict.solver.qp_iterations


# --------------------------------------------------------------------------- the end

def _integrate(jerk: np.ndarray, h: float, l0=0.5, v0=0.05, a0=0.5):
    """Exact length, speed, acceleration (K, n) of a piecewise-constant jerk (K-1, n)."""
    K = jerk.shape[0] + 1
    n = jerk.shape[1]
    l, v, a = (np.empty((K, n)) for _ in range(3))
    l[0], v[0], a[0] = l0, v0, a0
    for k in range(K - 1):
        j = jerk[k]
        l[k + 1] = l[k] + v[k] * h + a[k] * h**2 / 2 + j * h**3 / 6
        v[k + 1] = v[k] + a[k] * h + j * h**2 / 2
        a[k + 1] = a[k] + j * h
    return l, v, a


def test_fd_rates_at_the_end_bound_a_jerk_change_on_the_last_knot_interval():
    """Jerk +J on 3-knot intervals, then -J on a last interval of one knot: the end
    acceleration's one-sided estimate is off by (4/3) h J exactly (the bound, attained),
    which the fourth-difference estimate alone does not cover and the jerk-limit bound
    does; the speed stays within its own bound h^2 J / 3."""
    h, J = 0.01, 40.0
    jerk = np.full((400, 1), J)
    jerk[-1] = -J
    l, v, a = _integrate(jerk, h)
    fv, fa, tv0, ta0 = fd_rates(l, h)
    err = abs(fa[-1, 0] - a[-1, 0])
    assert err == pytest.approx(4 * h / 3 * J, rel=1e-6)
    assert err > ta0[-1, 0]                          # without the jerk limit: not covered
    fv, fa, tv, ta = fd_rates(l, h, max_jerk=J)
    assert err <= ta[-1, 0] * (1 + 1e-9)
    assert abs(fv[-1, 0] - v[-1, 0]) <= tv[-1, 0]
    # away from the ends the tolerances are those of the data alone
    np.testing.assert_array_equal(ta[1:-1], ta0[1:-1])
    np.testing.assert_array_equal(tv[1:-1], tv0[1:-1])


def test_fd_rates_end_bound_holds_for_random_jerks_within_the_limit(rng):
    """Random jerks within +-J changing at random knots near both ends: the one-sided
    errors stay within the bounds (4/3) h J and h^2 J / 3 at both ends."""
    h, J = 0.01, 25.0
    for _ in range(50):
        jerk = np.repeat(rng.uniform(-J, J, (80, 6)), 3, axis=0)[:rng.integers(200, 239)]
        jerk[-rng.integers(1, 3):] = rng.uniform(-J, J, 6)
        jerk[:rng.integers(1, 3)] = rng.uniform(-J, J, 6)
        l, v, a = _integrate(jerk, h)
        fv, fa, tv, ta = fd_rates(l, h, max_jerk=J)
        for k in (0, -1):
            assert np.all(np.abs(fa[k] - a[k]) <= ta[k] * (1 + 1e-9))
            assert np.all(np.abs(fv[k] - v[k]) <= tv[k] * (1 + 1e-9) + 1e-15)


def _leg_accel_from_state(platform, upper, rate, acc, base, base_rate, base_acc,
                          eps=1e-4):
    """(6,) m/s^2: the legs' acceleration at one instant from the top's and the base's
    pose, rate and acceleration (6,), by central differences of the numpy IK along their
    second-order Taylor paths (the pose's jerk does not enter the acceleration)."""
    s = np.array([-eps, 0.0, eps])[:, None]
    U = upper + rate * s + acc * s**2 / 2
    B = base + base_rate * s + base_acc * s**2 / 2
    L = numpy_legs(platform, U, B)["length"]
    return (L[2] - 2 * L[1] + L[0]) / eps**2


def test_plan_ending_in_a_short_control_interval_keeps_the_accel_limit_at_its_last_knot():
    """1340 knots: the last control interval has one knot interval, where leg 4's jerk
    changes.  The plan keeps the acceleration limit at the last knot (by the numpy IK
    on its state there), its one-sided estimate is off by more than the data-only
    tolerance, and the independent check finds no break."""
    res = run_case(SHORT_LAST, setpoints=False)
    plan, p = res.result.plan, res.result.problem.platform
    assert (plan.t.size - 1) % 3 == 1
    a_end = _leg_accel_from_state(p, plan.upper[-1], plan.upper_rate[-1],
                                  plan.upper_acc[-1], plan.base[-1], plan.base_rate[-1],
                                  plan.base_acc[-1])
    np.testing.assert_allclose(a_end, plan.legs.acceleration[-1], atol=1e-5)
    assert np.abs(a_end).max() <= p.max_accel
    assert np.abs(a_end).max() > 0.95 * p.max_accel               # braking near the limit
    fv, fa, tv0, ta0 = fd_rates(plan.legs.length, plan.dt)
    assert np.any(np.abs(fa[-1] - a_end) > ta0[-1])      # leg 4: 196 against 87 mm/s^2
    assert res.check["breaks"] == []
    assert res.row["exit_code"] == 1 and res.result.check.feasible     # partial only
    assert independent_check(res.result.problem, plan)["over"]["accel"] > 0

"""The causal controller's catch-up against the force limits: the acceleration headroom
a target leaves (checked against the inverse dynamics directly), the forces of a cold
start's catch-up, runs far from the limits unchanged, and a payload whose push and pull
limits bind (the simulate report's margins against the applied motion's forces)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from stewart_plan import Kinematics
from stewart_plan.control import controller as controller_module
from stewart_plan.control.controller import CausalController
from stewart_plan.control.legs import GUARD_MARGIN_SCALE
from stewart_plan.control.predictors import make_predictor
from stewart_plan.control.simulate import reference_on, simulate
from stewart_plan.problem import load_problem

from helpers import applied_forces, exact_hold_forces, payload_sea_problem

DATA = Path(__file__).parent / "data"
PROBLEMS = Path(__file__).parent.parent / "problems"

def problem(push: float = 1000.0, T: float = 3.0):
    """40 kg on the paper platform on a 1:10 model-scale sea (its legs push 64-77 N), 20 ms
    latency, AR (:func:`helpers.payload_sea_problem`)."""
    return payload_sea_problem(push, T, '[controller]\nlatency_s = 0.02\npredictor = "ar"\n')


def guard_push(pr) -> float:
    """The push limit the controller keeps: the guard's share of the force margin."""
    return pr.platform.max_push_force * (1 - GUARD_MARGIN_SCALE * pr.planner.force_margin)


# --------------------------------------------------------------------------- the headroom

def test_the_catch_up_headroom_is_the_largest_acceleration_that_keeps_the_limit():
    """At a target near the push limit the headroom c is tight: every leg acceleration
    within c of the target's keeps the limit, and c times the worst signs puts the
    binding leg on it.  Checked through the inverse kinematics' leg accelerations and
    the inverse dynamics directly (not the controller's mass matrix)."""
    peak = exact_hold_forces(problem()).max()
    pr = problem(push=1.2 * peak)
    kin = Kinematics(pr.platform)
    ctrl = CausalController(kin, lambda t: reference_on(pr, t),
                            make_predictor(pr.controller, pr.base), options=pr.planner)
    try:
        b = pr.base.evaluate(np.array([1.3]))
        qb, rb, ab = b.pose[0], b.rate[0], b.acc[0]
        up = pr.platform.home_pose() + np.array([2e-3, -1e-3, 3e-3, 0.01, -0.02, 0.005])
        ur = np.array([0.01, 0.0, -0.02, 0.02, 0.0, 0.01])
        ua = np.array([0.05, 0.02, -0.1, 0.02, 0.05, 0.0])
        st = kin.inverse(up, qb, ur, rb, ua, ab)
        c = ctrl.catch_up_headroom(up, ur, ua, qb, rb, ab, np.asarray(st.jacobian_upper))
    finally:
        ctrl.close()
    assert c is not None and 0 < c < pr.platform.max_accel
    dyn = pr.dynamics()
    # leg accelerations are affine in the upper's: l'' = G q_U'' + l''(0)
    zero = np.asarray(kin.inverse(up, qb, ur, rb, 0 * ua, ab).acceleration)
    G = np.column_stack([np.asarray(kin.inverse(up, qb, ur, rb, e, ab).acceleration) - zero
                         for e in np.eye(6)])
    l0 = np.asarray(st.acceleration)

    def forces(dl):       # (n, 6) leg accelerations off the target's -> (n, 6) N
        acc = np.linalg.solve(G, (l0 + dl - zero).T).T
        n = acc.shape[0]
        return np.asarray(dyn.leg_forces(np.tile(up, (n, 1)), np.tile(qb, (n, 1)),
                                         np.tile(ur, (n, 1)), np.tile(rb, (n, 1)), acc,
                                         np.tile(ab, (n, 1))))
    limit = guard_push(pr)
    F0 = forces(np.zeros((1, 6)))[0]
    M = np.column_stack([forces(np.eye(6)[[j]])[0] - F0 for j in range(6)])
    i = int(np.argmin((limit - F0) / np.abs(M).sum(1)))
    worst = c * np.sign(M[i])[None]
    assert forces(worst)[0, i] == pytest.approx(limit, abs=1e-6 * limit)
    assert forces(1.01 * worst)[0, i] > limit
    rng = np.random.default_rng(3)
    assert forces(rng.uniform(-c, c, (200, 6))).max() <= limit + 1e-9


# --------------------------------------------------------------------------- the catch-up

def test_a_cold_starts_catch_up_keeps_a_push_limit_it_leaves_room_under():
    """A push limit 20 % above exact inversion's peak: the time-optimal catch-up from
    mid-stroke at rest (legs at the acceleration limit, each on its own) loads the legs
    50 N beyond it; slowed to the headroom the target leaves, it keeps it, and the top
    still closes on the reference."""
    peak = exact_hold_forces(problem()).max()
    pr = problem(push=1.2 * peak, T=4.0)
    res = simulate(pr, references=False, threaded=False)
    t, F = applied_forces(pr, res)
    assert F.max() <= pr.platform.max_push_force, (F.max(), pr.platform.max_push_force)
    assert res.ticks.brake == 0
    late = res.t >= 2.0
    assert np.abs(res.residual[late, :3]).max() < 2e-3


@pytest.mark.parametrize("name", ["sea_state_model_scale_ok", "sea_state_beyond_envelope"])
def test_far_from_the_force_limits_the_catch_up_is_unchanged(name, monkeypatch):
    """Without a payload the paper platform's legs stay far below its 1 kN limits: the
    run is the same, bit for bit, as one whose controller keeps no force limit."""
    pr = load_problem(PROBLEMS / f"{name}.toml").with_duration(2.0)
    assert pr.payload is None or pr.payload.mass_kg == 0.0
    res = simulate(pr, references=False, threaded=False)
    monkeypatch.setattr(controller_module, "catch_up_force_limits", lambda *a: None)
    plain = simulate(pr, references=False, threaded=False)
    assert np.array_equal(res.setpoints.stroke, plain.setpoints.stroke)
    assert np.array_equal(res.residual, plain.residual)


# --------------------------------------------------------------------------- tight limits

@pytest.fixture(scope="module")
def tight():
    """The payload off the axis with push and pull limits at 95 % of exact inversion's
    needs, and its 20 s closed-loop run."""
    pr = load_problem(DATA / "sea_model_scale_payload_tight_forces.toml")
    return pr, simulate(pr, references=False, threaded=False)


@pytest.mark.slow
def test_the_tight_problems_limits_bind(tight):
    pr, _ = tight
    F = exact_hold_forces(pr)
    assert pr.platform.max_push_force == pytest.approx(0.95 * F.max(), rel=1e-9)
    assert pr.platform.max_pull_force == pytest.approx(0.95 * -F.min(), rel=1e-9)


@pytest.mark.slow
def test_simulates_report_gives_the_applied_forces_margins(tight):
    """The report's push and pull margins are those of the applied motion (the forward
    kinematics of the setpoints on the true base, differentiated here), and it does not
    claim feasibility where they are broken."""
    pr, res = tight
    t, F = applied_forces(pr, res)
    rep = res.report()
    knots = np.isin(np.round(t, 9), np.round(res.t, 9))
    push, pull = pr.platform.max_push_force, pr.platform.max_pull_force
    for key, independent in (("push_force", push - F[knots].max()),
                             ("pull_force", pull + F[knots].min())):
        assert rep["margins"][key]["margin"] == pytest.approx(independent, abs=0.02 * push)
    broken = {v["limit"] for v in rep["violations"]}
    assert {"push_force", "pull_force"} <= broken and rep["feasible"] is False


@pytest.mark.slow
def test_the_applied_forces_keep_tight_limits_after_the_start(tight):
    """The payload's static load breaks the push limit at the reference (142 N at rest
    against 140.3 N): the MPC shifts the top to where it keeps the limits, as the offline
    plan does (x forward, ry negative), and the applied forces keep push and pull once
    the cold start's catch-up is over."""
    pr, res = tight
    t, F = applied_forces(pr, res)
    late = t >= 2.0
    assert F[late].max() <= pr.platform.max_push_force
    assert -F[late].min() <= pr.platform.max_pull_force
    dev = res.residual[res.t >= 2.0].mean(axis=0)
    assert dev[0] > 2e-3 and dev[4] < -np.radians(2.0)

"""The MPC's static shift (:class:`stewart_plan.planner.static_shift.StaticShift`): where
the payload's static load breaks a force limit at the reference, the shift converges on
the nearest pose (in the tracking cost's metric) whose static loads keep the bounds,
checked against the inverse dynamics directly and against scipy's SLSQP; where the
static load keeps them, there is no shift; and the MPC's cost tracks the shifted
reference."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize

from stewart_plan import Kinematics
from stewart_plan.planner import RecedingHorizonMPC
from stewart_plan.problem import load_problem

from helpers import payload_sea_problem

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def tight():
    """40 kg 0.11 m off the axis: 142 N of static push against a 140.3 N limit."""
    pr = load_problem(DATA / "sea_model_scale_payload_tight_forces.toml")
    mpc = RecedingHorizonMPC(Kinematics(pr.platform), 2.0, 0.02, pr.planner, control_every=5,
                             static_shift=True)
    return pr, mpc


def static(pr, upper, base):
    """Static leg forces (n, 6) N by the problem's inverse dynamics, rates zero."""
    z = np.zeros_like(upper)
    return np.asarray(pr.dynamics().leg_forces(upper, base, z, z, z, z))


def bounds(pr):
    """The MPC's static bounds from the limits: push (1 - mu) and the pull limit less
    the margin of the legs' static load at home (mu times the largest leg force)."""
    mu = pr.planner.force_margin
    home = pr.platform.home_pose()[None]
    load = np.abs(static(pr, home, np.zeros((1, 6)))).max()
    push, pull = pr.platform.max_push_force, pr.platform.max_pull_force
    assert pull < load and push < load          # both limits below the static load
    return -(pull - mu * load), push - mu * load


def test_the_margins_of_a_limit_below_the_load(tight):
    pr, mpc = tight
    lo, hi = bounds(pr)
    c = mpc.model.rows["force"].cols
    assert mpc.transcription.glo[c] == pytest.approx(np.full(6, lo), rel=1e-12)
    assert mpc.transcription.ghi[c] == pytest.approx(np.full(6, hi), rel=1e-12)


def test_the_shift_converges_on_the_nearest_statically_feasible_pose(tight):
    pr, mpc = tight
    ss = mpc.static_shift
    ss.shift = np.zeros(6)
    K = mpc.K
    ref = np.tile(pr.platform.home_pose(), (K, 1))
    base = np.zeros((K, 6))
    base[:, 3] = np.radians(0.5) * np.sin(np.linspace(0, 2, K))      # a slow roll
    lo, hi = bounds(pr)
    k = ss.knots
    assert static(pr, ref[k], base[k]).max() > hi              # it breaks the push bound
    steps = []
    for i in range(300):
        before = ss.shift.copy()
        ss.update(float(i), ref, base)
        steps.append(np.abs(ss.shift - before))
    steps = np.array(steps)
    assert np.all(steps <= ss.trust * (1 + 1e-9))              # within the trust region
    o = ss.shift
    F = static(pr, ref[k] + o, base[k])
    assert F.max() <= hi + 1e-3 and F.min() >= lo - 1e-3
    # the nearest such pose in the cost's metric, by SLSQP on the exact forces (in mm
    # and mrad: z = 1e3 s)
    Hz = ss.metric * 1e-6
    Hz = Hz / np.abs(Hz).max()
    cons = [{"type": "ineq", "fun": lambda z: (hi - static(pr, ref[k] + z / 1e3, base[k])).ravel()},
            {"type": "ineq", "fun": lambda z: (static(pr, ref[k] + z / 1e3, base[k]) - lo).ravel()}]
    best = minimize(lambda z: 0.5 * z @ Hz @ z, np.zeros(6), jac=lambda z: Hz @ z,
                    constraints=cons, method="SLSQP", options={"ftol": 1e-12, "maxiter": 500})
    # (status 8, a line search at the optimum to rounding, is SLSQP's answer too: the
    # last bits of the forces vary with the kernels' threads)
    assert best.success or best.status == 8, best.message
    assert np.all(np.concatenate([c["fun"](best.x) for c in cons]) >= -1e-6)
    z = o * 1e3
    assert 0.5 * z @ Hz @ z == pytest.approx(best.fun, rel=2e-3)
    assert z == pytest.approx(best.x, abs=0.2)
    # the offline plan's direction: the top forward, pitched nose down
    assert o[0] > 2e-3 and o[4] < -np.radians(2.0)


def test_no_shift_where_the_static_load_keeps_the_limits():
    """40 kg on the axis, push limit 5 % above the static load: no shift at any step."""
    pr = payload_sea_problem(1000.0, 2.0, "")
    load = np.abs(static(pr, pr.platform.home_pose()[None], np.zeros((1, 6)))).max()
    pr = payload_sea_problem(1.05 * load, 2.0, "")
    mpc = RecedingHorizonMPC(Kinematics(pr.platform), 2.0, 0.02, pr.planner, control_every=5,
                             static_shift=True)
    ref = np.tile(pr.platform.home_pose(), (mpc.K, 1))
    for i in range(20):
        assert not mpc.static_shift.update(float(i), ref, np.zeros((mpc.K, 6))).any()


def test_the_cost_tracks_the_shifted_reference(tight):
    """Without rows, a start at the shift stays there: the QP's unconstrained optimum
    u = -g puts every control point on the shift."""
    _, mpc = tight
    o = np.array([5e-3, -1e-3, 2e-3, 0.01, -0.07, 0.02])
    g = mpc.G @ np.tile(o, 3) - mpc._Go @ o
    x = -(mpc._Rinv @ g)[:mpc.n]
    assert x.reshape(-1, 6) == pytest.approx(np.tile(o, (mpc.ncp - 3, 1)), abs=1e-12)

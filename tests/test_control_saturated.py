"""The causal controller at the speed limit: a target the plan asks beyond it is met at
the limit (``LimitGuard.saturated``), not braked from."""
from __future__ import annotations

import tomllib

import numpy as np
import pytest
import ruckig

from stewart_plan import Kinematics, Platform
from stewart_plan.control.controller import CausalController, LegState
from stewart_plan.control.predictors import Hold
from stewart_plan.control.simulate import simulate
from stewart_plan.planner import hold_reference
from stewart_plan.problem import parse_problem

from helpers import check_every_limit

SEA = """
[base]
kind = "sea_state"
hs_m = 1.0
tp_s = 10.0
heading_deg = 150.0
scale = 10.0
seed = 5
duration_s = 4.0
[smoothing]
rate_hz = 100
"""


@pytest.fixture(scope="module")
def kin():
    return Kinematics(Platform.paper())


@pytest.fixture(scope="module")
def ctrl(kin):
    p = kin.platform
    c = CausalController(kin, lambda t: hold_reference(t, p.home_pose()), Hold(),
                         setpoint_rate_hz=100)
    yield c
    c.close()


def _reachable(lim, state: LegState, target: LegState) -> bool:
    """Ruckig (independent of the guard) finds a move of each leg from ``state`` to
    ``target`` within the limits."""
    for j in range(6):
        inp = ruckig.InputParameter(1)
        inp.max_velocity, inp.max_acceleration = [lim.v_max], [lim.a_max]
        inp.max_jerk = [lim.j_max]
        inp.current_position = [state.length[j]]
        inp.current_velocity = [state.velocity[j]]
        inp.current_acceleration = [state.acceleration[j]]
        inp.target_position = [target.length[j]]
        inp.target_velocity = [target.velocity[j]]
        inp.target_acceleration = [target.acceleration[j]]
        try:
            res = ruckig.Ruckig(1).calculate(inp, ruckig.Trajectory(1))
        except (RuntimeError, ruckig.RuckigError):
            return False
        if res not in (ruckig.Result.Working, ruckig.Result.Finished):
            return False
    return True


def test_saturated_target_keeps_the_speed_limit_before_and_after(ctrl):
    """Random targets up to twice the limits: the saturated one has the same lengths,
    speed and acceleration within the limits with |v| + a^2 / 2 j <= v_max (the speed
    limit kept after it, and before: ruckig reaches it from rest, which it refuses for
    a target at the limit still decelerating); a target that already keeps that is
    left as it is."""
    L = ctrl.lim
    rng = np.random.default_rng(3)
    mid = np.full(6, (L.l_lo + L.l_hi) / 2)
    rest = LegState(mid - 0.03, np.zeros(6), np.zeros(6))
    for _ in range(200):
        tg = LegState(mid + rng.uniform(-0.01, 0.01, 6), rng.uniform(-2, 2, 6) * L.v_max,
                      rng.uniform(-2, 2, 6) * L.a_max)
        s = ctrl.saturated(tg)
        np.testing.assert_array_equal(s.length, tg.length)
        v, a = s.velocity, s.acceleration
        assert np.all(np.abs(v) <= L.v_max) and np.all(np.abs(a) <= L.a_max)
        assert np.all(np.abs(v) + a * a / (2 * L.j_max) <= L.v_max * (1 + 1e-12))
        assert ctrl.speed_recoverable(s) and ctrl.speed_recoverable(
            LegState(s.length, -v, a))
        assert _reachable(L, rest, s)
        again = ctrl.saturated(s)
        np.testing.assert_allclose(again.velocity, v, rtol=0, atol=1e-15)
        np.testing.assert_allclose(again.acceleration, a, rtol=0, atol=1e-12)
    # at the limit, decelerating: ruckig refuses the target, and accepts it saturated
    at = LegState(mid, np.full(6, L.v_max), np.full(6, -0.3 * L.a_max))
    assert not _reachable(L, rest, at)
    s = ctrl.saturated(at)
    np.testing.assert_array_equal(s.acceleration, 0.0)
    assert _reachable(L, rest, s)


def _sea():
    return parse_problem(tomllib.loads(SEA), "sea.toml")


def test_a_plan_beyond_the_speed_limit_is_met_at_the_limit_not_braked(kin, monkeypatch):
    """Beyond the envelope the AR forecast falls short of the base and the plan asks
    more than the speed limit: the legs are taken there at the limit (ticks counted as
    ``saturated``), where without it they brake; every limit is kept, and the top is
    held better (z RMS from 1 s on)."""
    res = simulate(_sea(), kin, references=False, threaded=False)
    ticks = res.report()["controller"]["ticks"]
    check_every_limit(res, kin)
    monkeypatch.setattr(CausalController, "SATURABLE", ())
    braked = simulate(_sea(), kin, references=False, threaded=False)
    bt = braked.report()["controller"]["ticks"]
    check_every_limit(braked, kin)
    assert bt["saturated"] == 0 and bt["brake"] >= 5
    assert ticks["saturated"] >= 3 and ticks["brake"] < bt["brake"]

    def z_rms(r):
        m = r.t >= 1.0
        return float(np.sqrt(np.mean(r.residual[m, 2] ** 2)))
    assert z_rms(res) < z_rms(braked)


def test_after_a_brake_the_legs_catch_up_with_the_plan_without_re_anchoring(kin,
                                                                             monkeypatch):
    """A brake (here three planted refusals of a joint limit, 1 s into a sea within the
    envelope) leaves the MPC on its own plan: no job re-anchors on the braked legs, the
    legs catch up with the plan, and the top is back within 2 mm of z 0.5 s later, with
    every limit kept."""
    from stewart_plan.control.guard import LimitGuard
    pb = replace_sea(hs=0.4, T=2.5)
    orig = LimitGuard.move_reason            # the guard's checks inside the tick
    hits = []

    def planted(self, target, aim=None):
        if 50 <= self._tick <= 52 and aim is not None:
            hits.append(self._tick)
            return "target joint"
        return orig(self, target, aim)

    monkeypatch.setattr(LimitGuard, "move_reason", planted)
    res = simulate(pb, kin, references=False, threaded=False)
    ticks = res.report()["controller"]["ticks"]
    assert ticks["brake"] == 3 and hits
    assert ticks["reanchor"] == 0 and ticks["saturated"] == 0
    check_every_limit(res, kin)
    m = res.t >= 1.6
    assert np.abs(res.residual[m, 2]).max() < 2e-3
    # the brake did give up compensation for a while (the planted refusals acted)
    b = (res.t > 1.0) & (res.t < 1.6)
    assert np.abs(res.residual[b, 2]).max() > np.abs(res.residual[m, 2]).max()


def replace_sea(hs: float, T: float):
    text = SEA.replace("hs_m = 1.0", f"hs_m = {hs}").replace("duration_s = 4.0",
                                                            f"duration_s = {T}")
    return parse_problem(tomllib.loads(text), "sea.toml")


def test_the_tracking_quintic_is_the_interpolant_of_both_states_and_flags_the_limits():
    """LegMover.quintic against the quintic solved independently (a 6x6 linear system of
    the two end states per leg) at the period's setpoints, and its limit flags against
    the setpoints' own extremes (stroke, speed, acceleration and the jerk of successive
    setpoints)."""
    from stewart_plan.control.legs import ControllerLimits, LegMover
    from stewart_plan.planner import PlannerOptions
    p = Platform.paper()
    lim = ControllerLimits.of(p, PlannerOptions())
    rng = np.random.default_rng(3)
    mid = p.min_length + p.stroke / 2
    flags = []
    for sub, dt in ((2, 0.002), (5, 0.005), (20, 0.02)):
        mover = LegMover(lim, dt, sub, dt / sub)
        for T in (dt, 0.1):
            s0 = LegState(mid + rng.uniform(-0.05, 0.05, 6), rng.uniform(-0.08, 0.08, 6),
                          rng.uniform(-0.5, 0.5, 6))
            s1 = LegState(s0.length + rng.uniform(-0.01, 0.01, 6), rng.uniform(-0.08, 0.08, 6),
                          rng.uniform(-0.5, 0.5, 6))
            # legs 0-2 carry their motion on (a smooth path: within the limits), 3-5 jump
            s0.acceleration[:3] *= 0.01
            a = s0.acceleration[:3]
            s1.length[:3] = s0.length[:3] + s0.velocity[:3] * T + a * T * T / 2 + 1e-9
            s1.velocity[:3] = s0.velocity[:3] + a * T
            s1.acceleration[:3] = a
            P, V, A, ok = mover.quintic(s0, s1, T)
            flags.append(ok)
            t = mover.sp_times
            for j in range(6):
                M = np.array([[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 0, 2, 0, 0, 0],
                              [1, T, T**2, T**3, T**4, T**5],
                              [0, 1, 2 * T, 3 * T**2, 4 * T**3, 5 * T**4],
                              [0, 0, 2, 6 * T, 12 * T**2, 20 * T**3]])
                c = np.linalg.solve(M, [s0.length[j], s0.velocity[j], s0.acceleration[j],
                                        s1.length[j], s1.velocity[j], s1.acceleration[j]])
                np.testing.assert_allclose(P[:, j], np.polyval(c[::-1], t), rtol=0, atol=1e-12)
                np.testing.assert_allclose(V[:, j], np.polyval(np.polyder(c[::-1]), t),
                                           rtol=0, atol=1e-9)
                np.testing.assert_allclose(A[:, j], np.polyval(np.polyder(c[::-1], 2), t),
                                           rtol=0, atol=1e-6)
                jerk = np.diff(np.concatenate([[s0.acceleration[j]], A[:, j]])) / (dt / sub)
                within = (P[:, j].min() >= lim.l_lo and P[:, j].max() <= lim.l_hi and
                          np.abs(V[:, j]).max() <= lim.v_max and
                          np.abs(A[:, j]).max() <= lim.a_max and np.abs(jerk).max() <= lim.j_max)
                assert bool(ok[j]) == within
    flags = np.array(flags)
    assert flags.any() and not flags.all()      # both kinds of leg were checked

"""Tests of the ruckig smoother (stewart_plan.smoothing).

Knots come from analytic leg motions (sines, states differentiated exactly).  The
sampled setpoints are checked *independently* of the smoother's own bookkeeping:

* at each knot time the sample equals the knot state;
* between samples the stream is a valid jerk-bounded motion: with |jerk| <= J everywhere,
  Taylor's theorem bounds p[n+1] - (p + v h + a h^2/2), v[n+1] - (v + a h) and
  a[n+1] - a by J h^3/6, J h^2/2 and J h.  A profile that missed a knot by e would jump
  by e at the knot and break the first bound once e > J h^3/6 (3.3e-12 m at 10 kHz).
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from stewart_plan.errors import StewartInputError
from stewart_plan.geometry import Platform
from stewart_plan.smoothing import (PHASE_COMPENSATION, PHASE_HOMING, PHASE_PARKING, PHASES,
                                    KnotStates, Setpoints, smooth)
from stewart_plan.smoothing.benchmark import benchmark_smoothing

P = Platform.paper()
MID = P.min_length + 0.5 * P.stroke


def sine_knots(seconds=2.0, knot_hz=100.0, amp=None, omega=None, phase=None, center=MID):
    """Leg i: center + c_i sin(w_i t + phi_i), exact derivatives at the knots."""
    amp = np.array([2e-3, 3e-3, 4e-3, 5e-3, 1e-3, 6e-3]) if amp is None else np.asarray(amp)
    omega = 2 * np.pi * np.array([0.3, 0.5, 0.7, 0.4, 0.9, 0.2]) if omega is None else omega
    phase = np.linspace(0, 2.5, 6) if phase is None else phase
    t = np.arange(int(round(seconds * knot_hz)) + 1) / knot_hz
    arg = omega * t[:, None] + phase
    return KnotStates(t, center + amp * np.sin(arg), amp * omega * np.cos(arg),
                      -amp * omega ** 2 * np.sin(arg))


def assert_jerk_consistent(sp: Setpoints, jmax: float, slack: float = 1e-12):
    """The sample stream is a motion with |jerk| <= jmax (Taylor bounds, see module doc)."""
    h = 1.0 / sp.rate_hz
    p, v, a = sp.stroke, sp.velocity, sp.acceleration
    dp = p[1:] - (p[:-1] + v[:-1] * h + a[:-1] * h ** 2 / 2)
    dv = v[1:] - (v[:-1] + a[:-1] * h)
    da = a[1:] - a[:-1]
    assert np.max(np.abs(dp)) <= jmax * h ** 3 / 6 + slack
    assert np.max(np.abs(dv)) <= jmax * h ** 2 / 2 + 1e3 * slack
    assert np.max(np.abs(da)) <= jmax * h * (1 + 1e-9)


def assert_within_limits(sp: Setpoints, plat: Platform, rel=1e-9):
    assert np.max(np.abs(sp.velocity)) <= plat.max_speed * (1 + rel)
    assert np.max(np.abs(sp.acceleration)) <= plat.max_accel * (1 + rel)
    assert np.max(np.abs(sp.jerk)) <= plat.max_jerk * (1 + rel)


# --------------------------------------------------------------------------- on time

def test_knots_reached_on_time_and_limits_kept():
    knots = sine_knots()
    sp = smooth(P, knots, rate_hz=10000.0, homing=False, parking=False)
    # sample grid: uniform at the rate, first sample at the first knot
    assert np.allclose(np.diff(sp.t), 1e-4, atol=1e-12)
    assert sp.t[0] == knots.t[0]
    # samples at the knot times are the knot states
    idx = np.rint((knots.t - sp.t[0]) * sp.rate_hz).astype(int)
    assert np.allclose(sp.t[idx], knots.t, atol=1e-12)
    assert np.max(np.abs(sp.length[idx] - knots.length)) <= 1e-9
    assert np.max(np.abs(sp.velocity[idx] - knots.velocity)) <= 1e-9
    assert np.max(np.abs(sp.acceleration[idx] - knots.acceleration)) <= 1e-9
    # ... and the profile before each knot really arrives there (no jumps)
    assert_jerk_consistent(sp, P.max_jerk)
    assert_within_limits(sp, P)
    assert np.max(sp.knot_error) <= 1e-9
    assert np.all(sp.lateness == 0) and sp.summary.on_time
    assert sp.summary.n_late_knots == 0
    assert sp.ruckig_cycles == knots.t.size - 1
    assert np.all(sp.phase == PHASE_COMPENSATION)


def test_fast_knots_near_limits_reach_knots_within_1e9():
    """Sines at half the speed/accel/jerk limits: ruckig's profiles are nearly time-optimal
    (the hard case for its solver tolerances); knots must still be met to 1e-9 m."""
    from stewart_plan.smoothing.benchmark import sine_knots as limit_sines
    knots = limit_sines(P, seconds=20.0, knot_hz=100.0, fraction=0.5, seed=3)
    sp = smooth(P, knots, rate_hz=1000.0, homing=False, parking=False)
    assert np.max(sp.knot_error) <= 1e-9
    assert sp.summary.on_time
    idx = np.rint((knots.t - sp.t[0]) * sp.rate_hz).astype(int)
    assert np.max(np.abs(sp.length[idx] - knots.length)) <= 1e-9
    assert_within_limits(sp, P)
    assert_jerk_consistent(sp, P.max_jerk, slack=1e-11)


def test_jerk_is_mean_over_following_period():
    sp = smooth(P, sine_knots(1.0), rate_hz=1000.0, homing=False, parking=False)
    np.testing.assert_allclose(sp.jerk[:-1], np.diff(sp.acceleration, axis=0) * 1000.0,
                               rtol=0, atol=1e-9)
    assert np.all(sp.jerk[-1] == 0)


# --------------------------------------------------------------------------- homing / parking

def test_homing_and_parking():
    knots = sine_knots(1.0)
    home = MID + np.array([-0.02, 0.01, 0.03, -0.01, 0.0, 0.005])
    sp = smooth(P, knots, rate_hz=1000.0, home=home)
    comp = sp.phase_slice("compensation")
    hom = sp.phase_slice("homing")
    park = sp.phase_slice("parking")
    assert hom.start == 0 and hom.stop == comp.start and comp.stop == park.start
    assert park.stop == sp.n_samples
    # homing occupies negative times and compensation starts exactly at t = 0
    assert sp.t[comp.start] == 0.0
    assert np.all(sp.t[hom] < 0)
    assert np.all(sp.phase[hom] == PHASE_HOMING) and np.all(sp.phase[park] == PHASE_PARKING)
    np.testing.assert_allclose(np.diff(sp.t), 1e-3, atol=1e-12)
    # starts at the home state, at rest
    np.testing.assert_allclose(sp.length[0], home, atol=1e-12)
    assert np.all(sp.velocity[0] == 0) and np.all(sp.acceleration[0] == 0)
    # reaches the first knot state at t = 0
    i0 = comp.start
    np.testing.assert_allclose(sp.length[i0], knots.length[0], atol=1e-12)
    np.testing.assert_allclose(sp.velocity[i0], knots.velocity[0], atol=1e-12)
    np.testing.assert_allclose(sp.acceleration[i0], knots.acceleration[0], atol=1e-12)
    # synchronised: no leg gets there early and waits -- each still moves a tick before
    before = sp.length[i0 - 1]
    assert np.all(np.abs(before - knots.length[0]) > 1e-12)
    # parking: after the last knot time, ends at mid-stroke at rest, all legs together
    assert np.all(sp.t[park] > knots.t[-1])
    np.testing.assert_allclose(sp.length[-1], MID, atol=1e-12)
    assert np.all(np.abs(sp.velocity[-1]) < 1e-12) and np.all(np.abs(sp.acceleration[-1]) < 1e-12)
    assert np.all(np.abs(sp.length[-2] - MID) > 1e-12)
    assert_jerk_consistent(sp, P.max_jerk, slack=1e-11)
    assert_within_limits(sp, P)


def test_homing_and_parking_can_be_disabled():
    knots = sine_knots(0.5)
    sp = smooth(P, knots, homing=False, parking=False)
    assert sp.t[0] == 0.0 and np.isclose(sp.t[-1], knots.t[-1], atol=1e-12)
    assert sp.n_samples == 501
    sp2 = smooth(P, knots, homing=True, parking=False)
    assert sp2.t[0] < 0 and np.isclose(sp2.t[-1], knots.t[-1], atol=1e-12)


def test_homing_from_moving_state_and_bad_home():
    knots = sine_knots(0.5)
    state = np.stack([np.full(6, MID - 0.01), np.full(6, 0.01), np.zeros(6)])
    sp = smooth(P, knots, home=state, parking=False)
    np.testing.assert_allclose(sp.velocity[0], 0.01, atol=1e-12)
    with pytest.raises(StewartInputError, match="home"):
        smooth(P, knots, home=[0.5, 0.5])
    with pytest.raises(StewartInputError, match="park"):
        smooth(P, knots, park=np.stack([np.full(6, MID), np.full(6, 1.0), np.zeros(6)]))


# --------------------------------------------------------------------------- late knots

def test_too_fast_knots_are_late_and_reported():
    # jerk of the plan ~ c w^3 = 2.5e-4 * 60^3 = 54 m/s^3 > 20 (speed, accel within limits)
    knots = sine_knots(0.5, amp=np.full(6, 2.5e-4), omega=np.full(6, 60.0),
                       phase=np.linspace(0, 1, 6))
    assert np.max(np.abs(knots.velocity)) < P.max_speed
    assert np.max(np.abs(knots.acceleration)) < P.max_accel
    sp = smooth(P, knots, rate_hz=1000.0, homing=False, parking=False)
    assert not sp.summary.on_time
    assert sp.summary.n_late_knots > 0
    assert sp.summary.max_lateness_s > 0
    assert np.all(sp.lateness >= 0)
    # the error reported at each knot is what the samples show (independent measurement)
    idx = np.rint((knots.t - sp.t[0]) * sp.rate_hz).astype(int)
    err = np.max(np.abs(sp.length[idx] - knots.length), axis=1)
    np.testing.assert_allclose(sp.knot_error, err, rtol=0, atol=1e-12)
    assert np.max(err) > 1e-6            # not silently absorbed
    assert np.all(err[sp.lateness == 0] <= 1e-9)
    assert sp.summary.first_late_knot_t_s == knots.t[np.nonzero(sp.lateness)[0][0]]
    # re-synchronised from the state reached: still one continuous, limited motion
    assert_within_limits(sp, P)
    assert_jerk_consistent(sp, P.max_jerk, slack=1e-11)


def test_stroke_not_assumed():
    # knots below the bottom of the stroke: ruckig does not know position limits
    knots = sine_knots(0.5, center=P.min_length + 0.0005)
    sp = smooth(P, knots, homing=False, parking=False)
    lo, hi = sp.summary.stroke_reached_m
    assert lo == pytest.approx(sp.stroke.min()) and lo < 0
    assert not sp.summary.stroke_within_limits


# --------------------------------------------------------------------------- bad input

def test_target_speed_beyond_limit_is_input_error():
    knots = sine_knots(0.3)
    v = knots.velocity.copy()
    v[7, 3] = 1.5 * P.max_speed
    bad = KnotStates(knots.t, knots.length, v, knots.acceleration)
    with pytest.raises(StewartInputError, match=r"knot 7 .*leg 4: target speed .*max_speed"):
        smooth(P, bad)


def test_target_accel_beyond_limit_is_input_error():
    knots = sine_knots(0.3)
    a = knots.acceleration.copy()
    a[12, 0] = -2.0 * P.max_accel
    bad = KnotStates(knots.t, knots.length, knots.velocity, a)
    with pytest.raises(StewartInputError, match=r"knot 12 .*leg 1: target acceleration"):
        smooth(P, bad)


def test_target_that_ruckig_would_reject_inevitably():
    # within both limits, but decelerating into the knot: the speed before was > vmax
    knots = sine_knots(0.3)
    v, a = knots.velocity.copy(), knots.acceleration.copy()
    v[5, 2], a[5, 2] = 0.095, -0.9        # 0.095 + 0.81 / 40 = 0.115 > 0.1
    bad = KnotStates(knots.t, knots.length, v, a)
    with pytest.raises(StewartInputError, match=r"knot 5 .*leg 3: .*just before the knot"):
        smooth(P, bad)


def test_round_off_beyond_limit_is_clamped():
    knots = sine_knots(0.3)
    v = knots.velocity.copy()
    a = knots.acceleration.copy()
    v[5, 2], a[5, 2] = P.max_speed * (1 + 1e-8), 0.0
    sp = smooth(P, KnotStates(knots.t, knots.length, v, a),
                homing=False, parking=False)
    assert sp.summary.clamped_targets == 1
    assert np.max(np.abs(sp.velocity)) <= P.max_speed


@pytest.mark.parametrize("rate", [1234.0, 150.0, 50.0])
def test_rate_must_fit_knot_period(rate):
    with pytest.raises(StewartInputError, match="rate_hz.*does not fit the knot period"):
        smooth(P, sine_knots(0.2), rate_hz=rate)


@pytest.mark.parametrize("rate", [0.0, -5.0, float("nan"), "fast"])
def test_rate_must_be_positive(rate):
    with pytest.raises(StewartInputError, match="rate_hz"):
        smooth(P, sine_knots(0.2), rate_hz=rate)


def test_knot_validation():
    t = np.arange(5) * 0.01
    L = np.full((5, 6), MID)
    z = np.zeros((5, 6))
    with pytest.raises(StewartInputError, match="uniformly spaced"):
        KnotStates(t ** 1.5, L, z, z)
    with pytest.raises(StewartInputError, match=r"knots.velocity.*shape"):
        KnotStates(t, L, z[:, :5], z)
    bad = z.copy()
    bad[2, 1] = np.nan
    with pytest.raises(StewartInputError, match="knot 2 holds NaN"):
        KnotStates(t, L, z, bad)
    with pytest.raises(StewartInputError, match="at least 2"):
        KnotStates(t[:1], L[:1], z[:1], z[:1])
    with pytest.raises(StewartInputError, match="does not increase"):
        KnotStates(t[::-1], L, z, z)


# --------------------------------------------------------------------------- decimation

def test_decimated_profile():
    knots = sine_knots(1.0)
    sp = smooth(P, knots)
    d = sp.decimated(200.0)
    assert d.rate_hz == 200.0
    np.testing.assert_allclose(np.diff(d.t), 5e-3, atol=1e-12)
    assert np.any(d.t == 0.0)
    # every coarse sample is a sample of the 1 kHz profile (or the held rest state)
    j = np.clip(np.rint((d.t - sp.t[0]) * 1000).astype(int), 0, sp.n_samples - 1)
    np.testing.assert_allclose(d.stroke, sp.stroke[j], atol=0)
    assert d.t[0] <= sp.t[0] and d.t[-1] >= sp.t[-1]    # rest states held to the grid
    np.testing.assert_allclose(d.jerk[:-1], np.diff(d.acceleration, axis=0) * 200, atol=1e-9)
    assert np.max(np.abs(d.jerk)) <= P.max_jerk * (1 + 1e-9)
    assert sp.decimated(1000.0) is sp
    # the summary of the decimated profile says so; the rest is the smoother's
    rep, drep = sp.summary.to_report(), d.summary.to_report()
    assert "decimated_from_hz" not in rep and drep.pop("decimated_from_hz") == 1000.0
    assert drep.pop("rate_hz") == 200.0 and rep.pop("rate_hz") == 1000.0 and drep == rep
    assert list(rep)[:3] == ["knot_period_s", "n_knots", "n_samples"]
    assert rep["phases"] == {name: [s.start, s.stop] for name in PHASES
                             if (s := sp.phase_slice(name)).stop > s.start}
    assert rep["homing"]["start_duration_s"] == sp.summary.homing.brake_duration_s
    assert json.loads(json.dumps(rep)) == rep
    with pytest.raises(StewartInputError, match="does not divide"):
        sp.decimated(300.0)
    with pytest.raises(StewartInputError, match="does not divide"):
        sp.decimated(2000.0)


# --------------------------------------------------------------------------- speed

def test_benchmark_prints_cost():
    res = benchmark_smoothing(seconds=5.0, rate_hz=1000.0)
    print(f"\nsmoothing 5 s at 1 kHz: {res['total_s']:.3f} s, "
          f"{res['us_per_ruckig_cycle']:.1f} us per ruckig cycle, "
          f"{res['us_per_sample']:.2f} us per sample")
    assert res["ruckig_cycles"] == 500
    assert res["n_samples"] == 5001
    assert res["max_knot_error_m"] <= 1e-9


# --------------------------------------------------------------------------- jerk budget

def test_jerk_budget_keeps_gentle_plans_gentle():
    knots = sine_knots(2.0)          # plan jerk c w^3 <= 0.05 m/s^3, limit 20
    plain = smooth(P, knots, homing=False, parking=False, jerk_budget=None)
    gentle = smooth(P, knots, homing=False, parking=False)
    # ruckig alone is bang-bang in jerk: it chatters at the limit between knots
    assert np.max(np.abs(plain.jerk)) >= 0.9 * P.max_jerk
    assert np.max(np.abs(gentle.jerk)) <= 0.1 * P.max_jerk
    for sp in (plain, gentle):
        assert np.max(sp.knot_error) <= 1e-9 and sp.summary.on_time
    assert_jerk_consistent(gentle, 0.1 * P.max_jerk)


def test_jerk_budget_escalates_when_too_small():
    from stewart_plan.smoothing.benchmark import sine_knots as limit_sines
    knots = limit_sines(P, seconds=3.0, fraction=0.3, seed=5)
    sp = smooth(P, knots, homing=False, parking=False, jerk_budget=0.0, jerk_floor=1e-4)
    assert sp.summary.jerk_escalations > 0
    assert sp.summary.on_time and np.max(sp.knot_error) <= 1e-9
    assert_within_limits(sp, P)
    with pytest.raises(StewartInputError, match="jerk_budget"):
        smooth(P, knots, jerk_budget=-1.0)

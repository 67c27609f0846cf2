"""The tolerance spec as a dead band in the causal controller's MPC:
``RecedingHorizonMPC(dead_band=True)``, ``[controller] dead_band = true``."""
from __future__ import annotations

import tomllib
from dataclasses import replace

import numpy as np
import pytest

from stewart_plan import motion
from stewart_plan.control.simulate import simulate
from stewart_plan.errors import StewartInputError
from stewart_plan.geometry import DEG
from stewart_plan.planner import PlannerOptions, RecedingHorizonMPC, hold_reference
from stewart_plan.problem import parse_problem

from helpers import check_every_limit

PROBLEM = """
[base]
kind = "{kind}"
duration_s = {T}
offset_mm_deg = {offset}
{extra}
[smoothing]
rate_hz = 100
[controller]
predictor = "{pred}"
dead_band = {band}
[spec]
{spec}
"""


def problem(spec="", band=True, offset="[0, 0, 0, 0, 0, 0]", kind="rest", T=3.0,
            pred="hold", extra=""):
    return parse_problem(tomllib.loads(PROBLEM.format(
        kind=kind, T=T, offset=offset, extra=extra, pred=pred,
        band="true" if band else "false", spec=spec)), "band.toml")


def _stroke_travel(res) -> np.ndarray:
    """Range (6,) m of each leg's applied stroke over the run."""
    return res.stroke.max(axis=0) - res.stroke.min(axis=0)


# --------------------------------------------------------------------------- one step

def _hold_step(kin, band_z, dev_z, **kw):
    """One MPC step from a deviation of ``dev_z`` m in z at rest, base at rest, with a
    z band of ``band_z`` m: the plan's z deviation at every knot (K,) m."""
    opts = PlannerOptions(dead_band=(0.0, 0.0, band_z, 0.0, 0.0, 0.0))
    mpc = RecedingHorizonMPC(kin, 2.0, 0.02, opts, dead_band=True, **kw)
    t = np.arange(mpc.K) * 0.02
    base = motion.Rest(np.zeros(6)).evaluate(t)
    dev0 = np.zeros(18)
    dev0[2] = dev_z
    d, st = mpc.step(hold_reference(t, kin.platform.home_pose()), base,
                     mpc.initial_points(dev0))
    assert st.success
    return np.array([mpc.state_at(d, k)[2] for k in range(mpc.K)])


def test_a_deviation_inside_the_band_is_kept(kin):
    # 8 mm inside a 10 mm band: free, so the plan stays where it is
    dz = _hold_step(kin, 0.010, 0.008)
    assert np.max(np.abs(dz - 0.008)) < 1e-4


def test_a_deviation_beyond_the_band_goes_to_its_edge(kin):
    # 8 mm with a 5 mm band: it costs from the edge, so the plan comes to rest at the
    # edge (a little inside it: the rate damping stops it there), not at the reference,
    # where the plain cost takes it
    dz = _hold_step(kin, 0.005, 0.008)
    assert 0.004 < dz[-1] <= 0.005 + 1e-5
    assert np.ptp(dz[-20:]) < 1e-5 and dz.min() > 0.0035
    plain = _hold_step(kin, 0.0, 0.008)
    assert abs(plain[-1]) < 3e-4


def test_a_vanishing_band_is_the_plain_qp(kin):
    """The slack QP with a band of 1 nm (and no rate damping) solves to the plain QP's
    plan; a zero spec builds no slack at all."""
    t = np.arange(101) * 0.02
    base = motion.Sines((motion.SineComponent("z", 0.06, 4.0),
                         motion.SineComponent("rx", 2 * DEG, 5.0)), np.zeros(6)).evaluate(t)
    ref = hold_reference(t, kin.platform.home_pose())
    plain = RecedingHorizonMPC(kin, 2.0, 0.02)
    tiny = RecedingHorizonMPC(kin, 2.0, 0.02, PlannerOptions(dead_band=(1e-9,) * 6),
                              dead_band=True, band_settle_s=0)
    zero = RecedingHorizonMPC(kin, 2.0, 0.02, PlannerOptions(), dead_band=True)
    assert tiny.ns == 6 * (tiny.ncp - 1) and zero.ns == 0
    np.testing.assert_array_equal(zero.H, plain.H)
    d0 = plain.initial_points(np.zeros(18))
    dp, sp = plain.step(ref, base, d0)
    dt_, st = tiny.step(ref, base, d0)
    dz, sz = zero.step(ref, base, d0)
    assert sp.success and st.success and sz.success
    assert np.max(np.abs(dt_ - dp)) < 1e-6          # m: solver tolerance
    np.testing.assert_array_equal(dz, dp)


# --------------------------------------------------------------------------- closed loop

def test_an_offset_inside_the_band_costs_no_stroke(kin):
    """The base stands 8 mm high and 0.3 deg rolled: inside the band (y 10 mm, z 15 mm,
    roll 0.5 deg spec: 8 mm, 12 mm, 0.4 deg band; the roll about the base's centre moves
    the top 2.6 mm in y) the legs stay where they are; with the band off (the same spec,
    only scoring) they move about 9 mm to cancel it."""
    spec = "y_mm = 10.0\nz_mm = 15.0\nrx_deg = 0.5"
    off = "[0, 0, 8, 0.3, 0, 0]"
    res = simulate(problem(spec, True, off), kin, references=False)
    assert _stroke_travel(res).max() < 1e-4
    w = res.report()["within_spec_pct"]
    assert w["y_mm"] == w["z_mm"] == w["rx_deg"] == 100.0 and res.report()["feasible"]
    late = res.t > 2.0
    assert np.allclose(res.residual[late, 2], 0.008, atol=1e-4)
    off_res = simulate(problem(spec, False, off), kin, references=False)
    assert _stroke_travel(off_res).max() > 5e-3
    assert np.abs(off_res.residual[late, 2]).max() < 1e-3


def test_a_band_on_z_only_lets_z_alone_deviate_to_about_the_band(kin):
    """The base 20 mm high and 0.3 deg rolled, a z spec of 12.5 mm (10 mm band) and
    none else: z settles near the band (not at 0, not at 20 mm), roll and the rest are
    tracked, and the legs travel about half as far as without the band."""
    off = "[0, 0, 20, 0.3, 0, 0]"
    res = simulate(problem("z_mm = 12.5", True, off), kin, references=False)
    late = res.t > 2.5
    z = res.residual[late, 2]
    assert np.all((z > 0.006) & (z < 0.0102))
    assert np.abs(res.residual[late][:, [0, 1]]).max() < 1e-4
    assert np.abs(res.residual[late][:, 3:]).max() < 0.01 * DEG
    plain = simulate(problem("z_mm = 12.5", False, off), kin, references=False)
    assert _stroke_travel(res).max() < 0.7 * _stroke_travel(plain).max()


def test_every_limit_kept_with_a_band_beyond_the_envelope(kin):
    """A 1:10 sea (Hs 1.0 m full scale) beyond the envelope with the gangway spec as the
    MPC's band, AR predictor: the applied setpoints keep stroke, speed, acceleration and
    jerk, the poses the joint limits."""
    extra = ("hs_m = 1.0\ntp_s = 10.0\nheading_deg = 150.0\nscale = 10.0\nseed = 5")
    spec = ("x_mm = 30.0\ny_mm = 30.0\nz_mm = 5.0\nrx_deg = 0.5\nry_deg = 0.5\n"
            "rz_deg = 10.0")
    pb = problem(spec, True, kind="sea_state", T=3.0, pred="ar", extra=extra)
    res = simulate(pb, kin, references=False)
    check_every_limit(res, kin)
    assert res.report()["controller"]["ticks"]["track"] > 0.9 * len(res.t) / 2


def test_zero_spec_reproduces_the_plain_controller(kin):
    """With no [spec] the band switch changes nothing: the same strokes bit for bit."""
    extra = ("hs_m = 0.6\ntp_s = 9.0\nheading_deg = 150.0\nscale = 10.0\nseed = 7")
    a = simulate(problem("", True, kind="sea_state", T=1.5, pred="ar", extra=extra), kin,
                 references=False)
    b = simulate(problem("", False, kind="sea_state", T=1.5, pred="ar", extra=extra), kin,
                 references=False)
    np.testing.assert_array_equal(a.stroke, b.stroke)
    np.testing.assert_array_equal(a.upper, b.upper)
    assert a.report()["controller"]["dead_band"] and not b.report()["controller"]["dead_band"]


def test_dead_band_key_must_be_a_bool():
    with pytest.raises(StewartInputError, match="dead_band"):
        parse_problem(tomllib.loads("[controller]\ndead_band = 1\n"), "bad.toml")


def test_the_band_reaches_the_mpc_as_the_planner_options(kin):
    pb = problem("z_mm = 10.0", True)
    assert pb.controller.dead_band
    np.testing.assert_allclose(pb.planner.dead_band[2], 0.8 * 0.010)
    mpc = RecedingHorizonMPC(kin, 2.0, 0.02, replace(pb.planner), dead_band=True)
    assert list(mpc.band_dofs) == [2]

"""The vessel in the sea state: multi-heading RAO tables interpolated in
heading, the platform's deck position (lever arm), and the signs of the parametric RAOs.

Independent references: ``scipy.spatial.transform.Rotation`` for R_B = Rz Ry Rx, high-order
finite differences of the deck point computed from the 6-DOF pose, the shipped BEM table
itself and the long-wave (wave-slope) physics it follows.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from stewart_plan import motion as mo
from stewart_plan.bem import default_rao_table, write_rao_csv
from stewart_plan.errors import StewartInputError
from stewart_plan.rotations import rot_lower_derivatives

# 8th-order central differences: weights of f(t + k h), k = -4..4
D1 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
D2 = np.array([-1 / 560, 8 / 315, -1 / 5, 8 / 5, -205 / 72, 8 / 5, -1 / 5, 8 / 315, -1 / 560])
K = np.arange(-4, 5)


def r_lower_scipy(pose: np.ndarray) -> np.ndarray:
    """R_B = Rz(rz) Ry(ry) Rx(rx) (intrinsic z-y'-x''), (N, 3, 3)."""
    return Rotation.from_euler("ZYX", pose[:, [5, 4, 3]]).as_matrix()


def deck_point_direct(motion, t: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The deck point's displacement (N, 3) from the reference pose alone."""
    pose = motion.evaluate(t).pose
    return pose[:, :3] + r_lower_scipy(pose) @ r - r


def fd_rate_acc(motion, t: np.ndarray, r: np.ndarray, h: float):
    """Rate and acceleration (N, 3) of the deck point by 8th-order central differences."""
    tt = (t[:, None] + K[None, :] * h).ravel()
    p = deck_point_direct(motion, tt, r).reshape(t.size, K.size, 3)
    return np.einsum("k,nkc->nc", D1, p) / h, np.einsum("k,nkc->nc", D2, p) / h ** 2


def rel_err(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Max |a - b| over samples, relative to max |b|, per component."""
    return np.max(np.abs(a - b), axis=0) / np.max(np.abs(b), axis=0)


# --------------------------------------------------------------------------- rotations

def test_rot_lower_derivatives_against_scipy_and_finite_differences(rng):
    th0, w, a = rng.uniform(-0.6, 0.6, (3, 3))

    def theta(s):
        return th0 + w * s + 0.5 * a * s ** 2 + 0.3 * np.sin(2.0 * s)

    s = np.array([0.0, 0.4, 1.3])
    th = np.stack([theta(v) for v in s])
    dth = w + a * s[:, None] + 0.6 * np.cos(2.0 * s)[:, None]
    ddth = a + 0.0 * s[:, None] - 1.2 * np.sin(2.0 * s)[:, None]
    R, R1, R2 = rot_lower_derivatives(th, dth, ddth)
    pose = np.zeros((s.size, 6))
    pose[:, 3:] = th
    np.testing.assert_allclose(R, r_lower_scipy(pose), atol=1e-14)
    h = 1e-2
    Rs = np.stack([r_lower_scipy(np.hstack([np.zeros((s.size, 3)),
                                            np.stack([theta(v + k * h) for v in s])]))
                   for k in K])                      # (9, N, 3, 3)
    np.testing.assert_allclose(R1, np.einsum("k,knij->nij", D1, Rs) / h, atol=1e-9)
    np.testing.assert_allclose(R2, np.einsum("k,knij->nij", D2, Rs) / h ** 2, atol=1e-8)


# --------------------------------------------------------------------------- deck point

def test_deck_point_pitch_makes_heave_and_a_heel_moves_a_side_point():
    """At 30 m forward, pitch alone is heave -30 sin(ry) (bow down for ry > 0); a
    steady 2 deg heel lifts a point 15 m to port by 15 sin 2 deg."""
    amp = math.radians(3.0)
    pitch = mo.Sines((mo.SineComponent("ry", amp, 8.0, 0.0),), None, 20.0)
    t = np.linspace(0.0, 16.0, 161)
    tr = mo.DeckPoint(pitch, [30.0, 0.0, 0.0]).evaluate(t)
    ry = amp * np.sin(2 * math.pi * t / 8.0)
    np.testing.assert_allclose(tr.pose[:, 2], -30.0 * np.sin(ry), atol=1e-12)
    np.testing.assert_allclose(tr.pose[:, 0], 30.0 * (np.cos(ry) - 1.0), atol=1e-12)
    np.testing.assert_allclose(tr.pose[:, 3:], pitch.evaluate(t).pose[:, 3:], atol=0)
    assert np.max(np.abs(tr.pose[:, 2])) == pytest.approx(30 * math.sin(amp), rel=1e-3)
    heel = mo.DeckPoint(mo.Rest([0, 0, 0, math.radians(2.0), 0, 0]), [0.0, 15.0, 0.0])
    q = heel.evaluate([0.0, 1.0])
    np.testing.assert_allclose(q.pose[0, :3], [0.0, 15 * (math.cos(math.radians(2)) - 1),
                                               15 * math.sin(math.radians(2))], atol=1e-14)
    assert not q.rate.any() and not q.acc.any()


@pytest.mark.parametrize("heading", [135.0, 200.0])
def test_lever_arm_motion_against_the_direct_deck_point(heading):
    """Pose exactly, rate and acceleration to 1e-8 relative, against 8th-order
    differences of p_ref + R r - r built from the 6-DOF motion with scipy."""
    sea = mo.SeaState(2.5, 8.0, heading_deg=heading, rao=default_rao_table(), seed=3,
                      n_components=120)
    r = np.array([42.0, -11.0, 7.5])
    deck = mo.DeckPoint(sea, r)
    t = np.linspace(5.0, 65.0, 241)
    tr = deck.evaluate(t)
    np.testing.assert_allclose(tr.pose[:, :3], deck_point_direct(sea, t, r), atol=1e-12)
    np.testing.assert_array_equal(tr.pose[:, 3:], sea.evaluate(t).pose[:, 3:])
    rate, acc = fd_rate_acc(sea, t, r, h=0.02)
    # measured: rates 1e-11, accelerations 1.4e-9 (the differences' rounding)
    assert np.all(rel_err(tr.rate[:, :3], rate) < 1e-8), rel_err(tr.rate[:, :3], rate)
    assert np.all(rel_err(tr.acc[:, :3], acc) < 1e-8), rel_err(tr.acc[:, :3], acc)
    # the lever arm matters: a rigid translation (no R' r term) would be far off
    ref = sea.evaluate(t)
    assert np.all(rel_err(ref.acc[:, :3], acc) > 0.1)


def test_config_deck_point_with_ramp_and_froude_scale(tmp_path):
    """[base] platform_position_m (full scale) on a ramped 1:10 sea state: the same
    motion as DeckPoint(RampedIn(SeaState), r / 10), starting at rest, with rates and
    accelerations that are the derivatives of the deck point (through the ramp)."""
    src = tmp_path / "p.toml"
    table = {"kind": "sea_state", "hs_m": 3.0, "tp_s": 9.0, "heading_deg": 165,
             "rao_file": "builtin:box_barge", "scale": 10, "ramp_s": 4.0, "seed": 2,
             "n_components": 80, "duration_s": 12.0, "platform_position_m": [40.0, 6.0, 4.0]}
    m = mo.base_from_config(table, src)
    assert isinstance(m, mo.DeckPoint) and m.duration_s == 12.0
    np.testing.assert_allclose(m.position_m, [4.0, 0.6, 0.4])
    t = np.linspace(0.0, 12.0, 121)
    tr = m.evaluate(t)
    inner = mo.SeaState(3.0, 9.0, 3.3, 165.0, mo.load_rao_file("builtin:box_barge"), 2, 10.0,
                        80, None, 12.0)
    direct = mo.DeckPoint(mo.RampedIn(inner, 4.0, np.zeros(6), 12.0), [4.0, 0.6, 0.4])
    np.testing.assert_allclose(tr.pose, direct.evaluate(t).pose, atol=1e-15)
    assert not np.any(tr.pose[0]) and not np.any(tr.rate[0]) and not np.any(tr.acc[0])
    # the ramp's ends (t = 0, 4 s) are C2 only: keep the stencils (+-0.02 s) off them
    ti = np.linspace(0.5, 11.5, 111)
    ti = ti[np.abs(ti - 4.0) > 0.05]
    rate, acc = fd_rate_acc(m.motion, ti, m.position_m, h=0.005)
    got = m.evaluate(ti)
    assert np.all(rel_err(got.rate[:, :3], rate) < 1e-6)
    assert np.all(rel_err(got.acc[:, :3], acc) < 1e-6)
    # no position (or zero) is the reference point's own motion
    del table["platform_position_m"]
    assert isinstance(mo.base_from_config(table, src), mo.RampedIn)
    table["platform_position_m"] = [0, 0, 0]
    assert isinstance(mo.base_from_config(table, src), mo.RampedIn)


@pytest.mark.parametrize("table,match", [
    ({"kind": "sea_state", "hs_m": 2.0, "tp_s": 8.0, "platform_position_m": [1, 2]},
     r"\[base\] platform_position_m: expected 3 numbers"),
    ({"kind": "sea_state", "hs_m": 2.0, "tp_s": 8.0, "platform_position_m": "bow"},
     r"\[base\] platform_position_m: expected a list of numbers"),
    ({"kind": "rest", "platform_position_m": [1, 2, 3]},
     r"\[base\] platform_position_m: key is not used by kind 'rest'"),
    ({"kind": "sea_state", "hs_m": 2.0, "tp_s": 8.0, "rao_file": "builtin:ship"},
     r"\[base\] rao_file: 'builtin:ship' is not a shipped RAO table.*builtin:box_barge"),
])
def test_config_errors_name_the_key(tmp_path, table, match):
    with pytest.raises(StewartInputError, match=match) as exc:
        mo.base_from_config(table, tmp_path / "problem.toml")
    assert "\n" not in str(exc.value)


# --------------------------------------------------------------------------- headings

@pytest.fixture(scope="module")
def barge():
    return default_rao_table()


@pytest.fixture(scope="module")
def barge_table():
    return mo.load_rao_file("builtin:box_barge")


def test_at_a_tabulated_heading_the_interpolation_is_the_table(barge, barge_table):
    assert barge_table.wraps and barge_table.headings_deg.size == 12
    w = 2 * np.pi / barge.periods_s
    for b in barge.headings_deg:
        np.testing.assert_allclose(barge_table.response(w, math.radians(b)), barge.at_heading(b),
                                   rtol=1e-12, atol=1e-15)
        # and so is a sea state at that heading
        ss = mo.SeaState(2.0, 8.0, heading_deg=float(b), rao=barge, seed=1, n_components=30)
        one = mo.SeaState(2.0, 8.0, heading_deg=float(b), rao=barge_table.at_heading(b),
                          seed=1, n_components=30)
        np.testing.assert_allclose(ss.response, one.response, rtol=1e-12, atol=1e-15)


def test_heading_interpolation_is_continuous_and_periodic(barge_table):
    w = 2 * np.pi / np.array([6.0, 9.4, 20.0])

    def H(b):
        return barge_table.response(w, math.radians(b))
    d = 1e-7
    for b in list(barge_table.headings_deg) + [360.0]:
        assert np.max(np.abs(H(b - d) - H(b + d))) < 1e-6, b       # across every knot
    np.testing.assert_allclose(H(360.0), H(0.0), atol=1e-15)
    np.testing.assert_allclose(H(-30.0), H(330.0), atol=1e-14)
    # between knots: no jumps on a 0.05 deg scan (steps bounded by the largest slope)
    bs = np.arange(0.0, 360.0, 0.05)
    Hs = np.stack([H(b) for b in bs])
    steps = np.max(np.abs(np.diff(Hs, axis=0)), axis=0)
    tab = barge_table.rao[:, :, [np.argmin(np.abs(barge_table.omega - v)) for v in w]]
    slope = np.max(np.abs(np.diff(np.concatenate([tab, tab[:1]]), axis=0)), axis=0) / 30.0
    assert np.all(steps <= 2.0 * slope * 0.05 + 1e-15)


def test_port_and_starboard_seas_mirror_sway_roll_yaw(barge_table):
    """Seas from the other side (heading 360 - b) flip y, rx, rz and keep x, z, ry, also
    between the tabulated headings; the sea state's roll changes sign."""
    w = barge_table.omega
    sign = np.array([1, -1, 1, -1, 1, -1])[:, None]
    # (the file's mirrored headings hold the same numbers to its 9 digits)
    scale = np.max(np.abs(barge_table.rao), axis=(0, 2))[:, None]
    for b in (15.0, 45.0, 75.0, 105.0, 137.0, 172.5):
        err = np.abs(barge_table.response(w, math.radians(360 - b))
                     - sign * barge_table.response(w, math.radians(b)))
        assert np.all(err < 1e-7 * scale), b
    t = np.linspace(0, 60, 121)
    port = mo.SeaState(2.0, 9.0, heading_deg=75, rao=barge_table, seed=5).evaluate(t)
    stbd = mo.SeaState(2.0, 9.0, heading_deg=285, rao=barge_table, seed=5).evaluate(t)
    np.testing.assert_allclose(stbd.pose, port.pose * sign.ravel(),
                               atol=1e-7 * np.max(np.abs(port.pose)))
    assert np.max(np.abs(port.pose[:, 3])) > math.radians(0.5)


def test_interpolated_long_wave_roll_and_pitch_follow_the_slope(barge_table):
    """In the longest waves (33 s) the tabulated roll and pitch are H_roll(90) sin b and
    H_pitch(0) cos b (the slope's share); between the 30 deg headings the interpolation
    keeps that to < 0.5 % (measured: <= 0.22 %; a linear interpolation of the complex
    RAO errs by up to 3.4 %)."""
    w = barge_table.omega[[np.argmin(barge_table.omega)]]
    roll90 = barge_table.response(w, math.radians(90))[3, 0]
    pitch0 = barge_table.response(w, 0.0)[4, 0]
    for b in (15.0, 45.0, 75.0, 110.0, 160.0, 200.0, 250.0, 320.0):
        H = barge_table.response(w, math.radians(b))[:, 0]
        s, c = math.sin(math.radians(b)), math.cos(math.radians(b))
        assert abs(H[3] - roll90 * s) < 5e-3 * abs(roll90), (b, H[3])
        assert abs(H[4] - pitch0 * c) < 5e-3 * abs(pitch0), (b, H[4])


def test_sector_and_single_heading_tables(tmp_path, barge):
    """A table over 0..180 deg only is interpolated linearly inside and refused outside;
    a one-heading rao.csv works at its heading only; a table without heading_deg is the
    old single-heading table, its heading not applied."""
    keep = barge.headings_deg <= 180
    write_rao_csv(tmp_path / "half.csv", barge.headings_deg[keep], barge.periods_s,
                  barge.rao[keep])
    src = tmp_path / "p.toml"
    base = {"kind": "sea_state", "hs_m": 2.0, "tp_s": 8.0, "rao_file": "half.csv"}
    half = mo.base_from_config({**base, "heading_deg": 105}, src).rao
    assert isinstance(half, mo.HeadingRAOTable) and not half.wraps
    H90, H120 = barge.at_heading(90)[:, ::-1], barge.at_heading(120)[:, ::-1]
    np.testing.assert_allclose(half.response(half.omega, math.radians(105)),
                               0.5 * (H90 + H120), rtol=1e-9, atol=1e-12)
    with pytest.raises(StewartInputError,
                       match=r"p\.toml: \[base\] heading_deg: 270 deg is outside the "
                             r"headings of .*half\.csv \(0, 30, .*180 deg"):
        mo.base_from_config({**base, "heading_deg": 270}, src)
    write_rao_csv(tmp_path / "one.csv", [150.0], barge.periods_s, barge.rao[5:6])
    one = mo.base_from_config({**base, "rao_file": "one.csv", "heading_deg": 150}, src)
    np.testing.assert_allclose(one.rao.response(one.omega, math.radians(150)),
                               mo.load_rao_file("builtin:box_barge")
                               .response(one.omega, math.radians(150)), rtol=1e-9, atol=1e-12)
    with pytest.raises(StewartInputError, match=r"heading_deg: 140 deg is outside"):
        mo.base_from_config({**base, "rao_file": "one.csv", "heading_deg": 140}, src)
    ex = mo.base_from_config({**base, "rao_file": "builtin:example", "heading_deg": 30}, src)
    assert isinstance(ex.rao, mo.RAOTable)


# --------------------------------------------------------------------------- parametric signs

def test_parametric_raos_have_the_long_wave_signs_of_the_bem_table(barge):
    """At the table's longest period (33 s) the parametric defaults point the same way as
    the shipped box barge's RAOs in every DOF and heading where both respond: the complex
    ratio is within 45 deg of positive real (the low-pass phase lag of the parametric
    surge, sway and yaw at 33 s is about 30 deg)."""
    w = np.array([2 * math.pi / barge.periods_s[-1]])
    checked = 0
    for i, b in enumerate(barge.headings_deg):
        Hp = np.stack([mo.DEFAULT_RAO[d].response(d, w, math.radians(b))[0] for d in mo.DOFS])
        Ht = barge.rao[i, :, -1]
        for j in range(6):
            if abs(Ht[j]) > 0.3 * np.max(np.abs(barge.rao[:, j, -1])):
                assert abs(np.angle(Hp[j] / Ht[j])) < math.radians(45), (b, mo.DOFS[j])
                checked += 1
    assert checked >= 40


def test_parametric_roll_and_pitch_keep_their_sign():
    """Seas from port and from starboard roll the vessel opposite ways (a |sin b|
    factor would roll it the same way); head and following seas pitch it opposite ways."""
    t = np.linspace(0, 60, 121)
    a = mo.SeaState(2.0, 8.0, heading_deg=60, seed=1).evaluate(t)
    b = mo.SeaState(2.0, 8.0, heading_deg=300, seed=1).evaluate(t)
    np.testing.assert_allclose(b.pose[:, 3], -a.pose[:, 3], atol=1e-15)
    np.testing.assert_allclose(b.pose[:, 4], a.pose[:, 4], atol=1e-15)
    assert np.max(np.abs(a.pose[:, 3])) > 1e-3
    w = np.array([1e-3])
    for dof, b1, b2 in (("ry", 0.0, 180.0), ("rx", 90.0, 270.0), ("y", 90.0, 270.0),
                        ("x", 0.0, 180.0)):
        r = mo.DEFAULT_RAO[dof]
        h1 = r.response(dof, w, math.radians(b1))[0]
        h2 = r.response(dof, w, math.radians(b2))[0]
        assert abs(h1) > 0 and h2 == pytest.approx(-h1, rel=1e-12)
    # long waves, head seas: ry -> -k cos b sin wt = +k sin wt = k cos(wt - 90), H = -i k
    # (bow down, ry > 0, a quarter period after the crest passes the origin)
    hp = mo.DEFAULT_RAO["ry"].response("ry", w, math.radians(180.0))[0]
    k = w[0] ** 2 / mo.G
    assert hp / (0.5 * k) == pytest.approx(-1j, abs=1e-3)

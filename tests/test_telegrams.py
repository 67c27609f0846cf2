"""MRU telegrams: each format's encoder and parser against the published definitions
(reference byte strings built by hand from them), round trips within each format's
resolution, every corrupted telegram counted and never applied, the heading's sign, and
the MRU's lever arm against a direct rigid-body formula (scipy's rotations).
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from stewart_plan.control.mru_input import (MruInput, base_from_mru, mru_from_base,
                                            mru_readings)
from stewart_plan.control.telegrams import (CARRIED, FORMATS, RESOLUTION, HeadingReference,
                                            TelegramError, encode, nmea_checksum, parse)
from stewart_plan.options import ControllerOptions

DEG = math.pi / 180


def _motions(n=400, seed=1, angle_deg=20.0, heave_m=3.0):
    """n random poses of a deck (m, rad): x, y, z within heave_m, angles within angle_deg."""
    rng = np.random.default_rng(seed)
    q = np.empty((n, 6))
    q[:, :3] = rng.uniform(-heave_m, heave_m, (n, 3))
    q[:, 3:] = rng.uniform(-angle_deg, angle_deg, (n, 3)) * DEG
    return q


# --------------------------------------------------------------------------- reference bytes

def test_psxn23_published_examples():
    """Two $PSXN,23 sentences as Seapath units send them: roll port up, pitch bow up,
    heading true, heave positive down (so z is minus the heave)."""
    r = parse("psxn23", b"$PSXN,23,-2.82,1.00,235.18,-1.66*3D\r\n")
    assert r.t is None
    assert np.allclose(r.pose, [0, 0, 1.66, -2.82 * DEG, -1.00 * DEG, 0], atol=1e-12)
    assert r.heading == pytest.approx(235.18 * DEG)
    r = parse("psxn23", b"$PSXN,23,0.05,0.05,89.40,0.00*0D")
    assert np.allclose(r.pose, [0, 0, 0, 0.05 * DEG, -0.05 * DEG, 0], atol=1e-12)
    assert r.heading == pytest.approx(89.40 * DEG)


def test_nmea_checksum_is_the_xor_of_the_body():
    body = b"PSXN,23,-2.82,1.00,235.18,-1.66"
    x = 0
    for ch in body:
        x ^= ch
    assert nmea_checksum(body) == x == 0x3D


def test_em3000_reference_bytes():
    """Built by hand from the definition: status 90h, sync 90h, then roll -2.82 deg
    (-282 = FEE6h), pitch 1.00 deg (100 = 0064h), heave 1.66 m up (166 = 00A6h), heading
    235.18 deg (23518 = 5BDEh), each least significant byte first."""
    data = bytes([0x90, 0x90, 0xE6, 0xFE, 0x64, 0x00, 0xA6, 0x00, 0xDE, 0x5B])
    r = parse("em3000", data)
    assert np.allclose(r.pose, [0, 0, 1.66, -2.82 * DEG, -1.00 * DEG, 0], atol=1e-12)
    assert r.heading == pytest.approx(235.18 * DEG)
    # the same motion encoded: the same ten bytes
    q = [0.0, 0.0, 1.66, -2.82 * DEG, -1.00 * DEG, (100.0 - 235.18) * DEG]
    assert encode("em3000", q, heading_ref=100.0 * DEG) == data
    # a heading above 327.67 deg needs the unsigned 16 bits: 35999 = 8C9Fh
    r = parse("em3000", bytes([0x00, 0x90, 0, 0, 0, 0, 0, 0, 0x9F, 0x8C]))
    assert r.heading == pytest.approx(359.99 * DEG)


def test_tss1_reference_string():
    """A published TSS1 example: horizontal acceleration 0, vertical FFCAh = -54 bits of
    0.0625 cm/s², heave -3 cm (up positive), status F, roll -3.25 deg, pitch +3.19 deg
    (bow up: ry = -3.19 deg); the roll is TSS's, from the horizontal plane."""
    r = parse("tss1", b":00FFCA -0003F-0325  0319\r\n")
    ry = -3.19 * DEG
    assert r.pose[2] == pytest.approx(-0.03)
    assert r.pose[4] == pytest.approx(ry)
    assert math.sin(r.pose[3]) * math.cos(ry) == pytest.approx(math.sin(-3.25 * DEG))
    assert r.pose[[0, 1, 5]].tolist() == [0, 0, 0] and r.heading is None
    assert r.extra["vertical_acc"] == pytest.approx(-54 * 0.0625e-2)
    assert r.extra["status"] == "F"
    # the TSS roll of an attitude, by its definition: the port axis' elevation
    rx, ry = 4.0 * DEG, -7.0 * DEG
    R = Rotation.from_euler("ZYX", [0.0, ry, rx]).as_matrix()
    elevation = math.degrees(math.asin(R[2, 1]))           # y axis (port) upwards
    text = encode("tss1", [0, 0, 0.5, rx, ry, 0]).decode()
    assert text == f":000000  0050F {round(elevation * 100):04d}  0700\r\n"


def test_csv_round_trip_is_full_precision():
    q = _motions(50)[7]
    r = parse("csv", encode("csv", q, t=12.25))
    assert r.t == 12.25 and np.allclose(r.pose, q, rtol=0, atol=1e-15)


# --------------------------------------------------------------------------- round trips

@pytest.mark.parametrize("fmt", FORMATS)
def test_round_trip_within_the_resolution(fmt):
    """Known motions encoded and parsed: each carried DOF within half a step of the
    format (the TSS roll, converted back to rx, within its propagated step), the others
    zero; the heading back as the relative rz."""
    q = _motions()
    ref = 57.0 * DEG
    head = HeadingReference(ref)
    err = np.zeros(6)
    for qi in q:
        r = parse(fmt, encode(fmt, qi, heading_ref=ref, t=1.0))
        got = r.pose.copy()
        if r.heading is not None:
            got[5] = head.rz(r.heading)
        carried = np.array(CARRIED[fmt])
        assert np.all(got[~carried] == 0.0)
        err = np.maximum(err, np.where(carried, np.abs(got - qi), 0.0))
    half = RESOLUTION[fmt] / 2
    if fmt == "tss1":
        # rx = asin(sin(roll_tss) / cos(ry)), both quantised, each within 20 deg:
        # d rx / d roll_tss <= 1 / cos² 20 deg, d rx / d ry <= tan² 20 deg
        half = half.copy()
        half[3] *= 1 / math.cos(20 * DEG) ** 2 + math.tan(20 * DEG) ** 2
    assert np.all(err <= half + 1e-12), (fmt, err, half)


def test_heading_sign_and_wrap():
    """Clockwise (to starboard, seen from above) is a negative rz about z up; across
    north the relative rz stays continuous."""
    h = HeadingReference(None)
    assert h.rz(350.0 * DEG) == 0.0                   # the first heading is the reference
    assert h.rz(355.0 * DEG) == pytest.approx(-5.0 * DEG)
    assert h.rz(5.0 * DEG) == pytest.approx(-15.0 * DEG)
    assert h.rz(340.0 * DEG) == pytest.approx(10.0 * DEG)
    assert h.rz(170.0 * DEG) == pytest.approx(180.0 * DEG)       # (-180, 180]
    # the same as the base's rotation: R_B's x axis turned by rz, heading by -rz
    Rz = Rotation.from_euler("ZYX", [h.rz(20.0 * DEG), 0, 0]).as_matrix()
    east_of_bow = -math.atan2(Rz[1, 0], Rz[0, 0])     # y is port: clockwise is -atan2
    assert math.degrees(east_of_bow) == pytest.approx(30.0)


# --------------------------------------------------------------------------- corrupted

def _corrupt_cases():
    good = {f: encode(f, [0.0, 0.0, 0.5, 2 * DEG, -1 * DEG, -3 * DEG]) for f in FORMATS}
    ps = good["psxn23"]
    em = good["em3000"]
    ts = good["tss1"]
    return [
        ("psxn23", ps.replace(b"*", b"*F")[:-2], "malformed"),
        ("psxn23", ps[:-4] + b"%02X\r\n" % (int(ps[-4:-2], 16) ^ 0x01), "bad_checksum"),
        ("psxn23", ps.replace(b"2.00", b"2.01"), "bad_checksum"),
        ("psxn23", b"$PSXN,23,1,2,3*" + b"%02X" % nmea_checksum(b"PSXN,23,1,2,3"), "malformed"),
        ("psxn23", b"$PSXN,23,1,2,360.00,0*" + b"%02X" % nmea_checksum(b"PSXN,23,1,2,360.00,0"),
         "implausible"),
        ("psxn23", b"$PSXN,23,1,2,nan,0*" + b"%02X" % nmea_checksum(b"PSXN,23,1,2,nan,0"),
         "malformed"),
        ("psxn23", b"$PSXN,23,1.0,2.0,3.0,0.5", "malformed"),        # no checksum
        ("em3000", em[:9], "malformed"),
        ("em3000", em + b"\x00", "malformed"),
        ("em3000", bytes([0x90, 0x91]) + em[2:], "malformed"),
        ("em3000", bytes([0x50]) + em[1:], "malformed"),
        ("em3000", bytes([0xA3]) + em[1:], "sensor_invalid"),
        ("em3000", bytes([0x9A]) + em[1:], "sensor_invalid"),
        ("em3000", em[:8] + (36000).to_bytes(2, "little"), "implausible"),
        ("em3000", em[:2] + (18000).to_bytes(2, "little") + em[4:], "implausible"),
        ("em3000", em[:6] + (1000).to_bytes(2, "little") + em[8:], "implausible"),
        ("tss1", ts[:-2], "malformed"),
        ("tss1", ts[:13] + b"X" + ts[14:], "malformed"),
        ("tss1", ts[:8] + b"+" + ts[9:], "malformed"),
        ("tss1", ts[:1] + b"G0" + ts[3:], "malformed"),
        ("tss1", ts[:15] + b"9100" + ts[19:], "implausible"),
        ("tss1", ts[:9] + b"00a0" + ts[13:], "malformed"),
        ("csv", b"1,2,3", "malformed"),
    ]


@pytest.mark.parametrize("fmt,data,verdict", _corrupt_cases())
def test_corrupted_telegrams_are_refused(fmt, data, verdict):
    with pytest.raises(TelegramError) as e:
        parse(fmt, data)
    assert e.value.verdict == verdict


def test_every_single_byte_corruption_of_an_nmea_sentence_is_refused():
    """Any one character of $PSXN,23 changed: refused (the checksum or the syntax)."""
    good = encode("psxn23", [0, 0, -0.42, 1.5 * DEG, 2.5 * DEG, 0], heading_ref=0.3)
    rng = np.random.default_rng(0)
    for i in range(len(good) - 2):                     # (not the line ending)
        for _ in range(5):
            b = bytearray(good)
            b[i] = (b[i] + int(rng.integers(1, 256))) % 256
            with pytest.raises(TelegramError):
                parse("psxn23", bytes(b))


@pytest.mark.parametrize("fmt", ["psxn23", "em3000", "tss1"])
def test_a_stream_with_corrupted_telegrams_applies_only_the_good_ones(fmt):
    """Good telegrams of a known motion, corrupted ones between them: every corrupted
    one counted under its verdict, the samples taken exactly those of the good ones."""
    q = _motions(60, seed=4, angle_deg=10, heave_m=2)
    bad = [(d, v) for f, d, v in _corrupt_cases() if f == fmt]
    mru = MruInput(fmt, latency_s=0.05, timeout_s=0.5, heading_ref=10 * DEG)
    clean = MruInput(fmt, latency_s=0.05, timeout_s=0.5, heading_ref=10 * DEG)
    counts, taken, ref_taken = {}, [], []
    for k, qi in enumerate(q):
        data = encode(fmt, qi, heading_ref=10 * DEG)
        v, s = mru.admit(data, 0.02 * k)
        taken.append(s)
        ref_taken.append(clean.admit(data, 0.02 * k)[1])
        d, want = bad[k % len(bad)]
        v, s = mru.admit(d, 0.02 * k + 0.005)
        assert s is None and v == want
        counts[v] = counts.get(v, 0) + 1
    for (t, p), (t0, p0) in zip(taken, ref_taken):
        assert t == t0 and np.array_equal(p, p0)
    # stamped at arrival minus the latency
    assert taken[3][0] == pytest.approx(0.02 * 3 - 0.05)
    assert sum(counts.values()) == len(q)


def test_the_first_heading_taken_is_the_reference():
    mru = MruInput("em3000", latency_s=0.0, timeout_s=0.5)
    bad = bytes([0xA0]) + encode("em3000", [0, 0, 0, 0, 0, 0], heading_ref=1.0)[1:]
    assert mru.admit(bad, 0.0)[0] == "sensor_invalid"
    v, (t, p) = mru.admit(encode("em3000", [0, 0, 0, 0, 0, 0], heading_ref=2.0), 0.01)
    assert v == "ok" and p[5] == 0.0
    v, (t, p) = mru.admit(encode("em3000", [0, 0, 0, 0, 0, 0], heading_ref=2.1), 0.02)
    assert p[5] == pytest.approx(-0.1, abs=2e-4)      # turned 0.1 rad to starboard


# --------------------------------------------------------------------------- lever arm

def test_lever_arm_against_a_rigid_body():
    """The MRU at r on the deck: its point is p_B + R_B r in the world, so it reports
    p_B + R_B r - r (its own calm position as the origin, as the deck point of a sea
    state); the rotations are the base's.  R_B = Rz Ry Rx: scipy's intrinsic "ZYX"."""
    q = _motions(200, seed=2, angle_deg=30)
    r = np.array([12.0, -3.5, 4.0])
    R = Rotation.from_euler("ZYX", q[:, [5, 4, 3]])
    want = q.copy()
    want[:, :3] = q[:, :3] + R.apply(r) - r
    got = mru_from_base(q, r)
    assert np.allclose(got, want, rtol=0, atol=1e-12)
    assert np.array_equal(got[:, 3:], q[:, 3:])
    back = base_from_mru(got, r)
    assert np.allclose(back, q, rtol=0, atol=1e-12)
    # no lever arm: the same numbers, bit for bit
    assert np.array_equal(mru_from_base(q, [0, 0, 0]), q)


def test_lever_arm_matches_the_deck_point_of_a_base_motion():
    """The MRU's motion at r is the motion ``[base] platform_position_m = r`` gives the
    deck point (an independent implementation, from the motion's own rotation)."""
    from stewart_plan.motion.config import base_from_config
    table = {"kind": "sines", "duration_s": 10.0, "sines": [
        {"dof": "rx", "amplitude_deg": 4.0, "period_s": 7.0},
        {"dof": "ry", "amplitude_deg": 2.0, "period_s": 5.0, "phase_deg": 30.0},
        {"dof": "rz", "amplitude_deg": 1.0, "period_s": 9.0},
        {"dof": "z", "amplitude_mm": 300.0, "period_s": 6.0}]}
    r = [8.0, 2.0, -1.5]
    plain = base_from_config(table, "t.toml")
    at_r = base_from_config({**table, "platform_position_m": r}, "t.toml")
    t = np.linspace(0, 10, 201)
    assert np.allclose(mru_from_base(np.array(plain.evaluate(t).pose), r),
                       at_r.evaluate(t).pose, rtol=0, atol=1e-12)


@pytest.mark.parametrize("fmt", FORMATS)
def test_simulated_mru_carries_back_to_the_base(fmt):
    """simulate's MRU path: the deck's motion at the MRU, through the telegrams, back to
    the base by the rigid-body formula: the base pose within what the format's steps move
    it (the rotation steps times the lever arm); a DOF the format lacks is zero at the
    MRU, so the base gets only the lever arm's part of it."""
    q = _motions(100, seed=6, angle_deg=8, heave_m=2)
    r = np.array([3.0, -1.0, 2.0])
    c = ControllerOptions(mru_format=fmt, mru_position_m=tuple(r), mru_heading_ref=0.5)
    at_mru = mru_from_base(q, r)
    got = mru_readings(c, at_mru)
    lacks = ~np.array(CARRIED[fmt])
    seen = np.where(lacks, 0.0, at_mru)
    R = Rotation.from_euler("ZYX", seen[:, [5, 4, 3]])
    want = seen.copy()
    want[:, :3] -= R.apply(r) - r
    step = RESOLUTION[fmt]
    tol_rot = np.max(step[3:]) * 1.3
    tol_pos = step[:3].max() / 2 + tol_rot * np.linalg.norm(r) * 2
    assert np.all(np.abs(got[:, 3:] - want[:, 3:]) <= tol_rot + 1e-12)
    assert np.all(np.abs(got[:, :3] - want[:, :3]) <= tol_pos + 1e-12)
    if fmt == "csv":
        assert np.allclose(got, q, rtol=0, atol=1e-12)


@settings(max_examples=300, deadline=None)
@given(fmt=st.sampled_from(FORMATS), data=st.binary(max_size=40),
       template=st.booleans(), cut=st.integers(0, 40), junk=st.binary(min_size=1, max_size=3))
def test_any_bytes_are_refused_or_read_within_the_format(fmt, data, template, cut, junk):
    """Arbitrary bytes, or a good telegram with bytes spliced in: the parser refuses them
    (TelegramError, nothing else) or reads values inside the format's ranges."""
    if template:
        good = encode(fmt, [0.0, 0.0, 0.4, 3 * DEG, -2 * DEG, 10 * DEG], t=2.0)
        data = good[:cut] + junk + good[cut + len(junk):]
    try:
        r = parse(fmt, data)
    except TelegramError as e:
        assert e.verdict in ("malformed", "bad_checksum", "implausible", "sensor_invalid")
        return
    assert np.all(np.isfinite(r.pose))
    if fmt != "csv":
        assert abs(r.pose[2]) <= 100.0 and np.all(np.abs(r.pose[3:5]) <= math.pi)
        assert np.all(r.pose[[0, 1, 5]] == 0.0)
        assert r.heading is None or 0.0 <= r.heading < 2 * math.pi


def test_a_stream_from_an_mru_away_from_the_base_is_carried_to_the_base():
    """MruInput with the MRU at r: each sample taken is the base's pose (csv: exactly,
    to rounding; em3000: within its steps times the arm)."""
    q = _motions(30, seed=8, angle_deg=10, heave_m=1)
    r = (6.0, -2.0, 3.0)
    for fmt, tol in (("csv", 1e-12), ("em3000", 0.005 + 0.006 * DEG * 7 * 2)):
        mru = MruInput(fmt, latency_s=0.0, timeout_s=0.5, position=r, heading_ref=0.0)
        for k, qk in enumerate(mru_from_base(q, r)):
            v, (t, p) = mru.admit(encode(fmt, qk, t=0.02 * k), 0.02 * k)
            want = q[k] if fmt == "csv" else \
                base_from_mru(np.where(CARRIED[fmt], qk, 0.0), r)
            assert v == "ok" and np.allclose(p, want, rtol=0, atol=tol)

"""The feasibility verifier against independent computations.

Independent references used here: the closed-form leg length of a pure heave on the
paper's platform, l = sqrt(z^2 + c^2) with c = 2 r sin 15 deg, and its analytic time
derivatives; a direct numpy/scipy implementation of the leg vectors, joint angles and
tilt of docs/design.md §1; finite-difference Jacobians of that implementation.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from stewart_plan.errors import StewartInputError
from stewart_plan.feasibility import (LIMITS, UNITS, LegTrajectory, check_poses, check_setpoints,
                                      load_motion_csv, load_setpoints_csv)
from stewart_plan.geometry import Platform
from stewart_plan.kinematics import Kinematics
from stewart_plan.rotations import euler_upper_from_matrix, rot_lower_np

R = 0.184
CHORD = 2 * R * math.sin(math.radians(15))


@pytest.fixture(scope="module")
def paper():
    return Platform.paper()


@pytest.fixture(scope="module")
def kin(paper):
    return Kinematics(paper)


@pytest.fixture(scope="module")
def kin_hw(paper):
    return Kinematics(paper.with_joint_model("hardware"))


def heave(t, z0, A, w):
    """z(t) = z0 + A sin(w t) and its first three derivatives."""
    s, c = np.sin(w * t), np.cos(w * t)
    return z0 + A * s, A * w * c, -A * w ** 2 * s, -A * w ** 3 * c


def heave_legs(t, z0, A, w):
    """Analytic l, l', l'', l''' of every leg for a pure heave at zero rotation."""
    z, zd, zdd, zddd = heave(t, z0, A, w)
    l = np.sqrt(z ** 2 + CHORD ** 2)
    u = z * zd
    ud = zd ** 2 + z * zdd
    udd = 3 * zd * zdd + z * zddd
    ld = u / l
    ldd = ud / l - u ** 2 / l ** 3
    lddd = udd / l - ud * ld / l ** 2 - 2 * u * ud / l ** 3 + 3 * u ** 2 * ld / l ** 4
    return l, ld, ldd, lddd


def heave_poses(t, z0, A, w):
    q = np.zeros((t.size, 6))
    q[:, 2] = heave(t, z0, A, w)[0]
    return q


def numpy_legs(platform, qU, qB):
    """Leg vectors (N, 6, 3) by a direct formula with scipy rotations (docs/design.md §1)."""
    RU = Rotation.from_euler("XYZ", qU[:, 3:]).as_matrix()          # Rx Ry Rz
    RB = Rotation.from_euler("ZYX", qB[:, [5, 4, 3]]).as_matrix()   # Rz Ry Rx
    P, O = platform.upper_points, platform.lower_points
    r = (qU[:, None, :3] + np.einsum("nij,kj->nki", RU, P)
         - qB[:, None, :3] - np.einsum("nij,kj->nki", RB, O))
    return r, RU, RB


def numpy_angles(platform, qU, qB):
    r, RU, RB = numpy_legs(platform, qU, qB)
    l = np.linalg.norm(r, axis=2)
    e = r / l[..., None]
    eb = np.einsum("nji,nkj->nki", RB, e)                          # R_B^T e
    a = np.asarray(platform.anchors_lower)
    gamma = np.arcsin(eb[..., 0] * np.cos(a) + eb[..., 1] * np.sin(a))
    psi = np.arctan2(eb[..., 0] * np.sin(a) - eb[..., 1] * np.cos(a), eb[..., 2])
    nU = RU[:, :, 2]
    tilt = np.arccos(np.clip(np.einsum("nki,ni->nk", e, nU), -1, 1))
    return l, psi, gamma, tilt


# --------------------------------------------------------------------------- stroke intervals

def test_heave_stroke_violations_match_analytic_intervals(paper, kin):
    # speed/accel/jerk limits out of the way so that only the stroke can break
    p = paper.replace(max_speed=10.0, max_accel=100.0, max_jerk=1e4)
    k = Kinematics(p)
    T, A, h = 4.0, 0.09, 0.01
    w = 2 * math.pi / T
    z0 = p.home_height()
    t = np.arange(0, 2 * T + h / 2, h)
    rep = check_poses(k, t, heave_poses(t, z0, A, w))
    assert not rep.feasible

    lmin, lmax = p.min_length, p.min_length + p.stroke
    z_hi = math.sqrt(lmax ** 2 - CHORD ** 2)
    z_lo = math.sqrt(lmin ** 2 - CHORD ** 2)
    s_hi, s_lo = (z_hi - z0) / A, (z_lo - z0) / A
    assert 0 < s_hi < 1 and -1 < s_lo < 0
    hi = [((math.asin(s_hi) + 2 * math.pi * n) / w, (math.pi - math.asin(s_hi) + 2 * math.pi * n) / w)
          for n in range(2)]
    lo = [((math.pi - math.asin(s_lo) + 2 * math.pi * n) / w,
           (2 * math.pi + math.asin(s_lo) + 2 * math.pi * n) / w) for n in range(2)]
    worst_hi = math.hypot(z0 + A, CHORD) - lmin             # m
    worst_lo = math.hypot(z0 - A, CHORD) - lmin

    by = {(v.limit, v.leg): [] for v in rep.violations}
    for v in rep.violations:
        by[(v.limit, v.leg)].append(v)
    assert {v.limit for v in rep.violations} == {"stroke_min", "stroke_max"}
    assert len(rep.violations) == 6 * (len(hi) + len(lo))
    for leg in range(1, 7):
        for limit, expected, worst in (("stroke_max", hi, worst_hi), ("stroke_min", lo, worst_lo)):
            got = by[(limit, leg)]
            assert len(got) == len(expected)
            for v, (a, b) in zip(got, expected):
                # interpolated crossings: far better than the 10 ms sample spacing
                assert v.t_start_s == pytest.approx(a, abs=1e-4)
                assert v.t_end_s == pytest.approx(b, abs=1e-4)
                # the peak (t = 1, 5 s) and trough (3, 7 s) are samples of the grid
                assert v.worst == pytest.approx(worst, abs=1e-9)
                assert (v.unit, v.report_unit) == ("m", "mm")
                assert v.to_dict()["worst"] == v.worst * 1e3 and v.to_dict()["unit"] == "mm"
    m = rep.margins
    assert m["stroke_max"].margin == pytest.approx(p.stroke - worst_hi, abs=1e-9)
    assert m["stroke_max"].t_s == pytest.approx(1.0) or m["stroke_max"].t_s == pytest.approx(5.0)
    assert m["stroke_min"].margin == pytest.approx(worst_lo, abs=1e-9)
    assert m["stroke_min"].t_s in (pytest.approx(3.0), pytest.approx(7.0))
    assert m["stroke_max"].status == m["stroke_min"].status == "violated"
    for name in ("psi", "gamma", "speed", "accel", "jerk", "singularity"):
        assert m[name].status == "ok" and m[name].margin > 0
    assert rep.first_violation.limit == "stroke_max"
    assert rep.first_violation.t_start_s == pytest.approx(hi[0][0], abs=1e-4)
    # sorted by start time
    starts = [v.t_start_s for v in rep.violations]
    assert np.all(np.diff(starts) > -1e-9)


def test_feasible_motion_margins_match_direct_formulas(paper, kin):
    h = 0.01
    t = np.arange(0, 4 + h / 2, h)
    w = 2 * math.pi / 4
    qB = np.zeros((t.size, 6))
    qB[:, 2] = 0.01 * np.sin(w * t)
    qB[:, 3] = math.radians(2) * np.sin(1.5 * w * t)
    qB[:, 5] = math.radians(3) * np.cos(w * t)
    qU = np.tile(paper.home_pose(), (t.size, 1))
    qU[:, 0] = 0.01 * np.sin(0.5 * w * t)
    qU[:, 4] = math.radians(2) * np.sin(w * t)
    rep = check_poses(kin, t, qU, qB)
    assert rep.feasible and rep.violations == () and rep.first_violation is None
    checked = [k for k in LIMITS if rep.margins[k].status != "not checked"]
    assert set(checked) == set(LIMITS) - {"tilt"}   # paper model: no tilt limit
    assert rep.margins["tilt"].reason and "paper" in rep.margins["tilt"].reason
    for k in checked:
        assert rep.margins[k].margin > 0 and rep.margins[k].status == "ok", k

    l, psi, gamma, _ = numpy_angles(paper, qU, qB)
    D = l - paper.min_length
    assert rep.margins["stroke_min"].margin == pytest.approx(D.min(), abs=1e-12)
    assert rep.margins["stroke_max"].margin == pytest.approx(paper.stroke - D.max(), abs=1e-12)
    kk, jj = np.unravel_index(np.argmax(D), D.shape)
    assert rep.margins["stroke_max"].leg == jj + 1
    assert rep.margins["stroke_max"].t_s == pytest.approx(t[kk])
    lim = paper.psi_limit
    assert rep.margins["psi"].margin == pytest.approx(lim - np.abs(psi).max(), abs=1e-11)
    assert rep.margins["gamma"].margin == pytest.approx(lim - np.abs(gamma).max(), abs=1e-11)
    assert rep.margins["psi"].unit == "rad" and rep.margins["psi"].report_unit == "deg"

    # singularity guard against a finite-difference Jacobian of the direct formula
    eps = 1e-6
    J = np.empty((t.size, 6, 6))
    for j in range(6):
        dq = np.zeros(6)
        dq[j] = eps
        lp = np.linalg.norm(numpy_legs(paper, qU + dq, qB)[0], axis=2)
        lm = np.linalg.norm(numpy_legs(paper, qU - dq, qB)[0], axis=2)
        J[:, :, j] = (lp - lm) / (2 * eps)
    J[:, :, 3:] /= paper.radius_upper
    sv = np.linalg.svd(J, compute_uv=False)
    cond = sv[:, -1] / sv[:, 0]
    assert rep.margins["singularity"].margin == pytest.approx(
        cond.min() - paper.min_conditioning, abs=1e-6)
    assert rep.margins["singularity"].leg is None


def test_hardware_model_checks_tilt(paper, kin_hw):
    p = kin_hw.platform
    h = 0.02
    t = np.arange(0, 2 + h / 2, h)
    qU = np.tile(p.home_pose(), (t.size, 1))
    qU[:, 3] = math.radians(6) * np.sin(math.pi * t)
    qU[:, 1] = 0.02 * np.sin(math.pi * t)
    rep = check_poses(kin_hw, t, qU)
    _, psi, _, tilt = numpy_angles(p, qU, np.zeros_like(qU))
    assert rep.margins["tilt"].status == "ok"
    assert rep.margins["tilt"].bound == pytest.approx(math.radians(24.25))
    assert rep.margins["tilt"].to_dict()["bound"] == pytest.approx(24.25)
    assert rep.margins["tilt"].margin == pytest.approx(math.radians(24.25) - tilt.max(), abs=1e-10)
    assert rep.margins["psi"].bound == pytest.approx(math.radians(32.25))
    assert rep.margins["psi"].margin == pytest.approx(math.radians(32.25) - np.abs(psi).max(),
                                                      abs=1e-10)
    # a tilt limit just below the motion's largest tilt is then violated
    tight = p.replace(spherical_limit=float(tilt.max()) - math.radians(0.5))
    rep2 = check_poses(Kinematics(tight), t, qU)
    assert {v.limit for v in rep2.violations} == {"tilt"}
    for v in rep2.violations:
        inside = (t >= v.t_start_s) & (t <= v.t_end_s)
        assert v.worst == pytest.approx(tilt[inside, v.leg - 1].max(), abs=1e-10)
        assert v.worst > tight.spherical_limit


# --------------------------------------------------------------------------- derivatives

@pytest.mark.parametrize("uniform", [True, False])
def test_leg_rates_match_analytic_derivatives(paper, kin, uniform):
    A, w, z0 = 0.03, 2 * math.pi / 2, paper.home_height()

    def run(h, seed=0):
        t = np.arange(0, 4 + h / 2, h)
        if not uniform:
            rng = np.random.default_rng(seed)
            t = t + rng.uniform(-0.3, 0.3, t.size) * h
            t[0] = 0.0
        rep = check_poses(kin, t, heave_poses(t, z0, A, w))
        return t, rep.trajectory

    t, tr = run(0.005)
    l, ld, ldd, lddd = heave_legs(t, z0, A, w)
    inner = slice(3, -3)
    scale = {"v": np.abs(ld).max(), "a": np.abs(ldd).max(), "j": np.abs(lddd).max()}
    # relative errors: speed and acceleration from 5-sample stencils of the poses
    # (O((w h)^4) ~ 1e-9 on a regular grid), jerk = np.gradient of the acceleration
    # (O((w h)^2) / 6 ~ 4e-5); a jittered grid costs a little more
    tol = {"v": 1e-8, "a": 5e-9, "j": 1e-4} if uniform else {"v": 1e-8, "a": 1e-6, "j": 2e-4}
    for key, got, ref in (("v", tr.velocity, ld), ("a", tr.acceleration, ldd),
                          ("j", tr.jerk, lddd)):
        err = np.abs(got[inner] - ref[inner, None]).max() / scale[key]
        assert err < tol[key], (key, err)
    assert np.allclose(tr.stroke, (l - paper.min_length)[:, None], atol=1e-12)
    # whole record including the one-sided ends
    for key, got, ref, bound in (("v", tr.velocity, ld, 5e-8), ("a", tr.acceleration, ldd, 2e-5),
                                 ("j", tr.jerk, lddd, 1e-3)):
        assert np.abs(got - ref[:, None]).max() / scale[key] < bound, key
    if uniform:
        # five-sample stencils are fourth order: halving the step divides the speed
        # error by about 16 (the jerk, a gradient of the acceleration, by about 4)
        t2, tr2 = run(0.0025)
        _, ld2, _, lddd2 = heave_legs(t2, z0, A, w)
        e1 = np.abs(tr.velocity - ld[:, None]).max()
        e2 = np.abs(tr2.velocity - ld2[:, None]).max()
        assert 12.0 < e1 / e2 < 20.0
        j1 = np.abs(tr.jerk[inner] - lddd[inner, None]).max()
        j2 = np.abs(tr2.jerk[inner] - lddd2[inner, None]).max()
        assert 3.0 < j1 / j2 < 5.0


def test_speed_margin_matches_analytic_peak(paper, kin):
    # default limits: this heave breaks the 100 mm/s speed limit
    A, w, z0, h = 0.09, 2 * math.pi / 4, paper.home_height(), 0.005
    t = np.arange(0, 4 + h / 2, h)
    rep = check_poses(kin, t, heave_poses(t, z0, A, w))
    ld = heave_legs(t, z0, A, w)[1]
    expected = paper.max_speed - np.abs(ld).max()
    assert rep.margins["speed"].margin == pytest.approx(expected, abs=5e-5)  # m/s
    speed = [v for v in rep.violations if v.limit == "speed"]
    assert speed and all(v.unit == "m/s" and abs(v.worst) > paper.max_speed for v in speed)
    assert all(v.to_dict()["unit"] == "mm/s" for v in speed)


def test_base_and_upper_moving_together_gives_zero_leg_speed(paper, kin):
    home = paper.home_pose()

    def run(h, rotate):
        t = np.arange(0, 4 + h / 2, h)
        w = 2 * math.pi / 4
        qB = np.zeros((t.size, 6))
        qB[:, 0] = 0.02 * np.sin(w * t)
        qB[:, 2] = 0.03 * np.sin(1.3 * w * t)
        if rotate:
            qB[:, 3] = 0.08 * np.sin(w * t)
            qB[:, 4] = 0.06 * np.cos(0.7 * w * t)
            qB[:, 5] = 0.1 * np.sin(0.5 * w * t)
        Rb = rot_lower_np(qB[:, 3:])
        qU = np.hstack([qB[:, :3] + Rb @ home[:3], euler_upper_from_matrix(Rb)])
        moving = check_poses(kin, t, qU, qB).trajectory
        base_only = check_poses(kin, t, np.tile(home, (t.size, 1)), qB).trajectory
        return moving, base_only

    tr, ref = run(0.01, rotate=False)
    # the legs do not move at all: strokes constant at mid-stroke, rates zero to rounding
    assert np.allclose(tr.stroke, paper.stroke / 2, atol=1e-9)
    assert np.abs(tr.velocity).max() < 1e-9
    assert np.abs(tr.acceleration).max() < 1e-7
    assert np.abs(ref.velocity).max() > 0.01           # the base motion alone moves the legs

    tr1, ref1 = run(0.01, rotate=True)
    tr2, _ = run(0.005, rotate=True)
    assert np.ptp(tr1.stroke) < 1e-12
    inner = slice(2, -2)
    v1 = np.abs(tr1.velocity[inner]).max()
    v2 = np.abs(tr2.velocity[inner]).max()
    # with rotations the two poses' Euler rates are different finite differences of the
    # same motion: zero up to their O(h^4) error, divided by ~16 per halving of h
    assert v1 < 1e-6 * np.abs(ref1.velocity).max()
    assert 12.0 < v1 / v2 < 20.0


# --------------------------------------------------------------------------- setpoints

def test_setpoint_speed_violation_intervals(paper):
    S = paper.stroke
    A, w, h = 0.04, 2 * math.pi / 2, 0.01
    t = np.arange(0, 4 + h / 2, h)
    D = np.tile((S / 2 + A * np.sin(w * t))[:, None], (1, 6))
    v = np.tile((A * w * np.cos(w * t))[:, None], (1, 6))
    a = np.tile((-A * w ** 2 * np.sin(w * t))[:, None], (1, 6))
    c0 = paper.max_speed / (A * w)
    assert c0 < 1
    delta = math.acos(c0) / w
    expected = [(max(0.0, k * math.pi / w - delta), min(4.0, k * math.pi / w + delta))
                for k in range(5)]
    for given in ("all", "stroke only"):
        if given == "all":
            rep = check_setpoints(paper, t, D, v, a)
        else:
            rep = check_setpoints(paper, t, D)
        assert not rep.feasible
        assert rep.not_checked == ("psi", "gamma", "tilt", "singularity", "push_force",
                                   "pull_force", "leg_power", "total_power")
        assert "setpoints" in rep.margins["psi"].reason
        # the table's "not checked (reason)": the reason says how, in one parenthesis
        row = next(ln for ln in rep.table().splitlines() if ln.startswith("psi "))
        why = row[row.index("not checked (") + len("not checked ("):]
        assert why.endswith(")") and "(" not in why[:-1] and ")" not in why[:-1], row
        assert "--base" in why and "lower=" in why, row
        sp = [x for x in rep.violations if x.limit == "speed"]
        assert {x.limit for x in rep.violations} == {"speed"}
        for leg in range(1, 7):
            mine = [x for x in sp if x.leg == leg]
            assert len(mine) == len(expected)
            for x, (s, e), k in zip(mine, expected, range(5)):
                tol = 1e-4 if given == "all" else 2e-3
                assert x.t_start_s == pytest.approx(s, abs=tol)
                assert x.t_end_s == pytest.approx(e, abs=tol)
                assert x.worst == pytest.approx((-1) ** k * A * w, rel=1e-3)
        assert rep.margins["speed"].margin == pytest.approx(paper.max_speed - A * w,
                                                            abs=2e-5 if given == "all" else 1e-4)
        assert rep.margins["stroke_max"].margin == pytest.approx(S / 2 - A, abs=1e-9)
        acc_ref = A * w ** 2
        assert rep.margins["accel"].margin == pytest.approx(paper.max_accel - acc_ref,
                                                            rel=1e-3)


def test_jerk_differences_never_invent_violations(paper):
    # an acceleration profile that rides the jerk limit exactly (piecewise linear, as
    # ruckig produces), sampled on an irregular grid: the differenced jerk must reach the
    # limit but never exceed it
    J = paper.max_jerk
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 400))
    t -= t[0]
    knots = np.array([0.0, 0.02, 0.05, 0.09, 0.12, 0.14, t[-1]])
    slopes = np.array([J, 0.0, -J, 0.0, J, 0.0])
    acc_knots = np.concatenate([[0.0], np.cumsum(slopes * np.diff(knots))])
    acc = np.interp(t, knots, acc_knots)
    vel = np.concatenate([[0.0], np.cumsum(0.5 * (acc[1:] + acc[:-1]) * np.diff(t))])
    D = paper.stroke / 2 + np.concatenate([[0.0], np.cumsum(0.5 * (vel[1:] + vel[:-1]) * np.diff(t))])
    six = lambda x: np.tile(x[:, None], (1, 6))  # noqa: E731
    rep = check_setpoints(paper, t, six(D), six(vel), six(acc))
    assert rep.feasible, rep.table()
    jm = rep.margins["jerk"].margin
    assert -1e-6 * J <= jm < 0.01 * J     # reaches the limit, never beyond it


def test_single_sample_spike_and_violation_at_the_end(paper):
    h = 0.01
    t = np.arange(0, 1 + h / 2, h)
    D = np.full((t.size, 6), paper.stroke / 2)
    v = np.zeros((t.size, 6))
    a = np.zeros((t.size, 6))
    v[50, 2] = 0.15        # one bad sample, leg 3
    v[-3:, 4] = -0.12      # bad until the end, leg 5
    rep = check_setpoints(paper, t, D, v, a)
    sp = [x for x in rep.violations if x.limit == "speed"]
    assert [(x.leg) for x in sp] == [3, 5]
    spike, tail = sp
    assert spike.t_start_s < t[50] < spike.t_end_s
    assert spike.t_end_s - spike.t_start_s < 2 * h
    # margin 0.1 m/s at 0.49 s falls to -0.05 m/s at 0.50 s: crossing 2/3 of the way
    assert spike.t_start_s == pytest.approx(t[49] + h * 100 / 150)
    assert spike.worst == pytest.approx(0.15)
    assert tail.t_end_s == t[-1] and tail.worst == pytest.approx(-0.12)
    assert rep.margins["speed"].margin == pytest.approx(-0.05)
    assert rep.margins["speed"].to_dict()["margin"] == pytest.approx(-50.0)   # mm/s
    assert rep.margins["speed"].leg == 3 and rep.margins["speed"].t_s == pytest.approx(0.5)


def test_tolerance_accepts_rounding_at_a_limit(paper):
    t = np.linspace(0, 1, 11)
    D = np.full((11, 6), paper.stroke / 2)
    D[5, 0] = -1e-13                 # a solver's "zero"
    rep = check_setpoints(paper, t, D, np.zeros((11, 6)), np.zeros((11, 6)))
    assert rep.feasible and rep.margins["stroke_min"].margin < 0
    D[5, 0] = -1e-5                  # 0.01 mm is a real violation
    rep = check_setpoints(paper, t, D, np.zeros((11, 6)), np.zeros((11, 6)))
    assert not rep.feasible and rep.first_violation.limit == "stroke_min"


def test_single_sample_checks_statics_only(paper, kin):
    rep = check_poses(kin, [0.0], paper.home_pose()[None, :])
    assert rep.feasible
    # a difference quotient of order d needs d + 1 samples
    for k, need in (("speed", 2), ("accel", 3), ("jerk", 4)):
        assert rep.margins[k].status == "not checked"
        assert f"needs at least {need} samples" in rep.margins[k].reason
        assert rep.trajectory.needs(k) == need
    assert rep.trajectory.needs("stroke_max") is None
    # the forces need the accelerations of the poses
    assert rep.unchecked_limits == ("speed", "accel", "jerk", "push_force", "pull_force",
                                    "leg_power", "total_power")
    assert rep.margins["stroke_max"].margin == pytest.approx(paper.stroke / 2, abs=1e-9)


# --------------------------------------------------------------------------- report

def _violating_report(paper, kin):
    h = 0.02
    t = np.arange(0, 4 + h / 2, h)
    return check_poses(kin, t, heave_poses(t, paper.home_height(), 0.09, 2 * math.pi / 4),
                       source="heave.csv")


def test_report_json_follows_design(paper, kin):
    rep = _violating_report(paper, kin)
    d = rep.to_dict()
    assert list(d)[:7] == ["feasible", "violations", "margins", "residual", "platform",
                           "limits", "solver"]
    assert set(d) == {"feasible", "violations", "margins", "residual", "platform", "limits",
                      "solver", "check", "dynamics"}
    # the paper platform's force limits are checked with its legs and no payload
    assert d["dynamics"] == {"payload": {"mass_kg": 0.0, "com_m": [0.0] * 3,
                                         "inertia_kg_m2": [0.0] * 6}, "gravity_m_s2": 9.80665}
    assert d["feasible"] is False
    assert d["residual"] is None and d["solver"] is None
    assert d["limits"] == paper.limits_dict()
    assert d["platform"]["stroke_mm"] == pytest.approx(150.0)
    assert set(d["margins"]) == set(LIMITS)
    # the report's margins are the typed ones, every limit once, in the order of LIMITS
    assert [m.limit for m in rep.margins.all] == list(LIMITS) == [k for k, _ in
                                                                  rep.margins.items()]
    assert d["margins"] == rep.margins.to_report()
    assert rep.margins["psi"] is rep.margins.all[LIMITS.index("psi")]
    with pytest.raises(KeyError):
        rep.margins["no_such_limit"]
    for name, m in d["margins"].items():
        assert m["unit"] == UNITS[name]
        assert {"margin", "leg", "t_s", "bound", "unit", "status"} <= set(m)
    for v in d["violations"]:
        assert set(v) == {"limit", "leg", "t_start_s", "t_end_s", "worst", "unit"}
        assert v["limit"] in LIMITS and v["leg"] in range(1, 7)
        assert v["t_start_s"] <= v["t_end_s"]
    assert len(d["violations"]) == len(rep.violations) > 0
    assert d["check"]["input"] == "poses" and d["check"]["samples"] == rep.trajectory.t.size
    text = json.dumps(d)   # plain Python types only, no numpy scalars
    assert json.loads(text) == d
    merged = rep.to_dict({"solver": {"status": "Solve_Succeeded"}, "residual": {"x_mm": 0}})
    assert merged["solver"]["status"] == "Solve_Succeeded" and merged["residual"] == {"x_mm": 0}


def test_table_names_every_violated_limit(paper, kin):
    rep = _violating_report(paper, kin)
    text = rep.table()
    violated = {v.limit for v in rep.violations}
    assert violated >= {"stroke_min", "stroke_max", "speed"}
    rows = {line.split()[0]: line for line in text.splitlines() if line.split()
            and line.split()[0] in LIMITS}
    for k in LIMITS:
        assert k in rows
        if k in violated:
            assert "VIOLATED" in rows[k]
        elif rep.margins[k].status == "ok":
            assert rows[k].rstrip().endswith("OK")
    assert "not checked" in rows["tilt"]
    assert "NOT FEASIBLE" in text
    # the violation list starts with the first violation
    after = text.split("NOT FEASIBLE")[1].splitlines()
    first_row = next(l for l in after if l.strip().startswith("1 "))
    assert rep.first_violation.limit in first_row
    ok = check_poses(kin, [0.0, 0.1], np.tile(paper.home_pose(), (2, 1)))
    assert "FEASIBLE" in ok.table() and "NOT FEASIBLE" not in ok.table()


# --------------------------------------------------------------------------- API input errors

@pytest.mark.parametrize("case", ["upper_cols", "upper_rows", "lower_rows", "t_2d",
                                  "t_decreasing", "nan", "not_numbers"])
def test_check_poses_rejects_bad_arrays(kin, paper, case):
    n = 5
    t = np.linspace(0, 1, n)
    up = np.tile(paper.home_pose(), (n, 1))
    low = None
    if case == "upper_cols":
        up = up[:, :5]
    elif case == "upper_rows":
        up = up[:4]
    elif case == "lower_rows":
        low = np.zeros((3, 6))
    elif case == "t_2d":
        t = t[:, None]
    elif case == "t_decreasing":
        t = t[::-1]
    elif case == "nan":
        up = up.copy()
        up[2, 1] = np.nan
    elif case == "not_numbers":
        up = [["a"] * 6] * n
    with pytest.raises(StewartInputError) as ei:
        check_poses(kin, t, up, low, source="motion.csv")
    msg = str(ei.value)
    assert "\n" not in msg and msg.startswith("motion.csv")


@pytest.mark.parametrize("case", ["stroke_shape", "velocity_shape", "acc_rows", "inf"])
def test_check_setpoints_rejects_bad_arrays(paper, case):
    n = 6
    t = np.linspace(0, 1, n)
    D = np.full((n, 6), 0.05)
    v = a = None
    if case == "stroke_shape":
        D = D[:, :3]
    elif case == "velocity_shape":
        v = np.zeros((n, 7))
    elif case == "acc_rows":
        a = np.zeros((n + 1, 6))
    elif case == "inf":
        D[3, 3] = np.inf
    with pytest.raises(StewartInputError) as ei:
        check_setpoints(paper, t, D, v, a)
    assert "\n" not in str(ei.value)


# --------------------------------------------------------------------------- CSV loaders

def test_load_motion_csv_converts_units(tmp_path):
    rng = np.random.default_rng(1)
    n = 7
    t = np.arange(n) * 0.1
    up = rng.normal(size=(n, 6)) * [0.01, 0.01, 0.01, 0.1, 0.1, 0.1]
    low = rng.normal(size=(n, 6)) * [0.01, 0.01, 0.01, 0.1, 0.1, 0.1]
    cols = ["t_s", "x_mm", "y_m", "z_mm", "rx_rad", "ry_deg", "rz_deg",
            "base_x_m", "base_y_mm", "base_z_m", "base_rx_deg", "base_ry_rad", "base_rz_deg"]
    f_up = np.array([1e3, 1, 1e3, 1, 180 / math.pi, 180 / math.pi])
    f_low = np.array([1, 1e3, 1, 180 / math.pi, 1, 180 / math.pi])
    data = np.hstack([t[:, None], up * f_up, low * f_low])
    path = tmp_path / "m.csv"
    path.write_text(",".join(cols) + "\n" + "\n".join(",".join("%.17g" % x for x in r) for r in data))
    tt, uu, ll = load_motion_csv(path)
    assert np.allclose(tt, t) and np.allclose(uu, up, rtol=1e-12) and np.allclose(ll, low, rtol=1e-12)
    path2 = tmp_path / "m2.csv"
    path2.write_text("t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg\n0,0,0,0.5,0,0,0\n1,0,0,0.5,0,0,0\n")
    assert load_motion_csv(path2)[2] is None


def test_load_setpoints_csv(tmp_path, paper):
    n = 5
    t = np.linspace(-0.5, 0.5, n)        # negative times: a homing move
    D = np.linspace(0.01, 0.1, n)[:, None] + np.arange(6) * 1e-3
    v = np.full((n, 6), 0.02)
    hdr = ["t_s"] + [f"D{i}_mm" for i in range(1, 7)] + [f"v{i}_mm_s" for i in range(1, 7)]
    path = tmp_path / "sp.csv"
    rows = np.hstack([t[:, None], D * 1e3, v * 1e3])
    path.write_text(",".join(hdr) + "\n" + "\n".join(",".join("%.17g" % x for x in r) for r in rows))
    tt, DD, vv, aa = load_setpoints_csv(path)
    assert np.allclose(tt, t) and np.allclose(DD, D) and np.allclose(vv, v) and aa is None


def test_plots_written_as_png(tmp_path, paper, kin, kin_hw):
    from stewart_plan.plots.legs import plot_leg_quantities
    rep = _violating_report(paper, kin)
    files = plot_leg_quantities(rep, tmp_path, prefix="a_")
    names = {f.name for f in files}
    assert names == {"a_leg_strokes.png", "a_leg_speeds.png", "a_leg_accelerations.png",
                     "a_leg_jerks.png", "a_joint_angles.png", "a_conditioning.png",
                     "a_leg_forces.png", "a_leg_power.png"}
    for f in files:
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 10_000
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(names)   # no temp files left
    # hardware model adds the tilt plot; setpoints have no joint angles
    h = 0.05
    t = np.arange(0, 2 + h / 2, h)
    hw = check_poses(kin_hw, t, np.tile(paper.home_pose(), (t.size, 1)))
    (tmp_path / "hw").mkdir()
    assert "joint_tilt.png" in {f.name for f in plot_leg_quantities(hw, tmp_path / "hw")}
    sp = check_setpoints(paper, t, np.full((t.size, 6), 0.07))
    got = {f.name for f in plot_leg_quantities(sp, tmp_path, prefix="s_")}
    assert got == {"s_leg_strokes.png", "s_leg_speeds.png", "s_leg_accelerations.png",
                   "s_leg_jerks.png"}
    # a bare LegTrajectory plots too (no limits known)
    tr = LegTrajectory(t=t, stroke=np.full((t.size, 6), 0.07))
    assert [f.name for f in plot_leg_quantities(tr, tmp_path, prefix="b_")] == ["b_leg_strokes.png"]


def test_plot_envelope_keeps_peaks():
    from stewart_plan.plots.legs import envelope
    t = np.linspace(0, 10, 100_003)
    y = np.sin(7 * t)
    y[12_345] = 5.0
    y[77_777] = -4.0
    tt, yy = envelope(t, y, max_points=1000)
    assert tt.size < 3000 and np.all(np.diff(tt) > 0)
    assert yy.max() == 5.0 and yy.min() == -4.0


@pytest.mark.parametrize("grid", ["irregular", "regular"])
def test_stencil_derivatives_exact_for_quartics(grid):
    from stewart_plan.feasibility.derivatives import stencil_derivative
    rng = np.random.default_rng(0)
    if grid == "irregular":
        t = np.cumsum(rng.uniform(0.5, 1.5, 40)) * 0.01
    else:
        t = 0.3 + np.arange(40) * 0.01       # takes the shared-weights path
    c = [1.0, 2.0, -3.0, 0.5, 0.7]
    y = np.polynomial.polynomial.polyval(t, c)
    d1 = np.polynomial.polynomial.polyval(t, np.polynomial.polynomial.polyder(c, 1))
    d2 = np.polynomial.polynomial.polyval(t, np.polynomial.polynomial.polyder(c, 2))
    Y = np.stack([y, 2 * y], axis=1)
    assert np.allclose(stencil_derivative(Y, t, 1), np.stack([d1, 2 * d1], 1), atol=1e-9)
    assert np.allclose(stencil_derivative(Y, t, 2), np.stack([d2, 2 * d2], 1), atol=1e-6)


def test_exact_rates_can_be_passed(paper, kin):
    # the planner knows its pose rates exactly: then the leg speed is exact at every sample,
    # the ends included
    A, w, z0, h = 0.03, math.pi, paper.home_height(), 0.02
    t = np.arange(0, 2 + h / 2, h)
    z, zd, zdd, _ = heave(t, z0, A, w)
    rate = np.zeros((t.size, 6))
    acc = np.zeros((t.size, 6))
    rate[:, 2], acc[:, 2] = zd, zdd
    tr = check_poses(kin, t, heave_poses(t, z0, A, w), upper_rate=rate, upper_acc=acc).trajectory
    _, ld, ldd, _ = heave_legs(t, z0, A, w)
    assert np.allclose(tr.velocity, ld[:, None], atol=1e-13)
    assert np.allclose(tr.acceleration, ldd[:, None], atol=1e-12)

"""Workspace analysis: vertical range, compensation envelope, regions, plots, CLI.

Every reported number is checked against an independent evaluation: closed forms
(heave from the stroke limits), or a direct limit check through ``kin.inverse`` written
here in the test (not :func:`feasible_mask`) on both sides of each boundary.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from stewart_plan.cli import main
from stewart_plan.errors import StewartInputError
from stewart_plan.geometry import DEG, Platform
from stewart_plan.kinematics import Kinematics
from stewart_plan.rotations import rot_upper_np
from stewart_plan import workspace as ws

CHORD = 2 * 0.184 * math.sin(15 * DEG)   # horizontal leg span at zero rotation (paper)


@pytest.fixture(scope="module")
def kin():
    return Kinematics(Platform.paper())


@pytest.fixture(scope="module")
def report(kin):
    return ws.workspace_report(kin)


def independent_ok(kin, upper, lower=None, model="paper", singularity=True):
    """(N,) bool straight from the leg quantities and docs/design.md §1's limits."""
    p = kin.platform
    s = kin.inverse(np.atleast_2d(upper), None if lower is None else np.atleast_2d(lower))
    lim_ug = 24.25 * DEG if model == "paper" else 32.25 * DEG
    ok = ((s.stroke >= 0) & (s.stroke <= 0.150)
          & (np.abs(s.psi) <= lim_ug) & (np.abs(s.gamma) <= lim_ug)).all(axis=1)
    if model == "hardware":
        ok &= (s.tilt <= 24.25 * DEG).all(axis=1)
    if singularity:
        ok &= s.conditioning >= p.min_conditioning
    return ok


def base_poses(dof, values):
    """(K, 6) lower poses displaced along one DOF index by ``values`` (SI)."""
    q = np.zeros((len(values), 6))
    q[:, dof] = values
    return q


# --------------------------------------------------------------------------- vertical range

def test_vertical_range_matches_paper(kin):
    lo, hi = ws.vertical_range(kin)
    assert abs(lo * 1e3 - 415.705) < 1e-3
    assert abs(hi * 1e3 - 568.565) < 0.02
    # and the closed form of the stroke limits (every leg spans CHORD at zero rotation)
    p = kin.platform
    assert abs(hi - math.sqrt((p.min_length + 0.150) ** 2 - CHORD ** 2)) < 2e-9
    assert abs(lo - math.sqrt(p.min_length ** 2 - CHORD ** 2)) < 2e-9


@pytest.mark.parametrize("model", ["paper", "hardware"])
def test_vertical_range_boundaries_independent(kin, model):
    lo, hi = ws.vertical_range(kin, model)
    eps = 1e-8
    z = np.array([lo - eps, lo + eps, 0.5 * (lo + hi), hi - eps, hi + eps])
    up = np.zeros((5, 6))
    up[:, 2] = z
    assert independent_ok(kin, up, model=model).tolist() == [False, True, True, True, False]


def test_vertical_range_bound_by_joint_limit():
    # with a 12 deg universal-joint limit the low end is set by psi, not by the stroke
    p = Platform.paper(joint_limit=12 * DEG)
    k = Kinematics(p)
    lo, hi = ws.vertical_range(k)
    assert lo > p.vertical_range()[0] + 1e-3
    s = k.legs(np.array([0, 0, lo, 0, 0, 0]))
    assert abs(np.max(np.abs(s.psi)) - 12 * DEG) < 1e-7
    assert abs(hi - p.vertical_range()[1]) < 2e-9   # top still the stroke's


# --------------------------------------------------------------------------- envelope

@pytest.mark.parametrize("model", ["paper", "hardware"])
def test_heave_envelope_is_analytic(kin, report, model):
    p = kin.platform
    z_home = p.home_pose()[2]
    # leg length sqrt((z_home - s)^2 + CHORD^2) hits l_min (base up) / l_max (base down)
    up = z_home - math.sqrt(p.min_length ** 2 - CHORD ** 2)
    down = math.sqrt((p.min_length + 0.150) ** 2 - CHORD ** 2) - z_home
    env = report["envelope"][model]["z"]
    assert abs(env["+"] - up * 1e3) < 1e-5
    assert abs(env["-"] - down * 1e3) < 1e-5
    assert abs(z_home * 1e3 - 492.349) < 1e-3


@pytest.mark.parametrize("model", ["paper", "hardware"])
def test_envelope_values_are_first_boundaries(kin, report, model):
    home = kin.platform.home_pose()
    for k, dof in enumerate(ws.DOFS):
        f = 1e-3 if k < 3 else DEG          # report units -> SI
        eps = 1e-4 * f                       # 1e-4 mm / 1e-4 deg, well above the 1e-6 tolerance
        for sign, sg in (("+", 1.0), ("-", -1.0)):
            v = report["envelope"][model][dof][sign] * f
            assert v > 0
            # feasible all the way from rest to v - eps, infeasible just past v
            vals = sg * np.append(np.linspace(0.0, v - eps, 3001), v + eps)
            ok = independent_ok(kin, home, base_poses(k, vals), model)
            assert ok[:-1].all(), (model, dof, sign)
            assert not ok[-1], (model, dof, sign)


def test_hardware_envelope_differs_where_joint_limits_bind(report):
    env, why = report["envelope"], report["envelope_binding"]
    joint = {"psi", "gamma", "tilt"}
    for dof in ws.DOFS:
        for sign in "+-":
            a, b = env["paper"][dof][sign], env["hardware"][dof][sign]
            kinds = {x["limit"] for m in ("paper", "hardware") for x in why[m][dof][sign]}
            if kinds <= {"stroke_min", "stroke_max"}:
                assert abs(a - b) < 1e-5, (dof, sign)   # same stroke limit in both models
            elif abs(a - b) > 1e-3:
                assert kinds & joint
    # heave is stroke-bound in both; rotations and x are not
    assert {x["limit"] for x in why["paper"]["z"]["+"]} == {"stroke_min"}
    assert why["paper"]["z"]["+"][0]["legs"] == [1, 2, 3, 4, 5, 6]
    assert {x["limit"] for x in why["hardware"]["z"]["-"]} == {"stroke_max"}
    for dof in ("x", "rx", "rz"):
        assert abs(env["paper"][dof]["+"] - env["hardware"][dof]["+"]) > 1.0


@pytest.mark.parametrize("model", ["paper", "hardware"])
def test_envelope_symmetries(kin, report, model):
    """The paper's anchors are symmetric under the mirror y -> -y and under 120 deg turns.

    Mirror y -> -y: y+ = y-, rx+ = rx-, rz+ = rz- (axial vectors flip x and z).  The
    120 deg turn makes the x+ ray equal to the rays at 120 and 240 deg, and x- (180 deg)
    equal to 60 and 300 deg; x+ and x- themselves differ (no 180 deg symmetry).
    """
    env = report["envelope"][model]
    for dof in ("y", "rx", "rz"):
        assert abs(env[dof]["+"] - env[dof]["-"]) < 1e-5
    assert abs(env["x"]["+"] - env["x"]["-"]) > 1.0
    az = np.arange(6) * 60 * DEG
    d = np.zeros((6, 6))
    d[:, 0], d[:, 1] = np.cos(az), np.sin(az)
    s, bounded, _ = ws.compensation_limit(kin, d, model)
    assert bounded.all()
    s_mm = s * 1e3
    for j in (0, 2, 4):
        assert abs(s_mm[j] - env["x"]["+"]) < 1e-5
    for j in (1, 3, 5):
        assert abs(s_mm[j] - env["x"]["-"]) < 1e-5


def test_compensation_limit_rejects_bad_directions(kin):
    with pytest.raises(StewartInputError, match="directions"):
        ws.compensation_limit(kin, np.zeros(6))
    with pytest.raises(StewartInputError, match="directions"):
        ws.compensation_limit(kin, np.ones((2, 5)))


# --------------------------------------------------------------------------- ray search

def test_first_boundary_takes_the_first_boundary():
    # feasible on [0, 1] and [2, 3] along ray 0; everywhere along ray 1; nowhere on ray 2
    def ok(ray, s):
        s = np.asarray(s)
        r0 = (s <= 1.0) | ((s >= 2.0) & (s <= 3.0))
        return np.where(ray == 0, r0, np.where(ray == 1, True, False))

    s, bounded = ws.first_boundary(ok, 3, 5.0, 0.01, 1e-10)
    assert abs(s[0] - 1.0) < 1e-9 and bounded[0]
    assert s[1] == 5.0 and not bounded[1]
    assert s[2] == 0.0 and bounded[2]


# --------------------------------------------------------------------------- masks

def test_limit_masks_name_the_leg(kin):
    home = kin.platform.home_pose()
    up = np.array([home, home + [0, 0, 0.1, 0, 0, 0]])
    m = ws.limit_masks(kin, up)
    assert m["stroke_max"].shape == (2, 6)
    assert m["stroke_max"][0].all() and not m["stroke_max"][1].any()
    assert m["tilt"].all()                  # paper model has no tilt limit
    assert ws.feasible_mask(kin, up).tolist() == [True, False]
    assert ws.leg_feasible_mask(kin, up).shape == (2, 6)
    br = ws.binding_limits(m)
    assert br[0] == [] and br[1] == [{"limit": "stroke_max", "legs": [1, 2, 3, 4, 5, 6]}]
    with pytest.raises(StewartInputError, match="joint_model"):
        ws.feasible_mask(kin, home, joint_model="soft")


def test_tilt_mask_only_under_hardware(kin):
    # tilt the upper platform 28 deg: there is no tilt limit in the paper model, but the hardware
    # model bounds the spherical-joint tilt
    home = kin.platform.home_pose()
    q = ws.tilt_pose(home, 0.0, 28 * DEG)
    s = kin.legs(q)
    mp = ws.limit_masks(kin, q, joint_model="paper")
    mh = ws.limit_masks(kin, q, joint_model="hardware")
    assert mp["tilt"].all()
    assert (mh["tilt"] == (s.tilt <= 24.25 * DEG)).all()
    assert not mh["tilt"].all()


# --------------------------------------------------------------------------- regions

@pytest.mark.parametrize("model", ["paper", "hardware"])
def test_xy_region(kin, model):
    home = kin.platform.home_pose()
    reg = ws.xy_region(kin, home[2], resolution=41, extent=0.25, joint_model=model)
    n = reg.x.size
    assert reg.feasible.shape == (n, n) and reg.leg_feasible.shape == (6, n, n)
    i0 = n // 2
    assert reg.x[i0] == 0 and reg.y[i0] == 0 and reg.feasible[i0, i0]
    assert not reg.feasible[0, 0] and not reg.feasible[-1, -1]   # 354 mm off-centre
    # every grid point agrees with the independent check
    X, Y = np.meshgrid(reg.x, reg.y)
    up = np.zeros((X.size, 6))
    up[:, 0], up[:, 1], up[:, 2] = X.ravel(), Y.ravel(), home[2]
    assert (independent_ok(kin, up, model=model).reshape(n, n) == reg.feasible).all()
    assert ((reg.margin >= 0) == reg.feasible).all()
    assert ((reg.leg_margin >= 0) == reg.leg_feasible).all()
    # the per-limit masks: their conjunction is the legs' feasibility; 354 mm off-centre
    # a stroke limit is among the broken ones
    masks = [getattr(reg.limits, k) for k in ("stroke_min", "stroke_max", "psi", "gamma",
                                              "tilt")]
    assert all(m.shape == (6, n, n) and m.dtype == bool for m in masks)
    assert (np.logical_and.reduce(masks) == reg.leg_feasible).all()
    assert not (reg.limits.stroke_min[:, 0, 0] & reg.limits.stroke_max[:, 0, 0]).all()
    # just outside the region the limiting leg is one that breaks a limit there
    lim = reg.limiting_leg()
    out = ~reg.feasible & reg.well_conditioned
    assert out.any()
    assert (~reg.leg_feasible[lim[out], np.nonzero(out)[0], np.nonzero(out)[1]]).all()
    # the envelope's x rays meet the x axis of the region: base +x = upper -x relative
    env = ws.compensation_envelope(kin, model)
    inside = reg.feasible[i0]
    assert not inside[reg.x > env["x"]["-"] * 1e-3 + 1e-9].any()
    assert not inside[reg.x < -env["x"]["+"] * 1e-3 - 1e-9].any()


def test_orientation_workspace_and_max_tilt(kin):
    home = kin.platform.home_pose()
    reg = ws.orientation_workspace(kin, home, rz=(0.0, 20 * DEG), resolution=31)
    assert reg.feasible.shape == (2, 31, 31) and reg.leg_feasible.shape == (2, 6, 31, 31)
    assert reg.feasible[0, 15, 15]                     # level pose
    RY, RX = np.meshgrid(reg.ry, reg.rx, indexing="ij")
    up = np.zeros((RX.size, 6))
    up[:, 2], up[:, 3], up[:, 4], up[:, 5] = home[2], RX.ravel(), RY.ravel(), 20 * DEG
    assert (independent_ok(kin, up).reshape(31, 31) == reg.feasible[1]).all()
    for model in ("paper", "hardware"):
        az, t = ws.max_tilt(kin, home, np.linspace(0, 2 * math.pi, 12, endpoint=False), model)
        assert (t > 5 * DEG).all()
        eps = 1e-4 * DEG
        assert independent_ok(kin, ws.tilt_pose(home, az, t - eps), model=model).all()
        assert not independent_ok(kin, ws.tilt_pose(home, az, t + eps), model=model).any()


def test_tilt_pose_normal():
    az = np.array([0.3, 2.0, -1.0])
    a = np.array([0.1, 0.4, 0.25])
    q = ws.tilt_pose([0, 0, 0.5], az, a)
    n = rot_upper_np(q[:, 3:])[:, :, 2]
    expect = np.stack([np.sin(a) * np.cos(az), np.sin(a) * np.sin(az), np.cos(a)], axis=1)
    assert np.allclose(n, expect, atol=1e-12)


# --------------------------------------------------------------------------- report / CLI

def test_report_keys(report):
    assert len(report["vertical_range_mm"]) == 2
    assert set(report["envelope"]) == {"paper", "hardware"}
    for m in ("paper", "hardware"):
        assert set(report["envelope"][m]) == set(ws.DOFS)
        for dof in ws.DOFS:
            assert set(report["envelope"][m][dof]) == {"+", "-"}
    assert abs(report["home_pose_mm_deg"][2] - 492.349) < 1e-3
    json.dumps(report)


def test_cli_writes_json_and_pngs(tmp_path, capsys, report):
    out = tmp_path / "plots"
    js = tmp_path / "workspace.json"
    rc = main(["workspace", "--json", str(js), "-o", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "vertical range" in text and "415.705" in text and "hardware" in text
    data = json.loads(js.read_text())
    assert data["vertical_range_mm"] == pytest.approx(report["vertical_range_mm"], abs=1e-9)
    assert data["envelope"] == report["envelope"]
    pngs = sorted(p.name for p in out.iterdir() if p.name != "manifest.json")
    assert pngs == ["workspace_envelope.png", "workspace_orientation.png",
                    "workspace_vertical.png", "workspace_xy.png"]
    for name in pngs:
        b = (out / name).read_bytes()
        assert b[:8] == b"\x89PNG\r\n\x1a\n" and len(b) > 10_000


def test_cli_platform_file(tmp_path, capsys):
    f = tmp_path / "p.toml"
    Platform.paper(stroke=0.120).to_toml(f)
    js = tmp_path / "w.json"
    assert main(["workspace", "--platform", str(f), "--json", str(js)]) == 0
    lo, hi = json.loads(js.read_text())["vertical_range_mm"]
    p = Platform.paper(stroke=0.120)
    assert abs(hi * 1e-3 - math.sqrt(p.max_length ** 2 - CHORD ** 2)) < 2e-9


@pytest.mark.parametrize("case", ["missing", "malformed", "badkey", "json_dir", "json_parent",
                                  "outdir_file", "heights"])
def test_cli_bad_input(tmp_path, capsys, case):
    args = ["workspace"]
    js = tmp_path / "w.json"
    if case == "missing":
        args += ["--platform", str(tmp_path / "nope.toml"), "--json", str(js)]
    elif case == "malformed":
        f = tmp_path / "p.toml"
        f.write_text("[platform]\nstroke_mm = = 3\n")
        args += ["--platform", str(f), "--json", str(js)]
    elif case == "badkey":
        f = tmp_path / "p.toml"
        f.write_text("[platform]\nstroke_mm = -5\n")
        args += ["--platform", str(f), "--json", str(js)]
    elif case == "json_dir":
        args += ["--json", str(tmp_path)]
    elif case == "json_parent":
        args += ["--json", str(tmp_path / "no" / "w.json")]
    elif case == "outdir_file":
        (tmp_path / "file").write_text("x")
        args += ["--json", str(js), "-o", str(tmp_path / "file" / "sub")]
    elif case == "heights":
        args += ["--json", str(js), "-o", str(tmp_path / "o"), "--heights-mm", "400,abc"]
    before = sorted(tmp_path.rglob("*"))
    rc = main(args)
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("stewart-plan workspace: error:")
    assert "Traceback" not in err
    assert sorted(tmp_path.rglob("*")) == before          # nothing written

"""Force and power limits in the checks: margins and intervals against the dynamics,
leg setpoints checked in full with the base's motion, the CLI's [payload], plan.csv's
force and power columns."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from stewart_plan.cli import main
from stewart_plan.dynamics import Dynamics
from stewart_plan.feasibility import check_poses, check_setpoints
from stewart_plan.geometry import Platform
from stewart_plan.kinematics import Kinematics
from stewart_plan.payload import Payload

PAYLOAD = Payload(60.0, [0.01, 0.0, 0.08], [1.0, 1.2, 1.6, 0.0, 0.02, 0.0])
POSES = ("x_m", "y_m", "z_m", "rx_deg", "ry_deg", "rz_deg")


def _motion(platform, n=1201, h=0.005):
    """Analytic heave-roll of the top on a pitching, heaving base: (t, six arrays)."""
    t = np.arange(n) * h
    w1, w2 = 2 * math.pi / 2.6, 2 * math.pi / 3.4
    amp_u = np.array([0.0, 0.0, 0.01, 0.02, 0.0, 0.0])
    amp_b = np.array([0.0, 0.0, 0.01, 0.0, 0.03, 0.0])
    s1, c1 = np.sin(w1 * t)[:, None], np.cos(w1 * t)[:, None]
    s2, c2 = np.sin(w2 * t)[:, None], np.cos(w2 * t)[:, None]
    qU = platform.home_pose() + amp_u * s1
    qB = amp_b * s2
    return t, (qU, qB, amp_u * w1 * c1, amp_b * w2 * c2, -amp_u * w1 ** 2 * s1,
               -amp_b * w2 ** 2 * s2)


@pytest.fixture(scope="module")
def paper():
    return Platform.paper()


@pytest.fixture(scope="module")
def kin(paper):
    return Kinematics(paper)


def test_margins_are_the_limits_less_the_dynamics_extremes(paper, kin):
    t, s = _motion(paper)
    dyn = Dynamics(paper, PAYLOAD)
    rep = check_poses(kin, t, s[0], s[1], upper_rate=s[2], lower_rate=s[3], upper_acc=s[4],
                      lower_acc=s[5], dynamics=dyn)
    ld = dyn.loads(*s)
    m = rep.margins
    assert m["push_force"].margin == pytest.approx(paper.max_push_force - ld.force.max())
    assert m["pull_force"].margin == pytest.approx(paper.max_pull_force + ld.force.min())
    assert m["leg_power"].margin == pytest.approx(paper.max_leg_power
                                                  - np.abs(ld.power).max())
    assert m["total_power"].margin == pytest.approx(paper.max_total_power
                                                    - ld.total_power.max())
    assert m["total_power"].leg is None and m["push_force"].leg in range(1, 7)
    k = int(np.argmax(ld.force.max(axis=1)))
    assert m["push_force"].t_s == t[k]
    assert np.array_equal(rep.trajectory.force, ld.force)
    assert rep.to_dict()["dynamics"]["payload"]["mass_kg"] == 60.0


def test_force_violations_are_intervals_and_total_power_has_no_leg(paper, kin):
    t, s = _motion(paper)
    dyn = Dynamics(paper, PAYLOAD)
    ld = dyn.loads(*s)
    push = float(np.percentile(ld.force, 90))
    tot = float(np.percentile(ld.total_power, 80))
    p = paper.replace(max_push_force=push, max_total_power=tot)
    rep = check_poses(Kinematics(p), t, *s[:2], upper_rate=s[2], lower_rate=s[3],
                      upper_acc=s[4], lower_acc=s[5], dynamics=Dynamics(p, PAYLOAD))
    assert not rep.feasible
    got = {v.limit for v in rep.violations}
    assert {"push_force", "total_power"} <= got
    for v in rep.violations:
        if v.limit == "total_power":
            assert v.leg is None and v.worst > tot and v.unit == "W"
        if v.limit == "push_force":
            j = v.leg - 1
            inside = (t >= v.t_start_s) & (t <= v.t_end_s)
            assert np.all(ld.force[inside, j] > push * (1 - 1e-6))
            assert v.worst == pytest.approx(ld.force[inside, j].max())
    d = rep.to_dict()
    assert all(x["leg"] is None for x in d["violations"] if x["limit"] == "total_power")


def test_absent_limits_are_not_checked_and_say_so(paper, kin):
    t, s = _motion(paper, n=50)
    p = Platform.preset("none")
    rep = check_poses(Kinematics(p), t, *s[:2])
    for k, key in (("push_force", "max_push_force_N"), ("total_power", "max_total_power_W")):
        assert rep.margins[k].status == "not checked"
        assert key in rep.margins[k].reason
    assert rep.unchecked_limits == ()          # a limit the platform lacks is not missed
    assert rep.feasible and "dynamics" not in rep.to_dict()


def test_setpoints_with_the_base_are_checked_in_full(paper, kin):
    """Leg setpoints made from an analytic motion, with the base: the forward kinematics
    and the exact rate relations give back the forces of the poses."""
    t, s = _motion(paper)
    st = kin.inverse(*s)
    dyn = Dynamics(paper, PAYLOAD)
    rep = check_setpoints(paper, t, st.stroke, st.velocity, st.acceleration, lower=s[1],
                          lower_rate=s[3], lower_acc=s[5], dynamics=dyn)
    assert rep.unchecked_limits == ()
    want = dyn.leg_forces(*s)
    assert np.max(np.abs(rep.trajectory.force - want)) < 1e-6 * np.max(np.abs(want))
    assert np.allclose(rep.trajectory.psi, st.psi, atol=1e-9)
    assert np.allclose(rep.trajectory.conditioning, st.conditioning, atol=1e-9)
    # part of the samples: the pose quantities there, their times in the report
    idx = np.arange(100, 500)
    part = check_setpoints(paper, t, st.stroke, st.velocity, st.acceleration,
                           lower=s[1][idx], lower_rate=s[3][idx], lower_acc=s[5][idx],
                           pose_index=idx, dynamics=dyn)
    assert np.allclose(part.trajectory.force, want[idx], rtol=1e-6, atol=1e-6)
    assert t[idx[0]] <= part.margins["push_force"].t_s <= t[idx[-1]]
    # without the base: those limits need poses
    bare = check_setpoints(paper, t, st.stroke, st.velocity, st.acceleration)
    assert "push_force" in bare.unchecked_limits and "psi" in bare.unchecked_limits


def _write_setpoints(path, t, st, base=None):
    cols = [t[:, None], st.stroke * 1e3, st.velocity * 1e3, st.acceleration * 1e3]
    hdr = (["t_s"] + [f"D{i}_mm" for i in range(1, 7)] + [f"v{i}_mm_s" for i in range(1, 7)]
           + [f"a{i}_mm_s2" for i in range(1, 7)])
    if base is not None:
        cols.append(base)
        hdr += ["base_" + c for c in POSES]
    np.savetxt(path, np.hstack(cols), delimiter=",", header=",".join(hdr), comments="",
               fmt="%.15g")
    return path


def _file_pose(q):
    q = q.copy()
    q[:, 3:] = np.degrees(q[:, 3:])
    return q


def test_cli_checks_setpoints_with_base_columns_or_file_and_reads_the_payload(tmp_path,
                                                                             paper, kin):
    t, s = _motion(paper)
    st = kin.inverse(*s)
    plat = tmp_path / "p.toml"
    plat.write_text("[platform]\npreset = \"paper\"\n\n[payload]\nmass_kg = 60.0\n"
                    "com_m = [0.01, 0.0, 0.08]\ninertia_kg_m2 = [1.0, 1.2, 1.6, 0.0, 0.02, "
                    "0.0]\n")
    with_cols = _write_setpoints(tmp_path / "sp.csv", t, st, _file_pose(s[1]))
    js = tmp_path / "r.json"
    assert main(["check", str(with_cols), "--platform", str(plat), "--json", str(js)]) == 0
    d = json.loads(js.read_text())
    assert d["check"]["not_checked"] == ["tilt"] and d["check"]["all_limits_checked"]
    assert d["dynamics"]["payload"]["mass_kg"] == 60.0
    want = Dynamics(paper, PAYLOAD).loads(*s)
    # the base's rates by stencils of the sampled poses: close to the analytic ones
    assert d["margins"]["push_force"]["margin"] == pytest.approx(
        paper.max_push_force - want.force.max(), rel=1e-5)
    bare = _write_setpoints(tmp_path / "bare.csv", t, st)
    base = tmp_path / "base.csv"
    np.savetxt(base, np.hstack([t[::2, None], _file_pose(s[1])[::2]]), delimiter=",",
               header="t_s," + ",".join(POSES), comments="", fmt="%.15g")
    js2 = tmp_path / "r2.json"
    assert main(["check", str(bare), "--base", str(base), "--platform", str(plat),
                 "--json", str(js2)]) == 0
    d2 = json.loads(js2.read_text())
    assert d2["margins"]["push_force"]["margin"] == pytest.approx(
        d["margins"]["push_force"]["margin"], rel=1e-4)
    assert d2["check"]["pose_samples"] == d2["check"]["samples"] == t.size
    # a base file that covers a part of the setpoints: the poses there, and the report
    # says at how many samples; a base file given twice is bad input
    np.savetxt(base, np.hstack([t[:100, None], _file_pose(s[1])[:100]]), delimiter=",",
               header="t_s," + ",".join(POSES), comments="", fmt="%.15g")
    assert main(["check", str(bare), "--base", str(base), "--json", str(js2)]) == 0
    assert json.loads(js2.read_text())["check"]["pose_samples"] == 100
    assert main(["check", str(with_cols), "--base", str(base)]) == 2


def test_cli_refuses_a_bad_payload_naming_the_key(tmp_path, capsys):
    t = np.arange(5) * 0.01
    mot = tmp_path / "m.csv"
    z = Platform.paper().home_height()
    np.savetxt(mot, np.column_stack([t, np.zeros(5), np.zeros(5), np.full(5, z),
                                     np.zeros((5, 3))]), delimiter=",",
               header="t_s," + ",".join(POSES), comments="")
    plat = tmp_path / "p.toml"
    plat.write_text("[platform]\npreset = \"paper\"\n\n[payload]\nmass_kg = 5.0\n"
                    "inertia_kg_m2 = [1.0, 1.0, 5.0, 0.0, 0.0, 0.0]\n")
    assert main(["check", str(mot), "--platform", str(plat)]) == 2
    err = capsys.readouterr().err
    assert "p.toml" in err and "inertia_kg_m2" in err and "triangle" in err


def test_plan_csv_holds_the_forces_and_powers_of_the_plan(tmp_path):
    from stewart_plan.pipeline import plan_problem, write_plan
    from stewart_plan.problem import default_problem
    pr = default_problem().with_duration(1.0)
    res = plan_problem(pr, with_baseline=False)
    files = write_plan(res, tmp_path)
    text = files["plan.csv"].read_text().splitlines()
    header = text[0].split(",")
    data = np.loadtxt(files["plan.csv"], delimiter=",", skiprows=1)
    F = data[:, [header.index(f"F{i}_N") for i in range(1, 7)]]
    P = data[:, [header.index(f"P{i}_W") for i in range(1, 7)]]
    p = res.plan
    want = Dynamics(pr.platform, pr.payload, pr.gravity).loads(
        p.upper, p.base, p.upper_rate, p.base_rate, p.upper_acc, p.base_acc)
    assert np.allclose(F, want.force, rtol=1e-10, atol=1e-8)
    assert np.allclose(P, want.power, rtol=1e-10, atol=1e-8)
    assert pr.payload.mass_kg > 0 and np.all(F > 0)     # the default run's payload
    # check and smooth read it back (the forces and powers are derived columns)
    assert main(["check", str(files["plan.csv"])]) == 0
    assert main(["smooth", str(files["plan.csv"]), "-o", str(tmp_path / "sm")]) == 0

"""``stewart-plan check`` in-process: exit codes, outputs, and every kind of bad input."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from stewart_plan.cli import main
from stewart_plan.feasibility import LIMITS
from stewart_plan.geometry import Platform

POSE_HDR = "t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg"


def write_rows(path, header, rows):
    path.write_text(header + "\n" + "\n".join(",".join("%.12g" % x for x in r) for r in rows) + "\n")
    return path


def heave_csv(path, amplitude_m, period_s=4.0, h=0.02, base=False):
    z0 = Platform.paper().home_height()
    t = np.arange(0, period_s + h / 2, h)
    z = z0 + amplitude_m * np.sin(2 * math.pi * t / period_s)
    rows = np.zeros((t.size, 7))
    rows[:, 0], rows[:, 3] = t, z
    header = POSE_HDR
    if base:
        b = np.zeros((t.size, 6))
        b[:, 2] = 0.004 * np.sin(2 * math.pi * t / period_s)
        rows[:, 3] += b[:, 2]
        rows = np.hstack([rows, b])
        header += ",base_x_m,base_y_m,base_z_m,base_rx_deg,base_ry_deg,base_rz_deg"
    return write_rows(path, header, rows)


@pytest.fixture
def feasible_csv(tmp_path):
    return heave_csv(tmp_path / "ok.csv", 0.01, base=True)


@pytest.fixture
def violating_csv(tmp_path):
    return heave_csv(tmp_path / "bad.csv", 0.09)


def test_feasible_motion_exit_0_with_json_and_plots(tmp_path, feasible_csv, capsys):
    out = tmp_path / "out"
    js = tmp_path / "report.json"
    rc = main(["check", str(feasible_csv), "--json", str(js), "-o", str(out)])
    text = capsys.readouterr().out
    assert rc == 0
    assert "FEASIBLE" in text and "NOT FEASIBLE" not in text
    d = json.loads(js.read_text())
    assert d["feasible"] is True and d["violations"] == []
    assert set(d["margins"]) == set(LIMITS)
    assert all(m["margin"] > 0 for m in d["margins"].values() if m["status"] == "ok")
    assert d["check"]["input"] == "poses"
    pngs = sorted(p.name for p in out.iterdir() if p.name != "manifest.json")
    assert "leg_strokes.png" in pngs and "joint_angles.png" in pngs
    assert all(n.endswith(".png") and not n.startswith(".") for n in pngs)


def test_violating_motion_exit_1(tmp_path, violating_csv, capsys):
    js = tmp_path / "r.json"
    rc = main(["check", str(violating_csv), "--json", str(js)])
    text = capsys.readouterr().out
    assert rc == 1
    d = json.loads(js.read_text())
    assert d["feasible"] is False
    limits = {v["limit"] for v in d["violations"]}
    assert {"stroke_min", "stroke_max", "speed"} <= limits
    for k in limits:
        row = next(l for l in text.splitlines() if l.startswith(k + " "))
        assert "VIOLATED" in row


def test_joint_model_and_platform_options(tmp_path, feasible_csv, capsys):
    js = tmp_path / "r.json"
    assert main(["check", str(feasible_csv), "--joint-model", "hardware", "--json", str(js)]) == 0
    d = json.loads(js.read_text())
    assert d["limits"]["joint_model"] == "hardware"
    assert d["margins"]["tilt"]["status"] == "ok"
    # a platform file with a slower actuator makes the same motion violate the speed limit
    pf = tmp_path / "slow.toml"
    pf.write_text("[platform]\npreset = \"paper\"\nmax_speed_mm_s = 5.0\n")
    rc = main(["check", str(feasible_csv), "--platform", str(pf), "--json", str(js)])
    d = json.loads(js.read_text())
    assert rc == 1 and d["limits"]["max_speed_mm_s"] == 5.0
    assert {v["limit"] for v in d["violations"]} == {"speed"}
    capsys.readouterr()


def test_setpoints_csv_is_detected(tmp_path, capsys):
    h = 0.01
    t = np.arange(0, 2 + h / 2, h)
    D = 75 + 40 * np.sin(math.pi * t)                  # mm; peak speed 125.7 mm/s > 100
    v = 40 * math.pi * np.cos(math.pi * t)
    cols = ["t_s"] + [f"D{i}_mm" for i in range(1, 7)] + [f"v{i}_mm_s" for i in range(1, 7)]
    f = write_rows(tmp_path / "setpoints.csv", ",".join(cols),
                   np.hstack([t[:, None], np.tile(D[:, None], 6), np.tile(v[:, None], 6)]))
    js = tmp_path / "r.json"
    rc = main(["check", str(f), "--json", str(js), "-o", str(tmp_path / "p")])
    text = capsys.readouterr().out
    d = json.loads(js.read_text())
    assert rc == 1 and d["check"]["input"] == "setpoints"
    assert {v["limit"] for v in d["violations"]} == {"speed"}
    assert set(d["check"]["not_checked"]) == {"psi", "gamma", "tilt", "singularity",
                                              "push_force", "pull_force", "leg_power",
                                              "total_power"}
    assert "not checked" in text
    assert not (tmp_path / "p" / "joint_angles.png").exists()
    assert (tmp_path / "p" / "leg_speeds.png").exists()


def test_setpoints_with_a_tool_point_problem_file(tmp_path, capsys):
    """A problem file's [reference] tool_point_m is a default for pose CSVs: leg
    setpoints checked with that file (for its platform and payload) are checked as
    without it; --tool-point-m given with setpoints is bad input, naming it."""
    h = 0.01
    t = np.arange(0, 1 + h / 2, h)
    D = 75 + 10 * np.sin(math.pi * t)
    cols = ["t_s"] + [f"D{i}_mm" for i in range(1, 7)]
    f = write_rows(tmp_path / "setpoints.csv", ",".join(cols),
                   np.hstack([t[:, None], np.tile(D[:, None], 6)]))
    prob = tmp_path / "p.toml"
    prob.write_text("[reference]\nkind = 'hold'\ntool_point_m = [0.0, 0.0, 0.4]\n"
                    "[base]\nkind = 'sines'\nduration_s = 1\n[[base.sines]]\ndof = 'z'\n"
                    "amplitude_mm = 5\nperiod_s = 1\n")
    js = tmp_path / "r.json"
    assert main(["check", str(f), "--platform", str(prob), "--json", str(js)]) == 0
    d = json.loads(js.read_text())
    assert d["check"]["input"] == "setpoints" and "tool_point_m" not in d
    capsys.readouterr()
    assert main(["check", str(f), "--platform", str(prob), "--tool-point-m", "0,0,0.4"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--tool-point-m" in err and "needs poses" in err


def test_plan_csv_with_leg_columns_is_checked_as_poses(tmp_path, capsys):
    p = Platform.paper()
    z0 = p.home_height()
    t = np.linspace(0, 1, 11)
    pose = np.zeros((11, 6))
    pose[:, 2] = z0
    D = np.full((11, 6), 75.0)
    hdr = (POSE_HDR + ",base_x_m,base_y_m,base_z_m,base_rx_deg,base_ry_deg,base_rz_deg,"
           + ",".join(f"D{i}_mm" for i in range(1, 7)))
    f = write_rows(tmp_path / "plan.csv", hdr,
                   np.hstack([t[:, None], pose, np.zeros((11, 6)), D]))
    js = tmp_path / "r.json"
    assert main(["check", str(f), "--json", str(js)]) == 0
    d = json.loads(js.read_text())
    assert d["check"]["input"] == "poses"
    assert d["check"]["ignored_columns"] == [f"D{i}_mm" for i in range(1, 7)]
    assert d["margins"]["stroke_max"]["margin"] == pytest.approx(75.0, abs=1e-6)
    capsys.readouterr()


def test_a_plan_checked_with_its_problem_file_has_the_plans_margins(tmp_path, capsys):
    """check plan.csv --platform PROBLEM.toml: the problem's platform and payload, so every
    margin (the forces' too) is the plan's own; without it the payload is missing."""
    f = tmp_path / "p.toml"
    f.write_text("[platform]\nmax_speed_mm_s = 150\n[payload]\nmass_kg = 60\n"
                 "[base]\nkind = 'sines'\nduration_s = 2\n[[base.sines]]\ndof = 'z'\n"
                 "amplitude_mm = 20\nperiod_s = 2\n")
    assert main(["plan", str(f), "-o", str(tmp_path / "o"), "--quiet"]) == 0
    plan = json.loads((tmp_path / "o" / "report.json").read_text())
    js = tmp_path / "c.json"
    assert main(["check", str(tmp_path / "o" / "plan.csv"), "--platform", str(f),
                 "--json", str(js)]) == 0
    chk = json.loads(js.read_text())
    assert plan["margins"].keys() == chk["margins"].keys()
    checked = [k for k, m in plan["margins"].items() if m["margin"] is not None]
    assert {"stroke_max", "speed", "push_force", "leg_power"} <= set(checked)
    for k, m in plan["margins"].items():
        if m["margin"] is None:               # not checked (tilt under the paper model)
            assert chk["margins"][k]["margin"] is None, k
            continue
        assert chk["margins"][k]["margin"] == pytest.approx(m["margin"], rel=1e-6, abs=1e-6), k
    assert main(["check", str(tmp_path / "o" / "plan.csv"), "--json", str(js)]) == 0
    bare = json.loads(js.read_text())        # the paper's platform, no payload
    assert bare["margins"]["push_force"]["margin"] > plan["margins"]["push_force"]["margin"] + 50
    capsys.readouterr()


def test_a_plan_checked_against_another_platform_is_refused(tmp_path, capsys):
    """A plan.csv's strokes are those of its poses on its own platform: a file whose
    strokes are not (another platform's plan, checked without its problem file) would
    be judged on strokes it never had, so it is bad input naming the line and leg."""
    p = Platform.paper()
    t = np.linspace(0, 1, 11)
    pose = np.zeros((11, 6))
    pose[:, 2] = p.home_height()
    D = np.full((11, 6), 75.0)
    D[7, 4] += 0.5                          # leg 5 at t = 0.7 s, the file's line 9
    hdr = (POSE_HDR + ",base_x_m,base_y_m,base_z_m,base_rx_deg,base_ry_deg,base_rz_deg,"
           + ",".join(f"D{i}_mm" for i in range(1, 7)))
    f = write_rows(tmp_path / "plan.csv", hdr,
                   np.hstack([t[:, None], pose, np.zeros((11, 6)), D]))
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert f"{f}:9:" in err and "leg 5" in err and "75.500 mm in the file" in err
    assert "--platform" in err


@pytest.mark.parametrize("unit,scale,rc", [("m", 1e-3, 0), ("mm", 1.0, 0), ("m", 1.0, 2)])
def test_a_plans_strokes_are_compared_in_their_columns_unit(tmp_path, capsys, unit, scale,
                                                            rc):
    """D columns in m are strokes in m: the same plan in mm or m is accepted, and mm
    figures under an _m name (a stroke of 75 m) are refused."""
    p = Platform.paper()
    t = np.linspace(0, 1, 11)
    pose = np.zeros((11, 6))
    pose[:, 2] = p.home_height()
    hdr = POSE_HDR + "," + ",".join(f"D{i}_{unit}" for i in range(1, 7))
    f = write_rows(tmp_path / "plan.csv", hdr,
                   np.hstack([t[:, None], pose, np.full((11, 6), 75.0 * scale)]))
    assert main(["check", str(f)]) == rc
    err = capsys.readouterr().err
    assert ("75000.000 mm in the file" in err) == (rc == 2)


def test_run_setpoints_checked_on_the_plans_base_motion(tmp_path, capsys):
    """check setpoints.csv --base plan.csv: the plan's base motion (its base_ columns and
    exact rates) gives the poses over the plan's horizon, and there the joint angles and
    the forces are those of run's own check of the same setpoints; homing and parking,
    outside the horizon, keep their leg checks."""
    f = tmp_path / "p.toml"
    f.write_text("[platform]\nmax_speed_mm_s = 150\n[payload]\nmass_kg = 60\n"
                 "[base]\nkind = 'sines'\nduration_s = 2\n[[base.sines]]\ndof = 'z'\n"
                 "amplitude_mm = 20\nperiod_s = 2\n[[base.sines]]\ndof = 'rx'\n"
                 "amplitude_deg = 2\nperiod_s = 3\n")
    out = tmp_path / "o"
    assert main(["run", str(f), "-o", str(out), "--quiet", "--no-figures"]) == 0
    run = json.loads((out / "report.json").read_text())["setpoints"]
    js = tmp_path / "c.json"
    assert main(["check", str(out / "setpoints.csv"), "--base", str(out / "plan.csv"),
                 "--platform", str(f), "--json", str(js)]) == 0
    chk = json.loads(js.read_text())
    for k in ("psi", "gamma", "singularity", "push_force", "pull_force", "leg_power"):
        assert chk["margins"][k]["margin"] is not None, k
        # run checks its setpoints unrounded, the file holds them to 1e-6 mm
        assert chk["margins"][k]["margin"] == pytest.approx(
            run["margins"][k]["margin"], rel=1e-4, abs=1e-3), k
    text = capsys.readouterr().out
    assert "where the base's motion is given" in text
    # the pose limits at the setpoints within the plan's horizon, the homing before and
    # the parking after it by their leg checks alone
    ts = np.loadtxt(out / "setpoints.csv", delimiter=",", skiprows=1, usecols=0)
    assert ts[0] < 0 < 2 < ts[-1]
    assert chk["check"]["samples"] == ts.size
    assert chk["check"]["pose_samples"] == np.count_nonzero((ts >= -1e-9) & (ts <= 2 + 1e-9))
    # a base file the setpoints never meet is bad input
    late = write_rows(tmp_path / "late.csv", POSE_HDR,
                      [[100.0 + i, 0, 0, 0, 0, 0, 0] for i in range(5)])
    assert main(["check", str(out / "setpoints.csv"), "--base", str(late)]) == 2
    assert "no setpoint within it" in capsys.readouterr().err
    # setpoints that are not the plan's (shifted 50 ms, the base's motion no longer
    # theirs) are bad input naming the plan's line, not judged on that plan's base
    rows = (out / "setpoints.csv").read_text().splitlines()
    hdr, body = rows[0], np.loadtxt(out / "setpoints.csv", delimiter=",", skiprows=1)
    body[:, 0] += 0.05
    shifted = write_rows(tmp_path / "shifted.csv", hdr, body)
    assert main(["check", str(shifted), "--base", str(out / "plan.csv"),
                 "--platform", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert "plan.csv:" in err and "the setpoints are not this plan's" in err
    assert err.count("\n") == 0


def test_setpoints_on_a_plan_of_another_platform_are_refused(tmp_path, capsys):
    """check setpoints.csv --base plan.csv on another platform than the plan's: the
    setpoints' forward kinematics would give poses the plan never had, so, as for the
    plan.csv itself, the plan's strokes must be its poses' there (exit 2 naming the
    plan's line and leg)."""
    p = Platform.paper()
    t = np.linspace(0, 1, 11)
    pose = np.zeros((11, 6))
    pose[:, 2] = p.home_height()
    D = np.full((11, 6), 75.0)
    hdr = (POSE_HDR + ",base_x_m,base_y_m,base_z_m,base_rx_deg,base_ry_deg,base_rz_deg,"
           + ",".join(f"D{i}_mm" for i in range(1, 7)))
    plan = write_rows(tmp_path / "plan.csv", hdr,
                      np.hstack([t[:, None], pose, np.zeros((11, 6)), D]))
    ts = np.linspace(0, 1, 101)
    sp = write_rows(tmp_path / "setpoints.csv",
                    "t_s," + ",".join(f"D{i}_mm" for i in range(1, 7)),
                    np.hstack([ts[:, None], np.full((101, 6), 75.0)]))
    js = tmp_path / "c.json"
    assert main(["check", str(sp), "--base", str(plan), "--json", str(js)]) == 0
    assert json.loads(js.read_text())["check"]["pose_samples"] == 101
    other = tmp_path / "other.toml"
    other.write_text("[platform]\nmin_length_mm = 440\n")
    capsys.readouterr()
    assert main(["check", str(sp), "--base", str(plan), "--platform", str(other)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert f"{plan}:2:" in err and "75.000 mm in the file" in err and "--platform" in err


# --------------------------------------------------------------------------- bad input

GOOD_ROWS = ["0,0,0,0.49,0,0,0", "0.1,0,0,0.49,0,0,0", "0.2,0,0,0.49,0,0,0"]


def _csv(text):
    return lambda d: (d / "m.csv", text)


CSV_CASES = {
    # name: (file text, text the message must contain: the file's line or key)
    "header_is_numbers": ("0,1,2,3,4,5,6\n" + "\n".join(GOOD_ROWS), "m.csv:1"),
    "missing_column": ("t_s,x_m,y_m,z_m,rx_deg,ry_deg\n0,0,0,0.49,0,0\n1,0,0,0.49,0,0\n",
                       "rz_"),
    "unknown_unit": (POSE_HDR.replace("z_m", "z_in") + "\n" + "\n".join(GOOD_ROWS), "z_in"),
    "non_numeric": (POSE_HDR + "\n" + GOOD_ROWS[0] + "\n0.1,0,0,abc,0,0,0\n", "m.csv:3"),
    "nan": (POSE_HDR + "\n" + GOOD_ROWS[0] + "\n0.1,0,0,nan,0,0,0\n", "m.csv:3"),
    "inf": (POSE_HDR + "\n" + GOOD_ROWS[0] + "\n0.1,0,0,0.49,inf,0,0\n", "m.csv:3"),
    "non_increasing_t": (POSE_HDR + "\n" + GOOD_ROWS[1] + "\n" + GOOD_ROWS[0] + "\n", "m.csv:3"),
    "row_length": (POSE_HDR + "\n" + GOOD_ROWS[0] + "\n0.1,0,0,0.49,0,0\n", "m.csv:3"),
    "empty_file": ("", "m.csv"),
    "header_only": (POSE_HDR + "\n", "m.csv"),
    "no_known_columns": ("t_s,foo,bar\n0,1,2\n1,1,2\n", "m.csv"),
    "setpoints_missing_leg": ("t_s," + ",".join(f"D{i}_mm" for i in range(1, 6)) + "\n"
                              "0,1,1,1,1,1\n1,1,1,1,1,1\n", "D6_mm"),
    "setpoints_partial_speed": ("t_s," + ",".join(f"D{i}_mm" for i in range(1, 7))
                                + ",v1_mm_s\n0,1,1,1,1,1,1,0\n1,1,1,1,1,1,1,0\n", "v2_mm_s"),
    "setpoints_bad_unit": ("t_s," + ",".join(f"D{i}_mm" for i in range(1, 7))
                           .replace("D3_mm", "D3_mm_s") + "\n0,1,1,1,1,1,1\n1,1,1,1,1,1,1\n",
                           "D3_mm_s"),
}

TOML_CASES = {
    "malformed_toml": ("[platform\nstroke_mm = 150\n", "p.toml:1"),
    "coincident_anchors": ("[platform]\nanchors_upper_deg = [15, 15, 135, 225, 255, 345]\n",
                           "anchors_upper_deg"),
    "negative_stroke": ("[platform]\nstroke_mm = -10\n", "stroke_mm"),
    "unknown_key": ("[platform]\nstrok_mm = 100\n", "strok_mm"),
}


def _assert_bad_input(rc, err, must_contain, outputs):
    assert rc == 2
    assert "Traceback" not in err
    lines = [l for l in err.splitlines() if l.strip()]
    assert len(lines) == 1, err
    assert must_contain in lines[0], lines[0]
    for p in outputs:
        assert not p.exists(), f"partial output {p}"


@pytest.mark.parametrize("case", sorted(CSV_CASES))
def test_bad_motion_csv_exits_2_without_output(tmp_path, capsys, case):
    text, must = CSV_CASES[case]
    f = tmp_path / "m.csv"
    f.write_text(text)
    js, out = tmp_path / "r.json", tmp_path / "plots"
    rc = main(["check", str(f), "--json", str(js), "-o", str(out)])
    cap = capsys.readouterr()
    _assert_bad_input(rc, cap.err, must, [js, out])
    assert "m.csv" in cap.err
    assert cap.out == ""


@pytest.mark.parametrize("case", sorted(TOML_CASES))
def test_bad_platform_exits_2_without_output(tmp_path, capsys, feasible_csv, case):
    text, must = TOML_CASES[case]
    pf = tmp_path / "p.toml"
    pf.write_text(text)
    js, out = tmp_path / "r.json", tmp_path / "plots"
    rc = main(["check", str(feasible_csv), "--platform", str(pf), "--json", str(js),
               "-o", str(out)])
    cap = capsys.readouterr()
    _assert_bad_input(rc, cap.err, must, [js, out])
    assert "p.toml" in cap.err


def test_missing_file_and_bad_destinations(tmp_path, capsys, feasible_csv):
    out = tmp_path / "plots"
    rc = main(["check", str(tmp_path / "nope.csv"), "-o", str(out)])
    _assert_bad_input(rc, capsys.readouterr().err, "nope.csv", [out])
    # JSON into a folder that does not exist: refused before the plots are written
    rc = main(["check", str(feasible_csv), "--json", str(tmp_path / "no" / "r.json"),
               "-o", str(out)])
    _assert_bad_input(rc, capsys.readouterr().err, "r.json", [out])
    # -o naming an existing file
    f = tmp_path / "afile"
    f.write_text("x")
    js = tmp_path / "r.json"
    rc = main(["check", str(feasible_csv), "--json", str(js), "-o", str(f)])
    _assert_bad_input(rc, capsys.readouterr().err, "afile", [js])
    # unknown joint model: argparse, one line, exit 2
    with pytest.raises(SystemExit) as ei:
        main(["check", str(feasible_csv), "--joint-model", "rigid"])
    assert ei.value.code == 2
    assert "Traceback" not in capsys.readouterr().err

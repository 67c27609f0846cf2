"""Outputs never mislead: stale files removed on failure, strict JSON, BOM CSVs, early
folder checks, platform validation at home, stable fingerprints."""
import json
import math
import os

import numpy as np
import pytest

from stewart_plan import Platform, StewartInputError
from stewart_plan.errors import OutputError
from stewart_plan.cli import main
from stewart_plan.files import check_output_dir, read_numeric_csv, write_json_atomic
from helpers import z_sine_problem

PROBLEM = z_sine_problem(formats=None)


def test_failed_plan_keeps_the_previous_complete_output(tmp_path, capsys):
    good = tmp_path / "good.toml"
    good.write_text(PROBLEM)
    out = tmp_path / "out"
    assert main(["plan", str(good), "-o", str(out), "--quiet"]) == 0
    assert (out / "plan.csv").exists() and (out / "report.json").exists()
    bad = tmp_path / "bad.toml"
    bad.write_text(PROBLEM.replace("amplitude_mm = 10", "amplitude_mm = nan"))
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert main(["plan", str(bad), "-o", str(out), "--quiet"]) == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_refused_smooth_removes_old_setpoints(tmp_path, capsys):
    p = tmp_path / "p.toml"
    p.write_text(PROBLEM)
    assert main(["plan", str(p), "-o", str(tmp_path / "plan"), "--quiet"]) == 0
    sp = tmp_path / "sp"
    assert main(["smooth", str(tmp_path / "plan" / "plan.csv"), "-o", str(sp)]) == 0
    assert (sp / "setpoints.csv").exists()
    # the same plan on a platform with a 1 mm/s actuator: ruckig cannot follow it, a
    # limit finding (exit 1) whose report replaces the old run; the old setpoints are
    # gone, never left beside a report that refuses them
    slow = tmp_path / "slow.toml"
    slow.write_text("[platform]\nmax_speed_mm_s = 1\nmax_accel_mm_s2 = 10\n")
    rc = main(["smooth", str(tmp_path / "plan" / "plan.csv"), "--platform", str(slow),
               "-o", str(sp)])
    assert rc == 1
    assert sorted(p.name for p in sp.iterdir()) == ["manifest.json", "report.json"]
    report = json.loads((sp / "report.json").read_text())
    assert report["feasible"] is False and report["export"]["written"] is False


def test_json_is_strict(tmp_path):
    f = tmp_path / "x.json"
    write_json_atomic(f, {"a": float("nan"), "b": [float("inf"), 1.0], "c": np.float64(-np.inf)})
    text = f.read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"a": "nan", "b": ["inf", 1.0], "c": "-inf"}


def test_overflowing_pose_is_refused(kin):
    """A pose whose lengths would overflow (inf lengths, NaN conditioning) is bad input,
    not a silently infeasible motion."""
    from stewart_plan.feasibility import check_poses
    t = np.arange(10) * 0.01
    upper = np.tile(kin.platform.home_pose(), (10, 1))
    upper[5, 2] = 1e300
    with pytest.raises(StewartInputError, match="row 5.*out of range"):
        check_poses(kin, t, upper)


def test_csv_with_excel_bom(tmp_path):
    f = tmp_path / "bom.csv"
    f.write_bytes("\ufefft_s,x_m\n0,1\n1,2\n".encode("utf-8"))
    tab = read_numeric_csv(f)
    assert tab.columns == ("t_s", "x_m")


def test_output_folder_that_cannot_be_created(tmp_path):
    # the output cannot be written there (exit 1), like a write that fails later
    with pytest.raises(OutputError, match="^/proc/stewart_plan_cannot_be_here: cannot write "
                                          "the output .cannot create output folder"):
        check_output_dir("/proc/stewart_plan_cannot_be_here")
    ok = tmp_path / "a" / "b"
    check_output_dir(ok)
    assert not (tmp_path / "a").exists()      # the probe leaves nothing behind


def test_home_pose_outside_joint_limits_is_refused():
    with pytest.raises(StewartInputError, match="joint"):
        Platform.paper(joint_limit=math.radians(3))


def test_fingerprint_survives_a_toml_round_trip(tmp_path):
    p = Platform.paper(max_speed=0.12)
    f = tmp_path / "p.toml"
    p.to_toml(f)
    q = Platform.from_toml(f)
    assert q.fingerprint() == p.fingerprint()
    assert q.geometry_fingerprint() == p.geometry_fingerprint()

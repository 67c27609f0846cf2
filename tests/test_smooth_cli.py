"""`stewart-plan smooth`: plan.csv -> checked setpoints; refuses plans of another platform."""
import numpy as np
import pytest

from stewart_plan import Kinematics, Platform
from stewart_plan.cli import main
from stewart_plan.feasibility import check_setpoints, load_setpoints_csv

PROBLEM = """
[base]
kind = "sines"
duration_s = 3.0
ramp_s = 1.0
[[base.sines]]
dof = "z"
amplitude_mm = 20
period_s = 3.0
"""


@pytest.fixture(scope="module")
def plan_csv(tmp_path_factory):
    d = tmp_path_factory.mktemp("plan")
    (d / "p.toml").write_text(PROBLEM)
    assert main(["plan", str(d / "p.toml"), "-o", str(d / "out"), "--quiet"]) == 0
    return d / "out" / "plan.csv"


def test_smooth_exports_checked_setpoints(plan_csv, tmp_path, capsys):
    rc = main(["smooth", str(plan_csv), "-o", str(tmp_path / "sp")])
    assert rc == 0
    t, D, v, a = load_setpoints_csv(tmp_path / "sp" / "setpoints.csv")
    assert check_setpoints(Platform.paper(), t, D, v, a).feasible
    # compensation starts at t = 0 and the plan's strokes are met there
    plan = np.genfromtxt(plan_csv, delimiter=",", names=True)
    k = int(np.argmin(np.abs(t - 0.0)))
    assert abs(t[k]) < 1e-9
    assert np.allclose(D[k] * 1e3, [plan[f"D{i}_mm"][0] for i in range(1, 7)], atol=1e-6)


def test_smooth_plan_file_api_is_the_cli_result(plan_csv, tmp_path, capsys):
    """The API's result names what the CLI prints and writes: the files, the check and
    the exit code."""
    from stewart_plan.plan_file import smooth_plan_file
    res = smooth_plan_file(plan_csv, Platform.paper(), tmp_path / "api", formats=("csv",))
    assert res.exported and res.unreachable is None and res.exit_code == 0
    assert res.check.feasible and res.setpoints.summary.on_time
    assert res.files.setpoints_csv == tmp_path / "api" / "setpoints.csv"
    assert res.files.report_json.is_file() and res.files.setpoints_json is None
    assert sorted(res.files) == sorted(p.name for p in (tmp_path / "api").iterdir())
    t, D, v, a = load_setpoints_csv(res.files.setpoints_csv)
    np.testing.assert_allclose(t, res.setpoints.t, rtol=0, atol=1e-9)
    rc = main(["smooth", str(plan_csv), "-o", str(tmp_path / "cli"), "--formats", "csv"])
    out = capsys.readouterr().out
    assert rc == res.exit_code
    assert f"{'setpoints.csv':<16} {tmp_path / 'cli' / 'setpoints.csv'}" in out


def test_smooth_refuses_plan_of_another_platform(plan_csv, tmp_path, capsys):
    other = tmp_path / "other.toml"
    other.write_text("[platform]\nradius_mm = 180\n")
    rc = main(["smooth", str(plan_csv), "--platform", str(other), "-o", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert rc == 2
    assert "another platform" in err and "plan.csv:" in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x").exists()


def test_smooth_rate_not_fitting_knot_period(plan_csv, tmp_path, capsys):
    rc = main(["smooth", str(plan_csv), "--rate-hz", "333", "-o", str(tmp_path / "y")])
    assert rc == 2
    assert "rate" in capsys.readouterr().err
    assert not (tmp_path / "y").exists()


def test_smooth_missing_stroke_columns(plan_csv, tmp_path, capsys):
    lines = plan_csv.read_text().splitlines()
    cut = [",".join(r.split(",")[:13]) for r in lines]
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(cut) + "\n")
    rc = main(["smooth", str(bad), "-o", str(tmp_path / "z")])
    err = capsys.readouterr().err
    assert rc == 2 and "D1_mm" in err and "bad.csv:1" in err

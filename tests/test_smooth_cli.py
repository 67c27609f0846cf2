"""`stewart-plan smooth`: plan.csv -> checked setpoints; refuses plans of another platform."""
import numpy as np
import pytest

from stewart_plan import Platform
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


def test_smooth_checks_forces_and_joint_angles_at_the_controller_rate_as_run_does(tmp_path):
    """A push limit below the static load of the payload: `run` reports the setpoints'
    push-force violation, and `smooth` of its plan.csv (with the same platform and
    payload) reports it too, from the forward kinematics of its own setpoints on the
    plan's base; its joint angles and forces are checked, and agree with run's."""
    import json
    platform = ("[platform]\npreset = \"paper\"\nmax_push_force_N = 45.0\n"
                "[payload]\nmass_kg = 30.0\n")
    (tmp_path / "platform.toml").write_text(platform)
    (tmp_path / "p.toml").write_text(platform + PROBLEM.replace("3.0", "2.0")
                                     + "[planner]\ndt_s = 0.01\n")
    assert main(["run", str(tmp_path / "p.toml"), "-o", str(tmp_path / "run"), "--quiet",
                 "--no-figures"]) == 1
    run = json.loads((tmp_path / "run" / "report.json").read_text())["setpoints"]
    assert "push_force" in {v["limit"] for v in run["violations"]}
    rc = main(["smooth", str(tmp_path / "run" / "plan.csv"), "--platform",
               str(tmp_path / "platform.toml"), "-o", str(tmp_path / "sm")])
    assert rc == 1
    sm = json.loads((tmp_path / "sm" / "report.json").read_text())
    assert "push_force" in {v["limit"] for v in sm["violations"]}
    assert not sm["export"]["written"] and not (tmp_path / "sm" / "setpoints.csv").exists()
    for limit in ("push_force", "psi", "gamma"):
        a, b = sm["margins"][limit], run["margins"][limit]
        assert a["status"] == b["status"] and a["status"] != "not_checked", limit
        # smooth's knots are the plan file's (its exact rates, to 12 digits) and its base
        # between the knots is their quintic Hermite; ruckig's profile near a few knots
        # of this plan turns on differences of 1e-13 in the knot states (4 mm/s^2 of
        # acceleration over some ms), so the margins agree closely, not to the digit
        assert a["margin"] == pytest.approx(b["margin"], rel=1e-2, abs=1e-3), limit
    # the paper's platform without a payload: its own 1000 N limit, the lighter load's
    # forces, the same joint angles
    assert main(["smooth", str(tmp_path / "run" / "plan.csv"), "-o",
                 str(tmp_path / "bare")]) == 0
    bare = json.loads((tmp_path / "bare" / "report.json").read_text())["margins"]
    assert bare["push_force"]["bound"] == 1000.0 and bare["push_force"]["status"] == "ok"
    assert bare["psi"]["margin"] == pytest.approx(sm["margins"]["psi"]["margin"], rel=1e-12)


def test_the_base_between_knots_is_the_quintic_hermite_of_the_knots():
    """The base smooth checks between a plan's knots (the knots' Trajectory sampled)
    reproduces a quintic motion exactly, with its rate and acceleration (the polynomial
    and its derivatives, computed here)."""
    from numpy.polynomial import polynomial as P
    from stewart_plan.motion import Trajectory
    rng = np.random.default_rng(3)
    c = rng.normal(size=(6, 6)) * 1e-2                 # (degree + 1, DOF)
    t = np.linspace(0.0, 1.0, 11)

    def motion(x, d):
        return np.column_stack([P.polyval(x, P.polyder(c[:, j], d)) for j in range(6)])
    at = Trajectory(t, motion(t, 0), motion(t, 1), motion(t, 2)).sample
    ts = np.sort(rng.uniform(0.0, 1.0, 50))
    tr = at(ts)
    for d, got in enumerate((tr.pose, tr.rate, tr.acc)):
        np.testing.assert_allclose(got, motion(ts, d), rtol=0, atol=1e-12)


@pytest.mark.parametrize("opts,option", [
    (["--rate-hz", "333"], "--rate-hz: controller rate 333 Hz does not fit"),
    (["--export-rate-hz", "300"], "--export-rate-hz: 300 Hz does not divide"),
    (["--rate-hz", "-5"], "--rate-hz:"),
])
def test_a_rate_that_does_not_fit_names_the_option(plan_csv, tmp_path, capsys, opts, option):
    out = tmp_path / "sp"
    assert main(["smooth", str(plan_csv), "-o", str(out), *opts]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and option in err and "Traceback" not in err
    assert not out.exists()

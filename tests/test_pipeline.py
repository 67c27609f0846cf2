"""The main pipeline and its command lines: ``stewart-plan plan`` and ``stewart-plan run``
(docs/design.md §6 file formats).

Files are read back and checked against quantities recomputed here: the base motion from
its analytic formula, leg strokes by inverse kinematics, the pose the exported 1 kHz
strokes really give by forward kinematics, and the limits by ``check_setpoints``.
"""
from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from stewart_plan import feasibility, pipeline, smoothing
from stewart_plan.cli import main
from stewart_plan.geometry import DEG, Platform
from stewart_plan.problem import default_problem, load_problem
from helpers import write

POSE_COLS = ["x_m", "y_m", "z_m", "rx_deg", "ry_deg", "rz_deg"]
PLAN_HEADER = (["t_s"] + POSE_COLS + ["base_" + c for c in POSE_COLS]
               + [f"D{i}_mm" for i in range(1, 7)] + [f"F{i}_N" for i in range(1, 7)]
               + [f"P{i}_W" for i in range(1, 7)]
               # the plan's exact pose rates and accelerations, the upper's then the base's
               + [f"{b}{d}_{u}{s}" for b in ("", "base_") for s in ("_s", "_s2")
                  for d, u in zip(("x", "y", "z", "rx", "ry", "rz"), ["m"] * 3 + ["deg"] * 3)])
SETPOINT_HEADER = (["t_s"] + [f"D{i}_mm" for i in range(1, 7)]
                   + [f"v{i}_mm_s" for i in range(1, 7)] + [f"a{i}_mm_s2" for i in range(1, 7)])
DOF_KEYS = ["x_mm", "y_mm", "z_mm", "rx_deg", "ry_deg", "rz_deg"]
SI_TO_FILE = np.array([1, 1, 1, 1 / DEG, 1 / DEG, 1 / DEG])

#: heave 20 mm at 4 s and roll 3 deg at 5 s: well inside the envelope
WITHIN = dict(z=(0.020, 4.0, 0.0), rx=(3.0 * DEG, 5.0, 30.0 * DEG))
WITHIN_TOML = """
[problem]
name = "within"
[base]
kind = "sines"
duration_s = {duration}
[[base.sines]]
dof = "z"
amplitude_mm = 20
period_s = 4.0
[[base.sines]]
dof = "rx"
amplitude_deg = 3.0
period_s = 5.0
phase_deg = 30
[planner]
dt_s = 0.01
"""

#: heave 90 mm at 6 s: beyond the +-76 mm stroke range, leg speeds at t = 0 still legal
PARTIAL_TOML = """
[problem]
name = "partial"
[base]
kind = "sines"
duration_s = 4.0
[[base.sines]]
dof = "z"
amplitude_mm = 90
period_s = 6.0
[planner]
dt_s = 0.02
{extra}
"""

#: an irregular sea (1:2 model scale) beyond the envelope from t ~ 1 s, feasible start
SEA_TOML = """
[base]
kind = "sea_state"
hs_m = 0.45
tp_s = 12.0
scale = 2.0
seed = {seed}
duration_s = 4.0
[planner]
dt_s = 0.02
"""


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path) as fh:
        header = next(csv.reader(fh))
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def within_base(t: np.ndarray) -> np.ndarray:
    """The WITHIN base pose (N, 6) SI from its formula A sin(2 pi t / T + phase)."""
    pose = np.zeros((t.size, 6))
    for j, dof in ((2, "z"), (3, "rx")):
        a, T, ph = WITHIN[dof]
        pose[:, j] = a * np.sin(2 * np.pi * t / T + ph)
    return pose


def files_in(folder: Path) -> list[str]:
    """The files of a run in ``folder`` (its manifest.json must list exactly them)."""
    if not folder.exists():
        return []
    names = sorted(p.name for p in folder.iterdir() if p.name != "manifest.json")
    if (folder / "manifest.json").exists():
        assert json.loads((folder / "manifest.json").read_text())["files"] == names
    return names


def assert_one_line_error(capsys, *fragments) -> str:
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    for f in fragments:
        assert f in lines[0], lines[0]
    return lines[0]


# --------------------------------------------------------------------------- plan

def test_cli_plan_within_reach_writes_plan_and_report(tmp_path, capsys, kin):
    f = write(tmp_path, WITHIN_TOML.format(duration=3.0))
    out = tmp_path / "out"
    rc = main(["plan", str(f), "-o", str(out)])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "COMPENSATED" in captured.out
    assert files_in(out) == ["plan.csv", "report.json"]
    header, data = read_csv(out / "plan.csv")
    assert header == PLAN_HEADER
    p = Platform.paper()
    t = data[:, 0]
    np.testing.assert_allclose(t, np.arange(301) * 0.01, atol=1e-12)
    # upper = the held home pose; base = the sines; strokes = the IK recomputed here
    np.testing.assert_allclose(data[:, 1:7], np.tile(p.home_pose() * SI_TO_FILE, (t.size, 1)),
                               atol=1e-9)
    base = within_base(t)
    np.testing.assert_allclose(data[:, 7:13], base * SI_TO_FILE, atol=1e-9)
    legs = kin.legs(np.tile(p.home_pose(), (t.size, 1)), base)
    np.testing.assert_allclose(data[:, 13:19], legs.stroke * 1e3, atol=1e-7)

    rep = json.loads((out / "report.json").read_text())
    for key in ("feasible", "violations", "margins", "residual", "platform", "limits", "solver"):
        assert key in rep
    assert rep["feasible"] is True and rep["violations"] == []
    for key in ("status", "iterations", "solve_time_s", "setup_time_s"):
        assert key in rep["solver"]
    assert isinstance(rep["solver"]["iterations"], int)
    assert sorted(rep["residual"]) == sorted(DOF_KEYS)
    for v in rep["residual"].values():
        assert v["rms"] <= 1e-3 and v["max"] <= 1e-3        # mm / deg
    for key in ("stroke_mm", "max_speed_mm_s", "max_accel_mm_s2", "max_jerk_mm_s3",
                "joint_limit_deg"):
        assert key in rep["limits"]
    assert rep["limits"]["stroke_mm"] == [0.0, 150.0]
    assert rep["limits"]["max_speed_mm_s"] == pytest.approx(p.max_speed * 1e3)
    assert rep["limits"]["joint_limit_deg"]["psi"] == pytest.approx(24.25)
    # margins: the smallest stroke margin is what the CSV strokes say
    m = rep["margins"]["stroke_min"]
    assert m["margin"] == pytest.approx(data[:, 13:19].min(), abs=1e-6)


def test_cli_plan_partial_exits_1_and_reports_where(tmp_path, capsys, kin):
    f = write(tmp_path, PARTIAL_TOML.format(extra=""))
    out = tmp_path / "out"
    rc = main(["plan", str(f), "-o", str(out), "--quiet"])
    assert rc == 1, capsys.readouterr().err
    rep = json.loads((out / "report.json").read_text())
    assert rep["feasible"] is True            # partial, but within every limit
    assert rep["compensated"] is False
    assert rep["residual"]["z_mm"]["rms"] > 1.0 and rep["residual"]["z_mm"]["partial"]
    assert rep["residual"]["x_mm"]["max"] < 1e-3
    spans = [e for e in rep["partial"] if e["dof"] == "z_mm"]
    assert spans and all(0.0 <= e["t_start_s"] <= e["t_end_s"] <= 4.0 for e in spans)
    # the heave of 90 mm at 6 s peaks at t = 1.5 s, beyond the range: a span covers it
    assert any(e["t_start_s"] <= 1.5 <= e["t_end_s"] for e in spans)
    # the strokes written keep the stroke (recomputed from the written poses)
    header, data = read_csv(out / "plan.csv")
    upper = data[:, 1:7] / SI_TO_FILE
    base = data[:, 7:13] / SI_TO_FILE
    legs = kin.legs(upper, base)
    np.testing.assert_allclose(legs.stroke * 1e3, data[:, 13:19], atol=1e-6)
    assert data[:, 13:19].min() >= 0 and data[:, 13:19].max() <= 150.0
    # and the baseline it is compared with breaks limits
    assert rep["baseline"]["feasible"] is False


def test_cli_plan_solver_that_does_not_converge_still_answers(tmp_path, capsys):
    """Iterations running out: exit 1 with plan.csv and report.json written, the status
    saying what happened, and a plan that keeps every limit."""
    f = write(tmp_path, PARTIAL_TOML.format(extra="max_iter = 1"))
    out = tmp_path / "out"
    rc = main(["plan", str(f), "-o", str(out), "--quiet"])
    assert rc == 1
    assert {"plan.csv", "report.json"} <= set(files_in(out))
    rep = json.loads((out / "report.json").read_text())
    assert rep["solver"]["success"] is False
    assert "Iterations" in rep["solver"]["status"], rep["solver"]["status"]
    assert rep["feasible"] is True and rep["violations"] == []


BAD_PLAN_INPUTS = {
    "unknown key": ("[planner]\ndt = 0.01\n", "[planner] dt"),
    "wrong type": ("[planner]\ndt_s = \"x\"\n", "[planner] dt_s"),
    "rate vs knot": ("[smoothing]\nrate_hz = 333\n", "[smoothing] rate_hz"),
    "strict start out of reach": ("[base]\nkind = \"sines\"\nduration_s = 2\n[[base.sines]]\n"
                                  "dof = \"z\"\namplitude_mm = 100\nperiod_s = 4\n"
                                  "phase_deg = 90\n[planner]\ninitial = \"reference\"\n",
                                  "[base]/[reference]"),
    "path not covering": ("[base]\nduration_s = 5.0\n[reference]\nkind = \"path\"\n"
                          "file = \"path.csv\"\n", "[reference] file"),
}


@pytest.mark.parametrize("case", sorted(BAD_PLAN_INPUTS))
def test_cli_plan_bad_input_exits_2_one_line_no_files(tmp_path, capsys, case):
    text, key = BAD_PLAN_INPUTS[case]
    (tmp_path / "path.csv").write_text("t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg\n"
                                       "0,0,0,0.49,0,0,0\n1,0,0,0.49,0,0,0\n2,0,0,0.49,0,0,0\n")
    f = write(tmp_path, text)
    out = tmp_path / "out"
    rc = main(["plan", str(f), "-o", str(out), "--quiet"])
    assert rc == 2
    assert_one_line_error(capsys, key)
    assert files_in(out) == []


def test_cli_plan_missing_file_and_bad_duration(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["plan", str(tmp_path / "nope.toml"), "-o", str(out)]) == 2
    assert_one_line_error(capsys, "nope.toml")
    f = write(tmp_path, WITHIN_TOML.format(duration=3.0))
    assert main(["plan", str(f), "-o", str(out), "--duration", "-1"]) == 2
    assert_one_line_error(capsys, "--duration")
    assert files_in(out) == []


def test_cli_plan_duration_beyond_the_horizon_says_so(tmp_path, capsys):
    """--duration longer than the horizon plans the whole horizon, and says so."""
    f = write(tmp_path, WITHIN_TOML.format(duration=1.0))
    out = tmp_path / "out"
    assert main(["plan", str(f), "-o", str(out), "--duration", "50", "--quiet"]) == 0
    err = capsys.readouterr().err.strip()
    assert err == ("note: --duration 50 s is longer than the problem's horizon (1 s): "
                   "the whole horizon is used")
    t = np.loadtxt(out / "plan.csv", delimiter=",", skiprows=1, usecols=0)
    assert t[-1] == pytest.approx(1.0)
    # far beyond it (too long a run by itself): the horizon is what runs, so it is planned
    assert main(["plan", str(f), "-o", str(out), "--duration", "1e9", "--quiet"]) == 0
    assert "the whole horizon is used" in capsys.readouterr().err


def test_cli_plan_unwritable_output(tmp_path, capsys):
    f = write(tmp_path, WITHIN_TOML.format(duration=1.0))
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    rc = main(["plan", str(f), "-o", str(blocker / "out"), "--quiet"])
    assert rc == 2
    assert_one_line_error(capsys, "a_file")


# --------------------------------------------------------------------------- run

@pytest.fixture(scope="module")
def within_run(tmp_path_factory):
    """``run PROBLEM -o DIR --duration 3 --no-figures`` on a 10 s within-reach problem."""
    d = tmp_path_factory.mktemp("run_within")
    f = write(d, WITHIN_TOML.format(duration=10.0))
    out = d / "out"
    rc = main(["run", str(f), "-o", str(out), "--duration", "3", "--no-figures", "--quiet"])
    return rc, f, out


def test_cli_run_writes_every_file(within_run):
    rc, f, out = within_run
    assert rc == 0
    assert files_in(out) == ["plan.csv", "report.json", "setpoints.csv", "setpoints.h",
                             "setpoints.json", "setpoints.npz"]
    header, plan = read_csv(out / "plan.csv")
    assert header == PLAN_HEADER
    assert plan[-1, 0] == pytest.approx(3.0)            # --duration 3 of the 10 s file
    rep = json.loads((out / "report.json").read_text())
    assert rep["feasible"] is True and rep["compensated"] is True
    assert rep["export"]["written"] is True
    meta = json.loads((out / "setpoints.json").read_text())
    assert meta["csv_columns"] == SETPOINT_HEADER
    assert meta["limits"]["max_jerk_mm_s3"] == pytest.approx(Platform.paper().max_jerk * 1e3)
    with np.load(out / "setpoints.npz") as z:
        _, sp = read_csv(out / "setpoints.csv")
        np.testing.assert_allclose(z["stroke_m"] * 1e3, sp[:, 1:7], atol=1e-6)
    assert "#define" in (out / "setpoints.h").read_text()


def test_cli_run_setpoints_keep_limits_and_hold_the_reference(within_run, kin):
    rc, f, out = within_run
    p = kin.platform
    header, sp = read_csv(out / "setpoints.csv")
    assert header == SETPOINT_HEADER
    t = sp[:, 0]
    D, v, a = sp[:, 1:7] / 1e3, sp[:, 7:13] / 1e3, sp[:, 13:19] / 1e3
    assert np.allclose(np.diff(t), 1e-3, atol=1e-9)       # 1 kHz
    assert t[0] < 0 and t[-1] > 3.0                       # homing before, parking after
    chk = feasibility.check_setpoints(p, t, D, v, a)
    assert chk.feasible, chk.table()
    # the knots of the plan are met by the setpoints at the knot times
    _, plan = read_csv(out / "plan.csv")
    idx = np.searchsorted(t, plan[:, 0] - 1e-7)
    np.testing.assert_allclose(t[idx], plan[:, 0], atol=1e-6)
    np.testing.assert_allclose(sp[idx, 1:7], plan[:, 13:19], atol=1e-5)
    # gate, independently: FK of the exported 1 kHz strokes on the base given by its
    # formula, against the held home pose
    inside = (t >= 0) & (t <= 3.0 + 1e-9)
    tt = t[inside]
    base = within_base(tt)
    home = np.tile(p.home_pose(), (tt.size, 1))
    length = D[inside] + p.min_length
    upper = kin.forward(length, base, guess=home)
    np.testing.assert_allclose(kin.legs(upper, base).length, length, atol=1e-10)
    err = upper - home
    assert np.abs(err[:, :3]).max() <= 0.05e-3
    assert np.abs(err[:, 3:]).max() <= 0.005 * DEG
    # ... and the report's gate residual says the same
    rep = json.loads((out / "report.json").read_text())
    gate = rep["setpoints"]["gate_residual"]
    assert sorted(gate) == sorted(DOF_KEYS)
    for j, k in enumerate(DOF_KEYS):
        lim = 0.05 if j < 3 else 0.005
        assert gate[k]["max"] <= lim
        mine = np.abs(err[:, j]).max() * SI_TO_FILE[j] * (1e3 if j < 3 else 1.0)
        assert gate[k]["max"] == pytest.approx(mine, rel=0.05, abs=1e-6)


def test_cli_run_unwritable_output(tmp_path, capsys):
    f = write(tmp_path, WITHIN_TOML.format(duration=1.0))
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    rc = main(["run", str(f), "-o", str(blocker / "out"), "--no-figures", "--quiet"])
    assert rc == 2
    assert_one_line_error(capsys, "a_file")


def test_cli_run_bad_input_writes_nothing(tmp_path, capsys):
    f = write(tmp_path, "[smoothing]\nrate_hz = 333\n")
    out = tmp_path / "out"
    assert main(["run", str(f), "-o", str(out), "--quiet"]) == 2
    assert_one_line_error(capsys, "[smoothing] rate_hz", str(f))
    assert files_in(out) == []


def _corrupting_smooth(real):
    """The real smoother, then leg 1 pushed 1 mm past the stroke end for 5 ms at t = 1 s."""
    def smooth(platform, knots, *args, **kw):
        sp = real(platform, knots, *args, **kw)
        stroke = sp.stroke.copy()
        i = int(np.searchsorted(sp.t, 1.0))
        stroke[i:i + 5, 0] = platform.stroke + 1e-3
        return dataclasses.replace(sp, stroke=stroke)
    return smooth


def test_cli_run_refuses_to_export_setpoints_that_break_a_limit(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(smoothing, "smooth", _corrupting_smooth(smoothing.smooth))
    f = write(tmp_path, WITHIN_TOML.format(duration=2.0))
    out = tmp_path / "out"
    rc = main(["run", str(f), "-o", str(out), "--no-figures", "--quiet"])
    assert rc == 1
    assert files_in(out) == ["plan.csv", "report.json"]
    rep = json.loads((out / "report.json").read_text())
    assert rep["feasible"] is False and rep["export"]["written"] is False
    viol = rep["setpoints"]["violations"]
    assert any(v["limit"] == "stroke_max" and v["leg"] == 1
               and v["t_start_s"] <= 1.004 and v["t_end_s"] >= 1.0 for v in viol), viol
    # with --allow-violations they are written, and still exit 1
    out2 = tmp_path / "out2"
    rc = main(["run", str(f), "-o", str(out2), "--no-figures", "--quiet", "--allow-violations"])
    assert rc == 1
    assert "setpoints.csv" in files_in(out2)
    meta = json.loads((out2 / "setpoints.json").read_text())
    assert meta["feasible"] is False and meta["allow_violations"] is True


def test_run_problem_api_gate_matches_cli(tmp_path, kin):
    """pipeline.run_problem on a partial problem: setpoints within limits, exit code 1."""
    pr = load_problem(write(tmp_path, PARTIAL_TOML.format(extra="")))
    res = pipeline.run_problem(pr, tmp_path / "out", figures=False, progress=False, kin=kin)
    assert res.exit_code == 1
    assert res.setpoint_check.feasible
    assert res.plan.check.feasible and not res.plan.compensated
    assert res.gate_residual.z.max > 1e-3          # m
    assert "setpoints.csv" in files_in(tmp_path / "out")
    # the result names each file written, in the output folder (not the stage it was
    # written in), and no other
    f = res.files
    assert f.setpoints_csv == tmp_path / "out" / "setpoints.csv" and f.setpoints_exported
    assert f.plan_csv.is_file() and f.report_json.is_file() and f.figures == ()
    assert {n for n, _ in f.items()} == set(files_in(tmp_path / "out")) == set(f)
    assert all(p.parent == tmp_path / "out" and p.name == n for n, p in f.items())
    with pytest.raises(dataclasses.FrozenInstanceError):
        f.plan_csv = None


def test_plan_margins_are_si_and_the_report_their_mm(tmp_path, kin):
    """The plan's typed stroke margins are metres, as plan.csv's strokes say; report.json
    holds the same margins in mm, serialised from them."""
    res = pipeline.plan_problem(load_problem(write(tmp_path, PARTIAL_TOML.format(extra=""))),
                                kin, with_baseline=False)
    pipeline.write_plan(res, tmp_path / "out")
    header, data = read_csv(tmp_path / "out" / "plan.csv")
    D = data[:, [header.index(f"D{i}_mm") for i in range(1, 7)]] / 1000      # m
    S = Platform.paper().stroke
    m = res.check.margins
    assert (m["stroke_max"].unit, m["stroke_max"].report_unit) == ("m", "mm")
    # %.12g of mm: the strokes are in the file to 1e-12 m
    assert m["stroke_max"].margin == pytest.approx(S - D.max(), abs=2e-12)
    assert m["stroke_min"].margin == pytest.approx(D.min(), abs=2e-12)
    # the leg at the longest stroke (to the file's 1e-12 m: the heave's six legs tie)
    assert D.max(axis=0)[m["stroke_max"].leg - 1] == pytest.approx(D.max(), abs=2e-12)
    assert m["stroke_max"].bound == S and m["stroke_min"].bound == 0.0
    assert 0 < m["stroke_max"].margin < 0.01        # the 90 mm heave rides the stroke end
    rep = json.loads((tmp_path / "out" / "report.json").read_text())["margins"]
    for k in ("stroke_max", "stroke_min", "speed", "accel"):
        assert rep[k]["margin"] == m[k].margin * 1e3 and rep[k]["bound"] == m[k].bound * 1e3
        assert rep[k]["unit"] == m[k].report_unit
    assert rep["psi"]["margin"] == pytest.approx(math.degrees(m["psi"].margin), rel=1e-15)
    assert rep["psi"]["unit"] == "deg" and m["psi"].unit == "rad"


def test_cli_run_default_problem_short(tmp_path, capsys):
    """``run`` without PROBLEM runs the built-in default (here its first second, figures on)."""
    out = tmp_path / "out"
    rc = main(["run", "-o", str(out), "--duration", "1"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    assert "COMPENSATED" in captured.out and "default" in captured.out
    names = files_in(out)
    for n in ("plan.csv", "report.json", "setpoints.csv", "setpoints.json"):
        assert n in names
    assert any(n.endswith(".png") for n in names)
    assert f"{sum(n.endswith('.png') for n in names)} PNG in {out}" in captured.out
    rep = json.loads((out / "report.json").read_text())
    assert rep["problem"]["name"] == "default"


def test_cli_run_default_problem_full(tmp_path, capsys):
    """The whole 30 s default: beyond exact inversion, within spec by the dead band
    (measured ~6 s here)."""
    out = tmp_path / "out"
    rc = main(["run", "-o", str(out), "--no-figures", "--quiet"])
    assert rc == 0, capsys.readouterr().err
    rep = json.loads((out / "report.json").read_text())
    assert rep["feasible"] and rep["compensated"] and rep["within_spec_pct"]["within"]
    assert rep["solver"]["status"] not in ("reference_feasible",)
    assert not rep["baseline"]["feasible"]
    spec = default_problem().spec * np.array([1e3] * 3 + [np.degrees(1)] * 3)
    for j, k in enumerate(DOF_KEYS):
        assert rep["setpoints"]["gate_residual"][k]["max"] <= spec[j]
    _, plan = read_csv(out / "plan.csv")
    assert plan[-1, 0] == pytest.approx(30.0)


# --------------------------------------------------------------------------- reproducible

def test_same_problem_and_seed_give_identical_plan_bytes(tmp_path, capsys):
    outs = []
    for i, seed in enumerate((8, 8, 4)):
        f = write(tmp_path, SEA_TOML.format(seed=seed), name=f"sea{i}.toml")
        out = tmp_path / f"out{i}"
        rc = main(["plan", str(f), "-o", str(out), "--quiet"])
        assert rc in (0, 1), capsys.readouterr().err
        outs.append((rc, (out / "plan.csv").read_bytes()))
    assert outs[0][0] == 1                     # the seed-8 sea needs a solve (partial)
    assert outs[0][1] == outs[1][1]
    assert outs[0][1] != outs[2][1]            # the seed matters

"""One exit-code contract: 0 ok, 1 a limit broken or the output unwritable (with a
report or a line naming the folder), 2 bad input (one line naming file, line or key).

Covers TOML nested too deeply to parse, ``smooth`` on a plan that breaks the actuator
limits, output folders that cannot be created or written (early and late), and checks
of motions too short for some rates."""
import json
import os
import shutil
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from stewart_plan import Platform, StewartInputError
from stewart_plan.cli import main
from stewart_plan.errors import OutputError
from stewart_plan.feasibility import check_poses, check_setpoints
from stewart_plan.files import (MAX_TOML_NESTING, check_output_dir, check_toml_nesting,
                                load_toml, loads_toml)

DATA = Path(__file__).resolve().parent / "data"


def one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    return lines[0]


# --------------------------------------------------------------------------- TOML nesting

def nested(depth: int, kind: str = "array") -> str:
    if kind == "array":
        return "[" * depth + "1" + "]" * depth
    return "{a = " * depth + "1" + "}" * depth


def test_problem_nested_3000_levels_is_bad_input(tmp_path, capsys):
    f = DATA / "problem_nested_3000_levels.toml"
    line = next(i for i, ln in enumerate(f.read_text().splitlines(), 1) if "[[[[" in ln)
    rc = main(["plan", str(f), "-o", str(tmp_path / "out"), "--quiet"])
    msg = one_line(capsys.readouterr().err)
    assert rc == 2
    assert f"{f}:{line}: arrays or inline tables nested more than {MAX_TOML_NESTING}" in msg
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("kind", ["array", "table"])
def test_nesting_limit_is_exact(kind):
    ok = f"x = 1\ny = {nested(MAX_TOML_NESTING, kind)}\n"
    assert loads_toml(ok, "f.toml") == tomllib.loads(ok)
    bad = f"x = 1\ny = {nested(MAX_TOML_NESTING + 1, kind)}\n"
    with pytest.raises(StewartInputError, match=r"^f\.toml:2: arrays or inline tables nested"):
        loads_toml(bad, "f.toml")


def test_brackets_in_strings_and_comments_do_not_count():
    many = "[" * 200
    text = (f'a = "{many} \\" {many}"\n'
            f"b = '{many}'\n"
            f'c = """{many}\n"{many}" """"\n'
            f"d = '''{many}\n''{many}'''''\n"
            f"# {many}\n"
            f"e = [[1, 2], [3, [4]]]  # {many}\n"
            "[[t.u]]\n"
            f'"k{many}" = 1\n')
    check_toml_nesting(text, "f.toml")                 # the scan passes it
    assert loads_toml(text, "f.toml") == tomllib.loads(text)
    # and the scan does count what is outside them: the same file with one deep value
    deep = text + f"z = {nested(MAX_TOML_NESTING + 1)}\n"
    with pytest.raises(StewartInputError, match=r"f\.toml:11: "):
        loads_toml(deep, "f.toml")


def test_parse_from_a_deep_stack_is_bad_input():
    """Within the limit, but parsed with little stack left: still one located error."""
    text = f"y = {nested(MAX_TOML_NESTING, 'table')}\n"
    old = sys.getrecursionlimit()

    def deep(k):
        if k:
            return deep(k - 1)
        sys.setrecursionlimit(len(_frames()) + 60)
        try:
            return loads_toml(text, "f.toml")
        finally:
            sys.setrecursionlimit(old)
    with pytest.raises(StewartInputError, match=r"^f\.toml: nested too deeply to parse"):
        deep(20)


def _frames():
    f, out = sys._getframe(), []
    while f is not None:
        out.append(f)
        f = f.f_back
    return out


@pytest.mark.parametrize("kind", ["array", "table"])
def test_deep_platform_and_sweep_files(tmp_path, capsys, kind):
    plat = tmp_path / "p.toml"
    plat.write_text(f"[platform]\nmax_speed_mm_s = {nested(3000, kind)}\n")
    rc = main(["check", str(DATA / "poses_one_row.csv"), "--platform", str(plat)])
    assert rc == 2 and f"{plat}:2: arrays or inline tables" in one_line(capsys.readouterr().err)
    from stewart_plan.operability.sweep import loads_sweep
    with pytest.raises(StewartInputError, match=r"sweep\.toml:3: arrays or inline"):
        loads_sweep(f"[sweep]\nproblem = 'x.toml'\nhs_m = {nested(3000, kind)}\n",
                    str(tmp_path / "sweep.toml"))


def test_malformed_toml_still_located(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[a]\nb = 1\nc = = 2\n")
    with pytest.raises(StewartInputError, match=r"bad\.toml:3: malformed TOML"):
        load_toml(f)


# --------------------------------------------------------------------------- smooth

def plan_speed_at(plan: Path, row: int, leg: int) -> float:
    """Leg speed (mm/s) at a row of a plan.csv, by a forward difference of its strokes
    (independent of the kinematics and the stencils the smoother's targets come from)."""
    d = np.genfromtxt(plan, delimiter=",", names=True)
    return abs((d[f"D{leg}_mm"][row + 1] - d[f"D{leg}_mm"][row])
               / (d["t_s"][row + 1] - d["t_s"][row]))


@pytest.mark.parametrize("allow", [False, True])
def test_smooth_of_a_plan_beyond_the_actuator_is_exit_1_with_report(tmp_path, capsys, allow):
    plan = DATA / "plan_beyond_slow_actuator.csv"
    plat = DATA / "platform_slow_actuator.toml"
    out = tmp_path / "out"
    # a previous complete run in the folder: its setpoints must not survive the refusal
    assert main(["smooth", str(plan), "-o", str(out)]) == 0
    assert (out / "setpoints.csv").exists()
    capsys.readouterr()
    argv = ["smooth", str(plan), "--platform", str(plat), "-o", str(out)]
    rc = main(argv + (["--allow-violations"] if allow else []))
    cap = capsys.readouterr()
    assert rc == 1
    assert cap.err == ""
    assert "SMOOTHING FAILED" in cap.out and "EXPORT REFUSED" in cap.out
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json", "report.json"]
    rep = json.loads((out / "report.json").read_text())
    sm = rep["smoothing"]
    assert rep["feasible"] is False and rep["export"]["written"] is False
    assert sm["done"] is False and sm["limit"] == "speed" and sm["knot"] == 0
    # the knot named is really beyond the 5 mm/s of the platform file
    limit = rep["limits"]["max_speed_mm_s"]
    assert limit == pytest.approx(5.0)
    assert plan_speed_at(plan, sm["knot"], sm["leg"]) > limit
    # and the report's check of the plan shows that leg's speed broken from t = 0
    hits = [v for v in rep["violations"] if v["limit"] == "speed" and v["leg"] == sm["leg"]]
    assert hits and hits[0]["t_start_s"] == 0.0 and abs(hits[0]["worst"]) > limit
    assert rep["check"]["source"] == str(plan) and rep["check"]["input"] == "poses"


def test_smooth_api_still_raises_an_input_error():
    from stewart_plan.smoothing import KnotStates, UnreachableTarget, smooth
    from stewart_plan.smoothing.benchmark import sine_knots
    P = Platform.paper()
    k = sine_knots(P, seconds=0.3)
    v = k.velocity.copy()
    v[4, 1] = 2 * P.max_speed
    with pytest.raises(UnreachableTarget) as info:
        smooth(P, KnotStates(k.t, k.length, v, k.acceleration))
    e = info.value
    assert isinstance(e, StewartInputError)
    assert (e.knot, e.leg, e.limit) == (4, 2, "speed") and e.t_s == pytest.approx(k.t[4])


# --------------------------------------------------------------------------- output folders

def poses_file(tmp_path) -> Path:
    f = tmp_path / "poses.csv"
    shutil.copy(DATA / "poses_one_row.csv", f)
    return f


def commands(tmp_path, out):
    motion = poses_file(tmp_path)
    return {"check": ["check", str(motion), "-o", out],
            "codegen": ["codegen", "-o", out],
            "smooth": ["smooth", str(DATA / "plan_beyond_slow_actuator.csv"), "-o", out]}


@pytest.mark.parametrize("command", ["check", "codegen", "smooth"])
@pytest.mark.parametrize("out", ["/proc/stewart_plan_out", "/proc/stewart_plan_out/sub",
                                 "/proc", "/sys"])
def test_folder_that_cannot_be_written_is_exit_1_naming_it(tmp_path, capsys, command, out):
    """Refused before any work, whether it cannot be created (under /proc) or exists
    and takes no files (even for root): exit 1 and a line naming the folder."""
    rc = main(commands(tmp_path, out)[command])
    msg = one_line(capsys.readouterr().err)
    assert rc == 1, msg
    assert f"error: {out}: cannot write the output" in msg
    assert capsys.readouterr().out == ""          # refused before the check ran


def test_folder_refused_late_is_exit_1_naming_it(tmp_path, capsys, monkeypatch):
    """The folder passes the early check, then refuses the stage: the same contract."""
    import errno
    import tempfile
    real = tempfile.mkdtemp

    def mkdtemp(*a, prefix=None, dir=None, **k):
        if prefix and prefix.startswith(".stewart-plan-stage-"):
            raise PermissionError(errno.EACCES, "Permission denied", str(dir))
        return real(*a, prefix=prefix, dir=dir, **k)
    monkeypatch.setattr(tempfile, "mkdtemp", mkdtemp)
    out = tmp_path / "new" / "out"
    rc = main(["codegen", "-o", str(out)])
    msg = one_line(capsys.readouterr().err)
    assert rc == 1
    assert msg == (f"stewart-plan codegen: error: {out}: cannot write the output "
                   "(Permission denied); the previous output is kept")
    assert not (tmp_path / "new").exists()        # the folders it made are gone again


@pytest.fixture
def unwritable(tmp_path, monkeypatch):
    """A folder ``ro`` that this process may not write into (as others see it when the
    tests run as root, who ignores permission bits)."""
    ro = tmp_path / "ro"
    ro.mkdir()
    if os.geteuid() == 0:
        real = os.access
        monkeypatch.setattr(os, "access", lambda p, m, **k: False if Path(p) == ro
                            else real(p, m, **k))
    else:
        ro.chmod(0o500)
    yield ro
    ro.chmod(0o700)


def test_unwritable_folder_early_is_exit_1(tmp_path, capsys, unwritable):
    ro = unwritable
    with pytest.raises(OutputError, match=f"^{ro}: cannot write the output .output folder "
                                          "is not writable"):
        check_output_dir(ro)
    rc = main(["check", str(poses_file(tmp_path)), "-o", str(ro)])
    assert rc == 1
    assert f"{ro}: cannot write the output" in one_line(capsys.readouterr().err)


def test_json_under_a_file_names_the_file(tmp_path, capsys):
    afile = tmp_path / "notes.txt"
    afile.write_text("mine")
    rc = main(["check", str(poses_file(tmp_path)), "--json", str(afile / "r.json")])
    assert rc == 2
    assert f"'{afile}' is a file, not a folder" in one_line(capsys.readouterr().err)
    assert afile.read_text() == "mine"


def test_json_into_an_unwritable_folder_is_exit_1(tmp_path, capsys, unwritable):
    # the same failure as an unwritable -o folder, so the same exit code
    ro = unwritable
    rc = main(["check", str(poses_file(tmp_path)), "--json", str(ro / "r.json")])
    assert rc == 1
    assert (f"{ro / 'r.json'}: cannot write the output (folder '{ro}' is not writable)"
            in one_line(capsys.readouterr().err))
    assert list(ro.iterdir()) == []


@pytest.mark.parametrize("command", ["check", "codegen"])
def test_a_name_that_is_no_folder_is_bad_input(tmp_path, capsys, command):
    f = tmp_path / "a_file"
    f.write_text("x")
    for out, what in ((str(f), "exists and is not a folder"),
                      (str(f / "sub"), "cannot create output folder"),
                      ("", "empty string")):
        rc = main(commands(tmp_path, out)[command])
        msg = one_line(capsys.readouterr().err)
        assert rc == 2 and what in msg, msg
    assert f.read_text() == "x"


# --------------------------------------------------------------------------- short motions

def test_check_of_one_row_names_what_it_did_not_check(tmp_path, capsys):
    f = poses_file(tmp_path)
    rc = main(["check", str(f), "--json", str(tmp_path / "r.json")])
    out = capsys.readouterr().out
    # exit 0: no limit is broken and one pose is valid input; the verdict says what the
    # data could not show
    assert rc == 0
    verdict = "FEASIBLE for the limits checked; not checked: speed, accel, jerk, " \
              "push_force, pull_force, leg_power, total_power (too few samples: 1)."
    assert verdict in out.splitlines()
    assert "FEASIBLE: every checked limit" not in out
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["feasible"] is True
    assert rep["check"]["all_limits_checked"] is False
    assert rep["check"]["verdict"] == verdict
    assert rep["check"]["not_checked"] == ["tilt", "speed", "accel", "jerk", "push_force",
                                           "pull_force", "leg_power", "total_power"]
    for k, need in (("speed", 2), ("accel", 3), ("jerk", 4)):
        m = rep["margins"][k]
        assert m["status"] == "not checked" and m["margin"] is None
        assert m["reason"] == f"needs at least {need} samples; the motion has 1 sample"


def heave_setpoints(n: int, h: float = 0.01):
    """Strokes of a parabola D = 0.075 + 2 t^2 (m): speed 4 t m/s, accel 4 m/s^2 (beyond
    the paper's 1 m/s^2), no jerk."""
    t = np.arange(n) * h
    D = np.repeat((0.075 + 2.0 * t ** 2)[:, None], 6, axis=1)
    return t, D


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_rates_need_one_sample_more_than_their_order(n):
    P = Platform.paper()
    t, D = heave_setpoints(n)
    rep = check_setpoints(P, t, D)
    expect = {"speed": 2, "accel": 3, "jerk": 4}
    for k, need in expect.items():
        assert (rep.margins[k].status == "not checked") == (n < need), (k, n)
    if n >= 3:   # the acceleration seen is the parabola's, 4 m/s^2: a violation
        assert not rep.feasible
        assert rep.margins["accel"].margin == pytest.approx(1.0 - 4.0, rel=1e-9)   # m/s^2
        assert "NOT FEASIBLE" in rep.verdict()
    else:        # two samples would have given an acceleration of 0, not 4 m/s^2
        assert rep.feasible and "accel" in rep.unchecked_limits
    if n >= 2:   # on a parabola the one-sided difference at the last sample is the
        # largest: 4 (t_end - h/2); the central ones inside are exact, 4 t
        top = 4 * (t[-1] - 0.005)
        assert rep.margins["speed"].margin == pytest.approx(0.1 - top, abs=1e-12)
    # setpoints never give the joint angles
    assert "not checked: psi, gamma, singularity, push_force, pull_force, leg_power, " \
        "total_power (needs poses)" in rep.verdict()


def test_given_rates_count_as_checked_with_one_sample():
    P = Platform.paper()
    t, D = heave_setpoints(1)
    rep = check_setpoints(P, t, D, np.full((1, 6), 0.05), np.full((1, 6), 0.5))
    assert rep.margins["speed"].status == "ok"
    assert rep.margins["speed"].margin == pytest.approx(0.05)        # m/s
    assert rep.margins["accel"].margin == pytest.approx(0.5)         # m/s^2
    assert rep.margins["jerk"].status == "not checked"
    assert "needs at least 2 samples" in rep.margins["jerk"].reason


def test_pose_checks_of_few_samples(kin):
    P = kin.platform
    home = P.home_pose()
    forces = ("push_force", "pull_force", "leg_power", "total_power")
    for n, unchecked in ((2, ("accel", "jerk") + forces), (3, ("jerk",)), (4, ())):
        t = np.arange(n) * 0.01
        upper = np.tile(home, (n, 1))
        upper[:, 2] += 1e-5 * np.arange(n) ** 2          # 0.2 m/s^2 of heave
        rep = check_poses(kin, t, upper)
        assert rep.unchecked_limits == unchecked, n
        assert rep.verdict().startswith("FEASIBLE: every checked limit" if not unchecked
                                        else "FEASIBLE for the limits checked; not checked:")
    # a full check names nothing: tilt is no limit of the paper's joint model
    assert rep.not_checked == ("tilt",) and rep.to_dict()["check"]["all_limits_checked"]


def test_run_whose_plan_ruckig_cannot_follow_is_exit_1_with_report(tmp_path, capsys,
                                                                    monkeypatch):
    """``run`` on a plan with a knot beyond the speed limit (made so here by raising one
    knot's speed on its way to the smoother): the plan and its report, no setpoints."""
    from stewart_plan import smoothing
    real = smoothing.smooth

    def smooth_beyond(platform, knots, **kw):
        v = knots.velocity.copy()
        v[3, 4] = 1.5 * platform.max_speed
        return real(platform, smoothing.KnotStates(knots.t, knots.length, v,
                                                   knots.acceleration), **kw)
    monkeypatch.setattr(smoothing, "smooth", smooth_beyond)
    p = tmp_path / "p.toml"
    p.write_text('[base]\nkind = "sines"\nduration_s = 1.0\n[[base.sines]]\ndof = "z"\n'
                 "amplitude_mm = 5\nperiod_s = 3.0\n")
    out = tmp_path / "out"
    rc = main(["run", str(p), "-o", str(out)])
    cap = capsys.readouterr()
    assert rc == 1 and "SMOOTHING FAILED: knot 3" in cap.out and "EXPORT REFUSED" in cap.out
    names = sorted(q.name for q in out.iterdir())
    assert "plan.csv" in names and "report.json" in names
    assert not any(n.startswith("setpoints") for n in names)
    assert "residual.png" in names and not any(n.startswith("setpoints_") for n in names)
    rep = json.loads((out / "report.json").read_text())
    assert rep["feasible"] is False and rep["export"]["written"] is False
    assert {k: rep["setpoints"][k] for k in ("done", "knot", "leg", "limit")} == \
        {"done": False, "knot": 3, "leg": 5, "limit": "speed"}

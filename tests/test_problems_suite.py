"""The problems suite: every ``problems/*.toml`` through ``stewart-plan run``.

Each problem file states what it expects in its header comment:

    # expect: exit 0          (the exit code of ``stewart-plan run``)
    # test_duration_s: 3      (the shortened horizon this suite runs)

The suite runs each problem in-process on that horizon into a temporary folder and
checks the exit code, the output files, and the exported setpoints against the limits
again, independently of the run (``feasibility.check_setpoints`` on ``setpoints.csv``).
Every problem in the suite claims to keep every limit, partial or not.
"""
from __future__ import annotations

import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from stewart_plan import feasibility, motion, problem
from stewart_plan.cli import main
from stewart_plan.geometry import Platform
from stewart_plan.kinematics import Kinematics

PROBLEMS_DIR = Path(__file__).resolve().parent.parent / "problems"
PROBLEM_FILES = sorted(PROBLEMS_DIR.glob("*.toml"))
_EXPECT = re.compile(r"^#\s*expect:\s*exit\s+(\d)\s*$", re.M)
_DURATION = re.compile(r"^#\s*test_duration_s:\s*([0-9.]+)\s*$", re.M)

# The problems the suite must hold; it may hold more.
REQUIRED = ("paper_scenario1_moving_base", "paper_scenario2_fixed_base",
            "paper_experiment1_static", "paper_experiment2_static",
            "sea_state_model_scale_ok", "sea_state_beyond_envelope", "recorded_log",
            "washout_drift", "storm_infeasible")


def header(path: Path) -> tuple[int, float]:
    """(expected exit code, test horizon in s) from the file's header comment."""
    text = path.read_text()
    m, d = _EXPECT.search(text), _DURATION.search(text)
    assert m, f"{path.name}: no '# expect: exit N' line"
    assert d, f"{path.name}: no '# test_duration_s: S' line"
    return int(m.group(1)), float(d.group(1))


def run_problem_cli(path: Path, out: Path, duration: float | None) -> int:
    argv = ["run", str(path), "-o", str(out), "--no-figures", "--quiet"]
    if duration is not None:
        argv += ["--duration", f"{duration:g}"]
    return main(argv)


def check_outputs(path: Path, out: Path, horizon: float) -> dict:
    """Output files exist, the setpoints keep every limit; returns report.json."""
    for name in ("plan.csv", "report.json", "setpoints.csv", "setpoints.json",
                 "setpoints.npz", "setpoints.h"):
        assert (out / name).is_file(), f"{path.name}: {name} not written"
    report = json.loads((out / "report.json").read_text())
    prob = problem.load_problem(path)
    t, D, v, a = feasibility.load_setpoints_csv(out / "setpoints.csv")
    rep = feasibility.check_setpoints(prob.platform, t, D, v, a, source="setpoints.csv")
    assert rep.feasible, f"{path.name}: {rep.table()}"
    # the setpoints cover the compensation phase 0 .. horizon at the controller rate
    assert t[0] <= 1e-9 and t[-1] >= horizon - 1e-9
    assert np.allclose(np.diff(t), 1.0 / prob.smoothing.rate_hz, rtol=1e-6)
    # plan.csv spans the horizon on the knot grid
    plan = np.loadtxt(out / "plan.csv", delimiter=",", skiprows=1)
    assert plan[0, 0] == pytest.approx(0.0) and plan[-1, 0] == pytest.approx(horizon)
    return report


def test_required_problems_present():
    names = {p.stem for p in PROBLEM_FILES}
    assert set(REQUIRED) <= names, sorted(set(REQUIRED) - names)
    assert (PROBLEMS_DIR / "data" / "deck_log.csv").is_file()
    assert (PROBLEMS_DIR / "data" / "make_log.py").is_file()


@pytest.mark.parametrize("path", PROBLEM_FILES, ids=[p.stem for p in PROBLEM_FILES])
def test_problem_file_is_documented(path):
    """A header comment; every key parses and is one the reference documents."""
    text = path.read_text()
    assert text.startswith("#"), "the file opens with a comment saying what it shows"
    header(path)
    data = tomllib.loads(text)
    for sec in ("problem", "reference", "planner", "smoothing", "export"):
        for key in data.get(sec, {}):
            assert key in problem.PROBLEM_KEYS[sec], f"[{sec}] {key} undocumented"
    for key, val in data.get("base", {}).items():
        assert key in motion.BASE_KEYS, f"[base] {key} undocumented"
        if key == "sines":
            for entry in val:
                for k in entry:
                    assert f"sines.{k}" in motion.BASE_KEYS or k.startswith("amplitude_"), k
    prob = problem.load_problem(path)          # raises StewartInputError if invalid
    assert prob.name == path.stem


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """Run a problem once on its test horizon (cached): returns (exit code, out folder)."""
    cache = {}

    def get(path: Path):
        if path not in cache:
            out = tmp_path_factory.mktemp(path.stem)
            cache[path] = (run_problem_cli(path, out, header(path)[1]), out)
        return cache[path]
    return get


@pytest.mark.parametrize("path", PROBLEM_FILES, ids=[p.stem for p in PROBLEM_FILES])
def test_problem_runs(path, short_run):
    expected, duration = header(path)
    prob = problem.load_problem(path)
    horizon = min(duration, prob.duration)
    rc, out = short_run(path)
    assert rc == expected, f"{path.name}: exit {rc}, the file says {expected}"
    report = check_outputs(path, out, horizon)
    assert report["feasible"] is True          # every limit kept, partial or not
    assert report["compensated"] is (expected == 0)


def test_storm_partial_throughout(short_run):
    """The storm is out of reach at every knot: the heave residual covers the horizon."""
    path = PROBLEMS_DIR / "storm_infeasible.toml"
    _, duration = header(path)
    rc, out = short_run(path)
    assert rc == 1
    report = json.loads((out / "report.json").read_text())
    intervals = report["residual"]["z_mm"]["intervals"]
    covered = sum(t1 - t0 for t0, t1, _ in intervals)
    assert covered >= 0.95 * duration
    # and the reference itself (home pose held) is infeasible at every knot
    prob = problem.load_problem(path).with_duration(duration)
    kin = Kinematics(prob.platform)
    base = prob.base_trajectory()
    ref = prob.reference(base)
    st = kin.legs(ref.pose, base.pose)
    out_of_stroke = (st.stroke < 0) | (st.stroke > prob.platform.stroke)
    assert out_of_stroke.any(axis=1).mean() > 0.5


def test_washout_is_needed():
    """Without washout the drift breaks a limit under exact inversion; with it, none."""
    path = PROBLEMS_DIR / "washout_drift.toml"
    prob = problem.load_problem(path)
    kin = Kinematics(prob.platform)
    base = prob.base_trajectory()
    with_wo = prob.reference(base)
    from dataclasses import replace
    without = replace(prob, washout=()).reference(base)
    kw = dict(lower_rate=base.rate, lower_acc=base.acc)
    bad = feasibility.check_poses(kin, without.t, without.pose, base.pose,
                                  upper_rate=without.rate, upper_acc=without.acc, **kw)
    good = feasibility.check_poses(kin, with_wo.t, with_wo.pose, base.pose,
                                   upper_rate=with_wo.rate, upper_acc=with_wo.acc, **kw)
    assert not bad.feasible
    assert good.feasible, good.table()


# the paper's measured end angles (deg) and mean errors (deg), sections 5.2 and 5.3
PAPER_MEASURED = {
    "paper_experiment1_static": ((-0.61, 1.36, 31.4), 1.12),
    "paper_experiment2_static": ((-6.72, 5.57, -14.65), 1.17),
}


@pytest.mark.parametrize("name", sorted(PAPER_MEASURED))
def test_static_targets_match_the_papers_errors(name, kin):
    """The targets reproduce the paper's mean errors and are reachable at the home height."""
    prob = problem.load_problem(PROBLEMS_DIR / f"{name}.toml")
    target = prob.reference_pose
    measured, mean_error = PAPER_MEASURED[name]
    err = np.abs(np.degrees(target[3:]) - np.array(measured))
    assert np.mean(err) == pytest.approx(mean_error, abs=0.005)
    assert target[2] == pytest.approx(Platform.paper().home_pose()[2], abs=1e-6)
    st = kin.legs(target)
    p = prob.platform
    assert np.all(st.stroke > 0) and np.all(st.stroke < p.stroke)
    assert np.all(np.abs(st.psi) < p.psi_limit) and np.all(np.abs(st.gamma) < p.gamma_limit)


@pytest.mark.parametrize("name", ["paper_scenario1_moving_base", "paper_scenario2_fixed_base"])
def test_path_scenarios_stay_within_limits_over_10_s(name, kin):
    """As the paper reports: the whole 10 s path keeps every limit under exact inversion."""
    prob = problem.load_problem(PROBLEMS_DIR / f"{name}.toml")
    assert prob.duration == pytest.approx(10.0)
    base = prob.base_trajectory()
    ref = prob.reference(base)
    rep = feasibility.check_poses(kin, ref.t, ref.pose, base.pose, upper_rate=ref.rate,
                                  upper_acc=ref.acc, lower_rate=base.rate, lower_acc=base.acc)
    assert rep.feasible, rep.table()
    moving = np.ptp(base.pose, axis=0).max() > 0
    assert moving == (name == "paper_scenario1_moving_base")
    # a genuinely 3-D path: every translation moves by at least 10 mm
    assert np.all(np.ptp(ref.pose[:, :3], axis=0) > 0.010)


def test_deck_log_is_reproducible(tmp_path):
    """data/make_log.py regenerates data/deck_log.csv (same seed, same numbers)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("make_log", PROBLEMS_DIR / "data" / "make_log.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    hdr, data = mod.make_log(np.random.default_rng(mod.SEED))
    assert hdr == ["t_s", "x_m", "y_m", "z_m", "rx_deg", "ry_deg", "rz_deg"]
    stored = np.loadtxt(PROBLEMS_DIR / "data" / "deck_log.csv", delimiter=",", skiprows=1)
    assert stored.shape == data.shape
    # the file holds 6 decimals (m) and 4 (deg)
    assert np.allclose(stored[:, 1:4], data[:, 1:4], atol=6e-7)
    assert np.allclose(stored[:, 4:], data[:, 4:], atol=6e-5)
    assert np.allclose(np.diff(stored[:, 0]), 0.01)
    assert stored[-1, 0] == pytest.approx(30.0)


def test_sea_state_ok_full_horizon(tmp_path):
    """The fully compensable sea state over its whole 30 s: exit 0, every limit kept.

    (Fast: exact inversion keeps every limit, so no NLP is solved.)
    """
    path = PROBLEMS_DIR / "sea_state_model_scale_ok.toml"
    prob = problem.load_problem(path)
    out = tmp_path / "full"
    assert run_problem_cli(path, out, None) == 0
    report = check_outputs(path, out, prob.duration)
    assert report["compensated"] is True
    assert math.isclose(report["problem"]["duration_s"], 30.0)
    assert all(v["max"] < 1e-6 for v in report["residual"].values())
    # the upper pose the setpoints produce (FK at 1 kHz) holds still to within 0.05 mm
    gate = report["setpoints"]["gate_residual"]
    assert max(gate[k]["max"] for k in ("x_mm", "y_mm", "z_mm")) < 0.05

"""The robustness corpus and the planner's answers to hard starts.

* The fast subset of ``problems/robustness/generate.py`` (10 cases, 5-8 s, every family)
  planned through ``stewart_plan.pipeline`` and checked by
  ``stewart_plan.robustness.independent_check``: no exit 2, no limit broken, no NaN,
  plan.csv and report.json written.
* The independent check itself: its finite differences against exact derivatives
  (smooth, and with jerk jumps at the knots, as the planner's deviation has), and each
  of its findings on a plan broken on purpose.
* Problem files through the pipeline: auto initial from a fast-moving start and from an
  out-of-reach one, a receding horizon starting out of reach, ``initial = "home"``
  compensated after the transition, and setpoints that do or do not follow the plan.
"""
from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import pytest

from stewart_plan import pipeline, smoothing
from stewart_plan.cli import main
from stewart_plan.problem import load_problem
from stewart_plan import robustness as R
from stewart_plan.robustness import (fd_rates, family_rows, independent_check, load_generator,
                                     run_case)
from helpers import spy_window_solves, write

GEN = load_generator()


def strict_json(path: Path):
    """Parse ``path``, refusing NaN and infinity (which Python's json would accept)."""
    def refuse(c):
        raise AssertionError(f"{path} holds {c}")
    return json.loads(path.read_text(), parse_constant=refuse)


# --------------------------------------------------------------------------- the corpus

def test_generator_is_seeded_and_covers_every_family(tmp_path):
    a = GEN.write_corpus(tmp_path / "a", seed=3)
    b = GEN.write_corpus(tmp_path / "b", seed=3)
    c = GEN.write_corpus(tmp_path / "c", seed=4, subset=["long"])
    assert len(a) >= 100
    assert {GEN.family_of(p) for p in a} == set(GEN.FAMILIES)
    assert [p.name for p in a] == [p.name for p in b]
    for p in a:   # same seed, same bytes (problems and logs)
        assert p.read_bytes() == (tmp_path / "b" / p.name).read_bytes()
    logs = sorted((tmp_path / "a").glob("*.csv"))
    assert logs and all(f.read_bytes() == (tmp_path / "b" / f.name).read_bytes() for f in logs)
    # another seed: other draws
    assert [p.name for p in c] == [p.name for p in a if GEN.family_of(p) == "long"]
    assert any(p.read_bytes() != (tmp_path / "a" / p.name).read_bytes() for p in c)
    with pytest.raises(ValueError, match="nosuch"):
        GEN.write_corpus(tmp_path / "d", subset=["nosuch"])


def test_generated_logs_start_mid_motion_and_span_the_envelope(tmp_path):
    """Logs are in the base-CSV format at 100 Hz, move at t = 0, and range from inside
    the single-DOF envelope to far beyond it (ratio from the envelope computed here)."""
    paths = GEN.write_corpus(tmp_path, subset=["log"])
    env = GEN.envelope()
    ratios = []
    for p in paths:
        prob = load_problem(p)
        base = prob.base_trajectory()
        assert np.max(np.abs(base.rate[0])) > 1e-3           # moving at t = 0
        log = tmp_path / p.with_suffix(".csv").name
        assert log.read_text().splitlines()[0] == "t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg"
        data = np.loadtxt(log, delimiter=",", skiprows=1)
        np.testing.assert_allclose(np.diff(data[:, 0]), 0.01, atol=1e-9)
        scale = np.array([1e3] * 3 + [1.0] * 3) / np.array([env[d] for d in GEN.DOFS])
        ratios.append(np.max(np.abs(data[:, 1:] - data[:, 1:].mean(axis=0)) * scale))
    assert min(ratios) < 0.5 and max(ratios) > 1.5, ratios
    assert sum(load_problem(p).initial == "home" for p in paths) >= 3


def test_quick_corpus_plans_every_case_within_every_limit(tmp_path, kin):
    """The fast subset (every family): no exit 2, no limit broken by the independent
    check, no NaN, plan.csv and report.json written through the pipeline."""
    paths = GEN.write_corpus(tmp_path / "corpus", subset="quick")
    assert {GEN.family_of(p) for p in paths} == set(GEN.FAMILIES)
    t0 = time.perf_counter()
    rows = []
    kins = {kin.platform.fingerprint(): kin}
    for p in paths:
        out = tmp_path / "out" / p.stem
        res = run_case(p, kins, out)
        r = res.row
        rows.append(r)
        assert r["exit_code"] in (0, 1), (p.name, r["error"])
        assert r["no_plan"] == 0, (p.name, r["error"])
        assert res.check["breaks"] == [], (p.name, res.check["breaks"])
        assert res.check["nan"] == [], (p.name, res.check["nan"])
        assert res.check["base_error"] <= 1e-9
        assert res.check["ik_crosscheck_m"] < 1e-9
        rep = strict_json(out / "report.json")
        assert rep["solver"]["status"] == r["status"]
        assert rep["solver"]["initial"]["used"] in ("reference", "optimized", "home")
        data = np.loadtxt(out / "plan.csv", delimiter=",", skiprows=1)
        # poses, base poses, strokes, forces, powers, the poses' rates and accelerations
        assert data.shape == (r["knots"], 55) and np.all(np.isfinite(data))
    wall = time.perf_counter() - t0
    assert wall < 120, f"the quick corpus took {wall:.0f} s"
    fam = {r["family"]: r for r in family_rows(rows)}
    assert fam["all"]["cases"] == len(paths) and fam["all"]["exit2"] == 0
    assert sum(fam[f]["cases"] for f in GEN.FAMILIES) == len(paths)


def test_receding_window_lost_from_the_last_plan_starts_from_riding_the_base(
        tmp_path, monkeypatch):
    """A 6-DOF log at 4x the envelope in 5 s windows: the sixth window's coarse solve,
    started from the fifth window's plan and its share of riding the base over the new
    stretch, meets a pose near the singularity guard that no linearisation leads out of,
    and ends beyond a limit (lost); the window then starts again from riding the base,
    before any SQP on every knot from the lost plan, and converges.  Every window
    converges (no plan rides the base at home), the plan keeps every limit by the
    independent check, and the penalty of the lost start does not run away (its QPs
    finish within their iterations)."""
    coarse, fine = spy_window_solves(monkeypatch)
    path = GEN.write_corpus(tmp_path, subset=["receding__log_level4_w5"])[0]
    res = run_case(path)
    s = res.result.plan.solver
    assert res.row["exit_code"] == 1 and not res.result.compensated  # out of reach in places
    assert s.success and s.fallback is None, s.text
    assert set(s.window_answers) == {"sqp"} and s.windows_not_converged == 0
    assert res.check["breaks"] == [] and res.check["nan"] == []
    # one coarse solve per window and one more for each lost one; one SQP on every knot
    # per window, none of them failed
    lost = [c.status for c in coarse if c.lost]
    assert lost and len(coarse) == len(s.window_answers) + len(lost), coarse
    assert "QP_Maximum_Iterations_Exceeded" not in lost
    assert fine == ["Solve_Succeeded"] * len(s.window_answers), fine
    assert s.coarse.windows == len(s.window_answers)


# --------------------------------------------------------------------------- the check

def test_fd_rates_match_exact_derivatives_within_their_tolerance():
    """A smooth length: the finite differences are within the estimated truncation error
    of the exact rates, and that estimate is close (not vacuous)."""
    h = 0.01
    t = np.arange(0, 3 + 1e-9, h)
    w = np.array([2.0, 3.0, 5.0, 7.0, 11.0, 13.0])
    l = 0.5 + 0.05 * np.sin(w * t[:, None] + 0.3)
    v_ex = 0.05 * w * np.cos(w * t[:, None] + 0.3)
    a_ex = -0.05 * w**2 * np.sin(w * t[:, None] + 0.3)
    v, a, tv, ta = fd_rates(l, h)
    assert np.all(np.abs(v - v_ex) <= tv) and np.all(np.abs(a - a_ex) <= ta)
    # the tolerance is the truncation error's size: at most ~the factor times the bound
    assert tv.max() <= 2.5 * h**2 / 3 * 0.05 * w.max()**3
    assert ta.max() <= 5 * 11 * h**2 / 12 * 0.05 * w.max()**4
    assert np.abs(v - v_ex).max() > 0.1 * tv.max()


@pytest.mark.parametrize("block", [3, 4, 7])
def test_fd_rates_cover_jerk_jumps_at_knots(rng, block):
    """A length whose jerk is piecewise constant over ``block`` knots with random jumps
    at knots (the planner's deviation spline; 3 knots = its default 30 ms control
    interval): the FD errors stay within the tolerance at every knot, and they are
    large enough that a plain 1 % margin of the limits would not cover them."""
    h = 0.01
    K = 400
    jerk = np.repeat(rng.uniform(-20, 20, (K // block + 1, 6)), block, axis=0)[:K - 1]
    l = np.empty((K, 6)); v = np.empty((K, 6)); a = np.empty((K, 6))
    l[0], v[0], a[0] = 0.5, 0.05, 0.5
    for k in range(K - 1):       # exact integration of the piecewise-constant jerk
        j = jerk[k]
        l[k + 1] = l[k] + v[k] * h + a[k] * h**2 / 2 + j * h**3 / 6
        v[k + 1] = v[k] + a[k] * h + j * h**2 / 2
        a[k + 1] = a[k] + j * h
    fv, fa, tv, ta = fd_rates(l, h)
    assert np.all(np.abs(fv - v) <= tv + 1e-12)
    assert np.all(np.abs(fa - a) <= ta + 1e-9)
    assert np.abs(fa - a).max() > 0.02                    # m/s^2: 2 % of 1000 mm/s^2
    # and the tolerance is of the error's size, not a blanket allowance
    assert ta.max() < 6 * np.abs(fa - a).max()


@pytest.fixture(scope="module")
def sea_plan(tmp_path_factory):
    """A planned 1:10 sea (Hs 2 m) of the quick corpus, its problem and its check."""
    folder = tmp_path_factory.mktemp("sea")
    path = next(p for p in GEN.write_corpus(folder, subset="quick")
                if p.stem == "sea__hs2_tp9_h90")
    res = run_case(path)
    assert res.check["breaks"] == []
    return res.result.problem, res.result.plan


def _broken(check):
    return {(b["limit"], b["leg"]) for b in check["breaks"]}


def test_independent_check_finds_a_stroke_and_joint_break(sea_plan, kin):
    problem, plan = sea_plan
    upper = plan.upper.copy()
    upper[100:110, 2] += 0.2                        # 200 mm up: every leg past its end
    chk = independent_check(problem, dataclasses.replace(plan, upper=upper), kin)
    assert {("stroke_max", i) for i in range(1, 7)} <= _broken(chk)
    upper = plan.upper.copy()
    upper[200:203, 0] += 0.25                       # 250 mm sideways: joints past 24.25 deg
    chk = independent_check(problem, dataclasses.replace(plan, upper=upper), kin)
    assert any(lim in ("psi", "gamma") for lim, _ in _broken(chk)), chk["breaks"]


def test_independent_check_finds_speed_and_accel_from_the_poses_alone(sea_plan, kin):
    """The planner's leg velocities are not used: a fast oscillation added to the poses
    (rates left as planned) breaks speed and acceleration by finite differences."""
    problem, plan = sea_plan
    t = plan.t
    upper = plan.upper.copy()
    upper[:, 2] += 0.002 * np.sin(2 * np.pi * 12.5 * t)    # 2 mm at 12.5 Hz: 157 mm/s
    chk = independent_check(problem, dataclasses.replace(plan, upper=upper), kin)
    assert {"speed", "accel"} <= {b["limit"] for b in chk["breaks"]}
    assert chk["worst"]["speed"] > 20                     # mm/s over the limit


def test_independent_check_finds_base_drift_nan_and_a_clean_plan(sea_plan, kin):
    problem, plan = sea_plan
    chk = independent_check(problem, plan, kin)
    assert chk["breaks"] == [] and chk["nan"] == []
    assert all(w < 0 for w in chk["worst"].values()), chk["worst"]
    base = plan.base.copy()
    base[50, 5] += 1e-6
    chk = independent_check(problem, dataclasses.replace(plan, base=base), kin)
    assert [b["limit"] for b in chk["breaks"]] == ["base"]
    upper = plan.upper.copy()
    upper[7, 1] = np.nan
    chk = independent_check(problem, dataclasses.replace(plan, upper=upper), kin)
    assert chk["nan"] == ["upper"]


# ------------------------------------------------------------------------ hard-start paths

#: heave 30 mm at 3 s and pitch 2 deg at 2.5 s from phase 0: the base moves fast at
#: t = 0 (63 mm/s of heave) but every limit holds there
FAST_START = """
[base]
kind = "sines"
duration_s = 3.0
[[base.sines]]
dof = "z"
amplitude_mm = 30
period_s = 3.0
[[base.sines]]
dof = "ry"
amplitude_deg = 2
period_s = 2.5
[planner]
dt_s = 0.01
"""

#: heave 100 mm at 4 s from its crest: at t = 0 the legs would need -23 mm of stroke
OUT_OF_REACH = """
[base]
kind = "sines"
duration_s = 4.0
[[base.sines]]
dof = "z"
amplitude_mm = 100
period_s = 4.0
phase_deg = 90
[planner]
dt_s = 0.01
{extra}
"""

#: heave 20 mm and roll 2 deg, within the envelope, started from home while moving
HOME_START = """
[base]
kind = "sines"
duration_s = 4.0
[[base.sines]]
dof = "z"
amplitude_mm = 20
period_s = 4.0
phase_deg = 30
[[base.sines]]
dof = "rx"
amplitude_deg = 2
period_s = 5.0
phase_deg = 60
[planner]
dt_s = 0.01
initial = "home"
"""

#: a slow roll over an offset base, from home: its setpoints once reached knots 0.32 s late
LATE_SETPOINTS = """
[base]
kind = "sines"
duration_s = 5.0
offset_mm_deg = [0.84, 3.92, -1.85, -0.60, -0.32, -1.12]
[[base.sines]]
dof = "rx"
amplitude_deg = 1.879
period_s = 10.77
phase_deg = 234.3
[planner]
initial = "home"
"""


def _plan_cli(tmp_path, text, name):
    f = write(tmp_path, text, name + ".toml")
    out = tmp_path / name
    rc = main(["plan", str(f), "-o", str(out), "--quiet"])
    return rc, strict_json(out / "report.json"), load_problem(f)


def _check_plan_file(problem, out: Path, kin):
    """The independent check on the plan as ``plan.csv`` holds it: poses re-planned only
    by reading, rounded to 12 digits."""
    res = pipeline.plan_problem(problem, kin, with_baseline=False)
    data = np.loadtxt(out / "plan.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 13:19], res.plan.legs.stroke * 1e3, atol=1e-6)
    return res, independent_check(problem, res.plan, kin)


def test_auto_initial_from_a_fast_moving_feasible_start_uses_the_reference(tmp_path, kin):
    rc, rep, problem = _plan_cli(tmp_path, FAST_START, "fast")
    base = problem.base_trajectory()
    assert abs(base.rate[0, 2]) > 0.05                   # 63 mm/s of heave at t = 0
    assert rep["solver"]["initial"]["mode"] == "auto"
    assert rep["solver"]["initial"]["used"] == "reference"
    assert rep["transition"] is None
    assert rc == 0 and rep["compensated"] is True and rep["feasible"] is True
    res, chk = _check_plan_file(problem, tmp_path / "fast", kin)
    assert chk["breaks"] == []
    np.testing.assert_allclose(res.plan.upper[0], problem.reference_pose, atol=1e-9)


@pytest.mark.parametrize("extra", ["", "horizon_s = 2.0\nstep_s = 1.0"],
                         ids=["single_shot", "receding"])
def test_auto_initial_from_an_out_of_reach_start_is_optimized(tmp_path, kin, extra):
    """Out of reach at t = 0: the planner chooses the start (no exit 2), keeps every
    limit by the independent check, exits 1 and counts the transition as partial."""
    rc, rep, problem = _plan_cli(tmp_path, OUT_OF_REACH.format(extra=extra), "reach")
    init = rep["solver"]["initial"]
    assert init["mode"] == "auto" and init["used"] == "optimized"
    assert "stroke" in init["reason"] and "mm" in init["reason"]
    assert rc == 1 and rep["feasible"] is True and rep["compensated"] is False
    tr = rep["transition"]
    assert tr["from"] == "optimized" and tr["counted_as_partial"] is True
    assert tr["t_start_s"] == 0.0
    res, chk = _check_plan_file(problem, tmp_path / "reach", kin)
    assert chk["breaks"] == [] and chk["nan"] == []
    # the chosen start is in reach: the stroke the reference needed (-23 mm) is not used
    assert res.plan.legs.stroke[0].min() >= 0
    assert res.plan.residual[0, 2] > 0.01     # the top gives way (upwards) at t = 0


#: from home under a base held 100 mm up: the stroke (about +-76 mm) never reaches the
#: reference, so the move from home lasts the whole horizon
HOME_NEVER_REACHED = """
[base]
kind = "rest"
duration_s = 1.0
offset_mm_deg = [0, 0, 100, 0, 0, 0]
[planner]
initial = "home"
"""


def test_a_move_from_home_that_never_ends_is_counted(tmp_path, kin, capsys):
    rc, rep, problem = _plan_cli(tmp_path, HOME_NEVER_REACHED, "never")
    tr = rep["transition"]
    assert tr["from"] == "home" and tr["t_end_s"] == pytest.approx(rep["problem"]["duration_s"])
    # nothing follows the move: the residual is the whole horizon's, so it counts
    assert tr["counted_as_partial"] is True
    assert rep["residual"]["z_mm"]["max"] == pytest.approx(tr["residual"]["z_mm"]["max"])
    assert rep["residual"]["z_mm"]["max"] > 20
    assert rc == 1 and rep["compensated"] is False and rep["feasible"] is True
    assert rep["within_spec_pct"]["within"] is False
    main(["plan", str(tmp_path / "never.toml"), "-o", str(tmp_path / "never")])
    out = capsys.readouterr().out
    assert "reported apart" not in out and "PARTIAL" in out


def test_home_initial_compensated_after_the_transition_exits_0(tmp_path, kin):
    rc, rep, problem = _plan_cli(tmp_path, HOME_START, "home")
    assert rep["solver"]["initial"]["used"] == "home"
    tr = rep["transition"]
    assert tr is not None and tr["from"] == "home" and tr["counted_as_partial"] is False
    assert 0 < tr["t_end_s"] < 2.0
    assert any(v["partial"] for v in tr["residual"].values())   # it does move to the ref.
    assert rc == 0 and rep["compensated"] is True and rep["feasible"] is True
    # the share within spec covers what the residual covers: all of it, as compensated says
    assert rep["within_spec_pct"]["within"] is True
    assert rep["within_spec_pct"]["overall"] == pytest.approx(100.0)
    res, chk = _check_plan_file(problem, tmp_path / "home", kin)
    assert chk["breaks"] == []
    # at t = 0 the legs are at mid-stroke (home on the base), after it on the reference
    np.testing.assert_allclose(res.plan.legs.stroke[0], problem.platform.stroke / 2, atol=1e-6)
    after = res.plan.t > tr["t_end_s"]
    assert np.abs(res.plan.residual[after]).max() < 1e-5


@pytest.fixture(scope="module")
def late_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("late")
    f = write(tmp, LATE_SETPOINTS, "late.toml")
    out = tmp / "out"
    rc = main(["run", str(f), "-o", str(out), "--no-figures", "--quiet"])
    return rc, strict_json(out / "report.json"), load_problem(f), out


def test_late_setpoints_problem_now_follows_the_plan(late_run):
    rc, rep, _, out = late_run
    tr = rep["setpoints"]["tracking"]
    assert tr["follows_plan"] is True
    assert tr["max_lateness_s"] == 0 and tr["late_knots"] == 0
    assert tr["max_stroke_error_mm"] <= tr["tolerance"]["stroke_mm"]
    assert rep["feasible"] is True and rc == 0
    meta = strict_json(out / "setpoints.json")
    assert meta["feasible"] is True


def _lagging(real, shift_m=0.0, late_s=0.0):
    """The real smoother, then its strokes shifted and/or its knots reported late."""
    def smooth(platform, knots, *args, **kw):
        sp = real(platform, knots, *args, **kw)
        lateness = sp.lateness.copy()
        if late_s:
            lateness[lateness.size // 2] = late_s
        return dataclasses.replace(sp, stroke=sp.stroke + shift_m, lateness=lateness)
    return smooth


def test_gate_tracking_flags_a_shifted_stroke_and_a_late_knot(tmp_path, kin):
    problem = load_problem(write(tmp_path, LATE_SETPOINTS))
    pr = pipeline.plan_problem(problem, kin, with_baseline=False)
    knots = smoothing.KnotStates.from_leg_states(pr.plan.t, pr.plan.legs)
    sp = smoothing.smooth(problem.platform, knots, rate_hz=1000)

    def gate(s):
        t, upper = pipeline.setpoint_pose(kin, problem, pr.plan, s)
        return pipeline.gate_tracking(t, upper, pr.plan, s)

    ok = gate(sp)
    assert ok.follows_plan is True
    shifted = gate(dataclasses.replace(sp, stroke=sp.stroke + 0.2e-3))    # 0.2 mm
    assert shifted.follows_plan is False
    assert shifted.max_stroke_error == pytest.approx(0.2e-3, abs=1e-6)           # m
    assert shifted.pose_error_max[2] > 0.1e-3
    assert shifted.to_report()["max_stroke_error_mm"] == pytest.approx(0.2, abs=1e-3)
    lateness = sp.lateness.copy()
    lateness[10] = 0.05
    late = gate(dataclasses.replace(sp, lateness=lateness))
    assert late.follows_plan is False and late.max_lateness_s == 0.05
    assert late.late_knots == 1
    within = sp.lateness.copy()
    within[10] = 0.5 * pipeline.LAG_TOLERANCE_S
    assert gate(dataclasses.replace(sp, lateness=within)).follows_plan is True


def test_run_exits_1_on_lagging_setpoints_unless_allowed(tmp_path, monkeypatch):
    monkeypatch.setattr(smoothing, "smooth", _lagging(smoothing.smooth, late_s=0.05))
    f = write(tmp_path, LATE_SETPOINTS)
    out = tmp_path / "out"
    assert main(["run", str(f), "-o", str(out), "--no-figures", "--quiet"]) == 1
    rep = strict_json(out / "report.json")
    assert rep["setpoints"]["tracking"]["follows_plan"] is False
    assert rep["feasible"] is True and rep["compensated"] is True
    out2 = tmp_path / "out2"
    assert main(["run", str(f), "-o", str(out2), "--no-figures", "--quiet",
                 "--allow-lag"]) == 0
    rep2 = strict_json(out2 / "report.json")
    assert rep2["setpoints"]["tracking"]["follows_plan"] is False


def test_bench_cli_robustness_section_writes_rows(tmp_path, capsys, monkeypatch):
    """``stewart-plan bench --only robustness --quick --json``: case rows, family rows and
    the text table (two quick cases here, to stay fast)."""
    real = GEN.write_corpus
    monkeypatch.setattr(GEN, "write_corpus",
                        lambda folder, seed=0, subset=None: real(folder, seed, subset)[:2])
    out = tmp_path / "bench.json"
    assert main(["bench", "--quick", "--only", "robustness", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "[robustness]" in text and "notable cases" in text
    rows = strict_json(out)["results"]["robustness"]
    cases = [r for r in rows if r["kind"] == "case"]
    fams = {r["family"]: r for r in rows if r["kind"] == "family"}
    assert len(cases) == 2 and fams["all"]["cases"] == 2
    assert all(r["exit_code"] in (0, 1) and r["breaks"] == 0 for r in cases)
    assert fams["all"]["exit0"] + fams["all"]["exit1"] == 2


def test_retime_counts_a_slow_case_at_the_median_of_its_solves(tmp_path, monkeypatch):
    """:func:`robustness.retime` solves the cases over its threshold again, each pass after
    the last, and counts each at the median of its runs; the rest keep their one solve;
    a repeat whose plan differs is flagged (and listed among the notable cases)."""
    paths = GEN.write_corpus(tmp_path, subset="quick")[:3]
    kins = {}
    rows = [R.run_case(p, kins, setpoints=False).row for p in paths]
    solved = [r for r in rows if r["solve_s"] > 0]
    assert solved
    first = {r["case"]: r["solve_s"] for r in rows}
    order = []
    real = R.run_case

    def timed(path, kin_cache=None, outdir=None, setpoints=None):
        order.append(Path(path).name)
        return real(path, kin_cache, outdir, setpoints)
    monkeypatch.setattr(R, "run_case", timed)
    slowest = max(solved, key=lambda r: r["solve_ms_per_knot"])
    above = min(r["solve_ms_per_knot"] for r in solved) - 1e-12
    R.retime(rows, paths, kins, above_ms=above, times=2)
    names = [r["case"] for r in solved]
    assert order == names + names                    # pass after pass
    for r in rows:
        if r["case"] in names:
            runs = r["solve_s_runs"]
            assert len(runs) == 3 and runs[0] == first[r["case"]]
            assert r["solve_s"] == float(np.median(runs))
            assert r["solve_ms_per_knot"] == 1e3 * r["solve_s"] / r["knots"]
            assert not r.get("repeat_differs")
        else:
            assert "solve_s_runs" not in r and r["solve_s"] == first[r["case"]]
    # a repeat that plans otherwise is a defect, and says so
    monkeypatch.setattr(R, "run_case", lambda *a, **k: type("C", (), {
        "row": dict(slowest, status="Maximum_Iterations_Exceeded")})())
    again = [dict(slowest)]
    R.retime(again, paths, kins, above_ms=0.0, times=1)
    assert again[0]["repeat_differs"] == 1
    assert "a repeat's plan differs" in R.notable([dict(again[0], kind="case")])[0]["why"]


def test_run_case_rows_for_bad_input_and_a_crash(tmp_path, monkeypatch):
    """Exit 2 (bad input) and an exception inside the planner are recorded as rows, not
    raised, so one case cannot stop the corpus; both count as defects."""
    bad = write(tmp_path, "[planner]\ndt = 0.01\n", "sea__bad.toml")
    row = run_case(bad).row
    assert row["exit_code"] == 2 and "[planner] dt" in row["error"] and row["family"] == "sea"
    ok = write(tmp_path, FAST_START, "log__ok.toml")

    def boom(*a, **k):
        raise RuntimeError("boom")
    monkeypatch.setattr(pipeline, "plan_problem", boom)
    row = run_case(ok).row
    assert row["no_plan"] == 1 and row["status"] == "crash: RuntimeError"
    assert "boom" in row["error"]
    fam = {r["family"]: r for r in family_rows([row])}
    assert fam["log"]["no_plan"] == 1


def test_local_screens_solve_the_screens_qp_to_its_tolerance(tmp_path):
    """A screen that adds a few rows is solved around them only (the last step held
    elsewhere): on quick-corpus cases where that happens, the local step keeps every
    linearised row the whole QP keeps, and its model cost is above the exact optimum's
    by no more than twice the whole QP's own excess (both solved to the SQP's tolerance
    there, 1e-2, where the whole QP's model cost lies up to 11 % above the exact
    optimum's), plus 1e-2 of it.  And the locality itself:
    with the last step exact (its QP, without the new rows, solved to 1e-8), the local
    step solved to 1e-8 is within 1e-3 of the step from the whole QP's exact step, or
    1 um where the step is under a millimetre (measured 1e-5 on steps of 5-13 mm, 0.8 um
    on a 0.4 mm step; with 0.1-0.3 s instead of the 1 s of SQPSettings.local_pad_s, 2 mm
    on a 90 mm step,
    which fails.  At 1e-2 a flat
    model's answers scatter more: on log__level2.5_home the whole QP's lies 58 % of the
    step from its exact one)."""
    import stewart_plan.planner.sqp as sqp
    from stewart_plan import bandqp
    seen = []
    real = sqp.SQPSolve.local_screen

    def spy(self, args, kw, ids):
        got = real(self, args, kw, ids)
        if got is not None:
            whole = bandqp.solve(*args, **dict(kw, info={}))
            tight = dict(kw, tol=1e-8, info={})
            exact = bandqp.solve(*args, **tight)[0]
            old = np.isin(ids, self.z_prev[0])
            reg = kw["reg"]
            prev = bandqp.solve(args[0], args[1], args[2][old], args[3][old], args[4][old],
                                args[5][old], args[6],
                                **dict(tight, reg=None if reg is None else reg[old]))[0]
            kept = self.screen_dx
            self.screen_dx = prev
            try:
                local_exact = real(self, args, dict(tight, info={}), ids)[0]
            finally:
                self.screen_dx = kept
            seen.append((args, got[0], whole[0], local_exact, exact))
        return got

    sqp.SQPSolve.local_screen = spy
    try:
        for path in GEN.write_corpus(tmp_path, subset="quick"):
            if path.stem in ("log__level2.5_home", "limits__tight_sea_hs1"):
                assert run_case(path).check["breaks"] == []
    finally:
        sqp.SQPSolve.local_screen = real
    assert len(seen) >= 2

    def model(args, v):
        # H from its band as a scipy sparse matrix (independent of bandqp.band_matvec)
        import scipy.sparse as sps
        Hb, q = args[0], args[1]
        n = v.size
        lower = sps.diags([Hb[d, :n - d] for d in range(Hb.shape[0])],
                          [-d for d in range(Hb.shape[0])], shape=(n, n))
        H = lower + sps.triu(lower.T, k=1)
        return 0.5 * v @ (H @ v) + q @ v

    def violation(args, v):
        c0, Ar, lo, hi = args[2:6]
        av = np.einsum("rw,rw->r", Ar, v[np.minimum(c0[:, None] + np.arange(Ar.shape[1]),
                                                     v.size - 1)])
        return max(float(np.max(lo - av, initial=0.0)), float(np.max(av - hi, initial=0.0)))

    for args, local, whole, local_exact, exact in seen:
        assert violation(args, local) <= violation(args, whole) + 1e-6
        best = model(args, exact)
        assert model(args, local) - best <= 2 * (model(args, whole) - best) + 1e-2 * abs(best)
        assert np.abs(local_exact - exact).max() <= max(1e-3 * np.abs(exact).max(), 1e-6)


# --------------------------------------------------------------------------- coarse start

def test_a_hard_case_plans_on_the_coarse_knots_first_and_lands_on_the_same_plan(tmp_path, kin):
    """A 6-DOF log 4x beyond the envelope: the SQP first solves on one knot per control
    interval (every third knot), then on every knot from that plan; its start is free
    (out of reach), so the coarse solve begins one level coarser still, on a spline of
    twice the interval (every sixth knot).  The answer keeps every limit by the
    independent check, is the plan of the SQP on every knot from the start
    (``coarse_start = false``) to well under a millimetre at no higher cost, and the
    solve on every knot needs fewer iterations from it; the report says so, and its
    totals hold the coarse solves' effort."""
    path = GEN.write_corpus(tmp_path, subset=["log__level4_0"])[0]
    pr = load_problem(path).with_duration(6.0)
    res = pipeline.plan_problem(pr, kin, with_baseline=False)
    s, c = res.plan.solver, res.plan.solver.coarse
    K = res.plan.t.size
    assert res.report()["solver"]["initial"]["used"] == "optimized"
    assert c is not None and c.status in (
        "Solve_Succeeded", "every knot after one step from the coarser plan"), c
    assert c.knots == (K - 1) // 3 + 1 and c.iterations >= 3
    cc = c.coarser
    assert cc.status == "Solve_Succeeded" and cc.knots == (K - 1) // 6 + 1
    assert 3 <= cc.iterations < c.iterations
    assert s.success and s.iterations > c.iterations and s.solve_time_s >= c.solve_time_s
    assert res.report()["solver"]["coarse"] == c.to_report()
    assert not independent_check(pr, res.plan, kin)["breaks"]

    flat = dataclasses.replace(pr, planner=dataclasses.replace(pr.planner, coarse_start=False))
    ref = pipeline.plan_problem(flat, kin, with_baseline=False)
    assert ref.plan.solver.success and ref.plan.solver.coarse is None
    assert "coarse" not in ref.report()["solver"]
    d = np.abs(res.plan.upper - ref.plan.upper)
    assert d[:, :3].max() < 0.5e-3 and np.degrees(d[:, 3:].max()) < 0.5, d.max(axis=0)
    w = np.array([1e3] * 3 + [np.degrees(1.0)] * 3)      # deviation in mm and deg
    cost = [float(((r.plan.residual * w) ** 2).sum()) for r in (res, ref)]
    assert cost[0] <= cost[1] * (1 + 1e-4), cost
    assert s.iterations - c.iterations < ref.plan.solver.iterations


def test_the_coarse_level_stops_where_its_cost_no_longer_falls(tmp_path, kin):
    """A roll sine beyond the envelope from home: on the coarse knots the Gauss-Newton
    iterates creep along the curved bounds they hold, each step lowering the cost by
    about 5e-4 of itself.  The coarse level stops once three steps together have lowered
    it by less than ``coarse_stall_rel`` (2e-3): fewer coarse iterations than with that
    test off, and the solve on every knot lands on a plan as good: its deviation beyond
    the tolerance spec within 1e-3 in the weighted sum of squares, the DOFs without a
    band within 0.5 mm and 0.1 deg (inside the spec's band the deviation costs nothing,
    so the plan is not unique there), keeping every limit by the independent check."""
    from stewart_plan.planner.settings import SQPSettings
    path = GEN.write_corpus(tmp_path, subset=["random__r199"])[0]
    pr = load_problem(path).with_duration(8.0)
    off = dataclasses.replace(pr, planner=dataclasses.replace(
        pr.planner, sqp=SQPSettings(coarse_stall_rel=0.0)))
    res, ref = (pipeline.plan_problem(p, kin, with_baseline=False) for p in (pr, off))
    c, c_off = res.plan.solver.coarse, ref.plan.solver.coarse
    assert c.status == c_off.status == "Solve_Succeeded", (c, c_off)
    assert c.iterations < c_off.iterations and c.qp_iterations < c_off.qp_iterations
    assert res.exit_code == ref.exit_code
    assert not independent_check(pr, res.plan, kin)["breaks"]
    band = np.asarray(pr.planner.dead_band)
    d = np.abs(res.plan.upper - ref.plan.upper)[:, band == 0]
    lin = (band == 0)[:3].sum()           # the unbanded translations come first
    assert 0 < lin < 3 and d[:, :lin].max() < 0.5e-3, d.max(axis=0)
    assert np.degrees(d[:, lin:].max()) < 0.1, d.max(axis=0)
    w = np.asarray(pr.planner.weights) * np.array([1e3] * 3 + [np.degrees(1.0)] * 3)
    cost = [float(((np.maximum(np.abs(r.plan.residual) - band, 0.0) * w) ** 2).sum())
            for r in (res, ref)]
    assert abs(cost[0] - cost[1]) <= 1e-3 * cost[1], cost


def test_an_easy_problem_goes_to_every_knot_after_one_coarse_step(kin):
    """The saturating-heave benchmark problem (5 SQP iterations on every knot): its first
    coarse step is taken whole and keeps the limits, so the SQP goes on to every knot
    from there instead of converging on the coarse knots first."""
    from stewart_plan import bench
    pr = bench.bench_problem(499 * 0.01)
    res = pipeline.plan_problem(pr, kin, with_baseline=False)
    c = res.plan.solver.coarse
    assert c is not None and c.status.startswith("easy") and c.iterations <= 3, c
    assert res.plan.solver.success
    assert not independent_check(pr, res.plan, kin)["breaks"]

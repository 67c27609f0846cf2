"""``stewart-plan operability``: the sweep file, records as Dask tasks, reliability.

The reliability tests use a real ``distributed.LocalCluster`` of 2 worker processes
and tiny records (2 s of model time, 12 records).  Each test is bounded in time by
``SIGALRM`` (:func:`_time_bound`).
"""
from __future__ import annotations

import csv
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from stewart_plan.cli import main
from stewart_plan.errors import StewartInputError
from stewart_plan.operability import SweepRecord, load_sweep, run_sweep
from stewart_plan.operability.outputs import RECORD_COLUMNS
from stewart_plan.operability.records import (FAILED, TIMING_FIELDS, comparable, problem_of,
                                              run_record)
from stewart_plan.operability.sweep import MAX_RECORDS

distributed = pytest.importorskip("distributed")

REPO = Path(__file__).resolve().parent.parent
VESSEL = REPO / "problems" / "operability" / "vessel.toml"
SCATTER = REPO / "problems" / "operability" / "scatter.csv"
#: the standard tiny sweep: 2 Hs x 2 Tp x 1 heading x 3 seeds = 12 records of 2 s; Hs 3 m
#: is beyond the envelope (partial plans, the slow records), Hs 1 m inside it, in every
#: seed with fixed (deterministic) amplitudes
SWEEP = """
[sweep]
problem = "vessel.toml"
hs_m = [1.0, 3.0]
tp_s = [8, 10]
heading_deg = [165]
seeds = [0, 1, 2]
duration_s = 2
scatter = "scatter.csv"
amplitudes = "deterministic"
"""
N_RECORDS = 12
LIMIT_S = 120


@pytest.fixture(autouse=True)
def _time_bound():
    """Fail a test that runs longer than LIMIT_S (a hung cluster must not hang CI)."""
    def boom(signum, frame):
        raise TimeoutError(f"test took longer than {LIMIT_S} s")
    old = signal.signal(signal.SIGALRM, boom)
    signal.alarm(LIMIT_S)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _sweep_dir(tmp: Path, text: str = SWEEP, problem_extra: str = "") -> Path:
    tmp.mkdir(parents=True, exist_ok=True)
    (tmp / "vessel.toml").write_text(VESSEL.read_text() + problem_extra)
    shutil.copy(SCATTER, tmp / "scatter.csv")
    (tmp / "sweep.toml").write_text(text)
    return tmp / "sweep.toml"


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    """The standard sweep run in this process (--workers 0): the reference."""
    tmp = tmp_path_factory.mktemp("serial")
    path = _sweep_dir(tmp)
    res = run_sweep(load_sweep(path), tmp / "out", workers=0, progress=False)
    assert res.computed == N_RECORDS and res.failed == 0
    return res


def _by_name(records):
    return {r.name: comparable(r.to_dict()) for r in records}


def _csv_rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


# --------------------------------------------------------------------------- the sweep file

def test_sweep_grid_and_tasks(tmp_path):
    sw = load_sweep(_sweep_dir(tmp_path))
    assert sw.n_records == N_RECORDS and sw.mode == "plan" and sw.duration_s == 2.0
    tasks = sw.records()
    assert len({t["name"] for t in tasks}) == N_RECORDS
    assert len({t["task_hash"] for t in tasks}) == N_RECORDS
    assert tasks[0]["name"] == "hs1_tp8_hd165_0"
    # a task is plain data: the problem travels as text, the overrides reach [base]
    p = problem_of(tasks[-1])
    assert p.duration == 2.0 and p.base.duration_s == 2.0
    assert math.isclose(p.spec[2], 1e-3)          # [spec] z_mm = 1 of vessel.toml
    json.dumps(tasks[0])


BAD = [
    ("[sweep]\nproblem = \"vessel.toml\"\nhs_m = [1]\ntp_s = [8]\ncolour = 1\n",
     "[sweep] colour"),
    ("[sweep]\nproblem = \"vessel.toml\"\nhs_m = [1, -1]\ntp_s = [8]\n", "[sweep] hs_m"),
    ("[sweep]\nproblem = \"vessel.toml\"\nhs_m = [1, 1]\ntp_s = [8]\n", "[sweep] hs_m"),
    ("[sweep]\nproblem = \"vessel.toml\"\nhs_m = [1]\ntp_s = [0.5]\n", "[sweep] tp_s"),
    ("[sweep]\nproblem = \"vessel.toml\"\nhs_m = [1]\ntp_s = [8]\nseeds = [1.5]\n",
     "[sweep] seeds"),
    ("[sweep]\nproblem = \"vessel.toml\"\nhs_m = [1]\ntp_s = [8]\nduration_s = 0\n",
     "[sweep] duration_s"),
    ("[sweep]\nproblem = \"vessel.toml\"\nhs_m = [1]\ntp_s = [8]\nduration_s = 4000\n",
     "[sweep] duration_s"),
    ("[sweep]\nproblem = \"vessel.toml\"\nhs_m = [1]\ntp_s = [8]\nmode = \"fast\"\n",
     "[sweep] mode"),
    ("[sweep]\nproblem = \"missing.toml\"\nhs_m = [1]\ntp_s = [8]\n", "[sweep] problem"),
    ("[sweep]\nhs_m = [1]\ntp_s = [8]\n", "[sweep] problem"),
    ("[sweep]\nproblem = \"vessel.toml\"\ntp_s = [8]\n", "[sweep] hs_m"),
    ("[sweep]\nproblem = \"vessel.toml\"\nhs_m = [1]\ntp_s = [8]\nheading_deg = [400]\n",
     "[sweep] heading_deg"),
    ("[sweep]\nproblem = \"vessel.toml\"\nhs_m = [1]\ntp_s = [8]\nscatter = \"nope.csv\"\n",
     "nope.csv"),
    # too many records: 40 x 40 x 20 x 2 = 64,000 > MAX_RECORDS
    ("[sweep]\nproblem = \"vessel.toml\"\n"
     f"hs_m = {[0.5 * (i + 1) for i in range(40)]}\ntp_s = {list(range(1, 31))}\n"
     f"heading_deg = {list(range(0, 200, 10))}\nseeds = [0, 1]\n", "[sweep]"),
    ("[other]\nx = 1\n", "other"),
]


@pytest.mark.parametrize("text,key", BAD, ids=[k + str(i) for i, (_, k) in enumerate(BAD)])
def test_bad_sweep_files_are_refused_with_file_and_key(tmp_path, text, key, capsys):
    path = _sweep_dir(tmp_path, text)
    with pytest.raises(StewartInputError) as exc:
        load_sweep(path)
    msg = str(exc.value)
    assert "\n" not in msg and key in msg and (str(path) in msg or "nope.csv" in msg), msg
    assert main(["operability", str(path), "-o", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_max_records_is_the_documented_bound():
    from stewart_plan.operability.sweep import SWEEP_KEYS
    assert MAX_RECORDS == 20_000
    for key, (_unit, _default, bound, meaning) in SWEEP_KEYS.items():
        assert bound and meaning, key


def test_problem_must_be_a_sea_state(tmp_path):
    path = _sweep_dir(tmp_path)
    (tmp_path / "vessel.toml").write_text("[base]\nkind = \"rest\"\n")
    with pytest.raises(StewartInputError, match=r"\[sweep\] problem.*sea_state"):
        load_sweep(path)


def test_bad_scatter_lines_are_named(tmp_path):
    path = _sweep_dir(tmp_path)
    (tmp_path / "scatter.csv").write_text("hs_m,tp_s,counts\n1,8,5\n1,8,3\n")
    with pytest.raises(StewartInputError, match=r"scatter.csv:3.*already on line 2"):
        load_sweep(path)
    (tmp_path / "scatter.csv").write_text("hs_m,tp_s,counts\n1,8,-5\n")
    with pytest.raises(StewartInputError, match=r"scatter.csv:2.*counts"):
        load_sweep(path)


# --------------------------------------------------------------------------- a record

def test_record_usage_and_residual_against_the_plan_itself(serial):
    """usage_<limit> and rms/max come from the feasibility report's margins; check them
    against the plan's own leg arrays and residual (computed here, independently)."""
    from stewart_plan.kinematics import Kinematics
    from stewart_plan.pipeline import plan_problem
    worst = min(serial.records, key=lambda r: r.within_spec)
    task = next(t for t in serial.sweep.records() if t["name"] == worst.name)
    rec = run_record(task)
    assert rec["status"] == "ok" and rec["feasible"]
    pb = problem_of(task)
    # under one BLAS thread, as run_record plans: a threaded BLAS sums in another order,
    # and on a flat valley of the cost the SQP's path (and its plan, by a few um) follows
    # the last digits
    from threadpoolctl import threadpool_limits
    with threadpool_limits(limits=1, user_api="blas"):
        pr = plan_problem(pb, Kinematics(pb.platform), with_baseline=False)
    plat = pb.platform
    S = plat.stroke
    D = pr.plan.legs.stroke
    assert rec["usage_stroke"] == pytest.approx(np.abs(D - S / 2).max() / (S / 2), abs=1e-9)
    assert rec["usage_speed"] == pytest.approx(
        np.abs(pr.check.trajectory.velocity).max() / plat.max_speed, abs=1e-9)
    assert rec["usage_psi"] == pytest.approx(
        np.abs(pr.check.trajectory.psi).max() / plat.psi_limit, abs=1e-9)
    res = pr.plan.residual
    assert rec["max_z_mm"] == pytest.approx(1e3 * np.abs(res[:, 2]).max(), rel=1e-9)
    assert rec["rms_z_mm"] == pytest.approx(1e3 * np.sqrt(np.mean(res[:, 2] ** 2)), rel=1e-3)
    tol = pb.spec
    ok = np.all(np.abs(res) <= np.maximum(tol, [1e-6] * 3 + [1e-5] * 3), axis=1)
    assert rec["within_spec_pct"] == pytest.approx(100 * ok.mean(), abs=100 / ok.size)
    assert 0 < rec["within_spec_pct"] < 100          # Hs 3 m: beyond the envelope
    assert comparable(run_record(task)) == comparable(rec)   # deterministic
    # the typed record is SI: m, rad and shares, of the same residual
    assert worst.max_z_m == pytest.approx(np.abs(res[:, 2]).max(), rel=1e-9)
    assert worst.max_ry_rad == pytest.approx(np.abs(res[:, 4]).max(), rel=1e-9)
    assert worst.within_spec == pytest.approx(ok.mean(), abs=1 / ok.size)
    assert worst.heading_rad == pytest.approx(math.radians(task["heading_deg"]))


def test_outputs_and_the_scatter_weighted_operability(serial, tmp_path):
    out = Path(serial.files.operability_csv).parent
    rows = _csv_rows(out / "operability.csv")
    assert list(rows[0]) == RECORD_COLUMNS and len(rows) == N_RECORDS
    table = _csv_rows(out / "operability_table.csv")
    assert len(table) == 4
    # the cell mean, recomputed from the per-record rows
    for c in table:
        mine = [float(r["within_spec_pct"]) * (r["feasible"] == "1") for r in rows
                if (r["hs_m"], r["tp_s"]) == (c["hs_m"], c["tp_s"])]
        assert float(c["within_spec_pct"]) == pytest.approx(np.mean(mine), rel=1e-9)
    # the overall operability from the scatter by the documented rule (docs/operability.md): each scatter row to
    # the smallest swept Hs >= its Hs and the nearest swept Tp; above the sweep: 0
    W = {(float(c["hs_m"]), float(c["tp_s"])): float(c["within_spec_pct"]) for c in table}
    body = [ln for ln in SCATTER.read_text().splitlines() if not ln.startswith("#")]
    assert body[0] == "hs_m,tp_s,counts"
    sc = np.array([[float(x) for x in ln.split(",")] for ln in body[1:]])
    total = 0.0
    for hs, tp, n in sc:
        hs_c = [h for h in (1.0, 3.0) if h >= hs]
        if hs_c:
            total += n * W[(min(hs_c), min((8.0, 10.0), key=lambda t: abs(t - tp)))]
    expected = total / sc[:, 2].sum()
    summary = json.loads((out / "operability.json").read_text())
    assert summary["operability_pct"] == pytest.approx(expected, rel=1e-9)
    assert summary["scatter"]["probability_beyond_sweep"] == pytest.approx(
        sc[sc[:, 0] > 3.0, 2].sum() / sc[:, 2].sum())
    assert (out / "operability_165.png").read_bytes()[:4] == b"\x89PNG"
    assert not (out / "operability_polar.png").exists()   # one heading: no polar plot


def _same_to_rounding(a, b, path=""):
    """``a`` and ``b`` (JSON data) are equal, their numbers to a relative 1e-15 (a value
    converted to SI and back may differ in its last bit)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), path
        for k in a:
            _same_to_rounding(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _same_to_rounding(x, y, f"{path}[{i}]")
    elif isinstance(a, float) and not isinstance(b, bool):
        assert b == pytest.approx(a, rel=1e-15, abs=0.0, nan_ok=True), path
    else:
        assert a == b, path


def test_the_typed_results_are_the_stored_records_and_the_summary_file(serial):
    """Each typed record is its stored JSON form field for field (and back, to the last
    bit of a converted number), holds every column of operability.csv, and the typed
    summary is operability.json."""
    from stewart_plan.operability.records import FILE_UNITS
    out = serial.files.operability_json.parent
    assert [r.name for r in serial.records] == [t["name"] for t in serial.sweep.records()]
    file_keys = {key: name for name, (key, _) in FILE_UNITS.items()}
    for r in serial.records:
        stored = json.loads((out / "records" / f"{r.name}.json").read_text())
        _same_to_rounding(stored, r.to_dict())
        assert repr(SweepRecord.from_dict(stored)) == repr(r)       # NaN as "nan" on disk too
        assert all(hasattr(r, file_keys.get(c, c)) for c in RECORD_COLUMNS)
        assert r.failed == (r.status in FAILED)
    _same_to_rounding(json.loads((out / "operability.json").read_text()),
                      serial.summary.to_report())


def test_a_stored_record_s_nan_strings_are_numbers_to_the_tables(serial):
    """A stored record writes a number not measured as "nan" (strict JSON): the typed
    record reads it as NaN, and the tables leave it out of the cell's mean, as they do
    the fresh record's NaN."""
    from stewart_plan.operability.outputs import cell_table
    out = serial.files.operability_json.parent
    name = serial.records[0].name
    stored = json.loads((out / "records" / f"{name}.json").read_text())
    stored["usage_push_force"] = "nan"
    typed = SweepRecord.from_dict(stored)
    assert math.isnan(typed.usage_push_force)
    fresh = dict(stored, usage_push_force=math.nan)
    cells = cell_table(serial.sweep, [stored])
    assert repr(cells) == repr(cell_table(serial.sweep, [fresh]))
    row = next(c for c in cells if c["records"] == 1)
    assert math.isnan(row["usage_push_force"]) and math.isfinite(row["usage_speed"])


def test_the_typed_records_and_summary_are_si(serial):
    """The typed record holds SI, the files their units: per record the z residual in m
    is operability.csv's mm / 1000, the rotation in rad its deg in rad, within spec a
    share of the CSV's %; the summary's operability a share of operability.json's %."""
    out = serial.files.operability_json.parent
    rows = _csv_rows(out / "operability.csv")
    assert len(rows) == len(serial.records)
    for r, row in zip(serial.records, rows):
        assert r.max_z_m == pytest.approx(float(row["max_z_mm"]) / 1000, rel=1e-9)
        assert r.rms_z_m == pytest.approx(float(row["rms_z_mm"]) / 1000, rel=1e-9)
        assert r.max_ry_rad == pytest.approx(math.radians(float(row["max_ry_deg"])), rel=1e-9)
        assert r.within_spec == pytest.approx(float(row["within_spec_pct"]) / 100, rel=1e-9)
        assert r.heading_rad == pytest.approx(math.radians(float(row["heading_deg"])))
        assert 0.0 <= r.within_spec <= 1.0
    assert max(r.max_z_m for r in serial.records) > 1e-4       # Hs 3 m: a residual
    doc = json.loads((out / "operability.json").read_text())
    s = serial.summary
    assert s.operability == pytest.approx(doc["operability_pct"] / 100, rel=1e-15)
    assert s.heading_rad == (math.radians(165.0),)
    assert list(serial.files) == ["operability.csv", "operability_table.csv",
                                  "operability.json", "operability_165.png"]
    assert dict(serial.files.items())["operability.json"] == serial.files.operability_json


def test_polar_plot_and_unweighted_summary_with_three_headings(tmp_path):
    text = SWEEP.replace("heading_deg = [165]", "heading_deg = [150, 165, 180]") \
        .replace("hs_m = [1.0, 3.0]", "hs_m = [1.0]").replace("tp_s = [8, 10]", "tp_s = [8]") \
        .replace("seeds = [0, 1, 2]", "seeds = [0]").replace("scatter = \"scatter.csv\"\n", "")
    res = run_sweep(load_sweep(_sweep_dir(tmp_path, text)), tmp_path / "out", workers=0,
                    progress=False)
    s = res.summary
    assert s.weighted_by.startswith("none")
    assert s.heading_rad == pytest.approx(np.radians([150.0, 165.0, 180.0]), rel=1e-15)
    assert set(s.to_report()["by_heading_pct"]) == {"150", "165", "180"}
    assert s.operability == pytest.approx(np.mean(s.by_heading))
    assert 0.0 <= s.operability <= 1.0
    assert list(res.files) == ["operability.csv", "operability_table.csv", "operability.json",
                               "operability_150.png", "operability_165.png",
                               "operability_180.png", "operability_polar.png"]
    for name in ("operability_150.png", "operability_165.png", "operability_180.png",
                 "operability_polar.png"):
        assert (tmp_path / "out" / name).read_bytes()[:4] == b"\x89PNG"


# --------------------------------------------------------------------------- on the cluster

def _children():
    """Our child processes, but multiprocessing's resource tracker (started with the
    first spawned process, it lives as long as this one)."""
    psutil = pytest.importorskip("psutil")
    out = set()
    for p in psutil.Process().children(recursive=True):
        try:
            if "resource_tracker" not in " ".join(p.cmdline()):
                out.add(p.pid)
        except psutil.Error:
            pass
    return out


def test_cluster_matches_serial_exactly_and_is_closed(serial, tmp_path):
    before = _children()
    path = _sweep_dir(tmp_path)
    res = run_sweep(load_sweep(path), tmp_path / "out", workers=2, progress=False)
    assert res.computed == N_RECORDS and res.failed == 0
    assert _by_name(res.records) == _by_name(serial.records)
    # the per-record table is identical but for the measured solve time
    a = _csv_rows(tmp_path / "out" / "operability.csv")
    b = _csv_rows(Path(serial.files.operability_csv))
    strip = [{k: v for k, v in r.items() if k not in TIMING_FIELDS} for r in a]
    assert strip == [{k: v for k, v in r.items() if k not in TIMING_FIELDS} for r in b]
    assert json.loads((tmp_path / "out" / "operability.json").read_text())["operability_pct"] \
        == json.loads(Path(serial.files.operability_json).read_text())["operability_pct"]
    # the LocalCluster's worker processes are gone
    deadline = time.time() + 10
    while _children() - before and time.time() < deadline:
        time.sleep(0.1)
    assert not (_children() - before)


def test_a_killed_worker_s_records_are_retried_and_the_sweep_completes(serial, tmp_path):
    from stewart_plan.operability import dask_client
    killed = {}

    def kill_one(rec, client):
        if killed:
            return
        proc = client.processing()
        addr = max(proc, key=lambda w: len(proc[w]))
        assert proc[addr], "no task left to lose"
        pid = client.run(os.getpid, workers=[addr])[addr]
        killed.update(addr=addr, pid=pid, keys=list(proc[addr]))
        os.kill(pid, signal.SIGKILL)

    path = _sweep_dir(tmp_path)
    with dask_client(2) as client:
        res = run_sweep(load_sweep(path), tmp_path / "out", client=client, progress=False,
                        on_record=kill_one)
        workers_now = set(client.scheduler_info()["workers"])
    assert killed and killed["addr"] not in workers_now      # it really died
    assert res.computed == N_RECORDS and res.failed == 0
    assert all(r.status == "ok" for r in res.records)
    lost = {k.split("stewart-plan-record-")[1].rsplit("-", 1)[0] for k in killed["keys"]}
    assert lost and lost <= {r.name for r in res.records}
    assert _by_name(res.records) == _by_name(serial.records)


def test_interrupted_sweep_resumes_without_recomputing(serial, tmp_path):
    path = _sweep_dir(tmp_path)
    out = tmp_path / "out"
    rdir = out / "records"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "stewart_plan", "operability", str(path),
                             "-o", str(out), "--workers", "2", "--quiet", "--no-figures"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        deadline = time.time() + 60
        while time.time() < deadline and proc.poll() is None:
            if rdir.is_dir() and len(list(rdir.glob("*.json"))) >= 3:
                break
            time.sleep(0.02)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err.decode()
    stored = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in rdir.glob("*.json")}
    assert 3 <= len(stored) < N_RECORDS, "the sweep was not interrupted midway"
    assert not (out / "operability.csv").exists()
    ran = []
    res = run_sweep(load_sweep(path), out, workers=2, resume=True, progress=False,
                    on_record=lambda rec, client: ran.append(rec["name"]))
    assert res.reused == len(stored) and res.computed == N_RECORDS - len(stored)
    assert sorted(ran) == sorted({r.name for r in res.records} -
                                 {n[:-5] for n in stored})
    for name, st in stored.items():                    # not written again
        p = rdir / name
        assert (p.stat().st_ino, p.stat().st_mtime_ns) == st
    assert _by_name(res.records) == _by_name(serial.records)
    # a second resume computes nothing, and starts no cluster
    again = run_sweep(load_sweep(path), out, workers=2, resume=True, progress=False)
    assert again.computed == 0 and again.reused == N_RECORDS


def test_a_failing_record_is_reported_not_fatal_on_a_scheduler(tmp_path, capsys):
    """Hs 20 m with a strict start ([planner] initial = "reference"): the start is out of
    reach, which only the planner finds, inside that record's task."""
    text = SWEEP.replace("hs_m = [1.0, 3.0]", "hs_m = [1.0, 20.0]") \
        .replace("seeds = [0, 1, 2]", "seeds = [0]")
    path = _sweep_dir(tmp_path, text)
    data = (tmp_path / "vessel.toml").read_text().replace("[planner]\n",
                                                          "[planner]\ninitial = \"reference\"\n")
    (tmp_path / "vessel.toml").write_text(data)
    from distributed import LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        code = main(["operability", str(path), "-o", str(tmp_path / "out"), "--scheduler",
                     cluster.scheduler_address, "--no-figures"])
    printed = capsys.readouterr().out
    assert code == 1
    rows = _csv_rows(tmp_path / "out" / "operability.csv")
    assert len(rows) == 4
    bad = [r for r in rows if r["hs_m"] == "20"]
    good = [r for r in rows if r["hs_m"] == "1"]
    assert {r["status"] for r in bad} == {"input_error"}
    assert all(r["within_spec_pct"] == "" for r in bad)
    assert {r["status"] for r in good} == {"ok"}
    rec = json.loads((tmp_path / "out" / "records" / "hs20_tp8_hd165_0.json").read_text())
    assert rec["status"] in FAILED and "out of reach" in rec["message"]
    assert "failed hs20_tp8_hd165_0: input_error" in printed
    table = _csv_rows(tmp_path / "out" / "operability_table.csv")
    assert all(c["failed"] == "1" and c["within_spec_pct"] == "" for c in table
               if c["hs_m"] == "20")


def test_cli_option_errors_exit_2(tmp_path, capsys):
    path = _sweep_dir(tmp_path)
    assert main(["operability", str(path), "--workers", "-1"]) == 2
    assert main(["operability", str(path), "--scheduler", "nohost"]) == 2
    assert main(["operability", str(path), "--scheduler", "tcp://h:1", "--workers", "2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 3 and "Traceback" not in err


def test_simulate_mode_record_is_the_closed_loop_of_stewart_plan_simulate(tmp_path):
    """mode = "simulate": the record is the causal controller's closed loop (the same
    numbers as stewart_plan.control.simulate on the record's problem)."""
    from stewart_plan.control.simulate import simulate
    text = SWEEP.replace("hs_m = [1.0, 3.0]", "hs_m = [3.0]").replace("tp_s = [8, 10]", "tp_s = [9]") \
        .replace("seeds = [0, 1, 2]", "seeds = [4]") + "mode = \"simulate\"\n"
    task = load_sweep(_sweep_dir(tmp_path, text)).records()[0]
    rec = run_record(task)
    assert rec["status"] == "ok" and rec["mode"] == "simulate", rec["message"]
    rep = simulate(problem_of(task), references=False).report()
    assert rec["within_spec_pct"] == rep["within_spec_pct"]["overall"]
    assert rec["feasible"] == rep["feasible"]
    assert rec["max_z_mm"] == rep["residual"]["z_mm"]["max"]
    m = rep["margins"]["speed"]
    assert rec["usage_speed"] == pytest.approx(1 - m["margin"] / m["bound"])


def test_docs_document_every_sweep_key_with_its_bound():
    from stewart_plan.operability.sweep import SWEEP_KEYS
    text = (REPO / "docs" / "keys.md").read_text(encoding="utf-8")
    section = text[text.index("## Sweep files"):text.index("## Vessel files")]
    for key, (_unit, _default, bound, _meaning) in SWEEP_KEYS.items():
        assert f"| `{key}` |" in section and bound in section, key
    assert f"{MAX_RECORDS:,}" in section


def test_a_tool_point_problem_s_records_and_summary_are_at_the_tool_point(tmp_path):
    """With [reference] tool_point_m the records' residual is the point's (recomputed
    here from the plan's upper poses) and operability.json names the point."""
    from scipy.spatial.transform import Rotation
    from stewart_plan.operability.outputs import operability_summary, cell_table
    from stewart_plan.pipeline import plan_problem
    text = VESSEL.read_text().replace('[reference]\nkind = "hold"',
                                      '[reference]\nkind = "hold"\ntool_point_m = [0.0, 0.0, 0.3]')
    assert "tool_point_m" in text
    path = _sweep_dir(tmp_path, SWEEP.replace("seeds = [0, 1, 2]", "seeds = [0]"), "")
    (tmp_path / "vessel.toml").write_text(text)
    sweep = load_sweep(path)
    task = next(t for t in sweep.records() if t["hs_m"] == 3.0)
    rec = run_record(task)
    assert rec["status"] == "ok"
    from threadpoolctl import threadpool_limits
    with threadpool_limits(limits=1, user_api="blas"):
        plan = plan_problem(problem_of(task), with_baseline=False).plan
    tip = plan.upper[:, :3] + Rotation.from_euler("XYZ", plan.upper[:, 3:]).apply([0, 0, 0.3])
    held = plan.reference[0, :3]
    assert rec["max_y_mm"] == pytest.approx(1e3 * np.abs(tip[:, 1] - held[1]).max(), rel=1e-9)
    typed = SweepRecord.from_dict(rec)
    summary = operability_summary(sweep, cell_table(sweep, [typed]), [typed])
    assert summary.tool_point_m == (0.0, 0.0, 0.3)
    assert summary.to_report()["tool_point_m"] == [0.0, 0.0, 0.3]
    plain = operability_summary(load_sweep(_sweep_dir(tmp_path / "plain")), [], [])
    assert plain.tool_point_m is None and "tool_point_m" not in plain.to_report()
# --------------------------------------------------------------------------- seas and headings

def _sea_of(problem):
    from stewart_plan.motion import SeaState
    m = problem.base
    while not isinstance(m, SeaState):
        m = m.motion
    return m


def test_records_default_to_rayleigh_and_replay_with_run(tmp_path):
    """A sweep without `amplitudes` draws Rayleigh amplitudes; the record stores the [base]
    keys it set, and the problem file with them (what `stewart-plan run` reads) is the
    record's sea state, bit for bit."""
    import tomllib
    path = _sweep_dir(tmp_path, SWEEP.replace('amplitudes = "deterministic"\n', ""))
    sw = load_sweep(path)
    assert sw.amplitudes == "rayleigh"
    task = sw.records()[4]
    rec = run_record(task)
    assert rec["status"] == "ok" and rec["base"]["amplitudes"] == "rayleigh"
    assert rec["base"]["seed"] == task["seed"] and rec["base"]["hs_m"] == task["hs_m"]
    data = tomllib.loads((tmp_path / "vessel.toml").read_text())
    data["base"].update(rec["base"])
    from stewart_plan.problem import parse_problem
    replay = _sea_of(parse_problem(data, str(tmp_path / "vessel.toml")))
    rec_sea = _sea_of(problem_of(task))
    assert replay.amplitudes == rec_sea.amplitudes == "rayleigh"
    t = np.linspace(0.0, 2.0, 201)
    assert np.array_equal(replay.evaluate(t).pose, rec_sea.evaluate(t).pose)
    # the problem's own choice stands when the sweep gives none
    path = _sweep_dir(tmp_path / "d", SWEEP.replace('amplitudes = "deterministic"\n', ""),
                      problem_extra="")
    text = (tmp_path / "d" / "vessel.toml").read_text().replace(
        'kind = "sea_state"\n', 'kind = "sea_state"\namplitudes = "deterministic"\n')
    (tmp_path / "d" / "vessel.toml").write_text(text)
    assert load_sweep(path).amplitudes == "deterministic"


def test_best_heading_workability(tmp_path):
    """heading_mode = "best": in each (Hs, Tp) the best swept heading, and the workability
    with it (the plain mean over the cells without a scatter), from operability_table.csv;
    never below any single heading's."""
    text = SWEEP.replace("heading_deg = [165]", "heading_deg = [120, 180]").replace(
        "seeds = [0, 1, 2]", "seeds = [0]").replace('scatter = "scatter.csv"\n', "") \
        + 'heading_mode = "best"\n'
    path = _sweep_dir(tmp_path, text)
    res = run_sweep(load_sweep(path), tmp_path / "out", workers=0, progress=False)
    assert res.failed == 0
    s = res.summary
    assert s.heading_mode == "best" and (tmp_path / "out" / "operability_best.png").is_file()
    assert res.files.best_png == tmp_path / "out" / "operability_best.png"
    cells = _csv_rows(tmp_path / "out" / "operability_table.csv")
    best = {}
    for c in cells:
        key = (float(c["hs_m"]), float(c["tp_s"]))
        v = float(c["within_spec_pct"])
        if key not in best or v > best[key][0]:
            best[key] = (v, float(c["heading_deg"]))
    rows = {(r.hs_m, r.tp_s): r for r in s.best_heading}
    assert set(rows) == set(best)
    for key, (v, h) in best.items():
        assert rows[key].within_spec == pytest.approx(v / 100, abs=1e-11)
        assert rows[key].heading_rad == pytest.approx(math.radians(h)) \
            or rows[key].within_spec == pytest.approx(v / 100, abs=1e-15)
    assert s.operability == pytest.approx(np.mean([v for v, _ in best.values()]) / 100,
                                          abs=1e-11)
    assert s.operability >= max(s.by_heading) - 1e-11
    assert s.mean_over_headings == pytest.approx(np.mean(s.by_heading), abs=1e-14)
    bad = _sweep_dir(tmp_path / "bad", SWEEP + 'heading_mode = "worst"\n')
    with pytest.raises(StewartInputError, match=r"\[sweep\] heading_mode"):
        load_sweep(bad)


def test_a_sweep_records_fields_are_its_limits_and_dofs():
    """SweepRecord has a field for every DOF's RMS and maximum and every limit's usage
    and requirement the records report (adding a limit to one list and not the type
    fails here)."""
    from dataclasses import fields
    from stewart_plan.operability.records import (DOF_SI, DOFS, FILE_UNITS, REQUIRED_LIMITS,
                                                  USAGE_LIMITS)
    names = {f.name for f in fields(SweepRecord)}
    wanted = ({f"{s}_{d}_{u}" for d, u, _ in DOF_SI for s in ("rms", "max")}
              | {f"usage_{k}" for k in USAGE_LIMITS} | {f"required_{k}" for k in REQUIRED_LIMITS})
    assert wanted <= names, sorted(wanted - names)
    # each SI field has its file column, in the files' units
    assert {FILE_UNITS[f"{s}_{d}_{u}"][0] for d, u, _ in DOF_SI for s in ("rms", "max")} \
        == {f"{s}_{d}" for d in DOFS for s in ("rms", "max")}


def test_the_summary_counts_in_words(serial):
    from stewart_plan.cli.operability import summary
    assert summary(serial).splitlines()[0] == (
        "sweep of 12 records (2 Hs x 2 Tp x 1 heading x 3 seeds, 2 s each, mode plan): "
        "12 computed, 0 reused, 0 failed")


def test_a_scheduler_without_workers_ends_the_sweep_with_its_records_lost(tmp_path,
                                                                          monkeypatch):
    """A cluster whose workers are all gone (none restarts them) holds the tasks: after
    NO_WORKERS_S without a worker the records still to come are stored as "lost", the
    tables are written and the sweep ends (exit code 1), rather than waiting forever;
    --resume computes them again."""
    from distributed import Client, LocalCluster
    from stewart_plan.operability import run as R
    monkeypatch.setattr(R, "NO_WORKERS_S", 1.0)
    path = _sweep_dir(tmp_path, SWEEP.replace("seeds = [0, 1, 2]", "seeds = [0]"))
    t0 = time.monotonic()
    with LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        res = run_sweep(load_sweep(path), tmp_path / "out", client=client, progress=False)
    assert time.monotonic() - t0 < 30
    assert res.computed == 4 and res.exit_code == 1
    assert {r.status for r in res.records} == {"lost"}
    rows = _csv_rows(tmp_path / "out" / "operability.csv")
    assert len(rows) == 4 and {r["status"] for r in rows} == {"lost"}
    rec = json.loads((tmp_path / "out" / "records" / "hs1_tp8_hd165_0.json").read_text())
    assert "no Dask worker on the scheduler for 1 s" in rec["message"]

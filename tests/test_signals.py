"""SIGINT/SIGTERM against real ``stewart-plan`` processes, and the output folders the
commands commit (``manifest.json``) whatever the moment of the signal.

Every process here is a real subprocess with a bounded wait.  Where a test needs to
know that the handlers are in place it reads the kernel's view of the process
(``/proc/PID/status``: ``SigCgt`` caught, ``SigIgn`` ignored).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fuzz_harness import disposition, previous_run, snapshot
from helpers import z_sine_problem

WAIT_S = 120.0
PROC = Path("/proc")
needs_proc = pytest.mark.skipif(not (PROC / "self" / "status").exists(),
                                reason="reads /proc/PID/status")

PROBLEM = z_sine_problem()
#: a heave beyond the stroke planned with IPOPT, which evaluates the constraints in
#: Python callbacks (where CasADi catches whatever a signal handler raises)
IPOPT_PROBLEM = PROBLEM.replace("duration_s = 2.0", "duration_s = 1.0").replace(
    "amplitude_mm = 10", "amplitude_mm = 60") + '[planner]\nsolver = "ipopt"\n'


def _env() -> dict:
    root = str(Path(__file__).resolve().parent.parent)
    return dict(os.environ, PYTHONPATH=os.pathsep.join(
        [root] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))


def _command(*argv: str) -> list[str]:
    return [sys.executable, "-m", "stewart_plan", *argv]


def _wait_until_caught(proc: subprocess.Popen, limit_s: float = 60.0) -> bool:
    """Poll until ``proc`` catches SIGTERM; False if it exited first."""
    t_end = time.monotonic() + limit_s
    while time.monotonic() < t_end:
        if proc.poll() is not None:
            return False
        if disposition(proc.pid) == "caught":
            return True
        time.sleep(0.0005)
    raise AssertionError(f"SIGTERM not caught {limit_s} s after the start")


def _finish(proc: subprocess.Popen) -> str:
    try:
        _, err = proc.communicate(timeout=WAIT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise AssertionError(f"no exit {WAIT_S} s after the signal")
    return err


def _problem(tmp_path: Path, text: str = PROBLEM) -> Path:
    p = tmp_path / "p.toml"
    p.write_text(text)
    return p


# --------------------------------------------------------------------------- start-up

@needs_proc
@pytest.mark.parametrize("after_s", [0.0, 0.005, 0.02, 0.1, 0.4])
def test_sigterm_from_the_first_handler_on_exits_143_and_keeps_the_output(tmp_path, after_s):
    """From the moment the process catches SIGTERM (its first line of the package) to
    the end of its work, SIGTERM ends it with 143 and one line, and the previous output
    stays: never the default disposition's bare kill (-15)."""
    out = tmp_path / "out"
    before = previous_run(out)
    proc = subprocess.Popen(_command("run", str(_problem(tmp_path)), "-o", str(out),
                                     "--quiet", "--no-figures"),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=_env(), cwd=tmp_path)
    assert _wait_until_caught(proc), "exited before catching SIGTERM"
    time.sleep(after_s)
    still_running = proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    err = _finish(proc)
    if not still_running:                          # finished first: a complete run
        assert proc.returncode == 0, err
        return
    assert proc.returncode == 143, (proc.returncode, err)
    assert err.strip().splitlines()[-1].endswith("terminated"), err
    assert "Traceback" not in err
    assert snapshot(out) == before


@needs_proc
@pytest.mark.parametrize("argv", [["--version"], ["--help"], ["run", "--no-such-option"]])
def test_sigterm_never_meets_the_default_disposition_once_caught(tmp_path, argv):
    """Also on the way out of --version, --help and a usage error (argparse's exit):
    after the handlers, SIGTERM is caught or ignored until the process is gone, never
    back at the default (which the interpreter restores while it shuts down, for the
    handlers it still holds)."""
    for _ in range(3):
        proc = subprocess.Popen(_command(*argv), stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, env=_env(), cwd=tmp_path)
        seen = []
        while proc.poll() is None:
            d = disposition(proc.pid)
            if d is not None and (not seen or seen[-1] != d):
                seen.append(d)
            time.sleep(0.0002)
        proc.wait(WAIT_S)
        assert proc.returncode in (0, 2)
        assert "caught" in seen, seen
        after = seen[seen.index("caught"):]
        assert "default" not in after, seen


# --------------------------------------------------------------------------- no commit after

SWALLOWING_RUN = """
import os, signal, sys, time
from stewart_plan.planner import ipopt

real = ipopt.NumpyCallback.eval_buffer
calls = [0]


def eval_buffer(self, arg, res):
    # SIGTERM lands inside one of IPOPT's callbacks: its handler raises there, and
    # CasADi catches the exception and carries on
    calls[0] += 1
    if calls[0] == 5:
        sys.stderr.write(f"signal at {time.time():.6f}\\n")
        os.kill(os.getpid(), signal.SIGTERM)
    return real(self, arg, res)


ipopt.NumpyCallback.eval_buffer = eval_buffer
from stewart_plan._console import entry
sys.argv = ["stewart-plan", "run", sys.argv[1], "-o", sys.argv[2], "--quiet", "--no-figures"]
entry()
"""


def test_a_signal_that_casadi_swallows_still_stops_the_run_and_commits_nothing(tmp_path):
    """SIGTERM inside an IPOPT callback: the handler's exception is caught by CasADi
    (the solve returns normally), yet the run ends with 143 at IPOPT's next iteration,
    and the output folder keeps its previous run."""
    script = tmp_path / "swallow.py"
    script.write_text(SWALLOWING_RUN)
    out = tmp_path / "out"
    before = previous_run(out)
    proc = subprocess.Popen([sys.executable, str(script), str(_problem(tmp_path, IPOPT_PROBLEM)),
                             str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                            text=True, env=_env(), cwd=tmp_path)
    err = _finish(proc)
    t_exit = time.time()
    # (CasADi prints the exception it caught: a traceback on stderr that is not ours)
    assert "signal at" in err, err                          # the callback did run
    t_signal = float(err.split("signal at ")[1].split()[0])
    assert proc.returncode == 143, (proc.returncode, err)
    assert err.strip().splitlines()[-1] == "stewart-plan run: terminated", err
    assert snapshot(out) == before
    assert t_exit - t_signal < 30.0


FINALIZER_RUN = """
import os, signal, sys, weakref
from stewart_plan import pipeline

real = pipeline.plan_problem


def plan_problem(*args, **kw):
    # SIGTERM lands inside a weakref callback (the garbage collector runs those between
    # any two lines), where Python ignores what the handler raises
    class Thing:
        pass
    thing = Thing()

    def callback(ref):
        sys.stdout.write("signal in a weakref callback\\n")
        sys.stdout.flush()
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(1000):
            pass
    ref = weakref.ref(thing, callback)
    del thing
    return real(*args, **kw)


pipeline.plan_problem = plan_problem
from stewart_plan._console import entry
sys.argv = ["stewart-plan", "run", sys.argv[1], "-o", sys.argv[2], "--quiet", "--no-figures"]
entry()
"""


def test_a_signal_inside_a_finalizer_still_stops_the_run_quietly(tmp_path):
    """SIGTERM whose handler runs inside a weakref callback: no "Exception ignored"
    traceback, exit 143, nothing committed."""
    script = tmp_path / "finalizer.py"
    script.write_text(FINALIZER_RUN)
    out = tmp_path / "out"
    before = previous_run(out)
    proc = subprocess.Popen([sys.executable, str(script), str(_problem(tmp_path)), str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env(), cwd=tmp_path)
    try:
        got, err = proc.communicate(timeout=WAIT_S)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    assert "signal in a weakref callback" in got
    assert proc.returncode == 143, (proc.returncode, err)
    assert err == "stewart-plan run: terminated\n", err
    assert snapshot(out) == before


@pytest.mark.parametrize("delay_s", [0.8, 1.6, 2.4, 3.2])
def test_a_commit_never_follows_a_sigterm(tmp_path, delay_s):
    """SIGTERM at some moment of a run: either the folder is exactly as before, or it
    holds one complete new run whose manifest was written before the signal was sent
    (the commit had begun: it completes, the signal waits for it)."""
    out = tmp_path / "out"
    before = previous_run(out)
    proc = subprocess.Popen(_command("run", str(_problem(tmp_path)), "-o", str(out), "--quiet"),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=_env(), cwd=tmp_path)
    time.sleep(delay_s)
    running = proc.poll() is None
    proc.send_signal(signal.SIGTERM)
    t_sent = time.time()
    err = _finish(proc)
    assert "Traceback" not in err
    after = snapshot(out)
    if not running:
        assert proc.returncode == 0, err
        return
    # 0: the run had finished its commit and was exiting when the signal came (the poll
    # above and the signal race); its manifest then predates the signal like any commit's
    assert proc.returncode in (0, 143, -signal.SIGTERM), (proc.returncode, err)
    if proc.returncode == 0:
        assert after != before
    if after != before:
        listed = json.loads(after["manifest.json"])["files"]
        assert all(n in after for n in listed) and "setpoints.npz" in listed
        assert (out / "manifest.json").stat().st_mtime <= t_sent, \
            "a commit began after SIGTERM was sent"


# --------------------------------------------------------------------------- every command

def _sea_problem(tmp_path: Path) -> Path:
    return _problem(tmp_path, PROBLEM.replace("[export]", """[controller]
rate_hz = 50
predictor = "constant_velocity"
[export]"""))


def test_simulate_commits_its_folder_with_a_manifest(tmp_path):
    """simulate writes through the stage: manifest.json lists exactly what it wrote,
    the previous run's other files are gone, the user's own file stays."""
    from stewart_plan.cli import main
    out = tmp_path / "out"
    previous_run(out)
    rc = main(["simulate", str(_sea_problem(tmp_path)), "-o", str(out), "--quiet"])
    assert rc in (0, 1)
    listed = json.loads((out / "manifest.json").read_text())["files"]
    assert {"simulate.csv", "report.json", "simulate_residual.png"} <= set(listed)
    present = {p.name for p in out.iterdir()}
    assert present == set(listed) | {"manifest.json", "user_notes.txt"}
    assert (out / "user_notes.txt").read_text() == "the user's own file"


def test_sigterm_during_simulate_keeps_the_previous_output(tmp_path):
    out = tmp_path / "out"
    before = previous_run(out)
    proc = subprocess.Popen(_command("simulate", str(_sea_problem(tmp_path)), "-o", str(out),
                                     "--quiet"),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=_env(), cwd=tmp_path)
    # the simulation itself: past the imports, before its figures
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None and \
            not any(p.name.startswith(".stewart-plan-stage-") for p in out.iterdir()):
        time.sleep(0.002)
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    err = _finish(proc)
    assert proc.returncode == 143, (proc.returncode, err)
    assert snapshot(out) == before


SWEEP = """
[sweep]
problem = "vessel.toml"
hs_m = [1.0]
tp_s = [8, 10]
heading_deg = [165]
seeds = [0, 1]
duration_s = 2
"""


def _sweep(tmp_path: Path) -> Path:
    root = Path(__file__).resolve().parent.parent / "problems" / "operability"
    (tmp_path / "vessel.toml").write_text((root / "vessel.toml").read_text())
    (tmp_path / "sweep.toml").write_text(SWEEP)
    return tmp_path / "sweep.toml"


def test_operability_commits_its_tables_with_a_manifest_and_keeps_records_on_sigterm(tmp_path):
    """SIGTERM once records are stored: 143, the records stay and no table is written;
    the run with --resume then commits the tables through the stage, manifest.json
    listing them (not the records folder), the previous run's tables replaced."""
    from stewart_plan.cli import main
    sweep = _sweep(tmp_path)
    out = tmp_path / "out"
    previous_run(out)
    proc = subprocess.Popen(_command("operability", str(sweep), "-o", str(out), "--workers", "0",
                                     "--quiet", "--no-figures"),
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=_env(), cwd=tmp_path)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and proc.poll() is None and \
            len(list((out / "records").glob("*.json"))) < 1:
        time.sleep(0.005)
    proc.send_signal(signal.SIGTERM)
    err = _finish(proc)
    stored = sorted(p.name for p in (out / "records").glob("*.json"))
    if proc.returncode == 143:
        assert 1 <= len(stored) < 4, stored
        assert not (out / "operability.csv").exists()
        assert json.loads((out / "manifest.json").read_text())["files"] == \
            ["base.png", "plan.csv", "report.json", "setpoints.h"]
    else:                                   # all four done before the signal landed
        assert proc.returncode == 0, err
    assert main(["operability", str(sweep), "-o", str(out), "--workers", "0", "--quiet",
                 "--no-figures", "--resume"]) == 0
    listed = json.loads((out / "manifest.json").read_text())["files"]
    assert listed == ["operability.csv", "operability.json", "operability_table.csv"]
    present = {p.name for p in out.iterdir()}
    assert present == set(listed) | {"manifest.json", "user_notes.txt", "records"}
    assert len(list((out / "records").glob("*.json"))) == 4


def test_a_signal_held_back_is_delivered_once_the_block_ends():
    """Inside ``held_back`` SIGTERM only is noted (a start-up a raise would leave
    half-built runs on); on leaving it reaches the handler of before, once, and that
    handler is back in place."""
    from stewart_plan._signals import held_back

    class Stop(Exception):
        pass
    calls = []

    def handler(signum, frame):
        calls.append(signum)
        raise Stop()
    old = signal.signal(signal.SIGTERM, handler)
    try:
        with pytest.raises(Stop):
            with held_back():
                os.kill(os.getpid(), signal.SIGTERM)
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)                  # (the handlers run between lines)
                inside = list(calls)
        assert inside == [] and calls == [signal.SIGTERM]
        assert signal.getsignal(signal.SIGTERM) is handler
        with held_back():                         # nothing noted: nothing delivered
            pass
        assert calls == [signal.SIGTERM]
    finally:
        signal.signal(signal.SIGTERM, old)

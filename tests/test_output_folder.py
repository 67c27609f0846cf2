"""An output folder is never a mix of two runs.

Each run is written into a stage folder and committed with ``manifest.json``
(:func:`stewart_plan.files.staged_output`).  Checked here: stale setpoints and PNGs
never survive, bad input and failed writes (injected ENOSPC, a real full tmpfs) leave
the previous complete output untouched, SIGINT/SIGTERM exit 130/143 with nothing left
behind, and the user's own files in the folder are kept."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from stewart_plan.cli import main

from helpers import z_sine_problem



def problem(tmp_path: Path, formats=("csv",), name="p.toml") -> Path:
    f = tmp_path / name
    f.write_text(z_sine_problem(1.0, formats))
    return f


def snapshot(folder: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def assert_complete(folder: Path) -> list[str]:
    """The folder holds one complete run: its manifest lists exactly the run's files,
    and no stage folder or temporary file is left."""
    names = sorted(p.name for p in folder.iterdir())
    assert not any(n.startswith(".stewart-plan-stage-") or n.endswith(".tmp") for n in names), names
    listed = json.loads((folder / "manifest.json").read_text())["files"]
    for n in listed:
        assert (folder / n).is_file()
    return listed


def test_stale_files_of_the_previous_run_are_removed(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(problem(tmp_path, ("csv", "h"))), "-o", str(out),
                 "--no-figures", "--quiet"]) == 0
    assert assert_complete(out) == ["plan.csv", "report.json", "setpoints.csv", "setpoints.h"]
    (out / "notes.txt").write_text("mine")          # the user's own file
    assert main(["run", str(problem(tmp_path, ("json",))), "-o", str(out),
                 "--no-figures", "--quiet"]) == 0
    assert assert_complete(out) == ["plan.csv", "report.json", "setpoints.json"]
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json", "notes.txt", "plan.csv",
                                                     "report.json", "setpoints.json"]


def test_folder_without_manifest(tmp_path, capsys):
    """No manifest: the files `run` may write (setpoints.*, its PNGs) are still removed."""
    out = tmp_path / "out"
    out.mkdir()
    for n in ("setpoints.h", "setpoints.npz", "base.png", "plan_leg_speeds.png", "mine.png"):
        (out / n).write_text("old")
    assert main(["run", str(problem(tmp_path)), "-o", str(out), "--no-figures",
                 "--quiet"]) == 0
    assert assert_complete(out) == ["plan.csv", "report.json", "setpoints.csv"]
    assert (out / "mine.png").read_text() == "old"
    assert not (out / "setpoints.h").exists() and not (out / "base.png").exists()


def test_bad_input_leaves_the_previous_output_untouched(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(problem(tmp_path)), "-o", str(out), "--no-figures",
                 "--quiet"]) == 0
    before = snapshot(out)
    bad = tmp_path / "bad.toml"
    bad.write_text(z_sine_problem(1.0, ["csv"]).replace("amplitude_mm = 10",
                                                             "amplitude_mm = 1e400"))
    assert main(["run", str(bad), "-o", str(out), "--quiet"]) == 2
    assert snapshot(out) == before


def test_bad_input_leaves_no_new_folder(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[base]\nkind = 'sines'\nduration_s = -1\n")
    assert main(["run", str(bad), "-o", str(tmp_path / "a" / "b"), "--quiet"]) == 2
    assert not (tmp_path / "a").exists()


def test_injected_enospc_exits_1_and_keeps_the_previous_output(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    assert main(["run", str(problem(tmp_path)), "-o", str(out), "--no-figures",
                 "--quiet"]) == 0
    before = snapshot(out)
    capsys.readouterr()

    def full(*a, **k):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(np, "savez", full)
    rc = main(["run", str(problem(tmp_path, ("csv", "npz"))), "-o", str(out),
               "--no-figures", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 1
    assert err.count("\n") == 1 and str(out) in err and "No space left" in err, err
    assert ".stewart-plan-stage" not in err
    assert snapshot(out) == before


def test_enospc_in_a_figure_exits_1(tmp_path, capsys, monkeypatch):
    out = tmp_path / "out"
    import matplotlib.figure

    def full(*a, **k):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", full)
    rc = main(["run", str(problem(tmp_path)), "-o", str(out), "--quiet"])
    assert rc == 1
    assert not out.exists()  # it did not exist before: nothing left


def _can_mount_tmpfs(where: Path) -> bool:
    try:
        proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=640k", "tmpfs", str(where)],
                              capture_output=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return proc.returncode == 0


def test_full_tmpfs_exits_1_and_keeps_the_previous_output(tmp_path):
    disk = tmp_path / "disk"
    disk.mkdir()
    if not _can_mount_tmpfs(disk):
        pytest.skip("cannot mount a tmpfs here (the injected-ENOSPC test covers this)")
    try:
        out = disk / "out"
        cmd = [sys.executable, "-m", "stewart_plan", "run", "-o", str(out), "--no-figures",
               "--quiet"]
        proc = subprocess.run(cmd + [str(problem(tmp_path))], capture_output=True, text=True,
                              timeout=120)
        assert proc.returncode == 0, proc.stderr
        before = snapshot(out)
        # every format: about 1 MB more than the 640 kB disk holds
        proc = subprocess.run(cmd + [str(problem(tmp_path, ("csv", "json", "npz", "h"),
                                                 "all.toml"))],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 1, proc.stderr
        assert proc.stderr.count("\n") == 1 and str(out) in proc.stderr, proc.stderr
        assert "Traceback" not in proc.stderr
        assert snapshot(out) == before
        assert sorted(p.name for p in disk.iterdir()) == ["out"]
    finally:
        subprocess.run(["umount", str(disk)], capture_output=True, timeout=10)


@pytest.mark.parametrize("sig,code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_keeps_the_previous_output(tmp_path, sig, code):
    out = tmp_path / "out"
    assert main(["run", str(problem(tmp_path)), "-o", str(out), "--no-figures",
                 "--quiet"]) == 0
    before = snapshot(out)
    # a longer horizon with figures: the signal arrives while the run is busy
    slow = tmp_path / "slow.toml"
    slow.write_text(z_sine_problem(1.0).replace("duration_s = 1.0",
                                                                     "duration_s = 2.0"))
    proc = subprocess.Popen([sys.executable, "-m", "stewart_plan", "run", str(slow), "-o",
                             str(out), "--quiet"], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not any(
            p.name.startswith(".stewart-plan-stage-") for p in out.iterdir()):
        time.sleep(0.02)
    time.sleep(0.3)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert "Traceback" not in err and err.count("\n") == 1
    assert snapshot(out) == before


def test_concurrent_runs_never_mix(tmp_path):
    """Two runs into one folder at once: the folder ends with one of them, complete (the
    commit locks the folder)."""
    out = tmp_path / "out"
    a = problem(tmp_path, ("csv",), "a.toml")
    b = problem(tmp_path, ("h", "json"), "b.toml")
    procs = [subprocess.Popen([sys.executable, "-m", "stewart_plan", "run", str(f), "-o",
                               str(out), "--no-figures", "--quiet"], stderr=subprocess.PIPE,
                              text=True) for f in (a, b)]
    for p in procs:
        _, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    listed = assert_complete(out)
    assert listed in (["plan.csv", "report.json", "setpoints.csv"],
                      ["plan.csv", "report.json", "setpoints.h", "setpoints.json"])
    assert sorted(p.name for p in out.iterdir()) == sorted(listed + ["manifest.json"])


@pytest.mark.parametrize("sig,code,word", [(signal.SIGTERM, 143, "terminated"),
                                           (signal.SIGINT, 130, "interrupted")])
def test_signal_inside_an_import_while_the_parser_is_built(monkeypatch, capsys, sig, code,
                                                           word):
    """A signal landing inside a C extension's import while the subcommands are imported
    comes out of the import as another exception ("ImportError: initialization failed",
    seen in CI at 0.7 s after SIGTERM): still the interrupt's exit code and one line, no
    traceback, both from main() and from the console script's entry()."""
    from stewart_plan import cli

    def landing(*_a, **_k):
        cli.RECEIVED["signal"] = sig
        raise ImportError("initialization failed")

    monkeypatch.setattr(cli, "build_parser", landing)
    monkeypatch.setitem(cli.RECEIVED, "signal", None)
    assert cli.main(["run", "--quiet"]) == code
    err = capsys.readouterr().err
    assert err == f"stewart-plan ?: {word}\n"

    # the console script: main() itself fails before it can report (the same exception
    # escaping it, e.g. from the handlers' set-up)
    monkeypatch.setitem(cli.RECEIVED, "signal", None)
    monkeypatch.setattr(cli, "main", lambda: landing())
    def leave(c):                 # os._exit, without leaving the test process
        raise SystemExit(c)

    monkeypatch.setattr(cli.os, "_exit", leave)
    monkeypatch.setattr(cli.signal, "signal", lambda *a: None)
    with pytest.raises(SystemExit) as left:
        cli.entry()
    assert left.value.code == code
    assert capsys.readouterr().err == f"stewart-plan: {word}\n"


@pytest.mark.parametrize("sig,code,word", [(signal.SIGTERM, 143, "terminated"),
                                           (signal.SIGINT, 130, "interrupted")])
def test_signal_before_the_command_line_is_imported(sig, code, word):
    """The console script's first handlers (stewart_plan._console, before argparse, numpy
    and casadi are imported): the signal's exit code and one line, no traceback."""
    script = ("import os, signal, stewart_plan._console as c\n"
              "signal.signal(signal.SIGINT, c.early_handler)\n"
              "signal.signal(signal.SIGTERM, c.early_handler)\n"
              f"os.kill(os.getpid(), {int(sig)})\n"
              "import time; time.sleep(5)\n")
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == code
    assert proc.stderr == f"stewart-plan: {word}\n"


def test_a_signal_while_the_commit_waits_for_the_folder_lock_stops_it(tmp_path):
    """A commit waiting for the folder's lock (another run's commit holds it, that run
    stopped, say) still answers SIGTERM: it gives up, commits nothing and the signal's
    handler unwinds the run, rather than waiting, the signal held back, until the lock
    is free.  (The lock is released after 10 s at the latest: the bound of this test.)"""
    import fcntl
    import threading
    from stewart_plan._signals import Terminated
    from stewart_plan.outputs import staged_output

    def terminated(signum, frame):
        raise Terminated()
    out = tmp_path / "out"
    out.mkdir()
    holder = os.open(out, os.O_RDONLY)
    fcntl.flock(holder, fcntl.LOCK_EX)
    freed = []

    def free():
        if not freed:
            freed.append(True)
            os.close(holder)
    release = threading.Timer(10.0, free)
    release.start()
    kill = threading.Timer(0.5, os.kill, (os.getpid(), signal.SIGTERM))
    old = signal.signal(signal.SIGTERM, terminated)
    t0 = time.monotonic()
    try:
        kill.start()
        with pytest.raises(Terminated):
            with staged_output(out) as stage:
                (stage.path / "a.txt").write_text("new\n")
        waited = time.monotonic() - t0
    finally:
        kill.cancel()
        signal.signal(signal.SIGTERM, old)
        release.cancel()
        release.join()
        free()
    assert waited < 5.0, f"the commit waited {waited:.1f} s for the lock"
    assert sorted(p.name for p in out.iterdir()) == []

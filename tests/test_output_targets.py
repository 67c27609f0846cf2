"""Single-file outputs (``--json``, :func:`stewart_plan.outputs.atomic_open`) on whatever
the path names, and the exporter's refusal of setpoints that break a limit.

* a symbolic link is followed: its target is replaced atomically, the link stays;
* a FIFO or a character device is written in place, never replaced; a FIFO nobody reads
  fails at once (exit 1), ``/dev/full`` gives the disk-full error (exit 1);
* a folder (or a link to one) and other special files are refused (exit 2);
* ``--json -`` puts the JSON on standard output and the table on standard error;
* ``write_setpoints`` checks the setpoints itself unless given a passing report of them.
"""
from __future__ import annotations

import contextlib
import dataclasses
import io
import json
import os
import select
import socket
import stat
import threading
from pathlib import Path

import numpy as np
import pytest

from stewart_plan import export as E
from stewart_plan.cli import main
from stewart_plan.errors import OutputError, StewartInputError
from stewart_plan.feasibility import check_setpoints
from stewart_plan.geometry import Platform
from stewart_plan.outputs import atomic_open, output_target, write_json_atomic

from fuzz_harness import time_limit
from helpers import mid_stroke_setpoints

P = Platform.paper()
#: a bound on every command here: a write that waits for a FIFO's reader fails the test
LIMIT_S = 60.0


def cli(argv) -> tuple[int, str, str]:
    """``stewart-plan ARGV`` in-process under the time limit: (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), time_limit(LIMIT_S, TimeoutError):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture
def motion(tmp_path) -> Path:
    """A pose CSV at the home height (feasible), 2 s at 100 Hz."""
    f = tmp_path / "m.csv"
    z = P.home_pose()[2]
    rows = [f"{k / 100:.2f},0,0,{z:.6f},0,0,0" for k in range(200)]
    f.write_text("t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg\n" + "\n".join(rows) + "\n")
    return f


def expected_report(motion: Path) -> dict:
    """The report ``check`` writes, computed independently of the CLI."""
    from stewart_plan.feasibility import check_csv
    return json.loads(json.dumps(check_csv(str(motion), P).to_dict()))


def drain(fd: int, timeout: float = LIMIT_S) -> bytes:
    """Everything written to the FIFO read end ``fd`` (non-blocking) until its writer closes."""
    chunks = []
    while True:
        ready, _, _ = select.select([fd], [], [], timeout)
        assert ready, "the writer neither wrote nor closed"
        try:
            b = os.read(fd, 1 << 16)
        except BlockingIOError:
            continue
        if not b:
            return b"".join(chunks)
        chunks.append(b)


# --------------------------------------------------------------------------- symlinks

def test_symlink_is_followed_and_kept(tmp_path, motion):
    target = tmp_path / "target.json"
    target.write_text("{}\n")
    target.chmod(0o640)
    link = tmp_path / "link.json"
    link.symlink_to("target.json")           # relative, as `ln -s` makes it
    ino = target.stat().st_ino
    rc, out, err = cli(["check", motion, "--json", link])
    assert rc == 0, err
    assert link.is_symlink() and os.readlink(link) == "target.json"
    assert json.loads(target.read_text()) == expected_report(motion)
    assert target.stat().st_ino != ino                      # replaced, not rewritten
    assert stat.S_IMODE(target.stat().st_mode) == 0o640     # its permission bits kept
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.json", "m.csv", "target.json"]


def test_chain_of_links_and_dangling_link(tmp_path, motion):
    d = tmp_path / "real"
    d.mkdir()
    (tmp_path / "a.json").symlink_to(tmp_path / "b.json")
    (tmp_path / "b.json").symlink_to(d / "r.json")        # dangling: names the file to make
    rc, _, err = cli(["check", motion, "--json", tmp_path / "a.json"])
    assert rc == 0, err
    assert (tmp_path / "a.json").is_symlink() and (tmp_path / "b.json").is_symlink()
    assert json.loads((d / "r.json").read_text()) == expected_report(motion)
    assert [p.name for p in d.iterdir()] == ["r.json"]     # no temporary file left


def test_dangling_link_into_missing_folder_is_bad_input(tmp_path, motion):
    (tmp_path / "x.json").symlink_to(tmp_path / "gone" / "r.json")
    rc, _, err = cli(["check", motion, "--json", tmp_path / "x.json"])
    assert rc == 2 and "does not exist" in err and len(err.strip().splitlines()) == 1
    assert (tmp_path / "x.json").is_symlink()


def test_failure_keeps_the_link_target(tmp_path):
    target = tmp_path / "t.txt"
    target.write_text("old\n")
    link = tmp_path / "l.txt"
    link.symlink_to(target)
    with pytest.raises(RuntimeError, match="in the body"):
        with atomic_open(link) as fh:
            fh.write("half")
            raise RuntimeError("a failure in the body")
    assert link.is_symlink() and target.read_text() == "old\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["l.txt", "t.txt"]


def test_link_loop_is_bad_input(tmp_path, motion):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.symlink_to(b)
    b.symlink_to(a)
    rc, _, err = cli(["check", motion, "--json", a])
    assert rc == 2 and str(a) in err and len(err.strip().splitlines()) == 1
    assert a.is_symlink() and b.is_symlink()


# --------------------------------------------------------------------------- FIFOs

def test_fifo_with_a_reader_receives_the_json(tmp_path, motion):
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    rfd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)   # a reader, before the writer comes
    try:
        rc, _, err = cli(["check", motion, "--json", fifo])
        assert rc == 0, err
        data = drain(rfd)
    finally:
        os.close(rfd)
    assert json.loads(data) == expected_report(motion)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)                 # still the FIFO
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv", "pipe.json"]


def test_fifo_larger_than_the_pipe_buffer(tmp_path):
    """More than a pipe holds (64 KiB): the writes wait for the reader, they do not fail."""
    fifo = tmp_path / "big"
    os.mkfifo(fifo)
    payload = {"x": list(range(200_000))}                         # about 1.6 MB of JSON
    rfd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
    errors = []

    def writer():
        try:
            write_json_atomic(fifo, payload)
        except BaseException as exc:  # reported by the main thread
            errors.append(exc)
    th = threading.Thread(target=writer)
    th.start()
    try:
        data = drain(rfd)
    finally:
        th.join(LIMIT_S)
        os.close(rfd)
    assert not th.is_alive() and not errors, errors
    assert json.loads(data) == payload


def test_fifo_without_a_reader_fails_at_once(tmp_path, motion):
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)
    rc, out, err = cli(["check", motion, "--json", fifo])   # time-limited: must not block
    assert rc == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(fifo) in lines[0] and "nobody is reading" in lines[0]
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.csv", "pipe.json"]
    assert "FEASIBLE" in out                                  # the table was still printed


def test_fifo_gets_nothing_when_the_body_fails(tmp_path):
    fifo = tmp_path / "p"
    os.mkfifo(fifo)
    rdwr = os.open(fifo, os.O_RDWR | os.O_NONBLOCK)   # reader (and writer: no EOF ever)
    try:
        with pytest.raises(RuntimeError):
            with atomic_open(fifo) as fh:
                fh.write("partial")
                raise RuntimeError("stop")
        with pytest.raises(BlockingIOError):
            os.read(rdwr, 100)                          # empty
        with atomic_open(fifo, "wb") as fh:             # binary mode too
            fh.write(b"whole")
        assert os.read(rdwr, 100) == b"whole"
    finally:
        os.close(rdwr)


def test_fifo_reader_leaving_early_is_an_output_error(tmp_path):
    fifo = tmp_path / "p"
    os.mkfifo(fifo)
    rfd = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
    errors = []

    def writer():
        try:
            write_json_atomic(fifo, {"x": list(range(200_000))})
        except BaseException as exc:
            errors.append(exc)
    th = threading.Thread(target=writer)
    th.start()
    select.select([rfd], [], [], LIMIT_S)      # the writer has started
    os.close(rfd)                              # ... and the reader leaves
    th.join(LIMIT_S)
    assert not th.is_alive()
    assert len(errors) == 1 and isinstance(errors[0], OutputError), errors
    assert str(fifo) in str(errors[0]) and "closed" in str(errors[0])


# --------------------------------------------------------------------------- devices

@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
def test_dev_full_gives_the_disk_full_error_and_stays_a_device(motion):
    before = os.lstat("/dev/full")
    assert stat.S_ISCHR(before.st_mode)
    rc, _, err = cli(["check", motion, "--json", "/dev/full"])
    assert rc == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "/dev/full" in lines[0] and "No space left on device" in lines[0]
    after = os.lstat("/dev/full")
    assert stat.S_ISCHR(after.st_mode) and after.st_rdev == before.st_rdev
    assert after.st_ino == before.st_ino


@pytest.mark.skipif(not os.path.exists("/dev/null"), reason="no /dev/null")
def test_dev_null_is_written_in_place(motion):
    before = os.lstat("/dev/null")
    rc, out, err = cli(["check", motion, "--json", "/dev/null"])
    assert rc == 0, err
    after = os.lstat("/dev/null")
    assert stat.S_ISCHR(after.st_mode) and (after.st_ino, after.st_rdev) == (before.st_ino,
                                                                              before.st_rdev)
    assert output_target("/dev/null")[0] == "stream"


# --------------------------------------------------------------------------- refused

@pytest.mark.parametrize("how", ["folder", "link_to_folder", "socket"])
def test_folder_and_other_special_files_are_refused(tmp_path, motion, how):
    d = tmp_path / "d"
    d.mkdir()
    (d / "keep.txt").write_text("mine")
    target = d
    if how == "link_to_folder":
        target = tmp_path / "l"
        target.symlink_to(d)
    elif how == "socket":
        target = tmp_path / "s"
        sk = socket.socket(socket.AF_UNIX)
        sk.bind(str(target))
    try:
        rc, out, err = cli(["check", motion, "--json", target])
        assert rc == 2
        lines = err.strip().splitlines()
        assert len(lines) == 1 and str(target) in lines[0]
        assert ("folder" in lines[0]) if how != "socket" else ("neither" in lines[0])
        assert out == ""                     # refused before any work
        with pytest.raises(StewartInputError):
            write_json_atomic(target, {})    # the library refuses too
    finally:
        if how == "socket":
            sk.close()
    assert [p.name for p in d.iterdir()] == ["keep.txt"]
    assert (d / "keep.txt").read_text() == "mine"


# --------------------------------------------------------------------------- standard output

def test_json_dash_goes_to_stdout_and_the_table_to_stderr(motion):
    rc, out, err = cli(["check", motion, "--json", "-"])
    assert rc == 0, err
    assert json.loads(out) == expected_report(motion)      # nothing but the JSON
    assert "FEASIBLE" in err and "stroke_max" in err
    assert not Path("-").exists()


def test_bench_json_dash(tmp_path):
    rc, out, err = cli(["bench", "--quick", "--only", "ik", "--json", "-"])
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["quick"] is True and {r["mode"] for r in doc["results"]["ik"]} >= {"numpy"}
    assert "[ik]" in err and "--quick" in err


def test_bench_refuses_a_folder_before_running(tmp_path):
    rc, out, err = cli(["bench", "--quick", "--only", "ik", "--json", tmp_path])
    assert rc == 2 and "is a folder" in err and "[ik]" not in out + err


def test_workspace_json_dash(tmp_path):
    rc, out, err = cli(["workspace", "--json", "-"])
    assert rc == 0, err
    doc = json.loads(out)
    assert len(doc["vertical_range_mm"]) == 2 and "envelope" in doc
    assert f"{doc['vertical_range_mm'][0]:.3f}" in err   # the table, on stderr


def test_json_dash_with_plots_keeps_stdout_clean(tmp_path, motion):
    rc, out, err = cli(["check", motion, "--json", "-", "-o", tmp_path / "plots"])
    assert rc == 0, err
    assert json.loads(out)["feasible"] is True
    assert "plots" in err and (tmp_path / "plots" / "manifest.json").exists()


def test_json_dash_on_a_real_process(motion, tmp_path):
    """Through real file descriptors: stdout carries the JSON only."""
    import subprocess
    import sys
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parent.parent))
    r = subprocess.run([sys.executable, "-m", "stewart_plan", "check", str(motion), "--json",
                        "-"], capture_output=True, text=True, timeout=120, env=env,
                       cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == expected_report(motion)
    assert "FEASIBLE" in r.stderr


# --------------------------------------------------------------------------- write_setpoints

@pytest.fixture(scope="module")
def sp():
    """Smooth leg motions about mid-stroke (a few mm, well inside every limit)."""
    return mid_stroke_setpoints(P)


@pytest.fixture(scope="module")
def beyond(sp):
    """The same setpoints moved 200 mm out: every sample beyond the 150 mm stroke."""
    return dataclasses.replace(sp, stroke=sp.stroke + 0.2)


def full_check(platform, s):
    return check_setpoints(platform, s.t, s.stroke, s.velocity, s.acceleration)


def test_bare_call_refuses_setpoints_beyond_the_stroke(beyond, tmp_path):
    assert beyond.stroke.min() > P.stroke                   # independent of the checker
    with pytest.raises(E.ExportRefused, match="stroke_max") as info:
        E.write_setpoints(beyond, tmp_path / "out", platform=P)
    assert info.value.report.feasible is False
    assert {v.limit for v in info.value.report.violations} == {"stroke_max"}
    assert not (tmp_path / "out").exists()


def test_bare_call_needs_a_platform(sp, tmp_path):
    with pytest.raises(StewartInputError, match="platform"):
        E.write_setpoints(sp, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_passing_report_is_accepted(sp, tmp_path):
    report = full_check(P, sp)
    assert report.feasible
    paths = E.write_setpoints(sp, tmp_path / "out", report=report, formats=("csv", "json"))
    meta = json.loads(paths["json"].read_text())
    assert meta["feasible"] is True and meta["allow_violations"] is False
    assert meta["platform_fingerprint"] == P.fingerprint()   # the report's platform
    data = np.loadtxt(paths["csv"], delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 1:7], sp.stroke * 1e3, rtol=1e-9, atol=1e-9)


def test_bare_call_on_good_setpoints_writes_feasible_true(sp, tmp_path):
    paths = E.write_setpoints(sp, tmp_path / "out", platform=P, formats=("json",))
    assert json.loads(paths["json"].read_text())["feasible"] is True


def test_passing_report_of_other_setpoints_is_refused(sp, beyond, tmp_path):
    good = full_check(P, sp)
    with pytest.raises(StewartInputError, match="not a check of these setpoints"):
        E.write_setpoints(beyond, tmp_path / "out", report=good)
    # the strokes alone (speeds derived by the checker) do not vouch for the speeds written
    strokes_only = check_setpoints(P, sp.t, sp.stroke)
    assert strokes_only.feasible
    with pytest.raises(StewartInputError, match="not a check of these setpoints"):
        E.write_setpoints(sp, tmp_path / "out", report=strokes_only)
    assert not (tmp_path / "out").exists()


def test_passing_report_against_another_platform_is_refused(sp, tmp_path):
    wide = P.replace(stroke=0.3, name="wide")
    report = full_check(wide, sp)
    assert report.feasible
    with pytest.raises(StewartInputError, match="wide"):
        E.write_setpoints(sp, tmp_path / "out", platform=P, report=report)
    assert not (tmp_path / "out").exists()


def test_failing_report_refuses(sp, tmp_path):
    short = P.replace(stroke=0.001)
    report = full_check(short, sp)
    assert not report.feasible
    with pytest.raises(E.ExportRefused) as info:
        E.write_setpoints(sp, tmp_path / "out", platform=P, report=report)
    assert info.value.report is report
    assert not (tmp_path / "out").exists()


def test_allow_violations_writes_and_records_infeasible(beyond, tmp_path):
    paths = E.write_setpoints(beyond, tmp_path / "out", platform=P, allow_violations=True,
                              formats=("csv", "json"))
    meta = json.loads(paths["json"].read_text())
    assert meta["feasible"] is False and meta["allow_violations"] is True
    data = np.loadtxt(paths["csv"], delimiter=",", skiprows=1)
    assert data[:, 1:7].min() > P.stroke * 1e3               # what was asked for, written
    # with a failing report and no platform: the report's platform is recorded
    paths = E.write_setpoints(beyond, tmp_path / "out2", report=full_check(P, beyond),
                              allow_violations=True, formats=("json",))
    meta = json.loads(paths["json"].read_text())
    assert meta["feasible"] is False and meta["platform_fingerprint"] == P.fingerprint()


def test_report_must_be_a_feasibility_report(sp, tmp_path):
    with pytest.raises(StewartInputError, match="FeasibilityReport"):
        E.write_setpoints(sp, tmp_path / "out", platform=P, report={"feasible": True})


def test_file_reached_only_through_a_kernel_link_is_appended_to(tmp_path):
    """``/proc/self/fd/N`` of a deleted file: nothing to rename over, so the file is
    written in place, after what it holds."""
    if not os.path.isdir("/proc/self/fd"):
        pytest.skip("no /proc/self/fd")
    f = tmp_path / "gone.txt"
    with open(f, "w+b") as fh:
        fh.write(b"kept\n")
        fh.flush()
        f.unlink()
        link = f"/proc/self/fd/{fh.fileno()}"
        assert output_target(link)[0] == "stream"
        with atomic_open(link) as out:
            out.write("new\n")
        fh.seek(0)
        assert fh.read() == b"kept\nnew\n"
    assert list(tmp_path.iterdir()) == []

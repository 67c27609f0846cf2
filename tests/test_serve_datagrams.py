"""``serve``'s MRU input: every datagram taken or rejected as a whole, the watermark and
the MRU clock moved by taken samples only, a stepped MRU clock re-locked; and the
folder serve writes (with its manifest), on a signal too.

The service runs on real loopback UDP sockets, each test bounded in time.
"""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from stewart_plan.control.mru_input import (CLOCK_WINDOW_S, MAX_ANGLE_DEG, MAX_POSITION_M,
                                            RELOCK_SAMPLES, MruClock, parse_sample)
from stewart_plan.control.serve import SignalStop, serve
from stewart_plan.problem import load_problem
from helpers import SERVE_PROBLEM, wait_for_serve_loop, write

RATE_HZ = 50.0
PROBLEM = SERVE_PROBLEM


def _good(t: float) -> bytes:
    return f"{t:.4f},0,0,{0.03 * np.sin(2 * np.pi * t / 4):.6f},0,0,0".encode()


# --------------------------------------------------------------------------- the clock alone

def test_parse_sample_bounds():
    assert parse_sample(b"1.5,0.01,0,0.02,1,0,0")[0] == 1.5
    edge = f"1e10,{MAX_POSITION_M},0,-{MAX_POSITION_M},{MAX_ANGLE_DEG},0,-{MAX_ANGLE_DEG}"
    assert parse_sample(edge.encode()) is not None
    for bad in (b"1e300,0,0,0,0,0,0", b"1,1e300,0,0,0,0,0", b"1,0,0,0,0,0,361",
                b"1,0,0,-1000.5,0,0,0", b"1.5,1e300", b"1,2,3,4,5,6,inf"):
        assert parse_sample(bad) is None, bad


def test_one_bad_time_moves_neither_watermark_nor_clock():
    """A sample 1e300 s (or CLOCK_WINDOW_S and a bit) ahead of the clock is rejected
    and the stream after it is taken sample by sample, as without it."""
    for bad in ("1e300,0,0,0,0,0,0", "{t:.4f},1e300,0,0,0,0,0", "{t_far:.4f},0,0,0,0,0,0"):
        c = MruClock(latency_s=0.02, timeout_s=0.5)
        verdicts = []
        for k in range(200):
            t, arrival = 0.02 * k, 1000.0 + 0.02 * k + 0.003
            if k == 50:
                text = bad.format(t=t, t_far=t + CLOCK_WINDOW_S + 0.05).encode()
                assert c.admit(text, arrival) == ("implausible", None)
                assert c.last_t == pytest.approx(0.02 * 49, abs=1e-9)
            verdicts.append(c.admit(_good(t), arrival)[0])
        assert verdicts == ["ok"] * 200, bad
        assert c.now(arrival) == pytest.approx(t + 0.02, abs=1e-4)     # + latency


def test_a_stepped_mru_clock_is_relocked_after_agreeing_samples():
    """The MRU restarts its clock (100 s back, then 500 s ahead): RELOCK_SAMPLES samples
    that agree with each other re-lock it, and the stream is taken again."""
    for step in (-100.0, 500.0):
        c = MruClock(latency_s=0.0, timeout_s=0.5)
        out = []
        for k in range(100):
            t = 0.02 * k + (step if k >= 40 else 0.0)
            out.append((c.admit(_good(t), 5.0 + 0.02 * k)[0], c.relocked))
        assert out[:40] == [("ok", False)] * 40
        assert all(v != "ok" for v, _ in out[40:40 + RELOCK_SAMPLES - 1])
        assert out[40 + RELOCK_SAMPLES - 1] == ("ok", True)
        assert out[40 + RELOCK_SAMPLES:] == [("ok", False)] * (60 - RELOCK_SAMPLES)
        assert c.last_t == pytest.approx(0.02 * 99 + step)


def test_a_wrong_first_sample_is_outvoted():
    """With no clock yet the first sample sets it; when that one was wrong the good
    stream re-locks after RELOCK_SAMPLES and is taken from then on."""
    c = MruClock(latency_s=0.0, timeout_s=0.5)
    assert c.admit(b"5e9,0,0,0,0,0,0", 1.0)[0] == "ok"
    v = [c.admit(_good(0.02 * k), 1.0 + 0.02 * k)[0] for k in range(1, 30)]
    assert v[:RELOCK_SAMPLES - 1] == ["out_of_order"] * (RELOCK_SAMPLES - 1)
    assert v[RELOCK_SAMPLES - 1:] == ["ok"] * (30 - RELOCK_SAMPLES)


def test_bad_samples_that_disagree_with_each_other_never_relock():
    """Random far times between good samples (and in a row, scattered) never re-lock."""
    rng = np.random.default_rng(3)
    c = MruClock(latency_s=0.0, timeout_s=0.5)
    relocks = 0
    for k in range(300):
        c.admit(_good(0.02 * k), 0.02 * k)
        relocks += c.relocked
        for _ in range(10):
            far = float(rng.uniform(-1e6, 1e6))
            c.admit(f"{far:.3f},0,0,0,0,0,0".encode(), 0.02 * k + 0.001)
            relocks += c.relocked
    assert relocks == 0 and c.last_t == pytest.approx(0.02 * 299)


# --------------------------------------------------------------------------- on the wire

def _serve(tmp_path, duration, **kw):
    """serve() in a thread on loopback: (thread, result dict, listening port, sink).
    Without the real-time set-up (as ``helpers.start_serve``): its memory lock is the
    whole test process's, and the seconds it takes on a loaded machine hold the first
    datagrams in the socket (tests/test_realtime.py tests the set-up)."""
    problem = load_problem(write(tmp_path, PROBLEM, "p.toml"))
    problem = replace(problem, controller=replace(problem.controller, realtime="off"))
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    ready = threading.Event()
    port, result = {}, {}

    def run():
        result["rep"] = serve(problem, ("127.0.0.1", 0), sink.getsockname(), rate_hz=RATE_HZ,
                              timeout_s=0.5, duration=duration, out=tmp_path / "out",
                              quiet=True, ready=lambda p: (port.setdefault("p", p), ready.set()),
                              **kw)
    th = threading.Thread(target=run, daemon=True)
    th.start()
    assert ready.wait(60), "serve did not start listening"
    wait_for_serve_loop(th)
    return th, result, port["p"], sink


def _stream(port, n, bad_at=None, bad=(), step_at=None, step=0.0):
    """n good samples at 50 Hz, each stamped with the time it is sent (the MRU clock
    from 0, stepped by ``step`` s from sample ``step_at``), the datagrams ``bad`` after
    sample ``bad_at`` (``T`` in them: that sample's time); returns n.  A sender stalled
    by a loaded machine catches up in a burst: its stamps stay 1 ms apart at least, as
    an MRU's own (four decimals would make two of a burst one time, a duplicate)."""
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = time.monotonic()
    clock = -1.0
    for k in range(n):
        clock = max(time.monotonic() - t0, clock + 1e-3)
        t = clock + (step if step_at is not None and k >= step_at else 0.0)
        tx.sendto(_good(t), ("127.0.0.1", port))
        if k == bad_at:
            for b in bad:
                tx.sendto(b.replace(b"T", f"{t + 0.001:.4f}".encode()), ("127.0.0.1", port))
        time.sleep(max(0.0, t0 + 0.02 * (k + 1) - time.monotonic()))
    tx.close()
    return n


def _drain(th, sink):
    """A thread gathering the setpoints ``sink`` receives while serve's thread ``th``
    runs: (that thread, the list of datagrams it fills)."""
    sink.settimeout(0.05)
    got = []

    def drain():
        while th.is_alive():
            try:
                got.append(sink.recv(4096))
            except socket.timeout:
                pass
    rx = threading.Thread(target=drain, daemon=True)
    rx.start()
    return rx, got


BAD = (b"1e300,0,0,0,0,0,0", b"T,1e300,0,0,0,0,0", b"T,1e300", b"1e9,0,0,0,0,0,0",
       b"T,0,0,0,0,0,nan")


@pytest.mark.slow
def test_bad_datagrams_never_lock_out_the_good_ones(tmp_path):
    """One of each bad datagram after the 30th sample: every good sample is taken
    (none counted out of order or late), the bad ones are counted, the platform never
    parks, and what was sent keeps every limit."""
    th, result, port, sink = _serve(tmp_path, duration=4.5)
    sent = _stream(port, 150, bad_at=30, bad=BAD)
    th.join(60)
    assert not th.is_alive()
    c = result["rep"]["counts"]
    # (a sample the loaded machine queues for longer than the timeout is late: rare)
    assert c["accepted"] + c["late"] == sent and c["accepted"] >= 0.95 * sent, c
    assert c["implausible"] == 3 and c["malformed"] == 2, c
    assert c["out_of_order"] == 0 and c["clock_relocks"] == 0, c
    assert c["sent"] > 100, c
    assert result["rep"]["feasible"]
    log = (tmp_path / "out" / "serve_log.csv").read_text()
    # parked only in the silence after the stream (serve runs on past it)
    rows = [ln.split(",", 2) for ln in log.splitlines()[1:]]
    last_rx = max(float(r[0]) for r in rows if r[1] == "rx")
    assert all(float(r[0]) > last_rx for r in rows if r[1] == "park") and c["parked"] <= 1
    assert log.count(",rx,implausible,") == 3 and log.count(",rx,malformed,") == 2
    listed = json.loads((tmp_path / "out" / "manifest.json").read_text())["files"]
    assert sorted(listed) == ["report.json", "serve_log.csv"]
    sink.close()


def test_a_stepped_mru_clock_on_the_wire(tmp_path):
    """The MRU's clock jumps back 100 s at sample 60: one re-lock, the samples after it
    taken, setpoints' times on the new clock."""
    th, result, port, sink = _serve(tmp_path, duration=3.5)
    rx, got = _drain(th, sink)
    sent = _stream(port, 130, step_at=60, step=-100.0)
    th.join(60)
    assert not th.is_alive()
    rx.join(5)
    c = result["rep"]["counts"]
    assert c["clock_relocks"] == 1, c
    assert c["out_of_order"] == RELOCK_SAMPLES - 1, c
    assert c["accepted"] + c["late"] == sent - (RELOCK_SAMPLES - 1), c
    assert c["accepted"] >= 0.95 * sent, c
    t_sp = np.array([float(g.split(b",")[0]) for g in got])
    jumps = np.flatnonzero(np.diff(t_sp) < -50)
    assert jumps.size == 1 and t_sp[jumps[0]] > 0.5 and t_sp[-1] < -95, t_sp[[0, -1]]
    assert np.all(np.diff(t_sp)[np.diff(t_sp) > -50] > 0)        # otherwise increasing
    sink.close()


def test_a_killed_mpc_process_parks_the_legs_and_serve_writes_its_output(tmp_path):
    """The MPC's process killed (SIGKILL) while serve controls: the fast loop alone
    parks the legs at mid-stroke within every limit, serve stops once they are at rest
    (long before its duration), and its log and report, saying why, are written."""
    import multiprocessing
    th, result, port, sink = _serve(tmp_path, duration=60.0)
    rx, got = _drain(th, sink)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = time.monotonic()
    killed_at = None
    while th.is_alive() and time.monotonic() - t0 < 60:
        tx.sendto(_good(time.monotonic() - t0), ("127.0.0.1", port))
        if killed_at is None and len(got) > 50:
            (mpc,) = [p for p in multiprocessing.active_children() if p.name == "stewart-plan-mpc"]
            os.kill(mpc.pid, signal.SIGKILL)
            killed_at = len(got)
        time.sleep(0.02)
    tx.close()
    th.join(10)
    rx.join(5)
    sink.close()
    assert killed_at is not None and not th.is_alive()
    rep = result["rep"]
    assert rep["stopped_by"] == "mpc_process_died", rep["stopped_by"]
    assert "killed by SIGKILL" in rep["error"] and rep["counts"]["parked"] == 1
    assert rep["feasible"], rep["violations"]
    # the last setpoint: every leg at mid-stroke (75 mm of 150), at rest
    last = np.array([float(v) for v in got[-1].split(b",")])
    assert np.allclose(last[1:7], 75.0, atol=1e-6) and np.all(last[7:13] == 0), last
    assert len(got) > killed_at and time.monotonic() - t0 < 40
    listed = json.loads((tmp_path / "out" / "manifest.json").read_text())["files"]
    assert sorted(listed) == ["report.json", "serve_log.csv"]
    assert ",park,mpc_process_died," in (tmp_path / "out" / "serve_log.csv").read_text()
    assert not [p for p in multiprocessing.active_children() if p.name == "stewart-plan-mpc"]


def test_sigterm_to_serve_writes_its_log_and_manifest(tmp_path):
    """SIGTERM stops serve with 143 after it has written serve_log.csv and report.json,
    committed with their manifest."""
    f = write(tmp_path, PROBLEM, "p.toml")
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.setblocking(False)
    root = str(Path(__file__).resolve().parent.parent)
    env = dict(os.environ, PYTHONPATH=root)
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "stewart_plan", "serve", str(f), "--listen",
                             f"127.0.0.1:{port}", "--send",
                             f"127.0.0.1:{sink.getsockname()[1]}", "-o", str(out),
                             "--quiet", "--duration", "60"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env=env, cwd=tmp_path)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        # samples at 50 Hz until serve's loop runs (its first setpoint: a sample taken,
        # its signal handlers in place; the port is bound before the controller is
        # built), then 0.5 s more
        t_end = time.monotonic() + 60
        k, setpoints, until = 0, 0, None
        while until is None or k < until:
            assert time.monotonic() < t_end and proc.poll() is None, "serve sent nothing"
            tx.sendto(_good(0.02 * k), ("127.0.0.1", port))
            k += 1
            time.sleep(0.02)
            try:
                while sink.recv(4096):
                    setpoints += 1
            except BlockingIOError:
                pass
            if setpoints and until is None:
                until = k + 25
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
        tx.close()
        sink.close()
    assert proc.returncode == 143, err
    rep = json.loads((out / "report.json").read_text())
    assert rep["stopped_by"] == "SIGTERM" and rep["counts"]["accepted"] > 0
    assert rep["counts"]["sent"] >= setpoints
    listed = json.loads((out / "manifest.json").read_text())["files"]
    assert sorted(listed) == ["report.json", "serve_log.csv"]
    assert (out / "serve_log.csv").read_text().startswith("wall_s,direction,verdict,datagram\n")


def test_a_signal_while_the_stop_event_is_locked_does_not_deadlock():
    """serve's SIGTERM handler may run while the main thread holds the stop Event's own
    lock (inside ``Event.wait``): it must not take that lock (``Event.set()`` there waits
    forever), and the pacer's next sleep must still say stop."""
    event = threading.Event()
    stopping = SignalStop(event)
    done = threading.Event()

    def handler_under_the_lock():
        with event._cond:                    # where Event.wait holds it
            stopping.on_signal(signal.SIGTERM, None)
        done.set()
    th = threading.Thread(target=handler_under_the_lock, daemon=True)
    th.start()
    assert done.wait(5.0), "the signal handler waited for the stop Event's lock"
    assert stopping.requested() and stopping.signum == signal.SIGTERM
    t0 = time.monotonic()
    assert stopping.sleep(10.0) is True and time.monotonic() - t0 < 1.0
    assert not SignalStop(threading.Event()).sleep(0.01)       # no stop: it sleeps


def test_a_port_in_use_leaves_no_mpc_process(tmp_path):
    """serve on a port another socket holds fails on its bind, before the MPC's process
    is forked: no child process is left behind."""
    import multiprocessing
    problem = load_problem(write(tmp_path, PROBLEM, "p.toml"))
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    before = set(p.pid for p in multiprocessing.active_children())
    with pytest.raises(OSError):
        serve(problem, busy.getsockname(), ("127.0.0.1", 9), rate_hz=RATE_HZ,
              timeout_s=0.5, duration=1.0, quiet=True)
    left = [p for p in multiprocessing.active_children() if p.pid not in before]
    busy.close()
    assert left == []


def test_a_failure_while_serve_sets_up_its_loop_leaves_no_mpc_process(tmp_path, monkeypatch):
    """An error once the MPC's process runs but before the loop does (here the real-time
    set-up raising): the process is stopped and the signal handlers are back."""
    import multiprocessing
    from stewart_plan.control import serve as S

    def refused(*args, **kwargs):
        raise PermissionError(1, "Operation not permitted")
    monkeypatch.setattr(S, "realtime_priority", refused)
    problem = load_problem(write(tmp_path, PROBLEM, "p.toml"))
    before = set(p.pid for p in multiprocessing.active_children())
    handlers = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with pytest.raises(PermissionError):
        serve(problem, ("127.0.0.1", 0), ("127.0.0.1", 9), rate_hz=RATE_HZ,
              timeout_s=0.5, duration=1.0, quiet=True)
    left = [p for p in multiprocessing.active_children() if p.pid not in before]
    for p in left:
        p.kill()
    assert left == []
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == handlers

"""``serve`` reading an MRU's own telegrams over loopback UDP (each run bounded in time),
and ``simulate`` closing its loop through the same encoder and parser, with the MRU
away from the base (its lever arm).
"""
from __future__ import annotations

import json
import math
import socket
import time
from dataclasses import replace

import numpy as np
import pytest

from stewart_plan.cli import main
from stewart_plan.control.mru_input import Arrivals, MruClock, receive, stamp_arrivals
from stewart_plan.control.simulate import mru_samples, simulate
from stewart_plan.control.telegrams import encode, nmea_checksum
from stewart_plan.problem import load_problem
from helpers import SERVE_PROBLEM, check_every_limit, start_serve, write

DEG = math.pi / 180
PROBLEM = SERVE_PROBLEM + 'mru_format = "{fmt}"\n'


def _motion(t: float) -> np.ndarray:
    """A deck heaving 30 mm and rolling 1 deg (m, rad)."""
    w = 2 * np.pi * t / 4
    return np.array([0.0, 0.0, 0.03 * np.sin(w), 1.0 * DEG * np.sin(w), 0.0, 0.0])


def _bad(fmt: str) -> list[tuple[bytes, str]]:
    good = encode(fmt, _motion(1.0), heading_ref=1.0)
    if fmt == "psxn23":
        flipped = good[:-4] + b"%02X\r\n" % (int(good[-4:-2], 16) ^ 0x10)
        far = b"PSXN,23,1.00,2.00,400.00,0.10"
        return [(flipped, "bad_checksum"), (good[:20], "malformed"),
                (b"$" + far + b"*%02X\r\n" % nmea_checksum(far), "implausible")]
    if fmt == "em3000":
        return [(bytes([0xA1]) + good[1:], "sensor_invalid"), (good[:7], "malformed"),
                (good[:8] + (40000).to_bytes(2, "little"), "implausible")]
    return [(good[:-1], "malformed"), (good[:13] + b"Z" + good[14:], "malformed"),
            (good[:15] + b"9500" + good[19:], "implausible")]


@pytest.mark.parametrize("fmt", ["psxn23", "em3000", "tss1"])
def test_serve_reads_each_format_and_counts_the_bad_telegrams(tmp_path, fmt):
    """3 s of telegrams at 50 Hz with three bad ones in the stream: every good one taken
    (or, rarely on a loaded machine, late), each bad one counted under its verdict and
    never applied, setpoints sent within every limit; the report names the format."""
    problem = load_problem(write(tmp_path, PROBLEM.format(fmt="csv"), "p.toml"))
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    th, mru_port, result = start_serve(problem, sink.getsockname(), rate_hz=50.0,
                                       duration=4.0, ready_s=60, out=tmp_path / "out",
                                       mru_format=fmt)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    bad = _bad(fmt)
    n = 150
    t0 = time.monotonic()
    for k in range(n):
        tx.sendto(encode(fmt, _motion(0.02 * k), heading_ref=1.0), ("127.0.0.1", mru_port))
        if k in (40, 60, 80):
            tx.sendto(bad[(k - 40) // 20][0], ("127.0.0.1", mru_port))
        time.sleep(max(0.0, t0 + 0.02 * (k + 1) - time.monotonic()))
    tx.close()
    th.join(60)
    assert not th.is_alive()
    rep = result["rep"]
    c = rep["counts"]
    assert c["accepted"] + c["late"] == n and c["accepted"] >= 0.95 * n, c
    for verdict in ("malformed", "bad_checksum", "implausible", "sensor_invalid"):
        assert c[verdict] == sum(v == verdict for _, v in bad), (verdict, c)
    assert c["duplicated"] == c["out_of_order"] == c["clock_relocks"] == 0, c
    assert rep["feasible"] and c["sent"] > 100
    assert rep["controller"]["mru_format"] == fmt
    log = (tmp_path / "out" / "serve_log.csv").read_text()
    if fmt == "em3000":                    # binary telegrams logged in hex
        assert f',rx,ok,"{encode(fmt, _motion(0.0), heading_ref=1.0).hex()}"' in log
    assert json.loads((tmp_path / "out" / "report.json").read_text())["counts"] == c
    sink.close()


def test_a_telegram_is_stamped_when_it_arrived_not_when_it_is_read():
    """A datagram left 80 ms in the socket: its arrival is when it came (the kernel's
    stamp), where the kernel gives one; else when it is read.  (The kernel stamps a
    loopback datagram when its soft interrupt delivers it, which a loaded machine may
    defer past the send: of five tries, one delivered at once suffices, and a stamp is
    never later than the read.)"""
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    stamped = stamp_arrivals(rx)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tries = []
    for _ in range(5):
        before = time.monotonic()
        tx.sendto(b"x", rx.getsockname())
        sent = time.monotonic()           # (a loaded machine may stall between the two)
        time.sleep(0.08)
        data, arrival = receive(rx, stamped)
        read = time.monotonic()
        assert data == b"x" and before - 0.002 <= arrival <= read
        tries.append((arrival - sent, read - sent))
        if not stamped or arrival <= sent + 0.04:
            break
    else:
        pytest.fail(f"no datagram stamped when it came (arrival, read - sent): {tries}")
    if not stamped:
        assert arrival >= sent + 0.08
    rx.close()
    tx.close()


@pytest.fixture
def stamped_pair():
    """A loopback receiver whose datagrams the kernel stamps (:class:`Arrivals`) and a
    sender; skips where the kernel gives no stamps."""
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    arrivals = Arrivals(rx)
    if not arrivals.stamped:
        rx.close()
        pytest.skip("the kernel does not stamp arrivals here")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    yield rx, arrivals, tx
    rx.close()
    tx.close()


def test_a_datagram_held_through_the_readers_set_up_keeps_its_arrival(stamped_pair):
    """The MRU streams while serve sets up: a sample that waited over a second in the
    socket keeps the time it came, so the clock locks on it and the samples after it are
    all taken, none judged implausible, no re-lock."""
    rx, arrivals, tx = stamped_pair
    t0 = time.monotonic()
    tx.sendto(b"0.000000,0,0,0,0,0,0", rx.getsockname())
    time.sleep(1.1)
    for _ in range(10):
        tx.sendto(f"{time.monotonic() - t0:.6f},0,0,0,0,0,0".encode(), rx.getsockname())
        time.sleep(0.02)
    clock = MruClock(latency_s=0.0, timeout_s=0.5)
    rx.setblocking(False)
    verdicts = []
    first = None
    while True:
        try:
            data, arrival = arrivals.receive()
        except BlockingIOError:
            break
        first = arrival if first is None else first
        verdicts.append(clock.admit(data, arrival)[0] + ("+relock" if clock.relocked else ""))
    assert verdicts == ["ok"] * 11
    assert first - t0 < 0.5          # the first sample's arrival, not its read 1.1 s later


def test_a_stepped_wall_clock_leaves_the_kernels_stamp(monkeypatch, stamped_pair):
    """The kernel stamps on the wall clock: should that clock step (here 0.5 s ahead)
    between two reads, a stamp no longer tells how long the datagram waited, and its
    arrival is the read."""
    rx, arrivals, tx = stamped_pair
    tx.sendto(b"x", rx.getsockname())
    time.sleep(0.02)
    wall = time.time
    monkeypatch.setattr(time, "time", lambda: wall() + 0.5)
    before = time.monotonic()
    data, arrival = arrivals.receive()
    assert data == b"x" and arrival >= before


def test_serve_refuses_an_unknown_format(tmp_path, capsys):
    f = write(tmp_path, PROBLEM.format(fmt="csv"), "p.toml")
    with pytest.raises(SystemExit) as e:        # argparse's usage error
        main(["serve", str(f), "--listen", "127.0.0.1:0", "--send", "127.0.0.1:9",
              "--mru-format", "nmea"])
    assert e.value.code == 2 and "--mru-format" in capsys.readouterr().err


@pytest.mark.parametrize("text,key", [
    ('[controller]\nmru_format = "nmea"', "[controller] mru_format"),
    ("[controller]\nmru_position_m = [1, 2]", "[controller] mru_position_m"),
    ("[controller]\nmru_heading_ref_deg = 400", "[controller] mru_heading_ref_deg"),
])
def test_bad_mru_keys_name_file_and_key(tmp_path, capsys, text, key):
    f = tmp_path / "bad.toml"
    f.write_text(text + "\n")
    assert main(["simulate", str(f), "-o", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "bad.toml" in err and key in err


# --------------------------------------------------------------------------- simulate

SIM = """
[base]
kind = "sines"
duration_s = 2.0
[[base.sines]]
dof = "z"
amplitude_mm = 20.0
period_s = 3.0
[[base.sines]]
dof = "rx"
amplitude_deg = 1.5
period_s = 5.0
[smoothing]
rate_hz = 100
[controller]
predictor = "constant_velocity"
latency_s = 0.02
"""


def test_simulate_through_each_format(tmp_path, kin):
    """The closed loop through each format: the controller takes the quantised,
    format-limited samples (here the heave's 1 cm step shows in the residual), every
    limit kept on what is applied, the run reproducible."""
    base = load_problem(write(tmp_path, SIM, "s.toml"))
    t = np.arange(0, 100) * 0.02
    runs = {}
    for fmt in ("csv", "psxn23", "em3000", "tss1"):
        pb = replace(base, controller=replace(base.controller, mru_format=fmt))
        q = mru_samples(pb, t)
        true = np.array(pb.base.evaluate(t).pose)
        step = 0.01 if fmt != "csv" else 1e-12
        assert np.all(np.abs(q[:, 2] - true[:, 2]) <= step / 2 + 1e-12)
        assert np.all(np.abs(q[:, 3] - true[:, 3]) <= (0.006 * DEG if fmt != "csv" else 1e-12))
        res = simulate(pb, kin, references=False)
        check_every_limit(res, kin)
        assert res.feasible and res.report()["controller"]["mru_format"] == fmt
        runs[fmt] = res
    again = simulate(replace(base, controller=replace(base.controller, mru_format="tss1")),
                     kin, references=False)
    assert np.array_equal(again.stroke, runs["tss1"].stroke)
    # the heave's centimetre steps reach the platform; csv's full precision does not
    z_rms = {f: float(np.sqrt(np.mean(r.residual[:, 2] ** 2))) for f, r in runs.items()}
    assert all(z_rms[f] > z_rms["csv"] for f in ("psxn23", "em3000", "tss1")), z_rms


def test_simulate_with_the_mru_away_from_the_base(tmp_path, kin):
    """The MRU 5 m forward and 2 m up: what the controller takes is the base's motion
    (the transfer undone exactly with csv), so the loop is the same as with the MRU at
    the base, to rounding; with em3000 the rotation's steps times the lever arm add to
    the heave's steps."""
    base = load_problem(write(tmp_path, SIM, "s.toml"))
    at_base = simulate(base, kin, references=False)
    c = replace(base.controller, mru_position_m=(5.0, 0.0, 2.0))
    away = simulate(replace(base, controller=c), kin, references=False)
    assert np.allclose(away.stroke, at_base.stroke, rtol=0, atol=1e-7)
    assert away.report()["controller"]["mru_position_m"] == [5.0, 0.0, 2.0]
    t = np.arange(0, 100) * 0.02
    true = np.array(base.base.evaluate(t).pose)
    em = replace(base, controller=replace(c, mru_format="em3000"))
    q = mru_samples(em, t)
    # z: half a heave step plus 5.4 m times half a roll/pitch step (and a little more)
    assert np.all(np.abs(q[:, 2] - true[:, 2]) <= 0.005 + 5.4 * 0.005 * DEG * 2)
    check_every_limit(simulate(em, kin, references=False), kin)


def test_serve_says_when_it_is_ready(tmp_path, capsys):
    """Starting takes seconds (the MPC's process, the kernels): one line on stderr says
    when the loop runs, with the format and both addresses; ``quiet`` keeps it silent."""
    from stewart_plan.control.serve import serve
    problem = load_problem(write(tmp_path, PROBLEM.format(fmt="psxn23"), "p.toml"))
    problem = replace(problem, controller=replace(problem.controller, realtime="off"))
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    port = {}
    for quiet in (False, True):
        serve(problem, ("127.0.0.1", 0), sink.getsockname(), rate_hz=100.0, timeout_s=0.5,
              duration=0.1, quiet=quiet, ready=lambda p: port.setdefault(quiet, p))
        err = capsys.readouterr().err
        ready = [ln for ln in err.splitlines() if "ready" in ln]
        if quiet:
            assert ready == []
        else:
            assert ready == [f"stewart-plan serve: ready: psxn23 telegrams on "
                             f"127.0.0.1:{port[False]}, setpoints to "
                             f"127.0.0.1:{sink.getsockname()[1]}"]
    sink.close()

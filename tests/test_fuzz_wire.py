"""Fuzz suite, the wire and the signals: hostile MRU datagrams against ``serve``'s input
(the clock alone, and the service on loopback UDP), and SIGTERM at random moments of
every command that commits an output folder.

The invariants are those of ``fuzz_harness``: no sample the MRU really sent is locked
out by a bad one, every bad datagram is counted as rejected; a signal ends a command
with 130/143 and leaves its folder as before or holding one complete run committed
before the signal was sent.
"""
from __future__ import annotations

import json
import math
import random
import signal
import socket
import threading
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import FUZZ_SCALE
from fuzz_harness import CASE_TIMEOUT_S, CODES, COUNTS, previous_run, signal_run, snapshot
from helpers import wait_for_serve_loop
from stewart_plan.control.mru_input import (CLOCK_WINDOW_S, MAX_TIME_S, RELOCK_SAMPLES,
                                            MruClock)

ROOT = Path(__file__).resolve().parent.parent


def n(cases: int) -> int:
    return cases * FUZZ_SCALE


def good(t: float) -> bytes:
    return f"{t:.6f},0.001,0,{0.03 * math.sin(t):.6f},0.5,0,0".encode()


# --------------------------------------------------------------------------- bad datagrams

finite = st.floats(allow_nan=False, allow_infinity=False)
number = st.one_of(finite, st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e300,
                                            -1e300, 1e10 + 1, 361.0, 1000.5]))


@st.composite
def bad_datagram(draw, t_last: float):
    """A datagram no good stream at MRU time ``t_last`` may take: bytes, wrong fields,
    non-finite or out-of-bound values, a time off the clock by more than its window,
    a duplicate or an older time."""
    kind = draw(st.sampled_from(["bytes", "fields", "values", "far", "old"]))
    if kind == "bytes":
        return draw(st.binary(max_size=80))
    if kind == "fields":
        k = draw(st.integers(0, 12).filter(lambda k: k != 7))
        return ",".join(repr(draw(finite)) for _ in range(k)).encode()
    if kind == "values":
        v = [draw(number) for _ in range(7)]
        j = draw(st.integers(0, 6))
        v[j] = draw(st.sampled_from([float("nan"), float("inf"), 1e300, -1e300,
                                     [MAX_TIME_S * 2, 1e3 + 1, 1e3 + 1, -1e3 - 1, 360.5,
                                      -361.0, 400.0][j]]))
        return ",".join(repr(x) for x in v).encode()
    if kind == "far":
        sign = draw(st.sampled_from([1, -1]))
        off = draw(st.floats(CLOCK_WINDOW_S + 0.1, 1e9))     # beyond arrival jitter
        return good(t_last + sign * off)
    return good(t_last - draw(st.floats(0.0, 0.5)))          # a duplicate or older


@settings(max_examples=n(60))
@given(data=st.data(), latency=st.sampled_from([0.0, 0.02, 0.2]))
def test_fuzz_mru_datagrams_never_lock_out_the_stream(data, latency):
    """A 50 Hz stream with bursts of up to RELOCK_SAMPLES - 1 bad datagrams between its
    samples: every good sample is taken, every bad one rejected, the clock never
    re-locked, the watermark the last good time."""
    COUNTS["datagram"] += 1
    clock = MruClock(latency_s=latency, timeout_s=0.5)
    rng = data.draw(st.integers(0, 2**32 - 1).map(random.Random))
    t0 = rng.uniform(-1e6, 1e6)
    for k in range(60):
        t = float(f"{t0 + 0.02 * k:.6f}")            # as the datagram carries it
        arrival = 100.0 + 0.02 * k + rng.uniform(0, 0.01)
        verdict, sample = clock.admit(good(t), arrival)
        assert verdict == "ok" and not clock.relocked, (k, verdict)
        for _ in range(data.draw(st.integers(0, RELOCK_SAMPLES - 1))):
            b = data.draw(bad_datagram(t))
            verdict, sample = clock.admit(b, arrival + 0.001)
            assert verdict != "ok" and sample is None, (b, verdict)
            CODES["datagram"][verdict] += 1
        assert clock.last_t == t


def _free_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


@pytest.mark.parametrize("seed", range(2))
def test_fuzz_serve_on_the_wire(tmp_path, seed):
    """The service on loopback: a 50 Hz stream for 2 s with random bad datagrams (a
    seeded mix of the kinds above) after one sample in four; the good ones are all
    taken (or, on a loaded machine, late), the bad ones all rejected, exit 0."""
    from stewart_plan.control.serve import serve
    from stewart_plan.problem import load_problem
    COUNTS["serve"] += 1
    rng = random.Random(seed)
    p = tmp_path / "p.toml"
    p.write_text('[base]\nkind = "sines"\nduration_s = 30.0\n[[base.sines]]\ndof = "z"\n'
                 'amplitude_mm = 20.0\nperiod_s = 4.0\n[controller]\nrate_hz = 50\n'
                 'predictor = "constant_velocity"\n'
                 # no real-time set-up (as helpers.start_serve): its memory lock is the
                 # whole test process's, and its seconds on a loaded machine hold the
                 # first datagrams in the socket
                 'realtime = "off"\n')
    ready, port, result = threading.Event(), {}, {}

    def run():
        result["rep"] = serve(load_problem(p), ("127.0.0.1", 0), ("127.0.0.1", _free_port()),
                              rate_hz=50.0, duration=4.0, out=tmp_path / "out", quiet=True,
                              ready=lambda q: (port.setdefault("p", q), ready.set()))
    th = threading.Thread(target=run, daemon=True)
    th.start()
    assert ready.wait(60)
    wait_for_serve_loop(th)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    dest = ("127.0.0.1", port["p"])
    kinds = [b"\xff\xfe", b"", b"1,2", b"{t},0,0,0,0,0,nan", b"1e300,0,0,0,0,0,0",
             b"{t},1e300,0,0,0,0,0", b"{t},0,0,0,0,0,720", b"{far},0,0,0,0,0,0",
             b"DUP"]                              # the sample just sent, again
    t0 = time.monotonic()
    n_good = n_bad = 0
    for k in range(100):
        t = time.monotonic() - t0
        tx.sendto(good(t), dest)
        n_good += 1
        if k % 4 == 1:
            b = rng.choice(kinds)
            b = good(t) if b == b"DUP" else b.replace(b"{t}", f"{t:.6f}".encode()).replace(
                b"{far}", f"{t + rng.choice([-1, 1]) * rng.uniform(2, 1e8):.6f}".encode())
            tx.sendto(b, dest)
            n_bad += 1
        time.sleep(max(0.0, t0 + 0.02 * (k + 1) - time.monotonic()))
    tx.close()
    th.join(CASE_TIMEOUT_S)
    assert not th.is_alive()
    c = result["rep"]["counts"]
    assert c["received"] == n_good + n_bad, c
    assert c["accepted"] + c["late"] == n_good and c["accepted"] >= 0.95 * n_good, c
    assert c["malformed"] + c["implausible"] + c["duplicated"] + c["out_of_order"] == n_bad, c
    assert c["clock_relocks"] == 0 and result["rep"]["feasible"], c
    listed = json.loads((tmp_path / "out" / "manifest.json").read_text())["files"]
    assert sorted(listed) == ["report.json", "serve_log.csv"]


# --------------------------------------------------------------------------- signals

SIM_PROBLEM = """
[base]
kind = "sines"
duration_s = 2.0
[[base.sines]]
dof = "z"
amplitude_mm = 10
period_s = 2.0
[controller]
rate_hz = 50
predictor = "constant_velocity"
"""


@pytest.mark.parametrize("seed", [pytest.param(s, marks=pytest.mark.slow) if s == 3 else s
                                  for s in range(4)])
def test_fuzz_signals_against_simulate(tmp_path, seed):
    """SIGINT or SIGTERM at a random moment of `stewart-plan simulate`: once the process
    catches it, 130/143 (or 0 if it finished); the folder as before, or one complete
    run whose manifest was written before the signal."""
    rng = random.Random(100 + seed)
    sig = (signal.SIGINT, signal.SIGTERM)[seed % 2]
    delay = rng.uniform(0.05, 6.0)
    p = tmp_path / "p.toml"
    p.write_text(SIM_PROBLEM)
    out = tmp_path / "out"
    before = previous_run(out)
    COUNTS["signal"] += 1
    state, rc, err, t_sent = signal_run(["simulate", str(p), "-o", str(out), "--quiet"],
                                        tmp_path, delay, sig)
    expected = {signal.SIGINT: 130, signal.SIGTERM: 143}[sig]
    allowed = (0, 1, expected) if state in ("caught", "ignored") else (0, 1, expected, -sig)
    assert rc in allowed, (delay, state, rc, err)
    assert "Traceback" not in err
    after = snapshot(out)
    assert not any(n.endswith(".tmp") or n.startswith(".stewart-plan-stage") for n in after)
    if after != before:
        listed = json.loads(after["manifest.json"])["files"]
        assert "simulate.csv" in listed and all(n in after for n in listed)
        if rc == expected:
            assert (out / "manifest.json").stat().st_mtime <= t_sent

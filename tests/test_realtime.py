"""The control loop's timing: the deadline rule, the pacing on absolute deadlines, the
collector kept out of the loop, the MPC in a process of its own, and serve's setpoint
stream at 100, 200 and 500 Hz over loopback."""
from __future__ import annotations

import errno
import gc
import multiprocessing
import os
import re
import socket
import threading
import time
import weakref
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from stewart_plan import Kinematics, Platform
from stewart_plan.control import realtime as R
from stewart_plan.control.mpc_worker import MPCWorker
from stewart_plan.control.simulate import simulate
from stewart_plan.problem import load_problem

from helpers import send_mru_csv, start_serve

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"


@pytest.fixture(scope="module")
def kin():
    return Kinematics(Platform.paper())


def model_scale(T: float, **controller):
    p = load_problem(PROBLEMS / "sea_state_model_scale_ok.toml").with_duration(T)
    return replace(p, controller=replace(p.controller, **controller))


# --------------------------------------------------------------------------- deadlines

def test_a_period_is_late_when_its_setpoints_come_after_the_next_began():
    """Tick k starts when its period begins or when tick k - 1 ended (whichever is
    later) and is due when period k + 1 begins: worked by hand, a long tick makes the
    next one late too, and a tick woken late is late by that much more."""
    ms = 1e-3
    late = R.schedule_lateness(np.array([1.0, 4.9, 5.1, 12.0, 1.0, 1.0]) * ms, 5 * ms)
    # ends: 1, 9.9, 15.1, 27.1, 28.1 (started at 27.1, not 20), 29.1 (started at 28.1)
    np.testing.assert_allclose(late / ms, [1 - 5, 9.9 - 10, 15.1 - 15, 27.1 - 20,
                                           28.1 - 25, 29.1 - 30], atol=1e-9)
    assert np.sum(late > 0) == 3
    # woken 3 ms late, 2.5 ms of work: 0.5 ms past the next period's start (and the
    # next tick starts at 5.5 ms, not 5)
    woke = R.schedule_lateness([2.5 * ms, 1 * ms], 5 * ms, [3 * ms, 0.0])
    np.testing.assert_allclose(woke / ms, [5.5 - 5, 6.5 - 10], atol=1e-9)
    # work after a period's setpoints (the MPC's hand-over) delays the next tick, not
    # its own setpoints: 1 ms of work and 5 ms after it free the loop at 6 ms, and the
    # next tick's 4.5 ms end at 10.5 ms, 0.5 ms late; 3.5 ms after it would not
    after = R.schedule_lateness([1 * ms, 4.5 * ms], 5 * ms, None, [5 * ms, 0.0])
    np.testing.assert_allclose(after / ms, [1 - 5, 10.5 - 10], atol=1e-9)
    slack = R.schedule_lateness([1 * ms, 4.5 * ms], 5 * ms, None, [3.5 * ms, 0.0])
    np.testing.assert_allclose(slack / ms, [1 - 5, 9.5 - 10], atol=1e-9)


class _FakeClock:
    """``time.monotonic`` and a sleep that moves it: a loop's timing without a clock."""

    def __init__(self):
        self.now = 100.0

    def monotonic(self):
        return self.now

    def sleep(self, dt):
        self.now += dt


def test_the_pacer_keeps_absolute_deadlines_and_skips_when_far_behind(monkeypatch):
    clock = _FakeClock()
    monkeypatch.setattr(R.time, "monotonic", clock.monotonic)
    pacer = R.Pacer(0.002, sleep=clock.sleep)
    rng = np.random.default_rng(0)
    woke = []
    for _ in range(1000):                 # ticks of 0.1-1.9 ms: every period on time
        k, late = pacer.wait()
        woke.append(clock.now)
        assert late == 0.0
        clock.now += rng.uniform(1e-4, 1.9e-3)
    # no drift: period k began at start + k period, however long the ticks were
    np.testing.assert_allclose(woke, 100.0 + 0.002 * np.arange(1000), rtol=0, atol=1e-9)
    clock.now = pacer.deadline(1000) + 0.0071    # 3.55 periods behind
    k, late = pacer.wait()
    # periods 1000-1002 are over: skipped; 1003 runs, 1.1 ms after it began
    assert pacer.skipped == 3 and k == 1003
    assert late == pytest.approx(0.0011, abs=1e-9)
    assert pacer.wait()[0] == 1004 and clock.now == pytest.approx(pacer.deadline(1004))
    clock.now = pacer.deadline(1005) + 0.0031     # 1.55 periods behind: caught up
    assert [pacer.wait() for _ in range(2)] == [(1005, pytest.approx(0.0031)),
                                                (1006, pytest.approx(0.0011))]
    assert pacer.skipped == 3 and pacer.wait()[0] == 1007
    assert clock.now == pytest.approx(pacer.deadline(1007))
    # without skipping every period runs, the late ones at once
    slow = R.Pacer(0.002, sleep=clock.sleep, skip=False)
    clock.now += 0.0071
    assert [slow.wait()[0] for _ in range(5)] == [0, 1, 2, 3, 4]
    assert slow.skipped == 0


def test_the_pacer_stops_when_its_sleep_says_so():
    stop = threading.Event()
    pacer = R.Pacer(10.0, sleep=stop.wait)
    pacer.wait()
    threading.Timer(0.05, stop.set).start()
    t0 = time.monotonic()
    assert pacer.wait() is None
    assert time.monotonic() - t0 < 5.0


# --------------------------------------------------------------------------- collector

def test_inside_the_loop_the_collector_runs_only_where_the_loop_calls_it():
    """Automatic collection is off inside ``realtime_loop`` (restored after), the heap
    of the set-up is frozen, and collect_young frees the young garbage cycles."""
    assert gc.isenabled()

    class Node:
        pass
    with R.realtime_loop():
        assert not gc.isenabled() and gc.get_freeze_count() > 0
        a, b = Node(), Node()
        a.other, b.other = b, a
        ref = weakref.ref(a)
        del a, b
        assert ref() is not None          # a cycle: only the collector frees it
        R.collect_young()
        assert ref() is None
    assert gc.isenabled() and gc.get_freeze_count() == 0


def test_a_closed_loop_run_makes_no_automatic_collection(kin):
    """500 Hz for 1 s (the MPC at 50 Hz beside it): inside the loop every collection in
    this process is one the loop asked for (the young generations, collect_young);
    none is the interpreter's own (a generation-0 pass every 700 allocations, and now
    and then a full one that took 14 ms)."""
    seen = []

    def watch(phase, info):
        if phase == "start" and gc.get_freeze_count() > 0:
            seen.append(info["generation"])
    gc.callbacks.append(watch)
    try:
        res = simulate(model_scale(1.0, rate_hz=500.0, mpc_rate_hz=50.0), kin,
                       references=False)
    finally:
        gc.callbacks.remove(watch)
    assert res.report()["timing"]["ticks"] == 500
    assert seen and set(seen) == {1}, sorted(set(seen))


# --------------------------------------------------------------------------- the process

def test_the_mpc_process_returns_plans_raises_errors_and_stops():
    def job(x):
        if x < 0:
            raise ValueError(f"negative {x}")
        return {"twice": 2 * x, "array": np.arange(3) * x}
    w = MPCWorker(job, process=True)
    try:
        w.submit(21)
        out = w.collect(wait=True)
        assert out["twice"] == 42 and list(out["array"]) == [0, 21, 42]
        w.submit(-1)
        with pytest.raises(ValueError, match="negative -1"):
            w.collect(wait=True)
        assert w.collect() is None        # nothing pending
    finally:
        w.close()
    assert not [p for p in multiprocessing.active_children() if p.name == "stewart-plan-mpc"]


def test_a_run_beside_a_process_stops_it(kin):
    simulate(model_scale(0.3, rate_hz=100.0, mpc_rate_hz=50.0), kin, references=False)
    assert not [p for p in multiprocessing.active_children() if p.name == "stewart-plan-mpc"]


# --------------------------------------------------------------------------- serve

@pytest.mark.parametrize("rate", [100, 200, 500])
def test_serves_setpoint_stream_keeps_its_rate(kin, rate):
    """2 s of a 50 Hz MRU over loopback, control at 100 Hz (the MPC at 50 Hz in its own
    process), setpoints at ``rate``: the setpoints' own times advance one period per
    datagram, every period between the first datagram and the last is sent or counted
    as skipped (absolute deadlines: no drift), and the median send interval is the
    period (within a quarter: a setpoint goes out once its control tick is done, and a
    tick one period late is caught up at once).  (On an idle machine none is skipped;
    a loaded one's scheduler delays some ticks, and the loop skips rather than bursts,
    so the bound here is loose: at most half.)"""
    p = model_scale(30.0, rate_hz=100.0, mpc_rate_hz=50.0)
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.settimeout(0.1)
    got, times = [], []
    done = threading.Event()

    def drain():
        while not done.is_set():
            try:
                data = sink.recv(4096)
            except socket.timeout:
                continue
            got.append(time.monotonic())
            times.append(float(data.split(b",")[0]))
    rx = threading.Thread(target=drain)
    rx.start()
    th, port, result = start_serve(p, sink.getsockname(), rate_hz=rate, duration=2.3, kin=kin,
                                   realtime="auto")
    send_mru_csv(p, port, 2.2)
    th.join(30)
    time.sleep(0.2)
    done.set()
    rx.join(5)
    sink.close()
    rep = result["rep"]
    d = rep["deadlines"]
    period_ms = 1e3 / rate
    assert len(got) == rep["counts"]["sent"] > 0
    np.testing.assert_allclose(np.diff(times) * 1e3, period_ms, atol=2e-3)
    assert abs(d["send_interval_p50_ms"] - period_ms) <= 0.25 * period_ms
    span_periods = (got[-1] - got[0]) * 1e3 / period_ms
    # every period between the first and the last send: sent or counted as skipped (the
    # sink's own clock readings are a few periods off under load)
    assert len(got) - 1 + d["skipped_periods"] == pytest.approx(
        span_periods, abs=3 + 0.05 * span_periods)
    assert d["setpoint_deadline_misses"] == d["late_sends"] + d["skipped_periods"]
    assert d["skipped_periods"] <= 0.5 * span_periods, d
    assert rep["feasible"], rep["violations"][:3]
    # the loop's real-time set-up, as far as the system permitted it, reported
    rt = d["realtime"]
    assert rt["realtime"] == "auto" and rt["scheduler"] in ("fifo", "normal")
    assert (rt["scheduler"] == "fifo") == (not any("SCHED_FIFO" in n for n in rt["notes"]))


def test_the_benchmarks_serve_run_streams_at_its_rate():
    """``bench``'s serve run: its MRU process's telegrams are taken (the platform never
    parks), every setpoint sent arrives at the MRU process's sink, the median send
    interval is the period, and the limits hold."""
    from stewart_plan.bench_control import serve_run
    p = model_scale(3.0, rate_hz=100.0, mpc_rate_hz=50.0)
    r = serve_run(p, 100.0, 3.0)
    assert 250 <= r["sent"] <= 300 and r["received"] == r["sent"], r
    assert abs(r["send_interval_p50_ms"] - 10.0) <= 2.5, r
    assert r["accepted"] >= 100 and r["parked"] == 0, r
    assert r["feasible"] and r["skipped_periods"] <= 0.5 * r["sent"], r


def _python_snippet(code: str, **kw):
    """A Python process running ``code`` with this checkout's package, stdout piped."""
    import subprocess
    import sys
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(PROBLEMS.parent)}, **kw)


def test_the_mpc_process_ends_with_its_parent():
    """A parent that dies without closing the worker (SIGKILL) leaves no MPC process
    behind: the child sees its pipe close."""
    import os
    import signal
    code = ("import os, sys, time\n"
            "from stewart_plan.control.mpc_worker import MPCWorker\n"
            "w = MPCWorker(lambda x: x, process=True)\n"
            "print(w._proc.pid, flush=True)\n"
            "time.sleep(60)\n")
    p = _python_snippet(code)
    child = int(p.stdout.readline())
    p.send_signal(signal.SIGKILL)
    p.wait(10)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            break
        time.sleep(0.05)
    else:
        os.kill(child, signal.SIGKILL)
        pytest.fail("the MPC's process outlived its parent")


def _nap_job(x):
    time.sleep(x)
    return x


def test_a_killed_mpc_process_is_an_error_that_says_so():
    """An MPC process killed under the caller (SIGKILL) is a SolverError naming the
    signal, at once, whether a plan was awaited or a job is handed over next; no wait."""
    import signal
    from stewart_plan.errors import SolverError
    for awaited in (True, False):
        w = MPCWorker(_nap_job, process=True)
        try:
            if awaited:
                w.submit(2.0)
            os.kill(w.pid, signal.SIGKILL)
            t0 = time.monotonic()
            with pytest.raises(SolverError, match="ended unexpectedly .killed by SIGKILL"):
                if awaited:
                    w.collect(wait=True)
                else:
                    w._proc.join(5.0)
                    w.submit(0.0)
            assert time.monotonic() - t0 < 5.0
        finally:
            w.close()
    assert not [p for p in multiprocessing.active_children() if p.name == "stewart-plan-mpc"]


def test_a_parent_gone_mid_job_ends_the_mpc_process_quietly():
    """A parent that exits while its MPC process runs a job (the command line's exit on
    a signal skips the worker's close): the child ends without a traceback on the
    terminal they share."""
    import subprocess
    code = ("import os, time\n"
            "from stewart_plan.control.mpc_worker import MPCWorker\n"
            "w = MPCWorker(time.sleep, process=True)\n"
            "w.submit(0.5)\n"
            "print(w.pid, flush=True)\n"
            "os._exit(0)\n")
    p = _python_snippet(code, stderr=subprocess.PIPE)
    try:
        # stderr closes once both have gone (the child holds it too)
        out, err = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    child = int(out.split()[0])
    assert not os.path.exists(f"/proc/{child}") or \
        open(f"/proc/{child}/stat").read().split()[2] == "Z"
    assert err == "", err


def test_a_signal_while_the_mpc_process_starts_leaves_no_process(monkeypatch):
    """Ctrl-C while the worker waits for its process to be ready: the process is
    stopped before the interrupt goes on (no child left behind until the exit)."""
    import multiprocessing.connection as mc

    def interrupted(self, timeout=0.0):
        raise KeyboardInterrupt
    before = {p.pid for p in multiprocessing.active_children()}
    monkeypatch.setattr(mc.Connection, "poll", interrupted)
    with pytest.raises(KeyboardInterrupt):
        MPCWorker(_nap_job, process=True)
    monkeypatch.undo()
    left = [p for p in multiprocessing.active_children() if p.pid not in before]
    for p in left:
        p.kill()
    assert left == []


def _gone(pid: int) -> bool:
    """The process ``pid`` has ended (a zombie not yet reaped counts)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def test_closing_stops_an_mpc_process_whose_job_never_ends(monkeypatch):
    """A job that does not end (stuck: here a long sleep): collect gives up after
    ANSWER_S with a SolverError that says so, and close stops the process at once (it
    ignores SIGTERM; left running, it would outlive its parent)."""
    import signal
    from stewart_plan.control import mpc_worker
    from stewart_plan.errors import SolverError
    monkeypatch.setattr(mpc_worker, "ANSWER_S", 0.5)
    w = MPCWorker(time.sleep, process=True)
    pid = w.pid
    try:
        w.submit(60.0)
        t0 = time.monotonic()
        with pytest.raises(SolverError, match="gave no plan in 0.5 s"):
            w.collect(wait=True)
        assert time.monotonic() - t0 < 5.0
        t0 = time.monotonic()
        w.close()
        assert time.monotonic() - t0 < 5.0
        assert _gone(pid)
    finally:
        w.close()
        if not _gone(pid):
            os.kill(pid, signal.SIGKILL)


def test_closing_while_a_job_runs_on_leaves_no_process():
    """close() while a job runs on past close's own wait (5 s): the process is stopped,
    not left running its job after its parent has gone."""
    import signal
    w = MPCWorker(time.sleep, process=True)
    pid = w.pid
    try:
        w.submit(60.0)
        w.close()
        assert _gone(pid)
    finally:
        if not _gone(pid):
            os.kill(pid, signal.SIGKILL)


def test_an_mpc_worker_never_closed_does_not_hang_the_exit():
    """A worker its owner never closed (an exception on its way out, with the collector
    off, as in the loop): the interpreter's exit still ends, and the process with it
    (multiprocessing's exit handler joins its children without a timeout, and the MPC's
    process ignores the SIGTERM it sends first)."""
    import subprocess
    code = ("import gc, sys\n"
            "from stewart_plan.control.mpc_worker import MPCWorker\n"
            "gc.disable()\n"
            "w = MPCWorker(lambda x: x, process=True)\n"
            "w.cycle = w\n"
            "print(w.pid, flush=True)\n"
            "sys.exit(3)\n")
    p = _python_snippet(code)
    try:
        out, _ = p.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        p.kill()
        out, _ = p.communicate()
    child = int(out.split()[0])
    if not _gone(child):
        os.kill(child, 9)
    assert p.returncode == 3, "the exit hung on the MPC's process"


def _worker_in_a_daemon(q):
    w = MPCWorker(lambda x: x + 1, process=True)
    try:
        w.submit(41)
        q.put((w._proc is None, w._thread is not None, w.collect(wait=True)))
    finally:
        w.close()


def test_a_daemonic_process_runs_the_mpc_on_a_thread():
    """A daemonic process (a Dask worker's) may have no children: the jobs then run on
    a thread, with the same results."""
    ctx = multiprocessing.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=_worker_in_a_daemon, args=(q,), daemon=True)
    p.start()
    assert q.get(timeout=30) == (True, True, 42)
    p.join(10)
    assert p.exitcode == 0


# --------------------------------------------------------------------------- set-up

def _policy():
    return os.sched_getscheduler(0), os.sched_getparam(0).sched_priority, \
        os.sched_getaffinity(0)


def test_the_real_time_set_up_is_what_it_reports_and_is_undone_on_exit():
    """Where the system permits it (root here) the loop's thread runs SCHED_FIFO on a
    core of its own, its memory locked, the helper process on the other cores; after
    the block the thread's policy and cores are as before.  "off" changes nothing."""
    before = _policy()
    ctx = multiprocessing.get_context("fork")
    helper = ctx.Process(target=time.sleep, args=(30,), daemon=True)
    helper.start()
    try:
        with R.realtime_priority("off", (helper.pid,)) as st:
            assert _policy() == before and st["scheduler"] == "normal"
            assert not st["memory_locked"] and st["cpu"] is None
        with R.realtime_priority("auto", (helper.pid,)) as st:
            policy, prio, cpus = _policy()
            if st["scheduler"] == "fifo":
                assert policy == os.SCHED_FIFO and prio == R.RT_PRIORITY
            else:
                assert policy == before[0] and st["notes"]
            locked = int(re.search(r"VmLck:\s+(\d+)", Path("/proc/self/status").read_text())[1])
            assert (locked > 0) == st["memory_locked"]
            if len(before[2]) >= 2 and st["cpu"] is not None:
                assert cpus == {st["cpu"]}
                assert os.sched_getaffinity(helper.pid) == set(st["helper_cpus"])
                assert st["cpu"] not in st["helper_cpus"]
        assert _policy() == before
        assert int(re.search(r"VmLck:\s+(\d+)", Path("/proc/self/status").read_text())[1]) == 0
    finally:
        helper.terminate()
        helper.join(5)


def _mapping_locked_kb(addr: int) -> int:
    """The ``Locked:`` kB of the mapping that starts at ``addr`` (/proc/self/smaps)."""
    block = Path("/proc/self/smaps").read_text().split(f"{addr:x}-", 1)[1]
    return int(re.search(r"Locked:\s+(\d+) kB", block)[1])


def test_locked_memory_maps_fresh_pages_only_when_touched():
    """With the memory locked, a mapping made later (as the interpreter maps a 1 MiB
    arena inside a tick) costs no page fault when it is made, one per page when each
    is first written, and the written pages are locked (the kernel's own account)."""
    import ctypes
    import mmap
    import resource

    def faults():
        return resource.getrusage(resource.RUSAGE_THREAD).ru_minflt
    with R.realtime_priority("auto") as st:
        if not st["memory_locked"]:
            pytest.skip("memory locking not permitted here")
        f0 = faults()
        m = mmap.mmap(-1, 1 << 20)
        f1 = faults()
        for i in range(0, 1 << 19, mmap.PAGESIZE):     # its first half
            m[i] = 1
        f2 = faults()
        addr = ctypes.addressof(ctypes.c_char.from_buffer(m))
        locked = _mapping_locked_kb(addr)
        del m
    pages = (1 << 19) // mmap.PAGESIZE
    assert f1 - f0 < pages // 8                   # not filled when made (256 pages)
    assert pages <= f2 - f1 <= pages + 8           # a fault per page written
    assert locked == (1 << 19) // 1024             # exactly the written half, locked


def test_without_lock_on_fault_future_mappings_are_locked_whole(monkeypatch):
    """A kernel that refuses MCL_ONFAULT (before Linux 4.4: EINVAL) still gets every
    page locked, future mappings filled when made; one that refuses locking leaves
    the memory unlocked and says so."""
    calls = []

    class _Libc:
        def __init__(self, refuse):
            self.refuse = refuse

        def mlockall(self, flags):
            calls.append(flags)
            return -1 if self.refuse(flags) else 0

        def munlockall(self):
            calls.append("unlock")
            return 0
    monkeypatch.setattr(R, "_may_lock_all", lambda: True)
    for refuse, locked, made in ((lambda f: f & R._MCL_ONFAULT, True,
                                  [R._MCL_CURRENT, R._MCL_FUTURE | R._MCL_ONFAULT,
                                   R._MCL_CURRENT | R._MCL_FUTURE, "unlock"]),
                                 (lambda f: True, False, [R._MCL_CURRENT]),
                                 # the present pages locked, every future lock
                                 # refused: unlocked again
                                 (lambda f: f != R._MCL_CURRENT, False,
                                  [R._MCL_CURRENT, R._MCL_FUTURE | R._MCL_ONFAULT,
                                   R._MCL_CURRENT | R._MCL_FUTURE, "unlock"])):
        calls.clear()
        monkeypatch.setattr(R.ctypes, "CDLL", lambda *a, _r=refuse, **k: _Libc(_r))
        st, undo = {"memory_locked": False, "notes": []}, []
        R._lock_memory(st, undo)
        for step in undo:
            step()
        assert st["memory_locked"] is locked and calls == made
        assert bool(st["notes"]) is not locked


def test_a_refused_real_time_set_up_runs_at_normal_priority_and_says_so(monkeypatch):
    def refuse(*args, **kw):
        raise PermissionError(errno.EPERM, os.strerror(errno.EPERM))
    monkeypatch.setattr(R.os, "sched_setscheduler", refuse)
    monkeypatch.setattr(R.os, "sched_setaffinity", refuse)
    monkeypatch.setattr(R.ctypes, "CDLL", refuse)
    monkeypatch.setattr(R, "_may_lock_all", lambda: True)
    before = _policy()
    with R.realtime_priority("auto") as st:
        assert _policy() == before
        assert st["scheduler"] == "normal" and not st["memory_locked"] and st["cpu"] is None
        assert any(n.startswith("normal priority (SCHED_FIFO: Operation not permitted")
                   for n in st["notes"])
        assert any(n.startswith("memory not locked (mlockall: Operation not permitted")
                   for n in st["notes"])
    assert _policy() == before
    # under a finite lock limit, without CAP_IPC_LOCK: not locked at all (growth past the
    # limit would fail inside a tick)
    monkeypatch.setattr(R, "_may_lock_all", lambda: False)
    with R.realtime_priority("auto") as st:
        assert not st["memory_locked"]
        assert any("RLIMIT_MEMLOCK" in n for n in st["notes"])


def test_a_paced_loop_that_never_sleeps_gives_up_its_core_now_and_then(monkeypatch):
    """Every period overran (the clock 3 periods on per tick): the loop sleeps
    YIELD_S once each YIELD_AFTER_S (a real-time thread that never sleeps would hold its
    core against every ordinary thread there)."""
    clock = _FakeClock()
    monkeypatch.setattr(R.time, "monotonic", clock.monotonic)
    slept = []
    pacer = R.Pacer(0.002, sleep=lambda dt: (slept.append(dt), clock.sleep(dt))[-1],
                    skip=False)
    for _ in range(3000):               # 18 s of overrun ticks
        pacer.wait()
        clock.now += 0.006
    assert slept and all(dt == R.YIELD_S for dt in slept)
    assert len(slept) == pytest.approx(3000 * 0.006 / R.YIELD_AFTER_S, abs=2)


def test_the_floor_counts_the_machines_misses_by_the_deadline_rule():
    """The machine's floor: a bare loop whose every period's work is longer than the
    period misses every deadline; one with a tenth of its period works that long each
    period (at least), and the stalls it counts are clock gaps past STALL_S."""
    from stewart_plan.bench_control import STALL_S, floor_run
    over = floor_run(200.0, 0.2, 6e-3, 1e-3, 0.02, "off")
    assert over["ticks"] == 40 and over["deadline_misses"] == 40
    assert over["tick_p50_ms"] >= 6.0 and over["late_max_ms"] >= 40 * 1.0 - 1e-6
    ok = floor_run(200.0, 1.0, 5e-4, 1e-3, 0.02, "off")
    assert ok["ticks"] == 200 and ok["tick_p50_ms"] >= 0.5
    assert ok["stalls"] == 0 or ok["stall_max_ms"] > STALL_S * 1e3
    assert (ok["late_max_ms"] > 0) == (ok["deadline_misses"] > 0)

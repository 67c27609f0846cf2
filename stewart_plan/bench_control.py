"""The ``control`` benchmark section: the causal controller's timing in closed loop.

:func:`control_benchmark` runs ``simulate`` paced on the clock at each control rate, and
with a payload and force limits, and reports per run the period's work in wall and CPU
time, the deadline misses, the MPC's jobs and overruns, and the machine's load; and per
rate the machine's floor (:func:`floor_run`): a bare loop of the same period, set-up
and work, beside a process as busy as the MPC's, whose misses are the machine's alone.
"""
from __future__ import annotations

import copy
import multiprocessing
import os
import socket
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from .bench_forces import FORCE_PAYLOAD
from .control.realtime import Pacer, realtime_priority, schedule_lateness
from .control.simulate import reference_on, simulate
from .problem import Problem, load_toml, parse_problem

__all__ = ["control_benchmark", "floor_run", "serve_run", "STALL_S"]

#: a gap this long (s) between two clock readings of a busy loop is a stall of the
#: machine (the loop itself reads the clock every microsecond or so)
STALL_S = 1e-3


def control_benchmark(quick: bool) -> list[dict]:
    """The causal controller (stewart_plan.control) in ``simulate`` on the beyond-envelope
    sea state (the MPC's hardest: the most rows near their bounds), AR predictor, 2 s
    horizon, the MPC at 50 Hz in its own process, for 60 s at each control rate 50,
    100, 200 and 500 Hz, paced on the clock as a rig's loop runs (``paced=True``), and
    at 200 and 500 Hz again with a 20 kg payload and push and pull limits that exact
    inversion breaks at a tenth of its samples (``forces``; quick: 2 s at 50 and 500
    Hz, the second with forces).  Per run: the period's work (measurements, tick,
    setpoints) in wall time (p50, p99, max), the deadline misses (a period's setpoints
    after the next period began) and the latest, its own CPU time (p50, p99, max: what
    an idle machine's clock shows; other processes slow the wall clock, not the CPU
    time), the MPC jobs (p50, p99) and overruns (a job longer than its period), and the
    load average over the run's minute.  Then ``serve`` at 500 Hz (:func:`serve_run`),
    its setpoint stream's deadlines and send intervals."""
    path = Path(__file__).resolve().parent.parent / "problems" / "sea_state_beyond_envelope.toml"
    data = load_toml(path)
    data["base"]["duration_s"] = 2.0 if quick else 60.0       # the sea state, 60 s long
    pb = parse_problem(data, str(path))
    runs = ([(50.0, False), (500.0, True)] if quick else
            [(50.0, False), (100.0, False), (200.0, False), (500.0, False), (200.0, True),
             (500.0, True)])
    forced = None
    rows = []
    for rate, forces in runs:
        if forces and forced is None:
            forced = _with_force_limits(data, path)
        p = replace(forced if forces else pb,
                    controller=replace(pb.controller, rate_hz=rate, mpc_rate_hz=50.0))
        r = simulate(p, references=False, paced=True)
        rep = r.report()
        tm = rep["timing"]
        rows.append({"run": "controller", "rate_hz": rate, "forces": forces,
                     "mpc_rate_hz": rep["controller"]["mpc_rate_hz"],
                     "duration_s": p.duration, "ticks": tm["ticks"],
                     "tick_p50_ms": tm["step_p50_ms"], "tick_p99_ms": tm["step_p99_ms"],
                     "tick_max_ms": tm["step_max_ms"], "deadline_misses": tm["deadline_misses"],
                     "late_max_ms": tm["late_max_ms"],
                     "tick_cpu_p50_ms": tm["step_cpu_p50_ms"],
                     "tick_cpu_p99_ms": tm["step_cpu_p99_ms"],
                     "tick_cpu_max_ms": tm["step_cpu_max_ms"],
                     "cpu_over_period": tm["cpu_over_period"],
                     "mpc_job_p50_ms": tm["mpc_job_p50_ms"], "mpc_job_p99_ms": tm["mpc_job_p99_ms"],
                     "mpc_overruns": tm["mpc_overruns"],
                     "load_1min": round(os.getloadavg()[0], 2),
                     "scheduler": (tm.get("realtime") or {}).get("scheduler", "normal"),
                     "goal_met": bool(tm["deadline_misses"] == 0)})
        if not forces:
            fl = floor_run(rate, p.duration, tm["step_cpu_p50_ms"] * 1e-3,
                           tm["mpc_job_p50_ms"] * 1e-3, 1.0 / rows[-1]["mpc_rate_hz"],
                           p.controller.realtime)
            rows.append({"run": "floor", "rate_hz": rate, "forces": False,
                         "duration_s": p.duration, **fl,
                         "load_1min": round(os.getloadavg()[0], 2)})
    rate = 500.0
    p = replace(pb, controller=replace(pb.controller, rate_hz=rate, mpc_rate_hz=50.0))
    rows.append({"run": "serve", "rate_hz": rate, "forces": False, "duration_s": p.duration,
                 **serve_run(p, rate, p.duration), "load_1min": round(os.getloadavg()[0], 2)})
    return rows


def serve_run(problem: Problem, rate_hz: float, duration_s: float) -> dict:
    """``serve`` of ``problem`` on loopback at ``rate_hz`` for ``duration_s`` s, with its
    real-time set-up, fed the problem's base motion as CSV telegrams at 50 Hz by a process
    of its own, which also takes the setpoints: the stream's deadline misses (setpoints
    sent after the next period began, and periods skipped), its send intervals (p50, p99,
    max, ms), the control tick's wall time (p50, p99, max, ms), the setpoints sent and
    received, the telegrams taken, the parks and the MRU clock's re-locks (the telegrams
    queued while it set up), and the MPC's overruns."""
    from .control.serve import serve
    ctx = multiprocessing.get_context("fork")
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    listen = probe.getsockname()
    probe.close()
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    stop, got = ctx.Event(), ctx.Value("q", 0)
    mru = ctx.Process(target=_mru_stream, args=(problem, listen, sink, stop, got), daemon=True)
    mru.start()
    try:
        rep = serve(problem, listen, sink.getsockname(), rate_hz=rate_hz, timeout_s=0.5,
                    duration=duration_s, quiet=True)
    finally:
        stop.set()
        mru.join(timeout=5.0)
        if mru.is_alive():
            mru.kill()
        sink.close()
    d = rep["deadlines"]
    c = rep["counts"]
    return {"sent": c["sent"], "received": int(got.value), "accepted": c["accepted"],
            "parked": c["parked"], "clock_relocks": c["clock_relocks"],
            "deadline_misses": d["setpoint_deadline_misses"], "late_sends": d["late_sends"],
            "skipped_periods": d["skipped_periods"],
            "send_interval_p50_ms": d["send_interval_p50_ms"],
            "send_interval_p99_ms": d["send_interval_p99_ms"],
            "send_interval_max_ms": d["send_interval_max_ms"],
            "control_p50_ms": d["control_p50_ms"], "control_p99_ms": d["control_p99_ms"],
            "control_max_ms": d["control_max_ms"],
            "mpc_overruns": d["mpc_overruns"], "feasible": bool(rep["feasible"]),
            "scheduler": d["realtime"]["scheduler"]}


def _mru_stream(problem: Problem, listen, sink, stop, got) -> None:
    """The MRU for :func:`serve_run`: the base motion as CSV telegrams to ``listen`` every
    20 ms of wall time (the MRU's clock from its first), until ``stop``; the setpoints
    arriving on ``sink`` counted into ``got``."""
    t = np.arange(0.0, problem.duration + 120.0, 0.02)
    q = problem.base.evaluate(t).pose
    q = np.hstack([q[:, :3], np.degrees(q[:, 3:])])
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.setblocking(False)
    t0 = time.monotonic()
    for k in range(t.size):
        tx.sendto((f"{t[k]:.4f}," + ",".join(f"{x:.6f}" for x in q[k])).encode(), listen)
        while True:
            try:
                sink.recv(256)
            except BlockingIOError:
                break
            got.value += 1
        if stop.wait(max(t0 + 0.02 * (k + 1) - time.monotonic(), 0.0)):
            break
    tx.close()


def _busy(stop, busy_s: float, period_s: float) -> None:
    """The other core's load: busy ``busy_s`` s of every ``period_s`` s until ``stop``."""
    while not stop.is_set():
        t0 = time.monotonic()
        while time.monotonic() - t0 < busy_s:
            pass
        stop.wait(max(period_s - (time.monotonic() - t0), 0.0))


def floor_run(rate_hz: float, duration_s: float, work_s: float, helper_busy_s: float,
              helper_period_s: float, realtime: str = "auto") -> dict:
    """The machine's floor for a control loop: a bare loop paced at ``rate_hz`` for
    ``duration_s`` s, with the controller's real-time set-up (``realtime``,
    :func:`.control.realtime.realtime_priority`), whose every period is ``work_s`` s of
    reading the clock, beside a process busy ``helper_busy_s`` of every
    ``helper_period_s`` s (the MPC's duty) on the other cores.  Its misses (the deadline
    rule of :func:`.control.realtime.schedule_lateness`) are the machine's, as no
    period's work is longer than its period; ``stalls`` counts the gaps longer than
    :data:`STALL_S` between two clock readings (the loop did not run), the longest
    ``stall_max_ms``."""
    period = 1.0 / rate_hz
    n = int(round(duration_s * rate_hz))
    work = np.empty(n)
    woke = np.empty(n)
    gaps = []
    ctx = multiprocessing.get_context("fork")
    stop = ctx.Event()
    helper = ctx.Process(target=_busy, args=(stop, helper_busy_s, helper_period_s),
                         daemon=True)
    helper.start()
    try:
        with realtime_priority(realtime, (helper.pid,)) as rt:
            pacer = Pacer(period, skip=False)
            for i in range(n):
                _, woke[i] = pacer.wait()
                t0 = last = time.monotonic()
                while last - t0 < work_s:
                    now = time.monotonic()
                    if now - last > STALL_S:
                        gaps.append(now - last)
                    last = now
                work[i] = last - t0
    finally:
        stop.set()
        helper.join(timeout=5.0)
        if helper.is_alive():
            helper.terminate()
    late = schedule_lateness(work, period, woke)
    g = np.array(gaps)
    return {"ticks": n, "tick_p50_ms": float(np.percentile(work, 50)) * 1e3,
            "tick_p99_ms": float(np.percentile(work, 99)) * 1e3,
            "tick_max_ms": float(work.max()) * 1e3,
            "deadline_misses": int(np.sum(late > 0)),
            "late_max_ms": max(float(late.max()), 0.0) * 1e3,
            "stalls": int(g.size), "stall_max_ms": float(g.max()) * 1e3 if g.size else 0.0,
            "scheduler": rt["scheduler"]}


def _with_force_limits(data: dict, path) -> Problem:
    """The control section's sea state carrying the force benchmarks' payload
    (:data:`.bench_forces.FORCE_PAYLOAD`), with push and pull limits (and their 1 %
    margin) that exact inversion of its hold breaks at a tenth of its samples."""
    d = copy.deepcopy(data)
    d["payload"] = dict(FORCE_PAYLOAD)
    pb = parse_problem(d, str(path))
    t = np.arange(0.0, pb.duration, 0.01)
    ref = reference_on(pb, t).centre()
    b = pb.base.evaluate(t)
    F = pb.dynamics().leg_forces(ref.pose, b.pose, ref.rate, b.rate, ref.acc, b.acc)
    lim = float(np.quantile(np.max(np.abs(F), axis=1), 0.9)) / 0.99
    d["platform"] = {**d["platform"], "max_push_force_N": lim, "max_pull_force_N": lim}
    return parse_problem(d, str(path))

"""The causal controller on the wire (``stewart-plan serve``): UDP in, UDP out.

* In: one datagram per MRU telegram, of ``[controller] mru_format`` (or ``mru_format``):
  csv ``t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg`` (the base pose in {abs}), or an MRU's
  own $PSXN,23, EM Attitude 3000 or TSS1 telegram (:mod:`.telegrams`; those carry no
  time: each is stamped at its arrival minus ``latency_s``).  Malformed, bad-checksum,
  sensor-invalid, implausible (values no MRU sends, or a time far ahead of the MRU
  clock), duplicated, out-of-order and late (older than ``timeout_s`` on arrival)
  telegrams are counted and ignored, each as a whole; only the samples taken move the
  MRU clock.  Each sample taken is carried from the MRU's point (``mru_position_m``) to
  the base (:mod:`.mru_input`).
* Out: one datagram per setpoint tick, ASCII ``t_s,D1_mm,...,D6_mm,v1_mm_s,...,v6_mm_s``;
  ``t_s`` is on the MRU's clock (the local clock plus the offset of the freshest sample,
  plus ``latency_s``, at the first setpoint, then one setpoint period per tick): the
  time the setpoint is meant for.  Nothing is sent before the
  first sample (the MRU clock is unknown); the legs wait at mid-stroke.
* After ``timeout_s`` without a valid sample the legs move to mid-stroke within every
  limit (parking) and the service says so on stderr; control resumes with the data.
* Should the MPC's process end under it (killed, say), the fast loop alone parks the
  legs at mid-stroke within every limit and the service stops once they are at rest.
* It stops on SIGINT, SIGTERM or after ``duration`` s and writes ``serve_log.csv`` (every
  datagram received and sent) and ``report.json`` (counts, deadlines, the limits check of
  what was sent).
* The loop is paced on the monotonic clock against absolute deadlines (period k begins
  ``k / rate_hz`` s after the start: no drift); a loop two periods behind or more skips
  the periods already over rather than burst (one behind, it sends the late one at
  once).  The report counts the setpoints sent
  after the next period began and the periods skipped, and gives the send intervals.
"""
from __future__ import annotations

import contextlib
import math
import signal
import socket
import sys
import threading
import time

import numpy as np

from .. import feasibility
from ..errors import SolverError, input_error
from ..kinematics import Kinematics
from .controller import CausalController, realtime_loop
from .mru_input import Arrivals, MruInput, parse_sample
from .quantised import estimator_for
from .realtime import Pacer, collect_young, realtime_priority
from ..planner import hold_reference
from .simulate import mpc_rate_of, reference_on
from .telegrams import FORMATS

__all__ = ["parse_address", "parse_sample", "serve", "SERVE_OUTPUTS"]

SERVE_OUTPUTS = ("serve_log.csv", "report.json")


def parse_address(text: str, key: str) -> tuple[str, int]:
    """``HOST:PORT`` -> (host, port); a one-line error naming ``key`` otherwise."""
    host, sep, port = str(text).rpartition(":")
    if not sep or not host:
        raise input_error(f"expected HOST:PORT, got {text!r}", key=key)
    try:
        p = int(port)
    except ValueError:
        raise input_error(f"expected a port number after ':', got {port!r}", key=key) from None
    if not 0 <= p <= 65535:
        raise input_error(f"port {p} is not in 0..65535", key=key)
    return host, p


def serve(problem, listen: tuple[str, int], send: tuple[str, int], *, rate_hz: float = 100.0,
          timeout_s: float = 0.5, duration: float | None = None, out=None,
          stop: threading.Event | None = None, ready=None, quiet: bool = False,
          kin: Kinematics | None = None, mru_format: str | None = None) -> dict:
    """Run the service until ``stop`` is set, a signal (main thread only) or ``duration``.

    ``mru_format``: the telegrams read (default ``[controller] mru_format``).

    ``ready(port)`` is called with the bound listening port once it listens.  Returns the
    report (also written to ``out``/report.json with ``out``/serve_log.csv when ``out``).
    """
    # Long (~170 lines) on purpose: one real-time loop whose state (the sockets, the clock
    # offset, the last sample, counters, the tick clock) lives in locals read on every
    # tick.  Split up, that state would have to travel through every piece or hide in an
    # object, and the timing path (receive, control, send, sleep) would no longer read in
    # one place.
    from ..files import staged_output, write_json_atomic, write_text_atomic
    c = problem.controller
    sub = rate_hz / c.rate_hz
    if abs(sub - round(sub)) > 1e-6 or round(sub) < 1:
        raise input_error(f"the setpoint rate {rate_hz:g} Hz must be a whole multiple of the "
                          f"control rate [controller] rate_hz = {c.rate_hz:g} Hz",
                          key="--rate-hz")
    if c.predictor == "oracle":
        raise input_error("\"oracle\" knows the future: it cannot serve a real MRU", problem.source,
                          key="[controller] predictor")
    if not timeout_s > 0:
        raise input_error(f"expected a positive timeout, got {timeout_s:g}", key="--timeout-s")
    if mru_format is not None and mru_format not in FORMATS:
        raise input_error(f"expected one of {', '.join(FORMATS)}, got {mru_format!r}",
                          key="--mru-format")
    sub = int(round(sub))
    kin = kin or Kinematics(problem.platform)
    dt_c = 1.0 / c.rate_hz
    # the reference on a grid from 0; times beyond it hold its last value
    span = problem.duration + c.horizon_s + 3600.0 if problem.reference_kind != "hold" else 0
    ref_hold = problem.reference_kind == "hold" and not problem.washout
    # the controller plans the platform's centre (its cost acts at the tool point)
    if not ref_hold:
        ref_grid = reference_on(problem, np.arange(0.0, span, dt_c)).centre()
    held = hold_reference([0.0], problem.reference_pose, problem.tool_point).centre().pose[0]

    def reference(times):
        from ..planner import Reference
        if ref_hold:
            return hold_reference(times, held)
        i = np.clip(np.round(times / dt_c).astype(int), 0, ref_grid.t.size - 1)
        return Reference(times, ref_grid.pose[i], ref_grid.rate[i], ref_grid.acc[i])

    # the sockets first: a port in use must leave no MPC process behind
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx = None
    try:
        rx.bind(listen)
        rx.setblocking(False)
        arrivals = Arrivals(rx)
        tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        ctrl = CausalController(kin, reference, estimator_for(c), rate_hz=c.rate_hz,
                                horizon_s=c.horizon_s, setpoint_rate_hz=rate_hz,
                                options=problem.planner,
                                dead_band=c.dead_band, mpc_rate_hz=mpc_rate_of(c),
                                threaded=True, process=True)
    except BaseException:
        rx.close()
        if tx is not None:
            tx.close()
        raise
    stopping = SignalStop(stop or threading.Event())
    old = {}
    setup = contextlib.ExitStack()
    # the MPC's process runs from here: the finally below stops it, whatever is raised
    try:
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                old[s] = signal.signal(s, stopping.on_signal)
        if ready is not None:
            ready(rx.getsockname()[1])
        counts = {"received": 0, "accepted": 0, "malformed": 0, "implausible": 0,
                  "duplicated": 0, "out_of_order": 0, "late": 0, "clock_relocks": 0, "sent": 0,
                  "send_errors": 0, "parked": 0, "bad_checksum": 0, "sensor_invalid": 0}
        log: list[str] = []
        sent_rows: list[list[float]] = []
        lateness: list[float] = []
        ctrl_ms: list[float] = []
        period = 1.0 / rate_hz
        sends: list[tuple[float, float]] = []     # (sent at, next period's start)
        clock = MruInput(mru_format or c.mru_format, c.latency_s, timeout_s,
                         c.mru_position_m, c.mru_heading_ref)
        last_rx = None
        parked = True
        tick = 0
        t_origin = None
        failure: list[SolverError] = []     # the MPC's process gone: its error

        def mpc(call, *args, **kw) -> None:
            """A call into the controller's MPC side.  The MPC's process gone (killed,
            say): the fast loop alone parks the legs at mid-stroke, within every limit,
            and the service ends once they are at rest, its log and report written."""
            try:
                call(*args, **kw)
            except SolverError as exc:
                if exc.status != "mpc_process_died" or failure:
                    raise
                failure.append(exc)
                ctrl.park(handover=False)
                counts["parked"] += 1
                log.append(f"{time.monotonic() - t_start:.6f},park,{exc.status},")
                if not quiet:
                    print(f"stewart-plan serve: {exc}: parking the legs at mid-stroke",
                          file=sys.stderr)
        setup.enter_context(realtime_loop())      # frozen heap, BLAS on one thread
        # memory locked, a core of its own, SCHED_FIFO, where the system permits them
        rt = setup.enter_context(realtime_priority(c.realtime, (ctrl.worker.pid,)))
        # absolute deadlines on the monotonic clock: period k begins at t_start + k period
        pacer = Pacer(period, sleep=stopping.sleep)
        t_start = pacer.start
        if not quiet:
            # starting (the MPC's process, the kernels) takes seconds: say when it controls
            print(f"stewart-plan serve: ready: {clock.fmt} telegrams on "
                  f"{listen[0]}:{rx.getsockname()[1]}, setpoints to {send[0]}:{send[1]}",
                  file=sys.stderr)
        while not stopping.requested():
            woke = pacer.wait()               # far behind: it skips, never bursts
            if woke is None:
                break
            k, late = woke
            if duration is not None and pacer.deadline(k) - t_start >= duration:
                break
            lateness.append(late)
            # ---- drain the socket
            while True:
                try:
                    data, arrival = arrivals.receive()
                except (BlockingIOError, InterruptedError):
                    break
                except OSError:
                    break
                counts["received"] += 1
                text = clock.log_text(data)
                verdict, sample = clock.admit(data, arrival)
                if verdict != "ok":
                    counts[verdict] += 1
                else:
                    counts["accepted"] += 1
                    if clock.relocked:
                        # the MRU's clock stepped: the history on the old one goes, the
                        # setpoints' times continue on the new one
                        counts["clock_relocks"] += 1
                        ctrl.new_clock(estimator_for(c))
                        if t_origin is not None:
                            t_origin = clock.now(arrival) - counts["sent"] * period
                    last_rx = arrival
                    ctrl.observe(*sample)
                log.append(f"{arrival - t_start:.6f},rx,{verdict},\"{text}\"")
            # ---- control
            now = time.monotonic()
            silent = last_rx is None or now - last_rx > timeout_s
            if tick % sub == 0 and not failure:
                if silent:
                    if not parked:
                        mpc(ctrl.park)
                        parked = True
                        counts["parked"] += 1
                        if not quiet:
                            print(f"stewart-plan serve: no MRU data for {timeout_s:g} s: "
                                  "parking the legs at mid-stroke", file=sys.stderr)
                        log.append(f"{now - t_start:.6f},park,,")
                else:
                    if parked and not quiet and counts["parked"]:
                        print("stewart-plan serve: MRU data again: controlling", file=sys.stderr)
                    parked = False
                    t0 = time.perf_counter()
                    # a plan not ready when due: the last one stays (an MPC overrun); the
                    # tick's time is its period's start on the MRU's clock, so the slack
                    # before it could make its targets (below)
                    mpc(ctrl.control_tick, clock.now(pacer.deadline(k)), wait=False,
                        slack=True)
                    ctrl_ms.append(1e3 * (time.perf_counter() - t0))
            tick += 1
            st = ctrl.setpoint_tick()
            # (at the park's end ruckig's state is at rest to rounding: 1 nm/s, 1 nm/s²)
            at_rest = bool(failure) and max(np.abs(st.velocity).max(),
                                            np.abs(st.acceleration).max()) < 1e-9
            if clock.offset is None:
                mpc(ctrl.handover)
                _collect_in_slack(pacer, k)
                if at_rest:
                    break
                continue
            # on the MRU clock, on the setpoint grid from the first one sent (the legs'
            # state is one setpoint period per tick)
            if t_origin is None:
                t_origin = clock.now(time.monotonic())
            t_sp = t_origin + counts["sent"] * period
            D = (st.length - problem.platform.min_length) * 1e3
            v = st.velocity * 1e3
            row = [t_sp] + list(D) + list(v)
            msg = ",".join(f"{x:.6f}" for x in row)
            try:
                tx.sendto(msg.encode("ascii"), send)
                sends.append((time.monotonic(), pacer.deadline(k + 1)))
                counts["sent"] += 1
                sent_rows.append(row + list(st.acceleration * 1e3))
            except OSError:
                counts["send_errors"] += 1
            log.append(f"{time.monotonic() - t_start:.6f},tx,ok,\"{msg}\"")
            # once the setpoint is out: the MPC's hand-over the control tick left (the
            # next job sent, the plan due at the next MPC tick taken) and, controlling,
            # what the next tick's targets take from the plan and the reference (they
            # serve it if no sample moves the MRU clock meanwhile, else it makes its own)
            ahead = not parked and not failure and tick % sub == 0
            mpc(ctrl.handover, clock.now(pacer.deadline(k + 1)) if ahead else None)
            _collect_in_slack(pacer, k)
            if at_rest:             # parked after the MPC's process went: the last row sent
                break
    finally:
        ctrl.close()
        setup.close()                  # the priority, then the loop's set-up
        rx.close()
        tx.close()
        for s, h in old.items():
            signal.signal(s, h)
    report = _report(problem, counts, sent_rows, lateness, ctrl_ms, period, dt_c, ctrl,
                     stopping.signum, sends, pacer.skipped)
    report["deadlines"]["realtime"] = rt
    rc = report["controller"]            # the keys' own units, the format actually read
    rc["mru_format"] = clock.fmt
    ref = rc.pop("mru_heading_ref")
    rc["mru_heading_ref_deg"] = None if ref is None else math.degrees(ref)
    if failure:
        report["stopped_by"] = failure[0].status
        report["error"] = str(failure[0])
    if out is not None:  # committed with a manifest, as `run` does (a signal's stop too)
        with staged_output(out, SERVE_OUTPUTS) as stage:
            write_text_atomic(stage.path / "serve_log.csv",
                              "wall_s,direction,verdict,datagram\n" + "\n".join(log) + "\n")
            write_json_atomic(stage.path / "report.json", report)
    return report


class SignalStop:
    """serve's stop: ``event`` set by another thread, or SIGINT/SIGTERM recorded by
    :meth:`on_signal`.  The handler only records: it runs in the main thread, which may
    be inside ``event.wait`` holding the Event's own lock, where ``event.set()`` would
    wait for that lock forever.  :meth:`sleep` (the pacer's, at most 50 ms a call) sees
    the record when it wakes."""

    def __init__(self, event: threading.Event):
        self.event = event
        self.signum: int | None = None

    def on_signal(self, signum, frame) -> None:
        self.signum = signum

    def requested(self) -> bool:
        return self.event.is_set() or self.signum is not None

    def sleep(self, dt: float) -> bool:
        """Sleep at most dt s; true to stop."""
        return self.requested() or self.event.wait(dt) or self.signum is not None


def _collect_in_slack(pacer: Pacer, k: int) -> None:
    """The young objects collected while half of period k is still to run."""
    if time.monotonic() < pacer.deadline(k + 1) - pacer.period / 2:
        collect_young()


def _report(problem, counts, rows, lateness, ctrl_ms, period, dt_c, ctrl, sig, sends=(),
            skipped: int = 0) -> dict:
    lat = np.array(lateness) * 1e3
    cm = np.array(ctrl_ms)
    sent_at = np.array([s[0] for s in sends])
    gap = np.diff(sent_at) * 1e3                  # the stream's send intervals, ms
    late_sends = int(sum(a > due for a, due in sends))

    def q(a, p):
        return float(np.percentile(a, p)) if a.size else 0.0
    rep = {"counts": counts,
           "deadlines": {"setpoint_period_ms": period * 1e3, "control_period_ms": dt_c * 1e3,
                         "tick_late_p50_ms": q(lat, 50), "tick_late_p99_ms": q(lat, 99),
                         "tick_late_max_ms": float(lat.max()) if lat.size else 0.0,
                         "setpoint_deadline_misses": late_sends + int(skipped),
                         "late_sends": late_sends, "skipped_periods": int(skipped),
                         "send_interval_p50_ms": q(gap, 50),
                         "send_interval_p99_ms": q(gap, 99),
                         "send_interval_max_ms": float(gap.max()) if gap.size else 0.0,
                         "send_jitter_p99_ms": q(np.abs(gap - period * 1e3), 99),
                         "control_p50_ms": q(cm, 50), "control_p99_ms": q(cm, 99),
                         "control_max_ms": float(cm.max()) if cm.size else 0.0,
                         "control_deadline_misses": int(np.sum(cm > dt_c * 1e3)),
                         "mpc_overruns": int(ctrl.counts["mpc_overruns"]),
                         "mpc_skipped": int(ctrl.counts["mpc_skipped"])},
           "controller": {**{k: v for k, v in problem.controller.as_dict().items()
                             if k != "noise"},
                          "ticks": dict(ctrl.counts),
                          "fallback_reasons": ctrl.fallback_reasons()},
           "stopped_by": {None: "duration", signal.SIGINT: "SIGINT",
                          signal.SIGTERM: "SIGTERM"}.get(sig, str(sig))}
    if len(rows) >= 2:
        a = np.array(rows)
        # the legs' time: one setpoint period per row sent (the rows' own times are on
        # the MRU clock, which jumps where it was re-locked)
        t = a[0, 0] + period * np.arange(a.shape[0])
        chk = feasibility.check_setpoints(problem.platform, t, a[:, 1:7] * 1e-3,
                                          a[:, 7:13] * 1e-3, a[:, 13:19] * 1e-3,
                                          source="sent setpoints")
        rep.update({"feasible": bool(chk.feasible),
                    "violations": [v.to_dict() for v in chk.violations],
                    "margins": {k: m.to_dict() for k, m in chk.margins.items()}})
    else:
        rep.update({"feasible": True, "violations": [], "margins": {}})
    if problem.tool_point is not None:
        rep["tool_point_m"] = [float(v) for v in problem.tool_point]
    return rep

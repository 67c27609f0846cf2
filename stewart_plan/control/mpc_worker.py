"""The MPC at its own rate: one plan per MPC period, computed beside the fast loop.

A job is submitted at an MPC tick ``t`` with the measurements that arrived since the
last one; its :class:`Plan` starts at ``t + 1 / mpc_rate_hz`` (the *activation* time:
the fast loop uses it from the next MPC tick on).  The delay is one MPC period whatever
the solve took, so a run is a function of its inputs alone: the same seed gives the
same run, on a thread, in a process or inline.  :class:`MPCWorker` runs the jobs in a
process of their own (``process=True``: forked with the job's state, it holds its own
interpreter, so the fast loop never waits for the MPC's Python code), on a thread
(``threaded=True``) or at submission (``threaded=False``, for tests and one-shot use).
"""
from __future__ import annotations

import atexit
import functools
import math
import mmap
import select
import signal
import struct
import threading
import time
from dataclasses import dataclass, field

import numpy as np
from multiprocessing.reduction import ForkingPickler

from ..errors import SolverError
from .realtime import collect_young

__all__ = ["Plan", "JobTiming", "MPCWorker"]

#: the MPC thread's stack: CasADi's forward kinematics (a rootfinder) overflowed the
#: default thread stack (a segmentation fault) where the main thread's was enough
STACK_BYTES = 64 * 1024 * 1024
#: the memory shared with the MPC's process, where its plans land (bytes): a packed
#: plan at 500 Hz is 24 kB; a larger one travels through the pipe
SLOT_BYTES = 256 * 1024
#: the notice that a packed plan is in the slot, followed by its length ("<q")
_IN_SLOT = b"SPS1"
#: how long (s) :meth:`MPCWorker.collect` waits for the MPC's process to answer before it
#: gives up on it (stopped or stuck: a job takes milliseconds)
ANSWER_S = 120.0


@dataclass
class Plan:
    """One MPC solution in time.

    ``start`` s: its knot 0 (the activation time); ``dt`` s its knot period;
    ``dev`` (n, 18) the deviation state (delta, delta', delta'') from the reference at
    knots 0..n-1; ``base_dt`` s and ``base_pose``/``base_rate``/``base_acc`` (m, 6): the
    latency-compensated base estimate on the fast grid ``start + j base_dt``
    (``planned_base``: the MPC's own forecast there, (pose, rate, acc)); ``ok`` the
    QP succeeded (else ``dev`` is zero: the fast loop tracks the reference on the
    forecast and the guard decides); ``mpc_s``/``predict_s``/``total_s`` the job's
    compute times; ``counts`` what the job did ("qp_fail", "reanchor")."""

    start: float
    dt: float
    dev: np.ndarray
    base_dt: float
    base_pose: np.ndarray
    base_rate: np.ndarray
    base_acc: np.ndarray
    ok: bool
    planned_base: tuple | None = None
    mpc_s: float = 0.0
    predict_s: float = 0.0
    total_s: float = 0.0
    reason: str = ""
    counts: dict | None = None
    #: the catch-up's force headroom at the plan's start, m/s^2 (None: the limits
    #: alone bind; :meth:`~.controller.CausalController.catch_up_headroom`)
    headroom: float | None = None
    _jerk: np.ndarray | None = field(default=None, init=False, repr=False, compare=False)

    def timing(self) -> "JobTiming":
        """What a record of the job keeps (its times), without the plan's arrays."""
        return JobTiming(self.start, self.total_s, self.mpc_s, self.predict_s)

    @property
    def span(self) -> float:
        """How far past ``start`` (s) the plan reaches (its fast-grid forecast)."""
        return (self.base_pose.shape[0] - 1) * self.base_dt

    def deviations(self, taus) -> np.ndarray:
        """Deviation states (len(taus), 18) at ``taus`` s after ``start``: between knots
        the B-spline is a cubic, so the Taylor expansion from the knot before with the
        knot interval's constant jerk is exact."""
        n, h = self.dev.shape[0], self.dt
        jerks = self.knot_jerks()
        out = np.empty((len(taus), 18))
        # on Python floats, row by row: the same operations in the same order as on
        # (len(taus), 6) arrays, a third of their cost for the loop's two times
        for i, x in enumerate(taus):
            x = float(x)
            k = int(min(max(math.floor(x / h + 1e-9), 0), n - 2))
            s = x - k * h
            # s^3 by the scalar power: numpy's vectorised power may differ in the last
            # bit between builds, and the setpoints must not
            s3 = s ** 3
            d, jk = self.dev[k].tolist(), jerks[k].tolist()
            p, v, a = d[0:6], d[6:12], d[12:18]
            out[i] = ([p[c] + v[c] * s + a[c] * s * s / 2 + jk[c] * s3 / 6 for c in range(6)]
                      + [v[c] + a[c] * s + jk[c] * s * s / 2 for c in range(6)]
                      + [a[c] + jk[c] * s for c in range(6)])
        return out

    def knot_jerks(self) -> np.ndarray:
        """Each knot interval's constant jerk (n - 1, 6) of the deviation, computed
        once a plan."""
        if self._jerk is None:
            self._jerk = (self.dev[1:, 12:18] - self.dev[:-1, 12:18]) / self.dt
        return self._jerk

    def bases(self, taus, planned: bool = False):
        """Base pose, rate, acc (len(taus), 6) each at ``taus`` s after ``start`` (the
        nearest fast-grid points): the latency-compensated estimate, or with ``planned``
        the forecast the MPC planned with."""
        m = self.base_pose.shape[0]
        j = [int(min(max(round(x / self.base_dt), 0), m - 1)) for x in taus]
        src = self.planned_base if planned and self.planned_base is not None else \
            (self.base_pose, self.base_rate, self.base_acc)
        return src[0][j], src[1][j], src[2][j]


@dataclass(frozen=True, slots=True)
class JobTiming:
    """One MPC job's record: its plan's ``start`` s and the job's compute times
    ``total_s``, ``mpc_s``, ``predict_s`` (:class:`Plan`'s), without the plan's arrays
    (a run's records keep every job's)."""

    start: float
    total_s: float
    mpc_s: float
    predict_s: float


def _job_process(job, conn, parent_end, codec=None, slot=None) -> None:
    """The MPC's process: run each job received on ``conn`` and send back (plan, None)
    or (None, the exception), or the plan packed by ``codec`` (:class:`MPCWorker`;
    written into ``slot``, the memory shared with the parent, where it fits, and only
    its length sent); stop on None or when the other end closes (the parent's
    end, inherited by the fork, is closed here, so a parent that dies ends this one).
    Its objects are frozen out of the collector's sight and its young ones collected
    after each job, as in the loop; SIGINT and SIGTERM are the parent's to handle (it
    stops this one).  A parent gone while this one sets up or runs a job (its pipe
    broken) ends this one quietly: the parent's own exit said what happened."""
    from .realtime import realtime_loop
    parent_end.close()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_IGN)
    with realtime_loop(collect=False):
        try:
            _serve_jobs(job, conn, codec, slot)
        except OSError:             # the parent has gone (EPIPE, ECONNRESET)
            return


def _serve_jobs(job, conn, codec, slot) -> None:
    """(The MPC's process) The job loop of :func:`_job_process`."""
    conn.send("ready")        # set up (its heap frozen): the first job waits no longer
    while True:
        try:
            args = _loads(conn.recv_bytes(), codec, 1)
        except (EOFError, OSError):
            return
        if args is None:
            return
        try:
            out = (job(*args), None)
        except BaseException as exc:      # re-raised in the parent by collect
            out = (None, exc)
        try:
            _send(conn, out[0] if out[1] is None else None, out, codec, 2, slot)
        except OSError:
            raise
        except Exception as exc:          # an exception that does not pickle
            conn.send((None, RuntimeError(f"the MPC's job failed: {out[1]!r}: {exc}")))
        collect_young()


def _send(conn, obj, fallback, codec, k: int, slot=None) -> None:
    """Send ``obj`` packed by ``codec[k]`` where it packs, else ``fallback`` pickled.
    With a ``slot`` (shared memory) what fits there is written there and only its
    length sent: the pipe then carries no message of more than one write (the pipe's
    own messages past 16 kB are two writes, and a reader woken by the first waited
    inside its read until the writer, preempted in between, wrote the second)."""
    data = None if codec is None or obj is None else codec[k](*(obj if k == 0 else (obj,)))
    if slot is None:
        if data is None:
            conn.send(fallback)
        else:
            conn.send_bytes(data)
        return
    if data is None:
        data = ForkingPickler.dumps(fallback)
    if len(data) <= len(slot):
        slot[:len(data)] = data
        data = _IN_SLOT + struct.pack("<q", len(data))
    conn.send_bytes(data)


def _loads(data: bytes, codec, k: int, slot=None):
    """What :func:`_send` sent: pickled (a pickle's first byte is 0x80), or packed by
    ``codec`` (unpacked by ``codec[k]``); read from ``slot`` when the message says so
    (a copy: the next job writes there again)."""
    if slot is not None and data[:len(_IN_SLOT)] == _IN_SLOT:
        n, = struct.unpack_from("<q", data, len(_IN_SLOT))
        data = slot[:n]
    if data[:1] == b"\x80" or codec is None:
        return ForkingPickler.loads(data)
    return codec[k](data)


def _kill_if_alive(proc) -> None:
    """(At the interpreter's exit) Stop an MPC process its worker did not close."""
    if proc.is_alive():
        proc.kill()
        proc.join(timeout=5.0)


class MPCWorker:
    """Runs ``job(*args) -> Plan`` one at a time, in a process, on a thread or inline.

    :meth:`submit` hands over a job (the worker must be idle: :attr:`pending` false);
    :meth:`collect` returns its plan, waiting for it with ``wait`` (``simulate``: the
    plan is due, so the run stays the same whatever the solve took) or None while it
    is still running (``serve``: the fast loop keeps the last plan).  An exception in a
    job is raised again by :meth:`collect`.

    ``process``: the jobs run in a child process forked here, holding a copy of
    everything the job reaches (so what a job changes stays there: the caller must
    not read it, only the plans); the arguments and plans travel pickled (tens of
    microseconds), or packed by ``codec`` where it packs them: (args -> bytes | None,
    bytes -> args, plan -> bytes | None, bytes -> plan), :data:`.handover.HANDOVER`.
    The process's replies (up to :data:`SLOT_BYTES`) land in memory shared with it,
    touched before the loop, and the pipe carries only a notice of one write: once
    :meth:`ready`, :meth:`collect` reads without waiting for the process.  A daemonic
    process (a Dask worker's, say) may have no children, and a platform without
    ``fork`` cannot copy the job's state: there the jobs run on a thread (the same
    run)."""

    def __init__(self, job, threaded: bool = True, process: bool = False, codec=None):
        import multiprocessing
        self.job = job
        self.codec = codec
        self.threaded = threaded or process
        self._conn = self._proc = None
        process = process and not multiprocessing.current_process().daemon and \
            "fork" in multiprocessing.get_all_start_methods()
        self._slot = self._poll = None
        self._stuck = False
        if process:
            ctx = multiprocessing.get_context("fork")
            self._conn, child = ctx.Pipe()
            self._slot = mmap.mmap(-1, SLOT_BYTES)      # shared with the child
            self._slot.write(bytes(SLOT_BYTES))         # its pages touched now
            self._proc = ctx.Process(target=_job_process,
                                     args=(job, child, self._conn, codec, self._slot),
                                     name="stewart-plan-mpc", daemon=True)
            self._proc.start()
            child.close()
            # an owner that never closes the worker (an exception on its way) must not
            # hang the exit: multiprocessing's own exit handler joins its children
            # without a timeout, and this one ignores the SIGTERM it sends first
            self._at_exit = functools.partial(_kill_if_alive, self._proc)
            atexit.register(self._at_exit)
            # the pipe's readiness in one system call (Connection.poll builds a
            # selector per call: tens of microseconds of a fast period)
            self._poll = select.poll()
            self._poll.register(self._conn.fileno(), select.POLLIN)
            try:
                started = self._conn.poll(60.0) and self._conn.recv() == "ready"
            except (EOFError, OSError):       # the child died before it was ready
                started = False
            except BaseException:             # a signal's unwinding: no child left behind
                self._stop_process()
                raise
            if not started:
                self._stop_process()
                raise RuntimeError("the MPC's process did not start")
        #: the caller's time spent waiting for plans or running jobs inline (wall s,
        #: its thread's CPU s): the MPC's share, not the caller's own work (handing a
        #: job over and taking its plan are the caller's)
        self.waited = [0.0, 0.0]
        self._args = None
        self._result = None
        self._error: BaseException | None = None
        self._pending = False
        self._done = threading.Event()
        self._go = threading.Event()
        self._closed = False
        self._thread = None
        if self.threaded and not process:
            old = threading.stack_size(STACK_BYTES)
            try:
                self._thread = threading.Thread(target=self._run, name="stewart-plan-mpc",
                                                daemon=True)
                self._thread.start()
            finally:
                threading.stack_size(old)

    def _run(self) -> None:
        while True:
            self._go.wait()
            self._go.clear()
            if self._closed:
                return
            self._execute()

    def _execute(self) -> None:
        try:
            self._result = self.job(*self._args)
        except BaseException as exc:      # re-raised in the caller's thread by collect
            self._error = exc
        self._args = None
        # the young objects of this period (the thread holds the interpreter for it:
        # 0.1-0.3 ms, short of a fast period)
        collect_young()
        self._done.set()

    @property
    def pid(self) -> int | None:
        """The MPC's process id (None: the jobs run on a thread or inline)."""
        return None if self._proc is None else self._proc.pid

    @property
    def pending(self) -> bool:
        """A job was submitted and its plan not yet collected."""
        return self._pending

    def submit(self, *args) -> None:
        if self._pending:
            raise RuntimeError("the MPC worker is busy")
        self._pending = True
        if self._conn is not None:
            try:
                _send(self._conn, args, args, self.codec, 0)
            except OSError:               # EPIPE, ECONNRESET: the process has gone
                raise self._died() from None
            return
        self._done.clear()
        self._args = args
        if self.threaded:
            self._go.set()
        else:
            w0, c0 = time.perf_counter(), time.thread_time()
            self._execute()
            self._waited(w0, c0)

    def _waited(self, w0: float, c0: float) -> None:
        self.waited[0] += time.perf_counter() - w0
        self.waited[1] += time.thread_time() - c0

    def _readable(self) -> bool:
        """The MPC's process has sent.  Its messages are one write each (up to
        :data:`SLOT_BYTES`: :func:`_send`), so a readable pipe holds a whole one and
        reading it does not wait."""
        return bool(self._poll.poll(0))

    def ready(self) -> bool:
        if self._conn is not None:
            return self._pending and self._readable()
        return self._pending and self._done.is_set()

    def collect(self, wait: bool = True):
        """The submitted job's plan (None when ``wait`` is false and it is still
        running, or when nothing was submitted)."""
        if not self._pending:
            return None
        if self._conn is not None:
            if not self._readable():
                if not wait:
                    return None
                w0, c0 = time.perf_counter(), time.thread_time()
                answered = bool(self._poll.poll(ANSWER_S * 1e3))
                self._waited(w0, c0)
                if not answered:
                    self._stuck = True
                    raise SolverError(f"the MPC's process gave no plan in {ANSWER_S:g} s "
                                      "(stopped or stuck)", status="mpc_process_stuck")
            self._pending = False
            try:
                data = self._conn.recv_bytes()
            except (EOFError, OSError):   # its end closed: the process has gone
                raise self._died() from None
            got = _loads(data, self.codec, 3, self._slot)
            res, err = got if isinstance(got, tuple) else (got, None)
            if err is not None:
                raise err
            return res
        if not self._done.is_set():
            if not wait:
                return None
            w0, c0 = time.perf_counter(), time.thread_time()
            self._done.wait()
            self._waited(w0, c0)
        self._pending = False
        res, err = self._result, self._error
        self._result = self._error = None
        if err is not None:
            raise err
        return res

    def _died(self) -> SolverError:
        """The error of an MPC process gone from under the caller (killed, say): its end
        of the pipe closed, which the poll for its plan sees at once (no wait)."""
        self._proc.join(timeout=1.0)
        code = self._proc.exitcode
        if code is None:
            how = "its pipe closed"
        elif code < 0:
            try:
                how = f"killed by {signal.Signals(-code).name}"
            except ValueError:
                how = f"killed by signal {-code}"
        else:
            how = f"exit code {code}"
        return SolverError(f"the MPC's process ended unexpectedly ({how})",
                           status="mpc_process_died")

    def _stop_process(self) -> None:
        self._proc.kill()             # (it ignores SIGTERM)
        self._proc.join(timeout=5.0)
        self._conn.close()
        atexit.unregister(self._at_exit)

    def close(self) -> None:
        """Stop the MPC's process or thread (after the job it runs, if any)."""
        self._closed = True
        if self._proc is not None:
            try:
                self._conn.send(None)
            except OSError:
                pass
            self._proc.join(timeout=0.0 if self._stuck else 5.0)
            if self._proc.is_alive():
                # killed: it ignores SIGTERM (the parent's to handle), and a job that
                # never ends would keep it running after this process has gone
                self._proc.kill()
                self._proc.join(timeout=5.0)
            self._conn.close()
            atexit.unregister(self._at_exit)
            self._proc = None
            if self._slot is not None:
                self._slot.close()
                self._slot = None
        if self._thread is not None:
            self._go.set()
            self._thread.join(timeout=5.0)

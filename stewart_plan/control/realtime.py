"""The timing of a control loop: the interpreter set up for it, its deadlines, its pacing.

* :func:`realtime_loop` runs a loop with the collector's full passes out of it (the
  objects of the set-up frozen, automatic collection off; the young objects are
  collected by :func:`collect_young` where the loop can spare the time), a short thread
  switch interval and BLAS on one thread.
* :func:`schedule_lateness` applies the deadline rule to measured tick times: the
  setpoints of period k are due before period k + 1 begins, and a tick starts when its
  period begins or when the tick before it ended, whichever is later.
* :class:`Pacer` paces a loop on the monotonic clock against absolute deadlines
  (``start + k period``: no drift), skipping whole periods when two or more behind.
* :func:`realtime_priority` gives the loop's thread the operating system's real-time
  set-up where it is permitted: its memory locked, a core of its own, SCHED_FIFO, and
  the MPC's process on the other cores at a lower priority.
"""
from __future__ import annotations

import contextlib
import ctypes
import gc
import os
import sys
import time
from dataclasses import dataclass

import numpy as np

__all__ = ["TickRecord", "RealtimeSetup", "SWITCH_INTERVAL_S", "RT_PRIORITY", "HELPER_NICE",
           "realtime_loop", "realtime_priority", "prefault", "collect_young",
           "schedule_lateness", "Pacer"]

#: the interpreter's thread switch interval inside :func:`realtime_loop`, s
SWITCH_INTERVAL_S = 2e-4
#: the fast loop's SCHED_FIFO priority (1..99): above every ordinary process, below the
#: kernel's own real-time threads (threaded interrupts run at 50)
RT_PRIORITY = 20
#: the MPC's process: this much nicer than the loop's ordinary processes
HELPER_NICE = 5
_MCL_CURRENT, _MCL_FUTURE, _MCL_ONFAULT = 1, 2, 4
#: a paced loop that has not slept for this long (s: every period overran) sleeps
#: :data:`YIELD_S` before its next period
YIELD_AFTER_S, YIELD_S = 0.5, 1e-3


@contextlib.contextmanager
def realtime_loop(collect: bool = True):
    """Run a control loop as a real-time loop (``collect``: a full collection first;
    a forked child leaves it out, as it would copy every page it shares with its
    parent).

    * The objects that exist now are frozen out of the collector's sight
      (``gc.freeze``) and automatic collection is off (``gc.disable``): a full
      collection, which the interpreter starts in whichever thread allocates, took
      14 ms inside one fast tick (a missed deadline at 500 Hz), over the objects the
      loop itself keeps (its records).  The loop collects the young generations itself
      (:func:`collect_young`), where a period has time to spare.
    * The MPC's thread gives the interpreter back to the fast loop within 0.2 ms (the
      default switch interval, 5 ms, is two periods at 500 Hz).
    * BLAS on one thread (``threadpoolctl``): for the loop's small matrices two
      OpenBLAS threads were half as fast as one, and stalled when the other core was
      busy.
    """
    from threadpoolctl import threadpool_limits
    enabled = gc.isenabled()
    if collect:
        gc.collect()
    gc.freeze()
    gc.disable()
    switch = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    try:
        with threadpool_limits(1, "blas"):
            yield
    finally:
        sys.setswitchinterval(switch)
        gc.unfreeze()
        if enabled:
            gc.enable()


def collect_young() -> None:
    """Collect the young generations (those allocated since the last call: a period's
    or an MPC job's objects, a fraction of a millisecond) when automatic collection is
    off (inside :func:`realtime_loop`); what survives is kept to the loop's end."""
    if not gc.isenabled():
        gc.collect(1)


@dataclass(frozen=True)
class RealtimeSetup:
    """What a loop's real-time set-up got (:func:`realtime_priority`'s status, typed):
    ``realtime`` the mode asked ("auto", "off"), ``scheduler`` "fifo" or "normal",
    ``priority`` its real-time priority (0: normal), ``memory_locked``, ``cpu`` the
    loop's core (None: not pinned), ``helper_cpus`` the MPC's cores (None: not placed),
    ``notes`` the steps the system refused, in words."""

    realtime: str
    scheduler: str
    priority: int
    memory_locked: bool
    cpu: int | None
    helper_cpus: tuple[int, ...] | None
    notes: tuple[str, ...]

    @classmethod
    def from_status(cls, status) -> "RealtimeSetup":
        cpus = status.get("helper_cpus")
        return cls(str(status["realtime"]), str(status["scheduler"]), int(status["priority"]),
                   bool(status["memory_locked"]), status.get("cpu"),
                   None if cpus is None else tuple(int(c) for c in cpus),
                   tuple(str(n) for n in status.get("notes", ())))


@contextlib.contextmanager
def realtime_priority(mode: str = "auto", helpers=()):
    """Give the calling thread (a control loop's) the system's real-time set-up where it
    is permitted, and undo it on exit; yields what it got (``status``: ``realtime`` the
    mode, ``scheduler`` "fifo" or "normal", ``priority``, ``memory_locked``, ``cpu`` the
    loop's core, ``helper_cpus``, ``notes`` what was not permitted, in words).

    * Its memory is locked (``mlockall``, current and future pages, a future page when
      it is first touched; only where the process may lock without limit): the system
      pages out cold pages of the process (its code among them) and reads them back
      from disk on the next touch, inside a tick; locked pages stay.
    * The thread runs SCHED_FIFO at :data:`RT_PRIORITY`: an ordinary process no longer
      preempts it (it sleeps between periods, so it leaves its core to them).
    * With two cores or more, the thread takes the allowed core that serves the fewest
      device interrupts and the ``helpers`` (process ids: the MPC's) the others: neither
      takes the other's core.  At normal priority the helpers are niced by
      :data:`HELPER_NICE` (at SCHED_FIFO the loop wins its turns anyway, and a niced MPC
      would lose its own to the machine's other processes).

    A step the system refuses (no privilege: EPERM) is left out and named in
    ``notes``; the loop then runs at normal priority.  ``mode`` "off": nothing is
    changed."""
    status = {"realtime": mode, "scheduler": "normal", "priority": 0,
              "memory_locked": False, "cpu": None, "helper_cpus": None, "notes": []}
    undo = []
    try:
        if mode != "off":
            _lock_memory(status, undo)
            _fifo(status, undo)
            _place(status, undo, [int(p) for p in helpers if p])
        yield status
    finally:
        for step in reversed(undo):
            with contextlib.suppress(OSError, ValueError):
                step()


def _why(exc: BaseException) -> str:
    return os.strerror(exc.errno) if getattr(exc, "errno", None) else str(exc)


def _may_lock_all() -> bool:
    """Locking every future page is safe: the process may lock without limit
    (CAP_IPC_LOCK, bit 14 of its effective capabilities, or no RLIMIT_MEMLOCK).  Under a
    finite limit, memory the loop allocates past it would fail (an allocation error
    inside a tick) rather than stay unlocked."""
    try:
        import resource
        if resource.getrlimit(resource.RLIMIT_MEMLOCK)[0] == resource.RLIM_INFINITY:
            return True
        with open("/proc/self/status") as f:
            cap = next(int(ln.split()[1], 16) for ln in f if ln.startswith("CapEff:"))
        return bool(cap >> 14 & 1)
    except (ImportError, OSError, StopIteration, ValueError):
        return False


def _lock_memory(status: dict, undo: list) -> None:
    if not _may_lock_all():
        status["notes"].append("memory not locked (no CAP_IPC_LOCK and a finite "
                               "RLIMIT_MEMLOCK)")
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.mlockall(_MCL_CURRENT) != 0:
            raise OSError(ctypes.get_errno(), os.strerror(ctypes.get_errno()))
        # future mappings locked page by page as they are first touched: locked whole,
        # each is filled at once when mapped, and the interpreter maps its small-object
        # arenas 1 MiB at a time, inside a tick (256 page faults, 0.4-3.5 ms); without
        # MCL_ONFAULT (Linux < 4.4) filled whole
        if libc.mlockall(_MCL_FUTURE | _MCL_ONFAULT) != 0 and \
                libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
            err = ctypes.get_errno()
            libc.munlockall()
            raise OSError(err, os.strerror(err))
    except (OSError, AttributeError) as exc:
        status["notes"].append(f"memory not locked (mlockall: {_why(exc)})")
        return
    status["memory_locked"] = True
    undo.append(libc.munlockall)


def _interrupts_per_cpu() -> dict[int, int]:
    """Device interrupts served so far per CPU (``/proc/interrupts``' numbered lines;
    empty where it cannot be read)."""
    try:
        with open("/proc/interrupts") as f:
            head = f.readline().split()
            cpus = [int(h[3:]) for h in head if h.startswith("CPU")]
            total = dict.fromkeys(cpus, 0)
            for line in f:
                parts = line.split()
                if not parts or not parts[0].rstrip(":").isdigit():
                    continue
                for cpu, n in zip(cpus, parts[1:1 + len(cpus)]):
                    if n.isdigit():
                        total[cpu] += int(n)
            return total
    except (OSError, ValueError):
        return {}


def _place(status: dict, undo: list, helpers: list[int]) -> None:
    if not hasattr(os, "sched_getaffinity"):
        return
    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) >= 2:
        irq = _interrupts_per_cpu()
        cpu = min(cpus, key=lambda c: (irq.get(c, 0), c))
        others = [c for c in cpus if c != cpu]
        try:
            os.sched_setaffinity(0, {cpu})
            undo.append(lambda: os.sched_setaffinity(0, cpus))
            status["cpu"] = cpu
        except OSError as exc:
            status["notes"].append(f"no core of its own (sched_setaffinity: {_why(exc)})")
            others = cpus
    else:
        others = cpus
    for pid in helpers:
        try:
            if status["cpu"] is not None:
                os.sched_setaffinity(pid, others)
                status["helper_cpus"] = others
            if status["scheduler"] != "fifo":   # a real-time loop wins its turns anyway
                os.setpriority(os.PRIO_PROCESS, pid,
                               os.getpriority(os.PRIO_PROCESS, 0) + HELPER_NICE)
        except OSError as exc:      # gone already, or not permitted: it runs as it is
            status["notes"].append(f"the MPC's process left as it is ({_why(exc)})")


def _fifo(status: dict, undo: list) -> None:
    if not hasattr(os, "sched_setscheduler"):
        status["notes"].append("no real-time scheduling on this system")
        return
    try:
        policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(RT_PRIORITY))
    except OSError as exc:
        status["notes"].append(f"normal priority (SCHED_FIFO: {_why(exc)})")
        return
    undo.append(lambda: os.sched_setscheduler(0, policy, param))
    status["scheduler"], status["priority"] = "fifo", RT_PRIORITY


def prefault(*arrays: np.ndarray) -> None:
    """Touch every page of ``arrays`` (written with zeros) before a loop fills them: the
    first write to a fresh page is a page fault, which inside a tick is its time."""
    for a in arrays:
        a.fill(0)


@dataclass
class TickRecord:
    """What one fast tick did (times in s: ``total_s`` wall clock, ``cpu_s`` the loop's
    own thread's CPU time, which other processes on a loaded machine do not inflate;
    both of the whole period's work when the loop marks it
    (:meth:`.controller.CausalController.begin_period`), else of the tick alone;
    ``after_s`` the wall time of the work the loop ran after the period's setpoints:
    the MPC's hand-over and the next tick's targets,
    :meth:`.controller.CausalController.handover`)."""

    t: float
    predict_s: float
    mpc_s: float
    total_s: float
    mode: str            # "track", "brake" or "park"
    qp_success: bool
    reason: str = ""
    cpu_s: float = 0.0
    start_late_s: float = 0.0     # how late a paced loop began the period
    after_s: float = 0.0          # the work after the setpoints (wall s)


def schedule_lateness(work_s, period_s: float, start_late_s=None,
                      after_s=None) -> np.ndarray:
    """How late (s, > 0: a missed deadline) each tick's setpoints were, from the ticks'
    work times ``work_s`` (K,) s and the period ``period_s``: tick k starts at
    ``max(k period + start_late_s[k], end of tick k - 1 + after_s[k - 1])`` and its
    setpoints are due when period k + 1 begins, ``(k + 1) period`` (a tick that overran
    delays the next one).  ``start_late_s`` (K,) s: how late a paced loop woke for each
    period (default 0: an unpaced run's ticks, each as if started on time); ``after_s``
    (K,) s: each period's work after its setpoints (the MPC's hand-over, the next
    tick's targets; default 0),
    which delays the next tick but not its own setpoints."""
    work = np.asarray(work_s, float)
    woke = np.zeros(work.size) if start_late_s is None else np.asarray(start_late_s, float)
    after = np.zeros(work.size) if after_s is None else np.asarray(after_s, float)
    late = np.empty(work.size)
    free = 0.0                  # when the loop is free for the next tick
    for k, w in enumerate(work):
        end = max(k * period_s + woke[k], free) + w
        late[k] = end - (k + 1) * period_s
        free = end + after[k]
    return late


class Pacer:
    """Absolute deadlines on the monotonic clock: period k begins at
    ``start + k period`` (no drift, however long a tick takes).

    :meth:`wait` sleeps until the next period begins and returns it; a loop
    ``catch_up`` periods behind or more skips the periods already over (it does not
    burst to catch up), one less behind runs them late, at once: ``skipped`` counts
    the periods skipped (``skip=False``: every period runs, a late one at once).  ``sleep(dt)`` sleeps at most dt s and returns true to stop
    waiting (``threading.Event.wait``: a stop interrupts the wait)."""

    def __init__(self, period_s: float, start: float | None = None, sleep=None,
                 skip: bool = True, catch_up: int = 2):
        self.period = float(period_s)
        self.skip = skip             # False: every period runs, late ones at once
        self.catch_up = max(1, int(catch_up))
        self.start = time.monotonic() if start is None else float(start)
        self.k = 0                   # the next period
        self.skipped = 0
        self._sleep = sleep or time.sleep
        self._slept = self.start     # when the loop last slept

    def deadline(self, k: int) -> float:
        """When period k begins (monotonic clock, s)."""
        return self.start + k * self.period

    def wait(self) -> tuple[int, float] | None:
        """Sleep until the next period begins: (its index, how late it was entered, s),
        or None when ``sleep`` said stop."""
        now = time.monotonic()
        due = self.deadline(self.k)
        if now >= due and now - self._slept > YIELD_AFTER_S:
            # a real-time loop that never sleeps holds its core against every ordinary
            # thread there (the kernel's own among them): it gives it up now and then
            if self._sleep(YIELD_S):
                return None
            now = self._slept = time.monotonic()
        while now < due:
            if self._sleep(min(due - now, 0.05)):
                return None
            now = time.monotonic()
            self._slept = now
        behind = int((now - due) // self.period) if self.skip else 0
        if behind >= self.catch_up:  # far behind: to the period under way
            self.skipped += behind
            self.k += behind
            due = self.deadline(self.k)
        k = self.k
        self.k += 1
        return k, now - due

"""The sweep driver, on Dask distributed.

:func:`run_sweep` turns a :class:`~stewart_plan.operability.sweep.Sweep` into records:

* ``workers=0``: in this process, one record after the other (the serial path; the
  tests compare the cluster against it);
* otherwise, without ``scheduler``: a ``distributed.LocalCluster`` of ``workers`` worker
  *processes* (default one per core), one thread each, started here and closed at the
  end;
* with ``scheduler="tcp://HOST:PORT"``: ``distributed.Client(scheduler)``, an existing
  cluster (``dask scheduler`` and ``dask worker`` on other machines).

Each record is one task (``client.submit(run_record, task)``).  Results are collected
on the client with ``as_completed``, and each is written at once, atomically, to
``OUT/records/<cell>_<seed>.json``.  A worker that dies is replaced by its nanny and the
scheduler runs its tasks again on the others (up to ``distributed.scheduler.allowed-
failures`` deaths per task, default 3; past that the record is stored as ``"lost"``).
A scheduler with no worker left (an existing cluster's workers all gone, nothing
restarting them) holds the tasks until one joins: after :data:`NO_WORKERS_S` without any,
the records still to come are stored as ``"lost"`` and the sweep ends (exit 1).
With ``resume=True``, a stored record whose ``task_hash`` matches the task (same
problem text, overrides, mode and package version) and whose status is not ``"lost"``
is reused and not computed again.
"""
from __future__ import annotations

import contextlib
import json
import math
import logging
import os
import time
import warnings
from pathlib import Path
from typing import Callable

from ..files import ensure_output_dir, staged_output, write_json_atomic
from .records import FAILED, SweepRecord, run_record
from .results import SweepFiles, SweepResult
from .sweep import Sweep

RECORDS_DIR = "records"
#: the files of the sweep's outputs (their folder's manifest lists those written)
OUTPUT_PATTERNS = ("operability.csv", "operability_table.csv", "operability.json",
                   "operability_*.png")
#: how long (s) the sweep waits on a scheduler that has no worker before it stores the
#: records still to come as "lost" (workers started a little after the sweep still join)
NO_WORKERS_S = 300.0


def _load_stored(path: Path, task: dict) -> dict | None:
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None                      # missing or unreadable: compute it again
    if not isinstance(rec, dict) or rec.get("task_hash") != task["task_hash"] \
            or rec.get("status") == "lost":
        return None
    return rec


def _lost(task: dict, exc: BaseException) -> dict:
    from .records import _blank
    rec = _blank(task)
    rec.update(status="lost", message=f"{type(exc).__name__}: {exc}")
    return rec


class _Progress:
    """tqdm bar of records done / failed / running (or nothing when quiet)."""

    def __init__(self, total: int, initial: int, failed: int, enabled: bool):
        self.failed = failed
        self.bar = None
        if enabled:
            from tqdm import tqdm
            self.bar = tqdm(total=total, initial=initial, desc="operability", unit="record",
                            dynamic_ncols=True)
            self.show(0)

    def show(self, running: int, refresh: bool = True) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(f"done {self.bar.n}, failed {self.failed}, "
                                     f"running {running}", refresh=refresh)

    def step(self, rec: dict, running: int) -> None:
        self.failed += rec["status"] in FAILED
        if self.bar is not None:
            self.bar.n += 1
            self.show(running, refresh=False)
            self.bar.update(0)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


@contextlib.contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None):
    """A ``distributed.Client``: on ``scheduler`` if given, else on a LocalCluster of
    ``workers`` processes (default ``os.cpu_count()``), one thread each, closed on exit."""
    from distributed import Client, LocalCluster
    if scheduler:
        client = Client(scheduler)
        try:
            yield client
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    from .._signals import held_back
    # a signal is delivered once the cluster exists, inside the try that closes it: one
    # landing inside its start left its processes' semaphores to the resource tracker,
    # which said so on stderr after the exit
    hold = held_back().__enter__()
    try:
        with warnings.catch_warnings():
            # no dashboard; the scheduler's health endpoint moves off a busy port itself
            warnings.filterwarnings("ignore", message="Port .* is already in use")
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=logging.ERROR)
    except BaseException:
        hold.__exit__(None, None, None)
        raise
    try:
        hold.__exit__(None, None, None)
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def run_sweep(sweep: Sweep, out, *, workers: int | None = None, scheduler: str | None = None,
              resume: bool = False, progress: bool = True, figures: bool = True,
              client=None, on_record: Callable[[dict, object], None] | None = None
              ) -> SweepResult:
    """Run every record of ``sweep`` not stored yet into ``out`` and write the outputs.

    ``workers``: 0 = in this process; N > 0 = a LocalCluster of N processes; None = one
    per core.  ``scheduler``: the address of an existing cluster (then ``workers`` is
    not used).  ``client``: an existing ``distributed.Client`` to use instead (left
    open).  ``resume``: reuse stored records (see the module docstring); without it the
    stored records of the folder are removed first.  ``on_record(record, client)`` is
    called on the client after each record is stored (client None in the serial path).
    """
    from .outputs import write_outputs
    outdir = ensure_output_dir(out)
    rdir = ensure_output_dir(outdir / RECORDS_DIR)
    tasks = sweep.records()
    names = {t["name"] for t in tasks}
    if not resume:
        for p in rdir.glob("*.json"):
            p.unlink()
    stored: dict[str, dict] = {}
    for t in tasks:
        if resume:
            rec = _load_stored(rdir / f"{t['name']}.json", t)
            if rec is not None:
                stored[t["name"]] = rec
    todo = [t for t in tasks if t["name"] not in stored]
    done: dict[str, dict] = dict(stored)
    bar = _Progress(len(tasks), len(stored), sum(r["status"] in FAILED for r in stored.values()),
                    progress)

    def store(rec: dict, running: int, cl) -> None:
        write_json_atomic(rdir / f"{rec['name']}.json", rec)
        done[rec["name"]] = rec
        bar.step(rec, running)
        if on_record is not None:
            on_record(rec, cl)

    try:
        if not todo:
            pass
        elif client is not None:
            _run_on(client, todo, store)
        elif workers == 0 and not scheduler:
            for t in todo:
                bar.show(1)
                store(run_record(t), 0, None)
        else:
            with dask_client(workers, scheduler) as cl:
                _run_on(cl, todo, store)
    finally:
        bar.close()
    assert set(done) >= names
    forms = [done[t["name"]] for t in tasks]
    records = [SweepRecord.from_dict(f) for f in forms]
    # the tables and figures, from the records as stored (the files' numbers bit for bit):
    # a stage committed with a manifest, as `run` does (the records stay in RECORDS_DIR,
    # for --resume)
    with staged_output(outdir, OUTPUT_PATTERNS) as stage:
        files, summary = write_outputs(sweep, forms, stage.path, figures=figures)
    files = stage.final_paths(files)
    return SweepResult(sweep=sweep, records=tuple(records), computed=len(todo),
                       reused=len(stored), files=SweepFiles.written(files), summary=summary)


def _run_on(client, todo: list[dict], store) -> None:
    """Submit one task per record; store each as it completes (on this side)."""
    from distributed import as_completed
    futures = {}
    for t in todo:
        fut = client.submit(run_record, t, key=f"stewart-plan-record-{t['name']}-"
                                               f"{t['task_hash']}")
        futures[fut.key] = (fut, t)
    try:
        ac = as_completed([f for f, _ in futures.values()])
        remaining = len(futures)
        for fut in _completed(ac, client):
            _, task = futures.pop(fut.key)
            try:
                rec = fut.result()
            except Exception as exc:  # noqa: BLE001 -- KilledWorker, a lost connection...
                rec = _lost(task, exc)
            remaining -= 1
            store(rec, _running(client, remaining), client)
            fut.release()
        if futures:                  # no worker for NO_WORKERS_S: the rest will not run
            client.cancel([f for f, _ in futures.values()])
            gone = RuntimeError(f"no Dask worker on the scheduler for {NO_WORKERS_S:g} s")
            for fut, task in futures.values():
                remaining -= 1
                store(_lost(task, gone), 0, client)
    except BaseException:
        # interrupted (Ctrl-C, SIGTERM): what is stored stays; nothing else is kept running
        with contextlib.suppress(Exception):
            client.cancel([f for f, _ in futures.values()])
        raise


def _completed(ac, client, check_s: float = 1.0):
    """The futures of ``ac`` (``distributed.as_completed``) as they complete, until
    none is left or the scheduler has had no worker for :data:`NO_WORKERS_S` (its
    workers asked every ``check_s``; a scheduler that does not answer counts as
    having some: the client's own reconnection then ends the futures)."""
    idle_since = None
    asked = -math.inf
    while not ac.is_empty():
        if ac.has_ready():
            idle_since = None
            yield next(ac)
            continue
        now = time.monotonic()
        if now - asked >= check_s:
            asked = now
            try:
                has_workers = bool(client.nthreads())
            except Exception:  # noqa: BLE001 -- see above
                has_workers = True
            if has_workers:
                idle_since = None
            elif idle_since is None:
                idle_since = now
            elif now - idle_since >= NO_WORKERS_S:
                return
        time.sleep(0.02)


def _running(client, remaining: int) -> int:
    """Tasks being executed now: those the scheduler has on each worker
    (``processing``), at most that worker's threads, and at most ``remaining``."""
    if remaining <= 0:
        return 0
    try:
        proc = client.processing()
        threads = client.nthreads()
        return min(remaining, sum(min(len(v), threads.get(w, 1)) for w, v in proc.items()))
    except Exception:  # noqa: BLE001 -- the bar is informative only
        return remaining

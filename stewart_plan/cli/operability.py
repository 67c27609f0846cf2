"""``stewart-plan operability SWEEP.toml``: operability over a wave scatter diagram.

Runs every record (sea-state cell x seed) of the sweep as one Dask task: on a
LocalCluster of worker processes (``--workers N``, default one per core), on an existing
cluster (``--scheduler tcp://HOST:PORT``), or in this process (``--workers 0``).  Each
record is stored at once in ``OUT/records/``; ``--resume`` computes only what is
missing.  Writes ``operability.csv``, ``operability_table.csv``, ``operability.json``
and the heatmaps.  Exit 0: every record computed; 1: some records failed (they are in
the outputs with their status); 2: bad input.
"""
from __future__ import annotations

import math
import signal
import sys
import threading


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the main thread is, so that every ``finally`` runs."""


def _terminate(signum, frame):
    from .._signals import record
    record(signum)   # stops the sweep even where a library swallows what this raises
    raise _Terminated()


def register(sub) -> None:
    p = sub.add_parser("operability", help="operability over a scatter diagram of sea states "
                                           "(Dask; operability.csv/.json, heatmaps)",
                       description=__doc__)
    p.add_argument("sweep", metavar="SWEEP.toml", help="sweep file (TOML, see the README)")
    p.add_argument("-o", "--out", default="out", help="output folder (default: out)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes of the LocalCluster (default: one per core); "
                        "0: run the records in this process, one after the other")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="address of a running Dask scheduler (tcp://HOST:PORT) to use "
                        "instead of a LocalCluster")
    p.add_argument("--resume", action="store_true",
                   help="keep the records already stored in OUT/records and compute only "
                        "the missing ones")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..errors import input_error
    from ..files import check_output_dir
    from ..operability import load_sweep, run_sweep
    if args.workers is not None and not 0 <= args.workers <= 1024:
        raise input_error(f"expected 0..1024 worker processes, got {args.workers}",
                          key="--workers")
    if args.scheduler is not None:
        if args.workers is not None:
            raise input_error("give either --workers (a LocalCluster) or --scheduler, not "
                              "both", key="--scheduler")
        if "://" not in args.scheduler or args.scheduler.endswith("://"):
            raise input_error(f"expected an address such as tcp://HOST:8786, got "
                              f"{args.scheduler!r}", key="--scheduler")
    sweep = load_sweep(args.sweep)
    check_output_dir(args.out)
    # SIGTERM (a batch system's stop) unwinds like Ctrl-C: the futures are cancelled, the
    # LocalCluster is closed, the stored records stay for --resume; exit 143
    previous = signal.signal(signal.SIGTERM, _terminate) \
        if threading.current_thread() is threading.main_thread() else None
    try:
        res = run_sweep(sweep, args.out, workers=args.workers, scheduler=args.scheduler,
                        resume=args.resume, progress=not args.quiet,
                        figures=not args.no_figures)
    except _Terminated:
        print("stewart-plan operability: terminated (SIGTERM); the stored records stay, "
              "run again with --resume", file=sys.stderr)
        return 143
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    if not args.quiet:
        print(summary(res))
    return res.exit_code


def summary(res) -> str:
    s = res.summary
    sw = res.sweep
    def count(n: int, noun: str) -> str:
        return f"{n} {noun}{'' if n == 1 else 's'}"
    lines = [f"sweep of {count(sw.n_records, 'record')} ({len(sw.hs_m)} Hs x {len(sw.tp_s)} "
             f"Tp x {count(len(sw.heading_deg), 'heading')} x {count(len(sw.seeds), 'seed')}, "
             f"{sw.duration_s:g} s each, mode {sw.mode}): {res.computed} computed, "
             f"{res.reused} reused, {res.failed} failed"]
    best = s.heading_mode == "best"
    lines.append(f"operability: {100 * s.operability:.1f} % "
                 f"({'weighted by the scatter' if sw.scatter is not None else 'unweighted'}"
                 f"{', best heading in each sea state' if best else ''})")
    if best:
        lines.append(f"mean over the headings: {100 * s.mean_over_headings:.1f} %")
    lines.append("by heading: " + ", ".join(f"{math.degrees(h):g} deg {100 * v:.1f} %"
                                            for h, v in zip(s.heading_rad, s.by_heading)))
    failed = [r for r in res.records if r.status not in ("ok",)]
    for r in failed[:10]:
        lines.append(f"  failed {r.name}: {r.status}: {r.message}")
    if len(failed) > 10:
        lines.append(f"  ... and {len(failed) - 10} more (operability.csv)")
    lines.append("files:")
    lines += [f"  {k:<24} {v}" for k, v in res.files.items()]
    return "\n".join(lines)

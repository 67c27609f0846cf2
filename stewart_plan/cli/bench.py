"""``stewart-plan bench``: run the benchmarks of :mod:`stewart_plan.bench` and print a table."""
from __future__ import annotations

import sys


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "bench", help="measure throughput (IK vs numpy, planner, MPC, smoothing) and run "
                      "the robustness corpus",
        description="Run the registered benchmark sections and print a text table. "
                    "Rows give best and median wall times over the repeats, throughput "
                    "per second and the ratio to the numpy baseline.")
    p.add_argument("--quick", action="store_true",
                   help="tiny problem sizes: checks the code paths, the timings mean nothing")
    p.add_argument("--json", metavar="FILE",
                   help="also write the rows as JSON to FILE ('-': to standard output, the "
                        "table then to standard error)")
    p.add_argument("--only", metavar="NAMES",
                   help="comma-separated sections to run (default: all): ik, plan, "
                        "receding, smoothing, control, robustness, operability, check")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..bench import SECTIONS, format_table, run_benchmarks
    from ..errors import input_error
    from ..files import check_output_file
    from .common import text_out, write_json

    only = None
    if args.only is not None:
        only = [s.strip() for s in args.only.split(",") if s.strip()]
        if not only:
            raise input_error("expected one or more section names, e.g. 'ik'", key="--only")
    names = [s.name for s in SECTIONS]
    for name in only or ():
        if name not in names:
            raise input_error(f"unknown benchmark '{name}'; expected one of {', '.join(names)}",
                              key="--only")
    if args.json is not None and args.json != "-":  # before minutes of work, not after
        check_output_file(args.json, "the benchmark rows", key="--json")
    results = run_benchmarks(only, quick=args.quick,
                             progress=lambda m: print(m, file=sys.stderr, flush=True))
    out = text_out(args)
    print(format_table(results), end="", file=out)
    if args.quick:
        print("(--quick: tiny sizes, timings are not meaningful)", file=out)
    write_json(args, {"quick": bool(args.quick), "results": results})
    return 0

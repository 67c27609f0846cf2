"""What several subcommands share: the ``--platform`` option, early checks of the
destinations, and writing the plots and the JSON report at the end."""
from __future__ import annotations

from typing import Callable

from ..files import check_output_dir, check_output_file, staged_output, write_json_atomic
from ..geometry import Platform

PLATFORM_HELP = "platform file (a [platform] table; default: the paper's platform)"


def add_platform_option(p, help: str = PLATFORM_HELP) -> None:
    p.add_argument("--platform", metavar="P.toml", help=help)


def add_out_and_duration(p, verb: str) -> None:
    """``-o/--out`` (default ``out``) and ``--duration S`` of the problem-file commands."""
    p.add_argument("-o", "--out", default="out", help="output folder (default: out)")
    p.add_argument("--duration", type=float, default=None, metavar="S",
                   help=f"{verb} only the first S seconds of the horizon")


def platform_of(args) -> Platform:
    """The platform of ``--platform`` (a TOML file), else the paper's ("" is refused,
    not ignored)."""
    from . import platform_arg
    return platform_arg(args.platform)


def check_destinations(args, json_what: str) -> None:
    """Refuse unusable ``--json`` / ``-o`` paths (an empty name too) before doing any
    work (or writing)."""
    if args.json is not None:
        check_output_file(args.json, json_what, key="--json")
    if args.outdir is not None:
        check_output_dir(args.outdir, key="-o/--outdir")


def write_plots_and_json(args, plot: Callable, report: dict) -> None:
    """``plot(outdir) -> files`` into ``-o DIR`` if given (a stage folder committed at
    the end: never a mix of two runs), then ``report`` to ``--json``."""
    if args.outdir is not None:
        with staged_output(args.outdir) as stage:
            files = plot(stage.path)
        print(f"wrote {len(files)} plots to {args.outdir}")
    if args.json is not None:
        write_json_atomic(args.json, report)
        print(f"wrote {args.json}")

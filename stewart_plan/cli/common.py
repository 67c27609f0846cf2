"""What several subcommands share: the ``--platform`` option, early checks of the
destinations, and writing the plots and the JSON report at the end."""
from __future__ import annotations

from typing import Callable

from ..files import check_output_dir, check_output_file, ensure_output_dir, write_json_atomic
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
    """The platform of ``--platform`` (a TOML file), else the paper's."""
    return Platform.from_toml(args.platform) if args.platform else Platform.paper()


def check_destinations(args, json_what: str) -> None:
    """Refuse unusable ``--json`` / ``-o`` paths before doing any work (or writing)."""
    if args.json:
        check_output_file(args.json, json_what)
    if args.outdir:
        check_output_dir(args.outdir)


def write_plots_and_json(args, plot: Callable, report: dict) -> None:
    """``plot(outdir) -> files`` into ``-o DIR`` if given, then ``report`` to ``--json``."""
    if args.outdir:
        outdir = ensure_output_dir(args.outdir)
        files = plot(outdir)
        print(f"wrote {len(files)} plots to {outdir}")
    if args.json:
        write_json_atomic(args.json, report)
        print(f"wrote {args.json}")

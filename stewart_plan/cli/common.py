"""What several subcommands share: the ``--platform`` option, early checks of the
destinations, and writing the plots and the JSON report at the end.

``--json FILE`` follows :func:`stewart_plan.outputs.atomic_open` (a link is followed, a
FIFO or device written in place); ``--json -`` writes the JSON to standard output, and
the command's table and messages then go to standard error (:func:`text_out`), so the
JSON can be piped on unmixed."""
from __future__ import annotations

import sys
from typing import Callable, TextIO

from ..files import check_output_dir, check_output_file, staged_output, write_json_atomic
from ..outputs import json_text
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


def dynamics_of_file(path: str, platform: Platform):
    """The dynamics of ``platform`` with the ``[payload]`` and ``[environment]
    gravity_m_s2`` of the TOML file ``path`` (absent: no payload, standard gravity)."""
    from ..dynamics import Dynamics
    from ..files import load_toml, reject_unknown
    from ..keys import ENVIRONMENT
    from ..payload import Payload
    data = load_toml(path)
    env = data.get("environment", {})
    if not isinstance(env, dict):
        from ..errors import input_error
        raise input_error("expected a table", path, key="[environment]")
    reject_unknown(env, ENVIRONMENT, path, "environment")
    gravity = ENVIRONMENT["gravity_m_s2"].read(env, path)
    return Dynamics(platform, Payload.from_mapping(data.get("payload", {}), path), gravity)


def json_to_stdout(args) -> bool:
    """``--json -``: the JSON goes to standard output."""
    return getattr(args, "json", None) == "-"


def text_out(args) -> TextIO:
    """Where the table and messages go: standard error when the JSON takes standard
    output (``--json -``), else standard output."""
    return sys.stderr if json_to_stdout(args) else sys.stdout


def check_destinations(args, json_what: str) -> None:
    """Refuse unusable ``--json`` / ``-o`` paths (an empty name too) before doing any
    work (or writing)."""
    if args.json is not None and not json_to_stdout(args):
        check_output_file(args.json, json_what, key="--json")
    if args.outdir is not None:
        check_output_dir(args.outdir, key="-o/--outdir")


def write_plots_and_json(args, plot: Callable, report: dict) -> None:
    """``plot(outdir) -> files`` into ``-o DIR`` if given (a stage folder committed at
    the end: never a mix of two runs), then ``report`` to ``--json``."""
    if args.outdir is not None:
        with staged_output(args.outdir) as stage:
            files = plot(stage.path)
        print(f"wrote {len(files)} plots to {args.outdir}", file=text_out(args))
    write_json(args, report)


def write_json(args, obj) -> None:
    """``obj`` to ``--json`` (a file, or standard output for ``-``), if given."""
    if args.json is None:
        return
    if json_to_stdout(args):
        write_json_stdout(obj)
    else:
        write_json_atomic(args.json, obj)
        print(f"wrote {args.json}", file=text_out(args))


def write_json_stdout(obj) -> None:
    """``obj`` as strict JSON on standard output (a failed write names it; a reader that
    has gone is the caller's broken pipe, as for any output to a pipe)."""
    text = json_text(obj)
    try:
        sys.stdout.flush()  # nothing of ours may land inside the JSON
        sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:
        raise
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, "<standard output>") from None

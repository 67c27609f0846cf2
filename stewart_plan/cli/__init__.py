"""The ``stewart-plan`` command line.

Each subcommand lives in its own module of this package and provides
``register(subparsers)``, which adds its parser and sets ``func`` to a function
``(args) -> int`` returning the exit code (docs/design.md §6: 0 success and feasible,
1 ran but a limit is violated or the plan is partial, 2 bad input).
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

from ..errors import SolverError, StewartInputError

#: subcommand modules, in the order ``--help`` lists them
COMMANDS = ("run", "plan", "check", "smooth", "simulate", "serve", "workspace", "codegen", "bench",
            "rao", "operability")


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as for every other bad input
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__
    parser = _Parser(prog="stewart-plan",
                     description="Motion-compensation planning, limit verification and leg-"
                                 "setpoint export for 6-UPS Stewart platforms whose base moves.")
    parser.add_argument("--version", action="version", version=f"stewart-plan {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMANDS:
        importlib.import_module(f"{__name__}.{name}").register(sub)
    return parser


def _remove_stale(args) -> None:
    """After a failed run, the files a command writes must not survive from an earlier one."""
    names = getattr(args, "stale_outputs", None)
    out = getattr(args, "out", None)
    if names and out:
        from ..files import remove_stale
        remove_stale(out, names)


def load_problem_arg(path: str | None, duration: float | None):
    """The problem of a ``plan``/``run`` command line (None: the built-in default),
    shortened to ``--duration`` seconds when given."""
    from ..errors import input_error
    from ..problem import default_problem, load_problem
    problem = default_problem() if path is None else load_problem(path)
    if duration is not None:
        if not duration >= 2 * problem.planner.dt:
            raise input_error(f"expected a duration of at least two knots "
                              f"({2 * problem.planner.dt:g} s), got {duration:g} s",
                              key="--duration")
        problem = problem.with_duration(duration)
    return problem


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except StewartInputError as exc:
        _remove_stale(args)
        print(f"stewart-plan {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except SolverError as exc:
        _remove_stale(args)
        print(f"stewart-plan {args.command}: solver failed ({exc.status}): {exc}", file=sys.stderr)
        return 1
    except (FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        print(f"stewart-plan {args.command}: error: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"stewart-plan {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `stewart-plan workspace | head`: the reader has gone
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0


def entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    entry()

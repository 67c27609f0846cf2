"""The ``stewart-plan`` command line.

Each subcommand lives in its own module of this package and provides
``register(subparsers)``, which adds its parser and sets ``func`` to a function
``(args) -> int`` returning the exit code (docs/design.md §6: 0 success and feasible,
1 ran but a limit is violated or the plan is partial, 2 bad input).
"""
from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
import signal

from .._signals import RECEIVED
from .._signals import clear as _clear_received
from .._signals import Terminated, interrupt_exit, record, unraisable_hook
from ..errors import OutputError, SolverError, StewartInputError

#: subcommand modules, in the order ``--help`` lists them
COMMANDS = ("run", "plan", "check", "smooth", "simulate", "serve", "workspace", "codegen", "bench",
            "rao", "operability", "size")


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


# The handlers record the signal (stewart_plan._signals.RECEIVED): a signal landing
# inside a C extension's import comes out as some other exception (e.g. ImportError
# "initialization failed"), and one landing in a library's callback may be swallowed by
# the library (CasADi's solvers return normally); either must still end the command as
# the interrupt it is, and no output folder is committed after it.

def _on_sigterm(signum, frame):
    record(signum)
    raise Terminated()


def _on_sigint(signum, frame):
    record(signum)
    raise KeyboardInterrupt


def platform_arg(path: str | None):
    """The platform of ``--platform`` (None: the paper's; "" is refused, not ignored)."""
    from ..errors import input_error
    from ..geometry import Platform
    if path is None:
        return Platform.paper()
    if not path.strip():
        raise input_error("expected a platform file name, got an empty string",
                          key="--platform")
    return Platform.from_toml(path)


def load_problem_arg(path: str | None, duration: float | None):
    """The problem of a ``plan``/``run`` command line (None: the built-in default),
    shortened to ``--duration`` seconds when given."""
    from ..errors import input_error
    from ..problem import default_problem, load_problem
    problem = default_problem() if path is None else load_problem(path)
    if duration is not None:
        if not (math.isfinite(duration) and duration >= 2 * problem.planner.dt):
            raise input_error(f"expected a finite duration of at least two knots "
                              f"({2 * problem.planner.dt:g} s), got {duration:g} s",
                              key="--duration")
        from ..bounds import check_run_size, wave_components
        # the horizon it runs: a longer --duration keeps the problem's own
        check_run_size(min(duration, problem.duration), problem.planner.dt, problem.smoothing.rate_hz,
                       key="--duration",
                       n_components=wave_components(problem.base))
        if duration > problem.duration:     # "only the first S s": all of them, said once
            print(f"note: --duration {duration:g} s is longer than the problem's horizon "
                  f"({problem.duration:g} s): the whole horizon is used", file=sys.stderr)
        problem = problem.with_duration(duration)
    return problem


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns the exit code (0, 1, 2; 130 on SIGINT, 143 on SIGTERM)."""
    import threading
    restore = None
    if threading.current_thread() is threading.main_thread():
        _clear_received()           # a new command (main() may run many in one process)
        restore = (signal.signal(signal.SIGTERM, _on_sigterm),
                   signal.signal(signal.SIGINT, _on_sigint), sys.unraisablehook)
        sys.unraisablehook = unraisable_hook(restore[2])
    try:
        return _main(argv)
    finally:
        if restore is not None:
            signal.signal(signal.SIGTERM, restore[0])
            signal.signal(signal.SIGINT, restore[1])
            sys.unraisablehook = restore[2]


def _main(argv: list[str] | None) -> int:
    command = "?"
    try:
        # inside the try: building the parser imports every subcommand (numpy, casadi, ...),
        # where a signal can land
        parser = build_parser()
        args = parser.parse_args(argv)
        command = args.command
        if not getattr(args, "func", None):
            parser.print_help()
            return 2
        code = int(args.func(args) or 0)
        sig = RECEIVED["signal"]
        if sig is not None and code not in (130, 143):
            # the command ran on after a signal a library swallowed (nothing was
            # committed after it, see stewart_plan.outputs): still the interrupt
            word, code = interrupt_exit(sig)
            print(f"stewart-plan {command}: {word}", file=sys.stderr)
        return code
    except StewartInputError as exc:
        print(f"stewart-plan {command}: error: {exc}", file=sys.stderr)
        return 2
    except SolverError as exc:
        print(f"stewart-plan {command}: solver failed ({exc.status}): {exc}", file=sys.stderr)
        return 1
    except OutputError as exc:
        print(f"stewart-plan {command}: error: {exc}", file=sys.stderr)
        return 1
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError) as exc:
        print(f"stewart-plan {command}: error: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"stewart-plan {command}: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print(f"stewart-plan {command}: terminated", file=sys.stderr)
        return 143
    except BrokenPipeError:  # e.g. `stewart-plan workspace | head`: the reader has gone
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except OSError as exc:  # anything else the system refused (e.g. disk full on --json)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"stewart-plan {command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 1
    except MemoryError:
        print(f"stewart-plan {command}: error: out of memory", file=sys.stderr)
        return 1
    except Exception as exc:  # a bug: still one line and exit 1, never a traceback
        return _unexpected(f"stewart-plan {command}", exc)


def _unexpected(who: str, exc: Exception) -> int:
    """Report an exception no handler expected: the interrupt it stands for when a signal
    caused it (see RECEIVED; 130/143), else an internal error (1), in one line."""
    sig = RECEIVED["signal"]
    if sig is not None:
        word, code = interrupt_exit(sig)
        print(f"{who}: {word}", file=sys.stderr)
        return code
    text = " ".join(str(exc).split())[:300]
    print(f"{who}: internal error ({type(exc).__name__}: {text}); "
          "please report it with the input files", file=sys.stderr)
    return 1


def entry() -> None:
    """The console script: SIGTERM unwinds like Ctrl-C from the first instant."""
    try:
        signal.signal(signal.SIGTERM, _on_sigterm)
        signal.signal(signal.SIGINT, _on_sigint)
        code = main()
    except KeyboardInterrupt:  # before main() could report it (e.g. during the imports)
        print("stewart-plan: interrupted", file=sys.stderr)
        code = 130
    except Terminated:
        print("stewart-plan: terminated", file=sys.stderr)
        code = 143
    except SystemExit as exc:   # --help, --version, a usage error: argparse's exit
        code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
        if not isinstance(exc.code, (int, type(None))):
            print(exc.code, file=sys.stderr)
    except Exception as exc:    # e.g. a signal inside a C extension's import (ImportError)
        code = _unexpected("stewart-plan", exc)
    # The work is done and its outputs committed: a signal arriving now, while the
    # interpreter shuts down, must not print a traceback from some finalizer, nor kill
    # the process once the interpreter has put the default handlers back.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    if code in (130, 143):
        # Interrupted: the stage folders are already gone (the handlers unwound the
        # run).  Skip the interpreter's finalisation, where a compiled library's worker
        # threads caught by the signal can abort the process (seen rarely under load).
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError):
                pass
        os._exit(code)
    sys.stdout.flush()
    sys.exit(code)


if __name__ == "__main__":
    entry()

"""The console script's first instant.

SIGINT/SIGTERM are handled before the command line's own imports (argparse, then numpy
and casadi), which take most of a start-up.  Until :func:`stewart_plan.cli.entry`
installs the real handlers (which unwind a run, keep the previous output and record the
signal, :mod:`stewart_plan._signals`), nothing has been read or written, so a signal
just ends the process with its exit code and one line.  The interpreter's own start-up,
before the first line of this package runs (``site``, ``.pth`` files), keeps the default
disposition: a signal then kills the process (a shell reports 143 or 130 all the same).
"""
import os
import signal
import sys

from ._signals import interrupt_exit


def early_handler(signum, frame):
    word, code = interrupt_exit(signum)
    try:
        sys.stderr.write(f"stewart-plan: {word}\n")
        sys.stderr.flush()
    finally:
        os._exit(code)


def entry() -> None:
    """``stewart-plan``: the handlers above, then :func:`stewart_plan.cli.entry`."""
    signal.signal(signal.SIGINT, early_handler)
    signal.signal(signal.SIGTERM, early_handler)
    from .cli import entry as cli_entry
    cli_entry()

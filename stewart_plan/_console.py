"""The console script's first instant: SIGINT/SIGTERM handled before the command line's
own imports (argparse, then numpy and casadi), which take most of a start-up.

Until :func:`stewart_plan.cli.entry` installs the real handlers (which unwind a run and
keep the previous output), nothing has been read or written, so a signal just ends the
process with its exit code and one line.  The interpreter's own start-up, before this
module runs, is out of any program's reach.
"""
import os
import signal
import sys


def interrupt_exit(signum: int) -> tuple[str, int]:
    """How the command line reports SIGINT/SIGTERM: (word, exit code 130/143)."""
    return ("terminated" if signum == signal.SIGTERM else "interrupted"), 128 + int(signum)


def _early(signum, frame):
    word, code = interrupt_exit(signum)
    try:
        sys.stderr.write(f"stewart-plan: {word}\n")
        sys.stderr.flush()
    finally:
        os._exit(code)


def entry() -> None:
    """``stewart-plan``: the handlers above, then :func:`stewart_plan.cli.entry`."""
    signal.signal(signal.SIGINT, _early)
    signal.signal(signal.SIGTERM, _early)
    from .cli import entry as cli_entry
    cli_entry()

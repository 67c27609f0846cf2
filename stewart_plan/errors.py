"""The package's own exception types.

Every problem with what a user gave us (a file, a key, an array) raises
:class:`StewartInputError`, a ``ValueError`` whose message is one line naming
where the problem is (file, line, key) and what was expected.  The command line
prints that line and exits with status 2.
"""
from __future__ import annotations

import os


class StewartInputError(ValueError):
    """Bad input: malformed file, wrong units, impossible geometry, bad array shape."""


class SolverError(RuntimeError):
    """A numerical solver failed; ``status`` holds the solver's own status string."""

    def __init__(self, message: str, status: str = "unknown"):
        super().__init__(message)
        self.status = status


class OutputError(RuntimeError):
    """The output could not be written (disk full, folder gone, read-only file system).

    The message is one line naming the output folder; the command line prints it and
    exits 1.  The previous complete output of that folder is kept."""


def where(source: str | os.PathLike | None = None, line: int | None = None,
          key: str | None = None) -> str:
    """Format a location prefix such as ``base.csv:12: column 'z_mm'``."""
    parts = []
    if source is not None:
        parts.append(str(source) + (f":{line}" if line is not None else ""))
    elif line is not None:
        parts.append(f"line {line}")
    if key is not None:
        parts.append(f"{key}")
    return ": ".join(parts)


#: the characters besides \n that end a line for ``str.splitlines``, and how a one-line
#: message shows them
_ESCAPED_BREAKS = str.maketrans({c: repr(c)[1:-1] for c in
                                 "\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"})


def input_error(message: str, source=None, line: int | None = None,
                key: str | None = None) -> StewartInputError:
    """Build a one-line :class:`StewartInputError` with its location prefix."""
    loc = where(source, line, key)
    text = f"{loc}: {message}" if loc else message
    # one line whatever the input held: a value's other line breaks (\r, \f, \x1c,
    # U+2028 ...) are shown escaped
    return StewartInputError(" ".join(text.split("\n")).translate(_ESCAPED_BREAKS))

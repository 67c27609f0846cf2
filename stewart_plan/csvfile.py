"""Reading text files and numeric CSV files, strictly and fast.

* :func:`read_text`: UTF-8 whatever the locale (a byte-order mark accepted), any line
  endings; NUL bytes and bytes that are not UTF-8 are errors naming the line.
* :func:`read_numeric_csv`: one header row, numeric cells; ``numpy.loadtxt`` parses
  plain files, and the cell-by-cell parser runs only when that fails, to accept what
  ``float`` accepts or to name the file, line and column of the first bad cell.

Re-exported by :mod:`stewart_plan.files`.
"""
from __future__ import annotations

import csv
import errno
import io
import math
import os
import stat
from dataclasses import dataclass

import numpy as np

from .errors import input_error

__all__ = ["Table", "read_text", "read_numeric_csv", "MAX_CELL_CHARS"]


@dataclass(frozen=True)
class Table:
    """A numeric CSV: column names, data (rows, columns) and source line numbers."""

    path: str
    columns: tuple[str, ...]
    data: np.ndarray
    lines: np.ndarray
    header_line: int = 1

    def has(self, name: str) -> bool:
        return name in self.columns

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.columns.index(name)]


#: longest cell (characters) a numeric CSV may hold: a number never needs more, and a
#: longer one is a corrupt or wrong file (and would make an unreadable message)
MAX_CELL_CHARS = 1000


def check_input_file(path: str | os.PathLike, what: str = "file") -> str:
    """Refuse, before any open, a path that is not a regular file: missing, a folder, a
    FIFO, a device or socket (reading those could block forever or never end), or a
    symlink loop.  Every reader calls this first; returns the path as a string."""
    p = os.fspath(path)
    if not isinstance(p, str):
        p = os.fsdecode(p)
    if not p.strip():
        raise input_error(f"expected a {what} name, got an empty string")
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise input_error("file not found", p) from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise input_error("symbolic link loop", p) from None
        raise input_error(f"cannot read ({exc.strerror or exc})", p) from None
    mode = st.st_mode
    if stat.S_ISDIR(mode):
        raise input_error(f"is a folder, expected a {what}", p)
    if not stat.S_ISREG(mode):
        kind = ("a FIFO (named pipe)" if stat.S_ISFIFO(mode) else
                "a device" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else
                "a socket" if stat.S_ISSOCK(mode) else "not a regular file")
        raise input_error(f"is {kind}, expected a regular {what}", p)
    if st.st_size > MAX_INPUT_BYTES:
        raise input_error(f"is {st.st_size / 2**20:.0f} MiB, more than the "
                          f"{MAX_INPUT_BYTES // 2**20} MiB an input file may hold", p)
    return p


#: the largest input file read (CSV logs, TOML): larger ones are refused at once
MAX_INPUT_BYTES = 512 * 2**20


def read_text(path: str | os.PathLike, what: str = "a text file") -> str:
    """The text of a file, decoded as UTF-8 whatever the locale (a byte-order mark is
    dropped), with every line ending (CRLF, bare CR, LF) turned into LF.

    Raises :class:`StewartInputError` naming the file (and the line, for NUL bytes
    and bytes that are not UTF-8).  A path that is not a regular file (a folder, FIFO,
    device, symlink loop) is refused before any open (:func:`check_input_file`)."""
    path = check_input_file(path, what.removeprefix("a ").removeprefix("an "))
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except FileNotFoundError:
        raise input_error("file not found", path) from None
    except IsADirectoryError:
        raise input_error(f"is a folder, expected {what}", path) from None
    except OSError as exc:
        raise input_error(f"cannot read ({exc.strerror or exc})", path) from None
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise input_error(f"NUL byte (a binary file?), expected {what}", path,
                          _line_of(raw, nul))
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise input_error(f"not UTF-8 text, expected {what}", path,
                          _line_of(raw, exc.start)) from None
    return text.replace("\r\n", "\n").replace("\r", "\n")


def _line_of(raw: bytes, pos: int) -> int:
    """1-based line of byte ``pos`` (LF, CRLF or bare CR endings)."""
    head = raw[:pos].replace(b"\r\n", b"\n").replace(b"\r", b"\n")
    return head.count(b"\n") + 1


def _skipped(cells: list[str]) -> bool:
    # blank rows (every cell empty or spaces) and comment rows (first cell starts with #)
    return not any(c.strip() for c in cells) or cells[0].lstrip().startswith("#")


def read_numeric_csv(path: str | os.PathLike) -> Table:
    """Read a CSV file with one header row and numeric cells only.

    Blank lines and lines whose first cell starts with ``#`` are skipped.  The file is
    UTF-8 (a byte-order mark is accepted) with any line endings.  Raises
    :class:`StewartInputError` naming the file, line and column for an empty file,
    duplicate or empty column names, rows of the wrong length, non-numeric, over-long
    or non-finite cells, quotes that do not close and NUL bytes.

    Speed: a file without quotes is parsed by ``numpy.loadtxt`` (a 1-hour 100 Hz log of
    7 columns, 360k rows, in about 0.3 s); the cell-by-cell parser runs only when that
    fails, to accept what it accepts or to name the bad cell.
    """
    path = str(path)
    text = read_text(path, "a CSV file")
    lines = text.split("\n")
    hline = next((i + 1 for i, ln in enumerate(lines)
                  if not _skipped(ln.split(","))), None) if '"' not in text else None
    table = _fast_csv(path, lines, hline, "#" in text) if hline is not None else None
    return table if table is not None else _careful_csv(path, text)


def _fast_csv(path: str, lines: list[str], hline: int, comments: bool) -> Table | None:
    """numpy.loadtxt on the data lines; None when anything needs the careful parser.

    ``comments``: the text holds a ``#`` somewhere, so comment lines must be dropped
    first (loadtxt itself skips only empty lines)."""
    header = [h.strip() for h in lines[hline - 1].split(",")]
    if _header_error(header) is not None:
        return None
    body = lines[hline:]
    while body and not body[-1]:
        body.pop()
    if not body or max(map(len, body)) > MAX_CELL_CHARS:
        return None
    numbers = None
    if comments:
        kept = [(i, ln) for i, ln in enumerate(body)
                if ln.strip() and not ln.lstrip().startswith("#")]
        numbers = [i for i, _ in kept]
        body = [ln for _, ln in kept]
        if not body:
            return None
    try:
        data = np.loadtxt(body, delimiter=",", dtype=float, ndmin=2, comments=None)
    except ValueError:
        return None
    if data.shape[1] != len(header) or not np.all(np.isfinite(data)):
        return None
    if numbers is None:                      # loadtxt skipped the empty lines only
        numbers = (np.arange(len(body)) if data.shape[0] == len(body) else
                   [i for i, ln in enumerate(body) if ln])
    return Table(path, tuple(header), data, hline + 1 + np.asarray(numbers, dtype=int), hline)


def _header_error(header: list[str]) -> str | None:
    seen = set()
    for h in header:
        if not h:
            return "empty column name in the header"
        try:
            float(h)
        except ValueError:
            pass
        else:
            return f"header expected, found the number '{h}'"
        if h in seen:
            return f"duplicate column '{h}'"
        seen.add(h)
    return None


def _cell_text(cell: str) -> str:
    c = cell.strip()
    return c if len(c) <= 40 else c[:37] + "..."


def _careful_csv(path: str, text: str) -> Table:
    """The cell-by-cell parser (quotes, odd cells): accepts what ``float`` accepts and
    names the file, line and column of the first problem."""
    reader = csv.reader(io.StringIO(text), strict=True)
    rows, prev = [], 0
    try:
        for r in reader:
            start = prev + 1
            if reader.line_num > start:
                raise input_error("a quoted cell runs over several lines (a quote that does "
                                  "not close?)", path, start)
            prev = reader.line_num
            if r and not _skipped(r):
                rows.append((start, r))
    except csv.Error as exc:
        msg = str(exc)
        if "field larger than field limit" in msg:
            msg = f"a cell longer than {MAX_CELL_CHARS} characters"
        elif "unexpected end of data" in msg or "EOF" in msg:
            msg = "a quote that does not close"
        raise input_error(f"malformed CSV: {msg}", path, prev + 1) from None
    if not rows:
        raise input_error("empty file, expected a header row and data rows", path)
    hline, header = rows[0]
    header = [h.strip() for h in header]
    err = _header_error(header)
    if err is not None:
        raise input_error(err, path, hline)
    if len(rows) < 2:
        raise input_error("no data rows after the header", path)
    body = rows[1:]
    data = np.empty((len(body), len(header)))
    for k, (n, r) in enumerate(body):
        if len(r) != len(header):
            raise input_error(f"row has {len(r)} cells, expected {len(header)} "
                              f"(one per header column)", path, n)
        for j, cell in enumerate(r):
            if len(cell) > MAX_CELL_CHARS:
                raise input_error(f"column '{header[j]}': a cell of {len(cell)} characters "
                                  f"(at most {MAX_CELL_CHARS}) is not a number", path, n)
            try:
                data[k, j] = float(cell)
            except ValueError:
                raise input_error(f"column '{header[j]}': '{_cell_text(cell)}' is not a "
                                  f"number", path, n) from None
            if not math.isfinite(data[k, j]):
                raise input_error(f"column '{header[j]}': {_cell_text(cell)} is not a finite "
                                  f"number", path, n)
    lines = np.fromiter((n for n, _ in body), dtype=int, count=len(body))
    return Table(path, tuple(header), data, lines, hline)

"""Reading text files and numeric CSV files, strictly and fast.

* :func:`read_text`: UTF-8 whatever the locale (a byte-order mark accepted), any line
  endings; NUL bytes and bytes that are not UTF-8 are errors naming the line.
* :func:`read_numeric_csv`: one header row, cells of plain decimal or scientific
  numbers (:data:`NUMBER`); ``numpy.loadtxt`` parses the body after a byte-wise check,
  and rows are matched one by one only when that fails, to skip odd blank rows or to
  name the file, line and column of the first bad cell.

Re-exported by :mod:`stewart_plan.files`.
"""
from __future__ import annotations

import csv
import errno
import io
import math
import os
import re
import stat
from dataclasses import dataclass

import numpy as np

from .errors import input_error

__all__ = ["Table", "read_text", "read_numeric_csv", "MAX_CELL_CHARS", "NUMBER"]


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


#: a number as a CSV cell may hold it: plain decimal or scientific notation, ASCII only
#: (no ``1_000``, hex, ``nan`` or ``inf``, which Python's ``float`` would take)
NUMBER = r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?"
_NUMBER_RE = re.compile(NUMBER)
_PAD = " \t"                   # the spaces a cell may have around its number
#: every byte a data line of plain numbers can hold: ``numpy.loadtxt`` alone would also
#: take ``nan``/``inf``; within this set it takes exactly :data:`NUMBER` (tested)
_NUMBER_BYTES = b"0123456789eE+-., \t\n"


def read_numeric_csv(path: str | os.PathLike) -> Table:
    """Read a CSV file with one header row and numeric cells only.

    Blank lines and lines whose first cell starts with ``#`` are skipped.  The file is
    UTF-8 (a byte-order mark is accepted) with any line endings.  A cell holds a plain
    decimal or scientific number (:data:`NUMBER`, spaces around it allowed): ``1_000``,
    ``0x10``, ``nan`` and ``inf`` are refused.  Raises :class:`StewartInputError`
    naming the file, line and column for an empty file, duplicate or empty column
    names, rows of the wrong length, non-numeric, over-long or non-finite cells, quotes
    that do not close and NUL bytes.

    Speed: the body is checked byte-wise and parsed by ``numpy.loadtxt`` (1,000,000
    rows of 19 columns in about 2 s), quotes that wrap whole cells dropped first; lines
    are matched one by one only when that fails, to skip odd blank rows or to name the
    bad cell; the csv module's parser runs only for other quotes.
    """
    path = str(path)
    text = read_text(path, "a CSV file")
    lines = text.split("\n")
    hline = next((i + 1 for i, ln in enumerate(lines) if not _skipped(ln.split(","))), None)
    if hline is None:
        raise input_error("empty file, expected a header row and data rows", path)
    quotes = text.count('"')
    if quotes and quotes != lines[hline - 1].count('"'):     # quoted cells below the header
        body = unquoted("\n".join(lines[hline:]))
        if body is None:
            return careful_csv(path, text)
        lines = lines[:hline] + body.split("\n")
    table = fast_csv(path, lines, hline, "#" in text)
    return table if table is not None else careful_csv(path, text)


def unquoted(body: str) -> str | None:
    """``body`` without its quotes when each pair of them wraps a whole cell that holds
    no comma, line end or quote (then the csv module reads the same cells); None when
    only the csv module can say what the quotes mean."""
    if not body.isascii():
        return None
    b = np.frombuffer(body.encode("ascii"), dtype=np.uint8)
    q = np.flatnonzero(b == ord('"'))
    if q.size % 2:
        return None
    opens, closes = q[0::2], q[1::2]
    seps = np.flatnonzero((b == ord(",")) | (b == ord("\n")))
    # the first separator (or the end) after each opening quote comes right after its
    # closing quote, and the last one before it right before it (or the body starts)
    after = np.searchsorted(seps, opens)
    at_end = np.append(seps, b.size)[after] == closes + 1
    at_start = np.where(after > 0, seps[np.maximum(after - 1, 0)] == opens - 1, opens == 0)
    return body.replace('"', "") if at_end.all() and at_start.all() else None


def _header_cells(line: str) -> list[str] | None:
    """The header's names (quotes allowed); None when the csv module must say what is
    wrong."""
    if '"' not in line:
        return [h.strip() for h in line.split(",")]
    try:
        rows = list(csv.reader([line], strict=True))
    except csv.Error:
        return None
    return [h.strip() for h in rows[0]] if len(rows) == 1 else None


def fast_csv(path: str, lines: list[str], hline: int, comments: bool) -> Table | None:
    """The body (no quotes in it) through ``numpy.loadtxt``; None when the header needs
    the careful parser's message.  Raises for a bad row or cell.

    ``comments``: the text holds a ``#`` somewhere, so comment lines must be dropped
    first (loadtxt itself skips only empty lines)."""
    header = _header_cells(lines[hline - 1])
    if header is None:
        return None
    err = _header_error(header)
    if err is not None:
        raise input_error(err, path, hline)
    body = lines[hline:]
    while body and not body[-1]:
        body.pop()
    numbers = None
    if comments:
        numbers = [i for i, ln in enumerate(body) if not ln.lstrip().startswith("#")]
        if len(numbers) < len(body):
            body = [body[i] for i in numbers]
        else:
            numbers = None
    data = None
    if body and max(map(len, body)) <= MAX_CELL_CHARS:      # longer: cells are checked
        joined = "\n".join(body)
        if joined.isascii() and not joined.encode("ascii").translate(None, _NUMBER_BYTES):
            try:
                data = np.loadtxt(body, delimiter=",", dtype=float, ndmin=2, comments=None)
            except ValueError:
                data = None
            if data is not None and data.shape[1] != len(header):
                data = None
    if data is not None and data.shape[0] == len(body):
        kept = None                              # every line a row
    elif data is not None and data.shape[0] == sum(1 for ln in body if ln):
        kept = [i for i, ln in enumerate(body) if ln]    # loadtxt skipped empty lines
    else:
        kept = _scan_rows(path, header, body, hline + 1, numbers)
        data = np.loadtxt([body[i] for i in kept], delimiter=",", dtype=float, ndmin=2,
                          comments=None) if kept else np.empty((0, len(header)))
    if data.shape[0] == 0:
        raise input_error("no data rows after the header", path)
    index = np.arange(len(body)) if kept is None else np.asarray(kept, dtype=int)
    if numbers is not None:
        index = np.asarray(numbers, dtype=int)[index]
    lines_no = hline + 1 + index
    finite = np.isfinite(data)
    if not finite.all():
        k, j = map(int, np.argwhere(~finite)[0])
        cell = lines[int(lines_no[k]) - 1].split(",")[j]
        raise input_error(f"column '{header[j]}': {_cell_text(cell)} is not a finite "
                          f"number", path, int(lines_no[k]))
    return Table(path, tuple(header), data, lines_no, hline)


def _scan_rows(path: str, header: list[str], body: list[str], first: int,
               numbers: list[int] | None) -> list[int]:
    """Indices of the data rows of ``body`` (line ``first`` + number), matched one by
    one: blank rows (also ``,,,``) are skipped, the first bad row or cell is raised."""
    ncol = len(header)
    # atomic cells: a row that fails is given up in linear time, however long its cells
    cell = rf"(?>[{_PAD}]*{NUMBER}[{_PAD}]*)"
    match = re.compile(rf"{cell}(?:,{cell}){{{ncol - 1}}}").fullmatch
    kept = []
    for i, ln in enumerate(body):
        if len(ln) <= MAX_CELL_CHARS and match(ln) is not None:
            kept.append(i)
            continue
        cells = ln.split(",")
        if _skipped(cells):
            continue
        # raises for a bad row or cell; a long row of good cells is kept
        _row_values(cells, header, path, first + (i if numbers is None else numbers[i]))
        kept.append(i)
    return kept


def _row_values(cells: list[str], header: list[str], path: str, line: int) -> list[float]:
    """The numbers of one data row, or the error naming its first bad cell."""
    if len(cells) != len(header):
        raise input_error(f"row has {len(cells)} cells, expected {len(header)} "
                          f"(one per header column)", path, line)
    out = []
    for name, cell in zip(header, cells):
        if len(cell) > MAX_CELL_CHARS:
            raise input_error(f"column '{name}': a cell of {len(cell)} characters, longer "
                              f"than {MAX_CELL_CHARS} characters, is not a number", path, line)
        c = cell.strip(_PAD)
        if _NUMBER_RE.fullmatch(c) is None:
            raise input_error(f"column '{name}': '{_cell_text(cell)}' is not a number "
                              f"(expected plain decimal or scientific notation, e.g. -0.25 "
                              f"or 1.5e-3)", path, line)
        v = float(c)
        if not math.isfinite(v):
            raise input_error(f"column '{name}': {_cell_text(cell)} is not a finite "
                              f"number", path, line)
        out.append(v)
    return out


def _header_error(header: list[str]) -> str | None:
    if len(header) == 1:        # a spreadsheet's export with another separator
        sep = next((s for s in (";", "\t", "|") if s in header[0]), None)
        if sep is not None:
            return (f"the header is separated by {sep!r}, not by commas: expected "
                    f"comma-separated columns (t_s,x_m,...) with '.' as the decimal point")
        if header[0].startswith("[") and header[0].endswith("]"):   # a problem file
            return (f"'{_cell_text(header[0])}' is a TOML table, not a CSV header: expected "
                    f"a CSV file whose first row names its columns (t_s,x_m,...)")
    seen = set()
    for i, h in enumerate(header):
        if not h:
            return ("empty column name at the end of the header (a trailing comma?)"
                    if i == len(header) - 1 else "empty column name in the header")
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


def careful_csv(path: str, text: str) -> Table:
    """The csv module's parser (quoted cells): the same numbers as the fast path, and
    the file, line and column of the first problem."""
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
    data = np.array([_row_values(r, header, path, n) for n, r in body], dtype=float)
    lines = np.fromiter((n for n, _ in body), dtype=int, count=len(body))
    return Table(path, tuple(header), data.reshape(len(body), len(header)), lines, hline)

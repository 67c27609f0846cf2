"""File reading and writing shared by every stage.

* strict numeric CSV reading (:mod:`stewart_plan.csvfile`, re-exported here) with
  one-line errors naming file, line and column;
* the package's validators of numbers, time axes and (N, 6) series;
* unit suffixes in column and key names (``_mm``, ``_deg``, ``_mm_s`` ...);
* TOML loading with located errors and a check for unknown keys;
* atomic writes (write to a temporary name in the same folder, then rename), so
  nothing half-written is ever left behind.
"""
from __future__ import annotations

import contextlib
import errno
import io
import json
import math
import os
import re
import shutil
import tempfile
import tomllib
from pathlib import Path
from typing import Iterable, Iterator, Mapping

import numpy as np

from .csvfile import (MAX_CELL_CHARS, MAX_INPUT_BYTES, Table, check_input_file,  # noqa: F401
                      read_numeric_csv, read_text)
from .errors import input_error

#: factor that converts a value carrying the suffix into SI
UNIT_FACTORS: dict[str, float] = {
    "m": 1.0, "mm": 1e-3, "cm": 1e-2,
    "rad": 1.0, "deg": math.pi / 180.0,
    "s": 1.0, "ms": 1e-3,
    "m_s": 1.0, "mm_s": 1e-3,
    "m_s2": 1.0, "mm_s2": 1e-3,
    "m_s3": 1.0, "mm_s3": 1e-3,
    "rad_s": 1.0, "deg_s": math.pi / 180.0,
    "rad_s2": 1.0, "deg_s2": math.pi / 180.0,
    "hz": 1.0, "Hz": 1.0,
}
#: which physical dimension each suffix measures
UNIT_KIND: dict[str, str] = {
    "m": "length", "mm": "length", "cm": "length",
    "rad": "angle", "deg": "angle",
    "s": "time", "ms": "time",
    "m_s": "speed", "mm_s": "speed", "m_s2": "accel", "mm_s2": "accel",
    "m_s3": "jerk", "mm_s3": "jerk",
    "rad_s": "angular speed", "deg_s": "angular speed",
    "rad_s2": "angular accel", "deg_s2": "angular accel",
}

POSE_DOFS = ("x", "y", "z", "rx", "ry", "rz")
POSE_KIND = {"x": "length", "y": "length", "z": "length",
             "rx": "angle", "ry": "angle", "rz": "angle"}
#: the canonical pose columns of docs/design.md §6
POSE_COLUMNS = ("x_m", "y_m", "z_m", "rx_deg", "ry_deg", "rz_deg")


def split_unit(name: str) -> tuple[str, str | None]:
    """Split ``'z_mm'`` into ``('z', 'mm')``; longest known suffix wins."""
    best = None
    for unit in UNIT_FACTORS:
        if name.endswith("_" + unit) and len(name) > len(unit) + 1:
            if best is None or len(unit) > len(best):
                best = unit
    if best is None:
        return name, None
    return name[: -len(best) - 1], best


def finite_number(v, key: str, source=None, *, positive: bool = False,
                  nonnegative: bool = False, at_least: float | None = None,
                  integer: bool = False, what: str = "a number") -> float:
    """One finite real number (int, float or numpy scalar; not bool), checked and as float.

    The one place where scalar arguments and keys are validated: errors name ``key``
    (and ``source``) and say what was expected (``what``, e.g. "a period in s").
    ``positive``: > 0; ``nonnegative``: >= 0; ``at_least``: >= that value;
    ``integer``: a whole number (returned as int).
    """
    note = "" if what == "a number" else f" ({what})"
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise input_error(f"expected a number{note}, got {type(v).__name__} {v!r}", source,
                          key=key)
    if integer and not float(v).is_integer():
        raise input_error(f"expected an integer{note}, got {v!r}", source, key=key)
    f = float(v)
    if not math.isfinite(f):
        raise input_error(f"expected a finite number{note}, got {v!r}", source, key=key)
    if positive and f <= 0:
        raise input_error(f"expected a positive number{note}, got {f:g}", source, key=key)
    if nonnegative and f < 0:
        raise input_error(f"expected a number >= 0{note}, got {f:g}", source, key=key)
    if at_least is not None and f < at_least:
        raise input_error(f"expected a number >= {at_least:g}{note}, got {f:g}", source,
                          key=key)
    return int(f) if integer else f


def time_axis(t, key: str = "t", source=None, lines: np.ndarray | None = None, *,
              min_size: int = 1, what: str = "times") -> np.ndarray:
    """Times (s) as a finite, strictly increasing (N,) float array, N >= ``min_size``.

    The one time-axis check of the package (arrays, CSV columns, knot grids).  A scalar
    gives shape (1,).  With ``lines`` (the CSV line of each sample) errors name the line
    and the column ``key``; otherwise they name ``key``.
    """
    try:
        arr = np.atleast_1d(np.asarray(t, dtype=float))
    except (TypeError, ValueError):
        raise input_error(f"expected a 1-D array of {what} in s", source, key=key) from None
    if arr.ndim != 1 or arr.size < min_size:
        need = (f"a non-empty 1-D array of {what} in s" if min_size <= 1 else
                f"at least {min_size} {what} (s) in a 1-D array")
        raise input_error(f"expected {need}, got shape {arr.shape}", source, key=key)

    def fail(k: int, msg: str):
        if lines is not None:
            raise input_error(f"column '{key}': {msg}", source, int(lines[k]))
        raise input_error(msg, source, key=key)
    bad = np.nonzero(~np.isfinite(arr))[0]
    if bad.size:
        k = int(bad[0])
        fail(k, f"{what} must be finite (sample {k} is {arr[k]})")
    bad = np.nonzero(np.diff(arr) <= 0)[0]
    if bad.size:
        k = int(bad[0]) + 1
        fail(k, f"time {arr[k]:g} s does not increase (previous {arr[k-1]:g} s); "
                f"{what} must be strictly increasing")
    return arr


def pose_columns(table: Table, prefix: str = "", required: bool = True) -> np.ndarray | None:
    """Extract a pose (N, 6) in SI from columns ``{prefix}{dof}_{unit}``.

    Each DOF must appear exactly once, with a length unit for x, y, z and an
    angle unit for rx, ry, rz.  Returns None if ``required`` is False and none of
    the columns is present.
    """
    found: dict[str, tuple[int, str, str]] = {}
    for j, name in enumerate(table.columns):
        if not name.startswith(prefix):
            continue
        stem, unit = split_unit(name[len(prefix):])
        if stem not in POSE_DOFS:
            continue
        if unit is None:
            raise input_error(f"column '{name}' has no unit suffix; expected e.g. "
                              f"'{prefix}{stem}_{'m' if POSE_KIND[stem] == 'length' else 'deg'}'",
                              table.path, table.header_line)
        if UNIT_KIND.get(unit) != POSE_KIND[stem]:
            raise input_error(f"column '{name}': unit '{unit}' is not {'an' if POSE_KIND[stem] == 'angle' else 'a'} {POSE_KIND[stem]} unit "
                              f"(expected {'m or mm' if POSE_KIND[stem] == 'length' else 'deg or rad'})",
                              table.path, table.header_line)
        if stem in found:
            raise input_error(f"columns '{found[stem][2]}' and '{name}' both give {prefix}{stem}",
                              table.path, table.header_line)
        found[stem] = (j, unit, name)
    if not found and not required:
        return None
    missing = [prefix + d for d in POSE_DOFS if d not in found]
    if missing:
        raise input_error("missing column(s) " + ", ".join(f"'{m}_*'" for m in missing)
                          + f"; expected {', '.join(prefix + c for c in POSE_COLUMNS)}",
                          table.path, table.header_line)
    out = np.empty((table.data.shape[0], 6))
    for i, d in enumerate(POSE_DOFS):
        j, unit, _ = found[d]
        out[:, i] = table.data[:, j] * UNIT_FACTORS[unit]
    return out


def check_unknown_columns(table: Table, known_prefixes: Iterable[str]) -> None:
    """Reject columns we would silently ignore (a typo, an unknown unit)."""
    prefixes = tuple(known_prefixes)
    for name in table.columns:
        if name in ("t_s", "t_ms"):
            continue
        ok = False
        for p in prefixes:
            if name.startswith(p):
                stem, unit = split_unit(name[len(p):])
                if stem in POSE_DOFS and unit is not None:
                    ok = True
                    break
                if stem in POSE_DOFS and unit is None:
                    ok = True  # reported with a better message by pose_columns
                    break
        if not ok:
            stem, unit = split_unit(name)
            if unit is None and "_" in name:
                raise input_error(f"column '{name}': unknown unit suffix '{name.rsplit('_', 1)[1]}' "
                                  f"(known: m, mm, rad, deg)", table.path, table.header_line)
            raise input_error(f"unexpected column '{name}'", table.path, table.header_line)


def knot_period(t, key: str = "t") -> float:
    """The period (s) of strictly increasing, uniformly spaced knot times (K,), K >= 2."""
    if np.ndim(t) != 1 or np.size(t) < 2:
        raise input_error(f"expected at least 2 knot times in a 1-D array (a horizon holds at "
                          f"least two knots), got shape {np.shape(t)}", key=key)
    t = time_axis(t, key, what="knot times")
    dt = (t[-1] - t[0]) / (t.size - 1)
    dev = np.abs(t - (t[0] + dt * np.arange(t.size)))
    if np.max(dev) > 1e-9 * max(1.0, abs(t[-1])):
        k = int(np.argmax(dev))
        raise input_error(f"knots must be uniformly spaced (period {dt:g} s); knot {k} "
                          f"is {dev[k]:.3g} s off", key=key)
    return float(dt)


def float_array(a, key: str, what: str = "numbers", source=None) -> np.ndarray:
    """``a`` as a float64 array, or a :class:`StewartInputError` naming ``key``: for None,
    strings, complex numbers and anything numpy cannot convert (the API's misuse guard)."""
    if a is None or isinstance(a, (str, bytes)) or np.iscomplexobj(a):
        raise input_error(f"expected {what}, got {type(a).__name__} {a!r:.40}", source, key=key)
    try:
        return np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise input_error(f"expected {what}", source, key=key) from None


def series6(a, n: int, key: str, source=None, row_name: str = "row") -> np.ndarray:
    """Validate one (n, 6) finite float array (poses, rates, leg states) of a time series.

    Errors name ``key`` and, for NaN/inf, the first bad ``row_name`` (e.g. "knot 3").
    Returns it C-contiguous."""
    arr = float_array(a, key, f"numbers of shape ({n}, 6)", source)
    if arr.shape != (n, 6):
        raise input_error(f"expected shape ({n}, 6) (one row per time), got {arr.shape}",
                          source, key=key)
    bad = ~np.all(np.isfinite(arr), axis=1)
    if np.any(bad):
        raise input_error(f"{row_name} {int(np.nonzero(bad)[0][0])} holds NaN or inf "
                          "(values must be finite)", source,
                          key=key)
    return np.ascontiguousarray(arr)


def time_column(table: Table) -> np.ndarray:
    """The time column in seconds (``t_s`` or ``t_ms``), checked to increase."""
    for name, f in (("t_s", 1.0), ("t_ms", 1e-3)):
        if table.has(name):
            return time_axis(table.column(name) * f, name, table.path, table.lines)
    raise input_error("missing time column 't_s'", table.path)


# --------------------------------------------------------------------------- TOML

def load_toml(path: str | os.PathLike) -> dict:
    """Parse a TOML file (UTF-8, a byte-order mark accepted); errors name the file and line."""
    path = str(path)
    text = read_text(path, "a TOML file")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = re.search(r"\(at line (\d+), column (\d+)\)", msg)
        if m:
            base = msg[: m.start()].strip()
            raise input_error(f"malformed TOML: {base} (column {m.group(2)})", path,
                              int(m.group(1))) from None
        raise input_error(f"malformed TOML: {msg}", path) from None


def reject_unknown(table: Mapping, known: Iterable[str], source, section: str) -> None:
    """Raise for the first key of ``table`` not in ``known``."""
    known = list(known)
    for k in table:
        if k not in known:
            import difflib
            close = difflib.get_close_matches(k, known, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else f"; known keys: {', '.join(known)}"
            raise input_error(f"unknown key{hint}", source, key=f"[{section}] {k}" if section else k)


def _number_label(section, key):
    return f"[{section}] {key}" if section else key


def _check_int_range(v, section, key, source, label):
    """A TOML integer beyond what a float holds exactly (e.g. 10**400) is refused, with
    the key's range when it has one (float() of it would overflow or lose digits)."""
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 2**53:
        from .bounds import describe
        rng = describe(section or "", key)
        digits = int(abs(v).bit_length() * 0.30103) + 1  # str() of it may be refused too
        raise input_error(f"an integer of about {digits} digits is out of range"
                          + (f": expected a value in {rng}" if rng else ""), source, key=label)


def get_number(table: Mapping, key: str, default, source, section: str,
               positive: bool = False, nonnegative: bool = False, integer: bool = False):
    """Read a finite number from a TOML table with a located error.

    The value must also lie in the key's range (:data:`stewart_plan.bounds.BOUNDS`)."""
    if key not in table:
        return default
    v = table[key]
    label = _number_label(section, key)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise input_error(f"expected a number, got {type(v).__name__} {v!r}", source, key=label)
    _check_int_range(v, section, key, source, label)
    v = finite_number(v, label, source, positive=positive, nonnegative=nonnegative,
                      integer=integer)
    from .bounds import check
    check(float(v), section, key, source, label)
    return v


def get_numbers(table: Mapping, key: str, default, source, section: str, length: int | None = None):
    """Read a list of finite numbers from a TOML table with a located error (each in the
    key's range, :data:`stewart_plan.bounds.BOUNDS`)."""
    if key not in table:
        return default
    v = table[key]
    label = _number_label(section, key)
    if not isinstance(v, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                          for x in v):
        raise input_error(f"expected a list of numbers, got {v!r}", source, key=label)
    if length is not None and len(v) != length:
        raise input_error(f"expected {length} numbers, got {len(v)}", source, key=label)
    for x in v:
        _check_int_range(x, section, key, source, label)
    arr = np.asarray(v, float)
    if not np.all(np.isfinite(arr)):
        raise input_error("expected finite numbers", source, key=label)
    from .bounds import check
    for x in arr:
        check(float(x), section, key, source, label)
    return arr


def get_string(table: Mapping, key: str, default, source, section: str,
               choices: Iterable[str] | None = None):
    if key not in table:
        return default
    v = table[key]
    label = f"[{section}] {key}" if section else key
    if not isinstance(v, str):
        raise input_error(f"expected a string, got {v!r}", source, key=label)
    if choices is not None and v not in choices:
        raise input_error(f"'{v}' is not one of: {', '.join(choices)}", source, key=label)
    return v


def toml_dumps(sections: Mapping[str, Mapping]) -> str:
    """Write simple TOML: tables of numbers, strings, bools and lists of numbers."""
    def val(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, str):
            return json.dumps(v)
        if isinstance(v, (int, np.integer)):
            return str(int(v))
        if isinstance(v, (float, np.floating)):
            return repr(float(v))
        if isinstance(v, (list, tuple, np.ndarray)):
            return "[" + ", ".join(val(x) for x in v) + "]"
        raise TypeError(f"cannot write {type(v).__name__} to TOML")
    out = []
    for name, table in sections.items():
        out.append(f"[{name}]")
        for k, v in table.items():
            out.append(f"{k} = {val(v)}")
        out.append("")
    return "\n".join(out)


# --------------------------------------------------------------------------- atomic writes

@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **kw) -> Iterator[io.IOBase]:
    """Open a temporary file beside ``path``; rename it over ``path`` on success.

    On any exception the temporary file is removed and ``path`` is untouched.
    """
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=".tmp", dir=path.parent)
    except OSError as exc:  # name the file the user asked for, not our temporary name
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    try:
        os.fchmod(fd, 0o666 & ~current_umask())  # mkstemp makes 0600; files are for sharing
        with os.fdopen(fd, mode, **kw) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if exc.filename == tmp or exc.filename is None:
            raise OSError(exc.errno, exc.strerror, str(path)) from None
        raise
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def current_umask() -> int:
    """The process umask (read without changing it for more than an instant)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(path, text: str) -> None:
    with atomic_open(path, "w", newline="", encoding="utf-8") as fh:  # whatever the locale
        fh.write(text)


def write_json_atomic(path, obj) -> None:
    """Strict JSON (no NaN/Infinity, which other programs reject): non-finite numbers are
    written as the strings "nan", "inf", "-inf"."""
    write_text_atomic(path, json.dumps(_finite(obj), indent=2, default=json_default,
                                       allow_nan=False) + "\n")


def _finite(o):
    if isinstance(o, dict):
        return {k: _finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_finite(v) for v in o]
    if isinstance(o, np.ndarray):
        return _finite(o.tolist())
    if isinstance(o, (float, np.floating)) and not math.isfinite(float(o)):
        return "nan" if math.isnan(float(o)) else ("inf" if o > 0 else "-inf")
    return o


def json_default(o):
    """``json.dumps(default=...)`` for numpy arrays and scalars."""
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating,)):
        return float(o)
    if isinstance(o, (np.integer,)):
        return int(o)
    if isinstance(o, (np.bool_,)):
        return bool(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def write_csv_atomic(path, header: Iterable[str], data: np.ndarray, fmt: str = "%.9g") -> None:
    """Write a numeric table with one header row, atomically."""
    header = list(header)
    data = np.asarray(data, float)
    if data.ndim != 2 or data.shape[1] != len(header):
        raise ValueError(f"data shape {data.shape} does not match {len(header)} columns")
    buf = io.StringIO()
    buf.write(",".join(header) + "\n")
    np.savetxt(buf, data, delimiter=",", fmt=fmt)
    write_text_atomic(path, buf.getvalue())


def check_output_dir(path: str | os.PathLike, key: str | None = None) -> Path:
    """Fail early if ``path`` cannot become an output folder; leaves nothing behind.

    A missing folder is created and removed again (access bits do not tell, e.g. for
    root or under /proc)."""
    if not str(os.fspath(path)).strip():
        raise input_error("expected an output folder name, got an empty string", key=key)
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise input_error("exists and is not a folder", p)
        if not os.access(p, os.W_OK | os.X_OK):
            raise input_error("output folder is not writable", p)
        return p
    created = []
    try:
        q = p
        missing = []
        while not q.exists() and q != q.parent:
            missing.append(q)
            q = q.parent
        for d in reversed(missing):
            try:
                d.mkdir()
            except FileExistsError:  # made meanwhile by a concurrent run: not ours
                if not d.is_dir():
                    raise
                continue
            created.append(d)
    except OSError as exc:
        raise input_error(f"cannot create output folder ({exc.strerror or exc})", p) from None
    finally:
        for d in reversed(created):
            with contextlib.suppress(OSError):
                d.rmdir()
    return p


def remove_stale(folder: str | os.PathLike, names) -> None:
    """Delete the files ``names`` in ``folder`` (left by an earlier run) if present: after a
    failed or refused run, old outputs must not look like its results."""
    p = Path(folder)
    if not p.is_dir():
        return
    for n in names:
        with contextlib.suppress(FileNotFoundError, IsADirectoryError):
            (p / n).unlink()


def check_output_file(path: str | os.PathLike, what: str = "the output",
                      key: str | None = None) -> Path:
    """Fail early if ``path`` cannot be written as a file (it is a folder, or its folder
    is missing or not writable); creates nothing."""
    if not str(os.fspath(path)).strip():
        raise input_error(f"expected a file name for {what}, got an empty string", key=key)
    p = Path(path)
    if p.is_dir():
        raise input_error(f"is a folder, expected a file name for {what}", p)
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise input_error(f"folder '{parent}' does not exist", p)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise input_error(f"folder '{parent}' is not writable", p)
    return p


def ensure_output_dir(path: str | os.PathLike) -> Path:
    """Create ``path`` if needed and check it is a writable folder."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise input_error("exists and is not a folder", p) from None
    except OSError as exc:
        raise input_error(f"cannot create output folder ({exc.strerror})", p) from None
    if not p.is_dir():
        raise input_error("exists and is not a folder", p)
    if not os.access(p, os.W_OK | os.X_OK):
        raise input_error("output folder is not writable", p)
    return p


# --------------------------------------------------------------------------- output folders

#: the file, written last, that lists the files of the folder's last complete run
MANIFEST = "manifest.json"
_STAGE_PREFIX = ".stewart-plan-stage-"
#: errors that mean "the output cannot be written" rather than "an input is missing"
_WRITE_ERRNOS = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO}


class Stage:
    """The temporary folder a run writes into (``path``) and the folder it will become
    part of (``final``); see :func:`staged_output`."""

    def __init__(self, path: Path, final: Path):
        self.path = path
        self.final = final

    def final_paths(self, files: Mapping) -> dict:
        """``{key: path in the stage}`` -> ``{key: the same file in the final folder}``."""
        return {k: self.final / Path(v).name for k, v in files.items()}


def _is_write_error(exc: OSError, stage: Path) -> bool:
    if exc.errno in _WRITE_ERRNOS:
        return True
    for name in (exc.filename, getattr(exc, "filename2", None)):
        if name and str(name).startswith(str(stage)):
            return True
    return False


@contextlib.contextmanager
def staged_output(outdir: str | os.PathLike, legacy: Iterable[str] = ()) -> Iterator[Stage]:
    """Write a run into a hidden stage folder inside ``outdir``, then commit it.

    The ``with`` body writes its files into ``stage.path``.  When it ends normally the
    files are moved into ``outdir`` (renames, with SIGINT/SIGTERM held back and the
    folder locked against a concurrent commit), every file that the previous run's
    ``manifest.json`` listed and this run did not write is removed, and a new
    ``manifest.json`` is written last.  ``legacy`` holds file-name patterns this job
    writes; they are removed too, for folders written before manifests existed.

    If the body raises (bad input, a failed solve, an interrupt) or a write fails, the
    stage is removed and ``outdir`` is exactly as it was (created folders removed again).
    A failed write (disk full ...) raises :class:`~stewart_plan.errors.OutputError`
    naming ``outdir``.  Why a manifest rather than swapping in a whole folder: ``outdir``
    may hold the user's own files, or be ``.``, and a folder swap would delete them.
    """
    from .errors import OutputError
    if not str(os.fspath(outdir)).strip():
        raise input_error("expected an output folder name, got an empty string")
    final = Path(outdir)
    created = []
    q = final
    while not q.exists() and q != q.parent:
        created.append(q)
        q = q.parent
    try:  # (no create-and-remove probe here: a concurrent run may create it too)
        final.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise input_error(f"cannot create output folder ({exc.strerror or exc})", final) from None
    check_output_dir(final)
    committed = False
    stage = None
    try:
        try:
            stage = _make_stage(final)
            os.chmod(stage, 0o777 & ~current_umask())
            yield Stage(stage, final)
            _commit(stage, final, legacy)
            committed = True
        except OSError as exc:
            if stage is not None and not _is_write_error(exc, stage):
                raise
            raise OutputError(f"{final}: cannot write the output ({exc.strerror or exc}); "
                              "the previous output is kept") from None
        except OutputError as exc:
            raise OutputError(f"{final}: cannot write the output ({_reason(exc)}); the "
                              "previous output is kept") from None
    finally:
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)
        if not committed:
            for d in created:  # innermost first; only folders this call made, if empty
                with contextlib.suppress(OSError):
                    d.rmdir()


def _make_stage(final: Path) -> Path:
    """The stage folder; if a concurrent run's probe (check_output_dir) removed ``final``
    in between, it is made again."""
    for attempt in range(3):
        try:
            return Path(tempfile.mkdtemp(prefix=_STAGE_PREFIX, dir=final))
        except FileNotFoundError:
            if attempt == 2:
                raise
            final.mkdir(parents=True, exist_ok=True)
    raise AssertionError("unreachable")  # pragma: no cover


def _reason(exc: Exception) -> str:
    m = re.search(r"\(([^()]*)\)[^()]*$", str(exc))
    return m.group(1) if m else str(exc)


def read_manifest(folder: str | os.PathLike) -> list[str] | None:
    """The file names ``folder/manifest.json`` lists, or None (absent or unreadable)."""
    try:
        data = json.loads((Path(folder) / MANIFEST).read_text(encoding="utf-8"))
        names = data["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if not isinstance(names, list):
        return None
    # only plain file names of this folder: a hand-edited manifest must not delete elsewhere
    return [n for n in names if isinstance(n, str) and n and n == Path(n).name
            and n not in (".", "..") and not n.startswith(".")]


@contextlib.contextmanager
def _commit_guard(folder: Path):
    """Hold SIGINT/SIGTERM back and lock ``folder`` while a commit's renames run."""
    import fcntl
    import signal
    blocked = {signal.SIGINT, signal.SIGTERM}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, blocked)
    fd = os.open(folder, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield fd
    finally:
        os.close(fd)  # releases the lock
        signal.pthread_sigmask(signal.SIG_SETMASK, old)  # a held-back signal arrives now


def _commit(stage: Path, final: Path, legacy: Iterable[str]) -> None:
    import fnmatch
    new = sorted(p.name for p in stage.iterdir() if p.is_file() and p.name != MANIFEST)
    for n in new:  # contents durable before any rename
        fd = os.open(stage / n, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
    manifest = json.dumps({"files": new, "written_by": "stewart_plan"}, indent=2) + "\n"
    # the new manifest is written (and made durable) in the stage first: the commit
    # itself only renames and unlinks, which a full disk cannot stop half-way
    write_text_atomic(stage / MANIFEST, manifest)
    with _commit_guard(final) as dirfd:
        old = read_manifest(final) or []
        present = [p.name for p in final.iterdir() if p.is_file()]
        stale = set(old) | {n for n in present for pat in legacy if fnmatch.fnmatch(n, pat)}
        stale -= set(new)
        stale.discard(MANIFEST)
        # the old manifest goes first: should the machine stop in the middle, the folder
        # has no manifest, which says "not a complete run"
        with contextlib.suppress(FileNotFoundError):
            (final / MANIFEST).unlink()
        for n in new:
            os.replace(stage / n, final / n)
        for n in sorted(stale):
            with contextlib.suppress(FileNotFoundError, IsADirectoryError, PermissionError):
                (final / n).unlink()
        os.replace(stage / MANIFEST, final / MANIFEST)
        with contextlib.suppress(OSError):
            os.fsync(dirfd)

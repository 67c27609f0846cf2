"""File reading and writing shared by every stage.

* strict numeric CSV reading (:mod:`stewart_plan.csvfile`, re-exported here) with
  one-line errors naming file, line and column;
* the package's validators of numbers, time axes and (N, 6) series;
* unit suffixes in column and key names (``_mm``, ``_deg``, ``_mm_s`` ...);
* TOML loading with located errors and a check for unknown keys;
* atomic writes and staged output folders (:mod:`stewart_plan.outputs`, re-exported
  here).
"""
from __future__ import annotations

import json
import math
import os
import re
import tomllib
from typing import Iterable, Mapping

import numpy as np

from .csvfile import (MAX_CELL_CHARS, MAX_INPUT_BYTES, Table, check_input_file,  # noqa: F401
                      read_numeric_csv, read_text)
from .errors import input_error
from .outputs import (MANIFEST, Stage, atomic_open, check_output_dir,  # noqa: F401
                      check_output_file, current_umask, ensure_output_dir, json_default,
                      read_manifest, remove_stale, staged_output, write_csv_atomic,
                      write_json_atomic, write_text_atomic)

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


def pose_columns(table: Table, prefix: str = "", required: bool = True, *,
                 max_abs: float | None = None) -> np.ndarray | None:
    """Extract a pose (N, 6) in SI from columns ``{prefix}{dof}_{unit}``.

    Each DOF must appear exactly once, with a length unit for x, y, z and an
    angle unit for rx, ry, rz.  Returns None if ``required`` is False and none of
    the columns is present.  ``max_abs`` (SI: m, rad): a larger |value| is an error
    naming the file, the line and the column.
    """
    found = _pose_found(table, prefix, required)
    if found is None:
        return None
    out = np.empty((table.data.shape[0], 6))
    for i, d in enumerate(POSE_DOFS):
        j, unit, name = found[d]
        f = UNIT_FACTORS[unit]
        out[:, i] = table.data[:, j] * f
        if max_abs is not None:
            big = np.flatnonzero(np.abs(out[:, i]) > max_abs)
            if big.size:
                k = int(big[0])
                raise input_error(f"column '{name}': {table.data[k, j]:.6g} is out of range "
                                  f"(|value| <= {max_abs / f:g} {unit})", table.path,
                                  int(table.lines[k]))
    return out


def pose_column_names(table: Table, prefix: str = "") -> tuple[str, ...] | None:
    """The names of the six columns :func:`pose_columns` reads, in DOF order (x … rz);
    None when there are none."""
    found = _pose_found(table, prefix, False)
    return None if found is None else tuple(found[d][2] for d in POSE_DOFS)


def _pose_found(table: Table, prefix: str, required: bool) -> dict | None:
    """{dof: (column index, unit, name)} of the pose columns with ``prefix``."""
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
    return found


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
                known = ", ".join(u for u, k in UNIT_KIND.items() if k in ("length", "angle"))
                raise input_error(f"column '{name}': unknown unit suffix '{name.rsplit('_', 1)[1]}' "
                                  f"(known: {known})", table.path, table.header_line)
            raise input_error(f"unexpected column '{name}'", table.path, table.header_line)


def knot_period(t, key: str = "t", source=None, lines: np.ndarray | None = None) -> float:
    """The period (s) of strictly increasing, uniformly spaced knot times (K,), K >= 2.

    With ``lines`` (the CSV line of each knot) errors name ``source``, the line and the
    column ``key``; otherwise they name ``key``."""
    if np.ndim(t) != 1 or np.size(t) < 2:
        raise input_error(f"expected at least 2 knot times in a 1-D array (a horizon holds at "
                          f"least two knots), got shape {np.shape(t)}", source,
                          key=None if lines is not None else key)
    t = time_axis(t, key, source, lines, what="knot times")
    dt = (t[-1] - t[0]) / (t.size - 1)
    dev = np.abs(t - (t[0] + dt * np.arange(t.size)))
    if np.max(dev) > 1e-9 * max(1.0, abs(t[-1])):
        k = int(np.argmax(dev))
        if lines is not None:
            # name the first step that differs from the usual one (a knot missing or
            # doubled), else the knot farthest from the uniform grid (a slow drift)
            step = np.diff(t)
            usual = float(np.median(step))
            odd = np.flatnonzero(np.abs(step - usual) > 1e-9 * max(1.0, abs(t[-1])))
            if odd.size:
                k = int(odd[0]) + 1
                raise input_error(f"column '{key}': knots must be uniformly spaced: t = "
                                  f"{t[k]:g} s comes {step[k - 1]:.6g} s after the previous "
                                  f"knot, the others {usual:.6g} s apart", source,
                                  int(lines[k]))
            raise input_error(f"column '{key}': knots must be uniformly spaced (period "
                              f"{dt:g} s); t = {t[k]:g} s is {dev[k]:.3g} s off", source,
                              int(lines[k]))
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

#: deepest nesting of arrays and inline tables a TOML file may hold: no key takes more
#: than two levels, and the parser recurses with every level (a few hundred levels
#: exhaust Python's stack before it could say what is wrong)
MAX_TOML_NESTING = 64

#: what the nesting scan stops at: string openers, comments, brackets and braces
_TOML_TOKEN = re.compile(r'"""|' + r"'''" + r"""|["'#\[\]{}]""")
#: the rest of a string after its opener
_TOML_STRING_END = {
    '"': re.compile(r'(?:[^"\\\n]|\\.)*"'),
    "'": re.compile(r"[^'\n]*'"),
    '"""': re.compile(r'(?:[^"\\]|\\.|"(?!""))*"{3,5}', re.S),
    "'''": re.compile(r"(?:[^']|'(?!''))*'{3,5}", re.S),
}


def check_toml_nesting(text: str, source=None) -> None:
    """Refuse TOML text whose arrays and inline tables nest deeper than
    :data:`MAX_TOML_NESTING`, naming the line where they do.

    Brackets inside strings and comments do not count.  Text that is not valid TOML is
    left to the parser (an unterminated string ends the scan)."""
    if text.count("[") + text.count("{") <= MAX_TOML_NESTING:
        return                                  # cannot nest that deep: the usual case
    depth, pos = 0, 0
    while True:
        m = _TOML_TOKEN.search(text, pos)
        if m is None:
            return
        tok, pos = m.group(), m.end()
        if tok in _TOML_STRING_END:
            end = _TOML_STRING_END[tok].match(text, pos)
            if end is None:
                return
            pos = end.end()
        elif tok == "#":
            pos = text.find("\n", pos)
            if pos < 0:
                return
        elif tok in "[{":
            depth += 1
            if depth > MAX_TOML_NESTING:
                raise input_error(f"arrays or inline tables nested more than "
                                  f"{MAX_TOML_NESTING} levels deep; expected a number, a "
                                  f"string, a list of them or a table", source,
                                  text.count("\n", 0, m.start()) + 1)
        else:
            depth = max(0, depth - 1)


def loads_toml(text: str, source=None) -> dict:
    """Parse TOML text; errors name ``source`` (a file name) and the line."""
    check_toml_nesting(text, source)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = re.search(r"\(at line (\d+), column (\d+)\)", msg)
        if m:
            base = msg[: m.start()].strip()
            hint = ""
            if str(source or "").lower().endswith(".csv"):   # a motion log given by mistake
                hint = "; this is a CSV file, expected a problem file (TOML)"
            raise input_error(f"malformed TOML: {base} (column {m.group(2)}){hint}", source,
                              int(m.group(1))) from None
        raise input_error(f"malformed TOML: {msg}", source) from None
    except RecursionError:
        # within MAX_TOML_NESTING, yet parsed from deep inside some other call stack
        raise input_error(f"nested too deeply to parse here; expected at most "
                          f"{MAX_TOML_NESTING} levels of arrays and inline tables",
                          source) from None


def load_toml(path: str | os.PathLike) -> dict:
    """Parse a TOML file (UTF-8, a byte-order mark accepted); errors name the file and line."""
    path = str(path)
    return loads_toml(read_text(path, "a TOML file"), path)


#: a ship's names of the degrees of freedom, and this package's
_SHIP_DOF_NAMES = {"surge": "x", "sway": "y", "heave": "z", "roll": "rx", "pitch": "ry",
                   "yaw": "rz"}


def _ship_name_match(key: str, known: list[str]) -> str | None:
    """``rx_deg`` for ``roll_deg`` when it is a known key (and so on for each DOF)."""
    stem, _, rest = key.partition("_")
    alias = _SHIP_DOF_NAMES.get(stem.lower())
    name = f"{alias}_{rest}" if alias and rest else alias
    return name if name in known else None


def reject_unknown(table: Mapping, known: Iterable[str], source, section: str) -> None:
    """Raise for the first key of ``table`` not in ``known``."""
    known = list(known)
    for k in table:
        if k not in known:
            import difflib
            ship = _ship_name_match(k, known)
            close = [ship] if ship else difflib.get_close_matches(k, known, n=1)
            hint = f"; did you mean '{close[0]}'?" if close else f"; known keys: {', '.join(known)}"
            raise input_error(f"unknown key{hint}", source, key=f"[{section}] {k}" if section else k)


def _number_label(section, key):
    return f"[{section}] {key}" if section else key


def range_text(rng: tuple[float, float] | None, doc: str | None = None) -> str:
    """A key's range as docs/keys.md shows it, e.g. ``[0.0001, 1]``; ``doc`` (a range its
    loader checks) when it has no numeric one; '' when unbounded."""
    if rng is not None:
        return f"[{rng[0]:g}, {rng[1]:g}]"
    return doc or ""


def check_range(value: float, rng: tuple[float, float] | None, source=None,
                label: str = "", unit: str = "") -> None:
    """Raise :class:`StewartInputError` naming ``label`` if ``value`` is outside the
    inclusive range ``rng`` (low, high) in the key's unit; None: unbounded."""
    if rng is None:
        return
    lo, hi = rng
    if not (lo <= value <= hi):
        raise input_error(f"{value:g} is out of range: expected a value in [{lo:g}, {hi:g}]"
                          + (f" {unit}" if unit else ""), source, key=label)


def _check_int_range(v, source, label, rng_doc: str):
    """A TOML integer beyond what a float holds exactly (e.g. 10**400) is refused, with
    the key's range when it has one (float() of it would overflow or lose digits)."""
    if isinstance(v, int) and not isinstance(v, bool) and abs(v) > 2**53:
        rng = rng_doc
        digits = int(abs(v).bit_length() * 0.30103) + 1  # str() of it may be refused too
        raise input_error(f"an integer of about {digits} digits is out of range"
                          + (f": expected a value in {rng}" if rng else ""), source, key=label)


def get_number(table: Mapping, key: str, default, source, section: str,
               positive: bool = False, nonnegative: bool = False, integer: bool = False,
               rng: tuple[float, float] | None = None, rng_doc: str | None = None):
    """Read a finite number from a TOML table with a located error.

    The value must also lie in the key's inclusive range ``rng`` (low, high, in the key's
    unit; the declared keys pass theirs, :meth:`stewart_plan.keys.Key.read`); ``rng_doc``
    names a range the loader checks itself, for the message of a huge integer."""
    if key not in table:
        return default
    v = table[key]
    label = _number_label(section, key)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise input_error(f"expected a number, got {type(v).__name__} {v!r}", source, key=label)
    _check_int_range(v, source, label, range_text(rng, rng_doc))
    v = finite_number(v, label, source, positive=positive, nonnegative=nonnegative,
                      integer=integer)
    check_range(float(v), rng, source, label)
    return v


def get_numbers(table: Mapping, key: str, default, source, section: str, length: int | None = None,
                rng: tuple[float, float] | None = None, rng_doc: str | None = None):
    """Read a list of finite numbers from a TOML table with a located error (each in the
    inclusive range ``rng``, as :func:`get_number`)."""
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
        _check_int_range(x, source, label, range_text(rng, rng_doc))
    arr = np.asarray(v, float)
    if not np.all(np.isfinite(arr)):
        raise input_error("expected finite numbers", source, key=label)
    for x in arr:
        check_range(float(x), rng, source, label)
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
        choices = list(choices)
        ship = _ship_name_match(v, choices)
        hint = f" ('{v}' is '{ship}')" if ship else ""
        raise input_error(f"'{v}' is not one of: {', '.join(choices)}{hint}", source, key=label)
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

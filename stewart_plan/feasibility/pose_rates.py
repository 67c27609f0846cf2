"""Exact pose rates and accelerations in a pose CSV (``plan.csv`` carries them).

A rate or acceleration column is a pose column's DOF with a rate or acceleration unit:
``x_m_s, y_m_s, z_m_s, rx_deg_s, ry_deg_s, rz_deg_s`` (rates) and ``x_m_s2 …
rz_deg_s2`` (accelerations), ``base_`` before them for the lower platform; ``mm_s``,
``rad_s``, ``mm_s2``, ``rad_s2`` are accepted too.  Each group of six is all present or
all absent.  A check given them uses them instead of stencil derivatives of the poses,
whose one-sided windows at the first and last samples err by a fraction of the jerk
(a cubic B-spline's acceleration kinks at its knots).

Given rates must be those of the poses: :func:`check_given_rates` compares them, inside
the record, with the 5-sample derivatives of what they are the rates of (the rates with
the poses, the accelerations with the rates) and refuses a gross disagreement (a unit,
a swapped column, poses edited without their rates) naming the line and the column.
"""
from __future__ import annotations

import numpy as np

from ..errors import input_error
from ..files import POSE_DOFS, POSE_KIND, UNIT_FACTORS, UNIT_KIND, Table, split_unit
from .derivatives import stencil_derivative, stencil_weights, unwrap_angles

#: the unit kind of each (DOF kind, order): 1 rate, 2 acceleration
_KIND = {("length", 1): "speed", ("angle", 1): "angular speed",
         ("length", 2): "accel", ("angle", 2): "angular accel"}
_ORDER = {kind: (dof_kind, order) for (dof_kind, order), kind in _KIND.items()}
#: the units plan.csv writes
_FILE_UNIT = {("length", 1): "m_s", ("angle", 1): "deg_s",
              ("length", 2): "m_s2", ("angle", 2): "deg_s2"}
_WHAT = {1: "rate", 2: "acceleration"}
#: the relative rounding of a file's poses and rates that the comparison allows for
#: (plan.csv writes 12 significant digits; a hand-made file may hold 6)
_DIGITS = 5e-7
#: a given rate or acceleration that differs from the derivative of the data by more
#: than this fraction of the column's peak disagrees grossly (the stencils themselves
#: err by a few % of the peak inside a cubic B-spline's record)
_GROSS = 0.5


def rate_columns(prefix: str = "", order: int = 1) -> tuple[str, ...]:
    """The six column names plan.csv writes for the rates (``order`` 1: m/s, deg/s) or
    accelerations (2: m/s², deg/s²) of the pose with ``prefix``."""
    return tuple(f"{prefix}{d}_{_FILE_UNIT[(POSE_KIND[d], order)]}" for d in POSE_DOFS)


#: plan.csv's rate columns, in the order written: the upper pose's rates and
#: accelerations, then the base's
PLAN_RATE_COLUMNS = (rate_columns("", 1) + rate_columns("", 2)
                     + rate_columns("base_", 1) + rate_columns("base_", 2))


def _parse(name: str):
    """(prefix, order, DOF, unit) of a rate or acceleration column, else None."""
    prefix = "base_" if name.startswith("base_") else ""
    stem, unit = split_unit(name[len(prefix):])
    if stem not in POSE_DOFS or UNIT_KIND.get(unit) not in _ORDER:
        return None
    return prefix, _ORDER[UNIT_KIND[unit]][1], stem, unit


def split_rate_columns(table: Table) -> tuple[Table, dict]:
    """The table without its pose rate and acceleration columns, and what they give:
    ``{(prefix, order): ((N, 6) SI, the six column names)}`` for each complete group
    (prefix ``""`` or ``"base_"``, order 1 rate, 2 acceleration).

    A unit of the wrong kind for its DOF (``x_deg_s``), two columns for one quantity,
    and a group with some of its six columns missing are errors naming the file and
    its header line."""
    from ..kinematics import MAX_POSE_VALUE
    found: dict[tuple[str, int], dict[str, tuple[int, str, str]]] = {}
    keep = []
    for j, name in enumerate(table.columns):
        parsed = _parse(name)
        if parsed is None:
            keep.append(j)
            continue
        prefix, order, dof, unit = parsed
        want = _KIND[(POSE_KIND[dof], order)]
        if UNIT_KIND[unit] != want:
            units = [u for u, k in UNIT_KIND.items() if k == want]
            article = "an" if want[0] in "aeiou" else "a"
            raise input_error(f"column '{name}': unit '{unit}' is not {article} {want} unit "
                              f"for the "
                              f"{_WHAT[order]} of {prefix}{dof} (expected "
                              f"{' or '.join(units)})", table.path, table.header_line)
        group = found.setdefault((prefix, order), {})
        if dof in group:
            raise input_error(f"columns '{group[dof][2]}' and '{name}' both give the "
                              f"{_WHAT[order]} of {prefix}{dof}", table.path,
                              table.header_line)
        group[dof] = (j, unit, name)
    if not found:
        return table, {}
    out = {}
    for (prefix, order), group in found.items():
        missing = [n for d, n in zip(POSE_DOFS, rate_columns(prefix, order))
                   if d not in group]
        if missing:
            raise input_error(f"missing column(s) {', '.join(missing)}: the "
                              f"{_WHAT[order]} columns of the {prefix or 'upper '}pose "
                              f"are all present or all absent", table.path,
                              table.header_line)
        arr = np.empty((table.data.shape[0], 6))
        for i, d in enumerate(POSE_DOFS):
            j, unit, name = group[d]
            f = UNIT_FACTORS[unit]
            arr[:, i] = table.data[:, j] * f
            bad = np.flatnonzero(~(np.abs(arr[:, i]) <= MAX_POSE_VALUE))
            if bad.size:
                k = int(bad[0])
                raise input_error(f"column '{name}': {table.data[k, j]:.6g} is out of range "
                                  f"(|value| <= {MAX_POSE_VALUE / f:g} {unit})", table.path,
                                  int(table.lines[k]))
        out[(prefix, order)] = (arr, tuple(group[d][2] for d in POSE_DOFS))
    rest = Table(table.path, tuple(table.columns[j] for j in keep), table.data[:, keep],
                 table.lines, table.header_line)
    return rest, out


def check_given_rates(t: np.ndarray, pose: np.ndarray, given: dict, prefix: str,
                      source, lines) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The rate and acceleration (N, 6) SI of the pose with ``prefix`` (None where the
    file gives none), checked against the data (module docstring).

    ``t`` (N,) s, ``pose`` (N, 6) SI, ``given`` from :func:`split_rate_columns`,
    ``lines`` (N,) the CSV line of each sample.  With fewer than 5 samples there is no
    stencil to compare with: the given values are used as they are."""
    rate = given.get((prefix, 1))
    acc = given.get((prefix, 2))
    if pose is None:
        if rate is not None or acc is not None:
            names = (rate or acc)[1]
            raise input_error(f"column '{names[0]}': base rates without the base's poses "
                              f"(base_x_m … base_rz_deg)", source)
        return None, None
    if t.size >= 5:
        w = stencil_weights(t)
        h = float(np.min(np.diff(t)))
        q = unwrap_angles(pose)
        if rate is not None:
            _agree(rate, stencil_derivative(q, t, 1, w),
                   3 * _DIGITS * np.maximum(1.0, np.abs(q).max(axis=0)) / h,
                   "rate", "poses", source, lines)
        if acc is not None:
            if rate is not None:
                ref = stencil_derivative(rate[0], t, 1, w)
                floor = 3 * _DIGITS * np.abs(rate[0]).max(axis=0) / h
                of = "rates"
            else:
                ref = stencil_derivative(q, t, 2, w)
                floor = 6 * _DIGITS * np.maximum(1.0, np.abs(q).max(axis=0)) / h ** 2
                of = "poses"
            _agree(acc, ref, floor, "acceleration", of, source, lines)
    return (None if rate is None else rate[0]), (None if acc is None else acc[0])


def _agree(given, ref: np.ndarray, floor: np.ndarray, what: str, of: str, source,
           lines) -> None:
    """Refuse given values (``(arr, names)``) that differ from the stencil derivative
    ``ref`` (N, 6) of the ``of`` by more than :data:`_GROSS` of the column's peak plus
    ``floor`` (6,), at the samples whose stencil is centred (2 .. N-3)."""
    arr, names = given
    inner = slice(2, arr.shape[0] - 2)
    tol = _GROSS * np.abs(arr).max(axis=0) + floor + 1e-12
    bad = np.abs(arr[inner] - ref[inner]) > tol
    if not bad.any():
        return
    k, j = map(int, np.argwhere(bad)[0])
    k += 2
    name = names[j]
    unit = split_unit(name[5:] if name.startswith("base_") else name)[1]
    f = UNIT_FACTORS[unit]
    raise input_error(f"column '{name}': {arr[k, j] / f:.6g} {unit} is not the {what} of "
                      f"the {of} ({ref[k, j] / f:.6g} {unit} from the samples around this "
                      f"line): the poses and their rates disagree", source, int(lines[k]))

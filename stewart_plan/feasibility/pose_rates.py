"""Exact pose rates and accelerations in a pose CSV (``plan.csv`` carries them).

A rate or acceleration column is a pose column's DOF with a rate or acceleration unit:
``x_m_s, y_m_s, z_m_s, rx_deg_s, ry_deg_s, rz_deg_s`` (rates) and ``x_m_s2 …
rz_deg_s2`` (accelerations), ``base_`` before them for the lower platform; ``mm_s``,
``rad_s``, ``mm_s2``, ``rad_s2`` are accepted too.  A pose's twelve rate and
acceleration columns are all present or all absent.  A check given them uses them
instead of stencil derivatives of the poses, whose one-sided windows at the first and
last samples err by a fraction of the jerk (a cubic B-spline's acceleration kinks at
its knots).

Given rates must be those of the poses: :func:`check_given_rates` compares, on every
sample interval, the step of each pose with the cubic Hermite rule
``h (r0 + r1) / 2 + h^2 (a0 - a1) / 12`` and the step of each rate with the trapezoid
``h (a0 + a1) / 2``.  Both are exact on a cubic B-spline's knot intervals (a plan) and
err by O(h^5) and O(h^3) on a smooth motion, where stencil derivatives err by a large
fraction of the acceleration at the kinks of coarse knots.  A gross disagreement (a
unit, a swapped column, poses edited without their rates) is refused naming the line
and the column.
"""
from __future__ import annotations

import numpy as np

from ..errors import input_error
from ..files import (POSE_DOFS, POSE_KIND, UNIT_FACTORS, UNIT_KIND, Table, pose_column_names,
                     split_unit)
from .derivatives import unwrap_angles

#: the unit kind of each (DOF kind, order): 1 rate, 2 acceleration
_KIND = {("length", 1): "speed", ("angle", 1): "angular speed",
         ("length", 2): "accel", ("angle", 2): "angular accel"}
_ORDER = {kind: (dof_kind, order) for (dof_kind, order), kind in _KIND.items()}
#: the units plan.csv writes
_FILE_UNIT = {("length", 1): "m_s", ("angle", 1): "deg_s",
              ("length", 2): "m_s2", ("angle", 2): "deg_s2"}
_WHAT = {1: "rate", 2: "acceleration"}
_POSE = {"": "upper pose", "base_": "base's pose"}
#: the relative rounding of a file's poses and rates that the comparison allows for
#: (plan.csv writes 12 significant digits; a hand-made file may hold 6)
_DIGITS = 5e-7
#: a step that differs from its rule by more than this fraction of the step the
#: column's peak rate (acceleration) makes in the interval disagrees grossly
_GROSS = 0.25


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
    ``{(prefix, order): ((N, 6) SI, the six column names)}`` (prefix ``""`` or
    ``"base_"``, order 1 rate, 2 acceleration; both orders of a prefix or neither).

    A unit of the wrong kind for its DOF (``x_deg_s``), two columns for one quantity,
    a pose with some of its twelve columns missing, and base rates without base poses
    are errors naming the file and its header line."""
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
                              f"for the {_WHAT[order]} of {prefix}{dof} (expected "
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
                              f"{_WHAT[order]} columns of the {_POSE[prefix]} are all "
                              f"present or all absent", table.path, table.header_line)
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
    for prefix, order in list(out):
        if (prefix, 3 - order) not in out:
            raise input_error(f"missing column(s) {', '.join(rate_columns(prefix, 3 - order))}"
                              f": the rate and acceleration columns of the "
                              f"{_POSE[prefix]} are all present or all absent",
                              table.path, table.header_line)
    rest = Table(table.path, tuple(table.columns[j] for j in keep), table.data[:, keep],
                 table.lines, table.header_line)
    if ("base_", 1) in out and pose_column_names(rest, "base_") is None:
        raise input_error(f"column '{out[('base_', 1)][1][0]}': rates of the base without "
                          f"its poses (base_x_m … base_rz_deg)", table.path,
                          table.header_line)
    return rest, out


def check_given_rates(t: np.ndarray, pose: np.ndarray | None, given: dict, prefix: str,
                      source, lines) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The rate and acceleration (N, 6) SI of the pose with ``prefix`` that the file
    gives (None, None when it gives none), checked against its poses (module docstring).

    ``t`` (N,) s, ``pose`` (N, 6) SI (None: the file has no such pose), ``given`` from
    :func:`split_rate_columns`, ``lines`` (N,) the CSV line of each sample."""
    if (prefix, 1) not in given:
        return None, None
    (r, rnames), (a, anames) = given[(prefix, 1)], given[(prefix, 2)]
    if pose is None:
        raise input_error(f"column '{rnames[0]}': rates without their poses", source)
    if t.size >= 2:
        h = np.diff(t)[:, None]
        q = unwrap_angles(pose)
        # the poses' steps against the cubic Hermite rule, then the rates' steps
        # against the trapezoid of the accelerations
        _agree(np.diff(q, axis=0), h * (r[:-1] + r[1:]) / 2 + h ** 2 * (a[:-1] - a[1:]) / 12,
               _GROSS * h * np.abs(r).max(axis=0)
               + 2 * _DIGITS * np.maximum(1.0, np.abs(q).max(axis=0)), rnames, "poses",
               source, lines)
        _agree(np.diff(r, axis=0), h * (a[:-1] + a[1:]) / 2,
               _GROSS * h * np.abs(a).max(axis=0) + 2 * _DIGITS * np.abs(r).max(axis=0),
               anames, "rates", source, lines)
    return r, a


def _agree(step: np.ndarray, rule: np.ndarray, tol: np.ndarray, names, of: str, source,
           lines) -> None:
    """Refuse steps (N-1, 6) of the ``of`` that differ from their ``rule`` by more than
    ``tol``, naming the interval's second line and the column (``names``) of the rates
    (or accelerations) that disagree with them."""
    bad = np.abs(step - rule) > tol + 1e-15
    if not bad.any():
        return
    k, j = map(int, np.argwhere(bad)[0])
    name = names[j]
    unit = split_unit(name[5:] if name.startswith("base_") else name)[1]
    what = "rates" if of == "poses" else "accelerations"
    step_unit = {"m_s": "m", "mm_s": "mm", "deg_s": "deg", "rad_s": "rad",
                 "m_s2": "m/s", "mm_s2": "mm/s", "deg_s2": "deg/s", "rad_s2": "rad/s"}[unit]
    g = UNIT_FACTORS[unit]
    raise input_error(f"column '{name}': the {what} here and on the previous line make a "
                      f"step of {rule[k, j] / g:.6g} {step_unit} where the {of} step by "
                      f"{step[k, j] / g:.6g} {step_unit}: the poses and their rates "
                      f"disagree", source, int(lines[k + 1]))

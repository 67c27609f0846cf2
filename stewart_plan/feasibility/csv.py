"""Motion CSV input: which kind a table holds (poses or leg setpoints), its readers,
and :func:`check_csv`."""
from __future__ import annotations

import dataclasses
import re

import numpy as np

from ..errors import input_error
from ..files import (POSE_DOFS, UNIT_FACTORS, UNIT_KIND, Table, check_unknown_columns,
                     pose_column_names, pose_columns, read_numeric_csv,
                     time_column)
from ..geometry import Platform
from ..tool_point import TOOL_COLUMNS
from .checks import DEFAULT_TOLERANCE
from .pose_rates import check_given_rates, split_rate_columns
from .poses import check_poses, pose_derivatives
from .setpoints import check_setpoints
from .report import FeasibilityReport

_SETPOINT_RE = re.compile(r"^([Dva])(\d+)_(.+)$")
#: the leg forces and powers of a plan.csv: derived from its poses, so not read
_LOADS_RE = re.compile(r"^[FP][1-6]_(N|W)$")
_SETPOINT_KIND = {"D": ("length", "stroke", "mm"), "v": ("speed", "speed", "mm_s"),
                  "a": ("accel", "acceleration", "mm_s2")}


def csv_kind(table: Table) -> str:
    """``"poses"`` if the table has pose columns, else ``"setpoints"`` if it has leg columns.

    A table with both (e.g. ``plan.csv``: poses then ``D1_mm…``) is checked as poses,
    the leg columns being derived data.
    A table of leg setpoints may carry the base's motion as ``base_x_m …`` columns.
    """
    upper = base = legs = False
    for name in table.columns:
        if name == "t_s":
            continue
        if name.startswith("base_"):
            base = True
        elif name.split("_")[0] in POSE_DOFS:
            upper = True
        elif _SETPOINT_RE.match(name):
            legs = True
    if upper or (base and not legs):
        return "poses"
    if legs:
        return "setpoints"
    raise input_error("no pose columns (t_s, x_m, y_m, z_m, rx_deg, ry_deg, rz_deg, optional "
                      "base_x_m …) and no leg setpoint columns (t_s, D1_mm … D6_mm, optional "
                      "v1_mm_s …, a1_mm_s2 …) found", table.path)


def _derived(name: str) -> bool:
    return bool(_SETPOINT_RE.match(name) or _LOADS_RE.match(name)) or name in TOOL_COLUMNS


def _split_leg_columns(table: Table) -> tuple[Table, tuple[str, ...]]:
    """The table without its leg-setpoint, force, power and tool-point columns, and
    their names."""
    keep = [j for j, c in enumerate(table.columns) if not _derived(c)]
    dropped = tuple(c for c in table.columns if _derived(c))
    if not dropped:
        return table, ()
    return Table(table.path, tuple(table.columns[j] for j in keep), table.data[:, keep],
                 table.lines, table.header_line), dropped


def _poses_from_table(table: Table):
    """(t, upper, lower or None, dropped leg columns, the pose columns' names, the given
    rates ``{"upper_rate": (N, 6) or None, "upper_acc", "lower_rate", "lower_acc"}``)."""
    from ..kinematics import MAX_POSE_VALUE
    t = time_column(table)
    poses, dropped = _split_leg_columns(table)
    poses, given = split_rate_columns(poses)
    check_unknown_columns(poses, ("", "base_"))
    upper = pose_columns(poses, "", max_abs=MAX_POSE_VALUE)
    lower = pose_columns(poses, "base_", required=False, max_abs=MAX_POSE_VALUE)
    names = pose_column_names(poses, "") + (pose_column_names(poses, "base_") or ())
    rates = {}
    for side, prefix, q in (("upper", "", upper), ("lower", "base_", lower)):
        rates[side + "_rate"], rates[side + "_acc"] = check_given_rates(
            t, q, given, prefix, table.path, table.lines)
    return t, upper, lower, dropped, names, rates


def _base_columns(table: Table) -> tuple[Table, Table | None]:
    """A setpoint table split into its leg columns and its ``base_`` columns (with
    ``t_s``; None when it has none)."""
    base = [j for j, c in enumerate(table.columns) if c.startswith("base_")]
    if not base:
        return table, None
    legs = [j for j in range(len(table.columns)) if j not in base]
    tj = [j for j, c in enumerate(table.columns) if c == "t_s"]

    def sub(cols):
        return Table(table.path, tuple(table.columns[j] for j in cols), table.data[:, cols],
                     table.lines, table.header_line)
    return sub(legs), sub(tj + base)


def _setpoints_from_table(table: Table):
    t = time_column(table)
    hline = table.header_line
    found: dict[str, dict[int, np.ndarray]] = {"D": {}, "v": {}, "a": {}}
    names: dict[tuple[str, int], str] = {}
    for j, name in enumerate(table.columns):
        if name == "t_s":
            continue
        m = _SETPOINT_RE.match(name)
        if not m:
            raise input_error(f"column '{name}' is not a setpoint column (expected D1_mm … D6_mm, "
                              "v1_mm_s … v6_mm_s, a1_mm_s2 … a6_mm_s2)", table.path, hline)
        what, leg, unit = m.group(1), int(m.group(2)), m.group(3)
        kind, label, example = _SETPOINT_KIND[what]
        if not 1 <= leg <= 6:
            raise input_error(f"column '{name}': leg {leg} does not exist (legs are 1..6)",
                              table.path, hline)
        if unit not in UNIT_FACTORS or UNIT_KIND.get(unit) != kind:
            known = [u for u, k in UNIT_KIND.items() if k == kind]
            what_is = (f"unit '{unit}' is not a {kind} unit" if unit in UNIT_KIND
                       else f"unknown unit suffix '{unit}'")
            raise input_error(f"column '{name}': {what_is} for a {label} "
                              f"(known: {', '.join(known)}; e.g. '{what}{leg}_{example}')",
                              table.path, hline)
        if leg in found[what]:
            raise input_error(f"columns '{names[(what, leg)]}' and '{name}' both give "
                              f"the {label} of leg {leg}", table.path, hline)
        found[what][leg] = table.data[:, j] * UNIT_FACTORS[unit]
        names[(what, leg)] = name
    out = {}
    for what in ("D", "v", "a"):
        got = found[what]
        _, label, example = _SETPOINT_KIND[what]
        if what != "D" and not got:
            out[what] = None
            continue
        missing = [f"{what}{i}_{example}" for i in range(1, 7) if i not in got]
        if missing:
            extra = "" if what == "D" else f" ({label} columns are all present or all absent)"
            raise input_error(f"missing column(s) {', '.join(missing)}{extra}", table.path, hline)
        out[what] = np.stack([got[i] for i in range(1, 7)], axis=1)
    return t, out["D"], out["v"], out["a"]


def load_motion_csv(path):
    """Read a pose CSV: ``t_s``, upper pose, optional ``base_`` lower pose.

    Columns ``x_m,y_m,z_m,rx_deg,ry_deg,rz_deg`` (suffixes ``_mm``, ``_rad`` accepted);
    leg columns (``D1_mm`` …, as in ``plan.csv``) are ignored, rate columns (``x_m_s``
    …, :mod:`.pose_rates`) checked against the poses and not returned.  Returns
    ``(t (N,), upper (N, 6), lower (N, 6) or None)`` in SI.
    """
    table = read_numeric_csv(path)
    t, upper, lower, *_ = _poses_from_table(table)
    return t, upper, lower


def load_setpoints_csv(path):
    """Read ``setpoints.csv`` (docs/design.md §6): ``t_s, D1_mm … D6_mm[, v1_mm_s …][, a1_mm_s2 …]``.

    Returns ``(t (N,) s, stroke (N, 6) m, velocity (N, 6) m/s or None,
    acceleration (N, 6) m/s^2 or None)``.  ``_m``, ``_m_s``, ``_m_s2`` are accepted too.
    """
    return _setpoints_from_table(read_numeric_csv(path))


def check_csv(path, platform: Platform, kin=None, *,
              tolerance: float = DEFAULT_TOLERANCE, dynamics=None,
              base=None) -> FeasibilityReport:
    """Read a motion CSV (poses or setpoints, detected by its columns) and check it.

    ``kin`` (a :class:`Kinematics` of ``platform``) is built when needed and not given;
    ``dynamics`` (a :class:`~stewart_plan.dynamics.Dynamics` of ``platform``, with its
    payload) computes the forces (None: the platform's legs without payload, when it
    sets a force or power limit).  Leg setpoints are checked in full (joint angles,
    singularity guard, forces) when the base's motion comes with them: as ``base_x_m
    …`` columns of the same file, or as ``base``, a pose CSV (``t_s, x_m … rz_deg``) or
    the ``plan.csv`` the setpoints came from (:func:`base_at`), at the setpoints within
    its span.  A pose CSV with the strokes ``D1_mm … D6_mm`` (a ``plan.csv``, as the
    motion or as ``base``) must have its poses' strokes on ``platform``.
    """
    table = read_numeric_csv(path)
    kind = csv_kind(table)
    if kind == "setpoints":
        legs, cols = _base_columns(table)
        if cols is not None and base is not None:
            raise input_error("the setpoints carry base_ columns and a base file is given "
                              "too; give one", path, table.header_line)
        t, D, v, a = _setpoints_from_table(legs)
        lower = None
        if cols is not None:
            cols, given = split_rate_columns(cols)
            check_unknown_columns(cols, ("base_",))
            from ..kinematics import MAX_POSE_VALUE
            qB = pose_columns(cols, "base_", max_abs=MAX_POSE_VALUE)
            rB, aB = check_given_rates(t, qB, given, "base_", path, table.lines)
            if rB is None:
                rB, aB = pose_derivatives(t, qB, source=path, lines=table.lines,
                                          columns=pose_column_names(cols, "base_"))
            lower = (qB, rB, aB)
        index = None
        if base is not None:
            if kin is None or kin.platform != platform:
                from ..kinematics import Kinematics
                kin = Kinematics(platform)
            index, lower = _base_within_span(base, t, kin, D)
        if lower is None:
            return check_setpoints(platform, t, D, v, a, source=path, tolerance=tolerance)
        return check_setpoints(platform, t, D, v, a, source=path, tolerance=tolerance,
                               lower=lower[0], lower_rate=lower[1], lower_acc=lower[2],
                               pose_index=index,
                               kin=kin if kin is not None and kin.platform == platform
                               else None, dynamics=dynamics)
    if base is not None:
        raise input_error("a base file is for leg setpoints; a pose CSV carries the base's "
                          "motion as base_x_m … columns", path, table.header_line)
    t, upper, lower, dropped, names, rates = _poses_from_table(table)
    if kin is None or kin.platform != platform:
        from ..kinematics import Kinematics
        kin = Kinematics(platform)
    _strokes_match(table, kin, upper, lower)
    rep = check_poses(kin, t, upper, lower, source=path, tolerance=tolerance,
                      lines=table.lines, columns=names, dynamics=dynamics, **rates)
    return dataclasses.replace(rep, ignored_columns=dropped) if dropped else rep


def _file_strokes(table: Table):
    """The strokes (N, 6) m of a table's ``D1_mm … D6_mm`` (or ``_m``) columns, or None
    without all six."""
    cols = {}
    for name in table.columns:
        m = _SETPOINT_RE.match(name)
        if m and m.group(1) == "D" and m.group(3) in UNIT_FACTORS \
                and UNIT_KIND.get(m.group(3)) == "length":
            cols[int(m.group(2))] = table.column(name) * UNIT_FACTORS[m.group(3)]
    if sorted(cols) != [1, 2, 3, 4, 5, 6]:
        return None
    return np.column_stack([cols[i] for i in range(1, 7)])


def _setpoints_follow_plan(table: Table, t: np.ndarray, stroke: np.ndarray) -> None:
    """Setpoints checked on a ``plan.csv``'s base motion must be that plan's: ruckig's
    profile passes through every knot (to 0.1 mm when it is on time), so a setpoint
    stroke more than 1 mm from the plan's at a knot within the setpoints' span (another
    plan's setpoints, or times shifted) is :class:`StewartInputError` naming the line."""
    D = _file_strokes(table)
    if D is None or t.size < 2:
        return
    tb = time_column(table)
    k = np.flatnonzero((tb >= t[0]) & (tb <= t[-1]))
    if k.size == 0:
        return
    at = np.column_stack([np.interp(tb[k], t, stroke[:, j]) for j in range(6)])
    diff = np.abs(at - D[k])
    diff[~np.isfinite(diff)] = np.inf
    r, i = np.unravel_index(np.argmax(diff), diff.shape)
    if diff[r, i] > 1e-3:
        raise input_error(
            f"the setpoints are not this plan's: leg {i + 1} at t = {tb[k[r]]:g} s is "
            f"{at[r, i] * 1e3:.3f} mm in the setpoints, {D[k[r], i] * 1e3:.3f} mm in the plan",
            table.path, int(table.lines[k[r]]))


def _strokes_match(table: Table, kin, upper: np.ndarray, lower) -> None:
    """A pose CSV with the strokes ``D1_mm … D6_mm`` (a ``plan.csv``) checked against
    another platform than its own would be judged on strokes it never had:
    :func:`check_file_strokes` of its poses' strokes on ``kin``'s platform."""
    if _file_strokes(table) is not None:
        check_file_strokes(table, kin.legs(upper, lower).stroke, kin.platform.name)


def check_file_strokes(table: Table, stroke: np.ndarray, platform_name: str) -> None:
    """The strokes ``stroke`` (N, 6) m of a plan file's poses on the platform named
    ``platform_name`` must be the file's ``D1_mm … D6_mm`` (to 0.01 mm): else the plan
    was planned for another platform, and :class:`StewartInputError` names the leg, the
    line and both strokes (``check`` and ``smooth`` alike).  A table without all six
    stroke columns is bad input too."""
    D = _file_strokes(table)
    if D is None:
        raise input_error("missing column(s) D1_mm..D6_mm; a plan.csv holds them after "
                          "the poses", table.path, table.header_line)
    diff = np.abs(stroke - D)
    diff[~np.isfinite(diff)] = np.inf
    k, i = np.unravel_index(np.argmax(diff), diff.shape)
    if diff[k, i] > 1e-5:
        raise input_error(
            f"planned for another platform: leg {i + 1} is {stroke[k, i] * 1e3:.3f} mm from "
            f"the poses on platform '{platform_name}', {D[k, i] * 1e3:.3f} mm in the file; "
            "check it against the platform it was planned for (--platform PROBLEM.toml)",
            table.path, int(table.lines[k]))


def _base_within_span(path, t: np.ndarray, kin, stroke=None):
    """The base's motion of ``path`` (:func:`base_at`) at the setpoints' times ``t`` (N,)
    within the file's span: (their indices (M,), or None when every time is within it;
    poses, rates and accelerations (M, 6) SI).  A run's setpoints home before and park
    after the plan's horizon, where its ``plan.csv`` gives no base motion; those
    samples keep their leg checks only.  No time within the span is bad input, and so
    is a ``plan.csv`` whose strokes are not its poses' on ``kin``'s platform (the
    setpoints' forward kinematics would run on another platform than the plan's), or
    not the setpoints' ``stroke`` (N, 6) m at its knots (:func:`_setpoints_follow_plan`)."""
    table = read_numeric_csv(path)
    tb = time_column(table)
    if any(c.startswith("base_") for c in table.columns) and any(
            _SETPOINT_RE.match(c) for c in table.columns):
        poses, _ = _split_leg_columns(table)
        if pose_column_names(split_rate_columns(poses)[0], "") is not None:
            _, upper, lower, *_ = _poses_from_table(table)
            _strokes_match(table, kin, upper, lower)
            if stroke is not None:
                _setpoints_follow_plan(table, t, stroke)
    span = 1e-9 * max(1.0, tb[-1] - tb[0])
    inside = (t >= tb[0] - span) & (t <= tb[-1] + span)
    if not inside.any():
        raise input_error(f"the base's motion covers {tb[0]:g}..{tb[-1]:g} s, the "
                          f"setpoints {t[0]:g}..{t[-1]:g} s: no setpoint within it", path)
    if inside.all():
        return None, _base_at_table(table, t)
    idx = np.flatnonzero(inside)
    return idx, _base_at_table(table, t[idx])


def base_at(path, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The base's motion of a pose CSV at the times ``t`` (N,): poses, rates and
    accelerations (N, 6), SI.  The file is the base's pose (``t_s, x_m … rz_deg``, as in
    ``[base] kind = "csv"``), or a ``plan.csv``, whose ``base_x_m …`` columns and, when
    it gives them, the base's exact rates and accelerations are taken (between its
    knots the quintic Hermite through them, as ``smooth`` checks its setpoints).  A
    pose file: on its own times, 5-sample stencil derivatives (as a pose check takes);
    elsewhere the cubic spline through the samples (angles unwrapped) and its
    derivatives.  ``t`` must lie within the file's span."""
    return _base_at_table(read_numeric_csv(path), t)


def _base_at_table(table: Table, t: np.ndarray):
    """:func:`base_at` of the file's table."""
    from ..kinematics import MAX_POSE_VALUE
    path = table.path
    tb = time_column(table)
    span = 1e-9 * max(1.0, tb[-1] - tb[0])
    if t[0] < tb[0] - span or t[-1] > tb[-1] + span:
        raise input_error(f"the base's motion covers {tb[0]:g}..{tb[-1]:g} s, the "
                          f"setpoints {t[0]:g}..{t[-1]:g} s", path)
    if any(c.startswith("base_") for c in table.columns):
        return _plan_base_at(table, tb, t)
    check_unknown_columns(table, ("",))
    qB = pose_columns(table, "", max_abs=MAX_POSE_VALUE)
    if tb.size == t.size and np.allclose(tb, t, rtol=0, atol=1e-9):
        rB, aB = pose_derivatives(tb, qB, source=path, lines=table.lines,
                                  columns=pose_column_names(table, ""))
        return qB, rB, aB
    if tb.size < 4:
        raise input_error(f"expected at least 4 samples of the base's motion to "
                          f"interpolate, got {tb.size}", path)
    from scipy.interpolate import CubicSpline
    from .derivatives import unwrap_angles
    sp = CubicSpline(tb, unwrap_angles(qB), axis=0)
    tt = np.clip(t, tb[0], tb[-1])
    return sp(tt), sp(tt, 1), sp(tt, 2)


def _plan_base_at(table: Table, tb: np.ndarray, t: np.ndarray):
    """:func:`base_at` of a table with ``base_`` columns (a ``plan.csv``)."""
    from ..kinematics import MAX_POSE_VALUE
    from ..motion import Trajectory
    poses, _ = _split_leg_columns(table)
    poses, given = split_rate_columns(poses)
    check_unknown_columns(poses, ("", "base_"))
    qB = pose_columns(poses, "base_", max_abs=MAX_POSE_VALUE)
    rB, aB = check_given_rates(tb, qB, given, "base_", table.path, table.lines)
    if rB is None:
        rB, aB = pose_derivatives(tb, qB, source=table.path, lines=table.lines,
                                  columns=pose_column_names(poses, "base_"))
    m = Trajectory(tb, qB, rB, aB).sample(np.clip(t, tb[0], tb[-1]))
    return m.pose, m.rate, m.acc

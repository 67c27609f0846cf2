"""The ``smooth`` job: a plan file (``plan.csv``) read back, checked against its platform,
smoothed into setpoints at the controller rate, checked and exported.

The setpoints are checked as ``run`` checks its own
(:func:`~stewart_plan.feasibility.check_setpoints_on_base`): over the plan's horizon the
joint angles, the singularity guard and the forces at every controller tick, through the
forward kinematics of the strokes on the plan's base motion.  Between the knots that
motion is the quintic Hermite through each knot's base pose and the rate and
acceleration the plan file gives it (:meth:`~stewart_plan.motion.Trajectory.sample`)."""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from . import feasibility
from .errors import input_error
from .export import SETPOINT_OUTPUTS
from .files import ensure_output_dir, remove_stale, write_json_atomic
from .kinematics import Kinematics
from .motion import Trajectory
from .results import RunFiles, SmoothResult

__all__ = ["load_plan_csv", "smooth_plan_file"]


def load_plan_csv(path, kin: Kinematics):
    """Read ``plan.csv`` and check it belongs to ``kin.platform``.

    Returns ``(t, upper, lower, legs)``: (K,) times, (K, 6) poses (SI) and the leg
    states at the knots, from the plan's exact pose rates and accelerations (its
    ``x_m_s …`` columns, checked against the poses) or, in a file without them,
    5-sample stencils of the poses.  A plan whose strokes do not match the inverse
    kinematics of its poses was planned for another platform:
    :class:`StewartInputError` names the leg, line and difference.
    """
    knots = _read_plan(path, kin)
    return knots.t, knots.upper, knots.lower, knots.legs


class _PlanKnots(NamedTuple):
    """A plan file's knots: times (K,), poses (K, 6) SI, their rates and accelerations
    (``rates``: ``upper_rate``, ``upper_acc``, ``lower_rate``, ``lower_acc``, (K, 6) SI;
    ``given``: those the file gives, the others None) and the leg states of the inverse
    kinematics."""
    t: np.ndarray
    upper: np.ndarray
    lower: np.ndarray
    rates: dict
    given: dict
    legs: object


def _read_plan(path, kin: Kinematics) -> _PlanKnots:
    """:func:`load_plan_csv`, with the rates the leg states came from."""
    from .feasibility.csv import check_file_strokes
    from .feasibility.pose_rates import check_given_rates, split_rate_columns
    from .files import (knot_period, pose_column_names, pose_columns, read_numeric_csv,
                        time_column)
    from .kinematics import MAX_POSE_VALUE
    table = read_numeric_csv(path)
    t = time_column(table)
    knot_period(t, "t_s", path, table.lines)  # knots uniformly spaced, or name the line
    table, given = split_rate_columns(table)
    upper = pose_columns(table, "", max_abs=MAX_POSE_VALUE)
    lower = pose_columns(table, "base_", max_abs=MAX_POSE_VALUE)
    cols = [f"D{i}_mm" for i in range(1, 7)]
    missing = [c for c in cols if not table.has(c)]
    if missing:
        raise input_error(f"missing column(s) {', '.join(missing)}; a plan.csv holds "
                          f"D1_mm..D6_mm after the poses", path, table.header_line)
    rates, exact = {}, {}
    for side, prefix, q in (("upper", "", upper), ("lower", "base_", lower)):
        r, a = check_given_rates(t, q, given, prefix, path, table.lines)
        exact[side + "_rate"], exact[side + "_acc"] = r, a
        if r is None:
            r, a = feasibility.pose_derivatives(t, q, source=path, lines=table.lines,
                                                columns=pose_column_names(table, prefix))
        rates[side + "_rate"], rates[side + "_acc"] = r, a
    legs = kin.inverse(upper, lower, rates["upper_rate"], rates["lower_rate"],
                       rates["upper_acc"], rates["lower_acc"])
    check_file_strokes(table, legs.stroke, kin.platform.name)
    return _PlanKnots(t, upper, lower, rates, exact, legs)


def smooth_plan_file(plan_path, platform, outdir, *, rate_hz: float = 1000.0,
                     export_rate_hz: float | None = None, units: str = "mm",
                     formats=("csv", "json", "npz", "h"), homing: bool = True,
                     parking: bool = True, allow_violations: bool = False,
                     dynamics=None, keys: tuple[str, str] = ("rate_hz", "export_rate_hz")
                     ) -> SmoothResult:
    """plan.csv -> ruckig setpoints -> check -> export (refused when a limit breaks).

    The setpoints are checked against every limit as ``run`` checks its own (module
    docstring); ``dynamics`` the :class:`~stewart_plan.dynamics.Dynamics` of the forces
    (None: ``platform`` without payload when it sets a force or power limit).
    A plan whose knots break a speed or acceleration limit (ruckig cannot reach them)
    gives no setpoints: ``report.json`` then holds the check of the plan and the knot
    that cannot be reached (``smoothing``), and the export is refused.  ``keys`` name
    ``rate_hz`` and ``export_rate_hz`` in errors (the command line's options).  Returns
    the :class:`~stewart_plan.results.SmoothResult`."""
    from .export import ExportRefused, write_setpoints
    from .smoothing import KnotStates, UnreachableTarget, smooth
    from .smoothing.setpoints import check_rate
    from .smoothing.smoother import samples_per_knot
    rate_key, export_key = keys
    rate_hz = check_rate(rate_hz, rate_key)
    kin = Kinematics(platform)
    plan = _read_plan(plan_path, kin)
    t, upper, lower = plan.t, plan.upper, plan.lower
    from .bounds import check_run_size  # a typo in the rate must not fill the memory
    check_run_size(float(t[-1] - t[0]), None, rate_hz, plan_path, key=rate_key)
    knots = KnotStates.from_leg_states(t, plan.legs)
    samples_per_knot(knots.dt, rate_hz, key=rate_key)
    try:
        sp = smooth(platform, knots, rate_hz=rate_hz, homing=homing, parking=parking)
    except UnreachableTarget as exc:
        return _unreachable_plan(exc, kin, plan, plan_path, rate_hz, outdir)
    rB, aB = plan.rates["lower_rate"], plan.rates["lower_acc"]   # as the knots have them
    _, _, chk = feasibility.check_setpoints_on_base(
        kin, sp.t, sp.stroke, sp.velocity, sp.acceleration, t, upper,
        Trajectory(t, lower, rB, aB).sample, dynamics=dynamics)
    report = chk.to_dict({"source_plan": str(plan_path), "rate_hz": rate_hz,
                          "summary": sp.summary.to_report()})
    if export_rate_hz is not None:
        # a rate that does not divide fails before any folder
        sp.decimated(export_rate_hz, key=export_key)
    out = ensure_output_dir(outdir)
    written = {}
    exported = True
    try:
        written = write_setpoints(
            sp, out, platform=platform, formats=formats, rate_hz=export_rate_hz, units=units,
            metadata={"checks": {"setpoints_feasible": bool(chk.feasible),
                                 "violations": [v.to_dict() for v in chk.violations]},
                      "source_plan": str(plan_path)},
            report=chk, allow_violations=allow_violations)
    except ExportRefused as exc:
        exported = False
        report["export"] = {"written": False, "reason": str(exc)}
        remove_stale(out, SETPOINT_OUTPUTS)
    write_json_atomic(out / "report.json", report)
    return SmoothResult(check=chk, setpoints=sp, exported=exported,
                        files=RunFiles.written({"report.json": out / "report.json"}, written))


def _unreachable_plan(exc, kin, plan: _PlanKnots, plan_path, rate_hz, outdir
                      ) -> SmoothResult:
    """``smooth_plan_file``'s result for a plan ruckig cannot follow: the plan's own check
    (``check``) and ``report.json`` with the unreachable knot; no setpoints."""
    chk = feasibility.check_poses(kin, plan.t, plan.upper, plan.lower,
                                  source=str(plan_path), **plan.given)
    where = f"{plan_path}: knot {exc.knot} (t = {exc.t_s:g} s), leg {exc.leg}"
    report = chk.to_dict({"source_plan": str(plan_path), "rate_hz": rate_hz,
                          "smoothing": {"done": False, **exc.to_dict()},
                          "export": {"written": False,
                                     "reason": f"no setpoints: {where}: {exc.detail}"}})
    report["feasible"] = False     # the plan breaks a limit at that knot, seen or not
    out = ensure_output_dir(outdir)
    write_json_atomic(out / "report.json", report)
    return SmoothResult(check=chk, setpoints=None, exported=False,
                        files=RunFiles.written({"report.json": out / "report.json"}),
                        unreachable=f"{where}: {exc.detail}")

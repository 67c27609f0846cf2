"""The three jobs end to end: plan -> smooth -> check -> export -> figures.

``plan_problem`` plans a :class:`~stewart_plan.problem.Problem` and checks the plan;
``run_problem`` also smooths the legs with ruckig, gates the setpoints (limits, and the
upper pose they really produce by forward kinematics at the controller rate), exports
them and draws the figures.  Everything is computed before anything is written, and
every file is written atomically.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from . import feasibility
from .export import SETPOINT_OUTPUTS
from .feasibility.pose_rates import PLAN_RATE_COLUMNS
from .files import (POSE_COLUMNS, ensure_output_dir, remove_stale, write_csv_atomic,
                    write_json_atomic)
from .geometry import DEG
from .kinematics import Kinematics
from .motion.waves import base_notes
from .planner import Baseline, Plan, SolverStats, baseline, plan_motion, residual_stats
from .planner.reference import SI_TO_FILE, ResidualStats
from .results import RunFiles, StepTimes, Tracking, Transition
from .problem import Problem
from .spec import within_spec
from .tool_point import TOOL_COLUMNS, tool_residual

if TYPE_CHECKING:       # smoothing (ruckig) is imported when a run smooths
    from .smoothing import Setpoints

_POSE_FILE = np.array([1.0, 1.0, 1.0, 1 / DEG, 1 / DEG, 1 / DEG])  # SI -> x_m .. rz_deg
#: the files each job writes (removed when a later run of the job fails or refuses, so
#: that old results never look like new ones)
PLAN_OUTPUTS = ("plan.csv", "report.json")
#: file-name patterns of everything ``run`` writes (a folder without a manifest.json)
RUN_OUTPUTS = PLAN_OUTPUTS + SETPOINT_OUTPUTS + ("base.png", "residual.png", "snapshot.png",
                                                 "plan_*.png", "setpoints_*.png")


@dataclass(frozen=True)
class PlanResult:
    """A plan with its check, its residual and the clipping baseline.

    ``residual`` the plan's against the reference (after the transition from a start at
    home, which ``transition`` reports); ``baseline``/``baseline_check`` the exact
    inversion with the legs clipped to the stroke and its check (None when not made);
    ``timings`` of the plan and its check.
    """

    problem: Problem
    plan: Plan
    check: feasibility.FeasibilityReport
    baseline: Baseline | None
    baseline_check: feasibility.FeasibilityReport | None
    residual: ResidualStats
    timings: StepTimes
    transition: Transition | None = None

    @property
    def compensated(self) -> bool:
        """The reference (or the tolerance spec) is met everywhere."""
        return not self.residual.partial

    @property
    def converged(self) -> bool:
        """False when the solvers did not converge (the plan is then their best
        limit-keeping iterate, or the platform riding the base at home)."""
        return bool(self.plan.solver.success)

    @property
    def exit_code(self) -> int:
        """0: reference met everywhere (after a transition from home), every limit kept,
        the solver converged; 1 otherwise."""
        return 0 if (self.compensated and self.check.feasible and self.converged) else 1

    def _counted(self) -> tuple[np.ndarray, np.ndarray]:
        """(t, residual) of the knots the residual covers: after a move from home that
        is reported apart, what follows it (so ``within_spec_pct`` agrees with
        ``compensated``)."""
        t, r = self.plan.t, self.plan.residual
        tr = self.transition
        if tr is not None and not tr.counted_as_partial:
            after = t > tr.t_end_s
            t, r = t[after], r[after]
        return t, r

    def report(self) -> dict:
        """``report.json`` (docs/design.md §6) of the plan."""
        extra = {
            "residual": self.residual.to_report(),
            "transition": None if self.transition is None else self.transition.to_report(),
            "within_spec_pct": within_spec(*self._counted(), self.problem.spec).to_report(),
            "solver": _solver_dict(self.plan.solver),
            "compensated": self.compensated,
            "partial": self.residual.partial_intervals(),
            "problem": {"name": self.problem.name, "source": self.problem.source,
                        "description": self.problem.description,
                        "duration_s": self.problem.duration, "dt_s": self.problem.planner.dt,
                        "reference": self.problem.reference_kind,
                        "washout": list(self.problem.washout)},
        }
        if self.plan.tool_point is not None:
            extra["tool_point_m"] = [float(v) for v in self.plan.tool_point]
        notes = base_notes(self.problem.base)
        if notes:
            extra["problem"]["base_notes"] = notes
        if self.baseline is not None:
            extra["baseline"] = {
                "method": "exact inversion, legs clipped to the stroke, forward kinematics",
                "residual": residual_stats(self.baseline.t, self.baseline.residual,
                                           spec=self.problem.spec).to_report(),
                "within_spec_pct": within_spec(self.baseline.t, self.baseline.residual,
                                               self.problem.spec).to_report(),
                "feasible": bool(self.baseline_check.feasible),
                "violations": [v.to_dict() for v in self.baseline_check.violations],
                "clipped_samples": int(self.baseline.clipped.any(axis=1).sum()),
            }
        return self.check.to_dict(extra)


def _solver_dict(stats: SolverStats) -> dict:
    """The report's ``solver`` keys, in this order, of those the solve set."""
    s = stats.to_dict()
    keep = ("status", "success", "feasible", "initial", "fallback", "sqp_fallback",
            "control_every_fallback", "iterations", "qp_iterations", "solve_time_s",
            "setup_time_s", "wall_time_s", "rows", "variables", "rounds", "windows",
            "windows_solved", "windows_not_converged", "coarse")
    return {k: s[k] for k in keep if k in s}


def transition_end(t: np.ndarray, residual: np.ndarray, tol_m: float = 1e-6,
                   tol_rad: float = 1e-5) -> float | None:
    """End time (s) of the transition from a start off the reference: the last time of
    the interval, beginning at the first knot, in which some DOF misses the reference;
    None when the plan starts on it."""
    tol = np.array([tol_m] * 3 + [tol_rad] * 3)
    off = np.any(np.abs(residual) > tol, axis=1)
    if not off[0]:
        return None
    k = int(np.argmin(off)) if not off.all() else off.size
    return float(t[k - 1])


def _residuals(plan: Plan, spec) -> tuple[ResidualStats, Transition | None]:
    """(residual stats, transition) for the report.  After a start from home the
    transition to the reference is reported on its own and the residual (and so
    'compensated') covers what follows it; after an optimized start it stays in."""
    used = plan.solver.initial.used if plan.solver.initial is not None else None
    t_end = transition_end(plan.t, plan.residual) if used in ("home", "optimized") else None
    if t_end is None:
        return residual_stats(plan.t, plan.residual, spec=spec), None
    inside = plan.t <= t_end
    # a move from home that never reaches the reference leaves nothing after it: then the
    # residual is the whole horizon's, transition included
    trans = Transition(start=used, t_start_s=float(plan.t[0]), t_end_s=t_end,
                       counted_as_partial=used != "home" or bool(inside.all()),
                       residual=residual_stats(plan.t[inside], plan.residual[inside]))
    if used != "home" or inside.all():
        return residual_stats(plan.t, plan.residual, spec=spec), trans
    return residual_stats(plan.t[~inside], plan.residual[~inside], spec=spec), trans


def plan_problem(problem: Problem, kin: Kinematics | None = None,
                 with_baseline: bool = True, progress: bool = False) -> PlanResult:
    """Plan ``problem`` and check the plan (exact rates at the knots)."""
    kin = kin or Kinematics(problem.platform)
    t0 = time.perf_counter()
    base = problem.base_trajectory()
    ref = problem.reference(base)
    opts = problem.planner
    if progress and opts.horizon:
        from dataclasses import replace
        opts = replace(opts, progress=True)
    plan = plan_motion(kin, base, ref, opts, initial=problem.initial, source=problem.source)
    t1 = time.perf_counter()
    dyn = problem.dynamics()
    chk = feasibility.check_poses(kin, plan.t, plan.upper, plan.base,
                                  upper_rate=plan.upper_rate, upper_acc=plan.upper_acc,
                                  lower_rate=plan.base_rate, lower_acc=plan.base_acc,
                                  source=problem.source or problem.name, dynamics=dyn)
    bl = blc = None
    if with_baseline:
        try:
            bl = baseline(kin, base, ref)
            blc = feasibility.check_poses(kin, bl.t, bl.upper, base.pose,
                                          lower_rate=base.rate, lower_acc=base.acc,
                                          source="baseline", dynamics=dyn)
        except Exception:  # the baseline is a comparison; FK may fail far outside
            bl = blc = None
    t2 = time.perf_counter()
    residual, transition = _residuals(plan, problem.spec)
    return PlanResult(problem=problem, plan=plan, check=chk, baseline=bl, baseline_check=blc,
                      residual=residual, transition=transition,
                      timings=StepTimes(plan_s=t1 - t0, check_s=t2 - t1))


def plan_table(plan: Plan, check: feasibility.FeasibilityReport | None = None
               ) -> tuple[list[str], np.ndarray]:
    """``plan.csv`` columns (docs/design.md §6) and data; with the plan's ``check``
    also the leg forces ``F1_N..F6_N`` and powers ``P1_W..P6_W`` it computed.  The last
    24 columns are the plan's exact pose rates and accelerations at the knots, the
    upper's then the base's (``x_m_s … rz_deg_s2``, :mod:`.feasibility.pose_rates`):
    what ``check plan.csv`` and ``smooth plan.csv`` read instead of differencing."""
    header = (["t_s"] + list(POSE_COLUMNS) + ["base_" + c for c in POSE_COLUMNS]
              + [f"D{i}_mm" for i in range(1, 7)])
    cols = [plan.t[:, None], plan.upper * _POSE_FILE, plan.base * _POSE_FILE,
            plan.legs.stroke * 1e3]
    tr = None if check is None else check.trajectory
    if tr is not None and tr.force is not None and tr.pose_index is None:
        header += [f"F{i}_N" for i in range(1, 7)] + [f"P{i}_W" for i in range(1, 7)]
        cols += [tr.force, tr.power]
    if plan.tool_point is not None:     # the tool point in the world
        header += list(TOOL_COLUMNS)
        cols.append(plan.tool)
    header += list(PLAN_RATE_COLUMNS)
    cols += [q * _POSE_FILE for q in (plan.upper_rate, plan.upper_acc, plan.base_rate,
                                      plan.base_acc)]
    return header, np.hstack(cols)


def write_plan(result: PlanResult, outdir, report: dict | None = None) -> dict[str, Path]:
    """Write ``plan.csv`` and ``report.json`` (default ``result.report()``) into
    ``outdir``, atomically; returns ``{file name: path}``."""
    out = ensure_output_dir(outdir)
    header, data = plan_table(result.plan, result.check)
    paths = {"plan.csv": out / "plan.csv", "report.json": out / "report.json"}
    write_csv_atomic(paths["plan.csv"], header, data, fmt="%.12g")
    write_json_atomic(paths["report.json"], result.report() if report is None else report)
    return paths


def summary_text(result: PlanResult, files: dict | None = None, extra: list[str] | None = None
                 ) -> str:
    """A one-screen summary: verdict, residual per DOF, smallest margins, files."""
    p = result.plan
    s = p.solver
    lines = [f"problem '{result.problem.name}': {p.t.size} knots, dt = {p.dt * 1e3:g} ms, "
             f"horizon {p.t[-1] - p.t[0]:g} s"]
    lines.append(f"solver: {s.text} in {s.iterations} iterations, "
                 f"solve {s.solve_time_s:.3f} s, setup {s.setup_time_s:.3f} s")
    if s.initial is not None:
        lines.append(f"initial state: {s.initial.used} ({s.initial.reason})")
    if not result.converged:
        lines.append("SOLVER DID NOT CONVERGE: the plan is its best limit-keeping answer "
                     "(see solver.status in the report)")
    tr = result.transition
    if tr is not None:
        lines.append(f"transition from the {tr.start} start until t = {tr.t_end_s:.3f} s"
                     + ("" if tr.counted_as_partial else
                        " (reported apart; the residual below follows it)"))
    everywhere = "after the transition" if tr is not None and not tr.counted_as_partial \
        else "everywhere"
    spec = bool(np.any(result.problem.spec > 0))
    if result.compensated:
        verdict = f"COMPENSATED: {'within spec' if spec else 'the reference is met'} {everywhere}"
    else:
        verdict = ("PARTIAL: outside the spec somewhere" if spec else
                   "PARTIAL: the reference is out of reach somewhere") + " (see the residual)"
    lines.append(verdict + ("; every limit kept." if result.check.feasible
                            else "; LIMITS VIOLATED (see the report)."))
    lines.append("")
    if p.tool_point is not None:
        lines.append("residual at the tool point ({:g}, {:g}, {:g}) m:".format(*p.tool_point))
    lines.append(f"{'residual':<10} {'RMS':>10} {'max':>10}" +
                 ("   baseline RMS   max" if result.baseline is not None else ""))
    bres = residual_stats(result.baseline.t, result.baseline.residual) \
        if result.baseline is not None else None
    for j, d in enumerate(result.residual.dofs):
        f = SI_TO_FILE[j]
        row = f"{d.key:<10} {d.rms * f:>10.4f} {d.max * f:>10.4f}"
        if bres is not None:
            b = bres.dofs[j]
            row += f"   {b.rms * f:>12.4f} {b.max * f:>6.3f}"
        lines.append(row)
    if result.baseline_check is not None:
        lines.append(f"baseline (clip to stroke): "
                     f"{'feasible' if result.baseline_check.feasible else 'breaks ' + ', '.join(sorted({v.limit for v in result.baseline_check.violations}))}")
    lines.append("")
    lines.append("smallest margins:")
    for k, m in result.check.margins.items():
        if m.status == "not checked":
            continue
        leg = "" if m.leg is None else f" leg {m.leg}"
        md = m.to_dict()                     # in the report's units, as report.json
        lines.append(f"  {k:<12} {md['margin']:>10.4g} {md['unit']:<7}{leg} at t = {m.t_s:.3f} s")
    if extra:
        lines.append("")
        lines += extra
    if files:
        lines.append("")
        lines.append("files:")
        for k, v in files.items():
            lines.append(f"  {k:<10} {v}")
    return "\n".join(lines)


# --------------------------------------------------------------------------- the main job

@dataclass(frozen=True)
class RunResult:
    """Everything ``stewart-plan run`` produced.

    ``setpoints`` the ruckig setpoints and ``setpoint_check`` their check;
    ``gate_residual`` the upper pose they produce (forward kinematics at the controller
    rate) against the reference; ``tracking`` whether they follow the plan (all four
    None when ruckig cannot reach a knot: ``smoothing_error`` says which);
    ``export_refused`` why no setpoint files were written (None: written); ``files``
    the path of each file written (:class:`~stewart_plan.results.RunFiles`);
    ``allow_lag`` setpoints that lag the plan were allowed.
    """

    plan: PlanResult
    setpoints: Setpoints | None
    setpoint_check: feasibility.FeasibilityReport | None
    gate_residual: ResidualStats | None
    files: RunFiles
    timings: StepTimes
    tracking: Tracking | None = None
    smoothing_error: str | None = None
    export_refused: str | None = None
    allow_lag: bool = False

    @property
    def exit_code(self) -> int:
        """0: setpoints made and exported, every limit kept by the plan and the setpoints,
        the reference met, the solver converged, and the setpoints follow the plan (or
        lagging is allowed); 1 otherwise."""
        if self.setpoints is None or self.export_refused is not None:
            return 1
        lagging = not self.tracking.follows_plan and not self.allow_lag
        ok = (self.plan.check.feasible and self.setpoint_check.feasible
              and self.plan.compensated and self.plan.converged and not lagging)
        return 0 if ok else 1


#: the setpoints follow the plan when, at every knot, their strokes are within this of
#: the plan's and ruckig reaches the knot no later than ``LAG_TOLERANCE_S``
STROKE_TOLERANCE_MM = 0.1
LAG_TOLERANCE_S = 0.01


def setpoint_pose(kin: Kinematics, problem: Problem, plan: Plan, sp) -> tuple[np.ndarray, np.ndarray]:
    """(t (M,), upper (M, 6)): the upper world pose the setpoints really produce (forward
    kinematics at the controller rate) over the compensation phase ``0 <= t <= T``, on
    the problem's base motion evaluated at the controller ticks."""
    idx, _, upper = feasibility.compensation_poses(kin, sp.t, sp.stroke, plan.t, plan.upper,
                                                   problem.base.evaluate)
    return sp.t[idx], upper


def gate_residual(t: np.ndarray, upper: np.ndarray, plan: Plan) -> ResidualStats:
    """Residual per DOF of the setpoints' pose (from :func:`setpoint_pose`) against the
    plan's reference (which the plan carries at its knots), at its tool point if any."""
    ref = np.column_stack([np.interp(t, plan.t, plan.reference[:, j]) for j in range(6)])
    return residual_stats(t, tool_residual(upper, ref, plan.tool_point), tol_m=5e-5,
                          tol_rad=0.005 * DEG)


def gate_tracking(t: np.ndarray, upper: np.ndarray, plan: Plan, sp: Setpoints) -> Tracking:
    """Do the setpoints follow the *plan*?  Strokes at the knots against the plan's,
    ruckig's lateness, and the setpoints' pose against the plan's upper pose (cubic
    Hermite through the plan's knot poses and rates) at the controller rate."""
    from scipy.interpolate import CubicHermiteSpline
    knot_idx = np.clip(np.searchsorted(sp.t, plan.t - 0.5 / sp.rate_hz), 0, sp.t.size - 1)
    stroke_err = np.abs(sp.stroke[knot_idx] - plan.legs.stroke)                  # m
    lateness = float(np.max(sp.lateness, initial=0.0))
    planned = CubicHermiteSpline(plan.t, plan.upper, plan.upper_rate, axis=0)(t)
    err = np.abs(upper - planned)                                                # m, rad
    k = int(np.argmax(stroke_err.max(axis=1)))
    # compared in mm, as the tolerance is given
    follows = bool((stroke_err * 1e3).max(initial=0.0) <= STROKE_TOLERANCE_MM
                   and lateness <= LAG_TOLERANCE_S)
    return Tracking(follows_plan=follows, max_stroke_error=float(stroke_err.max(initial=0.0)),
                    worst_knot_t_s=float(plan.t[k]), max_lateness_s=lateness,
                    late_knots=int(np.count_nonzero(sp.lateness > 0)),
                    pose_error_max=tuple(float(err[:, j].max(initial=0.0)) for j in range(6)),
                    stroke_tolerance=STROKE_TOLERANCE_MM * 1e-3,
                    lateness_tolerance_s=LAG_TOLERANCE_S)


def run_problem(problem: Problem, outdir, *, allow_violations: bool = False,
                figures: bool = True, progress: bool = True,
                kin: Kinematics | None = None, allow_lag: bool = False) -> RunResult:
    """plan -> smooth -> check -> export -> figures, into ``outdir``.

    Raises :class:`StewartInputError` for bad input; export refuses setpoints that break
    a limit (the report is still written, exit code 1) unless ``allow_violations``.
    """
    from .files import staged_output
    kin = kin or Kinematics(problem.platform)
    steps = ["plan", "smooth", "check", "export", "figures"]
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(steps), desc="stewart-plan run", unit="step", leave=False)

    def tick(name):
        if bar is not None:
            bar.set_postfix_str(name)
            bar.update(1)

    try:
        # the run is written into a stage folder and committed at the end (see
        # files.staged_output): outdir never holds a mix of two runs
        with staged_output(outdir, RUN_OUTPUTS) as stage:
            res = _run(problem, stage.path, kin, allow_violations, figures, progress, bar,
                       tick, allow_lag)
        return replace(res, files=res.files.in_folder(stage.final))
    finally:
        if bar is not None:
            bar.close()


def _run(problem, outdir, kin, allow_violations, figures, progress, bar, tick,
         allow_lag=False) -> RunResult:
    from .export import ExportRefused, write_setpoints
    from .smoothing import KnotStates, UnreachableTarget, smooth
    t0 = time.perf_counter()
    pr = plan_problem(problem, kin, progress=progress)
    tick("plan")
    t1 = time.perf_counter()
    knots = KnotStates.from_leg_states(pr.plan.t, pr.plan.legs)
    sm = problem.smoothing
    try:
        sp = smooth(problem.platform, knots, rate_hz=sm.rate_hz, homing=sm.homing,
                    parking=sm.parking)
    except UnreachableTarget as exc:   # the plan breaks a limit at a knot: exit 1
        return _run_unreachable(pr, exc, outdir, kin, figures, t1 - t0)
    tick("smooth")
    t2 = time.perf_counter()
    # the joint angles, the singularity guard and the forces at the controller rate, over
    # the compensation phase (where the base's motion is given)
    t_fk, upper_fk, spc = feasibility.check_setpoints_on_base(
        kin, sp.t, sp.stroke, sp.velocity, sp.acceleration, pr.plan.t, pr.plan.upper,
        problem.base.evaluate, dynamics=problem.dynamics())
    gate = gate_residual(t_fk, upper_fk, pr.plan)
    tracking = gate_tracking(t_fk, upper_fk, pr.plan, sp)
    tick("check")
    t3 = time.perf_counter()
    report = pr.report()
    report["setpoints"] = {
        "feasible": bool(spc.feasible),
        "violations": [v.to_dict() for v in spc.violations],
        "margins": {k: m.to_dict() for k, m in spc.margins.items()},
        "rate_hz": sm.rate_hz,
        "samples": int(sp.t.size),
        "gate_residual": gate.to_report(),
        "tracking": tracking.to_report(),
        "summary": sp.summary.to_report(),
    }
    feasible = bool(pr.check.feasible and spc.feasible)
    report["feasible"] = feasible
    out = ensure_output_dir(outdir)  # only now: bad input never leaves an empty folder
    exported = {}
    # setpoints that do not follow the plan are a finding (exit 1) unless allowed
    refused = None
    ex = problem.export
    try:
        exported = write_setpoints(
            sp, out, platform=problem.platform, formats=ex.formats, rate_hz=ex.rate_hz,
            units=ex.units, c_type=ex.c_type,
            metadata={"checks": {"plan_feasible": bool(pr.check.feasible),
                                 "setpoints_feasible": bool(spc.feasible),
                                 "violations": [v.to_dict() for v in spc.violations]},
                      "residual": {"plan": pr.residual.to_report(),
                                   "setpoints_fk": gate.to_report()}},
            # the run's verdict: the plan's check when it fails, else the setpoints' own
            report=spc if pr.check.feasible else pr.check,
            allow_violations=allow_violations)
        report["export"] = {"written": True, "allow_violations": allow_violations}
    except ExportRefused as exc:
        refused = str(exc)
        report["export"] = {"written": False, "reason": refused}
        remove_stale(out, SETPOINT_OUTPUTS)
    paths = write_plan(pr, out, report)
    tick("export")
    t4 = time.perf_counter()
    files = RunFiles.written(paths, exported, make_figures(kin, pr, spc, out) if figures
                             else None)
    tick("figures")
    t5 = time.perf_counter()
    return RunResult(plan=pr, setpoints=sp, setpoint_check=spc, gate_residual=gate,
                     tracking=tracking, files=files, export_refused=refused,
                     allow_lag=allow_lag,
                     timings=StepTimes(plan_s=t1 - t0, smooth_s=t2 - t1, check_s=t3 - t2,
                                       export_s=t4 - t3, figures_s=t5 - t4))


def _run_unreachable(pr: PlanResult, exc, outdir, kin, figures, plan_s) -> RunResult:
    """``run``'s result when ruckig cannot reach a knot of the plan: the plan and its
    report (``setpoints``: the knot, ``export``: refused), no setpoints, exit 1."""
    why = f"knot {exc.knot} (t = {exc.t_s:g} s), leg {exc.leg}: {exc.detail}"
    report = pr.report()
    report["setpoints"] = {"done": False, **exc.to_dict()}
    report["feasible"] = False
    report["export"] = {"written": False, "reason": f"no setpoints: {why}"}
    out = ensure_output_dir(outdir)
    files = RunFiles.written(write_plan(pr, out, report),
                             figures=make_figures(kin, pr, None, out) if figures else None)
    return RunResult(plan=pr, setpoints=None, setpoint_check=None, gate_residual=None,
                     files=files, timings=StepTimes(plan_s=plan_s), smoothing_error=why,
                     export_refused=report["export"]["reason"])


def make_figures(kin: Kinematics, pr: PlanResult, spc, out: Path) -> dict[str, Path]:
    """The figures of a run (``spc`` None: no setpoints, the plan's only)."""
    from .plots.legs import plot_leg_quantities
    from .plots.plan import plot_base_motion, plot_residual, plot_snapshot
    files = {}
    files["base.png"] = plot_base_motion(pr.plan, out / "base.png")
    files["residual.png"] = plot_residual(pr, out / "residual.png")
    files["snapshot.png"] = plot_snapshot(kin, pr.plan, out / "snapshot.png")
    for p in plot_leg_quantities(pr.check, out, prefix="plan_"):
        files[Path(p).name] = p
    for p in plot_leg_quantities(spc, out, prefix="setpoints_") if spc is not None else ():
        files[Path(p).name] = p
    return files

"""Generate ``docs/report.md`` (every field of ``report.json``) and ``docs/columns.md``
(every output file and the columns of each CSV).

* The columns come from the code that writes the files (``pipeline.plan_table``,
  ``export.csv_header``, ``control.simulate.simulate_table``, ``operability.outputs``,
  ``bem.table.COLUMNS``), so they cannot drift.
* The fields of ``report.json`` are :data:`REPORT_FIELDS` below, one row per field
  pattern.  ``tests/test_docs.py`` runs ``plan``, ``run``, ``check``, ``smooth`` and
  ``simulate`` on short problems and fails when a report holds a field that is not in
  this table, so a field added to the code cannot stay undocumented.

Patterns: ``<dof>`` is one of ``x_mm, y_mm, z_mm, rx_deg, ry_deg, rz_deg``; ``<limit>``
one of ``stroke_min, stroke_max, psi, gamma, tilt, speed, accel, jerk, singularity``;
``[]`` an element of a list; ``<reason>`` any text.  A field listed in :data:`SAME_AS`
has the layout of another one.

Usage, from the repository root::

    python docs/make_output_reference.py            # print both pages
    python docs/make_output_reference.py --write    # write docs/report.md and docs/columns.md
    python docs/make_output_reference.py --check    # exit 1 if either is stale
"""
from __future__ import annotations

import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
REPORT_PAGE = DOCS / "report.md"
COLUMNS_PAGE = DOCS / "columns.md"

DOFS = ("x_mm", "y_mm", "z_mm", "rx_deg", "ry_deg", "rz_deg")
LIMITS = ("stroke_min", "stroke_max", "psi", "gamma", "tilt", "speed", "accel", "jerk",
          "singularity", "push_force", "pull_force", "leg_power", "total_power")

#: commands whose report.json has the field
ALL = "all"
PLAN = "plan, run"
RUN = "run"
SIM = "simulate"
SERVE = "serve"

#: field pattern -> (written by, meaning); in the order of the page
REPORT_FIELDS: dict[str, tuple[str, str]] = {
    # ---- the limit check, every report
    "feasible": (ALL, "true when every limit holds at every sample (for `run`: the plan *and* "
                 "the setpoints; for `simulate` and `serve`: what was applied or sent)"),
    "violations[]": (ALL, "one entry per maximal interval in which one leg breaks one limit"),
    "violations[].limit": (ALL, "`<limit>`: the limit broken"),
    "violations[].leg": (ALL, "1..6; null for `singularity` and `total_power` (the "
                         "conditioning and the total power belong to the whole platform)"),
    "violations[].t_start_s": (ALL, "first sample of the interval, s"),
    "violations[].t_end_s": (ALL, "last sample of the interval, s"),
    "violations[].worst": (ALL, "the extreme value inside the interval, in `unit`"),
    "violations[].unit": (ALL, "unit of `worst` (mm, deg, mm/s, mm/s², mm/s³, or – for the "
                          "conditioning)"),
    "margins": (ALL, "per limit, its smallest margin over the motion"),
    "margins.<limit>.margin": (ALL, "bound minus the worst value (negative: broken), in `unit`; "
                               "a margin less than 1e-6 of the limit's scale below zero counts "
                               "as kept"),
    "margins.<limit>.leg": (ALL, "the leg of the smallest margin (null for `singularity` and "
                                 "`total_power`)"),
    "margins.<limit>.t_s": (ALL, "time of the smallest margin, s"),
    "margins.<limit>.bound": (ALL, "the limit, in `unit`"),
    "margins.<limit>.unit": (ALL, "unit of `margin` and `bound`"),
    "margins.<limit>.status": (ALL, "`ok`, `violated` or `not checked`"),
    "margins.<limit>.reason": (ALL, "why a limit was not checked (e.g. joint angles from leg "
                               "setpoints, `tilt` under the paper model)"),
    "check": ("plan, run, check, smooth", "what was checked"),
    "check.source": ("plan, run, check, smooth", "the file or the object checked"),
    "check.input": ("plan, run, check, smooth", "`poses` or `setpoints`"),
    "check.samples": ("plan, run, check, smooth", "number of samples checked"),
    "check.t_start_s": ("plan, run, check, smooth", "first time checked, s"),
    "check.t_end_s": ("plan, run, check, smooth", "last time checked, s"),
    "check.not_checked[]": ("plan, run, check, smooth", "limits that could not be checked "
                            "from this input"),
    "check.all_limits_checked": ("plan, run, check, smooth", "true when every limit of the "
                                 "platform could be checked from this input"),
    "check.pose_samples": ("plan, run, check, smooth", "how many samples the joint "
                           "angles, the singularity guard and the forces were checked at: "
                           "every sample of poses; of leg setpoints those where the base's "
                           "motion is given (a run's homing and parking lie outside its "
                           "`plan.csv`), 0 without it"),
    "check.verdict": ("plan, run, check, smooth", "the verdict as printed, naming the limits "
                      "left unchecked (e.g. `FEASIBLE for the limits checked; not checked: "
                      "speed, accel, jerk (too few samples: 1).`)"),
    "check.ignored_columns[]": ("plan, run, check, smooth", "CSV columns read but not used "
                                "(e.g. `D1_mm` of a `plan.csv` checked as poses)"),
    "platform": ("plan, run, check, smooth, simulate", "the platform: its `[platform]` keys "
                 "(unit-named, [keys.md](keys.md#platform)) and `fingerprint`"),
    "platform.fingerprint": ("plan, run, check, smooth, simulate", "SHA-256 of the geometry "
                             "and limits; `smooth` compares it with the plan's"),
    "limits": ("plan, run, check, smooth, simulate", "the limits checked"),
    "limits.stroke_mm[]": ("plan, run, check, smooth, simulate", "the pair [0, S], mm"),
    "limits.joint_limit_deg": ("plan, run, check, smooth, simulate",
                               "an object `{\"psi\": …, \"gamma\": …}`, plus `\"tilt\"` under "
                               "the hardware model, deg"),
    "limits.joint_limit_deg.psi": ("plan, run, check, smooth, simulate", "bound on |ψ|, deg"),
    "limits.joint_limit_deg.gamma": ("plan, run, check, smooth, simulate", "bound on |γ|, deg"),
    "limits.joint_limit_deg.tilt": ("plan, run, check, smooth, simulate",
                                    "hardware model: bound on the spherical-joint tilt, deg"),
    "limits.max_speed_mm_s": ("plan, run, check, smooth, simulate", "speed limit"),
    "limits.max_accel_mm_s2": ("plan, run, check, smooth, simulate", "acceleration limit"),
    "limits.max_jerk_mm_s3": ("plan, run, check, smooth, simulate", "jerk limit"),
    "limits.min_length_mm": ("plan, run, check, smooth, simulate", "l_min"),
    "limits.joint_model": ("plan, run, check, smooth, simulate", "`paper` or `hardware`"),
    "limits.min_conditioning": ("plan, run, check, smooth, simulate", "the singularity guard"),
    "dynamics": ("plan, run, check", "what the forces and powers were computed with (absent "
                 "when no force or power limit is set and none was asked for)"),
    "dynamics.payload": ("plan, run, check", "the `[payload]`: `mass_kg`, `com_m`, "
                         "`inertia_kg_m2` (upper frame, [keys.md]"
                         "(keys.md#payload-what-the-upper-platform-carries))"),
    "dynamics.payload.mass_kg": ("plan, run, check", "payload mass, kg (0: none given)"),
    "dynamics.payload.com_m[]": ("plan, run, check", "its centre of mass x, y, z, m"),
    "dynamics.payload.inertia_kg_m2[]": ("plan, run, check", "Ixx, Iyy, Izz, Ixy, Ixz, Iyz "
                                         "about the centre of mass, kg m²"),
    "dynamics.gravity_m_s2": ("plan, run, check", "gravitational acceleration, m/s²"),
    "limits.max_push_force_N": ("plan, run, check, smooth, simulate",
                                "push force limit, N (absent: not checked)"),
    "limits.max_pull_force_N": ("plan, run, check, smooth, simulate",
                                "pull force limit, N, a positive number (absent: not checked)"),
    "limits.max_leg_power_W": ("plan, run, check, smooth, simulate",
                               "limit of |F·dl/dt| per leg, W (absent: not checked)"),
    "limits.max_total_power_W": ("plan, run, check, smooth, simulate",
                                 "limit of the sum over the legs of max(F·dl/dt, 0), W "
                                 "(absent: not checked)"),
    # ---- the plan
    "residual": ("plan, run, check, simulate", "per DOF, upper pose − reference (the tool "
                 "point's pose with `[reference] tool_point_m`); null for `check` without "
                 "`--tool-point-m`, which gives the tool point against its first sample's pose"),
    "tool_point_m": ("plan, run, check, simulate, serve", "the tool point (upper-platform "
                     "frame, m) the reference, the residual and `within_spec_pct` are for; "
                     "absent without one"),
    "residual.<dof>.rms": ("plan, run, simulate", "RMS, mm or deg"),
    "residual.<dof>.max": ("plan, run, simulate", "largest absolute value, mm or deg"),
    "residual.<dof>.partial": ("plan, run, simulate", "true when the DOF leaves its `[spec]` "
                               "tolerance (exact: any deviation) somewhere"),
    "residual.<dof>.intervals[]": ("plan, run, simulate", "[t_start_s, t_end_s] of each "
                                   "stretch outside the tolerance"),
    "residual.<dof>.intervals[][]": ("plan, run, simulate", "a time, s"),
    "within_spec_pct": ("plan, run, simulate", "share of the time within `[spec]` (after "
                        "a home start, of the time `residual` covers)"),
    "within_spec_pct.<dof>": ("plan, run, simulate", "per DOF, %"),
    "within_spec_pct.overall": ("plan, run, simulate", "every DOF at once, %"),
    "within_spec_pct.within": ("plan, run, simulate", "true when within spec everywhere"),
    "compensated": ("plan, run, simulate", "true when the reference is met within `[spec]` "
                    "everywhere (after a home start's transition)"),
    "partial[]": (PLAN, "one entry per DOF and stretch where the plan leaves the spec"),
    "partial[].dof": (PLAN, "`<dof>`"),
    "partial[].t_start_s": (PLAN, "start of the stretch, s"),
    "partial[].t_end_s": (PLAN, "end of the stretch, s"),
    "partial[].worst": (PLAN, "largest deviation inside it, mm or deg"),
    "transition": (PLAN, "null, or the move from an off-reference start"),
    "transition.from": (PLAN, "`home` or `optimized`"),
    "transition.t_start_s": (PLAN, "start of the move, s"),
    "transition.t_end_s": (PLAN, "end of the move, s"),
    "transition.counted_as_partial": (PLAN, "false after a home start (the residual and "
                                      "`compensated` cover what follows the move); true "
                                      "after an optimized start, or a home start whose "
                                      "move lasts to the end of the horizon"),
    "transition.residual": (PLAN, "the move's own residual, as `residual`"),
    "problem": (PLAN, "the problem run"),
    "problem.name": (PLAN, "`[problem] name`"),
    "problem.description": (PLAN, "`[problem] description`"),
    "problem.source": (PLAN, "the problem file (or `built-in default`)"),
    "problem.duration_s": (PLAN, "horizon planned, s"),
    "problem.dt_s": (PLAN, "knot period, s"),
    "problem.reference": (PLAN, "`hold` or `path`"),
    "problem.washout[]": (PLAN, "DOFs with washout"),
    "problem.base_notes[]": ("plan, run, simulate", "which RAOs a sea state at forward "
                             "speed uses, present only then: those of a table computed "
                             "at that speed (\"RAOs of a table computed at U m/s\"), or "
                             "zero-speed RAOs taken at the encounter frequency"),
    "baseline": (PLAN, "the clipping baseline: exact inversion, legs clipped to the stroke, "
                 "forward kinematics for the pose that results (absent with --no-baseline)"),
    "baseline.method": (PLAN, "what the baseline is"),
    "baseline.clipped_samples": (PLAN, "knots where a leg was clipped"),
    "baseline.feasible": (PLAN, "whether the baseline keeps every limit"),
    "baseline.residual": (PLAN, "as `residual`"),
    "baseline.within_spec_pct": (PLAN, "as `within_spec_pct`"),
    "baseline.violations[]": (PLAN, "as `violations[]`"),
    # ---- the solver
    "solver": ("plan, run, check", "how the plan was solved; null for `check`"),
    "solver.status": (PLAN, "the status text: `reference_feasible` when exact inversion keeps "
                      "every limit (0 iterations, 0 s), the solver's status, or "
                      "`\"sqp: …; ipopt: …; best limit-keeping iterate (…)\"`"),
    "solver.success": (PLAN, "the solver converged"),
    "solver.feasible": (PLAN, "the plan keeps every limit"),
    "solver.initial": (PLAN, "the initial state"),
    "solver.initial.mode": (PLAN, "`[planner] initial`: `auto`, `reference` or `home`"),
    "solver.initial.used": (PLAN, "`reference`, `optimized`, `home` or `given`"),
    "solver.initial.reason": (PLAN, "why that start was used"),
    "solver.iterations": (PLAN, "SQP (or IPOPT) iterations, all windows and levels"),
    "solver.qp_iterations": (PLAN, "interior-point iterations of the banded QP"),
    "solver.solve_time_s": (PLAN, "time in the solvers, s"),
    "solver.setup_time_s": (PLAN, "time building the transcription, s"),
    "solver.wall_time_s": (PLAN, "wall time of the whole plan, s"),
    "solver.rows": (PLAN, "constraint rows in the last solve"),
    "solver.variables": (PLAN, "free control-point coordinates"),
    "solver.rounds": (PLAN, "IPOPT rounds of row generation"),
    "solver.windows[]": (PLAN, "[t_start_s, t_end_s] of each optimised window"),
    "solver.windows_solved": (PLAN, "receding horizon: windows solved"),
    "solver.windows_not_converged": (PLAN, "receding horizon: windows whose solver did not "
                                     "converge (their best limit-keeping iterate was used)"),
    "solver.step_times_s[]": (PLAN, "receding horizon: each window's time, s"),
    "solver.window_answers[]": (PLAN, "receding horizon: what produced each window's plan: "
                                "`reference_feasible`, `sqp`, `ipopt`, or the best "
                                "limit-keeping candidate's source (`sqp iteration N`, "
                                "`ipopt round N`, `initial guess`, `coarse plan`, "
                                "`known-future MPC`)"),
    "solver.solver": (PLAN, "the solver that gave the answer, when not the one asked for"),
    "solver.sqp_fallback": (PLAN, "the SQP's status when it failed and IPOPT answered"),
    "solver.control_every_fallback": (PLAN, "why the plan was made again with one control "
                                      "point per knot"),
    "solver.fallback": (PLAN, "`ride_base_at_home` when no solver found a limit-keeping "
                        "iterate"),
    "solver.coarse": (PLAN, "the SQP's first solve on one knot per control interval "
                      "(`[planner] coarse_start`); its effort is counted in the totals"),
    "solver.coarse.knots": (PLAN, "knots of the coarse solve"),
    "solver.coarse.iterations": (PLAN, "its SQP iterations"),
    "solver.coarse.qp_iterations": (PLAN, "its interior-point iterations"),
    "solver.coarse.status": (PLAN, "its status; `easy: every knot at once` when its first "
                             "step showed an easy problem"),
    "solver.coarse.solve_time_s": (PLAN, "its time, s"),
    "solver.coarse.coarser": (PLAN, "a free start's first level, on a spline of twice the "
                              "control interval: `knots`, `iterations`, `qp_iterations`, "
                              "`status`"),
    "solver.coarse.coarser.knots": (PLAN, "knots of that level"),
    "solver.coarse.coarser.iterations": (PLAN, "its SQP iterations"),
    "solver.coarse.coarser.qp_iterations": (PLAN, "its interior-point iterations"),
    "solver.coarse.coarser.status": (PLAN, "its status"),
    "solver.coarse.windows": (PLAN, "receding horizon: windows that ran a coarse solve"),
    "solver.coarse.easy": (PLAN, "receding horizon: windows found easy"),
    # ---- run: the setpoints and the export
    "setpoints": (RUN, "the check of the smoothed setpoints at the controller rate"),
    "setpoints.feasible": (RUN, "the setpoints keep every limit"),
    "setpoints.violations[]": (RUN, "as `violations[]`"),
    "setpoints.margins": (RUN, "as `margins`"),
    "setpoints.rate_hz": (RUN, "controller rate, Hz"),
    "setpoints.samples": (RUN, "setpoint samples"),
    "setpoints.gate_residual": (RUN, "upper pose − reference of the pose the setpoints "
                                "really produce (forward kinematics at the controller rate), "
                                "as `residual`"),
    "setpoints.tracking": (RUN, "whether the setpoints follow the plan"),
    "setpoints.tracking.follows_plan": (RUN, "true when within both tolerances at every knot"),
    "setpoints.tracking.max_stroke_error_mm": (RUN, "largest stroke error at the knots, mm"),
    "setpoints.tracking.max_lateness_s": (RUN, "largest lateness of ruckig at a knot, s"),
    "setpoints.tracking.late_knots": (RUN, "knots reached late"),
    "setpoints.tracking.worst_knot_t_s": (RUN, "time of the worst knot, s"),
    "setpoints.tracking.pose_error_max.<dof>": (RUN, "largest error of the produced pose "
                                                "against the plan's, mm or deg"),
    "setpoints.tracking.tolerance.stroke_mm": (RUN, "stroke tolerance (0.1 mm)"),
    "setpoints.tracking.tolerance.lateness_s": (RUN, "lateness tolerance (10 ms)"),
    "setpoints.summary": (RUN, "the smoother's figures (also in `setpoints.json`)"),
    "setpoints.summary.rate_hz": (RUN, "controller rate, Hz"),
    "setpoints.summary.knot_period_s": (RUN, "knot period, s"),
    "setpoints.summary.n_knots": (RUN, "knots"),
    "setpoints.summary.n_samples": (RUN, "samples"),
    "setpoints.summary.t_start_s": (RUN, "first sample (negative: homing), s"),
    "setpoints.summary.t_end_s": (RUN, "last sample, s"),
    "setpoints.summary.phases.homing[]": (RUN, "[first, last] sample index of the homing move"),
    "setpoints.summary.phases.compensation[]": (RUN, "[first, last] sample index of the "
                                                "compensation"),
    "setpoints.summary.phases.parking[]": (RUN, "[first, last] sample index of the parking "
                                           "move"),
    "setpoints.summary.homing.duration_s": (RUN, "homing move's duration, s"),
    "setpoints.summary.homing.ruckig_duration_s": (RUN, "ruckig's time-optimal duration, s"),
    "setpoints.summary.homing.end_error_m": (RUN, "error at its end, m"),
    "setpoints.summary.homing.start_length_m[]": (RUN, "leg lengths it starts from, m"),
    "setpoints.summary.homing.start_duration_s": (RUN, "the reversed stop's duration (the "
                                                  "move's last part), s"),
    "setpoints.summary.homing.rest_length_m[]": (RUN, "leg lengths at rest where the reversed "
                                                 "stop begins, m"),
    "setpoints.summary.homing.stroke_reached_m[]": (RUN, "[smallest, largest] stroke of the "
                                                    "move, m"),
    "setpoints.summary.homing.max_abs_velocity_m_s": (RUN, "largest |speed| of the move, m/s"),
    "setpoints.summary.homing.within_limits": (RUN, "the move keeps the stroke and the speed "
                                               "limit"),
    "setpoints.summary.parking.duration_s": (RUN, "parking move's duration, s"),
    "setpoints.summary.parking.ruckig_duration_s": (RUN, "ruckig's time-optimal duration, s"),
    "setpoints.summary.parking.end_error_m": (RUN, "error at its end, m"),
    "setpoints.summary.parking.end_length_m[]": (RUN, "leg lengths it ends at, m"),
    "setpoints.summary.parking.stop_duration_s": (RUN, "the legs' fastest stop (the move's "
                                                  "first part), s"),
    "setpoints.summary.parking.stop_length_m[]": (RUN, "leg lengths where the stop ends at "
                                                  "rest, m"),
    "setpoints.summary.parking.stroke_reached_m[]": (RUN, "[smallest, largest] stroke of the "
                                                     "move, m"),
    "setpoints.summary.parking.max_abs_velocity_m_s": (RUN, "largest |speed| of the move, m/s"),
    "setpoints.summary.parking.within_limits": (RUN, "the move keeps the stroke and the speed "
                                                "limit"),
    "setpoints.summary.max_knot_error_m": (RUN, "largest error at a knot, m"),
    "setpoints.summary.max_lateness_s": (RUN, "largest lateness at a knot, s"),
    "setpoints.summary.n_late_knots": (RUN, "knots reached late"),
    "setpoints.summary.first_late_knot_t_s": (RUN, "time of the first late knot, or null"),
    "setpoints.summary.on_time": (RUN, "every knot reached on time"),
    "setpoints.summary.max_abs_velocity_m_s": (RUN, "largest |speed|, m/s"),
    "setpoints.summary.max_abs_acceleration_m_s2": (RUN, "largest |acceleration|, m/s²"),
    "setpoints.summary.max_abs_jerk_m_s3": (RUN, "largest |jerk|, m/s³"),
    "setpoints.summary.stroke_reached_m[]": (RUN, "[smallest, largest] stroke, m"),
    "setpoints.summary.stroke_within_limits": (RUN, "strokes within [0, S]"),
    "setpoints.summary.clamped_targets": (RUN, "knot targets clamped into the limits (by "
                                          "solver accuracy only)"),
    "setpoints.summary.jerk_budget": (RUN, "share of the jerk limit given to ruckig per "
                                      "interval first"),
    "setpoints.summary.jerk_escalations": (RUN, "intervals that needed more than that share"),
    "setpoints.summary.ruckig_cycles": (RUN, "ruckig `calculate` calls"),
    "setpoints.summary.ruckig_time_s": (RUN, "time in ruckig, s"),
    "setpoints.summary.us_per_ruckig_cycle": (RUN, "µs per call"),
    "smoothing": ("run, smooth", "present when the plan could not be smoothed: its knots "
                  "break the actuator's limits"),
    "smoothing.done": ("run, smooth", "false"),
    "smoothing.knot": ("run, smooth", "the first knot ruckig cannot reach"),
    "smoothing.t_s": ("run, smooth", "its time, s"),
    "smoothing.leg": ("run, smooth", "its leg, 1..6"),
    "smoothing.limit": ("run, smooth", "`speed` or `accel`"),
    "smoothing.reason": ("run, smooth", "why, in the file's units"),
    "export": (RUN, "whether the setpoint files were written"),
    "export.written": (RUN, "true when written"),
    "export.allow_violations": (RUN, "`--allow-violations` was given"),
    "export.reason": (RUN, "why the export was refused"),
    # ---- smooth
    "source_plan": ("smooth", "the plan file smoothed"),
    "rate_hz": ("smooth", "controller rate of the setpoints, Hz"),
    "summary": ("smooth", "the smoother's figures, as `setpoints.summary`"),
    # ---- simulate and serve
    "spec": (SIM, "the `[spec]` tolerances"),
    "spec.<dof>": (SIM, "tolerance, mm or deg (0: exact)"),
    "clairvoyant": (SIM, "the offline plan on the true base motion, for comparison"),
    "clairvoyant.method": (SIM, "what it is"),
    "clairvoyant.feasible": (SIM, "it keeps every limit"),
    "clairvoyant.residual": (SIM, "as `residual`"),
    "clairvoyant.within_spec_pct": (SIM, "as `within_spec_pct`"),
    "clairvoyant.violations[]": (SIM, "as `violations[]`"),
    "clairvoyant.engage_s": (SIM, "as `engage_s` (0 when the plan starts on the reference)"),
    "clairvoyant.after_engage": (SIM, "as `after_engage`, from the controller's `engage_s`"),
    "reactive": (SIM, "exact inversion of the delayed measurement, clipped to the stroke and "
                 "smoothed by ruckig"),
    "reactive.method": (SIM, "what it is"),
    "reactive.feasible": (SIM, "it keeps every limit"),
    "reactive.residual": (SIM, "as `residual`"),
    "reactive.within_spec_pct": (SIM, "as `within_spec_pct`"),
    "reactive.violations[]": (SIM, "as `violations[]`"),
    "reactive.engage_s": (SIM, "as `engage_s`: its own (a ruckig catch-up from mid-stroke)"),
    "reactive.after_engage": (SIM, "as `after_engage`, from the controller's `engage_s`"),
    "engage_s": (SIM, "the first time after which the top stays within `[spec]` for 2 s "
                      "(the DOFs the spec bounds; all, exactly, when it bounds none), s; null: "
                      "never"),
    "after_engage": (SIM, "the residual from `engage_s` on; null when it never engaged"),
    "after_engage.from_s": (SIM, "`engage_s`"),
    "after_engage.residual": (SIM, "as `residual`"),
    "after_engage.within_spec_pct": (SIM, "as `within_spec_pct`"),
    "controller": ("simulate, serve", "the `[controller]` settings used (keys as in "
                   "[keys.md](keys.md#controller)), and what it did"),
    "controller.<key>": ("simulate, serve", "a `[controller]` key's value"),
    "controller.setpoint_rate_hz": ("simulate, serve", "rate of the setpoints, Hz"),
    "controller.ticks.track": ("simulate, serve", "ticks that applied the MPC's target"),
    "controller.ticks.brake": ("simulate, serve", "ticks that braked the legs to rest, riding "
                               "the base (a target or the move to it would break a limit)"),
    "controller.ticks.park": ("simulate, serve", "ticks that parked at mid-stroke (no "
                              "measurement yet, or silence)"),
    "controller.ticks.qp_fail": ("simulate, serve", "ticks whose QP failed"),
    "controller.ticks.mpc_overruns": ("simulate, serve", "MPC jobs longer than their period"),
    "controller.ticks.mpc_skipped": ("simulate, serve", "MPC ticks that found the last job "
                                     "still running (serve: the last plan stayed in use)"),
    "controller.ticks.reanchor": ("simulate, serve", "ticks that re-anchored the MPC on the "
                                  "applied legs"),
    "controller.ticks.saturated": ("simulate, serve", "tracking ticks whose target asked "
                                   "more than the speed limit: met at the limit"),
    "controller.fallback_reasons.<reason>": ("simulate, serve", "ticks that did not track, "
                                             "by reason"),
    "timing": (SIM, "the controller's compute time per tick"),
    "timing.ticks": (SIM, "control ticks"),
    "timing.period_ms": (SIM, "control period, ms"),
    "timing.step_p50_ms": (SIM, "whole period's work (measurements, control tick, "
                                "setpoints; the MPC's share left out), median, ms"),
    "timing.step_p99_ms": (SIM, "whole tick, 99th percentile, ms"),
    "timing.step_max_ms": (SIM, "whole tick, largest, ms"),
    "timing.mpc_p50_ms": (SIM, "MPC step, median, ms"),
    "timing.mpc_p99_ms": (SIM, "MPC step, 99th percentile, ms"),
    "timing.predictor_p50_ms": (SIM, "base prediction, median, ms"),
    "timing.predictor_p99_ms": (SIM, "base prediction, 99th percentile, ms"),
    "timing.deadline_misses": (SIM, "periods whose setpoints came after the next period "
                                    "began (wall clock; a tick starts when its period "
                                    "begins or when the one before ended)"),
    "timing.late_max_ms": (SIM, "the latest a period's setpoints came past the next "
                                "period's start, ms (0: none late)"),
    "timing.step_cpu_p50_ms": (SIM, "fast tick's own CPU time, median, ms"),
    "timing.step_cpu_p99_ms": (SIM, "99th percentile, ms"),
    "timing.step_cpu_max_ms": (SIM, "largest, ms"),
    "timing.cpu_over_period": (SIM, "fast ticks whose own CPU time passed the period"),
    "timing.mpc_period_ms": (SIM, "MPC period, ms"),
    "timing.mpc_jobs": (SIM, "MPC jobs (one per MPC period)"),
    "timing.mpc_job_p50_ms": (SIM, "MPC job (prediction + QP), median, ms"),
    "timing.mpc_job_p99_ms": (SIM, "99th percentile, ms"),
    "timing.mpc_job_max_ms": (SIM, "largest, ms"),
    "timing.mpc_overruns": (SIM, "MPC jobs longer than their period (counted apart from the "
                                 "deadline misses)"),
    "timing.paced": (SIM, "the loop ran on the clock (`simulate --paced`); otherwise each "
                          "period began when the one before ended"),
    "timing.realtime": (SIM, "the loop's real-time set-up (`[controller] realtime`; paced "
                             "runs only)"),
    "timing.realtime.realtime": (SIM, "`[controller] realtime` as applied (`off` in an unpaced run)"),
    "timing.realtime.scheduler": (SIM, "`fifo` (SCHED_FIFO) or `normal`"),
    "timing.realtime.priority": (SIM, "the loop thread's real-time priority (0: normal)"),
    "timing.realtime.memory_locked": (SIM, "the process's memory locked (`mlockall`)"),
    "timing.realtime.cpu": (SIM, "the loop's own core (null: not pinned)"),
    "timing.realtime.helper_cpus": (SIM, "the MPC process's cores (null: not pinned)"),
    "timing.realtime.notes": (SIM, "the steps the system refused, in words"),
    "wall_time_s": (SIM, "wall time of the simulation, s"),
    "counts": (SERVE, "datagrams and ticks: `received`, `accepted`, `malformed`, "
               "`bad_checksum`, `sensor_invalid`, `implausible`, `duplicated`, "
               "`out_of_order`, `late`, `clock_relocks`, `parked`, `sent`, `send_errors`"),
    "counts.<reason>": (SERVE, "a count"),
    "deadlines": (SERVE, "timing of the setpoint ticks and of the controller"),
    "deadlines.setpoint_period_ms": (SERVE, "setpoint period, ms"),
    "deadlines.control_period_ms": (SERVE, "control period, ms"),
    "deadlines.tick_late_p50_ms": (SERVE, "how late the setpoint ticks woke after their "
                                          "period began (monotonic clock), median, ms"),
    "deadlines.tick_late_p99_ms": (SERVE, "99th percentile, ms"),
    "deadlines.tick_late_max_ms": (SERVE, "largest, ms"),
    "deadlines.setpoint_deadline_misses": (SERVE, "setpoints not sent before the next "
                                                  "period began: `late_sends` + "
                                                  "`skipped_periods`"),
    "deadlines.late_sends": (SERVE, "setpoints sent after the next period began"),
    "deadlines.skipped_periods": (SERVE, "periods skipped by a loop two periods behind "
                                         "or more (it does not burst to catch up)"),
    "deadlines.send_interval_p50_ms": (SERVE, "interval between setpoints sent, median, ms"),
    "deadlines.send_interval_p99_ms": (SERVE, "99th percentile, ms"),
    "deadlines.send_interval_max_ms": (SERVE, "largest, ms"),
    "deadlines.send_jitter_p99_ms": (SERVE, "|interval - period|, 99th percentile, ms"),
    "deadlines.control_p50_ms": (SERVE, "controller compute per tick, median, ms"),
    "deadlines.control_p99_ms": (SERVE, "99th percentile, ms"),
    "deadlines.mpc_overruns": (SERVE, "MPC jobs longer than their period"),
    "deadlines.mpc_skipped": (SERVE, "MPC ticks whose plan was not ready (the last one stayed)"),
    "deadlines.realtime": (SERVE, "the loop's real-time set-up, as `timing.realtime` of "
                                  "`simulate`"),
    "deadlines.realtime.realtime": (SERVE, "as `timing.realtime.realtime`"),
    "deadlines.realtime.scheduler": (SERVE, "as `timing.realtime.scheduler`"),
    "deadlines.realtime.priority": (SERVE, "as `timing.realtime.priority`"),
    "deadlines.realtime.memory_locked": (SERVE, "as `timing.realtime.memory_locked`"),
    "deadlines.realtime.cpu": (SERVE, "as `timing.realtime.cpu`"),
    "deadlines.realtime.helper_cpus": (SERVE, "as `timing.realtime.helper_cpus`"),
    "deadlines.realtime.notes": (SERVE, "as `timing.realtime.notes`"),
    "deadlines.control_max_ms": (SERVE, "largest, ms"),
    "deadlines.control_deadline_misses": (SERVE, "ticks longer than the control period"),
    "stopped_by": (SERVE, "`duration`, `SIGINT`, `SIGTERM`, or `mpc_process_died` (the MPC's "
                          "process ended under the service: the legs were parked at mid-stroke "
                          "first)"),
    "error": (SERVE, "the MPC's process's end, one line, when `stopped_by` is "
                     "`mpc_process_died`"),
}

#: a field with the layout of another: every field below it is documented there
SAME_AS = {
    "summary": "setpoints.summary",
    "setpoints.violations": "violations",
    "setpoints.margins": "margins",
    "setpoints.gate_residual": "residual",
    "transition.residual": "residual",
    "baseline.residual": "residual",
    "baseline.within_spec_pct": "within_spec_pct",
    "baseline.violations": "violations",
    "clairvoyant.residual": "residual",
    "clairvoyant.within_spec_pct": "within_spec_pct",
    "clairvoyant.violations": "violations",
    "reactive.residual": "residual",
    "reactive.within_spec_pct": "within_spec_pct",
    "reactive.violations": "violations",
}

#: fields whose members are the keys of another table (documented in keys.md)
OPEN_TABLES = {"platform": "geometry.TOML_KEYS", "controller": "problem.PROBLEM_KEYS"}


def pattern(path: str) -> str:
    """The field pattern of one concrete path (``residual.z_mm.rms`` -> ``residual.<dof>.rms``)."""
    for name, like in SAME_AS.items():
        if path == name or path.startswith(name + ".") or path.startswith(name + "["):
            path = like + path[len(name):]
            break
    parts = path.split(".")
    out = []
    for i, p in enumerate(parts):
        if p in DOFS:
            p = "<dof>"
        elif out and out[-1].rstrip("[]") == "margins" and p in LIMITS:
            p = "<limit>"
        elif out and out[-1] in ("fallback_reasons", "counts"):
            p = "<reason>"
        out.append(p)
    return ".".join(out)


def undocumented(report: dict) -> list[str]:
    """The field patterns of ``report`` that :data:`REPORT_FIELDS` lacks."""
    from stewart_plan.geometry import TOML_KEYS
    from stewart_plan.problem import PROBLEM_KEYS
    open_keys = {"platform": set(TOML_KEYS) | {"fingerprint"},
                 "controller": set(PROBLEM_KEYS["controller"])}
    found: set[str] = set()

    def walk(obj, path):
        if isinstance(obj, dict):
            for k, v in obj.items():
                walk(v, f"{path}.{k}" if path else str(k))
        elif isinstance(obj, list):
            for v in obj:
                walk(v, path + "[]")
        if path:
            found.add(pattern(path))
    walk(report, "")
    missing = []
    parents = {f.rsplit(".", 1)[0] for f in REPORT_FIELDS if "." in f}
    parents |= {p.rsplit(".", 1)[0] for p in list(parents) if "." in p}
    for f in sorted(found):
        if f in REPORT_FIELDS or f.rstrip("[]") in REPORT_FIELDS or f + "[]" in REPORT_FIELDS \
                or f in parents:
            continue
        top, _, rest = f.partition(".")
        key = re.split(r"[.\[]", rest)[0] if rest else ""
        if top in open_keys and key in open_keys[top]:
            continue
        if top == "controller" and key and f"controller.{key}" not in REPORT_FIELDS \
                and key in open_keys["controller"]:
            continue
        missing.append(f)
    return missing


def _cell(text) -> str:
    s = str(text).replace("|", "\\|")
    if not s.startswith("`"):
        s = s.replace("<", "&lt;")
    return s if s else "–"


def render_report() -> str:
    """The whole of docs/report.md."""
    lines = ["# `report.json`", "",
             "<!-- generated by docs/make_output_reference.py; edit its REPORT_FIELDS, then "
             "run python docs/make_output_reference.py --write -->", "",
             "Every field of the `report.json` that `run`, `plan`, `smooth`, `check --json`, "
             "`simulate` and `serve` write. `<dof>` is one of "
             + ", ".join(f"`{d}`" for d in DOFS) + " (upper pose − reference, mm or deg); "
             "`<limit>` one of " + ", ".join(f"`{x}`" for x in LIMITS) + "; `[]` an element "
             "of a list. Numbers are in the unit their name carries. A field that does not "
             "apply is absent, except `residual` and `solver`, which are null in a plain "
             "`check` report. A field marked \"as `x`\" has the layout of `x`.", "",
             "Details a program reading it must allow for: a `singularity` violation has "
             "`\"leg\": null`; `limits.stroke_mm` is a pair and `limits.joint_limit_deg` an "
             "object; when exact inversion already keeps every limit no problem is solved and "
             "`solver.status` is `\"reference_feasible\"` with 0 iterations and 0 s.", "",
             "| field | written by | meaning |", "|---|---|---|"]
    for f, (who, meaning) in REPORT_FIELDS.items():
        lines.append(f"| `{f}` | {who} | {_cell(meaning)} |")
    lines += ["", "`workspace.json` (`stewart-plan workspace --json`), `rao.json` "
              "(`stewart-plan rao`) and `operability.json` (`stewart-plan operability`) are "
              "described with their columns in [columns.md](columns.md)."]
    return "\n".join(lines).rstrip() + "\n"


def column_sets() -> list[tuple[str, str, list[str], str]]:
    """(file, written by, columns, notes) of every CSV the package writes, from its code."""
    from stewart_plan.bem.table import COLUMNS as RAO_COLUMNS
    from stewart_plan.export import csv_header
    from stewart_plan.feasibility.pose_rates import PLAN_RATE_COLUMNS
    from stewart_plan.files import POSE_COLUMNS
    from stewart_plan.operability.outputs import CELL_COLUMNS, RECORD_COLUMNS
    from stewart_plan.tool_point import TOOL_COLUMNS
    poses = ["t_s"] + list(POSE_COLUMNS) + ["base_" + c for c in POSE_COLUMNS] + \
        [f"D{i}_mm" for i in range(1, 7)]
    sim = poses + list(PLAN_RATE_COLUMNS)
    plan = poses + [f"F{i}_N" for i in range(1, 7)] + [f"P{i}_W" for i in range(1, 7)] + \
        list(PLAN_RATE_COLUMNS)
    return [
        ("plan.csv", "plan, run", plan,
         "One row per knot: the upper world pose, the lower (base) pose with the prefix "
         "`base_`, the six strokes, the six actuator forces (N, positive pushing the joints "
         "apart) and powers (force × leg speed, W) with the problem's `[payload]`; with "
         "`[reference] tool_point_m` three more columns follow, the tool point in the world ("
         + ", ".join(f"`{c}`" for c in TOOL_COLUMNS) + "); last, the plan's exact pose "
         "rates and accelerations at the knot, the upper's (`x_m_s` … `rz_deg_s`, "
         "`x_m_s2` … `rz_deg_s2`: m/s, deg/s, m/s², deg/s²) then the base's (`base_x_m_s` "
         "… `base_rz_deg_s2`). `stewart-plan check plan.csv` reads its poses with those "
         "rates, refuses a file whose strokes are not its poses' on the platform checked "
         "against (a plan of another platform: give `--platform PROBLEM.toml`), and "
         "ignores the forces, powers and the tool point; `stewart-plan smooth plan.csv` "
         "reads it back, and `stewart-plan check setpoints.csv --base plan.csv` checks "
         "the exported setpoints on the plan's base motion (setpoints more than 1 mm "
         "from the plan's strokes at a knot are refused as another plan's)."),
        ("setpoints.csv", "run, smooth", csv_header("mm"),
         "One row per controller tick (1 kHz by default): stroke, speed, acceleration of each "
         "leg. `t_s` is the problem's time: compensation starts at 0, the homing move from "
         "mid-stroke takes negative times, the parking move follows the horizon. With "
         "`[export] units = \"m\"`: " + ", ".join(f"`{c}`" for c in csv_header("m")[1:2]
                                                  + csv_header("m")[7:8]
                                                  + csv_header("m")[13:14]) + " …"),
        ("simulate.csv", "simulate", sim,
         "On the planner's knot grid: the applied upper pose, the true base pose, the "
         "strokes; with `[reference] tool_point_m` three more columns follow, the tool "
         "point in the world under the applied pose ("
         + ", ".join(f"`{c}`" for c in TOOL_COLUMNS) + "); last, the applied pose's "
         "exact rates and accelerations at the knot, from the legs' speeds and "
         "accelerations of the applied setpoints, then the base's, named as in "
         "`plan.csv` (`x_m_s` … `base_rz_deg_s2`): `stewart-plan check simulate.csv "
         "--platform PROBLEM.toml` reads them and gives the margins of simulate's own "
         "check."),
        ("serve_log.csv", "serve", ["wall_s", "direction", "verdict", "datagram"],
         "Every datagram, with the time since the control loop started, s (negative for "
         "one that arrived while the service was starting): `direction` `rx` (received), "
         "`tx` (sent) or `park` (a tick that parked for silence); `verdict` of a received "
         "one `ok`, `malformed`, `bad_checksum`, `sensor_invalid`, `implausible`, "
         "`duplicated`, `out_of_order` or `late`; the datagram's text, quoted (an em3000 "
         "telegram in hex)."),
        ("operability.csv", "operability", list(RECORD_COLUMNS),
         "One row per record. `rms_<dof>`, `max_<dof>`: upper pose − reference, mm or deg. "
         "`usage_<limit>`: the largest fraction of the limit used (`1 − margin/bound`; the "
         "stroke as the largest excursion from mid-stroke over half the stroke), 1 = at the "
         "limit. `required_<limit>`: the share of the limit the exact inversion of the "
         "record's reference over its base demands (the sizing of `stewart-plan size`; the "
         "stroke's as its excursion from mid-stroke), `binds_first` the limit of the largest "
         "share. `feasible` is 1 or 0; a failed record has empty numbers."),
        ("operability_table.csv", "operability", list(CELL_COLUMNS),
         "One row per cell (Hs × Tp × heading): the mean over its seeds, with `records`, "
         "`failed` and `feasible_pct`; `required_<limit>` the largest over its seeds and "
         "`binds_first` the limit of the largest: what the actuators must carry in that "
         "sea state."),
        ("rao.csv", "rao", list(RAO_COLUMNS),
         "Amplitude (m/m for x, y, z; deg/m for rx, ry, rz) and phase (deg, lead over the "
         "wave elevation at the vessel frame's origin) of the centre of gravity's motion, "
         "rows grouped by increasing heading, every heading over the same periods; readable "
         "as a `[base] rao_file`. A table computed at a forward speed (`[rao] "
         "forward_speed_m_s`) has a first column `forward_speed_m_s` (the speed, on every "
         "row); its rows are still wave periods, and its phases are leads over the "
         "elevation the moving vessel meets, a cos(ω_e t + ε), ω_e = ω − k U cos β signed."),
    ]


def render_columns() -> str:
    """The whole of docs/columns.md."""
    lines = ["# Output files and their columns", "",
             "<!-- generated by docs/make_output_reference.py from the code that writes the "
             "files; run python docs/make_output_reference.py --write after changing it -->",
             "",
             "Every file is written to a temporary name and renamed, inside a staged output "
             "folder with a `manifest.json` (see the [README](../README.md#output-files)). "
             "CSV files have one header row; units are in the column names; legs are "
             "numbered 1..6.", "", "## CSV files", ""]
    for name, who, cols, notes in column_sets():
        lines += [f"### `{name}` ({who})", "", notes, "", "```", ",".join(cols), "```", ""]
    lines += [
        "## Other files", "",
        "| file | written by | contents |", "|---|---|---|",
        "| `report.json` | run, plan, smooth, check --json, simulate, serve | every field in "
        "[report.md](report.md) |",
        "| `setpoints.json` | run, smooth | metadata: platform and fingerprint, limits "
        "(unit-named keys), controller rate, sample count, time span, phases (homing, "
        "compensation, parking), knot errors and ruckig lateness, the checks and residuals |",
        "| `setpoints.npz` | run, smooth | the setpoint arrays in SI (`t_s`, `stroke_m`, "
        "`velocity_m_s`, `acceleration_m_s2`, `jerk_m_s3`, `phase`, knot data) plus "
        "`metadata_json` |",
        "| `setpoints.h` | run, smooth | C header for a microcontroller: `SP_N_SAMPLES`, "
        "`SP_N_LEGS`, `SP_RATE_HZ`, `SP_T0_S`, the phase indices, and the tables "
        "`sp_stroke_<u>[SP_N_SAMPLES][SP_N_LEGS]` and `sp_speed_<u>_s[…]`; `float` in mm (or "
        "m), or `int32_t` micrometres with `[export] c_type = \"int32\"` |",
        "| `workspace.json` | workspace --json | `vertical_range_mm: [lo, hi]` and "
        "`envelope[model][dof] = {\"+\": a, \"-\": b}` for `paper` and `hardware` (x, y, z in "
        "mm; rx, ry, rz in deg): the largest base displacement from rest, along that single "
        "DOF and sign, that the upper platform held at home fully cancels with every limit "
        "kept |",
        "| `rao.json` | rao | the hull, mass properties, hydrostatics (displacement, centre "
        "of buoyancy, waterplane, BM and GM, stiffness), natural periods in heave, roll and "
        "pitch, `reference_point_m`, `headings_mirrored_deg`, and the BEM run (panels, time, "
        "cache, fingerprint); at a forward speed `forward_speed` (`speed_m_s`, the model, "
        "`tau_max` = U ω_e / g, `encounter_omega_rad_s` per heading and period) |",
        "| `operability.json` | operability | `operability_pct`, `by_heading_pct`, the "
        "formula, the status counts, the scatter's coverage, `binds_first_cells` (how "
        "many sea states each limit binds first in) and the problem's "
        "`tool_point_m` (when it has one: the records are measured there) |",
        "| `size.json` | size | `limits`: one entry per limit, named as in report.json "
        "(`stroke_max`, `stroke_min`, `psi`, `gamma`, `speed`, `accel`, `jerk`, "
        "`singularity`, `push_force`, `pull_force`, `leg_power`, `total_power`; `tilt` "
        "under the hardware joint model), each with `required` (the peak of exact "
        "inversion; the lowest value for `stroke_min` and `singularity`), `planned` (the "
        "plan's), `limit` (null: not set), `unit`, `leg` (null for `total_power` and "
        "`singularity`), `t_s`, `margin`, `usage` (1 = at the limit), their `planned_` "
        "twins, `per_leg` peaks, the leg power's `rms` and the total power's `mean`; "
        "`binds_first` (exact inversion) and `binds_first_planned`; the plan's status |",
        "| `records/<cell>_<seed>.json` | operability | one record, written as it finishes "
        "(e.g. `hs1.5_tp8_hd180_0.json`), with its `status` and `message` |",
        "| `manifest.json` | every command that writes a folder | the files of the last "
        "complete run |",
        "| `stewart_ik.{c,h}`, `stewart_ik_eval.{c,h}`, `main.c`, `README.txt` | codegen | "
        "the C inverse kinematics ([README](../README.md#stewart-plan-codegen)) |",
        "| `*.png` | run, check -o, workspace -o, simulate, rao, operability, size | figures, "
        "axes "
        "labelled with units, limits drawn |",
    ]
    return "\n".join(lines).rstrip() + "\n"


def main(argv: list[str]) -> int:
    """Print both pages; ``--write`` writes them, ``--check`` checks them."""
    sys.path.insert(0, str(DOCS))
    from doc_block import publish_page
    return max(publish_page(render_report(), REPORT_PAGE, argv, "make_output_reference.py"),
               publish_page(render_columns(), COLUMNS_PAGE, argv, "make_output_reference.py"))


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

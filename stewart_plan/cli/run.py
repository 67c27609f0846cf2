"""``stewart-plan run [PROBLEM.toml] [-o OUTDIR]``: the main job.

Plan -> smooth (ruckig) -> check -> export -> figures.  Without PROBLEM it runs the
built-in default: the paper's platform on a model-scale sea state it fully
compensates.  Exit 0: compensated and every limit kept; 1: partial compensation, a
limit broken, the solver not converged, setpoints lagging the plan (unless
--allow-lag), or export refused; 2: bad input."""
from __future__ import annotations

from .common import add_out_and_duration


def register(sub) -> None:
    p = sub.add_parser("run", help="plan, smooth, check, export and plot (the main job)",
                       description=__doc__)
    p.add_argument("problem", nargs="?", default=None,
                   help="problem file (TOML); default: the built-in model-scale sea state")
    add_out_and_duration(p, "run")
    p.add_argument("--allow-violations", action="store_true",
                   help="export setpoints even when they break a limit")
    p.add_argument("--allow-lag", action="store_true",
                   help="exit 0 even when the setpoints lag the plan beyond the tolerance "
                        "(0.1 mm of stroke, 10 ms)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    from ..pipeline import PLAN_OUTPUTS, SETPOINT_OUTPUTS
    p.set_defaults(func=run, stale_outputs=PLAN_OUTPUTS + SETPOINT_OUTPUTS)


def run(args) -> int:
    from ..files import check_output_dir
    from ..pipeline import run_problem, summary_text
    from . import load_problem_arg
    problem = load_problem_arg(args.problem, args.duration)
    check_output_dir(args.out, key="-o/--out")
    res = run_problem(problem, args.out, allow_violations=args.allow_violations,
                      figures=not args.no_figures, progress=not args.quiet,
                      allow_lag=args.allow_lag)
    if not args.quiet and res.setpoints is None:
        print(summary_text(res.plan, files=dict(res.files.items()),
                           extra=[f"SMOOTHING FAILED: {res.smoothing_error}",
                                  "EXPORT REFUSED: no setpoints were made (see report.json)"]))
    elif not args.quiet:
        sp = res.setpoints
        g = res.gate_residual
        extra = [f"setpoints: {sp.t.size} samples at {problem.smoothing.rate_hz:g} Hz, "
                 f"t = {sp.t[0]:.3f} .. {sp.t[-1]:.3f} s; "
                 + ("every limit kept" if res.setpoint_check.feasible else
                    f"{len(res.setpoint_check.violations)} limit violation(s)"),
                 "upper pose the setpoints produce (FK at the controller rate) - reference: "
                 + ", ".join(f"{k} max {v['max']:.4g}" for k, v in g.to_report().items())]
        tr = res.tracking
        extra.append(
            ("setpoints follow the plan" if tr.follows_plan else "SETPOINTS LAG THE PLAN")
            + f": strokes within {tr.max_stroke_error * 1e3:.3g} mm of it at every knot "
              f"(tolerance {tr.stroke_tolerance * 1e3:g} mm), ruckig "
            + ("on time" if tr.late_knots == 0 else
               f"late at {tr.late_knots} knots by up to {1e3 * tr.max_lateness_s:.3g} ms")
            + ("" if tr.follows_plan or not args.allow_lag else " (allowed: --allow-lag)"))
        if not res.files.setpoints_exported:
            extra.append("EXPORT REFUSED: the setpoints break a limit (see report.json); "
                         "use --allow-violations to export anyway")
        print(summary_text(res.plan, files={k: v for k, v in res.files.items()
                                            if not k.endswith(".png")} |
                           {"figures": f"{len(res.files.figures)} PNG in {args.out}"},
                           extra=extra))
    return res.exit_code

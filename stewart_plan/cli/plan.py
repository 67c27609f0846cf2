"""``stewart-plan plan PROBLEM.toml -o OUTDIR``: plan the upper platform, write plan.csv
and report.json.  Exit 0: the reference is met everywhere within every limit; 1: only
partial compensation was possible (the report says which DOFs, when and how much);
2: bad input."""
from __future__ import annotations

from .common import add_out_and_duration


def register(sub) -> None:
    p = sub.add_parser("plan", help="plan a motion-compensation path (plan.csv, report.json)",
                       description=__doc__)
    p.add_argument("problem", help="problem file (TOML, see the README)")
    add_out_and_duration(p, "plan")
    p.add_argument("--no-baseline", action="store_true",
                   help="skip the clipping baseline comparison")
    p.add_argument("--quiet", action="store_true", help="print only errors")
    from ..pipeline import PLAN_OUTPUTS
    p.set_defaults(func=run, stale_outputs=PLAN_OUTPUTS)


def run(args) -> int:
    from ..files import check_output_dir, staged_output
    from ..pipeline import plan_problem, summary_text, write_plan
    from . import load_problem_arg
    problem = load_problem_arg(args.problem, args.duration)
    check_output_dir(args.out, key="-o/--out")
    result = plan_problem(problem, with_baseline=not args.no_baseline,
                          progress=not args.quiet)
    with staged_output(args.out, args.stale_outputs) as stage:  # never a mix of two runs
        files = stage.final_paths(write_plan(result, stage.path))
    if not args.quiet:
        print(summary_text(result, files=files))
    return result.exit_code

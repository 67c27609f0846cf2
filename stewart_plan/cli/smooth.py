"""``stewart-plan smooth PLAN.csv -o DIR``: jerk-limited setpoints from a plan file.

Reads a ``plan.csv`` (docs/design.md §6), checks that it was made for this platform (its
strokes must match the inverse kinematics of its poses), smooths the legs with ruckig
at the controller rate, checks the setpoints (as ``run`` does: the joint angles and the
forces at every tick, through the forward kinematics on the plan's base poses; the
forces with the ``[payload]`` of the --platform file) and exports them.  Exit 0: exported,
every limit kept; 1: a limit is broken (export refused unless --allow-violations; a
plan whose knot speeds or accelerations break the limits gives no setpoints at all, and
report.json holds the plan's check); 2: bad input."""
from __future__ import annotations




def register(sub) -> None:
    p = sub.add_parser("smooth", help="ruckig setpoints from a plan.csv, checked and exported",
                       description=__doc__)
    p.add_argument("plan", help="plan.csv written by `stewart-plan plan` or `run`")
    p.add_argument("--platform", default=None,
                   help="platform TOML (default: the paper's); its [payload] and "
                        "[environment] give the forces' load")
    p.add_argument("-o", "--out", default="out", help="output folder (default: out)")
    p.add_argument("--rate-hz", type=float, default=1000.0,
                   help="controller rate, Hz; must fit the knot period (default 1000)")
    p.add_argument("--export-rate-hz", type=float, default=None,
                   help="rate of the exported files; must divide the controller rate")
    p.add_argument("--units", choices=("mm", "m"), default="mm")
    p.add_argument("--formats", default="csv,json,npz,h",
                   help="comma-separated subset of csv,json,npz,h")
    p.add_argument("--no-homing", action="store_true")
    p.add_argument("--no-parking", action="store_true")
    p.add_argument("--allow-violations", action="store_true",
                   help="export setpoints even when they break a limit")
    from ..pipeline import SETPOINT_OUTPUTS
    p.set_defaults(func=run, stale_outputs=SETPOINT_OUTPUTS + ('report.json',))


def run(args) -> int:
    from ..errors import input_error
    from ..files import check_output_dir, staged_output
    from .common import platform_of
    from ..plan_file import smooth_plan_file
    platform = platform_of(args)
    formats = tuple(f.strip() for f in args.formats.split(",") if f.strip())
    bad = [f for f in formats if f not in ("csv", "json", "npz", "h")]
    if bad or not formats:
        raise input_error(f"unknown format(s) {bad}; expected a subset of csv,json,npz,h",
                          key="--formats")
    from ..bounds import check
    check(args.rate_hz, "smoothing", "rate_hz", label="--rate-hz", unit="Hz")
    if args.export_rate_hz is not None:
        check(args.export_rate_hz, "export", "rate_hz", label="--export-rate-hz", unit="Hz")
    check_output_dir(args.out, key="-o/--out")
    dynamics = None
    if args.platform:        # its [payload] and [environment] give the forces' load
        from .common import dynamics_of_file
        dynamics = dynamics_of_file(args.platform, platform)
    with staged_output(args.out, args.stale_outputs) as stage:  # never a mix of two runs
        res = smooth_plan_file(args.plan, platform, stage.path, rate_hz=args.rate_hz,
                               export_rate_hz=args.export_rate_hz, units=args.units,
                               formats=formats, homing=not args.no_homing,
                               parking=not args.no_parking,
                               allow_violations=args.allow_violations, dynamics=dynamics,
                               keys=("--rate-hz", "--export-rate-hz"))
    files = res.files.in_folder(stage.final)
    print(res.check.table())
    print()
    if res.unreachable is not None:
        print(f"SMOOTHING FAILED: {res.unreachable}")
        print("EXPORT REFUSED: no setpoints were made (see report.json)")
        print(f"  report           {files.report_json}")
    elif res.exported:
        print("exported:")
        for k, v in files.items():
            print(f"  {k:<16} {v}")
    else:
        print("EXPORT REFUSED: the setpoints break a limit (see report.json); use "
              "--allow-violations to export anyway")
        print(f"  report           {files.report_json}")
    return res.exit_code

"""``stewart-plan check``: verify a motion (poses or leg setpoints) against every limit.

::

    stewart-plan check MOTION.csv [--platform P.toml] [--joint-model paper|hardware]
                       [--json OUT.json] [-o DIR] [--base BASE.csv]

The CSV holds either poses (``t_s`` + ``x_m … rz_deg`` [+ ``base_x_m …``]) or leg
setpoints (``t_s`` + ``D1_mm … D6_mm`` [+ ``v1_mm_s …``, ``a1_mm_s2 …``] [+ the base's
motion as ``base_x_m …``, or ``--base BASE.csv``]); which one is detected from its
columns.  Leg setpoints with the base's motion are checked in full: the forward
kinematics gives the upper poses.  The forces take the ``[payload]`` and
``[environment]`` of the ``--platform`` file.  Prints a table of margins and violations; ``--json`` writes
``report.json`` (docs/design.md §6; ``-``: to standard output, the table then to standard
error), ``-o DIR`` the leg-quantity plots.  Exit 0 feasible, 1 a limit is violated, 2 bad
input.  A limit the motion cannot show (a rate of too few samples, the joint angles of
setpoints) is "not checked", and the verdict names it.  Everything is read, validated and
computed before
any file is written, so bad input leaves no partial output.
"""
from __future__ import annotations


from ..geometry import JOINT_MODELS
from .common import (add_platform_option, check_destinations, platform_of, text_out,
                     write_plots_and_json)




def register(subparsers) -> None:
    p = subparsers.add_parser(
        "check", help="verify a motion (poses or leg setpoints) against every limit",
        description="Check a motion against every limit (stroke, joint angles, actuator "
                    "speed/acceleration/jerk, singularity guard). MOTION.csv holds poses "
                    "(t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg and optional base_-prefixed lower "
                    "pose; absent = base at rest) or leg setpoints (t_s,D1_mm..D6_mm, optional "
                    "v1_mm_s.., a1_mm_s2.., and the base's motion as base_x_m.. columns or "
                    "--base). Forces and powers take the [payload] of the --platform file. "
                    "Exit 0 feasible, 1 violated, 2 bad input.")
    p.add_argument("motion", metavar="MOTION.csv", help="the motion to check")
    add_platform_option(p)
    p.add_argument("--joint-model", choices=JOINT_MODELS, default=None,
                   help="joint-limit model (default: the platform file's, else 'paper')")
    p.add_argument("--json", metavar="OUT.json",
                   help="write the report as JSON ('-': to standard output, the table then "
                        "to standard error)")
    p.add_argument("-o", "--outdir", metavar="DIR", help="write PNG plots of the leg quantities")
    p.add_argument("--base", metavar="BASE.csv",
                   help="leg setpoints only: the base's motion (t_s,x_m,y_m,z_m,rx_deg,"
                        "ry_deg,rz_deg, covering the setpoints' times); the upper poses then "
                        "follow by forward kinematics and every limit is checked")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..feasibility import check_csv

    platform = platform_of(args)
    if args.joint_model:
        platform = platform.with_joint_model(args.joint_model)
    check_destinations(args, "the JSON report")
    dynamics = None
    if args.platform:        # its [payload] and [environment] give the forces' load
        from .common import dynamics_of_file
        dynamics = dynamics_of_file(args.platform, platform)
    if args.base is not None and not args.base.strip():
        from ..errors import input_error
        raise input_error("expected a base CSV file name, got an empty string", key="--base")
    report = check_csv(args.motion, platform, dynamics=dynamics, base=args.base)
    print(report.table(), file=text_out(args))

    def plot(outdir):
        from ..plots.legs import decimation_note, plot_leg_quantities
        files = plot_leg_quantities(report, outdir)
        note = decimation_note(report.trajectory.t.size)
        if note:
            print(f"plots {note}")
        return files
    # the JSON document of a long motion's many violations only when it is written
    write_plots_and_json(args, plot, report.to_dict() if args.json is not None else None)
    return 0 if report.feasible else 1

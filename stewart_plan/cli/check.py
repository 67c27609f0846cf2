"""``stewart-plan check``: verify a motion (poses or leg setpoints) against every limit.

::

    stewart-plan check MOTION.csv [--platform P.toml] [--joint-model paper|hardware]
                       [--tool-point-m X,Y,Z] [--json OUT.json] [-o DIR] [--base BASE.csv]

The CSV holds either poses (``t_s`` + ``x_m … rz_deg`` [+ ``base_x_m …``]) or leg
setpoints (``t_s`` + ``D1_mm … D6_mm`` [+ ``v1_mm_s …``, ``a1_mm_s2 …``] [+ the base's
motion as ``base_x_m …``, or ``--base BASE.csv``]); which one is detected from its
columns.  Leg setpoints with the base's motion are checked in full: the forward
kinematics gives the upper poses.  The forces take the ``[payload]`` and
``[environment]`` of the ``--platform`` file.  Prints a table of margins and violations; ``--json`` writes
``report.json`` (docs/design.md §6; ``-``: to standard output, the table then to standard
error), ``-o DIR`` the leg-quantity plots.  Exit 0 feasible, 1 a limit is violated, 2 bad
input.  A limit the motion cannot show (a rate of too few samples, the joint angles of
setpoints without the base's motion) is "not checked", and the verdict names it.  With
``--base`` a plan.csv, the setpoints of a run are checked in full over the plan's
horizon, and its homing and parking by their leg limits.  Everything is read, validated and
computed before
any file is written, so bad input leaves no partial output.

With a tool point (``--tool-point-m``, else ``[reference] tool_point_m`` of the
``--platform`` file) the report's ``residual`` is that point's pose against holding it
where it is at the first sample (a pose CSV only).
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
    p.add_argument("--tool-point-m", metavar="X,Y,Z", default=None,
                   help="a point of the upper platform (m, from the centre of its joint "
                        "plane; default: the --platform file's [reference] tool_point_m): "
                        "report its residual against holding it where it is at the first "
                        "sample (pose CSVs)")
    p.add_argument("--json", metavar="OUT.json",
                   help="write the report as JSON ('-': to standard output, the table then "
                        "to standard error)")
    p.add_argument("-o", "--outdir", metavar="DIR", help="write PNG plots of the leg quantities")
    p.add_argument("--base", metavar="BASE.csv",
                   help="leg setpoints only: the base's motion (t_s,x_m,y_m,z_m,rx_deg,"
                        "ry_deg,rz_deg, or the plan.csv the setpoints came from); the upper "
                        "poses then follow by forward kinematics and every limit is checked "
                        "where it is given (a run's homing and parking lie outside its plan)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..feasibility import check_csv

    platform = platform_of(args)
    if args.joint_model:
        platform = platform.with_joint_model(args.joint_model)
    tool = _tool_point(args)
    check_destinations(args, "the JSON report")
    dynamics = None
    if args.platform:        # its [payload] and [environment] give the forces' load
        from .common import dynamics_of_file
        dynamics = dynamics_of_file(args.platform, platform)
    if args.base is not None and not args.base.strip():
        from ..errors import input_error
        raise input_error("expected a base CSV file name, got an empty string", key="--base")
    report = check_csv(args.motion, platform, dynamics=dynamics, base=args.base)
    if args.tool_point_m is None and report.trajectory.kind != "poses":
        tool = None      # the --platform file's tool point is for pose CSVs
    extra = _tool_residual(args.motion, report, tool) if tool is not None else None
    print(report.table(), file=text_out(args))
    if extra is not None:
        print(_residual_table(extra), file=text_out(args))

    def plot(outdir):
        from ..plots.legs import decimation_note, plot_leg_quantities
        files = plot_leg_quantities(report, outdir)
        note = decimation_note(report.trajectory.t.size)
        if note:
            print(f"plots {note}")
        return files
    # the JSON document of a long motion's many violations only when it is written
    write_plots_and_json(args, plot, report.to_dict(extra) if args.json is not None else None)
    return 0 if report.feasible else 1


def _tool_point(args):
    """The tool point (3,) m of ``--tool-point-m``, else of the ``--platform`` file's
    ``[reference] tool_point_m`` (used for a pose CSV only), else None."""
    from ..errors import input_error
    from ..tool_point import tool_point_of
    if args.tool_point_m is not None:
        try:
            v = [float(x) for x in args.tool_point_m.split(",")]
        except ValueError:
            v = None
        if v is None or len(v) != 3:
            raise input_error(f"expected X,Y,Z in m, got {args.tool_point_m!r}",
                              key="--tool-point-m")
        return tool_point_of(v, "--tool-point-m")
    if args.platform:
        from ..files import load_toml
        from ..keys import REFERENCE
        ref = load_toml(args.platform).get("reference", {})
        if isinstance(ref, dict) and "tool_point_m" in ref:
            return tool_point_of(REFERENCE["tool_point_m"].read(ref, args.platform),
                                 "[reference] tool_point_m", args.platform)
    return None


def _tool_residual(path, report, tool) -> dict:
    """``report.json``'s ``residual`` (and ``tool_point_m``) at the tool point: its pose
    against holding the pose it has at the first sample."""
    import numpy as np

    from ..errors import input_error
    from ..feasibility import load_motion_csv
    from ..planner import residual_stats
    from ..tool_point import tool_residual
    if report.trajectory.kind != "poses":
        raise input_error("the residual at a tool point needs poses (x_m ... rz_deg), "
                          "not leg setpoints", path, key="--tool-point-m")
    t, upper, _ = load_motion_csv(path)
    held = np.tile(tool_residual(upper[:1], np.zeros((1, 6)), tool), (t.size, 1))
    res = residual_stats(t, tool_residual(upper, held, tool))
    return {"residual": res.to_report(), "tool_point_m": [float(v) for v in tool]}


def _residual_table(extra: dict) -> str:
    x, y, z = extra["tool_point_m"]
    lines = [f"tool point ({x:g}, {y:g}, {z:g}) m against its pose at the first sample:",
             f"  {'residual':<10} {'RMS':>10} {'max':>10}"]
    for key, d in extra["residual"].items():
        lines.append(f"  {key:<10} {d['rms']:>10.4f} {d['max']:>10.4f}")
    return "\n".join(lines)

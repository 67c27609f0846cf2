"""``stewart-plan workspace``: vertical range, compensation envelope and workspace plots.

::

    stewart-plan workspace [--platform P.toml] [--json FILE] [-o DIR] [--heights-mm Z,Z,...]

Prints the vertical range of the upper joint plane and the single-DOF compensation
envelope for both joint models (docs/design.md §6); ``--json`` writes ``workspace.json``
atomically (``-``: to standard output, the table then to standard error), ``-o DIR`` the PNG plots (vertical range, x-y regions, orientation
workspace, envelope).  Exit 0, or 2 on bad input; destinations are validated before
any work, so bad input leaves no partial output.
"""
from __future__ import annotations

import math


from ..errors import input_error
from .common import (add_platform_option, check_destinations, platform_of, text_out,
                     write_plots_and_json)




def register(subparsers) -> None:
    p = subparsers.add_parser(
        "workspace", help="vertical range, compensation envelope and workspace plots",
        description="Workspace analysis of a platform: the vertical range of the upper joint "
                    "plane (zero rotation, base at rest, every limit kept), the single-DOF "
                    "compensation envelope (largest base displacement along each DOF that the "
                    "upper platform held at home fully cancels) for both joint models, and "
                    "PNG plots of the per-leg reachable regions and their intersection.")
    add_platform_option(p)
    p.add_argument("--json", metavar="FILE",
                   help="write workspace.json (docs/design.md §6; '-': to standard output, "
                        "the table then to standard error)")
    p.add_argument("-o", "--outdir", metavar="DIR", help="write the workspace PNG plots here")
    p.add_argument("--heights-mm", metavar="Z,Z,...",
                   help="heights of the x-y region plots, mm (default: 15%%, 50%%, 85%% of "
                        "the vertical range)")
    p.set_defaults(func=run)


def _heights(text: str | None) -> list[float] | None:
    """``--heights-mm`` as a list of heights in m (None: the default heights)."""
    if text is None:
        return None
    try:
        zs = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise input_error(f"expected comma-separated numbers, got '{text}'",
                          key="--heights-mm") from None
    if not zs or any(not math.isfinite(z) or z <= 0 or z > 1e5 for z in zs):
        raise input_error(f"expected positive finite heights in mm (at most 1e5), got '{text}'",
                          key="--heights-mm")
    return [z * 1e-3 for z in zs]


def run(args) -> int:
    from ..kinematics import Kinematics
    from ..workspace import format_report, workspace_report

    platform = platform_of(args)
    check_destinations(args, "workspace.json")
    heights = _heights(args.heights_mm)
    kin = Kinematics(platform)
    report = workspace_report(kin)
    print(format_report(report), file=text_out(args))

    def plot(outdir):
        from ..plots.workspace import save_workspace_plots
        return save_workspace_plots(kin, outdir, report, heights=heights)
    write_plots_and_json(args, plot, report)
    return 0

"""``stewart-plan codegen``: self-contained C of a platform's inverse kinematics."""
from __future__ import annotations

import argparse

from ..codegen import generate_c
from ..errors import input_error
from .common import add_platform_option, platform_of




def register(subparsers) -> None:
    p = subparsers.add_parser(
        "codegen", help="write C code of the platform's inverse kinematics",
        description="Write self-contained C (CasADi code generation) of this platform's "
                    "inverse kinematics plus a small main program.  Build it with "
                    "'cc DIR/*.c -lm'; it reads lines of 12 numbers on stdin (upper pose, "
                    "lower pose; m and rad) and prints per line 18 numbers: six leg "
                    "lengths (m), six psi and six gamma (rad).")
    add_platform_option(p, help="platform file (a [platform] table, or a problem file); "
                        "default: the paper's platform")
    p.add_argument("-o", "--output", metavar="DIR", required=True,
                   help="output folder (created if needed)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    platform = platform_of(args)
    from ..files import check_output_dir, staged_output
    if not args.output.strip():
        raise input_error("expected a folder name, got an empty string", key="-o/--output")
    check_output_dir(args.output)
    with staged_output(args.output) as stage:  # never a mix of two runs
        paths = generate_c(platform, stage.path, display_dir=args.output)
    print(f"wrote {len(paths)} files to {args.output} (platform '{platform.name}', "
          f"fingerprint {platform.fingerprint()})")
    print(f"build: cc {args.output}/*.c -lm -o stewart_ik")
    return 0

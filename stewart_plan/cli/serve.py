"""``stewart-plan serve PROBLEM.toml --listen HOST:PORT --send HOST:PORT``: the causal
controller on the wire.  MRU samples in (one UDP datagram each: ASCII
``t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg``, or with --mru-format an MRU's own $PSXN,23,
EM Attitude 3000 or TSS1 telegram), leg setpoints out (one datagram per tick,
``t_s,D1_mm..D6_mm,v1_mm_s..v6_mm_s``, t_s on the MRU's clock).  Bad datagrams
(malformed, bad checksum, sensor-invalid, implausible, duplicated, out of order, late)
are counted and ignored; after
--timeout-s of silence the legs park at mid-stroke.  Stops on SIGINT/SIGTERM or after
--duration; writes OUT/serve_log.csv and OUT/report.json (with a manifest.json).
Should the MPC's process end under it, the legs park at mid-stroke and it stops.
Exit 0 when every sent setpoint kept the limits, 1 otherwise or when the MPC's process
ended, 2 bad input, 130/143 on SIGINT/SIGTERM."""
from __future__ import annotations

import sys


def register(sub) -> None:
    p = sub.add_parser("serve", help="stream the causal controller over UDP", description=__doc__)
    p.add_argument("problem", help="problem file (TOML): platform, reference, [controller]")
    p.add_argument("--listen", required=True, metavar="HOST:PORT", help="where MRU samples arrive")
    p.add_argument("--send", required=True, metavar="HOST:PORT", help="where setpoints go")
    p.add_argument("--rate-hz", type=float, default=100.0, help="setpoint rate (default 100)")
    p.add_argument("--timeout-s", type=float, default=0.5,
                   help="park at mid-stroke after this much silence (default 0.5)")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S s")
    from ..keys import MRU_FORMATS
    p.add_argument("--mru-format", choices=MRU_FORMATS, default=None,
                   help="the MRU's telegrams (default: [controller] mru_format, else csv)")
    p.add_argument("-o", "--out", default="out", help="output folder (default: out)")
    p.add_argument("--quiet", action="store_true", help="print only errors")
    from ..control.serve import SERVE_OUTPUTS
    p.set_defaults(func=run, stale_outputs=SERVE_OUTPUTS)


def run(args) -> int:
    from ..control.serve import parse_address, serve
    from ..errors import input_error
    from ..files import check_output_dir
    from ..problem import load_problem
    problem = load_problem(args.problem)
    listen = parse_address(args.listen, "--listen")
    send = parse_address(args.send, "--send")
    if not args.rate_hz > 0:
        raise input_error(f"expected a positive rate, got {args.rate_hz:g}", key="--rate-hz")
    if args.duration is not None and not args.duration > 0:
        raise input_error(f"expected a positive duration, got {args.duration:g}", key="--duration")
    check_output_dir(args.out)
    try:
        rep = serve(problem, listen, send, rate_hz=args.rate_hz, timeout_s=args.timeout_s,
                    duration=args.duration, out=args.out, quiet=args.quiet,
                    mru_format=args.mru_format)
    except OSError as exc:
        if exc.filename is not None:    # a file (the output's), not the socket
            raise
        raise input_error(f"cannot use the socket: {exc.strerror or exc}", key="--listen") from None
    if not args.quiet:
        c = rep["counts"]
        print(f"serve: {c['accepted']} samples accepted ({c['malformed']} malformed, "
              f"{c['bad_checksum']} with a bad checksum, {c['sensor_invalid']} flagged "
              "non-valid by the sensor, "
              f"{c['implausible']} implausible, {c['duplicated']} duplicated, "
              f"{c['out_of_order']} out of order, {c['late']} late; MRU clock re-locked "
              f"{c['clock_relocks']} times), "
              f"{c['sent']} setpoints sent, parked {c['parked']} times; "
              f"limits {'kept' if rep['feasible'] else 'BROKEN'}; wrote {args.out}")
    code = 0 if rep["feasible"] else 1
    if "error" in rep:      # the MPC's process gone: the legs parked, the output written
        print(f"stewart-plan serve: solver failed ({rep['stopped_by']}): {rep['error']}; "
              f"parked the legs; wrote {args.out}", file=sys.stderr)
        code = 1
    return {"SIGINT": 130, "SIGTERM": 143}.get(rep["stopped_by"], code)

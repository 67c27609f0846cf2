"""``stewart-plan simulate PROBLEM.toml``: the causal controller in closed loop.

The true base motion comes from the problem; the controller sees only delayed, noisy
measurements (``[controller]``); the platform follows its setpoints.  Writes
``simulate.csv`` and ``report.json`` (and figures), committed with a ``manifest.json``.
Exit 0: within ``[spec]`` everywhere and every limit kept; 1 otherwise; 2 bad input.
"""
from __future__ import annotations

from .common import add_out_and_duration


def register(sub) -> None:
    p = sub.add_parser("simulate", help="closed-loop simulation of the causal controller "
                                        "(simulate.csv, report.json)", description=__doc__)
    p.add_argument("problem", help="problem file (TOML, see the README)")
    add_out_and_duration(p, "simulate")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="print only errors")
    p.add_argument("--paced", action="store_true",
                   help="pace the loop on the clock as a rig's loop runs (the run takes its "
                        "duration): the deadline misses are then this machine's")
    from ..control.simulate import SIMULATE_OUTPUTS
    p.set_defaults(func=run, stale_outputs=SIMULATE_OUTPUTS)


def run(args) -> int:
    from ..control.simulate import SIMULATE_OUTPUTS, simulate, simulate_table
    from ..files import check_output_dir, staged_output, write_csv_atomic, write_json_atomic
    from . import load_problem_arg
    problem = load_problem_arg(args.problem, args.duration)
    check_output_dir(args.out)
    res = simulate(problem, progress=not args.quiet, paced=args.paced)
    # a stage committed with a manifest, as `run` does: never a mix of two runs
    with staged_output(args.out, SIMULATE_OUTPUTS + ("simulate_*.png",)) as stage:
        out = stage.path
        header, data = simulate_table(res)
        files = {"simulate.csv": out / "simulate.csv", "report.json": out / "report.json"}
        write_csv_atomic(files["simulate.csv"], header, data, fmt="%.12g")
        report = res.report()
        write_json_atomic(files["report.json"], report)
        if not args.no_figures:
            from ..plots.control import plot_simulation
            files.update(plot_simulation(res, out))
    files = stage.final_paths(files)
    if not args.quiet:
        print(summary(res, files, report))
    return res.exit_code


def _fmt_s(x) -> str:
    return "never" if x is None else f"{x:.2f} s"


def summary(res, files, r: dict | None = None) -> str:
    """The closed loop's one-screen summary; ``r`` its report (default ``res.report()``)."""
    r = res.report() if r is None else r
    lines = [f"problem '{res.problem.name}': {r['problem']['duration_s']:g} s closed loop, "
             f"predictor {r['controller']['predictor']}, latency "
             f"{r['controller']['latency_s'] * 1e3:g} ms"]
    pct = r["within_spec_pct"]["overall"]
    lines.append(("WITHIN SPEC everywhere" if r["compensated"] else
                  f"OUT OF SPEC: within [spec] {pct:.1f} % of the time")
                 + ("; every limit kept." if r["feasible"] else "; LIMITS VIOLATED."))
    lines.append(f"{'residual RMS':<12} {'causal':>9} {'clairvoyant':>12} {'reactive':>9}")
    for k, v in r["residual"].items():
        c = r.get("clairvoyant", {}).get("residual", {}).get(k, {}).get("rms", float("nan"))
        x = r.get("reactive", {}).get("residual", {}).get(k, {}).get("rms", float("nan"))
        lines.append(f"{k:<12} {v['rms']:>9.3f} {c:>12.3f} {x:>9.3f}")
    ae = r.get("after_engage")
    if r.get("engage_s") is None:
        lines.append("engage: the top never stayed within [spec] for 2 s")
    else:
        lines.append(f"engage: within [spec] from {r['engage_s']:.2f} s on for 2 s or more "
                     f"(clairvoyant {_fmt_s(r.get('clairvoyant', {}).get('engage_s'))}, "
                     f"reactive {_fmt_s(r.get('reactive', {}).get('engage_s'))})")
        lines.append(f"{'after engage':<12} {'causal':>9} {'clairvoyant':>12} {'reactive':>9}")
        for k, v in ae["residual"].items():
            c = (r.get("clairvoyant", {}).get("after_engage") or {}).get(
                "residual", {}).get(k, {}).get("rms", float("nan"))
            x = (r.get("reactive", {}).get("after_engage") or {}).get(
                "residual", {}).get(k, {}).get("rms", float("nan"))
            lines.append(f"{k:<12} {v['rms']:>9.3f} {c:>12.3f} {x:>9.3f}")
    reasons = r["controller"].get("fallback_reasons", {})
    if reasons:
        # why ticks gave up compensation (a brake keeps every limit); an exception in a
        # tick is a defect of ours and is said so, not hidden among the brakes
        parts = [f"{n} x {k}" + (" (an internal error: please report it)"
                                 if k.startswith("error:") else "")
                 for k, n in sorted(reasons.items(), key=lambda kv: (-kv[1], kv[0]))]
        lines.append("ticks that braked or parked instead of tracking: " + "; ".join(parts))
    tm = r["timing"]
    lines.append(f"control tick: p50 {tm['step_p50_ms']:.2f} ms, p99 {tm['step_p99_ms']:.2f} ms, "
                 f"max {tm['step_max_ms']:.2f} ms, {tm['deadline_misses']} deadline misses "
                 f"(period {tm['period_ms']:g} ms, {'paced' if tm.get('paced') else 'unpaced'}"
                 f"; own CPU p99 {tm['step_cpu_p99_ms']:.2f} ms)")
    lines.append(f"MPC job ({tm['mpc_period_ms']:g} ms period, in its own process): p50 "
                 f"{tm['mpc_job_p50_ms']:.2f} ms, p99 {tm['mpc_job_p99_ms']:.2f} ms, "
                 f"{tm['mpc_overruns']} overruns")
    lines.append("files:")
    lines += [f"  {k:<14} {v}" for k, v in files.items()]
    return "\n".join(lines)

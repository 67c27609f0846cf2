"""The ``forces`` benchmark section: what the force and power rows cost the planner.

* :func:`force_plan_benchmark`: the 2,000-knot saturating-heave benchmark
  (``stewart_plan.bench.bench_problem``) on the paper's geometry without force or
  power limits (``preset = "none"``: massless legs, no force rows), against the same
  problem with a payload and every force and power limit set (``limits_set``: rows
  built, the limits far away) and with the push and pull limits where they bind
  (``limits_binding``: exact inversion breaks their margin at a tenth of the knots; the
  benchmark's forces vary by 2 % only, so a limit nearer the peak leaves no plan).  Solves alternate
  (which goes first alternates too), so a burst of other jobs weighs on both sides of
  the ratio ``time_over_none``.
* :func:`force_corpus_benchmark`: the robustness corpus
  (:mod:`stewart_plan.robustness`) with a payload added to every case: its ms per knot
  (median, worst), beside the same corpus without one, in the same run.
"""
from __future__ import annotations

import numpy as np

__all__ = ["force_plan_benchmark", "force_corpus_benchmark", "force_variants", "FORCE_PAYLOAD"]

#: the payload the benchmarks add (kg, m, kg m^2): a 20 kg block a little above the top
FORCE_PAYLOAD = {"mass_kg": 20.0, "com_m": [0.0, 0.0, 0.05],
                 "inertia_kg_m2": [0.2, 0.2, 0.3, 0.0, 0.0, 0.0]}


def force_variants(knots: int, bench_problem):
    """(name, problem) of the three variants at ``knots`` knots of the benchmark problem
    ``bench_problem(seconds)``."""
    from dataclasses import replace
    from .dynamics import Dynamics
    from .geometry import Platform
    from .payload import Payload
    base = bench_problem((knots - 1) * 0.01)
    none = replace(base, platform=Platform.preset("none"))
    payload = Payload(**FORCE_PAYLOAD)
    with_payload = replace(base, payload=payload,
                           planner=replace(base.planner, payload=payload))
    p = with_payload.platform
    b = with_payload.base_trajectory()
    ref = with_payload.reference(b)
    F = Dynamics(p, payload).leg_forces(ref.pose, b.pose, ref.rate, b.rate, ref.acc, b.acc)
    # the limit (with its 1 % margin) that exact inversion breaks at a tenth of the knots
    lim = float(np.quantile(np.max(np.abs(F), axis=1), 0.9)) / 0.99
    binding = replace(with_payload, platform=p.replace(max_push_force=lim,
                                                       max_pull_force=lim))
    return [("none", none), ("limits_set", with_payload), ("limits_binding", binding)]


def force_plan_benchmark(bench_problem, knots: int = 2000, repeats: int = 5) -> list[dict]:
    """The benchmark problem ``bench_problem(seconds)`` (the saturating heave of
    :func:`stewart_plan.bench.bench_problem`) at ``knots`` knots.  Rows per variant:
    median solve time over ``repeats`` (alternating) solves, the
    ratio to the variant without force rows, the force rows' share of the knot rows, and
    the plan's peak force against its limit."""
    from .dynamics import Dynamics
    from .kinematics import Kinematics
    from .pipeline import plan_problem
    variants = force_variants(knots, bench_problem)
    kins = {name: Kinematics(pr.platform) for name, pr in variants}
    times: dict[str, list] = {name: [] for name, _ in variants}
    last = {}
    for name, pr in variants:       # compile and warm every variant first
        plan_problem(pr, kins[name], with_baseline=False)
    for rep in range(repeats):
        order = variants if rep % 2 == 0 else variants[::-1]
        for name, pr in order:
            res = plan_problem(pr, kins[name], with_baseline=False)
            times[name].append(res.plan.solver.solve_time_s)
            last[name] = res
    t_none = float(np.median(times["none"]))
    rows = []
    for name, pr in variants:
        res = last[name]
        plan = res.plan
        F = Dynamics(pr.platform, pr.payload, pr.gravity).leg_forces(
            plan.upper, plan.base, plan.upper_rate, plan.base_rate, plan.upper_acc,
            plan.base_acc)
        t = float(np.median(times[name]))
        rows.append({"knots": knots, "variant": name, "solve_s": t,
                     "solve_ms_per_knot": 1e3 * t / knots, "time_over_none": t / t_none,
                     "repeats": repeats, "status": plan.solver.text[:40],
                     "feasible": int(res.check.feasible),
                     "peak_force_N": float(np.max(np.abs(F))),
                     "push_limit_N": pr.platform.max_push_force
                     if pr.platform.max_push_force is not None else float("nan")})
    return rows


def force_corpus_benchmark(subset=None, seed: int = 0) -> list[dict]:
    """The robustness corpus with and without :data:`FORCE_PAYLOAD` on every case: one row
    per run, its solve ms per knot (median, p95, worst over the cases that needed the
    planner, as the robustness section counts them), the same of the planning's CPU
    time (``plan_cpu_ms_per_knot_*``: this process's work alone, on a shared machine),
    the case of the worst solve (``worst_case``) and how many cases exit 0, 1 and 2 (as
    the CLI would); a progress bar per run.  The slow cases are timed again and counted
    at their median, as in the robustness section (:func:`.robustness.retime`)."""
    import tempfile
    from pathlib import Path
    from tqdm import tqdm
    from .robustness import load_generator, retime, run_case
    gen = load_generator()
    rows = []
    with tempfile.TemporaryDirectory(prefix="stewart_forces_") as folder:
        paths = gen.write_corpus(folder, seed=seed, subset=subset)
        for label in ("no payload", "payload"):
            if label == "payload":
                for path in paths:
                    text = Path(path).read_text()
                    if "[payload]" not in text:
                        Path(path).write_text(text + "\n[payload]\n" + "".join(
                            f"{k} = {v}\n" for k, v in FORCE_PAYLOAD.items()))
            kins = {}
            case_rows = [run_case(path, kins).row for path in
                         tqdm(paths, desc=f"forces corpus, {label}", unit="case", leave=False)]
            retime(case_rows, paths, kins)
            solved = [r for r in case_rows if r["solve_s"] > 0]
            per = [r["solve_ms_per_knot"] for r in solved]
            cpu = [r["plan_cpu_ms_per_knot"] for r in solved]
            names = [Path(r["case"]).stem for r in solved]
            codes = [r["exit_code"] for r in case_rows]
            rows.append({"corpus": label, "cases": len(paths), "solved": len(per),
                         "solve_ms_per_knot_median": float(np.median(per)) if per else 0.0,
                         "solve_ms_per_knot_p95": float(np.percentile(per, 95)) if per
                         else 0.0,
                         "solve_ms_per_knot_worst": max(per, default=0.0),
                         "worst_case": names[int(np.argmax(per))] if per else "",
                         "plan_cpu_ms_per_knot_median": float(np.median(cpu)) if cpu
                         else 0.0,
                         "plan_cpu_ms_per_knot_worst": max(cpu, default=0.0),
                         "exit_0": codes.count(0), "exit_1": codes.count(1),
                         "exit_2": codes.count(2)})
    return rows

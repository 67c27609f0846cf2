"""Turn ``stewart-plan bench --json FILE`` output into the tables of ``docs/bench.md``.

Usage, from the repository root::

    stewart-plan bench --json /tmp/bench.json
    python docs/make_bench_table.py /tmp/bench.json            # print the blocks
    python docs/make_bench_table.py /tmp/bench.json --write    # replace them in docs/bench.md
    python docs/make_bench_table.py /tmp/bench.json --check    # exit 1 if docs/bench.md differs
    python docs/make_bench_table.py /tmp/bench.json --write --machine "AMD EPYC, 2 cores"

The main block sits in docs/bench.md between ``<!-- bench:start -->`` and
``<!-- bench:end -->``.  Every figure comes from the JSON rows; the machine is the JSON's
``machine`` field when it has one, else ``--machine TEXT``, else its core count.  The
targets: IK at least 2x vectorized numpy, a plan of 2,000 knots in at most 0.5 s, a
receding-horizon step of at most 5 ms (median), the causal controller's MPC step at most
2 ms median and 5 ms p99, 60 s of smoothing in at most 1 s.

The robustness corpus (``stewart-plan bench --only robustness --json FILE``) has its own
block, between ``<!-- robustness:start -->`` and ``<!-- robustness:end -->``; a JSON file
holding both kinds of sections fills both blocks.  Its targets: no exit 2, no limit
broken by the independent check, a median solve of at most 0.3 ms per knot and a worst of
at most 1 ms per knot.

The force and power rows (``stewart-plan bench --only forces --json FILE``) fill the block
between ``<!-- forces:start -->`` and ``<!-- forces:end -->``.  Their targets: the
2,000-knot benchmark with binding force limits in at most 1.5x its time without force
rows, and the corpus with a payload at a median of at most 0.3 and a worst of at most 1 ms
per knot.
"""
from __future__ import annotations

import json
import platform as _platform
import sys
from pathlib import Path

PAGE = Path(__file__).resolve().parent / "bench.md"
START = "<!-- bench:start -->"
END = "<!-- bench:end -->"
OPER_START = "<!-- operability:start -->"
OPER_END = "<!-- operability:end -->"
ROBUST_START = "<!-- robustness:start -->"
ROBUST_END = "<!-- robustness:end -->"
FORCES_START = "<!-- forces:start -->"
FORCES_END = "<!-- forces:end -->"
FORCE_RATIO_TARGET = 1.5   # the 2,000-knot benchmark with binding force limits over none
MAIN_SECTIONS = ("ik", "plan", "receding", "smoothing", "control")

IK_TARGET = 2.0          # x vectorized numpy
PLAN_TARGET_S = 0.5      # at 2000 knots
MPC_TARGET_MS = 5.0      # median step
SMOOTH_TARGET_S = 1.0    # 60 s at 1 kHz
ROBUST_MEDIAN_MS = 0.3   # per knot, median over the cases that need a solve
ROBUST_WORST_MS = 1.0    # per knot, worst case
ROBUST_LISTED = 25       # notable cases listed by name, the rest counted

IK_MODE_TEXT = {
    "numpy": "vectorized numpy (the baseline)",
    "numpy_blocked": "numpy in cache-sized blocks",
    "map": "CasADi `map`, numpy↔DM conversion",
    "jit": "CasADi JIT (`-O3`), `Function.buffer()`",
    "compiled_1thread": "own C kernel (CasADi C + batch loop; sin, cos, asin from libmvec "
                        "where the host has it), 1 thread",
    "compiled": "own C kernel, OpenMP on every core",
    "compiled_1thread_constant": "the same, geometry compiled in as constants, 1 thread",
    "compiled_constant": "the same, geometry compiled in as constants",
}
GEOMETRY_TARGET = 1.1    # x the geometry-constant build's time (IK and planner)


def _met(ok: bool) -> str:
    return "**met**" if ok else "**NOT met**"


def render(data: dict, machine: str | None = None) -> str:
    """The main block: IK, planner, receding horizon, causal controller, smoothing."""
    res = data["results"]
    lines = []
    loads = sorted({round(r["load_1min"], 2) for r in res.get("ik", []) if "load_1min" in r})
    cores = {r.get("cores") for r in res.get("ik", [])} - {None}
    machine = data.get("machine") or machine or \
        f"a shared {'/'.join(str(c) for c in sorted(cores)) or '?'}-core Linux machine"
    python = data.get("python") or \
        f"{_platform.python_implementation()} {_platform.python_version()}"
    lines += [f"Measured with `stewart-plan bench --json FILE` on {machine} "
              f"({python}), 1-minute "
              f"load average {', '.join(f'{x:g}' for x in loads) or '?'} during the IK rows "
              "(other jobs were running). Times are wall-clock; run the command on your own "
              "machine for your figures.", ""]
    if data.get("quick"):
        lines += ["**These rows come from `--quick`: the timings mean nothing.**", ""]
    ik = res.get("ik", [])
    if ik:
        n = ik[0]["n"]
        best = max((r for r in ik if r["mode"] != "numpy" and not r["mode"].endswith("_constant")),
                   key=lambda r: r["ratio_to_numpy"])
        lines += [f"**Inverse kinematics** (length, stroke, ψ, γ, tilt of {n:,} pose pairs, "
                  f"both platforms moving; best and median of {ik[0]['repeats']} interleaved "
                  f"repeats). Target ≥ {IK_TARGET:g}× vectorized numpy: "
                  f"{_met(best['ratio_to_numpy'] >= IK_TARGET)} "
                  f"({best['ratio_to_numpy']:.2f}× with `{best['mode']}`).", ""]
        lines += ["| mode | how | best [ms] | median [ms] | pose pairs/s (best) | × numpy | "
                  "× best numpy |", "|---|---|---:|---:|---:|---:|---:|"]
        for r in ik:
            lines.append(f"| `{r['mode']}` | {IK_MODE_TEXT.get(r['mode'], '')} | "
                         f"{r['best_s'] * 1e3:.1f} | {r['median_s'] * 1e3:.1f} | "
                         f"{r['per_s'] / 1e6:.2f} M | {r['ratio_to_numpy']:.2f} | "
                         f"{r['ratio_to_best_numpy']:.2f} |")
        np_row = next((r for r in ik if r["mode"] == "numpy"), None)
        med = [f"`{r['mode']}` {np_row['median_s'] / r['median_s']:.2f}×" for r in ik
               if r["mode"].startswith("compiled")] if np_row else []
        if med:
            lines += ["", "By median times: " + ", ".join(med) + " numpy. The two-thread row "
                      "gains little over one thread when the other core is busy."]
        geo = [r for r in ik if "time_over_constant" in r]
        if geo:
            lines += ["", "The kernels take the geometry as parameters (one build for every "
                      "platform); against the geometry-constant build in the same run (best "
                      "times): " + ", ".join(f"`{r['mode']}` {r['time_over_constant']:.3f}×"
                                             for r in geo)
                      + f". Target ≤ {GEOMETRY_TARGET:g}×: "
                      + _met(all(r["time_over_constant"] <= GEOMETRY_TARGET for r in geo))
                      + (", the same bits." if all(r.get("same_as_constant") for r in geo)
                         else ".")]
        lines.append("")
    allplan = res.get("plan", [])
    plan = [r for r in allplan if r.get("solver", "sqp") == "sqp"]
    ipopt = [r for r in allplan if r.get("solver") == "ipopt"]
    fine = [r for r in allplan if r.get("solver") == "sqp_1knot"]
    if plan:
        at2000 = next((r for r in plan if r["knots"] == 2000), None)
        lines += ["**Planner** (`problems/bench_heave_saturating.toml`: heave of 100 mm at "
                  "6 s, beyond the stroke and the speed limit, so the legs ride both limits; "
                  "100 Hz knots; every constraint; Gauss-Newton SQP on the banded "
                  "interior-point QP solver; solve time = median of "
                  f"{plan[0].get('repeats', 1)} solves"
                  + (f"; {at2000['repeats']} at 2,000 knots, half of them right after "
                     "IPOPT's baseline below" if at2000 and ipopt and
                     at2000.get('repeats', 1) != plan[0].get('repeats', 1) else "")
                  + ")."
                  + (f" Target ≤ {PLAN_TARGET_S:g} s at 2,000 knots: "
                     f"{_met(at2000['solve_s'] <= PLAN_TARGET_S)} "
                     f"({at2000['solve_s']:.2f} s"
                     + (")." if at2000['solve_s'] <= PLAN_TARGET_S else
                        f", {at2000['solve_s'] / PLAN_TARGET_S:.1f}× the target).")
                     if at2000 else ""), ""]
        lines += ["| knots | horizon [s] | solve [s] | per knot [ms] | SQP iterations | "
                  "QP iterations | constraint rows | feasible | RMS z residual / "
                  "clipping baseline |", "|---:|---:|---:|---:|---:|---:|---:|:-:|---:|"]
        for r in plan:
            lines.append(f"| {r['knots']:,} | {(r['knots'] - 1) * 0.01:.2f} | "
                         f"{r['solve_s']:.2f} | {r['solve_ms_per_knot']:.2f} | "
                         f"{r['iterations']} | {r.get('qp_iterations', 0)} | "
                         f"{r['rows']:,} | {'yes' if r['feasible'] else 'no'} | "
                         f"{r['z_rms_over_clip']:.3f} |")
        per = [r["solve_ms_per_knot"] for r in plan]
        its = sorted({r["iterations"] for r in plan})
        note = ("the same number of SQP iterations at every length" if len(its) == 1 else
                f"{its[0]}–{its[-1]} SQP iterations")
        lines += ["", f"Solve time per knot: {min(per):.2f}–{max(per):.2f} ms from "
                  f"{plan[0]['knots']:,} to {plan[-1]['knots']:,} knots (about linear, {note}). "
                  "The planned residual is within "
                  f"{(max(r['z_rms_over_clip'] for r in plan) - 1) * 100:.0f} % of the "
                  "clipping baseline's, and unlike the baseline the plan also keeps the speed, "
                  "acceleration and jerk limits."]
        for r in ipopt:
            same = next((q for q in plan if q["knots"] == r["knots"]), None)
            if same:
                lines += ["", f"Baseline in the same run: IPOPT (MUMPS, same transcription and "
                          f"Gauss-Newton Hessian) at {r['knots']:,} knots takes "
                          f"{r['solve_s']:.2f} s ({r['iterations']} iterations): the SQP is "
                          f"{r['solve_s'] / same['solve_s']:.1f}× faster, with the same "
                          f"residual ratio ({r['z_rms_over_clip']:.3f})."]
        for r in (q for q in allplan if q.get("solver") == "sqp_constant"):
            lines += ["", f"Geometry as parameters against the geometry-constant build "
                      f"(the platform's numbers compiled into the kinematics and the knot "
                      f"model), {r['repeats']} solves each, alternating, {r['knots']:,} knots: "
                      f"{r['parameter_solve_s']:.3f} s against {r['solve_s']:.3f} s, "
                      f"{r['time_over_constant']:.3f}×. Target ≤ {GEOMETRY_TARGET:g}×: "
                      f"{_met(r['time_over_constant'] <= GEOMETRY_TARGET)}"
                      + ("; the same plan bit for bit." if r.get("same_plan") else ".")]
        for r in fine:
            same = next((q for q in plan if q["knots"] == r["knots"]), None)
            lines += ["", f"The deviation's jerk is constant over 30 ms control intervals "
                      f"(`control_interval_s`, default; constraints at every 10 ms knot). With "
                      f"one control point per knot (`control_every = 1`) the same "
                      f"{r['knots']:,} knots take {r['solve_s']:.2f} s with residual ratio "
                      f"{r['z_rms_over_clip']:.4f}"
                      + (f" (default: {same['z_rms_over_clip']:.4f})." if same else ".")]
        lines.append("")
    rec = res.get("receding", [])
    if rec:
        r = rec[0]
        lines += [f"**Receding horizon (MPC)**: `RecedingHorizonMPC`, a 2 s window "
                  f"({r['window_knots']} knots at 50 Hz), one real-time SQP iteration per step "
                  "(a dense QP solved by daqp), in closed loop on the same saturating heave, "
                  f"{r['steps']} steps. Median step **{r['step_median_ms']:.2f} ms** "
                  f"(90th percentile {r['step_p90_ms']:.2f} ms). Target ≤ {MPC_TARGET_MS:g} ms: "
                  f"{_met(r['step_median_ms'] <= MPC_TARGET_MS)}. QPs solved: "
                  f"{r['qp_success']}/{r['steps']}, worst closed-loop limit violation "
                  f"{r['closed_loop_worst_violation']:g} (fraction of the limit).", ""]
    ctl = res.get("control", [])
    if ctl:
        runs = [r for r in ctl if r.get("run", "controller") == "controller"]
        floor = {r["rate_hz"]: r for r in ctl if r.get("run") == "floor"}
        ok = all(r["deadline_misses"] == 0 for r in runs)
        lines += ["**Causal controller** (`stewart-plan simulate`'s closed loop on "
                  f"`problems/sea_state_beyond_envelope.toml`, {ctl[0]['duration_s']:g} s per "
                  "run, paced on the clock as a rig's loop runs, with its real-time set-up "
                  "(*scheduler*); the fast loop at each control "
                  "rate, the MPC (2 s horizon) at 50 Hz in its own process; *forces*: a 20 kg "
                  "payload and push and pull limits in the problem. A deadline is missed when "
                  "a period's setpoints come after the next period began; wall-clock times of "
                  "a period's work, its own CPU time, and the load average of the machine; "
                  "*floor*: the misses of a bare loop of the same period, set-up and work "
                  "beside a process as busy as the MPC's, the machine's own). "
                  f"Target: no missed deadline in any run: {_met(ok)}.", "",
                  "| rate [Hz] | forces | scheduler | ticks | tick p50 [ms] | p99 [ms] | "
                  "max [ms] | deadline misses | floor misses | tick CPU p99 [ms] | "
                  "CPU max [ms] | MPC job p50 [ms] | p99 [ms] | MPC overruns | load |",
                  "|---:|:---:|:---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in runs:
            fl = floor.get(r["rate_hz"]) if not r.get("forces") else None
            lines.append(f"| {r['rate_hz']:g} | {'yes' if r.get('forces') else 'no'} | "
                         f"{r.get('scheduler', 'normal')} | "
                         f"{r['ticks']:,} | {r['tick_p50_ms']:.2f} | "
                         f"{r['tick_p99_ms']:.2f} | {r['tick_max_ms']:.2f} | "
                         f"{r['deadline_misses']} | "
                         f"{fl['deadline_misses'] if fl else '–'} | "
                         f"{r['tick_cpu_p99_ms']:.2f} | "
                         f"{r['tick_cpu_max_ms']:.2f} | "
                         f"{r['mpc_job_p50_ms']:.2f} | {r['mpc_job_p99_ms']:.2f} | "
                         f"{r['mpc_overruns']} | {r['load_1min']:.1f} |")
        lines.append("")
        for r in (r for r in ctl if r.get("run") == "serve"):
            lines += [f"**`serve`** on loopback at {r['rate_hz']:g} Hz for {r['duration_s']:g} s "
                      f"(the same sea state, its real-time set-up: {r['scheduler']}; MRU CSV "
                      f"telegrams at 50 Hz from another process, which takes the setpoints): "
                      f"{r['sent']:,} setpoints sent, {r['received']:,} received; send interval "
                      f"p50 / p99 / max {r['send_interval_p50_ms']:.2f} / "
                      f"{r['send_interval_p99_ms']:.2f} / {r['send_interval_max_ms']:.2f} ms; "
                      + (f"control tick p50 / p99 / max {r['control_p50_ms']:.2f} / "
                         f"{r['control_p99_ms']:.2f} / {r['control_max_ms']:.2f} ms; "
                         if "control_p50_ms" in r else "") +
                      f"deadline misses {r['deadline_misses']} ({r['late_sends']} sent late, "
                      f"{r['skipped_periods']} periods skipped); MPC overruns "
                      f"{r['mpc_overruns']}; limits {'kept' if r['feasible'] else 'BROKEN'}; "
                      f"load {r['load_1min']:.1f}. Target: no missed deadline: "
                      f"{_met(r['deadline_misses'] == 0)}.", ""]
    sm = res.get("smoothing", [])
    if sm:
        r = sm[0]
        lines += [f"**Smoothing (ruckig)**: {r['seconds']:g} s of six actuators, knots at "
                  f"{r['knot_hz']:g} Hz, sampled at {r['rate_hz']:g} Hz "
                  f"({r['n_samples']:,} samples). {r['ruckig_cycles']:,} six-axis ruckig "
                  f"`calculate` calls at **{r['us_per_ruckig_cycle']:.1f} µs** each "
                  f"({r['ruckig_time_s'] * 1e3:.0f} ms in all); whole call **{r['total_s']:.2f} s** "
                  f"({r['us_per_sample']:.1f} µs per sample). Target ≤ {SMOOTH_TARGET_S:g} s: "
                  f"{_met(r['total_s'] <= SMOOTH_TARGET_S)}. Largest knot error "
                  f"{r['max_knot_error_m']:.1e} m.", ""]
    return "\n".join(lines).rstrip() + "\n"


FAMILY_TEXT = {
    "sea": "1:10 sea states, Hs 0.2–3 m, Tp 5–14 s, headings 0–180°, default options",
    "log": "6-DOF multi-sine logs moving at t = 0, 0.2–4× the envelope (auto; every fifth from home)",
    "limits": "sea states and logs, tight (50 mm/s, 300 mm/s²) and loose (250 mm/s, 2500 mm/s²) actuators",
    "receding": "sea states and logs in 4–5 s receding-horizon windows",
    "long": "120 s horizons (12,001 knots)",
    "random": "random sines and sea states, limits, specs, starts, horizons to the ms; smoothed and checked too",
    "all": "the whole corpus",
}


def _mm(v) -> str:
    return "-" if v is None else f"{v:.2f} mm"


def _why(r: dict) -> list[str]:
    why = []
    if r["exit_code"] == 2:
        why.append("exit 2")
    if r.get("no_plan"):
        why.append("no plan")
    if r["breaks"]:
        why.append(f"breaks {r['break_limits']}")
    if r.get("nan"):
        why.append("NaN")
    if r.get("converged") == 0:
        why.append("not converged")
    if r.get("refused"):
        why.append(f"export refused ({r.get('sp_break')})")
    if r["solve_ms_per_knot"] > ROBUST_WORST_MS:
        why.append(f"{r['solve_ms_per_knot']:.2f} ms/knot")
    return why


def _machine(data: dict, rows: list[dict], machine: str | None) -> str:
    """The machine named in the JSON, else ``--machine``, else its core count."""
    cores = {r.get("cores") for r in rows} - {None}
    return data.get("machine") or machine or \
        f"a shared {'/'.join(str(c) for c in sorted(cores)) or '?'}-core machine"


def render_robustness(data: dict, machine: str | None = None) -> str:
    """The block of the robustness corpus from its bench rows."""
    rows = data["results"]["robustness"]
    cases = [r for r in rows if r.get("kind") == "case"]
    fams = [r for r in rows if r.get("kind") == "family"]
    total = next(r for r in fams if r["family"] == "all")
    seed = total.get("seed", 0)
    load = total.get("load_1min")
    lines = []
    if data.get("quick"):
        lines += ["**These rows come from `--quick`: the timings mean nothing.**", ""]
    med, worst = total["solve_ms_per_knot_median"], total["solve_ms_per_knot_worst"]
    lines += [f"**Robustness corpus** (`stewart-plan bench --only robustness`): the "
              f"{total['cases']} problems of `problems/robustness/generate.py` (seed {seed}; "
              "[families](../problems/robustness/README.md)), each planned by "
              "`pipeline.plan_problem` and its plan checked independently of the planner: "
              "leg lengths from `Kinematics.legs` (cross-checked with plain numpy), strokes "
              "in [0, S], leg speeds and accelerations by central differences of those "
              "lengths on the knots (tolerance: the truncation error estimated from third "
              "and fourth differences, ×2 and ×4), joint angles, the base against the "
              f"input, no NaN. Run in one process on {_machine(data, [total], machine)} "
              "(1-minute load average "
              f"{load:.2f} when it started). Solve time per knot is `solver.solve_time_s` / "
              "knots over the cases that needed a solve (not those whose reference is "
              "feasible as it is); a case over 0.5 ms per knot is solved twice more at the "
              "end of the run and counted at the median of its three solves (the same plan "
              "each time); wall time covers loading, planning and checking.", ""]
    if total.get("smoothed"):
        lines += [f"Setpoints: {total['smoothed']} plans smoothed (homing and parking "
                  f"included) and checked; exports refused though the plan keeps every "
                  f"limit: {total['refused']}; smallest stroke margin of a parking move "
                  f"{_mm(total.get('park_stroke_mm_min'))}, of a homing move "
                  f"{_mm(total.get('home_stroke_mm_min'))}.", ""]
    lines += [f"Targets: no exit 2: {_met(total['exit2'] == 0)} "
              f"({total['exit2']}); no limit broken: {_met(total['cases_breaking'] == 0)} "
              f"({total['cases_breaking']} cases); median ≤ {ROBUST_MEDIAN_MS:g} ms per knot: "
              f"{_met(med <= ROBUST_MEDIAN_MS)} ({med:.2f} ms); worst ≤ {ROBUST_WORST_MS:g} ms "
              f"per knot: {_met(worst <= ROBUST_WORST_MS)} ({worst:.2f} ms).", ""]
    if total.get("plan_cpu_ms_per_knot_worst"):
        # on a shared machine the wall clock counts the other jobs too
        lines += [f"The process's CPU time of planning per knot, over the same cases "
                  f"(this work alone): median {total['plan_cpu_ms_per_knot_median']:.2f} ms, "
                  f"worst {total['plan_cpu_ms_per_knot_worst']:.2f} ms.", ""]
    lines += ["| family | what | cases | exit 0 / 1 / 2 | no plan | limits broken (cases) | "
              "NaN | not converged | solved | solve ms/knot median | p95 | worst | "
              "wall ms/knot median | worst |",
              "|---|---|---:|:-:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in fams:
        name = "**all**" if r["family"] == "all" else f"`{r['family']}`"
        lines.append(f"| {name} | {FAMILY_TEXT.get(r['family'], '')} | {r['cases']} | "
                     f"{r['exit0']} / {r['exit1']} / {r['exit2']} | {r['no_plan']} | "
                     f"{r['cases_breaking']} | {r['nan']} | {r['not_converged']} | "
                     f"{r['solved']} | {r['solve_ms_per_knot_median']:.2f} | "
                     f"{r['solve_ms_per_knot_p95']:.2f} | {r['solve_ms_per_knot_worst']:.2f} | "
                     f"{r['wall_ms_per_knot_median']:.2f} | {r['wall_ms_per_knot_worst']:.2f} |")
    bad = [(r, _why(r)) for r in cases if _why(r)]
    bad.sort(key=lambda x: (-x[0]["exit_code"] == 2, -x[0]["breaks"], -x[0]["solve_ms_per_knot"]))
    if bad:
        lines += ["", f"Cases to look at ({len(bad)}: exit 2, no plan, a limit broken, NaN, "
                  f"not converged, or more than {ROBUST_WORST_MS:g} ms per knot), worst first "
                  "(names of the generated files, without `.toml`):", ""]
        for r, why in bad[:ROBUST_LISTED]:
            stem = r["case"][:-5] if r["case"].endswith(".toml") else r["case"]
            lines.append(f"- `{stem}`: {', '.join(why)} (exit {r['exit_code']}, "
                         f"`{r['status']}`, initial {r['initial']}, {r['knots']:,} knots, "
                         f"solve {r['solve_s']:.2f} s)")
        if len(bad) > ROBUST_LISTED:
            lines.append(f"- and {len(bad) - ROBUST_LISTED} more (the JSON rows list them)")
    else:
        lines += ["", "No case exits 2, breaks a limit, fails to converge or takes more than "
                  f"{ROBUST_WORST_MS:g} ms per knot."]
    return "\n".join(lines).rstrip() + "\n"


def render_operability(data: dict, machine: str | None = None) -> str:
    """The block of the operability sweep's rate from its bench rows."""
    rows = data["results"]["operability"]
    lines = []
    if data.get("quick"):
        lines += ["**These rows come from `--quick`: the timings mean nothing.**", ""]
    r0 = rows[0]
    lines += [f"**Operability sweep** (`stewart-plan bench --only operability`): "
              f"{r0['records']} records of {r0['duration_s']:g} s (model time) of the example "
              "vessel (`problems/operability/vessel.toml`, Hs 1–3 m, Tp 8–10 s, 165°) on a "
              "Dask `LocalCluster` of each number of worker processes, timed from the first "
              "submit to the last stored record, after a warm-up record on every worker, on "
              f"{_machine(data, rows, machine)}.", "",
              "| workers | records | records/min | × 1 worker | mean s per record | failed | "
              "1-minute load |", "|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        ratio = r.get("ratio_to_1_worker")
        load = r.get("load_1min")
        lines.append(f"| {r['workers']} | {r['records']} | {r['records_per_min']:.1f} | "
                     f"{ratio:.2f} | {r['mean_record_s']:.1f} | {r['failed']} | "
                     f"{load:.1f} |" if ratio is not None and load is not None else
                     f"| {r['workers']} | {r['records']} | {r['records_per_min']:.1f} | – | "
                     f"{r['mean_record_s']:.1f} | {r['failed']} | – |")
    return "\n".join(lines).rstrip() + "\n"


FORCE_VARIANT_TEXT = {
    "none": "no payload, no force rows (the platform's preset `none`)",
    "limits_set": "the 20 kg payload, the paper preset's force limits (far from binding)",
    "limits_binding": "the payload, push and pull limits that exact inversion breaks at a "
                      "tenth of the knots",
}


def render_forces(data: dict, machine: str | None = None) -> str:
    """The block of the force and power rows from their bench rows."""
    rows = data["results"]["forces"]
    plans = [r for r in rows if "variant" in r]
    corpus = [r for r in rows if "corpus" in r]
    lines = []
    if data.get("quick"):
        lines += ["**These rows come from `--quick`: the timings mean nothing.**", ""]
    if plans:
        k = plans[0]["knots"]
        worst = max((r for r in plans if r["variant"] != "none"),
                    key=lambda r: r["time_over_none"], default=None)
        verdict = "" if worst is None else (
            f" Target ≤ {FORCE_RATIO_TARGET:g}× the time without force rows: "
            f"{_met(worst['time_over_none'] <= FORCE_RATIO_TARGET)} "
            f"({worst['time_over_none']:.2f}×).")
        lines += [f"**Force and power rows** (`stewart-plan bench --only forces`): "
                  f"`problems/bench_heave_saturating.toml` at {k:,} knots with a payload "
                  f"of 20 kg, on {_machine(data, plans, machine)}; median of "
                  f"{plans[0]['repeats']} solves, alternating.{verdict}", "",
                  "| variant | solve [s] | per knot [ms] | × none | status | feasible | "
                  "peak force [N] | push limit [N] |", "|---|---:|---:|---:|---|:-:|---:|---:|"]
        for r in plans:
            lim = r["push_limit_N"]         # (no limit: NaN, which the JSON writes "nan")
            lim = float(lim) if isinstance(lim, (int, float, str)) else float("nan")
            lines.append(f"| {FORCE_VARIANT_TEXT.get(r['variant'], r['variant'])} | "
                         f"{r['solve_s']:.3f} | {r['solve_ms_per_knot']:.3f} | "
                         f"{r['time_over_none']:.2f} | {r['status']} | "
                         f"{'yes' if r['feasible'] else 'no'} | {r['peak_force_N']:.1f} | "
                         f"{'–' if lim != lim else f'{lim:.1f}'} |")
        lines.append("")
    if corpus:
        pay = next((r for r in corpus if r["corpus"] == "payload"), corpus[-1])
        lines += [f"**The robustness corpus with a payload** (the same run): every case "
                  f"planned as by `bench --only robustness` (a slow case counted at the median "
                  f"of three solves), then again with the 20 kg payload added to each. Targets with the payload: median ≤ "
                  f"{ROBUST_MEDIAN_MS:g} ms per knot: "
                  f"{_met(pay['solve_ms_per_knot_median'] <= ROBUST_MEDIAN_MS)} "
                  f"({pay['solve_ms_per_knot_median']:.2f} ms); worst ≤ "
                  f"{ROBUST_WORST_MS:g} ms per knot: "
                  f"{_met(pay['solve_ms_per_knot_worst'] <= ROBUST_WORST_MS)} "
                  f"({pay['solve_ms_per_knot_worst']:.2f} ms"
                  + (f", `{pay['worst_case']}`" if pay.get("worst_case") else "") + ").", "",
                  "| corpus | cases | solved | exit 0 / 1 / 2 | solve ms/knot median | p95 | "
                  "worst | worst case | planning CPU ms/knot median | worst |",
                  "|---|---:|---:|:-:|---:|---:|---:|---|---:|---:|"]
        for r in corpus:
            lines.append(f"| {r['corpus']} | {r['cases']} | {r['solved']} | "
                         f"{r['exit_0']} / {r['exit_1']} / {r['exit_2']} | "
                         f"{r['solve_ms_per_knot_median']:.2f} | "
                         f"{r['solve_ms_per_knot_p95']:.2f} | "
                         f"{r['solve_ms_per_knot_worst']:.2f} | "
                         f"{('`' + r['worst_case'] + '`') if r.get('worst_case') else '–'} | "
                         f"{r['plan_cpu_ms_per_knot_median']:.2f} | "
                         f"{r['plan_cpu_ms_per_knot_worst']:.2f} |")
    return "\n".join(lines).rstrip() + "\n"


def main(argv: list[str]) -> int:
    """Print, write (``--write``) or check (``--check``) the blocks of docs/bench.md."""
    argv = list(argv)
    machine = None
    if "--machine" in argv:
        i = argv.index("--machine")
        if i + 1 >= len(argv):
            print("--machine needs a text naming the machine", file=sys.stderr)
            return 2
        machine = argv[i + 1]
        del argv[i:i + 2]
    args = [a for a in argv if not a.startswith("--")]
    if not args:
        print(__doc__)
        return 2
    data = json.loads(Path(args[0]).read_text())
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from doc_block import publish_block
    res = data.get("results", {})
    blocks = []
    if any(k in res for k in MAIN_SECTIONS):
        blocks.append((render(data, machine), START, END))
    if "operability" in res:
        blocks.append((render_operability(data, machine), OPER_START, OPER_END))
    if "robustness" in res:
        blocks.append((render_robustness(data, machine), ROBUST_START, ROBUST_END))
    if "forces" in res:
        blocks.append((render_forces(data, machine), FORCES_START, FORCES_END))
    if not blocks:
        print(f"{args[0]}: no benchmark section this script renders", file=sys.stderr)
        return 2
    rc = 0
    for block, start, end in blocks:
        rc = max(rc, publish_block(block, PAGE, start, end, argv, "make_bench_table.py"))
    return rc


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""Benchmarks of stewart_plan (``stewart-plan bench``).

Each benchmark section is a function ``section(quick: bool) -> list[dict]`` registered
in :data:`SECTIONS` with :func:`register`; every returned row is a flat dict of numbers
and strings (JSON-ready).  ``quick=True`` runs a tiny case that only proves the code
path works: it asserts nothing about timing.

Sections: ``ik``, ``plan``, ``receding``, ``smoothing``, ``control``, ``robustness`` (the
corpus of ``problems/robustness``, :mod:`stewart_plan.robustness`), ``operability``,
``check`` (:mod:`stewart_plan.bench_check`) and ``forces``
(:mod:`stewart_plan.bench_forces`).  The first:

* ``ik`` — :func:`ik_benchmark`: throughput of ``length, stroke, psi, gamma, tilt``
  over pose pairs for each evaluation mode of :class:`~stewart_plan.kinematics.Kinematics`,
  against a straightforward vectorized numpy implementation
  (:func:`~stewart_plan.reference_ik.numpy_legs`) measured in the same run, and the
  compiled kernels against the geometry-constant build (``*_constant``: the platform's
  numbers compiled in) as the baseline of the geometry's parameters.

Later sections (plan solve time, receding-horizon step, smoothing) are added the same
way::

    @register("plan", "trajectory NLP solve time")
    def plan_section(quick: bool) -> list[dict]: ...
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Callable, Iterable

import numpy as np

from .errors import input_error
from .geometry import Platform
from .reference_ik import IK_FIELDS as _IK_FIELDS
from .reference_ik import numpy_legs, numpy_legs_blocked
from .bench_check import ROWS, check_benchmark

IK_MODES = ("numpy", "numpy_blocked", "map", "jit", "compiled_1thread", "compiled",
            "compiled_1thread_constant", "compiled_constant")

__all__ = ["IK_MODES", "SECTIONS", "Section", "register", "ik_benchmark",
           "random_pose_pairs", "time_interleaved", "run_benchmarks", "format_table"]


@dataclass(frozen=True)
class Section:
    """One benchmark section: ``func(quick) -> rows``."""

    name: str
    description: str
    func: Callable[[bool], list[dict]]


#: registered sections, in the order they run and print
SECTIONS: list[Section] = []


def register(name: str, description: str):
    """Decorator adding ``func(quick: bool) -> list[dict]`` to :data:`SECTIONS`."""
    def deco(func):
        SECTIONS[:] = [s for s in SECTIONS if s.name != name]
        SECTIONS.append(Section(name, description, func))
        return func
    return deco


def random_pose_pairs(platform: Platform, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(N, 6) upper and lower poses around the home pose, both platforms moving.

    Upper: home +- 30 mm, +- 6 deg; lower: +- 30 mm, +- 6 deg (uniform).  Most pairs
    are inside the workspace; the benchmark does not need them all to be.
    """
    rng = np.random.default_rng(seed)
    span = np.array([0.03, 0.03, 0.03, 0.105, 0.105, 0.105])
    upper = platform.home_pose() + rng.uniform(-1, 1, (n, 6)) * span
    lower = rng.uniform(-1, 1, (n, 6)) * span
    return upper, lower


def time_interleaved(fns: dict[str, Callable[[], object]], repeats: int
                     ) -> dict[str, tuple[float, float, object]]:
    """{name: (best, median, last output)} of wall times, calls interleaved.

    Each function is called once untimed (warm-up: caches, JIT, maps), then the
    ``repeats`` rounds call every function in turn, so that a neighbour's load on a
    shared machine hits all candidates alike instead of one of them.
    """
    outs = {k: f() for k, f in fns.items()}
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for k, f in fns.items():
            t0 = time.perf_counter()
            outs[k] = f()
            times[k].append(time.perf_counter() - t0)
    return {k: (min(v), float(np.median(v)), outs[k]) for k, v in times.items()}


def _one_thread(kin, call):
    """Run ``call()`` with the compiled kernels limited to one OpenMP thread."""
    kernels = list((kin.kernels or {}).values())
    saved = [k.threads for k in kernels]
    for k in kernels:
        k.threads = 1
    try:
        return call()
    finally:
        for k, t in zip(kernels, saved):
            k.threads = t


def ik_benchmark(n: int = 100_000, repeats: int = 5,
                 modes: Iterable[str] = IK_MODES,
                 platform: Platform | None = None, seed: int = 0) -> list[dict]:
    """Throughput of the fast-path IK (``length, stroke, psi, gamma, tilt``) per mode.

    ``n`` pose pairs (upper and lower both moving) are evaluated ``repeats`` times by
    each mode after one untimed warm-up (which builds JIT code and caches), the modes
    interleaved (:func:`time_interleaved`).  ``numpy`` is
    :func:`~stewart_plan.reference_ik.numpy_legs` (the straightforward baseline the 2x
    target refers to), ``numpy_blocked`` is
    :func:`~stewart_plan.reference_ik.numpy_legs_blocked`; the others are
    ``Kinematics.legs(..., mode=mode)`` through the public API (input validation
    included; ``compiled`` uses every core, ``compiled_1thread`` one; ``*_constant`` the
    same with the geometry-constant build, ``Kinematics(geometry="constant")``).  Rows:
    ``section, mode, n, repeats,
    best_s, median_s, per_s`` (pose pairs/s from the best time), ``max_abs_diff``
    (largest difference from numpy over all five quantities, m or rad), ``cores``,
    ``load_1min`` (the machine's load average before timing: other work skews results),
    ``ratio_to_numpy`` (per_s over numpy's) and ``ratio_to_best_numpy`` (over the
    faster numpy variant), None when that baseline did not run; a compiled row whose
    ``*_constant`` twin ran also has ``time_over_constant`` (its best time over the
    twin's: the cost of the geometry as parameters) and ``same_as_constant`` (1 when
    the two give the same bits).
    """
    from .kinematics import Kinematics

    modes = list(modes)
    known = IK_MODES
    for m in modes:
        if m not in known:
            raise input_error(f"'{m}' is not one of {', '.join(known)}", key="modes")
    if n < 1 or repeats < 1:
        raise input_error("n and repeats must be at least 1", key="n/repeats")
    platform = platform or Platform.paper()
    upper, lower = random_pose_pairs(platform, n, seed)
    reference = numpy_legs(platform, upper, lower)
    rows = []
    # one Kinematics: every mode is selectable per call (``compiled`` needs the kernels)
    kin = Kinematics(platform, mode="compiled" if any(m.startswith("compiled") for m in modes)
                     else "map")
    kin_c = Kinematics(platform, mode="compiled", geometry="constant") \
        if any(m.endswith("_constant") for m in modes) else None
    fns: dict[str, Callable[[], object]] = {}
    for mode in modes:
        k = kin_c if mode.endswith("_constant") else kin
        if mode == "numpy":
            fns[mode] = lambda: numpy_legs(platform, upper, lower)  # noqa: E731
        elif mode == "numpy_blocked":
            fns[mode] = lambda: numpy_legs_blocked(platform, upper, lower)  # noqa: E731
        elif mode.startswith("compiled_1thread"):
            fns[mode] = lambda k=k: _one_thread(k, lambda: k.legs(upper, lower))  # noqa: E731
        elif mode == "compiled_constant":
            fns[mode] = lambda: kin_c.legs(upper, lower)  # noqa: E731
        else:
            fns[mode] = (lambda mode=mode: kin.legs(upper, lower, mode=mode))  # noqa: E731
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    timed = time_interleaved(fns, repeats)
    for mode, (best, median, out) in timed.items():
        get = (lambda k: out[k]) if isinstance(out, dict) else (lambda k: getattr(out, k))
        diff = max(float(np.max(np.abs(get(k) - reference[k]))) for k in _IK_FIELDS)
        rows.append({"section": "ik", "mode": mode, "n": n, "repeats": repeats,
                     "best_s": best, "median_s": median, "per_s": n / best,
                     "max_abs_diff": diff, "cores": os.cpu_count(), "load_1min": load})
    base = next((r["per_s"] for r in rows if r["mode"] == "numpy"), None)
    best = max((r["per_s"] for r in rows if r["mode"].startswith("numpy")), default=None)
    for r in rows:
        r["ratio_to_numpy"] = r["per_s"] / base if base else None
        r["ratio_to_best_numpy"] = r["per_s"] / best if best else None
        twin = timed.get(r["mode"] + "_constant")
        if twin is not None:
            out = timed[r["mode"]][2]
            r["time_over_constant"] = r["best_s"] / twin[0]
            r["same_as_constant"] = int(all(getattr(out, k).tobytes()
                                            == getattr(twin[2], k).tobytes()
                                            for k in _IK_FIELDS))
    return rows


@register("ik", "IK fast path (length, stroke, psi, gamma, tilt) per evaluation mode vs numpy")
def ik_section(quick: bool) -> list[dict]:
    if quick:
        return ik_benchmark(n=2_000, repeats=1, modes=("numpy", "numpy_blocked", "map", "compiled",
                                                     "compiled_constant"))
    return ik_benchmark()


# --------------------------------------------------------------------------- driver

def run_benchmarks(only: Iterable[str] | None = None, quick: bool = False,
                   progress: Callable[[str], None] | None = None) -> dict[str, list[dict]]:
    """Run the registered sections (all, or those named in ``only``) -> {name: rows}."""
    names = [s.name for s in SECTIONS]
    chosen = list(names if only is None else only)
    for c in chosen:
        if c not in names:
            raise input_error(f"unknown benchmark '{c}'; expected one of {', '.join(names)}",
                              key="--only")
    results = {}
    for s in SECTIONS:
        if s.name in chosen:
            if progress:
                progress(f"running {s.name}: {s.description}")
            results[s.name] = s.func(quick)
    return results


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        if v != 0 and (abs(v) >= 1e5 or abs(v) < 1e-3):
            return f"{v:.3g}"
        return f"{v:.4g}"
    return str(v)


def format_table(results: dict[str, list[dict]]) -> str:
    """A plain-text table per section (columns = the union of the rows' keys)."""
    out = []
    for name, rows in results.items():
        if not rows:
            continue
        if name == "robustness":      # 100+ case rows: per family, then what to look at
            from .robustness import format_rows
            out += [f"[{name}]", format_rows(rows)]
            continue
        cols = [k for k in rows[0] if k != "section"]
        for r in rows[1:]:
            cols += [k for k in r if k not in cols and k != "section"]
        cells = [[_fmt(r.get(c)) for c in cols] for r in rows]
        width = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(cols)]
        out.append(f"[{name}]")
        out.append("  ".join(c.rjust(w) for c, w in zip(cols, width)))
        out.extend("  ".join(v.rjust(w) for v, w in zip(row, width)) for row in cells)
        out.append("")
    return "\n".join(out)


# --------------------------------------------------------------------------- planner

#: the benchmark problem (same as problems/bench_heave_saturating.toml)
BENCH_PROBLEM_TOML = """
[problem]
name = "bench_heave_saturating"
[base]
kind = "sines"
duration_s = 20.0
ramp_s = 1.5
[[base.sines]]
dof = "z"
amplitude_mm = 100.0
period_s = 6.0
[planner]
dt_s = 0.01
"""


def bench_problem(seconds: float, dt: float = 0.01):
    import tomllib
    from .problem import parse_problem
    data = tomllib.loads(BENCH_PROBLEM_TOML)
    data["base"]["duration_s"] = seconds
    data["planner"]["dt_s"] = dt
    return parse_problem(data, "bench_heave_saturating")


def plan_benchmark(knots=(500, 1000, 2000, 4000), ipopt_at=(2000,),
                   coarse_at=(2000,), repeats: int = 5, constant_at=(2000,)) -> list[dict]:
    """Solve the saturating-heave problem at several horizon lengths (100 Hz knots).

    The default solver (SQP on the banded QP) at every length, and IPOPT (the general
    NLP solver, the baseline) at the lengths in ``ipopt_at``, and the SQP with one
    control point per knot (instead of the default 30 ms intervals) at the lengths in
    ``coarse_at``, in the same run.  Each SQP time is the median of ``repeats`` solves;
    at the lengths in ``ipopt_at``, of twice as many, half of them right after IPOPT's
    (so a burst of other jobs on a shared machine weighs on both sides of the ratio).
    At the lengths in ``constant_at``, a ``sqp_constant`` row: the SQP with the
    geometry-constant build of the kinematics and the knot model (the platform's
    numbers compiled in), ``repeats`` solves alternating with as many of the default
    build; ``solve_s`` is its median, ``parameter_solve_s`` the default build's over the
    alternating solves, ``time_over_constant`` their ratio and ``same_plan`` 1 when the
    two plans hold the same bits.
    """
    from dataclasses import replace as _replace
    from .pipeline import plan_problem
    from .planner import residual_stats
    from .kinematics import Kinematics
    rows = []
    kin = None
    cases = ([(k, "sqp") for k in knots] + [(k, "ipopt") for k in ipopt_at]
             + [(k, "sqp_1knot") for k in coarse_at])
    sqp_at: dict[int, tuple] = {}      # knots -> (problem, solve times, row) of the SQP

    def timed(pr, n, baseline):
        """n solves' times, the first result, the last wall time."""
        solves, first, wall = [], None, 0.0
        for rep in range(n):
            t0 = time.perf_counter()
            res = plan_problem(pr, kin, with_baseline=baseline and rep == 0)
            wall = time.perf_counter() - t0
            solves.append(res.plan.solver.solve_time_s)
            if first is None:
                first = res
        return solves, first, wall

    for k, solver in cases:
        pr = bench_problem((k - 1) * 0.01)
        pr = _replace(pr, planner=_replace(pr.planner, solver=solver.split("_")[0],
                                           control_every=1 if solver == "sqp_1knot" else 0))
        kin = kin or Kinematics(pr.platform)
        # the median of ``repeats`` solves (IPOPT, the slow baseline, once): one solve on
        # a shared machine is noisy
        solves, res, wall = timed(pr, 1 if solver == "ipopt" else repeats, True)
        if solver == "ipopt" and k in sqp_at:
            # as many SQP solves again right after IPOPT's: the ratio's two sides then
            # see the same machine (a burst of other jobs of a few seconds had landed on
            # all five SQP solves, 0.25-0.29 s where they take 0.20-0.22)
            pr_sqp, before, row = sqp_at[k]
            after, _, _ = timed(pr_sqp, repeats, False)
            both = before + after
            row.update(solve_s=float(np.median(both)), repeats=len(both),
                       solve_ms_per_knot=1e3 * float(np.median(both)) / k)
        s = dict(res.plan.solver.to_dict(), solve_time_s=float(np.median(solves)))
        z = res.residual.to_report()["z_mm"]["rms"]
        zb = residual_stats(res.baseline.t, res.baseline.residual).to_report()["z_mm"]["rms"] \
            if res.baseline is not None else float("nan")
        rows.append({"knots": k, "solver": solver, "solve_s": s["solve_time_s"],
                     "setup_s": s["setup_time_s"],
                     "iterations": s["iterations"], "rounds": s.get("rounds", 0),
                     "qp_iterations": s.get("qp_iterations", 0),
                     "rows": s.get("rows", 0), "solve_ms_per_knot": 1e3 * s["solve_time_s"] / k,
                     "wall_s": wall, "repeats": len(solves),
                     "feasible": int(res.check.feasible),
                     "z_rms_over_clip": z / zb if zb > 0 else float("nan")})
        if solver == "sqp":
            sqp_at[k] = (pr, solves, rows[-1])
    for k in constant_at:
        rows.append(constant_geometry_row(bench_problem((k - 1) * 0.01), k, repeats, kin))
    return rows


def constant_geometry_row(pr, k: int, repeats: int, kin) -> dict:
    """The SQP on ``pr`` (``k`` knots) with the geometry-constant build against the
    default one, ``repeats`` solves each, alternating (which goes first alternates too)."""
    from .kinematics import Kinematics
    from .pipeline import plan_problem
    from .planner.rows import KnotModel, use_knot_model
    kin = kin or Kinematics(pr.platform)
    kin_c = Kinematics(pr.platform, geometry="constant")
    # (the benchmark's force limits lie far from its forces: its plans have no force rows)
    model_c = KnotModel(pr.platform, geometry="constant", forces=False)

    def par():
        return plan_problem(pr, kin, with_baseline=False)

    def con():
        with use_knot_model(model_c):
            return plan_problem(pr, kin_c, with_baseline=False)

    times: dict = {par: [], con: []}
    plans: dict = {}
    for rep in range(repeats):
        for f in ((par, con) if rep % 2 == 0 else (con, par)):
            res = f()
            times[f].append(res.plan.solver.solve_time_s)
            plans[f] = res.plan.upper
    tp, tc = float(np.median(times[par])), float(np.median(times[con]))
    return {"knots": k, "solver": "sqp_constant", "solve_s": tc,
            "solve_ms_per_knot": 1e3 * tc / k, "repeats": repeats,
            "parameter_solve_s": tp, "time_over_constant": tp / tc,
            "same_plan": int(plans[par].tobytes() == plans[con].tobytes())}


@register("plan", "saturating heave: planner solve time vs horizon (target <= 0.5 s at 2000 knots)")
def plan_section(quick: bool) -> list[dict]:
    if quick:
        return plan_benchmark((200, 400), ipopt_at=(200,), coarse_at=(200,), repeats=1,
                              constant_at=(200,))
    return plan_benchmark((500, 1000, 2000, 4000), ipopt_at=(2000,))


def mpc_step_benchmark(steps: int = 200, horizon: float = 2.0, dt: float = 0.02) -> dict:
    """The MPC in closed loop at 50 Hz on the saturating-heave benchmark.

    Heave 100 mm at 6 s, ramped in over 1.5 s.  Every 20 ms the controller plans a 2 s
    window from the state its previous plan reached one knot later (warm start = the
    previous control points), and that state is applied.  Reports the median and 90th
    percentile step time (ms), and the worst excess over a limit of the applied
    trajectory (a fraction of the limit's scale; 0 = every limit kept).
    """
    from .kinematics import Kinematics
    from .motion import RampedIn, SineComponent, Sines
    from .planner import PlannerOptions, RecedingHorizonMPC, hold_reference
    from .planner.rows import knot_model
    kin = Kinematics(Platform.paper())
    mpc = RecedingHorizonMPC(kin, horizon, dt)
    K = mpc.K
    p = kin.platform
    motion = RampedIn(Sines((SineComponent(2, 0.1, 6.0, 0.0),), np.zeros(6), None), 1.5,
                      np.zeros(6))
    times, ok = [], 0
    dev = np.zeros(18)
    d_prev = None
    applied = []
    for i in range(steps):
        t = (i + np.arange(K)) * dt
        b = motion.evaluate(t)
        ref = hold_reference(t, p.home_pose())
        d_prev, st = mpc.step(ref, b, mpc.initial_points(dev), d_prev)
        times.append(st.step_time_s)
        ok += st.success
        applied.append(ref.state(0) + dev)
        dev = mpc.state_at(d_prev, 1)
    Y = np.array(applied)
    tt = np.arange(steps) * dt
    b = motion.evaluate(tt)
    legs = kin.inverse(Y[:, 0:6], b.pose, Y[:, 6:12], b.rate, Y[:, 12:18], b.acc)
    model = knot_model(p, forces=False)
    lo, hi = model.true_bounds()
    scale = model.rows.knot_bounds(p, PlannerOptions(), ik_only=True)[2]
    values = {"length": legs.length, "psi": legs.psi, "gamma": legs.gamma,
              "speed": legs.velocity, "accel": legs.acceleration}
    worst = max(float(np.max(np.maximum(lo[c] - g, g - hi[c]) / scale[c]))
                for c, g in ((model.rows[n].cols, v) for n, v in values.items()))
    return {"window_knots": K, "steps": steps, "step_median_ms": 1e3 * float(np.median(times)),
            "step_p90_ms": 1e3 * float(np.percentile(times, 90)), "qp_success": ok,
            "closed_loop_worst_violation": max(worst, 0.0),
            "z_rms_mm": float(np.sqrt(np.mean((Y[:, 2] - p.home_pose()[2]) ** 2)) * 1e3)}


@register("receding", "receding-horizon step: 2 s window at 50 Hz (100 knots), target <= 5 ms median")
def receding_section(quick: bool) -> list[dict]:
    return [mpc_step_benchmark(steps=5 if quick else 250)]


@register("smoothing", "ruckig: 60 s of six actuators at 1 kHz (target <= 1 s)")
def smoothing_section(quick: bool) -> list[dict]:
    from .smoothing.benchmark import benchmark_smoothing
    r = benchmark_smoothing(seconds=5.0 if quick else 60.0)
    return [{k: v for k, v in r.items() if isinstance(v, (int, float))}]


@register("control", "causal controller in closed loop per control rate, paced on the clock: "
                     "fast tick p50/p99/max, deadline misses, its CPU time, MPC jobs and "
                     "overruns, the load; with a payload and force limits too")
def control_section(quick: bool) -> list[dict]:
    from .bench_control import control_benchmark
    return control_benchmark(quick)


# --------------------------------------------------------------------------- robustness

@register("robustness", "robustness corpus (problems/robustness): every case planned and "
                        "checked independently, per family")
def robustness_section(quick: bool) -> list[dict]:
    """The corpus of ``problems/robustness/generate.py`` (seed 0) written into a temporary
    folder, each case planned by ``pipeline.plan_problem`` and checked by
    :func:`stewart_plan.robustness.independent_check`: one row per case
    (``kind = "case"``), then one per family and one for all (``kind = "family"``); the
    random family's plans are smoothed and their setpoints checked too (``refused``).
    The cases slower than :data:`~stewart_plan.robustness.RETIME_MS_PER_KNOT` are timed
    twice more at the end, each counted at the median of its three solves
    (:func:`~stewart_plan.robustness.retime`).  ``quick``: the fast subset (12 cases, 3-8 s
    horizons)."""
    from .robustness import run_corpus
    return run_corpus(subset="quick" if quick else None, retimed=True)


# --------------------------------------------------------------------------- operability

def operability_benchmark(workers=(1, 2), records: int = 16, duration_s: float = 10.0
                          ) -> list[dict]:
    """Records per minute of ``stewart-plan operability`` on LocalClusters of 1 and 2
    worker processes (and the ratio to 1 worker).

    The sweep is problems/operability/vessel.toml (the box barge, 1:25) over Hs 1-3 m
    and Tp 8-10 s at 165 deg, ``records`` records of ``duration_s`` s (model time).  The
    clock runs from the first submit to the last stored record; the cluster is started
    and every worker has imported the planner (one warm-up record each, not counted)
    before it starts.  The rate is what a long sweep gets, without start-up.
    """
    import tempfile
    from pathlib import Path

    from .operability import dask_client, run_sweep
    from .operability.records import run_record
    from .operability.sweep import loads_sweep
    vessel = Path(__file__).resolve().parent.parent / "problems" / "operability" / "vessel.toml"
    seeds = max(1, records // 4)
    text = (f"[sweep]\nproblem = {json_str(vessel)}\nhs_m = [1.0, 3.0]\ntp_s = [8, 10]\n"
            f"heading_deg = [165]\nseeds = {list(range(seeds))}\nduration_s = {duration_s}\n")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        sweep = loads_sweep(text, str(Path(tmp) / "sweep.toml"))
        warm = sweep.records()[-1]
        for n in workers:
            with dask_client(n) as client:
                # warm-up: one record on every worker (imports, compiled kernels); a
                # worker that dies meanwhile is replaced under another address, which
                # a strict restriction would wait for forever
                client.gather([client.submit(run_record, warm, key=f"warm-{n}-{i}",
                                             workers=[w], pure=False,
                                             allow_other_workers=True)
                               for i, w in enumerate(client.scheduler_info()["workers"])])
                t0 = time.perf_counter()
                res = run_sweep(sweep, Path(tmp) / f"out{n}", client=client, progress=False,
                                figures=False)
                wall = time.perf_counter() - t0
            cpu = sum(r.wall_time_s for r in res.records)
            rows.append({"workers": n, "records": len(res.records), "duration_s": duration_s,
                         "wall_s": wall, "records_per_min": 60.0 * len(res.records) / wall,
                         "mean_record_s": cpu / len(res.records), "failed": res.failed,
                         "cores": os.cpu_count(),
                         "load_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None})
    one = next((r["records_per_min"] for r in rows if r["workers"] == 1), None)
    for r in rows:
        r["ratio_to_1_worker"] = r["records_per_min"] / one if one else None
    return rows


def json_str(path) -> str:
    """A TOML basic string of a path (JSON string syntax is valid TOML)."""
    import json
    return json.dumps(str(path))


@register("operability", "operability sweep: records per minute on 1 and 2 Dask worker processes")
def operability_section(quick: bool) -> list[dict]:
    if quick:
        return operability_benchmark(workers=(1, 2), records=4, duration_s=2.0)
    return operability_benchmark(workers=(1, 2), records=24, duration_s=30.0)


@register("check", "check of a 1,000,000-row pose CSV and leg-setpoint CSV (target <= 10 s, "
                   "<= 30 s with -o figures), against numpy.loadtxt of the same file")
def check_section(quick: bool) -> list[dict]:
    return check_benchmark(rows=20_000 if quick else ROWS)


@register("forces", "force and power rows: the 2,000-knot benchmark with a payload and force "
                    "limits over its time without them (target <= 1.5x), and the robustness "
                    "corpus with a payload (target median <= 0.3, worst <= 1 ms per knot)")
def forces_section(quick: bool) -> list[dict]:
    from .bench_forces import force_corpus_benchmark, force_plan_benchmark
    if quick:
        return (force_plan_benchmark(bench_problem, knots=200, repeats=1)
                + force_corpus_benchmark("quick"))
    return force_plan_benchmark(bench_problem) + force_corpus_benchmark()

"""The robustness corpus: plan every case and check each plan independently.

``problems/robustness/generate.py`` writes the corpus (seeded problem files and CSV
logs); :func:`run_corpus` plans each case in-process with
:func:`stewart_plan.pipeline.plan_problem` and checks every plan with
:func:`independent_check`, which does *not* use the planner's constraint evaluation:

* leg lengths from the plan's poses (:meth:`Kinematics.legs`, compared with the
  plain-numpy formulas of :func:`stewart_plan.reference_ik.numpy_legs` as a cross-check);
  strokes in [0, S];
* leg speeds and accelerations by finite differences of those lengths on the knot grid
  (central, second order; one-sided second order at the two end knots) against the
  actuator limits, with a tolerance from the truncation error estimated from higher
  differences of the same lengths (:func:`fd_rates`);
* joint angles psi, gamma (and tilt under the hardware model) from the kinematics;
* the plan's base against the problem's base motion evaluated on the knots;
* no NaN or infinity in any array of the plan, or in its report.

The ``random`` family is also smoothed into setpoints as ``stewart-plan run`` would
(:func:`setpoint_check`): a plan that keeps every limit must give setpoints that do
(``refused`` counts those that do not).  ``stewart-plan bench --only robustness``
(:mod:`stewart_plan.bench`) runs it and reports per family.
"""
from __future__ import annotations

import importlib.util
import json
import math
import time
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .errors import SolverError, StewartInputError
from .kinematics import Kinematics

if TYPE_CHECKING:
    from .pipeline import PlanResult

#: the corpus generator (committed in the repository, not in the package)
GENERATOR = Path(__file__).resolve().parent.parent / "problems" / "robustness" / "generate.py"
#: a solve slower than this per knot is listed as slow (the worst case's time budget)
SLOW_MS_PER_KNOT = 1.0
#: a case slower than this (ms per knot) is solved RETIMES times more (:func:`retime`)
RETIME_MS_PER_KNOT, RETIMES = 0.5, 2
#: safety factors on the truncation-error estimates of :func:`fd_rates`
SPEED_FACTOR = 2.0
ACCEL_FACTOR = 4.0
#: a limit counts as kept up to this fraction of its scale (as stewart_plan.feasibility does)
REL_TOL = 1e-6
#: the plan's base equals the problem's base motion to this (m, rad)
BASE_TOL = 1e-9


def load_generator():
    """The module ``problems/robustness/generate.py`` (it needs the repository)."""
    if not GENERATOR.is_file():
        raise FileNotFoundError(f"{GENERATOR}: the corpus generator is in the repository "
                                "checkout, not in an installed package")
    import sys
    name = "stewart_robustness_generate"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, GENERATOR)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod          # dataclasses look their module up while it loads
    try:
        spec.loader.exec_module(mod)
    except BaseException:
        del sys.modules[name]
        raise
    return mod


# --------------------------------------------------------------------------- the check

def fd_rates(length: np.ndarray, h: float, max_jerk: float | None = None
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Leg speeds and accelerations by finite differences, and their error bounds.

    ``length`` (K, 6) m on a uniform grid of step ``h`` s, K >= 5.  Returns
    ``(speed, accel, speed_tol, accel_tol)``, each (K, 6) (m/s, m/s^2).

    Interior knots: ``v = (l[k+1] - l[k-1]) / 2h`` with truncation error
    ``h^2/6 l'''``, ``a = (l[k+1] - 2 l[k] + l[k-1]) / h^2`` with error ``h^2/12 l''''``;
    the end knots use the one-sided second-order formulas (errors ``h^2/3 l'''`` and
    ``11 h^2/12 l''''``).  ``l'''`` and ``l''''`` are estimated by the central (or, at
    the ends, one-sided) third and fourth differences of the same data, and the
    tolerance at a knot is the largest estimate over it and its two neighbours, times
    ``SPEED_FACTOR`` = 2 and ``ACCEL_FACTOR`` = 4.  The factors cover the planner's
    deviation, whose jerk is piecewise constant over control intervals of whole knots
    (3 by default) with jumps at knots: for a length whose jerk is constant over 3 or
    more knots and jumps between them, the second difference's error is at most 3 times
    the estimate and the first difference's 1.4 times (measured on random jerks,
    ``tests/test_robustness.py``), where a smooth length gives 1.  Knot values alone
    cannot bound the error of a length whose jerk changes at every knot (the planner's
    one-knot fallback, ``solver.control_every_fallback``): the estimate can then be too
    small, so a break found on such a plan needs a look.  Rounding (about 1e-16 m over
    h or h^2) is far below these and below the ``REL_TOL`` of the limit added by the
    caller.

    At an end the one-sided formulas see no jerk change inside their stencil: the
    plan's last control interval is shorter than the others when the horizon is not a
    whole number of them, so its jerk differs from that of the knots before it, and a
    jump Δj at the last knot but one moves the end's acceleration estimate by
    (2/3) h Δj while moving its fourth-difference estimate by only (1/6) h Δj (less
    still when the jerk also drifts).  With ``max_jerk`` (m/s^3, the platform's leg
    jerk limit) the end tolerances are therefore at least the formulas' error bounds
    for any length whose jerk stays within it (Peano kernels of the one-sided
    stencils, exact for cubics and quadratics): (4/3) h max_jerk for the acceleration
    (attained by a jerk switching from +max_jerk to -max_jerk one knot before the end)
    and h^2/3 max_jerk for the speed.
    """
    l = np.asarray(length, float)
    K = l.shape[0]
    if K < 5:
        raise ValueError("finite differences need at least 5 knots")
    v = np.empty_like(l)
    a = np.empty_like(l)
    ev = np.zeros_like(l)
    ea = np.zeros_like(l)
    v[1:-1] = (l[2:] - l[:-2]) / (2 * h)
    a[1:-1] = (l[2:] - 2 * l[1:-1] + l[:-2]) / h**2
    # central third and fourth differences at k = 2 .. K-3
    d3 = l[4:] - 2 * l[3:-1] + 2 * l[1:-3] - l[:-4]                   # 2 h^3 l'''
    d4 = l[4:] - 4 * l[3:-1] + 6 * l[2:-2] - 4 * l[1:-3] + l[:-4]     # h^4 l''''
    ev[2:-2] = np.abs(d3) / (12 * h)                                 # h^2/6 |l'''|
    ea[2:-2] = np.abs(d4) / (12 * h**2)                              # h^2/12 |l''''|
    ev[1], ev[-2] = ev[2], ev[-3]
    ea[1], ea[-2] = ea[2], ea[-3]
    # ends: one-sided second order, with forward/backward 3rd and 4th differences
    for k, s in ((0, 1), (K - 1, -1)):
        p = [l[k + s * j] for j in range(5)]
        v[k] = s * (-3 * p[0] + 4 * p[1] - p[2]) / (2 * h)
        a[k] = (2 * p[0] - 5 * p[1] + 4 * p[2] - p[3]) / h**2
        ev[k] = np.abs(-p[0] + 3 * p[1] - 3 * p[2] + p[3]) / (3 * h)            # h^2/3 |l'''|
        ea[k] = 11 * np.abs(p[0] - 4 * p[1] + 6 * p[2] - 4 * p[3] + p[4]) / (12 * h**2)
    # the largest estimate over each knot and its neighbours
    def widen(e):
        w = e.copy()
        w[1:] = np.maximum(w[1:], e[:-1])
        w[:-1] = np.maximum(w[:-1], e[1:])
        return w
    tv, ta = SPEED_FACTOR * widen(ev), ACCEL_FACTOR * widen(ea)
    if max_jerk is not None:
        for k in (0, K - 1):
            tv[k] = np.maximum(tv[k], h**2 / 3 * max_jerk)
            ta[k] = np.maximum(ta[k], 4 * h / 3 * max_jerk)
    return v, a, tv, ta


def _finite(obj) -> bool:
    """True when no number in ``obj`` (arrays, dicts, lists, floats) is NaN or inf."""
    if isinstance(obj, np.ndarray):
        return obj.dtype.kind not in "fc" or bool(np.all(np.isfinite(obj)))
    if isinstance(obj, float):
        return math.isfinite(obj)
    if isinstance(obj, dict):
        return all(_finite(v) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return all(_finite(v) for v in obj)
    return True


def plan_arrays_finite(plan) -> list[str]:
    """Names of the plan's arrays (and leg-state fields) that hold NaN or inf."""
    bad = []
    for f in fields(plan):
        v = getattr(plan, f.name)
        if f.name == "legs":
            bad += [f"legs.{g.name}" for g in fields(v)
                    if getattr(v, g.name) is not None and not _finite(getattr(v, g.name))]
        elif isinstance(v, (np.ndarray, dict)) and not _finite(v):
            bad.append(f.name)
    return bad


def independent_check(problem, plan, kin: Kinematics | None = None) -> dict:
    """Check ``plan`` (a :class:`~stewart_plan.planner.Plan` of ``problem``) against every
    actuator and joint limit without the planner's own constraint evaluation.

    Returns ``{"breaks": [...], "nan": [...], "base_error": float,
    "ik_crosscheck_m": float, "worst": {limit: excess}}``.  Each break is
    ``{"limit", "leg", "t_s", "value", "bound", "tolerance", "unit"}`` at the worst knot
    of that limit and leg; ``worst`` is the largest (value - bound - tolerance) per
    limit in the limit's unit (negative: kept with that margin), ``over`` the same
    without the tolerance; ``fd_tolerance`` the largest FD tolerances (mm/s, mm/s^2).
    ``nan`` names the arrays holding NaN or inf.
    """
    from .reference_ik import numpy_legs
    p = problem.platform
    kin = kin or Kinematics(p)
    out: dict = {"breaks": [], "nan": plan_arrays_finite(plan), "worst": {}, "over": {}}
    if out["nan"]:
        return out
    t = plan.t
    h = plan.dt
    knots = problem.knot_times()
    if t.shape != knots.shape or np.max(np.abs(t - knots), initial=0.0) > 1e-9:
        out["breaks"].append({"limit": "knots", "leg": None, "t_s": float(t[0]),
                              "value": float(t.size), "bound": float(knots.size),
                              "tolerance": 0.0, "unit": "knots"})
        return out
    base = problem.base.evaluate(t)
    out["base_error"] = float(np.max(np.abs(plan.base - base.pose), initial=0.0))
    if out["base_error"] > BASE_TOL:
        k = int(np.argmax(np.abs(plan.base - base.pose).max(axis=1)))
        out["breaks"].append({"limit": "base", "leg": None, "t_s": float(t[k]),
                              "value": out["base_error"], "bound": 0.0,
                              "tolerance": BASE_TOL, "unit": "m, rad"})
    legs = kin.legs(plan.upper, base.pose)
    ref = numpy_legs(p, plan.upper, base.pose)
    out["ik_crosscheck_m"] = float(max(np.max(np.abs(legs.length - ref["length"])),
                                       np.max(np.abs(legs.psi - ref["psi"])),
                                       np.max(np.abs(legs.gamma - ref["gamma"]))))
    stroke = legs.length - p.min_length
    checks = [("stroke_min", -stroke, 0.0, REL_TOL * p.stroke, 1e3, "mm"),
              ("stroke_max", stroke, p.stroke, REL_TOL * p.stroke, 1e3, "mm")]
    joint = p.universal_limit if p.joint_model == "hardware" else p.joint_limit
    checks += [("psi", np.abs(legs.psi), joint, REL_TOL * joint, 180 / np.pi, "deg"),
               ("gamma", np.abs(legs.gamma), joint, REL_TOL * joint, 180 / np.pi, "deg")]
    if p.joint_model == "hardware":
        checks.append(("tilt", legs.tilt, p.spherical_limit, REL_TOL * p.spherical_limit,
                       180 / np.pi, "deg"))
    if t.size >= 5:
        v, a, tv, ta = fd_rates(legs.length, h, p.max_jerk)
        checks += [("speed", np.abs(v), p.max_speed, REL_TOL * p.max_speed + tv, 1e3, "mm/s"),
                   ("accel", np.abs(a), p.max_accel, REL_TOL * p.max_accel + ta, 1e3,
                    "mm/s^2")]
        out["fd_tolerance"] = {"speed_mm_s": float(tv.max() * 1e3),
                               "accel_mm_s2": float(ta.max() * 1e3)}
    for name, value, bound, tol, unit_f, unit in checks:
        tol = np.broadcast_to(tol, value.shape)
        excess = value - bound - tol            # (K, 6): > 0 breaks the limit
        out["worst"][name] = float(excess.max() * unit_f)
        out["over"][name] = float((value - bound).max() * unit_f)
        for leg in range(6):
            k = int(np.argmax(excess[:, leg]))
            if excess[k, leg] > 0:
                out["breaks"].append({"limit": name, "leg": leg + 1, "t_s": float(t[k]),
                                      "value": float((value[k, leg]) * unit_f),
                                      "bound": float(bound * unit_f),
                                      "tolerance": float(tol[k, leg] * unit_f),
                                      "unit": unit})
    return out


# --------------------------------------------------------------------------- setpoints

def setpoint_check(problem, plan) -> dict:
    """Smooth ``plan`` into setpoints as ``stewart-plan run`` does (the problem's
    ``[smoothing]``: rate, homing, parking) and check them against every actuator limit.

    Returns ``{"feasible", "limits", "phases", "margins", "late_s", "smooth_s"}``: the
    check's verdict, the limits it found broken and the phases they lie in (``homing``,
    ``compensation``, ``parking``), and per phase the smallest margins of the stroke
    (mm, to either end), the speed (mm/s) and the acceleration (mm/s^2) over its samples
    (None for an empty phase); ``late_s`` the largest lateness of a knot.
    """
    from .feasibility import check_setpoints
    from .smoothing import PHASES, KnotStates, smooth
    p = problem.platform
    sm = problem.smoothing
    t0 = time.perf_counter()
    sp = smooth(p, KnotStates.from_leg_states(plan.t, plan.legs), rate_hz=sm.rate_hz,
                homing=sm.homing, parking=sm.parking)
    chk = check_setpoints(p, sp.t, sp.stroke, sp.velocity, sp.acceleration, source="setpoints")
    out = {"feasible": bool(chk.feasible), "limits": sorted({v.limit for v in chk.violations}),
           "phases": sorted({PHASES[int(sp.phase[np.searchsorted(sp.t, v.t_start_s - 1e-9)
                                                    .clip(0, sp.t.size - 1)])]
                             for v in chk.violations}),
           "margins": {}, "late_s": float(np.max(sp.lateness, initial=0.0)),
           "smooth_s": time.perf_counter() - t0}
    for i, name in enumerate(PHASES):
        on = sp.phase == i
        if not on.any():
            out["margins"][name] = None
            continue
        D = sp.stroke[on]
        out["margins"][name] = {
            "stroke_mm": 1e3 * float(min(D.min(), p.stroke - D.max())),
            "speed_mm_s": 1e3 * float(p.max_speed - np.abs(sp.velocity[on]).max()),
            "accel_mm_s2": 1e3 * float(p.max_accel - np.abs(sp.acceleration[on]).max())}
    return out


# --------------------------------------------------------------------------- one case

@dataclass(frozen=True)
class CaseResult:
    """What planning and checking one corpus file gave (see :func:`run_case`): ``row``
    the benchmark table's row (column -> value), ``result`` the plan (None on exit 2 or
    a solver error), ``check`` the :func:`independent_check` of it."""

    row: dict
    result: PlanResult | None = None
    check: dict | None = None


def run_case(path, kin_cache: dict | None = None, outdir=None,
             setpoints: bool | None = None) -> CaseResult:
    """Plan the problem file ``path`` with :func:`pipeline.plan_problem` (no clipping
    baseline) and check the plan independently; with ``outdir`` also write
    ``plan.csv``/``report.json`` there (:func:`pipeline.write_plan`).  With
    ``setpoints`` (default: for the ``random`` family) also smooth the plan and check
    the setpoints (:func:`setpoint_check`).

    The row: ``family, case, exit_code`` (0/1 as the CLI's; 2 for a
    :class:`StewartInputError`, a defect here; 1 with ``no_plan`` for a
    :class:`SolverError` or any other exception, status ``crash: <type>``, also
    defects), ``status``, ``converged``, ``initial``,
    ``knots``, ``solve_s`` (solver.solve_time_s), ``wall_s`` (load + plan + check),
    ``solve_ms_per_knot``, ``wall_ms_per_knot``, ``plan_cpu_ms_per_knot`` (the
    process's CPU time of :func:`pipeline.plan_problem` per knot: on a shared machine
    it counts this work alone, where the wall-clock times count the others' too),
    ``breaks`` (count of the independent
    check's findings), ``break_limits``, ``nan``, ``error``; with ``setpoints``:
    ``sp_feasible``, ``refused`` (1 when the plan keeps every limit and its setpoints
    do not: ``stewart-plan run`` would refuse their export), ``sp_break``
    (limits@phases), the smallest stroke margins of the homing and parking moves
    (``home_stroke_mm``, ``park_stroke_mm``), their smallest speed margins
    (``home_speed_mm_s``, ``park_speed_mm_s``) and ``late_s``.
    """
    from .pipeline import plan_problem, write_plan
    from .problem import load_problem
    path = Path(path)
    family = path.stem.split("__", 1)[0]
    row = {"family": family, "case": path.name, "exit_code": None, "status": None,
           "converged": None, "initial": None, "knots": 0, "solve_s": 0.0, "wall_s": 0.0,
           "solve_ms_per_knot": 0.0, "wall_ms_per_knot": 0.0, "plan_cpu_ms_per_knot": 0.0,
           "breaks": 0,
           "break_limits": "", "nan": 0, "no_plan": 0, "fine_control": 0,
           "speed_over_mm_s": None, "accel_over_mm_s2": None, "fd_tol_speed_mm_s": None,
           "fd_tol_accel_mm_s2": None, "error": "", "sp_feasible": None, "refused": 0,
           "sp_break": "", "home_stroke_mm": None, "park_stroke_mm": None,
           "home_speed_mm_s": None, "park_speed_mm_s": None, "late_s": None}
    if setpoints is None:
        setpoints = family == "random"
    t0 = time.perf_counter()
    try:
        problem = load_problem(path)
        kin = None
        if kin_cache is not None:
            key = problem.platform.fingerprint()     # geometry and limits
            kin = kin_cache.get(key)
            if kin is None:
                kin = kin_cache[key] = Kinematics(problem.platform)
        cpu0 = time.process_time()
        pr = plan_problem(problem, kin, with_baseline=False)
        cpu = time.process_time() - cpu0
    except StewartInputError as exc:
        row.update(exit_code=2, error=str(exc), wall_s=time.perf_counter() - t0)
        return CaseResult(row)
    except SolverError as exc:
        row.update(exit_code=1, no_plan=1, status=exc.status, error=str(exc),
                   wall_s=time.perf_counter() - t0)
        return CaseResult(row)
    except (KeyboardInterrupt, MemoryError):
        raise
    except Exception as exc:   # the CLI would print a traceback (exit 1): a defect too
        row.update(exit_code=1, no_plan=1, status=f"crash: {type(exc).__name__}",
                   error=" ".join(str(exc).split()), wall_s=time.perf_counter() - t0)
        return CaseResult(row)
    chk = independent_check(problem, pr.plan, kin)
    if setpoints:
        try:
            spc = setpoint_check(problem, pr.plan)
        except (StewartInputError, SolverError) as exc:   # no setpoints from it: a defect
            spc = {"feasible": False, "limits": ["smoothing"], "phases": [str(exc)],
                   "margins": {}, "late_s": None}
        mg = spc["margins"]
        row.update(sp_feasible=int(spc["feasible"]),
                   refused=int(pr.check.feasible and not spc["feasible"]),
                   sp_break=",".join(spc["limits"]) + ("@" + ",".join(spc["phases"])
                                                       if spc["phases"] else ""),
                   late_s=spc["late_s"])
        for key, phase in (("home", "homing"), ("park", "parking")):
            if mg.get(phase):
                row[f"{key}_stroke_mm"] = mg[phase]["stroke_mm"]
                row[f"{key}_speed_mm_s"] = mg[phase]["speed_mm_s"]
    report = pr.report()
    try:
        json.dumps(report, allow_nan=False, default=float)
    except ValueError:
        chk["nan"].append("report.json")
    if outdir is not None:
        write_plan(pr, outdir, report)
    wall = time.perf_counter() - t0
    s = pr.plan.solver
    k = int(pr.plan.t.size)
    solve = float(s.solve_time_s)
    row.update(exit_code=pr.exit_code, status=s.text,
               converged=int(pr.converged),
               initial=str(s.initial.used if s.initial is not None else None), knots=k,
               solve_s=solve,
               wall_s=wall, solve_ms_per_knot=1e3 * solve / k, wall_ms_per_knot=1e3 * wall / k,
               plan_cpu_ms_per_knot=1e3 * cpu / k,
               breaks=len(chk["breaks"]),
               break_limits=",".join(sorted({b["limit"] for b in chk["breaks"]})),
               nan=int(bool(chk["nan"])),
               fine_control=int(bool(s.control_every_fallback)),
               speed_over_mm_s=chk["over"].get("speed"),
               accel_over_mm_s2=chk["over"].get("accel"),
               fd_tol_speed_mm_s=chk.get("fd_tolerance", {}).get("speed_mm_s"),
               fd_tol_accel_mm_s2=chk.get("fd_tolerance", {}).get("accel_mm_s2"))
    return CaseResult(row, pr, chk)


# --------------------------------------------------------------------------- the corpus

def _pct(x, q):
    return float(np.percentile(x, q)) if len(x) else 0.0


def family_rows(case_rows: list[dict]) -> list[dict]:
    """One summary row per family, and one for the whole corpus (``family = "all"``)."""
    order = ["sea", "log", "limits", "receding", "long", "random"]
    fams = sorted({r["family"] for r in case_rows}, key=lambda f: (order + [f]).index(f))
    out = []
    for fam in fams + ["all"]:
        rs = [r for r in case_rows if fam == "all" or r["family"] == fam]
        solved = [r for r in rs if r["knots"]]
        needed = [r for r in solved if r["solve_s"] > 0]      # exact inversion failed
        per = [r["solve_ms_per_knot"] for r in needed]
        cpu = [r.get("plan_cpu_ms_per_knot", 0.0) for r in needed]
        wall = [r["wall_ms_per_knot"] for r in solved]
        out.append({
            "kind": "family", "family": fam, "cases": len(rs),
            "exit0": sum(r["exit_code"] == 0 for r in rs),
            "exit1": sum(r["exit_code"] == 1 for r in rs),
            "exit2": sum(r["exit_code"] == 2 for r in rs),
            "no_plan": sum(r["no_plan"] for r in rs),
            "cases_breaking": sum(r["breaks"] > 0 for r in rs),
            "breaks": sum(r["breaks"] for r in rs),
            "nan": sum(r["nan"] for r in rs),
            "not_converged": sum(r["converged"] == 0 for r in rs),
            "solved": len(needed),
            "solve_ms_per_knot_median": _pct(per, 50),
            "solve_ms_per_knot_p95": _pct(per, 95),
            "solve_ms_per_knot_worst": max(per, default=0.0),
            "plan_cpu_ms_per_knot_median": _pct(cpu, 50),
            "plan_cpu_ms_per_knot_worst": max(cpu, default=0.0),
            "wall_ms_per_knot_median": _pct(wall, 50),
            "wall_ms_per_knot_p95": _pct(wall, 95),
            "wall_ms_per_knot_worst": max(wall, default=0.0),
            "slow": sum(r["solve_ms_per_knot"] > SLOW_MS_PER_KNOT for r in rs),
            "smoothed": sum(r.get("sp_feasible") is not None for r in rs),
            "refused": sum(r.get("refused", 0) for r in rs),
            "park_stroke_mm_min": _least(rs, "park_stroke_mm"),
            "home_stroke_mm_min": _least(rs, "home_stroke_mm"),
            "park_speed_mm_s_min": _least(rs, "park_speed_mm_s"),
            "late_s_max": max((r["late_s"] for r in rs if r.get("late_s") is not None),
                              default=None),
            "knots": sum(r["knots"] for r in rs),
            "wall_s": sum(r["wall_s"] for r in rs),
        })
    return out


def _least(rows: list[dict], key: str):
    vals = [r[key] for r in rows if r.get(key) is not None]
    return min(vals) if vals else None


def retime(rows: list[dict], paths, kins: dict | None = None,
           above_ms: float = RETIME_MS_PER_KNOT, times: int = RETIMES) -> None:
    """Solve the case rows ``rows`` (of :func:`run_case`, from ``paths``) slower than
    ``above_ms`` per knot ``times`` times more, pass after pass, and count each at the
    median of its runs, in place (``solve_s``, ``solve_ms_per_knot``,
    ``plan_cpu_ms_per_knot``; ``solve_s_runs`` every run's solve, s): one solve spreads
    by about 20 % on a shared machine.  A repeat plans the same bits (``repeat_differs``
    = 1 where its status, exit code or limit excesses differ: a defect)."""
    by_name = {Path(p).name: p for p in paths}
    slow = [r for r in rows if r.get("solve_ms_per_knot", 0.0) > above_ms and
            r.get("case") in by_name]
    same = ("status", "exit_code", "speed_over_mm_s", "accel_over_mm_s2")
    for _ in range(times):
        for r in slow:
            again = run_case(by_name[r["case"]], kins, setpoints=False).row
            r.setdefault("solve_s_runs", [r["solve_s"]]).append(again["solve_s"])
            r.setdefault("_cpu_runs", [r["plan_cpu_ms_per_knot"]]).append(
                again["plan_cpu_ms_per_knot"])
            if any(again[k] != r[k] for k in same):
                r["repeat_differs"] = 1
    for r in slow:
        r["solve_s"] = float(np.median(r["solve_s_runs"]))
        r["solve_ms_per_knot"] = 1e3 * r["solve_s"] / r["knots"]
        r["plan_cpu_ms_per_knot"] = float(np.median(r.pop("_cpu_runs")))


def run_corpus(folder=None, seed: int = 0, subset=None, progress: bool = True,
               outdir=None, retimed: bool = False) -> list[dict]:
    """Write the corpus (into ``folder``, or a temporary folder removed afterwards),
    plan and check every case; returns the case rows (``kind = "case"``) followed by
    :func:`family_rows`.  ``outdir``: also write each case's plan.csv/report.json into
    ``outdir/<case>/``.  ``retimed``: the slow cases timed again (:func:`retime`)."""
    import os
    import tempfile
    gen = load_generator()
    tmp = None
    if folder is None:
        tmp = tempfile.TemporaryDirectory(prefix="stewart_robustness_")
        folder = tmp.name
    try:
        from tqdm import tqdm
        paths = gen.write_corpus(folder, seed=seed, subset=subset)
        rows, kins = [], {}
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
        with tqdm(paths, desc="robustness", unit="case", disable=not progress) as bar:
            for path in bar:
                bar.set_postfix_str(Path(path).stem[:40])
                od = None if outdir is None else Path(outdir) / Path(path).stem
                res = run_case(path, kins, od)
                rows.append(dict({"kind": "case"}, **res.row, seed=seed))
        if retimed:
            retime(rows, paths, kins)
    finally:
        if tmp is not None:
            tmp.cleanup()
    summary = family_rows(rows)
    for r in summary:
        r["seed"] = seed
        r["load_1min"] = load
        r["cores"] = os.cpu_count()
    return rows + summary


# --------------------------------------------------------------------------- text

FAMILY_COLUMNS = ("family", "cases", "exit0", "exit1", "exit2", "no_plan", "cases_breaking",
                  "nan", "not_converged", "solved", "solve_ms_per_knot_median",
                  "solve_ms_per_knot_p95", "solve_ms_per_knot_worst",
                  "wall_ms_per_knot_median", "wall_ms_per_knot_worst", "slow", "smoothed",
                  "refused", "park_stroke_mm_min", "home_stroke_mm_min", "late_s_max")


def notable(rows: list[dict]) -> list[dict]:
    """The case rows that need a look: exit 2, no plan, a limit broken by the
    independent check, NaN, not converged, setpoints refused though the plan keeps
    every limit, slower than ``SLOW_MS_PER_KNOT``, or a repeat's plan not the same
    (:func:`retime`); each with a ``why`` list."""
    out = []
    for r in rows:
        if r.get("kind") != "case":
            continue
        why = []
        if r["exit_code"] == 2:
            why.append("exit 2")
        if r["no_plan"]:
            why.append("no plan")
        if r["breaks"]:
            why.append(f"breaks {r['break_limits']}")
        if r["nan"]:
            why.append("NaN")
        if r["converged"] == 0:
            why.append("not converged")
        if r.get("refused"):
            why.append(f"export refused: setpoints break {r['sp_break']}")
        if r["solve_ms_per_knot"] > SLOW_MS_PER_KNOT:
            why.append(f"slow {r['solve_ms_per_knot']:.2f} ms/knot")
        if r.get("repeat_differs"):
            why.append("a repeat's plan differs")
        if why:
            out.append(dict(r, why=why))
    return out


def format_rows(rows: list[dict]) -> str:
    """The plain-text table of ``stewart-plan bench --only robustness``: one line per
    family, then the notable cases (:func:`notable`)."""
    fam = [r for r in rows if r.get("kind") == "family"]
    cells = [[_cell(r.get(c)) for c in FAMILY_COLUMNS] for r in fam]
    width = [max(len(c), *(len(row[i]) for row in cells)) if cells else len(c)
             for i, c in enumerate(FAMILY_COLUMNS)]
    lines = ["  ".join(c.rjust(w) for c, w in zip(FAMILY_COLUMNS, width))]
    lines += ["  ".join(v.rjust(w) for v, w in zip(row, width)) for row in cells]
    bad = notable(rows)
    lines.append("")
    lines.append(f"notable cases ({len(bad)}): exit 2, no plan, limit broken, NaN, not "
                 f"converged, export refused, or solve > {SLOW_MS_PER_KNOT:g} ms/knot")
    for r in bad:
        lines.append(f"  {r['case']}: {'; '.join(r['why'])} | exit {r['exit_code']}, "
                     f"status {r['status']}, initial {r['initial']}, {r['knots']} knots, "
                     f"solve {r['solve_s']:.2f} s, wall {r['wall_s']:.2f} s"
                     + (f" | {r['error']}" if r["error"] else ""))
    return "\n".join(lines) + "\n"


def _cell(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.3f}"
    return str(v)

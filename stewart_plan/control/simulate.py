"""The closed loop (``stewart-plan simulate``): the causal controller on a simulated MRU.

The true base motion comes from the problem.  A simulated MRU samples it once per
control period; each sample reaches the controller ``latency_s`` later, with seeded
Gaussian noise of ``noise_mm_deg`` per DOF.  The platform follows the setpoints exactly
(ruckig's state is what is applied), so the upper pose it really reaches is the forward
kinematics of the applied legs on the *true* base.  In the same run, and on the same
measurements, two references:

* ``clairvoyant``: the offline plan (:func:`stewart_plan.pipeline.plan_problem`), which
  knows the whole base motion in advance;
* ``reactive``: what most controllers do: exact inversion of the latest (delayed, noisy)
  measurement, legs clipped to the stroke, smoothed by ruckig online.

Computation time is measured per control tick but does not delay the simulated time;
a tick longer than the control period counts as a deadline miss.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import ruckig

from .. import feasibility
from ..geometry import DEG
from ..kinematics import Kinematics
from ..motion.waves import base_notes
from ..planner import Reference, apply_washout, hold_reference, path_reference, residual_stats
from ..planner.reference import ResidualStats
from ..problem import Problem
from ..spec import SPEC_TO_SI, within_spec
from .controller import CausalController, ControllerLimits, realtime_loop
from .predictors import make_predictor

__all__ = ["SimResult", "SimChecks", "simulate", "reference_on", "mru_samples", "timing_stats",
           "SIMULATE_OUTPUTS"]

SIMULATE_OUTPUTS = ("simulate.csv", "report.json")
_POSE_FILE = np.array([1.0, 1.0, 1.0, 1 / DEG, 1 / DEG, 1 / DEG])


def reference_on(problem: Problem, t: np.ndarray) -> Reference:
    """The problem's reference on times ``t`` (may run past the horizon: the MPC window
    does).  A path is held at its last pose past its end; washout filters the true base
    (a causal filter, but of the true motion, not of the measurements)."""
    t = np.asarray(t, float)
    if problem.reference_kind == "hold":
        ref = hold_reference(t, problem.reference_pose)
    else:
        lo, hi = _span(problem.reference_path)
        tc = np.clip(t, lo, hi)
        tr = problem.reference_path.evaluate(tc)
        inside = ((t >= lo) & (t <= hi))[:, None]
        ref = path_reference(t, tr.pose, np.where(inside, tr.rate, 0.0),
                             np.where(inside, tr.acc, 0.0))
    if problem.washout:
        ref = apply_washout(ref, problem.base.evaluate(t).pose, problem.washout,
                            problem.washout_period)
    return ref


def _span(m):
    if hasattr(m, "span"):
        return m.span
    return (0.0, float(getattr(m, "duration_s", math.inf) or math.inf))


def mru_samples(problem: Problem, t: np.ndarray) -> np.ndarray:
    """What the simulated MRU measures at sample times t (N,): the true base pose (N, 6)
    plus seeded Gaussian noise (``[controller] noise_mm_deg``, ``seed``)."""
    c = problem.controller
    pose = np.array(problem.base.evaluate(t).pose)
    noise = np.asarray(c.noise, float)
    if np.any(noise > 0):
        rng = np.random.default_rng(c.seed)
        pose = pose + rng.standard_normal(pose.shape) * noise
    return pose


def timing_stats(records, period: float) -> dict:
    """``timing`` of a report: control-tick times (predict + state estimate + MPC + guard)
    in ms, their MPC and predictor parts, and the ticks longer than the period."""
    tot = np.array([r.total_s for r in records if r.mode != "park" or r.mpc_s]) * 1e3
    mpc = np.array([r.mpc_s for r in records if r.mpc_s > 0]) * 1e3
    pred = np.array([r.predict_s for r in records if r.predict_s > 0]) * 1e3

    def q(a, p):
        return float(np.percentile(a, p)) if a.size else 0.0
    return {"period_ms": period * 1e3, "ticks": len(records),
            "step_p50_ms": q(tot, 50), "step_p99_ms": q(tot, 99),
            "step_max_ms": float(tot.max()) if tot.size else 0.0,
            "deadline_misses": int(np.sum(tot > period * 1e3)),
            "mpc_p50_ms": q(mpc, 50), "mpc_p99_ms": q(mpc, 99),
            "predictor_p50_ms": q(pred, 50), "predictor_p99_ms": q(pred, 99)}


@dataclass(frozen=True)
class SimChecks:
    """The checks of a closed-loop run: ``setpoints`` the applied leg setpoints (stroke and
    actuator limits, at the setpoint rate), ``poses`` the applied upper poses on the true
    base (joints and the singularity guard, on the knot grid)."""

    setpoints: feasibility.FeasibilityReport
    poses: feasibility.FeasibilityReport


@dataclass(frozen=True)
class SimResult:
    """Everything one closed-loop run produced (SI arrays on the knot grid ``t``).

    ``t`` (N,) the planner's knot grid, s; ``upper`` (N, 6) the applied upper pose (FK
    on the true base); ``base`` (N, 6) the true base pose; ``reference`` (N, 6);
    ``stroke`` (N, 6) the applied strokes, m; ``setpoints`` the applied leg setpoints at
    the setpoint rate (t, stroke, velocity, acceleration); ``check`` their checks;
    ``residual_stats`` of ``upper - reference``; ``feasible`` every limit kept (the
    verdict of both checks); ``compensated`` within the tolerance spec everywhere;
    ``references`` name -> (t (M,), residual (M, 6)) of the comparisons that ran
    (``clairvoyant``, ``reactive``); ``report`` the ``report.json`` document (JSON-ready,
    file units).
    """

    problem: Problem
    t: np.ndarray
    upper: np.ndarray
    base: np.ndarray
    reference: np.ndarray
    stroke: np.ndarray
    setpoints: feasibility.LegTrajectory
    check: SimChecks
    residual_stats: ResidualStats
    feasible: bool
    compensated: bool
    report: dict
    references: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)

    @property
    def residual(self) -> np.ndarray:
        """(N, 6) applied upper pose - reference, SI."""
        return self.upper - self.reference

    @property
    def exit_code(self) -> int:
        """0: within spec everywhere and every limit kept; 1 otherwise."""
        return 0 if (self.feasible and self.compensated) else 1


def _merged_check(sp: feasibility.FeasibilityReport, po: feasibility.FeasibilityReport) -> dict:
    """One verdict of the applied motion: stroke and actuator limits from the setpoints
    (full rate), joints and the singularity guard from the poses (knot grid)."""
    pose_only = set(sp.not_checked)
    viol = [v.to_dict() for v in sp.violations] + \
        [v.to_dict() for v in po.violations if v.limit in pose_only]
    margins = {k: (po.margins[k] if k in pose_only else m).to_dict()
               for k, m in sp.margins.items()}
    feasible = bool(sp.feasible and not any(v.limit in pose_only for v in po.violations))
    return {"feasible": feasible, "violations": sorted(viol, key=lambda v: v["t_start_s"]),
            "margins": margins}


def _fk(kin, stroke, base, guess):
    return kin.forward(stroke + kin.platform.min_length, base, guess=guess)


def _reactive(problem, kin, lim: ControllerLimits, ref_c, meas_t, meas_q, avail, n_ticks,
              sub, dt_c):
    """The reactive reference: exact inversion of the latest measurement, clipped, ruckig
    online.  Returns setpoint strokes (n_ticks * sub + 1, 6)."""
    p = kin.platform
    otg = ruckig.Ruckig(6, dt_c / sub)
    inp, out = ruckig.InputParameter(6), ruckig.OutputParameter(6)
    mid = p.min_length + p.stroke / 2
    inp.current_position = [mid] * 6
    inp.current_velocity = [0.0] * 6
    inp.current_acceleration = [0.0] * 6
    inp.max_velocity = [lim.v_max] * 6
    inp.max_acceleration = [lim.a_max] * 6
    inp.max_jerk = [lim.j_max] * 6
    inp.target_position = [mid] * 6
    # the targets of every tick at once (vectorised IK): latest measurement and its
    # difference rate
    j = avail                                  # index of the latest sample per tick (-1: none)
    jj = np.maximum(j, 0)
    jp = np.maximum(j - 1, 0)
    dtm = np.maximum(meas_t[jj] - meas_t[jp], 1e-9)
    rate = np.where((j >= 1)[:, None], (meas_q[jj] - meas_q[jp]) / dtm[:, None], 0.0)
    st = kin.inverse(ref_c.pose[:n_ticks], meas_q[jj], ref_c.rate[:n_ticks], rate)
    L = np.clip(st.length, lim.l_lo, lim.l_hi)
    V = np.clip(st.velocity, -lim.v_max, lim.v_max)
    V = np.where((L == st.length), V, 0.0)
    out_D = np.empty((n_ticks * sub + 1, 6))
    out_D[0] = mid - p.min_length
    k = 1
    for i in range(n_ticks):
        if j[i] >= 0:
            inp.target_position = list(L[i])
            inp.target_velocity = list(V[i])
            inp.target_acceleration = [0.0] * 6
        for _ in range(sub):
            otg.update(inp, out)
            out.pass_to_input(inp)
            out_D[k] = np.asarray(out.new_position) - p.min_length
            k += 1
    return out_D


def simulate(problem: Problem, kin: Kinematics | None = None, *, progress: bool = False,
             references: bool | tuple = True) -> SimResult:
    """Run the closed loop of ``problem`` (its ``[controller]`` and ``[spec]``).

    ``references``: True for both references, False for none, or a tuple of the names
    wanted (``"clairvoyant"``, ``"reactive"``; the offline plan is the slow one and does
    not depend on the controller's latency, noise or predictor)."""
    # Long (~130 lines) on purpose: it reads as the loop it simulates, top to bottom (the
    # MRU samples, the controller ticks, the setpoints, then the checks of what the
    # platform did), and its arrays are shared by all of those steps.
    kin = kin or Kinematics(problem.platform)
    c = problem.controller
    p = problem.platform
    dt_c = 1.0 / c.rate_hz
    sp_rate = problem.smoothing.rate_hz
    sub = int(round(sp_rate / c.rate_hz))
    T = problem.duration
    n_ticks = int(math.floor(T / dt_c + 1e-9))
    T = n_ticks * dt_c
    # the MRU: one sample per control period from t = 0, arriving latency_s later, and
    # mru_history_s of samples from before the start (one noise sequence for all)
    n_hist = int(round(c.mru_history_s / dt_c))
    if hasattr(problem.base, "span"):        # a recorded log: nothing before its first sample
        n_hist = min(n_hist, int(math.floor(-problem.base.span[0] / dt_c + 1e-9)))
    meas_t = np.arange(-n_hist, n_ticks + 1) * dt_c
    meas_q = mru_samples(problem, meas_t)
    tick_t = np.arange(n_ticks) * dt_c
    avail = np.searchsorted(meas_t + c.latency_s, tick_t + 1e-9, side="right") - 1
    K = int(round(c.horizon_s / dt_c)) + 1
    ref_c = reference_on(problem, np.arange(n_ticks + K + 1) * dt_c)

    predictor = make_predictor(c, problem.base)
    ctrl = CausalController(kin, lambda times: _slice_ref(ref_c, times, dt_c), predictor,
                            rate_hz=c.rate_hz, horizon_s=c.horizon_s,
                            setpoint_rate_hz=sp_rate, options=problem.planner,
                            dead_band=c.dead_band)
    n_sp = n_ticks * sub + 1
    SP = {"t": np.arange(n_sp) * (dt_c / sub), "stroke": np.empty((n_sp, 6)),
          "velocity": np.empty((n_sp, 6)), "acceleration": np.empty((n_sp, 6))}
    SP["stroke"][0] = ctrl.state.length - p.min_length
    SP["velocity"][0] = ctrl.state.velocity
    SP["acceleration"][0] = ctrl.state.acceleration
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=n_ticks, desc="stewart-plan simulate", unit="tick", leave=False)
    fed = 0
    k = 1
    wall0 = time.perf_counter()
    with realtime_loop():
        try:
            for i in range(n_ticks):
                while fed <= avail[i]:
                    ctrl.observe(meas_t[fed], meas_q[fed])
                    fed += 1
                ctrl.control_tick(tick_t[i])
                for _ in range(sub):
                    s = ctrl.setpoint_tick()
                    SP["stroke"][k] = s.length - p.min_length
                    SP["velocity"][k] = s.velocity
                    SP["acceleration"][k] = s.acceleration
                    k += 1
                if bar is not None and i % 25 == 0:
                    bar.update(min(25, n_ticks - bar.n))
        finally:
            if bar is not None:
                bar.close()
    wall = time.perf_counter() - wall0

    # evaluate on the knot grid of the planner
    dt = problem.planner.dt
    every = max(1, int(round(dt / (dt_c / sub))))
    idx = np.arange(0, n_sp, every)
    t = SP["t"][idx]
    true = problem.base.evaluate(t)
    ref = reference_on(problem, t)
    upper = _fk(kin, SP["stroke"][idx], true.pose, None)
    res = upper - ref.pose
    spc = feasibility.check_setpoints(p, SP["t"], SP["stroke"], SP["velocity"],
                                      SP["acceleration"], source="simulate")
    poc = feasibility.check_poses(kin, t, upper, true.pose, lower_rate=true.rate,
                                  lower_acc=true.acc, source="simulate")
    merged = _merged_check(spc, poc)
    wsp = within_spec(t, res, problem.spec)
    counts = dict(ctrl.counts)
    reasons = ctrl.fallback_reasons()
    residual = residual_stats(t, res)
    report = {
        **merged,
        "residual": residual.to_report(),
        "within_spec_pct": wsp,
        "compensated": bool(wsp["within"]),
        "spec": {key: float(v / f) for key, v, f in
                 zip(("x_mm", "y_mm", "z_mm", "rx_deg", "ry_deg", "rz_deg"), problem.spec,
                     SPEC_TO_SI)},
        "controller": {"rate_hz": c.rate_hz, "horizon_s": c.horizon_s,
                       "latency_s": c.latency_s, "noise_mm_deg": list(
                           np.asarray(c.noise) / SPEC_TO_SI),
                       "predictor": c.predictor, "ar_order": c.ar_order,
                       "ar_window_s": c.ar_window_s, "ar_step_s": c.ar_step_s,
                       "seed": c.seed, "dead_band": c.dead_band,
                       "mru_history_s": n_hist * dt_c, "setpoint_rate_hz": sp_rate,
                       "ticks": counts, "fallback_reasons": reasons},
        "timing": timing_stats(ctrl.records, dt_c),
        "platform": {**p.to_dict(), "fingerprint": p.fingerprint()},
        "limits": p.limits_dict(),
        "problem": {"name": problem.name, "source": problem.source,
                    "description": problem.description, "duration_s": T,
                    "dt_s": dt, "reference": problem.reference_kind},
        "wall_time_s": wall,
    }
    notes = base_notes(problem.base)
    if notes:
        report["problem"]["base_notes"] = notes
    refs = {}
    wanted = ("clairvoyant", "reactive") if references is True else \
        (references or ())
    if "clairvoyant" in wanted:
        from ..pipeline import plan_problem
        pr = plan_problem(problem.with_duration(T), kin, with_baseline=False)
        refs["clairvoyant"] = (pr.plan.t, pr.plan.residual)
        report["clairvoyant"] = {
            "method": "the offline plan (stewart_plan.pipeline.plan_problem): the whole "
                      "base motion known in advance",
            "residual": residual_stats(pr.plan.t, pr.plan.residual).to_report(),
            "within_spec_pct": within_spec(pr.plan.t, pr.plan.residual, problem.spec),
            "feasible": bool(pr.check.feasible)}
    if "reactive" in wanted:
        D = _reactive(problem, kin, ctrl.lim, ref_c, meas_t, meas_q, avail, n_ticks, sub, dt_c)
        up_r = _fk(kin, D[idx], true.pose, None)
        res_r = up_r - ref.pose
        refs["reactive"] = (t, res_r)
        rsp = feasibility.check_setpoints(p, SP["t"], D, source="reactive")
        rpo = feasibility.check_poses(kin, t, up_r, true.pose, lower_rate=true.rate,
                                      lower_acc=true.acc, source="reactive")
        rm = _merged_check(rsp, rpo)
        report["reactive"] = {
            "method": "exact inversion of the latest (delayed, noisy) measurement, legs "
                      "clipped to the stroke, ruckig online",
            "residual": residual_stats(t, res_r).to_report(),
            "within_spec_pct": within_spec(t, res_r, problem.spec),
            "feasible": rm["feasible"], "violations": rm["violations"]}
    return SimResult(problem=problem, t=t, upper=upper, base=np.array(true.pose),
                     reference=np.array(ref.pose), stroke=SP["stroke"][idx],
                     setpoints=feasibility.LegTrajectory(
                         t=SP["t"], stroke=SP["stroke"], velocity=SP["velocity"],
                         acceleration=SP["acceleration"], kind="setpoints"),
                     check=SimChecks(setpoints=spc, poses=poc), residual_stats=residual,
                     feasible=bool(report["feasible"]), compensated=bool(wsp["within"]),
                     report=report, references=refs)


def _slice_ref(ref: Reference, times: np.ndarray, dt: float) -> Reference:
    i = int(round(times[0] / dt))
    n = times.size
    return ref.window(slice(i, i + n))


def simulate_table(res: SimResult) -> tuple[list[str], np.ndarray]:
    """``simulate.csv``: t_s, applied upper pose, base pose, D1_mm..D6_mm."""
    from ..files import POSE_COLUMNS
    header = (["t_s"] + list(POSE_COLUMNS) + ["base_" + c for c in POSE_COLUMNS]
              + [f"D{i}_mm" for i in range(1, 7)])
    data = np.hstack([res.t[:, None], res.upper * _POSE_FILE, res.base * _POSE_FILE,
                      res.stroke * 1e3])
    return header, data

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

Computation time is measured per control period (measurements, tick, setpoints; the
MPC's share is a fixed delay in the model) but does not delay the simulated time.  A
deadline is missed when a period's setpoints come after the next period began, on the
schedule a real-time loop keeps (:func:`.realtime.schedule_lateness`).
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np
import ruckig

from .. import feasibility
from ..geometry import DEG
from ..feasibility.poses import dynamics_for
from ..kinematics import Kinematics
from ..motion.waves import base_notes
from ..planner import Reference, apply_washout, hold_reference, path_reference, residual_stats
from ..planner.reference import ResidualStats
from ..problem import Problem
from ..spec import SPEC_TO_SI, within_spec
from .controller import CausalController, ControllerLimits, realtime_loop
from .engage import ENGAGE_HOLD_S, after_engage, engage_time
from .mru_input import mru_from_base, mru_readings
from .quantised import estimator_for
from .realtime import (Pacer, RealtimeSetup, collect_young, prefault, realtime_priority,
                       schedule_lateness)

__all__ = ["SimResult", "SimChecks", "Comparison", "TickTiming", "TickCounts", "simulate",
           "reference_on", "mru_samples", "timing_stats", "SIMULATE_OUTPUTS", "engage_time",
           "after_engage", "ENGAGE_HOLD_S"]

SIMULATE_OUTPUTS = ("simulate.csv", "report.json")
_POSE_FILE = np.array([1.0, 1.0, 1.0, 1 / DEG, 1 / DEG, 1 / DEG])


def reference_on(problem: Problem, t: np.ndarray) -> Reference:
    """The problem's reference on times ``t`` (past the horizon too, as the MPC's window
    runs): a path held at its last pose past its end; washout filters the true base."""
    t = np.asarray(t, float)
    if problem.reference_kind == "hold":
        ref = hold_reference(t, problem.reference_pose, problem.tool_point)
    else:
        lo, hi = _span(problem.reference_path)
        tc = np.clip(t, lo, hi)
        tr = problem.reference_path.evaluate(tc)
        inside = ((t >= lo) & (t <= hi))[:, None]
        ref = path_reference(t, tr.pose, np.where(inside, tr.rate, 0.0),
                             np.where(inside, tr.acc, 0.0), problem.tool_point)
    if problem.washout:
        ref = apply_washout(ref, problem.base.evaluate(t).pose, problem.washout,
                            problem.washout_period)
    return ref


def _span(m):
    if hasattr(m, "span"):
        return m.span
    return (0.0, float(getattr(m, "duration_s", math.inf) or math.inf))


def mru_samples(problem: Problem, t: np.ndarray) -> np.ndarray:
    """The base poses (N, 6) the controller takes from the simulated MRU at sample times
    t (N,): the true motion at the MRU's point (``[controller] mru_position_m``) plus
    seeded Gaussian noise (``noise_mm_deg``, ``seed``), through the telegrams of
    ``mru_format`` and carried back to the base (:func:`.mru_input.mru_readings`)."""
    c = problem.controller
    pose = mru_from_base(problem.base.evaluate(t).pose, c.mru_position_m)
    noise = np.asarray(c.noise, float)
    if np.any(noise > 0):
        rng = np.random.default_rng(c.seed)
        pose = pose + rng.standard_normal(pose.shape) * noise
    return mru_readings(c, pose)


@dataclass(frozen=True)
class TickTiming:
    """Wall times of a closed loop, s.  The fast loop's ticks (estimate, inverse
    kinematics, guard, ruckig, the period's setpoints): ``period_s`` its period,
    ``ticks`` how many ran, their median, 99th percentile and largest,
    ``deadline_misses`` periods whose setpoints came after the next period began (each
    tick starting when its period begins or the tick before it ended, whichever is
    later), ``late_max_s`` the latest they came past it (0: none late), ``step_cpu_*``
    and ``cpu_over_period`` the ticks' own CPU time (what an idle machine's wall clock
    would show).  The MPC's jobs (predictor + QP, in their own process): ``mpc_period_s``,
    ``mpc_jobs``, their median, 99th percentile and largest, ``mpc_overruns`` jobs longer
    than their MPC period (the plan came late), counted apart from the misses; the median
    and 99th percentile of their MPC and predictor parts (0 when none ran); ``paced`` the
    loop ran on the clock (``simulate(paced=True)``; else each period began when the one
    before ended); ``realtime`` the real-time set-up's status (None: none was tried).
    A job always has its MPC period of the run, however fast the loop runs."""

    period_s: float
    ticks: int
    step_p50_s: float
    step_p99_s: float
    step_max_s: float
    deadline_misses: int
    late_max_s: float
    step_cpu_p50_s: float
    step_cpu_p99_s: float
    step_cpu_max_s: float
    cpu_over_period: int
    mpc_period_s: float
    mpc_jobs: int
    mpc_job_p50_s: float
    mpc_job_p99_s: float
    mpc_job_max_s: float
    mpc_overruns: int
    mpc_p50_s: float
    mpc_p99_s: float
    predictor_p50_s: float
    predictor_p99_s: float
    paced: bool = False
    realtime: RealtimeSetup | None = None

    def to_report(self) -> dict:
        """``report.json``'s ``timing``: the same in ms (``period_ms``, ``step_p50_ms``...)."""
        return {k.removesuffix("_s") + "_ms" if k.endswith("_s") else k:
                v * 1e3 if k.endswith("_s") else v for k, v in asdict(self).items()}


def timing_stats(records, period: float, mpc_records=(), mpc_period: float | None = None,
                 paced: bool = False, realtime: dict | None = None) -> TickTiming:
    """The :class:`TickTiming` of the fast ticks ``records`` (every tick of the run, in
    order; period ``period`` s) and the MPC jobs ``mpc_records`` (period ``mpc_period``
    s, default ``period``).  (``total_s`` is the period's own work, the MPC's share
    left out.)"""
    late = schedule_lateness([r.total_s for r in records], period,
                             [r.start_late_s for r in records],
                             [r.after_s for r in records])
    tot = np.array([r.total_s for r in records if r.mode != "park"])
    cpu = np.array([r.cpu_s for r in records if r.mode != "park"])
    job = np.array([r.total_s for r in mpc_records])
    mpc = np.array([r.mpc_s for r in mpc_records if r.mpc_s > 0])
    pred = np.array([r.predict_s for r in mpc_records if r.predict_s > 0])
    mpc_period = period if mpc_period is None else mpc_period

    def q(a, p):
        return float(np.percentile(a, p)) if a.size else 0.0

    def top(a):
        return float(a.max()) if a.size else 0.0
    return TickTiming(period_s=period, ticks=len(records),
                      step_p50_s=q(tot, 50), step_p99_s=q(tot, 99), step_max_s=top(tot),
                      deadline_misses=int(np.sum(late > 0)),
                      late_max_s=max(top(late), 0.0),
                      step_cpu_p50_s=q(cpu, 50), step_cpu_p99_s=q(cpu, 99),
                      step_cpu_max_s=top(cpu), cpu_over_period=int(np.sum(cpu > period)),
                      mpc_period_s=mpc_period, mpc_jobs=int(job.size),
                      mpc_job_p50_s=q(job, 50), mpc_job_p99_s=q(job, 99),
                      mpc_job_max_s=top(job), mpc_overruns=int(np.sum(job > mpc_period)),
                      mpc_p50_s=q(mpc, 50), mpc_p99_s=q(mpc, 99),
                      predictor_p50_s=q(pred, 50), predictor_p99_s=q(pred, 99),
                      paced=bool(paced),
                      realtime=None if realtime is None else RealtimeSetup.from_status(realtime))


@dataclass(frozen=True)
class TickCounts:
    """How many control ticks ended in each mode (:class:`.controller.CausalController`):
    tracking, braking, parked, with a failed QP, re-anchored on the legs' state; and the
    MPC jobs whose plan came late (``mpc_overruns``) or was skipped (``mpc_skipped``);
    ``saturated``: the tracking ticks whose target was the estimate's, brought within
    the speed limit (the plan asked more)."""

    track: int = 0
    brake: int = 0
    park: int = 0
    qp_fail: int = 0
    reanchor: int = 0
    mpc_overruns: int = 0
    mpc_skipped: int = 0
    saturated: int = 0


@dataclass(frozen=True)
class SimChecks:
    """The checks of a closed-loop run: ``setpoints`` the applied leg setpoints (stroke,
    actuator limits, at the setpoint rate), ``poses`` the applied upper poses on the true
    base with their exact rates (joints, singularity guard, forces, on the knot grid)."""

    setpoints: feasibility.FeasibilityReport
    poses: feasibility.FeasibilityReport


@dataclass(frozen=True)
class Comparison:
    """A reference run on the same base motion (and measurements) as the closed loop.

    ``name`` (``"clairvoyant"``, ``"reactive"``) and ``method`` in words; ``t`` (M,) s
    and ``residual`` (M, 6) its upper pose - reference, SI; ``feasible`` every limit
    kept; ``check`` the checks of its applied motion when they ran here (the reactive
    one's), whose violations the report lists.
    """

    name: str
    method: str
    t: np.ndarray
    residual: np.ndarray
    feasible: bool
    check: SimChecks | None = None

    def to_report(self, spec, engage_s: float | None = None) -> dict:
        """``report.json``'s entry of this reference (file units); ``spec`` (6,) SI;
        ``after_engage`` from the controller's ``engage_s``."""
        out = {"engage_s": engage_time(self.t, self.residual, spec),
               "after_engage": after_engage(self.t, self.residual, engage_s, spec),
               "method": self.method,
               "residual": residual_stats(self.t, self.residual).to_report(),
               "within_spec_pct": within_spec(self.t, self.residual, spec).to_report(),
               "feasible": self.feasible}
        if self.check is not None:
            out["violations"] = _merged_check(self.check.setpoints,
                                              self.check.poses)["violations"]
        return out


@dataclass(frozen=True)
class SimResult:
    """Everything one closed-loop run produced (SI arrays on the knot grid ``t``).

    ``t`` (N,) the planner's knot grid, s; ``upper`` (N, 6) the applied upper pose (FK
    on the true base); ``base`` (N, 6) the true base pose; ``reference`` (N, 6);
    ``residual`` (N, 6) the applied pose - reference, at the tool point when the problem
    has one (the reference is then the point's pose);
    ``stroke`` (N, 6) the applied strokes, m; ``setpoints`` the applied leg setpoints at
    the setpoint rate (t, stroke, velocity, acceleration); ``check`` their checks;
    ``residual_stats`` of ``upper - reference``; ``feasible`` every limit kept (both
    checks); ``compensated`` within the spec everywhere; ``duration_s`` the loop's length
    (whole control periods); ``mru_history_s`` the MRU history at the start; ``ticks``
    the control ticks by mode, ``fallback_reasons`` (reason, ticks) of those that did not
    track; ``timing`` the ticks' wall times; ``wall_time_s`` the loop's; ``engage_s`` the
    first time after which the top stays within ``[spec]`` for 2 s (None: never);
    ``references`` the :class:`Comparison` runs (``clairvoyant``, ``reactive``, in that
    order); ``rates`` the applied pose's rate and acceleration, then the base's (N, 6)
    SI.  :meth:`report` is the ``report.json`` document.
    """

    problem: Problem
    t: np.ndarray
    upper: np.ndarray
    base: np.ndarray
    reference: np.ndarray
    residual: np.ndarray
    stroke: np.ndarray
    setpoints: feasibility.LegTrajectory
    check: SimChecks
    residual_stats: ResidualStats
    feasible: bool
    compensated: bool
    duration_s: float
    mru_history_s: float
    ticks: TickCounts
    fallback_reasons: tuple[tuple[str, int], ...]
    timing: TickTiming
    wall_time_s: float
    engage_s: float | None = None
    mpc_rate_hz: float = 50.0
    references: tuple[Comparison, ...] = ()
    rates: tuple = ()

    @property
    def exit_code(self) -> int:
        """0: within spec everywhere and every limit kept; 1 otherwise."""
        return 0 if (self.feasible and self.compensated) else 1

    def report(self) -> dict:
        """``report.json`` of the closed loop (docs/design.md §6; JSON-ready, file units)."""
        problem, c, p = self.problem, self.problem.controller, self.problem.platform
        report = {
            **_merged_check(self.check.setpoints, self.check.poses),
            "residual": self.residual_stats.to_report(),
            "engage_s": self.engage_s,
            "after_engage": after_engage(self.t, self.residual, self.engage_s, problem.spec),
            "within_spec_pct": within_spec(self.t, self.residual, problem.spec).to_report(),
            "compensated": self.compensated,
            "spec": {key: float(v / f) for key, v, f in
                     zip(("x_mm", "y_mm", "z_mm", "rx_deg", "ry_deg", "rz_deg"), problem.spec,
                         SPEC_TO_SI)},
            "controller": {"rate_hz": c.rate_hz, "horizon_s": c.horizon_s,
                           "latency_s": c.latency_s, "noise_mm_deg": list(
                               np.asarray(c.noise) / SPEC_TO_SI),
                           "predictor": c.predictor, "ar_order": c.ar_order,
                           "ar_window_s": c.ar_window_s, "ar_step_s": c.ar_step_s,
                           "seed": c.seed, "dead_band": c.dead_band,
                           "mpc_rate_hz": self.mpc_rate_hz,
                           "mru_history_s": self.mru_history_s,
                           "setpoint_rate_hz": problem.smoothing.rate_hz,
                           "mru_format": c.mru_format,
                           "mru_position_m": list(c.mru_position_m),
                           "mru_heading_ref_deg": None if c.mru_heading_ref is None
                           else c.mru_heading_ref / DEG,
                           "ticks": asdict(self.ticks),
                           "fallback_reasons": dict(self.fallback_reasons)},
            "timing": self.timing.to_report(),
            "platform": {**p.to_dict(), "fingerprint": p.fingerprint()},
            "limits": p.limits_dict(),
            "problem": {"name": problem.name, "source": problem.source,
                        "description": problem.description, "duration_s": self.duration_s,
                        "dt_s": problem.planner.dt, "reference": problem.reference_kind},
            "wall_time_s": self.wall_time_s,
        }
        notes = base_notes(problem.base)
        if notes:
            report["problem"]["base_notes"] = notes
        if problem.tool_point is not None:
            report["tool_point_m"] = [float(v) for v in problem.tool_point]
        for ref in self.references:
            report[ref.name] = ref.to_report(problem.spec, self.engage_s)
        return report


def _merged_check(sp: feasibility.FeasibilityReport, po: feasibility.FeasibilityReport) -> dict:
    """One verdict of the applied motion: stroke and actuator limits from the setpoints
    (full rate), joints and the singularity guard from the poses (knot grid)."""
    pose_only = set(sp.not_checked)
    po_v = [v for v in po.violations if v.limit in pose_only]
    viol = [v.to_dict() for v in list(sp.violations) + po_v]
    margins = {k: (po.margins[k] if k in pose_only else m).to_dict()
               for k, m in sp.margins.items()}
    return {"feasible": bool(sp.feasible and not po_v),
            "violations": sorted(viol, key=lambda v: v["t_start_s"]), "margins": margins}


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
            try:
                otg.update(inp, out)
            except ruckig.RuckigError:
                # ruckig's time synchronisation of the legs can fail (step 2) on a
                # saturating sea: that update with each leg on its own
                inp.synchronization = ruckig.Synchronization.No
                otg.update(inp, out)
                inp.synchronization = ruckig.Synchronization.Time
            out.pass_to_input(inp)
            out_D[k] = np.asarray(out.new_position) - p.min_length
            k += 1
    return out_D


def simulate(problem: Problem, kin: Kinematics | None = None, *, progress: bool = False,
             references: bool | tuple = True, threaded: bool = True,
             paced: bool = False) -> SimResult:
    """Run the closed loop of ``problem`` (its ``[controller]`` and ``[spec]``).

    ``references``: True for both references, False for none, or a tuple of the names
    wanted (``"clairvoyant"``, ``"reactive"``; the offline plan is the slow one and does
    not depend on the controller's latency, noise or predictor).  ``threaded``: the MPC
    beside the loop, in a process of its own, as ``serve`` runs it (False: inline; the
    same run, timing aside).
    ``paced``: each control period begins on the clock, ``k / rate_hz`` s after the
    start (:class:`.realtime.Pacer`), as a rig's loop runs, the MPC beside it
    in its slack (the run takes its duration; the same run, timing aside), with the
    loop's real-time set-up (``[controller] realtime``,
    :func:`.realtime.realtime_priority`); otherwise each period begins when the one
    before ended."""
    # Long on purpose: it reads as the loop it simulates, top to bottom (MRU samples,
    # ticks, setpoints, the checks of what the platform did), sharing its arrays.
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
    mpc_rate = mpc_rate_of(c)
    every = int(round(c.rate_hz / mpc_rate))
    ref_c = reference_on(problem, np.arange(n_ticks + K + 4 * every + 2) * dt_c)

    predictor = estimator_for(c, problem.base)
    ref_c = ref_c.centre()      # the controller plans the centre (its cost at the tool point)
    ctrl = CausalController(kin, _RefGrid(ref_c, dt_c), predictor,
                            rate_hz=c.rate_hz, horizon_s=c.horizon_s,
                            setpoint_rate_hz=sp_rate, options=problem.planner,
                            dead_band=c.dead_band, mpc_rate_hz=mpc_rate,
                            threaded=threaded, process=threaded)
    n_sp = n_ticks * sub + 1
    bar = None
    try:                        # nothing between here and the loop leaves the MPC running
        SP = {"t": np.arange(n_sp) * (dt_c / sub), "stroke": np.empty((n_sp, 6)),
              "velocity": np.empty((n_sp, 6)), "acceleration": np.empty((n_sp, 6))}
        SP["stroke"][0], SP["velocity"][0], SP["acceleration"][0] = \
            ctrl.state.length - p.min_length, ctrl.state.velocity, ctrl.state.acceleration
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=n_ticks, desc="stewart-plan simulate", unit="tick", leave=False)
    except BaseException:
        ctrl.close()
        raise
    fed = 0
    k = 1
    prefault(*(SP[x][1:] for x in ("stroke", "velocity", "acceleration")))
    wall0 = time.perf_counter()
    # a paced loop is real-time (an unpaced one never sleeps: at FIFO it holds its core)
    with realtime_loop(), realtime_priority(c.realtime if paced else "off",
                                            (ctrl.worker.pid,)) as rt:
        try:
            pacer = Pacer(dt_c, skip=False) if paced else None
            for i in range(n_ticks):
                ctrl.begin_period(pacer.wait()[1] if pacer is not None else 0.0)
                while fed <= avail[i]:
                    ctrl.observe(meas_t[fed], meas_q[fed])
                    fed += 1
                ctrl.control_tick(tick_t[i], slack=True)
                for _ in range(sub):
                    s = ctrl.setpoint_tick()
                    SP["stroke"][k] = s.length - p.min_length
                    SP["velocity"][k] = s.velocity
                    SP["acceleration"][k] = s.acceleration
                    k += 1
                ctrl.end_period()
                # in the slack: the MPC's hand-over, the next tick's targets (.targets)
                waited = ctrl.handover(tick_t[i + 1] if i + 1 < n_ticks else None)
                if pacer is not None:   # the wait for a due plan pauses the model's clock
                    pacer.start += ctrl.mpc_share_s + waited
                if i % every == 0:      # the loop's young objects, between periods
                    collect_young()
                if bar is not None and i % 25 == 0:
                    bar.update(min(25, n_ticks - bar.n))
        finally:
            ctrl.close()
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
    res = ref.residual(upper)         # at the tool point, if any
    spc = feasibility.check_setpoints(p, SP["t"], SP["stroke"], SP["velocity"],
                                      SP["acceleration"], source="simulate")
    # the forces of what was applied, with the legs carrying the problem's payload
    # (the platform's legs alone otherwise understate them)
    dyn = problem.dynamics() if dynamics_for(p) is not None else None
    rate, acc = feasibility.pose_rates_from_legs(   # the applied pose's, exact
        kin, upper, true.pose, true.rate, true.acc, SP["velocity"][idx], SP["acceleration"][idx])
    poc = feasibility.check_poses(kin, t, upper, true.pose, upper_rate=rate, upper_acc=acc,
                                  lower_rate=true.rate, lower_acc=true.acc,
                                  source="simulate", dynamics=dyn)
    wsp = within_spec(t, res, problem.spec)
    engage = engage_time(t, res, problem.spec)
    refs = []
    wanted = ("clairvoyant", "reactive") if references is True else \
        (references or ())
    if "clairvoyant" in wanted:
        from ..pipeline import plan_problem
        pr = plan_problem(problem.with_duration(T), kin, with_baseline=False)
        refs.append(Comparison(
            "clairvoyant", "the offline plan (stewart_plan.pipeline.plan_problem): the "
                           "whole base motion known in advance",
            pr.plan.t, pr.plan.residual, feasible=bool(pr.check.feasible)))
    if "reactive" in wanted:
        D = _reactive(problem, kin, ctrl.lim, ref_c, meas_t, meas_q, avail, n_ticks, sub, dt_c)
        up_r = _fk(kin, D[idx], true.pose, None)
        res_r = ref.residual(up_r)
        rsp = feasibility.check_setpoints(p, SP["t"], D, source="reactive")
        rpo = feasibility.check_poses(kin, t, up_r, true.pose, lower_rate=true.rate,
                                      lower_acc=true.acc, source="reactive", dynamics=dyn)
        refs.append(Comparison(
            "reactive", "exact inversion of the latest (delayed, noisy) measurement, legs "
                        "clipped to the stroke, ruckig online",
            t, res_r, feasible=_merged_check(rsp, rpo)["feasible"],
            check=SimChecks(setpoints=rsp, poses=rpo)))
    return SimResult(problem=problem, t=t, upper=upper, base=np.array(true.pose),
                     rates=(rate, acc, np.array(true.rate), np.array(true.acc)),
                     reference=np.array(ref.pose), residual=res, stroke=SP["stroke"][idx],
                     setpoints=feasibility.LegTrajectory(
                         t=SP["t"], stroke=SP["stroke"], velocity=SP["velocity"],
                         acceleration=SP["acceleration"], kind="setpoints"),
                     check=SimChecks(setpoints=spc, poses=poc),
                     residual_stats=residual_stats(t, res),
                     feasible=_merged_check(spc, poc)["feasible"],
                     compensated=wsp.within, duration_s=T,
                     mru_history_s=n_hist * dt_c, ticks=TickCounts(**ctrl.counts),
                     fallback_reasons=tuple(ctrl.fallback_reasons().items()),
                     timing=timing_stats(ctrl.records, dt_c, ctrl.mpc_records,
                                         1.0 / mpc_rate, paced, rt if paced else None),
                     wall_time_s=wall, engage_s=engage, mpc_rate_hz=mpc_rate,
                     references=tuple(refs))


class _RefGrid:
    """The reference on the grid ``j dt``: ``(times)`` -> :class:`Reference` at times on
    that grid; :meth:`at` the same as plain (pose, rate, acc) arrays (the fast loop's,
    without a validated trajectory's cost)."""

    def __init__(self, ref: Reference, dt: float):
        self.ref, self.dt = ref, dt
        self._pose, self._rate, self._acc = (np.asarray(x) for x in (ref.pose, ref.rate, ref.acc))

    def _index(self, times):
        return np.clip(np.round(np.asarray(times) / self.dt).astype(int), 0,
                       self._pose.shape[0] - 1)

    def __call__(self, times) -> Reference:
        i = self._index(times)
        return Reference(np.asarray(times, float), self._pose[i], self._rate[i], self._acc[i])

    def at(self, times):
        # the fast loop's few times: indices in Python (a quarter of _index's cost)
        n = self._pose.shape[0] - 1
        i = [min(max(int(round(x / self.dt)), 0), n) for x in times]
        return self._pose[i], self._rate[i], self._acc[i]


def mpc_rate_of(c) -> float:
    """The MPC's rate (Hz) of ``[controller]`` ``c``: ``mpc_rate_hz``, at most the
    control rate."""
    return min(float(c.mpc_rate_hz), float(c.rate_hz))


def simulate_table(res: SimResult) -> tuple[list[str], np.ndarray]:
    """``simulate.csv``: t_s, applied upper pose, base pose, D1_mm..D6_mm; with the
    problem's tool point its world position under the applied pose (``tool_x_m``..
    ``tool_z_m``, m); then the applied pose's exact rates and accelerations and the
    base's (``x_m_s`` .. ``base_rz_deg_s2``), as plan.csv names them."""
    from ..feasibility.pose_rates import PLAN_RATE_COLUMNS
    from ..files import POSE_COLUMNS
    from ..tool_point import TOOL_COLUMNS, tool_position
    header = (["t_s"] + list(POSE_COLUMNS) + ["base_" + c for c in POSE_COLUMNS]
              + [f"D{i}_mm" for i in range(1, 7)])
    cols = [res.t[:, None], res.upper * _POSE_FILE, res.base * _POSE_FILE, res.stroke * 1e3]
    if res.problem.tool_point is not None:
        header += list(TOOL_COLUMNS)
        cols.append(tool_position(res.upper, res.problem.tool_point))
    if res.rates:
        header += list(PLAN_RATE_COLUMNS)
        cols += [q * _POSE_FILE for q in res.rates]
    return header, np.hstack(cols)

"""The causal controller: a fast loop on the latency-compensated estimate, the MPC at its
own rate beside it anticipating the limits, ruckig, a limit guard.

Every MPC period (``1 / mpc_rate_hz``, :mod:`.mpc_worker`, in its own process in
``simulate`` and ``serve``) a job

1. predicts the base over the MPC window from the measurements so far (a
   :mod:`~stewart_plan.control.predictors` predictor), and on the fast grid of the next
   periods (the latency-compensated estimate the fast loop inverts);
2. plans the deviation from the reference over the window with
   :class:`~stewart_plan.planner.RecedingHorizonMPC` (one real-time SQP iteration,
   warm started), from its own last plan one period on: where the forecast keeps
   every limit the deviation is zero, and the top tracks the estimate exactly; where
   it does not, the plan gives way in time.  It starts from the applied legs (the
   forward kinematics on the predicted base, :class:`MPCAdapter`) only when the QP
   fails from its own state (or after a park): after a brake the legs catch up with
   the plan, as on a cold start.

The plan is used from one MPC period after its job began (a fixed delay: the run does
not depend on how long the solve took); with no plan in force (a cold start, after a
park) the first one, planned once two MRU samples give the estimate a rate, from its
own tick, as soon as it is done.  A failed QP's plan has no deviation: the reference is
tracked on the estimate, guarded.  Every fast period (``1 / rate_hz``)
:meth:`CausalController.control_tick`

3. turns reference + the plan's deviation one period ahead into a leg target (length,
   speed, acceleration) by the inverse kinematics on the estimate;
4. guards it (:meth:`CausalController.safe`): the target keeps the stroke, joint and
   singularity limits (functions of the six lengths alone), the move to it stays in the
   stroke, neither the target nor the next tick's state overshoots the speed limit
   before a jerk-limited stop, and a full brake from there stays in the stroke and the
   joint limits.  A target refused for its speed (the plan, on a forecast short of
   the base, asks more than the limit) is met at the limit instead: its lengths with
   the speed and acceleration brought within the limits (:meth:`.LimitGuard.
   saturated`), guarded the same way.  Otherwise the legs brake to rest and ride the
   base (compensation is given up, never a limit);
5. moves each leg to it (:class:`~.legs.LegMover`): on the target's path, one period of
   the quintic to where the path is ``TRACK_S`` ahead; off it (a cold start, after a
   brake), ruckig's time-optimal move in the target's frame (:meth:`.LegMover.intercept`),
   else to where the target will be when the move ends, within the speed, acceleration
   and jerk limits at every setpoint; with force limits, off the target's path within
   the force headroom the plan's job computed at its start
   (:meth:`CausalController.catch_up_headroom`).

Step 3 and step 4's checks of the target alone depend on the plan and the reference, not
the legs: ``simulate`` and ``serve`` make them in the slack before it (:mod:`.targets`).
"""
from __future__ import annotations

import threading
import time

import numpy as np
import ruckig

from .._signals import stop_if_signalled
from ..kinematics import Kinematics
from ..planner import PlannerOptions, RecedingHorizonMPC
from .guard import LimitGuard
from .targets import TickTargets
from .handover import HANDOVER
from .legs import GUARD_MARGIN_SCALE, ControllerLimits, LegMover, LegState
from .headroom import catch_up_force_limits, catch_up_headroom
from .adapter import MPCAdapter
from .mpc_worker import JobTiming, MPCWorker, Plan
from .predictors import Prediction, Predictor
from .realtime import TickRecord, realtime_loop
from .warm import WARM_UP_PASSES, warm_up

__all__ = ["ControllerLimits", "MPCAdapter", "CausalController", "LegState", "realtime_loop",
           "GUARD_MARGIN_SCALE", "MPC_CONTROL_INTERVAL_S", "TickRecord"]

#: the MPC deviation's control interval (s; rounded to whole MPC periods, at least one).
#: Beyond the envelope the best compromise runs the legs along their speed limit and
#: leaves it within a fraction of a second: a deviation of 0.2 s cubics cannot, and
#: gives way later and harder (the MPC on the true future is at 1.38-1.41x the offline
#: plan's z residual on base seeds 4 and 7 of the beyond-envelope sea state with 0.2 s,
#: 1.30x and 1.01x with 0.1 s; 0.06 s is no better than 0.1 s)
MPC_CONTROL_INTERVAL_S = 0.1


class CausalController(TickTargets, LimitGuard):
    """The causal controller of one platform: a fast loop at ``rate_hz`` and the MPC at
    ``mpc_rate_hz`` beside it (:mod:`.mpc_worker`).

    Every fast period (:meth:`control_tick`) the loop takes the base's latency-
    compensated estimate one period ahead (the forecast of the active plan, on the fast
    grid) and the plan's deviation there, inverts reference + deviation on it, guards
    the leg target (:meth:`safe`) and moves to it with ruckig (time-optimal, at least
    one period: from a cold start that is the catch-up, then tracking).  The MPC plans
    the deviation from the reference that the limits ahead require (zero wherever the
    forecast keeps every limit), from its own last plan; it starts from the applied
    legs only when the QP fails from its own state (or after a park).

    Parameters
    ----------
    kin : Kinematics
    reference : callable ``t (K,) -> Reference`` of the upper platform in {abs} (with an
        ``at(t)`` method giving (pose, rate, acc) arrays, the fast loop uses that)
    predictor : Predictor (fed by :meth:`observe`; the MPC's job calls it)
    rate_hz : fast loop rate, Hz (one leg target per period)
    mpc_rate_hz : MPC rate, Hz, dividing ``rate_hz`` (None: ``rate_hz``); its knot period
    horizon_s : MPC window, s
    setpoint_rate_hz : setpoint rate, a whole multiple of ``rate_hz``
    options : PlannerOptions (margins, weights, dead band) of the MPC and the guard
    dead_band : the MPC honours ``options.dead_band`` (``RecedingHorizonMPC(dead_band=)``,
        ``[controller] dead_band``); off by default
    initial : LegState at start (default: every leg at mid-stroke, at rest)
    control_every : MPC knots per control interval of its deviation (None: the
        MPC periods nearest ``MPC_CONTROL_INTERVAL_S``)
    threaded : the MPC runs on its own thread (else inline, at its tick; the same run)
    process : the MPC runs in a process of its own (forked here: what its job changes,
        the predictor, the MPC's warm start, stays there; the same run again)
    """

    def __init__(self, kin: Kinematics, reference, predictor: Predictor, *,
                 rate_hz: float = 50.0, horizon_s: float = 2.0,
                 setpoint_rate_hz: float = 1000.0, options: PlannerOptions | None = None,
                 initial: LegState | None = None, control_every: int | None = None,
                 mpc_options: dict | None = None, dead_band: bool = False,
                 mpc_rate_hz: float | None = None, threaded: bool = False,
                 process: bool = False):
        self.kin = kin
        self.platform = kin.platform
        self.reference = reference
        self.predictor = predictor
        self.dt = 1.0 / rate_hz
        self.sub = int(round(setpoint_rate_hz / rate_hz))
        if self.sub < 1 or abs(self.sub * rate_hz - setpoint_rate_hz) > 1e-6 * setpoint_rate_hz:
            raise ValueError("the setpoint rate must be a whole multiple of the control rate")
        mpc_rate_hz = rate_hz if mpc_rate_hz is None else min(mpc_rate_hz, rate_hz)
        self.every = int(round(rate_hz / mpc_rate_hz))
        if abs(self.every * mpc_rate_hz - rate_hz) > 1e-6 * rate_hz:
            raise ValueError("the MPC rate must divide the control rate")
        self.dt_mpc = self.every * self.dt
        self.setpoint_dt = 1.0 / setpoint_rate_hz
        self.opts = options or PlannerOptions()
        self.lim = ControllerLimits.of(self.platform,
                                       self.opts.scaled_margins(GUARD_MARGIN_SCALE))
        mopts = self.mpc_options(predictor) if mpc_options is None else mpc_options
        if control_every is None:
            control_every = max(1, int(round(MPC_CONTROL_INTERVAL_S / self.dt_mpc)))
        self.mpc = RecedingHorizonMPC(kin, horizon_s, self.dt_mpc, self.opts,
                                      control_every=control_every,
                                      **{"dead_band": dead_band, **mopts})
        self.adapter = MPCAdapter(kin, self.mpc)
        mid = self.platform.min_length + self.platform.stroke / 2
        self.state = initial.copy() if initial is not None else \
            LegState(np.full(6, mid), np.zeros(6), np.zeros(6))
        self._calc = ruckig.Ruckig(6)            # offline: every move is one trajectory
        self._traj = ruckig.Trajectory(6)        # the guard's look-ahead (a brake's end)
        self._cand = ruckig.Trajectory(6)        # the move the guard checks
        self._applied = ruckig.Trajectory(6)     # the move the setpoints follow
        self._k = 0                              # setpoints taken from it
        self.mover = LegMover(self.lim, self.dt, self.sub, self.setpoint_dt)
        self._force_limits = catch_up_force_limits(
            self.platform, self.opts.scaled_margins(GUARD_MARGIN_SCALE))
        self._dyn = None
        if self._force_limits is not None:
            from ..dynamics import Dynamics
            self._dyn = Dynamics(self.platform, self.opts.payload, self.opts.gravity)
        self.track_s = self.mover.track_s
        self._samples = None
        self._cand_samples = None
        self._set_move(self._brake_traj(self.state))
        self._d_prev = None
        self._dev_next = None        # the last plan's deviation state at the next start
        self._target = None          # the last leg target
        self._reanchor = False       # the next job starts from the applied legs
        self._queue: list = []       # measurements for the next job
        self._observed = 0           # measurements observed (on the MRU's present clock)
        self._tick = 0
        self.plan: Plan | None = None
        self._held: Plan | None = None   # the plan due at the next MPC tick, taken early
        self._slack = None           # the hand-over left to the period's slack (handover)
        self.mode = "park"
        self.records: list[TickRecord] = []
        self.mpc_records: list[JobTiming] = []
        self.counts = {"track": 0, "brake": 0, "park": 0, "qp_fail": 0, "reanchor": 0,
                       "mpc_overruns": 0, "mpc_skipped": 0, "saturated": 0}
        # the kinematics' CasADi functions are shared and not reentrant: the MPC's
        # thread (its re-anchoring FK) and the fast loop take turns (two at once crashed)
        self._kin_lock = threading.Lock()
        self._fed = predictor.count  # samples handed to the jobs since the last clock
        self._home = self.platform.home_pose()       # the guard's first FK guess
        warm_up(self, WARM_UP_PASSES, bind=True)
        self.worker = MPCWorker(self._plan_job, threaded=threaded, process=process,
                                codec=HANDOVER)

    def close(self) -> None:
        """Stop the MPC's process or thread."""
        self.worker.close()

    @staticmethod
    def mpc_options(predictor: Predictor) -> dict:
        """The MPC's options for a predictor: fewer far rows (below), and, if the
        predictor has a ``confidence_tau_s`` (none has by default), a forecast deviation
        cost decaying with lead time (``lead_tau_s``).  The far rows stay hard: on the
        beyond-envelope sea state, relaxing them past 0.5 s made the residual worse
        (34 mm z instead of 25 mm, AR, 20 s): the plan must still see the limits ahead
        to give way in time."""
        tau = getattr(predictor, "confidence_tau_s", None)
        # rows past 0.5 s at every 3rd knot, at most 500: the QP's cost is in its rows
        # (every 2nd knot and 400 rows: twice the step's p99 for the same residual), but
        # a plan breaks the rows left out of its QP, and the next job, which starts from
        # that plan, then finds its QP infeasible (base seed 6 of the beyond-envelope sea
        # state: 166 failed QPs in 21-22.6 s, each at the budget of 350; none with 500)
        # and the static shift where the payload's static load breaks a force limit
        # (:class:`~stewart_plan.planner.static_shift.StaticShift`)
        fast = {"thin_after_s": 0.5, "thin_every": 3, "max_rows": 500, "static_shift": True}
        return fast if tau is None else {**fast, "lead_tau_s": tau}

    # ----------------------------------------------------------------- the loop
    def observe(self, t: float, pose) -> None:
        """One MRU measurement: MRU time t (s) of the sample, base pose (6,) m, rad (it
        reaches the predictor with the next MPC job)."""
        self._queue.append((float(t), np.array(pose, float)))
        self._observed += 1

    def _plan_job(self, t: float, samples, legs: LegState, reanchor: bool,
                  predictor, now: bool = False) -> Plan:
        """The MPC's job at MPC tick t: the plan that starts one MPC period later (with
        ``now``, at t: the first plan of a cold start, taken at once)."""
        t0 = time.perf_counter()
        if predictor is not None:
            self.predictor = predictor
            self._dev_next = self._d_prev = None
        for s in samples:           # rows (t, pose)
            self.predictor.observe(s[0], s[1:7])
        H, K = self.dt_mpc, self.mpc.K
        start = t if now else t + H
        # the fast grid: this period and two more, and the tracking move's end past them
        n_fast = 3 * self.every + 1 + int(np.ceil(self.track_s / self.dt))
        times = start + np.arange(K) * H
        counts = {"qp_fail": 0, "reanchor": 0}
        ftimes = start + np.arange(n_fast) * self.dt
        # one forecast on both grids (their times in increasing order, once each)
        grid, back = np.unique(np.round(np.concatenate([ftimes, times]), 9),
                               return_inverse=True)
        p_ = self.predictor.predict(grid)
        pred = Prediction(grid[back], p_.pose[back], p_.rate[back], p_.acc[back])
        base = Prediction(times, pred.pose[n_fast:], pred.rate[n_fast:], pred.acc[n_fast:])
        planned = (pred.pose[:n_fast], pred.rate[:n_fast], pred.acc[:n_fast])
        near = getattr(self.predictor, "near_term", None)
        if near is not None:        # the fast loop's estimate a few samples ahead
            pred = near(ftimes)
        t1 = time.perf_counter()
        ref = self.reference(times)
        zero = np.zeros(18)
        ok, reason, d, t2 = False, "", None, t1
        try:
            def anchored():
                with self._kin_lock:
                    q, r, a = self.adapter.upper_state(legs, base, 0)
                counts["reanchor"] += 1
                return np.concatenate([q - ref.pose[0], r - ref.rate[0], a - ref.acc[0]])
            # from its own last state (the plan chain: the legs follow it, or catch up
            # with it); from the reference itself at the start (with a dead band: from
            # the applied legs, a start inside the band is left there); from the applied
            # legs after a park, or when the QP fails from the others (not after a
            # brake: planned from a brake's transient, the plan carried its deceleration
            # on, and the legs fell further behind than catching up with the plan left
            # them)
            if reanchor:
                starts = [anchored]
            elif self._dev_next is not None:
                starts = [lambda: self._dev_next, lambda: zero, anchored]
            elif self.mpc.band_dofs.size:
                starts = [anchored, lambda: zero]
            else:
                starts = [lambda: zero, anchored]
            t2 = time.perf_counter()
            guess = self._d_prev
            for i, dev0 in enumerate(starts):
                d, st = self.mpc.step(ref, base, self.mpc.initial_points(dev0()), guess)
                ok = bool(st.success)
                if ok:
                    break
                counts["qp_fail"] += 1
                guess = None
            # a failed QP leaves no deviation and no reason: the fast loop tracks the
            # reference on the estimate and the guard decides (braking for an MPC
            # period gave up compensation wherever the forecast's noise failed a QP)
        except Exception as exc:   # FK or IK failed far outside: never a limit
            stop_if_signalled()
            reason = f"error: {type(exc).__name__}"
            ok = False
        t3 = time.perf_counter()
        if ok:
            self._d_prev = d
            self._dev_next = self.mpc.state_at(d, 1)
            dev = np.array([self.mpc.state_at(d, k) for k in range(4)])
        else:
            self._d_prev = self._dev_next = None
            dev = np.zeros((4, 18))
        headroom = None
        if self._dyn is not None:      # here, not in the fast loop: seven inverse dynamics
            try:
                up, ur, ua = (r[0] + dev[0, s] for r, s in
                              ((ref.pose, slice(0, 6)), (ref.rate, slice(6, 12)),
                               (ref.acc, slice(12, 18))))
                with self._kin_lock:
                    JU = np.asarray(self.kin.inverse(up, base.pose[0]).jacobian_upper)
                headroom = self.catch_up_headroom(up, ur, ua, base.pose[0], base.rate[0],
                                                  base.acc[0], JU.reshape(6, 6))
            except Exception:          # IK failed far outside: the limits alone
                stop_if_signalled()
        return Plan(start, H, dev, self.dt, pred.pose[:n_fast], pred.rate[:n_fast],
                    pred.acc[:n_fast],
                    ok, planned_base=planned, mpc_s=t3 - t2, predict_s=t1 - t0,
                    total_s=time.perf_counter() - t0, reason=reason, counts=counts,
                    headroom=headroom)

    def _activate(self, plan: Plan) -> None:
        for k, v in (plan.counts or {}).items():
            self.counts[k] += v
        if plan.total_s > self.dt_mpc:
            self.counts["mpc_overruns"] += 1
        self.mpc_records.append(plan.timing())     # (a plan's arrays are not kept)
        self.plan = plan

    def control_tick(self, t: float, wait: bool = True, slack: bool = False) -> TickRecord:
        """One fast period at controller time t (s): on an MPC tick, take the plan due
        now and start the next job; then set the leg target for t + 1/rate_hz.

        ``wait``: wait for a plan that is due (``simulate``: the run does not depend on
        how long the solve took); otherwise (``serve``) the last plan stays in use and
        the overrun is counted.  ``slack``: the MPC's hand-over that the period's
        setpoints do not need (sending the next job, taking the plan due at the next
        MPC tick) is left to :meth:`handover`, which the loop calls once the setpoints
        are out (else the next tick runs it first); the same run."""
        self.handover()
        new_predictor = getattr(self, "_new_predictor", None)
        w0, c0 = self.worker.waited
        mpc_tick = self._tick % self.every == 0
        # with no plan in force (a cold start, after a park) the first plan starts at
        # its own tick and is taken as soon as it is done (simulate: at once), not an
        # MPC period later: the legs, at rest, must not wait while the deck moves on
        cold = self.plan is None
        if mpc_tick or cold:
            held, self._held = self._held, None
            if held is not None:
                self._activate(held)
            elif self.worker.pending:
                if wait or self.worker.ready():
                    self._activate(self.worker.collect(wait=True))
                elif mpc_tick:
                    self.counts["mpc_skipped"] += 1
            if not self.worker.pending and (mpc_tick or self.plan is None) and \
                    self._can_plan(new_predictor):
                now = self.plan is None
                queue, self._queue = self._queue, []
                self._fed = len(queue) + (0 if new_predictor is not None else self._fed)
                self._new_predictor = None
                job = (t, queue, self.state.copy(), self._reanchor, new_predictor, now)
                self._reanchor = False
                if slack and not now:
                    # its hand-over (the samples' array, packing, the pipe) after the
                    # setpoints: they do not depend on it, and the job plans from the
                    # state and the samples taken here
                    self._slack = ("submit", job)
                else:
                    self._submit(*job)
                    if now and (wait or self.worker.ready()):
                        self._activate(self.worker.collect(wait=True))
        elif self.every > 1 and self._tick % self.every == self.every - 1 and \
                self.worker.pending:
            # the plan due at the next MPC tick, taken in this period (after its
            # setpoints with ``slack``), so that its unpacking and the next job's
            # hand-over fall in two periods (``wait``: it is waited for now; taken after
            # the wait at the MPC tick, with the hand-over, a period's CPU time reached
            # 2.1 ms at 500 Hz, p99 1.7 ms)
            if slack:
                self._slack = ("collect", wait)
            elif wait or self.worker.ready():
                self._held = self.worker.collect(wait=wait)
        # the MPC's share of this period (waiting for its plan, or its job inline): a
        # fixed delay in the model, not the fast loop's work (handing the job over and
        # taking the plan are)
        self._mpc_share = (self.worker.waited[0] - w0, self.worker.waited[1] - c0)
        self.mpc_share_s = self._mpc_share[0]
        self._tick += 1
        return self.fast_tick(t)

    def _submit(self, t, queue, legs, reanchor, predictor, now) -> None:
        # the samples as one (n, 7) array (t, pose): a third of the list's pickling in
        # the hand-over
        samples = np.array([(t_, *q) for t_, q in queue]).reshape(-1, 7)
        self.worker.submit(t, samples, legs, reanchor, predictor, now)

    def handover(self, prepare: float | None = None) -> float:
        """The MPC's hand-over that :meth:`control_tick` (``slack=True``) left for after
        the period's setpoints: send the job it prepared, or take the plan due at the
        next MPC tick (waiting for it if the tick asked to); with ``prepare`` (the next
        tick's time, s), what that tick's targets take from the plan and the reference
        alone (:meth:`_prepare`).  Returns the wall time (s) spent waiting for the MPC
        or running its job inline (the model's fixed delay, :attr:`mpc_share_s`)."""
        if (todo := self._slack) is None and prepare is None:
            return 0.0
        self._slack = None
        t0, w0 = time.perf_counter(), self.worker.waited[0]
        if todo is not None and todo[0] == "submit":
            self._submit(*todo[1])
        elif todo is not None and self.worker.pending and (todo[1] or self.worker.ready()):
            if (held := self.worker.collect(wait=todo[1])) is not None:
                held.knot_jerks()           # here, not in the tick that activates it
            self._held = held
        if prepare is not None:
            self._prepare(prepare)
            if self.plan is None and not self.worker.pending:
                warm_up(self, 1)    # parked: the tracking path kept in the caches
        waited = self.worker.waited[0] - w0
        if self.records:            # the period's work after its setpoints
            self.records[-1].after_s += time.perf_counter() - t0 - waited
        return waited

    #: refusals of the estimate's target met at the speed limit (:meth:`.LimitGuard.saturated`)
    SATURABLE = ("target speed/accel", "brake speed")

    #: MRU samples before the first plan of a cold start: its estimate of the base then
    #: has a rate.  From one sample the estimate holds the deck still, and the legs,
    #: sent towards where the deck was, lose more than a period undoing that start at
    #: the jerk limit (0.06 s on a deck heaving at 77 mm/s)
    COLD_START_SAMPLES = 2

    def _can_plan(self, new_predictor) -> bool:
        """A job has measurements to plan on; with no plan in force, at least
        :attr:`COLD_START_SAMPLES` of them."""
        if new_predictor is not None:
            return True
        if self.plan is None:
            return self._observed >= self.COLD_START_SAMPLES
        # (the count kept here: a job in its own process feeds its own predictor)
        return bool(self._queue or self._fed)

    def begin_period(self, late_s: float = 0.0) -> None:
        """Mark the start of a period's work (before its measurements are taken;
        ``late_s`` s after the period began, in a paced loop): with :meth:`end_period`
        the tick's record then times the whole period (measurements, control tick,
        setpoints)."""
        self._period0 = (time.perf_counter(), time.thread_time(), float(late_s))
        self._mpc_share = (0.0, 0.0)
        self.mpc_share_s = 0.0

    def end_period(self) -> None:
        """The period's setpoints are out: its record's ``total_s`` and ``cpu_s`` become
        the time since :meth:`begin_period`, less the MPC's share."""
        start = getattr(self, "_period0", None)
        if start is None or not self.records:
            return
        rec = self.records[-1]
        rec.total_s = time.perf_counter() - start[0] - self._mpc_share[0]
        rec.cpu_s = time.thread_time() - start[1] - self._mpc_share[1]
        rec.start_late_s = start[2]
        self._period0 = None

    def fast_tick(self, t: float) -> TickRecord:
        """The leg target for t + 1/rate_hz from the active plan, guarded."""
        t0 = time.perf_counter()
        c0 = time.thread_time()
        plan = self.plan
        if plan is None:
            self.counts["park"] += 1
            rec = TickRecord(t, 0.0, 0.0, time.perf_counter() - t0, "park", False,
                             "no measurement yet", time.thread_time() - c0)
            self.records.append(rec)
            return rec
        tt = t + self.dt
        tau = tt - plan.start
        reason = plan.reason
        if tau > plan.span + 1e-9:
            reason = "plan stale"
        if self._dyn is not None:
            self.mover.headroom = lambda: plan.headroom
        target = None
        if not reason:
            self._kin_lock.acquire()
            try:
                # the target one period ahead, and the aim of the tracking move
                # (TRACK_S ahead): reference + deviation on the estimate; if the guard
                # refuses it, on the base the MPC planned with (where the limits bind,
                # the estimate's small difference from it can break one)
                pre, self._prepared = self._prepared, None
                cands = pre[2] if pre is not None and pre[0] is plan and pre[1] == t \
                    else {}
                aims = cands.get("aims") or self._aims(plan, t)
                est = None
                for planned in (False, True):
                    if planned and plan.planned_base is None:
                        break
                    target, joints, aim, reason = \
                        cands.get("planned" if planned else "est") or \
                        self._candidate(aims, plan, planned)
                    reason = reason or self.move_reason(target, aim)
                    if not reason:
                        break
                    if not planned:
                        est = (target, joints, reason)
                if reason and est is not None and est[2] in self.SATURABLE:
                    # the legs cannot follow the plan within the speed limit (its
                    # forecast fell short of the base): they go on towards the
                    # estimate's target as fast as the limits allow, compensating,
                    # where a brake gave up compensation for about a second and its
                    # transient more (seed 7 of the beyond-envelope sea: z RMS after
                    # engage 5.7 mm braking and re-anchoring, 3.5 mm so)
                    fb, why = cands.get("saturated") or self._saturated(est[0], est[1])
                    if not (why or self.move_reason(fb)):
                        target, reason = fb, ""
                        self.counts["saturated"] += 1
            except Exception as exc:   # IK failed far outside: brake
                stop_if_signalled()
                reason = f"error: {type(exc).__name__}"
            finally:
                self._kin_lock.release()
        if reason:
            self._target = None
            self._set_move(self._brake_traj(self.state))
            self.mode = "brake"
        else:
            self._target = target
            self._samples = self._cand_samples
            self._k = 0
            self.mode = "track"
        self.counts[self.mode] += 1
        rec = TickRecord(t, 0.0, 0.0, time.perf_counter() - t0, self.mode, plan.ok, reason,
                         time.thread_time() - c0)
        self.records.append(rec)
        return rec

    def catch_up_headroom(self, up, ur, ua, qb, rb, ab, JU) -> float | None:
        """The leg acceleration (m/s^2), off the target's own, up to which a catch-up
        keeps the force limits at a target (:func:`.headroom.catch_up_headroom`)."""
        return catch_up_headroom(self._dyn, self._force_limits, self.lim.a_max,
                                 up, ur, ua, qb, rb, ab, JU)

    def fallback_reasons(self) -> dict[str, int]:
        """Ticks that did not track, by reason (a refused target, a stale plan, or
        "error: ..." for an exception inside the tick, which brakes too)."""
        reasons: dict[str, int] = {}
        for r in self.records:
            if r.reason:
                reasons[r.reason] = reasons.get(r.reason, 0) + 1
        return reasons

    def new_clock(self, predictor: Predictor) -> None:
        """The MRU's clock has stepped: measure afresh with ``predictor`` (the history's
        times are on the old clock; the next MPC job takes it); the legs keep their
        state."""
        self._queue = []
        self._observed = 0
        self._new_predictor = predictor

    def park(self, handover: bool = True) -> None:
        """Every leg to mid-stroke, at rest: the safe state (MRU silent; MPC process gone)."""
        self._slack = self._slack if handover else None   # (False: its process is gone)
        self.handover()
        mid = np.full(6, self.platform.min_length + self.platform.stroke / 2)
        self._position_inp(inp := self.state_inp(self.state), LegState(mid, 0 * mid, 0 * mid), None)
        try:
            res = self._calc.calculate(inp, self._cand)
        except (RuntimeError, ruckig.RuckigError):
            res = None
        if res in (ruckig.Result.Working, ruckig.Result.Finished):
            self._set_move(self._cand)
        else:
            self._set_move(self._brake_traj(self.state))
        self.mode = "park"
        self.plan = None
        self._held = None
        self._target = None
        self._reanchor = True

    def _brake_traj(self, state: LegState):
        """A brake from ``state`` to rest (velocity interface), in ``_cand``."""
        inp = self.state_inp(state)
        self.brake_inp(inp)
        self._calc.calculate(inp, self._cand)
        return self._cand

    def _set_move(self, traj) -> None:
        if traj is self._cand:
            self._cand, self._applied = self._applied, self._cand
        self._samples = None
        self._k = 0

    def setpoint_tick(self) -> LegState:
        """Advance by one setpoint period on the applied move; returns the leg state."""
        self._k += 1
        smp = getattr(self, "_samples", None)
        if smp is not None and self._k <= self.sub:
            j = self._k - 1
            self.state = LegState(smp[0][j].copy(), smp[1][j].copy(), smp[2][j].copy())
            return self.state
        if smp is not None:        # past its period (no new target): brake from here
            self._set_move(self._brake_traj(self.state))
            self._k = 1
        p, v, a = self._applied.at_time(self._k * self.setpoint_dt)
        self.state = LegState(np.asarray(p), np.asarray(v), np.asarray(a))
        return self.state

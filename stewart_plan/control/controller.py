"""The causal controller: MPC on predicted base motion, ruckig online, a limit guard.

Every control period (``1 / rate_hz``) :meth:`CausalController.control_tick`

1. predicts the base over the MPC window from the measurements so far (a
   :mod:`~stewart_plan.control.predictors` predictor);
2. takes the MPC's starting state from its last plan one period on while the legs
   follow their targets, and re-estimates it from what is really applied (the legs'
   lengths, speeds and accelerations, ruckig's state, through the forward kinematics on
   the predicted base, :class:`MPCAdapter`) at the start, after a brake, or when a leg
   lags its target by more than :attr:`CausalController.REANCHOR_LAG_M`;
3. plans the window with :class:`~stewart_plan.planner.RecedingHorizonMPC` (one real-
   time SQP iteration, warm started from the previous solution);
4. turns the plan's state one control period ahead into a leg target (length, speed,
   acceleration) by the inverse kinematics on the predicted base;
5. guards it (:meth:`CausalController.safe`): the target must keep the stroke and the
   joint and singularity limits (these depend on the legs alone: the relative pose of
   the two platforms is fixed by the six lengths), the ruckig move to it must stay
   inside the stroke, neither the target nor where the move stands at the next control
   tick may carry an acceleration that overshoots the speed limit before a jerk-limited
   stop of it, and a full brake from that next state must stay inside the stroke and
   end within the joint limits.  Otherwise the
   controller brakes the legs to rest (they then ride the base): it gives up
   compensation, never a limit.

Between control ticks :meth:`CausalController.setpoint_tick` runs ruckig in online mode
(``Ruckig(6, 1 / setpoint_rate).update``), which keeps the speed, acceleration and jerk
limits on every setpoint.
"""
from __future__ import annotations

import contextlib
import gc
import time
from dataclasses import dataclass

import numpy as np
import ruckig

from .._signals import stop_if_signalled
from ..kinematics import Kinematics
from ..planner import PlannerOptions, RecedingHorizonMPC, Reference
from .predictors import Prediction, Predictor

__all__ = ["ControllerLimits", "MPCAdapter", "CausalController", "LegState", "realtime_loop"]


@dataclass
class LegState:
    """Leg lengths (6,) m, speeds m/s, accelerations m/s^2."""

    length: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    def copy(self) -> "LegState":
        return LegState(self.length.copy(), self.velocity.copy(), self.acceleration.copy())


@contextlib.contextmanager
def realtime_loop():
    """Run a control loop as a real-time loop: the objects that exist now out of the
    garbage collector's sight (``gc.freeze``), so a full collection scans only what the
    loop allocates (one over the loaded modules, casadi, scipy, ..., took 15-20 ms, a
    missed deadline at 50 Hz); and BLAS on one thread (``threadpoolctl``): the loop's
    matrices are small, where two OpenBLAS threads were half as fast as one (the AR fit's
    30 x 2850 products: 0.5 against 0.25 ms) and stalled for milliseconds when the other
    core was busy."""
    from threadpoolctl import threadpool_limits
    gc.collect()
    gc.freeze()
    try:
        with threadpool_limits(1, "blas"):
            yield
    finally:
        gc.unfreeze()


#: The MPC plans with the planner's margins; the guard and ruckig hold what is applied to
#: this fraction of them.  A plan on its (linearised) bound lands a hair beyond it (7 of
#: the 8 brakes of the oracle on the beyond-envelope sea state, 20 s: a target leg speed
#: 1e-5 over the margin-reduced limit), and the spline's speed between two knots can pass
#: its knots' bound by about half the speed margin (AR: a target ruckig cannot arrive at
#: within the limits), and each brake gives up compensation for about a second.  Mean
#: over base seeds 5-8 (20 s), AR: 28 brakes and 17.5 mm (3-D RMS) with half the margins,
#: 19 and 16.1 mm with a quarter, 15 and 17.2 mm with none; the oracle 29 brakes with the
#: full margins, none with half or a quarter.  What is applied keeps a quarter of them.
GUARD_MARGIN_SCALE = 0.25


@dataclass(frozen=True)
class ControllerLimits:
    """The limits the guard keeps (SI), with margins applied (the controller's:
    ``GUARD_MARGIN_SCALE`` of the planner's)."""

    l_lo: float
    l_hi: float
    v_max: float
    a_max: float
    j_max: float
    joint: float          # psi, gamma (paper and hardware models)
    tilt: float | None    # hardware model only
    min_conditioning: float

    @classmethod
    def of(cls, platform, opts: PlannerOptions) -> "ControllerLimits":
        p = platform
        hardware = p.joint_model == "hardware"
        return cls(l_lo=p.min_length + opts.stroke_margin,
                   l_hi=p.min_length + p.stroke - opts.stroke_margin,
                   v_max=p.max_speed * (1 - opts.speed_margin),
                   a_max=p.max_accel * (1 - opts.accel_margin),
                   j_max=p.max_jerk * (1 - opts.jerk_margin),
                   joint=min(p.psi_limit, p.gamma_limit) - opts.joint_margin,
                   tilt=(p.tilt_limit - opts.joint_margin) if hardware else None,
                   min_conditioning=p.min_conditioning * (1 + opts.singularity_margin))


class MPCAdapter:
    """What the controller needs from :class:`RecedingHorizonMPC` beyond its public API
    (``step``, ``state_at``, ``initial_points``): deviation states from leg states and
    back, by the kinematics.  (The planner could expose these; see the report.)"""

    def __init__(self, kin: Kinematics, mpc: RecedingHorizonMPC):
        self.kin = kin
        self.mpc = mpc
        self._upper_guess = None

    def upper_state(self, legs: LegState, base: Prediction, k: int = 0):
        """Upper world pose, rate, acc (6,) each from the leg state on the base at knot k.

        FK for the pose; l' = J_U q_U' + J_B q_B' and l'' = J_U q_U'' + (the rest at
        q_U'' = 0) give the rate and acceleration (two IK evaluations).
        """
        qB, rB, aB = base.pose[k], base.rate[k], base.acc[k]
        q = self.kin.forward(legs.length, qB, guess=self._upper_guess)
        self._upper_guess = q
        z = np.zeros(6)
        s0 = self.kin.inverse(q, qB, z, rB, z, z)
        JU = s0.jacobian_upper
        rate = np.linalg.solve(JU, legs.velocity - s0.velocity)
        s1 = self.kin.inverse(q, qB, rate, rB, z, aB)
        acc = np.linalg.solve(JU, legs.acceleration - s1.acceleration)
        return q, rate, acc

    def leg_target(self, ref: Reference, dev: np.ndarray, base: Prediction, k: int):
        """Leg state (and the IK record) of reference + deviation state (18,) at knot k."""
        q = ref.pose[k] + dev[0:6]
        r = ref.rate[k] + dev[6:12]
        a = ref.acc[k] + dev[12:18]
        st = self.kin.inverse(q, base.pose[k], r, base.rate[k], a, base.acc[k])
        return LegState(st.length, st.velocity, st.acceleration), st


@dataclass
class TickRecord:
    """What one control tick did (times in s)."""

    t: float
    predict_s: float
    mpc_s: float
    total_s: float
    mode: str            # "track", "brake" or "park"
    qp_success: bool
    reason: str = ""


class CausalController:
    """The causal controller of one platform.

    Parameters
    ----------
    kin : Kinematics
    reference : callable ``t (K,) -> Reference`` of the upper platform in {abs}
    predictor : Predictor (fed by :meth:`observe`)
    rate_hz : control rate (one MPC step per period), Hz
    horizon_s : MPC window, s
    setpoint_rate_hz : ruckig online rate, a whole multiple of ``rate_hz``
    options : PlannerOptions (margins, weights, dead band) of the MPC and the guard
    dead_band : the MPC honours ``options.dead_band`` (``RecedingHorizonMPC(dead_band=)``,
        ``[controller] dead_band``); off by default
    initial : LegState at start (default: every leg at mid-stroke, at rest)
    """

    def __init__(self, kin: Kinematics, reference, predictor: Predictor, *,
                 rate_hz: float = 50.0, horizon_s: float = 2.0,
                 setpoint_rate_hz: float = 1000.0, options: PlannerOptions | None = None,
                 initial: LegState | None = None, control_every: int = 10,
                 mpc_options: dict | None = None, dead_band: bool = False):
        self.kin = kin
        self.platform = kin.platform
        self.reference = reference
        self.predictor = predictor
        self.dt = 1.0 / rate_hz
        self.sub = int(round(setpoint_rate_hz / rate_hz))
        if self.sub < 1 or abs(self.sub * rate_hz - setpoint_rate_hz) > 1e-6 * setpoint_rate_hz:
            raise ValueError("the setpoint rate must be a whole multiple of the control rate")
        self.setpoint_dt = 1.0 / setpoint_rate_hz
        self.opts = options or PlannerOptions()
        self.lim = ControllerLimits.of(self.platform,
                                       self.opts.scaled_margins(GUARD_MARGIN_SCALE))
        mopts = self.mpc_options(predictor) if mpc_options is None else mpc_options
        self.mpc = RecedingHorizonMPC(kin, horizon_s, self.dt, self.opts,
                                      control_every=control_every,
                                      **{"dead_band": dead_band, **mopts})
        self.adapter = MPCAdapter(kin, self.mpc)
        mid = self.platform.min_length + self.platform.stroke / 2
        self.state = initial.copy() if initial is not None else \
            LegState(np.full(6, mid), np.zeros(6), np.zeros(6))
        self._otg = ruckig.Ruckig(6, self.setpoint_dt)
        self._inp = ruckig.InputParameter(6)
        self._out = ruckig.OutputParameter(6)
        self._set_limits(self._inp)
        self._inp.current_position = list(self.state.length)
        self._inp.current_velocity = list(self.state.velocity)
        self._inp.current_acceleration = list(self.state.acceleration)
        self.brake_inp(self._inp)
        self._calc = ruckig.Ruckig(6)            # offline, for the guard's look-ahead
        self._traj = ruckig.Trajectory(6)
        self._d_prev = None
        self._dev_next = None        # the last plan's deviation state one period on (18,)
        self._target = None          # the leg target it gave
        self.mode = "park"
        self.records: list[TickRecord] = []
        self.counts = {"track": 0, "brake": 0, "park": 0, "qp_fail": 0, "reanchor": 0}

    @staticmethod
    def mpc_options(predictor: Predictor) -> dict:
        """The MPC's options for a predictor: fewer far rows (below), and, if the
        predictor has a ``confidence_tau_s`` (none has by default), a forecast deviation
        cost decaying with lead time (``lead_tau_s``).  The far rows stay hard: on the
        beyond-envelope sea state, relaxing them past 0.5 s made the residual worse
        (34 mm z instead of 25 mm, AR, 20 s): the plan must still see the limits ahead
        to give way in time."""
        tau = getattr(predictor, "confidence_tau_s", None)
        # rows past 0.5 s at every 3rd knot, at most 350: the QP's cost is in its rows.
        # Beyond-envelope sea state, AR, base seeds 5-8, in one run: MPC step median
        # 1.5-1.7 ms and p99 2.5-2.7 ms, mean z residual 18.6 mm (every 2nd knot, 400 rows:
        # p99 3.0-6.5 ms, the same residual; every 2nd knot, 300 rows: 19.1 mm)
        fast = {"thin_after_s": 0.5, "thin_every": 3, "max_rows": 350}
        return fast if tau is None else {**fast, "lead_tau_s": tau}

    # ----------------------------------------------------------------- ruckig helpers
    def _set_limits(self, inp) -> None:
        L = self.lim
        inp.max_velocity = [L.v_max] * 6
        inp.max_acceleration = [L.a_max] * 6
        inp.max_jerk = [L.j_max] * 6

    def brake_inp(self, inp) -> None:
        """Velocity control to rest as fast as the limits allow (the legs then ride the base)."""
        inp.control_interface = ruckig.ControlInterface.Velocity
        inp.target_velocity = [0.0] * 6
        inp.target_acceleration = [0.0] * 6
        inp.minimum_duration = None

    def _position_inp(self, inp, target: LegState, duration: float | None) -> None:
        inp.control_interface = ruckig.ControlInterface.Position
        inp.target_position = list(target.length)
        inp.target_velocity = list(target.velocity)
        inp.target_acceleration = list(target.acceleration)
        inp.minimum_duration = duration

    def state_inp(self, state: LegState):
        inp = ruckig.InputParameter(6)
        self._set_limits(inp)
        inp.current_position = list(state.length)
        inp.current_velocity = list(state.velocity)
        inp.current_acceleration = list(state.acceleration)
        return inp

    def _stroke_ok(self, traj) -> bool:
        L = self.lim
        for e in traj.position_extrema:
            if e.min < L.l_lo - 1e-9 or e.max > L.l_hi + 1e-9:
                return False
        return True

    def _brake_end(self, state: LegState):
        """Where a full brake from ``state`` ends (6,), or None if it leaves the stroke."""
        inp = self.state_inp(state)
        self.brake_inp(inp)
        try:
            res = self._calc.calculate(inp, self._traj)
        except (RuntimeError, ruckig.RuckigError):
            return None
        if res not in (ruckig.Result.Working, ruckig.Result.Finished) or \
                not self._stroke_ok(self._traj):
            return None
        p, _, _ = self._traj.at_time(self._traj.duration)
        return np.asarray(p)

    def _joints_ok(self, length: np.ndarray) -> bool:
        """Joint and singularity limits of leg lengths (6,): they depend on the relative
        pose only, so the base is put at rest."""
        L = self.lim
        try:
            rel = self.kin.forward(length, None, guess=self._rel_guess())
        except Exception:
            self._rel_last = None
            return False
        # the next brake ends near this one: its pose is the next FK's guess (fewer
        # Newton steps than from home; the home pose again after a failure)
        self._rel_last = rel
        st = self.kin.inverse(rel)
        if np.max(np.abs(st.psi)) > L.joint or np.max(np.abs(st.gamma)) > L.joint:
            return False
        if L.tilt is not None and np.max(st.tilt) > L.tilt:
            return False
        return bool(st.conditioning >= L.min_conditioning)

    def _rel_guess(self):
        if getattr(self, "_rel_last", None) is not None:
            return self._rel_last
        if getattr(self, "_home", None) is None:
            self._home = self.platform.home_pose()      # ~0.1 ms a call: computed once
        return self._home

    def speed_recoverable(self, s: LegState) -> bool:
        """The speed stays within the limit while the acceleration is brought to 0 at
        the jerk limit: |v + a|a| / 2 j_max| <= v_max.  A brake (ruckig's velocity
        interface) from a state that fails this overshoots the speed limit, and ruckig
        does not refuse it (a 101 mm/s leg speed was applied once, the limit 100 mm/s)."""
        L = self.lim
        v, a = s.velocity, s.acceleration
        return bool(np.max(np.abs(v + a * np.abs(a) / (2 * L.j_max))) <= L.v_max)

    def safe(self, target: LegState, ik) -> str:
        """'' when tracking ``target`` keeps every limit, else the reason."""
        L = self.lim
        l, v, a = target.length, target.velocity, target.acceleration
        if not (np.all(np.isfinite(l)) and np.all(np.isfinite(v)) and np.all(np.isfinite(a))):
            return "target not finite"
        if l.min() < L.l_lo or l.max() > L.l_hi:
            return "target stroke"
        if np.max(np.abs(v)) > L.v_max or np.max(np.abs(a)) > L.a_max:
            return "target speed/accel"
        if not self.speed_recoverable(target):
            return "target speed/accel"
        if np.max(np.abs(ik.psi)) > L.joint or np.max(np.abs(ik.gamma)) > L.joint or \
                (L.tilt is not None and np.max(ik.tilt) > L.tilt):
            return "target joint"
        inp = self.state_inp(self.state)
        self._position_inp(inp, target, self.dt)
        try:
            res = self._calc.calculate(inp, self._traj)
        except (RuntimeError, ruckig.RuckigError):
            return "move not computable"
        if res not in (ruckig.Result.Working, ruckig.Result.Finished):
            return "move not computable"
        if not self._stroke_ok(self._traj):
            return "move stroke"
        T = self._traj.duration
        if T > self.dt + 1e-9:
            p, vv, aa = self._traj.at_time(self.dt)
            nxt = LegState(np.asarray(p), np.asarray(vv), np.asarray(aa))
        else:
            nxt = target
        if not self.speed_recoverable(nxt):
            return "brake speed"
        end = self._brake_end(nxt)
        if end is None:
            return "brake stroke"
        if not self._joints_ok(end):
            return "brake joint"
        return ""

    #: re-anchor the MPC on the applied legs when they are this far (m) from the last
    #: target.  Small lags are left alone on purpose: the plan's own state is consistent
    #: with its window, while a state estimated by the forward kinematics on the *new*
    #: prediction every time the legs lag a little (ruckig cannot meet every target's
    #: acceleration within one period when the forecast moves) restarts the plan from
    #: a state its last solution does not contain.  Measured on the beyond-envelope sea
    #: state (20 s, AR): re-anchoring at 0.5 mm / 5 mm/s / 0.1 m/s^2 (38 % of the ticks)
    #: gave a z residual of 40 mm, at 20 mm (a few ticks) 25 mm.  Limits do not depend
    #: on it: the guard checks every move from the applied state.
    REANCHOR_LAG_M = 0.02

    def _tracking_ok(self) -> bool:
        """The legs are within :attr:`REANCHOR_LAG_M` of the last target."""
        if self._target is None:
            return False
        return bool(np.max(np.abs(self.state.length - self._target.length))
                    < self.REANCHOR_LAG_M)

    # ----------------------------------------------------------------- the loop
    def observe(self, t: float, pose) -> None:
        """One MRU measurement: MRU time t (s) of the sample, base pose (6,) m, rad."""
        self.predictor.observe(t, pose)

    def control_tick(self, t: float) -> TickRecord:
        """Plan at controller time t (s) and set the target for t + 1/rate_hz."""
        t0 = time.perf_counter()
        if self.predictor.count == 0:
            self.mode = "park"
            self.counts["park"] += 1
            rec = TickRecord(t, 0.0, 0.0, time.perf_counter() - t0, "park", False,
                             "no measurement yet")
            self.records.append(rec)
            return rec
        times = t + np.arange(self.mpc.K) * self.dt
        base = self.predictor.predict(times)
        t1 = time.perf_counter()
        ref = self.reference(times)
        reason = ""
        ok = False
        t2 = t1
        try:
            if self._dev_next is not None and self._tracking_ok():
                # the previous plan's state one period on: consistent with that plan, so
                # the QP stays feasible; the new measurements enter through the base
                # prediction (the legs' target is the IK of this state on it)
                dev0 = self._dev_next
            else:
                # re-anchor on what is really applied (start, after a brake, or when the
                # legs lag their target): FK of the legs on the predicted base
                q, r, a = self.adapter.upper_state(self.state, base, 0)
                dev0 = np.concatenate([q - ref.pose[0], r - ref.rate[0], a - ref.acc[0]])
                self._d_prev = None
                self.counts["reanchor"] += 1
            t2 = time.perf_counter()
            d, st = self.mpc.step(ref, base, self.mpc.initial_points(dev0), self._d_prev)
            ok = bool(st.success)
            if not ok and self._d_prev is not None:
                # the new prediction made the old plan's state infeasible: once more,
                # from the real state and without the warm start
                q, r, a = self.adapter.upper_state(self.state, base, 0)
                dev0 = np.concatenate([q - ref.pose[0], r - ref.rate[0], a - ref.acc[0]])
                d, st = self.mpc.step(ref, base, self.mpc.initial_points(dev0), None)
                ok = bool(st.success)
            t3 = time.perf_counter()
            if ok:
                self._d_prev = d
                self._dev_next = self.mpc.state_at(d, 1)
                target, ik = self.adapter.leg_target(ref, self._dev_next, base, 1)
                reason = self.safe(target, ik)
            else:
                self.counts["qp_fail"] += 1
                reason = "qp failed"
        except Exception as exc:   # FK or IK failed far outside: never a limit, brake
            stop_if_signalled()    # (unless a signal's exception came out as this one)
            t3 = time.perf_counter()
            reason = f"error: {type(exc).__name__}"
        if reason:
            self._d_prev = None
            self._dev_next = None
            self._target = None
        else:
            self._target = target
        if reason == "":
            self._position_inp(self._inp, target, self.dt)
            self.mode = "track"
        else:
            self.brake_inp(self._inp)
            self.mode = "brake"
        self.counts[self.mode] += 1
        rec = TickRecord(t, t1 - t0, t3 - t2, time.perf_counter() - t0, self.mode, ok, reason)
        self.records.append(rec)
        return rec

    def fallback_reasons(self) -> dict[str, int]:
        """Ticks that did not track, by reason ("qp failed", a refused target, or
        "error: ..." for an exception inside the tick, which brakes too)."""
        reasons: dict[str, int] = {}
        for r in self.records:
            if r.reason:
                reasons[r.reason] = reasons.get(r.reason, 0) + 1
        return reasons

    def new_clock(self, predictor: Predictor) -> None:
        """The MRU's clock has stepped: measure afresh with ``predictor`` (the history's
        times are on the old clock); the legs keep their state, and the next tick
        re-anchors on it."""
        self.predictor = predictor
        self._d_prev = None
        self._dev_next = None

    def park(self) -> None:
        """Move every leg to mid-stroke, at rest (a safe state, e.g. when the MRU is silent)."""
        mid = self.platform.min_length + self.platform.stroke / 2
        self._position_inp(self._inp, LegState(np.full(6, mid), np.zeros(6), np.zeros(6)),
                           None)
        self.mode = "park"
        self._d_prev = None
        self._dev_next = None
        self._target = None

    def setpoint_tick(self) -> LegState:
        """Advance ruckig by one setpoint period; returns the applied leg state."""
        res = self._otg.update(self._inp, self._out)
        if res not in (ruckig.Result.Working, ruckig.Result.Finished):
            # cannot happen with targets the guard accepted; brake as the last resort
            self.brake_inp(self._inp)
            self._otg.update(self._inp, self._out)
        self._out.pass_to_input(self._inp)
        self.state = LegState(np.asarray(self._out.new_position),
                              np.asarray(self._out.new_velocity),
                              np.asarray(self._out.new_acceleration))
        return self.state

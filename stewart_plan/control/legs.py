"""The legs: their state, the limits the controller keeps on them, and the move of each
leg to its target in one control period (:class:`LegMover`): the quintic on the
target's path while tracking, ruckig's time-optimal jerk-limited move while catching up.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import ruckig

from ..planner import PlannerOptions

__all__ = ["LegState", "ControllerLimits", "GUARD_MARGIN_SCALE", "LegMover", "TRACK_S"]

#: the tracking move ends this far ahead (s), on the estimate's path; one period of it is
#: applied (:meth:`LegMover.quintic`)
TRACK_S = 0.1
_WORKING, _FINISHED = ruckig.Result.Working, ruckig.Result.Finished
#: the quintic's top three coefficients' factors of d, e T and f T^2 (:meth:`LegMover.quintic`)
_QD = np.array([[10.0], [-15.0], [6.0]])
_QE = np.array([[-4.0], [7.0], [-3.0]])
_QF = np.array([[0.5], [-1.0], [0.5]])
#: a move whose accelerations leave the on-path ones by more than this share of the
#: acceleration limit has its forces checked (:meth:`LegMover.moves`)
HEADROOM_CHECK = 1e-3


@dataclass
class LegState:
    """Leg lengths (6,) m, speeds m/s, accelerations m/s^2."""

    length: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray

    def copy(self) -> "LegState":
        return LegState(self.length.copy(), self.velocity.copy(), self.acceleration.copy())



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


class LegMover:
    """The move of each leg from its applied state to a target, one control period
    ``dt`` s at a time, sampled at the setpoints (``sub`` per period, ``setpoint_dt``
    apart), within the limits ``lim``: :meth:`moves`."""

    def __init__(self, lim: ControllerLimits, dt: float, sub: int, setpoint_dt: float,
                 track_s: float = TRACK_S):
        self.lim = lim
        self.dt = dt
        self.setpoint_dt = setpoint_dt
        self.track_s = max(track_s, dt)
        self.sp_times = np.arange(1, sub + 1) * setpoint_dt
        self._sp_list = self.sp_times.tolist()
        #: the quintic's limit check (:meth:`quintic`): its buffer and limits per row
        self._check = np.empty((5 * sub, 6))
        self._limits = np.repeat([-lim.l_lo, lim.l_hi, lim.v_max, lim.a_max, lim.j_max],
                                 sub)[:, None]
        tp = self.sp_times[:, None]
        n = np.arange(6)[None, :]
        #: a quintic's value, rate, acceleration at the setpoints: (sub, 6 powers) each
        self._powers = (tp ** n, n * tp ** np.maximum(n - 1, 0),
                        n * (n - 1) * tp ** np.maximum(n - 2, 0))
        self._calc = ruckig.Ruckig(1)            # one leg at a time (see moves)
        self._rel_inp = ruckig.InputParameter(1)   # the catch-up in the target's frame
        self._rel_traj = ruckig.Trajectory(1)
        self._rel_inp.max_jerk = [lim.j_max]
        self._rel_inp.minimum_duration = dt
        self._rel_inp.target_position = [0.0]
        self._rel_inp.target_velocity = [0.0]
        self._rel_inp.target_acceleration = [0.0]
        #: a callable () -> float | None: the legs' acceleration off the target's
        #: (m/s^2) that keeps the force limits, None where the limits alone bind (the
        #: controller's :meth:`~.controller.CausalController.catch_up_headroom`); None:
        #: no force limits to keep
        self.headroom = None
        self._inp = [ruckig.InputParameter(1) for _ in range(6)]
        self._traj = [ruckig.Trajectory(1) for _ in range(6)]
        for inp in self._inp:
            inp.max_velocity = [lim.v_max]
            inp.max_acceleration = [lim.a_max]
            inp.max_jerk = [lim.j_max]
            inp.minimum_duration = dt

    #: ruckig calculations per catch-up leg and tick (:meth:`moves`), and how far
    #: past one period (s) it carries the target on at most
    CATCH_UP_ITERATIONS = 6
    CATCH_UP_MAX_LEAD_S = 0.25

    def quintic(self, state: LegState, target: LegState, T: float):
        """Per leg, the quintic from the applied state to ``target`` in ``T`` s (>= one
        period), sampled over the first period: the exact interpolant of two states of
        a smooth motion.  (Ruckig's minimum-duration profile between such states
        sometimes took ten periods instead of one; and an estimate whose rate is off by
        0.3 mm/s from one period to the next needs the jerk limit to be met within one
        20 ms period, within TRACK_S = 0.1 s it needs 1/25 of it.)
        Returns its setpoints (p, v, a), each (sub, 6), and (6,) bool: the legs whose
        quintic keeps the stroke, speed, acceleration and jerk limits at every setpoint
        (jerk: the setpoints' acceleration differences over a setpoint period)."""
        s0 = state
        a0 = s0.acceleration
        # the three top coefficients per leg, each by the operations of
        #   (10 d - 4 e T + f T^2 / 2) / T^3, (-15 d + 7 e T - f T^2) / T^4,
        #   (6 d - 3 e T + f T^2 / 2) / T^5
        # (x - y as x + (-1) y and y / 2 as y * 0.5 round alike: the same numbers), on
        # Python floats: the operations of (6,) arrays in the same order, a fraction of
        # their cost
        T3, T4, T5 = T ** 3, T ** 4, T ** 5
        c3, c4, c5 = [0.0] * 6, [0.0] * 6, [0.0] * 6
        p0s, v0s, a0s = s0.length.tolist(), s0.velocity.tolist(), a0.tolist()
        for c, (p0, v0, a0c, p1, v1, a1) in enumerate(zip(
                p0s, v0s, a0s, target.length.tolist(), target.velocity.tolist(),
                target.acceleration.tolist())):
            d = p1 - (p0 + v0 * T + a0c * T * T / 2)
            e = v1 - (v0 + a0c * T)
            fTT = (a1 - a0c) * T * T
            c3[c] = (10.0 * d + -4.0 * e * T + 0.5 * fTT) / T3
            c4[c] = (-15.0 * d + 7.0 * e * T + -1.0 * fTT) / T4
            c5[c] = (6.0 * d + -3.0 * e * T + 0.5 * fTT) / T5
        C = np.array([p0s, v0s, [x / 2 for x in a0s], c3, c4, c5])   # (6 powers, 6 legs)
        P, V, A = self._powers[0] @ C, self._powers[1] @ C, self._powers[2] @ C
        # every limit at once: W's rows -P, P, |V|, |A|, |jerk| less (-lo, hi, v, a, j)
        # are <= 0 exactly where the limit holds (a NaN fails, as a comparison does)
        W, n = self._check, A.shape[0]
        np.negative(P, out=W[:n])
        W[n:2 * n] = P
        np.abs(V, out=W[2 * n:3 * n])
        np.abs(A, out=W[3 * n:4 * n])
        jerk = W[4 * n:]
        jerk[0] = A[0] - a0
        np.subtract(A[1:], A[:-1], out=jerk[1:])
        jerk /= self.setpoint_dt
        np.abs(jerk, out=jerk)
        W -= self._limits
        return P, V, A, W.max(0) <= 0.0

    #: ruckig calculations of :meth:`intercept` per leg and tick, at most
    INTERCEPT_ITERATIONS = 4

    def intercept(self, j: int, state: LegState, target: LegState, P, V, A,
                  cap: float | None = None) -> bool:
        """Leg j's catch-up in the frame of its target (one period ahead, carried on at
        its speed and acceleration): ruckig's time-optimal move of the leg's offset from
        the target to zero offset, rate and acceleration, with the leg's limits moved
        into that frame (speed against the frame's speed over the whole move, hence a
        few calculations: each one's duration bounds the frame's speed range of the
        next).  Fills column j of the period's setpoints P, V, A (sub, 6) and returns
        True, or False (the frame moves too fast for the limits, a setpoint breaks one,
        ruckig fails: the caller's absolute catch-up then).

        Time-optimal in the target's frame, the offset closes without overshoot; an
        absolute move to where the target will be arrives on time, but on its way it
        can cross the target's path with a speed of its own (on a deck heaving at 40
        mm/s a leg 8 mm behind crossed it at 50 mm/s relative and overshot by 2 mm)."""
        L = self.lim
        # Python floats throughout: the same operations in the same order as on
        # numpy's scalars and (sub,) arrays, so the same numbers, at a fraction of the
        # cost (a tick of six catching-up legs ran 1.5-2 ms at 500 Hz)
        p1, v1, a1 = float(target.length[j]), float(target.velocity[j]), \
            float(target.acceleration[j])
        dt = self.dt
        # the frame at time u after the move's start (the target is at u = dt)
        f0 = p1 - v1 * dt + a1 * dt * dt / 2
        fv0 = v1 - a1 * dt
        a_max, v_max = L.a_max, L.v_max
        if abs(a1) >= a_max:
            return False
        fv1 = fv0 + a1 * dt
        if v_max - max(fv0, fv1) <= 0.0 or -v_max - min(fv0, fv1) >= 0.0:
            return False          # (the first iteration's test, before any input is set)
        inp, tr = self._rel_inp, self._rel_traj
        s_a = float(state.acceleration[j])
        inp.current_position = [float(state.length[j]) - f0]
        inp.current_velocity = [float(state.velocity[j]) - fv0]
        inp.current_acceleration = [s_a - a1]
        inp.max_acceleration = [a_max - a1 if cap is None else min(a_max - a1, cap)]
        inp.min_acceleration = [-a_max - a1 if cap is None else max(-a_max - a1, -cap)]
        calc = self._calc
        D = dt
        for _ in range(self.INTERCEPT_ITERATIONS):
            fv1 = fv0 + a1 * D               # the frame's speed range over [0, D]
            hi, lo = v_max - max(fv0, fv1), -v_max - min(fv0, fv1)
            if hi <= 0.0 or lo >= 0.0:
                return False
            inp.max_velocity = [hi]
            inp.min_velocity = [lo]
            try:
                res = calc.calculate(inp, tr)
            except (RuntimeError, ValueError, ruckig.RuckigError):
                # (ValueError: a result code the binding has no name for, e.g. -101,
                # a duration past ruckig's range in a frame at the speed limit)
                return False
            if res != _WORKING and res != _FINISHED:
                return False
            dur = tr.duration
            if dur <= D + 1e-12:
                break
            D = dur
        else:
            return False
        # the offset's extrema, plus the frame's, bound the leg's stroke over the move
        e = tr.position_extrema[0]
        u2 = min(max(-fv0 / a1, 0.0), D) if a1 else 0.0
        fr0 = f0 + fv0 * 0.0 + a1 * 0.0 * 0.0 / 2
        fr1 = f0 + fv0 * D + a1 * D * D / 2
        fr2 = f0 + fv0 * u2 + a1 * u2 * u2 / 2
        x_lo, x_hi = tr.at_time(e.t_min)[0][0], tr.at_time(e.t_max)[0][0]
        lo_e, hi_e = min(x_lo, x_hi), max(x_lo, x_hi)
        if min(fr0, fr1, fr2) + lo_e < L.l_lo - 1e-9 or \
                max(fr0, fr1, fr2) + hi_e > L.l_hi + 1e-9:
            return False
        n = len(self._sp_list)
        p, v, a = [0.0] * n, [0.0] * n, [0.0] * n
        a_prev, spdt, j_lim = s_a, self.setpoint_dt, L.j_max * (1 + 1e-9)
        for k, tk in enumerate(self._sp_list):
            (pk,), (vk,), (ak,) = tr.at_time(tk)
            pk = pk + (f0 + fv0 * tk + a1 * tk * tk / 2)
            vk = vk + (fv0 + a1 * tk)
            ak = ak + a1
            if abs(vk) > v_max or abs(ak) > a_max or abs(ak - a_prev) / spdt > j_lim:
                return False
            p[k], v[k], a[k] = pk, vk, ak
            a_prev = ak
        P[:, j], V[:, j], A[:, j] = p, v, a
        return True

    def moves(self, state: LegState, target: LegState, aim: LegState | None = None):
        """The move to ``target``: per leg, the quintic of one period (:meth:`quintic`)
        where it keeps the limits (the leg is on its target's path), else ruckig's
        time-optimal jerk-limited trajectory of at least one period from the applied
        state (the catch-up), each leg on its own.  Returns
        the setpoints of the period (p, v, a), each (sub, 6), or the reason it is
        refused ("move not computable", "move stroke").

        One ruckig per leg: ruckig's own synchronisation of six legs to one duration
        took profiles that swung off a target one period ahead by up to 0.4 mm, and
        without it the minimum duration is not kept (a leg arrives early, then runs on
        past its target)."""
        if aim is None:
            quintic = self.quintic(state, target, self.dt)
        else:
            quintic = self.quintic(state, aim, self.track_s)
        # The legs' accelerations off the on-path motion load them (the payload's
        # inertia, through the mass matrix): with force limits, off the target's they
        # keep within the headroom the limits leave at the target (:attr:`headroom`,
        # where it is below the acceleration limit), in the catch-up and in the
        # quintic that closes on the path after it (a quintic beyond it catches up)
        cap = off = None
        if self.headroom is not None:
            off = np.abs(self._off_path(quintic[2], state, target)).max(0)
            if (~quintic[3]).any() or off.max() > HEADROOM_CHECK * self.lim.a_max:
                cap = self.headroom()
        return self._moves(state, target, quintic, cap, off)

    def _off_path(self, A: np.ndarray, state: LegState, target: LegState) -> np.ndarray:
        """(sub, 6) the accelerations ``A`` of a period's setpoints off the on-path ones
        (from the applied state's to the target's, linearly over the period)."""
        w = self.sp_times[:, None] / self.dt
        return A - ((1 - w) * state.acceleration + w * target.acceleration)

    def _moves(self, state: LegState, target: LegState, quintic, cap: float | None,
               off: np.ndarray | None = None):
        """:meth:`moves` from the period's quintic ``quintic`` (:meth:`quintic`'s P, V,
        A, ok), with the legs' accelerations off the target's bounded by ``cap`` m/s^2
        (None: the limits alone); ``off`` (6,) the quintic's largest accelerations off
        the on-path ones per leg, where the caller has them (:meth:`_off_path`)."""
        L = self.lim
        s0 = state
        P, V, A, ok = quintic
        if cap is not None:            # a quintic beyond the cap catches up instead
            if off is None:
                off = np.abs(self._off_path(A, state, target)).max(0)
            ok = ok & (off <= cap)
        catch_up = np.flatnonzero(~ok).tolist()
        if not catch_up:
            return P, V, A
        calc, vmax, a_max = self._calc, L.v_max, L.a_max
        step_dt, lead_max, tol = self.dt, self.CATCH_UP_MAX_LEAD_S, 1e-3 * self.dt
        for j in catch_up:
            if self.intercept(j, s0, target, P, V, A, cap):
                continue
            inp = self._inp[j]
            inp.max_acceleration = [a_max if cap is None else
                                    min(a_max, abs(target.acceleration[j]) + cap)]
            inp.current_position = [s0.length[j]]
            inp.current_velocity = [s0.velocity[j]]
            inp.current_acceleration = [s0.acceleration[j]]
            tr = self._traj[j]
            p1, v1, a1 = (float(target.length[j]), float(target.velocity[j]),
                          float(target.acceleration[j]))
            # the catch-up aims where the target will be when the move ends (the target
            # one period ahead, carried on at its speed and acceleration for the move's
            # duration past that period, a few times): aimed at the target itself, a
            # move of duration T lands T - one period behind it and overshoots
            inp.target_acceleration = [a1]
            reached = None           # the last lead ruckig could reach (tr holds its move)
            fresh = False            # tr's move is the last calculation's, for reached
            lead = 0.0
            for _ in range(self.CATCH_UP_ITERATIONS):
                # (the aim's calculation inline: a call per iteration cost as much)
                inp.target_position = [p1 + v1 * lead + a1 * lead * lead / 2]
                # (np.clip's value, without its cost on a scalar)
                inp.target_velocity = [min(max(v1 + a1 * lead, -vmax), vmax)]
                try:
                    res = calc.calculate(inp, tr)
                    fresh = res == _WORKING or res == _FINISHED
                except (RuntimeError, ValueError, ruckig.RuckigError):
                    fresh = False
                if not fresh:
                    break
                reached = lead
                nxt = min(tr.duration - step_dt, lead_max)
                if abs(nxt - lead) < tol:
                    break
                lead = (lead + nxt) / 2     # damped: the duration is not monotonic in it
            if reached is None:
                return "move not computable"
            if not fresh:
                # the last lead failed after a reachable one: that one again
                inp.target_position = [p1 + v1 * reached + a1 * reached * reached / 2]
                inp.target_velocity = [min(max(v1 + a1 * reached, -vmax), vmax)]
                try:
                    res = calc.calculate(inp, tr)
                except (RuntimeError, ValueError, ruckig.RuckigError):
                    return "move not computable"
                if res != _WORKING and res != _FINISHED:
                    return "move not computable"
            e = tr.position_extrema[0]
            lo, hi = tr.at_time(e.t_min)[0][0], tr.at_time(e.t_max)[0][0]
            if min(lo, hi) < L.l_lo - 1e-9 or max(lo, hi) > L.l_hi + 1e-9:
                return "move stroke"
            for k, tk in enumerate(self._sp_list):
                (P[k, j],), (V[k, j],), (A[k, j],) = tr.at_time(tk)
        return P, V, A

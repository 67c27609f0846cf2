"""The causal controller's limit guard: whether tracking a leg target keeps every limit,
and a full brake from where it leads stays in the stroke and the joint limits
(:meth:`LimitGuard.safe`), on ruckig's inputs for the six legs.

A mixin of :class:`~.controller.CausalController`, which provides ``lim``
(:class:`~.legs.ControllerLimits`), ``kin``, ``platform``, ``mover``, ``state`` and the
ruckig calculator and trajectory ``_calc``, ``_traj``.
"""
from __future__ import annotations

import math

import numpy as np
import ruckig

from .legs import LegState

__all__ = ["LimitGuard"]


class LimitGuard:
    """The guard's checks and ruckig's inputs (see the module's docstring)."""

    # ----------------------------------------------------------------- ruckig helpers
    def _set_limits(self, inp) -> None:
        L = self.lim
        inp.max_velocity = [L.v_max] * 6
        inp.max_acceleration = [L.a_max] * 6
        inp.max_jerk = [L.j_max] * 6
        inp.synchronization = ruckig.Synchronization.No     # a brake: each leg at once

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
        """Every leg of ``traj`` within the stroke: the positions at the times of its
        extrema (ruckig's extremum *values* of a velocity-interface brake can be wrong:
        a minimum of 0 for a leg braking from 0.50 m to 0.50 m; its times are right)."""
        L = self.lim
        for j, e in enumerate(traj.position_extrema):
            lo = traj.at_time(e.t_min)[0][j]
            hi = traj.at_time(e.t_max)[0][j]
            if min(lo, hi) < L.l_lo - 1e-9 or max(lo, hi) > L.l_hi + 1e-9:
                return False
        return True

    def _brake_end(self, state: LegState):
        """Where a full brake from ``state`` ends (6,), or None if it leaves the stroke."""
        inp = getattr(self, "_brake_in", None)
        if inp is None:           # the brake's input, built once: its state set per call
            inp = self._brake_in = self.state_inp(state)
            self.brake_inp(inp)
        else:
            inp.current_position = state.length.tolist()
            inp.current_velocity = state.velocity.tolist()
            inp.current_acceleration = state.acceleration.tolist()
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
        try:                    # (the loop's lean FK: a third of kin.forward + inverse)
            fk = self.kin.tick_forward(length, self._rel_guess())
        except Exception:
            fk = None
        if fk is None:
            self._rel_last = None
            return False
        rel, psi, gamma, tilt, conditioning = fk
        # the next brake ends near this one: its pose is the next FK's guess (fewer
        # Newton steps than from home; the home pose again after a failure)
        self._rel_last = rel
        if np.abs(psi).max() > L.joint or np.abs(gamma).max() > L.joint:
            return False
        if L.tilt is not None and tilt.max() > L.tilt:
            return False
        return bool(conditioning >= L.min_conditioning)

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
        does not refuse it (it would apply 101 mm/s against a 100 mm/s limit)."""
        return self._speed_recoverable(s.velocity.tolist(), s.acceleration.tolist())

    def _speed_recoverable(self, vs: list, acs: list) -> bool:
        """:meth:`speed_recoverable` of speeds and accelerations as Python floats (the
        operations of (6,) arrays in the same order, at a fraction of their cost)."""
        L = self.lim
        # a rounding's tolerance: ruckig's time-optimal move runs onto the speed limit
        # along v + a|a| / 2j = v_max itself (1e-17 m/s over it braked a catch-up)
        j2, v_ok = 2 * L.j_max, L.v_max * (1 + 1e-12)
        return all(abs(x + y * abs(y) / j2) <= v_ok for x, y in zip(vs, acs))

    def saturated(self, target: LegState) -> LegState:
        """``target`` (lengths m, speeds m/s, accelerations m/s^2, (6,) each) with each
        leg's speed clipped to the speed limit and its acceleration to the acceleration
        limit and to |v| + a^2 / 2 j_max <= v_max (1 - 1e-6): the speed stays within the limit
        after the target (:meth:`speed_recoverable`) and was within it before (ruckig
        refuses a target at the limit still decelerating: it can only be reached from
        above the limit); the same lengths.  The target of a leg that cannot follow its
        path: the move to it runs at the limits towards the path (:meth:`.LegMover.
        moves`)."""
        L = self.lim
        v = np.clip(target.velocity, -L.v_max, L.v_max)
        # a millionth of the limit inside that curve: exactly on it ruckig's first
        # step can fail (a target at 98.5 mm/s decelerating at its bound)
        room = np.sqrt(2 * L.j_max * np.maximum(L.v_max * (1 - 1e-6) - np.abs(v), 0.0))
        a = np.clip(target.acceleration, -np.minimum(room, L.a_max), np.minimum(room, L.a_max))
        return LegState(target.length.copy(), v, a)

    def safe(self, target: LegState, ik, aim: LegState | None = None) -> str:
        """'' when tracking ``target`` (one period ahead; ``aim`` the tracking move's
        end, :meth:`LegMover.moves`) keeps every limit, else the reason.

        The leg forces are not among the reasons: the fallback, a brake to rest, leaves
        the legs riding the moving deck, whose accelerations (and the brake's own) load
        them more than the target the MPC planned within its force rows; the catch-up
        keeps the force limits where the target leaves room
        (:meth:`~.controller.CausalController.catch_up_headroom`), and the check of the
        applied motion reports any force beyond them."""
        return self.target_reason(target, ik) or self.move_reason(target, aim)

    def target_reason(self, target: LegState, ik) -> str:
        """The checks of :meth:`safe` on the target alone (its lengths, speeds,
        accelerations and joints; not on the legs' state): '' when it passes them, else
        the reason.  They depend on the target only, so a tick's can be made before it."""
        L = self.lim
        # the target's checks on Python floats (finite first, so that min and max are
        # numpy's): a third of their cost on (6,) arrays, and a tick may check three
        ls, vs, acs = target.length.tolist(), target.velocity.tolist(), \
            target.acceleration.tolist()
        if not all(map(math.isfinite, ls + vs + acs)):
            return "target not finite"
        if min(ls) < L.l_lo or max(ls) > L.l_hi:
            return "target stroke"
        if max(map(abs, vs)) > L.v_max or max(map(abs, acs)) > L.a_max:
            return "target speed/accel"
        if not self._speed_recoverable(vs, acs):
            return "target speed/accel"
        if np.abs(ik.psi).max() > L.joint or np.abs(ik.gamma).max() > L.joint or \
                (L.tilt is not None and ik.tilt.max() > L.tilt):
            return "target joint"
        return ""

    def move_reason(self, target: LegState, aim: LegState | None = None) -> str:
        """The checks of :meth:`safe` on the move from the legs' state to ``target``
        (its stroke, the next tick's speed, a brake from there): '' when it keeps every
        limit (its setpoints then in ``_cand_samples``), else the reason."""
        samples = self.mover.moves(self.state, target, aim)
        if isinstance(samples, str):
            return samples
        self._cand_samples = samples
        nxt = LegState(samples[0][-1], samples[1][-1], samples[2][-1])
        if not self.speed_recoverable(nxt):
            return "brake speed"
        end = self._brake_end(nxt)
        if end is None:
            return "brake stroke"
        if not self._joints_ok(end):
            return "brake joint"
        return ""

"""A fast tick's leg targets, made from the active plan and the reference alone (not from
the legs' state), so that the slack before a tick can make them
(:meth:`TickTargets._prepare`): the plan's deviations and the reference one period and
one tracking move ahead, the inverse kinematics on the estimate and on the planned base,
the saturated target, and each target's own checks.

A mixin of :class:`~.controller.CausalController`, which provides ``dt``, ``track_s``,
``reference``, ``kin``, ``_kin_lock``, ``worker``, ``plan``, ``_held``, ``_tick``,
``every`` and the guard's :meth:`~.guard.LimitGuard.saturated` and
:meth:`~.guard.LimitGuard.target_reason`.
"""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from .._signals import stop_if_signalled
from .legs import LegState
from .mpc_worker import Plan

__all__ = ["TickTargets"]


class TickTargets:
    """A tick's targets from the plan and the reference (see the module's docstring)."""

    #: the next tick's plan, time and targets (:meth:`_prepare`), or None
    _prepared = None

    def _aims(self, plan: Plan, t: float):
        """What tick t's targets take from ``plan`` and the reference: the plan's times
        (tau one period ahead, and the tracking move's end), its deviations there, the
        reference's pose, rate and acceleration there, and the inverse kinematics of
        reference + deviation on the estimate (:meth:`.Kinematics.tick_inverse`'s six
        arrays)."""
        tau = t + self.dt - plan.start
        taus = np.array([tau, tau + self.track_s - self.dt])
        dev = plan.deviations(taus)
        at = getattr(self.reference, "at", None)
        when = t + np.array([self.dt, self.track_s])
        rp, rr, ra = at(when) if at is not None else \
            (lambda r: (r.pose, r.rate, r.acc))(self.reference(when))
        qb, rb, ab = plan.bases(taus, False)
        first = self.kin.tick_inverse(rp + dev[:, 0:6], qb, rr + dev[:, 6:12], rb,
                                      ra + dev[:, 12:18], ab)
        return taus, dev, rp, rr, ra, first

    def _candidate(self, aims, plan: Plan, planned: bool):
        """A leg target of a tick from its :meth:`_aims`: reference + deviation on the
        estimate, or with ``planned`` on the base the MPC planned with (the inverse
        kinematics then): (target, its joints, the tracking move's aim, the reason of
        the target's own checks, :meth:`.LimitGuard.target_reason`)."""
        taus, dev, rp, rr, ra, first = aims
        if planned:
            qb, rb, ab = plan.bases(taus, True)
            L, psi, gamma, tilt, V, A = self.kin.tick_inverse(
                rp + dev[:, 0:6], qb, rr + dev[:, 6:12], rb, ra + dev[:, 12:18], ab)
        else:
            L, psi, gamma, tilt, V, A = first
        target = LegState(L[0], V[0], A[0])
        joints = SimpleNamespace(psi=psi[0], gamma=gamma[0], tilt=tilt[0])
        return target, joints, LegState(L[1], V[1], A[1]), self.target_reason(target, joints)

    def _saturated(self, target: LegState, joints):
        """The saturated target of ``target`` (:meth:`.LimitGuard.saturated`) and the
        reason of its own checks."""
        fb = self.saturated(target)
        return fb, self.target_reason(fb, joints)

    def _prepare(self, t: float) -> None:
        """Make tick t's targets and their own checks now (in the slack before it:
        :meth:`_aims`, :meth:`_candidate` on the estimate and on the planned base,
        :meth:`_saturated`), for the plan that will be in force then where it is known
        (the plan due at an MPC tick, taken early, or the one in force).  None depends
        on the legs' state.  The tick takes them when its plan and time are these (the
        same functions of the same numbers: the same bits) and makes what is missing
        itself (a step that raised here raises there, and brakes)."""
        self._prepared = None
        mpc_tick = self._tick % self.every == 0
        plan = self._held if mpc_tick and self._held is not None else \
            (None if mpc_tick and self.worker.pending else self.plan)
        if plan is None or plan.reason or t + self.dt - plan.start > plan.span + 1e-9:
            return
        cands: dict = {}
        try:
            with self._kin_lock:
                cands["aims"] = aims = self._aims(plan, t)
                cands["est"] = est = self._candidate(aims, plan, False)
                cands["saturated"] = self._saturated(est[0], est[1])
                if plan.planned_base is not None:
                    cands["planned"] = self._candidate(aims, plan, True)
        except Exception:
            stop_if_signalled()
        if cands:
            self._prepared = (plan, t, cands)

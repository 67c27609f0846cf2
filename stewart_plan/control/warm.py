"""The fast loop's tracking path run ahead of need, so that the first tracking tick does
not pay for running it the first time.

A cold start's first tracking tick takes its plan the moment it is done, has nothing
made in the slack before it, and catches every leg up: code the loop has not run yet
(or not since it parked), whose first run costs more than its later ones (CPython
specialises a function's code after a few calls; the core's caches lose what a parked
loop does not touch).  At 500 Hz that tick took 1.8-2.0 ms of CPU time in its 2 ms
period, against at most 1.0-1.3 ms for the ticks after it; warmed, 0.95-1.4 ms (five
runs each).  :func:`warm_up` runs that path on a plan made up here:
:class:`~.controller.CausalController` calls it :data:`WARM_UP_PASSES` times when it is
built and once in each parked period's slack.
"""
from __future__ import annotations

import numpy as np

from .._signals import stop_if_signalled
from .handover import job_bytes, job_from_bytes, plan_bytes, plan_from_bytes
from .mpc_worker import Plan

__all__ = ["WARM_UP_PASSES", "warm_up"]

#: passes of :func:`warm_up` when a controller is built (CPython specialises a
#: function's code after eight calls or so)
WARM_UP_PASSES = 10


def warm_up(ctrl, passes: int, bind: bool = False) -> None:
    """Run a tracking tick's work ``passes`` times on a made-up plan (2 mm up, rising at
    50 mm/s, on a base at rest: every leg catches up): the job's and the plan's hand-over
    codecs, :meth:`~.targets.TickTargets._aims`, the targets on the estimate and on the
    planned base with their saturated ones, and the guard's move and brake
    (:meth:`~.guard.LimitGuard.move_reason`) from the legs' state.  With ``bind`` (a
    controller being built), first the loop's compiled kinematics bound to their buffers.

    Nothing here changes a run: these are the loop's functions on numbers of their own,
    and what the guard keeps between ticks (the last brake's pose, the checked move's
    setpoints, the prepared targets) is put back as it was.  A step that fails (a
    platform that the made-up plan takes out of reach) ends the warm-up, no more."""
    n_fast = 3 * ctrl.every + 1 + int(np.ceil(ctrl.track_s / ctrl.dt))
    base = np.zeros((n_fast, 6))
    dev = np.zeros((4, 18))
    dev[:, 2], dev[:, 8] = 2e-3, 0.05
    plan = Plan(0.0, ctrl.dt_mpc, dev, ctrl.dt, base, base, base, True,
                planned_base=(base, base, base), counts={"qp_fail": 0, "reanchor": 0})
    samples = np.zeros((ctrl.COLD_START_SAMPLES, 7))
    if bind:
        # the guard's FK built (its first call builds it: 0.4 ms of a first tick), and
        # the tick's IK of two samples bound to its buffers, whatever fails below
        home = ctrl._home
        ctrl.kin.tick_forward(ctrl.state.length, home)
        two, zero = np.array([home, home]), np.zeros((2, 6))
        ctrl.kin.tick_inverse(two, zero, zero, zero, zero, zero)
    kept = (getattr(ctrl, "_rel_last", None), ctrl._cand_samples, ctrl._prepared)
    try:
        with ctrl._kin_lock:        # (the kinematics' functions are not reentrant)
            for _ in range(passes):
                job_from_bytes(job_bytes(0.0, samples, ctrl.state, False, None, True))
                plan_from_bytes(plan_bytes(plan)).knot_jerks()
                aims = ctrl._aims(plan, 0.0)
                for planned in (False, True):
                    target, joints, aim, _ = ctrl._candidate(aims, plan, planned)
                    ctrl._saturated(target, joints)
                    ctrl.move_reason(target, aim)
    except Exception:
        stop_if_signalled()
    finally:
        ctrl._rel_last, ctrl._cand_samples, ctrl._prepared = kept

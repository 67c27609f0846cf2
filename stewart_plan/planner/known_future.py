"""The last resort before riding the base: the receding-horizon MPC run through a
window with the known future (:func:`mpc_through_window`).

When neither the SQP nor IPOPT converges on a window and no iterate of theirs keeps
every limit, riding the base at home keeps the limits with no compensation at all.  The
causal controller's MPC (:class:`~.mpc.RecedingHorizonMPC`: one real-time Gauss-Newton
iteration per control tick on a short window, its rows linearised at the last solution)
keeps the limits on such problems while still compensating; run offline on the true
base motion, with no forecast error, it is an answer of the window's own spline:

* its knots are one control interval h of the window's spline apart (every m-th knot),
  and each of its ticks advances by h: the state at a tick is the window spline's, and
  the deviation over the next h is the MPC solution's first cubic from that state, whose
  constant jerk J fixes the window's next control point,
  ``d[j+3] = h^3 J + d[j] - 3 d[j+1] + 3 d[j+2]`` (the uniform cubic B-spline's jerk);
* near the window's end, where its horizon would run past the known base motion, it
  plans on shorter horizons (each half the last), and for the last ticks the last
  solution is followed to the end (its control intervals are whole ticks long, so that
  too is exact on the window's spline).

The MPC checks its rows on its own knots only (every m-th knot of the window), and
linearised; the caller verifies the answer on every knot, exactly
(:class:`~.sqp.BestIterate`), before using it.
"""
from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np

from ..kinematics import Kinematics
from .mpc import RecedingHorizonMPC
from .options import PlannerOptions
from .reference import Reference

__all__ = ["mpc_through_window"]


def _jerk(d: np.ndarray, i: int, h: float) -> np.ndarray:
    """(6,) the deviation's jerk on control interval i of a uniform cubic B-spline with
    control points d (ncp, 6) and interval h (s)."""
    return (-d[i] + 3 * d[i + 1] - 3 * d[i + 2] + d[i + 3]) / h ** 3


def _state(d: np.ndarray, j: int, h: float) -> np.ndarray:
    """(18,) deviation state (value, rate, acceleration) at the start of interval j."""
    a, b, c = d[j], d[j + 1], d[j + 2]
    return np.concatenate([(a + 4 * b + c) / 6, (c - a) / (2 * h), (a - 2 * b + c) / h ** 2])


def mpc_through_window(kin: Kinematics, ref: Reference, base, opts: PlannerOptions,
                       d_init: np.ndarray, m: int, ncp: int,
                       horizon_s: float | None = None) -> tuple[np.ndarray | None, dict]:
    """Control points (ncp, 6) of the window's deviation spline (m knots per control
    interval, the first three ``d_init`` (3, 6)) that the receding-horizon MPC gives,
    run through the window on its known base motion and reference (K knots of period
    dt); or None when its QPs (each tried warm, then cold) fail for a whole MPC horizon
    after the last one solved (or at the first tick).  And its statistics: ``ticks``,
    ``qp_failures``, ``time_s``.

    ``base``: ``pose``, ``rate``, ``acc`` (K, 6) on the window's knots.  The MPC's
    settings are ``opts.known_future`` (:class:`~.settings.KnownFutureSettings`);
    ``horizon_s`` overrides their horizon."""
    s = opts.known_future
    horizon_s = s.horizon_s if horizon_s is None else horizon_s
    t0 = time.perf_counter()
    t = np.asarray(ref.t, float)
    K = t.size
    dt = float(t[1] - t[0])
    h = m * dt
    n_win = (K - 1) // m                 # whole control intervals inside the window
    # MPCs of the whole horizon and of shorter ones, for the window's end
    mpcs = []
    k_mpc = min(int(round(horizon_s / h)), n_win) + 1
    while k_mpc >= 5 and len(mpcs) < s.shorter + 1:
        every = max(1, min(int(round(s.control_s / h)), (k_mpc - 1) // 2))
        mpcs.append((k_mpc, every, RecedingHorizonMPC(kin, (k_mpc - 1) * h, h, opts,
                                                      control_every=every,
                                                      sqp_iterations=s.sqp_iterations,
                                                      max_rows=s.max_rows)))
        k_mpc = (k_mpc - 1) // 2 + 1
    pose, rate, acc = (np.asarray(a, float) for a in (base.pose, base.rate, base.acc))
    d = np.zeros((ncp, 6))
    d[:3] = d_init
    d_mpc, j_last, every_last, mpc_last = None, 0, 1, None
    info = {"ticks": 0, "qp_failures": 0}
    for j in range(ncp - 3):
        solved = False
        fits = [e for e in mpcs if j + e[0] - 1 <= n_win]     # within the known motion
        if fits:
            k_mpc, every, mpc = fits[0]
            sl = slice(j * m, (j + k_mpc - 1) * m + 1, m)
            w_ref = Reference(t[sl] - t[j * m], ref.pose[sl], ref.rate[sl], ref.acc[sl])
            w_base = SimpleNamespace(pose=pose[sl], rate=rate[sl], acc=acc[sl])
            d_init_j = mpc.initial_points(_state(d, j, h))
            warm = d_mpc if mpc is mpc_last else None
            d_new, st = mpc.step(w_ref, w_base, d_init_j, warm)
            info["ticks"] += 1
            if not st.success and warm is not None:
                d_new, st = mpc.step(w_ref, w_base, d_init_j, None)
            solved = bool(st.success) and bool(np.all(np.isfinite(d_new)))
            info["qp_failures"] += not solved
        if solved:
            d_mpc, j_last, every_last, mpc_last = d_new, j, every, mpc
            jerk = _jerk(d_mpc, 0, every * h)
        elif d_mpc is not None and (j - j_last) // every_last <= d_mpc.shape[0] - 4:
            # the last of the window, or a QP without a solution (its linearised rows
            # leave no room from this state): on along the last solution, whose rows
            # held over its whole horizon
            jerk = _jerk(d_mpc, (j - j_last) // every_last, every_last * h)
        else:
            info["time_s"] = time.perf_counter() - t0
            return None, info
        d[j + 3] = h ** 3 * jerk + d[j] - 3 * d[j + 1] + 3 * d[j + 2]
    info["time_s"] = time.perf_counter() - t0
    return d, info

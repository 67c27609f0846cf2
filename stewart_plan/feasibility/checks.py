"""The limit checks shared by poses and setpoints: margins and violation intervals.

:func:`evaluate` turns a :class:`LegTrajectory` into a :class:`FeasibilityReport`;
the violation runs come from :func:`stewart_plan.intervals.run_bounds`.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..geometry import Platform
from ..intervals import run_bounds
from .report import (FORCE_KEYS, LIMITS, POSE_LIMITS, FeasibilityReport, LegTrajectory,
                     Margin, Margins, Violation)

#: the quantity each limit bounds (attribute of LegTrajectory)
_QUANTITY = {"stroke_min": "stroke", "stroke_max": "stroke", "psi": "psi", "gamma": "gamma",
             "tilt": "tilt", "speed": "velocity", "accel": "acceleration", "jerk": "jerk",
             "singularity": "conditioning", "push_force": "force", "pull_force": "force",
             "leg_power": "power", "total_power": "total_power"}
DEFAULT_TOLERANCE = 1e-6
#: the Platform field of each force and power limit
_FIELD = {"push_force": "max_push_force", "pull_force": "max_pull_force",
          "leg_power": "max_leg_power", "total_power": "max_total_power"}


def evaluate(traj: LegTrajectory, platform: Platform, *, source=None,
             tolerance: float = DEFAULT_TOLERANCE,
             ignored_columns: tuple[str, ...] = (), dynamics=None) -> FeasibilityReport:
    """Margins and violation intervals of an already computed :class:`LegTrajectory`
    (``dynamics``: what its forces were computed with, for the report)."""
    t = traj.t
    S = platform.stroke
    bounds = {"stroke_min": 0.0, "stroke_max": S, "psi": platform.psi_limit,
              "gamma": platform.gamma_limit, "tilt": platform.tilt_limit,
              "speed": platform.max_speed, "accel": platform.max_accel,
              "jerk": platform.max_jerk, "singularity": platform.min_conditioning,
              "push_force": platform.max_push_force, "pull_force": platform.max_pull_force,
              "leg_power": platform.max_leg_power, "total_power": platform.max_total_power}
    tp = traj.pose_times()
    margins: dict[str, Margin] = {}
    found: list[_Runs] = []
    for order, k in enumerate(LIMITS):
        q = getattr(traj, _QUANTITY[k])
        bound = bounds[k]
        if q is None or bound is None:
            reason = _reason(k, traj, platform)
            margins[k] = Margin(k, None, None, None, None if bound is None else float(bound),
                                "not checked", reason)
            continue
        q = np.asarray(q, float)
        per_leg = q.ndim == 2
        Q = q if per_leg else q[:, None]
        if k == "stroke_min":
            m = Q - 0.0
        elif k == "stroke_max":
            m = S - Q
        elif k in ("tilt", "push_force", "total_power"):
            m = bound - Q
        elif k == "pull_force":
            m = bound + Q
        elif k == "singularity":
            m = Q - bound
        else:
            m = bound - np.abs(Q)
        scale = S if k == "stroke_min" else bound
        # a value that is not a number (NaN, e.g. a conditioning at a degenerate pose) is
        # not within any limit: count it as the worst violation
        m = np.where(np.isfinite(m), m, -np.inf)
        bad = m < -tolerance * scale
        tk = tp if k in POSE_LIMITS else t
        kk, jj = np.unravel_index(int(np.argmin(m)), m.shape)
        status = "violated" if np.any(bad) else "ok"
        margins[k] = Margin(k, float(m[kk, jj]), int(jj) + 1 if per_leg else None,
                            float(tk[kk]), float(bound), status)
        if status == "ok":
            continue
        for j in range(Q.shape[1]):
            starts, ends = run_bounds(bad[:, j])
            if starts.size == 0:
                continue
            worst = _worst(starts, ends, Q[:, j], k)
            ts, te = _edges(tk, m[:, j], starts, ends)
            found.append(_Runs(ts, te, worst, order, j + 1 if per_leg else None, k))
    return FeasibilityReport(feasible=not found, violations=_in_report_order(found),
                             margins=Margins(tuple(margins.values())), platform=platform,
                             trajectory=traj,
                             source=None if source is None else str(source),
                             ignored_columns=tuple(ignored_columns), dynamics=dynamics)


class _Runs(NamedTuple):
    """The violation intervals of one limit on one leg: arrays of one length R."""

    t_start: np.ndarray       # (R,) s
    t_end: np.ndarray         # (R,) s
    worst: np.ndarray         # (R,) SI, the limit's unit
    order: int                # the limit's place in LIMITS
    leg: int | None           # 1..6, None for the singularity guard and total power
    limit: str


def _in_report_order(found: list[_Runs]) -> tuple[Violation, ...]:
    """The violations by start time as printed (rounded to 1 ns, so that legs breaking a
    limit together stay in leg order despite rounding), then limit order, then leg."""
    if not found:
        return ()
    ts = np.concatenate([r.t_start for r in found])
    te = np.concatenate([r.t_end for r in found])
    worst = np.concatenate([r.worst for r in found])
    which = np.concatenate([np.full(r.t_start.size, i) for i, r in enumerate(found)])
    order = np.array([r.order for r in found])[which]
    leg = np.array([0 if r.leg is None else r.leg for r in found])[which]
    idx = np.lexsort((leg, order, round_ns(ts)))
    return tuple(Violation(found[i].limit, found[i].leg, a, b, w)
                 for i, a, b, w in zip(which[idx].tolist(), ts[idx].tolist(),
                                       te[idx].tolist(), worst[idx].tolist()))


def _reason(k: str, traj: LegTrajectory, platform: Platform) -> str:
    if k == "tilt" and platform.tilt_limit is None:
        return f"no spherical-joint limit under the '{platform.joint_model}' joint model"
    if k in FORCE_KEYS and getattr(platform, _FIELD[k]) is None:
        return f"no limit set ([platform] {FORCE_KEYS[k]})"
    if traj.kind == "setpoints" and k in POSE_LIMITS and traj.psi is None:
        # one level of parentheses: the table prints it as "not checked (...)"
        return ("needs poses; leg setpoints give strokes only: give the base's motion as "
                "base_ columns, check --base or check_setpoints' lower=")
    if traj.needs(k) is not None:
        n = traj.t.size
        return (f"needs at least {traj.needs(k)} samples; the motion has {n} "
                f"sample{'s' if n != 1 else ''}")
    return "quantity not available"


def samples_needed(n: int, orders) -> dict[str, int]:
    """The rate limits that ``n`` samples cannot check, with the samples each needs.

    ``orders`` maps ``speed``, ``accel``, ``jerk`` to how many differences of the
    samples give that rate (0: given): a difference quotient of order d needs d + 1
    samples (fewer give zeros or copies of one value, not the rate)."""
    return {k: d + 1 for k, d in orders.items() if n < d + 1}


def round_ns(x: np.ndarray) -> np.ndarray:
    """``round(x, 9)`` of Python (correctly rounded, half to even) for every element:
    ``rint(x * 1e9) / 1e9`` where the product is far from a half (then both round to the
    same integer, and dividing it is the nearest double, as Python's is), Python's
    ``round`` for the others."""
    with np.errstate(over="ignore", invalid="ignore"):
        s = x * 1e9
        out = np.rint(s) / 1e9
        half = np.abs(s - np.floor(s) - 0.5) <= 8 * np.spacing(np.abs(s)) + 1e-9
        doubt = np.flatnonzero(half | ~(np.abs(x) < 1e6))
    if doubt.size:
        out[doubt] = [round(v, 9) for v in x[doubt].tolist()]
    return out


def _worst(starts: np.ndarray, ends: np.ndarray, q: np.ndarray, limit: str) -> np.ndarray:
    """The extreme of ``q`` over each run [start, end] (end inclusive) of a limit."""
    # reduce over exactly [start, end]: the boundaries interleave starts and ends + 1
    # (strictly increasing, because maximal runs are separated by good samples)
    idx = np.stack([starts, ends + 1], axis=1).ravel()
    if idx[-1] == q.size:
        idx = idx[:-1]
    hi = np.maximum.reduceat(q, idx)[::2]
    lo = np.minimum.reduceat(q, idx)[::2]
    if limit in ("stroke_max", "tilt", "push_force", "total_power"):
        return hi
    if limit in ("stroke_min", "singularity", "pull_force"):
        return lo
    return np.where(np.abs(hi) >= np.abs(lo), hi, lo)


def _edges(t: np.ndarray, m: np.ndarray, s: np.ndarray, e: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray]:
    """Zero crossings of the margin ``m`` around the bad runs [s, e], interpolated
    (the first / last sample time where a run touches the record's start / end)."""
    n = t.size
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        a = np.maximum(s - 1, 0)            # the good sample before, and the first bad one
        m0, m1 = m[a], m[s]
        ok = (m0 != m1) & np.isfinite(m0 - m1)
        f = np.where(ok, np.clip(m0 / np.where(ok, m0 - m1, 1.0), 0.0, 1.0), 1.0)
        ts = np.where(s == 0, t[0], t[a] + f * (t[s] - t[a]))
        b = np.minimum(e + 1, n - 1)        # the last bad sample, and the good one after
        m0, m1 = m[e], m[b]
        ok = (m0 != m1) & np.isfinite(m0 - m1)
        f = np.where(ok, np.clip(m0 / np.where(ok, m0 - m1, 1.0), 0.0, 1.0), 0.0)
        te = np.where(e == n - 1, t[-1], t[e] + f * (t[b] - t[e]))
    return ts, te

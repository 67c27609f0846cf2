"""The limit checks shared by poses and setpoints: margins and violation intervals.

:func:`evaluate` turns a :class:`LegTrajectory` into a :class:`FeasibilityReport`;
the violation runs come from :func:`stewart_plan.intervals.run_bounds`.
"""
from __future__ import annotations

import numpy as np

from ..geometry import Platform
from ..intervals import run_bounds
from .report import LIMITS, TO_UNIT, UNITS, FeasibilityReport, LegTrajectory, Margin, Violation

#: the quantity each limit bounds (attribute of LegTrajectory)
_QUANTITY = {"stroke_min": "stroke", "stroke_max": "stroke", "psi": "psi", "gamma": "gamma",
             "tilt": "tilt", "speed": "velocity", "accel": "acceleration", "jerk": "jerk",
             "singularity": "conditioning"}
DEFAULT_TOLERANCE = 1e-6


def evaluate(traj: LegTrajectory, platform: Platform, *, source=None,
             tolerance: float = DEFAULT_TOLERANCE,
             ignored_columns: tuple[str, ...] = ()) -> FeasibilityReport:
    """Margins and violation intervals of an already computed :class:`LegTrajectory`."""
    t = traj.t
    S = platform.stroke
    bounds = {"stroke_min": 0.0, "stroke_max": S, "psi": platform.psi_limit,
              "gamma": platform.gamma_limit, "tilt": platform.tilt_limit,
              "speed": platform.max_speed, "accel": platform.max_accel,
              "jerk": platform.max_jerk, "singularity": platform.min_conditioning}
    margins: dict[str, Margin] = {}
    violations: list[tuple[int, int, int, Violation]] = []
    for order, k in enumerate(LIMITS):
        unit = UNITS[k]
        f = TO_UNIT[unit]
        q = getattr(traj, _QUANTITY[k])
        bound = bounds[k]
        if q is None or bound is None:
            reason = _reason(k, traj, platform)
            margins[k] = Margin(k, None, None, None, None if bound is None else bound * f,
                                unit, "not checked", reason)
            continue
        q = np.asarray(q, float)
        per_leg = q.ndim == 2
        Q = q if per_leg else q[:, None]
        if k == "stroke_min":
            m = Q - 0.0
        elif k == "stroke_max":
            m = S - Q
        elif k in ("tilt",):
            m = bound - Q
        elif k == "singularity":
            m = Q - bound
        else:
            m = bound - np.abs(Q)
        scale = S if k == "stroke_min" else bound
        # a value that is not a number (NaN, e.g. a conditioning at a degenerate pose) is
        # not within any limit: count it as the worst violation
        m = np.where(np.isfinite(m), m, -np.inf)
        bad = m < -tolerance * scale
        kk, jj = np.unravel_index(int(np.argmin(m)), m.shape)
        status = "violated" if np.any(bad) else "ok"
        margins[k] = Margin(k, float(m[kk, jj] * f), int(jj) + 1 if per_leg else None,
                            float(t[kk]), float(bound * f), unit, status)
        if status == "ok":
            continue
        for j in range(Q.shape[1]):
            for s, e, worst in _runs(bad[:, j], Q[:, j], k):
                ts, te = _edges(t, m[:, j], s, e)
                viol = Violation(k, j + 1 if per_leg else None, ts, te, float(worst * f), unit)
                violations.append((s, order, j, viol))
    # by start time as printed (rounded to 1 ns, so that legs breaking a limit together
    # stay in leg order despite rounding), then limit order, then leg
    violations.sort(key=lambda x: (round(x[3].t_start_s, 9), x[1], x[2]))
    vs = tuple(v for *_, v in violations)
    return FeasibilityReport(feasible=not vs, violations=vs, margins=margins, platform=platform,
                             trajectory=traj, source=None if source is None else str(source),
                             ignored_columns=tuple(ignored_columns))


def _reason(k: str, traj: LegTrajectory, platform: Platform) -> str:
    if k == "tilt" and platform.tilt_limit is None:
        return f"no spherical-joint limit under the '{platform.joint_model}' joint model"
    if traj.kind == "setpoints" and k in ("psi", "gamma", "tilt", "singularity"):
        return "needs poses; leg setpoints give strokes only"
    if k in traj.samples_needed:
        n = traj.t.size
        return (f"needs at least {traj.samples_needed[k]} samples; the motion has {n} "
                f"sample{'s' if n != 1 else ''}")
    return "quantity not available"


def samples_needed(n: int, orders) -> dict[str, int]:
    """The rate limits that ``n`` samples cannot check, with the samples each needs.

    ``orders`` maps ``speed``, ``accel``, ``jerk`` to how many differences of the
    samples give that rate (0: given): a difference quotient of order d needs d + 1
    samples (fewer give zeros or copies of one value, not the rate)."""
    return {k: d + 1 for k, d in orders.items() if n < d + 1}


def _runs(bad: np.ndarray, q: np.ndarray, limit: str):
    """(start, end, worst) of each maximal run of True in ``bad`` (end inclusive)."""
    starts, ends = run_bounds(bad)
    if starts.size == 0:
        return []
    # reduce over exactly [start, end]: the boundaries interleave starts and ends + 1
    # (strictly increasing, because maximal runs are separated by good samples)
    idx = np.stack([starts, ends + 1], axis=1).ravel()
    if idx[-1] == q.size:
        idx = idx[:-1]
    hi = np.maximum.reduceat(q, idx)[::2]
    lo = np.minimum.reduceat(q, idx)[::2]
    if limit in ("stroke_max", "tilt"):
        worst = hi
    elif limit in ("stroke_min", "singularity"):
        worst = lo
    else:
        worst = np.where(np.abs(hi) >= np.abs(lo), hi, lo)
    return list(zip(starts.tolist(), ends.tolist(), worst.tolist()))


def _edges(t: np.ndarray, m: np.ndarray, s: int, e: int) -> tuple[float, float]:
    """Zero crossings of the margin ``m`` around the bad run [s, e], interpolated."""
    if s == 0:
        ts = float(t[0])
    else:
        m0, m1 = m[s - 1], m[s]
        f = np.clip(m0 / (m0 - m1), 0.0, 1.0) if (m0 != m1 and np.isfinite(m0 - m1)) else 1.0
        ts = float(t[s - 1] + f * (t[s] - t[s - 1]))
    if e == t.size - 1:
        te = float(t[-1])
    else:
        m0, m1 = m[e], m[e + 1]
        f = np.clip(m0 / (m0 - m1), 0.0, 1.0) if (m0 != m1 and np.isfinite(m0 - m1)) else 0.0
        te = float(t[e] + f * (t[e + 1] - t[e]))
    return ts, te


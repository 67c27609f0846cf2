"""Feasibility verifier: check any motion against every limit of a platform.

A motion is given either as **poses** (times, upper pose and optionally lower pose, SI)
or as **leg setpoints** (times, strokes ``D = l - l_min`` and optionally leg speeds and
accelerations).  Every limit is checked at every sample:

==============  =====================================  =========
limit           condition                              unit
==============  =====================================  =========
``stroke_min``  ``D >= 0``                             mm
``stroke_max``  ``D <= stroke``                        mm
``psi``         ``|psi| <= platform.psi_limit``        deg
``gamma``       ``|gamma| <= platform.gamma_limit``    deg
``tilt``        ``tilt <= platform.tilt_limit``        deg  (``hardware`` model only)
``speed``       ``|dl/dt| <= max_speed``               mm/s
``accel``       ``|d2l/dt2| <= max_accel``             mm/s^2
``jerk``        ``|d3l/dt3| <= max_jerk``              mm/s^3
``singularity`` ``conditioning >= min_conditioning``   1 (dimensionless)
==============  =====================================  =========

How derivatives are obtained (rates "come from the data consistently"):

* poses: pose rates and accelerations are derivatives of the five-sample Lagrange
  polynomial through each sample and its neighbours (``_stencil_derivative``: exact for
  quartics on any, also irregular, time grid; centred inside, shifted at the two ends),
  rotational DOFs unwrapped first.  Leg speeds and accelerations then come from the
  exact AD Jacobians of :meth:`Kinematics.inverse` applied to those rates.  Callers
  that know the exact rates (the planner) may pass them instead.
* setpoints: given speeds/accelerations are used as they are; absent ones are
  differences of what is given (speed = ``np.gradient`` of stroke, acceleration = the
  three-point second difference of stroke, or the gradient of the given speed).
* jerk (both kinds): ``np.gradient`` of the leg acceleration.

``np.gradient`` (second-order inside, first-order at the ends) is a convex combination
of the chord slopes of the two neighbouring intervals, so by the mean-value theorem it
never exceeds the true extreme of the derivative: on setpoints and for the jerk, finite
differences cannot invent a violation (e.g. at the kinks of a jerk-limited profile);
they can only smooth a sharp peak by O(h^2).  Pose data is usually smooth, and there the
higher-order stencil matters more (the jerk is a third derivative of the positions).

Violation intervals: one :class:`Violation` per maximal run of consecutive samples in
which one leg breaks one limit.  ``t_start_s``/``t_end_s`` are where the margin crosses
zero, linearly interpolated between the last good and the first bad sample (the first /
last sample time when the run touches the start / end of the record).
A margin within ``tolerance`` x (the limit's scale) below zero is not a violation (so
a plan that rides a limit to solver accuracy is not rejected), but its margin is still
reported as computed.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from .errors import input_error
from .files import (POSE_DOFS, UNIT_FACTORS, UNIT_KIND, Table, check_time,
                    check_unknown_columns, pose_columns, read_numeric_csv, split_unit,
                    series6, time_column)
from .geometry import Platform

__all__ = ["LIMITS", "UNITS", "LegTrajectory", "Violation", "Margin", "FeasibilityReport",
           "check_poses", "check_setpoints", "check_csv", "load_motion_csv",
           "load_setpoints_csv", "csv_kind"]

#: every limit, in the order reports list them
LIMITS = ("stroke_min", "stroke_max", "psi", "gamma", "tilt", "speed", "accel", "jerk",
          "singularity")
#: the unit each limit is reported in
UNITS = {"stroke_min": "mm", "stroke_max": "mm", "psi": "deg", "gamma": "deg", "tilt": "deg",
         "speed": "mm/s", "accel": "mm/s^2", "jerk": "mm/s^3", "singularity": "1"}
#: factor from SI to the report unit
_TO_UNIT = {"mm": 1e3, "deg": 180.0 / math.pi, "mm/s": 1e3, "mm/s^2": 1e3, "mm/s^3": 1e3,
            "1": 1.0}
#: the quantity each limit bounds (attribute of LegTrajectory)
_QUANTITY = {"stroke_min": "stroke", "stroke_max": "stroke", "psi": "psi", "gamma": "gamma",
             "tilt": "tilt", "speed": "velocity", "accel": "acceleration", "jerk": "jerk",
             "singularity": "conditioning"}
DEFAULT_TOLERANCE = 1e-6


# --------------------------------------------------------------------------- containers

@dataclass(frozen=True, eq=False)
class LegTrajectory:
    """Per-sample leg quantities of a motion, SI, time first.

    ``t`` (N,) s; ``stroke`` (N, 6) m; ``velocity`` m/s, ``acceleration`` m/s^2,
    ``jerk`` m/s^3 (N, 6); ``psi``, ``gamma``, ``tilt`` (N, 6) rad; ``conditioning``
    (N,) dimensionless.  Quantities the input does not determine are None.
    ``kind`` is ``"poses"`` or ``"setpoints"``.
    """

    t: np.ndarray
    stroke: np.ndarray
    velocity: np.ndarray | None = None
    acceleration: np.ndarray | None = None
    jerk: np.ndarray | None = None
    psi: np.ndarray | None = None
    gamma: np.ndarray | None = None
    tilt: np.ndarray | None = None
    conditioning: np.ndarray | None = None
    kind: str = "poses"


@dataclass(frozen=True)
class Violation:
    """One maximal interval in which one leg breaks one limit.

    ``leg`` is 1..6 (None for ``singularity``, a property of the whole platform);
    ``worst`` is the extreme of the bounded quantity inside the interval (signed, for
    two-sided limits the value of largest magnitude), in ``unit``.
    """

    limit: str
    leg: int | None
    t_start_s: float
    t_end_s: float
    worst: float
    unit: str

    def to_dict(self) -> dict:
        return {"limit": self.limit, "leg": self.leg, "t_start_s": self.t_start_s,
                "t_end_s": self.t_end_s, "worst": self.worst, "unit": self.unit}


@dataclass(frozen=True)
class Margin:
    """Smallest margin of one limit over the motion (negative = violated), in ``unit``.

    ``status`` is ``"ok"``, ``"violated"`` or ``"not checked"`` (then ``margin``,
    ``leg`` and ``t_s`` are None and ``reason`` says why).  ``bound`` is the limit
    value in ``unit`` (0 for ``stroke_min``).
    """

    limit: str
    margin: float | None
    leg: int | None
    t_s: float | None
    bound: float | None
    unit: str
    status: str
    reason: str | None = None

    def to_dict(self) -> dict:
        d = {"margin": self.margin, "leg": self.leg, "t_s": self.t_s, "bound": self.bound,
             "unit": self.unit, "status": self.status}
        if self.reason is not None:
            d["reason"] = self.reason
        return d


@dataclass(frozen=True, eq=False)
class FeasibilityReport:
    """Result of a check: verdict, violations, margins and the per-sample data.

    ``violations`` are sorted by start time (then limit order, then leg).
    ``margins`` maps every name of :data:`LIMITS` to a :class:`Margin`.
    """

    feasible: bool
    violations: tuple[Violation, ...]
    margins: dict
    platform: Platform
    trajectory: LegTrajectory
    source: str | None = None
    ignored_columns: tuple[str, ...] = field(default=())

    @property
    def first_violation(self) -> Violation | None:
        return self.violations[0] if self.violations else None

    @property
    def not_checked(self) -> tuple[str, ...]:
        return tuple(k for k in LIMITS if self.margins[k].status == "not checked")

    def to_dict(self, extra: Mapping | None = None) -> dict:
        """``report.json`` of DESIGN.md §7; ``extra`` (e.g. ``residual``, ``solver``) is merged in.

        ``residual`` and ``solver`` are None unless ``extra`` provides them (a plain
        check has neither).  ``check`` describes the input that was checked.
        """
        t = self.trajectory.t
        d = {
            "feasible": bool(self.feasible),
            "violations": [v.to_dict() for v in self.violations],
            "margins": {k: self.margins[k].to_dict() for k in LIMITS},
            "residual": None,
            "platform": {**self.platform.to_dict(), "fingerprint": self.platform.fingerprint()},
            "limits": self.platform.limits_dict(),
            "solver": None,
            "check": {
                "source": self.source,
                "input": self.trajectory.kind,
                "samples": int(t.size),
                "t_start_s": float(t[0]),
                "t_end_s": float(t[-1]),
                "not_checked": list(self.not_checked),
                "ignored_columns": list(self.ignored_columns),
            },
        }
        if extra:
            d.update(extra)
        return d

    def table(self, max_violations: int = 50) -> str:
        """A human-readable summary: one row per limit, then the violations in time order."""
        tr = self.trajectory
        p = self.platform
        lines = [f"check of {self.source or 'motion'}: {tr.t.size} samples, "
                 f"t = {tr.t[0]:.3f} .. {tr.t[-1]:.3f} s, input {tr.kind}, "
                 f"platform '{p.name}', joint model '{p.joint_model}'"]
        if self.ignored_columns:
            lines.append("ignored columns (derived from the poses): "
                         + ", ".join(self.ignored_columns))
        counts = {k: 0 for k in LIMITS}
        for v in self.violations:
            counts[v.limit] += 1
        hdr = f"{'limit':<12} {'bound':>20} {'margin':>13} {'leg':>4} {'t [s]':>10}  status"
        lines += ["", hdr, "-" * len(hdr)]
        for k in LIMITS:
            m = self.margins[k]
            bound = _bound_text(k, m)
            if m.status == "not checked":
                lines.append(f"{k:<12} {bound:>20} {'-':>13} {'-':>4} {'-':>10}  "
                             f"not checked ({m.reason})")
                continue
            leg = "-" if m.leg is None else str(m.leg)
            status = "OK" if m.status == "ok" else f"VIOLATED ({counts[k]} interval" \
                     f"{'s' if counts[k] != 1 else ''})"
            lines.append(f"{k:<12} {bound:>20} {_num(m.margin):>13} {leg:>4} "
                         f"{m.t_s:>10.4f}  {status}")
        lines.append("")
        if self.feasible:
            lines.append("FEASIBLE: every checked limit holds at every sample.")
        else:
            lines.append(f"NOT FEASIBLE: {len(self.violations)} violation interval"
                         f"{'s' if len(self.violations) != 1 else ''} (earliest first):")
            vh = f"{'#':>4}  {'limit':<12} {'leg':>4} {'t_start [s]':>12} {'t_end [s]':>12} " \
                 f"{'worst':>12}  unit"
            lines += [vh, "-" * len(vh)]
            for i, v in enumerate(self.violations[:max_violations]):
                leg = "-" if v.leg is None else str(v.leg)
                lines.append(f"{i + 1:>4}  {v.limit:<12} {leg:>4} {v.t_start_s:>12.4f} "
                             f"{v.t_end_s:>12.4f} {_num(v.worst):>12}  {v.unit}")
            if len(self.violations) > max_violations:
                lines.append(f"... and {len(self.violations) - max_violations} more "
                             "(all are in the JSON report)")
        return "\n".join(lines)


def _num(x: float) -> str:
    return f"{x:.4g}" if abs(x) >= 1e5 or (x != 0 and abs(x) < 1e-3) else f"{x:.3f}"


def _bound_text(k: str, m: Margin) -> str:
    if m.bound is None:
        return "-"
    u = m.unit if m.unit != "1" else ""
    if k == "stroke_min":
        return f">= {m.bound:g} {u}"
    if k == "stroke_max":
        return f"<= {m.bound:g} {u}"
    if k == "singularity":
        return f"cond >= {m.bound:g}"
    if k == "tilt":
        return f"<= {m.bound:g} {u}"
    return f"|.| <= {m.bound:g} {u}"


# --------------------------------------------------------------------------- differences

def _gradient(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """dy/dt along axis 0 on a non-uniform grid (second-order interior, first-order ends)."""
    if t.size < 2:
        return np.zeros_like(y)
    return np.gradient(y, t, axis=0, edge_order=1)


def _second_difference(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """d2y/dt2 along axis 0: three-point difference on a non-uniform grid.

    Interior ``2 (s_r - s_l) / (h_l + h_r)`` with the chord slopes ``s_l``, ``s_r``;
    the two end samples copy their neighbour (fewer than 3 samples: zeros).
    """
    out = np.zeros_like(y)
    if t.size < 3:
        return out
    h = np.diff(t)
    s = np.diff(y, axis=0) / h.reshape((-1,) + (1,) * (y.ndim - 1))
    w = (h[:-1] + h[1:]).reshape((-1,) + (1,) * (y.ndim - 1))
    out[1:-1] = 2.0 * (s[1:] - s[:-1]) / w
    out[0] = out[1]
    out[-1] = out[-2]
    return out


def _stencil_weights(t: np.ndarray, chunk: int = 65536):
    """Indices (N, 5) and weights (N, 5, 2) of 5-sample Lagrange first/second derivatives.

    Sample k uses samples k-2..k+2 (shifted to 0..4 / N-5..N-1 at the ends); the weights
    solve the Vandermonde system in offsets scaled by the window width, so an irregular
    grid is handled exactly (exact for quartics; error O(h^(5-order)) for smooth data).
    On a regular grid only the five distinct windows are solved.
    """
    n = t.size
    start = np.clip(np.arange(n) - 2, 0, n - 5)
    idx = start[:, None] + np.arange(5)
    powers = np.arange(5)

    def solve(rows):
        d = t[idx[rows]] - t[rows, None]                   # (m, 5) offsets, s
        h = np.abs(d).max(axis=1, keepdims=True)
        V = (d / h)[:, None, :] ** powers[None, :, None]   # V[k, p, j] = s_j^p
        rhs = np.zeros((d.shape[0], 5, 2))
        rhs[:, 1, 0] = 1.0
        rhs[:, 2, 1] = 2.0
        w = np.linalg.solve(V, rhs)
        return w / np.stack([h, h ** 2], axis=2)

    dt = np.diff(t)
    if np.ptp(dt) <= 1e-9 * np.abs(dt).max():
        ends = np.array([0, 1, 2, n - 2, n - 1])
        w5 = solve(ends)
        w = np.broadcast_to(w5[2], (n, 5, 2)).copy()
        w[[0, 1]] = w5[[0, 1]]
        w[[n - 2, n - 1]] = w5[[3, 4]]
        return idx, w
    w = np.empty((n, 5, 2))
    for a in range(0, n, chunk):
        rows = np.arange(a, min(n, a + chunk))
        w[rows] = solve(rows)
    return idx, w


def _stencil_derivative(y: np.ndarray, t: np.ndarray, order: int, weights=None) -> np.ndarray:
    """Derivative of ``order`` (1 or 2) along axis 0 from 5-sample Lagrange polynomials.

    ``weights`` = ``_stencil_weights(t)`` may be passed to reuse them.  Fewer than 5
    samples fall back to ``_gradient`` / ``_second_difference``.
    """
    if t.size < 5:
        return _gradient(y, t) if order == 1 else _second_difference(y, t)
    idx, w = _stencil_weights(t) if weights is None else weights
    return np.einsum("kj,kj...->k...", w[:, :, order - 1], y[idx])


def _unwrap_angles(q: np.ndarray) -> np.ndarray:
    # rotations that wrap at +-180 deg would otherwise look like huge rates
    q = q.copy()
    q[:, 3:6] = np.unwrap(q[:, 3:6], axis=0)
    return q


# --------------------------------------------------------------------------- validation

def _times(t, source) -> np.ndarray:
    try:
        arr = np.asarray(t, dtype=float)
    except (TypeError, ValueError):
        raise input_error("expected a 1-D array of times in s", source, key="t") from None
    if arr.ndim != 1 or arr.size < 1:
        raise input_error(f"expected a 1-D array of times in s, got shape {arr.shape}",
                          source, key="t")
    check_time(arr, source, key="t")
    return arr


def _series(a, n: int, name: str, source) -> np.ndarray:
    """An (N, 6) finite float array (poses, strokes, rates)."""
    return series6(a, n, name, source)


# --------------------------------------------------------------------------- checks

def _rates(q, t, rate, acc, name, source, weights):
    """Pose rate and acceleration: the given ones, else stencil derivatives of the data."""
    n = t.size
    if rate is not None:
        rate = _series(rate, n, name + "_rate", source)
    if acc is not None:
        acc = _series(acc, n, name + "_acc", source)
    if rate is None or acc is None:
        u = _unwrap_angles(q)
        if rate is None:
            rate = _stencil_derivative(u, t, 1, weights)
        if acc is None:
            acc = _stencil_derivative(u, t, 2, weights)
    return rate, acc


def pose_derivatives(t, pose) -> tuple[np.ndarray, np.ndarray]:
    """Rate and acceleration (N, 6) of sampled poses (N, 6) on times (N,), by 5-sample
    Lagrange stencils (angles unwrapped first); what :func:`check_poses` uses."""
    t = np.asarray(t, float)
    q = np.asarray(pose, float)
    w = _stencil_weights(t) if t.size >= 5 else None
    return _rates(q, t, None, None, "pose", None, w)


def check_poses(kin, t, upper, lower=None, *, upper_rate=None, upper_acc=None,
                lower_rate=None, lower_acc=None, source=None,
                tolerance: float = DEFAULT_TOLERANCE) -> FeasibilityReport:
    """Check a motion given as poses against every limit of ``kin.platform``.

    Parameters
    ----------
    kin : Kinematics
    t : (N,) strictly increasing times, s
    upper : (N, 6) upper-platform poses in {abs} (m, rad)
    lower : (N, 6) lower-platform poses, or None for the base at rest at the origin
    upper_rate, upper_acc, lower_rate, lower_acc : optional exact (N, 6) pose rates
        (m/s, rad/s) and accelerations; absent ones are derivatives of the poses
    source : a name for messages and the report (e.g. the CSV path)
    tolerance : margins above ``-tolerance * scale`` count as satisfied (scale = the
        limit value; the stroke for ``stroke_min``)
    """
    t = _times(t, source)
    n = t.size
    qU = _series(upper, n, "upper", source)
    qB = None if lower is None else _series(lower, n, "lower", source)
    platform = kin.platform
    if n >= 2:
        weights = _stencil_weights(t) if n >= 5 else None
        rU, aU = _rates(qU, t, upper_rate, upper_acc, "upper", source, weights)
        if qB is not None:
            rB, aB = _rates(qB, t, lower_rate, lower_acc, "lower", source, weights)
        else:
            rB = aB = None
            if lower_rate is not None or lower_acc is not None:
                raise input_error("lower-platform rates given without lower poses", source,
                                  key="lower_rate")
        st = kin.inverse(qU, qB, rU, rB, aU, aB)
        vel, acc = st.velocity, st.acceleration
        jerk = _gradient(acc, t)
    else:
        st = kin.inverse(qU, qB)
        vel = acc = jerk = None
    traj = LegTrajectory(t=t, stroke=st.stroke, velocity=vel, acceleration=acc, jerk=jerk,
                         psi=st.psi, gamma=st.gamma, tilt=st.tilt,
                         conditioning=st.conditioning, kind="poses")
    return evaluate(traj, platform, source=source, tolerance=tolerance)


def check_setpoints(platform: Platform, t, stroke, velocity=None, acceleration=None, *,
                    source=None, tolerance: float = DEFAULT_TOLERANCE) -> FeasibilityReport:
    """Check leg setpoints against the stroke and actuator limits of ``platform``.

    ``t`` (N,) s; ``stroke`` (N, 6) ``D = l - l_min`` in m; ``velocity`` (N, 6) m/s and
    ``acceleration`` (N, 6) m/s^2 optional (absent: differences of what is given).
    Joint angles, tilt and the singularity guard need poses: they are "not checked".
    """
    t = _times(t, source)
    n = t.size
    D = _series(stroke, n, "stroke", source)
    v = None if velocity is None else _series(velocity, n, "velocity", source)
    a = None if acceleration is None else _series(acceleration, n, "acceleration", source)
    if n >= 2:
        if a is None:
            a = _second_difference(D, t) if v is None else _gradient(v, t)
        if v is None:
            v = _gradient(D, t)
        jerk = _gradient(a, t)
    else:
        jerk = None
    traj = LegTrajectory(t=t, stroke=D, velocity=v, acceleration=a, jerk=jerk, kind="setpoints")
    return evaluate(traj, platform, source=source, tolerance=tolerance)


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
        f = _TO_UNIT[unit]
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
    if k in ("speed", "accel", "jerk") and traj.t.size < 2:
        return "needs at least 2 samples"
    return "quantity not available"


def _runs(bad: np.ndarray, q: np.ndarray, limit: str):
    """(start, end, worst) of each maximal run of True in ``bad`` (end inclusive)."""
    d = np.diff(np.concatenate([[0], bad.astype(np.int8), [0]]))
    starts = np.nonzero(d == 1)[0]
    ends = np.nonzero(d == -1)[0] - 1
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


# --------------------------------------------------------------------------- CSV input

_SETPOINT_RE = re.compile(r"^([Dva])(\d+)_(.+)$")
_SETPOINT_KIND = {"D": ("length", "stroke", "mm"), "v": ("speed", "speed", "mm_s"),
                  "a": ("accel", "acceleration", "mm_s2")}


def csv_kind(table: Table) -> str:
    """``"poses"`` if the table has pose columns, else ``"setpoints"`` if it has leg columns.

    A table with both (e.g. ``plan.csv``: poses then ``D1_mm…``) is checked as poses,
    the leg columns being derived data.
    """
    pose = False
    legs = False
    for name in table.columns:
        if name == "t_s":
            continue
        stem = name[5:] if name.startswith("base_") else name
        if name.startswith("base_") or stem.split("_")[0] in POSE_DOFS:
            pose = True
        elif _SETPOINT_RE.match(name):
            legs = True
    if pose:
        return "poses"
    if legs:
        return "setpoints"
    raise input_error("no pose columns (t_s, x_m, y_m, z_m, rx_deg, ry_deg, rz_deg, optional "
                      "base_x_m …) and no leg setpoint columns (t_s, D1_mm … D6_mm, optional "
                      "v1_mm_s …, a1_mm_s2 …) found", table.path)


def _header_line(table: Table) -> int | None:
    # the header is the first non-blank, non-comment line (the reader records it)
    return table.header_line


def _split_leg_columns(table: Table) -> tuple[Table, tuple[str, ...]]:
    """The table without its leg-setpoint columns, and their names."""
    keep = [j for j, c in enumerate(table.columns) if not _SETPOINT_RE.match(c)]
    dropped = tuple(c for c in table.columns if _SETPOINT_RE.match(c))
    return Table(table.path, tuple(table.columns[j] for j in keep), table.data[:, keep],
                 table.lines), dropped


def _poses_from_table(table: Table):
    t = time_column(table)
    poses, dropped = _split_leg_columns(table)
    check_unknown_columns(poses, ("", "base_"))
    upper = pose_columns(poses, "")
    lower = pose_columns(poses, "base_", required=False)
    return t, upper, lower, dropped


def _setpoints_from_table(table: Table):
    t = time_column(table)
    hline = _header_line(table)
    found: dict[str, dict[int, np.ndarray]] = {"D": {}, "v": {}, "a": {}}
    names: dict[tuple[str, int], str] = {}
    for j, name in enumerate(table.columns):
        if name == "t_s":
            continue
        m = _SETPOINT_RE.match(name)
        if not m:
            raise input_error(f"column '{name}' is not a setpoint column (expected D1_mm … D6_mm, "
                              "v1_mm_s … v6_mm_s, a1_mm_s2 … a6_mm_s2)", table.path, hline)
        what, leg, unit = m.group(1), int(m.group(2)), m.group(3)
        kind, label, example = _SETPOINT_KIND[what]
        if not 1 <= leg <= 6:
            raise input_error(f"column '{name}': leg {leg} does not exist (legs are 1..6)",
                              table.path, hline)
        if unit not in UNIT_FACTORS or UNIT_KIND.get(unit) != kind:
            known = [u for u, k in UNIT_KIND.items() if k == kind]
            what_is = (f"unit '{unit}' is not a {kind} unit" if unit in UNIT_KIND
                       else f"unknown unit suffix '{unit}'")
            raise input_error(f"column '{name}': {what_is} for a {label} "
                              f"(known: {', '.join(known)}; e.g. '{what}{leg}_{example}')",
                              table.path, hline)
        if leg in found[what]:
            raise input_error(f"columns '{names[(what, leg)]}' and '{name}' both give "
                              f"the {label} of leg {leg}", table.path, hline)
        found[what][leg] = table.data[:, j] * UNIT_FACTORS[unit]
        names[(what, leg)] = name
    out = {}
    for what in ("D", "v", "a"):
        got = found[what]
        _, label, example = _SETPOINT_KIND[what]
        if what != "D" and not got:
            out[what] = None
            continue
        missing = [f"{what}{i}_{example}" for i in range(1, 7) if i not in got]
        if missing:
            extra = "" if what == "D" else f" ({label} columns are all present or all absent)"
            raise input_error(f"missing column(s) {', '.join(missing)}{extra}", table.path, hline)
        out[what] = np.stack([got[i] for i in range(1, 7)], axis=1)
    return t, out["D"], out["v"], out["a"]


def load_motion_csv(path):
    """Read a pose CSV: ``t_s``, upper pose, optional ``base_`` lower pose.

    Columns ``x_m,y_m,z_m,rx_deg,ry_deg,rz_deg`` (suffixes ``_mm``, ``_rad`` accepted);
    leg columns (``D1_mm`` …, as in ``plan.csv``) are ignored.  Returns
    ``(t (N,), upper (N, 6), lower (N, 6) or None)`` in SI.
    """
    table = read_numeric_csv(path)
    t, upper, lower, _ = _poses_from_table(table)
    return t, upper, lower


def load_setpoints_csv(path):
    """Read ``setpoints.csv`` (DESIGN.md §7): ``t_s, D1_mm … D6_mm[, v1_mm_s …][, a1_mm_s2 …]``.

    Returns ``(t (N,) s, stroke (N, 6) m, velocity (N, 6) m/s or None,
    acceleration (N, 6) m/s^2 or None)``.  ``_m``, ``_m_s``, ``_m_s2`` are accepted too.
    """
    return _setpoints_from_table(read_numeric_csv(path))


def check_csv(path, platform: Platform, kin=None, *,
              tolerance: float = DEFAULT_TOLERANCE) -> FeasibilityReport:
    """Read a motion CSV (poses or setpoints, detected by its columns) and check it.

    ``kin`` (a :class:`Kinematics` of ``platform``) is built when needed and not given.
    """
    table = read_numeric_csv(path)
    kind = csv_kind(table)
    if kind == "setpoints":
        t, D, v, a = _setpoints_from_table(table)
        return check_setpoints(platform, t, D, v, a, source=path, tolerance=tolerance)
    t, upper, lower, dropped = _poses_from_table(table)
    if kin is None or kin.platform != platform:
        from .kinematics import Kinematics
        kin = Kinematics(platform)
    rep = check_poses(kin, t, upper, lower, source=path, tolerance=tolerance)
    if dropped:
        rep = evaluate(rep.trajectory, platform, source=path, tolerance=tolerance,
                       ignored_columns=dropped)
    return rep

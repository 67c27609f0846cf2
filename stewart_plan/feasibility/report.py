"""Results of a feasibility check: :class:`LegTrajectory`, :class:`Violation`,
:class:`Margin`, :class:`Margins` and :class:`FeasibilityReport`, with its table and
``report.json``.

The results are SI (:data:`SI_UNITS`: m, rad, m/s, m/s^2, m/s^3, N, W; the conditioning
is dimensionless).  ``report.json`` and the table carry the report's units (:data:`UNITS`:
mm, deg, mm/s, ...), applied in :meth:`Margin.to_dict` and :meth:`Violation.to_dict`
alone.  The limits, both units and the factor from SI to each report unit are defined
here, once, for the checks and the report alike.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..geometry import Platform
from ..payload import Payload

#: every limit, in the order reports list them
LIMITS = ("stroke_min", "stroke_max", "psi", "gamma", "tilt", "speed", "accel", "jerk",
          "singularity", "push_force", "pull_force", "leg_power", "total_power")
#: the unit each limit is reported in
UNITS = {"stroke_min": "mm", "stroke_max": "mm", "psi": "deg", "gamma": "deg", "tilt": "deg",
         "speed": "mm/s", "accel": "mm/s^2", "jerk": "mm/s^3", "singularity": "1",
         "push_force": "N", "pull_force": "N", "leg_power": "W", "total_power": "W"}
#: the SI unit of each limit: the unit of the results (:class:`Margin`, :class:`Violation`)
SI_UNITS = {"stroke_min": "m", "stroke_max": "m", "psi": "rad", "gamma": "rad", "tilt": "rad",
            "speed": "m/s", "accel": "m/s^2", "jerk": "m/s^3", "singularity": "1",
            "push_force": "N", "pull_force": "N", "leg_power": "W", "total_power": "W"}
#: factor from SI to the report unit
TO_UNIT = {"mm": 1e3, "deg": 180.0 / math.pi, "mm/s": 1e3, "mm/s^2": 1e3, "mm/s^3": 1e3,
           "1": 1.0, "N": 1.0, "W": 1.0}
#: the limits of the whole platform, not of one leg (their violations have leg None)
PLATFORM_LIMITS = ("singularity", "total_power")
#: the limits whose quantities need the platform's poses (leg setpoints give them only
#: with the base's motion)
POSE_LIMITS = ("psi", "gamma", "tilt", "singularity", "push_force", "pull_force",
               "leg_power", "total_power")
#: the ``[platform]`` key of each force and power limit
FORCE_KEYS = {"push_force": "max_push_force_N", "pull_force": "max_pull_force_N",
              "leg_power": "max_leg_power_W", "total_power": "max_total_power_W"}


@dataclass(frozen=True, eq=False)
class LegTrajectory:
    """Per-sample leg quantities of a motion, SI, time first.

    ``t`` (N,) s; ``stroke`` (N, 6) m; ``velocity`` m/s, ``acceleration`` m/s^2,
    ``jerk`` m/s^3 (N, 6); ``psi``, ``gamma``, ``tilt`` (N, 6) rad; ``conditioning``
    (N,) dimensionless; ``force`` (N, 6) N (positive pushing), ``power`` (N, 6) W
    (force x leg speed) and ``total_power`` (N,) W (the sum of the legs' positive
    powers).  Quantities the input does not determine are None.  ``pose_index``: the
    samples (M,) that the pose quantities (joint angles, conditioning, forces and
    powers, then (M, ...)) belong to, None for all (leg setpoints checked with a base
    that covers part of them).
    ``kind`` is ``"poses"`` or ``"setpoints"``.  ``samples_needed`` (limit, samples)
    of each limit whose quantity the motion has too few samples to derive (a rate by
    differences needs one sample more than its order); that quantity is then None
    (:meth:`needs`).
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
    samples_needed: tuple[tuple[str, int], ...] = ()
    force: np.ndarray | None = None
    power: np.ndarray | None = None
    total_power: np.ndarray | None = None
    pose_index: np.ndarray | None = None

    def pose_times(self) -> np.ndarray:
        """(M,) s: the times of the pose quantities."""
        return self.t if self.pose_index is None else self.t[self.pose_index]

    def needs(self, limit: str) -> int | None:
        """The samples the quantity of ``limit`` needs when the motion has too few to
        derive it, else None."""
        return next((n for k, n in self.samples_needed if k == limit), None)


def in_report_unit(limit: str, value: float | None) -> float | None:
    """A value of ``limit``, SI (:data:`SI_UNITS`), in its report unit (:data:`UNITS`)."""
    return None if value is None else value * TO_UNIT[UNITS[limit]]


@dataclass(frozen=True)
class Violation:
    """One maximal interval in which one leg breaks one limit, SI (:attr:`unit`).

    ``limit`` the limit's name (:data:`LIMITS`); ``leg`` is 1..6 (None for
    ``singularity`` and ``total_power``, properties of the whole platform);
    ``t_start_s``, ``t_end_s`` the interval, s; ``worst`` the extreme of the bounded
    quantity inside the interval (signed, for two-sided limits the value of largest
    magnitude) in the limit's SI unit (m, rad, m/s, m/s^2, m/s^3, N, W, 1).
    :meth:`to_dict` gives it in the report's unit (:attr:`report_unit`).
    """

    limit: str
    leg: int | None
    t_start_s: float
    t_end_s: float
    worst: float

    @property
    def unit(self) -> str:
        """The SI unit of ``worst`` (:data:`SI_UNITS`)."""
        return SI_UNITS[self.limit]

    @property
    def report_unit(self) -> str:
        """The unit of ``worst`` in ``report.json`` and the table (:data:`UNITS`)."""
        return UNITS[self.limit]

    def to_dict(self) -> dict:
        """``report.json``'s violation, in the report's unit."""
        return {"limit": self.limit, "leg": self.leg, "t_start_s": self.t_start_s,
                "t_end_s": self.t_end_s, "worst": in_report_unit(self.limit, self.worst),
                "unit": self.report_unit}


@dataclass(frozen=True)
class Margin:
    """Smallest margin of one limit over the motion (negative = violated), SI
    (:attr:`unit`).

    ``limit`` the limit's name (:data:`LIMITS`); ``margin`` the smallest distance of
    the bounded quantity to its bound, inside positive, in the limit's SI unit (m, rad,
    m/s, m/s^2, m/s^3, N, W, 1), reached by ``leg`` (1..6, None for a whole-platform
    limit) at ``t_s`` (s); ``bound`` the limit value in the same unit (0 for
    ``stroke_min``; None: the platform sets no such limit).  ``status`` is ``"ok"``,
    ``"violated"`` or ``"not checked"`` (then ``margin``, ``leg`` and ``t_s`` are None
    and ``reason`` says why).  :meth:`to_dict` gives it in the report's unit
    (:attr:`report_unit`).
    """

    limit: str
    margin: float | None
    leg: int | None
    t_s: float | None
    bound: float | None
    status: str
    reason: str | None = None

    @property
    def unit(self) -> str:
        """The SI unit of ``margin`` and ``bound`` (:data:`SI_UNITS`)."""
        return SI_UNITS[self.limit]

    @property
    def report_unit(self) -> str:
        """The unit of ``margin`` and ``bound`` in ``report.json`` and the table
        (:data:`UNITS`)."""
        return UNITS[self.limit]

    def to_dict(self) -> dict:
        """``report.json``'s margin, in the report's unit."""
        d = {"margin": in_report_unit(self.limit, self.margin), "leg": self.leg,
             "t_s": self.t_s, "bound": in_report_unit(self.limit, self.bound),
             "unit": self.report_unit, "status": self.status}
        if self.reason is not None:
            d["reason"] = self.reason
        return d


@dataclass(frozen=True)
class Margins:
    """The smallest margin of each limit of :data:`LIMITS`, in that order: ``all`` a
    :class:`Margin` per limit; ``margins["psi"]`` the one of a limit by name,
    :meth:`items` (limit, margin) pairs."""

    all: tuple[Margin, ...]

    def __getitem__(self, limit: str) -> Margin:
        for m in self.all:
            if m.limit == limit:
                return m
        raise KeyError(limit)

    def items(self) -> tuple[tuple[str, Margin], ...]:
        return tuple((m.limit, m) for m in self.all)

    def to_report(self) -> dict:
        """``report.json``'s ``margins``: limit -> :meth:`Margin.to_dict`."""
        return {m.limit: m.to_dict() for m in self.all}


@dataclass(frozen=True)
class LoadCase:
    """What a check's forces were computed with: the ``payload`` and ``gravity`` (m/s²,
    along world -z)."""

    payload: Payload
    gravity: float

    def to_report(self) -> dict:
        """``report.json``'s ``dynamics`` field."""
        return {"payload": self.payload.to_dict(), "gravity_m_s2": self.gravity}


@dataclass(frozen=True, eq=False)
class FeasibilityReport:
    """Result of a check: verdict, violations, margins and the per-sample data.

    ``violations`` are sorted by start time (then limit order, then leg).
    ``margins`` the :class:`Margin` of every name of :data:`LIMITS` (:class:`Margins`).
    """

    feasible: bool
    violations: tuple[Violation, ...]
    margins: Margins
    platform: Platform
    trajectory: LegTrajectory
    source: str | None = None
    ignored_columns: tuple[str, ...] = field(default=())
    #: what the forces were computed with, or None (no forces computed)
    dynamics: LoadCase | None = None

    @property
    def first_violation(self) -> Violation | None:
        return self.violations[0] if self.violations else None

    @property
    def not_checked(self) -> tuple[str, ...]:
        return tuple(k for k in LIMITS if self.margins[k].status == "not checked")

    @property
    def unchecked_limits(self) -> tuple[str, ...]:
        """The limits of the platform this check could not verify (from setpoints: the
        joint angles and the singularity guard; from too few samples: the rates).  A
        limit the platform does not have (``tilt`` under the ``paper`` joint model) is
        not among them."""
        return tuple(k for k in self.not_checked if self.margins[k].bound is not None)

    def verdict(self) -> str:
        """The one-line verdict: FEASIBLE or NOT FEASIBLE, and the limits not checked."""
        if self.feasible:
            head = ("FEASIBLE: every checked limit holds at every sample" if
                    not self.unchecked_limits else "FEASIBLE for the limits checked")
        else:
            n = len(self.violations)
            head = f"NOT FEASIBLE: {n} violation interval{'s' if n != 1 else ''}"
        if not self.unchecked_limits:
            return head + "."
        by_reason: dict[str, list[str]] = {}
        for k in self.unchecked_limits:   # the reasons in short; the margins say more
            why = (f"too few samples: {self.trajectory.t.size}"
                   if self.trajectory.needs(k) is not None
                   else (self.margins[k].reason or "not available").split(";")[0])
            by_reason.setdefault(why, []).append(k)
        return (f"{head}; not checked: "
                + "; ".join(f"{', '.join(ks)} ({r})" for r, ks in by_reason.items()) + ".")

    def to_dict(self, extra: Mapping | None = None) -> dict:
        """``report.json`` of docs/design.md §6; ``extra`` (e.g. ``residual``, ``solver``) is merged in.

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
                "all_limits_checked": not self.unchecked_limits,
                "pose_samples": self._pose_samples(),
                "verdict": self.verdict(),
                "ignored_columns": list(self.ignored_columns),
            },
        }
        if self.dynamics is not None:
            d["dynamics"] = self.dynamics.to_report()
        if extra:
            d.update(extra)
        return d

    def _pose_samples(self) -> int:
        """How many samples the pose limits (joint angles, singularity, forces) were
        checked at: every one of a pose input; of leg setpoints, those where the base's
        motion is given (none without it)."""
        tr = self.trajectory
        if tr.pose_index is not None:
            return int(tr.pose_index.size)
        return int(tr.t.size) if tr.psi is not None else 0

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
        if self.dynamics is not None:
            mass = self.dynamics.payload.mass_kg
            lines.append(f"forces with a payload of {mass:g} kg"
                         + (" (none given)" if mass == 0 else "")
                         + f", gravity {self.dynamics.gravity:g} m/s²")
        if tr.pose_index is not None:
            tp = tr.pose_times()
            lines.append(f"joint angles, singularity and forces at {tp.size} of the samples "
                         f"(t = {tp[0]:.3f} .. {tp[-1]:.3f} s, where the base's motion is "
                         "given)")
        counts = {k: 0 for k in LIMITS}
        for v in self.violations:
            counts[v.limit] += 1
        hdr = f"{'limit':<12} {'bound':>20} {'margin':>13} {'leg':>4} {'t [s]':>10}  status"
        lines += ["", hdr, "-" * len(hdr)]
        for k in LIMITS:
            m = self.margins[k]
            md = m.to_dict()     # the table speaks the report's units
            bound = _bound_text(k, md)
            if m.status == "not checked":
                lines.append(f"{k:<12} {bound:>20} {'-':>13} {'-':>4} {'-':>10}  "
                             f"not checked ({m.reason})")
                continue
            leg = "-" if m.leg is None else str(m.leg)
            status = "OK" if m.status == "ok" else f"VIOLATED ({counts[k]} interval" \
                     f"{'s' if counts[k] != 1 else ''})"
            lines.append(f"{k:<12} {bound:>20} {_num(md['margin']):>13} {leg:>4} "
                         f"{m.t_s:>10.4f}  {status}")
        lines.append("")
        lines.append(self.verdict())
        if not self.feasible:
            lines.append("Violation intervals, earliest first:")
            vh = f"{'#':>4}  {'limit':<12} {'leg':>4} {'t_start [s]':>12} {'t_end [s]':>12} " \
                 f"{'worst':>12}  unit"
            lines += [vh, "-" * len(vh)]
            for i, v in enumerate(self.violations[:max_violations]):
                leg = "-" if v.leg is None else str(v.leg)
                d = v.to_dict()
                lines.append(f"{i + 1:>4}  {v.limit:<12} {leg:>4} {v.t_start_s:>12.4f} "
                             f"{v.t_end_s:>12.4f} {_num(d['worst']):>12}  {d['unit']}")
            if len(self.violations) > max_violations:
                lines.append(f"... and {len(self.violations) - max_violations} more "
                             "(all are in the JSON report)")
        return "\n".join(lines)


def _num(x: float) -> str:
    return f"{x:.4g}" if abs(x) >= 1e5 or (x != 0 and abs(x) < 1e-3) else f"{x:.3f}"


def _bound_text(k: str, m: dict) -> str:
    """The bound column of the table, from :meth:`Margin.to_dict` (the report's unit)."""
    b = m["bound"]
    if b is None:
        return "-"
    u = m["unit"] if m["unit"] != "1" else ""
    if k == "stroke_min":
        return f">= {b:g} {u}"
    if k == "stroke_max":
        return f"<= {b:g} {u}"
    if k == "singularity":
        return f"cond >= {b:g}"
    if k in ("tilt", "push_force", "total_power"):
        return f"<= {b:g} {u}"
    if k == "pull_force":
        return f">= {-b:g} {u}"
    return f"|.| <= {b:g} {u}"


"""Sizing: what a motion demands of each leg, by exact inversion and by the plan.

:func:`demands` measures one motion (upper and base states over time): for every limit of
:data:`SIZE_LIMITS` (named as in ``report.json``) the peak the motion reaches, the leg
and time it reaches it, the peak of each leg, and for the powers the RMS per leg and the
mean of the total.  :func:`size_problem` measures the reference by exact inversion (the
demand of the motion itself, whatever the limits) and the plan (what the planner makes of
it within them), and :func:`size_entries` sets them against the platform's limits: the
``size.json`` entries (:class:`SizeEntries`, one :class:`SizeEntry` per limit), each with
``required`` (exact inversion), ``planned``, ``limit``, ``unit``, ``leg`` and ``t_s``.

The results are SI (:data:`SI_UNITS`: m, rad, m/s, m/s^2, m/s^3, N, W; the conditioning
is dimensionless).  ``size.json`` and the table carry the report's units (:data:`SIZE_UNITS`:
mm, deg, mm/s, ...), applied in :meth:`SizeEntry.to_report` alone: its margins are
computed there from the converted peak and limit, so the file's numbers are those of a
computation in its units.  ``stroke_min`` is the lowest stroke reached (its limit 0) and
``singularity`` the lowest conditioning (its limit ``min_conditioning``): the other
limits bound a peak from above.  ``usage`` is the share of a limit used (1 at the
limit, above 1 beyond it): the peak over the limit; for the stroke the excursion from
mid-stroke over half the stroke; for the conditioning the guard over the lowest value.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Iterator

import numpy as np

if TYPE_CHECKING:
    from .pipeline import PlanResult

__all__ = ["SIZE_LIMITS", "SIZE_UNITS", "SI_UNITS", "Demand", "Demands", "demands", "SizeEntry",
           "SizeEntries", "size_entries", "size_problem", "SizeResult", "size_table",
           "binds_first", "limit_values", "usage_of"]

#: every limit sizing reports, in report.json's names and order
SIZE_LIMITS = ("stroke_max", "stroke_min", "psi", "gamma", "tilt", "speed", "accel", "jerk",
               "singularity", "push_force", "pull_force", "leg_power", "total_power")
#: each limit's unit in ``size.json`` and the factor from SI to it
SIZE_UNITS = {"stroke_max": ("mm", 1e3), "stroke_min": ("mm", 1e3),
              "psi": ("deg", 180 / math.pi), "gamma": ("deg", 180 / math.pi),
              "tilt": ("deg", 180 / math.pi), "speed": ("mm/s", 1e3),
              "accel": ("mm/s^2", 1e3), "jerk": ("mm/s^3", 1e3), "singularity": ("1", 1.0),
              "push_force": ("N", 1.0), "pull_force": ("N", 1.0), "leg_power": ("W", 1.0),
              "total_power": ("W", 1.0)}
#: each limit's SI unit: the unit of the results (:class:`Demand`, :class:`SizeEntry`)
SI_UNITS = {"stroke_max": "m", "stroke_min": "m", "psi": "rad", "gamma": "rad", "tilt": "rad",
            "speed": "m/s", "accel": "m/s^2", "jerk": "m/s^3", "singularity": "1",
            "push_force": "N", "pull_force": "N", "leg_power": "W", "total_power": "W"}
#: limits that bound a low value (the others bound a peak)
_LOWER = ("stroke_min", "singularity")


@dataclass(frozen=True)
class Demand:
    """One limit's demand over a motion, SI (:data:`SI_UNITS`): ``value`` the
    peak (the lowest value for ``stroke_min`` and ``singularity``), reached by ``leg``
    (1..6, None for a whole-platform quantity) at ``t_s``; ``per_leg`` (6,) each leg's
    peak (None for a whole-platform quantity); ``rms`` (6,) per leg (the leg power) and
    ``mean`` (the total power), else None."""

    value: float
    leg: int | None
    t_s: float
    per_leg: tuple[float, ...] | None = None
    rms: tuple[float, ...] | None = None
    mean: float | None = None


@dataclass(frozen=True)
class Demands:
    """Every limit's :class:`Demand` over one motion, one field per limit of
    :data:`SIZE_LIMITS` (``tilt`` None unless the hardware joint model checks it)."""

    stroke_max: Demand
    stroke_min: Demand
    psi: Demand
    gamma: Demand
    tilt: Demand | None
    speed: Demand
    accel: Demand
    jerk: Demand
    singularity: Demand
    push_force: Demand
    pull_force: Demand
    leg_power: Demand
    total_power: Demand

    def get(self, name: str) -> Demand | None:
        """The demand of limit ``name`` (None: not measured, or not a limit)."""
        return getattr(self, name) if name in SIZE_LIMITS else None


def _peak(name: str, t: np.ndarray, q: np.ndarray) -> Demand:
    """The demand of quantity ``q`` (N, 6) or (N,), SI, for limit ``name``."""
    q = np.asarray(q, float)
    per_leg = q.ndim == 2
    Q = q if per_leg else q[:, None]
    low = name in _LOWER
    Qf = np.where(np.isfinite(Q), Q, np.inf if low else -np.inf)
    k, j = np.unravel_index(int(np.argmin(Qf) if low else np.argmax(Qf)), Qf.shape)
    legs = Qf.min(axis=0) if low else Qf.max(axis=0)
    return Demand(value=float(Qf[k, j]), leg=int(j) + 1 if per_leg else None,
                  t_s=float(t[k]), per_leg=tuple(float(v) for v in legs) if per_leg else None)


def demands(kin, dynamics, t, upper, base, upper_rate, base_rate, upper_acc, base_acc,
            jerk: np.ndarray | None = None) -> Demands:
    """Every limit's :class:`Demand` over one motion (:class:`Demands`): upper and base poses, rates (d/dt
    of the pose vector) and accelerations (N, 6), SI, at times ``t`` (N,) s, through
    ``kin`` (:class:`~stewart_plan.kinematics.Kinematics`) and ``dynamics``
    (:class:`~stewart_plan.dynamics.Dynamics`).  ``jerk`` (N, 6) m/s^3: the leg jerk
    (default: the acceleration's differences over the samples, the last one repeated);
    ``tilt`` only under the hardware joint model."""
    t = np.asarray(t, float)
    legs = kin.inverse(upper, base, upper_rate, base_rate, upper_acc, base_acc)
    if jerk is None:
        jerk = np.zeros_like(legs.acceleration)
        if t.size > 1:
            jerk[:-1] = np.diff(legs.acceleration, axis=0) / np.diff(t)[:, None]
            jerk[-1] = jerk[-2]
    loads = dynamics.loads(upper, base, upper_rate, base_rate, upper_acc, base_acc)
    F, P = loads.force, loads.power
    total = loads.total_power
    q = {"stroke_max": legs.stroke, "stroke_min": legs.stroke, "psi": np.abs(legs.psi),
         "gamma": np.abs(legs.gamma), "speed": np.abs(legs.velocity),
         "accel": np.abs(legs.acceleration), "jerk": np.abs(jerk),
         "singularity": kin.conditioning_of(legs.jacobian_upper),
         "push_force": np.maximum(F, 0.0), "pull_force": np.maximum(-F, 0.0),
         "leg_power": np.abs(P), "total_power": total}
    if kin.platform.tilt_limit is not None:
        q["tilt"] = legs.tilt
    out = {name: _peak(name, t, q[name]) for name in SIZE_LIMITS if name in q}
    lp, tp = out["leg_power"], out["total_power"]
    out["leg_power"] = Demand(lp.value, lp.leg, lp.t_s, lp.per_leg,
                              rms=tuple(float(v) for v in np.sqrt(np.mean(P ** 2, axis=0))))
    out["total_power"] = Demand(tp.value, tp.leg, tp.t_s, mean=float(np.mean(total)))
    return Demands(**{"tilt": None, **out})


def limit_values(platform) -> dict[str, float | None]:
    """Each limit of :data:`SIZE_LIMITS`, SI (:data:`SI_UNITS`; None: the platform sets
    none)."""
    def opt(v):
        return None if v is None else float(v)
    return {"stroke_max": float(platform.stroke), "stroke_min": 0.0,
            "psi": float(platform.psi_limit), "gamma": float(platform.gamma_limit),
            "tilt": opt(platform.tilt_limit), "speed": float(platform.max_speed),
            "accel": float(platform.max_accel), "jerk": float(platform.max_jerk),
            "singularity": float(platform.min_conditioning),
            "push_force": opt(platform.max_push_force),
            "pull_force": opt(platform.max_pull_force),
            "leg_power": opt(platform.max_leg_power),
            "total_power": opt(platform.max_total_power)}


def _in_file_units(name: str, v: float | None) -> float | None:
    """A value of limit ``name``, SI, in its ``size.json`` unit (:data:`SIZE_UNITS`)."""
    return None if v is None else v * SIZE_UNITS[name][1]


def usage_of(name: str, value: float | None, limit: float | None,
             stroke: float) -> float | None:
    """The share of limit ``name`` a demand ``value`` uses (module docstring); None
    without a limit or a value.  ``value``, ``limit`` and, for the stroke limits, the
    platform's ``stroke`` in one unit (the share is dimensionless)."""
    if value is None or limit is None or not math.isfinite(value):
        return None
    half = stroke / 2
    if name == "stroke_max":
        return (value - half) / half
    if name == "stroke_min":
        return (half - value) / half
    if name == "singularity":
        return limit / value if value > 0 else math.inf
    return value / limit if limit > 0 else None


def _margin(name: str, value: float, limit: float | None) -> float | None:
    if limit is None or not math.isfinite(value):
        return None
    return value - limit if name in _LOWER else limit - value


@dataclass(frozen=True)
class SizeEntry:
    """One limit's line of ``size.json``, SI (the limit's :attr:`unit`, :data:`SI_UNITS`);
    :meth:`to_report` gives it in the file's unit (:data:`SIZE_UNITS`).

    ``name`` the limit (:data:`SIZE_LIMITS`); ``required`` the peak (lowest value for
    ``stroke_min`` and ``singularity``) by exact inversion, reached by ``leg`` (1..6, None
    for a whole-platform quantity) at ``t_s``; ``planned``, ``planned_leg``,
    ``planned_t_s`` the same of the plan (None without one); ``limit`` the platform's
    (None: not set); ``margin``/``planned_margin`` limit - peak, or lowest value - limit
    (negative: beyond it); ``usage``/``planned_usage`` the share of the limit used (module
    docstring); ``per_leg``/``planned_per_leg`` (6,) each leg's peak (None for a
    whole-platform quantity); ``rms``/``planned_rms`` (6,) the leg power's RMS per leg;
    ``mean``/``planned_mean`` the total power's mean (None for the other limits).
    ``usage`` is dimensionless, the same number as in the file (computed from the peak
    and limit in the file's unit, as the sweep records' ``required_<limit>``).
    """

    name: str
    required: float
    planned: float | None
    limit: float | None
    leg: int | None
    t_s: float
    planned_leg: int | None
    planned_t_s: float | None
    margin: float | None
    planned_margin: float | None
    usage: float | None
    planned_usage: float | None
    per_leg: tuple[float, ...] | None = None
    planned_per_leg: tuple[float, ...] | None = None
    rms: tuple[float, ...] | None = None
    planned_rms: tuple[float, ...] | None = None
    mean: float | None = None
    planned_mean: float | None = None

    @property
    def unit(self) -> str:
        """The SI unit of the entry's values (:data:`SI_UNITS`)."""
        return SI_UNITS[self.name]

    def to_report(self) -> dict:
        """The entry as ``size.json`` holds it, in the file's unit (:data:`SIZE_UNITS`;
        ``per_leg``, ``rms`` and ``mean`` each a ``{"required", "planned"}`` pair).  The
        margins are those of the converted peak and limit."""
        n = self.name

        def f(v):
            return _in_file_units(n, v)

        def fs(v):
            return None if v is None else [f(x) for x in v]
        req, pl, lim = f(self.required), f(self.planned), f(self.limit)
        out = {"required": req, "planned": pl, "limit": lim, "unit": SIZE_UNITS[n][0],
               "leg": self.leg, "t_s": self.t_s, "planned_leg": self.planned_leg,
               "planned_t_s": self.planned_t_s, "margin": _margin(n, req, lim),
               "planned_margin": None if pl is None else _margin(n, pl, lim),
               "usage": self.usage, "planned_usage": self.planned_usage}
        for k in ("per_leg", "rms"):
            v, p = getattr(self, k), getattr(self, f"planned_{k}")
            if v is not None:
                out[k] = {"required": fs(v), "planned": fs(p)}
        if self.mean is not None:
            out["mean"] = {"required": f(self.mean), "planned": f(self.planned_mean)}
        return out


@dataclass(frozen=True)
class SizeEntries:
    """The :class:`SizeEntry` of every limit measured, in :data:`SIZE_LIMITS` order;
    iterating gives the entries, ``entries["speed"]`` (or :meth:`get`) one by name."""

    entries: tuple[SizeEntry, ...]

    def __iter__(self) -> Iterator[SizeEntry]:
        return iter(self.entries)

    def __len__(self) -> int:
        return len(self.entries)

    def __contains__(self, name: object) -> bool:
        return any(e.name == name for e in self.entries)

    def __getitem__(self, name: str) -> SizeEntry:
        e = self.get(name)
        if e is None:
            raise KeyError(name)
        return e

    def get(self, name: str) -> SizeEntry | None:
        """The entry of limit ``name``, None when it was not measured."""
        return next((e for e in self.entries if e.name == name), None)

    @property
    def names(self) -> tuple[str, ...]:
        """The limits measured, in order."""
        return tuple(e.name for e in self.entries)

    def to_report(self) -> dict:
        """``size.json``'s ``limits``: {limit: :meth:`SizeEntry.to_report`}."""
        return {e.name: e.to_report() for e in self.entries}


def size_entries(platform, required: Demands, planned: Demands | None) -> SizeEntries:
    """The ``size.json`` entries: per limit the demand by exact inversion (``required``)
    and by the plan (``planned``; None without a plan) against the platform's limit
    (:class:`SizeEntry`)."""
    lim = limit_values(platform)
    stroke = _in_file_units("stroke_max", lim["stroke_max"])
    out = []
    for name in SIZE_LIMITS:
        r = required.get(name)
        if r is None:
            continue
        p = None if planned is None else planned.get(name)
        # the share, dimensionless, from the file's numbers: size.json and the sweep
        # records carry it bit for bit
        lim_f = _in_file_units(name, lim[name])
        out.append(SizeEntry(
            name=name, required=r.value,
            planned=None if p is None else p.value, limit=lim[name], leg=r.leg, t_s=r.t_s,
            planned_leg=None if p is None else p.leg,
            planned_t_s=None if p is None else p.t_s,
            margin=_margin(name, r.value, lim[name]),
            planned_margin=None if p is None else _margin(name, p.value, lim[name]),
            usage=usage_of(name, _in_file_units(name, r.value), lim_f, stroke),
            planned_usage=None if p is None else usage_of(name, _in_file_units(name, p.value),
                                                          lim_f, stroke),
            per_leg=r.per_leg, planned_per_leg=None if p is None else p.per_leg,
            rms=r.rms, planned_rms=None if p is None else p.rms,
            mean=r.mean, planned_mean=None if p is None else p.mean))
    return SizeEntries(tuple(out))


def binds_first(entries: SizeEntries, key: str = "usage") -> str | None:
    """The limit whose demand uses the largest share of it (``key`` "usage": by exact
    inversion; "planned_usage": by the plan), or None when no limit is set."""
    best, name = -math.inf, None
    for e in entries:
        u = getattr(e, key)
        if u is not None and u > best:
            best, name = u, e.name
    return name


@dataclass(frozen=True)
class SizeResult:
    """A problem's sizing: ``entries`` (:func:`size_entries`), ``result`` the plan's
    (:class:`~stewart_plan.pipeline.PlanResult`), and the :class:`Demands` of the
    reference by exact inversion (``required``) and of the plan (``planned``)."""

    entries: SizeEntries
    result: PlanResult
    required: Demands
    planned: Demands

    @property
    def exit_code(self) -> int:
        """The plan's: 0 when it meets the reference within every limit, 1 otherwise."""
        return self.result.exit_code

    def to_dict(self) -> dict:
        pr = self.result
        plan = pr.plan
        pl = pr.problem.platform
        return {"problem": pr.problem.source or pr.problem.name, "platform": pl.name,
                "payload": pr.problem.payload.to_dict(), "duration_s": float(plan.t[-1] -
                                                                               plan.t[0]),
                "binds_first": binds_first(self.entries),
                "binds_first_planned": binds_first(self.entries, "planned_usage"),
                "plan": {"status": plan.solver.text, "feasible": bool(pr.check.feasible),
                         "exit_code": int(pr.exit_code)},
                "limits": self.entries.to_report()}


def size_problem(problem, kin=None, progress: bool = False) -> SizeResult:
    """Size ``problem``: the demand of its reference by exact inversion over its base,
    and that of its plan (:func:`~stewart_plan.pipeline.plan_problem`)."""
    from .dynamics import Dynamics
    from .kinematics import Kinematics
    from .pipeline import plan_problem
    kin = kin or Kinematics(problem.platform)
    dyn = Dynamics(problem.platform, problem.payload, problem.gravity)
    pr = plan_problem(problem, kin, with_baseline=False, progress=progress)
    plan = pr.plan
    ref = problem.reference(problem.base_trajectory())
    req = demands(kin, dyn, plan.t, ref.pose, plan.base, ref.rate, plan.base_rate, ref.acc,
                  plan.base_acc)
    got = demands(kin, dyn, plan.t, plan.upper, plan.base, plan.upper_rate, plan.base_rate,
                  plan.upper_acc, plan.base_acc, jerk=plan.leg_jerk)
    return SizeResult(size_entries(problem.platform, req, got), pr, req, got)


def _fmt(v) -> str:
    if v is None:
        return "-"
    if not math.isfinite(v):
        return str(v)
    return f"{v:.4g}"


def size_table(entries: SizeEntries) -> str:
    """The entries as a text table (one line per limit), in the file's units
    (:meth:`SizeEntry.to_report`)."""
    head = (f"{'limit':<12} {'unit':<7} {'required':>10} {'planned':>10} {'limit':>10} "
            f"{'margin':>10} {'usage':>7} {'leg':>4} {'t_s':>8}")
    lines = [head, "-" * len(head)]
    for e in entries:
        d = e.to_report()
        u = d["usage"]
        lines.append(f"{e.name:<12} {d['unit']:<7} {_fmt(d['required']):>10} "
                     f"{_fmt(d['planned']):>10} {_fmt(d['limit']):>10} "
                     f"{_fmt(d['margin']):>10} "
                     f"{'-' if u is None else f'{100 * u:.0f} %':>7} "
                     f"{'-' if e.leg is None else e.leg:>4} {e.t_s:>8.3f}")
    lp, tp = entries.get("leg_power"), entries.get("total_power")
    if lp is not None and tp is not None:
        lines.append("leg power RMS (W, exact inversion): "
                     + ", ".join(f"{v:.4g}" for v in lp.to_report()["rms"]["required"])
                     + f"; total power mean {tp.to_report()['mean']['required']:.4g} W")
    return "\n".join(lines)

"""The planner's settings (:class:`PlannerOptions`), SI, with the problem-file keys."""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from ..keys import PLANNER
from .settings import KnownFutureSettings, SQPSettings

__all__ = ["PlannerOptions", "GRAVITY"]

#: standard gravity, m/s^2, along world -z (the ``[environment] gravity_m_s2`` default)
GRAVITY = 9.80665


@dataclass(frozen=True)
class PlannerOptions:
    """Planner settings (SI; problem-file keys in brackets, see the README).

    dt:            knot period, s [``dt_s``]: the grid of a problem's knots
                   (``Problem.knot_times``); :func:`~.attempts.plan_motion` plans on
                   the reference's own times and does not read it
    weights:       per-DOF weight on the deviation, per mm (x, y, z) and per deg
                   (rx, ry, rz) [``weights``]
    jerk_weight:   tau in s: a deviation jerk of J mm/s^3 costs like J*tau^3 mm
                   [``jerk_weight_s``]
    stroke_margin: m kept from both stroke ends [``stroke_margin_mm``]
    joint_margin:  rad kept from the joint limits [``joint_margin_deg``]
    speed_margin, accel_margin, jerk_margin: fractions of the actuator limits kept
                   free [``speed_margin``, ``accel_margin``, ``jerk_margin``]
    singularity_margin: fraction above ``min_conditioning`` kept by the smooth
                   singularity guard [``singularity_margin``]
    force_margin, power_margin: fractions of the push and pull force limits, and of
                   the leg and total power limits, kept free [``force_margin``,
                   ``power_margin``]
    payload:       the :class:`~stewart_plan.dynamics.Payload` the legs carry, or None
                   (the legs' own masses alone); with a force or power limit on the
                   platform, the planner keeps it (Python only: the problem file's
                   ``[payload]``); ``gravity``: m/s^2 along world -z
                   (``[environment] gravity_m_s2``); ``force_rows``: False builds no
                   force rows (:func:`.attempts.plan_motion` solves without them where
                   exact inversion stays far from the force limits, then checks the plan)
    windows:       optimise only around the places where exact inversion breaks a
                   limit [``windows``]; ``buffer``: s of transition on each side
                   [``buffer_s``]
    horizon, step: receding-horizon window and step, s; 0 = single shot
                   [``horizon_s``, ``step_s``]
    control_interval: s over which the deviation's jerk is constant (the spline's
                   control interval), rounded to whole knots; 0 = one knot
                   [``control_interval_s``].  30 ms gives the benchmark's residual to 4
                   digits at 1.5x the speed of one per knot; where coarse intervals
                   react too late (a limit met a few knots into the horizon) the
                   planner plans again with one control point per knot
    control_every: knots per control interval; overrides ``control_interval`` when
                   > 0 (1 = the jerk constant between knots) [``control_every``]
    coarse_start:  the SQP first solves on one knot per control interval (a free start
                   first on a spline of twice the interval, every 2m-th knot), then on
                   every knot from that plan [``coarse_start``] (hard cases: about half
                   the work; an easy one goes to every knot after one coarse step)
    dead_band:     (6,) the tolerance spec, m (x, y, z) and rad (rx, ry, rz): a deviation
                   within it costs nothing, beyond it costs from its edge (``[spec]``;
                   zeros: exact, the plain quadratic cost)
    tool_point:    (3,) m in {U} or None: the deviation cost and its dead band act at
                   this point of the upper platform (to first order in the rotation's
                   deviation, :func:`stewart_plan.tool_point.lever_map`); set from the
                   reference's ``tool_point`` by :func:`~.attempts.plan_motion`
    sqp:           :class:`~.settings.SQPSettings`, how the SQP searches (Python only)
    known_future:  :class:`~.settings.KnownFutureSettings`, the known-future MPC of last
                   resort (Python only)
    """

    # the problem-file keys' fields: defaults as declared (stewart_plan.keys.PLANNER)
    dt: float = PLANNER["dt_s"].default
    weights: tuple[float, ...] = PLANNER["weights"].default
    jerk_weight: float = PLANNER["jerk_weight_s"].default
    stroke_margin: float = PLANNER["stroke_margin_mm"].default
    joint_margin: float = PLANNER["joint_margin_deg"].default
    speed_margin: float = PLANNER["speed_margin"].default
    accel_margin: float = PLANNER["accel_margin"].default
    jerk_margin: float = PLANNER["jerk_margin"].default
    singularity_margin: float = PLANNER["singularity_margin"].default
    force_margin: float = PLANNER["force_margin"].default
    power_margin: float = PLANNER["power_margin"].default
    windows: bool = PLANNER["windows"].default
    buffer: float = PLANNER["buffer_s"].default
    horizon: float = PLANNER["horizon_s"].default
    step: float = PLANNER["step_s"].default
    control_interval: float = PLANNER["control_interval_s"].default
    control_every: int = PLANNER["control_every"].default
    coarse_start: bool = PLANNER["coarse_start"].default
    solver: str = PLANNER["solver"].default
    ipopt_fallback: bool = True
    max_iter: int = PLANNER["max_iter"].default
    tol: float = 1e-8
    active_threshold: float = 1.0
    all_rows_below: int = 400
    max_rounds: int = 8
    progress: bool = False
    dead_band: tuple[float, ...] = (0.0,) * 6
    tool_point: tuple[float, ...] | None = None
    payload: Any = None
    gravity: float = GRAVITY
    force_rows: bool = True
    sqp: SQPSettings = SQPSettings()
    known_future: KnownFutureSettings = KnownFutureSettings()

    def scaled_margins(self, scale: float) -> "PlannerOptions":
        """The same options with every margin times ``scale`` (0: the limits themselves,
        what "keeps every limit" means; 0.5: the row-generation test)."""
        return replace(self, stroke_margin=self.stroke_margin * scale,
                       joint_margin=self.joint_margin * scale,
                       speed_margin=self.speed_margin * scale,
                       accel_margin=self.accel_margin * scale,
                       jerk_margin=self.jerk_margin * scale,
                       singularity_margin=self.singularity_margin * scale,
                       force_margin=self.force_margin * scale,
                       power_margin=self.power_margin * scale)

    def knots_per_interval(self, dt: float) -> int:
        """Knots per control interval: ``control_every``, else ``control_interval`` / dt
        (``dt`` the knot period, s)."""
        if self.control_every:
            return self.control_every
        if self.control_interval > 0:
            return max(1, int(round(self.control_interval / dt)))
        return 1


#: the fractions of :class:`PlannerOptions`, each in [0, 1)
_FRACTIONS = ("speed_margin", "accel_margin", "jerk_margin", "singularity_margin",
              "force_margin", "power_margin")
#: its lengths, angles and times, each >= 0 (m, rad, s)
_NON_NEGATIVE = ("jerk_weight", "stroke_margin", "joint_margin", "buffer", "horizon", "step",
                 "control_interval")


def check_options(opts: PlannerOptions, platform, source=None) -> None:
    """Options built in Python checked as a problem file's ``[planner]`` is (the same
    bounds, SI): a StewartInputError naming the field, never a plan that ignores it.
    ``platform``: the :class:`~stewart_plan.geometry.Platform` planned (its stroke)."""
    import math

    import numpy as np

    from ..errors import input_error

    def number(name):
        v = getattr(opts, name)
        try:
            x = float(v)
        except (TypeError, ValueError):
            x = math.nan
        if isinstance(v, (bool, str)) or not math.isfinite(x):
            raise input_error(f"expected a finite number, got {v!r}", source,
                              key=f"options.{name}")
        return x

    try:
        w = np.asarray(opts.weights, float)
    except (TypeError, ValueError):
        w = np.full(1, np.nan)
    if w.shape != (6,) or not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
        raise input_error(f"expected 6 weights (x, y, z, rx, ry, rz) >= 0, not all zero, got "
                          f"{opts.weights!r}", source, key="options.weights")
    for name in _NON_NEGATIVE:
        if number(name) < 0:
            raise input_error(f"expected a value >= 0 (SI), got {getattr(opts, name)!r}",
                              source, key=f"options.{name}")
    for name in _FRACTIONS:
        if not 0 <= number(name) < 1:
            raise input_error(f"expected a fraction in [0, 1), got {getattr(opts, name)!r}",
                              source, key=f"options.{name}")
    if not number("max_iter") >= 1:
        raise input_error(f"expected at least 1 iteration, got {opts.max_iter!r}", source,
                          key="options.max_iter")
    if 2 * opts.stroke_margin >= platform.stroke:
        raise input_error(f"a stroke of {platform.stroke:g} m leaves nothing inside the "
                          f"stroke margins of {opts.stroke_margin:g} m at each end (options "
                          "are SI: m)", source, key="options.stroke_margin")

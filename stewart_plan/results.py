"""The parts of a plan's and a run's result that are not arrays: typed, SI, and their
``report.json`` form.

:class:`Transition` the move from a start off the reference onto it; :class:`Tracking`
whether the setpoints follow the plan; :class:`StepTimes` how long each step took.
Each ``to_report`` gives the keys and file units ``report.json`` holds.
"""
from __future__ import annotations

from dataclasses import dataclass

from .files import POSE_DOFS
from .planner.reference import SI_TO_FILE, ResidualStats

__all__ = ["Transition", "Tracking", "StepTimes"]


@dataclass(frozen=True)
class Transition:
    """The plan's move onto the reference after a start off it.

    ``start`` how the initial state was chosen (``"home"`` or ``"optimized"``);
    ``t_start_s``/``t_end_s`` its first and last knot time (s); ``counted_as_partial``
    whether the plan's residual (and so "compensated") includes it (after an optimized
    start) or follows it (after a start from home); ``residual`` over the transition.
    """

    start: str
    t_start_s: float
    t_end_s: float
    counted_as_partial: bool
    residual: ResidualStats

    def to_report(self) -> dict:
        """``report.json``'s ``transition``."""
        return {"from": self.start, "t_start_s": self.t_start_s, "t_end_s": self.t_end_s,
                "counted_as_partial": self.counted_as_partial,
                "residual": self.residual.to_report()}


@dataclass(frozen=True)
class Tracking:
    """Do the setpoints follow the plan?

    ``follows_plan`` the strokes at every knot are within ``stroke_tolerance`` of the
    plan's and ruckig reaches every knot at most ``lateness_tolerance_s`` late;
    ``max_stroke_error`` the largest |stroke - planned stroke| at a knot (m), at the knot
    time ``worst_knot_t_s``; ``max_lateness_s`` ruckig's largest lateness (s) and
    ``late_knots`` how many knots it reaches late; ``pose_error_max`` (6,) the largest
    |upper pose of the setpoints - the plan's| per DOF at the controller rate (m, rad).
    """

    follows_plan: bool
    max_stroke_error: float
    worst_knot_t_s: float
    max_lateness_s: float
    late_knots: int
    pose_error_max: tuple[float, ...]
    stroke_tolerance: float
    lateness_tolerance_s: float

    def to_report(self) -> dict:
        """``report.json``'s ``setpoints.tracking`` (mm and deg)."""
        return {
            "follows_plan": self.follows_plan,
            "max_stroke_error_mm": float(self.max_stroke_error * 1e3),
            "worst_knot_t_s": self.worst_knot_t_s,
            "max_lateness_s": self.max_lateness_s,
            "late_knots": self.late_knots,
            "pose_error_max": {f"{d}_{'mm' if j < 3 else 'deg'}":
                               float(self.pose_error_max[j] * SI_TO_FILE[j])
                               for j, d in enumerate(POSE_DOFS)},
            "tolerance": {"stroke_mm": self.stroke_tolerance * 1e3,
                          "lateness_s": self.lateness_tolerance_s},
        }


@dataclass(frozen=True)
class StepTimes:
    """Wall time of each step of a job (s); None for a step that did not run."""

    plan_s: float
    check_s: float | None = None
    smooth_s: float | None = None
    export_s: float | None = None
    figures_s: float | None = None

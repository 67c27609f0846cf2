"""The parts of a plan's and a run's result that are not arrays: typed, SI, and their
``report.json`` form.

:class:`Transition` the move from a start off the reference onto it; :class:`Tracking`
whether the setpoints follow the plan; :class:`StepTimes` how long each step took;
:class:`RunFiles` the files a run wrote; :class:`SmoothResult` what smoothing a plan
file gave.
Each ``to_report`` gives the keys and file units ``report.json`` holds.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING

from .files import POSE_DOFS
from .planner.reference import SI_TO_FILE, ResidualStats

if TYPE_CHECKING:
    from .feasibility import FeasibilityReport
    from .smoothing import Setpoints

__all__ = ["Transition", "Tracking", "StepTimes", "RunFiles", "SmoothResult"]


@dataclass(frozen=True)
class Transition:
    """The plan's move onto the reference after a start off it.

    ``start`` how the initial state was chosen (``"home"`` or ``"optimized"``);
    ``t_start_s``/``t_end_s`` its first and last knot time (s); ``counted_as_partial``
    whether the plan's residual (and so "compensated") includes it (after an optimized
    start, or a start from home that never reaches the reference) or follows it (after a
    start from home); ``residual`` over the transition.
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


@dataclass(frozen=True)
class RunFiles:
    """The files a run wrote, each its path, or None when it was not written.

    ``plan_csv``/``report_json`` the plan and the report (always, once the input is
    good); ``setpoints_csv``/``setpoints_json``/``setpoints_npz``/``setpoints_h`` the
    exported setpoints in the formats asked for (all None when the export was refused);
    ``base_png``/``residual_png``/``snapshot_png`` the plan's figures and
    ``leg_figures`` the leg-quantity figures of the plan (``plan_*.png``) and of the
    setpoints (``setpoints_*.png``), empty without figures.
    """

    plan_csv: Path | None = None
    report_json: Path | None = None
    setpoints_csv: Path | None = None
    setpoints_json: Path | None = None
    setpoints_npz: Path | None = None
    setpoints_h: Path | None = None
    base_png: Path | None = None
    residual_png: Path | None = None
    snapshot_png: Path | None = None
    leg_figures: tuple[Path, ...] = ()

    @property
    def setpoints_exported(self) -> bool:
        """Some setpoint file was written (False: the export was refused)."""
        return any(getattr(self, f"setpoints_{f}") is not None for f in _SETPOINT_FORMATS)

    @property
    def figures(self) -> tuple[Path, ...]:
        """The PNG figures written."""
        return tuple(p for p in (self.base_png, self.residual_png, self.snapshot_png)
                     if p is not None) + self.leg_figures

    def __iter__(self):
        """The names of the files written (as :meth:`items` gives them)."""
        return iter([n for n, _ in self.items()])

    def items(self) -> tuple[tuple[str, Path], ...]:
        """(file name, path) of each file written: setpoints, plan, report, figures."""
        named = [(f"setpoints.{f}", getattr(self, f"setpoints_{f}")) for f in _SETPOINT_FORMATS]
        named += [("plan.csv", self.plan_csv), ("report.json", self.report_json)]
        return tuple((n, p) for n, p in named if p is not None) + \
            tuple((Path(p).name, p) for p in self.figures)

    @classmethod
    def written(cls, plan: Mapping[str, Path], setpoints: Mapping[str, Path] | None = None,
                figures: Mapping[str, Path] | None = None) -> RunFiles:
        """The files of ``plan`` (:func:`~stewart_plan.pipeline.write_plan`'s file name ->
        path), ``setpoints`` (:func:`~stewart_plan.export.write_setpoints`' format ->
        path) and ``figures`` (:func:`~stewart_plan.pipeline.make_figures`' file name ->
        path)."""
        figs = dict(figures or {})
        named = {n: figs.pop(n, None) for n in ("base.png", "residual.png", "snapshot.png")}
        return cls(plan_csv=plan.get("plan.csv"), report_json=plan.get("report.json"),
                   **{f"setpoints_{f}": p for f, p in (setpoints or {}).items()},
                   base_png=named["base.png"], residual_png=named["residual.png"],
                   snapshot_png=named["snapshot.png"], leg_figures=tuple(figs.values()))

    def in_folder(self, folder: Path) -> RunFiles:
        """The same files in ``folder`` (a staged run's, once committed)."""
        def moved(p):
            return None if p is None else Path(folder) / Path(p).name
        return RunFiles(**{f.name: moved(getattr(self, f.name)) for f in fields(self)
                           if f.name != "leg_figures"},
                        leg_figures=tuple(moved(p) for p in self.leg_figures))


_SETPOINT_FORMATS = ("csv", "json", "npz", "h")


@dataclass(frozen=True)
class SmoothResult:
    """What smoothing a plan file gave (:func:`~stewart_plan.plan_file.smooth_plan_file`,
    ``stewart-plan smooth``).

    ``check`` the setpoints' check (the plan's own when ruckig cannot reach a knot);
    ``setpoints`` the ruckig setpoints (None then, and ``unreachable`` names the knot);
    ``files`` what was written (``report_json`` and the setpoint files); ``exported``
    the setpoints were exported (False: refused, or none were made).
    """

    check: FeasibilityReport
    setpoints: Setpoints | None
    files: RunFiles
    exported: bool
    unreachable: str | None = None

    @property
    def exit_code(self) -> int:
        """0: the setpoints keep every limit and were exported; 1 otherwise."""
        return 0 if (self.check.feasible and self.exported) else 1

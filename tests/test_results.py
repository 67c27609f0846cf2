"""The typed results: residual statistics in SI and their report.json form."""
import dataclasses
import math

import numpy as np
import pytest

from stewart_plan.bem.hydrostatics import Hydrostatics
from stewart_plan.geometry import DEG
from stewart_plan.planner import residual_stats
from stewart_plan.planner.reference import DofResidual, ResidualStats


def _series():
    t = np.linspace(0.0, 1.0, 11)
    r = np.zeros((11, 6))
    r[3:6, 2] = [2e-3, -5e-3, 1e-3]        # z: out of tolerance on knots 3..5, worst -5 mm
    r[8, 2] = 4e-3                          # and again at knot 8
    r[:, 4] = 0.5 * DEG                     # ry: everywhere 0.5 deg
    r[:, 0] = 1e-7                          # x: within the 1e-6 m tolerance
    return t, r


def test_residual_stats_are_si_against_direct_formulas():
    t, r = _series()
    s = residual_stats(t, r)
    assert isinstance(s, ResidualStats)
    assert [d.dof for d in s.dofs] == ["x", "y", "z", "rx", "ry", "rz"]
    z = s.z
    assert z.rms == pytest.approx(math.sqrt((4 + 25 + 1 + 16) * 1e-6 / 11), rel=1e-12)
    assert z.max == pytest.approx(5e-3, rel=1e-12)
    assert z.partial
    assert z.intervals == ((t[3], t[5], -5e-3), (t[8], t[8], 4e-3))
    assert s.ry.rms == pytest.approx(0.5 * DEG) and s.ry.partial
    assert s.ry.intervals == ((0.0, 1.0, pytest.approx(0.5 * DEG)),)
    assert not s.x.partial and s.x.max == pytest.approx(1e-7)
    assert s.partial
    # a looser tolerance spec on z clears z but not ry
    spec = np.array([0, 0, 6e-3, 0, 0, 0])
    assert not residual_stats(t, r, spec=spec).z.partial
    assert residual_stats(t, r, spec=spec).partial


def test_residual_report_is_file_units():
    t, r = _series()
    rep = residual_stats(t, r).to_report()
    assert list(rep) == ["x_mm", "y_mm", "z_mm", "rx_deg", "ry_deg", "rz_deg"]
    assert rep["z_mm"]["max"] == pytest.approx(5.0)
    assert rep["z_mm"]["intervals"] == [[t[3], t[5], pytest.approx(-5.0)],
                                        [t[8], t[8], pytest.approx(4.0)]]
    assert rep["ry_deg"]["rms"] == pytest.approx(0.5)
    assert rep["x_mm"] == {"rms": pytest.approx(1e-4), "max": pytest.approx(1e-4),
                           "partial": False, "intervals": []}
    part = residual_stats(t, r).partial_intervals()
    assert [(p["dof"], p["t_start_s"]) for p in part] == [("z_mm", t[3]), ("z_mm", t[8]),
                                                          ("ry_deg", 0.0)]
    assert part[0]["worst"] == pytest.approx(-5.0)


def test_residual_stats_are_frozen_and_ordered():
    t, r = _series()
    s = residual_stats(t, r)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.z.rms = 0.0
    with pytest.raises(ValueError):
        ResidualStats(tuple(reversed(s.dofs)))
    with pytest.raises(TypeError):
        s["z_mm"]                               # not a mapping: attributes, SI
    assert DofResidual("rz", 0.0, 0.0, False).key == "rz_deg"


def test_a_reference_is_a_validated_trajectory():
    from stewart_plan.errors import StewartInputError
    from stewart_plan.motion import Trajectory
    from stewart_plan.planner import Reference, hold_reference
    t = np.linspace(0.0, 0.1, 6)
    ref = hold_reference(t, [0, 0, 0.5, 0, 0, 0])
    assert isinstance(ref, Trajectory)
    w = ref.window(slice(1, 6, 2))
    assert isinstance(w, Reference) and np.array_equal(w.t, t[1::2])
    assert np.array_equal(w.state(0), np.r_[ref.pose[1], ref.rate[1], ref.acc[1]])
    with pytest.raises(ValueError):          # read-only, as any trajectory
        ref.pose[0, 0] = 1.0
    bad = ref.pose.copy()
    bad[2, 1] = np.nan
    with pytest.raises(StewartInputError, match="sample 2"):
        Reference(t, bad, ref.rate, ref.acc)


# --------------------------------------------------------------------------- typed results

def _result_types():
    from stewart_plan import feasibility, operability, pipeline, results, sizing, smoothing, spec
    from stewart_plan.bem import solve as bem_solve
    from stewart_plan.control import simulate
    from stewart_plan.dynamics import LegLoads
    from stewart_plan.kinematics import LegStates
    from stewart_plan.planner import plan, stats
    from stewart_plan.planner.baseline import Baseline
    from stewart_plan.workspace import regions
    return (pipeline.PlanResult, pipeline.RunResult, simulate.SimResult, simulate.SimChecks,
            simulate.Comparison, simulate.TickTiming, simulate.TickCounts, plan.Plan,
            stats.SolverStats, stats.InitialState, stats.CoarseSolve, stats.CoarseTotal,
            stats.MPCStepStats, results.RunFiles, results.SmoothResult, results.Tracking,
            results.Transition,
            results.StepTimes, smoothing.Setpoints, smoothing.SmoothingSummary,
            smoothing.MoveSummary, feasibility.FeasibilityReport, feasibility.Margins,
            feasibility.Margin, feasibility.Violation, feasibility.LegTrajectory,
            ResidualStats, DofResidual, sizing.SizeResult, sizing.SizeEntries,
            sizing.SizeEntry, sizing.Demands, sizing.Demand, operability.SweepResult,
            operability.SweepRecord, operability.SweepFiles, operability.OperabilitySummary,
            operability.BestHeading, operability.ScatterCoverage, spec.WithinSpec,
            bem_solve.RAOResult, bem_solve.NaturalPeriods, bem_solve.Hydrodynamics,
            Hydrostatics, regions.XYRegion, regions.LimitMasks, regions.OrientationRegion,
            LegStates, LegLoads, Baseline)


#: words that mark a field as untyped: a container of anything, or anything at all
_UNTYPED = ("dict", "list", "Mapping", "object", "Any")


def _untyped_fields(cls) -> list[tuple[str, str]]:
    """The fields of dataclass ``cls`` whose declared type names a word of _UNTYPED."""
    return [(f.name, str(f.type)) for f in dataclasses.fields(cls)
            if any(w in str(f.type) for w in _UNTYPED)]


@pytest.mark.parametrize("cls", _result_types(), ids=lambda c: c.__name__)
def test_results_are_frozen_with_typed_fields(cls):
    """Every result a user gets is a frozen dataclass whose fields name their types: no
    dict, list, Mapping, object or Any (a report's JSON form comes from its methods)."""
    assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen, cls
    untyped = _untyped_fields(cls)
    assert not untyped, untyped


def test_the_typed_fields_check_finds_each_untyped_field():
    """The check above fails on a field of each untyped kind, also inside a union or a
    tuple, and passes the typed forms the results use."""
    from typing import Any, Mapping

    @dataclasses.dataclass(frozen=True)
    class Loose:
        a: dict
        b: "list[float]"
        c: Mapping
        d: object
        e: Any
        f: "tuple[dict[str, float], ...] | None"
        ok: "tuple[tuple[str, float], ...] | None"
        fine: float = 0.0

    assert [n for n, _ in _untyped_fields(Loose)] == ["a", "b", "c", "d", "e", "f"]


def test_the_results_of_the_three_jobs_have_an_exit_code_property():
    from stewart_plan import PlanResult, RunResult, SimResult
    for cls in (PlanResult, RunResult, SimResult):
        assert isinstance(cls.__dict__.get("exit_code"), property), cls

"""stewart_plan: motion compensation for 6-UPS Stewart platforms whose base moves.

Public API (SI units everywhere: m, rad, s)::

    from stewart_plan import Platform, Kinematics
    kin = Kinematics(Platform.paper())
    legs = kin.inverse(upper_poses, lower_poses, upper_rates, lower_rates)

Every name of :data:`__all__` is importable from here; each is the object of the module
that defines it (listed in ``_LAZY``), imported on first use.
"""
from .errors import SolverError, StewartInputError

__version__ = "0.1.0"

#: name -> the module (relative to this package) that defines it
_LAZY = {
    # the platform and its kinematics
    "Platform": "geometry",
    "Kinematics": "kinematics",
    "LegStates": "kinematics",
    # its dynamics: payload, leg forces and powers
    "Payload": "payload",
    "Dynamics": "dynamics",
    "LegLoads": "dynamics",
    # base motions
    "Sines": "motion",
    "SeaState": "motion",
    "RecordedMotion": "motion",
    "Trajectory": "motion",
    # planning
    "PlannerOptions": "planner",
    "Reference": "planner",
    "hold_reference": "planner",
    "path_reference": "planner",
    "plan_motion": "planner",
    "Plan": "planner",
    "SolverStats": "planner",
    "SolverStatus": "status",
    # smoothing, checking, exporting
    "KnotStates": "smoothing",
    "Setpoints": "smoothing",
    "smooth": "smoothing",
    "check_poses": "feasibility",
    "check_setpoints": "feasibility",
    "check_csv": "feasibility",
    "FeasibilityReport": "feasibility",
    "write_setpoints": "export",
    "ExportRefused": "export",
    # problem files and the whole run
    "Problem": "problem",
    "load_problem": "problem",
    "parse_problem": "problem",
    "plan_problem": "pipeline",
    "run_problem": "pipeline",
    "PlanResult": "pipeline",
    "RunResult": "pipeline",
    # the causal controller's closed loop
    "SimResult": "control.simulate",
}

__all__ = ["StewartInputError", "SolverError", *_LAZY]


def __getattr__(name):
    # numpy and casadi are imported on first use, not by `import stewart_plan`: the
    # command line installs its SIGINT/SIGTERM handling before the heavy imports
    if name in _LAZY:
        import importlib
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'stewart_plan' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))

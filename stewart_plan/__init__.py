"""stewart_plan: motion compensation for 6-UPS Stewart platforms whose base moves.

Public API (SI units everywhere: m, rad, s)::

    from stewart_plan import Platform, Kinematics
    kin = Kinematics(Platform.paper())
    legs = kin.inverse(upper_poses, lower_poses, upper_rates, lower_rates)
"""
from .errors import SolverError, StewartInputError

__all__ = ["Platform", "Kinematics", "LegStates", "StewartInputError", "SolverError"]
__version__ = "0.1.0"

_LAZY = {"Platform": "geometry", "Kinematics": "kinematics", "LegStates": "kinematics"}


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
    return sorted(list(globals()) + list(_LAZY))

"""stewart_plan: motion compensation for 6-UPS Stewart platforms whose base moves.

Public API (SI units everywhere: m, rad, s)::

    from stewart_plan import Platform, Kinematics
    kin = Kinematics(Platform.paper())
    legs = kin.inverse(upper_poses, lower_poses, upper_rates, lower_rates)
"""
from .errors import SolverError, StewartInputError
from .geometry import Platform
from .kinematics import Kinematics, LegStates

__all__ = ["Platform", "Kinematics", "LegStates", "StewartInputError", "SolverError"]
__version__ = "0.1.0"

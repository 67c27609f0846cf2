"""Motion-compensation planning: an optimal, limit-respecting upper-platform trajectory.

The decision is the deviation of the upper world pose from its reference, a cubic
B-spline whose control points are optimised where exact inversion would break a limit;
the whole problem (variables, cost, every constraint row with its margins, and how the
solvers treat it) is stated in :mod:`stewart_plan.planner.transcription`, and in
docs/design.md ("The optimisation problem").

Modules, one idea each:

==================  ==================================================================
``reference``       :class:`Reference`, hold and path references, washout, residual stats
``options``         :class:`PlannerOptions`
``settings``        :class:`SQPSettings`, :class:`KnownFutureSettings`: how the solvers search
``rows``            the table of named constraint-row blocks, the compiled knot model
``transcription``   the problem statement; spline, rows and cost on the knots
``sqp``             the Gauss-Newton SQP on the banded QP; row generation; best iterate
``ipopt``           IPOPT, the fallback (and ``solver = "ipopt"``)
``windows``         :func:`plan_window`, the initial guess, receding horizon, :func:`plan_motion`
``fallback``        the window's solver chain (:class:`~.fallback.Strategy`, ``WINDOW_CHAIN``)
``plan``            :class:`Plan`, the answer
``initial``         the initial state (``initial = ...``), riding the base at home
``stats``           :class:`SolverStats` (with :class:`~stewart_plan.status.SolverStatus`)
``baseline``        exact inversion with clipped legs, for comparison
``mpc``             :class:`RecedingHorizonMPC`
==================  ==================================================================
"""
from __future__ import annotations

from ..status import SolverStatus
from .baseline import Baseline, baseline
from .initial import INITIAL_MODES, ride_states, start_violation
from .mpc import RecedingHorizonMPC
from .options import PlannerOptions
from .reference import Reference, apply_washout, hold_reference, path_reference, residual_stats
from .stats import SolverStats
from .spline import n_control_points, spline_weights
from .plan import Plan
from .settings import KnownFutureSettings, SQPSettings
from .attempts import plan_motion
from .windows import plan_window

__all__ = ["Reference", "PlannerOptions", "SQPSettings", "KnownFutureSettings", "Plan",
           "Baseline", "plan_motion", "plan_window",
           "ride_states", "start_violation", "INITIAL_MODES", "baseline", "hold_reference",
           "path_reference", "apply_washout", "residual_stats", "RecedingHorizonMPC",
           "SolverStats", "SolverStatus", "n_control_points", "spline_weights"]


"""Workspace analysis: limit masks, vertical range, compensation envelope, reachable regions.

Everything here is numbers from :meth:`Kinematics.legs` / :meth:`Kinematics.inverse`
evaluated over whole batches (grids, or many rays bisected at once); there are no
Python loops over samples.

Limits (docs/design.md §1, §6), per leg ``i`` (0..5 in arrays):

* ``stroke_min`` / ``stroke_max``: ``0 <= D_i <= stroke``;
* ``psi`` / ``gamma``: universal-joint angles within the joint model's bound;
* ``tilt``: spherical-joint tilt within ``spherical_limit`` (``hardware`` model only);
* ``singularity`` (per pose, not per leg): ``conditioning >= platform.min_conditioning``.

The joint model only changes which bounds apply, not the leg geometry, so one
:class:`Kinematics` serves both models: pass ``joint_model="paper"|"hardware"``
(``None`` = the platform's own model).

Units: the library functions take and return SI (m, rad); :func:`workspace_report`
returns the file units of docs/design.md §6 (mm, deg).
"""
from __future__ import annotations
from .envelope import (compensation_envelope, compensation_limit, format_report, vertical_range,
                       workspace_report)
from .masks import (DOFS, LIMITS, binding_limits, feasible_mask, first_boundary,
                    leg_feasible_mask, limit_masks)
from .regions import (OrientationRegion, XYRegion, max_tilt, orientation_workspace, tilt_pose,
                      xy_region)


__all__ = [
    "DOFS", "LIMITS", "limit_masks", "leg_feasible_mask", "feasible_mask", "first_boundary",
    "vertical_range", "compensation_limit", "compensation_envelope", "XYRegion", "xy_region",
    "OrientationRegion", "orientation_workspace", "max_tilt", "binding_limits",
    "workspace_report", "format_report", "tilt_pose",
]

"""The tool point: a point fixed in the upper platform (a gangway tip, a hook, a sensor)
whose world pose a task holds or follows.

The tool point ``c`` (3,) m is given in {U}, from the centre of the upper joint plane.
Its *pose* is ``(p_U + R_U(θ) c, θ)``: the point's world position and the upper
platform's orientation (docs/design.md §1's pose, of the point instead of {U}'s origin).
A reference for the tool point becomes one for the platform's centre by the exact rigid
body relation (:func:`centre_states`); a plan is judged at the point by
:func:`tool_pose`, and the planner's cost acts there through :func:`lever_map`, the
deviation's linear map from the centre to the point.
"""
from __future__ import annotations

import numpy as np

from .errors import input_error
from .rotations import rot_upper_derivatives, rot_upper_np, rot_upper_partials

__all__ = ["TOOL_COLUMNS", "tool_point_of", "tool_pose", "tool_position", "tool_residual", "centre_states",
           "lever_map"]

#: plan.csv's columns of the tool point's world position, m (derived from the poses:
#: readers of plan.csv ignore them)
TOOL_COLUMNS = ("tool_x_m", "tool_y_m", "tool_z_m")

#: the largest |coordinate| of a tool point, m (a gangway reaches tens of metres)
MAX_TOOL_POINT_M = 1e4


def tool_point_of(value, key: str = "tool_point", source=None) -> np.ndarray | None:
    """A validated tool point: (3,) finite float m, or None for None."""
    if value is None:
        return None
    try:
        c = np.array(value, dtype=float)
    except (TypeError, ValueError):
        c = None
    if c is None or c.shape != (3,) or not np.all(np.isfinite(c)) \
            or np.any(np.abs(c) > MAX_TOOL_POINT_M):
        raise input_error(f"expected 3 finite numbers x, y, z (m, in the upper-platform "
                          f"frame, |value| <= {MAX_TOOL_POINT_M:g}), got {value!r}",
                          source, key=key)
    c.setflags(write=False)
    return c


def tool_position(upper: np.ndarray, c) -> np.ndarray:
    """World position (N, 3) m of the point ``c`` (3,) m of {U} for upper poses (N, 6)."""
    q = np.asarray(upper, float)
    return q[..., :3] + np.einsum("...ij,j->...i", rot_upper_np(q[..., 3:6]), np.asarray(c, float))


def tool_pose(upper: np.ndarray, c) -> np.ndarray:
    """The tool point's pose (N, 6): its world position and the platform's orientation;
    ``c`` None gives the upper pose itself."""
    q = np.asarray(upper, float)
    if c is None:
        return q
    out = q.copy()
    out[..., :3] = tool_position(q, c)
    return out


def tool_residual(upper: np.ndarray, reference: np.ndarray, c) -> np.ndarray:
    """Tool pose of ``upper`` (N, 6) minus the tool reference (N, 6): the residual at the
    point (``c`` None: upper - reference, the centre's)."""
    if c is None:
        return np.asarray(upper, float) - np.asarray(reference, float)
    return tool_pose(upper, c) - np.asarray(reference, float)


def centre_states(pose: np.ndarray, rate: np.ndarray, acc: np.ndarray, c):
    """The centre's (pose, rate, acc), each (N, 6), for the tool point's (N, 6) each:
    ``p_U = p_T - R c``, ``ṗ_U = ṗ_T - Ṙ c``, ``p̈_U = p̈_T - R̈ c`` (exact derivatives of
    ``R_U``); the angles, their rates and accelerations are the same."""
    pose, rate, acc = (np.array(a, float) for a in (pose, rate, acc))
    c = np.asarray(c, float)
    R, R1, R2 = rot_upper_derivatives(pose[:, 3:6], rate[:, 3:6], acc[:, 3:6])
    pose[:, :3] -= R @ c
    rate[:, :3] -= R1 @ c
    acc[:, :3] -= R2 @ c
    return pose, rate, acc


def lever_map(theta: np.ndarray, c) -> np.ndarray:
    """``M`` (N, 3, 3) with ``M[:, :, i] = dR_U/dθ_i c`` at the angles ``theta`` (N, 3):
    a small deviation (δp, δθ) of the upper pose moves the tool point by ``δp + M δθ``
    (to first order in δθ)."""
    P = rot_upper_partials(np.asarray(theta, float))          # (N, 3 i, 3, 3)
    return np.einsum("nirc,c->nri", P, np.asarray(c, float))

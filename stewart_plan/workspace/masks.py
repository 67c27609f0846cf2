"""Limit masks of batches of poses, the limits that bind, and the batched ray search.

``masks_from_states`` and ``margins_from_states`` work on precomputed
:class:`LegStates`, so a grid is inverted once for both.

These are the building blocks of :mod:`.envelope` and :mod:`.regions`.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from ..errors import input_error
from ..geometry import JOINT_MODELS, Platform
from ..kinematics import Kinematics, LegStates

#: pose components, in the order of a pose vector
DOFS = ("x", "y", "z", "rx", "ry", "rz")
#: per-leg limits, in the order masks and reports list them
LIMITS = ("stroke_min", "stroke_max", "psi", "gamma", "tilt")


# --------------------------------------------------------------------------- masks

def limits_platform(kin: Kinematics, joint_model: str | None) -> Platform:
    """``kin.platform`` under ``joint_model`` (None: its own model)."""
    p = kin.platform
    if joint_model is None or joint_model == p.joint_model:
        return p
    if joint_model not in JOINT_MODELS:
        raise input_error(f"'{joint_model}' is not one of: {', '.join(JOINT_MODELS)}",
                          key="joint_model")
    return p.with_joint_model(joint_model)


def _states(kin: Kinematics, upper, lower, singularity: bool) -> LegStates:
    """Batch leg states, (N, 6) arrays even for a single pose."""
    up = np.atleast_2d(np.asarray(upper, float))
    lo = None if lower is None else np.atleast_2d(np.asarray(lower, float))
    return kin.inverse(up, lo) if singularity else kin.legs(up, lo)


def masks_from_states(p: Platform, s: LegStates, singularity: bool) -> dict[str, np.ndarray]:
    """Masks, True where a limit is kept: (N, 6) per leg limit, ``singularity`` (N,) if asked."""
    out = {
        "stroke_min": s.stroke >= 0.0,
        "stroke_max": s.stroke <= p.stroke,
        "psi": np.abs(s.psi) <= p.psi_limit,
        "gamma": np.abs(s.gamma) <= p.gamma_limit,
        "tilt": (np.ones_like(s.stroke, dtype=bool) if p.tilt_limit is None
                 else s.tilt <= p.tilt_limit),
    }
    if singularity:
        out["singularity"] = s.conditioning >= p.min_conditioning
    return out


def margins_from_states(p: Platform, s: LegStates) -> tuple[np.ndarray, np.ndarray]:
    """Normalised margins: (N, 6) per leg (min over its limits) and (N,) conditioning.

    Each limit's margin is divided by its bound (stroke by ``stroke``), so 0 is the
    limit, 1 the far side of the range; a leg keeps all limits iff its margin >= 0.
    Continuous in the pose, which makes contour lines of regions smooth.
    """
    parts = [s.stroke / p.stroke, (p.stroke - s.stroke) / p.stroke,
             (p.psi_limit - np.abs(s.psi)) / p.psi_limit,
             (p.gamma_limit - np.abs(s.gamma)) / p.gamma_limit]
    if p.tilt_limit is not None:
        parts.append((p.tilt_limit - s.tilt) / p.tilt_limit)
    leg = np.minimum.reduce(parts)
    c = s.conditioning
    cond = (c - p.min_conditioning) / p.min_conditioning if p.min_conditioning > 0 else c
    return leg, cond


def limit_masks(kin: Kinematics, upper, lower=None, joint_model: str | None = None,
                singularity: bool = False) -> dict[str, np.ndarray]:
    """Which leg keeps which limit, for a batch of pose pairs.

    ``upper``, ``lower``: (N, 6) or (6,) poses in {abs} (m, rad); ``lower`` None = base
    at rest.  Returns ``{limit: (N, 6) bool}`` for each name in :data:`LIMITS` (True =
    the leg keeps that limit; ``tilt`` is all True under the ``paper`` model), plus
    ``"singularity": (N,) bool`` when ``singularity`` is set (uses ``kin.inverse``,
    several times slower than ``kin.legs``).
    """
    p = limits_platform(kin, joint_model)
    return masks_from_states(p, _states(kin, upper, lower, singularity), singularity)


def leg_feasible_mask(kin: Kinematics, upper, lower=None,
                      joint_model: str | None = None) -> np.ndarray:
    """(N, 6) bool: leg i keeps every one of its limits (stroke, psi, gamma, tilt)."""
    m = limit_masks(kin, upper, lower, joint_model)
    return np.logical_and.reduce([m[k] for k in LIMITS])


def feasible_mask(kin: Kinematics, upper, lower=None, joint_model: str | None = None,
                  singularity: bool = False) -> np.ndarray:
    """(N,) bool: every leg keeps every limit (and J_U is well conditioned if asked)."""
    m = limit_masks(kin, upper, lower, joint_model, singularity)
    ok = np.logical_and.reduce([m[k] for k in LIMITS]).all(axis=1)
    if singularity:
        ok &= m["singularity"]
    return ok


def binding_limits(masks: dict[str, np.ndarray]) -> list[list[dict]]:
    """For each pose of a batch, the limits it breaks: ``[{"limit", "legs": [1..6]}]``.

    ``masks`` is the output of :func:`limit_masks`; legs are numbered 1..6 as in files.
    """
    n = next(iter(masks.values())).shape[0]
    out: list[list[dict]] = [[] for _ in range(n)]
    for name in LIMITS + ("singularity",):
        if name not in masks:
            continue
        m = masks[name]
        bad = ~m if m.ndim == 2 else ~m[:, None]
        for k in np.nonzero(bad.any(axis=1))[0]:
            legs = [] if m.ndim == 1 else [int(i) + 1 for i in np.nonzero(bad[k])[0]]
            out[int(k)].append({"limit": name, "legs": legs})
    return out


# --------------------------------------------------------------------------- ray search

def first_boundary(feasible: Callable[[np.ndarray, np.ndarray], np.ndarray],
                   n_rays: int, s_max, step, tol) -> tuple[np.ndarray, np.ndarray]:
    """First boundary from ``s = 0`` along many rays at once.

    ``feasible(ray, s)`` takes (K,) ray indices and (K,) parameters and returns (K,)
    bool.  ``s_max``, ``step``, ``tol`` are scalars or (n_rays,).  A coarse scan with
    ``step`` finds, per ray, the first infeasible sample (the feasible set along a ray
    need not be an interval: this is the first boundary from the start), then
    bisection on all rays together narrows it to ``tol``.

    Returns ``(s, bounded)``: (n_rays,) the largest feasible ``s`` found (the feasible
    side of the bracket; 0 if ``s = 0`` itself is infeasible, which ``bounded`` marks
    True) and (n_rays,) bool, False where the scan reached ``s_max`` without failing
    (then ``s = s_max``).  Islands thinner than ``step`` can be missed.
    """
    s_max = np.broadcast_to(np.asarray(s_max, float), (n_rays,))
    step = np.broadcast_to(np.asarray(step, float), (n_rays,))
    tol = np.broadcast_to(np.asarray(tol, float), (n_rays,))
    n_scan = np.maximum(np.ceil(s_max / step).astype(int), 1) + 1
    m = int(n_scan.max())
    frac = np.linspace(0.0, 1.0, m)
    # rays with fewer samples reuse the common fraction grid; the finest step wins
    grid = s_max[:, None] * frac[None, :]
    ray = np.repeat(np.arange(n_rays), m)
    ok = np.asarray(feasible(ray, grid.ravel()), bool).reshape(n_rays, m)
    fails = ~ok
    bounded = fails.any(axis=1)
    j = np.where(bounded, np.argmax(fails, axis=1), m - 1)
    lo = np.where(j > 0, grid[np.arange(n_rays), np.maximum(j - 1, 0)], 0.0)
    hi = grid[np.arange(n_rays), j]
    result = np.where(bounded, lo, s_max).astype(float)
    active = bounded & (j > 0)
    lo, hi = lo.copy(), hi.copy()
    while True:
        todo = np.nonzero(active & (hi - lo > tol))[0]
        if todo.size == 0:
            break
        mid = 0.5 * (lo[todo] + hi[todo])
        good = np.asarray(feasible(todo, mid), bool)
        lo[todo[good]] = mid[good]
        hi[todo[~good]] = mid[~good]
    result[active] = lo[active]
    return result, bounded

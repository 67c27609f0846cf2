"""The plan against the force and power limits: whether it needs force rows at all
(:func:`far_from_force_limits`), whether a plan solved without them keeps them
(:func:`breaks_force_margins`), and what riding the base at home breaks of them
(:func:`ride_force_check`).  The rows themselves are :mod:`.force_rows`."""
from __future__ import annotations

import numpy as np

from ..files import knot_period
from ..kinematics import Kinematics
from .options import PlannerOptions
from .reference import Reference
from .rows import knot_model
from .transcription import Transcription, stack_base

__all__ = ["FORCE_FAR", "far_from_force_limits", "breaks_force_margins", "ride_force_check"]


#: exact inversion using less than this share of every force and power limit: the plan
#: is solved without force rows, then checked against them
FORCE_FAR = 0.5


def far_from_force_limits(kin: Kinematics, base, reference: Reference,
                          opts: PlannerOptions) -> bool:
    """True when the platform has force rows and exact inversion of ``reference`` over
    ``base`` uses less than ``FORCE_FAR`` of each force and power limit."""
    model = knot_model(kin.platform, opts.payload, opts.gravity)
    if not model.rows.forces:
        return False
    Y = np.hstack([reference.pose, reference.rate, reference.acc])
    share = model.force_share(model.values(Y, stack_base(base)))
    return bool(np.all(share < FORCE_FAR))


def breaks_force_margins(kin, ref: Reference, base, d: np.ndarray, m: int,
                          opts: PlannerOptions) -> bool:
    """Whether the plan of control points ``d`` breaks a force or power row's margin."""
    model = knot_model(kin.platform, opts.payload, opts.gravity)
    prob = Transcription(model, opts, knot_period(ref.t), ref, stack_base(base), d,
                         np.zeros(d.shape[0], bool), m)
    g = model.values(prob.states(d), prob.B)
    fc = model.force_cols
    lo, hi = prob.glo[fc], prob.ghi[fc]
    return bool(np.any((g[:, fc] < lo) | (g[:, fc] > hi)) or not np.all(np.isfinite(g)))


def ride_force_check(kin: Kinematics, base, Y: np.ndarray, opts: PlannerOptions,
                     t: np.ndarray) -> str | None:
    """What upper states ``Y`` (K, 18) over ``base`` at times ``t`` (K,) s break of the
    force and power limits (the worst excess of each broken block, in its unit), or None
    when they keep them (or the platform sets none); ``opts`` gives the payload and
    gravity."""
    model = knot_model(kin.platform, opts.payload, opts.gravity)
    if not model.rows.forces:
        return None
    g = model.values(Y, stack_base(base))
    lo, hi = model.true_bounds()
    out = []
    for name in model.rows.forces:
        c = model.rows[name].cols
        over = np.maximum(g[:, c] - hi[c], lo[c] - g[:, c])      # (K, size)
        if over.max() > 1e-9 * model.rows.limits(name, kin.platform, PlannerOptions())[2]:
            k, leg = np.unravel_index(int(np.argmax(over)), over.shape)
            where = f" at t = {t[k]:g} s"
            who = f" (leg {leg + 1})" if over.shape[1] > 1 else ""
            out.append(f"the {model.rows[name].label} limit by {over.max():.4g} "
                       f"{model.rows[name].unit}{who}{where}")
    return "; ".join(out) or None

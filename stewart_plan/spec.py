"""The user's tolerance spec (``[spec]``): the allowed |upper pose - reference| per DOF.

A sample is *within spec* when every DOF's |residual| is at most its tolerance; a zero
tolerance means exact (to the same 1e-6 m / 1e-5 rad as
:func:`stewart_plan.planner.residual_stats`).  :func:`within_spec` reports the share of
time within spec per DOF and overall, which every residual report carries as
``within_spec_pct``.
"""
from __future__ import annotations

import numpy as np

from .keys import SPEC, problem_table

#: [spec] key -> (unit, default, meaning): a view of :data:`stewart_plan.keys.SPEC`
SPEC_KEYS: dict[str, tuple[str, str, str]] = problem_table(SPEC)
#: file units -> SI, per DOF
SPEC_TO_SI = np.array([k.si for k in SPEC.values()])
#: what counts as zero residual (as planner.residual_stats), SI per DOF
EXACT_TOL = np.array([1e-6] * 3 + [1e-5] * 3)


def spec_keys() -> tuple[str, ...]:
    """``x_mm, y_mm, z_mm, rx_deg, ry_deg, rz_deg``."""
    return tuple(SPEC_KEYS)


def within_spec(t, residual, spec) -> dict:
    """Share of time within spec.

    ``t`` (N,) s; ``residual`` (N, 6) SI (upper pose - reference); ``spec`` (6,) SI
    tolerances (0 = exact).  Returns ``{"x_mm": pct, ..., "rz_deg": pct, "overall": pct,
    "within": bool}``: the percentage (0..100) of samples whose |residual| is within the
    tolerance per DOF, of samples within it in every DOF, and whether that is 100 %.
    Samples are weighted by the time they stand for (half the intervals on each side),
    so a non-uniform grid is measured fairly.
    """
    t = np.asarray(t, float)
    r = np.asarray(residual, float)
    tol = np.maximum(np.asarray(spec, float), EXACT_TOL)
    ok = np.abs(r) <= tol
    if t.size >= 2:
        w = np.zeros(t.size)
        dt = np.diff(t)
        w[:-1] += dt / 2
        w[1:] += dt / 2
    else:
        w = np.ones(t.size)
    total = w.sum()
    out = {}
    for j, key in enumerate(SPEC_KEYS):
        out[key] = float(100.0 * (w * ok[:, j]).sum() / total) if total > 0 else 100.0
    allok = ok.all(axis=1)
    out["overall"] = float(100.0 * (w * allok).sum() / total) if total > 0 else 100.0
    out["within"] = bool(allok.all())
    return out

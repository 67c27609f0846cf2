"""When the causal controller has engaged: the first time after which the top stays
within ``[spec]`` for :data:`ENGAGE_HOLD_S`, and the residual from then on."""
from __future__ import annotations

import numpy as np

from ..planner import residual_stats
from ..spec import EXACT_TOL, within_spec

__all__ = ["ENGAGE_HOLD_S", "engage_time", "after_engage"]

#: engage: the top within [spec] for this long (s)
ENGAGE_HOLD_S = 2.0


def engage_time(t: np.ndarray, residual: np.ndarray, spec, hold_s: float = ENGAGE_HOLD_S):
    """The first time (s) after which the top stays within ``spec`` (6,) SI for
    ``hold_s`` s, or None (never, or too little run left).  The DOFs the spec bounds
    count (spec > 0; every DOF, exactly, when none is bounded)."""
    t = np.asarray(t, float)
    spec = np.asarray(spec, float)
    dofs = spec > 0
    if not dofs.any():
        dofs[:] = True
    tol = np.maximum(spec, EXACT_TOL)[dofs]
    bad = np.flatnonzero(np.any(np.abs(np.asarray(residual)[:, dofs]) > tol, axis=1))
    # candidates: the start, and the sample after each one out of spec
    starts = np.concatenate([[0], bad + 1])
    for s0 in starts:
        if s0 >= t.size or t[s0] + hold_s > t[-1] + 1e-9:
            return None
        nxt = bad[bad >= s0]
        if nxt.size == 0 or t[nxt[0]] > t[s0] + hold_s + 1e-9:
            return float(t[s0])
    return None


def after_engage(t, residual, engage_s, spec) -> dict | None:
    """``residual`` and ``within_spec_pct`` of the samples from ``engage_s`` on (None
    when it never engaged)."""
    if engage_s is None:
        return None
    m = np.asarray(t) >= engage_s - 1e-12
    return {"from_s": float(engage_s),
            "residual": residual_stats(np.asarray(t)[m], np.asarray(residual)[m]).to_report(),
            "within_spec_pct": within_spec(np.asarray(t)[m], np.asarray(residual)[m],
                                           spec).to_report()}

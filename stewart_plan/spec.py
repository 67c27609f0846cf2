"""The user's tolerance spec (``[spec]``): the allowed |upper pose - reference| per DOF.

A sample is *within spec* when every DOF's |residual| is at most its tolerance; a zero
tolerance means exact (to the same 1e-6 m / 1e-5 rad as
:func:`stewart_plan.planner.residual_stats`).  :func:`within_spec` reports the share of
time within spec per DOF and overall (:class:`WithinSpec`, SI), which every residual
report carries as ``within_spec_pct`` (%).
"""
from __future__ import annotations

from dataclasses import dataclass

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


@dataclass(frozen=True)
class WithinSpec:
    """How long a motion stays within ``[spec]``, SI.

    ``dof_time_s`` (6,) the time within the tolerance per DOF (x, y, z, rx, ry, rz),
    ``overall_time_s`` the time within it in every DOF at once and ``duration_s`` the
    time the samples stand for, s (each sample stands for half the intervals on each
    side, so a non-uniform grid is measured fairly; a single sample stands for a unit
    weight, its shares are 0 or 1); ``within`` every sample within spec in every DOF.
    :attr:`by_dof` and :attr:`overall` are the shares (0..1); :meth:`to_report` is
    ``report.json``'s ``within_spec_pct`` (%).
    """

    dof_time_s: tuple[float, ...]
    overall_time_s: float
    duration_s: float
    within: bool

    @property
    def by_dof(self) -> tuple[float, ...]:
        """(6,) the share of the time within the tolerance per DOF, 0..1."""
        return tuple(_share(v, self.duration_s) for v in self.dof_time_s)

    @property
    def overall(self) -> float:
        """The share of the time within the tolerance in every DOF at once, 0..1."""
        return _share(self.overall_time_s, self.duration_s)

    def to_report(self) -> dict:
        """``{"x_mm": pct, ..., "rz_deg": pct, "overall": pct, "within": bool}``, % (0..100),
        as ``report.json``'s ``within_spec_pct``."""
        out = {key: _pct(v, self.duration_s) for key, v in zip(SPEC_KEYS, self.dof_time_s)}
        out["overall"] = _pct(self.overall_time_s, self.duration_s)
        out["within"] = self.within
        return out


def _share(part: float, total: float) -> float:
    return part / total if total > 0 else 1.0


def _pct(part: float, total: float) -> float:
    # 100 * part / total in this order: the report's numbers of the share
    return float(100.0 * part / total) if total > 0 else 100.0


def within_spec(t, residual, spec) -> WithinSpec:
    """How long the residual stays within spec (:class:`WithinSpec`).

    ``t`` (N,) s; ``residual`` (N, 6) SI (upper pose - reference); ``spec`` (6,) SI
    tolerances (0 = exact).  A sample is within the tolerance of a DOF when its
    |residual| is at most the tolerance.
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
    allok = ok.all(axis=1)
    return WithinSpec(dof_time_s=tuple(float((w * ok[:, j]).sum()) for j in range(r.shape[1])),
                      overall_time_s=float((w * allok).sum()), duration_s=float(w.sum()),
                      within=bool(allok.all()))

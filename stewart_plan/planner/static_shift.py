"""The MPC's static shift: the nearest pose, in the tracking cost's metric, at which the
payload's static load keeps the force limits (:class:`StaticShift`).

A payload whose centre of mass lies off the axis can load a leg beyond its push (or pull)
limit while the top is held at the reference.  No plan near the reference keeps the limit
then, and a real-time step, whose rows are linearised where the plan is, does not find the
pose that does: its cheapest linearised relief is dynamic (the forces are affine in the
accelerations, about 14 N per m/s^2 on a 142 N leg of a 40 kg payload, against 0.38 N per
mm of shift), an acceleration pulse that moves the load onto the knots after it, which the
next window finds beyond the limit again.  The static load has no such way out: it
depends on the poses alone.  So the shift is planned on the static load (gravity, the top
at the reference plus the shift, the base at the forecast's poses, every rate and
acceleration zero) at the window's control-interval knots.  Each MPC step moves the shift
by at most ``trust`` towards the smallest shift, in the tracking cost's metric restricted
to constant deviations, whose static loads keep the force rows' bounds, and the MPC tracks
the reference plus the shift.  Where the static load keeps the bounds at the reference the
shift stays zero and the MPC is unchanged; the deck's accelerations and an estimate's
noise do not enter it.
"""
from __future__ import annotations

import numpy as np

__all__ = ["StaticShift", "static_forces"]

#: daqp's exit flag of an optimal solution
_OPTIMAL = 1
#: the share of the trust region a step takes when the shift that keeps the static
#: bounds lies beyond it
_SHARE = 0.8


def static_forces(model, upper: np.ndarray, base: np.ndarray, jacobian: bool = False):
    """The legs' static forces (n, 6) N of the planning model ``model`` (with force
    rows) with the top at poses ``upper`` (n, 6) over the base at ``base`` (n, 6), every
    rate and acceleration zero; with ``jacobian`` also their derivative (n, 6, 6) by the
    top's pose."""
    c = model.rows["force"].cols
    fc = slice(c.start - model.force_cols.start, c.stop - model.force_cols.start)
    n = upper.shape[0]
    Y = np.zeros((n, 18))
    B = np.zeros((n, 18))
    Y[:, :6], B[:, :6] = upper, base
    g = np.zeros((n, model.rows.n_knot))
    model.force_values(Y, B, g)
    F = g[:, model.force_cols][:, fc]
    if not jacobian:
        return F
    return F, model.force_jacobian(Y, B)[:, fc, :6]


class StaticShift:
    """The static shift (6,) m, rad of an MPC's reference, one step per :meth:`update`.

    ``model``: the planning model (:func:`~.rows.planning_model`) with force rows;
    ``lo``, ``hi`` (n_knot,) the knot rows' bounds (the force rows' with their margins);
    ``metric`` (6, 6) the tracking cost's Hessian on a deviation that is the same at
    every knot; ``trust`` (6,) the most the shift moves in one step (m, rad); ``knots``
    the window's knots whose static loads count, the first ``n_start`` of which decide
    whether a shift starts; ``solver`` daqp's package.
    """

    def __init__(self, model, lo: np.ndarray, hi: np.ndarray, metric: np.ndarray,
                 trust: np.ndarray, knots: np.ndarray, n_start: int, solver):
        c = model.rows["force"].cols
        self.model = model
        self.lo, self.hi = np.array(lo[c], float), np.array(hi[c], float)
        self.metric = np.asarray(metric, float)
        self.trust = np.asarray(trust, float)
        self.knots = np.asarray(knots, int)
        #: the first ``n_start`` of ``knots`` decide whether a shift starts
        self.n_start = int(n_start)
        self._solver = solver
        #: the shift (6,) m, rad
        self.shift = np.zeros(6)
        self._t0 = None             # the window of the last step

    def static_forces(self, upper: np.ndarray, base: np.ndarray, jacobian: bool = False):
        """:func:`static_forces` of this shift's model."""
        return static_forces(self.model, upper, base, jacobian)

    def update(self, t0: float, ref_pose: np.ndarray, base_pose: np.ndarray) -> np.ndarray:
        """One step of the shift for the window from ``t0`` (s) with the reference's poses
        ``ref_pose`` (K, 6) over the forecast base's poses ``base_pose`` (K, 6); returns
        the shift (6,).  Another plan of the same window (a retry from another start)
        takes the shift as it is.

        The step is the smallest change (in ``metric``) that takes the shift to the
        nearest one keeping the static bounds, within the trust region; where that lies
        beyond it, the least-norm step to it (linearised) scaled into ``_SHARE`` of the
        trust region (the static forces are nearly linear in the shift: 0.3 % off along
        a 5 mm, 5 mrad step); where no shift keeps the static bounds, the shift stays."""
        if t0 == self._t0:
            return self.shift
        self._t0 = t0
        k = self.knots
        up = ref_pose[k] + self.shift
        lo, hi = self.lo, self.hi
        if not self.shift.any():
            # the shift starts where the static load breaks a bound near the window's
            # start: the far knots of a young forecast extrapolate the deck's tilt
            near = k[:self.n_start]
            F = self.static_forces(up[:near.size], base_pose[near])
            if np.all((F >= lo) & (F <= hi)):
                return self.shift        # the static load keeps the bounds: no shift
        F, J = self.static_forces(up, base_pose[k], jacobian=True)
        A = J.reshape(-1, 6)
        blo, bhi = (lo - F).ravel(), (hi - F).ravel()
        norm = np.linalg.norm(A, axis=1)
        live = norm > 0.0
        inv = 1.0 / norm[live]
        A, blo, bhi = A[live] * inv[:, None], blo[live] * inv, bhi[live] * inv
        H = self.metric
        f = H @ self.shift
        trust = self.trust
        d, ok = self._solve(H, f, np.vstack([A, np.eye(6)]), np.concatenate([bhi, trust]),
                            np.concatenate([blo, -trust]))
        if not ok:
            d, ok = self._solve(H, f, A, bhi, blo)
            if not ok:
                return self.shift
            ratio = float(np.max(np.abs(d) / trust))
            if ratio > _SHARE:
                d = d * (_SHARE / ratio)
        self.shift = self.shift + d
        return self.shift

    def _solve(self, H, f, A, hi, lo):
        x, _, flag, _ = self._solver.solve(H, f, A, np.minimum(hi, 1e30),
                                           np.maximum(lo, -1e30), iter_limit=500)
        x = np.asarray(x, float)
        return x, flag == _OPTIMAL and bool(np.all(np.isfinite(x)))

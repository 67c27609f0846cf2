"""The planner as a model-predictive controller (:class:`RecedingHorizonMPC`)."""
from __future__ import annotations

import time
from dataclasses import replace

import casadi as ca
import numpy as np

from .._signals import stop_if_signalled
from ..kinematics import Kinematics
from .options import PlannerOptions
from .reference import SI_TO_FILE, Reference
from .force_rows import force_limits
from .rows import planning_model
from .compiled_rows import rows_lib
from .cost import lever_about
from .spline import initial_control_points, n_control_points
from .static_shift import StaticShift, static_forces
from .stats import MPCStepStats
from .transcription import Transcription, carried_by_id, stack_base

__all__ = ["RecedingHorizonMPC"]

try:   # daqp's own package: the same solver as casadi's "daqp", with a warm start
    import daqp as _daqp
except ImportError:  # pragma: no cover - a dependency; casadi's daqp then, cold
    _daqp = None

#: daqp's exit flag of an optimal solution
_DAQP_OPTIMAL = 1
#: daqp iterations (each adds or drops one row) before a QP counts as failed
_DAQP_ITER_LIMIT = 2000
#: with force rows in the QP, each free control point moves at most this far in one
#: step (m for translations, rad for rotations)
FORCE_TRUST = 0.005
#: the most the static shift of the reference moves in one step (m for translations,
#: rad for rotations; :class:`~.static_shift.StaticShift`): the tilt of the deck moves
#: the static load within a wave, and a shift that follows it faster loads the legs
#: with its own accelerations
SHIFT_TRUST = (5e-4, 1.8e-3)
#: the static shift counts the static loads of the window's first STATIC_LEAD_S (a young
#: forecast's far knots extrapolate the tilt: 72 N read 91 N 2 s on), and starts where
#: they break a bound within START_LEAD_S of the window's start
STATIC_LEAD_S, START_LEAD_S = 1.0, 0.2
#: how far (rad) the top's rotation moves before the tool point's cost is factored
#: again about it (:meth:`RecedingHorizonMPC.relever`)
RELEVER_TOL = 2e-3
#: the QP's row ids of the trust region's rows: -_TRUST_ID - i, below the slack rows'
_TRUST_ID = -(1 << 40)


class RecedingHorizonMPC:
    """The planner as a model-predictive controller: real-time iterations on short windows.

    One window of ``horizon`` s at knot period ``dt`` is transcribed once, with control
    points every ``control_every`` knots.  Each :meth:`step` linearises every
    constraint row at the warm start (the previous solution shifted), keeps the rows
    that come within ``active_threshold`` of a bound (at most ``max_rows``; the others
    get infinite bounds), and solves the Gauss-Newton QP with a dense active-set solver
    (``daqp``), ``sqp_iterations`` times.  The cost Hessian is constant: it is factored
    once (H = R'R) and daqp gets the QP in u = R x, its own least-distance form.  daqp's
    own package is called with the last step's multipliers as its warm start (its
    active set: rows are matched by knot and column, which stay where they are in the
    window from tick to tick); another ``qp`` (a ``casadi.conic`` plugin) cold through
    ``Function.buffer``.  ``row_path="c"`` assembles the rows in ``_rows.c`` (numpy
    without a C compiler, or with ``row_path="numpy"``).

    Force and power rows (a platform with force limits) have a budget of their own,
    ``max_force_rows`` beside the ``max_rows`` of the others, and their own thinning:
    every knot within ``thin_after_s``, every ``force_every``-th knot after it (default
    two per control interval); their Jacobian is computed at those knots only.  With
    force rows in a QP, the step keeps within ``FORCE_TRUST`` of the linearisation
    point, and a force row already beyond its bound there keeps its value as bound
    in the first control interval (anywhere, should that QP be infeasible): the QP
    stays feasible, and the plan gives way least (:meth:`solve_daqp`).  With
    ``static_shift`` (the causal controller's), where the payload's static load breaks
    a force limit at the reference the cost tracks the reference plus a static shift
    (:class:`~.static_shift.StaticShift`), and a force limit below the legs' static
    load keeps that load's margin (:meth:`_margin_of_the_load`).

    With a tool point (``options.tool_point``) the cost is linearised about the top's
    current rotation (:meth:`relever`).

    Causal use (the base ahead is a forecast whose error grows with the lead time):

    * ``lead_tau_s``: the deviation cost of knot k is weighted by the forecast's
      confidence ``1 / (1 + (t_k / lead_tau_s)^2)`` (t_k the lead, s).  ``None``: flat.

    ``dead_band=True``: the tolerance spec (``options.dead_band``, (6,) m, rad, as in the
    offline planner's :class:`~.cost.TrackingCost`) is a dead band, modelled per control
    point.  Each DOF j with a band gets a *slack spline* sigma_j on the window's control
    points (QP variables with the simple bounds ``-band_j <= s <= band_j``), and the
    deviation cost of knot k is ``(W_j (delta_j(t_k) - sigma_j(t_k)))^2`` instead of
    ``(W_j delta_j(t_k))^2``; the jerk cost stays on delta.  The cubic B-spline's basis
    is a convex combination, so |sigma_j| <= band_j at every knot: a deviation that is
    such a spline within the band costs nothing, one beyond it costs from the band's
    edge (exactly the hinge of ``TrackingCost`` for deviations whose control points are
    in the band; a little more otherwise, as the slack is a spline too).  The slack of
    the three fixed points is free as well: a start state inside the band is not pulled
    back.  Inside the band only the jerk cost is left, which lets a deviation rate run
    on to the band's edge and back; ``band_settle_s`` (T) adds a cost
    ``W_j tau^3 / T^2 delta_j'`` per knot on the banded DOFs' deviation rate (tau the
    jerk weight), which brings such a rate to rest in about T.  The QP then has
    ``n + (ncp - 1) x banded DOFs`` variables (2 s at 50 Hz, every DOF banded: 66 + 78
    with 0.2 s control intervals, 126 + 138 with 0.1 s; daqp's cost grows with their
    square).  Without a band (or ``dead_band=False``, the default) the QP is the plain one.
    """

    def __init__(self, kin: Kinematics, horizon: float = 2.0, dt: float = 0.02,
                 options: PlannerOptions | None = None, control_every: int = 10,
                 sqp_iterations: int = 1, qp: str = "daqp", max_rows: int = 600,
                 active_threshold: float = 0.5, lead_tau_s: float | None = None,
                 thin_after_s: float = np.inf, thin_every: int = 1,
                 dead_band: bool = False, band_settle_s: float = 0.05,
                 row_path: str = "c", max_force_rows: int = 250,
                 force_every: int | None = None, static_shift: bool = False):
        self.kin = kin
        self.opts = replace(options or PlannerOptions(), control_every=control_every)
        self.dt = dt
        self.K = int(round(horizon / dt)) + 1
        self.m = control_every
        self.ncp = n_control_points(self.K, self.m)
        self.sqp_iterations = sqp_iterations
        self.model = planning_model(kin.platform, self.opts)
        fc = self.model.force_cols if self.model.rows.forces else None
        #: the force and power rows' own budget, beside the ``max_rows`` of the others
        self.max_force_rows = max_force_rows if fc is not None else 0
        self._kin_rows = max_rows
        max_rows = self.max_rows = max_rows + self.max_force_rows    # the QP's buffers
        self.threshold = active_threshold
        self.lead_tau_s = lead_tau_s
        t = np.arange(self.K) * dt
        z = np.zeros((self.K, 6))
        free = np.ones(self.ncp, bool)
        free[:3] = False
        self.transcription = Transcription(self.model, self.opts, dt, Reference(t, z, z, z),
                                   np.zeros((self.K, 18)), np.zeros((self.ncp, 6)), free, self.m)
        pr = self.transcription
        self.n = pr.nx
        shifting = static_shift and fc is not None and "force" in self.model.rows.forces \
            and _daqp is not None
        if shifting:
            self._margin_of_the_load()
        # cost |A_free x + A_fix d_init|^2 -> H = 2 A_free' A_free, q = G d_init
        self._cost_tr = Transcription(self.model, self.opts, dt, pr.ref, pr.B, pr.d_fixed,
                                      np.ones(self.ncp, bool), self.m)
        nres, rows, cols, vals, _ = self._cost_tr.cost_terms()
        self._band_settle_s = band_settle_s
        Afull = np.zeros((nres, self.ncp * 6))
        Afull[rows, cols] = vals
        #: (6 K,) the deviation residuals' weights (the forecast confidence, or 1)
        self._lead_w = np.ones(6 * self.K)
        if lead_tau_s is not None:
            # the first 6 K residuals are the per-knot deviations (DOF-major), the rest
            # the jerk regulariser (left as it is)
            w = 1.0 / (1.0 + (t / lead_tau_s) ** 2)
            self._lead_w = np.sqrt(np.tile(w, 6))
            Afull[:6 * self.K] *= self._lead_w[:, None]
        band = np.asarray(self.opts.dead_band, float)
        self.band_dofs = np.flatnonzero(band > 0) if dead_band else np.zeros(0, int)
        slack_band = np.zeros(0)
        if self.band_dofs.size:
            Afull, slack_band = self._with_slack(Afull, band, band_settle_s)
        self.ns = slack_band.size          # slack variables, after the n free points'
        self.nq = self.n + self.ns
        # The QP goes to daqp in its own least-distance form: with H = R'R (constant,
        # factored once) and x = R^-1 u, the cost is |u|^2 / 2 + (R^-T g)'u and the rows
        # are A R^-1.  daqp sees an identity Hessian and skips its own per-call
        # factorisation and its scalar product M = A R^-1 of every row; _rows.c
        # forms A R^-1 with the rows, from their few nonzeros (daqp's time at 350 rows:
        # 0.94 -> 0.22 ms median, the same solutions to 3e-12).  The slack bounds of the
        # dead band become fixed rows (e_s' R^-1 u) after the linearised ones.
        self._Rinv_c = None
        self._factor_cost(Afull)
        #: the cost's constant part in u (R^-T 2 A_free' b), the tool point's remainder
        self._g_offset = np.zeros(self.nq)
        #: the angles (3,) rad the tool point's lever is at (None: the reference's,
        #: zero in the cost built here; :meth:`relever`)
        self._lever_theta = None
        n_a = max_rows + self.ns
        D = ca.Sparsity.dense
        self.solver = ca.conic("sp_mpc_qp", qp, {"h": ca.Sparsity.diag(self.nq),
                                                 "a": D(n_a, self.nq)},
                               {"error_on_fail": False})
        self._buf, self._trigger = self.solver.buffer()
        self.qp_inputs = {name: np.zeros(self.solver.size1_in(i) * self.solver.size2_in(i))
                    for i, name in enumerate(self.solver.name_in())}
        self.qp_inputs["h"][:] = 1.0
        self._out = {name: np.zeros(self.solver.size1_out(i) * self.solver.size2_out(i))
                     for i, name in enumerate(self.solver.name_out())}
        for i, name in enumerate(self.solver.name_in()):
            self._buf.set_arg(i, memoryview(self.qp_inputs[name]))
        for i, name in enumerate(self.solver.name_out()):
            self._buf.set_res(i, memoryview(self._out[name]))
        #: daqp's package (warm started) for qp="daqp"; casadi's plugin otherwise
        self._daqp = _daqp if qp == "daqp" else None
        self._eye = np.eye(self.nq)
        self.warm_start = None     # the last QP's (row ids ascending, multipliers) for daqp
        self.qp_inputs["lbx"][:] = -np.inf
        self.qp_inputs["ubx"][:] = np.inf
        self._slack = np.zeros(self.ns)     # the last solution's slack (x's tail)
        # the rows in u, as daqp reads them: column-major (n_a, nq) = row-major (nq, n_a)
        a_u = self.qp_inputs["a"].reshape(self.nq, n_a)
        self.Au = a_u[:, :max_rows]
        a_u[:, max_rows:] = self._Rinv[self.n:].T
        self.qp_inputs["lba"][max_rows:] = -slack_band
        self.qp_inputs["uba"][max_rows:] = slack_band
        self.A = np.zeros((self.nq, max_rows))             # A' in x: [col, row]
        self.lba = self.qp_inputs["lba"][:max_rows]
        self.uba = self.qp_inputs["uba"][:max_rows]
        #: "c": the rows are assembled by ``_rows.c`` (numpy when no compiler);
        #: "numpy": by the transcription's select / g_values / jacobian_triplets
        self.row_path = row_path
        self._lib = rows_lib() if row_path == "c" else None
        # mpc_rows' fixed arguments: the transcription's compiled rows
        self._compiled = pr.compiled_rows() if self._lib is not None else None
        #: the last step's rows: knots and columns (kk, cc) of the knot rows, intervals
        #: and columns (jk, ji) of the jerk rows
        self.selected = None
        self._c_out = (self.nq, self._Rinv_c.ctypes.data, n_a, max_rows,
                       self.qp_inputs["a"].ctypes.data, self.lba.ctypes.data, self.uba.ctypes.data)
        # rows that a free control point can move (the others are dropped by select)
        knot_mov, interval_mov = pr.movable()
        # rows past thin_after_s are kept at every thin_every-th knot (and interval) only:
        # between control points the deviation is one cubic per control interval, so
        # neighbouring knots' rows are nearly the same row, and the far future is a
        # forecast anyway; this keeps the QP under max_rows when many rows are near
        # their bounds (a saturating sea state)
        kk = np.arange(self.K)
        keep_k = (kk * dt <= thin_after_s + 1e-9) | (kk % thin_every == 0) | (kk == self.K - 1)
        keep_j = keep_k[:-1]
        # rows a free point moves (the others are dropped by select), after thinning
        self._eligible = np.concatenate([
            np.repeat(keep_k & knot_mov, pr.rows.n_knot),
            np.repeat(keep_j & interval_mov, pr.rows.n_interval)])
        self.row_values = np.empty(self._eligible.size)
        # the guard is only read at the knots whose rows can be selected
        pr.guard_knots = keep_k & knot_mov
        #: (n_rows,) bool: the force and power rows (their own budget, and their own
        #: bounds in the QP: :meth:`solve_daqp`)
        self._force_row = np.zeros(self._eligible.size, bool)
        if fc is not None:
            # past thin_after_s at every force_every-th knot (default: two per control
            # interval), whatever the other rows' thinning: a force limit near the
            # static load has every knot's force rows near their bound, which would
            # fill any budget with the far future's rows, and a knot without them is
            # where the plan puts the accelerations that break the limit; the near
            # part, where the plan's first interval is decided, keeps every knot's
            fe = max(self.m // 2, 1) if force_every is None else max(int(force_every), 1)
            keep_f = ((kk * dt <= thin_after_s + 1e-9) | (kk % fe == 0) | (kk == self.K - 1)) \
                & knot_mov
            frow = np.zeros((self.K, pr.rows.n_knot), bool)
            frow[:, fc] = True
            self._force_row[:frow.size] = frow.ravel()
            el = self._eligible[:frow.size].reshape(self.K, pr.rows.n_knot)
            el[:, fc] = keep_f[:, None]
            # the force rows' Jacobian (40 us a knot) only where they can be selected
            pr.force_knots_only = keep_f
        #: the static shift of the reference (force limits that the payload's static
        #: load can break; None otherwise)
        self.static_shift = None
        if shifting:
            trust = np.repeat(np.asarray(SHIFT_TRUST, float), 3)
            knots = np.arange(0, min(self.K, int(round(STATIC_LEAD_S / dt)) + 1), self.m)
            n_start = int(round(START_LEAD_S / (self.m * dt))) + 1
            self.static_shift = StaticShift(self.model, pr.glo, pr.ghi, self._shift_metric,
                                            trust, knots, n_start, _daqp)

    def _margin_of_the_load(self) -> None:
        """A force limit below the legs' static load at home (the largest leg force, N,
        home pose, level base at rest) keeps the margin ``force_margin`` x load: what a
        causal plan misses of the forces scales with the load, not the limit (a 6.1 N pull
        limit under 142 N: the AR forecast adds 0.2-0.3 N, the limit's margin is 0.06 N)."""
        pr = self.transcription
        lim = force_limits(self.kin.platform)
        home = np.asarray(self.kin.platform.home_pose(), float)[None]
        load = float(np.max(np.abs(static_forces(self.model, home, np.zeros((1, 6))))))
        room = self.opts.force_margin * load
        c = self.model.rows["force"].cols
        if lim["pull"] is not None and lim["pull"] < load:
            pr.glo[c] = -max(lim["pull"] - room, 0.0)
        if lim["push"] is not None and lim["push"] < load:
            pr.ghi[c] = max(lim["push"] - room, 0.0)

    def _with_slack(self, Afull: np.ndarray, band: np.ndarray, settle_s: float):
        """The cost matrix (residuals x ncp * 6) with the dead band: the banded DOFs'
        deviation-rate rows appended and one slack column per control point of a banded
        DOF that some knot uses; and the slack variables' bounds (ns,) SI."""
        pr = self.transcription
        K, ncp = self.K, self.ncp
        W = np.asarray(self.opts.weights, float) * SI_TO_FILE
        if settle_s:
            tau_v = self.opts.jerk_weight ** 3 / settle_s ** 2
            rate = []
            for j in self.band_dofs:
                R = np.zeros((K, ncp * 6))
                np.add.at(R, (np.repeat(np.arange(K), pr.cps.shape[1]), pr.cps.ravel() * 6 + j),
                          (tau_v * W[j] * pr.w1).ravel())
                rate.append(R)
            Afull = np.vstack([Afull] + rate)
        cols, bounds = [], []
        for j in self.band_dofs:
            rows = slice(j * K, (j + 1) * K)          # DOF j's deviation residuals
            dev = Afull[rows, j::6]                    # column cp * 6 + j: cp's DOF j
            # the last control point enters the jerk only (the basis at a knot has no
            # fourth point): its slack would be a free direction, a singular Hessian
            for cp in np.flatnonzero(np.any(dev != 0.0, axis=0)):
                c = np.zeros(Afull.shape[0])
                c[rows] = -dev[:, cp]
                cols.append(c)
                bounds.append(band[j])
        return np.hstack([Afull, np.array(cols).T]), np.array(bounds)

    def relever(self, d: np.ndarray) -> None:
        """The tool point's cost linearised about the top's current rotation: the upper
        angles at the window's first knot of the control points ``d`` (ncp, 6), with the
        second-order remainder at each knot (:func:`~.cost.lever_about`), so that the
        cost sees the point where it is when the top turns away from the reference's
        angles (a lever at zero rotation misses c (1 - cos) of that turn, and M's
        change times the turn).  The Hessian depends on the angles alone: it is
        factored again (R, the rows' map R^-1, in place) only when they have moved by
        ``RELEVER_TOL`` rad since the last factor; the remainder's constant part of the
        gradient is formed every step.  (Per-knot angles of the last plan make the
        closed loop brake on ``paper_tool_point_roll``: their far knots are the forecast's.)"""
        pr = self.transcription
        ref = pr.ref
        theta0 = pr.states(d)[0, 3:6]
        if self._lever_theta is None or np.max(np.abs(theta0 - self._lever_theta)) > RELEVER_TOL:
            self._factor_lever(theta0)
        theta = np.broadcast_to(self._lever_theta, (self.K, 3))
        o = lever_about(ref.pose[:, 3:6], theta, self.opts.tool_point)[:, 3:]
        W = np.asarray(self.opts.weights, float)[:3] * SI_TO_FILE[:3]
        b = (o * W).T.ravel() * self._lead_w[:3 * self.K]       # the knots' x, y, z rows
        self._g_offset = self._Rinv.T @ (2 * self._Af[:3 * self.K].T @ b)

    def _factor_lever(self, theta: np.ndarray) -> None:
        """The cost with the tool point's lever at the angles ``theta`` (3,) rad at every
        knot: its Hessian, factor and maps (see :meth:`relever`)."""
        ct = self._cost_tr
        ref = ct.ref
        lever = np.hstack([np.broadcast_to(theta, (self.K, 3)), np.zeros((self.K, 3))])
        ct.rebase(Reference(ref.t, ref.pose, ref.rate, ref.acc, lever=lever), ct.B,
                  ct.d_fixed)
        nres, rows, cols, vals, _ = ct.cost_terms()
        Afull = np.zeros((nres, self.ncp * 6))
        Afull[rows, cols] = vals
        Afull[:6 * self.K] *= self._lead_w[:, None]
        if self.band_dofs.size:
            Afull, _ = self._with_slack(Afull, np.asarray(self.opts.dead_band, float),
                                        self._band_settle_s)
        self._factor_cost(Afull)
        self.qp_inputs["a"].reshape(self.nq, -1)[:, self.max_rows:] = self._Rinv[self.n:].T
        self._lever_theta = np.array(theta, float)

    def _factor_cost(self, Afull: np.ndarray) -> None:
        """The cost's Hessian H = 2 A_free' A_free of the weighted residuals ``Afull``
        (their first three control points fixed: d_init), its factor H = R'R, R^-1 and
        the maps built on it: the step bounds' rows at unit norm, ``G`` (g_u = R^-T G
        d_init) and the upper triangle ``_rows.c`` reads (updated in place: it holds its
        address)."""
        n_fix = 3 * 6
        Af, Ax = Afull[:, n_fix:], Afull[:, :n_fix]
        H = 2 * Af.T @ Af
        self.R = np.linalg.cholesky(H).T                  # upper: H = R' R
        self._Rinv = np.linalg.solve(self.R, np.eye(self.nq))
        self._RinvT = np.ascontiguousarray(self._Rinv.T)
        # the step bounds of the free points in u (x = R^-1 u), at unit norm
        nrm = np.linalg.norm(self._Rinv[:self.n], axis=1)
        self._trust_rows = self._Rinv[:self.n] / nrm[:, None]
        self._trust_scale = 1.0 / nrm
        if self._Rinv_c is None:
            self._Rinv_c = np.ascontiguousarray(np.triu(self._Rinv))
        else:
            self._Rinv_c[:] = np.triu(self._Rinv)
        self.H = H
        self.G = self._Rinv.T @ (2 * Af.T @ Ax)
        self._Af = Af
        # a deviation that is the same at every knot: its residuals (B_o o) and the
        # cost's gradient in u of a reference shifted by it (g_u -= G_o o)
        Bo = Afull[:, :self.ncp * 6] @ np.tile(np.eye(6), (self.ncp, 1))
        self._shift_metric = 2 * Bo.T @ Bo
        self._Go = self._Rinv.T @ (2 * Af.T @ Bo)
        if getattr(self, "static_shift", None) is not None:
            self.static_shift.metric = self._shift_metric

    def near_row_ids(self, x: np.ndarray) -> np.ndarray:
        """Ids (ascending, :meth:`Transcription.row_ids`) of the rows near a bound at
        ``x`` (at most ``max_rows``, the nearest), from every row's value."""
        pr = self.transcription
        _, gfull, _ = pr.evaluate_at(x, jacobian=True)     # (the step's QP needs it next)
        if self._compiled is not None:
            allv = self.row_values
            self._compiled.row_values(gfull, out=allv)
        else:
            kv, jv = pr.all_row_values(gfull)
            allv = np.concatenate([kv.ravel(), jv.ravel()])
        near = (allv > self.threshold) & self._eligible
        if not self.max_force_rows:
            R = np.flatnonzero(near)
            if R.size > self.max_rows:
                R = np.sort(R[np.argsort(-allv[R])[: self.max_rows]])
            return R
        # the force rows and the others each within their own budget, the nearest first
        parts = []
        for ids, cap in ((np.flatnonzero(near & ~self._force_row), self._kin_rows),
                         (np.flatnonzero(near & self._force_row), self.max_force_rows)):
            if ids.size > cap:
                ids = ids[np.argsort(-allv[ids])[:cap]]
            parts.append(ids)
        return np.sort(np.concatenate(parts))

    def _near_rows(self, x: np.ndarray):
        """:meth:`near_row_ids` as masks (K, n_knot), (K-1, n_interval) for
        :meth:`Transcription.select`."""
        pr = self.transcription
        nkv = self.K * pr.rows.n_knot
        keep = np.zeros(nkv + (self.K - 1) * pr.rows.n_interval, bool)
        keep[self.near_row_ids(x)] = True
        return (keep[:nkv].reshape(self.K, pr.rows.n_knot),
                keep[nkv:].reshape(self.K - 1, pr.rows.n_interval))

    def rows_numpy(self, x: np.ndarray) -> int:
        """The linearised rows at ``x`` through the transcription's own selection and
        Jacobian: fills ``_A`` (A' in x, [col, row]), the QP's rows in u (``_Au``,
        (A R^-1)') and the bounds; returns the row count."""
        pr = self.transcription
        sel = pr.select(*self._near_rows(x))   # keeps the evaluation at x (of every row)
        n_rows = sel.ng
        self.selected = (sel.kk, sel.cc, sel.jk, sel.ji)
        g0 = pr.g_values(x, sel)
        vals = pr.jacobian_triplets(x, sel)
        rows, cols = pr.jac_rows(sel), pr.jac_cols(sel)
        self.A[:] = 0.0
        self.A[cols, rows] = vals
        Jx = np.bincount(rows, vals * x[cols], minlength=self.max_rows)
        self.lba[:n_rows] = sel.lbg - g0 + Jx[:n_rows]
        self.uba[:n_rows] = sel.ubg - g0 + Jx[:n_rows]
        self.Au[:] = self._RinvT @ self.A
        return n_rows

    def rows_c(self, x: np.ndarray, lib) -> int:
        """:meth:`rows_numpy` in one compiled pass (``_rows.c``), the same numbers."""
        pr = self.transcription
        R = self.near_row_ids(x)
        _, g, J = pr.evaluate_at(x, jacobian=True)
        nkv = self.K * pr.rows.n_knot
        nk = int(np.searchsorted(R, nkv))
        kk, cc = np.divmod(R[:nk], pr.rows.n_knot)
        jk, ji = np.divmod(R[nk:] - nkv, pr.rows.n_interval)
        side, leg = pr.jerk_side_leg(ji)
        self.selected = (kk, cc, jk, ji)
        g = np.ascontiguousarray(g)
        J = np.ascontiguousarray(J)
        if lib.mpc_rows(nk, kk.ctypes.data, cc.ctypes.data, R.size - nk, jk.ctypes.data,
                        side.ctypes.data, leg.ctypes.data, pr.rows.n_knot, g.ctypes.data,
                        J.ctypes.data, *self._compiled.mpc_args, x.ctypes.data, self.n,
                        *self._c_out):
            return self.rows_numpy(x)         # more columns than the C's buffers
        return int(R.size)

    def step(self, ref: Reference, base, d_init: np.ndarray,
             guess: np.ndarray | None = None) -> tuple[np.ndarray, MPCStepStats]:
        """Plan one window; returns its control points (ncp, 6) and statistics.

        ``ref``/``base`` on the window's K knots; ``d_init`` (3, 6) the first control
        points (the state at the window start); ``guess`` (ncp, 6), e.g. the last
        solution shifted by one control interval.
        """
        t0 = time.perf_counter()
        pr = self.transcription
        d_fixed = np.zeros((self.ncp, 6)) if guess is None else np.array(guess, float)
        d_fixed[:3] = d_init
        pr.rebase(ref, stack_base(base), d_fixed)
        x = d_fixed[3:].ravel().copy()
        if self.opts.tool_point is not None:
            self.relever(d_fixed)
            self.qp_inputs["g"][:] = self.G @ np.asarray(d_init, float).ravel() + self._g_offset
        else:
            self.qp_inputs["g"][:] = self.G @ np.asarray(d_init, float).ravel()
        if self.static_shift is not None:
            o = self.static_shift.update(ref.t[0], ref.pose, pr.B[:, :6])
            if o.any():          # the cost tracks the reference shifted by o
                self.qp_inputs["g"][:] -= self._Go @ o
        n_rows = 0
        qp_s = 0.0
        ok, status = False, "no iteration"
        self._qp_iterations = 0
        lib = self._lib
        for _ in range(self.sqp_iterations):
            x = np.ascontiguousarray(x, dtype=float)
            self.lba[:] = -np.inf
            self.uba[:] = np.inf
            n_rows = self.rows_c(x, lib) if lib is not None else self.rows_numpy(x)
            tq = time.perf_counter()
            if self._daqp is not None:
                u, ok, status = self.solve_daqp(n_rows, x)
            else:
                self.qp_inputs["x0"][:] = self.R @ np.concatenate([x, self._slack])
                self._trigger()
                stop_if_signalled()     # CasADi's interrupt check catches the handler's
                stats = self._buf.stats()
                u, ok = self._out["x"], bool(stats.get("success", False))
                status = str(stats.get("return_status", ok))
            qp_s += time.perf_counter() - tq
            if ok:
                xs = self._Rinv @ u
                x = xs[:self.n]
                self._slack = xs[self.n:]
        d = pr.control_points(x)
        return d, MPCStepStats(status=status, success=bool(ok), rows=int(n_rows),
                               qp_time_s=qp_s, qp_iterations=int(self._qp_iterations),
                               step_time_s=time.perf_counter() - t0)

    def _qp_row_ids(self) -> np.ndarray:
        """Ids of the QP's rows in daqp's order: the linearised rows'
        (:meth:`Transcription.row_ids`), then the dead band's slack rows as -1, -2, ..."""
        return np.concatenate([self.transcription.row_ids(None, *self.selected), -1 - np.arange(self.ns)])

    def solve_daqp(self, n_rows: int, x: np.ndarray | None = None):
        """The QP in u through daqp's package, warm started from the last QP's multipliers
        of the same rows (cold again should that fail): (u, optimal, daqp's exit flag).
        ``x`` (n,) the linearisation point (its force rows' values bound them there)."""
        rows = np.concatenate([np.arange(n_rows), self.max_rows + np.arange(self.ns)])
        a_u = self.qp_inputs["a"].reshape(self.nq, -1)          # row-major (nq, n_a): A' in u
        A = a_u[:, rows].T
        lo, hi = self.qp_inputs["lba"][rows], self.qp_inputs["uba"][rows]
        # Rows of unit norm: a row the free points barely move (norm 1e-6 in u) made
        # daqp report a feasible QP infeasible at its first iteration; a row they do not
        # move at all is left out (or, when its bounds exclude its constant value, the
        # QP is infeasible, as it is)
        norm = np.sqrt(np.einsum("ij,ij->i", A, A))
        live = norm > 0.0
        if np.any(~live & ((lo > 0.0) | (hi < 0.0))):
            self.warm_start = None
            return np.zeros(self.nq), False, "-1"
        inv = 1.0 / norm[live]
        A = A[live] * inv[:, None]
        lo = np.maximum(lo[live] * inv, -1e30)
        hi = np.minimum(hi[live] * inv, 1e30)
        g = self.qp_inputs["g"]
        ids = self._qp_row_ids()[live]
        # A force or power row beyond its bound at the linearisation point within the
        # first control interval (which the fixed start mostly decides) may keep that
        # value but go no further, and the others keep their bounds; should that QP be
        # infeasible, every force row may: a force limit near the static load, or a start
        # past it, then leaves the QP feasible, and the legs track the plan that gives
        # way least instead of braking (a brake's decelerations load them most).  With
        # force rows the step is held within FORCE_TRUST of the linearisation point:
        # the forces are strongly nonlinear in the pose where the legs are weak (yaw),
        # and a free step goes where the linearisation no longer holds (tens of degrees
        # of yaw at a far knot, forces of several times the limit).
        tries = [(hi, lo)]
        if self.max_force_rows and x is not None:
            kr = (ids >= 0) & (ids < self._force_row.size)
            fr = np.flatnonzero(kr)[self._force_row[ids[kr]]]
            if fr.size:
                u0 = self.R @ np.concatenate([x, self._slack])
                at = A[fr] @ u0
                first = ids[fr] // self.transcription.rows.n_knot < self.m
                tr_rows = self._trust_rows
                A = np.vstack([A, tr_rows])
                at_tr = tr_rows @ u0
                step = FORCE_TRUST * self._trust_scale
                ids = np.concatenate([ids, _TRUST_ID - np.arange(tr_rows.shape[0])])
                tries = []
                for relax in (first, np.ones(first.size, bool)):
                    h = np.concatenate([hi, at_tr + step])
                    l = np.concatenate([lo, at_tr - step])
                    h[fr[relax]] = np.maximum(hi[fr[relax]], at[relax])
                    l[fr[relax]] = np.minimum(lo[fr[relax]], at[relax])
                    tries.append((h, l))
        dual = None if self.warm_start is None else carried_by_id(*self.warm_start, ids)
        if dual is not None and not dual.any():
            dual = None
        for hi, lo in tries:
            u, _, flag, info = self._daqp.solve(self._eye, g, A, hi, lo, dual_start=dual,
                                                iter_limit=_DAQP_ITER_LIMIT)
            self._qp_iterations += int(info["iterations"])
            if flag != _DAQP_OPTIMAL and dual is not None:     # a warm start can mislead it
                u, _, flag, info = self._daqp.solve(self._eye, g, A, hi, lo,
                                                    iter_limit=_DAQP_ITER_LIMIT)
                self._qp_iterations += int(info["iterations"])
            if flag == _DAQP_OPTIMAL:
                break
        ok = flag == _DAQP_OPTIMAL and bool(np.all(np.isfinite(u)))
        if ok:
            order = np.argsort(ids)
            self.warm_start = (ids[order], np.asarray(info["lam"], float)[order])
        else:
            self.warm_start = None
        return np.asarray(u, float), ok, str(int(flag))

    def state_at(self, d: np.ndarray, k: int) -> np.ndarray:
        """Deviation state (18,) = (delta, delta', delta'') of a window solution at knot k."""
        return self.transcription.deviation_state(d, k)

    def initial_points(self, dev_state: np.ndarray) -> np.ndarray:
        """First three control points (3, 6) for a deviation state (18,) at the window start."""
        return initial_control_points(dev_state, self.m * self.dt)

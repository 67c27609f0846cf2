"""IPOPT on the transcription: the fallback when the SQP fails, and ``solver = "ipopt"``.

IPOPT with MUMPS and the same Gauss-Newton Hessian as the SQP, plus, where the
between-knot rows are selected, the turn rows' curvature in the leg acceleration
(:class:`~.between_rows.TurnCurvature`; the SQP's line search and second-order
correction follow those curved bounds, IPOPT needs their Hessian); the constraint values
and Jacobian come from the compiled per-knot kernels through CasADi callbacks, and rows
are generated in rounds (:func:`ipopt_rounds`) as in the SQP.
"""
from __future__ import annotations

import time
from dataclasses import replace

import casadi as ca
import numpy as np

from .._signals import received, stop_if_signalled
from ..status import SolverStatus
from .sqp import BestIterate, grow_selection, missing_rows
from .stats import SolverStats
from .cost import TrackingCost
from .row_selection import RowSelection
from .between_rows import TurnCurvature
from .transcription import Transcription, carried_by_id, ccs_sparsity

__all__ = ["NumpyCallback", "solve_nlp", "ipopt_rounds"]


class NumpyCallback(ca.Callback):
    """A CasADi Function whose evaluation is a Python callable on numpy arrays."""

    def __init__(self, name, fn, sp_in, sp_out, jac=None):
        ca.Callback.__init__(self)
        self._fn, self._sp_in, self._sp_out, self._jac = fn, sp_in, sp_out, jac
        self._keep = []
        self.construct(name, {})

    def get_n_in(self):
        return len(self._sp_in)

    def get_n_out(self):
        return len(self._sp_out)

    def get_sparsity_in(self, i):
        return self._sp_in[i]

    def get_sparsity_out(self, i):
        return self._sp_out[i]

    def has_eval_buffer(self):
        return True

    def eval_buffer(self, arg, res):
        # zero copy: CasADi hands us its buffers; outputs are written as nonzeros
        ins = [np.zeros(0) if a is None else np.frombuffer(a, dtype=np.float64) for a in arg]
        for r, o in zip(res, self._fn(*ins)):
            if r is not None and len(r):  # None: the caller does not want this output
                np.frombuffer(r, dtype=np.float64)[:] = o
        return 0

    def has_jacobian(self):
        return self._jac is not None

    def get_jacobian(self, name, inames, onames, opts):
        cb = self._jac(name)
        self._keep.append(cb)
        return cb


class _StopOnSignal(ca.Callback):
    """IPOPT's iteration callback: asks IPOPT to stop once SIGINT/SIGTERM has been
    received (:func:`stewart_plan._signals.received`).  The signal's handler raises in
    one of the evaluation callbacks, which CasADi catches; IPOPT would go on for the
    rest of its iterations."""

    def __init__(self, nx: int, ng: int):
        ca.Callback.__init__(self)
        self._sp = {"x": ca.Sparsity.dense(nx, 1), "lam_x": ca.Sparsity.dense(nx, 1),
                    "g": ca.Sparsity.dense(ng, 1), "lam_g": ca.Sparsity.dense(ng, 1),
                    "f": ca.Sparsity.dense(1, 1)}
        self.construct("sp_stop_on_signal", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "stop"

    def get_sparsity_in(self, i):
        return self._sp.get(ca.nlpsol_out(i), ca.Sparsity(0, 0))

    def eval(self, arg):
        return [1 if received() is not None else 0]


def _ipopt_options(prob: Transcription, jac_cb, hess_cb, warm: bool,
                   stop: ca.Callback | None = None, constant: bool = True) -> dict:
    opts = {
        "jac_g": jac_cb, "hess_lag": hess_cb,
        "print_time": False, "calc_lam_p": False,
        "ipopt.print_level": 0, "ipopt.sb": "yes",
        "ipopt.hessian_constant": "yes" if constant else "no",
        "ipopt.tol": prob.opts.tol, "ipopt.max_iter": prob.opts.max_iter,
        "ipopt.acceptable_tol": 1e-6, "ipopt.acceptable_iter": 3,
        "ipopt.linear_solver": "mumps", "ipopt.mumps_pivot_order": 0,
    }
    if stop is not None:
        opts["iteration_callback"] = stop
    if warm:
        # a warm start that has not converged quickly will not: the caller restarts cold
        opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-5,
                     "ipopt.max_iter": min(prob.opts.max_iter, 30),
                     "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6,
                     "ipopt.warm_start_slack_bound_push": 1e-6})
    return opts


def solve_nlp(prob: Transcription, sel: RowSelection, x0: np.ndarray,
              lam0: np.ndarray | None = None, tracking: TrackingCost | None = None
              ) -> tuple[np.ndarray, SolverStats, np.ndarray]:
    """IPOPT on the rows ``sel`` (:meth:`Transcription.select`), Gauss-Newton Hessian
    (and the selected turn rows' curvature), callbacks into compiled kernels: (solution, statistics, multipliers of the selected rows).

    With ``lam0`` (multipliers of the selected rows from an earlier round) IPOPT is
    warm-started: the earlier solution is nearly optimal, so a small barrier
    parameter saves most of the iterations.  ``tracking``: the transcription's
    :class:`~.cost.TrackingCost` when the caller has it (it does not depend on the rows).
    """
    nres, rows, cols, vals, bvec = prob.cost_terms()
    nx = prob.nx
    tracking = tracking or TrackingCost(prob)
    # The dead band (see .cost) as IPOPT likes it, smooth: one variable s_r in
    # [-beta_r, beta_r] per banded residual, which the residual may use for free,
    # J = |A x - S s + c|^2.  Still a constant Gauss-Newton Hessian.
    nb = tracking.band_ids.size
    rows_e = np.concatenate([rows, tracking.band_ids])
    cols_e = np.concatenate([cols, nx + np.arange(nb)])
    vals_e = np.concatenate([vals, -np.ones(nb)])
    nv = nx + nb
    A_sp, perm = ccs_sparsity(nres, nv, rows_e, cols_e)
    A = ca.DM(A_sp, vals_e[perm])
    Hu = ca.triu(2 * ca.mtimes(A.T, A))
    hsp = Hu.sparsity()
    hnz = np.asarray(Hu.nonzeros())
    # The turn rows curve in the leg acceleration, which IPOPT must see (it cycles around
    # their bounds on the cost's Hessian alone); every other row's Hessian is left out.
    turn = TurnCurvature(prob, sel) if prob.between else None
    if turn is not None and not turn.size:
        turn = None
    if turn is None:
        hess_fn = lambda xv, p, lf, lg: [lf[0] * hnz]  # noqa: E731
    else:
        hsp, hess_fn = _with_curvature(hsp, hnz, turn, nv, nx)
    x = ca.MX.sym("x", nv)
    f = ca.sumsqr(ca.mtimes(A, x) + ca.DM(bvec))
    D = ca.Sparsity.dense
    ng = sel.ng
    sp_x, sp_p, sp_g = D(nv, 1), D(0, 1), D(ng, 1)
    jac_sp = ca.horzcat(prob.jac_sp(sel), ca.Sparsity(ng, nb)) if nb else prob.jac_sp(sel)

    def jac_of_g(name):
        return NumpyCallback(name, lambda xv, p, gout: [prob.g_jacobian(xv[:nx], sel), np.zeros(0)],
                             [sp_x, sp_p, sp_g], [jac_sp, D(ng, 0)])

    # (IPOPT asks for the Jacobian at most points it evaluates: one evaluation of both)
    g_cb = NumpyCallback("sp_g", lambda xv, p: [prob.g_values(xv[:nx], sel, jacobian=True)],
                         [sp_x, sp_p], [sp_g],
                         jac=jac_of_g)
    jac_cb = NumpyCallback("sp_jac_g", lambda xv, p: [prob.g_values(xv[:nx], sel),
                                                      prob.g_jacobian(xv[:nx], sel)],
                           [sp_x, sp_p], [sp_g, jac_sp])
    hess_cb = NumpyCallback("sp_hess_l", hess_fn, [sp_x, sp_p, D(1, 1), sp_g], [hsp])
    t0 = time.perf_counter()
    g = g_cb(x, ca.MX(0, 1))
    stop_cb = _StopOnSignal(nv, ng)
    solver = ca.nlpsol("sp_plan", "ipopt", {"x": x, "f": f, "g": g},
                       _ipopt_options(prob, jac_cb, hess_cb, lam0 is not None, stop_cb,
                                      constant=turn is None))
    setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    beta = tracking.beta[tracking.band_ids]
    s0 = np.clip(tracking.residual(np.asarray(x0, float))[tracking.band_ids], -beta, beta)
    args = {"x0": np.concatenate([x0, s0]), "lbg": sel.lbg, "ubg": sel.ubg,
            "lbx": np.concatenate([np.full(nx, -np.inf), -beta]),
            "ubx": np.concatenate([np.full(nx, np.inf), beta])}
    if lam0 is not None:
        args["lam_g0"] = lam0
    sol = solver(**args)
    # a signal whose handler ran in one of the callbacks: CasADi catches the exception
    # and returns ("NonIpopt_Exception_Thrown"); the run stops here all the same
    stop_if_signalled()
    solve = time.perf_counter() - t1
    st = solver.stats()
    text = st.get("return_status", "unknown")
    stats = SolverStats(status=SolverStatus.from_ipopt(text), message=text,
                        success=bool(st.get("success", False)),
                        iterations=int(st.get("iter_count", 0)), solve_time_s=solve,
                        setup_time_s=setup, rows=int(ng), variables=int(nv))
    return np.asarray(sol["x"]).ravel()[:nx], stats, np.asarray(sol["lam_g"]).ravel()


def _with_curvature(hsp: ca.Sparsity, hnz: np.ndarray, turn: TurnCurvature, nv: int,
                    nx: int):
    """The upper-triangle Hessian sparsity of the cost's ``hsp`` (nonzeros ``hnz``) and
    the turn rows' curvature (:class:`~.between_rows.TurnCurvature`), and the Hessian
    callback's function (x, p, lam_f, lam_g) -> [nonzeros]."""
    hc, hr = hsp.get_col(), hsp.row()
    key_h = np.asarray(hc, np.int64) * nv + np.asarray(hr, np.int64)
    key_t = turn.cols.astype(np.int64) * nv + turn.rows.astype(np.int64)
    keys = np.union1d(key_h, key_t)                     # sorted: column-major (CCS) order
    sp, _ = ccs_sparsity(nv, nv, keys % nv, keys // nv)
    at_h = np.searchsorted(keys, key_h)
    at_t = np.searchsorted(keys, key_t)
    n = keys.size

    def hess(xv, p, lf, lg):
        out = np.zeros(n)
        out[at_h] = lf[0] * hnz
        out += np.bincount(at_t, weights=turn.values(xv[:nx], lg), minlength=n)
        return [out]
    return sp, hess


def ipopt_rounds(prob: Transcription, half: Transcription, x: np.ndarray, sel_k, sel_j,
                 level: float, best: BestIterate) -> tuple[np.ndarray, SolverStats]:
    """IPOPT with row generation: solve on the selected rows, add the rows the solution
    uses up more than half the margin of, again (at most ``max_rounds``)."""
    total_solve = total_setup = 0.0
    iters = 0
    stats = None
    lam, ids = None, None
    rnd = 0
    for rnd in range(prob.opts.max_rounds):
        sel = prob.select(sel_k, sel_j)
        new_ids = prob.row_ids(sel)
        lam0 = None if lam is None else carried_by_id(ids, lam, new_ids)
        x_prev = x
        x, stats, lam_g = solve_nlp(prob, sel, x, lam0, best.tracking)
        if not stats.success and lam0 is not None:
            # a warm start can stall (the new rows pull far from the old optimum):
            # start the round again cold from the same point
            total_solve += stats.solve_time_s
            total_setup += stats.setup_time_s
            iters += stats.iterations
            x, stats, lam_g = solve_nlp(prob, sel, x_prev, None, best.tracking)
        order = np.argsort(new_ids)
        ids, lam = new_ids[order], lam_g[order]
        total_solve += stats.solve_time_s
        total_setup += stats.setup_time_s
        iters += stats.iterations
        best.offer(x, f"ipopt round {rnd + 1}")
        if not stats.success or not np.all(np.isfinite(x)):
            stats = replace(stats, success=False)
            break
        _, g, _ = prob.evaluate(prob.control_points(x), jacobian=False)
        # Another round only for rows that use up more than half of their margin: the
        # margins are there to absorb exactly this, so a row just past its margin
        # bound still keeps the limit by a clear distance.
        new_k, new_j = missing_rows(half, g, sel_k, sel_j)
        if not new_k.any() and not new_j.any():
            break
        sel_k, sel_j = grow_selection(prob, g, sel_k, sel_j, new_k, new_j, level)
    return x, replace(stats, solve_time_s=total_solve, setup_time_s=total_setup,
                      iterations=iters, rounds=rnd + 1)

"""Motion-compensation planning: an optimal, limit-respecting upper-platform trajectory.

The decision is the deviation ``delta(t) = q_U(t) - r(t)`` of the upper world pose
from its reference, a uniform cubic B-spline per DOF with one control point per knot
(period ``dt``).  A uniform cubic B-spline is exactly a triple integrator with
piecewise-constant jerk, so pose, rate and acceleration at the knots are linear in
the control points:

    delta_k   = (d_k + 4 d_{k+1} + d_{k+2}) / 6
    delta'_k  = (d_{k+2} - d_k) / (2 dt)
    delta''_k = (d_k - 2 d_{k+1} + d_{k+2}) / dt^2
    jerk_k    = (-d_k + 3 d_{k+1} - 3 d_{k+2} + d_{k+3}) / dt^3   (on [t_k, t_k+1])

The initial state fixes the first three control points; stitching receding-horizon
windows is sharing control points, so the plan is continuous in position, speed and
acceleration by construction.

Cost: sum_k |W (delta_k)|^2 + |W tau^3 jerk_k|^2 (W per DOF, in 1/mm and 1/deg).  With
the disturbance within reach, delta = 0 is feasible and has zero cost, so the plan
*is* the reference.  Hard constraints at every knot: stroke within [margin,
S - margin], psi/gamma (and tilt under the hardware model) within the limits minus a
margin, leg speed and acceleration within the actuator limits (exact, by AD,
including the base's own rates and accelerations), and the leg jerk between knots
(so the smoother reaches every knot on time).

Solver: IPOPT (MUMPS) with a Gauss-Newton Hessian (the cost Hessian, constant), the
constraint values and Jacobians from a compiled per-knot CasADi function evaluated
over all knots at once (C, OpenMP), only the constraint rows that can become active
(rows near their bounds under exact inversion, then any row found violated, until
none is), and only the knots in windows where exact inversion breaks a limit (with
transition buffers); elsewhere the plan is the exact inversion.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Iterable, Sequence

import casadi as ca
import numpy as np

from .errors import SolverError, input_error
from .files import POSE_DOFS
from .geometry import DEG, Platform
from .kinematics import Kinematics, LegStates, rate_expressions

__all__ = ["Reference", "PlannerOptions", "Plan", "Baseline", "plan_motion",
           "plan_receding", "baseline", "hold_reference", "path_reference", "apply_washout",
           "residual_stats"]

# B-spline stencils (value, rate, acceleration) on control points k, k+1, k+2
_C0 = np.array([1.0, 4.0, 1.0]) / 6.0
_C1 = np.array([-1.0, 0.0, 1.0]) / 2.0      # / dt
_C2 = np.array([1.0, -2.0, 1.0])            # / dt^2
_C3 = np.array([-1.0, 3.0, -3.0, 1.0])      # / dt^3
_SI_TO_FILE = np.array([1e3, 1e3, 1e3, 1 / DEG, 1 / DEG, 1 / DEG])  # m->mm, rad->deg


# --------------------------------------------------------------------------- containers

@dataclass(frozen=True)
class Reference:
    """What the upper platform should do in {abs}: (K,) times and (K, 6) pose, rate, acc (SI)."""

    t: np.ndarray
    pose: np.ndarray
    rate: np.ndarray
    acc: np.ndarray


@dataclass(frozen=True)
class PlannerOptions:
    """Planner settings (SI; problem-file keys in brackets, see the README).

    weights:       per-DOF weight on the deviation, per mm (x, y, z) and per deg
                   (rx, ry, rz) [``weights``]
    jerk_weight:   tau^3 in s^3: a deviation jerk of J mm/s^3 costs like J*tau^3 mm
                   [``jerk_weight_s3``]
    stroke_margin: m kept from both stroke ends [``stroke_margin_mm``]
    joint_margin:  rad kept from the joint limits [``joint_margin_deg``]
    speed_margin, accel_margin, jerk_margin: fractions of the actuator limits kept
                   free [``speed_margin``, ``accel_margin``, ``jerk_margin``]
    windows:       optimise only around the places where exact inversion breaks a
                   limit [``windows``]; ``buffer``: s of transition on each side
                   [``buffer_s``]
    horizon, step: receding-horizon window and step, s; 0 = single shot
                   [``horizon_s``, ``step_s``]
    """

    dt: float = 0.01
    weights: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    jerk_weight: float = 0.02
    stroke_margin: float = 0.5e-3
    joint_margin: float = 0.1 * DEG
    speed_margin: float = 0.01
    accel_margin: float = 0.01
    jerk_margin: float = 0.05
    windows: bool = True
    buffer: float = 1.5
    horizon: float = 0.0
    step: float = 0.0
    max_iter: int = 200
    tol: float = 1e-8
    active_threshold: float = 0.5
    max_rounds: int = 8
    progress: bool = False


@dataclass(frozen=True)
class Plan:
    """A planned upper-platform trajectory over the knots (SI, time first).

    ``upper``/``upper_rate``/``upper_acc`` (K, 6) world pose of the upper platform;
    ``base*`` the lower platform; ``reference*`` the reference; ``legs`` the leg states
    from :class:`Kinematics` (length, stroke, velocity, acceleration, psi, gamma,
    tilt, Jacobians); ``leg_jerk`` (K, 6) m/s^3 between knots (last row repeats);
    ``residual`` = upper - reference (K, 6); ``solver`` statistics; ``control_points``
    (K + 2, 6) of the deviation spline.
    """

    t: np.ndarray
    upper: np.ndarray
    upper_rate: np.ndarray
    upper_acc: np.ndarray
    base: np.ndarray
    base_rate: np.ndarray
    base_acc: np.ndarray
    reference: np.ndarray
    legs: LegStates
    leg_jerk: np.ndarray
    residual: np.ndarray
    solver: dict
    control_points: np.ndarray
    platform: Platform

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0]) if self.t.size > 1 else 0.0

    def residual_stats(self, tol_m: float = 1e-6, tol_rad: float = 1e-5) -> dict:
        return residual_stats(self.t, self.residual, tol_m, tol_rad)

    @property
    def compensated(self) -> bool:
        """True when the reference is met everywhere (to 1e-6 m, 1e-5 rad)."""
        return not any(v["partial"] for v in self.residual_stats().values())


@dataclass(frozen=True)
class Baseline:
    """Exact inversion with legs clipped to the stroke, and the pose it really gives."""

    t: np.ndarray
    commanded_stroke: np.ndarray   # (K, 6) m, clipped
    upper: np.ndarray              # (K, 6) world pose the clipped legs produce (FK)
    reference: np.ndarray
    residual: np.ndarray           # upper - reference
    legs: LegStates                # at the real pose, rates by finite differences
    clipped: np.ndarray            # (K, 6) bool: leg clipped at that knot


# --------------------------------------------------------------------------- references

def _uniform_grid(t: np.ndarray, what: str = "t") -> float:
    t = np.asarray(t, float)
    if t.ndim != 1 or t.size < 2:
        raise input_error("the horizon must hold at least two knots", key=what)
    d = np.diff(t)
    dt = float(np.mean(d))
    if not np.all(np.abs(d - dt) <= 1e-9 * max(1.0, abs(t[-1]))):
        raise input_error("knot times must be uniformly spaced", key=what)
    if dt <= 0:
        raise input_error("knot times must increase", key=what)
    return dt


def hold_reference(t: np.ndarray, pose: np.ndarray) -> Reference:
    """Hold a fixed world pose (6,) SI over the knot times (K,)."""
    t = np.asarray(t, float)
    pose = np.asarray(pose, float).reshape(6)
    z = np.zeros((t.size, 6))
    return Reference(t, np.tile(pose, (t.size, 1)), z, z.copy())


def path_reference(t: np.ndarray, pose: np.ndarray, rate: np.ndarray, acc: np.ndarray) -> Reference:
    """A task path in the world: (K, 6) pose, rate and acceleration on the knot times."""
    return Reference(np.asarray(t, float), np.asarray(pose, float), np.asarray(rate, float),
                     np.asarray(acc, float))


def apply_washout(ref: Reference, base_pose: np.ndarray, dofs: Iterable[str],
                  cutoff_period: float) -> Reference:
    """Let the reference follow the base's slow motion on chosen DOFs.

    On each DOF in ``dofs`` the reference gains the output of a critically damped
    second-order low-pass filter (cut-off period ``cutoff_period`` s) of the base
    pose, started at rest at the base's first value minus nothing else — so drift
    slower than the cut-off is followed and faster motion is compensated.  The
    filter states give the rate, and its ODE the acceleration, consistently.
    """
    dofs = list(dofs)
    if not dofs:
        return ref
    idx = [POSE_DOFS.index(d) for d in dofs]
    w = 2 * math.pi / cutoff_period
    t = ref.t
    u = np.asarray(base_pose, float)[:, idx]
    x = np.empty_like(u)
    v = np.empty_like(u)
    x[0] = u[0]
    v[0] = 0.0
    # RK4 with the input interpolated linearly inside each knot interval
    def f(xx, vv, uu):
        return vv, w * w * (uu - xx) - 2 * w * vv
    for k in range(t.size - 1):
        h = t[k + 1] - t[k]
        u0, u1 = u[k], u[k + 1]
        um = 0.5 * (u0 + u1)
        k1x, k1v = f(x[k], v[k], u0)
        k2x, k2v = f(x[k] + 0.5 * h * k1x, v[k] + 0.5 * h * k1v, um)
        k3x, k3v = f(x[k] + 0.5 * h * k2x, v[k] + 0.5 * h * k2v, um)
        k4x, k4v = f(x[k] + h * k3x, v[k] + h * k3v, u1)
        x[k + 1] = x[k] + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v[k + 1] = v[k] + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    a = w * w * (u - x) - 2 * w * v
    pose, rate, acc = ref.pose.copy(), ref.rate.copy(), ref.acc.copy()
    pose[:, idx] += x
    rate[:, idx] += v
    acc[:, idx] += a
    return Reference(t, pose, rate, acc)


def residual_stats(t: np.ndarray, residual: np.ndarray, tol_m: float = 1e-6,
                   tol_rad: float = 1e-5) -> dict:
    """RMS and max |residual| per DOF in file units (``x_mm`` ... ``rz_deg``).

    ``partial`` is True where |residual| exceeds the tolerance somewhere; ``intervals``
    lists [t_start_s, t_end_s, worst] for each maximal interval where it does.
    """
    out = {}
    for j, d in enumerate(POSE_DOFS):
        unit = "mm" if j < 3 else "deg"
        tol = tol_m if j < 3 else tol_rad
        r = residual[:, j]
        bad = np.abs(r) > tol
        intervals = []
        if np.any(bad):
            edges = np.flatnonzero(np.diff(np.concatenate([[0], bad.astype(int), [0]])))
            for s, e in zip(edges[::2], edges[1::2]):
                seg = r[s:e]
                worst = seg[np.argmax(np.abs(seg))] * _SI_TO_FILE[j]
                intervals.append([float(t[s]), float(t[e - 1]), float(worst)])
        out[f"{d}_{unit}"] = {
            "rms": float(np.sqrt(np.mean(r ** 2)) * _SI_TO_FILE[j]),
            "max": float(np.max(np.abs(r)) * _SI_TO_FILE[j]) if r.size else 0.0,
            "partial": bool(np.any(bad)),
            "intervals": intervals,
        }
    return out


# --------------------------------------------------------------------------- the NLP

class _Callback(ca.Callback):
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

    def eval(self, arg):
        return self._fn(*[np.asarray(a) for a in arg])

    def has_jacobian(self):
        return self._jac is not None

    def get_jacobian(self, name, inames, onames, opts):
        cb = self._jac(name)
        self._keep.append(cb)
        return cb


def _ccs(nrow: int, ncol: int, rows: np.ndarray, cols: np.ndarray):
    """CCS sparsity of unique (row, col) pairs and the permutation into its nonzeros."""
    order = np.lexsort((rows, cols))
    colind = np.searchsorted(cols[order], np.arange(ncol + 1))
    sp = ca.Sparsity(nrow, ncol, colind.astype(np.int64).tolist(),
                     rows[order].astype(np.int64).tolist())
    return sp, order


class _KnotModel:
    """Per-knot constraint function g(y, b) and its Jacobian dg/dy, compiled once.

    y = (q_U, dq_U, ddq_U) (18), b = (q_B, dq_B, ddq_B) (18).  g stacks leg length,
    psi, gamma, speed, acceleration and (hardware model) cos(tilt), 6 each.
    """

    def __init__(self, platform: Platform):
        self.platform = platform
        y = ca.SX.sym("y", 18)
        b = ca.SX.sym("b", 18)
        ex = rate_expressions(platform, y[0:6], b[0:6], y[6:12], b[6:12], y[12:18], b[12:18])
        parts = [ex["length"], ex["psi"], ex["gamma"], ex["velocity"], ex["acceleration"]]
        self.names = ["length", "psi", "gamma", "speed", "accel"]
        if platform.tilt_limit is not None:
            parts.append(ex["cos_tilt"])
            self.names.append("cos_tilt")
        g = ca.vertcat(*parts)
        self.ng = g.shape[0]
        J = ca.jacobian(g, y)
        self.f = ca.Function("sp_knot_g", [y, b], [ca.densify(g),
                                                    ca.densify(ca.reshape(J, self.ng * 18, 1))])
        from ._cbuild import compile_kernels
        ker = compile_kernels([self.f], "sp_plan_" + platform.fingerprint()
                              + ("h" if platform.tilt_limit is not None else "p"))
        self._kernel = None if ker is None else ker["sp_knot_g"]
        self._maps: dict[int, ca.Function] = {}

    def __call__(self, Y: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """g (K, ng) and dg/dy (K, ng, 18) over all knots."""
        n = Y.shape[0]
        if self._kernel is not None:
            g, J = self._kernel(Y, B)
        else:
            if n not in self._maps:
                self._maps[n] = self.f.map(n)
            g, J = self._maps[n](Y.T, B.T)
            g, J = np.asarray(g).T, np.asarray(J).T
        return g, J.reshape(n, 18, self.ng).transpose(0, 2, 1)

    def bounds(self, opts: PlannerOptions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Lower and upper bounds of g (ng,) with the margins, and a row scale."""
        p = self.platform
        lo, hi, sc = [], [], []
        m_ang = opts.joint_margin
        for name in self.names:
            if name == "length":
                lo.append(p.min_length + opts.stroke_margin)
                hi.append(p.max_length - opts.stroke_margin)
                sc.append(p.stroke)
            elif name in ("psi", "gamma"):
                lim = p.psi_limit - m_ang
                lo.append(-lim), hi.append(lim), sc.append(p.psi_limit)
            elif name == "speed":
                lim = p.max_speed * (1 - opts.speed_margin)
                lo.append(-lim), hi.append(lim), sc.append(p.max_speed)
            elif name == "accel":
                lim = p.max_accel * (1 - opts.accel_margin)
                lo.append(-lim), hi.append(lim), sc.append(p.max_accel)
            elif name == "cos_tilt":
                lo.append(math.cos(p.tilt_limit - m_ang)), hi.append(1.0 + 1.0), sc.append(1.0)
        rep = lambda v: np.repeat(np.asarray(v, float), 6)
        return rep(lo), rep(hi), rep(sc)

    def true_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds of g without margins (what 'feasible' means)."""
        return self.bounds(PlannerOptions(stroke_margin=0.0, joint_margin=0.0, speed_margin=0.0,
                                          accel_margin=0.0))[:2]


class _Problem:
    """One transcription: knots [0, K), control points [0, K + 2), some of them free."""

    def __init__(self, model: _KnotModel, opts: PlannerOptions, dt: float, ref: Reference,
                 base: np.ndarray, d_fixed: np.ndarray, free_cp: np.ndarray):
        self.model, self.opts, self.dt = model, opts, dt
        self.ref = ref
        self.B = base                           # (K, 18)
        self.K = ref.t.size
        self.d_fixed = d_fixed                  # (K + 2, 6): values of non-free control points
        self.free_cp = free_cp                  # (K + 2,) bool
        self.cp_index = -np.ones(self.K + 2, dtype=np.int64)
        self.cp_index[free_cp] = np.arange(int(free_cp.sum()))
        self.nx = int(free_cp.sum()) * 6
        self.glo, self.ghi, self.gsc = model.bounds(opts)
        self.jmax = model.platform.max_jerk * (1 - opts.jerk_margin)
        self.n_eval = 0

    # -- spline algebra
    def control_points(self, x: np.ndarray) -> np.ndarray:
        d = self.d_fixed.copy()
        d[self.free_cp] = np.asarray(x, float).reshape(-1, 6)
        return d

    def states(self, d: np.ndarray) -> np.ndarray:
        """(K, 18) upper states (pose, rate, acc) = reference + spline deviation."""
        dt = self.dt
        d0, d1, d2 = d[:-2], d[1:-1], d[2:]
        dev = (d0 + 4 * d1 + d2) / 6
        ddev = (d2 - d0) / (2 * dt)
        dddev = (d0 - 2 * d1 + d2) / dt ** 2
        return np.hstack([self.ref.pose + dev, self.ref.rate + ddev, self.ref.acc + dddev])

    def evaluate(self, d: np.ndarray):
        self.n_eval += 1
        Y = self.states(d)
        g, J = self.model(Y, self.B)
        return Y, g, J

    # -- rows
    def all_row_values(self, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normalised violation of every row: (K, ng) knot rows and (K-1, 6) jerk rows.

        Value 1 = at the (margin) bound, > 1 = beyond it.
        """
        mid = 0.5 * (self.glo + self.ghi)
        half = 0.5 * (self.ghi - self.glo)
        knot = np.abs(g - mid) / half
        if "cos_tilt" in self.model.names:  # one-sided: cos(tilt) >= lo
            j = self.model.names.index("cos_tilt") * 6
            lo = self.glo[j:j + 6]
            knot[:, j:j + 6] = (1 - g[:, j:j + 6]) / (1 - lo)
        a = g[:, 24:30]
        jerk = np.abs(np.diff(a, axis=0)) / (self.jmax * self.dt)
        return knot, jerk

    def select(self, knot_rows: np.ndarray, jerk_rows: np.ndarray):
        """Fix the selected rows (boolean masks (K, ng), (K-1, 6)) and build sparsity."""
        # rows whose every control point is fixed cannot be influenced: drop them
        kk, cc = np.nonzero(knot_rows)
        infl = self.free_cp[kk] | self.free_cp[kk + 1] | self.free_cp[kk + 2]
        kk, cc = kk[infl], cc[infl]
        jk, ji = np.nonzero(jerk_rows)
        infl = (self.free_cp[jk] | self.free_cp[jk + 1] | self.free_cp[jk + 2]
                | self.free_cp[jk + 3])
        jk, ji = jk[infl], ji[infl]
        self.kk, self.cc, self.jk, self.ji = kk, cc, jk, ji
        self.ng_sel = kk.size + jk.size
        # jacobian triplets: knot rows touch cps k..k+2, jerk rows k..k+3, 6 DOFs each
        r1 = np.repeat(np.arange(kk.size), 18)
        cp1 = (kk[:, None, None] + np.arange(3)[None, :, None]).repeat(6, axis=2).reshape(-1)
        dof1 = np.tile(np.arange(6), kk.size * 3)
        r2 = kk.size + np.repeat(np.arange(jk.size), 24)
        cp2 = (jk[:, None, None] + np.arange(4)[None, :, None]).repeat(6, axis=2).reshape(-1)
        dof2 = np.tile(np.arange(6), jk.size * 4)
        rows = np.concatenate([r1, r2])
        cps = np.concatenate([cp1, cp2])
        dofs = np.concatenate([dof1, dof2])
        keep = self.free_cp[cps]
        self._keep = keep
        cols = self.cp_index[cps[keep]] * 6 + dofs[keep]
        self.jac_sp, self._perm = _ccs(self.ng_sel, self.nx, rows[keep], cols)
        # scaled bounds of the selected rows
        sc = self.gsc[cc]
        lo = self.glo[cc] / sc
        hi = self.ghi[cc] / sc
        jl = np.full(jk.size, -self.jmax * self.dt / self.model.platform.max_accel)
        self.lbg = np.concatenate([lo, jl])
        self.ubg = np.concatenate([hi, -jl])
        self._cache_x = None

    def _eval_cached(self, x):
        x = np.asarray(x, float).ravel()
        if self._cache_x is None or not np.array_equal(x, self._cache_x):
            d = self.control_points(x)
            self._cache = self.evaluate(d)
            self._cache_x = x.copy()
        return self._cache

    def g_values(self, x) -> np.ndarray:
        _, g, _ = self._eval_cached(x)
        vals = g[self.kk, self.cc] / self.gsc[self.cc]
        a = g[:, 24:30]
        jv = (a[self.jk + 1, self.ji] - a[self.jk, self.ji]) / self.model.platform.max_accel
        return np.concatenate([vals, jv])

    def g_jacobian(self, x) -> np.ndarray:
        """Nonzeros of dg_sel/dx in CCS order."""
        _, g, J = self._eval_cached(x)
        dt = self.dt
        Jr = J[self.kk, self.cc, :] / self.gsc[self.cc][:, None]        # (n, 18)
        blk = (_C0[None, :, None] * Jr[:, None, 0:6] + (_C1 / dt)[None, :, None] * Jr[:, None, 6:12]
               + (_C2 / dt ** 2)[None, :, None] * Jr[:, None, 12:18])   # (n, 3, 6)
        Ja = J[:, 24:30, :] / self.model.platform.max_accel             # (K, 6, 18)
        def ablk(k, i):
            A = Ja[k, i, :]
            return (_C0[None, :, None] * A[:, None, 0:6] + (_C1 / dt)[None, :, None] * A[:, None, 6:12]
                    + (_C2 / dt ** 2)[None, :, None] * A[:, None, 12:18])
        jb = np.zeros((self.jk.size, 4, 6))
        if self.jk.size:
            jb[:, 1:4] += ablk(self.jk + 1, self.ji)
            jb[:, 0:3] -= ablk(self.jk, self.ji)
        vals = np.concatenate([blk.reshape(-1), jb.reshape(-1)])[self._keep]
        return vals[self._perm]

    # -- cost: sum |W A x + b|^2, a sparse least-squares term
    def cost_terms(self):
        """Sparse A (as triplets) and b for the weighted deviation and jerk residuals."""
        K, dt = self.K, self.dt
        W = np.asarray(self.opts.weights, float) * _SI_TO_FILE   # per SI unit
        tau3 = self.opts.jerk_weight ** 3
        rows, cols, vals, b = [], [], [], []
        nres = 0
        for stencil, nk, scale in ((_C0, K, 1.0), (_C3, K - 1, tau3 / dt ** 3)):
            m = stencil.size
            for j in range(6):
                k = np.arange(nk)
                cp = k[:, None] + np.arange(m)[None, :]                # (nk, m)
                coef = np.broadcast_to(stencil * scale * W[j], cp.shape)
                free = self.free_cp[cp]
                rr = nres + np.broadcast_to(k[:, None], cp.shape)
                rows.append(rr[free]); cols.append(self.cp_index[cp[free]] * 6 + j)
                vals.append(coef[free])
                fixed = (coef * np.where(free, 0.0, self.d_fixed[cp, j])).sum(axis=1)
                b.append(fixed)
                nres += nk
        rows = np.concatenate(rows); cols = np.concatenate(cols); vals = np.concatenate(vals)
        return nres, rows, cols, vals, np.concatenate(b)


def _solve_nlp(prob: _Problem, x0: np.ndarray) -> tuple[np.ndarray, dict]:
    """IPOPT on the selected rows, Gauss-Newton Hessian, callbacks into compiled kernels."""
    nres, rows, cols, vals, bvec = prob.cost_terms()
    nx = prob.nx
    A_sp, perm = _ccs(nres, nx, rows, cols)
    A = ca.DM(A_sp, vals[perm].tolist())
    H = 2 * ca.mtimes(A.T, A)
    Hu = ca.triu(H)
    x = ca.MX.sym("x", nx)
    r = ca.mtimes(A, x) + ca.DM(bvec)
    f = ca.sumsqr(r)
    D = ca.Sparsity.dense
    ng = prob.ng_sel
    sp_x, sp_p, sp_g = D(nx, 1), D(0, 1), D(ng, 1)

    def g_fn(xv, p):
        return [ca.DM(prob.g_values(xv))]

    def jac_fn(xv, p):
        return [ca.DM(prob.g_values(xv)), ca.DM(prob.jac_sp, prob.g_jacobian(xv))]

    def jac_of_g(name):
        return _Callback(name, lambda xv, p, gout: [ca.DM(prob.jac_sp, prob.g_jacobian(xv)),
                                                    ca.DM(ng, 0)],
                         [sp_x, sp_p, sp_g], [prob.jac_sp, D(ng, 0)])

    g_cb = _Callback("sp_g", g_fn, [sp_x, sp_p], [sp_g], jac=jac_of_g)
    jac_cb = _Callback("sp_jac_g", jac_fn, [sp_x, sp_p], [sp_g, prob.jac_sp])
    hsp = Hu.sparsity()

    def hess_fn(xv, p, lam_f, lam_g):
        return [ca.DM(hsp, (lam_f.item() * Hu).nonzeros())]

    hess_cb = _Callback("sp_hess_l", hess_fn, [sp_x, sp_p, D(1, 1), sp_g], [hsp])
    opts = {
        "jac_g": jac_cb, "hess_lag": hess_cb,
        "print_time": False, "calc_lam_p": False,
        "ipopt.print_level": 0, "ipopt.sb": "yes", **_IPOPT_EXTRA,
        "ipopt.hessian_constant": "yes",
        "ipopt.tol": prob.opts.tol, "ipopt.max_iter": prob.opts.max_iter,
        "ipopt.mu_strategy": "adaptive",
        "ipopt.acceptable_tol": 1e-6, "ipopt.acceptable_iter": 5,
        "ipopt.linear_solver": "mumps",
    }
    t0 = time.perf_counter()
    g = g_cb(x, ca.MX(0, 1))
    solver = ca.nlpsol("sp_plan", "ipopt", {"x": x, "f": f, "g": g}, opts)
    setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    sol = solver(x0=x0, lbg=prob.lbg, ubg=prob.ubg)
    solve = time.perf_counter() - t1
    st = solver.stats()
    info = {"status": st.get("return_status", "unknown"), "success": bool(st.get("success", False)),
            "iterations": int(st.get("iter_count", 0)), "solve_time_s": solve,
            "setup_time_s": setup, "rows": int(ng), "variables": int(nx)}
    return np.asarray(sol["x"]).ravel(), info


# --------------------------------------------------------------------------- drivers

def _stack_base(base) -> np.ndarray:
    return np.hstack([np.asarray(base.pose, float), np.asarray(base.rate, float),
                      np.asarray(base.acc, float)])


def _initial_control_points(delta0: np.ndarray, ddelta0: np.ndarray, dddelta0: np.ndarray,
                            dt: float) -> np.ndarray:
    """The three control points (3, 6) that give a deviation state at the first knot."""
    M = np.array([_C0, _C1 / dt, _C2 / dt ** 2])
    return np.linalg.solve(M, np.vstack([delta0, ddelta0, dddelta0]))


_IPOPT_EXTRA: dict = {}
_model_cache: dict[str, _KnotModel] = {}


def _model(platform: Platform) -> _KnotModel:
    key = platform.fingerprint() + platform.joint_model
    if key not in _model_cache:
        _model_cache[key] = _KnotModel(platform)
    return _model_cache[key]


def _dilate(mask: np.ndarray, n: int) -> np.ndarray:
    if n <= 0 or not mask.any():
        return mask.copy()
    c = np.convolve(mask.astype(float), np.ones(2 * n + 1), mode="same")
    return c > 0.5


def _violation_mask(prob: _Problem, g: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray]:
    knot, jerk = prob.all_row_values(g)
    return knot > level, jerk > level


def plan_window(kin: Kinematics, ref: Reference, base, opts: PlannerOptions,
                d_init: np.ndarray) -> tuple[np.ndarray, dict]:
    """Solve one window; ``d_init`` (3, 6) fixes its first three control points.

    Returns the control points (K + 2, 6) and solver statistics.
    """
    model = _model(kin.platform)
    K = ref.t.size
    dt = _uniform_grid(ref.t)
    B = _stack_base(base)
    d_fixed = np.zeros((K + 2, 6))
    d_fixed[:3] = d_init
    # exact inversion after the initial transient: which rows break a limit?
    probe = _Problem(model, opts, dt, ref, B, d_fixed, np.zeros(K + 2, bool))
    _, g0, _ = probe.evaluate(d_fixed)
    knot_v, jerk_v = _violation_mask(probe, g0, 1.0)
    bad_knots = knot_v.any(axis=1)
    bad_knots[:-1] |= jerk_v.any(axis=1)
    stats = {"status": "reference_feasible", "success": True, "iterations": 0,
             "solve_time_s": 0.0, "setup_time_s": 0.0, "rows": 0, "variables": 0,
             "rounds": 0, "windows": []}
    if not bad_knots.any():
        return d_fixed, stats
    # free control points: windows around the bad knots, plus buffers
    if opts.windows:
        free_knots = _dilate(bad_knots, int(round(opts.buffer / dt)))
    else:
        free_knots = np.ones(K, bool)
    free_cp = np.zeros(K + 2, bool)
    free_cp[:K] |= free_knots
    free_cp[2:] |= free_knots
    free_cp[1:K + 1] |= free_knots
    free_cp[:3] = False
    edges = np.flatnonzero(np.diff(np.concatenate([[0], free_knots.astype(int), [0]])))
    stats["windows"] = [[float(ref.t[s]), float(ref.t[min(e, K) - 1])] for s, e in
                        zip(edges[::2], edges[1::2])]
    prob = _Problem(model, opts, dt, ref, B, d_fixed, free_cp)
    level = opts.active_threshold
    sel_k, sel_j = _violation_mask(prob, g0, level)
    x = np.zeros(prob.nx)
    total_solve = total_setup = 0.0
    iters = 0
    info = {}
    for rnd in range(opts.max_rounds):
        prob.select(sel_k, sel_j)
        x, info = _solve_nlp(prob, x)
        total_solve += info["solve_time_s"]
        total_setup += info["setup_time_s"]
        iters += info["iterations"]
        d = prob.control_points(x)
        _, g, _ = prob.evaluate(d)
        kv, jv = _violation_mask(prob, g, 1.0 + 1e-6)
        new_k = kv & ~sel_k
        new_j = jv & ~sel_j
        if not new_k.any() and not new_j.any():
            break
        # add the violated rows and their neighbours in time
        grow = int(round(0.1 / dt))
        sel_k |= _dilate_rows(new_k, grow) & (prob.all_row_values(g)[0] > level * 0.5)
        sel_k |= new_k
        sel_j |= _dilate_rows(new_j, grow) & (prob.all_row_values(g)[1] > level * 0.5)
        sel_j |= new_j
    stats.update(info)
    stats.update(solve_time_s=total_solve, setup_time_s=total_setup, iterations=iters,
                 rounds=rnd + 1)
    return prob.control_points(x), stats


def _dilate_rows(mask: np.ndarray, n: int) -> np.ndarray:
    out = mask.copy()
    for s in range(1, n + 1):
        out[s:] |= mask[:-s]
        out[:-s] |= mask[s:]
    return out


def _finish(kin: Kinematics, ref: Reference, base, d: np.ndarray, solver: dict) -> Plan:
    dt = _uniform_grid(ref.t)
    K = ref.t.size
    model = _model(kin.platform)
    prob = _Problem(model, PlannerOptions(), dt, ref, _stack_base(base), d, np.zeros(K + 2, bool))
    Y = prob.states(d)
    legs = kin.inverse(Y[:, 0:6], base.pose, Y[:, 6:12], base.rate, Y[:, 12:18], base.acc)
    a = legs.acceleration
    jerk = np.vstack([np.diff(a, axis=0) / dt, np.zeros((1, 6))]) if K > 1 else np.zeros((K, 6))
    if K > 1:
        jerk[-1] = jerk[-2]
    return Plan(t=ref.t, upper=Y[:, 0:6], upper_rate=Y[:, 6:12], upper_acc=Y[:, 12:18],
                base=np.asarray(base.pose), base_rate=np.asarray(base.rate),
                base_acc=np.asarray(base.acc), reference=ref.pose, legs=legs, leg_jerk=jerk,
                residual=Y[:, 0:6] - ref.pose, solver=solver, control_points=d,
                platform=kin.platform)


def _check_start(kin: Kinematics, ref: Reference, base, y0: np.ndarray) -> None:
    """An initial state that breaks a limit cannot start a plan: say which and why."""
    model = _model(kin.platform)
    g, _ = model(y0[None, :], _stack_base(base)[:1])
    lo, hi = model.true_bounds()
    g = g[0]
    for c in range(model.ng):
        if g[c] < lo[c] - 1e-12 or g[c] > hi[c] + 1e-12:
            name = model.names[c // 6]
            raise input_error(
                f"the initial state is infeasible: leg {c % 6 + 1} {name} = {g[c]:.6g} outside "
                f"[{lo[c]:.6g}, {hi[c]:.6g}] (SI) at t = {ref.t[0]:g} s; the reference or the "
                f"base motion at the start is outside the workspace — start from a reachable "
                f"state ([planner] initial = \"home\") or a smaller disturbance",
                key="[planner] initial")


def _window_base(base, sl: slice):
    class _B:
        pass
    b = _B()
    b.pose, b.rate, b.acc = (np.asarray(base.pose)[sl], np.asarray(base.rate)[sl],
                             np.asarray(base.acc)[sl])
    return b


def _slice_ref(ref: Reference, sl: slice) -> Reference:
    return Reference(ref.t[sl], ref.pose[sl], ref.rate[sl], ref.acc[sl])


def plan_motion(kin: Kinematics, base, reference: Reference, options: PlannerOptions | None = None,
                initial: np.ndarray | None = None) -> Plan:
    """Plan the upper world trajectory over the horizon.

    ``base``: the lower platform on the knot grid, with ``pose``, ``rate``, ``acc``
    (K, 6) (e.g. ``motion.Trajectory``); ``reference``: :class:`Reference` on the
    same grid; ``initial``: (18,) upper state (pose, rate, acc) at the first knot,
    default the reference's own state.  Runs single-shot, or receding-horizon when
    ``options.horizon`` > 0 (see :func:`plan_receding`).

    Raises :class:`StewartInputError` for an infeasible start and
    :class:`SolverError` (with the IPOPT status) when the solver fails.
    """
    opts = options or PlannerOptions()
    K = reference.t.size
    dt = _uniform_grid(reference.t)
    for name, arr in (("base.pose", base.pose), ("base.rate", base.rate), ("base.acc", base.acc),
                      ("reference.pose", reference.pose)):
        a = np.asarray(arr)
        if a.shape != (K, 6):
            raise input_error(f"expected shape ({K}, 6), got {a.shape}", key=name)
        if not np.all(np.isfinite(a)):
            raise input_error("holds NaN or inf", key=name)
    y_ref0 = np.concatenate([reference.pose[0], reference.rate[0], reference.acc[0]])
    y0 = y_ref0 if initial is None else np.asarray(initial, float).reshape(18)
    _check_start(kin, reference, _window_base(base, slice(0, 1)), y0)
    dev0 = y0 - y_ref0
    d_init = _initial_control_points(dev0[0:6], dev0[6:12], dev0[12:18], dt)
    if opts.horizon and opts.horizon < (K - 1) * dt:
        d, stats = _receding(kin, base, reference, opts, d_init)
    else:
        d, stats = plan_window(kin, reference, base, opts, d_init)
    if not stats.get("success", True):
        raise SolverError(f"the planner did not converge: IPOPT returned {stats['status']} "
                          f"after {stats['iterations']} iterations", status=str(stats["status"]))
    return _finish(kin, reference, base, d, stats)


def _receding(kin, base, ref: Reference, opts: PlannerOptions, d_init: np.ndarray):
    """Overlapping windows of ``horizon`` s every ``step`` s, sharing control points."""
    dt = _uniform_grid(ref.t)
    K = ref.t.size
    H = max(4, int(round(opts.horizon / dt)))
    S = max(1, int(round((opts.step or opts.horizon / 2) / dt)))
    S = min(S, H - 3)
    d_all = np.zeros((K + 2, 6))
    d_all[:3] = d_init
    agg = {"status": "Solve_Succeeded", "success": True, "iterations": 0, "solve_time_s": 0.0,
           "setup_time_s": 0.0, "windows_solved": 0, "step_times_s": []}
    starts = list(range(0, max(K - H, 0) + 1, S))
    if starts[-1] + H < K:
        starts.append(K - H)
    bar = None
    if opts.progress:
        from tqdm import tqdm
        bar = tqdm(total=len(starts), desc="receding horizon", unit="window", leave=False)
    for i, k0 in enumerate(starts):
        k1 = min(k0 + H, K)
        sl = slice(k0, k1)
        d_w, st = plan_window(kin, _slice_ref(ref, sl), _window_base(base, sl), opts,
                              d_all[k0:k0 + 3])
        last = i == len(starts) - 1
        commit_end = (k1 + 2) if last else (starts[i + 1] + 3)
        d_all[k0 + 3:commit_end] = d_w[3:commit_end - k0]
        agg["iterations"] += st["iterations"]
        agg["solve_time_s"] += st["solve_time_s"]
        agg["setup_time_s"] += st["setup_time_s"]
        agg["step_times_s"].append(st["solve_time_s"] + st["setup_time_s"])
        agg["windows_solved"] += 1
        if not st.get("success", True):
            agg["success"] = False
            agg["status"] = st["status"]
            break
        if bar is not None:
            bar.update(1)
    if bar is not None:
        bar.close()
    return d_all, agg


plan_receding = plan_motion  # receding horizon is chosen by options.horizon


# --------------------------------------------------------------------------- baseline

def baseline(kin: Kinematics, base, reference: Reference) -> Baseline:
    """Exact inversion with the legs clipped to the stroke, then FK for the real pose."""
    p = kin.platform
    t = reference.t
    legs = kin.legs(reference.pose, base.pose)
    L = np.clip(legs.length, p.min_length, p.max_length)
    clipped = (legs.length < p.min_length) | (legs.length > p.max_length)
    upper = kin.forward(L, base.pose, guess=reference.pose)
    dt = _uniform_grid(t)
    rate = np.gradient(upper, dt, axis=0)
    acc = np.gradient(rate, dt, axis=0)
    real = kin.inverse(upper, base.pose, rate, base.rate, acc, base.acc)
    return Baseline(t=t, commanded_stroke=L - p.min_length, upper=upper, reference=reference.pose,
                    residual=upper - reference.pose, legs=real, clipped=clipped)

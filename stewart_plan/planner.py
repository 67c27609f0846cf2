"""Motion-compensation planning: an optimal, limit-respecting upper-platform trajectory.

The decision is the deviation ``delta(t) = q_U(t) - r(t)`` of the upper world pose
from its reference, a uniform cubic B-spline per DOF with one control point per
control interval (``control_interval``, default 30 ms = 3 knots at 100 Hz; the formulas
below are for one knot per interval, ``dt``).  A uniform cubic B-spline is exactly a
triple integrator with piecewise-constant jerk, so pose, rate and acceleration at the
knots are linear in the control points:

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
(so the smoother reaches every knot on time), and the singularity guard (in a smooth
form that never exceeds the inverse condition number, see
``_KnotModel.soft_conditioning``).

Solver (``PlannerOptions.solver``): ``"sqp"`` (default) is a Gauss-Newton SQP whose QP
steps are solved by a banded interior-point method written for this structure
(:mod:`stewart_plan.bandqp`: knot-local rows and a banded cost make every Newton system
banded, so one iteration is a banded Cholesky, O(n b^2)); ``"ipopt"`` (also the
fallback when the SQP fails) is IPOPT with MUMPS and the same Gauss-Newton Hessian.  Both
evaluate the constraint values and Jacobians with a compiled per-knot CasADi function over
all knots at once (C, OpenMP), keep only the rows that can become active (rows at or
beyond their bounds under exact inversion, then any row found using up more than half
of its margin, until none is), and optimise only the knots in windows where exact
inversion breaks a limit (with transition buffers); elsewhere the plan is the exact
inversion.
"""
from __future__ import annotations

import math
import time
from types import SimpleNamespace
from dataclasses import dataclass, field, replace
from typing import Iterable, Sequence

import casadi as ca
import numpy as np

from .errors import input_error
from .files import POSE_DOFS, knot_period
from .geometry import DEG, Platform
from .kinematics import Kinematics, LegStates, rate_expressions

__all__ = ["Reference", "PlannerOptions", "Plan", "Baseline", "plan_motion", "ride_states",
           "start_violation", "INITIAL_MODES",
           "baseline", "hold_reference", "path_reference", "apply_washout",
           "residual_stats"]

import os
_DEBUG = bool(os.environ.get("STEWART_PLAN_DEBUG"))
#: exact inversion breaking no row by more than this (normalised, 1 = at the bound)
#: starts the SQP from itself; beyond it the start is riding the base (see plan_window)
_MILD = 1.5
#: smallest l1 penalty of the elastic QP rows (per unit of normalised violation)
_ELASTIC_MIN = 1e5

# B-spline stencils (value, rate, acceleration) on control points k, k+1, k+2
_C0 = np.array([1.0, 4.0, 1.0]) / 6.0
_C1 = np.array([-1.0, 0.0, 1.0]) / 2.0      # / dt
_C2 = np.array([1.0, -2.0, 1.0])            # / dt^2
_C3 = np.array([-1.0, 3.0, -3.0, 1.0])      # / dt^3
_SI_TO_FILE = np.array([1e3, 1e3, 1e3, 1 / DEG, 1 / DEG, 1 / DEG])  # m->mm, rad->deg
# Leg jerk at the two ends of a knot interval [t_k, t_k + h], from the quintic Hermite
# through the knot states (l, v, a)_k and (l, v, a)_k+1: coefficients on
# (l_k, v_k, a_k, l_k+1, v_k+1, a_k+1) times (h^-3, h^-2, h^-1, h^-3, h^-2, h^-1).
# The mean jerk (a_k+1 - a_k)/h alone does not bound the jerk *inside* the interval,
# which the IK's nonlinearity tilts by several % of the limit when the plan rides it
# (so ruckig would reach the next knot late); the end values of the quintic do.
_JERK_ENDS = np.array([[-60.0, -36.0, -9.0, 60.0, -24.0, 3.0],
                       [-60.0, -24.0, -3.0, 60.0, -36.0, 9.0]])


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
    jerk_weight:   tau in s: a deviation jerk of J mm/s^3 costs like J*tau^3 mm
                   [``jerk_weight_s``]
    stroke_margin: m kept from both stroke ends [``stroke_margin_mm``]
    joint_margin:  rad kept from the joint limits [``joint_margin_deg``]
    speed_margin, accel_margin, jerk_margin: fractions of the actuator limits kept
                   free [``speed_margin``, ``accel_margin``, ``jerk_margin``]
    singularity_margin: fraction above ``min_conditioning`` kept by the smooth
                   singularity guard [``singularity_margin``]
    windows:       optimise only around the places where exact inversion breaks a
                   limit [``windows``]; ``buffer``: s of transition on each side
                   [``buffer_s``]
    horizon, step: receding-horizon window and step, s; 0 = single shot
                   [``horizon_s``, ``step_s``]
    control_interval: s over which the deviation's jerk is constant (the spline's
                   control interval), rounded to whole knots; 0 = one knot
                   [``control_interval_s``].  30 ms gives the benchmark's residual to 4
                   digits at 1.5x the speed of one per knot; where coarse intervals
                   react too late (a limit met a few knots into the horizon) the
                   planner plans again with one control point per knot
    control_every: knots per control interval; overrides ``control_interval`` when
                   > 0 (1 = the jerk constant between knots) [``control_every``]
    """

    dt: float = 0.01
    weights: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0, 1.0, 1.0)
    jerk_weight: float = 0.02
    stroke_margin: float = 0.5e-3
    joint_margin: float = 0.1 * DEG
    speed_margin: float = 0.01
    accel_margin: float = 0.01
    jerk_margin: float = 0.05
    singularity_margin: float = 0.01
    windows: bool = True
    buffer: float = 1.5
    horizon: float = 0.0
    step: float = 0.0
    control_interval: float = 0.03
    control_every: int = 0
    solver: str = "sqp"
    ipopt_fallback: bool = True
    max_iter: int = 200
    tol: float = 1e-8
    active_threshold: float = 1.0
    all_rows_below: int = 400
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
    return knot_period(t, what)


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
        # one spare row (zeros) for the singularity guard, which is filled in numpy, and
        # the Jacobian row-major per knot, so numpy gets (K, ng + 1, 18) without a copy
        g1 = ca.vertcat(g, 0)
        J1 = ca.vertcat(J, ca.DM.zeros(1, 18))
        self.f = ca.Function("sp_knot_g", [y, b],
                             [ca.densify(g1), ca.densify(ca.reshape(J1.T, (self.ng + 1) * 18, 1))])
        from ._cbuild import compile_kernels
        ker = compile_kernels([self.f], "sp_plan_" + platform.geometry_fingerprint()
                              + ("h" if platform.tilt_limit is not None else "p"))
        self._kernel = None if ker is None else ker["sp_knot_g"]
        self._maps: dict[int, ca.Function] = {}

    def __call__(self, Y: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """g (K, ng + 1) and dg/dy (K, ng + 1, 18) over all knots; the last row is zero
        (a slot for the singularity guard)."""
        n = Y.shape[0]
        if self._kernel is not None:
            g, J = self._kernel(Y, B)
        else:
            if n not in self._maps:
                self._maps[n] = self.f.map(n)
            g, J = self._maps[n](Y.T, B.T)
            g, J = np.asarray(g).T, np.asarray(J).T
        return g, J.reshape(n, self.ng + 1, 18)

    def soft_conditioning(self, JU: np.ndarray) -> np.ndarray:
        """A smooth lower bound (N,) of the inverse condition number of J_U (N, 6, 6).

        With M = J^T J (rotations scaled by r_U) and p = 4, ``(tr M^-p)^(-1/2p) / (tr M^p)^(1/2p)``
        is a soft min over soft max of the singular values: differentiable wherever
        J_U is invertible (sigma_min / sigma_max is not where singular values repeat,
        as they do on a symmetric hexapod) and never above it, so keeping it above the
        guard keeps the guard (conservative by at most 6^(1/p)).
        """
        p = 4
        J = JU.copy()
        J[..., 3:] /= self.platform.radius_upper
        M = np.swapaxes(J, -1, -2) @ J
        scale = np.trace(M, axis1=-2, axis2=-1)[..., None, None] / 6
        Mn = M / scale
        # tr(S^4) = |S^2|_F^2 for a symmetric S: two products instead of six
        M2 = Mn @ Mn
        Mi = np.linalg.inv(Mn)
        Mi2 = Mi @ Mi
        tp = np.einsum("...ij,...ij->...", M2, M2)
        ti = np.einsum("...ij,...ij->...", Mi2, Mi2)
        return ti ** (-1 / (2 * p)) / tp ** (1 / (2 * p))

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


def spline_weights(m: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Uniform cubic B-spline basis at the m knots inside one control interval.

    Returns (m, 4) weights of value, first and second derivative (per unit
    parameter: divide by h and h^2) on control points j .. j+3 at u = 0, 1/m, ...
    With m = 1 this is the stencil (1, 4, 1)/6 of the module docstring.
    """
    u = np.arange(m) / m
    w0 = np.stack([(1 - u) ** 3, 3 * u ** 3 - 6 * u ** 2 + 4,
                   -3 * u ** 3 + 3 * u ** 2 + 3 * u + 1, u ** 3], axis=1) / 6
    w1 = np.stack([-(1 - u) ** 2, 3 * u ** 2 - 4 * u, -3 * u ** 2 + 2 * u + 1, u ** 2],
                  axis=1) / 2
    w2 = np.stack([1 - u, 3 * u - 2, 1 - 3 * u, u], axis=1)
    return w0, w1, w2


class _Problem:
    """One transcription: knots [0, K), control points every ``m`` knots, some free.

    Knot k lies in control interval j = k // m and depends on control points
    j .. j+3; the deviation jerk is constant on each control interval.
    """

    def __init__(self, model: _KnotModel, opts: PlannerOptions, dt: float, ref: Reference,
                 base: np.ndarray, d_fixed: np.ndarray, free_cp: np.ndarray, m: int = 1):
        self.model, self.opts, self.dt, self.m = model, opts, dt, m
        self.h = m * dt
        self.ref = ref
        self.B = base                           # (K, 18)
        self.K = ref.t.size
        self.ncp = n_control_points(self.K, m)
        self.d_fixed = d_fixed                  # (ncp, 6): values of non-free control points
        self.free_cp = free_cp                  # (ncp,) bool
        self.cp_index = -np.ones(self.ncp, dtype=np.int64)
        self.cp_index[free_cp] = np.arange(int(free_cp.sum()))
        self.nx = int(free_cp.sum()) * 6
        lo, hi, sc = model.bounds(opts)
        self.cmin = model.platform.min_conditioning * (1 + opts.singularity_margin)
        self.ngx = model.ng + 1                  # + the singularity guard
        self.glo = np.append(lo, self.cmin)
        self.ghi = np.append(hi, 1e20)
        self.gsc = np.append(sc, max(self.cmin, 1e-3))
        self.jmax = model.platform.max_jerk * (1 - opts.jerk_margin)
        k = np.arange(self.K)
        self.j = k // m                          # first control point of each knot
        w0, w1, w2 = spline_weights(m)
        r = k % m
        self.w0, self.w1, self.w2 = w0[r], w1[r] / self.h, w2[r] / self.h ** 2   # (K, 4)
        self.cps = self.j[:, None] + np.arange(4)[None, :]                         # (K, 4)

    # -- spline algebra
    def control_points(self, x: np.ndarray) -> np.ndarray:
        d = self.d_fixed.copy()
        d[self.free_cp] = np.asarray(x, float).reshape(-1, 6)
        return d

    def states(self, d: np.ndarray) -> np.ndarray:
        """(K, 18) upper states (pose, rate, acc) = reference + spline deviation."""
        D = d[self.cps]                                                  # (K, 4, 6)
        dev = np.einsum("ki,kij->kj", self.w0, D)
        ddev = np.einsum("ki,kij->kj", self.w1, D)
        dddev = np.einsum("ki,kij->kj", self.w2, D)
        return np.hstack([self.ref.pose + dev, self.ref.rate + ddev, self.ref.acc + dddev])

    def evaluate(self, d: np.ndarray):
        """Upper states (K, 18), constraint values (K, ngx) and dg/dy (K, ngx, 18).

        The last column is the singularity guard in a smooth form,
        :meth:`_KnotModel.soft_conditioning` (a lower bound of the inverse condition
        number, so keeping it above the guard keeps the guard).  Its gradient is a
        central difference over the pose, computed only at knots where it comes near
        the guard (elsewhere its rows are never selected).
        """
        Y = self.states(d)
        g, J = self.model(Y, self.B)          # fresh arrays: filled in place below
        ng = self.model.ng
        c = self.model.soft_conditioning(J[:, 0:6, 0:6])
        g[:, ng] = c
        near = c < 3 * self.cmin
        if near.any():
            idx = np.flatnonzero(near)
            h = 1e-6
            for i in range(6):
                Yp, Ym = Y[idx].copy(), Y[idx].copy()
                Yp[:, i] += h
                Ym[:, i] -= h
                cp = self.model.soft_conditioning(self.model(Yp, self.B[idx])[1][:, 0:6, 0:6])
                cm = self.model.soft_conditioning(self.model(Ym, self.B[idx])[1][:, 0:6, 0:6])
                J[idx, ng, i] = (cp - cm) / (2 * h)
        return Y, g, J

    # -- rows
    def all_row_values(self, g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normalised violation of every row: (K, ng) knot rows and (K-1, 12) jerk rows
        (leg jerk at the start, columns 0-5, and at the end, 6-11, of each knot interval).

        Value 1 = at the (margin) bound, > 1 = beyond it.
        """
        ng = self.model.ng
        mid = 0.5 * (self.glo[:ng] + self.ghi[:ng])
        half = 0.5 * (self.ghi[:ng] - self.glo[:ng])
        knot = np.empty_like(g)
        knot[:, :ng] = np.abs(g[:, :ng] - mid) / half
        # one-sided: soft conditioning >= cmin (1 at the guard, 0 when isotropic)
        knot[:, ng] = (1 - g[:, ng]) / (1 - self.cmin) if self.cmin > 0 else 0.0
        if "cos_tilt" in self.model.names:  # one-sided: cos(tilt) >= lo
            j = self.model.names.index("cos_tilt") * 6
            lo = self.glo[j:j + 6]
            knot[:, j:j + 6] = (1 - g[:, j:j + 6]) / (1 - lo)
        jerk = np.abs(self.interval_jerk(g)) / self.jmax
        return knot, jerk

    def interval_jerk(self, g: np.ndarray) -> np.ndarray:
        """(K-1, 12) leg jerk (m/s^3) at the start (0-5) and end (6-11) of each knot
        interval, from the knot rows of ``g`` (see ``_JERK_ENDS``)."""
        L, V, A = g[:, 0:6], g[:, 18:24], g[:, 24:30]
        h = self.dt
        out = np.empty((max(self.K - 1, 0), 12))
        for side in (0, 1):
            c = _JERK_ENDS[side] / np.array([h ** 3, h ** 2, h, h ** 3, h ** 2, h])
            out[:, 6 * side:6 * side + 6] = (c[0] * L[:-1] + c[1] * V[:-1] + c[2] * A[:-1]
                                             + c[3] * L[1:] + c[4] * V[1:] + c[5] * A[1:])
        return out

    def select(self, knot_rows: np.ndarray, jerk_rows: np.ndarray):
        """Fix the selected rows (boolean masks (K, ng + 1), (K-1, 12)) and build sparsity."""
        free = self.free_cp
        # rows that no free control point can move are dropped (a point with zero
        # basis weight at a knot does not move it)
        moves = free[self.cps] & ((self.w0 != 0) | (self.w1 != 0) | (self.w2 != 0))
        kk, cc = np.nonzero(knot_rows)
        infl = moves[kk].any(axis=1)
        kk, cc = kk[infl], cc[infl]
        jk, ji = np.nonzero(jerk_rows)
        infl = moves[jk].any(axis=1) | moves[jk + 1].any(axis=1)
        jk, ji = jk[infl], ji[infl]
        self.kk, self.cc, self.jk, self.ji = kk, cc, jk, ji
        self.ng_sel = kk.size + jk.size
        # knot rows touch 4 control points, jerk rows (knots k, k+1) at most 5; 6 DOFs each
        r1 = np.repeat(np.arange(kk.size), 24)
        cp1 = np.repeat(self.cps[kk], 6, axis=1).reshape(-1)
        dof1 = np.tile(np.arange(6), kk.size * 4)
        r2 = kk.size + np.repeat(np.arange(jk.size), 30)   # jerk rows: knots k and k+1
        cp2 = np.repeat(self.j[jk][:, None] + np.arange(5)[None, :], 6, axis=1).reshape(-1)
        dof2 = np.tile(np.arange(6), jk.size * 5)
        rows = np.concatenate([r1, r2])
        cps = np.concatenate([cp1, cp2])
        dofs = np.concatenate([dof1, dof2])
        keep = (cps < self.ncp)
        keep[keep] &= free[cps[keep]]
        self._keep = keep
        cols = self.cp_index[cps[keep]] * 6 + dofs[keep]
        self.jac_rows, self.jac_cols = rows[keep], cols     # triplet order
        self._jac_sp = None
        sc = self.gsc[cc]
        lo = self.glo[cc] / sc
        hi = self.ghi[cc] / sc
        jl = np.full(jk.size, -self.jmax / self.model.platform.max_jerk)
        self.lbg = np.concatenate([lo, jl])
        self.ubg = np.concatenate([hi, -jl])
        self._cache_x = None

    @property
    def jac_sp(self) -> ca.Sparsity:
        """CCS sparsity of the selected rows' Jacobian (built when IPOPT needs it)."""
        if self._jac_sp is None:
            self._jac_sp, self._perm = _ccs(self.ng_sel, self.nx, self.jac_rows, self.jac_cols)
        return self._jac_sp

    def row_ids(self) -> np.ndarray:
        """A unique integer per selected row (to carry multipliers between rounds)."""
        return np.concatenate([self.kk * self.ngx + self.cc,
                               self.K * self.ngx + self.jk * 12 + self.ji])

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
        jv = self._jerk_rows_values(g)
        return np.concatenate([vals, jv])

    def _jerk_coefficients(self) -> np.ndarray:
        """(n_sel_jerk, 6) coefficients of the selected jerk rows on (l, v, a)_k, (l, v, a)_k+1,
        divided by max_jerk (rows are jerk / max_jerk)."""
        h = self.dt
        c = _JERK_ENDS[self.ji // 6] / np.array([h ** 3, h ** 2, h, h ** 3, h ** 2, h])
        return c / self.model.platform.max_jerk

    def _jerk_rows_values(self, g: np.ndarray) -> np.ndarray:
        leg = self.ji % 6
        c = self._jerk_coefficients()
        k0, k1 = self.jk, self.jk + 1
        return (c[:, 0] * g[k0, leg] + c[:, 1] * g[k0, 18 + leg] + c[:, 2] * g[k0, 24 + leg]
                + c[:, 3] * g[k1, leg] + c[:, 4] * g[k1, 18 + leg] + c[:, 5] * g[k1, 24 + leg])

    def _blocks(self, k: np.ndarray, Jr: np.ndarray) -> np.ndarray:
        """d(row)/d(control points j_k .. j_k+3) (n, 4, 6) from d(row)/dy (n, 18)."""
        return (self.w0[k][:, :, None] * Jr[:, None, 0:6]
                + self.w1[k][:, :, None] * Jr[:, None, 6:12]
                + self.w2[k][:, :, None] * Jr[:, None, 12:18])

    def g_jacobian(self, x) -> np.ndarray:
        """Nonzeros of dg_sel/dx in CCS order."""
        self.jac_sp  # noqa: B018 - builds the permutation
        return self.jacobian_triplets(x)[self._perm]

    def jacobian_triplets(self, x) -> np.ndarray:
        """Nonzeros of dg_sel/dx in the order of (jac_rows, jac_cols)."""
        _, g, J = self._eval_cached(x)
        Jr = J[self.kk, self.cc, :] / self.gsc[self.cc][:, None]
        blk = self._blocks(self.kk, Jr)                                    # (n, 4, 6)
        jb = np.zeros((self.jk.size, 5, 6))
        if self.jk.size:
            leg = self.ji % 6
            c = self._jerk_coefficients()
            k0, k1 = self.jk, self.jk + 1
            d0 = (c[:, 0:1] * J[k0, leg, :] + c[:, 1:2] * J[k0, 18 + leg, :]
                  + c[:, 2:3] * J[k0, 24 + leg, :])
            d1 = (c[:, 3:4] * J[k1, leg, :] + c[:, 4:5] * J[k1, 18 + leg, :]
                  + c[:, 5:6] * J[k1, 24 + leg, :])
            a0 = -self._blocks(k0, d0)     # jb = a1 - a0 below
            a1 = self._blocks(k1, d1)
            off = (self.j[self.jk + 1] - self.j[self.jk])                  # 0 or 1
            jb[:, 0:4] -= a0
            jb[off == 0, 0:4] += a1[off == 0]
            jb[off == 1, 1:5] += a1[off == 1]
        return np.concatenate([blk.reshape(-1), jb.reshape(-1)])[self._keep]

    # -- cost: sum |A x + b|^2, a sparse least-squares term
    def cost_terms(self):
        """Sparse A (as triplets) and b for the weighted deviation and jerk residuals."""
        W = np.asarray(self.opts.weights, float) * _SI_TO_FILE   # per SI unit
        tau3 = self.opts.jerk_weight ** 3
        rows, cols, vals, b = [], [], [], []
        nres = 0
        nint = self.ncp - 3
        jerk_cps = np.arange(nint)[:, None] + np.arange(4)[None, :]
        # the jerk of one control interval stands for its m knots
        jerk_coef = np.broadcast_to(_C3 * tau3 / self.h ** 3 * math.sqrt(self.m), (nint, 4))
        for cp, coef0 in ((self.cps, self.w0), (jerk_cps, jerk_coef)):
            for j in range(6):
                coef = coef0 * W[j]
                free = self.free_cp[cp]
                rr = nres + np.broadcast_to(np.arange(cp.shape[0])[:, None], cp.shape)
                rows.append(rr[free]); cols.append(self.cp_index[cp[free]] * 6 + j)
                vals.append(coef[free])
                b.append((coef * np.where(free, 0.0, self.d_fixed[cp, j])).sum(axis=1))
                nres += cp.shape[0]
        return (nres, np.concatenate(rows), np.concatenate(cols), np.concatenate(vals),
                np.concatenate(b))


def _spacing(opts: PlannerOptions, dt: float) -> int:
    """Knots per control interval: ``control_every``, else ``control_interval`` / dt."""
    if opts.control_every:
        return opts.control_every
    return max(1, int(round(opts.control_interval / dt))) if opts.control_interval > 0 else 1


def n_control_points(K: int, m: int) -> int:
    """Control points of a spline over K knots with one control interval per m knots."""
    return (K - 1) // m + 4


def _solve_nlp(prob: _Problem, x0: np.ndarray, lam0: np.ndarray | None = None
               ) -> tuple[np.ndarray, dict]:
    """IPOPT on the selected rows, Gauss-Newton Hessian, callbacks into compiled kernels.

    With ``lam0`` (multipliers of the selected rows from an earlier round) IPOPT is
    warm-started: the earlier solution is nearly optimal, so a small barrier
    parameter saves most of the iterations.
    """
    nres, rows, cols, vals, bvec = prob.cost_terms()
    nx = prob.nx
    A_sp, perm = _ccs(nres, nx, rows, cols)
    A = ca.DM(A_sp, vals[perm])
    H = 2 * ca.mtimes(A.T, A)
    Hu = ca.triu(H)
    hsp = Hu.sparsity()
    hnz = np.asarray(Hu.nonzeros())
    x = ca.MX.sym("x", nx)
    f = ca.sumsqr(ca.mtimes(A, x) + ca.DM(bvec))
    D = ca.Sparsity.dense
    ng = prob.ng_sel
    sp_x, sp_p, sp_g = D(nx, 1), D(0, 1), D(ng, 1)

    def jac_of_g(name):
        return _Callback(name, lambda xv, p, gout: [prob.g_jacobian(xv), np.zeros(0)],
                         [sp_x, sp_p, sp_g], [prob.jac_sp, D(ng, 0)])

    g_cb = _Callback("sp_g", lambda xv, p: [prob.g_values(xv)], [sp_x, sp_p], [sp_g],
                     jac=jac_of_g)
    jac_cb = _Callback("sp_jac_g", lambda xv, p: [prob.g_values(xv), prob.g_jacobian(xv)],
                       [sp_x, sp_p], [sp_g, prob.jac_sp])
    hess_cb = _Callback("sp_hess_l", lambda xv, p, lf, lg: [lf[0] * hnz],
                        [sp_x, sp_p, D(1, 1), sp_g], [hsp])
    opts = {
        "jac_g": jac_cb, "hess_lag": hess_cb,
        "print_time": False, "calc_lam_p": False,
        "ipopt.print_level": 0, "ipopt.sb": "yes",
        "ipopt.hessian_constant": "yes",
        "ipopt.tol": prob.opts.tol, "ipopt.max_iter": prob.opts.max_iter,
        "ipopt.acceptable_tol": 1e-6, "ipopt.acceptable_iter": 3,
        "ipopt.linear_solver": "mumps", "ipopt.mumps_pivot_order": 0,
    }
    if lam0 is not None:
        # a warm start that has not converged quickly will not: the caller restarts cold
        opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-5,
                     "ipopt.max_iter": min(prob.opts.max_iter, 30),
                     "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6,
                     "ipopt.warm_start_slack_bound_push": 1e-6})
    t0 = time.perf_counter()
    g = g_cb(x, ca.MX(0, 1))
    solver = ca.nlpsol("sp_plan", "ipopt", {"x": x, "f": f, "g": g}, opts)
    setup = time.perf_counter() - t0
    t1 = time.perf_counter()
    args = {"x0": x0, "lbg": prob.lbg, "ubg": prob.ubg}
    if lam0 is not None:
        args["lam_g0"] = lam0
    sol = solver(**args)
    solve = time.perf_counter() - t1
    st = solver.stats()
    info = {"status": st.get("return_status", "unknown"), "success": bool(st.get("success", False)),
            "iterations": int(st.get("iter_count", 0)), "solve_time_s": solve,
            "setup_time_s": setup, "rows": int(ng), "variables": int(nx),
            "lam_g": np.asarray(sol["lam_g"]).ravel()}
    return np.asarray(sol["x"]).ravel(), info


# --------------------------------------------------------------------------- drivers

def _stack_base(base) -> np.ndarray:
    return np.hstack([np.asarray(base.pose, float), np.asarray(base.rate, float),
                      np.asarray(base.acc, float)])


def _initial_control_points(delta0: np.ndarray, ddelta0: np.ndarray, dddelta0: np.ndarray,
                            h: float) -> np.ndarray:
    """The three control points (3, 6) that give a deviation state at the first knot.

    ``h`` is the control-point spacing, s (the basis at u = 0 has no fourth point).
    """
    M = np.array([_C0, _C1 / h, _C2 / h ** 2])
    return np.linalg.solve(M, np.vstack([delta0, ddelta0, dddelta0]))


_model_cache: dict[str, _KnotModel] = {}


def _model(platform: Platform) -> _KnotModel:
    key = platform.fingerprint() + platform.joint_model
    if key not in _model_cache:
        _model_cache[key] = _KnotModel(platform)
    return _model_cache[key]


def _dilate(mask: np.ndarray, n: int) -> np.ndarray:
    """Grow a 1-D boolean mask by ``n`` samples on both sides."""
    if n <= 0 or not mask.any():
        return mask.copy()
    c = np.convolve(mask.astype(float), np.ones(2 * n + 1), mode="full")[n:n + mask.size]
    return c > 0.5


def _violation_mask(prob: _Problem, g: np.ndarray, level: float) -> tuple[np.ndarray, np.ndarray]:
    knot, jerk = prob.all_row_values(g)
    return knot > level, jerk > level


def ride_states(kin: Kinematics, base) -> np.ndarray:
    """(K, 18) upper states (pose, rate, acc, SI) with every leg at mid-stroke and at rest:
    the platform riding the base at its home pose.

    Always within every limit (legs still at mid-stroke), so it is the plan of last
    resort, the ``"home"`` initial state and the seed of the planner's initial guess.
    Rates and accelerations follow from the exact Jacobians: l' = J_U q_U' + J_B q_B' = 0
    and l'' = J_U q_U'' + (terms in the rates) + J_B q_B'' = 0.
    """
    from .kinematics import home_on_base
    qB = np.asarray(base.pose, float)
    rB, aB = np.asarray(base.rate, float), np.asarray(base.acc, float)
    qU = home_on_base(kin.platform.home_pose(), qB)
    st = kin.inverse(qU, qB)
    JU, JB = st.jacobian_upper, st.jacobian_lower
    rU = -np.linalg.solve(JU, np.einsum("kij,kj->ki", JB, rB)[..., None])[..., 0]
    z = np.zeros_like(qU)
    st2 = kin.inverse(qU, qB, rU, rB, z, z)     # acceleration = the rate terms only
    aU = -np.linalg.solve(JU, (st2.acceleration + np.einsum("kij,kj->ki", JB, aB))[..., None])[..., 0]
    return np.hstack([qU, rU, aU])


def _quasi_interpolant(f: np.ndarray, m: int, ncp: int) -> np.ndarray:
    """Control points (ncp, 6) of a cubic B-spline (one interval per m knots) close to the
    knot values f (K, 6): c_i = (8 f(s_i) - f(s_i - h) - f(s_i + h)) / 6 at the interval
    starts s_i = (i - 1) m (the standard quasi-interpolant, exact for cubics); beyond the
    ends f is continued by point reflection (keeps its value and slope there)."""
    K = f.shape[0]

    def at(j):
        lo, hi = j < 0, j > K - 1
        jj = np.clip(j, 0, K - 1)
        out = f[jj].copy()
        out[lo] = 2 * f[0] - f[np.clip(-j[lo], 0, K - 1)]
        out[hi] = 2 * f[K - 1] - f[np.clip(2 * (K - 1) - j[hi], 0, K - 1)]
        return out

    s = (np.arange(ncp) - 1) * m
    return (8 * at(s) - at(s - m) - at(s + m)) / 6


def _guess(kin, ref: Reference, base, core: np.ndarray, free_cp: np.ndarray, d_fixed,
           m: int, ramp_s: float) -> np.ndarray:
    """Initial control points (ncp, 6): ride the base at home where exact inversion
    breaks a limit (``core`` knots), blended smoothly into exact inversion over
    ``ramp_s`` s around it.  Riding keeps every limit, so the SQP starts near a
    limit-keeping point and its first QPs are feasible; zero deviation (exact inversion)
    would start it where the limits are broken by far, and from a fixed start that is
    off the reference it would jump."""
    t = ref.t
    dt = float(t[1] - t[0])
    n = max(int(round(ramp_s / dt)), 1)
    # distance (in knots) of every knot to the nearest core knot
    k = np.arange(t.size)
    idx = np.flatnonzero(core)
    pos = np.searchsorted(idx, k)
    left = idx[np.clip(pos - 1, 0, idx.size - 1)]
    right = idx[np.clip(pos, 0, idx.size - 1)]
    dist = np.minimum(np.abs(k - left), np.abs(right - k))
    s = np.clip(1.0 - dist / n, 0.0, 1.0)
    lam = s * s * (3 - 2 * s)                                  # smoothstep
    ride = ride_states(kin, base)
    dev = (ride[:, :6] - ref.pose) * lam[:, None]
    d = _quasi_interpolant(dev, m, d_fixed.shape[0])
    # the start exactly: the blended deviation's state at the first knot
    d0 = lam[0] * (ride[0] - np.concatenate([ref.pose[0], ref.rate[0], ref.acc[0]]))
    d[:3] = _initial_control_points(d0[0:6], d0[6:12], d0[12:18], m * dt)
    return np.where(free_cp[:, None], d, d_fixed)


def _exact_problem(prob: _Problem) -> _Problem:
    """The same transcription with every margin zero: what 'keeps every limit' means."""
    o = replace(prob.opts, stroke_margin=0.0, joint_margin=0.0, speed_margin=0.0,
                accel_margin=0.0, jerk_margin=0.0, singularity_margin=0.0)
    return _Problem(prob.model, o, prob.dt, prob.ref, prob.B, prob.d_fixed, prob.free_cp,
                    prob.m)


def _keeps_limits(exact: _Problem, g: np.ndarray) -> bool:
    return _worst_violation(exact, g) <= 1e-9


def _worst_violation(exact: _Problem, g: np.ndarray) -> float:
    """Largest excess over a limit, as a fraction of the row's half range (0: every
    limit kept; inf for NaN)."""
    if not np.all(np.isfinite(g)):
        return math.inf
    kv, jv = exact.all_row_values(g)
    return max(float(kv.max(initial=0.0)), float(jv.max(initial=0.0))) - 1.0


def _margin_problem(model, opts, dt, ref, B, d_fixed, free_cp, m, scale: float) -> _Problem:
    o = replace(opts, stroke_margin=opts.stroke_margin * scale,
                joint_margin=opts.joint_margin * scale, speed_margin=opts.speed_margin * scale,
                accel_margin=opts.accel_margin * scale, jerk_margin=opts.jerk_margin * scale,
                singularity_margin=opts.singularity_margin * scale)
    return _Problem(model, o, dt, ref, B, d_fixed, free_cp, m)


def plan_window(kin: Kinematics, ref: Reference, base, opts: PlannerOptions,
                d_init: np.ndarray, guess: np.ndarray | None = None,
                free_start: bool = False) -> tuple[np.ndarray, dict]:
    """Solve one window; ``d_init`` (3, 6) fixes its first three control points, or,
    with ``free_start``, is only their initial guess and the optimizer chooses the
    initial state (the start of the reference is out of reach).

    ``guess`` (ncp, 6): a start for the free control points (e.g. the overlap of the
    previous receding-horizon window), default :func:`_guess`.

    Returns the control points (ncp, 6) and solver statistics: ``success`` (converged),
    ``feasible`` (the returned points keep every limit, also when not converged).
    """
    model = _model(kin.platform)
    K = ref.t.size
    dt = _uniform_grid(ref.t)
    m = _spacing(opts, dt)
    ncp = n_control_points(K, m)
    B = _stack_base(base)
    d_fixed = np.zeros((ncp, 6))
    d_fixed[:3] = d_init
    # exact inversion after the initial transient: which rows break a limit?
    probe = _Problem(model, opts, dt, ref, B, d_fixed, np.zeros(ncp, bool), m)
    _, g0, _ = probe.evaluate(d_fixed)
    knot_v, jerk_v = _violation_mask(probe, g0, 1.0)
    bad_knots = knot_v.any(axis=1)
    bad_knots[:-1] |= jerk_v.any(axis=1)
    stats = {"status": "reference_feasible", "success": True, "feasible": True,
             "iterations": 0, "solve_time_s": 0.0, "setup_time_s": 0.0, "rows": 0,
             "variables": 0, "rounds": 0, "windows": []}
    if not bad_knots.any() and not free_start:
        return d_fixed, stats
    if free_start:
        bad_knots[0] = True
    # free control points: windows around the bad knots, plus buffers
    if opts.windows:
        free_knots = _dilate(bad_knots, int(round(opts.buffer / dt)))
    else:
        free_knots = np.ones(K, bool)
    free_cp = np.zeros(ncp, bool)
    for i in range(4):
        free_cp[probe.cps[free_knots, i]] = True
    free_cp[:3] = free_start
    edges = np.flatnonzero(np.diff(np.concatenate([[0], free_knots.astype(int), [0]])))
    stats["windows"] = [[float(ref.t[s_]), float(ref.t[min(e, K) - 1])] for s_, e in
                        zip(edges[::2], edges[1::2])]
    prob = _Problem(model, opts, dt, ref, B, d_fixed, free_cp, m)
    half = _margin_problem(model, opts, dt, ref, B, d_fixed, free_cp, m, 0.5)
    exact = _exact_problem(prob)
    off_start = bool(np.any(d_init != 0) or free_start)
    kv0, jv0 = probe.all_row_values(g0)
    mild = max(kv0.max(initial=0.0), jv0.max(initial=0.0)) < _MILD
    given = np.zeros(ncp, bool) if guess is None else np.all(np.isfinite(guess), axis=1)
    if not given.all():
        # Exact inversion (zero deviation) is the better start where it breaks the
        # limits only mildly; far beyond them, or from a start off the reference, ride
        # the base at home there instead (see _guess).
        if mild and not off_start:
            fill = d_fixed
        else:
            core = bad_knots.copy()
            core[0] |= off_start            # a start off the reference rides out of it
            fill = _guess(kin, ref, base, core, free_cp, d_fixed, m, opts.buffer)
        if guess is not None and given.any():
            # continue from the given points (the previous window's overlap): shift the
            # fill to meet the last of them and let the shift fade out over 0.5 s
            n = int(np.flatnonzero(given)[-1]) + 1
            fade = max(int(round(0.5 / (m * dt))), 1)
            s_ = np.clip(1.0 - np.arange(ncp - n) / fade, 0.0, 1.0)
            fill = fill.copy()
            fill[n:] += (guess[n - 1] - fill[n - 1]) * (s_ * s_ * (3 - 2 * s_))[:, None]
        guess = fill if guess is None else np.where(given[:, None], guess, fill)
    x = np.asarray(guess, float)[free_cp].ravel()
    # short windows under IPOPT: every row at once is cheaper than rounds of row generation
    level = opts.active_threshold if (K > opts.all_rows_below or opts.solver == "sqp") \
        else -1.0
    _, g_guess, _ = prob.evaluate(prob.control_points(x))
    sel_k, sel_j = _violation_mask(prob, np.where(np.isfinite(g_guess), g_guess, 1e9), level)
    s0k, s0j = _violation_mask(prob, g0, level)      # and those exact inversion breaks
    sel_k |= s0k
    sel_j |= s0j
    best = _Best(prob, exact)
    best.offer(x, "initial guess")
    failures = []
    if opts.solver == "sqp":
        from . import bandqp
        if bandqp.available():
            x_sqp, info = _solve_sqp(prob, half, x, sel_k, sel_j, level, max_sqp=opts.max_iter,
                                     best=best)
            if info["success"]:
                stats.update(info)
                return prob.control_points(x_sqp), stats
            failures.append(f"sqp: {info['status']}")
            stats["sqp_fallback"] = info["status"]
            stats.update(iterations=info["iterations"], solve_time_s=info["solve_time_s"],
                         qp_iterations=info["qp_iterations"])
            if not opts.ipopt_fallback:
                return best.answer(stats, failures)
            if K <= opts.all_rows_below:
                level = -1.0
                sel_k, sel_j = _violation_mask(prob, g0, level)
    x_ip, info = _ipopt_rounds(prob, half, x, sel_k, sel_j, level, best)
    for key in ("iterations", "solve_time_s", "setup_time_s"):
        stats[key] = stats.get(key, 0) + info[key] if key in stats and "sqp_fallback" in stats \
            else info[key]
    stats.update(rows=info["rows"], variables=info["variables"], rounds=info["rounds"])
    if info["success"]:
        stats.update(status=info["status"], success=True, feasible=True)
        return prob.control_points(x_ip), stats
    failures.append(f"ipopt: {info['status']}")
    return best.answer(stats, failures)


class _Best:
    """The lowest-cost limit-keeping iterate seen so far (the answer when no solver
    converges: iterations running out must not lose a plan that keeps every limit)."""

    def __init__(self, prob: _Problem, exact: _Problem):
        self.prob, self.exact = prob, exact
        self.x, self.cost, self.source = None, math.inf, None
        self._A = prob.cost_terms()

    def cost_of(self, x: np.ndarray) -> float:
        nres, rows, cols, vals, b = self._A
        r = b + np.bincount(rows, vals * x[cols], minlength=nres)
        return float(r @ r)

    def offer(self, x: np.ndarray, source: str, g: np.ndarray | None = None) -> None:
        """Keep ``x`` if it keeps every limit and costs less; ``g`` its constraint values
        (K, ngx) when the caller has them."""
        if not np.all(np.isfinite(x)):
            return
        if g is None:
            _, g, _ = self.exact.evaluate(self.prob.control_points(x))
        if not _keeps_limits(self.exact, g):
            return
        c = self.cost_of(x)
        if c < self.cost:
            self.x, self.cost, self.source = np.array(x, float), c, source

    def answer(self, stats: dict, failures: list[str]) -> tuple[np.ndarray, dict]:
        """The best iterate (not converged, every limit kept), or no answer (``x`` None)."""
        stats["success"] = False
        if self.x is None:
            stats.update(status="; ".join(failures) + "; no limit-keeping iterate",
                         feasible=False)
            return None, stats
        stats.update(status="; ".join(failures) + f"; best limit-keeping iterate ({self.source})",
                     feasible=True)
        return self.prob.control_points(self.x), stats


def _ipopt_rounds(prob: _Problem, half: _Problem, x: np.ndarray, sel_k, sel_j, level: float,
                  best: _Best) -> tuple[np.ndarray, dict]:
    """IPOPT with row generation: solve on the selected rows, add the rows the solution
    uses up more than half the margin of, again (at most ``max_rounds``)."""
    opts = prob.opts
    dt = prob.dt
    total_solve = total_setup = 0.0
    iters = 0
    info = {}
    lam, ids = None, None
    rnd = 0
    for rnd in range(opts.max_rounds):
        prob.select(sel_k, sel_j)
        new_ids = prob.row_ids()
        lam0 = None
        if lam is not None:  # carry the multipliers of rows kept from the last round
            lam0 = np.zeros(new_ids.size)
            pos = np.searchsorted(ids, new_ids)
            pos = np.clip(pos, 0, ids.size - 1)
            hit = ids[pos] == new_ids
            lam0[hit] = lam[pos[hit]]
        x_prev = x
        x, info = _solve_nlp(prob, x, lam0)
        if not info["success"] and lam0 is not None:
            # a warm start can stall (the new rows pull far from the old optimum):
            # start the round again cold from the same point
            total_solve += info["solve_time_s"]
            total_setup += info["setup_time_s"]
            iters += info["iterations"]
            x, info = _solve_nlp(prob, x_prev, None)
        order = np.argsort(new_ids)
        ids, lam = new_ids[order], info.pop("lam_g")[order]
        total_solve += info["solve_time_s"]
        total_setup += info["setup_time_s"]
        iters += info["iterations"]
        best.offer(x, f"ipopt round {rnd + 1}")
        if not info["success"] or not np.all(np.isfinite(x)):
            info["success"] = False
            break
        _, g, _ = prob.evaluate(prob.control_points(x))
        # Another round only for rows that use up more than half of their margin: the
        # margins are there to absorb exactly this, so a row just past its margin
        # bound still keeps the limit by a clear distance.
        kv, jv = _violation_mask(half, g, 1.0 + 1e-9)
        new_k = kv & ~sel_k
        new_j = jv & ~sel_j
        if not new_k.any() and not new_j.any():
            break
        sel_k, sel_j = _grow_selection(prob, g, sel_k, sel_j, new_k, new_j, level)
    info.update(solve_time_s=total_solve, setup_time_s=total_setup, iterations=iters,
                rounds=rnd + 1)
    return x, info


def _grow_selection(prob: _Problem, g: np.ndarray, sel_k, sel_j, new_k, new_j, level: float):
    """Add the rows found beyond half their margin and, within 0.1 s of them, the rows
    that come close to a bound (the row-generation step of both solvers)."""
    grow = int(round(0.1 / prob.dt))
    kvals, jvals = prob.all_row_values(g)
    sel_k = sel_k | new_k | (_dilate_rows(new_k, grow) & (kvals > level * 0.5))
    sel_j = sel_j | new_j | (_dilate_rows(new_j, grow) & (jvals > level * 0.5))
    return sel_k, sel_j


def _banded_cost(prob: _Problem):
    """Cost |A x + b|^2 as the lower band (b+1, n) of its Hessian 2 A'A, and 2 A'b."""
    nres, rows, cols, vals, bvec = prob.cost_terms()
    A_sp, perm = _ccs(nres, prob.nx, rows, cols)
    A = ca.DM(A_sp, vals[perm])
    H = ca.tril(2 * ca.mtimes(A.T, A))
    hr, hc = (np.asarray(v) for v in H.sparsity().get_triplet())
    hv = np.asarray(H.nonzeros())
    return hr, hc, hv, 2 * np.asarray(ca.mtimes(A.T, ca.DM(bvec))).ravel()


def _solve_sqp(prob: _Problem, half: _Problem, x: np.ndarray, sel_k: np.ndarray,
               sel_j: np.ndarray, level: float, max_sqp: int = 30,
               step_tol: float = 1e-8, best: "_Best | None" = None) -> tuple[np.ndarray, dict]:
    """Gauss-Newton SQP with the banded interior-point QP solver (:mod:`bandqp`).

    Each iteration linearises the selected rows, solves the QP for the step, takes it
    with a backtracking line search on an l1 merit function, and adds the rows that
    use up more than half their margin; it ends when the step is negligible and no row
    is missing.  Every accepted iterate is offered to ``best`` (the limit-keeping
    answer should the iterations run out).
    """
    from . import bandqp
    t0 = time.perf_counter()
    exact = best.exact if best is not None else _exact_problem(prob)
    hr, hc, hv, cgrad = _banded_cost(prob)
    W = 30
    b = max(W - 1, int(np.max(hr - hc)) if hr.size else 0)
    Hb = np.zeros((b + 1, prob.nx))
    Hb[hr - hc, hc] = hv

    def cost(xv):
        # f = 1/2 x'Hx + cgrad'x + const (constant dropped)
        Hx = _band_mult(Hb, xv)
        return 0.5 * xv @ Hx + cgrad @ xv, Hx

    qp_iters = 0
    status = "Maximum_Iterations_Exceeded"
    rho = 10.0
    # Elastic QP rows (an l1 penalty per unit of normalised violation, far above the
    # multipliers): a linearisation with no feasible point still gives a step that
    # reduces the violation, instead of an interior point diverging for 200 iterations.
    # The penalty follows the multipliers (10x the largest seen); a much larger one makes
    # the interior point's Newton systems lose their digits.
    elastic = _ELASTIC_MIN
    # inexact SQP: QPs to 1e-6 while the steps are large, 1e-8 near the end
    qp_tol = 1e-6
    z_prev = None
    warm_ok = False   # a warm start pays only once the steps are small and the rows settled
    it = 0
    screens = 0
    for it in range(max_sqp):
        prob.select(sel_k, sel_j)
        g = prob.g_values(x)
        vals = prob.jacobian_triplets(x)
        if not (np.all(np.isfinite(g)) and np.all(np.isfinite(vals))):
            status = "Non_Finite_Constraints"
            break
        rows, cols = prob.jac_rows, prob.jac_cols
        m = prob.ng_sel
        c0 = np.full(m, prob.nx, dtype=np.int64)
        np.minimum.at(c0, rows, cols)
        c0 = np.minimum(c0, max(prob.nx - W, 0))
        Ar = np.zeros((m, W))
        Ar[rows, cols - c0[rows]] = vals
        f0, Hx = cost(x)
        ids = prob.row_ids()
        z0 = None
        if z_prev is not None and warm_ok:  # nearly the last QP: reuse its multipliers
            pos = np.clip(np.searchsorted(z_prev[0], ids), 0, z_prev[0].size - 1)
            hit = z_prev[0][pos] == ids
            z0 = (np.where(hit, z_prev[1][pos], 0.0), np.where(hit, z_prev[2][pos], 0.0))
        qinfo = {}
        dx, zl, zu, qst, qit = bandqp.solve(Hb, Hx + cgrad, c0, Ar, prob.lbg - g, prob.ubg - g,
                                            np.zeros(prob.nx), tol=qp_tol, max_iter=200, z0=z0,
                                            elastic=elastic, info=qinfo)
        if qst != "Solve_Succeeded" and z0 is not None:   # a warm start can stall
            dx, zl, zu, qst, qit2 = bandqp.solve(Hb, Hx + cgrad, c0, Ar, prob.lbg - g,
                                                 prob.ubg - g, np.zeros(prob.nx), tol=qp_tol,
                                                 max_iter=200, elastic=elastic, info=qinfo)
            qit += qit2
        order = np.argsort(ids)
        z_prev = (ids[order], zl[order], zu[order])
        qp_iters += qit
        if qst != "Solve_Succeeded":
            status = "QP_" + qst
            break
        if not np.all(np.isfinite(dx)):
            status = "QP_Non_Finite_Step"
            break
        # Rows the full step would break that the QP did not hold: add them and solve
        # the QP again at the same point (a few times at most), so the step is not cut
        # to nothing by the line search below for want of a row.
        if screens < 6:
            _, gstep, _ = prob._eval_cached(x + dx)
            kv, jv = _violation_mask(half, np.where(np.isfinite(gstep), gstep, 1e9), 1.0 + 1e-9)
            new_k, new_j = kv & ~sel_k, jv & ~sel_j
            if new_k.any() or new_j.any():
                screens += 1
                sel_k, sel_j = _grow_selection(prob, gstep, sel_k, sel_j, new_k, new_j, level)
                continue
        screens = 0
        zmax = float(np.max(np.abs(zl - zu), initial=0.0))
        rho = max(rho, 2.0 * zmax)
        elastic = max(elastic, 10.0 * zmax)

        def merit(xv, gv):
            viol = np.maximum(prob.lbg - gv, 0) + np.maximum(gv - prob.ubg, 0)
            v = cost(xv)[0] + rho * viol.sum()
            return v if np.isfinite(v) else math.inf   # a NaN trial point is rejected

        m0 = merit(x, g)
        v0 = _worst_violation(exact, prob._eval_cached(x)[1])
        alpha = 1.0
        xn = x
        for _ in range(16):
            xn = x + alpha * dx
            mn = merit(xn, prob.g_values(xn))
            # Keep the iterates from breaking the limits further than they already do
            # (every row, not only the selected ones): a full Gauss-Newton step from a
            # limit-keeping point can land far outside, where the next linearisation
            # has no feasible QP.
            vn = _worst_violation(exact, prob._eval_cached(xn)[1])
            if vn <= max(v0, 0.0) + 1e-9 and (mn <= m0 + 1e-12 * abs(m0) or alpha < 0.02):
                break
            alpha *= 0.5
        else:
            status = "Line_Search_Failed"
            break
        x = xn
        step = float(np.max(np.abs(alpha * dx), initial=0.0))
        qp_tol = 1e-6 if step > 1e-4 else 1e-8
        # rows missing from the selection? (every row is in the cached evaluation at x)
        _, gfull, _ = prob._eval_cached(x)
        if best is not None:
            best.offer(x, f"sqp iteration {it + 1}", gfull)
        kv, jv = _violation_mask(half, gfull, 1.0 + 1e-9)
        new_k, new_j = kv & ~sel_k, jv & ~sel_j
        warm_ok = step < 1e-5 and not (new_k.any() or new_j.any())
        if _DEBUG:
            print(f"sqp {it}: alpha {alpha:.3g} step {step:.3g} qp {qst} {qit} zmax {np.abs(zl - zu).max(initial=0):.3g} qviol {qinfo.get('violation', 0):.3g} rows {prob.ng_sel} "
                  f"new {int(new_k.sum() + new_j.sum())} viol {vn:.3g} cost {f0:.6g}")
        if new_k.any() or new_j.any():
            sel_k, sel_j = _grow_selection(prob, gfull, sel_k, sel_j, new_k, new_j, level)
            continue
        f1 = cost(x)[0]
        # converged: a negligible step, or a small one that no longer lowers the cost
        # (the Gauss-Newton SQP converges linearly; its last digits are not worth it)
        if step < step_tol or (step < 2e-5 and abs(f1 - f0) <= 1e-8 * max(abs(f1), 1.0)):
            status = "Solve_Succeeded"
            break
    if _DEBUG:
        print(f"sqp end: {status} after {it + 1} iterations, {qp_iters} QP iterations")
    info = {"status": status, "success": status == "Solve_Succeeded", "iterations": it + 1,
            "qp_iterations": qp_iters, "solve_time_s": time.perf_counter() - t0,
            "setup_time_s": 0.0, "rows": int(prob.ng_sel), "variables": int(prob.nx),
            "rounds": it + 1, "solver": "sqp+bandqp"}
    return x, info


def _band_mult(Hb: np.ndarray, x: np.ndarray) -> np.ndarray:
    """H x for a symmetric H given by its lower band (b+1, n)."""
    n = x.size
    y = Hb[0] * x
    for d in range(1, Hb.shape[0]):
        y[d:] += Hb[d, :n - d] * x[:n - d]
        y[:n - d] += Hb[d, :n - d] * x[d:]
    return y


def _dilate_rows(mask: np.ndarray, n: int) -> np.ndarray:
    out = mask.copy()
    for s in range(1, n + 1):
        out[s:] |= mask[:-s]
        out[:-s] |= mask[s:]
    return out


def _finish(kin: Kinematics, ref: Reference, base, d: np.ndarray, solver: dict,
            m: int) -> Plan:
    dt = _uniform_grid(ref.t)
    model = _model(kin.platform)
    prob = _Problem(model, PlannerOptions(), dt, ref, _stack_base(base), d,
                    np.zeros(d.shape[0], bool), m)
    return _plan_from_states(kin, ref, base, prob.states(d), solver, d)


def _plan_from_states(kin: Kinematics, ref: Reference, base, Y: np.ndarray, solver: dict,
                      d: np.ndarray | None) -> Plan:
    """A :class:`Plan` from upper states (K, 18) on the knots."""
    dt = _uniform_grid(ref.t)
    K = ref.t.size
    legs = kin.inverse(Y[:, 0:6], base.pose, Y[:, 6:12], base.rate, Y[:, 12:18], base.acc)
    a = legs.acceleration
    jerk = np.zeros((K, 6))
    if K > 1:
        jerk[:-1] = np.diff(a, axis=0) / dt
        jerk[-1] = jerk[-2]
    return Plan(t=ref.t, upper=Y[:, 0:6], upper_rate=Y[:, 6:12], upper_acc=Y[:, 12:18],
                base=np.asarray(base.pose), base_rate=np.asarray(base.rate),
                base_acc=np.asarray(base.acc), reference=ref.pose, legs=legs, leg_jerk=jerk,
                residual=Y[:, 0:6] - ref.pose, solver=solver, control_points=d,
                platform=kin.platform)


def _ride_plan(kin: Kinematics, ref: Reference, base, solver: dict) -> Plan:
    """The plan of last resort: ride the base at home (every leg at mid-stroke, at rest),
    which keeps every limit whatever the base does."""
    solver = dict(solver, success=False, feasible=True,
                  status=f"{solver.get('status', 'failed')}; fell back to riding the base "
                         f"at home (legs at mid-stroke)")
    solver["fallback"] = "ride_base_at_home"
    return _plan_from_states(kin, ref, base, ride_states(kin, base), solver, None)


#: (row block, unit in messages, factor from SI) for the start check's messages
_START_UNITS = {"length": ("stroke", "mm", 1e3), "psi": ("psi", "deg", 1 / DEG),
                "gamma": ("gamma", "deg", 1 / DEG), "speed": ("speed", "mm/s", 1e3),
                "accel": ("acceleration", "mm/s^2", 1e3), "cos_tilt": ("cos(tilt)", "", 1.0)}


def start_violation(kin: Kinematics, base0, y0: np.ndarray) -> str | None:
    """Why the upper state ``y0`` (18,) over the base state ``base0`` (pose, rate, acc at
    one instant) breaks a limit, in file units, or None when it keeps every limit."""
    model = _model(kin.platform)
    p = kin.platform
    g, J = model(y0[None, :], _stack_base(base0)[:1])
    if not np.all(np.isfinite(g)):
        return "the kinematics are not defined there (NaN)"
    lo, hi = model.true_bounds()
    g = g[0]
    cond = float(kin.conditioning_of(J[:, 0:6, 0:6])[0])
    if cond < p.min_conditioning:
        return (f"conditioning {cond:.4g} < min_conditioning {p.min_conditioning:g} "
                f"(too close to a singularity)")
    for c in range(model.ng):
        if g[c] < lo[c] - 1e-12 or g[c] > hi[c] + 1e-12:
            name, unit, f = _START_UNITS[model.names[c // 6]]
            off = p.min_length if name == "stroke" else 0.0
            return (f"leg {c % 6 + 1} {name} {(g[c] - off) * f:.4g} {unit} outside "
                    f"[{(lo[c] - off) * f:.4g}, {(hi[c] - off) * f:.4g}] {unit}")
    return None


def _window_base(base, sl: slice) -> SimpleNamespace:
    return SimpleNamespace(pose=np.asarray(base.pose)[sl], rate=np.asarray(base.rate)[sl],
                           acc=np.asarray(base.acc)[sl])


def _slice_ref(ref: Reference, sl: slice) -> Reference:
    return Reference(ref.t[sl], ref.pose[sl], ref.rate[sl], ref.acc[sl])


INITIAL_MODES = ("auto", "reference", "home")


def _resolve_initial(kin, base, reference: Reference, initial, source):
    """(upper state (18,) at t0 or None for a free start, the report's ``initial`` dict)."""
    y_ref0 = np.concatenate([reference.pose[0], reference.rate[0], reference.acc[0]])
    b0 = _window_base(base, slice(0, 1))
    t0 = float(reference.t[0])
    if initial is None:
        initial = "auto"
    if isinstance(initial, str):
        if initial not in INITIAL_MODES:
            raise input_error(f"expected one of {', '.join(INITIAL_MODES)}, got {initial!r}",
                              source, key="[planner] initial")
        if initial == "home":
            y0 = ride_states(kin, b0)[0]
            return y0, {"mode": "home", "used": "home",
                        "reason": "legs at mid-stroke and at rest, riding the base"}
        why = start_violation(kin, b0, y_ref0)
        if why is None:
            return y_ref0, {"mode": initial, "used": "reference",
                            "reason": "the reference's own state at t = 0 keeps every limit"}
        if initial == "reference":
            raise input_error(
                f"the reference's state at t = {t0:g} s is out of reach: {why}; the base "
                f"motion or the reference at the start is outside the workspace (use "
                f"initial = \"auto\" to let the planner choose the start, or \"home\")",
                source, key="[planner] initial")
        return None, {"mode": "auto", "used": "optimized",
                      "reason": f"the reference's state at t = {t0:g} s is out of reach "
                                f"({why}); the planner chose the start"}
    y0 = np.asarray(initial, float).reshape(18)
    why = start_violation(kin, b0, y0)
    if why is not None:
        raise input_error(f"the given initial state at t = {t0:g} s breaks a limit: {why}",
                          source, key="initial")
    return y0, {"mode": "given", "used": "given", "reason": "given by the caller"}


def plan_motion(kin: Kinematics, base, reference: Reference, options: PlannerOptions | None = None,
                initial="auto", source=None) -> Plan:
    """Plan the upper world trajectory over the horizon.

    ``base``: the lower platform on the knot grid, with ``pose``, ``rate``, ``acc``
    (K, 6) (e.g. ``motion.Trajectory``); ``reference``: :class:`Reference` on the
    same grid; ``initial``: the upper state at the first knot, ``"auto"`` (default:
    the reference's own state when it keeps every limit, otherwise the optimizer
    chooses it), ``"reference"`` (strict), ``"home"`` (legs at mid-stroke at rest,
    riding the base) or an (18,) state (pose, rate, acc); ``source`` names the problem
    file in errors.  Runs single-shot, or receding-horizon when ``options.horizon`` > 0
    (overlapping windows sharing control points).

    Always answers with a plan that keeps every limit: when the solvers do not converge
    it is their best limit-keeping iterate, else the platform riding the base at home;
    ``plan.solver['success']`` is then False and ``status`` says what happened.  Raises
    :class:`StewartInputError` only for bad input (shapes, NaN, a strict start that
    breaks a limit).
    """
    opts = options or PlannerOptions()
    K = reference.t.size
    dt = _uniform_grid(reference.t)
    for name, arr in (("base.pose", base.pose), ("base.rate", base.rate), ("base.acc", base.acc),
                      ("reference.pose", reference.pose), ("reference.rate", reference.rate),
                      ("reference.acc", reference.acc)):
        a = np.asarray(arr)
        if a.shape != (K, 6):
            raise input_error(f"expected shape ({K}, 6), got {a.shape}", key=name)
        if not np.all(np.isfinite(a)):
            raise input_error("holds NaN or inf", key=name)
    y0, init_info = _resolve_initial(kin, base, reference, initial, source)
    y_ref0 = np.concatenate([reference.pose[0], reference.rate[0], reference.acc[0]])
    free_start = y0 is None
    dev0 = np.zeros(18) if free_start else y0 - y_ref0

    def attempt(m: int, ipopt_fallback: bool):
        o = replace(opts, control_every=m, ipopt_fallback=ipopt_fallback)
        d_init = _initial_control_points(dev0[0:6], dev0[6:12], dev0[12:18], m * dt)
        if o.horizon and o.horizon < (K - 1) * dt:
            d, st = _receding(kin, base, reference, o, d_init, free_start)
        else:
            d, st = plan_window(kin, reference, base, o, d_init, free_start=free_start)
        return d, st, m

    t_start = time.perf_counter()
    m = _spacing(opts, dt)
    if m > 1 and opts.solver == "sqp":
        # Coarse control intervals react late to a limit met a few knots into a window;
        # when the SQP cannot cope, plan again with one control point per knot.
        d, stats, m = attempt(m, ipopt_fallback=False)
        if not stats.get("success", True):
            coarse, spent, first = m, stats.get("solve_time_s", 0.0), (d, stats, m)
            d, stats, m = attempt(1, ipopt_fallback=opts.ipopt_fallback)
            stats["control_every_fallback"] = f"{coarse} -> 1"
            stats["solve_time_s"] = stats.get("solve_time_s", 0.0) + spent  # both attempts
            if d is None and first[0] is not None:     # the coarse attempt kept the limits
                d, m = first[0], first[2]
                stats.update(status=first[1]["status"], feasible=True)
    else:
        d, stats, m = attempt(m, ipopt_fallback=opts.ipopt_fallback)
    stats["initial"] = init_info
    stats["wall_time_s"] = time.perf_counter() - t_start
    if d is None or not np.all(np.isfinite(d)):
        return _ride_plan(kin, reference, base, stats)
    plan = _finish(kin, reference, base, d, stats, m)
    if not (np.all(np.isfinite(plan.upper)) and np.all(np.isfinite(plan.legs.acceleration))):
        stats["status"] = f"{stats.get('status')}; the plan held NaN"
        return _ride_plan(kin, reference, base, stats)
    return plan


def _receding(kin, base, ref: Reference, opts: PlannerOptions, d_init: np.ndarray,
              free_start: bool = False):
    """Overlapping windows of ``horizon`` s every ``step`` s, sharing control points.

    Window starts are whole control intervals apart, so a window's first three control
    points are the previous window's: position, speed and acceleration are continuous.
    A window that does not converge still hands on its best limit-keeping iterate; one
    with none ends the horizon (no control points: the caller falls back).
    """
    dt = _uniform_grid(ref.t)
    K = ref.t.size
    m = _spacing(opts, dt)
    H = max(4 * m, int(round(opts.horizon / dt)))
    S = max(m, int(round((opts.step or opts.horizon / 2) / dt)) // m * m)
    S = min(S, (H - 3 * m) // m * m) or m
    d_all = np.zeros((n_control_points(K, m), 6))
    d_all[:3] = d_init
    agg = {"status": "Solve_Succeeded", "success": True, "feasible": True, "iterations": 0,
           "solve_time_s": 0.0, "setup_time_s": 0.0, "windows_solved": 0,
           "windows_not_converged": 0, "step_times_s": []}
    starts = list(range(0, max(K - H, 0) + 1, S))
    if starts[-1] + H < K:
        starts.append(starts[-1] + S)
    bar = None
    if opts.progress:
        from tqdm import tqdm
        bar = tqdm(total=len(starts), desc="receding horizon", unit="window", leave=False)
    d_last = None
    try:
        for i, k0 in enumerate(starts):
            k1 = min(k0 + H, K)
            sl = slice(k0, k1)
            c0 = k0 // m
            ncp_w = n_control_points(k1 - k0, m)
            guess = None
            if d_last is not None:  # the previous window's plan over the overlap
                c_prev = starts[i - 1] // m
                n_over = min(ncp_w, d_last.shape[0] - (c0 - c_prev))
                guess = np.full((ncp_w, 6), np.nan)     # NaN rows: plan_window fills them
                guess[:n_over] = d_last[c0 - c_prev:c0 - c_prev + n_over]
            d_w, st = plan_window(kin, _slice_ref(ref, sl), _window_base(base, sl), opts,
                                  d_all[c0:c0 + 3], guess, free_start=free_start and i == 0)
            for key in ("iterations", "solve_time_s", "setup_time_s"):
                agg[key] += st[key]
            agg["step_times_s"].append(st["solve_time_s"] + st["setup_time_s"])
            agg["windows_solved"] += 1
            if d_w is None:
                agg.update(success=False, feasible=False,
                           status=f"window {i + 1} at t = {ref.t[k0]:g} s: {st['status']}")
                return None, agg
            if not st.get("success", True):
                agg["windows_not_converged"] += 1
                agg["success"] = False
                agg["status"] = f"window {i + 1} at t = {ref.t[k0]:g} s: {st['status']}"
            if free_start and i == 0:
                d_all[:3] = d_w[:3]
            d_last = d_w
            last = i == len(starts) - 1
            c_end = d_all.shape[0] if last else starts[i + 1] // m + 3
            d_all[c0 + 3:c_end] = d_w[3:c_end - c0]
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return d_all, agg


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


# --------------------------------------------------------------------------- MPC

class RecedingHorizonMPC:
    """The planner as a model-predictive controller: real-time iterations on short windows.

    One window of ``horizon`` s at knot period ``dt`` is transcribed once, with control
    points every ``control_every`` knots.  Each :meth:`step` linearises every
    constraint row at the warm start (the previous solution shifted), keeps the rows
    that come within ``active_threshold`` of a bound (at most ``max_rows``; the others
    get infinite bounds), and solves the Gauss-Newton QP with a dense active-set solver
    (``daqp``) through ``Function.buffer`` (no conversions), ``sqp_iterations`` times.
    The cost Hessian is constant and built once.
    """

    def __init__(self, kin: Kinematics, horizon: float = 2.0, dt: float = 0.02,
                 options: PlannerOptions | None = None, control_every: int = 10,
                 sqp_iterations: int = 1, qp: str = "daqp", max_rows: int = 600,
                 active_threshold: float = 0.5):
        self.kin = kin
        self.opts = replace(options or PlannerOptions(), control_every=control_every)
        self.dt = dt
        self.K = int(round(horizon / dt)) + 1
        self.m = control_every
        self.ncp = n_control_points(self.K, self.m)
        self.sqp_iterations = sqp_iterations
        self.max_rows = max_rows
        self.threshold = active_threshold
        self.model = _model(kin.platform)
        t = np.arange(self.K) * dt
        z = np.zeros((self.K, 6))
        free = np.ones(self.ncp, bool)
        free[:3] = False
        self._prob = _Problem(self.model, self.opts, dt, Reference(t, z, z, z),
                              np.zeros((self.K, 18)), np.zeros((self.ncp, 6)), free, self.m)
        pr = self._prob
        pr.select(np.ones((self.K, pr.ngx), bool), np.ones((self.K - 1, 12), bool))
        self.n = pr.nx
        # cost |A_free x + A_fix d_init|^2 -> H = 2 A_free' A_free, q = G d_init
        nres, rows, cols, vals, _ = _Problem(self.model, self.opts, dt, pr.ref, pr.B,
                                             pr.d_fixed, np.ones(self.ncp, bool),
                                             self.m).cost_terms()
        Afull = np.zeros((nres, self.ncp * 6))
        Afull[rows, cols] = vals
        Af, Ax = Afull[:, 18:], Afull[:, :18]
        self.H = 2 * Af.T @ Af
        self.G = 2 * Af.T @ Ax
        D = ca.Sparsity.dense
        self.solver = ca.conic("sp_mpc_qp", qp, {"h": D(self.n, self.n),
                                                 "a": D(max_rows, self.n)},
                               {"error_on_fail": False})
        self._buf, self._trigger = self.solver.buffer()
        self._in = {name: np.zeros(self.solver.size1_in(i) * self.solver.size2_in(i))
                    for i, name in enumerate(self.solver.name_in())}
        self._in["h"][:] = self.H.ravel(order="F")
        self._out = {name: np.zeros(self.solver.size1_out(i) * self.solver.size2_out(i))
                     for i, name in enumerate(self.solver.name_out())}
        for i, name in enumerate(self.solver.name_in()):
            self._buf.set_arg(i, memoryview(self._in[name]))
        for i, name in enumerate(self.solver.name_out()):
            self._buf.set_res(i, memoryview(self._out[name]))
        self._in["lbx"][:] = -np.inf
        self._in["ubx"][:] = np.inf
        self._A = self._in["a"].reshape(self.n, max_rows)   # [col, row]: column-major
        # rows that a free control point can move (the others are dropped by select)
        moves = free[pr.cps] & ((pr.w0 != 0) | (pr.w1 != 0) | (pr.w2 != 0))
        self._movable_k = np.broadcast_to(moves.any(axis=1)[:, None], (self.K, pr.ngx))
        self._movable_j = np.broadcast_to((moves[:-1].any(axis=1) | moves[1:].any(axis=1))
                                          [:, None], (self.K - 1, 12))

    def step(self, ref: Reference, base, d_init: np.ndarray,
             guess: np.ndarray | None = None) -> tuple[np.ndarray, dict]:
        """Plan one window; returns its control points (ncp, 6) and statistics.

        ``ref``/``base`` on the window's K knots; ``d_init`` (3, 6) the first control
        points (the state at the window start); ``guess`` (ncp, 6), e.g. the last
        solution shifted by one control interval.
        """
        t0 = time.perf_counter()
        pr = self._prob
        pr.ref = ref
        pr.B = _stack_base(base)
        pr.d_fixed = np.zeros((self.ncp, 6)) if guess is None else np.array(guess, float)
        pr.d_fixed[:3] = d_init
        pr._cache_x = None
        x = pr.d_fixed[3:].ravel().copy()
        self._in["g"][:] = self.G @ np.asarray(d_init, float).ravel()
        n_rows = 0
        for _ in range(self.sqp_iterations):
            # the rows near a bound (at most max_rows, the nearest), from every row's value
            _, gfull, _ = pr._eval_cached(x)
            kv, jv = pr.all_row_values(gfull)
            kv = np.where(self._movable_k, kv, 0.0)
            jv = np.where(self._movable_j, jv, 0.0)
            allv = np.concatenate([kv.ravel(), jv.ravel()])
            R = np.flatnonzero(allv > self.threshold)
            if R.size > self.max_rows:
                R = R[np.argsort(-allv[R])[: self.max_rows]]
            keep = np.zeros(allv.size, bool)
            keep[R] = True
            pr.select(keep[:kv.size].reshape(kv.shape), keep[kv.size:].reshape(jv.shape))
            n_rows = pr.ng_sel
            g0 = pr.g_values(x)
            vals = pr.jacobian_triplets(x)
            self._A[:] = 0.0
            self._A[pr.jac_cols, pr.jac_rows] = vals
            Jx = np.bincount(pr.jac_rows, vals * x[pr.jac_cols], minlength=self.max_rows)
            lba = np.full(self.max_rows, -np.inf)
            uba = np.full(self.max_rows, np.inf)
            lba[:n_rows] = pr.lbg - g0 + Jx[:n_rows]
            uba[:n_rows] = pr.ubg - g0 + Jx[:n_rows]
            self._in["lba"][:] = lba
            self._in["uba"][:] = uba
            self._in["x0"][:] = x
            self._trigger()
            stats = self._buf.stats()
            if stats.get("success", False):
                x = self._out["x"].copy()
            pr._cache_x = None
        status = str(stats.get("return_status", stats.get("success", "unknown")))
        d = pr.control_points(x)
        return d, {"status": status, "success": bool(stats.get("success", False)),
                   "rows": int(n_rows), "step_time_s": time.perf_counter() - t0}


    def state_at(self, d: np.ndarray, k: int) -> np.ndarray:
        """Deviation state (18,) = (delta, delta', delta'') of a window solution at knot k."""
        pr = self._prob
        D = d[pr.cps[k]]
        return np.concatenate([pr.w0[k] @ D, pr.w1[k] @ D, pr.w2[k] @ D])

    def initial_points(self, dev_state: np.ndarray) -> np.ndarray:
        """First three control points (3, 6) for a deviation state (18,) at the window start."""
        return _initial_control_points(dev_state[0:6], dev_state[6:12], dev_state[12:18],
                                       self.m * self.dt)


def mpc_step_benchmark(steps: int = 200, horizon: float = 2.0, dt: float = 0.02) -> dict:
    """The MPC in closed loop at 50 Hz on the saturating-heave benchmark.

    Heave 100 mm at 6 s, ramped in over 1.5 s.  Every 20 ms the controller plans a 2 s
    window from the state its previous plan reached one knot later (warm start = the
    previous control points), and that state is applied.  Reports the median and 90th
    percentile step time, and whether the applied trajectory kept every limit.
    """
    from .motion import RampedIn, SineComponent, Sines
    kin = Kinematics(Platform.paper())
    mpc = RecedingHorizonMPC(kin, horizon, dt)
    K = mpc.K
    p = kin.platform
    motion = RampedIn(Sines((SineComponent(2, 0.1, 6.0, 0.0),), np.zeros(6), None), 1.5,
                      np.zeros(6))
    times, ok = [], 0
    dev = np.zeros(18)
    d_prev = None
    applied = []
    for i in range(steps):
        t = (i + np.arange(K)) * dt
        b = motion.evaluate(t)
        ref = hold_reference(t, p.home_pose())
        d_prev, st = mpc.step(ref, b, mpc.initial_points(dev), d_prev)
        times.append(st["step_time_s"])
        ok += st["success"]
        applied.append(np.concatenate([ref.pose[0], ref.rate[0], ref.acc[0]]) + dev)
        dev = mpc.state_at(d_prev, 1)
    Y = np.array(applied)
    tt = np.arange(steps) * dt
    b = motion.evaluate(tt)
    legs = kin.inverse(Y[:, 0:6], b.pose, Y[:, 6:12], b.rate, Y[:, 12:18], b.acc)
    lo, hi = _model(p).true_bounds()
    g = np.hstack([legs.length, legs.psi, legs.gamma, legs.velocity, legs.acceleration])
    worst = float(np.max(np.maximum(lo[:30] - g, g - hi[:30]) / _model(p).bounds(
        PlannerOptions())[2][:30]))
    return {"window_knots": K, "steps": steps, "step_median_ms": 1e3 * float(np.median(times)),
            "step_p90_ms": 1e3 * float(np.percentile(times, 90)), "qp_success": ok,
            "closed_loop_worst_violation": max(worst, 0.0),
            "z_rms_mm": float(np.sqrt(np.mean((Y[:, 2] - p.home_pose()[2]) ** 2)) * 1e3)}

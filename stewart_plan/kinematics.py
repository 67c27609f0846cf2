"""Generalized inverse kinematics of a 6-UPS platform whose base moves (Mohamed & Ali).

The IK is written **once**, symbolically in CasADi (:func:`leg_expressions`); every
derivative (Jacobians w.r.t. both poses, leg speeds and accelerations) comes from
automatic differentiation.  :class:`Kinematics` compiles the per-pose functions once
(for every platform: see below) and evaluates them over whole trajectories:

* ``compiled`` (default when a C compiler exists): CasADi-generated C inside an OpenMP
  loop over samples that reads and writes numpy buffers in place (the fast path's
  sines, cosines and arcsines from libmvec where the host has it: ``vector_maths``);
* ``map``: ``Function.map`` with numpy <-> DM conversion (no compiler needed);
* ``jit``: CasADi's own JIT of the mapped function, called through ``Function.buffer``.

The geometry enters the compiled kernels as parameters: one flat vector ``p``
(:func:`~stewart_plan.geometry.platform_parameters`, layout
:data:`~stewart_plan.geometry.PARAMETER_BLOCKS`) is an input of every kernel, shared by
all samples, so the generated C does not depend on the platform and is compiled once
(``geometry="constant"`` bakes the numbers in: one build per geometry, the benchmark's
baseline, as does the exported C of :mod:`stewart_plan.codegen`).

Conventions (docs/design.md §1): pose ``q = (x, y, z, thx, thy, thz)`` in {abs}, SI units;
``R_U = Rx Ry Rz`` (upper), ``R_B = Rz Ry Rx`` (lower, ship convention).
"""
from __future__ import annotations

import math
import os
import tempfile
import warnings
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from .errors import SolverError, input_error
from .geometry import (N_PARAMETERS, PARAMETER_BLOCKS, Platform, parameter_slices,
                       platform_parameters)
from .kinematics_tick import TickKinematics, scaled_conditioning

__all__ = ["Kinematics", "LegStates", "leg_expressions", "rot_upper", "rot_lower",
           "PARAMETER_BLOCKS", "N_PARAMETERS", "parameter_slices", "platform_parameters"]


# --------------------------------------------------------------------------- symbolic model

class _Geometry:
    """What the expressions read of the geometry, per leg: numbers of a platform (baked
    into the expressions as constants) or the elements of a symbolic ``p``."""

    def __init__(self, geometry):
        if isinstance(geometry, (ca.SX, ca.MX)):
            if geometry.numel() != N_PARAMETERS:
                raise ValueError(f"expected {N_PARAMETERS} parameters, got {geometry.numel()}")
            sl = parameter_slices()
            u, o, c = (geometry[sl[k]] for k in ("upper_xy", "lower_xy", "lower_axes"))
            self.Pxy = [(u[2 * i], u[2 * i + 1]) for i in range(6)]
            self.P = [ca.vertcat(x, y, 0) for x, y in self.Pxy]       # z = 0: in the plane
            self.O = [ca.vertcat(o[2 * i], o[2 * i + 1], 0) for i in range(6)]
            self.axes = [(c[2 * i], c[2 * i + 1]) for i in range(6)]
            self.min_length = geometry[sl["min_length"].start]
            return
        P = np.asarray(geometry.upper_points)
        O = np.asarray(geometry.lower_points)
        aB = np.asarray(geometry.anchors_lower)
        self.P = [ca.DM(P[i]) for i in range(6)]
        self.O = [ca.DM(O[i]) for i in range(6)]
        self.Pxy = [(float(P[i, 0]), float(P[i, 1])) for i in range(6)]
        self.axes = [(float(np.cos(aB[i])), float(np.sin(aB[i]))) for i in range(6)]
        self.min_length = geometry.min_length


def _rx(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, c, -s), ca.horzcat(0, s, c))


def _ry(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, 0, s), ca.horzcat(0, 1, 0), ca.horzcat(-s, 0, c))


def _rz(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


def rot_upper(theta):
    """Upper-platform rotation ``Rx(thx) Ry(thy) Rz(thz)`` (paper eq. 9, 16)."""
    return ca.mtimes([_rx(theta[0]), _ry(theta[1]), _rz(theta[2])])


def rot_lower(theta):
    """Lower-platform rotation ``Rz(thz) Ry(thy) Rx(thx)`` (roll, pitch, yaw)."""
    return ca.mtimes([_rz(theta[2]), _ry(theta[1]), _rx(theta[0])])


def leg_expressions(platform, q_upper, q_lower) -> dict[str, Any]:
    """The IK of one pose pair as CasADi expressions (SX or MX).

    ``platform``: a :class:`Platform` (its numbers become constants of the expressions)
    or a symbolic parameter vector ``p`` (N_PARAMETERS,) laid out as
    :data:`PARAMETER_BLOCKS`.  Returns ``length`` (6), ``unit`` (3x6, columns e_i in
    {abs}), ``psi``, ``gamma`` (universal joint, lower frame), ``cos_tilt`` and ``tilt``
    (spherical joint), each a 6-vector.
    """
    geo = _Geometry(platform)
    RU = rot_upper(q_upper[3:6])
    RB = rot_lower(q_lower[3:6])
    pU = q_upper[0:3]
    pB = q_lower[0:3]
    nU = RU[:, 2]
    lengths, units, psis, gammas, ctilts, tilts = [], [], [], [], [], []
    for i in range(6):
        r = pU + ca.mtimes(RU, geo.P[i]) - pB - ca.mtimes(RB, geo.O[i])
        l = ca.sqrt(ca.sumsqr(r))
        e = r / l
        eb = ca.mtimes(RB.T, e)            # leg direction in the lower frame
        ca_, sa_ = geo.axes[i]
        gammas.append(ca.asin(eb[0] * ca_ + eb[1] * sa_))
        psis.append(ca.atan2(eb[0] * sa_ - eb[1] * ca_, eb[2]))
        ct = ca.dot(e, nU)
        ctilts.append(ct)
        tilts.append(ca.atan2(ca.norm_2(ca.cross(e, nU)), ct))
        lengths.append(l)
        units.append(e)
    return {
        "length": ca.vertcat(*lengths),
        "unit": ca.horzcat(*units),
        "psi": ca.vertcat(*psis),
        "gamma": ca.vertcat(*gammas),
        "cos_tilt": ca.vertcat(*ctilts),
        "tilt": ca.vertcat(*tilts),
    }


def fast_leg_expressions(platform, q_upper, q_lower) -> dict[str, Any]:
    """``length, stroke, psi, gamma, tilt`` arranged for speed (the batch fast path).

    Same quantities as :func:`leg_expressions` (equal to rounding, ~1e-16), with fewer
    expensive operations per pose pair; used by :meth:`Kinematics.legs` only, while the
    planner and the Jacobians differentiate :func:`leg_expressions`:

    * the leg vector is formed directly in the lower frame,
      ``r_b = R_B^T (p_U - p_B) + (R_B^T R_U) P_i - O_i`` (|r_b| = l);
    * ``psi = atan2(a, b)`` becomes a half-angle ``asin`` (see the code; accurate to
      rounding over the whole circle); glibc's asin is several times cheaper than
      atan2 and atan (profiled: atan2/atan took 40% of the kernel);
    * ``tilt = atan2(|e x n|, e . n)`` becomes ``2 asin(|e - n| / 2)`` (the chord between
      unit vectors; ``pi - 2 asin(|e + n| / 2)`` beyond 90 deg).

    ``platform`` as in :func:`leg_expressions` (numbers or the parameters ``p``).
    """
    geo = _Geometry(platform)
    RU = rot_upper(q_upper[3:6])
    RB = rot_lower(q_lower[3:6])
    M = ca.mtimes(RB.T, RU)                                   # upper axes in the lower frame
    d = ca.mtimes(RB.T, q_upper[0:3] - q_lower[0:3])
    n = M[:, 2]                                               # upper normal, lower frame
    lengths, psis, gammas, tilts = [], [], [], []
    for i in range(6):
        px, py = geo.Pxy[i]
        rb = d + M[:, 0] * px + M[:, 1] * py - geo.O[i]
        l = ca.sqrt(ca.sumsqr(rb))
        inv = 1 / l
        e = rb * inv
        ca_, sa_ = geo.axes[i]
        gammas.append(ca.asin(e[0] * ca_ + e[1] * sa_))
        a = rb[0] * sa_ - rb[1] * ca_
        b = rb[2]
        rho = ca.sqrt(a * a + b * b)
        # phi = angle of (|a|, |b|) in [0, 90 deg] by the half-angle form
        # sin(phi/2) = |a| / sqrt(2 rho (rho + |b|)) (no cancellation, asin argument
        # <= 0.71); then psi = +-phi for b >= 0 and +-(pi - phi) for b < 0, sign of a
        den = 2 * rho * (rho + ca.fabs(b))
        phi = 2 * ca.asin(ca.if_else(den > 0, ca.fabs(a) / ca.sqrt(den), 0))
        psis.append(ca.copysign(ca.if_else(b >= 0, phi, np.pi - phi), a))
        # chords between unit vectors: |e - n| = 2 sin(tilt/2), |e + n| = 2 cos(tilt/2);
        # take the asin of the smaller one (argument <= 0.71: well conditioned)
        c_minus = ca.sqrt(ca.sumsqr(e - n))
        c_plus = ca.sqrt(ca.sumsqr(e + n))
        half = ca.asin(ca.fmin(c_minus, c_plus) / 2)
        tilts.append(ca.if_else(c_minus <= c_plus, 2 * half, np.pi - 2 * half))
        lengths.append(l)
    length = ca.vertcat(*lengths)
    return {"length": length, "stroke": length - geo.min_length,
            "psi": ca.vertcat(*psis), "gamma": ca.vertcat(*gammas), "tilt": ca.vertcat(*tilts)}


def rate_expressions(platform, q_upper, q_lower, dq_upper, dq_lower,
                     ddq_upper, ddq_lower) -> dict[str, Any]:
    """Leg Jacobians, speeds and accelerations by AD (SX or MX expressions); ``platform``
    as in :func:`leg_expressions`.

    ``jacobian_upper = dl/dq_U`` and ``jacobian_lower = dl/dq_B`` (6x6);
    ``velocity = J_U dq_U + J_B dq_B``;
    ``acceleration = J_U ddq_U + J_B ddq_B + d(J)/dt dq`` (the last term by a
    directional derivative of the velocity along the pose rates).
    """
    ex = leg_expressions(platform, q_upper, q_lower)
    l = ex["length"]
    q = ca.vertcat(q_upper, q_lower)
    dq = ca.vertcat(dq_upper, dq_lower)
    ddq = ca.vertcat(ddq_upper, ddq_lower)
    JU = ca.jacobian(l, q_upper)
    JB = ca.jacobian(l, q_lower)
    v = ca.jtimes(l, q, dq)
    a = ca.jtimes(v, q, dq) + ca.jtimes(l, q, ddq)
    ex.update(jacobian_upper=JU, jacobian_lower=JB, velocity=v, acceleration=a)
    return ex


# --------------------------------------------------------------------------- results

@dataclass(frozen=True)
class LegStates:
    """Leg quantities over a trajectory (SI).  Arrays are time-first.

    For (N, 6) pose input: ``length``, ``stroke``, ``psi``, ``gamma``, ``tilt``,
    ``velocity``, ``acceleration`` are (N, 6); ``unit`` is (N, 6, 3);
    ``jacobian_upper``/``jacobian_lower`` are (N, 6, 6) with
    ``[k, i, j] = d l_i / d q_j``; ``conditioning`` is (N,), the inverse condition
    number of J_U with its rotational columns divided by the upper radius (1 =
    isotropic, 0 = singular).  For a single (6,) pose the leading axis is dropped.
    ``velocity`` and ``acceleration`` are None when no rates were given.
    """

    length: np.ndarray
    stroke: np.ndarray
    psi: np.ndarray
    gamma: np.ndarray
    tilt: np.ndarray
    velocity: np.ndarray | None = None
    acceleration: np.ndarray | None = None
    unit: np.ndarray | None = None
    jacobian_upper: np.ndarray | None = None
    jacobian_lower: np.ndarray | None = None
    conditioning: np.ndarray | None = None


#: the largest |value| a pose, rate or length may hold (m, rad, m/s ...): far beyond any
#: platform, and small enough that no leg length overflows to inf
MAX_POSE_VALUE = 1e6


def _as_poses(a, name: str, n: int | None = None) -> np.ndarray:
    """Validate a (6,) or (N, 6) pose array; returns (N, 6) float64 C-contiguous."""
    if a is None:
        raise input_error("expected numbers of shape (6,) or (N, 6), got None", key=name)
    if isinstance(a, (str, bytes)) or np.iscomplexobj(a):
        raise input_error(f"expected real numbers of shape (6,) or (N, 6), got "
                          f"{type(a).__name__}", key=name)
    try:
        arr = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise input_error("expected numbers of shape (6,) or (N, 6)", key=name) from None
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != 6:
        raise input_error(f"expected shape (6,) or (N, 6), got {np.shape(a)}", key=name)
    if arr.shape[0] == 0:
        raise input_error("expected at least one pose, got an empty array", key=name)
    if not np.all(np.isfinite(arr)):
        k = int(np.nonzero(~np.all(np.isfinite(arr), axis=1))[0][0])
        raise input_error(f"row {k} holds NaN or inf", key=name)
    big = np.abs(arr) > MAX_POSE_VALUE
    if big.any():
        k, j = map(int, np.argwhere(big)[0])
        raise input_error(f"row {k}, column {j}: {arr[k, j]:.3g} is out of range (|value| "
                          f"<= {MAX_POSE_VALUE:g} in SI units)", key=name)
    if n is not None and arr.shape[0] not in (1, n):
        raise input_error(f"has {arr.shape[0]} rows, expected 1 or {n}", key=name)
    if n is not None and arr.shape[0] == 1 and n > 1:
        arr = np.broadcast_to(arr, (n, 6))
    return np.ascontiguousarray(arr)


# --------------------------------------------------------------------------- Kinematics

GEOMETRY_BUILDS = ("parameter", "constant")


def pose_arguments(upper, lower, upper_rate, lower_rate, upper_acc, lower_acc):
    """The arguments of :meth:`Kinematics.inverse` (and the dynamics' like it) checked:
    (all given as (6,), N, the six (N, 6) arrays, an absent one zero)."""
    inputs = (upper, lower, upper_rate, lower_rate, upper_acc, lower_acc)
    names = ("upper", "lower", "upper_rate", "lower_rate", "upper_acc", "lower_acc")
    if upper is None:
        raise input_error("expected the upper pose(s), shape (6,) or (N, 6), got None",
                          key="upper")
    single = all(a is None or np.ndim(a) == 1 for a in inputs)
    n = max(_as_poses(a, nm).shape[0] for a, nm in zip(inputs, names) if a is not None)
    return single, n, [_as_poses(np.zeros(6) if a is None else a, nm, n)
                       for a, nm in zip(inputs, names)]


def _ik_functions(platform: Platform | None) -> dict[str, ca.Function]:
    """The per-sample CasADi functions of the IK: ``sp_full`` (every quantity, rates and
    Jacobians), ``sp_legs_fast`` (the fast path) and ``sp_fk`` (the forward kinematics'
    Newton).  ``platform`` None: the geometry is the last input ``p`` of the first two
    and the tail of the Newton's parameter (l_target, q_lower, p); else the platform's
    numbers are constants of the expressions."""
    qU = ca.SX.sym("q_upper", 6)
    qB = ca.SX.sym("q_lower", 6)
    dqU = ca.SX.sym("dq_upper", 6)
    dqB = ca.SX.sym("dq_lower", 6)
    ddqU = ca.SX.sym("ddq_upper", 6)
    ddqB = ca.SX.sym("ddq_lower", 6)
    p = ca.SX.sym("p", N_PARAMETERS) if platform is None else None
    geo = p if platform is None else platform
    tail, tail_names = ([p], ["p"]) if platform is None else ([], [])
    ex = rate_expressions(geo, qU, qB, dqU, dqB, ddqU, ddqB)
    # densify every output: with an anchor at exactly 0, 90 or 180 deg some Jacobian
    # entries of the geometry-constant build are structural zeros, and the batch kernels
    # read and write dense rows
    full = ca.Function(
        "sp_full", [qU, qB, dqU, dqB, ddqU, ddqB] + tail,
        [ca.densify(x) for x in (
            ex["length"], ex["psi"], ex["gamma"], ex["tilt"], ex["velocity"],
            ex["acceleration"], ca.reshape(ex["unit"], 18, 1),
            ca.reshape(ex["jacobian_upper"], 36, 1), ca.reshape(ex["jacobian_lower"], 36, 1))],
        ["q_upper", "q_lower", "dq_upper", "dq_lower", "ddq_upper", "ddq_lower"] + tail_names,
        ["length", "psi", "gamma", "tilt", "velocity", "acceleration", "unit",
         "jacobian_upper", "jacobian_lower"])
    # fast path (what a feasibility check needs per sample), same values by cheaper
    # arithmetic
    fx = fast_leg_expressions(geo, qU, qB)
    names = ["length", "stroke", "psi", "gamma", "tilt"]
    fast = ca.Function("sp_legs_fast", [qU, qB] + tail, [ca.densify(fx[k]) for k in names],
                       ["q_upper", "q_lower"] + tail_names, names)
    # forward kinematics: Newton on l(q_U, q_B) - l_target = 0
    lt = ca.SX.sym("l_target", 6)
    res = ca.Function("fk_residual", [qU, ca.vertcat(lt, qB, *tail)], [ex["length"] - lt])
    fk = ca.rootfinder("sp_fk", "newton", res,
                       {"abstol": 1e-13, "abstolStep": 1e-15, "max_iter": 50,
                        "error_on_fail": False})
    return {"sp_full": full, "sp_legs_fast": fast, "sp_fk": fk}


#: the geometry-free functions, built once per process (every platform shares them)
_SHARED: dict[str, dict[str, ca.Function]] = {}


class Kinematics:
    """Inverse and forward kinematics of one platform, compiled once.

    Parameters
    ----------
    platform : Platform
    mode : {"auto", "compiled", "map", "jit"}
        How batches are evaluated (see the module docstring).  ``auto`` uses
        ``compiled`` when a C compiler works and falls back to ``map`` with a warning.
    geometry : {"parameter", "constant"}
        ``parameter`` (default): the kernels take the geometry as the input ``p``
        (:func:`platform_parameters`) and are shared by every platform, compiled once;
        ``constant``: the platform's numbers are compiled into its own kernels (one
        build per geometry; the benchmark's baseline).  The same values either way,
        to rounding.
    """

    def __init__(self, platform: Platform, mode: str = "auto", geometry: str = "parameter"):
        if not isinstance(platform, Platform):
            raise TypeError(f"Kinematics(platform): expected a Platform, got "
                            f"{type(platform).__name__} {platform!r:.40}; e.g. "
                            "Kinematics(Platform.paper())")
        if not isinstance(mode, str) or mode not in ("auto", "compiled", "map", "jit"):
            raise input_error(f"'{mode}' is not one of auto, compiled, map, jit", key="mode")
        if not isinstance(geometry, str) or geometry not in GEOMETRY_BUILDS:
            raise input_error(f"'{geometry}' is not one of {', '.join(GEOMETRY_BUILDS)}",
                              key="geometry")
        self.platform = platform
        self.geometry = geometry
        if geometry == "parameter":
            if "ik" not in _SHARED:
                _SHARED["ik"] = _ik_functions(None)
            fns = _SHARED["ik"]
            #: the kernels' parameter input (platform_parameters), None when constant
            self._p = platform_parameters(platform)
            tag, shared = "sp_kin", 1
        else:
            fns = _ik_functions(platform)
            self._p = None
            tag, shared = "sp_kin_" + platform.geometry_fingerprint(), 0
        self._f_full, self._f_fast, self._fk = fns["sp_full"], fns["sp_legs_fast"], fns["sp_fk"]
        self._fk_maps: dict[int, ca.Function] = {}
        self._jit_maps: dict[tuple[str, int], tuple] = {}
        self._kernels = self._tick = None
        if mode in ("auto", "compiled"):
            from .cbuild import compile_kernels
            self._kernels = compile_kernels([self._f_fast, self._f_full], tag, shared=shared,
                                            vector_maths=("sp_legs_fast",))
            if self._kernels is None:
                if mode == "compiled":
                    raise RuntimeError("no working C compiler for mode='compiled'")
                from .cbuild import find_compiler
                why = ("no C compiler found" if find_compiler() is None else
                       "the compiled kernels are unavailable (see the warning above)")
                warnings.warn(f"stewart_plan: {why}; kinematics falls back to "
                              "CasADi map (several times slower)", RuntimeWarning, stacklevel=2)
                mode = "map"
            else:
                mode = "compiled"
                self._tick = TickKinematics(self._kernels["sp_full"], () if self._p is None
                                            else (self._p,), platform.radius_upper)
        self.mode = mode

    # ------------------------------------------------------------------ evaluation
    def _eval(self, fn: ca.Function, *arrays: np.ndarray, mode: str | None = None) -> list[np.ndarray]:
        """Evaluate a per-sample function over (N, n_i) arrays -> list of (N, m_j) (the
        parameters, when the geometry is one, go in as one row shared by all samples)."""
        mode = mode or self.mode
        n = arrays[0].shape[0]
        shared = () if self._p is None else (self._p,)
        if mode == "compiled" and self._kernels is not None:
            return self._kernels[fn.name()](*arrays, *shared)
        if mode == "jit":
            return self._eval_jit(fn, arrays)
        fm = fn.map(n)
        outs = fm(*[a.T for a in arrays], *shared)   # a (n_p, 1) input is broadcast
        if not isinstance(outs, (list, tuple)):
            outs = [outs]
        return [np.asarray(o).T.copy() for o in outs]

    def _eval_jit(self, fn: ca.Function, arrays) -> list[np.ndarray]:
        """CasADi JIT of ``fn.map(N)`` through ``Function.buffer``, zero copy: (N, n)
        C-contiguous arrays are the (n, N) column-major matrices the mapped function reads."""
        n = arrays[0].shape[0]
        key = (fn.name(), n)
        shared = [] if self._p is None else [len(arrays)]   # p: one column for all
        if key not in self._jit_maps:
            # C source and objects in the temporary folder (a killed process leaves them)
            opts = {"jit": True, "compiler": "shell", "jit_cleanup": True,
                    "jit_options": {"flags": ["-O3"], "verbose": False,
                                    "directory": tempfile.gettempdir() + os.sep}}
            xs = fn.sx_in()
            fj = ca.Function(fn.name() + "_jit", xs, fn.call(xs), opts)
            self._jit_maps[key] = fj.map(fn.name() + "_map", "serial", n, shared, [])
        mapped = self._jit_maps[key]
        buf, trigger = mapped.buffer()
        ins = [np.ascontiguousarray(a, dtype=np.float64)
               for a in (*arrays, *([] if self._p is None else [self._p]))]
        outs = [np.empty((n, fn.size1_out(j) * fn.size2_out(j))) for j in range(fn.n_out())]
        for i, a in enumerate(ins):
            buf.set_arg(i, memoryview(a))
        for j, o in enumerate(outs):
            buf.set_res(j, memoryview(o))
        trigger()
        return outs

    def legs(self, upper, lower=None, mode: str | None = None) -> LegStates:
        """Lengths, strokes, psi, gamma and tilt only: the fast path for long trajectories.

        ``upper`` and ``lower`` are (6,) or (N, 6) poses (m, rad); ``lower`` None
        means the base at rest at the origin.  The values are :meth:`inverse`'s to a few
        units of the last place (compiled: its sin, cos and asin are libmvec's).
        """
        single = np.ndim(upper) == 1 and (lower is None or np.ndim(lower) == 1)
        qU = _as_poses(upper, "upper")
        qB = _as_poses(np.zeros(6) if lower is None else lower, "lower")
        n = max(qU.shape[0], qB.shape[0])  # one pose against a trajectory broadcasts
        qU = _as_poses(qU, "upper", n)
        qB = _as_poses(qB, "lower", n)
        l, stroke, psi, gamma, tilt = self._eval(self._f_fast, qU, qB, mode=mode)
        out = LegStates(length=l, stroke=stroke, psi=psi, gamma=gamma, tilt=tilt)
        return _squeeze(out) if single else out

    def inverse(self, upper, lower=None, upper_rate=None, lower_rate=None,
                upper_acc=None, lower_acc=None) -> LegStates:
        """The generalized IK over a trajectory: every leg quantity and both Jacobians.

        Poses, rates (dq/dt of the pose vector: m/s, rad/s) and accelerations are
        (6,) or (N, 6); ``lower`` None = base at rest at the origin; absent rates
        are zero.  ``velocity``/``acceleration`` are returned when any rate is given.
        """
        single, n, arrs = pose_arguments(upper, lower, upper_rate, lower_rate, upper_acc,
                                         lower_acc)
        l, psi, gamma, tilt, v, a, e, JU, JB = self._eval(self._f_full, *arrs)
        has_rates = any(x is not None for x in (upper_rate, lower_rate, upper_acc, lower_acc))
        JU = JU.reshape(n, 6, 6).transpose(0, 2, 1)  # CasADi is column-major
        JB = JB.reshape(n, 6, 6).transpose(0, 2, 1)
        out = LegStates(
            length=l, stroke=l - self.platform.min_length, psi=psi, gamma=gamma, tilt=tilt,
            velocity=v if has_rates else None, acceleration=a if has_rates else None,
            unit=e.reshape(n, 6, 3), jacobian_upper=JU, jacobian_lower=JB,
            conditioning=self.conditioning_of(JU))
        return _squeeze(out) if single else out

    def conditioning_of(self, jacobian_upper: np.ndarray) -> np.ndarray:
        """Inverse condition number of J_U with rotations scaled by the upper radius."""
        from .files import float_array
        J = np.array(float_array(jacobian_upper, "jacobian_upper", "(..., 6, 6) Jacobians"),
                     copy=True)
        if J.ndim < 2 or J.shape[-2:] != (6, 6):
            raise input_error(f"expected (..., 6, 6) Jacobians, got shape {J.shape}",
                              key="jacobian_upper")
        return scaled_conditioning(J, self.platform.radius_upper)

    # ------------------------------------------------------------------ forward kinematics
    def forward(self, length, lower=None, guess=None, tol: float = 1e-10) -> np.ndarray:
        """Upper pose(s) from six leg lengths and the lower pose, by Newton (``rootfinder``).

        ``length`` is (6,) or (N, 6) in m; ``lower`` (6,)/(N, 6) or None (at rest);
        ``guess`` (6,)/(N, 6) defaults to the home pose on the moving base.  Raises
        :class:`SolverError` naming the first sample whose residual exceeds ``tol`` m.
        """
        if isinstance(tol, bool) or not isinstance(tol, (int, float, np.floating, np.integer)) \
                or not math.isfinite(tol) or tol <= 0:
            raise input_error(f"expected a positive finite tolerance in m, got {tol!r}",
                              key="tol")
        single = np.ndim(length) == 1
        L = _as_poses(length, "length")
        n = L.shape[0]
        qB = _as_poses(np.zeros(6) if lower is None else lower, "lower", n)
        if guess is None:
            home = self.platform.home_pose()
            g = home_on_base(home, qB)
        else:
            g = _as_poses(guess, "guess", n)
        if np.any(L <= 0):
            raise input_error("leg lengths must be positive", key="length")
        reach = 100 * (self.platform.min_length + self.platform.stroke)
        if np.any(L > reach):  # Newton would overflow on such lengths, not just fail
            raise input_error(f"leg lengths must be at most {reach:g} m (100 times the "
                              "longest leg)", key="length")
        p = np.hstack([L, qB] + ([] if self._p is None else
                                 [np.broadcast_to(self._p, (n, self._p.size))]))
        if n not in self._fk_maps:
            self._fk_maps[n] = self._fk.map(n)
        sol = np.asarray(self._fk_maps[n](g.T, p.T)).T.copy()
        res = np.full(n, np.inf)
        ok = np.all(np.isfinite(sol), axis=1)
        if np.any(ok):
            lchk = self.legs(sol[ok], qB[ok]).length
            res[ok] = np.max(np.abs(lchk - L[ok]), axis=1)
        bad = np.nonzero(~(res <= tol))[0]
        if bad.size:
            k = int(bad[0])
            raise SolverError(f"forward kinematics did not converge at sample {k} "
                              f"(leg-length residual {res[k]:.3g} m > {tol:g} m); "
                              "the lengths may be unreachable or the guess too far",
                              status="not_converged")
        return sol[0] if single else sol

    # ------------------------------------------------------------------ a control loop's
    def tick_inverse(self, upper, lower, upper_rate, lower_rate, upper_acc, lower_acc):
        """:meth:`inverse`'s length, psi, gamma, tilt, velocity and acceleration, (N, 6)
        each, of (N, 6) float arrays, without its checks of the arguments and its
        Jacobians' processing: a control loop's tick, on arrays it made itself (the
        checks took twice the kernel's own time)."""
        if self._tick is not None:
            return self._tick.inverse(upper, lower, upper_rate, lower_rate, upper_acc,
                                      lower_acc)
        arrs = [np.ascontiguousarray(a, dtype=np.float64)
                for a in (upper, lower, upper_rate, lower_rate, upper_acc, lower_acc)]
        return tuple(self._eval(self._f_full, *arrs)[:6])

    def tick_forward(self, length, guess, tol: float = 1e-10):
        """:meth:`forward` of leg lengths (6,) m on the base at rest, from ``guess`` (6,),
        with the pose's joint angles: (pose, psi, gamma, tilt, conditioning), or None
        where the Newton's leg-length residual exceeds ``tol`` m (a control loop's
        tick, on lengths it made itself: no checks; :mod:`.kinematics_tick`)."""
        if self._tick is not None:
            return self._tick.forward(length, guess, tol)
        L = np.asarray(length, dtype=np.float64).reshape(1, 6)
        z = np.zeros((1, 6))
        p = np.hstack([L, z] + ([] if self._p is None else [self._p.reshape(1, -1)]))
        if 1 not in self._fk_maps:
            self._fk_maps[1] = self._fk.map(1)
        q = np.asarray(self._fk_maps[1](np.asarray(guess, float).reshape(6, 1), p.T)).reshape(1, 6)
        if not np.all(np.isfinite(q)):
            return None
        l, psi, gamma, tilt, _, _, _, JU, _ = self._eval(self._f_full, q, z, z, z, z, z)
        if not np.max(np.abs(l - L)) <= tol:
            return None
        cond = self.conditioning_of(JU.reshape(6, 6).T)
        return q[0], psi[0], gamma[0], tilt[0], float(cond)

    @property
    def kernels(self) -> dict | None:
        """The compiled C kernels by function name (None in the CasADi modes); their
        ``threads`` attribute sets the OpenMP threads (the benchmark uses it)."""
        return self._kernels


def home_on_base(home: np.ndarray, qB: np.ndarray) -> np.ndarray:
    """The home pose (6,) carried along by base poses qB (N, 6): upper poses (N, 6) in
    {abs} (m, rad), rigidly fixed to the base as at rest (a good Newton start)."""
    from .rotations import rot_lower_np, euler_upper_from_matrix
    R = rot_lower_np(qB[:, 3:6])
    p = qB[:, :3] + np.einsum("nij,j->ni", R, home[:3])
    ang = euler_upper_from_matrix(R)
    return np.hstack([p, ang])


def _squeeze(s: LegStates) -> LegStates:
    kw = {}
    for name in LegStates.__dataclass_fields__:
        v = getattr(s, name)
        kw[name] = None if v is None else v[0]
    return LegStates(**kw)

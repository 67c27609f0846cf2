"""The constraint rows by name, and the compiled per-knot function that evaluates them.

:class:`RowTable` is the one table of row blocks (stroke length, psi, gamma, speed,
acceleration, cos_tilt, the singularity guard at every knot; the leg jerk at both ends
of every knot interval) that the bounds, the row selection, the Jacobian assembly, the
normalised violations and the start check all address rows through.
:class:`KnotModel` evaluates g(y, b) and dg/dy through kernels compiled once per joint
model: the geometry is their parameter input (:func:`~stewart_plan.kinematics.platform_parameters`),
so every platform shares them.  The problem these rows constrain is stated in
:mod:`stewart_plan.planner.transcription`.
"""
from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..cbuild import compile_kernels
from ..geometry import DEG, Platform
from ..kinematics import (GEOMETRY_BUILDS, N_PARAMETERS, platform_parameters,
                          rate_expressions)
from .force_rows import (FORCE_BLOCKS, TOTAL_POWER_SMOOTHING, dynamics_vector, force_blocks,
                         force_limits, force_row_expressions, force_value_function,
                         n_dynamics_parameters)
from .options import GRAVITY, PlannerOptions

__all__ = ["RowBlock", "RowTable", "KnotModel", "knot_model", "use_knot_model", "JERK_ENDS", "KNOT_CP", "ROW_CP", "row_windows",
           "ROW_WIDTH", "Y_POSE", "Y_RATE", "Y_ACC"]

#: columns of a knot state y = (q, q', q'') (18)
Y_POSE, Y_RATE, Y_ACC = slice(0, 6), slice(6, 12), slice(12, 18)

#: Leg jerk at the start (row 0) and end (row 1) of a knot interval [t_k, t_k + h], from
#: the quintic Hermite through the knot states (l, v, a)_k and (l, v, a)_k+1:
#: coefficients on (l_k, v_k, a_k, l_k+1, v_k+1, a_k+1) times (h^-3, h^-2, h^-1, ...).
JERK_ENDS = np.array([[-60.0, -36.0, -9.0, 60.0, -24.0, 3.0],
                      [-60.0, -24.0, -3.0, 60.0, -36.0, 9.0]])

#: control points a knot row depends on (the cubic basis) ...
KNOT_CP = 4
#: ... and a jerk row (knots k and k+1, which may lie in consecutive control intervals)
ROW_CP = KNOT_CP + 1
#: columns of the constraint Jacobian one row can touch: ROW_CP control points x 6 DOFs.
#: The banded QP stores each row as this many consecutive columns, and its Hessian band
#: must be at least this wide.
ROW_WIDTH = ROW_CP * 6


def row_windows(m: int, nx: int, rows: np.ndarray, cols: np.ndarray, vals: np.ndarray):
    """Rows given as triplets (row in 0..m-1, column, value) in the banded QP's form:
    each row's first column c0 (m,) and its ROW_WIDTH values from there (m, ROW_WIDTH),
    the window moved left where it would run past the last of the ``nx`` columns."""
    c0 = np.full(m, nx, dtype=np.int64)
    np.minimum.at(c0, rows, cols)
    width = min(ROW_WIDTH, nx)          # a window with fewer variables than a row
    c0 = np.minimum(c0, nx - width)     # the last rows' window fits
    Ar = np.zeros((m, width))
    Ar[rows, cols - c0[rows]] = vals
    return c0, Ar


@dataclass(frozen=True)
class RowBlock:
    """One named block of constraint rows: columns ``cols`` of the knot rows (K, n_knot),
    or, with ``interval``, of the knot-interval rows (K-1, n_interval).

    ``lower_only``: a one-sided row (only ``g >= lo``; its ideal value is 1).
    ``label``/``unit``/``factor``: how messages name it and scale it from SI;
    ``limit_keys``: the platform-file keys that set its limit (for messages)."""

    name: str
    start: int
    size: int
    lower_only: bool = False
    interval: bool = False
    label: str = ""
    unit: str = ""
    factor: float = 1.0
    limit_keys: str = ""

    @property
    def cols(self) -> slice:
        return slice(self.start, self.start + self.size)


class RowTable:
    """The constraint rows by name: every block of the module docstring's table.

    Knot rows: the IK outputs (length, psi, gamma, speed, accel and, under the hardware
    joint model, cos_tilt; 6 each), the force blocks ``forces`` (of
    :data:`~.force_rows.FORCE_BLOCKS`: force 6, leg_power 6, total_power 1; those the
    platform limits), then the singularity guard (1) and, with ``between``
    (:func:`~.between_rows.between_knot_rows`), the turn speed rows (turn_up, turn_down;
    6 each) and the helper column length_off (6); interval rows: the leg jerk at the
    start (jerk_start) and end (jerk_end) of each knot interval and, with ``between``,
    the leg's length and speed at its middle (length_mid, speed_mid), its acceleration
    at a quarter, the middle and three quarters of it (accel_q1, accel_mid, accel_q3)
    and its jerk at the middle (jerk_mid)."""

    #: the interval rows of the between-knot rows, in order (after jerk_start, jerk_end)
    BETWEEN_INTERVAL = ("length_mid", "speed_mid", "accel_q1", "accel_mid", "accel_q3",
                        "jerk_mid")
    #: knot columns that only carry the terms of between-knot interval rows (never rows of
    #: their own: no bounds, never selected): the length from mid-stroke
    HELPERS = ("length_off",)

    IK_BLOCKS = ("length", "psi", "gamma", "speed", "accel", "cos_tilt")
    FORCE_SIZES = {"force": 6, "leg_power": 6, "total_power": 1}
    _UNITS = {"length": ("stroke", "mm", 1e3), "psi": ("psi", "deg", 1 / DEG),
              "gamma": ("gamma", "deg", 1 / DEG), "speed": ("speed", "mm/s", 1e3),
              "accel": ("acceleration", "mm/s^2", 1e3), "cos_tilt": ("cos(tilt)", "", 1.0),
              "singularity": ("conditioning", "", 1.0),
              "turn_up": ("1 - turn speed / max_speed", "", 1.0),
              "turn_down": ("1 + turn speed / max_speed", "", 1.0),
              "jerk_start": ("jerk", "mm/s^3", 1e3), "jerk_end": ("jerk", "mm/s^3", 1e3),
              "speed_mid": ("mid-interval speed x jerk limit / speed limit", "mm/s^3", 1e3),
              "length_mid": ("mid-interval stroke x jerk limit / half the stroke", "mm/s^3",
                             1e3),
              "length_off": ("length from mid-stroke", "mm", 1e3),
              "accel_q1": ("acceleration x jerk limit / acceleration limit", "mm/s^3", 1e3),
              "accel_mid": ("acceleration x jerk limit / acceleration limit", "mm/s^3", 1e3),
              "accel_q3": ("acceleration x jerk limit / acceleration limit", "mm/s^3", 1e3),
              "jerk_mid": ("jerk", "mm/s^3", 1e3),
              "force": ("force", "N", 1.0), "leg_power": ("leg power", "W", 1.0),
              "total_power": ("total power", "W", 1.0)}
    _LIMIT_KEYS = {"length": "the stroke: [platform] min_length_mm, stroke_mm",
                   "speed": "speed limit: [platform] max_speed_mm_s",
                   "accel": "acceleration limit: [platform] max_accel_mm_s2",
                   "cos_tilt": "joint limits: [platform] spherical_limit_deg",
                   "singularity": "singularity guard: [platform] min_conditioning",
                   "turn_up": "speed limit: [platform] max_speed_mm_s, max_jerk_mm_s3",
                   "turn_down": "speed limit: [platform] max_speed_mm_s, max_jerk_mm_s3",
                   "jerk_start": "jerk limit: [platform] max_jerk_mm_s3",
                   "jerk_end": "jerk limit: [platform] max_jerk_mm_s3",
                   "speed_mid": "speed limit: [platform] max_speed_mm_s",
                   "length_mid": "the stroke: [platform] min_length_mm, stroke_mm",
                   "length_off": "",
                   "accel_q1": "acceleration limit: [platform] max_accel_mm_s2",
                   "accel_mid": "acceleration limit: [platform] max_accel_mm_s2",
                   "accel_q3": "acceleration limit: [platform] max_accel_mm_s2",
                   "jerk_mid": "jerk limit: [platform] max_jerk_mm_s3",
                   "force": "force limits: [platform] max_push_force_N, max_pull_force_N",
                   "leg_power": "leg power limit: [platform] max_leg_power_W",
                   "total_power": "total power limit: [platform] max_total_power_W"}

    def __init__(self, tilt: bool, between: bool = False, forces: tuple[str, ...] = ()):
        # psi and gamma: the paper model's joint limit, or the hardware model's universal one
        joint = "universal_limit_deg" if tilt else "joint_limit_deg"
        self._limit_keys = dict(self._LIMIT_KEYS, psi=f"joint limits: [platform] {joint}",
                                gamma=f"joint limits: [platform] {joint}")
        self.ik = [n for n in self.IK_BLOCKS if tilt or n != "cos_tilt"]
        blocks = [self._block(n, 6 * i, 6) for i, n in enumerate(self.ik)]
        self.n_ik = 6 * len(self.ik)          # rows from the compiled IK function ...
        self.forces = tuple(n for n in FORCE_BLOCKS if n in forces)
        for n in self.forces:                 # ... and its force rows
            blocks.append(self._block(n, self.n_ik, self.FORCE_SIZES[n]))
            self.n_ik += self.FORCE_SIZES[n]
        blocks.append(self._block("singularity", self.n_ik, 1, lower_only=True))
        self.n_knot = self.n_ik + 1
        #: the rows that keep the limits between the knots (:mod:`.between_rows`): the
        #: turn speed rows follow the singularity guard (computed from the speed and
        #: acceleration rows, :func:`~.between_rows.with_between_rows`)
        self.between = bool(between)
        if self.between:
            blocks += [self._block("turn_up", self.n_knot, 6, lower_only=True),
                       self._block("turn_down", self.n_knot + 6, 6, lower_only=True)]
            self.n_knot += 12
            for name in self.HELPERS:
                blocks.append(self._block(name, self.n_knot, 6))
                self.n_knot += 6
        blocks += [self._block("jerk_start", 0, 6, interval=True),
                   self._block("jerk_end", 6, 6, interval=True)]
        self.n_interval = 12
        if self.between:
            # stored scaled to the jerk rows' bounds (between_rows.between_coefficients)
            for name in self.BETWEEN_INTERVAL:
                blocks.append(self._block(name, self.n_interval, 6, interval=True))
                self.n_interval += 6
        self.blocks = {b.name: b for b in blocks}

    def _block(self, name, start, size, lower_only=None, interval=False) -> RowBlock:
        label, unit, f = self._UNITS[name]
        lower = name == "cos_tilt" if lower_only is None else lower_only
        return RowBlock(name, start, size, lower, interval, label, unit, f,
                        self._limit_keys[name])

    def __getitem__(self, name: str) -> RowBlock:
        return self.blocks[name]

    def __contains__(self, name: str) -> bool:
        return name in self.blocks

    def knot_blocks(self) -> list[RowBlock]:
        return [b for b in self.blocks.values() if not b.interval]

    def block_of(self, col: int, interval: bool = False) -> RowBlock:
        """The block holding column ``col`` of the knot (or interval) rows."""
        for b in self.blocks.values():
            if b.interval == interval and b.start <= col < b.start + b.size:
                return b
        raise IndexError(col)

    def in_file_units(self, col: int, values, min_length: float) -> tuple[str, list, str]:
        """Knot row ``col``'s name ("leg 3 psi"), ``values`` (SI) in file units, its unit."""
        b = self.block_of(col)
        off = min_length if b.name == "length" else 0.0
        name = (f"leg {col - b.start + 1} " if b.size > 1 else "") + b.label
        return name, [(v - off) * b.factor for v in values], b.unit

    @staticmethod
    def limits(name: str, p: Platform, o: PlannerOptions) -> tuple[float, float, float]:
        """(lo, hi, scale) of one row of block ``name`` with the margins of ``o``."""
        m_ang = o.joint_margin
        if name == "length":
            return p.min_length + o.stroke_margin, p.max_length - o.stroke_margin, p.stroke
        if name in ("psi", "gamma"):
            lim = p.psi_limit - m_ang
            return -lim, lim, p.psi_limit
        if name == "speed":
            lim = p.max_speed * (1 - o.speed_margin)
            return -lim, lim, p.max_speed
        if name == "accel":
            lim = p.max_accel * (1 - o.accel_margin)
            return -lim, lim, p.max_accel
        if name == "cos_tilt":
            return math.cos(p.tilt_limit - m_ang), 1.0 + 1.0, 1.0
        if name == "singularity":
            cmin = p.min_conditioning * (1 + o.singularity_margin)
            return cmin, 1e20, max(cmin, 1e-3)
        if name in RowTable.HELPERS:
            return -1e20, 1e20, p.stroke
        if name in ("turn_up", "turn_down"):
            # 1 -+ (v +- a^2 / 2 j_max) / v_max >= mu_v: |v| + a^2 / 2 j_max <= (1 - mu_v) v_max
            return o.speed_margin, 1e20, 1.0
        if name in ("jerk_start", "jerk_end"):
            lim = p.max_jerk * (1 - o.jerk_margin)
            return -lim, lim, p.max_jerk
        if name in FORCE_BLOCKS:
            return force_bounds(name, force_limits(p), o)
        raise KeyError(name)

    def knot_bounds(self, p: Platform, o: PlannerOptions, ik_only: bool = False):
        """(lo, hi, scale) (n_knot,) of the knot rows, or (n_ik,) of the IK rows only."""
        lo, hi, sc = (np.empty(self.n_knot) for _ in range(3))
        for b in self.knot_blocks():
            lo[b.cols], hi[b.cols], sc[b.cols] = self.limits(b.name, p, o)
        n = self.n_ik if ik_only else self.n_knot
        return lo[:n], hi[:n], sc[:n]


def force_bounds(name: str, lim: dict, o: PlannerOptions) -> tuple[float, float, float]:
    """(lo, hi, scale) of a force block's rows (:mod:`.force_rows`) with the margins of
    ``o``; an absent push or pull limit is an infinite bound."""
    if name == "force":
        push, pull = lim["push"], lim["pull"]
        f = 1 - o.force_margin
        hi = 1e20 if push is None else push * f
        lo = -1e20 if pull is None else -pull * f
        return lo, hi, max(v for v in (push, pull) if v is not None)
    P = lim[name]
    return -P * (1 - o.power_margin), P * (1 - o.power_margin), P


def _knot_functions(rows: RowTable, platform: Platform | None) -> list[ca.Function]:
    """``sp_knot_g`` (g and dg/dy), ``sp_knot_ju`` (J_U) and ``sp_knot_v`` (g) of the knot
    rows ``rows``: functions of (y, b, p) with the geometry the parameters ``p``
    (``platform`` None), or of (y, b) with the platform's numbers as constants.  Their
    force rows read zero (:class:`KnotModel` fills them); with force rows a fourth,
    ``sp_knot_fj``, their Jacobian, of (y, b, p, pd) or (y, b, pd), ``pd`` the dynamics
    parameters and the total power's smoothing
    (:func:`~.force_rows.force_row_expressions`)."""
    y = ca.SX.sym("y", 18)
    b = ca.SX.sym("b", 18)
    p = ca.SX.sym("p", N_PARAMETERS) if platform is None else None
    tail = [p] if platform is None else []
    ex = rate_expressions(p if platform is None else platform, y[Y_POSE], b[Y_POSE],
                          y[Y_RATE], b[Y_RATE], y[Y_ACC], b[Y_ACC])
    expr = {"length": "length", "psi": "psi", "gamma": "gamma", "speed": "velocity",
            "accel": "acceleration", "cos_tilt": "cos_tilt"}
    g = ca.vertcat(*[ex[expr[n]] for n in rows.ik])
    J = ca.jacobian(g, y)
    jf = None
    if rows.forces:
        # The force rows' values come from a kernel of the inverse dynamics
        # (KnotModel.force_values); their Jacobian (3x the operations of every other
        # row's) from a kernel of its own, compiled when first needed and evaluated only
        # at the knots where a force row comes near its limit (KnotModel.__call__).
        # Here they are zero rows.
        pd = ca.SX.sym("pd", n_dynamics_parameters() + 1)
        geo = p if platform is None else platform
        V = rows["speed"].cols
        _, jacs = force_row_expressions(rows.forces, geo, pd, y, b, g[V], J[V, :])
        Jf = ca.vertcat(*jacs)
        nf = Jf.size1()
        g, J = ca.vertcat(g, ca.DM.zeros(nf, 1)), ca.vertcat(J, ca.DM.zeros(nf, 18))
        jf = ca.Function("sp_knot_fj", [y, b] + tail + [pd],
                         [ca.cse(ca.densify(ca.reshape(Jf.T, nf * 18, 1)))])
    # a spare row (zeros) for the singularity guard, and the Jacobian row-major per
    # knot, so numpy gets (K, n_knot, 18) without a copy
    g1 = ca.vertcat(g, 0)
    J1 = ca.vertcat(J, ca.DM.zeros(1, 18))
    n = rows.n_knot
    f = ca.Function("sp_knot_g", [y, b] + tail,
                    [ca.densify(g1), ca.densify(ca.reshape(J1.T, n * 18, 1))])
    # d(length)/d(upper pose) alone, row-major: the singularity guard's finite
    # differences need only it (the whole knot model there cost 7x as much)
    JL = ca.jacobian(ex["length"], y[Y_POSE])
    f_ju = ca.Function("sp_knot_ju", [y, b] + tail, [ca.densify(ca.reshape(JL.T, 36, 1))])
    # the rows' values alone: line-search trials and screens need no Jacobian
    # (it is 18x the values and most of their cost)
    f_v = ca.Function("sp_knot_v", [y, b] + tail, [ca.densify(g1)])
    return [f, f_ju, f_v] + ([jf] if jf is not None else [])


#: the share of its limit above which a force row's Jacobian is computed
FORCE_NEAR = 0.25


def force_values_kernel():
    """The force rows' compiled kernel (:func:`~.force_rows.force_value_function`) or None."""
    ker = compile_kernels([force_value_function()], "sp_force_rows", shared=2)
    return None if ker is None else ker["sp_force_rows"]

#: the geometry-free knot functions by joint model ("h" with the tilt rows, "p"
#: without), built once per process
_SHARED: dict[str, list[ca.Function]] = {}


class KnotModel:
    """Per-knot constraint function g(y, b) and its Jacobian dg/dy, compiled once.

    y = (q_U, dq_U, ddq_U) (18), b = (q_B, dq_B, ddq_B) (18).  g (n_knot,) holds the
    knot rows of :class:`RowTable` ``rows``; the singularity guard's slot is filled in
    numpy (:meth:`Transcription.evaluate`).  ``geometry`` as in
    :class:`~stewart_plan.kinematics.Kinematics`: ``parameter`` (default) evaluates the
    kernels shared by every platform of the joint model at this platform's parameters
    ``p``; ``constant`` compiles the platform's numbers into kernels of its own (the
    benchmark's baseline).  ``payload``: the :class:`~stewart_plan.dynamics.Payload`
    the legs carry (None: their own masses alone) and ``gravity`` (m/s^2), for the
    force rows (:mod:`.force_rows`); ``forces`` False: none, whatever the limits."""

    def __init__(self, platform: Platform, geometry: str = "parameter", payload=None,
                 gravity: float = GRAVITY, forces: bool = True):
        if geometry not in GEOMETRY_BUILDS:
            raise ValueError(f"geometry: '{geometry}' is not one of {', '.join(GEOMETRY_BUILDS)}")
        self.platform = platform
        self.geometry = geometry
        self.payload, self.gravity = payload, float(gravity)
        forces = force_blocks(platform, payload) if forces else ()
        self.rows = RowTable(platform.tilt_limit is not None, forces=forces)
        self.ng = self.rows.n_ik
        shape = "h" if platform.tilt_limit is not None else "p"
        if forces:      # the force rows' kernels: one per joint model and set of blocks
            shape += "_" + "".join(n[0] for n in self.rows.forces)
        if geometry == "parameter":
            if shape not in _SHARED:
                _SHARED[shape] = _knot_functions(self.rows, None)
            fns = _SHARED[shape]
            #: the parameters ``p`` the kernels read (None: the geometry is constant)
            self.p = platform_parameters(platform)
            tag, shared = "sp_plan_" + shape, 1
        else:
            fns = _knot_functions(self.rows, platform)
            self.p = None
            tag, shared = "sp_plan_" + platform.geometry_fingerprint() + shape, 0
        self.f, self.f_ju, self.f_v = fns[:3]
        #: the force rows' Jacobian (None without force rows)
        self.f_fj = fns[3] if len(fns) > 3 else None
        self._tail = () if self.p is None else (self.p,)
        ker = compile_kernels(list(fns[:3]), tag, shared=shared)
        self.kernel = None if ker is None else ker["sp_knot_g"]
        self.kernel_ju = None if ker is None else ker["sp_knot_ju"]
        self.kernel_v = None if ker is None else ker["sp_knot_v"]
        self._fj_build = (tag + "_fj", shared + 1, ker is not None)
        self._kernel_fj = None
        if forces:
            lim = force_limits(platform)
            eps = TOTAL_POWER_SMOOTHING * (lim["total_power"] or 0.0)
            #: the dynamics parameters the force rows read (and the smoothing, W)
            self.pd = np.append(dynamics_vector(platform, payload, gravity), eps)
            self._dyn = force_values_kernel()
            self._geo = platform_parameters(platform)
            self._eps = eps
            cols = [self.rows[n].cols for n in self.rows.forces]
            #: the force rows' columns (contiguous)
            self.force_cols = slice(cols[0].start, cols[-1].stop)
            lo, hi, _ = self.rows.knot_bounds(platform, PlannerOptions().scaled_margins(0.0))
            lo, hi = lo[self.force_cols], hi[self.force_cols]
            # 1 / each side's limit (0 where a side has none): see force_share
            self._share_hi = np.where(hi < 1e20, 1.0 / hi, 0.0)
            self._share_lo = np.where(lo > -1e20, 1.0 / lo, 0.0)
        self._maps: dict[tuple, ca.Function] = {}

    def __call__(self, Y: np.ndarray, B: np.ndarray, force_knots: np.ndarray | None = None,
                 force_only: np.ndarray | None = None, forces: np.ndarray | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
        """g (K, n_knot) and dg/dy (K, n_knot, 18) over all knots (the singularity
        guard's column zero).

        The force rows' Jacobian is computed only at the knots where a force row uses
        more than ``FORCE_NEAR`` of its limit, and at those of ``force_knots`` (K,)
        (e.g. where the caller holds force rows); elsewhere it reads zero.  Every
        selection threshold lies above FORCE_NEAR, and a row that a step brings nearer
        gets its Jacobian at the next point: the QPs see the exact Jacobian of every
        force row that can become active.  ``force_only`` (K,): at those knots alone
        (a caller that selects no force row elsewhere).  ``forces`` (K, n_force): the
        force rows' values at these states when the caller has them (:meth:`values`' own
        numbers), not computed again."""
        n = Y.shape[0]
        if self.kernel is not None:
            g, J = self.kernel(Y, B, *self._tail)
        else:
            g, J = (np.asarray(a).T for a in self._mapped(self.f, n)(Y.T, B.T, *self._tail))
        J = J.reshape(n, self.rows.n_knot, 18)
        if self.f_fj is not None:
            fc = self.force_cols
            if forces is None:
                self.force_values(Y, B, g)
            else:
                g[:, fc] = forces
            near = self.force_share(g) > FORCE_NEAR
            if force_knots is not None:
                near |= force_knots
            if force_only is not None:
                near &= force_only
            idx = np.flatnonzero(near)
            if idx.size:
                J[idx, fc, :] = self.force_jacobian(Y[idx], B[idx])
        return g, J

    def force_share(self, g: np.ndarray) -> np.ndarray:
        """(K,) the largest share of its limit any force row of knot rows ``g`` (K,
        n_knot) uses, each side against its own limit (a push against the push limit, a
        pull against the pull limit); 1 at a limit."""
        f = g[:, self.force_cols]
        return np.max(np.maximum(f * self._share_hi, f * self._share_lo), axis=1)

    def force_jacobian(self, Y: np.ndarray, B: np.ndarray) -> np.ndarray:
        """d(force rows)/dy (N, n_force, 18) at upper states Y (N, 18) over B (N, 18)."""
        n, nf = Y.shape[0], self.force_cols.stop - self.force_cols.start
        tag, shared, compiled = self._fj_build
        if self._kernel_fj is None and compiled:
            # 26,000 operations: about 20 s to build at the default optimisation, then
            # 1 us a knot (it runs only at the knots near a force limit)
            ker = compile_kernels([self.f_fj], tag, shared=shared)
            self._kernel_fj = False if ker is None else ker["sp_knot_fj"]
        if self._kernel_fj:
            (J,) = self._kernel_fj(np.ascontiguousarray(Y), np.ascontiguousarray(B),
                                   *self._tail, self.pd)
        else:
            J = np.asarray(self._mapped(self.f_fj, n)(Y.T, B.T, *self._tail, self.pd)).T
        return J.reshape(n, nf, 18)

    def force_values(self, Y: np.ndarray, B: np.ndarray, g: np.ndarray) -> None:
        """Fill the force rows of knot rows ``g`` (K, n_knot) at upper states Y (K, 18)
        over base states B (K, 18): the forces of the inverse dynamics
        (:func:`~.force_rows.force_value_function`), the powers with the speed rows of
        ``g``, the total power's smooth sum (:mod:`.force_rows`)."""
        if self._dyn is not None:
            (F,) = self._dyn(Y, B, self._geo, self.pd[:-1])
        else:
            F = np.asarray(self._mapped(force_value_function(), Y.shape[0])(
                Y.T, B.T, self._geo, self.pd[:-1])).T
        rows = self.rows
        P = F * g[:, rows["speed"].cols]
        for name in rows.forces:
            c = rows[name].cols
            if name == "force":
                g[:, c] = F
            elif name == "leg_power":
                g[:, c] = P
            else:
                g[:, c.start] = np.sum(0.5 * (P + np.sqrt(P * P + self._eps ** 2)), axis=1)

    def values(self, Y: np.ndarray, B: np.ndarray) -> np.ndarray:
        """g (K, n_knot) of :meth:`__call__` without the Jacobian (the same numbers)."""
        if self.kernel_v is not None:
            (g,) = self.kernel_v(Y, B, *self._tail)
        else:
            g = np.asarray(self._mapped(self.f_v, Y.shape[0])(Y.T, B.T, *self._tail)).T
        if self.f_fj is not None:
            self.force_values(Y, B, g)
        return g

    def length_jacobian(self, Y: np.ndarray, B: np.ndarray) -> np.ndarray:
        """J_U = d(length)/d(upper pose) (K, 6, 6) at upper states Y (K, 18) over base
        states B (K, 18): the length rows' pose columns of :meth:`__call__`'s Jacobian."""
        n = Y.shape[0]
        if self.kernel_ju is not None:
            (J,) = self.kernel_ju(Y, B, *self._tail)
        else:
            J = np.asarray(self._mapped(self.f_ju, n)(Y.T, B.T, *self._tail)).T
        return J.reshape(n, 6, 6)

    def _mapped(self, f: ca.Function, n: int) -> ca.Function:
        """``f`` mapped over n samples (the fallback without a C compiler; ``p``, one
        column, is broadcast)."""
        if (f.name(), n) not in self._maps:
            self._maps[f.name(), n] = f.map(n)
        return self._maps[f.name(), n]

    def soft_conditioning(self, JU: np.ndarray) -> np.ndarray:
        """A smooth lower bound (N,) of the inverse condition number of J_U (N, 6, 6).

        With M = J^T J (rotations scaled by r_U) and p = 4, ``(tr M^-p)^(-1/2p) / (tr M^p)^(1/2p)``
        is a soft min over soft max of the singular values: differentiable wherever
        J_U is invertible (sigma_min / sigma_max is not where singular values repeat,
        as they do on a symmetric hexapod) and never above it, so keeping it above the
        guard keeps the guard (conservative by at most 6^(1/p)).
        """
        lib = _conditioning_lib()
        if lib is not None:
            JU = np.ascontiguousarray(JU, dtype=float)
            n = int(np.prod(JU.shape[:-2], dtype=np.int64))
            out = np.empty(JU.shape[:-2])
            lib.soft_conditioning(n, JU.ctypes.data, float(self.platform.radius_upper),
                                  out.ctypes.data)
            return out
        return self.soft_conditioning_numpy(JU)

    def soft_conditioning_numpy(self, JU: np.ndarray) -> np.ndarray:
        """:meth:`soft_conditioning` in numpy (the fallback without a C compiler)."""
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

    def true_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounds (n_ik,) of the IK rows without margins (what 'feasible' means)."""
        return self.rows.knot_bounds(self.platform, PlannerOptions().scaled_margins(0.0),
                                     ik_only=True)[:2]


_model_cache: dict[str, KnotModel] = {}


def _conditioning_lib():
    """The compiled soft conditioning (``_conditioning.c``), or None without a compiler."""
    import ctypes
    from ..cbuild import package_library
    return package_library("_conditioning.c", "sp_conditioning", {
        "soft_conditioning": ([ctypes.c_int64, ctypes.c_void_p, ctypes.c_double,
                               ctypes.c_void_p], None)})


def _model_key(platform: Platform, payload, gravity: float, forces: bool = True) -> str:
    key = platform.fingerprint() + platform.joint_model
    if forces and force_blocks(platform, payload):
        key += "/" + dynamics_vector(platform, payload, gravity).tobytes().hex()
    return key


def planning_model(platform: Platform, opts: PlannerOptions) -> KnotModel:
    """The :class:`KnotModel` the planner uses under ``opts``: its payload and gravity,
    with force rows unless ``opts.force_rows`` is False."""
    if not opts.force_rows:
        return knot_model(platform, forces=False)
    return knot_model(platform, opts.payload, opts.gravity)


def knot_model(platform: Platform, payload=None, gravity: float = GRAVITY,
               forces: bool = True) -> KnotModel:
    """The :class:`KnotModel` of a platform carrying ``payload`` (one per platform,
    joint model and payload; the compiled kernels are one per joint model and set of
    force blocks)."""
    key = _model_key(platform, payload, gravity, forces)
    if key not in _model_cache:
        _model_cache[key] = KnotModel(platform, payload=payload, gravity=gravity,
                                      forces=forces)
    return _model_cache[key]


@contextmanager
def use_knot_model(model: KnotModel):
    """Within the block, :func:`knot_model` of ``model.platform`` is ``model`` (the
    benchmark plans with the geometry-constant build this way); the model before is
    back after it."""
    key = _model_key(model.platform, model.payload, model.gravity,
                     bool(model.rows.forces))
    before = _model_cache.get(key)
    _model_cache[key] = model
    try:
        yield model
    finally:
        if before is None:
            _model_cache.pop(key, None)
        else:
            _model_cache[key] = before

"""Workspace analysis: limit masks, vertical range, compensation envelope, reachable regions.

Everything here is numbers from :meth:`Kinematics.legs` / :meth:`Kinematics.inverse`
evaluated over whole batches (grids, or many rays bisected at once); there are no
Python loops over samples.

Limits (docs/design.md §1, §6), per leg ``i`` (0..5 in arrays):

* ``stroke_min`` / ``stroke_max``: ``0 <= D_i <= stroke``;
* ``psi`` / ``gamma``: universal-joint angles within the joint model's bound;
* ``tilt``: spherical-joint tilt within ``spherical_limit`` (``hardware`` model only);
* ``singularity`` (per pose, not per leg): ``conditioning >= platform.min_conditioning``.

The joint model only changes which bounds apply, not the leg geometry, so one
:class:`Kinematics` serves both models: pass ``joint_model="paper"|"hardware"``
(``None`` = the platform's own model).

Units: the library functions take and return SI (m, rad); :func:`workspace_report`
returns the file units of docs/design.md §6 (mm, deg).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .errors import input_error
from .geometry import DEG, JOINT_MODELS, Platform
from .kinematics import Kinematics, LegStates
from .rotations import euler_upper_from_matrix

__all__ = [
    "DOFS", "LIMITS", "limit_masks", "leg_feasible_mask", "feasible_mask", "first_boundary",
    "vertical_range", "compensation_limit", "compensation_envelope", "XYRegion", "xy_region",
    "OrientationRegion", "orientation_workspace", "max_tilt", "binding_limits",
    "workspace_report",
]

#: pose components, in the order of a pose vector
DOFS = ("x", "y", "z", "rx", "ry", "rz")
#: per-leg limits, in the order masks and reports list them
LIMITS = ("stroke_min", "stroke_max", "psi", "gamma", "tilt")


# --------------------------------------------------------------------------- masks

def _limits_platform(kin: Kinematics, joint_model: str | None) -> Platform:
    p = kin.platform
    if joint_model is None or joint_model == p.joint_model:
        return p
    if joint_model not in JOINT_MODELS:
        raise input_error(f"'{joint_model}' is not one of: {', '.join(JOINT_MODELS)}",
                          key="joint_model")
    return p.with_joint_model(joint_model)


def _states(kin: Kinematics, upper, lower, singularity: bool) -> LegStates:
    """Batch leg states, (N, 6) arrays even for a single pose."""
    up = np.atleast_2d(np.asarray(upper, float))
    lo = None if lower is None else np.atleast_2d(np.asarray(lower, float))
    return kin.inverse(up, lo) if singularity else kin.legs(up, lo)


def _masks_from_states(p: Platform, s: LegStates, singularity: bool) -> dict[str, np.ndarray]:
    out = {
        "stroke_min": s.stroke >= 0.0,
        "stroke_max": s.stroke <= p.stroke,
        "psi": np.abs(s.psi) <= p.psi_limit,
        "gamma": np.abs(s.gamma) <= p.gamma_limit,
        "tilt": (np.ones_like(s.stroke, dtype=bool) if p.tilt_limit is None
                 else s.tilt <= p.tilt_limit),
    }
    if singularity:
        out["singularity"] = s.conditioning >= p.min_conditioning
    return out


def _margins_from_states(p: Platform, s: LegStates) -> tuple[np.ndarray, np.ndarray]:
    """Normalised margins: (N, 6) per leg (min over its limits) and (N,) conditioning.

    Each limit's margin is divided by its bound (stroke by ``stroke``), so 0 is the
    limit, 1 the far side of the range; a leg keeps all limits iff its margin >= 0.
    Continuous in the pose, which makes contour lines of regions smooth.
    """
    parts = [s.stroke / p.stroke, (p.stroke - s.stroke) / p.stroke,
             (p.psi_limit - np.abs(s.psi)) / p.psi_limit,
             (p.gamma_limit - np.abs(s.gamma)) / p.gamma_limit]
    if p.tilt_limit is not None:
        parts.append((p.tilt_limit - s.tilt) / p.tilt_limit)
    leg = np.minimum.reduce(parts)
    c = s.conditioning
    cond = (c - p.min_conditioning) / p.min_conditioning if p.min_conditioning > 0 else c
    return leg, cond


def limit_masks(kin: Kinematics, upper, lower=None, joint_model: str | None = None,
                singularity: bool = False) -> dict[str, np.ndarray]:
    """Which leg keeps which limit, for a batch of pose pairs.

    ``upper``, ``lower``: (N, 6) or (6,) poses in {abs} (m, rad); ``lower`` None = base
    at rest.  Returns ``{limit: (N, 6) bool}`` for each name in :data:`LIMITS` (True =
    the leg keeps that limit; ``tilt`` is all True under the ``paper`` model), plus
    ``"singularity": (N,) bool`` when ``singularity`` is set (uses ``kin.inverse``,
    several times slower than ``kin.legs``).
    """
    p = _limits_platform(kin, joint_model)
    return _masks_from_states(p, _states(kin, upper, lower, singularity), singularity)


def leg_feasible_mask(kin: Kinematics, upper, lower=None,
                      joint_model: str | None = None) -> np.ndarray:
    """(N, 6) bool: leg i keeps every one of its limits (stroke, psi, gamma, tilt)."""
    m = limit_masks(kin, upper, lower, joint_model)
    return np.logical_and.reduce([m[k] for k in LIMITS])


def feasible_mask(kin: Kinematics, upper, lower=None, joint_model: str | None = None,
                  singularity: bool = False) -> np.ndarray:
    """(N,) bool: every leg keeps every limit (and J_U is well conditioned if asked)."""
    m = limit_masks(kin, upper, lower, joint_model, singularity)
    ok = np.logical_and.reduce([m[k] for k in LIMITS]).all(axis=1)
    if singularity:
        ok &= m["singularity"]
    return ok


def binding_limits(masks: dict[str, np.ndarray]) -> list[list[dict]]:
    """For each pose of a batch, the limits it breaks: ``[{"limit", "legs": [1..6]}]``.

    ``masks`` is the output of :func:`limit_masks`; legs are numbered 1..6 as in files.
    """
    n = next(iter(masks.values())).shape[0]
    out: list[list[dict]] = [[] for _ in range(n)]
    for name in LIMITS + ("singularity",):
        if name not in masks:
            continue
        m = masks[name]
        bad = ~m if m.ndim == 2 else ~m[:, None]
        for k in np.nonzero(bad.any(axis=1))[0]:
            legs = [] if m.ndim == 1 else [int(i) + 1 for i in np.nonzero(bad[k])[0]]
            out[int(k)].append({"limit": name, "legs": legs})
    return out


# --------------------------------------------------------------------------- ray search

def first_boundary(feasible: Callable[[np.ndarray, np.ndarray], np.ndarray],
                   n_rays: int, s_max, step, tol) -> tuple[np.ndarray, np.ndarray]:
    """First boundary from ``s = 0`` along many rays at once.

    ``feasible(ray, s)`` takes (K,) ray indices and (K,) parameters and returns (K,)
    bool.  ``s_max``, ``step``, ``tol`` are scalars or (n_rays,).  A coarse scan with
    ``step`` finds, per ray, the first infeasible sample (the feasible set along a ray
    need not be an interval: this is the first boundary from the start), then
    bisection on all rays together narrows it to ``tol``.

    Returns ``(s, bounded)``: (n_rays,) the largest feasible ``s`` found (the feasible
    side of the bracket; 0 if ``s = 0`` itself is infeasible, which ``bounded`` marks
    True) and (n_rays,) bool, False where the scan reached ``s_max`` without failing
    (then ``s = s_max``).  Islands thinner than ``step`` can be missed.
    """
    s_max = np.broadcast_to(np.asarray(s_max, float), (n_rays,))
    step = np.broadcast_to(np.asarray(step, float), (n_rays,))
    tol = np.broadcast_to(np.asarray(tol, float), (n_rays,))
    n_scan = np.maximum(np.ceil(s_max / step).astype(int), 1) + 1
    m = int(n_scan.max())
    frac = np.linspace(0.0, 1.0, m)
    # rays with fewer samples reuse the common fraction grid; the finest step wins
    grid = s_max[:, None] * frac[None, :]
    ray = np.repeat(np.arange(n_rays), m)
    ok = np.asarray(feasible(ray, grid.ravel()), bool).reshape(n_rays, m)
    fails = ~ok
    bounded = fails.any(axis=1)
    j = np.where(bounded, np.argmax(fails, axis=1), m - 1)
    lo = np.where(j > 0, grid[np.arange(n_rays), np.maximum(j - 1, 0)], 0.0)
    hi = grid[np.arange(n_rays), j]
    result = np.where(bounded, lo, s_max).astype(float)
    active = bounded & (j > 0)
    lo, hi = lo.copy(), hi.copy()
    while True:
        todo = np.nonzero(active & (hi - lo > tol))[0]
        if todo.size == 0:
            break
        mid = 0.5 * (lo[todo] + hi[todo])
        good = np.asarray(feasible(todo, mid), bool)
        lo[todo[good]] = mid[good]
        hi[todo[~good]] = mid[~good]
    result[active] = lo[active]
    return result, bounded


# --------------------------------------------------------------------------- vertical range

def vertical_range(kin: Kinematics, joint_model: str | None = None, singularity: bool = True,
                   tol: float = 1e-9, step: float = 1e-3) -> tuple[float, float]:
    """Joint-plane heights ``(lo, hi)`` in m over which every leg keeps every limit.

    Upper platform at zero rotation and x = y = 0, base at rest.  Searched from the
    home height downwards and upwards (first boundary from home, ``step`` m coarse
    scan, then bisection to ``tol`` m); ``singularity`` also requires the
    conditioning guard.  Unlike :meth:`Platform.vertical_range` (stroke only) this
    applies the joint limits of ``joint_model`` too.
    """
    p = kin.platform
    home = p.home_pose()
    direction = np.array([1.0, -1.0])

    def ok(ray, s):
        up = np.zeros((s.size, 6))
        up[:, 2] = home[2] + direction[ray] * s
        return feasible_mask(kin, up, None, joint_model, singularity)

    span = p.max_length + 0.0
    s, _ = first_boundary(ok, 2, np.array([span, home[2] - 1e-6]), step, tol)
    return float(home[2] - s[1]), float(home[2] + s[0])


# --------------------------------------------------------------------------- envelope

def _ray_scan_defaults(p: Platform, direction: np.ndarray):
    """Scan length and steps for base-displacement rays (SI)."""
    # beyond |translation| > l_max + r_U + r_B no leg can span its anchors
    trans = p.max_length + p.radius_upper + p.radius_lower
    rot = math.pi
    d = np.atleast_2d(direction)
    tn = np.linalg.norm(d[:, :3], axis=1)
    rn = np.linalg.norm(d[:, 3:], axis=1)
    # translation-like rays: 0.5 mm steps, 1e-6 mm; rotation-like: 0.05 deg, 1e-6 deg
    is_t = tn >= rn
    s_max = np.where(is_t, trans / np.maximum(tn, 1e-300), rot / np.maximum(rn, 1e-300))
    step = np.where(is_t, 0.5e-3 / np.maximum(tn, 1e-300), 0.05 * DEG / np.maximum(rn, 1e-300))
    tol = np.where(is_t, 1e-9 / np.maximum(tn, 1e-300), 1e-6 * DEG / np.maximum(rn, 1e-300))
    return s_max, step, tol


def compensation_limit(kin: Kinematics, directions, joint_model: str | None = None,
                       upper=None, s_max=None, step=None, tol=None):
    """Largest ``s`` along each base-displacement ray that the held upper pose survives.

    ``directions``: (M, 6) or (6,) pose-space directions of the lower platform from
    rest (m and rad per unit ``s``); the base pose is ``lower = s * direction`` and the
    upper platform stays at ``upper`` in {abs} (default: the home pose).  Every limit is
    kept: stroke, joint angles of ``joint_model`` and the singularity guard.
    Returns ``(s, bounded, binding)``: (M,) s (unit of ``direction``), (M,) bool
    (False: no failure up to ``s_max``) and, per ray, the limits broken just beyond
    ``s`` (see :func:`binding_limits`).
    """
    d = np.atleast_2d(np.asarray(directions, float))
    if d.shape[1] != 6 or not np.all(np.isfinite(d)) or np.any(np.linalg.norm(d, axis=1) == 0):
        raise input_error(f"expected nonzero finite directions of shape (M, 6), got {d.shape}",
                          key="directions")
    p = kin.platform
    up = p.home_pose() if upper is None else np.asarray(upper, float)
    dm, ds, dt = _ray_scan_defaults(p, d)
    s_max = dm if s_max is None else s_max
    step = ds if step is None else step
    tol = dt if tol is None else tol

    def ok(ray, s):
        return feasible_mask(kin, up, s[:, None] * d[ray], joint_model, singularity=True)

    s, bounded = first_boundary(ok, d.shape[0], s_max, step, tol)
    # what breaks just past the boundary
    s_over = s + np.broadcast_to(np.asarray(tol, float), s.shape)
    masks = limit_masks(kin, up, s_over[:, None] * d, joint_model, singularity=True)
    binding = binding_limits(masks)
    binding = [b if bd else [] for b, bd in zip(binding, bounded)]
    return s, bounded, binding


def compensation_envelope(kin: Kinematics, joint_model: str | None = None,
                          details: bool = False):
    """Single-DOF compensation envelope of docs/design.md §6 for one joint model.

    For each DOF (``x, y, z`` in mm; ``rx, ry, rz`` in deg) and sign, the largest base
    displacement from rest along that DOF alone that the upper platform, held at the
    home pose in {abs}, fully cancels with every limit kept (stroke, joint angles,
    ``conditioning >= min_conditioning``).  Resolved to 1e-6 mm / 1e-6 deg.

    Returns ``{dof: {"+": a, "-": b}}`` (non-negative magnitudes); with ``details``
    also ``{dof: {"+": [{"limit", "legs"}...], ...}}`` naming what binds.
    """
    d = np.zeros((12, 6))
    for k in range(6):
        d[2 * k, k] = 1.0
        d[2 * k + 1, k] = -1.0
    s, bounded, binding = compensation_limit(kin, d, joint_model)
    env, why = {}, {}
    for k, dof in enumerate(DOFS):
        f = 1e3 if k < 3 else 1.0 / DEG
        env[dof] = {"+": float(s[2 * k] * f), "-": float(s[2 * k + 1] * f)}
        why[dof] = {"+": binding[2 * k], "-": binding[2 * k + 1]}
    return (env, why) if details else env


# --------------------------------------------------------------------------- x-y region

@dataclass(frozen=True)
class XYRegion:
    """Reachable x-y positions of the upper platform at one height (base at rest).

    ``x`` (nx,), ``y`` (ny,) grid lines in m; ``z`` m; ``orientation`` (3,) rad;
    ``leg_feasible`` (6, ny, nx): leg i keeps all its limits; ``limits``
    ``{limit: (6, ny, nx)}`` per-limit masks; ``well_conditioned`` (ny, nx);
    ``feasible`` (ny, nx): all legs and the singularity guard; ``leg_margin``
    (6, ny, nx) and ``margin`` (ny, nx): the normalised margins (>= 0 where
    feasible, continuous, for contour lines).
    """

    x: np.ndarray
    y: np.ndarray
    z: float
    orientation: np.ndarray
    joint_model: str
    leg_feasible: np.ndarray
    limits: dict
    well_conditioned: np.ndarray
    feasible: np.ndarray
    leg_margin: np.ndarray
    margin: np.ndarray

    def limiting_leg(self) -> np.ndarray:
        """(ny, nx) int: the leg (0..5) closest to, or furthest past, its limits.

        Along the boundary of :attr:`feasible` this is the leg whose limit bounds the
        region (unless the singularity guard does: see :attr:`well_conditioned`).
        """
        return np.argmin(self.leg_margin, axis=0)


def xy_region(kin: Kinematics, z: float, orientation=(0.0, 0.0, 0.0), resolution: int = 161,
              extent: float | None = None, joint_model: str | None = None) -> XYRegion:
    """Grid the x-y plane at height ``z`` (m) with the upper at ``orientation`` (rad).

    ``resolution`` grid lines per axis over ``[-extent, extent]`` m (default extent:
    0.6 (r_U + r_B)).  Base at rest.
    """
    p = _limits_platform(kin, joint_model)
    if not (isinstance(resolution, (int, np.integer)) and resolution >= 3):
        raise input_error(f"must be an integer >= 3, got {resolution!r}", key="resolution")
    ext = 0.6 * (p.radius_upper + p.radius_lower) if extent is None else float(extent)
    x = np.linspace(-ext, ext, resolution)
    y = np.linspace(-ext, ext, resolution)
    X, Y = np.meshgrid(x, y)
    up = np.zeros((X.size, 6))
    up[:, 0], up[:, 1], up[:, 2] = X.ravel(), Y.ravel(), z
    up[:, 3:] = np.asarray(orientation, float)
    st = kin.inverse(up)
    m = _masks_from_states(p, st, True)
    lm, cm = _margins_from_states(p, st)
    shape = (6,) + X.shape
    limits = {k: m[k].T.reshape(shape) for k in LIMITS}
    leg_ok = np.logical_and.reduce([limits[k] for k in LIMITS])
    wc = m["singularity"].reshape(X.shape)
    lm = lm.T.reshape(shape)
    return XYRegion(x=x, y=y, z=float(z), orientation=np.asarray(orientation, float),
                    joint_model=p.joint_model, leg_feasible=leg_ok, limits=limits,
                    well_conditioned=wc, feasible=leg_ok.all(axis=0) & wc,
                    leg_margin=lm, margin=np.minimum(lm.min(axis=0), cm.reshape(X.shape)))


# --------------------------------------------------------------------------- orientation

@dataclass(frozen=True)
class OrientationRegion:
    """Reachable (rx, ry) of the upper platform at several rz, position fixed, base at rest.

    ``rx`` (n,), ``ry`` (n,), ``rz`` (m,) rad (Euler angles of ``R_U = Rx Ry Rz``);
    ``leg_feasible`` (m, 6, n, n) indexed ``[rz, leg, ry, rx]``; ``feasible`` (m, n, n);
    ``leg_margin`` (m, 6, n, n) and ``margin`` (m, n, n) normalised margins as in
    :class:`XYRegion`.
    """

    position: np.ndarray
    rx: np.ndarray
    ry: np.ndarray
    rz: np.ndarray
    joint_model: str
    leg_feasible: np.ndarray
    well_conditioned: np.ndarray
    feasible: np.ndarray
    leg_margin: np.ndarray
    margin: np.ndarray


def orientation_workspace(kin: Kinematics, pose=None, rz=(0.0,), resolution: int = 121,
                          extent: float = 30 * DEG,
                          joint_model: str | None = None) -> OrientationRegion:
    """Grid (rx, ry) in ``[-extent, extent]`` rad at each ``rz`` (rad), around ``pose``.

    ``pose`` (6,) gives the position (its angles are replaced by the grid; default the
    home pose).  Base at rest.
    """
    p = _limits_platform(kin, joint_model)
    pose = p.home_pose() if pose is None else np.asarray(pose, float)
    rz = np.atleast_1d(np.asarray(rz, float))
    a = np.linspace(-extent, extent, resolution)
    RZ, RY, RX = np.meshgrid(rz, a, a, indexing="ij")
    up = np.zeros((RX.size, 6))
    up[:, :3] = pose[:3]
    up[:, 3], up[:, 4], up[:, 5] = RX.ravel(), RY.ravel(), RZ.ravel()
    st = kin.inverse(up)
    m = _masks_from_states(p, st, True)
    lm, cm = _margins_from_states(p, st)
    leg_ok = np.logical_and.reduce([m[k] for k in LIMITS])          # (K, 6)
    leg_ok = leg_ok.reshape(RX.shape + (6,)).transpose(0, 3, 1, 2)  # (m, 6, n, n)
    lm = lm.reshape(RX.shape + (6,)).transpose(0, 3, 1, 2)
    wc = m["singularity"].reshape(RX.shape)
    return OrientationRegion(position=pose[:3].copy(), rx=a, ry=a.copy(), rz=rz,
                             joint_model=p.joint_model, leg_feasible=leg_ok,
                             well_conditioned=wc, feasible=leg_ok.all(axis=1) & wc,
                             leg_margin=lm, margin=np.minimum(lm.min(axis=1),
                                                              cm.reshape(RX.shape)))


def tilt_pose(position, azimuth, angle) -> np.ndarray:
    """(K, 6) upper poses whose normal is tilted by ``angle`` towards ``azimuth`` (rad).

    The rotation is about the horizontal axis ``(-sin az, cos az, 0)``, so the normal
    becomes ``(sin a cos az, sin a sin az, cos a)``; angles are converted to the
    upper platform's ``Rx Ry Rz`` Euler angles.
    """
    az = np.asarray(azimuth, float)
    an = np.asarray(angle, float)
    az, an = np.broadcast_arrays(az, an)
    ux, uy = -np.sin(az), np.cos(az)
    c, s = np.cos(an), np.sin(an)
    v = 1.0 - c
    R = np.empty(az.shape + (3, 3))
    # Rodrigues with axis (ux, uy, 0)
    R[..., 0, 0] = c + ux * ux * v
    R[..., 0, 1] = ux * uy * v
    R[..., 0, 2] = uy * s
    R[..., 1, 0] = ux * uy * v
    R[..., 1, 1] = c + uy * uy * v
    R[..., 1, 2] = -ux * s
    R[..., 2, 0] = -uy * s
    R[..., 2, 1] = ux * s
    R[..., 2, 2] = c
    out = np.zeros(az.shape + (6,))
    out[..., :3] = np.asarray(position, float)[:3]
    out[..., 3:] = euler_upper_from_matrix(R)
    return out.reshape(-1, 6)


def max_tilt(kin: Kinematics, pose=None, azimuths=None, joint_model: str | None = None,
             tol: float = 1e-6 * DEG) -> tuple[np.ndarray, np.ndarray]:
    """Largest tilt of the upper platform towards each azimuth at a fixed position.

    ``pose`` (6,) gives the position (default home); ``azimuths`` (n,) rad (default
    72 directions).  Base at rest; all limits including the singularity guard; first
    boundary from the level pose.  Returns ``(azimuths, tilt)`` in rad.
    """
    p = kin.platform
    pose = p.home_pose() if pose is None else np.asarray(pose, float)
    az = (np.linspace(0, 2 * math.pi, 72, endpoint=False) if azimuths is None
          else np.atleast_1d(np.asarray(azimuths, float)))

    def ok(ray, s):
        return feasible_mask(kin, tilt_pose(pose, az[ray], s), None, joint_model, True)

    s, _ = first_boundary(ok, az.size, 80 * DEG, 0.1 * DEG, tol)
    return az, s


# --------------------------------------------------------------------------- report

def _home_mm_deg(p: Platform) -> list[float]:
    h = p.home_pose()
    return [float(v) for v in np.concatenate([h[:3] * 1e3, h[3:] / DEG])]


def workspace_report(kin: Kinematics) -> dict:
    """The content of ``workspace.json`` (docs/design.md §6), in mm and deg.

    Keys: ``vertical_range_mm`` [lo, hi] under the platform's joint model (every limit
    incl. the singularity guard), ``vertical_range_by_model_mm``, ``envelope``
    ``{model: {dof: {"+": a, "-": b}}}`` for both joint models, ``envelope_units``,
    ``envelope_binding`` (what stops each ray: ``[{"limit", "legs"}]``),
    ``home_pose_mm_deg``, ``platform`` (the TOML keys), ``limits`` per model and
    ``joint_model``.
    """
    p = kin.platform
    vr = {m: [v * 1e3 for v in vertical_range(kin, m)] for m in JOINT_MODELS}
    env, why = {}, {}
    for m in JOINT_MODELS:
        env[m], why[m] = compensation_envelope(kin, m, details=True)
    return {
        "vertical_range_mm": vr[p.joint_model],
        "vertical_range_by_model_mm": vr,
        "envelope": env,
        "envelope_units": {d: ("mm" if k < 3 else "deg") for k, d in enumerate(DOFS)},
        "envelope_binding": why,
        "home_pose_mm_deg": _home_mm_deg(p),
        "joint_model": p.joint_model,
        "platform": p.to_dict(),
        "limits": {m: p.with_joint_model(m).limits_dict() for m in JOINT_MODELS},
    }


def format_report(report: dict) -> str:
    """A readable summary of :func:`workspace_report` for the terminal."""
    lo, hi = report["vertical_range_mm"]
    h = report["home_pose_mm_deg"]
    lines = [
        f"platform: {report['platform'].get('name', '?')} (joint model {report['joint_model']})",
        f"home pose: z = {h[2]:.3f} mm, zero rotation",
        f"vertical range of the upper joint plane: {lo:.3f} .. {hi:.3f} mm "
        f"({hi - lo:.3f} mm)",
        "",
        "compensation envelope: largest single-DOF base displacement the upper platform,",
        "held at home, fully cancels with every limit kept (stroke, joints, conditioning)",
    ]
    models = list(report["envelope"])
    head = f"  {'DOF':<4}{'unit':<5}" + "".join(f"{m + ' +':>12}{m + ' -':>12}" for m in models)
    lines.append(head)
    for dof in DOFS:
        unit = report["envelope_units"][dof]
        row = f"  {dof:<4}{unit:<5}"
        for m in models:
            e = report["envelope"][m][dof]
            row += f"{e['+']:12.3f}{e['-']:12.3f}"
        lines.append(row)
    lines.append("")
    lines.append("binding limit at each envelope boundary (legs 1..6):")
    for m in models:
        for dof in DOFS:
            parts = []
            for sgn in ("+", "-"):
                b = report["envelope_binding"][m][dof][sgn]
                txt = ", ".join(f"{x['limit']}" + (f" legs {','.join(map(str, x['legs']))}"
                                                    if x["legs"] else "") for x in b) or "none"
                parts.append(f"{sgn}: {txt}")
            lines.append(f"  {m:<9}{dof:<3} " + "; ".join(parts))
    return "\n".join(lines)

"""The vertical range, the single-DOF compensation envelope and ``workspace.json``."""
from __future__ import annotations

import math

import numpy as np

from ..geometry import DEG, JOINT_MODELS, Platform
from ..errors import input_error
from ..kinematics import Kinematics
from .masks import DOFS, binding_limits, feasible_mask, first_boundary, limit_masks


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

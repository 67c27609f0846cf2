"""Figures of a plan: the base motion, the upper platform's world residual (plan and
clipping baseline), and a 3-D snapshot of the platform at its most demanding moment."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from . import savefig_atomic
from ..geometry import DEG
from ..rotations import rot_lower_np, rot_upper_np

_DOF_LABELS = ("x", "y", "z", "rx (roll)", "ry (pitch)", "rz (yaw)")
_SCALE = np.array([1e3, 1e3, 1e3, 1 / DEG, 1 / DEG, 1 / DEG])
_UNITS = ("mm", "mm", "mm", "deg", "deg", "deg")


def plot_base_motion(plan, path) -> Path:
    """The lower platform's pose over time, one panel per DOF (mm, deg)."""
    fig = Figure(figsize=(10, 7), constrained_layout=True)
    axes = fig.subplots(3, 2, sharex=True)
    for j in range(6):
        ax = axes[j % 3, j // 3]
        ax.plot(plan.t, plan.base[:, j] * _SCALE[j], color="tab:blue", lw=1)
        ax.set_ylabel(f"{_DOF_LABELS[j]} [{_UNITS[j]}]")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time t [s]")
    fig.suptitle("Base (lower platform) motion in {abs}")
    return savefig_atomic(fig, path)


def plot_residual(result, path) -> Path:
    """Upper world pose minus the reference per DOF: the plan, the clipping baseline and
    the tolerance spec (the band the planner aims for, inside it, dashed)."""
    plan = result.plan
    fig = Figure(figsize=(10, 7), constrained_layout=True)
    axes = fig.subplots(3, 2, sharex=True)
    bl = result.baseline
    spec = np.asarray(result.problem.spec, float) * _SCALE
    band = np.asarray(result.problem.planner.dead_band, float) * _SCALE
    broken = ""
    if bl is not None and result.baseline_check is not None \
            and not result.baseline_check.feasible:
        kinds = sorted({v.limit for v in result.baseline_check.violations})
        broken = f" (breaks {', '.join(kinds)})"
    for j in range(6):
        ax = axes[j % 3, j // 3]
        if spec[j] > 0:
            ax.axhspan(-spec[j], spec[j], color="tab:green", alpha=0.12, lw=0,
                       label="tolerance spec")
            for sgn in (-1, 1):
                ax.axhline(sgn * band[j], color="tab:green", lw=0.8, ls="--",
                           label="planner's dead band" if sgn > 0 else None)
        if bl is not None:
            ax.plot(bl.t, bl.residual[:, j] * _SCALE[j], color="tab:red", lw=0.8, alpha=0.8,
                    label="baseline: exact inversion, legs clipped" + broken)
        ax.plot(plan.t, plan.residual[:, j] * _SCALE[j], color="tab:blue", lw=1.2,
                label="plan (every limit kept)")
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_ylabel(f"{_DOF_LABELS[j]} residual [{_UNITS[j]}]")
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time t [s]")
    axes[0, 0].legend(loc="upper right", fontsize=7)
    at = "" if plan.tool_point is None else \
        " at the tool point ({:g}, {:g}, {:g}) m".format(*plan.tool_point)
    fig.suptitle("Upper platform: world pose minus reference" + at
                 + (" (green: tolerance spec)" if spec.any() else ""))
    return savefig_atomic(fig, path)


def _anchors(platform, upper, lower):
    P = platform.upper_points
    O = platform.lower_points
    RU = rot_upper_np(upper[3:6])
    RB = rot_lower_np(lower[3:6])
    top = upper[:3] + P @ RU.T
    bot = lower[:3] + O @ RB.T
    return top, bot


def plot_snapshot(kin, plan, path, k: int | None = None) -> Path:
    """3-D view of both platforms and the six legs at knot ``k`` (default: the knot
    with the smallest stroke margin), legs coloured by stroke use."""
    p = kin.platform
    D = plan.legs.stroke
    if k is None:
        margin = np.minimum(D, p.stroke - D).min(axis=1)
        k = int(np.argmin(margin))
    top, bot = _anchors(p, plan.upper[k], plan.base[k])
    fig = Figure(figsize=(7, 6.5), constrained_layout=True)
    ax = fig.add_subplot(projection="3d")
    for pts, colour, name in ((top, "tab:blue", "upper platform"),
                              (bot, "tab:gray", "lower platform")):
        loop = np.vstack([pts, pts[:1]]) * 1e3
        ax.plot(loop[:, 0], loop[:, 1], loop[:, 2], color=colour, lw=2, label=name)
    import matplotlib
    cmap = matplotlib.colormaps["viridis"]
    for i in range(6):
        u = D[k, i] / p.stroke
        seg = np.vstack([bot[i], top[i]]) * 1e3
        ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color=cmap(u), lw=3)
        mid = seg.mean(axis=0)
        ax.text(mid[0], mid[1], mid[2], f"{i + 1}: {D[k, i] * 1e3:.1f} mm", fontsize=7)
    pts = [top, bot]
    if plan.tool_point is not None:
        tip = plan.tool[k] * 1e3
        ax.plot([plan.upper[k, 0] * 1e3, tip[0]], [plan.upper[k, 1] * 1e3, tip[1]],
                [plan.upper[k, 2] * 1e3, tip[2]], color="tab:red", lw=1, ls=":")
        ax.scatter([tip[0]], [tip[1]], [tip[2]], color="tab:red", s=30, label="tool point")
        pts.append(plan.tool[k][None, :])
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    allp = np.vstack(pts) * 1e3
    c = allp.mean(axis=0)
    r = max(np.ptp(allp, axis=0).max() / 2, 1.0)
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(f"Platform at t = {plan.t[k]:.2f} s (smallest stroke margin); "
                 f"stroke 0..{p.stroke * 1e3:g} mm")
    return savefig_atomic(fig, path)


def plot_tool_point_residual(t: np.ndarray, series: dict, path, title: str = "") -> Path:
    """The tool point's world position minus where it should be, per axis and as a
    distance, for several plans: ``series`` label -> (K, 3) m on the times ``t`` (K,) s
    (e.g. holding the centre against holding the point); the legend gives each one's
    RMS and peak distance in mm."""
    fig = Figure(figsize=(10, 7), constrained_layout=True)
    axes = fig.subplots(4, 1, sharex=True)
    colours = ("tab:red", "tab:blue", "tab:green", "tab:orange")
    for n, (label, r) in enumerate(series.items()):
        r = np.asarray(r, float) * 1e3
        d = np.linalg.norm(r, axis=1)
        rms, peak = float(np.sqrt(np.mean(d ** 2))), float(d.max())
        c = colours[n % len(colours)]
        for j in range(3):
            axes[j].plot(t, r[:, j], color=c, lw=1.0)
        axes[3].plot(t, d, color=c, lw=1.2,
                     label=f"{label}: RMS {rms:.2f} mm, peak {peak:.2f} mm")
    for j, name in enumerate(("x", "y", "z")):
        axes[j].set_ylabel(f"tool {name} − held [mm]")
    axes[3].set_ylabel("distance [mm]")
    for ax in axes:
        ax.axhline(0.0, color="k", lw=0.6)
        ax.grid(alpha=0.3)
    axes[3].legend(loc="upper center", fontsize=8)
    axes[3].set_xlabel("time t [s]")
    fig.suptitle(title or "Tool point: world position minus the held position")
    return savefig_atomic(fig, path)

"""Workspace plots (PNG) in the spirit of the paper's Figs. 10-12.

* :func:`plot_vertical_range` -- the upper joint plane at its lowest and highest
  height (legs drawn), leg stroke and joint angles against height with the limits;
* :func:`plot_xy_regions` -- each leg's reachable x-y region outlined in its own
  colour, the intersection (every leg, every limit, conditioning) filled;
* :func:`plot_orientation` -- reachable (rx, ry) at several rz and the largest tilt
  per azimuth;
* :func:`plot_envelope` -- the single-DOF compensation envelope of both joint models.

Figures are built on :class:`matplotlib.figure.Figure` (no pyplot state, no GUI
backend) and written atomically: saved to a temporary name in the target folder,
then renamed over the target.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
from matplotlib.figure import Figure

from . import savefig_atomic
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..geometry import DEG, JOINT_MODELS
from ..kinematics import Kinematics
from ..workspace import (DOFS, OrientationRegion, XYRegion, max_tilt,
                         orientation_workspace, vertical_range, workspace_report, xy_region)

__all__ = ["plot_vertical_range", "plot_xy_regions", "plot_orientation", "plot_envelope",
           "save_workspace_plots", "savefig_atomic", "LEG_COLOURS"]

#: one colour per leg (1..6), shared by every workspace plot
LEG_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b")
_FILL = "#9fd89f"
_MODEL_STYLE = {"paper": dict(color="#1f77b4"), "hardware": dict(color="#d62728")}


# --------------------------------------------------------------------------- vertical range

def plot_vertical_range(kin: Kinematics, path, vr: tuple[float, float] | None = None,
                        n: int = 400) -> Path:
    """The vertical range (Fig. 10): 3-D view at both ends, stroke and joint angles vs height.

    ``vr`` (lo, hi) in m (default :func:`vertical_range` under the platform's model).
    """
    p = kin.platform
    lo, hi = vertical_range(kin) if vr is None else vr
    fig = Figure(figsize=(17, 5.4), layout="constrained")
    gs = fig.add_gridspec(1, 3, width_ratios=[1.25, 1, 1])
    ax3 = fig.add_subplot(gs[0, 0], projection="3d")
    P, O = p.upper_points, p.lower_points
    ring = lambda pts: np.vstack([pts[np.argsort(np.arctan2(pts[:, 1], pts[:, 0]))],
                                  pts[np.argsort(np.arctan2(pts[:, 1], pts[:, 0]))][:1]])
    ob = ring(O)
    ax3.plot(ob[:, 0] * 1e3, ob[:, 1] * 1e3, 0 * ob[:, 0], color="k", lw=2)
    for z, style, label in ((lo, "-", "lowest"), (hi, "--", "highest")):
        pu = ring(P)
        ax3.plot(pu[:, 0] * 1e3, pu[:, 1] * 1e3, np.full(len(pu), z * 1e3), "k" + style, lw=1.5)
        for i in range(6):
            ax3.plot([O[i, 0] * 1e3, P[i, 0] * 1e3], [O[i, 1] * 1e3, P[i, 1] * 1e3],
                     [0, z * 1e3], style, color=LEG_COLOURS[i], lw=1.5)
        ax3.text(-p.radius_upper * 1e3, 0, z * 1e3 + 12, f"{label}: {z * 1e3:.3f} mm",
                 fontsize=8)
    ax3.set_xlabel("x [mm]")
    ax3.set_ylabel("y [mm]")
    ax3.set_zlabel("z [mm]", labelpad=8)
    ax3.set_title("upper joint plane at the ends of its vertical range")
    # quantities along z: a little beyond the range on each side
    span = hi - lo
    z = np.linspace(lo - 0.08 * span, hi + 0.08 * span, n)
    up = np.zeros((n, 6))
    up[:, 2] = z
    s = kin.legs(up)
    ax = fig.add_subplot(gs[0, 1])
    for i in range(6):
        ax.plot(z * 1e3, s.stroke[:, i] * 1e3, color=LEG_COLOURS[i], lw=1.2, label=f"leg {i + 1}")
    ax.axhline(0, color="k", ls="--", lw=1)
    ax.axhline(p.stroke * 1e3, color="k", ls="--", lw=1, label="stroke limits")
    ax.axvspan(lo * 1e3, hi * 1e3, color=_FILL, alpha=0.35, label="vertical range")
    ax.set_xlabel("height of the upper joint plane z [mm]")
    ax.set_ylabel("actuator stroke D [mm]")
    same = np.allclose(s.stroke, s.stroke[:, :1], atol=1e-9)
    ax.set_title("stroke vs height (zero rotation, base at rest)"
                 + ("\nall six legs coincide" if same else ""))
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)
    ax = fig.add_subplot(gs[0, 2])
    ax.plot(z * 1e3, np.max(np.abs(s.psi), axis=1) / DEG, color="C0", label="max |psi|")
    ax.plot(z * 1e3, np.max(np.abs(s.gamma), axis=1) / DEG, color="C1", label="max |gamma|")
    ax.plot(z * 1e3, np.max(s.tilt, axis=1) / DEG, color="C2", label="max tilt")
    pp, ph = p.with_joint_model("paper"), p.with_joint_model("hardware")
    ax.axhline(pp.psi_limit / DEG, color="k", ls="--", lw=1,
               label=f"paper |psi|,|gamma| limit {pp.psi_limit / DEG:.2f} deg")
    ax.axhline(ph.psi_limit / DEG, color="k", ls=":", lw=1,
               label=f"hardware |psi|,|gamma| limit {ph.psi_limit / DEG:.2f} deg")
    ax.axhline(ph.tilt_limit / DEG, color="C2", ls=(0, (1, 3)), lw=2.5,
               label=f"hardware tilt limit {ph.tilt_limit / DEG:.2f} deg")
    ax.axvspan(lo * 1e3, hi * 1e3, color=_FILL, alpha=0.35)
    ax.set_ylim(0, max(ph.psi_limit / DEG, float(np.max(s.tilt)) / DEG) * 1.15)
    ax.set_xlabel("height of the upper joint plane z [mm]")
    ax.set_ylabel("joint angle [deg]")
    ax.set_title("joint angles vs height")
    ax.legend(fontsize=7, loc="upper right")
    ax.grid(alpha=0.3)
    return savefig_atomic(fig, path)


# --------------------------------------------------------------------------- region panels

def _leg_style(i):
    # legs 4..6 dashed: on symmetric platforms pairs of legs share an outline
    return dict(colors=[LEG_COLOURS[i]], linewidths=1.6 if i < 3 else 1.3,
                linestyles="solid" if i < 3 else [(0, (4, 3))])


def _region_panel(ax, u, v, leg_margin, margin, scale, xlabel, ylabel, title):
    """Per-leg outlines (zero contour of each leg's margin) and the filled intersection."""
    U, V = np.meshgrid(u * scale, v * scale)
    if (margin >= 0).any():
        ax.contourf(U, V, margin, levels=[0.0, max(float(margin.max()), 1e-9) * 1.01],
                    colors=[_FILL])
    for i in range(6):
        m = leg_margin[i]
        if m.min() < 0 < m.max():
            ax.contour(U, V, m, levels=[0.0], **_leg_style(i))
    ax.plot(0, 0, "k+", ms=8)
    ax.set_aspect("equal")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.25)


def _legend_handles():
    h = [Line2D([], [], color=c, lw=1.5, ls="-" if i < 3 else (0, (4, 3)),
                label=f"leg {i + 1} limit") for i, c in enumerate(LEG_COLOURS)]
    h.append(Patch(color=_FILL, label="all legs + conditioning"))
    return h


def plot_xy_regions(regions: Sequence[Sequence[XYRegion]], path) -> Path:
    """Reachable x-y regions (Fig. 12): rows = joint models, columns = heights."""
    rows = len(regions)
    cols = max(len(r) for r in regions)
    fig = Figure(figsize=(4.2 * cols + 1.6, 4.0 * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    for r, row in enumerate(regions):
        for c, reg in enumerate(row):
            area = reg.feasible.mean() * (reg.x[-1] - reg.x[0]) * (reg.y[-1] - reg.y[0]) * 1e6
            _region_panel(axes[r, c], reg.x, reg.y, reg.leg_margin, reg.margin, 1e3,
                          "x [mm]", "y [mm]",
                          f"{reg.joint_model} model, z = {reg.z * 1e3:.1f} mm\n"
                          f"zero rotation, area {area:.0f} mm²")
    fig.legend(handles=_legend_handles(), loc="outside right center", fontsize=8)
    fig.suptitle("reachable x-y positions of the upper platform (base at rest): "
                 "each leg's limits outlined, intersection filled")
    return savefig_atomic(fig, path)


def plot_orientation(regions: Sequence[Sequence[OrientationRegion]],
                     tilts: dict[str, tuple[np.ndarray, np.ndarray]], path) -> Path:
    """Orientation workspace: rows = joint models, a panel per rz, plus max tilt per azimuth.

    ``regions[row]`` are :class:`OrientationRegion` (one rz each used per panel);
    ``tilts`` maps a model name to ``(azimuths, max_tilt)`` in rad.
    """
    rows = len(regions)
    cols = max(sum(len(reg.rz) for reg in row) for row in regions)
    fig = Figure(figsize=(4.0 * (cols + 1) + 1.6, 4.0 * rows), layout="constrained")
    gs = fig.add_gridspec(rows, cols + 1)
    for r, row in enumerate(regions):
        c = 0
        for reg in row:
            for k, rz in enumerate(reg.rz):
                ax = fig.add_subplot(gs[r, c])
                _region_panel(ax, reg.rx, reg.ry, reg.leg_margin[k], reg.margin[k],
                              1 / DEG, "rx [deg]", "ry [deg]",
                              f"{reg.joint_model} model, rz = {rz / DEG:.0f} deg\n"
                              f"at x, y, z = {', '.join(f'{v * 1e3:.1f}' for v in reg.position)} mm")
                c += 1
    ax = fig.add_subplot(gs[:, cols], projection="polar")
    for model, (az, t) in tilts.items():
        a = np.append(az, az[:1])
        ax.plot(a, np.append(t, t[:1]) / DEG, label=f"{model} model",
                **_MODEL_STYLE.get(model, {}))
    ax.set_title("largest tilt of the upper platform [deg]\nby azimuth of the tilt "
                 "(every limit kept)", fontsize=9)
    ax.legend(fontsize=8, loc="lower left", bbox_to_anchor=(0.0, -0.25))
    fig.legend(handles=_legend_handles(), loc="outside right center", fontsize=8)
    fig.suptitle("orientation workspace (Euler angles of R_U = Rx Ry Rz, base at rest)")
    return savefig_atomic(fig, path)


# --------------------------------------------------------------------------- envelope

def plot_envelope(report: dict, path) -> Path:
    """Bar chart of the compensation envelope (``workspace_report``): + up, - down."""
    env = report["envelope"]
    models = list(env)
    fig = Figure(figsize=(11, 4.5), layout="constrained")
    axes = fig.subplots(1, 2)
    width = 0.8 / len(models)
    for ax, dofs, unit in ((axes[0], DOFS[:3], "mm"), (axes[1], DOFS[3:], "deg")):
        x = np.arange(len(dofs))
        for j, m in enumerate(models):
            off = (j - (len(models) - 1) / 2) * width
            plus = [env[m][d]["+"] for d in dofs]
            minus = [-env[m][d]["-"] for d in dofs]
            st = _MODEL_STYLE.get(m, {})
            ax.bar(x + off, plus, width, label=f"{m} model", **st)
            ax.bar(x + off, minus, width, alpha=0.6, **st)
            for xi, a, b in zip(x + off, plus, minus):
                ax.annotate(f"{a:.1f}", (xi, a), ha="center", va="bottom", fontsize=7)
                ax.annotate(f"{-b:.1f}", (xi, b), ha="center", va="top", fontsize=7)
        ax.axhline(0, color="k", lw=0.8)
        ax.set_xticks(x, [f"{d}" for d in dofs])
        ax.set_ylabel(f"base displacement cancelled [{unit}]  (+ above, - below)")
        ax.set_xlabel("degree of freedom of the base")
        ax.margins(y=0.15)
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("single-DOF compensation envelope: largest base displacement the upper "
                 "platform, held at home, fully cancels")
    return savefig_atomic(fig, path)


# --------------------------------------------------------------------------- all of them

def save_workspace_plots(kin: Kinematics, out_dir, report: dict | None = None,
                         heights: Sequence[float] | None = None,
                         rz: Sequence[float] = (0.0, 15 * DEG, 30 * DEG),
                         resolution: int = 161) -> list[Path]:
    """Compute the regions and write every workspace PNG into ``out_dir``.

    ``heights`` in m (default 15 %, 50 %, 85 % of the vertical range); ``rz`` in rad.
    Returns the paths written: ``workspace_vertical.png``, ``workspace_xy.png``,
    ``workspace_orientation.png``, ``workspace_envelope.png``.
    """
    out = Path(out_dir)
    report = workspace_report(kin) if report is None else report
    lo, hi = (v * 1e-3 for v in report["vertical_range_mm"])
    if heights is None:
        heights = [lo + f * (hi - lo) for f in (0.15, 0.5, 0.85)]
    home = kin.platform.home_pose()
    xy = [[xy_region(kin, z, resolution=resolution, joint_model=m) for z in heights]
          for m in JOINT_MODELS]
    ori = [[orientation_workspace(kin, home, rz=rz, resolution=resolution, joint_model=m)]
           for m in JOINT_MODELS]
    tilts = {m: max_tilt(kin, home, joint_model=m) for m in JOINT_MODELS}
    return [
        plot_vertical_range(kin, out / "workspace_vertical.png", (lo, hi)),
        plot_xy_regions(xy, out / "workspace_xy.png"),
        plot_orientation(ori, tilts, out / "workspace_orientation.png"),
        plot_envelope(report, out / "workspace_envelope.png"),
    ]

"""Draw ``docs/conventions.png``: the frames, anchors, leg vector and joint angles.

The geometry is the paper's platform (``Platform.paper()``) and every number in the
figure (anchor angles, the leg of the example pose, its psi and gamma) comes from the
package itself (``Kinematics``), so the picture shows the conventions the code uses
(docs/design.md, "Conventions").

Usage, from the repository root::

    MPLBACKEND=Agg python docs/make_conventions_figure.py [OUT.png]

(default output: ``docs/conventions.png`` next to this script).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from stewart_plan.geometry import DEG

#: an example pose pair (SI): base tilted and turned, upper platform moved and turned
BASE_POSE = np.array([0.12, -0.06, 0.13, 7 * DEG, -5 * DEG, 12 * DEG])
UPPER_POSE = np.array([0.15, -0.02, 0.64, -4 * DEG, 6 * DEG, 25 * DEG])
LEG = 0  # the highlighted leg (leg 1 in files)


def _frame(ax, origin, R, label, scale, color, fontsize=11):
    """Three labelled axes of a frame: columns of R, drawn from ``origin`` (mm)."""
    names = ("x", "y", "z")
    for k in range(3):
        d = R[:, k] * scale
        ax.quiver(*origin, *d, color=color, arrow_length_ratio=0.12, lw=1.6)
        ax.text(*(origin + d * 1.12), f"${names[k]}_{{{label}}}$", color=color,
                fontsize=fontsize - 1, ha="center", va="center")
    ax.text(*(origin - 0.45 * scale * R[:, 1] - 0.25 * scale * R[:, 2]), "{" + label + "}",
            color=color,
            fontsize=fontsize, ha="center", va="center", weight="bold")


def _circle(ax, centre, R, radius, **kw):
    a = np.linspace(0, 2 * np.pi, 181)
    pts = centre[:, None] + R @ np.stack([radius * np.cos(a), radius * np.sin(a),
                                          np.zeros_like(a)])
    ax.plot(*pts, **kw)


def panel_frames(ax, platform, kin):
    """3-D view: {abs}, {B}, {U}, all legs, leg 1 with O_1, P_1, r_1, e_1."""
    from stewart_plan.rotations import rot_lower_np, rot_upper_np
    RB = rot_lower_np(BASE_POSE[3:])
    RU = rot_upper_np(UPPER_POSE[3:])
    pB, pU = BASE_POSE[:3] * 1e3, UPPER_POSE[:3] * 1e3
    O = (pB[:, None] + RB @ platform.lower_points.T * 1e3).T   # (6, 3) mm in {abs}
    P = (pU[:, None] + RU @ platform.upper_points.T * 1e3).T
    _circle(ax, pB, RB, platform.radius_lower * 1e3, color="tab:blue", lw=1, alpha=0.6)
    _circle(ax, pU, RU, platform.radius_upper * 1e3, color="tab:red", lw=1, alpha=0.6)
    for i in range(6):
        hl = i == LEG
        ax.plot(*np.stack([O[i], P[i]]).T, color="k" if hl else "0.55", lw=2.6 if hl else 1.2)
        ax.scatter(*O[i], color="tab:blue", s=18)
        ax.scatter(*P[i], color="tab:red", s=18)
    i = LEG
    ax.text(*(O[i] + [0, -40, -25]), f"$O_{i + 1}$", color="tab:blue", fontsize=12)
    ax.text(*(P[i] + [0, 10, 20]), f"$P_{i + 1}$", color="tab:red", fontsize=12)
    mid = 0.5 * (O[i] + P[i])
    ax.text(*(mid + [-230, 0, 40]), f"$r_{i + 1}$,  $l_{i + 1}=|r_{i + 1}|$", fontsize=11)
    e = (P[i] - O[i]) / np.linalg.norm(P[i] - O[i])
    ax.quiver(*O[i], *(e * 120), color="tab:green", lw=2, arrow_length_ratio=0.2)
    ax.text(*(O[i] + e * 130 + [-70, 0, 0]), f"$e_{i + 1}$", color="tab:green", fontsize=12)
    _frame(ax, np.zeros(3), np.eye(3), "abs", 150, "0.2")
    _frame(ax, pB, RB, "B", 110, "tab:blue")
    _frame(ax, pU, RU, "U", 110, "tab:red")
    ax.plot(*np.stack([np.zeros(3), pB]).T, ":", color="tab:blue", lw=1)
    ax.plot(*np.stack([np.zeros(3), pU]).T, ":", color="tab:red", lw=1)
    ax.text(*(pB * 0.5 + [10, 0, -30]), "$p_B$", color="tab:blue", fontsize=11)
    ax.text(*(pU * 0.55 + [-60, 0, 0]), "$p_U$", color="tab:red", fontsize=11)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_zlabel("z [mm]")
    ax.set_xlim(-150, 350)
    ax.set_ylim(-280, 220)
    ax.set_zlim(-20, 720)
    ax.set_box_aspect((500, 500, 740))
    ax.zaxis.labelpad = -2
    ax.view_init(elev=14, azim=-62)
    ax.set_title("(a) frames and a leg\n"
                 r"$r_i = (p_U + R_U P_i) - (p_B + R_B O_i)$,  $D_i = l_i - l_{min}$",
                 fontsize=11)


def panel_anchors(ax, platform):
    """Top view: anchor angles alpha_Ui (upper, P_i) and alpha_Bi (lower, O_i)."""
    P = platform.upper_points * 1e3
    O = platform.lower_points * 1e3
    rU, rB = platform.radius_upper * 1e3, platform.radius_lower * 1e3
    a = np.linspace(0, 2 * np.pi, 361)
    ax.plot(rB * np.cos(a), rB * np.sin(a), color="tab:blue", lw=1, alpha=0.5)
    if abs(rU - rB) > 1e-6:
        ax.plot(rU * np.cos(a), rU * np.sin(a), color="tab:red", lw=1, alpha=0.5)
    for i in range(6):
        ax.plot([O[i, 0], P[i, 0]], [O[i, 1], P[i, 1]], color="0.5", lw=1)
        ax.scatter(*P[i, :2], color="tab:red", s=40, zorder=3)
        ax.scatter(*O[i, :2], color="tab:blue", marker="s", s=36, zorder=3)
        ax.annotate(f"$P_{i + 1}$", P[i, :2], xytext=1.13 * P[i, :2], color="tab:red",
                    ha="center", va="center", fontsize=10)
        ax.annotate(f"$O_{i + 1}$", O[i, :2], xytext=1.13 * O[i, :2], color="tab:blue",
                    ha="center", va="center", fontsize=10)
        m = 0.5 * (P[i, :2] + O[i, :2])
        ax.text(*(0.88 * m), f"{i + 1}", fontsize=9, ha="center", va="center", color="0.3")
    ax.annotate("", xy=(rB * 1.35, 0), xytext=(0, 0),
                arrowprops=dict(arrowstyle="->", color="0.2"))
    ax.annotate("", xy=(0, rB * 1.35), xytext=(0, 0),
                arrowprops=dict(arrowstyle="->", color="0.2"))
    ax.text(rB * 1.37, -12, "$x_U$, $x_B$", fontsize=10)
    ax.text(6, rB * 1.37, "$y_U$, $y_B$", fontsize=10)
    aU, aB = platform.anchors_upper[LEG], platform.anchors_lower[LEG]
    for ang, r, col, name in ((aU, 0.34 * rU, "tab:red", "U"), (aB, 0.5 * rB, "tab:blue", "B")):
        t = np.linspace(0, ang, 50)
        ax.plot(r * np.cos(t), r * np.sin(t), color=col, lw=1.5)
        ax.plot([0, rB * np.cos(ang)], [0, rB * np.sin(ang)], "--", color=col, lw=0.8)
        ax.text(1.08 * r * np.cos(ang / 2), 1.08 * r * np.sin(ang / 2),
                rf"$\alpha_{{{name}1}}={ang / DEG:.0f}°$", color=col, fontsize=10,
                ha="left", va="bottom" if name == "B" else "top")
    ax.set_aspect("equal")
    lim = 1.55 * max(rU, rB)
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_xlabel("x [mm] (upper frame for P_i, lower frame for O_i)")
    ax.set_ylabel("y [mm]")
    ax.grid(alpha=0.25)
    ax.set_title("(b) anchors, seen from above (paper platform)\n"
                 r"$P_i = r_U(\cos\alpha_{Ui}, \sin\alpha_{Ui}, 0)$,  "
                 r"$O_i = r_B(\cos\alpha_{Bi}, \sin\alpha_{Bi}, 0)$", fontsize=11)


def panel_joint(ax, platform, kin):
    """Universal joint at O_i: psi about the radial axis, then gamma towards it."""
    st = kin.inverse(UPPER_POSE, BASE_POSE)
    psi, gamma = float(st.psi[LEG]), float(st.gamma[LEG])
    # local frame of the joint, in the lower frame: Rz(alpha_B): x' radial, y' tangential
    R = lambda a, axis: {  # noqa: E731 - three tiny elementary rotations
        "x": np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]]),
        "y": np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]]),
    }[axis]
    # exaggerate the angles so the arcs are readable; the caption gives the true values
    show_psi, show_gamma = math.copysign(max(abs(psi), 22 * DEG), psi), \
        math.copysign(max(abs(gamma), 18 * DEG), gamma)
    e = R(show_psi, "x") @ R(show_gamma, "y") @ np.array([0, 0, 1.0])
    proj = R(show_psi, "x") @ np.array([0, 0, 1.0])          # leg after Rx(psi) only
    L = 1.0
    for d, name, col in ((np.array([1.0, 0, 0]), r"$x'$ (radial, $\alpha_{Bi}$)", "tab:blue"),
                         (np.array([0, 1.0, 0]), "$y'$", "tab:blue"),
                         (np.array([0, 0, 1.0]), "$z_B$", "tab:blue")):
        ax.quiver(0, 0, 0, *(d * 0.9), color=col, lw=1.4, arrow_length_ratio=0.1)
        ax.text(*(d * 1.0), name, color=col, fontsize=10)
    ax.quiver(0, 0, 0, *(e * L), color="k", lw=2.6, arrow_length_ratio=0.08)
    ax.text(*(e * L * 1.05), r"leg $e$ (in {B})", fontsize=10)
    ax.plot(*np.stack([np.zeros(3), proj * 0.8]).T, "--", color="tab:orange", lw=1.2)
    ax.plot(*np.stack([e, [0, e[1], e[2]]]).T, ":", color="0.5", lw=1)
    t = np.linspace(0, 1, 40)
    arc_psi = np.array([R(show_psi * s, "x") @ np.array([0, 0, 0.45]) for s in t])
    ax.plot(*arc_psi.T, color="tab:orange", lw=2)
    ax.text(*(R(show_psi / 2, "x") @ np.array([0, 0, 0.52])), r"$\psi_i$", color="tab:orange",
            fontsize=13)
    arc_g = np.array([R(show_psi, "x") @ R(show_gamma * s, "y") @ np.array([0, 0, 0.65])
                      for s in t])
    ax.plot(*arc_g.T, color="tab:purple", lw=2)
    ax.text(*(R(show_psi, "x") @ R(show_gamma / 2, "y") @ np.array([0, 0, 0.72])),
            r"$\gamma_i$", color="tab:purple", fontsize=13)
    ax.scatter(0, 0, 0, color="tab:blue", s=30)
    ax.text(0.05, 0.05, -0.12, "$O_i$", color="tab:blue", fontsize=11)
    ax.set_xlim(-0.2, 1.0)
    ax.set_ylim(-0.7, 1.0)
    ax.set_zlim(0, 1.1)
    ax.set_box_aspect((1.2, 1.7, 1.1))
    ax.view_init(elev=18, azim=35)
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_zticks([])
    ax.set_title("(c) universal joint at $O_i$ (angles exaggerated)\n"
                 r"$R_{fi} = R_B\,R_z(\alpha_{Bi})\,R_x(\psi_i)\,R_y(\gamma_i)$, leg on its z axis",
                 fontsize=11)
    return psi, gamma


def draw(out: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from stewart_plan import Kinematics, Platform
    platform = Platform.paper()
    kin = Kinematics(platform)
    fig = plt.figure(figsize=(17, 8.4))
    gs = fig.add_gridspec(2, 3, height_ratios=(4.3, 1.45), hspace=0.05, wspace=0.12)
    ax1 = fig.add_subplot(gs[0, 0], projection="3d")
    ax2 = fig.add_subplot(gs[0, 1])
    ax3 = fig.add_subplot(gs[0, 2], projection="3d")
    panel_frames(ax1, platform, kin)
    panel_anchors(ax2, platform)
    psi, gamma = panel_joint(ax3, platform, kin)
    st = kin.inverse(UPPER_POSE, BASE_POSE)
    text = "\n".join([
        r"pose $q = (x, y, z, \theta_x, \theta_y, \theta_z)$ of a platform frame in {abs} "
        r"(z up); library units m, rad, s — files carry units in names (x_mm, rx_deg)",
        r"upper platform: $R_U = R_x(\theta_x)\,R_y(\theta_y)\,R_z(\theta_z)$        "
        r"lower platform (ship: roll, pitch, yaw): $R_B = R_z(\theta_z)\,R_y(\theta_y)\,"
        r"R_x(\theta_x)$",
        r"with $e = R_B^T e_i$:  $\gamma_i = \mathrm{asin}(e_x\cos\alpha_{Bi} + e_y\sin"
        r"\alpha_{Bi})$,  $\psi_i = \mathrm{atan2}(e_x\sin\alpha_{Bi} - e_y\cos\alpha_{Bi},"
        r"\ e_z)$;   tilt$_i$ = angle($e_i$, $R_U e_z$) at the spherical joint $P_i$",
        r"joint models: paper $|\psi_i|, |\gamma_i| \leq 24.25°$;   hardware "
        r"$|\psi_i|, |\gamma_i| \leq 32.25°$ and tilt$_i \leq 24.25°$.   Legs are 1..6 in "
        r"files, 0..5 in arrays.",
        f"(a) example: base at ({', '.join(f'{v:g}' for v in BASE_POSE[:3] * 1e3)}) mm, "
        f"({', '.join(f'{v / DEG:g}' for v in BASE_POSE[3:])})°;  upper at "
        f"({', '.join(f'{v:g}' for v in UPPER_POSE[:3] * 1e3)}) mm, "
        f"({', '.join(f'{v / DEG:g}' for v in UPPER_POSE[3:])})°;  leg 1: "
        f"l = {st.length[LEG] * 1e3:.1f} mm, D = {st.stroke[LEG] * 1e3:.1f} mm, "
        rf"$\psi$ = {psi / DEG:.2f}°, $\gamma$ = {gamma / DEG:.2f}°, "
        f"tilt = {st.tilt[LEG] / DEG:.2f}°",
    ])
    tax = fig.add_subplot(gs[1, :])
    tax.axis("off")
    tax.text(0.01, 0.95, text, va="top", ha="left", fontsize=11.5, linespacing=1.75,
             transform=tax.transAxes)
    fig.suptitle("stewart_plan conventions (docs/design.md §1)", fontsize=14, y=0.985)
    fig.subplots_adjust(left=0.01, right=0.99, top=0.92, bottom=0.01)
    out.parent.mkdir(parents=True, exist_ok=True)
    from stewart_plan.plots import savefig_atomic
    savefig_atomic(fig, out, dpi=110)
    plt.close(fig)
    return out


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else Path(__file__).resolve().parent / "conventions.png"
    print(f"wrote {draw(out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

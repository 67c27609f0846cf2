"""Draw docs/heading_convention.png: the vessel frame and the wave heading of the RAOs.

    python docs/make_heading_figure.py [OUT.png]

A plan view of the default box barge (problems/vessels/box_barge.toml) with its frame
(x forward, y to port, z up out of the page) and arrows of the direction the waves
*travel* for headings 0 (following), 90 (beam, travelling to +y), 180 (head) and 270,
plus the mapping to capytaine's ``wave_direction`` and the sign of roll and pitch.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))


def draw(out: str | Path = HERE / "heading_convention.png") -> Path:
    from stewart_plan.bem import load_vessel
    v = load_vessel(HERE.parent / "problems" / "vessels" / "box_barge.toml")
    L, B = v.length_m, v.beam_m
    fig, ax = plt.subplots(figsize=(8.0, 6.4))
    ax.add_patch(plt.Rectangle((-L / 2, -B / 2), L, B, fc="0.85", ec="0.2", lw=1.5))
    ax.text(L / 2 - 3, -6, "bow", ha="right", va="center", fontsize=9)
    ax.text(0, B / 2 - 4, "port (+y)", ha="center", fontsize=8)
    ax.text(0, -B / 2 + 2, "starboard (−y)", ha="center", fontsize=8)
    ax.annotate("", (28, 0), (0, 0), arrowprops=dict(arrowstyle="-|>", lw=2, color="k"))
    ax.annotate("", (0, 28), (0, 0), arrowprops=dict(arrowstyle="-|>", lw=2, color="k"))
    ax.text(29, -3, "x", fontsize=12, weight="bold")
    ax.text(-4, 28, "y", fontsize=12, weight="bold")
    ax.plot(0, 0, "o", mfc="white", mec="k", ms=9)
    ax.plot(0, 0, "k.", ms=4)
    ax.text(-48, -9, "z up (out of page);\norigin on the waterline", fontsize=7)
    R = 88.0
    cases = [(0, "0°: following seas"), (90, "90°: beam seas,\ntravelling to +y"),
             (180, "180°: head seas"), (270, "270°: beam seas,\ntravelling to −y")]
    for deg, label in cases:
        b = math.radians(deg)
        ux, uy = math.cos(b), math.sin(b)
        # the arrow shows the wave travelling in direction beta, drawn through a point
        # upstream of the vessel so that it points *at* (past) the hull
        start = (-R * ux - 0.0 * uy, -R * uy)
        end = (-0.55 * R * ux, -0.55 * R * uy)
        ax.annotate("", end, start, arrowprops=dict(arrowstyle="-|>", lw=2.2, color="tab:blue"))
        for off in (-6, 6):     # wave crests, perpendicular to the travel direction
            cx, cy = -0.72 * R * ux + off * ux, -0.72 * R * uy + off * uy
            ax.plot([cx - 9 * uy, cx + 9 * uy], [cy + 9 * ux, cy - 9 * ux], color="tab:blue",
                    lw=0.8, alpha=0.6)
        lx, ly = -0.78 * R * ux + 14 * uy, -0.78 * R * uy - 14 * ux   # beside the arrow
        ax.text(lx, ly, label, ha="center" if deg in (0, 180) else ("left" if deg == 90 else "right"),
                va="center", fontsize=8.5, color="tab:blue")
    ax.annotate("", (60 * math.cos(math.radians(40)), 60 * math.sin(math.radians(40))),
                (60, 0), arrowprops=dict(arrowstyle="-|>", color="tab:red",
                                         connectionstyle="arc3,rad=0.25"))
    ax.text(52, 24, "β grows\ncounter-clockwise", color="tab:red", fontsize=8)
    ax.set_title("RAO heading convention: heading_deg β = direction the waves travel,\n"
                 "measured from the vessel's x axis (bow) towards y (port); = capytaine's "
                 "wave_direction", fontsize=10)
    ax.text(-112, -112,
            "Signs kept: roll rx is right-handed about x (port side up for rx > 0), pitch ry "
            "about y (bow down for ry > 0).\nLong waves, wave η = a cos(ωt − k(x cos β + y sin β)): "
            "ry → −a k cos β sin(ωt), rx → a k sin β sin(ωt), heave → η.",
            fontsize=7.5, va="top")
    ax.set_xlim(-115, 115)
    ax.set_ylim(-124, 100)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (vessel frame)")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.2)
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


if __name__ == "__main__":
    print(draw(*sys.argv[1:2]))

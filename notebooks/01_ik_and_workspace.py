# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 01 — The generalized inverse kinematics and the workspace
#
# This notebook reproduces the kinematic results of Mohamed & Ali for their 6-UPS platform
# (`Platform.paper()`): the vertical range of the upper joint plane, workspace plots in the
# spirit of the paper's Figs. 10–12, and the leg lengths, speeds, accelerations and
# universal-joint angles ψ, γ (Figs. 16–19) for the two path-tracking scenarios, loaded
# from `problems/`.
#
# The IK is *generalized*: both platforms move, and every leg quantity follows from the two
# poses (docs/design.md §1).  Units: the library works in m, rad, s; the plots show mm and deg.

# %%
# %matplotlib inline
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from stewart_plan import feasibility, workspace
from stewart_plan.geometry import DEG, Platform
from stewart_plan.kinematics import Kinematics
from stewart_plan.problem import load_problem

# the repository's problems/: from $STEWART_PLAN_REPO, else the first parent folder holding one
REPO = os.environ.get("STEWART_PLAN_REPO") or next(
    (f for f in [Path.cwd(), *Path.cwd().parents] if (f / "problems").is_dir()), Path.cwd())
PROBLEMS = Path(REPO) / "problems"
platform = Platform.paper()
kin = Kinematics(platform)
print(f"l_min = {platform.min_length * 1e3:.3f} mm, stroke = {platform.stroke * 1e3:.0f} mm, "
      f"home height = {platform.home_pose()[2] * 1e3:.3f} mm")

# %% [markdown]
# ## Vertical range
#
# With zero rotation and the base at rest, every leg spans the same horizontal chord
# `2 r sin 15°`, so the joint plane's height runs from `sqrt(l_min² − chord²)` to
# `sqrt((l_min + stroke)² − chord²)`.  `workspace.vertical_range` finds the same range by
# searching the full limit check (stroke, joint angles, conditioning); the paper gives
# 415.705 mm to 568.565 mm.

# %%
lo, hi = workspace.vertical_range(kin)
chord = 2 * platform.radius_upper * np.sin(15 * DEG)
lo_formula = np.sqrt(platform.min_length**2 - chord**2)
hi_formula = np.sqrt((platform.min_length + platform.stroke)**2 - chord**2)
print(f"{'':24s}{'lowest':>10s}{'highest':>10s}   (mm)")
print(f"{'search (every limit)':24s}{lo * 1e3:10.3f}{hi * 1e3:10.3f}")
print(f"{'closed form (stroke)':24s}{lo_formula * 1e3:10.3f}{hi_formula * 1e3:10.3f}")
print(f"{'paper':24s}{415.705:10.3f}{568.565:10.3f}")
print(f"difference from the paper at the top: {hi * 1e3 - 568.565:+.3f} mm")

# %%
# Leg stroke and joint angles along the vertical axis (in the spirit of Fig. 10)
z = np.linspace(lo - 0.02, hi + 0.02, 400)
poses = np.zeros((z.size, 6))
poses[:, 2] = z
legs = kin.legs(poses)
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 3.8), layout="constrained")
ax1.plot(z * 1e3, legs.stroke[:, 0] * 1e3, label="every leg (symmetric)")
for bound in (0.0, platform.stroke * 1e3):
    ax1.axhline(bound, color="k", ls="--", lw=1)
for zz in (lo, hi):
    ax1.axvline(zz * 1e3, color="C3", lw=1)
ax1.set_xlabel("height of the upper joint plane z [mm]")
ax1.set_ylabel("stroke D [mm]")
ax1.set_title("stroke; dashed: limits, red: vertical range")
ax2.plot(z * 1e3, np.degrees(legs.psi[:, 0]), label="ψ leg 1")
ax2.plot(z * 1e3, np.degrees(legs.gamma[:, 0]), label="γ leg 1")
ax2.axhline(np.degrees(platform.psi_limit), color="k", ls="--", lw=1, label="joint limit")
ax2.axhline(-np.degrees(platform.psi_limit), color="k", ls="--", lw=1)
ax2.set_xlabel("height of the upper joint plane z [mm]")
ax2.set_ylabel("angle [deg]")
ax2.legend()
plt.show()

# %% [markdown]
# ## Reachable positions and orientations (Figs. 11–12)
#
# At a given height each leg can reach a region of the x–y plane; the platform's workspace
# is their intersection (every leg, every limit, and the conditioning guard).  Below: each
# leg's boundary in its own colour and the common region filled, at three heights.

# %%
heights = [0.45, platform.home_pose()[2], 0.54]
fig, axes = plt.subplots(1, 3, figsize=(14, 4.6), layout="constrained")
for ax, zh in zip(axes, heights):
    reg = workspace.xy_region(kin, zh, resolution=161)
    X, Y = np.meshgrid(reg.x * 1e3, reg.y * 1e3)
    ax.contourf(X, Y, reg.feasible.astype(float), levels=[0.5, 1.5], colors=["#9fd89f"])
    for i in range(6):
        ax.contour(X, Y, reg.leg_margin[i], levels=[0.0], colors=[f"C{i}"], linewidths=1.2)
        ax.plot([], [], color=f"C{i}", label=f"leg {i + 1}")
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(f"z = {zh * 1e3:.1f} mm, zero rotation")
axes[0].legend(fontsize=8, loc="lower left")
plt.show()

# %%
ori = workspace.orientation_workspace(kin, rz=np.radians([0, 20, 40]), resolution=101)
fig, axes = plt.subplots(1, 3, figsize=(14, 4.6), layout="constrained")
RX, RY = np.meshgrid(np.degrees(ori.rx), np.degrees(ori.ry))
for k, ax in enumerate(axes):
    ax.contourf(RX, RY, ori.feasible[k].astype(float), levels=[0.5, 1.5], colors=["#9fd89f"])
    for i in range(6):
        ax.contour(RX, RY, ori.leg_margin[k, i], levels=[0.0], colors=[f"C{i}"], linewidths=1.2)
    ax.set_aspect("equal")
    ax.set_xlabel("rx [deg]")
    ax.set_ylabel("ry [deg]")
    ax.set_title(f"home position, rz = {np.degrees(ori.rz[k]):.0f} deg")
plt.show()

# %% [markdown]
# ## The two path-tracking scenarios (Figs. 15–19)
#
# The paper's path equations were lost from our copy of the text, so
# `problems/paper_scenario1_moving_base.toml` and `paper_scenario2_fixed_base.toml` define
# paths in their spirit (see the comments in the files).  The reference path and the base
# motion give the upper and lower poses with their rates; the generalized IK gives every
# leg quantity, exactly (rates and accelerations from the AD Jacobians).

# %%
scenarios = {}
for name in ("paper_scenario1_moving_base", "paper_scenario2_fixed_base"):
    prob = load_problem(PROBLEMS / f"{name}.toml")
    base = prob.base_trajectory()
    ref = prob.reference(base)
    st = kin.inverse(ref.pose, base.pose, ref.rate, base.rate, ref.acc, base.acc)
    scenarios[name] = (prob, base, ref, st)

fig = plt.figure(figsize=(15, 8), layout="constrained")
home = platform.home_pose()
for k, (name, (prob, base, ref, st)) in enumerate(scenarios.items()):
    ax = fig.add_subplot(2, 3, 3 * k + 1, projection="3d")
    ax.plot(*(ref.pose[:, :3].T * 1e3))
    ax.set(xlabel="x [mm]", ylabel="y [mm]", zlabel="z [mm]", title=f"{name}\nupper centre path")
    ax2 = fig.add_subplot(2, 3, 3 * k + 2)
    ax3 = fig.add_subplot(2, 3, 3 * k + 3)
    for j, dof in enumerate("xyz"):
        ax2.plot(ref.t, (ref.pose[:, j] - home[j]) * 1e3, color=f"C{j}", label=f"upper {dof} − home")
        ax2.plot(base.t, base.pose[:, j] * 1e3, color=f"C{j}", ls="--", label=f"base {dof}")
        ax3.plot(ref.t, np.degrees(ref.pose[:, 3 + j]), color=f"C{j}", label=f"upper r{dof}")
        ax3.plot(base.t, np.degrees(base.pose[:, 3 + j]), color=f"C{j}", ls="--", label=f"base r{dof}")
    ax2.set(xlabel="t [s]", ylabel="position [mm]")
    ax3.set(xlabel="t [s]", ylabel="rotation [deg]")
    ax2.legend(fontsize=7, ncol=2)
    ax3.legend(fontsize=7, ncol=2)
plt.show()


# %%
def plot_legs(name, prob, st, t):
    p = prob.platform
    panels = [
        ("leg length l [mm]", st.length * 1e3,
         [p.min_length * 1e3, (p.min_length + p.stroke) * 1e3]),
        ("leg speed [mm/s]", st.velocity * 1e3, [-p.max_speed * 1e3, p.max_speed * 1e3]),
        ("leg acceleration [mm/s²]", st.acceleration * 1e3,
         [-p.max_accel * 1e3, p.max_accel * 1e3]),
        ("ψ [deg]", np.degrees(st.psi), [-np.degrees(p.psi_limit), np.degrees(p.psi_limit)]),
        ("γ [deg]", np.degrees(st.gamma),
         [-np.degrees(p.gamma_limit), np.degrees(p.gamma_limit)]),
    ]
    fig, axes = plt.subplots(2, 3, figsize=(14, 6), layout="constrained")
    axes = axes.ravel()
    for ax, (label, y, bounds) in zip(axes, panels):
        for i in range(6):
            ax.plot(t, y[:, i], lw=1, label=f"leg {i + 1}")
        for b in bounds:
            ax.axhline(b, color="k", ls="--", lw=1)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(label)
    axes[-1].legend(*axes[0].get_legend_handles_labels(), loc="center")
    axes[-1].axis("off")
    fig.suptitle(f"{name}: dashed lines are the limits")
    plt.show()


for name, (prob, base, ref, st) in scenarios.items():
    plot_legs(name, prob, st, ref.t)

# %% [markdown]
# As the paper reports for its scenarios, every quantity stays inside its limit.  The check
# below confirms it and gives the smallest margin of each limit (negative would mean a
# violation), SI as every result (`m.unit`; `report.json` carries mm and deg).

# %%
for name, (prob, base, ref, st) in scenarios.items():
    rep = feasibility.check_poses(kin, ref.t, ref.pose, base.pose, upper_rate=ref.rate,
                                  upper_acc=ref.acc, lower_rate=base.rate, lower_acc=base.acc,
                                  source=name)
    print(f"{name}: feasible = {rep.feasible}")
    for limit, m in rep.margins.items():
        if m.status != "not checked":
            print(f"    {limit:<12} margin {m.margin:10.4g} {m.unit}")
    assert rep.feasible

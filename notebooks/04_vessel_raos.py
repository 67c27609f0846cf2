# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 4. Vessel RAOs from the BEM solver
#
# The default vessel is a **box barge 100 m x 30 m at 6 m draft** (about 18,450 t,
# KG 7.5 m, `problems/vessels/box_barge.toml`).  `stewart-plan rao` computed its 6-DOF
# response amplitude operators with capytaine; the table ships with the package
# (`stewart_plan/data/rao_box_barge.csv`), so this notebook needs no capytaine.
#
# Heading convention: `heading_deg` is the direction the waves *travel*, from the
# vessel's x axis (bow) towards y (port): 0 following, 90 beam seas travelling to +y,
# 180 head seas (`docs/heading_convention.png`).  The RAOs are those of the centre of
# gravity, with the phase taken against the wave elevation at the frame's origin.

# %%
import json
import math
import os

os.environ.setdefault("MPLBACKEND", "Agg")
import matplotlib.pyplot as plt
import numpy as np

from stewart_plan.bem import default_rao_table, default_rao_table_path

table = default_rao_table()
meta = json.loads(default_rao_table_path().with_suffix(".json").read_text())
T = table.periods_s
print("headings [deg]:", table.headings_deg)
print("periods [s]:", T[0], "...", T[-1], f"({T.size})")
print("natural periods [s]:", {k: round(v, 2) for k, v in meta["natural_periods_s"].items()})
print("GM_T [m]: %.2f" % meta["hydrostatics"]["GM_transverse_m"])

# %% [markdown]
# ## Amplitudes in head, bow-quartering and beam seas
#
# Heave tends to 1 m/m in long waves and has its resonance near 8 s; roll peaks near
# its natural period in beam seas, limited here by the 5 % of critical damping added to
# the potential-flow damping; pitch follows the wave slope in long waves.

# %%
fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
for ax, (j, name, unit, scale) in zip(axes, [(2, "heave", "m/m", 1.0),
                                            (3, "roll", "deg/m", 180 / math.pi),
                                            (4, "pitch", "deg/m", 180 / math.pi)]):
    for b in (180, 150, 120, 90):
        ax.plot(T, np.abs(table.at_heading(b)[j]) * scale, label=f"{b}°")
    ax.axvline(meta["natural_periods_s"].get(name, np.nan), color="0.6", ls=":")
    ax.set_xlabel("wave period [s]")
    ax.set_ylabel(f"{name} amplitude [{unit}]")
    ax.grid(alpha=0.3)
axes[0].legend(title="heading")
fig.tight_layout()

# %% [markdown]
# ## Long waves: the hull rides the surface
#
# For a wave eta = a cos(w t - k (x cos b + y sin b)) the slope at the origin gives
# pitch -> i k cos b and roll -> -i k sin b (as complex RAOs with exp(+i w t)),
# heave -> 1.  The longest period of the table checks this, sign included.

# %%
k = (2 * math.pi / T[-1]) ** 2 / 9.80665
for b in (0, 90, 150, 180, 270):
    H = table.at_heading(b)[:, -1]
    print(f"heading {b:3d}: heave {H[2]:.3f}  pitch/k {H[4] / k:.3f} (expect {1j * math.cos(math.radians(b)):.3f})"
          f"  roll/k {H[3] / k:.3f} (expect {-1j * math.sin(math.radians(b)):.3f})")

# %% [markdown]
# ## Port and starboard
#
# Waves from the other side mirror sway, roll and yaw (the table's headings 210-330 are
# these mirror images): roll keeps its sign, so a sea from starboard rolls the barge the
# other way from a sea from port.

# %%
fig, ax = plt.subplots(figsize=(6.5, 3.6))
for b in (60, 300):
    H = table.at_heading(b)[3]
    ax.plot(T, np.degrees(np.angle(H)), label=f"roll phase, heading {b}°")
ax.set_xlabel("wave period [s]")
ax.set_ylabel("phase [deg]")
ax.legend()
ax.grid(alpha=0.3)
fig.tight_layout()
print("roll(300) = -roll(60):", np.allclose(table.at_heading(300)[3], -table.at_heading(60)[3]))

# %% [markdown]
# ## Between the headings
#
# A sea state at any heading interpolates the table: the *complex* RAO, by a periodic
# cubic spline in heading (the table's 12 headings go round the circle), so roll passes
# through zero in head seas and changes sign.  In long waves roll should follow
# H_roll(90) sin b; the spline keeps to that between the 30 deg steps.

# %%
from stewart_plan import motion

barge = motion.HeadingRAOTable.from_rao_set(table)     # what rao_file = "builtin:box_barge" loads
w_long = np.array([2 * math.pi / T[-1]])
bs = np.arange(0.0, 360.5, 2.5)
roll = np.array([barge.response(w_long, math.radians(b))[3, 0] for b in bs])
law = barge.response(w_long, math.radians(90))[3, 0] * np.sin(np.radians(bs))
fig, ax = plt.subplots(figsize=(6.5, 3.4))
ax.plot(bs, roll.imag / k, label="interpolated, Im H_roll / k")
ax.plot(table.headings_deg, table.rao[:, 3, -1].imag / k, "o", label="tabulated")
ax.plot(bs, law.imag / k, "k:", label="H_roll(90) sin b")
ax.set(xlabel="heading [deg]", ylabel="long-wave roll / wave slope")
ax.legend(fontsize=8)
ax.grid(alpha=0.3)
fig.tight_layout()
print("largest departure from the sin law: %.2f %%"
      % (100 * np.max(np.abs(roll - law)) / abs(law).max()))

# %% [markdown]
# ## The base motion at two deck positions
#
# The RAOs are those of the centre of gravity (1.5 m above the waterline, amidships).
# A platform sits on deck, and its base moves as that deck point: the vessel's
# rotation times the lever arm adds to the translation (`[base] platform_position_m`,
# `motion.DeckPoint`, with exact rates and accelerations).  Two places on a deck 6 m
# above the waterline, so 4.5 m above the centre of gravity: amidships `[0, 0, 4.5]`
# and near the bow `[40, 0, 4.5]`, in the same sea: Hs 2 m, Tp 9 s, bow-quartering
# waves from port (165 deg), full scale.

# %%
sea = motion.SeaState(2.0, 9.0, heading_deg=165.0, rao=table, seed=3)
positions = {"amidships": [0.0, 0.0, 4.5], "bow": [40.0, 0.0, 4.5]}
t = np.arange(0.0, 600.0, 0.1)
tracks = {name: motion.DeckPoint(sea, r).evaluate(t) for name, r in positions.items()}
for name, tr in tracks.items():
    print(f"{name:>9}: heave RMS {tr.pose[:, 2].std():.2f} m, max |dz/dt| "
          f"{np.abs(tr.rate[:, 2]).max():.2f} m/s, max |d2z/dt2| {np.abs(tr.acc[:, 2]).max():.2f}"
          f" m/s2; surge RMS {tr.pose[:, 0].std():.2f} m, sway RMS {tr.pose[:, 1].std():.2f} m")
mid, bow = tracks["amidships"], tracks["bow"]
# the difference is the pitch lever arm: exactly -40 sin(pitch) (the z of Rz Ry Rx (40, 0, 0))
print("bow - amidships heave vs -40 sin(pitch): max difference %.1e m of %.2f m"
      % (np.abs(bow.pose[:, 2] - mid.pose[:, 2] + 40 * np.sin(mid.pose[:, 4])).max(),
         np.abs(bow.pose[:, 2] - mid.pose[:, 2]).max()))
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 3.6))
show = t <= 120
for name, tr in tracks.items():
    ax1.plot(t[show], tr.pose[show, 2], label=name)
    ax2.plot(t[show], tr.rate[show, 2], label=name)
ax1.set(xlabel="t [s] (full scale)", ylabel="base heave [m]")
ax2.set(xlabel="t [s] (full scale)", ylabel="base heave speed [m/s]")
ax1.legend()
for ax in (ax1, ax2):
    ax.grid(alpha=0.3)
fig.tight_layout()

# %% [markdown]
# ## What that does to compensation
#
# `problems/barge_bow_sea_state.toml` puts the paper's platform in this sea at 1:25
# Froude scale (so 40 m forward is 1.6 m on the model).  We plan both positions with
# `pipeline.plan_problem` on the first 6 s, holding the top still in {abs}.  Amidships,
# exact inversion keeps every limit and the top holds still, with the legs at about a
# third of their speed limit.  At the bow the base heaves three to four times as far,
# faster than the 100 mm/s legs can follow: the plan keeps every limit by giving up some
# heave and pitch (the residual), with the legs on their speed and acceleration limits.
# Its largest heave residual falls on the last knot, the horizon's edge: there exact
# inversion asks 137 mm/s of the legs, and a plan cut off at 6 s cannot prepare for it as
# it prepares for the demands inside its horizon (before 5.9 s the residual stays under
# 1.7 mm; planned over 8 s, it is 0.2 mm at 6 s).

# %%
import copy
from pathlib import Path

from stewart_plan import pipeline
from stewart_plan.files import load_toml
from stewart_plan.kinematics import Kinematics
from stewart_plan.problem import parse_problem

REPO = os.environ.get("STEWART_PLAN_REPO") or next(
    (f for f in [Path.cwd(), *Path.cwd().parents] if (f / "problems").is_dir()), Path.cwd())
source = Path(REPO) / "problems" / "barge_bow_sea_state.toml"
data = load_toml(source)
kin = None
results = {}
for name, r in positions.items():
    d = copy.deepcopy(data)
    d["base"]["platform_position_m"] = r
    prob = parse_problem(d, str(source)).with_duration(6.0)
    kin = kin or Kinematics(prob.platform)
    res = results[name] = pipeline.plan_problem(prob, kin, with_baseline=False)
    legs, p = res.plan.legs, prob.platform
    ref_base = res.plan.base
    print(f"{name:>9}: base heave {1e3 * np.ptp(ref_base[:, 2]):.0f} mm peak to peak; "
          f"compensated {res.compensated}, every limit kept {res.check.feasible}; residual "
          f"z max {1e3 * res.residual.z.max:.2f} mm, ry max {np.degrees(res.residual.ry.max):.3f} deg")
    print(f"{'':>9}  limits used: stroke {1e3 * legs.stroke.min():.0f}..{1e3 * legs.stroke.max():.0f}"
          f" of 0..{1e3 * p.stroke:.0f} mm, speed {100 * np.abs(legs.velocity).max() / p.max_speed:.0f} %,"
          f" acceleration {100 * np.abs(legs.acceleration).max() / p.max_accel:.0f} %")
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 3.6))
for name, res in results.items():
    ax1.plot(res.plan.t, res.plan.residual[:, 2] * 1e3, label=name)
    ax2.plot(res.plan.t, np.abs(res.plan.legs.velocity).max(axis=1) * 1e3, label=name)
ax2.axhline(kin.platform.max_speed * 1e3, color="k", ls="--", lw=1)
ax1.set(xlabel="t [s] (model scale)", ylabel="heave residual [mm]")
ax2.set(xlabel="t [s] (model scale)", ylabel="fastest leg [mm/s]", title="dashed: speed limit")
ax1.legend()
for ax in (ax1, ax2):
    ax.grid(alpha=0.3)
fig.tight_layout()

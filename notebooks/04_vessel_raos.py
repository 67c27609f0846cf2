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
plt.close("all")

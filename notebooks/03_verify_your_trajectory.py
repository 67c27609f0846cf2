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
# # 03 — Verify your own trajectory
#
# You have a motion of your own — upper-platform poses from a CAD tool, a recorded test, a
# trajectory generator — and want to know whether the platform can do it: which leg or
# joint leaves its range, when, and by how much.  `feasibility.check_csv` (and the
# `stewart-plan check` command) read a CSV, detect whether it holds poses or leg setpoints,
# and check every limit.
#
# Pose CSV columns: `t_s, x_m, y_m, z_m, rx_deg, ry_deg, rz_deg` (upper platform in {abs}),
# optionally `base_x_m, …` for a moving lower platform (absent: base at rest).  Other unit
# suffixes (`_mm`, `_rad`) are accepted.

# %%
# %matplotlib inline
import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from stewart_plan import feasibility
from stewart_plan.cli import main
from stewart_plan.geometry import Platform

platform = Platform.paper()
z_home = platform.home_pose()[2]

# %% [markdown]
# ## A trajectory to check
#
# An 8 s motion over a base at rest, sampled at 200 Hz: an 85 mm heave oscillation about
# the home height (period 8 s) and a roll oscillation (period 4 s) that grows to 12°.
# Written in millimetres, to show the unit suffixes.

# %%
t = np.arange(0, 8.0 + 1e-9, 0.005)
z_mm = z_home * 1e3 + 85 * np.sin(2 * np.pi * t / 8.0)
rx_deg = 12.0 * (t / 8.0) * np.sin(2 * np.pi * t / 4.0)
zeros = np.zeros_like(t)
data = np.column_stack([t, zeros, zeros, z_mm, rx_deg, zeros, zeros])
np.savetxt("my_motion.csv", data, delimiter=",", comments="", fmt="%.6f",
           header="t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg")
print(Path("my_motion.csv").read_text().splitlines()[:3])

# %% [markdown]
# ## Check it from Python

# %%
report = feasibility.check_csv("my_motion.csv", platform)
print(report.table(max_violations=12))

# %% [markdown]
# The table lists every limit with its smallest margin (negative: violated), the leg and
# the time, then each violation interval: one maximal time interval in which one leg breaks
# one limit, with the worst value reached.  The same data is in the report object, SI
# (`v.unit`: m, rad, m/s, ...; `v.to_dict()` gives the table's mm, deg, mm/s):

# %%
first = report.first_violation
print(f"first violation: {first.limit} on leg {first.leg} from t = {first.t_start_s:.3f} s "
      f"to {first.t_end_s:.3f} s, worst {first.worst:.4g} {first.unit}")
by_limit = {}
for v in report.violations:
    by_limit.setdefault(v.limit, set()).add(v.leg)
print({k: sorted(legs) for k, legs in by_limit.items()})

# %%
tr = report.trajectory
p = platform
fig, axes = plt.subplots(1, 3, figsize=(15, 3.6), layout="constrained")
panels = [("stroke D [mm]", tr.stroke * 1e3, [0, p.stroke * 1e3]),
          ("leg speed [mm/s]", tr.velocity * 1e3, [-p.max_speed * 1e3, p.max_speed * 1e3]),
          ("ψ [deg]", np.degrees(tr.psi), [-np.degrees(p.psi_limit), np.degrees(p.psi_limit)])]
for ax, (label, y, bounds) in zip(axes, panels):
    for i in range(6):
        ax.plot(tr.t, y[:, i], lw=1, label=f"leg {i + 1}")
    for b in bounds:
        ax.axhline(b, color="k", ls="--", lw=1)
    ax.set(xlabel="t [s]", ylabel=label)
for v in report.violations:          # shade the violation intervals
    ax = {"stroke_min": axes[0], "stroke_max": axes[0], "speed": axes[1],
          "psi": axes[2]}.get(v.limit)
    if ax is not None:
        ax.axvspan(v.t_start_s, v.t_end_s, color="C3", alpha=0.15, lw=0)
axes[0].legend(fontsize=7, ncol=2)
plt.show()

# %% [markdown]
# ## The same from the command line
#
# `stewart-plan check my_motion.csv --json report.json` prints the table and writes the
# JSON report (docs/design.md §6); the exit code is 0 when feasible, 1 when a limit is
# violated, 2 for bad input.  Here it runs in-process:

# %%
rc = main(["check", "my_motion.csv", "--json", "report.json"])
print("exit code:", rc)
assert rc == 1

# %%
doc = json.loads(Path("report.json").read_text())
print("feasible:", doc["feasible"], "| limits:", doc["limits"])
print(json.dumps(doc["violations"][0], indent=2))
print(json.dumps(doc["margins"]["stroke_max"], indent=2))

# %% [markdown]
# ## Fix the motion and check again
#
# Reduce the heave to 40 mm and the final roll to 6°: every margin becomes positive and
# the command exits 0.

# %%
data[:, 3] = z_home * 1e3 + 40 * np.sin(2 * np.pi * t / 8.0)
data[:, 4] = 6.0 * (t / 8.0) * np.sin(2 * np.pi * t / 4.0)
np.savetxt("my_motion_fixed.csv", data, delimiter=",", comments="", fmt="%.6f",
           header="t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg")
rc = main(["check", "my_motion_fixed.csv"])
print("exit code:", rc)
assert rc == 0

# %% [markdown]
# ## Bad input is named, not guessed
#
# A wrong column name, a missing value or a non-increasing time gives a one-line message
# with the file, line and column, and exit code 2:

# %%
Path("broken.csv").write_text("t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg\n0,0,0,0.49,0,0,0\n0.01,0,0,oops,0,0,0\n")
rc = main(["check", "broken.csv"])
print("exit code:", rc)
assert rc == 2

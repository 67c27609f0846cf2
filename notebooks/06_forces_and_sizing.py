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
# # 06 — Forces and power on a moving deck, and sizing an actuator
#
# The legs of a platform on a ship carry the payload's weight and inertia, and their own,
# while the deck accelerates and turns under them: even with the top held still in the
# world, the deck's motion loads the actuators.  This notebook
#
# 1. computes the forces of a payload held still while the deck heaves, and checks them
#    against Newton's second law of the payload alone;
# 2. shows the forces and powers the default run needs, against the paper platform's
#    assumed actuator limits;
# 3. sizes an actuator: what each limit would have to be for the motion, by exact
#    inversion and by the plan (`stewart-plan size`).

# %%
# %matplotlib inline
import json
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from stewart_plan import Platform
from stewart_plan.cli import main
from stewart_plan.dynamics import Dynamics
from stewart_plan.payload import Payload
from stewart_plan.pipeline import plan_problem
from stewart_plan.problem import default_problem

REPO = os.environ.get("STEWART_PLAN_REPO") or next(
    (f for f in [Path.cwd(), *Path.cwd().parents] if (f / "problems").is_dir()), Path.cwd())
PROBLEMS = Path(REPO) / "problems"

# %% [markdown]
# ## 1. A payload held still on a heaving deck
#
# The paper's platform with massless legs (`preset = "none"`) carries 40 kg whose centre
# of mass sits on the axis, 0.1 m above the top.  The deck heaves 50 mm at 2 s; the top is
# held at its home pose in the world, so the legs shorten and lengthen with the deck.  With
# massless legs and the top still, the legs' vertical forces must carry exactly the
# payload's weight, m g, whatever the deck does: the deck's motion changes the legs'
# lengths, not the payload's momentum.

# %%
platform = Platform.from_mapping({"preset": "none"})
payload = Payload(mass_kg=40.0, com_m=[0.0, 0.0, 0.1], inertia_kg_m2=[0.4, 0.4, 0.6, 0, 0, 0])
dyn = Dynamics(platform, payload)
t = np.linspace(0.0, 4.0, 401)
w = 2 * np.pi / 2.0
base = np.zeros((t.size, 6))
base[:, 2] = 0.05 * np.sin(w * t)
base_rate = np.zeros_like(base)
base_rate[:, 2] = 0.05 * w * np.cos(w * t)
base_acc = np.zeros_like(base)
base_acc[:, 2] = -0.05 * w**2 * np.sin(w * t)
upper = np.tile(platform.home_pose(), (t.size, 1))          # the top held at home in {abs}
loads = dyn.loads(upper, base, None, base_rate, None, base_acc)
# the legs' forces along their unit vectors give the force on the top
from stewart_plan import Kinematics  # noqa: E402
legs = Kinematics(platform).inverse(upper, base)
f_top = np.einsum("ni,nik->nk", loads.force, legs.unit)          # (N, 3) N on the top
print(f"vertical force on the top {f_top[:, 2].min():.3f} .. {f_top[:, 2].max():.3f} N; "
      f"m g = {payload.mass_kg * 9.80665:.3f} N")
assert np.allclose(f_top[:, 2], payload.mass_kg * 9.80665, rtol=1e-9)

# %% [markdown]
# Now the top moves with the deck instead (the legs locked at mid-stroke, riding the
# base): the payload accelerates with the deck, and the legs carry m (g + a).

# %%
riding = np.tile(platform.home_pose(), (t.size, 1)) + base
loads_r = dyn.loads(riding, base, base_rate, base_rate, base_acc, base_acc)
legs_r = Kinematics(platform).inverse(riding, base)
f_r = np.einsum("ni,nik->nk", loads_r.force, legs_r.unit)
want = payload.mass_kg * (9.80665 + base_acc[:, 2])
print(f"largest difference from m (g + a): {np.abs(f_r[:, 2] - want).max():.2e} N")
fig, ax = plt.subplots(figsize=(8, 3))
ax.plot(t, f_top[:, 2], label="top held still: m g")
ax.plot(t, f_r[:, 2], label="top riding the deck: m (g + a)")
ax.set_xlabel("t [s]")
ax.set_ylabel("vertical force on the top [N]")
ax.legend()
ax.grid(alpha=0.3)
plt.show()

# %% [markdown]
# ## 2. The forces the default run needs
#
# The built-in default problem (`stewart-plan run` without a file) is the paper's platform
# on a model-scale sea state, with a 40 kg payload.  Its plan carries the forces and
# powers of every leg; the paper preset assumes a small electric actuator of 1 kN push and
# pull, 150 W per leg and 500 W in all.

# %%
problem = default_problem().with_duration(10.0)
print(problem.payload)
res = plan_problem(problem, with_baseline=False)
tr = res.check.trajectory
p = problem.platform
fig, axs = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
axs[0].plot(tr.t, tr.force)
axs[0].axhline(p.max_push_force, color="k", ls="--", lw=1, label="push limit")
axs[0].axhline(-p.max_pull_force, color="k", ls=":", lw=1, label="pull limit")
axs[0].set_ylabel("leg force [N]")
axs[0].legend(loc="lower right")
axs[1].plot(tr.t, tr.power)
axs[1].axhline(p.max_leg_power, color="k", ls="--", lw=1)
axs[1].axhline(-p.max_leg_power, color="k", ls="--", lw=1)
axs[1].set_ylabel("leg power [W]")
axs[1].set_xlabel("t [s]")
plt.show()
for k in ("push_force", "pull_force", "leg_power", "total_power"):
    m = res.check.margins[k]
    print(f"{k:12s} margin {m.margin:10.2f} {m.unit}")

# %% [markdown]
# ## 3. Sizing an actuator
#
# `size_problem` (and `stewart-plan size`) reports, for every limit, what the motion
# demands: by exact inversion of the reference (`required`: what an actuator must deliver
# to cancel the motion exactly) and by the plan (`planned`: what the planner, keeping
# every limit, asks of it), with the margin and the usage (1 = at the limit).

# %%
from stewart_plan.sizing import size_problem, size_table  # noqa: E402

sized = size_problem(problem)
print(size_table(sized.entries))

# %% [markdown]
# An actuator for this motion needs at least the exact inversion's push, pull, speed and
# power; with a design factor of 1.5 on the forces and powers.  Its stroke is not the
# highest stroke reached: the home pose sits at mid-stroke, so it needs twice the
# motion's largest excursion from mid-stroke (the stroke's usage times the stroke).  The
# entries are SI (m, m/s, N, W; `e.unit`); the table above and `size.json` carry mm,
# mm/s, N, W:

# %%
mid = p.stroke / 2
low, high = sized.entries["stroke_min"].required, sized.entries["stroke_max"].required
print(f"{'stroke':12s} reached {low:.4g} .. {high:.4g} m -> rate it at "
      f"{2 * max(high - mid, mid - low):10.4g} m (the paper preset: {p.stroke})")
for name in ("speed", "accel", "push_force", "pull_force", "leg_power",
             "total_power"):
    e = sized.entries[name]
    need = e.required
    factor = 1.5 if name in ("push_force", "pull_force", "leg_power", "total_power") else 1.0
    print(f"{name:12s} required {need:10.4g} {e.unit:6s} -> rate it at "
          f"{factor * need:10.4g} {e.unit} (the paper preset: {e.limit})")

# %% [markdown]
# The same from the command line, with `size.json` and the usage plots:

# %%
out = Path("out_size")
code = main(["size", str(PROBLEMS / "offshore_gangway_sea_state.toml"), "-o", str(out),
             "--duration", "5"])
print("exit code", code)
doc = json.loads((out / "size.json").read_text())
print({k: round(v["usage"], 3) for k, v in doc["limits"].items() if v["usage"] is not None})

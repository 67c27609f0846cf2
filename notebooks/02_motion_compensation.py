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
# # 02 — Motion compensation end to end
#
# Disturbance → plan → smoothing → check → export, through the Python API, on
# `problems/sea_state_beyond_envelope.toml`: a model-scale sea state larger than the
# platform can cancel.  The planner returns the best compromise that keeps every limit;
# the naive baseline (exact inversion, then legs clipped to the stroke) is shown for
# comparison.  To keep the notebook quick, it plans the first 5 s of the 30 s record.

# %%
# %matplotlib inline
import json
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from stewart_plan import export, feasibility, pipeline, smoothing
from stewart_plan.geometry import DEG
from stewart_plan.kinematics import Kinematics
from stewart_plan.problem import load_problem

# the repository's problems/: from $STEWART_PLAN_REPO, else the first parent folder holding one
REPO = os.environ.get("STEWART_PLAN_REPO") or next(
    (f for f in [Path.cwd(), *Path.cwd().parents] if (f / "problems").is_dir()), Path.cwd())
PROBLEMS = Path(REPO) / "problems"
DOF_LABELS = ["x [mm]", "y [mm]", "z [mm]", "rx [deg]", "ry [deg]", "rz [deg]"]
TO_FILE = np.array([1e3, 1e3, 1e3, 1 / DEG, 1 / DEG, 1 / DEG])  # SI -> mm, deg

# %% [markdown]
# ## 1. The disturbance

# %%
prob = load_problem(PROBLEMS / "sea_state_beyond_envelope.toml").with_duration(5.0)
print(prob.description)
kin = Kinematics(prob.platform)
base = prob.base_trajectory()           # lower-platform pose, rate, acceleration at the knots
fig, axes = plt.subplots(2, 3, figsize=(13, 5), sharex=True, layout="constrained")
for j, ax in enumerate(axes.flat):
    ax.plot(base.t, base.pose[:, j] * TO_FILE[j])
    ax.set_ylabel("base " + DOF_LABELS[j])
for ax in axes[1]:
    ax.set_xlabel("t [s]")
plt.show()

# %% [markdown]
# ## 2. The plan
#
# `pipeline.plan_problem` builds the reference (hold the home pose still in {abs}),
# solves the compensation NLP where exact inversion would break a limit (a Gauss–Newton
# SQP on a banded interior-point QP, `sqp+bandqp`; IPOPT is its fallback), checks the
# plan with exact rates and computes the clipping baseline.

# %%
result = pipeline.plan_problem(prob, kin)
plan = result.plan
print("solver:", plan.solver.solver, plan.solver.text, "|", plan.solver.iterations,
      "iterations in", f"{plan.solver.solve_time_s:.3f} s")
print("compensated everywhere:", result.compensated, "| plan keeps every limit:",
      result.check.feasible, "| baseline keeps every limit:", result.baseline_check.feasible)
for dof, r in result.residual.to_report().items():      # in mm and deg, as report.json
    print(f"  residual {dof:<7} RMS {r['rms']:8.3f}   max {r['max']:8.3f}")

# %% [markdown]
# ### Plan residual vs the clipping baseline
#
# The residual is the upper platform's world pose minus the reference.  The baseline
# inverts exactly and clips the legs at their stroke ends: it ignores the 100 mm/s speed
# limit (the dotted speeds below reach twice that) and jumps where it clips.  Its residual
# is smaller only because it breaks the limits.  The plan keeps every limit — the legs
# ride the speed limit — and gives up position instead, mostly heave, spread over time.

# %%
bl = result.baseline
fig, axes = plt.subplots(2, 3, figsize=(13, 5.5), sharex=True, layout="constrained")
for j, ax in enumerate(axes.flat):
    ax.plot(bl.t, bl.residual[:, j] * TO_FILE[j], color="C3", lw=1, label="baseline (clip)")
    ax.plot(plan.t, plan.residual[:, j] * TO_FILE[j], color="C0", label="plan")
    ax.set_ylabel("residual " + DOF_LABELS[j])
for ax in axes[1]:
    ax.set_xlabel("t [s]")
axes[0, 0].legend()
plt.show()

p = prob.platform
fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(13, 3.8), layout="constrained")
for i in range(6):
    ax1.plot(plan.t, plan.legs.stroke[:, i] * 1e3, color=f"C{i}", label=f"leg {i + 1}")
    ax1.plot(bl.t, bl.commanded_stroke[:, i] * 1e3, color=f"C{i}", ls=":", lw=1)
    ax2.plot(plan.t, plan.legs.velocity[:, i] * 1e3, color=f"C{i}")
    ax2.plot(bl.t, bl.legs.velocity[:, i] * 1e3, color=f"C{i}", ls=":", lw=1)
for b in (0, p.stroke * 1e3):
    ax1.axhline(b, color="k", ls="--", lw=1)
for b in (-p.max_speed * 1e3, p.max_speed * 1e3):
    ax2.axhline(b, color="k", ls="--", lw=1)
ax1.set(xlabel="t [s]", ylabel="stroke D [mm]", title="solid: plan, dotted: baseline")
ax2.set(xlabel="t [s]", ylabel="leg speed [mm/s]", title="dashed: limits")
ax1.legend(fontsize=7, ncol=3)
plt.show()

# %% [markdown]
# ## 3. Smoothing
#
# Ruckig moves the six actuators from knot to knot with bounded jerk, at the controller
# rate (1 kHz), with a homing move from mid-stroke before `t = 0` and a parking move after
# the end.

# %%
knots = smoothing.KnotStates.from_leg_states(plan.t, plan.legs)
sp = smoothing.smooth(prob.platform, knots, rate_hz=1000.0)
print(f"{sp.t.size} setpoints, t = {sp.t[0]:.3f} .. {sp.t[-1]:.3f} s")
fig, ax = plt.subplots(figsize=(10, 3.5), layout="constrained")
for i in range(6):
    ax.plot(sp.t, sp.stroke[:, i] * 1e3, color=f"C{i}", lw=1, label=f"leg {i + 1}")
    ax.plot(plan.t[::25], plan.legs.stroke[::25, i] * 1e3, ".", color=f"C{i}", ms=3)
ax.axvline(0, color="grey", lw=1)
ax.set(xlabel="t [s]", ylabel="stroke D [mm]",
       title="setpoints at 1 kHz (lines) through the plan's knots (dots)")
ax.legend(fontsize=7, ncol=6)
plt.show()

# %% [markdown]
# ## 4. Check the setpoints

# %%
check = feasibility.check_setpoints(prob.platform, sp.t, sp.stroke, sp.velocity,
                                    sp.acceleration, source="setpoints")
print(check.table())

# %% [markdown]
# ## 5. Export

# %%
files = export.write_setpoints(sp, "nb02_out", platform=prob.platform, report=check)
for kind, path in files.items():
    print(f"{kind:5s} {path}  ({Path(path).stat().st_size} bytes)")
print(Path(files["csv"]).read_text().splitlines()[0][:120], "...")

# %% [markdown]
# ## All of it in one call
#
# `pipeline.run_problem` (what `stewart-plan run` does) chains the same steps, gates the
# setpoints by forward kinematics at the controller rate, and writes `plan.csv`,
# `report.json`, the setpoint files and the figures.  Here on the sea state the platform
# fully compensates (first 5 s):

# %%
ok = load_problem(PROBLEMS / "sea_state_model_scale_ok.toml").with_duration(5.0)
run = pipeline.run_problem(ok, "nb02_run", figures=False, progress=False)
report = json.loads(run.files.report_json.read_text())
print("exit code", run.exit_code, "| compensated:", report["compensated"],
      "| feasible:", report["feasible"])
print("files:", sorted(name for name, _ in run.files.items()))

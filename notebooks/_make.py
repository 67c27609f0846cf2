"""Generate the notebooks in this folder (outputs stripped) from the cell sources below.

Edit the cells here, then run ``python notebooks/_make.py``; the test suite executes
every generated notebook top to bottom (``tests/test_notebooks.py``).  Each notebook
finds the repository (for ``problems/``) through the environment variable
``STEWART_PLAN_REPO`` (the tests set it), else by walking up from the working folder;
everything it writes goes to the working folder.
"""
from __future__ import annotations

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent

FIND_REPO = '''\
def find_repo() -> Path:
    """The repository root: $STEWART_PLAN_REPO, else the first parent holding problems/."""
    env = os.environ.get("STEWART_PLAN_REPO")
    if env:
        return Path(env)
    for folder in [Path.cwd(), *Path.cwd().parents]:
        if (folder / "problems").is_dir():
            return folder
    raise FileNotFoundError("set STEWART_PLAN_REPO to the stewart_plan repository")


PROBLEMS = find_repo() / "problems"'''


def md(text: str):
    return new_markdown_cell(text.strip("\n"))


def code(text: str):
    return new_code_cell(text.strip("\n"))


# --------------------------------------------------------------------------- 01

NB01 = [
    md("""
# 01 — The generalized inverse kinematics and the workspace

This notebook reproduces the kinematic results of Mohamed & Ali for their 6-UPS platform
(`Platform.paper()`): the vertical range of the upper joint plane, workspace plots in the
spirit of the paper's Figs. 10–12, and the leg lengths, speeds, accelerations and
universal-joint angles ψ, γ (Figs. 16–19) for the two path-tracking scenarios, loaded
from `problems/`.

The IK is *generalized*: both platforms move, and every leg quantity follows from the two
poses (DESIGN.md §2).  Units: the library works in m, rad, s; the plots show mm and deg.
"""),
    code(f"""
%matplotlib inline
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from stewart_plan import feasibility, workspace
from stewart_plan.geometry import Platform
from stewart_plan.kinematics import Kinematics
from stewart_plan.problem import load_problem

{FIND_REPO}
DEG = np.pi / 180
platform = Platform.paper()
kin = Kinematics(platform)
print(f"l_min = {{platform.min_length * 1e3:.3f}} mm, stroke = {{platform.stroke * 1e3:.0f}} mm, "
      f"home height = {{platform.home_pose()[2] * 1e3:.3f}} mm")
"""),
    md("""
## Vertical range

With zero rotation and the base at rest, every leg spans the same horizontal chord
`2 r sin 15°`, so the joint plane's height runs from `sqrt(l_min² − chord²)` to
`sqrt((l_min + stroke)² − chord²)`.  `workspace.vertical_range` finds the same range by
searching the full limit check (stroke, joint angles, conditioning); the paper gives
415.705 mm to 568.565 mm.
"""),
    code("""
lo, hi = workspace.vertical_range(kin)
chord = 2 * platform.radius_upper * np.sin(15 * DEG)
lo_formula = np.sqrt(platform.min_length**2 - chord**2)
hi_formula = np.sqrt((platform.min_length + platform.stroke)**2 - chord**2)
print(f"{'':24s}{'lowest':>10s}{'highest':>10s}   (mm)")
print(f"{'search (every limit)':24s}{lo * 1e3:10.3f}{hi * 1e3:10.3f}")
print(f"{'closed form (stroke)':24s}{lo_formula * 1e3:10.3f}{hi_formula * 1e3:10.3f}")
print(f"{'paper':24s}{415.705:10.3f}{568.565:10.3f}")
print(f"difference from the paper at the top: {hi * 1e3 - 568.565:+.3f} mm")
"""),
    code("""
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
"""),
    md("""
## Reachable positions and orientations (Figs. 11–12)

At a given height each leg can reach a region of the x–y plane; the platform's workspace
is their intersection (every leg, every limit, and the conditioning guard).  Below: each
leg's boundary in its own colour and the common region filled, at three heights.
"""),
    code("""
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
"""),
    code("""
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
"""),
    md("""
## The two path-tracking scenarios (Figs. 15–19)

The paper's path equations were lost from our copy of the text, so
`problems/paper_scenario1_moving_base.toml` and `paper_scenario2_fixed_base.toml` define
paths in their spirit (see the comments in the files).  The reference path and the base
motion give the upper and lower poses with their rates; the generalized IK gives every
leg quantity, exactly (rates and accelerations from the AD Jacobians).
"""),
    code("""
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
    ax.set(xlabel="x [mm]", ylabel="y [mm]", zlabel="z [mm]", title=f"{name}\\nupper centre path")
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
"""),
    code("""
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
"""),
    md("""
As the paper reports for its scenarios, every quantity stays inside its limit.  The check
below confirms it and gives the smallest margin of each limit (negative would mean a
violation).
"""),
    code("""
for name, (prob, base, ref, st) in scenarios.items():
    rep = feasibility.check_poses(kin, ref.t, ref.pose, base.pose, upper_rate=ref.rate,
                                  upper_acc=ref.acc, lower_rate=base.rate, lower_acc=base.acc,
                                  source=name)
    print(f"{name}: feasible = {rep.feasible}")
    for limit, m in rep.margins.items():
        if m.status != "not checked":
            print(f"    {limit:<12} margin {m.margin:10.3f} {m.unit}")
    assert rep.feasible
"""),
]

# --------------------------------------------------------------------------- 02

NB02 = [
    md("""
# 02 — Motion compensation end to end

Disturbance → plan → smoothing → check → export, through the Python API, on
`problems/sea_state_beyond_envelope.toml`: a model-scale sea state larger than the
platform can cancel.  The planner returns the best compromise that keeps every limit;
the naive baseline (exact inversion, then legs clipped to the stroke) is shown for
comparison.  To keep the notebook quick, it plans the first 5 s of the 30 s record.
"""),
    code(f"""
%matplotlib inline
import json
import os
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from stewart_plan import export, feasibility, pipeline, smoothing
from stewart_plan.kinematics import Kinematics
from stewart_plan.problem import load_problem

{FIND_REPO}
DOF_LABELS = ["x [mm]", "y [mm]", "z [mm]", "rx [deg]", "ry [deg]", "rz [deg]"]
TO_FILE = np.array([1e3, 1e3, 1e3, 180 / np.pi, 180 / np.pi, 180 / np.pi])  # SI -> mm, deg
"""),
    md("## 1. The disturbance"),
    code("""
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
"""),
    md("""
## 2. The plan

`pipeline.plan_problem` builds the reference (hold the home pose still in {abs}),
solves the compensation NLP (IPOPT) where exact inversion would break a limit, checks
the plan with exact rates and computes the clipping baseline.
"""),
    code("""
result = pipeline.plan_problem(prob, kin)
plan = result.plan
print("solver:", {k: plan.solver[k] for k in ("status", "iterations", "solve_time_s")})
print("compensated everywhere:", result.compensated, "| plan keeps every limit:",
      result.check.feasible, "| baseline keeps every limit:", result.baseline_check.feasible)
for dof, r in result.residual.items():
    print(f"  residual {dof:<7} RMS {r['rms']:8.3f}   max {r['max']:8.3f}")
"""),
    md("""
### Plan residual vs the clipping baseline

The residual is the upper platform's world pose minus the reference.  The baseline
inverts exactly and clips the legs at their stroke ends: it ignores the 100 mm/s speed
limit (the dotted speeds below reach twice that) and jumps where it clips.  Its residual
is smaller only because it breaks the limits.  The plan keeps every limit — the legs
ride the speed limit — and gives up position instead, mostly heave, spread over time.
"""),
    code("""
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
"""),
    md("""
## 3. Smoothing

Ruckig moves the six actuators from knot to knot with bounded jerk, at the controller
rate (1 kHz), with a homing move from mid-stroke before `t = 0` and a parking move after
the end.
"""),
    code("""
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
"""),
    md("## 4. Check the setpoints"),
    code("""
check = feasibility.check_setpoints(prob.platform, sp.t, sp.stroke, sp.velocity,
                                    sp.acceleration, source="setpoints")
print(check.table())
"""),
    md("## 5. Export"),
    code("""
files = export.write_setpoints(sp, "nb02_out", platform=prob.platform,
                               feasible=check.feasible)
for kind, path in files.items():
    print(f"{kind:5s} {path}  ({Path(path).stat().st_size} bytes)")
print(Path(files["csv"]).read_text().splitlines()[0][:120], "...")
"""),
    md("""
## All of it in one call

`pipeline.run_problem` (what `stewart-plan run` does) chains the same steps, gates the
setpoints by forward kinematics at the controller rate, and writes `plan.csv`,
`report.json`, the setpoint files and the figures.  Here on the sea state the platform
fully compensates (first 5 s):
"""),
    code("""
ok = load_problem(PROBLEMS / "sea_state_model_scale_ok.toml").with_duration(5.0)
run = pipeline.run_problem(ok, "nb02_run", figures=False, progress=False)
report = json.loads(Path(run.files["report.json"]).read_text())
print("exit code", run.exit_code, "| compensated:", report["compensated"],
      "| feasible:", report["feasible"])
print("files:", sorted(Path(f).name for f in run.files.values()))
"""),
]

# --------------------------------------------------------------------------- 03

NB03 = [
    md("""
# 03 — Verify your own trajectory

You have a motion of your own — upper-platform poses from a CAD tool, a recorded test, a
trajectory generator — and want to know whether the platform can do it: which leg or
joint leaves its range, when, and by how much.  `feasibility.check_csv` (and the
`stewart-plan check` command) read a CSV, detect whether it holds poses or leg setpoints,
and check every limit.

Pose CSV columns: `t_s, x_m, y_m, z_m, rx_deg, ry_deg, rz_deg` (upper platform in {abs}),
optionally `base_x_m, …` for a moving lower platform (absent: base at rest).  Other unit
suffixes (`_mm`, `_rad`) are accepted.
"""),
    code("""
%matplotlib inline
import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from stewart_plan import feasibility
from stewart_plan.cli import main
from stewart_plan.geometry import Platform

platform = Platform.paper()
z_home = platform.home_pose()[2]
"""),
    md("""
## A trajectory to check

An 8 s motion over a base at rest, sampled at 200 Hz: an 85 mm heave oscillation about
the home height (period 8 s) and a roll oscillation (period 4 s) that grows to 12°.
Written in millimetres, to show the unit suffixes.
"""),
    code("""
t = np.arange(0, 8.0 + 1e-9, 0.005)
z_mm = z_home * 1e3 + 85 * np.sin(2 * np.pi * t / 8.0)
rx_deg = 12.0 * (t / 8.0) * np.sin(2 * np.pi * t / 4.0)
zeros = np.zeros_like(t)
data = np.column_stack([t, zeros, zeros, z_mm, rx_deg, zeros, zeros])
np.savetxt("my_motion.csv", data, delimiter=",", comments="", fmt="%.6f",
           header="t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg")
print(Path("my_motion.csv").read_text().splitlines()[:3])
"""),
    md("## Check it from Python"),
    code("""
report = feasibility.check_csv("my_motion.csv", platform)
print(report.table(max_violations=12))
"""),
    md("""
The table lists every limit with its smallest margin (negative: violated), the leg and
the time, then each violation interval: one maximal time interval in which one leg breaks
one limit, with the worst value reached.  The same data is in the report object:
"""),
    code("""
first = report.first_violation
print(f"first violation: {first.limit} on leg {first.leg} from t = {first.t_start_s:.3f} s "
      f"to {first.t_end_s:.3f} s, worst {first.worst:.2f} {first.unit}")
by_limit = {}
for v in report.violations:
    by_limit.setdefault(v.limit, set()).add(v.leg)
print({k: sorted(legs) for k, legs in by_limit.items()})
"""),
    code("""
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
"""),
    md("""
## The same from the command line

`stewart-plan check my_motion.csv --json report.json` prints the table and writes the
JSON report (DESIGN.md §7); the exit code is 0 when feasible, 1 when a limit is
violated, 2 for bad input.  Here it runs in-process:
"""),
    code("""
rc = main(["check", "my_motion.csv", "--json", "report.json"])
print("exit code:", rc)
assert rc == 1
"""),
    code("""
doc = json.loads(Path("report.json").read_text())
print("feasible:", doc["feasible"], "| limits:", doc["limits"])
print(json.dumps(doc["violations"][0], indent=2))
print(json.dumps(doc["margins"]["stroke_max"], indent=2))
"""),
    md("""
## Fix the motion and check again

Reduce the heave to 40 mm and the final roll to 6°: every margin becomes positive and
the command exits 0.
"""),
    code("""
data[:, 3] = z_home * 1e3 + 40 * np.sin(2 * np.pi * t / 8.0)
data[:, 4] = 6.0 * (t / 8.0) * np.sin(2 * np.pi * t / 4.0)
np.savetxt("my_motion_fixed.csv", data, delimiter=",", comments="", fmt="%.6f",
           header="t_s,x_mm,y_mm,z_mm,rx_deg,ry_deg,rz_deg")
rc = main(["check", "my_motion_fixed.csv"])
print("exit code:", rc)
assert rc == 0
"""),
    md("""
## Bad input is named, not guessed

A wrong column name, a missing value or a non-increasing time gives a one-line message
with the file, line and column, and exit code 2:
"""),
    code("""
Path("broken.csv").write_text("t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg\\n0,0,0,0.49,0,0,0\\n0.01,0,0,oops,0,0,0\\n")
rc = main(["check", "broken.csv"])
print("exit code:", rc)
assert rc == 2
"""),
]

NOTEBOOKS = {
    "01_ik_and_workspace.ipynb": NB01,
    "02_motion_compensation.ipynb": NB02,
    "03_verify_your_trajectory.ipynb": NB03,
}


def build(name: str, cells) -> nbformat.NotebookNode:
    nb = new_notebook(cells=cells)
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    for i, cell in enumerate(nb.cells):
        cell["id"] = f"{name[:2]}-{i:02d}"      # stable ids: regenerating changes nothing
    nbformat.validate(nb)
    return nb


def main() -> None:
    for name, cells in NOTEBOOKS.items():
        nbformat.write(build(name, cells), HERE / name)
        print(HERE / name)


if __name__ == "__main__":
    main()

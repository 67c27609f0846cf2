"""Fuzz cases of the exit-code contract, with the harness of ``test_fuzz``: TOML nested
to any depth at any key, output folders that cannot be made or written, and motions
too short for some of their rates.

Besides the harness's invariants (exit 0/1/2, no traceback or internal error, one line
on exit 2, no partial output, verdicts qualified when a limit goes unchecked) each
category asserts its own exit code: nesting beyond the limit is bad input (2, naming
the file and line), an unwritable folder is exit 1 naming it, a name that is no folder
is bad input, and a short motion never claims a rate it cannot compute.
"""
from __future__ import annotations

import os
import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import fuzz_cases as n
from fuzz_harness import case_dir, previous_run, run_case
from stewart_plan.files import MAX_TOML_NESTING


pytestmark = pytest.mark.usefixtures("own_kernel_cache")


POSES = ("t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg\n"
         + "".join(f"{0.01 * i:.2f},0,0,{0.49 + 0.0005 * i:.4f},0,0,{0.1 * i:.1f}\n"
                   for i in range(8)))
#: a small problem, by section; problem_text puts one more key into it
SECTIONS = {"problem": ['name = "nest"'], "base": ['kind = "sines"', "duration_s = 0.5"],
            "planner": ["dt_s = 0.01"]}
SINES = ["[[base.sines]]", 'dof = "z"', "amplitude_mm = 5.0", "period_s = 4.0"]


def problem_text(section: str = "", key: str = "", line: str = "", padding: int = 0) -> str:
    """The small problem with ``line`` (setting ``key``) in ``[section]``."""
    secs = {k: list(v) for k, v in SECTIONS.items()}
    if section:
        body = secs.setdefault(section, [])
        body[:] = [ln for ln in body if not ln.startswith(key + " =")] + [""] * padding + [line]
    out = []
    for name, lines in secs.items():
        out += [f"[{name}]"] + lines
    if (section, key) != ("base", "sines"):
        out += SINES
    return "\n".join(out) + "\n"


# --------------------------------------------------------------------------- TOML nesting

#: (section, key) places a nested value can go; "" is the top level of a platform file
PLACES = [("planner", "weights"), ("base", "sines"), ("base", "duration_s"),
          ("reference", "pose_mm_deg"), ("spec", "z_mm"), ("platform", "max_speed_mm_s"),
          ("problem", "name"), ("bogus", "key")]
depths = st.one_of(st.integers(1, 8), st.integers(MAX_TOML_NESTING - 2, MAX_TOML_NESTING + 2),
                   st.integers(60, 3000))


def nested_value(depth: int, kinds: list[str]) -> str:
    """A value nested ``depth`` levels: arrays and inline tables as ``kinds`` say."""
    opens, closes = [], []
    for i in range(depth):
        if kinds[i % len(kinds)] == "array":
            opens.append("[")
            closes.append("]")
        else:
            opens.append("{k = ")
            closes.append("}")
    return "".join(opens) + "1" + "".join(reversed(closes))


@settings(max_examples=n(40))
@given(depth=depths, kinds=st.lists(st.sampled_from(["array", "table"]), min_size=1,
                                    max_size=3),
       place=st.sampled_from(PLACES), file=st.sampled_from(["problem", "platform"]),
       padding=st.integers(0, 3))
def test_fuzz_toml_nesting(depth, kinds, place, file, padding):
    section, key = place
    with case_dir() as d:
        line = f"{key} = {nested_value(depth, kinds)}"
        if file == "problem":
            text = problem_text(section, key, line, padding)
            f = d / "problem.toml"
            out = d / "out"
            previous_run(out)
            argv, dirs = ["plan", str(f), "-o", str(out), "--quiet"], [out]
        else:
            text = "[platform]\n" + "\n" * padding + line + "\n"
            f = d / "platform.toml"
            motion = d / "poses.csv"
            motion.write_text(POSES)
            argv, dirs = ["check", str(motion), "--platform", str(f)], []
        f.write_text(text)
        at = text.splitlines().index(line) + 1
        rc, err = run_case("toml_nesting", argv, dirs, {f.name: text})
        if depth > MAX_TOML_NESTING:
            assert rc == 2 and f"{f}:{at}: arrays or inline tables nested" in err, err


# --------------------------------------------------------------------------- output folders

#: destinations that cannot be written (exit 1) or name no folder (exit 2)
UNWRITABLE = ["/proc/stewart_plan_fuzz", "/proc/stewart_plan_fuzz/a/b", "/proc",
              "/sys/stewart_plan_fuzz"]
NO_FOLDER = ["{file}", "{file}/sub", ""]


@settings(max_examples=n(30))
@given(dest=st.sampled_from(UNWRITABLE + NO_FOLDER),
       command=st.sampled_from(["check", "codegen", "plan", "smooth"]))
def test_fuzz_output_folders(dest, command):
    with case_dir() as d:
        afile = d / "a_file"
        afile.write_text("mine")
        out = dest.replace("{file}", str(afile))
        motion = d / "poses.csv"
        motion.write_text(POSES)
        problem = d / "problem.toml"
        problem.write_text(problem_text())
        plan = d / "plan.csv"
        plan.write_text("t_s,x_m\n0,0\n")     # never read: the folder is refused first
        argv = {"check": ["check", str(motion), "-o", out],
                "codegen": ["codegen", "-o", out],
                "plan": ["plan", str(problem), "-o", out, "--quiet"],
                "smooth": ["smooth", str(plan), "-o", out]}[command]
        rc, err = run_case("output_folder", argv, [], {"argv": " ".join(argv)})
        if dest in UNWRITABLE:
            assert rc == 1 and f"error: {out}: cannot write the output" in err, err
        else:
            assert rc == 2, err
        assert afile.read_text() == "mine"


# --------------------------------------------------------------------------- short motions

@settings(max_examples=n(30))
@given(rows=st.integers(1, 6), kind=st.sampled_from(["poses", "D", "Dv", "Dva"]),
       step=st.sampled_from([0.001, 0.01, 0.1]), heave=st.floats(0.0, 0.02))
def test_fuzz_short_motions(rows, kind, step, heave):
    """The samples needed per rate, by how many differences give it: poses 2, 3, 4 for
    speed, accel and jerk; setpoints as many fewer as rates are given."""
    if kind == "poses":
        head = "t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg"
        body = [f"{i * step:.4f},0,0,{0.49 + heave * i * i:.6f},0,0,0" for i in range(rows)]
        # the forces and powers need the poses' accelerations
        order = {"speed": 1, "accel": 2, "jerk": 3, "push_force": 2, "pull_force": 2,
                 "leg_power": 2, "total_power": 2}
    else:
        cols = [f"D{j}_mm" for j in range(1, 7)]
        cols += [f"v{j}_mm_s" for j in range(1, 7)] if "v" in kind else []
        cols += [f"a{j}_mm_s2" for j in range(1, 7)] if "a" in kind else []
        head = "t_s," + ",".join(cols)
        body = []
        for i in range(rows):
            vals = [75 + 1e3 * heave * i * i] * 6
            vals += [2e3 * heave * i / step] * 6 if "v" in kind else []
            vals += [2e3 * heave / step ** 2 / 10] * 6 if "a" in kind else []
            body.append(f"{i * step:.4f}," + ",".join(f"{x:.6f}" for x in vals))
        acc = 0 if "a" in kind else (1 if "v" in kind else 2)
        order = {"speed": 0 if "v" in kind else 1, "accel": acc, "jerk": acc + 1}
    text = "\n".join([head] + body) + "\n"
    with case_dir() as d:
        f = d / "motion.csv"
        f.write_text(text)
        rc, err, out = run_case("short_motion", ["check", str(f)], [], {"motion.csv": text},
                                want_stdout=True)
        assert rc in (0, 1), err
        for limit, d_order in order.items():
            row = next(ln for ln in out.splitlines() if re.match(rf"{limit}\s", ln))
            short = rows < d_order + 1
            assert ("not checked (needs at least" in row) == short, (limit, row)
        verdict = next(ln for ln in out.splitlines() if "FEASIBLE" in ln)
        unchecked = [k for k, o in order.items() if rows < o + 1]
        if unchecked:
            assert ", ".join(unchecked) + f" (too few samples: {rows})" in verdict, verdict

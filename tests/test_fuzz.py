"""Fuzz suite: hostile problem files, platform files, CSVs, plans,
setpoint files, API arguments, mutated ``problems/*.toml``, signals, a full disk and
hostile ``--json`` targets (links, FIFOs, devices, folders, sockets).

Every case runs ``stewart-plan`` in-process (``stewart_plan.cli.main``) under a time
limit and checks the invariants in ``fuzz_harness``: exit 0/1/2, no traceback, one line
on exit 2, no partial or mixed output folder, no hang.  Signals run the command as a
subprocess.  The default ("ci") hypothesis profile runs a fixed-seed subset of a few
hundred cases; ``HYPOTHESIS_PROFILE=long python -m pytest tests/test_fuzz.py`` runs
twenty times as many random ones.  Generated problems keep ``duration_s <= 2`` so that
no valid case plans for long.

The CSV files are also generated with the reader's own classes of damage (bare CR line
ends, over-long fields, unterminated quotes, NUL bytes, invalid UTF-8):
``CSV_READER_CLASSES``.
"""
from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import fuzz_cases as n
from fuzz_harness import (CASE_TIMEOUT_S, case_dir, previous_run, run_case, snapshot,
                          toml_dumps)
from helpers import z_sine_problem

ROOT = Path(__file__).resolve().parent.parent
PROBLEMS = sorted((ROOT / "problems").glob("*.toml"))
CSV_READER_CLASSES = True


pytestmark = pytest.mark.usefixtures("own_kernel_cache")


# --------------------------------------------------------------------------- values

huge_int = st.integers(min_value=2**63, max_value=10**400) | st.integers(max_value=-2**63,
                                                                          min_value=-10**400)
bad_number = st.sampled_from([0, -1, -1e-300, 1e-300, 1e300, -1e300, float("nan"),
                              float("inf"), float("-inf"), 10**30]) | huge_int
wrong_type = st.sampled_from(["", "abc", "1.0", True, False, [], [1, 2], {"a": 1}])


def value(good):
    """Mostly a good value (a file holds many keys: one bad key in ~4 files is enough to
    reach every code path); sometimes an out-of-range number or a wrong type."""
    # (hypothesis biases integers to their bounds, so the choice is a sampled list with the
    # good value first, which is what it leans to)
    return seeded.flatmap(
        lambda r: (lambda u: good if u > 0.06 else bad_number if u > 0.03 else wrong_type)(
            r.random()))


#: a random.Random seeded by hypothesis: uniform (hypothesis leans its own integers and
#: sampled lists to their ends), and the same in every derandomized run
seeded = st.integers(0, 2**32 - 1).map(random.Random)


def rarely(draw, k: int) -> bool:
    """True about once in k + 1 draws."""
    return draw(seeded).random() < 1 / (k + 1)


def optional_keys(**strategies):
    """A dict holding a random subset of the keys, each from its strategy."""
    return st.fixed_dictionaries({}, optional=strategies)


DOFS = ["x", "y", "z", "rx", "ry", "rz"]
@st.composite
def sine(draw):
    dof = draw(value(st.sampled_from(DOFS)))
    e = {"dof": dof}
    amp = "amplitude_mm" if dof in ("x", "y", "z") else "amplitude_deg"
    if rarely(draw, 10):
        amp = draw(st.sampled_from(["amplitude_mm", "amplitude_deg", "amplitude_m", None]))
    if amp:
        e[amp] = draw(value(st.floats(0, 40) if amp == "amplitude_mm" else st.floats(0, 5)))
    if not rarely(draw, 10):
        e["period_s"] = draw(value(st.floats(0.5, 10)))
    if draw(st.booleans()):
        e["phase_deg"] = draw(value(st.floats(-180, 180)))
    return e


sine = sine()
def anchors(paper):
    """The paper's anchor angles, each moved a little or set to an exact 0/90/180 deg."""
    moves = st.sampled_from([0.0, 0.0, 5.0, -5.0, 12.5, -12.5, 30.0, "0", "90", "180"])
    return st.lists(moves, min_size=6, max_size=6).map(
        lambda m: [float(x) if isinstance(x, str) else a + x for a, x in zip(paper, m)])


platform_table = optional_keys(
    preset=value(st.just("paper")),
    name=value(st.text(max_size=30)),
    joint_model=value(st.sampled_from(["paper", "hardware"])),
    radius_mm=value(st.floats(120, 260)),
    radius_upper_mm=value(st.floats(120, 260)),
    anchors_upper_deg=value(anchors([15, 105, 135, 225, 255, 345])),
    anchors_lower_deg=value(anchors([45, 75, 165, 195, 285, 315])),
    min_length_mm=value(st.floats(380, 480)),
    stroke_mm=value(st.floats(60, 250)),
    joint_limit_deg=value(st.floats(10, 40)),
    max_speed_mm_s=value(st.floats(20, 400)),
    max_accel_mm_s2=value(st.floats(200, 5000)),
    min_conditioning=value(st.floats(0, 0.1)),
)
base_table = st.one_of(
    optional_keys(kind=st.just("rest"), duration_s=value(st.floats(0.05, 2)),
                  offset_mm_deg=value(st.lists(st.floats(-20, 20), min_size=6, max_size=6))),
    st.fixed_dictionaries({"kind": st.just("sines"), "duration_s": value(st.floats(0.05, 2)),
                           "sines": st.lists(sine, min_size=1, max_size=3) | st.just([])},
                          optional={"ramp_s": value(st.floats(0, 1))}),
    st.fixed_dictionaries({"kind": st.just("sea_state"), "duration_s": value(st.floats(0.05, 2)),
                           "hs_m": value(st.floats(0.01, 0.5)), "tp_s": value(st.floats(2, 12)),
                           "scale": value(st.floats(5, 20))},
                          optional={"n_components": value(st.integers(1, 30)),
                                    "seed": value(st.integers(0, 100)),
                                    "gamma": value(st.floats(1, 5))}),
    optional_keys(kind=value(st.sampled_from(["csv", "nonsense"])), file=st.just("missing.csv")),
)
planner_table = optional_keys(
    dt_s=value(st.sampled_from([0.01, 0.02, 0.005])),
    jerk_weight_s=value(st.floats(0, 0.1)),
    control_every=value(st.integers(0, 5)),
    buffer_s=value(st.floats(0, 2)),
    horizon_s=value(st.sampled_from([0.0, 0.5, 1.0])),
    max_iter=value(st.integers(1, 50)),
    weights=value(st.lists(st.floats(0, 2), min_size=6, max_size=6)),
    initial=value(st.sampled_from(["reference", "home"])),
    solver=value(st.sampled_from(["sqp"])),
)
problem_doc = st.fixed_dictionaries(
    {"base": base_table},
    optional={
        "problem": optional_keys(name=value(st.text(max_size=20))),
        "platform": platform_table,
        "reference": optional_keys(kind=value(st.sampled_from(["hold", "path"])),
                                   pose_mm_deg=value(st.lists(st.floats(-10, 10), min_size=6,
                                                              max_size=6)),
                                   sines=st.lists(sine, max_size=2)),
        "planner": planner_table,
        "smoothing": optional_keys(rate_hz=value(st.sampled_from([100.0, 200.0, 500.0, 1000.0])),
                                   homing=value(st.booleans()), parking=value(st.booleans())),
        "export": optional_keys(formats=value(st.lists(st.sampled_from(["csv", "json", "npz",
                                                                        "h"]), max_size=4)),
                                rate_hz=value(st.sampled_from([100.0, 50.0])),
                                units=value(st.sampled_from(["mm", "m"])),
                                c_type=value(st.sampled_from(["float", "int32"]))),
    })


# --------------------------------------------------------------------------- problem TOMLs

@settings(max_examples=n(70))
@given(doc=problem_doc, command=st.sampled_from(["plan", "run"]), prev=st.booleans(),
       bom=st.booleans())
def test_fuzz_problem_files(doc, command, prev, bom):
    with case_dir() as d:
        text = toml_dumps(doc)
        f = d / "problem.toml"
        f.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode("utf-8"))
        out = d / "out"
        if prev:
            previous_run(out)
        argv = [command, str(f), "-o", str(out), "--quiet"]
        if command == "run":
            argv.append("--no-figures")
        run_case("problem_toml", argv, [out], {"problem.toml": text})


# --------------------------------------------------------------------------- platform TOMLs

POSES = ("t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg\n"
         + "".join(f"{0.01 * i:.2f},0,0,{0.49 + 0.0005 * i:.4f},0,0,{0.1 * i:.1f}\n"
                   for i in range(8)))


@settings(max_examples=n(40))
@given(table=platform_table, top_level=st.booleans(), unknown=st.sampled_from([False] * 9 + [True]),
       command=st.sampled_from(["check", "check", "codegen", "workspace_json"]))
def test_fuzz_platform_files(table, top_level, command, unknown):
    if unknown:
        table = dict(table, bogus_key=1)
    with case_dir() as d:
        text = toml_dumps(table if top_level else {"platform": table})
        f = d / "platform.toml"
        f.write_text(text, encoding="utf-8")
        motion = d / "poses.csv"
        motion.write_text(POSES)
        out = d / "out"
        if command == "check":
            argv = ["check", str(motion), "--platform", str(f), "--json", str(d / "r.json")]
            dirs = []
        elif command == "codegen":
            argv, dirs = ["codegen", "-o", str(out), "--platform", str(f)], [out]
        else:  # the envelope search is slow: only the platform parsing, through check
            argv = ["check", str(motion), "--platform", str(f)]
            dirs = []
        run_case("platform_toml", argv, dirs, {"platform.toml": text})


@settings(max_examples=n(6))
@given(name=st.text(min_size=1, max_size=40))
def test_fuzz_codegen_names_compile(name):
    """Any platform name gives C that compiles (the name is escaped in the comment)."""
    from stewart_plan import Platform
    from stewart_plan.codegen import generate_c
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    with case_dir() as d:
        generate_c(Platform.paper(name=name), d)
        proc = subprocess.run([cc, "-fsyntax-only", *map(str, d.glob("*.c"))],
                              capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0, proc.stderr


# --------------------------------------------------------------------------- CSVs

POSE_COLS = ["t_s", "t_ms", "x_m", "x_mm", "y_m", "z_m", "z_mm", "rx_deg", "rx_rad", "ry_deg",
             "rz_deg", "base_x_m", "base_z_mm", "base_rx_deg"]
LEG_COLS = [f"D{i}_mm" for i in range(1, 7)] + [f"v{i}_mm_s" for i in range(1, 7)] + \
           [f"a{i}_mm_s2" for i in range(1, 4)]
odd_cells = st.sampled_from(["", "abc", "nan", "inf", "-inf", "1e400", " 3 ", "0x10", "1,5",
                             "--1", "1e-400", "٣", "1_000", "Infinity", "1e", "+", "1e300",
                             "-1e300", "1e7"])
if CSV_READER_CLASSES:
    odd_cells = odd_cells | st.sampled_from(['"open', "\x00", "9" * 200000, "\r"])


def cell(col: str, i: int, base: bool = False):
    if base and not col.startswith("t_"):      # a log: still (random values jump faster
        good = st.just({"z_m": "0.4923", "z_mm": "492.3"}.get(col, "0") if base == "path"
                       else "0")             # than any actuator follows)
    elif col.startswith("t_"):
        good = st.just(f"{i * (10 if col == 't_ms' else 0.01):g}")
    elif col.startswith("D"):
        good = st.floats(0, 150).map(lambda v: f"{v:.4f}")
    elif col.startswith(("v", "a")):
        good = st.floats(-200, 200).map(lambda v: f"{v:.4f}")
    elif col in ("z_m",):
        good = st.floats(0.47, 0.51).map(lambda v: f"{v:.5f}")
    elif col == "z_mm":
        good = st.floats(470, 510).map(lambda v: f"{v:.3f}")
    else:
        good = st.floats(-0.01, 0.01).map(lambda v: f"{v:.5f}")
    return good


WELL_FORMED = [["t_s", "x_m", "y_m", "z_m", "rx_deg", "ry_deg", "rz_deg"],
               ["t_s", "x_m", "y_m", "z_m", "rx_deg", "ry_deg", "rz_deg", "base_x_m",
                "base_z_mm", "base_rx_deg"],
               ["t_s"] + [f"D{i}_mm" for i in range(1, 7)],
               ["t_s"] + [f"D{i}_mm" for i in range(1, 7)] + [f"v{i}_mm_s" for i in range(1, 7)]]


@st.composite
def csv_text(draw, pool=POSE_COLS + LEG_COLS, well_formed=WELL_FORMED, base=False):
    if draw(st.booleans()):   # a file of the right shape, damaged a little below
        cols = list(draw(st.sampled_from(well_formed)))
    else:
        cols = draw(st.lists(st.sampled_from(pool), min_size=1, max_size=10, unique=True))
    if rarely(draw, 6):                      # a column the readers must refuse
        cols.insert(draw(st.integers(0, len(cols))), draw(st.sampled_from(["junk", "", "1.5"])))
    if not rarely(draw, 4):
        cols = ["t_s"] + [c for c in cols if c != "t_s"]
    nrows = draw(st.sampled_from(list(range(5, 15)) * 3 + list(range(5))))
    rows = []
    for i in range(nrows):
        r = [draw(cell(c, i, base)) for c in cols]
        if rarely(draw, 3 * nrows):          # about one file in four: one odd cell
            r[draw(st.integers(0, len(r) - 1))] = draw(odd_cells)
        if rarely(draw, 80):
            r = r[:-1]                      # a short row
        rows.append(",".join(r))
    lines = [",".join(cols)] + rows
    if rarely(draw, 6):
        lines.insert(draw(st.integers(0, len(lines))), "# a comment")
    if rarely(draw, 6):
        lines.insert(draw(st.integers(0, len(lines))), "")
    end = draw(st.sampled_from(["\n", "\r\n"] + (["\r"] if CSV_READER_CLASSES else [])))
    text = end.join(lines) + (end if draw(st.booleans()) else "")
    if rarely(draw, 8):
        text = "\ufeff" + text
    return text


@settings(max_examples=n(60))
@given(text=csv_text(), joint=st.sampled_from([None, "paper", "hardware"]), plots=st.booleans())
def test_fuzz_motion_csvs(text, joint, plots):
    with case_dir() as d:
        f = d / "motion.csv"
        f.write_text(text, encoding="utf-8", newline="")
        out = d / "plots"
        argv = ["check", str(f), "--json", str(d / "report.json")]
        if joint:
            argv += ["--joint-model", joint]
        dirs = []
        if plots and text.count("\n") < 6:  # plots are slow; only for short files
            argv += ["-o", str(out)]
            dirs = [out]
        run_case("motion_csv", argv, dirs, {"motion.csv": text}, csv_path=str(f))


@settings(max_examples=n(30))
@given(data=st.data(), role=st.sampled_from(["base", "path"]),
       cutoff=value(st.sampled_from([5.0, 2.0])))
def test_fuzz_base_and_path_csvs(data, role, cutoff):
    """A log as the base motion, or as the reference path (both smoothed by a spline)."""
    text = data.draw(csv_text(pool=["t_s", "x_m", "y_m", "z_m", "z_mm", "rx_deg", "ry_deg",
                                    "rz_deg"], well_formed=WELL_FORMED[:1], base=role))
    with case_dir() as d:
        log = d / "log.csv"
        log.write_text(text, encoding="utf-8", newline="")
        if role == "base":
            doc = {"base": {"kind": "csv", "file": "log.csv", "cutoff_hz": cutoff}}
        else:
            doc = {"base": {"duration_s": 0.03},
                   "reference": {"kind": "path", "file": "log.csv", "cutoff_hz": cutoff}}
        p = d / "problem.toml"
        p.write_text(toml_dumps(doc))
        out = d / "out"
        run_case("base_path_csv", ["plan", str(p), "-o", str(out), "--quiet", "--no-baseline"],
                 [out], {"log.csv": text, "problem.toml": toml_dumps(doc)})


# --------------------------------------------------------------------------- plans, setpoints

@pytest.fixture(scope="module")
def real_outputs(tmp_path_factory):
    """plan.csv and setpoints.csv of a real 1 s run (the mutation seeds)."""
    d = tmp_path_factory.mktemp("seed_run")
    p = d / "p.toml"
    p.write_text("[base]\nkind = 'sines'\nduration_s = 1.0\nramp_s = 0.5\n[[base.sines]]\n"
                 "dof = 'z'\namplitude_mm = 10\nperiod_s = 2.0\n[export]\nformats = ['csv']\n")
    from stewart_plan.cli import main
    assert main(["run", str(p), "-o", str(d / "out"), "--no-figures", "--quiet"]) == 0
    plan = (d / "out" / "plan.csv").read_text()
    sp = (d / "out" / "setpoints.csv").read_text().splitlines()
    return plan, "\n".join(sp[:400]) + "\n"   # the homing part is enough for the checks


def mutate_table(text: str, draw) -> str:
    lines = text.splitlines()
    header, rows = lines[0].split(","), [r.split(",") for r in lines[1:]]
    for _ in range(draw(st.integers(0, 3))):
        op = draw(st.sampled_from(["drop_col", "rename_col", "scale_col", "cell", "drop_rows",
                                   "dup_row", "swap_rows", "truncate", "nan", "shift_time"]))
        j = draw(st.integers(0, len(header) - 1)) if header else 0
        if op == "drop_col" and len(header) > 1:
            del header[j]
            rows = [r[:j] + r[j + 1:] for r in rows]
        elif op == "rename_col" and header:
            header[j] = draw(st.sampled_from(["x_mm", "D7_mm", "t_ms", "z_m", "zz", "D1_m",
                                              header[j] + "_deg"]))
        elif op == "scale_col" and rows:
            f = draw(st.sampled_from([0.0, -1.0, 1.001, 1.5, 10.0, 1e6]))
            for r in rows:
                if j < len(r):
                    try:
                        r[j] = f"{float(r[j]) * f:.9g}"
                    except ValueError:
                        pass
        elif op == "cell" and rows:
            k = draw(st.integers(0, len(rows) - 1))
            if j < len(rows[k]):
                rows[k][j] = draw(odd_cells | st.floats(-1e3, 1e3).map(lambda v: f"{v:g}"))
        elif op == "drop_rows" and rows:
            keep = draw(st.integers(len(rows) // 2, len(rows)) | st.integers(0, 4))
            rows = rows[:keep] if draw(st.booleans()) else rows[len(rows) - keep:]
        elif op == "dup_row" and rows:
            k = draw(st.integers(0, len(rows) - 1))
            rows.insert(k, list(rows[k]))
        elif op == "swap_rows" and len(rows) > 1:
            k = draw(st.integers(0, len(rows) - 2))
            rows[k], rows[k + 1] = rows[k + 1], rows[k]
        elif op == "nan" and rows:
            rows[draw(st.integers(0, len(rows) - 1))][min(j, len(rows[0]) - 1)] = "nan"
        elif op == "shift_time" and rows:
            for r in rows:
                try:
                    r[0] = f"{float(r[0]) + 1e6:.9g}"
                except (ValueError, IndexError):
                    pass
    text = "\n".join([",".join(header)] + [",".join(r) for r in rows]) + "\n"
    if rarely(draw, 9):   # cut at a line end (a cut inside a field is the
        cut = draw(st.integers(0, len(text)))        # CSV reader's business)
        text = text[:text.rfind("\n", 0, cut) + 1]
    return text


@settings(max_examples=n(40))
@given(data=st.data(), rate=st.sampled_from([None, None, None, "1000", "500", "300", "1e9",
                                            "nan", "0"]),
       extra=st.sampled_from([[], [], [], ["--no-homing"], ["--units", "m"],
                              ["--formats", "csv,h"], ["--export-rate-hz", "7"],
                              ["--formats", ""]]))
def test_fuzz_plan_files(real_outputs, data, rate, extra):
    plan = mutate_table(real_outputs[0], data.draw)
    with case_dir() as d:
        f = d / "plan.csv"
        f.write_text(plan)
        out = d / "out"
        previous_run(out)
        argv = ["smooth", str(f), "-o", str(out)] + extra
        if rate:
            argv += ["--rate-hz", rate]
        run_case("plan_csv", argv, [out], {"plan.csv": plan})


@settings(max_examples=n(30))
@given(data=st.data())
def test_fuzz_setpoint_files(real_outputs, data):
    sp = mutate_table(real_outputs[1], data.draw)
    with case_dir() as d:
        f = d / "setpoints.csv"
        f.write_text(sp)
        run_case("setpoint_csv", ["check", str(f), "--json", str(d / "r.json")], [],
                 {"setpoints.csv": sp}, csv_path=str(f))


# --------------------------------------------------------------------------- API arguments

def arrays(max_rows=5):
    return st.one_of(
        st.none(), st.just("abc"), st.just([1, 2]), st.just(np.zeros((2, 5))),
        st.just(np.zeros((0, 6))), st.just(np.zeros((2, 3, 6))),
        st.integers(1, max_rows).flatmap(lambda k: st.lists(
            st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64)
                     | st.floats(-0.6, 0.6), min_size=6, max_size=6),
            min_size=k, max_size=k)).map(np.array),
        st.just(np.tile([0, 0, 0.49, 0, 0, 0], (3, 1)).astype(complex)),
    )


#: TypeErrors that betray a missing check (numpy or Python internals, not our message)
_INTERNAL = ("ufunc", "not subscriptable", "unsupported operand", "'NoneType' object",
             "object of type", "iteration over a 0-d array", "cannot be interpreted")


@settings(max_examples=n(80))
@given(which=st.sampled_from(["inverse", "legs", "forward", "check_poses", "check_setpoints",
                              "conditioning", "sines"]),
       a=arrays(), b=arrays(), c=arrays(),
       tol=st.sampled_from([1e-10, float("nan"), -1.0, "x", 0.0, 1e-3]))
def test_fuzz_api_arguments(kin, which, a, b, c, tol):
    from stewart_plan.errors import SolverError, StewartInputError
    from stewart_plan.feasibility import check_poses, check_setpoints
    from stewart_plan.motion import Sines
    from fuzz_harness import COUNTS
    COUNTS["api_arguments"] += 1
    calls = {
        "inverse": lambda: kin.inverse(a, b, c),
        "legs": lambda: kin.legs(a, b),
        "forward": lambda: kin.forward(a, b, tol=tol),
        "check_poses": lambda: check_poses(kin, np.arange(len(a)) * 0.01
                                           if isinstance(a, np.ndarray) and a.ndim else a, a, b),
        "check_setpoints": lambda: check_setpoints(kin.platform, np.arange(3) * 0.01, a, b, c),
        "conditioning": lambda: kin.conditioning_of(a),
        "sines": lambda: Sines([("z", tol, 2.0)]).evaluate(a),
    }
    try:
        with np.errstate(all="ignore"):
            res = calls[which]()
    except (StewartInputError, SolverError) as exc:
        assert "\n" not in str(exc)
        return
    except TypeError as exc:
        assert not any(s in str(exc) for s in _INTERNAL), f"unclear TypeError: {exc}"
        return
    if which in ("inverse", "legs"):
        assert np.all(np.isfinite(res.length))


# --------------------------------------------------------------------------- problems/*.toml

def _leaves(doc, path=()):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _leaves(v, path + (k,))
    elif isinstance(doc, list) and doc and all(isinstance(x, dict) for x in doc):
        for i, x in enumerate(doc):
            yield from _leaves(x, path + (i,))
    else:
        yield path


def _set(doc, path, v):
    for p in path[:-1]:
        doc = doc[p]
    if v is _DELETE:
        del doc[path[-1]]
    else:
        doc[path[-1]] = v


_DELETE = object()


@settings(max_examples=n(60))
@given(data=st.data(), which=st.sampled_from(PROBLEMS), level=st.sampled_from(["key", "text"]))
def test_fuzz_mutated_problems(data, which, level):
    """A mutation fuzzer over the problems suite: a key changed, deleted or added, or the
    text damaged; always with --duration of at most 2 s."""
    text = which.read_text(encoding="utf-8")
    if level == "key":
        doc = tomllib.loads(text)
        leaves = list(_leaves(doc))
        for _ in range(data.draw(st.integers(1, 3))):
            path = data.draw(st.sampled_from(leaves))
            try:
                old = doc
                for p in path:
                    old = old[p]
            except (KeyError, IndexError, TypeError):
                continue
            if isinstance(old, (int, float)) and not isinstance(old, bool) and abs(old) < 1e300:
                near = [-old, 10 * old, old / 10, 0, old + 1]
                new = data.draw(st.one_of(st.sampled_from(near), bad_number,
                    wrong_type, st.just(_DELETE)))
            else:
                new = data.draw(st.one_of(wrong_type, bad_number, st.just(_DELETE),
                                          st.text(max_size=8)))
            _set(doc, path, new)
            leaves = list(_leaves(doc))
            if not leaves:
                break
        if rarely(data.draw, 4):
            doc.setdefault("planner", {})["unknown_key"] = 1
        text = toml_dumps(doc)
    else:
        lines = text.splitlines()
        for _ in range(data.draw(st.integers(1, 3))):
            k = data.draw(st.integers(0, max(len(lines) - 1, 0)))
            op = data.draw(st.sampled_from(["delete", "dup", "char", "truncate"]))
            if not lines:
                break
            if op == "delete":
                del lines[k]
            elif op == "dup":
                lines.insert(k, lines[k])
            elif op == "char" and lines[k]:
                i = data.draw(st.integers(0, len(lines[k]) - 1))
                ch = data.draw(st.sampled_from(list("=[]\"'#.,-+e0129 ") + ["\t", "é"]))
                lines[k] = lines[k][:i] + ch + lines[k][i + 1:]
            elif op == "truncate":
                lines = lines[:k]
        text = "\n".join(lines) + "\n"
    duration = data.draw(st.sampled_from(["0.5", "1", "2", "0", "-1", "nan", "1e9"]))
    with case_dir() as d:
        shutil.copytree(ROOT / "problems" / "data", d / "data")
        f = d / which.name
        f.write_text(text, encoding="utf-8")
        out = d / "out"
        previous_run(out)
        run_case("mutated_problem", ["plan", str(f), "-o", str(out), "--quiet", "--no-baseline",
                                     "--duration", duration], [out], {which.name: text})


# --------------------------------------------------------------------------- signals

SIGNAL_PROBLEM = z_sine_problem()


@pytest.mark.parametrize("seed", [pytest.param(s, marks=pytest.mark.slow) if s in (0, 2) else s
                                  for s in range(6)])
def test_fuzz_signals_at_random_stages(tmp_path, seed):
    """SIGINT or SIGTERM at a random moment of `stewart-plan run` (start-up, imports,
    kernels, planning, smoothing, export, figures, commit)."""
    from fuzz_harness import COUNTS, signal_run
    rng = random.Random(seed)
    sig = (signal.SIGINT, signal.SIGTERM)[seed % 2]
    delay = rng.uniform(0.05, 5.0)
    p = tmp_path / "p.toml"
    p.write_text(SIGNAL_PROBLEM)
    out = tmp_path / "out"
    before = previous_run(out)
    COUNTS["signal"] += 1
    state, rc, err, t_sent = signal_run(["run", str(p), "-o", str(out), "--quiet"], tmp_path,
                                        delay, sig)
    expected = {signal.SIGINT: 130, signal.SIGTERM: 143}[sig]
    # -sig: killed by the signal itself (a shell reports 128 + sig, 130/143, too): only
    # while the interpreter starts, before the first line of the package has run
    allowed = (0, expected) if state in ("caught", "ignored") else (0, expected, -sig)
    assert rc in allowed, (delay, state, rc, err)
    assert "Traceback" not in err
    after = snapshot(out)
    names = sorted(after)
    assert not any(n.endswith(".tmp") or n.startswith(".stewart-plan-stage") for n in names)
    assert not any(q.name.endswith(".tmp") for q in tmp_path.iterdir())
    if rc != 0 and after != before:
        # the signal arrived during the commit (held back): a complete new run, whose
        # manifest was written before the signal (never a commit begun after it)
        listed = json.loads(after["manifest.json"])["files"]
        assert all(n in after for n in listed) and "setpoints.h" not in after
        assert (out / "manifest.json").stat().st_mtime <= t_sent
    if rc == 0:
        assert "setpoints.npz" in after and "setpoints.h" not in after


# --------------------------------------------------------------------------- full disk

def test_fuzz_full_disk(tmp_path):
    """Writes that fail with ENOSPC at each write the run makes: exit 1, one line naming the
    folder, the previous output kept.  (tests/test_output_folder.py also fills a real
    tmpfs when one can be mounted.)"""
    import builtins
    p = tmp_path / "p.toml"
    p.write_text(SIGNAL_PROBLEM.replace("duration_s = 2.0", "duration_s = 0.5"))
    out = tmp_path / "out"
    before = previous_run(out)
    real_fdopen = os.fdopen
    for k in range(8):   # fail the k-th file opened for writing
        opened = [0]

        def fdopen(fd, mode="r", *a, **kw):
            fh = real_fdopen(fd, mode, *a, **kw)
            if "w" in mode:
                opened[0] += 1
                if opened[0] == k + 1:
                    def full(*_a, **_k):
                        raise OSError(28, "No space left on device")
                    fh.write = full
            return fh
        os.fdopen = fdopen
        try:
            rc, err = run_case("full_disk", ["run", str(p), "-o", str(out), "--quiet",
                                             "--no-figures"], [out])
        finally:
            os.fdopen = real_fdopen
        if opened[0] <= k:      # fewer writes than k: the run completed
            assert rc == 0
            break
        assert rc == 1 and str(out) in err and "No space left" in err, err
        assert snapshot(out) == before
    del builtins


# --------------------------------------------------------------------------- hostile --json targets

def _hostile_target(kind: str, d: Path):
    """Make a ``--json`` target of ``kind`` in ``d``: (path, check) where ``check()``
    asserts afterwards that the target kept its kind (nothing was replaced)."""
    import socket
    import stat as st_
    real = d / "real.json"
    if kind == "symlink":
        real.write_text("{}\n")
        (d / "t").symlink_to("real.json")
        return d / "t", lambda: (d / "t").is_symlink() and real.is_file()
    if kind == "dangling_symlink":
        (d / "t").symlink_to(real)
        return d / "t", lambda: (d / "t").is_symlink() and real.is_file()
    if kind == "symlink_loop":
        (d / "t").symlink_to(d / "u")
        (d / "u").symlink_to(d / "t")
        return d / "t", lambda: (d / "t").is_symlink() and (d / "u").is_symlink()
    if kind in ("fifo", "fifo_read"):
        os.mkfifo(d / "t")
        return d / "t", lambda: st_.S_ISFIFO(os.lstat(d / "t").st_mode)
    if kind in ("/dev/null", "/dev/full"):
        rdev = os.lstat(kind).st_rdev
        return Path(kind), lambda: (st_.S_ISCHR(os.lstat(kind).st_mode)
                                    and os.lstat(kind).st_rdev == rdev)
    if kind == "folder":
        (d / "t").mkdir()
        return d / "t", lambda: (d / "t").is_dir() and not any((d / "t").iterdir())
    if kind == "symlink_to_folder":
        real.mkdir()
        (d / "t").symlink_to(real)
        return d / "t", lambda: (d / "t").is_symlink() and real.is_dir()
    if kind == "socket":
        sk = socket.socket(socket.AF_UNIX)
        sk.bind(str(d / "t"))
        sk.close()
        return d / "t", lambda: st_.S_ISSOCK(os.lstat(d / "t").st_mode)
    if kind == "under_a_file":
        real.write_text("x")
        return real / "t.json", lambda: real.read_text() == "x"
    if kind == "stdout":
        return Path("-"), lambda: not Path("-").exists()
    raise AssertionError(kind)


HOSTILE = {"symlink": 0, "dangling_symlink": 0, "symlink_loop": 2, "fifo": 1, "fifo_read": 0,
           "/dev/null": 0, "/dev/full": 1, "folder": 2, "symlink_to_folder": 2, "socket": 2,
           "under_a_file": 2, "stdout": 0}


@pytest.mark.parametrize("plots", [False, True], ids=["json", "json_and_plots"])
@pytest.mark.parametrize("kind", sorted(HOSTILE))
def test_fuzz_hostile_json_targets(kind, plots):
    """``check --json`` on links, FIFOs (with and without a reader), devices, folders and
    sockets: the harness's invariants, the documented exit code, and the target keeps
    its kind (a link stays a link, a device a device, a FIFO a FIFO)."""
    if kind.startswith("/dev/") and not os.path.exists(kind):
        pytest.skip(f"no {kind}")
    with case_dir() as d:
        motion = d / "poses.csv"
        motion.write_text(POSES)
        target, kept = _hostile_target(kind, d)
        argv = ["check", str(motion), "--json", str(target)]
        dirs = []
        if plots:
            argv += ["-o", str(d / "plots")]
            dirs = [d / "plots"]
        rfd = None
        if kind == "fifo_read":  # a reader that is there before the writer
            rfd = os.open(target, os.O_RDONLY | os.O_NONBLOCK)
        try:
            rc, err = run_case("json_target", argv, dirs, {"poses.csv": POSES})
            if rfd is not None:
                import select
                data = b""
                while select.select([rfd], [], [], CASE_TIMEOUT_S)[0]:
                    b = os.read(rfd, 1 << 16)
                    if not b:
                        break
                    data += b
                assert json.loads(data)["check"]["samples"] == 8
        finally:
            if rfd is not None:
                os.close(rfd)
        assert rc == HOSTILE[kind], (rc, err)
        assert kept(), f"{kind}: the target was replaced"
        if rc == 1:
            assert len(err.strip().splitlines()) == 1 and str(target) in err, err
        if kind in ("symlink", "dangling_symlink"):
            assert json.loads((d / "real.json").read_text())["check"]["samples"] == 8
        if rc == 2:  # refused before any work: no plots folder made either
            assert not (d / "plots").exists()


# --------------------------------------------------------------------------- the catalogue

CATALOGUE = ROOT / "tests" / "data" / "fuzz"


def _fails(argv) -> bool:
    try:
        run_case("regression", argv)
    except AssertionError:
        return True
    return False


def catalogue_cases():
    return sorted(p for p in CATALOGUE.iterdir() if (p / "case.json").exists())


@pytest.mark.parametrize("case", catalogue_cases(), ids=lambda p: p.name)
def test_fuzz_regressions_replay(case, tmp_path):
    """Every input that once failed (tests/data/fuzz/<name>/: case.json + its files)."""
    spec = json.loads((case / "case.json").read_text())
    for f in case.iterdir():
        if f.name != "case.json":
            (tmp_path / f.name).write_bytes(f.read_bytes())
    subst = {"{dir}": str(tmp_path), "{out}": str(tmp_path / "out")}
    argv = []
    for a in spec["argv"]:
        for k, v in subst.items():
            a = a.replace(k, v)
        argv.append(a)
    if spec.get("previous_output"):
        previous_run(tmp_path / "out")
    if spec.get("open"):  # found, not fixed yet: strict, so a fix makes this fail
        pytest.xfail(spec["open"]) if _fails(argv) else pytest.fail(
            f"{case.name} passes now: remove its 'open' entry")
    rc, err, out = run_case("regression", argv, [tmp_path / "out"], want_stdout=True)
    assert rc == spec["exit"], (rc, err)
    for s in spec.get("stderr_contains", []):
        assert s in err, err
    for s in spec.get("stdout_contains", []):
        assert s in out, out

"""Problem files (docs/design.md §7): every documented key parses into the right SI value, and
every kind of bad input is a one-line StewartInputError naming the file and the key."""
from __future__ import annotations

import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from stewart_plan import motion, pipeline, problem
from stewart_plan.errors import StewartInputError
from stewart_plan.geometry import DEG, Platform
from stewart_plan.options import SmoothingOptions
from stewart_plan.problem import PROBLEM_KEYS, default_problem, load_problem, parse_problem
from helpers import write


def write_pose_csv(path: Path, t: np.ndarray, pose_si: np.ndarray) -> None:
    """Columns t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg (docs/design.md §6)."""
    data = np.column_stack([t, pose_si[:, :3], np.degrees(pose_si[:, 3:])])
    lines = ["t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg"]
    lines += [",".join(f"{v:.12g}" for v in row) for row in data]
    path.write_text("\n".join(lines) + "\n")


def slow_path(t: np.ndarray, z0: float) -> np.ndarray:
    """x = 10 mm sin(2 pi t / 4), z = z0, ry = 1 deg sin(2 pi t / 5): a smooth task path."""
    pose = np.zeros((t.size, 6))
    pose[:, 0] = 0.010 * np.sin(2 * np.pi * t / 4.0)
    pose[:, 2] = z0
    pose[:, 4] = 1.0 * DEG * np.sin(2 * np.pi * t / 5.0)
    return pose


# --------------------------------------------------------------------------- every key

FULL_HOLD = """
[problem]
name = "all keys"
description = "every documented key"

[platform]
preset = "paper"
max_speed_mm_s = 120.0

[base]
kind = "sines"
duration_s = 2.0
[[base.sines]]
dof = "z"
amplitude_mm = 5
period_s = 2.0

[reference]
kind = "hold"
pose_mm_deg = [1.0, -2.0, 490.0, 0.5, -0.25, 3.0]
washout = ["x", "rz"]
washout_period_s = 12.0

[planner]
dt_s = 0.02
weights = [1, 2, 3, 4, 5, 6]
jerk_weight_s = 0.05
stroke_margin_mm = 1.5
joint_margin_deg = 0.25
speed_margin = 0.02
accel_margin = 0.03
jerk_margin = 0.04
singularity_margin = 0.05
force_margin = 0.06
power_margin = 0.07
control_every = 2
control_interval_s = 0.05
solver = "ipopt"
windows = false
coarse_start = false
buffer_s = 0.75
horizon_s = 1.0
step_s = 0.5
max_iter = 77
initial = "home"

[smoothing]
rate_hz = 500
homing = false
parking = false

[export]
formats = ["csv", "npz"]
rate_hz = 250
units = "m"
c_type = "int32"
"""


def test_every_key_of_a_hold_problem_reaches_the_objects(tmp_path):
    f = write(tmp_path, FULL_HOLD)
    pr = load_problem(f)
    assert pr.source == str(f)
    assert pr.name == "all keys" and pr.description == "every documented key"
    assert pr.platform.max_speed == pytest.approx(0.120)
    assert pr.duration == 2.0
    assert pr.reference_kind == "hold"
    np.testing.assert_allclose(pr.reference_pose, [1e-3, -2e-3, 0.490, 0.5 * DEG,
                                                   -0.25 * DEG, 3 * DEG], rtol=1e-15)
    assert pr.washout == ("x", "rz") and pr.washout_period == 12.0
    o = pr.planner
    assert o.dt == 0.02 and o.weights == (1, 2, 3, 4, 5, 6)
    assert o.jerk_weight == 0.05
    assert o.stroke_margin == pytest.approx(1.5e-3)
    assert o.joint_margin == pytest.approx(0.25 * DEG)
    assert (o.speed_margin, o.accel_margin, o.jerk_margin) == (0.02, 0.03, 0.04)
    assert o.singularity_margin == 0.05 and o.control_every == 2 and o.solver == "ipopt"
    assert o.control_interval == 0.05
    assert (o.force_margin, o.power_margin) == (0.06, 0.07)
    assert o.windows is False and o.buffer == 0.75 and o.coarse_start is False
    assert (o.horizon, o.step, o.max_iter) == (1.0, 0.5, 77)
    assert pr.initial == "home"
    assert pr.smoothing == SmoothingOptions(rate_hz=500.0, homing=False, parking=False)
    assert pr.export.formats == ("csv", "npz")
    assert pr.export.rate_hz == 250.0
    assert pr.export.units == "m" and pr.export.c_type == "int32"
    # knots 0, 0.02, ..., 2.0 and a held reference that the washout moves on x, rz only
    t = pr.knot_times()
    assert t.size == 101 and t[-1] == pytest.approx(2.0)
    ref = pr.reference()
    np.testing.assert_array_equal(ref.pose[:, [1, 2, 3, 4]],
                                  np.tile(pr.reference_pose[[1, 2, 3, 4]], (t.size, 1)))


def test_path_reference_from_a_file(tmp_path):
    p = Platform.paper()
    tl = np.arange(0, 6.0 + 1e-9, 0.01)
    write_pose_csv(tmp_path / "path.csv", tl, slow_path(tl, p.home_pose()[2]))
    f = write(tmp_path, """
[base]
kind = "rest"
duration_s = 4.0
[reference]
kind = "path"
file = "path.csv"
cutoff_hz = 4.0
""")
    pr = load_problem(f)
    assert pr.reference_kind == "path"
    ref = pr.reference()
    t = pr.knot_times()
    want = slow_path(t, p.home_pose()[2])
    # the smoothing spline (cut-off 4 Hz) of a 0.25 Hz path: within 1 % of its amplitude
    assert np.abs(ref.pose[:, 0] - want[:, 0]).max() < 1e-4
    assert np.abs(ref.pose[:, 4] - want[:, 4]).max() < 0.01 * DEG
    w = 2 * np.pi / 4.0
    inner = (t > 0.5) & (t < 3.5)
    np.testing.assert_allclose(ref.rate[inner, 0], 0.010 * w * np.cos(w * t[inner]),
                               atol=0.02 * 0.010 * w)


def test_path_reference_from_sines_is_centred_on_the_pose():
    pr = parse_problem(tomllib.loads("""
[base]
duration_s = 3.0
[reference]
kind = "path"
pose_mm_deg = [0, 0, 480, 0, 0, 0]
[[reference.sines]]
dof = "rx"
amplitude_deg = 2.0
period_s = 3.0
phase_deg = 90
"""), "inline.toml")
    ref = pr.reference()
    t = pr.knot_times()
    w = 2 * np.pi / 3.0
    np.testing.assert_allclose(ref.pose[:, 2], 0.480, atol=1e-15)
    np.testing.assert_allclose(ref.pose[:, 3], 2 * DEG * np.cos(w * t), atol=1e-12)
    np.testing.assert_allclose(ref.rate[:, 3], -2 * DEG * w * np.sin(w * t), atol=1e-12)
    np.testing.assert_allclose(ref.acc[:, 3], -2 * DEG * w * w * np.cos(w * t), atol=1e-12)


def test_tool_point_path_is_the_points_path():
    """With tool_point_m the path (sines about pose_mm_deg) is the tool point's; the
    platform's centre sits R_U c below it, and the planner's cost acts there."""
    pr = parse_problem(tomllib.loads("""
[base]
duration_s = 3.0
[reference]
kind = "path"
pose_mm_deg = [0, 0, 880, 0, 0, 0]
tool_point_m = [0.0, 0.1, 0.4]
[[reference.sines]]
dof = "rx"
amplitude_deg = 2.0
period_s = 3.0
"""), "inline.toml")
    ref = pr.reference()
    np.testing.assert_allclose(ref.tool_point, [0.0, 0.1, 0.4])
    assert pr.planner.tool_point == (0.0, 0.1, 0.4)
    np.testing.assert_allclose(ref.pose[:, 2], 0.880, atol=1e-15)
    c = np.array([0.0, 0.1, 0.4])
    a = ref.pose[:, 3]
    centre = ref.centre().pose
    want_y = -(np.cos(a) * c[1] - np.sin(a) * c[2])          # Rx(a) c, y row
    want_z = 0.880 - (np.sin(a) * c[1] + np.cos(a) * c[2])
    np.testing.assert_allclose(centre[:, 1], want_y, atol=1e-15)
    np.testing.assert_allclose(centre[:, 2], want_z, atol=1e-15)


def test_documented_keys_are_all_covered_here():
    """Each key of PROBLEM_KEYS is exercised by one of the files above."""
    here = Path(__file__).read_text()
    for section, keys in PROBLEM_KEYS.items():
        for key in keys:
            assert f"\n{key} = " in here or f"[[{section}.{key}]]" in here, \
                f"[{section}] {key} is documented but not tested"
        for key, (unit, default, meaning) in keys.items():
            assert meaning, f"[{section}] {key} has no meaning documented"


def test_empty_file_is_the_documented_defaults(tmp_path):
    pr = load_problem(write(tmp_path, ""))
    p = Platform.paper()
    assert pr.platform == p
    assert pr.reference_kind == "hold"
    np.testing.assert_allclose(pr.reference_pose, p.home_pose())
    assert pr.planner.dt == 0.01 and pr.planner.stroke_margin == pytest.approx(0.5e-3)
    assert pr.planner.weights == (1.0,) * 6
    assert pr.smoothing.rate_hz == 1000.0
    assert pr.initial == "auto" and pr.washout == ()
    assert pr.duration == motion.DEFAULT_DURATION_S
    assert isinstance(pr.base, motion.Rest)


def test_default_problem_is_a_sea_state_held_within_its_spec():
    """The default needs the optimizer (exact inversion breaks a limit in its first
    6 s) and its dead band keeps the plan within spec there."""
    pr = default_problem()
    assert isinstance(pr.base, motion.SeaState)
    assert pr.reference_kind == "hold" and pr.duration == 30.0
    assert np.all(pr.spec > 0)
    short = pr.with_duration(6.0)
    assert short.knot_times()[-1] == pytest.approx(6.0) and short.duration == 6.0
    res = pipeline.plan_problem(short, with_baseline=True)
    assert res.plan.solver.status != "reference_feasible"
    assert res.baseline_check is not None and not res.baseline_check.feasible
    assert res.compensated and res.check.feasible and res.exit_code == 0
    # within spec, but not the reference itself: the band was used
    assert np.all(np.abs(res.plan.residual) <= pr.spec + 1e-9)
    assert np.abs(res.plan.residual[:, 2]).max() > 1e-3


# --------------------------------------------------------------------------- bad input

BAD = {
    "unknown section": ("[planer]\ndt_s = 0.01\n", "planer"),
    "unknown planner key": ("[planner]\ndt = 0.01\n", "[planner] dt"),
    "unknown reference key": ("[reference]\nposes = 1\n", "[reference] poses"),
    "unknown smoothing key": ("[smoothing]\nrate = 100\n", "[smoothing] rate"),
    "unknown export key": ("[export]\nformat = 'csv'\n", "[export] format"),
    "unknown problem key": ("[problem]\ntitle = 'x'\n", "[problem] title"),
    "section not a table": ("planner = 3\n", "[planner]"),
    "dt string": ("[planner]\ndt_s = \"fast\"\n", "[planner] dt_s"),
    "dt negative": ("[planner]\ndt_s = -0.01\n", "[planner] dt_s"),
    "windows not bool": ("[planner]\nwindows = 1\n", "[planner] windows"),
    "weights length": ("[planner]\nweights = [1, 2]\n", "[planner] weights"),
    "weights all zero": ("[planner]\nweights = [0, 0, 0, 0, 0, 0]\n", "[planner] weights"),
    "weights negative": ("[planner]\nweights = [1, 1, -1, 1, 1, 1]\n", "[planner] weights"),
    "max_iter fraction": ("[planner]\nmax_iter = 2.5\n", "[planner] max_iter"),
    "margin fraction": ("[planner]\nspeed_margin = 1.0\n", "[planner] speed_margin"),
    "margins eat stroke": ("[planner]\nstroke_margin_mm = 75\n", "[planner] stroke_margin_mm"),
    "initial choice": ("[planner]\ninitial = \"there\"\n", "[planner] initial"),
    "receding window < 4 knots": ("[planner]\nhorizon_s = 0.02\n", "[planner] horizon_s"),
    "step >= horizon": ("[planner]\nhorizon_s = 1.0\nstep_s = 1.0\n", "[planner] step_s"),
    "horizon shorter than a knot": ("[base]\nduration_s = 0.005\n", "[base] duration_s"),
    "controller rate vs knot": ("[smoothing]\nrate_hz = 333\n", "[smoothing] rate_hz"),
    "controller rate below knot rate": ("[smoothing]\nrate_hz = 50\n", "[smoothing] rate_hz"),
    "export rate not dividing": ("[export]\nrate_hz = 300\n", "[export] rate_hz"),
    "export format": ("[export]\nformats = [\"xls\"]\n", "[export] formats"),
    "export units": ("[export]\nunits = \"inch\"\n", "[export] units"),
    "homing not bool": ("[smoothing]\nhoming = \"yes\"\n", "[smoothing] homing"),
    "amplitude_mm on rx": ("[base]\nkind = \"sines\"\n[[base.sines]]\ndof = \"rx\"\n"
                           "amplitude_mm = 5\nperiod_s = 2\n", "amplitude_mm"),
    "amplitude_deg on z": ("[base]\nkind = \"sines\"\n[[base.sines]]\ndof = \"z\"\n"
                           "amplitude_deg = 5\nperiod_s = 2\n", "amplitude_deg"),
    "hold with a file": ("[reference]\nfile = \"path.csv\"\n", "[reference] file"),
    "path without source": ("[reference]\nkind = \"path\"\n", "[reference] kind"),
    "reference kind": ("[reference]\nkind = \"follow\"\n", "[reference] kind"),
    "pose length": ("[reference]\npose_mm_deg = [0, 0, 490]\n", "[reference] pose_mm_deg"),
    "washout not a list": ("[reference]\nwashout = \"x\"\n", "[reference] washout"),
    "washout dof": ("[reference]\nwashout = [\"surge\"]\n", "[reference] washout"),
    "washout period": ("[reference]\nwashout = [\"x\"]\nwashout_period_s = 0.02\n",
                       "[reference] washout_period_s"),
    "platform key": ("[platform]\nstroke = 150\n", "[platform] stroke"),
    "platform value": ("[platform]\nstroke_mm = -1\n", "[platform] stroke_mm"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_problem_is_one_line_error_with_file_and_key(tmp_path, case):
    text, key = BAD[case]
    f = write(tmp_path, text)
    with pytest.raises(StewartInputError) as info:
        load_problem(f)
    msg = str(info.value)
    assert str(f) in msg, msg
    assert key in msg, msg
    assert "\n" not in msg


def test_malformed_toml_names_file_and_line(tmp_path):
    f = write(tmp_path, "[planner]\ndt_s = 0.01\nweights = = 2\n")
    with pytest.raises(StewartInputError, match=re.escape(f"{f}:3: malformed TOML")):
        load_problem(f)


def test_missing_file(tmp_path):
    with pytest.raises(StewartInputError, match="not found"):
        load_problem(tmp_path / "nope.toml")


def test_nan_in_a_base_log_names_file_and_line(tmp_path):
    t = np.arange(0, 2.0 + 1e-9, 0.01)
    log = tmp_path / "base.csv"
    write_pose_csv(log, t, np.zeros((t.size, 6)))
    lines = log.read_text().splitlines()
    lines[51] = "0.5,0,0,nan,0,0,0"
    log.write_text("\n".join(lines) + "\n")
    f = write(tmp_path, "[base]\nkind = \"csv\"\nfile = \"base.csv\"\n")
    with pytest.raises(StewartInputError) as info:
        load_problem(f)
    msg = str(info.value)
    assert "base.csv:52" in msg and "z_m" in msg, msg


def test_path_file_not_covering_the_horizon(tmp_path):
    p = Platform.paper()
    tl = np.arange(0, 3.0 + 1e-9, 0.01)
    write_pose_csv(tmp_path / "path.csv", tl, slow_path(tl, p.home_pose()[2]))
    f = write(tmp_path, "[base]\nduration_s = 5.0\n[reference]\nkind = \"path\"\n"
                        "file = \"path.csv\"\n")
    # the check may come at parse time or when the reference is built: both are errors
    with pytest.raises(StewartInputError) as info:
        load_problem(f).reference()
    msg = str(info.value)
    assert str(f) in msg and "[reference] file" in msg, msg


def test_path_file_with_bad_columns(tmp_path):
    (tmp_path / "path.csv").write_text("t_s,x_m,y_m,z_m,rx_mm,ry_deg,rz_deg\n0,0,0,0.49,0,0,0\n"
                                       "1,0,0,0.49,0,0,0\n")
    f = write(tmp_path, "[reference]\nkind = \"path\"\nfile = \"path.csv\"\n")
    with pytest.raises(StewartInputError, match="path.csv"):
        load_problem(f).reference()


INFEASIBLE_START = """
[base]
kind = "sines"
duration_s = 2.0
[[base.sines]]
dof = "z"
amplitude_mm = 100
period_s = 4.0
phase_deg = 90
[planner]
initial = "reference"
"""


def test_infeasible_start_is_an_input_error(tmp_path):
    pr = load_problem(write(tmp_path, INFEASIBLE_START))
    # the start is the reference riding the base: the keys named are those the user typed
    with pytest.raises(StewartInputError, match=r"\[base\]/\[reference\].*out of reach") as e:
        pipeline.plan_problem(pr)
    assert "[planner] initial:" not in str(e.value)


def test_infeasible_start_message_names_the_file(tmp_path):
    f = write(tmp_path, INFEASIBLE_START)
    with pytest.raises(StewartInputError) as info:
        pipeline.plan_problem(load_problem(f))
    assert str(f) in str(info.value)


def test_problem_keys_table_is_well_formed():
    """PROBLEM_KEYS documents unit, default and meaning for each key of each section."""
    assert set(PROBLEM_KEYS) <= set(problem.SECTIONS)
    for keys in PROBLEM_KEYS.values():
        for entry in keys.values():
            assert isinstance(entry, tuple) and len(entry) == 3
            assert all(isinstance(s, str) for s in entry)


def test_spec_and_controller_keys_parse_into_si(tmp_path):
    pr = load_problem(write(tmp_path, """
[planner]
spec_margin = 0.25
[spec]
x_mm = 1.0
y_mm = 2.0
z_mm = 3.0
rx_deg = 0.5
ry_deg = 0.25
rz_deg = 4.0
[controller]
rate_hz = 100
horizon_s = 1.5
latency_s = 0.05
noise_mm_deg = [1, 2, 3, 0.1, 0.2, 0.3]
predictor = "constant_velocity"
ar_order = 4
ar_window_s = 10
ar_step_s = 0.2
seed = 3
dead_band = true
mru_history_s = 30
mru_format = "em3000"
mru_position_m = [12.0, -1.5, 4.0]
mru_heading_ref_deg = 270
mpc_rate_hz = 25
realtime = "off"
"""))
    assert np.allclose(pr.spec, [1e-3, 2e-3, 3e-3, np.radians(0.5), np.radians(0.25),
                                 np.radians(4.0)])
    # the planner's dead band: the spec less its margin
    assert np.allclose(pr.planner.dead_band, 0.75 * pr.spec)
    assert np.allclose(default_problem().planner.dead_band, 0.8 * default_problem().spec)
    c = pr.controller
    assert (c.rate_hz, c.horizon_s, c.latency_s, c.predictor, c.ar_order,
            c.ar_window_s, c.ar_step_s, c.seed, c.dead_band, c.mru_history_s,
            c.mpc_rate_hz) == \
        (100, 1.5, 0.05, "constant_velocity", 4, 10, 0.2, 3, True, 30, 25)
    assert np.allclose(c.noise, [1e-3, 2e-3, 3e-3, np.radians(0.1), np.radians(0.2),
                                    np.radians(0.3)])
    assert (c.mru_format, c.mru_position_m) == ("em3000", (12.0, -1.5, 4.0))
    assert c.mru_heading_ref == pytest.approx(np.radians(270))
    assert c.realtime == "off"
    d = load_problem(write(tmp_path, "")).controller
    assert (d.rate_hz, d.horizon_s, d.latency_s, d.predictor, d.dead_band,
            d.mru_history_s, d.mpc_rate_hz) == (50, 2, 0.02, "ar", False, 0, 50)
    assert (d.mru_format, d.mru_position_m, d.mru_heading_ref) == ("csv", (0, 0, 0), None)
    assert d.realtime == "auto"


def test_a_value_with_line_breaks_gives_a_one_line_error(tmp_path, capsys):
    """A bad value that holds characters str.splitlines breaks at (a form feed, U+2028,
    a carriage return) is named escaped, on one line (exit 2)."""
    from stewart_plan.cli import main
    f = tmp_path / "p.toml"
    f.write_text('[platform]\npreset = "pa\\fp\\u2028er\\r"\n', encoding="utf-8")
    assert main(["plan", str(f), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "[platform] preset" in err and "\\x0c" in err

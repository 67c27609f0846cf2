"""The tool point: a point of the upper platform whose world pose the reference, the
residual and the planner's cost are about ([reference] tool_point_m, Reference(tool_point=))."""
from __future__ import annotations

import json
import math
import tomllib

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from stewart_plan.cli import main
from stewart_plan.errors import StewartInputError
from stewart_plan.geometry import DEG, Platform
from stewart_plan.pipeline import plan_problem, plan_table
from stewart_plan.planner import PlannerOptions, Reference, hold_reference, path_reference, plan_motion
from stewart_plan.motion import Rest
from stewart_plan.problem import load_problem, parse_problem
from stewart_plan.tool_point import lever_map, tool_pose

from helpers import start_serve, write

TIP = np.array([0.0, 0.0, 0.4])


def roll_problem(tool: bool, amplitude_deg: float = 17.0, duration_s: float = 6.0) -> str:
    """A base roll beyond the joint limits (a period of 6 s); with ``tool`` the
    reference is for a point 0.4 m above the upper joint plane."""
    return f"""
[platform]
preset = "paper"
[base]
kind = "sines"
duration_s = {duration_s}
[[base.sines]]
dof = "rx"
amplitude_deg = {amplitude_deg}
period_s = 6.0
[reference]
kind = "hold"
{"tool_point_m = [0.0, 0.0, 0.4]" if tool else ""}
[planner]
dt_s = 0.01
"""


def tip_positions(upper: np.ndarray, c=TIP) -> np.ndarray:
    """The point c of {U} in the world by scipy's rotation (R_U = Rx Ry Rz, intrinsic)."""
    return upper[:, :3] + Rotation.from_euler("XYZ", upper[:, 3:6]).apply(c)


@pytest.fixture(scope="module")
def roll_plans(tmp_path_factory):
    folder = tmp_path_factory.mktemp("roll")
    centre = plan_problem(load_problem(write(folder, roll_problem(False), "centre.toml")),
                          with_baseline=False)
    tip = plan_problem(load_problem(write(folder, roll_problem(True), "tip.toml")),
                       with_baseline=False)
    return centre, tip


# ------------------------------------------------------------------ the point's geometry

def test_tool_pose_matches_scipy_rotation(rng):
    q = np.column_stack([rng.uniform(-0.1, 0.1, (50, 3)), rng.uniform(-0.5, 0.5, (50, 3))])
    c = rng.uniform(-2, 2, 3)
    got = tool_pose(q, c)
    np.testing.assert_allclose(got[:, :3], tip_positions(q, c), atol=1e-12)
    np.testing.assert_array_equal(got[:, 3:], q[:, 3:])
    assert tool_pose(q, None) is not None and np.array_equal(tool_pose(q, None), q)


def test_lever_map_is_the_derivative_of_the_point(rng):
    theta = rng.uniform(-0.6, 0.6, (20, 3))
    c = np.array([0.3, -1.2, 2.0])
    M = lever_map(theta, c)
    h = 1e-6
    for i in range(3):
        e = np.zeros(3)
        e[i] = h
        q_p = np.column_stack([np.zeros((20, 3)), theta + e])
        q_m = np.column_stack([np.zeros((20, 3)), theta - e])
        fd = (tip_positions(q_p, c) - tip_positions(q_m, c)) / (2 * h)
        np.testing.assert_allclose(M[:, :, i], fd, atol=1e-8)


def test_lever_about_a_plans_angles_is_exact_there(rng):
    """The point's displacement from the reference's angles is M(θ) δθ + o: exact at
    the plan's angles θ, and off by O(ε²) a distance ε from them."""
    from stewart_plan.planner.cost import lever_about
    theta_r = rng.uniform(-0.3, 0.3, (10, 3))
    theta = theta_r + rng.uniform(-0.1, 0.1, (10, 3))
    c = np.array([18.0, 0.5, 3.0])
    lever = lever_about(theta_r, theta, c)
    np.testing.assert_array_equal(lever[:, :3], theta)
    M = lever_map(theta, c)

    def moved(ang):
        return Rotation.from_euler("XYZ", ang).apply(c) - Rotation.from_euler("XYZ", theta_r).apply(c)
    for eps in (0.0, 1e-3, 2e-3):
        ang = theta + eps * np.array([1.0, -0.5, 0.3])
        approx = np.einsum("kri,ki->kr", M, ang - theta_r) + lever[:, 3:]
        err = np.abs(approx - moved(ang)).max()
        assert err < 1e-12 + 30 * eps ** 2
    # about the reference's own angles the remainder vanishes
    np.testing.assert_allclose(lever_about(theta_r, theta_r, c)[:, 3:], 0.0, atol=1e-15)


def test_centre_states_are_consistent_with_finite_differences():
    """The centre's rate and acceleration of a moving tool point's reference are the
    time derivatives of its pose (central differences), and the centre carries the
    point back onto the reference."""
    t = np.linspace(0.0, 2.0, 20001)
    w = 2 * math.pi / 2.0
    pose = np.zeros((t.size, 6))
    pose[:, 0] = 0.02 * np.sin(w * t)
    pose[:, 2] = 0.9
    pose[:, 3] = 0.2 * np.sin(w * t)
    pose[:, 4] = 0.1 * np.cos(2 * w * t)
    pose[:, 5] = 0.3 * np.sin(w * t + 0.4)
    rate = np.gradient(pose, t, axis=0, edge_order=2)
    rate[:, 0], rate[:, 3] = 0.02 * w * np.cos(w * t), 0.2 * w * np.cos(w * t)
    rate[:, 4], rate[:, 5] = -0.2 * w * np.sin(2 * w * t), 0.3 * w * np.cos(w * t + 0.4)
    acc = np.zeros_like(pose)
    acc[:, 0], acc[:, 3] = -0.02 * w * w * np.sin(w * t), -0.2 * w * w * np.sin(w * t)
    acc[:, 4], acc[:, 5] = -0.4 * w * w * np.cos(2 * w * t), -0.3 * w * w * np.sin(w * t + 0.4)
    c = np.array([0.1, -0.2, 0.4])
    ref = path_reference(t, pose, rate, acc, tool_point=c)
    cen = ref.centre()
    assert cen.tool_point is None
    np.testing.assert_allclose(tool_pose(cen.pose, c), pose, atol=1e-14)
    h = t[1] - t[0]
    fd_rate = (cen.pose[2:] - cen.pose[:-2]) / (2 * h)
    fd_acc = (cen.rate[2:] - cen.rate[:-2]) / (2 * h)
    np.testing.assert_allclose(cen.rate[1:-1], fd_rate, atol=1e-6)
    np.testing.assert_allclose(cen.acc[1:-1], fd_acc, atol=1e-6)
    np.testing.assert_allclose(ref.residual(cen.pose), 0.0, atol=1e-14)


def test_bad_tool_points_are_refused(tmp_path):
    z = np.zeros((3, 6))
    for bad in ([0, 0], [0, 0, float("nan")], "abc", [0, 0, 1e9]):
        with pytest.raises(StewartInputError, match="tool_point"):
            Reference(np.arange(3.0), z, z, z, tool_point=bad)
    text = roll_problem(False).replace('kind = "hold"', 'kind = "hold"\ntool_point_m = [0, 0]')
    with pytest.raises(StewartInputError, match=r"\[reference\] tool_point_m"):
        load_problem(write(tmp_path, text))
    assert main(["plan", str(tmp_path / "problem.toml"), "-o", str(tmp_path / "o")]) == 2


# ------------------------------------------------------------------ holding the point

def test_default_hold_is_the_tool_point_at_home(tmp_path):
    p = load_problem(write(tmp_path, roll_problem(True)))
    home = Platform.paper().home_pose()
    np.testing.assert_allclose(p.reference_pose, home + np.r_[TIP, 0, 0, 0])
    ref = p.reference()
    np.testing.assert_allclose(ref.tool_point, TIP)
    np.testing.assert_allclose(ref.centre().pose, np.tile(home, (ref.n, 1)), atol=1e-15)
    assert p.planner.tool_point == tuple(TIP)


def test_pure_rotation_about_the_tool_point_leaves_it_still(kin):
    """A fixed base and a task path that turns the platform about the tool point: the
    plan follows it exactly, the centre moves by centimetres and the point, from the
    forward kinematics of the planned legs, stays where it is."""
    t = np.arange(0.0, 4.0 + 1e-9, 0.01)
    w = 2 * math.pi / 4.0
    c = np.array([0.05, 0.0, 0.3])
    held = Platform.paper().home_pose() + np.r_[c, 0, 0, 0]
    pose = np.tile(held, (t.size, 1))
    rate, acc = np.zeros_like(pose), np.zeros_like(pose)
    pose[:, 3] = 4 * DEG * np.sin(w * t)
    rate[:, 3] = 4 * DEG * w * np.cos(w * t)
    acc[:, 3] = -4 * DEG * w * w * np.sin(w * t)
    pose[:, 4] = 3 * DEG * np.sin(2 * w * t)
    rate[:, 4] = 6 * DEG * w * np.cos(2 * w * t)
    acc[:, 4] = -12 * DEG * w * w * np.sin(2 * w * t)
    ref = path_reference(t, pose, rate, acc, tool_point=c)
    base = Rest().evaluate(t)
    plan = plan_motion(kin, base, ref, PlannerOptions(dt=0.01))
    assert plan.solver.feasible
    assert np.ptp(plan.upper[:, 1]) > 0.03         # the centre swings by centimetres
    upper_fk = kin.forward(plan.legs.length, base.pose, guess=plan.upper)
    tip = tip_positions(upper_fk, c)
    assert np.abs(tip - held[:3]).max() < 1e-6
    assert np.abs(plan.residual).max() < 1e-6
    np.testing.assert_allclose(plan.tool, tip, atol=1e-6)


def test_tool_point_of_the_plan_from_forward_kinematics(roll_plans, kin):
    """plan.csv's tool_x_m..tool_z_m are the tool point of the pose the planned legs
    give (forward kinematics of the strokes on the base), and the residual is that
    point's pose minus the held one."""
    _, tip = roll_plans
    plan = tip.plan
    header, data = plan_table(plan)
    tool = header.index("tool_x_m")
    assert header[tool:tool + 3] == ["tool_x_m", "tool_y_m", "tool_z_m"]
    assert header[:tool] + header[tool + 3:] == plan_table(roll_plans[0].plan)[0]
    upper_fk = kin.forward(plan.legs.length, plan.base, guess=plan.upper)
    fk_tip = tip_positions(upper_fk, TIP)
    assert np.abs(data[:, tool:tool + 3] - fk_tip).max() < 1e-9
    held = Platform.paper().home_pose() + np.r_[TIP, 0, 0, 0]
    np.testing.assert_allclose(plan.residual[:, :3], fk_tip - held[:3], atol=1e-9)
    np.testing.assert_allclose(plan.residual[:, 3:], upper_fk[:, 3:], atol=1e-9)
    rep = tip.report()
    assert rep["tool_point_m"] == [0.0, 0.0, 0.4]
    assert "tool_point_m" not in roll_plans[0].report()
    rms = np.sqrt(np.mean(plan.residual[:, 0] ** 2)) * 1e3
    assert rep["residual"]["x_mm"]["rms"] == pytest.approx(rms, rel=1e-12)


def test_holding_the_tip_holds_it_better_than_holding_the_centre(roll_plans):
    """A base roll beyond the joint limits: the platform must give way in rotation.
    Holding the centre lets the tip 0.4 m above swing; holding the tip translates the
    platform to keep it there.  Both plans keep every limit."""
    centre, tip = roll_plans
    held = Platform.paper().home_pose() + np.r_[TIP, 0, 0, 0]

    def tip_error(plan):
        d = np.linalg.norm(tip_positions(plan.upper) - held[:3], axis=1)
        return math.sqrt(np.mean(d ** 2)), d.max()
    rms_c, peak_c = tip_error(centre.plan)
    rms_t, peak_t = tip_error(tip.plan)
    # the cost sees the point's second-order drop c (1 - cos Δθ) too: the platform does
    # not let the tip sink while it tilts (0.7 mm at the peaks were it linear in Δθ)
    assert np.abs(tip.plan.residual[:, 2]).max() < 0.2e-3
    assert centre.check.feasible and tip.check.feasible
    assert rms_c > 3e-3 and peak_c > 8e-3           # millimetres at the tip
    assert rms_t < 0.15 * rms_c and peak_t < 0.15 * peak_c
    # the planner acts at the point: the tip's own report shows the smaller residual
    d3 = np.linalg.norm(tip.plan.residual[:, :3], axis=1)
    assert math.sqrt(np.mean(d3 ** 2)) == pytest.approx(rms_t, rel=1e-9)


def test_a_tool_point_at_the_centre_plans_as_without_one(kin):
    """tool_point = 0: the same cost (the lever's terms are zeros), so the same plan."""
    problem = parse_problem(tomllib.loads(roll_problem(False, duration_s=3.0)))
    base = problem.base_trajectory()
    t = base.t
    home = Platform.paper().home_pose()
    a = plan_motion(kin, base, hold_reference(t, home), problem.planner)
    b = plan_motion(kin, base, hold_reference(t, home, tool_point=np.zeros(3)),
                    problem.planner)
    assert a.solver.status == b.solver.status != "reference_feasible"
    assert a.tool_point is None and b.tool_point is not None
    np.testing.assert_allclose(b.upper, a.upper, atol=1e-9)
    np.testing.assert_allclose(b.residual, a.residual, atol=1e-9)


# ------------------------------------------------------------------ check and simulate

def test_check_gives_the_residual_at_the_tool_point(roll_plans, tmp_path, capsys):
    """check --tool-point-m on plan.csv: the point against where it starts, which for a
    plan that starts on its held reference is the plan's own residual; the platform
    file's [reference] tool_point_m gives the same."""
    _, tip = roll_plans
    header, data = plan_table(tip.plan)
    csv = tmp_path / "plan.csv"
    csv.write_text(",".join(header) + "\n"
                   + "\n".join(",".join("%.12g" % v for v in r) for r in data) + "\n")
    js = tmp_path / "r.json"
    assert main(["check", str(csv), "--tool-point-m", "0,0,0.4", "--json", str(js)]) == 0
    assert "tool point (0, 0, 0.4) m" in capsys.readouterr().out
    got = json.loads(js.read_text())
    assert got["tool_point_m"] == [0.0, 0.0, 0.4]
    want = tip.plan.residual_stats().to_report()
    for key, d in want.items():
        assert got["residual"][key]["rms"] == pytest.approx(d["rms"], rel=1e-6, abs=1e-9)
        assert got["residual"][key]["max"] == pytest.approx(d["max"], rel=1e-6, abs=1e-9)
    pfile = write(tmp_path, roll_problem(True), "platform.toml")
    js2 = tmp_path / "r2.json"
    assert main(["check", str(csv), "--platform", str(pfile), "--json", str(js2)]) == 0
    assert json.loads(js2.read_text())["residual"] == got["residual"]
    # without a tool point: no residual
    js3 = tmp_path / "r3.json"
    assert main(["check", str(csv), "--json", str(js3)]) == 0
    assert json.loads(js3.read_text())["residual"] is None
    for bad in ("0,0", "a,b,c", "0,0,nan"):
        assert main(["check", str(csv), "--tool-point-m", bad]) == 2
        assert "--tool-point-m" in capsys.readouterr().err
    sp = tmp_path / "sp.csv"
    sp.write_text("t_s," + ",".join(f"D{i}_mm" for i in range(1, 7)) + "\n"
                  + "\n".join(f"{k * 0.01:g}" + ",75" * 6 for k in range(5)) + "\n")
    assert main(["check", str(sp), "--tool-point-m", "0,0,0.4"]) == 2
    assert "needs poses" in capsys.readouterr().err


@pytest.mark.slow
def test_simulate_judges_the_controller_and_its_baselines_at_the_tool_point(tmp_path):
    from stewart_plan.control.simulate import simulate
    text = roll_problem(True, duration_s=3.0) + "[controller]\nnoise_mm_deg = [0, 0, 0, 0, 0, 0]\n"
    problem = load_problem(write(tmp_path, text))
    res = simulate(problem)
    assert res.report()["tool_point_m"] == [0.0, 0.0, 0.4]
    ref = problem.reference()
    k = min(ref.n, res.t.size)
    np.testing.assert_allclose(res.reference[:k], ref.pose[:k], atol=1e-12)
    # the causal residual is the point's: FK pose's tool point minus the held point
    tip = tip_positions(res.upper, TIP)
    np.testing.assert_allclose(tip - ref.pose[0, :3], ref.residual(res.upper)[:, :3],
                               atol=1e-12)
    rms_x = math.sqrt(np.mean((tip[:, 0] - ref.pose[0, 0]) ** 2)) * 1e3
    assert res.report()["residual"]["x_mm"]["rms"] == pytest.approx(rms_x, rel=1e-9, abs=1e-9)
    clair = plan_problem(problem.with_duration(res.t[-1]), with_baseline=False)
    assert res.report()["clairvoyant"]["residual"] == clair.plan.residual_stats().to_report()
    # the causal controller holding the tip holds it better than one holding the centre
    centre = simulate(parse_problem(tomllib.loads(text.replace("tool_point_m", "# "))),
                      references=False)
    assert centre.report().get("tool_point_m") is None
    d_c = np.linalg.norm(tip_positions(centre.upper) - ref.pose[0, :3], axis=1)
    d_s = np.linalg.norm(tip - ref.pose[0, :3], axis=1)
    assert np.sqrt(np.mean(d_s ** 2)) < 0.8 * np.sqrt(np.mean(d_c ** 2))


def test_simulate_csv_has_the_tool_point_of_the_applied_poses(tmp_path, kin):
    """simulate.csv's tool_x_m..tool_z_m are the tool point of the applied pose: forward
    kinematics of the applied strokes on the true base, the point by scipy's rotation;
    without a tool point the columns are those of before, and plan.csv names them alike."""
    from stewart_plan.control.simulate import simulate, simulate_table
    text = roll_problem(True, amplitude_deg=3.0, duration_s=1.0) + \
        "[controller]\nnoise_mm_deg = [0, 0, 0, 0, 0, 0]\n"
    res = simulate(load_problem(write(tmp_path, text)), kin, references=False)
    header, data = simulate_table(res)
    tool = slice(19, 22)        # after the poses and strokes, before the rates
    assert header[tool] == ["tool_x_m", "tool_y_m", "tool_z_m"]
    upper_fk = kin.forward(res.stroke + kin.platform.min_length, res.base, guess=res.upper)
    assert np.abs(data[:, tool] - tip_positions(upper_fk, TIP)).max() < 1e-9
    plain = simulate(load_problem(write(tmp_path, text.replace("tool_point_m", "# "),
                                        "centre.toml")), kin, references=False)
    assert simulate_table(plain)[0] == header[:19] + header[22:]
    out = tmp_path / "o"
    main(["simulate", str(tmp_path / "problem.toml"), "-o", str(out), "--quiet",
          "--no-figures"])
    written = (out / "simulate.csv").read_text().splitlines()[0].split(",")
    assert written == header


@pytest.mark.slow
def test_the_documented_figure_holds_the_tip_better(tmp_path, capsys):
    """docs/make_tool_point_figure.py on problems/paper_tool_point_roll.toml: the tip
    held moves a fraction of what it does with the centre held, and the figure is drawn."""
    import importlib.util
    from pathlib import Path
    path = Path(__file__).resolve().parent.parent / "docs" / "make_tool_point_figure.py"
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    t, series, c = mod.tip_residuals()
    np.testing.assert_allclose(c, TIP)
    rms = {k: np.sqrt(np.mean(np.sum(r ** 2, axis=1))) for k, r in series.items()}
    assert rms["holding the tip"] < 0.15 * rms["holding the centre"]
    out = mod.draw(tmp_path / "tip.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert list(tmp_path.iterdir()) == [out]
    assert "holding the tip: tip RMS" in capsys.readouterr().out


@pytest.mark.slow
def test_serve_holds_the_tool_point_where_it_is_at_home(tmp_path):
    """serve with a tool point 0.3 m above and off-centre, on a deck at rest: the
    platform's centre stays at home (every leg at mid-stroke), which holds the point
    where it is at home; the report names the point."""
    import socket
    import time
    text = """
[base]
kind = "sines"
duration_s = 30.0
[[base.sines]]
dof = "z"
amplitude_mm = 0.0
period_s = 4.0
[reference]
tool_point_m = [0.1, 0.0, 0.3]
[controller]
rate_hz = 50
"""
    problem = load_problem(write(tmp_path, text, "p.toml"))
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    th, mru_port, result = start_serve(problem, sink.getsockname(), rate_hz=50.0,
                                       duration=2.0, ready_s=60, out=tmp_path / "out")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t0 = time.monotonic()
    for k in range(75):
        tx.sendto(f"{time.monotonic() - t0:.4f},0,0,0,0,0,0".encode(), ("127.0.0.1", mru_port))
        time.sleep(max(0.0, t0 + 0.02 * (k + 1) - time.monotonic()))
    th.join(60)
    tx.close()
    sink.close()
    rep = result["rep"]
    assert rep["tool_point_m"] == [0.1, 0.0, 0.3]
    assert rep["counts"]["sent"] > 20 and rep["feasible"]
    strokes = rep["margins"]["stroke_min"]["margin"], rep["margins"]["stroke_max"]["margin"]
    half = Platform.paper().stroke * 1e3 / 2
    assert min(strokes) == pytest.approx(half, abs=0.01)     # mid-stroke throughout


def test_spec_and_dead_band_at_the_tool_point(kin):
    """[spec] at the tool point: 1 mm on the point's position, 10 deg on the rotation.
    The planner's dead band lets the platform turn within the rotation's band and keeps
    the point within its own; within_spec_pct is the point's, recomputed here from the
    forward kinematics of the planned legs."""
    from stewart_plan.spec import within_spec
    text = roll_problem(True) + ("[spec]\nx_mm = 1.0\ny_mm = 1.0\nz_mm = 1.0\n"
                                 "rx_deg = 10.0\nry_deg = 10.0\nrz_deg = 10.0\n")
    problem = parse_problem(tomllib.loads(text))
    res = plan_problem(problem, kin, with_baseline=False)
    rep = res.report()
    upper_fk = kin.forward(res.plan.legs.length, res.plan.base, guess=res.plan.upper)
    held = problem.reference().pose
    r = np.column_stack([tip_positions(upper_fk) - held[:, :3], upper_fk[:, 3:] - held[:, 3:]])
    want = within_spec(res.plan.t, r, problem.spec).to_report()
    for key, pct in want.items():
        assert rep["within_spec_pct"][key] == pytest.approx(pct, abs=1e-9) \
            if key != "within" else rep["within_spec_pct"][key] == pct
    assert want["overall"] > 99.0
    assert np.abs(r[:, :3]).max() < 1.0e-3
    assert np.abs(r[:, 3]).max() > 2 * DEG           # the rotation gives way inside its band

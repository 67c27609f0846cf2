"""The causal controller: predictors, limits under prediction error,
simulate, serve over loopback, bad input."""
from __future__ import annotations

import dataclasses
import json
import socket
import threading
import time
import tomllib
from dataclasses import replace

import numpy as np
import pytest

from stewart_plan import Kinematics, Platform
from stewart_plan.cli import main
from stewart_plan.control.controller import CausalController, LegState
from stewart_plan.control.predictors import Autoregressive, ConstantVelocity, Hold, Predictor
from stewart_plan.control.serve import parse_sample, serve
from stewart_plan.control.simulate import simulate
from stewart_plan.feasibility.pose_rates import PLAN_RATE_COLUMNS
from stewart_plan.planner import hold_reference
from stewart_plan.problem import parse_problem
from stewart_plan.spec import within_spec

from helpers import check_every_limit, wait_for_serve_loop

SEA = """
[base]
kind = "sea_state"
hs_m = {hs}
tp_s = 10.0
heading_deg = 150.0
scale = 10.0
seed = 5
duration_s = {T}
[smoothing]
rate_hz = 100
[controller]
predictor = "{pred}"
latency_s = {lat}
noise_mm_deg = {noise}
"""


def sea(hs=0.4, T=3.0, pred="ar", lat=0.02, noise=0.0, extra=""):
    return parse_problem(tomllib.loads(SEA.format(hs=hs, T=T, pred=pred, lat=lat, noise=noise)
                                       + extra), "sea.toml")


@pytest.fixture(scope="module")
def kin():
    return Kinematics(Platform.paper())


# --------------------------------------------------------------------------- predictors

def _feed(p: Predictor, f, t):
    for ti in t:
        p.observe(ti, f(ti))


def test_predictors_on_a_sine_against_the_formula():
    w = 2 * np.pi / 3.0
    f = lambda t: np.array([0, 0, 0.05 * np.sin(w * t), 0, 0, 0])   # noqa: E731
    t = np.arange(0, 12, 0.02)
    fut = t[-1] + 0.02 + np.arange(50) * 0.02
    truth = 0.05 * np.sin(w * fut)
    h, cv, ar = Hold(), ConstantVelocity(), Autoregressive(8, 10.0, 0.1)
    for p in (h, cv, ar):
        _feed(p, f, t)
    assert np.allclose(h.predict(fut).pose[:, 2], 0.05 * np.sin(w * t[-1]))
    # constant velocity: the tangent (a line fitted over 0.1 s: close to the derivative)
    v = cv.predict(fut).rate[0, 2]
    assert abs(v - 0.05 * w * np.cos(w * t[-1])) < 0.02 * 0.05 * w
    # an AR model predicts a sine (an AR(2) process) almost exactly over a second
    pr = ar.predict(fut)
    assert np.max(np.abs(pr.pose[:, 2] - truth)) < 2e-4
    assert np.max(np.abs(pr.rate[:, 2] - 0.05 * w * np.cos(w * fut))) < 2e-3
    assert np.max(np.abs(pr.acc[:, 2] + 0.05 * w * w * np.sin(w * fut))) < 2e-2


def test_ar_averages_its_phases_only_on_noisy_dofs():
    """z carries 1 mm of white noise, rx none: the noise test flags z only; averaging the
    forecasts of the lag grid's 5 phases cuts z's acceleration error (against the
    formula) several-fold, and rx (clean) is forecast as by the newest phase alone."""
    w = 2 * np.pi / 3.0
    rng = np.random.default_rng(3)
    t = np.arange(0, 12, 0.02)
    clean = np.zeros((t.size, 6))
    clean[:, 2] = 0.05 * np.sin(w * t)
    clean[:, 3] = 0.02 * np.sin(w * t + 1.0)
    meas = clean.copy()
    meas[:, 2] += 1e-3 * rng.standard_normal(t.size)
    noisy = Autoregressive.noise_dominated(meas - meas.mean(axis=0))
    assert noisy.tolist() == [False, False, True, False, False, False]
    fut = t[-1] + 0.02 + np.arange(3) * 0.02
    one, five = Autoregressive(8, 10.0, 0.1, phases=1), Autoregressive(8, 10.0, 0.1, phases=5)
    for p in (one, five):
        for ti, q in zip(t, meas):
            p.observe(ti, q)
    a1, a5 = one.predict(fut), five.predict(fut)
    acc_true = -0.05 * w * w * np.sin(w * fut)
    e1 = np.sqrt(np.mean((a1.acc[:, 2] - acc_true) ** 2))
    e5 = np.sqrt(np.mean((a5.acc[:, 2] - acc_true) ** 2))
    assert e5 < 0.5 * e1
    np.testing.assert_array_equal(a5.pose[:, 3], a1.pose[:, 3])


def test_ar_order_grows_with_its_history():
    """The AR model uses one lag per 6 lag-spaced samples of its window, at least 8 and
    at most ar_order: 8 lags on 4 s of 50 Hz samples (40 lag-spaced samples), 16 on
    10 s, 30 from 18 s on; a model of ar_order <= 8 keeps its order.
    Every order forecasts a two-sine motion (an AR(4) process) to a few mm at 0.5 s
    (under 3 mm on 4 s of history, about 2 mm on 10 s, under 1.1 mm on more)."""
    w1, w2 = 2 * np.pi / 3.0, 2 * np.pi / 1.7
    f = lambda t: np.array([0, 0, 0.04 * np.sin(w1 * t) + 0.01 * np.sin(w2 * t + 1),   # noqa: E731
                            0, 0, 0])
    orders = []
    for T in (4.0, 10.0, 30.0, 80.0):
        ar, small = Autoregressive(30, 60.0, 0.1), Autoregressive(6, 60.0, 0.1)
        t = np.arange(0, T, 0.02)
        for p in (ar, small):
            _feed(p, f, t)
        fut = t[-1] + 0.02 + np.arange(25) * 0.02
        truth = np.array([f(x)[2] for x in fut])
        for p in (ar, small):
            err = np.max(np.abs(p.predict(fut).pose[:, 2] - truth))
            assert err < (3e-3 if T < 5 else 2.5e-3 if T < 20 else 1.2e-3)
        orders.append((ar.last_coefficients.shape[1], small.last_coefficients.shape[1]))
    assert orders == [(8, 6), (16, 6), (30, 6), (30, 6)]


def test_ar_normal_equations_are_the_explicit_least_squares_ones():
    """The AR fit's X'X, X'y, y'y (from strided windows) equal those of the explicit
    regression matrix X (rows r = p s .. n-1, column i = x[r - s (i + 1)])."""
    from stewart_plan.control.predictors import lagged_normal_equations
    rng = np.random.default_rng(4)
    for n, s, p in ((3000, 5, 30), (300, 5, 8), (50, 1, 3)):
        x = rng.standard_normal((n, 6))
        A, b, c = lagged_normal_equations(x, s, p)
        rows = np.arange(p * s, n)
        X = x.T[:, rows[:, None] - s * np.arange(1, p + 1)[None, :]]     # (6, m, p)
        Y = x.T[:, rows]
        np.testing.assert_allclose(A, np.einsum("dmi,dmj->dij", X, X), rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(b, np.einsum("dmi,dm->di", X, Y), rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(c, (Y * Y).sum(axis=1), rtol=1e-12)


def test_ar_without_enough_history_predicts_like_constant_velocity():
    ar, cv = Autoregressive(8, 20.0, 0.1), ConstantVelocity()
    f = lambda t: np.full(6, 0.01 * t)   # noqa: E731
    t = np.arange(0, 0.5, 0.02)
    _feed(ar, f, t)
    _feed(cv, f, t)
    fut = np.array([0.6, 0.8])
    assert np.allclose(ar.predict(fut).pose, cv.predict(fut).pose)
    assert np.allclose(ar.predict(fut).pose, 0.01 * fut[:, None])


# --------------------------------------------------------------------------- spec

def test_within_spec_counts_time_inside_the_band():
    t = np.linspace(0, 1, 101)
    r = np.zeros((101, 6))
    r[:51, 2] = 0.002          # 2 mm on the first half, z spec 1 mm
    out = within_spec(t, r, np.array([0, 0, 1e-3, 0, 0, 0]))
    # trapezoid weights: samples 0..50 stand for 0.005 + 50 x 0.01 = 0.505 s outside
    assert out.duration_s == pytest.approx(1.0, abs=1e-12)
    assert out.dof_time_s[0] == out.duration_s and not out.within
    assert out.dof_time_s[2] == pytest.approx(1.0 - 0.505, abs=1e-12)
    assert out.overall_time_s == out.dof_time_s[2]
    assert out.by_dof[2] == pytest.approx(0.495, abs=1e-12) and out.overall == out.by_dof[2]
    d = out.to_report()        # report.json's per cent
    assert d["x_mm"] == 100.0 and d["within"] is False
    assert abs(d["z_mm"] - 49.5) < 1e-9 and d["overall"] == d["z_mm"]
    assert within_spec(t, r, np.array([0, 0, 2e-3, 0, 0, 0])).within
    one = within_spec(t[:1], r[:1], np.array([0, 0, 1e-3, 0, 0, 0]))   # a single sample
    assert one.by_dof[2] == 0.0 and one.by_dof[0] == 1.0 and one.to_report()["z_mm"] == 0.0


# --------------------------------------------------------------------------- limits

def test_no_limit_broken_under_a_wrong_prediction_beyond_the_envelope(kin):
    # hold predicts the base at rest while it heaves ~100 mm: a large prediction error
    pb = sea(hs=1.0, T=4.0, pred="hold", lat=0.05, noise=0.5)
    res = simulate(pb, kin, references=False)
    check_every_limit(res, kin)


def test_no_limit_broken_from_a_mid_motion_start(kin):
    pb = sea(hs=1.0, T=2.0, pred="constant_velocity")
    p = kin.platform
    ctrl = CausalController(kin, lambda t: hold_reference(t, p.home_pose()),
                            ConstantVelocity(), setpoint_rate_hz=100, options=pb.planner,
                            initial=LegState(np.full(6, p.min_length + 0.02), np.full(6, -0.09),
                                             np.full(6, -0.5)))
    t = np.arange(0, 2.0, 0.02)
    base = pb.base.evaluate(t + 3.0)          # joins the sea 3 s in, moving
    D = []
    for i, ti in enumerate(t):
        ctrl.observe(ti, base.pose[i])
        ctrl.control_tick(ti)
        for _ in range(2):
            D.append(ctrl.setpoint_tick().length - p.min_length)
    D = np.array(D)
    # it starts 20 mm from the bottom going down at 90 mm/s: braking keeps the stroke
    assert D.min() >= 0 and D.max() <= p.stroke


def test_no_limit_broken_with_measurements_dropped(kin):
    pb = sea(hs=1.0, T=3.0, pred="ar")
    p = kin.platform
    pred = Autoregressive(8, 20.0, 0.1)
    ctrl = CausalController(kin, lambda t: hold_reference(t, p.home_pose()), pred,
                            setpoint_rate_hz=100, options=pb.planner)
    t = np.arange(0, 3.0, 0.02)
    base = pb.base.evaluate(t)
    rng = np.random.default_rng(1)
    D, V = [], []
    for i, ti in enumerate(t):
        if rng.random() > 0.5 and not (1.0 < ti < 1.6):     # half dropped, and a gap
            ctrl.observe(ti, base.pose[i])
        ctrl.control_tick(ti)
        for _ in range(2):
            s = ctrl.setpoint_tick()
            D.append(s.length - p.min_length)
            V.append(s.velocity)
    D, V = np.array(D), np.array(V)
    assert D.min() >= 0 and D.max() <= p.stroke
    assert np.abs(V).max() <= p.max_speed


# --------------------------------------------------------------------------- simulate

def test_simulate_is_deterministic_for_a_seed(kin):
    pb = sea(T=1.5, noise=0.5)
    a = simulate(pb, kin, references=False)
    b = simulate(pb, kin, references=False)
    assert np.array_equal(a.stroke, b.stroke) and np.array_equal(a.upper, b.upper)
    c = simulate(replace(pb, controller=replace(pb.controller, seed=9)), kin, references=False)
    assert not np.array_equal(a.stroke, c.stroke)


def test_oracle_without_latency_matches_the_exact_inversion(kin):
    # a sea the platform compensates: with the true future, the causal controller
    # converges to exact cancellation (after its start from mid-stroke)
    pb = sea(hs=0.2, T=5.0, pred="oracle", lat=0.0)
    res = simulate(pb, kin, references=False)
    late = res.t > 3.5
    assert np.abs(res.residual[late, :3]).max() < 2e-4


def test_simulate_cli_writes_csv_report_and_exits(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text(SEA.format(hs=0.4, T=2.0, pred="ar", lat=0.02, noise=0.0)
                 + "[spec]\nx_mm = 1000\ny_mm = 1000\nz_mm = 1000\nrx_deg = 90\nry_deg = 90"
                   "\nrz_deg = 90\n")
    out = tmp_path / "o"
    code = main(["simulate", str(f), "-o", str(out), "--quiet", "--no-figures"])
    rep = json.loads((out / "report.json").read_text())
    assert code == 0 and rep["compensated"] and rep["feasible"]
    assert rep["within_spec_pct"]["overall"] == 100.0
    for k in ("step_p50_ms", "step_p99_ms", "step_max_ms", "deadline_misses"):
        assert k in rep["timing"]
    assert set(rep["clairvoyant"]["residual"]) == set(rep["residual"]) == \
        set(rep["reactive"]["residual"])
    head = (out / "simulate.csv").read_text().splitlines()[0].split(",")
    assert head[0] == "t_s" and head[1] == "x_m" and head[7] == "base_x_m"
    assert head[18] == "D6_mm" and head[-24:] == list(PLAN_RATE_COLUMNS)
    # check simulate.csv reads the applied pose's exact rates, so it gives the margins of
    # simulate's own check (the leg rates from the setpoints, not stencils of the knots)
    js = tmp_path / "c.json"
    assert main(["check", str(out / "simulate.csv"), "--platform", str(f),
                 "--json", str(js)]) == 0
    chk = json.loads(js.read_text())
    for k in ("speed", "accel", "psi", "gamma", "push_force", "pull_force", "leg_power"):
        m, c = rep["margins"][k]["margin"], chk["margins"][k]["margin"]
        # the knots' leg speeds (accelerations) are the setpoints' at those ticks; the
        # setpoint check sees the ticks between them too
        assert c >= m - 1e-6 * abs(rep["margins"][k]["bound"]) - 1e-9, k
        assert c == pytest.approx(m, rel=0.02, abs=1e-6 * abs(rep["margins"][k]["bound"])), k
    # the exact spec (default) is not met by a causal controller: exit 1
    f.write_text(SEA.format(hs=0.4, T=2.0, pred="ar", lat=0.02, noise=0.0))
    assert main(["simulate", str(f), "-o", str(out), "--quiet", "--no-figures"]) == 1


def test_simulate_report_is_the_typed_result_in_file_units(kin):
    """``report()`` is serialised from the result's typed fields: the ticks by mode, their
    wall times (s in the result, ms in the report), and each reference run's residual,
    recomputed here from its arrays."""
    from stewart_plan.planner import residual_stats
    pb = sea(hs=0.4, T=2.0, noise=0.5)
    res = simulate(pb, kin, references=True)
    rep = res.report()
    assert json.loads(json.dumps(rep)) == rep == res.report()
    assert rep["controller"]["ticks"] == dataclasses.asdict(res.ticks)
    assert sum(rep["controller"]["ticks"][m] for m in ("track", "brake", "park")) == \
        res.timing.ticks == rep["timing"]["ticks"] == round(res.duration_s * 50)
    assert rep["timing"]["period_ms"] == pytest.approx(res.timing.period_s * 1e3) == 20.0
    assert rep["timing"]["step_max_ms"] == pytest.approx(res.timing.step_max_s * 1e3)
    assert rep["timing"]["step_p50_ms"] <= rep["timing"]["step_max_ms"]
    assert rep["wall_time_s"] == res.wall_time_s and rep["problem"]["duration_s"] == 2.0
    assert [c.name for c in res.references] == ["clairvoyant", "reactive"]
    for c in res.references:
        assert rep[c.name]["residual"] == residual_stats(c.t, c.residual).to_report()
        assert rep[c.name]["within_spec_pct"] == within_spec(c.t, c.residual,
                                                             pb.spec).to_report()
        assert rep[c.name]["feasible"] is c.feasible
    reactive = res.references[1]
    assert np.array_equal(reactive.t, res.t) and reactive.residual.shape == res.residual.shape
    assert rep["reactive"]["violations"] == [] and reactive.feasible
    assert "violations" not in rep["clairvoyant"]
    assert rep["residual"] == res.residual_stats.to_report()
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.ticks.track = 0


def test_simulate_summary_names_why_ticks_braked(monkeypatch, kin):
    """A tick that brakes says why in the summary; an exception inside a tick (a defect,
    never a broken limit: the controller brakes) is called an internal error."""
    from stewart_plan.cli.simulate import summary
    pb = sea(hs=0.4, T=3.0, pred="hold", lat=0.02).with_duration(1.0)
    orig = CausalController.move_reason      # the guard's checks on the legs' move
    calls = {"n": 0}

    def failing(self, target, aim=None):
        calls["n"] += 1
        if calls["n"] % 5 == 0:
            raise IndexError("a planted fault")
        return orig(self, target, aim)

    monkeypatch.setattr(CausalController, "move_reason", failing)
    res = simulate(pb, kin, references=False)
    reasons = res.report()["controller"]["fallback_reasons"]
    assert reasons.get("error: IndexError", 0) >= 1
    assert res.report()["feasible"]               # a brake keeps every limit
    text = summary(res, {})
    line = [x for x in text.splitlines() if x.startswith("ticks that braked")]
    assert line and "error: IndexError (an internal error: please report it)" in line[0]


@pytest.mark.parametrize("text, key", [
    ("[controller]\nrate_hz = 0", "[controller] rate_hz"),
    ("[controller]\nrate_hz = 30", "[controller] rate_hz"),
    ("[controller]\npredictor = \"kalman\"", "[controller] predictor"),
    ("[controller]\nlatency_s = -0.1", "[controller] latency_s"),
    ("[controller]\nnoise_mm_deg = [1, 2]", "[controller] noise_mm_deg"),
    ("[controller]\nar_order = 0", "[controller] ar_order"),
    ("[controller]\nhorizon_s = 0.01", "[controller] horizon_s"),
    ("[controller]\nmru_history_s = -1", "[controller] mru_history_s"),
    ("[controller]\nwhat = 1", "[controller] what"),
    ("[spec]\nz_mm = -1", "[spec] z_mm"),
    ("[spec]\nyaw = 1", "[spec] yaw"),
])
def test_bad_input_names_file_and_key(tmp_path, capsys, text, key):
    f = tmp_path / "bad.toml"
    f.write_text(text + "\n")
    assert main(["simulate", str(f), "-o", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "bad.toml" in err and key in err
    assert not (tmp_path / "o").exists()


def test_mru_history_starts_the_ar_predictor_warm(kin):
    """[controller] mru_history_s: the predictor is given that much MRU history from
    before the start, so the controller tracks from the first tick (no park for want of
    a measurement) and the AR model is fitted from the start (it predicts like
    constant_velocity until its window holds 3 x order lags); the history is the same
    seeded MRU, so the run stays deterministic, and every limit is kept."""
    import stewart_plan.control.controller as C
    seen = []
    orig = C.CausalController._plan_job

    def job(self, t, *args):
        out = orig(self, t, *args)
        if not seen:
            seen.append((self.predictor.count, self.predictor.history[0][0]))
            seen.append(self.predictor.last_coefficients is not None)
        return out

    C.CausalController._plan_job = job
    try:
        pb = sea(hs=0.6, T=1.0, noise=0.5, extra="mru_history_s = 10\n")
        # inline: the job's predictor is looked at here (beside the loop it runs in a
        # process of its own; the same run)
        res = simulate(pb, kin, references=False, threaded=False)
    finally:
        C.CausalController._plan_job = orig
    (count, first), fitted = seen
    # the first job has the history: 10 s at 50 Hz (t = 0 arrives latency_s later)
    assert count == 500 and abs(first - (-10.0)) < 1e-9 and fitted
    # with no plan in force the first plan is taken at its own tick: none parked
    assert res.report()["controller"]["ticks"]["park"] == 0
    assert res.report()["controller"]["mru_history_s"] == pytest.approx(10.0)
    check_every_limit(res, kin)
    again = simulate(pb, kin, references=False)
    np.testing.assert_array_equal(res.stroke, again.stroke)
    cold = simulate(sea(hs=0.6, T=1.0, noise=0.5), kin, references=False)
    # cold: the first sample arrives latency_s = 20 ms in; the first plan waits for the
    # second (an estimate with a rate), 40 ms in, and is taken at once
    assert cold.report()["controller"]["ticks"]["park"] == 2


def test_mru_history_of_a_recorded_log_starts_at_its_first_sample(kin, tmp_path):
    """A base log has no motion before its first sample: mru_history_s gives none (the
    run is the cold one, no error for asking)."""
    t = np.arange(0, 3.0001, 0.01)
    z = 0.01 * np.sin(2 * np.pi * t / 1.5)
    rows = "\n".join(f"{a:.2f},0,0,{b:.6f},0,0,0" for a, b in zip(t, z))
    (tmp_path / "log.csv").write_text("t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg\n" + rows + "\n")
    text = ('[base]\nkind = "csv"\nfile = "log.csv"\nduration_s = 1\n[smoothing]\n'
            'rate_hz = 100\n[controller]\nmru_history_s = {h}\n')
    runs = []
    for h in (0, 30):
        f = tmp_path / f"p{h}.toml"
        f.write_text(text.format(h=h))
        runs.append(simulate(parse_problem(tomllib.loads(f.read_text()), str(f)), kin,
                             references=False))
    np.testing.assert_array_equal(runs[0].stroke, runs[1].stroke)
    assert runs[1].report()["controller"]["ticks"]["park"] == \
        runs[0].report()["controller"]["ticks"]["park"] == 2
    assert runs[1].report()["controller"]["mru_history_s"] == 0.0     # what it really had


# --------------------------------------------------------------------------- serve

def test_parse_sample():
    t, q = parse_sample(b"1.5,0.01,0,0.02,1,0,0")
    assert t == 1.5 and np.allclose(q, [0.01, 0, 0.02, np.radians(1), 0, 0])
    for bad in (b"", b"1,2,3", b"a,b,c,d,e,f,g", b"1,2,3,4,5,6,nan", b"\xff\xfe", b"1,2,3,4,5,6,7,8"):
        assert parse_sample(bad) is None


def _free_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    return s, port


def test_serve_survives_bad_datagrams_and_parks_when_the_mru_falls_silent(tmp_path, kin):
    pb = sea(T=30.0, pred="constant_velocity")
    # no real-time set-up (as helpers.start_serve): its memory lock is the whole test
    # process's
    pb = replace(pb, controller=replace(pb.controller, realtime="off"))
    sink, sink_port = _free_port()
    sink.settimeout(0.05)
    ready = threading.Event()
    port = {}
    result = {}

    def run():
        result["rep"] = serve(pb, ("127.0.0.1", 0), ("127.0.0.1", sink_port), rate_hz=100,
                              timeout_s=0.3, duration=3.0, out=tmp_path, quiet=True, kin=kin,
                              ready=lambda p: (port.setdefault("p", p), ready.set()))
    th = threading.Thread(target=run)
    th.start()
    assert ready.wait(60)
    wait_for_serve_loop(th)
    mru = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    dest = ("127.0.0.1", port["p"])
    t0 = time.monotonic()
    # 1.2 s of a 50 Hz MRU: 60 samples (a count, not a time: a loaded machine stalls the
    # sender, which then catches up on its absolute schedule), with 6 malformed,
    # 6 duplicated and 4 out of order
    for k in range(60):
        tm = 0.02 * k
        q = pb.base.evaluate(np.array([tm])).pose[0]
        msg = f"{tm:.4f}," + ",".join(f"{x:.6f}" for x in
                                       np.concatenate([q[:3], np.degrees(q[3:])]))
        mru.sendto(msg.encode(), dest)
        if k % 10 == 3:
            mru.sendto(b"garbage,,", dest)
            mru.sendto(msg.encode(), dest)                # duplicate
        if k % 17 == 5:
            mru.sendto(f"{tm - 0.5:.4f},0,0,0,0,0,0".encode(), dest)   # out of order
        time.sleep(max(0.0, t0 + 0.02 * (k + 1) - time.monotonic()))
    # then silence: the service parks at mid-stroke
    th.join(60)
    assert not th.is_alive()
    rep = result["rep"]
    c = rep["counts"]
    assert c["malformed"] >= 5 and c["duplicated"] >= 5 and c["out_of_order"] >= 2
    assert c["accepted"] > 30 and c["sent"] > 100 and c["parked"] == 1
    assert rep["feasible"], rep["violations"][:3]
    # why ticks did not track, as in simulate's report; never an exception in a tick
    reasons = rep["controller"]["fallback_reasons"]
    assert isinstance(reasons, dict) and not any(k.startswith("error:") for k in reasons)
    got = []
    try:
        while True:
            got.append(sink.recv(4096))
    except socket.timeout:
        pass
    rows = np.array([[float(x) for x in g.decode().split(",")] for g in got])
    assert rows.shape[1] == 13
    mid = kin.platform.stroke * 1e3 / 2
    assert np.allclose(rows[-1, 1:7], mid, atol=1e-6) and np.allclose(rows[-1, 7:], 0, atol=1e-6)
    assert (tmp_path / "serve_log.csv").exists()
    assert json.loads((tmp_path / "report.json").read_text())["counts"]["parked"] == 1
    sink.close()
    mru.close()


def test_serve_bad_address_is_bad_input(tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_text("")
    assert main(["serve", str(f), "--listen", "nohost", "--send", "127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert "--listen" in err and len(err.strip().splitlines()) == 1


def test_guard_keeps_a_quarter_of_the_margins_the_mpc_plans_with(kin):
    """The MPC plans leg speeds to (1 - speed_margin) of the limit; a target a hair
    beyond that (its linearisation error) is accepted by the guard, which holds what is
    applied to (1 - speed_margin / 4); beyond that, and beyond the true limit, refused."""
    from types import SimpleNamespace
    p = kin.platform
    ctrl = CausalController(kin, lambda t: hold_reference(t, p.home_pose()), Hold(),
                            setpoint_rate_hz=100)
    m = ctrl.opts.speed_margin
    assert ctrl.lim.v_max == pytest.approx(p.max_speed * (1 - m / 4))
    mid = np.full(6, p.min_length + p.stroke / 2)
    ik = SimpleNamespace(psi=np.zeros(6), gamma=np.zeros(6), tilt=np.zeros(6))

    def verdict(speed):
        v = np.full(6, speed)
        ctrl.state = LegState(mid - v * ctrl.dt, v.copy(), np.zeros(6))
        return ctrl.safe(LegState(mid, v, np.zeros(6)), ik)

    planned = p.max_speed * (1 - m)
    assert verdict(planned * (1 + 1e-5)) == ""
    assert verdict(p.max_speed * (1 - m / 8)) == "target speed/accel"
    assert verdict(p.max_speed * 1.001) == "target speed/accel"


def test_guard_refuses_states_whose_brake_breaks_the_speed_limit(kin):
    """At speed v and acceleration a the speed still grows by a|a| / 2 j_max before the
    acceleration (jerk-limited) reaches 0.  Ruckig's own brake from 95 % of the speed
    limit still accelerating outward goes past the limit (checked here by ruckig itself);
    the guard refuses such states, in both directions, and accepts the decelerating one."""
    import ruckig
    p = kin.platform
    ctrl = CausalController(kin, lambda t: hold_reference(t, p.home_pose()), Hold(),
                            setpoint_rate_hz=100)
    L = ctrl.lim
    mid = np.full(6, p.min_length + p.stroke / 2)
    v = np.full(6, 0.95 * L.v_max)
    a_out = np.full(6, 0.9 * L.a_max)
    inp = ctrl.state_inp(LegState(mid, v, a_out))
    ctrl.brake_inp(inp)
    otg, out = ruckig.Ruckig(6, 0.001), ruckig.OutputParameter(6)
    peak = 0.0
    while otg.update(inp, out) == ruckig.Result.Working:
        peak = max(peak, max(out.new_velocity))
        out.pass_to_input(inp)
    assert peak > L.v_max * 1.01                  # the brake itself overshoots
    assert not ctrl.speed_recoverable(LegState(mid, v, a_out))
    assert not ctrl.speed_recoverable(LegState(mid, -v, -a_out))
    assert ctrl.speed_recoverable(LegState(mid, v, -a_out))
    assert ctrl.speed_recoverable(LegState(mid, np.full(6, L.v_max), np.zeros(6)))


def test_mpc_keeps_its_own_state_while_the_legs_follow(kin):
    """The MPC plans from its own last plan (from the reference itself at the start),
    never from the legs while they catch up or follow: on a sea state within the
    envelope, no re-anchor and no brake in 4 s, and its deviation stays zero."""
    res = simulate(sea(hs=0.4, T=4.0), kin, references=False)
    ticks = res.report()["controller"]["ticks"]
    assert ticks["brake"] == 0 and ticks["reanchor"] == 0
    assert ticks["track"] + ticks["park"] == 200          # 4 s at 50 Hz


def test_cold_start_plans_on_an_estimate_with_a_rate(kin):
    """From a cold start the first plan waits for two MRU samples and is taken at the
    tick its job ran: its estimate of the base then moves as the base does (the
    difference of the two samples), where one sample alone would hold it still."""
    import stewart_plan.control.controller as C
    pb = sea(hs=0.4, T=0.5)
    seen = []
    orig = C.CausalController._activate

    def activate(self, plan):
        if not seen:
            seen.append((plan, self._tick, len(self.mpc_records)))
        return orig(self, plan)

    C.CausalController._activate = activate
    try:
        res = simulate(pb, kin, references=False, threaded=False)
    finally:
        C.CausalController._activate = orig
    (plan, tick, before), = seen
    dt = 1.0 / pb.controller.rate_hz
    assert before == 0 and tick == 2 and plan.start == pytest.approx(2 * dt)
    # its estimate's rate is the two samples' difference (the base moves at 7 mm/s)
    q = pb.base.evaluate(np.array([0.0, dt])).pose
    assert np.max(np.abs(q[1] - q[0])) / dt > 5e-3
    np.testing.assert_allclose(plan.base_rate[0], (q[1] - q[0]) / dt, rtol=1e-6, atol=1e-9)
    assert res.report()["controller"]["ticks"]["park"] == 2


def test_guard_accepts_ruckig_running_onto_the_speed_limit(kin):
    """Ruckig's time-optimal move onto the speed limit runs along v + a|a| / 2j = v_max:
    every state of it is recoverable (rounding included), a state beyond is not."""
    import ruckig
    p = kin.platform
    ctrl = CausalController(kin, lambda t: hold_reference(t, p.home_pose()), Hold(),
                            setpoint_rate_hz=100)
    L = ctrl.lim
    inp = ctrl.state_inp(LegState(np.full(6, p.min_length), np.zeros(6), np.zeros(6)))
    ctrl._position_inp(inp, LegState(np.full(6, p.min_length + p.stroke), np.zeros(6),
                                     np.zeros(6)), None)
    tr = ruckig.Trajectory(6)
    ruckig.Ruckig(6).calculate(inp, tr)
    on_limit = 0
    for t in np.linspace(0.0, tr.duration / 2, 2001):
        pos, v, a = (np.asarray(x) for x in tr.at_time(t))
        assert ctrl.speed_recoverable(LegState(pos, v, a))
        on = bool(np.all(np.abs(v + a * np.abs(a) / (2 * L.j_max) - L.v_max) < 1e-9))
        on_limit += on
        assert not (on and ctrl.speed_recoverable(LegState(pos, v + 1e-6, a)))
    assert on_limit > 100           # the move runs on the limit's curve for a while


@pytest.mark.parametrize("phase", [0.0, 2.0, 3.5, 5.0])
def test_catch_up_closes_on_a_moving_target_without_overshoot(phase):
    """A leg at rest 8 mm behind a target leg moving on a sine (40 mm/s peak, towards the
    leg or away from it): the catch-up in the target's frame closes the offset within
    0.3 s, within every limit at every setpoint, and ends on the target's path; it
    passes that path by less than the frame's constant-acceleration model errs over a
    move (jerk x duration^3 / 6, 0.2 mm here; an absolute move to where the target will
    be passed it by 0.3-3.3 mm, or had not reached it in 0.8 s)."""
    from stewart_plan.control.legs import ControllerLimits, LegMover
    from stewart_plan.planner import PlannerOptions
    p = Platform.paper()
    lim = ControllerLimits.of(p, PlannerOptions().scaled_margins(0.25))
    dt, sub = 0.02, 20
    mover = LegMover(lim, dt, sub, dt / sub)
    mid = p.min_length + p.stroke / 2
    amp, w = 0.02, 2.0

    def target(t):
        t = np.atleast_1d(t)[:, None] * np.ones(6)
        return (mid + amp * np.sin(w * t + phase), amp * w * np.cos(w * t + phase),
                -amp * w * w * np.sin(w * t + phase))

    state = LegState(target(0.0)[0][0] - 0.008, np.zeros(6), np.zeros(6))
    err, acc_prev = [], state.acceleration
    for k in range(40):
        l1, v1, a1 = (x[0] for x in target((k + 1) * dt))
        P, V, A = mover.moves(state, LegState(l1, v1, a1))
        ts = k * dt + np.arange(1, sub + 1) * dt / sub
        err.append(P - target(ts)[0])
        assert np.abs(V).max() <= lim.v_max and np.abs(A).max() <= lim.a_max
        jerk = np.diff(np.vstack([acc_prev[None], A]), axis=0) / (dt / sub)
        assert np.abs(jerk).max() <= lim.j_max * (1 + 1e-9)
        state, acc_prev = LegState(P[-1], V[-1], A[-1]), A[-1]
    err = np.concatenate(err)
    assert err.max() < 3e-4                      # hardly past the target's path
    assert np.abs(err[-sub:]).max() < 1e-6       # and on it at the end
    close = np.flatnonzero(np.abs(err[:, 0]) < 5e-5)[0] * dt / sub
    assert close <= 0.3


def test_a_failed_qp_tracks_the_reference_under_the_guard(monkeypatch, kin):
    """When the MPC's QP fails its plan has no deviation: inside the envelope the fast
    loop still tracks the reference on the estimate (the guard decides), so with every
    QP failing the top is held as well as with the MPC, and every limit is kept."""
    from stewart_plan.planner import RecedingHorizonMPC
    pb = sea(hs=0.4, T=4.0)
    good = simulate(pb, kin, references=False)
    orig = RecedingHorizonMPC.step

    def failing(self, *a, **k):
        d, st = orig(self, *a, **k)
        return d, dataclasses.replace(st, success=False, status="planted failure")

    monkeypatch.setattr(RecedingHorizonMPC, "step", failing)
    res = simulate(pb, kin, references=False)
    ticks = res.report()["controller"]["ticks"]
    assert ticks["qp_fail"] > 100 and ticks["brake"] == 0
    assert ticks["track"] == good.report()["controller"]["ticks"]["track"]
    check_every_limit(res, kin)
    m = res.t >= 1.0
    assert np.abs(res.residual[m, 2]).max() < 2e-3
    assert np.abs(res.residual[m, 2]).max() < 2 * np.abs(good.residual[m, 2]).max() + 1e-4

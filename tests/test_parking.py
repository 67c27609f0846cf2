"""Setpoints that keep every limit from a plan that keeps every limit: the parking and
homing moves, the fastest stop they are made of, and the planner's stop rows.

* :mod:`stewart_plan.stopping` against ruckig's own velocity-interface stop (positions,
  extremes, duration, speeds) and its derivatives against finite differences.
* The smoother's parking and homing moves: the stop, then a move between states at
  rest; their stroke is the stop's, and a stop that leaves the stroke is caught.
* The planner's stop rows: their Jacobian against finite differences, the compiled
  and numpy paths alike, a plan that needs them, and a start that cannot be reached.
* A quick subset of the random family of the robustness corpus, planned, smoothed and
  checked: no export refused for a plan that keeps every limit (the whole family runs
  in ``stewart-plan bench --only robustness``).
"""
from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import ruckig

from stewart_plan import Kinematics, Platform, motion
from stewart_plan.errors import StewartInputError
from stewart_plan.feasibility import check_setpoints
from stewart_plan.pipeline import plan_problem
from stewart_plan.planner import PlannerOptions, hold_reference, plan_motion
from stewart_plan.planner.initial import start_violation
from stewart_plan.planner.rows import knot_model
from stewart_plan.planner.spline import n_control_points
from stewart_plan.planner.transcription import Transcription, stack_base
from stewart_plan.planner.windows import plan_window
from stewart_plan.problem import load_problem
from stewart_plan.robustness import load_generator, run_case
from stewart_plan.smoothing import KnotStates, smooth
from stewart_plan.stopping import stop_extremes

DATA = Path(__file__).parent / "data"
GEN = load_generator()
P = Platform.paper()                      # 100 mm/s, 1000 mm/s^2, 20000 mm/s^3
MID = P.min_length + 0.5 * P.stroke


def ruckig_stop(v, a, amax, jmax):
    """ruckig's velocity interface to rest from (0, v, a): (trajectory, samples (n, 3))."""
    otg, inp, tr = ruckig.Ruckig(1), ruckig.InputParameter(1), ruckig.Trajectory(1)
    inp.control_interface = ruckig.ControlInterface.Velocity
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [10.0], [amax], [jmax]
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [v], [a]
    inp.target_velocity, inp.target_acceleration = [0.0], [0.0]
    otg.calculate(inp, tr)
    smp = np.array([[x[0] for x in tr.at_time(s)] for s in np.linspace(0, tr.duration, 401)])
    return tr, smp


# --------------------------------------------------------------------------- the stop

def test_stop_extremes_are_ruckigs_stop(rng):
    """Excursions, duration and turn speed of the formulas equal ruckig's stop (its
    position extrema, duration, and the largest speed of its samples), for states over
    every regime: with and without a hold at the acceleration limit, a speed against
    the turn speed, near rest."""
    amax, jmax = 1.3, 20.0
    n = 400
    v = rng.uniform(-0.3, 0.3, n) * rng.choice([1.0, 0.1, 0.01], n)
    a = rng.uniform(-amax, amax, n) * rng.choice([1.0, 0.1, 0.01], n)
    st = stop_extremes(v, a, amax, jmax)
    holds = crosses = 0
    for i in range(n):
        tr, smp = ruckig_stop(v[i], a[i], amax, jmax)
        ext = tr.position_extrema[0]
        assert st.up[i] == pytest.approx(max(ext.max, 0.0), abs=1e-12)
        assert st.down[i] == pytest.approx(min(ext.min, 0.0), abs=1e-12)
        assert st.duration[i] == pytest.approx(tr.duration, abs=1e-12)
        k = np.argmax(np.abs(smp[:, 1]))
        assert abs(smp[k, 1]) <= abs(st.turn[i]) + 1e-12 or abs(smp[k, 1]) <= abs(v[i]) + 1e-12
        assert abs(st.turn[i]) <= np.abs(smp[:, 1]).max() + 1e-4   # reached (sampled)
        holds += np.any(np.isclose(np.abs(smp[:, 2]), amax, rtol=1e-9))
        crosses += np.any(np.diff(np.sign(smp[:, 1])) != 0)
    assert holds > 20 and crosses > 20             # every regime was met


def test_stop_derivatives_match_finite_differences(rng):
    amax, jmax = 1.3, 20.0
    n = 5000
    v = rng.uniform(-0.3, 0.3, n) * rng.choice([1.0, 0.1, 0.01], n)
    a = rng.uniform(-amax, amax, n) * rng.choice([1.0, 0.1, 0.01], n)
    st = stop_extremes(v, a, amax, jmax, gradient=True)
    h = 1e-7
    for name, d in (("up", st.d_up), ("down", st.d_down), ("turn", st.d_turn)):
        for i, (dv, da) in enumerate(((h, 0.0), (0.0, h))):
            fd = (getattr(stop_extremes(v + dv, a + da, amax, jmax), name)
                  - getattr(stop_extremes(v - dv, a - da, amax, jmax), name)) / (2 * h)
            np.testing.assert_allclose(d[i], fd, rtol=1e-5, atol=1e-5)
    # at rest: no excursion, no slope
    rest = stop_extremes(0.0, 0.0, amax, jmax, gradient=True)
    assert rest.up == rest.down == rest.turn == 0.0
    assert np.all(rest.d_up == 0) and np.all(rest.d_down == 0)


def test_stop_from_full_speed_travels_the_textbook_distance():
    """From the speed limit at zero acceleration, with a hold: v^2/2A + vA/2J."""
    v, A, J = 0.1, 1.0, 20.0
    st = stop_extremes(v, 0.0, A, J)
    assert float(st.up) == pytest.approx(v * v / (2 * A) + v * A / (2 * J), rel=1e-12)
    assert float(st.duration) == pytest.approx(v / A + A / J, rel=1e-12)


# --------------------------------------------------------------------------- the moves

def end_knots(stroke_mm, speed_mm_s, acc_mm_s2=0.0, at_start=False, T=0.3, dt=0.01):
    """Knots on a straight leg motion (every leg alike) that end (or start) at the
    given stroke, speed and acceleration, with constant acceleration."""
    t = np.arange(0, T + 1e-9, dt)
    tau = (t - (0.0 if at_start else T))
    v0, a0 = speed_mm_s * 1e-3, acc_mm_s2 * 1e-3
    l = P.min_length + stroke_mm * 1e-3 + v0 * tau + 0.5 * a0 * tau ** 2
    v = v0 + a0 * tau
    one = np.ones((1, 6))
    return KnotStates(t, l[:, None] * one, v[:, None] * one, np.full((t.size, 6), a0))


def test_parking_stops_each_leg_first_then_moves_at_rest_to_mid_stroke():
    """From 140 mm moving out at 90 mm/s the parking move's stroke peaks where the stop
    ends (formula), below the end stop, then it goes monotonically to mid-stroke."""
    knots = end_knots(140.0, 90.0, 200.0)
    sp = smooth(P, knots, homing=False)
    park = sp.phase_slice("parking")
    st = stop_extremes(0.09, 0.2, P.max_accel, P.max_jerk)
    D = sp.stroke[park.start - 1:]
    assert D.max() == pytest.approx(0.140 + float(st.up), abs=1e-9)
    k = int(np.argmax(D[:, 0]))
    assert np.all(np.diff(D[k:, 0]) <= 1e-12)          # at rest, then down to mid-stroke
    np.testing.assert_allclose(sp.length[-1], MID, atol=1e-12)
    assert check_setpoints(P, sp.t, sp.stroke, sp.velocity, sp.acceleration).feasible
    info = sp.summary.parking
    assert info.within_limits and info.brake_duration_s > 0
    assert info.stroke_reached_m[1] == pytest.approx(D.max(), abs=1e-12)
    rep = info.to_report()          # report.json names the parking's stop as such
    assert rep["stop_duration_s"] == info.brake_duration_s and "start_length_m" not in rep


def test_a_stop_beyond_the_stroke_is_caught():
    """From 149.5 mm moving out at 100 mm/s no stop keeps the stroke (7.5 mm of braking):
    the parking move's peak is that stop's, and the setpoint check flags it."""
    sp = smooth(P, end_knots(149.5, 100.0), homing=False)
    st = stop_extremes(0.1, 0.0, P.max_accel, P.max_jerk)
    assert sp.stroke.max() == pytest.approx(0.1495 + float(st.up), abs=1e-9)
    assert not sp.summary.parking.within_limits
    rep = check_setpoints(P, sp.t, sp.stroke, sp.velocity, sp.acceleration)
    assert {v.limit for v in rep.violations} == {"stroke_max"}


def test_homing_plays_the_stop_from_the_first_knot_backwards():
    """Arriving at 10 mm moving out at 80 mm/s, the legs come from below: the homing's
    lowest stroke is where the reversed stop ends; it keeps the stroke, reaches the first
    knot state exactly, and from 2 mm it would not (flagged)."""
    knots = end_knots(10.0, 80.0, -300.0, at_start=True)
    sp = smooth(P, knots, parking=False)
    hom = sp.phase_slice("homing")
    i0 = hom.stop
    st = stop_extremes(-0.08, -0.3, P.max_accel, P.max_jerk)
    assert sp.stroke[:i0 + 1].min() == pytest.approx(0.010 + float(st.down), abs=1e-9)
    np.testing.assert_allclose(sp.length[i0], knots.length[0], atol=1e-12)
    np.testing.assert_allclose(sp.velocity[i0], knots.velocity[0], atol=1e-12)
    np.testing.assert_allclose(sp.acceleration[i0], knots.acceleration[0], atol=1e-12)
    np.testing.assert_allclose(sp.length[0], MID, atol=1e-12)
    assert np.all(sp.velocity[0] == 0) and np.all(sp.acceleration[0] == 0)
    assert check_setpoints(P, sp.t, sp.stroke, sp.velocity, sp.acceleration).feasible
    sp2 = smooth(P, end_knots(2.0, 80.0, -300.0, at_start=True), parking=False)
    rep = check_setpoints(P, sp2.t, sp2.stroke, sp2.velocity, sp2.acceleration)
    assert {v.limit for v in rep.violations} == {"stroke_min"}
    assert not sp2.summary.homing.within_limits


def test_homing_to_a_knot_past_the_speed_limit_is_a_finding_not_bad_input():
    """A first knot at -95 mm/s braking at 600 mm/s^2 was faster than the limit just
    before (95 + 9 mm/s): the homing breaks the speed limit, which the check reports."""
    sp = smooth(P, end_knots(75.0, -95.0, 600.0, at_start=True, T=0.1), parking=False)
    rep = check_setpoints(P, sp.t, sp.stroke, sp.velocity, sp.acceleration)
    assert "speed" in {v.limit for v in rep.violations}
    st = stop_extremes(0.095, 0.6, P.max_accel, P.max_jerk)
    assert abs(float(st.turn)) == pytest.approx(0.104, abs=1e-9)
    assert np.abs(sp.velocity).max() == pytest.approx(abs(float(st.turn)), rel=1e-3)


# --------------------------------------------------------------------------- the stop rows

def test_stop_rows_jacobian_matches_finite_differences_on_both_paths():
    kin = Kinematics(P)
    t = np.arange(0, 1.0 + 1e-9, 0.01)
    m = motion.Sines((motion.SineComponent("z", 0.03, 2.0),
                      motion.SineComponent("rx", math.radians(2), 1.5)), np.zeros(6))
    base, ref = m.evaluate(t), hold_reference(t, P.home_pose())
    K, mm = t.size, 3
    ncp = n_control_points(K, mm)
    tr = Transcription(knot_model(P), PlannerOptions(), 0.01, ref, stack_base(base),
                       np.zeros((ncp, 6)), np.ones(ncp, bool), mm, (True, True))
    x = np.random.default_rng(0).normal(0, 2e-4, tr.nx)     # within the limits
    _, g, _ = tr.evaluate_at(x)
    A = g[:, tr.rows["accel"].cols]
    assert np.abs(A[[0, -1]]).max() < P.max_accel
    sel = tr.select(np.zeros((K, tr.rows.n_knot), bool),
                    np.zeros((K - 1, tr.rows.n_interval), bool))
    assert sel.ng == sel.stop.size == tr.stop.n == 36
    J = np.zeros((sel.ng, tr.nx))
    J[tr.jac_rows(sel), tr.jac_cols(sel)] = tr.jacobian_triplets(x, sel)
    h = 1e-7
    fd = np.column_stack([(tr.g_values(x + h * e, sel) - tr.g_values(x - h * e, sel)) / (2 * h)
                          for e in np.eye(tr.nx)])
    assert np.abs(fd).max() > 1.0
    np.testing.assert_allclose(J, fd, atol=1e-5 * np.abs(fd).max())
    vc, cc, Ac = tr.band_rows(x, sel, "c")
    vn, cn, An = tr.band_rows(x, sel, "numpy")
    np.testing.assert_allclose(vc, vn, atol=1e-12)
    assert np.array_equal(cc, cn)
    np.testing.assert_allclose(Ac, An, atol=1e-9)
    ids = tr.row_ids(sel)
    assert ids.size == sel.ng and np.unique(ids).size == ids.size
    # the values are the stop's: the last knot's leg 1 up row
    L, V = g[-1, tr.rows["length"].start], g[-1, tr.rows["speed"].start]
    st = stop_extremes(V, A[-1, 0], P.max_accel, P.max_jerk)
    r = int(np.flatnonzero((tr.stop.k == K - 1) & (tr.stop.kind == 0) & (tr.stop.leg == 0))[0])
    assert tr.g_values(x, sel)[r] * tr.stop.scale[r] == pytest.approx(L + float(st.up), abs=1e-15)


@pytest.fixture(scope="module")
def near_end():
    return load_problem(DATA / "parking_near_stroke_end.toml")


def test_the_planner_ends_where_the_legs_can_stop(near_end, kin):
    """Planned without the stop rows, a leg ends where its fastest stop passes the upper
    stroke end; with them (the default) every leg's stop keeps the stroke with half the
    margin, and the run's setpoints keep every limit."""
    pr = near_end
    base = pr.base_trajectory()
    ref = pr.reference(base)
    kinp = Kinematics(pr.platform)
    p = pr.platform
    opts = pr.planner

    def end_stop(d):
        prob = Transcription(knot_model(p), opts, opts.dt, ref, stack_base(base), d,
                             np.zeros(d.shape[0], bool), opts.knots_per_interval(opts.dt))
        _, g, _ = prob.evaluate(d, jacobian=False)
        L, V, A = (g[-1, prob.rows[n].cols] for n in ("length", "speed", "accel"))
        st = stop_extremes(V, A, p.max_accel, p.max_jerk)
        return (L + st.up - p.min_length).max(), (L + st.down - p.min_length).min()

    d0 = np.zeros((3, 6))
    # without force rows, as plan_problem plans it (far from the preset's force limits);
    # where a free plan ends inside the dead band depends on the SQP's path: with the
    # band's proximal weight at 1e-2 on every knot this one ends with a leg whose stop
    # passes the stroke end (at the default 1e-3, 1 mm inside it)
    free_opts = replace(opts, force_rows=False, sqp=replace(opts.sqp, prox_start=1e-2))
    free, _ = plan_window(kinp, ref, base, free_opts, d0, final=False)
    assert end_stop(free)[0] > p.stroke                    # a stop would break the stroke
    res = plan_problem(pr, kinp, with_baseline=False)
    assert res.check.feasible and res.plan.solver.success
    hi, lo = end_stop(res.plan.control_points)
    assert hi <= p.stroke - 0.5 * opts.stroke_margin + 1e-9 and lo >= 0
    sp = smooth(p, KnotStates.from_leg_states(res.plan.t, res.plan.legs))
    chk = check_setpoints(p, sp.t, sp.stroke, sp.velocity, sp.acceleration)
    assert chk.feasible, chk.violations


def test_a_start_that_cannot_be_reached_from_rest(kin):
    """A start within every limit from which the homing cannot keep the stroke is out
    of reach: "reference" refuses it (bad input), "auto" plans its own start, whose
    homing keeps every limit."""
    t = np.arange(0, 2.0 + 1e-9, 0.01)
    # the top held 73 mm low (strokes 3.5 mm) while the base heaves down at 74 mm/s:
    # the legs lengthen from below, and a stop from 74 mm/s takes 4.5 mm
    m = motion.Sines((motion.SineComponent("z", 0.012, 1.0, math.pi),), np.zeros(6))
    base = m.evaluate(t)
    ref = hold_reference(t, P.home_pose() + np.array([0, 0, -0.073, 0, 0, 0]))
    y0 = ref.state(0)
    from stewart_plan.planner.initial import base_window
    why = start_violation(kin, base_window(base, slice(0, 1)), y0)
    assert why is not None and "from rest" in why[0], why
    with pytest.raises(StewartInputError, match="from rest"):
        plan_motion(kin, base, ref, initial="reference")
    plan = plan_motion(kin, base, ref, initial="auto")
    assert plan.solver.initial.used == "optimized"
    sp = smooth(P, KnotStates.from_leg_states(plan.t, plan.legs))
    assert check_setpoints(P, sp.t, sp.stroke, sp.velocity, sp.acceleration).feasible
    assert sp.summary.homing.within_limits


# --------------------------------------------------------------------------- the sweep

#: cases of the random family whose plans end (or start) where a state-to-state move
#: to or from mid-stroke breaks the stroke or the speed limit unless the planner keeps
#: a stop within them: parking up and down the stroke, at the speed limit, homing from
#: below and above, and a first knot faster than the limit just before it
QUICK = ("r040", "r058", "r107", "r157", "r159", "r056", "r184")


def test_random_sweep_quick_subset_exports_whenever_the_plan_keeps_every_limit(tmp_path):
    cases = [c for c in GEN.random_cases(0) if c.name in QUICK]
    assert len(cases) == len(QUICK)
    paths = GEN.write_cases(tmp_path, cases)
    kins = {}
    for path in paths:
        r = run_case(path, kins).row
        assert r["exit_code"] in (0, 1) and not r["no_plan"], (path.name, r["error"])
        assert r["breaks"] == 0, (path.name, r["break_limits"])
        assert r["sp_feasible"] == 1 and r["refused"] == 0, (path.name, r["sp_break"])
        for key in ("home_stroke_mm", "park_stroke_mm", "home_speed_mm_s", "park_speed_mm_s"):
            assert r[key] is None or r[key] >= 0, (path.name, key, r[key])


def test_random_family_is_seeded_and_varied(tmp_path):
    a = GEN.write_cases(tmp_path / "a", GEN.random_cases(3, 40))
    b = GEN.write_cases(tmp_path / "b", GEN.random_cases(3, 40))
    assert [p.read_bytes() for p in a] == [p.read_bytes() for p in b]
    probs = [load_problem(p) for p in a]
    kinds = {type(pr.base).__name__ for pr in probs}
    assert len(kinds) >= 2
    whole = [abs(pr.duration / 0.01 - round(pr.duration / 0.01)) < 1e-6 for pr in probs]
    assert sum(whole) < len(probs) // 2               # most horizons: not whole knots
    assert len({pr.platform.max_speed for pr in probs}) > 10
    assert {pr.initial for pr in probs} == {"auto", "home"}
    assert any(np.any(pr.spec > 0) for pr in probs) and any(np.all(pr.spec == 0) for pr in probs)
    assert len(GEN.random_cases(0)) >= 200

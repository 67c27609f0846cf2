"""The rows that keep the limits between coarse knots (``planner.rows.between_knot_rows``),
each against something independent: the IK of ``Kinematics.inverse``, a quintic solved
with numpy, central differences of the rows, the numpy twin of ``_rows.c``, and ruckig's
setpoints through plans of random problems on 20, 30 and 50 ms knots."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from stewart_plan.geometry import Platform
from stewart_plan.kinematics import Kinematics
from stewart_plan.planner import PlannerOptions, hold_reference, n_control_points
from stewart_plan.planner.between_rows import FINE_KNOT_S, TurnCurvature, between_knot_rows
from stewart_plan.planner.rows import knot_model
from stewart_plan.planner.transcription import Transcription

from helpers import random_knot_states


def test_between_knot_rows_on_knots_coarser_than_10_ms_or_a_fast_jerk_limit():
    p, o = Platform.paper(), PlannerOptions()
    assert not between_knot_rows(p, o, FINE_KNOT_S)
    assert not between_knot_rows(p, o, 0.01 + 1e-17)        # a knot period from a grid
    assert not between_knot_rows(p, o, 0.005)
    assert between_knot_rows(p, o, 0.02) and between_knot_rows(p, o, 0.05)
    # at 10 ms a jerk limit that passes the speed margin between knots: J dt^2 / 8 > mu v
    fast = dataclasses.replace(p, max_jerk=8.0 * o.speed_margin * p.max_speed / 0.01 ** 2 * 1.01)
    assert between_knot_rows(fast, o, 0.01)


def _between(kin, K=9, dt=0.05, m=1, rng=None):
    ref = hold_reference(np.arange(K) * dt, kin.platform.home_pose() + 0.002)
    ncp = n_control_points(K, m)
    free = np.ones(ncp, bool)
    free[:3] = False
    B = np.zeros((K, 18)) if rng is None else random_knot_states(kin, rng, K)[1]
    d = np.zeros((ncp, 6)) if rng is None else 1e-3 * rng.standard_normal((ncp, 6))
    tr = Transcription(knot_model(kin.platform), PlannerOptions(), dt, ref, B, d, free, m,
                       between=between_knot_rows(kin.platform, PlannerOptions(), dt))
    assert tr.between and tr.rows.between
    return tr, d


@pytest.mark.parametrize("joints", ["paper", "hardware"])
def test_turn_rows_are_the_fastest_speed_through_the_knot(joints, rng):
    """turn_up / turn_down are 1 -+ (v +- a^2 / 2 J) / v_max of the IK's leg speeds and
    accelerations, the helper length_off the length from mid-stroke, and the rest of the
    table the knot model's own rows; the speed rows are left out (the turn rows imply
    them)."""
    kin = Kinematics(Platform.paper().with_joint_model(joints))
    tr, d = _between(kin, rng=rng)
    p = kin.platform
    Y, g, J = tr.evaluate(d)
    legs = kin.inverse(Y[:, :6], tr.B[:, :6], Y[:, 6:12], tr.B[:, 6:12], Y[:, 12:], tr.B[:, 12:])
    v, a = legs.velocity, legs.acceleration
    r = tr.rows
    np.testing.assert_allclose(g[:, r["turn_up"].cols], 1 - (v + a * a / (2 * p.max_jerk)) / p.max_speed,
                               atol=1e-10)
    np.testing.assert_allclose(g[:, r["turn_down"].cols], 1 + (v - a * a / (2 * p.max_jerk)) / p.max_speed,
                               atol=1e-10)
    np.testing.assert_allclose(g[:, r["length_off"].cols],
                               legs.length - 0.5 * (p.min_length + p.max_length), atol=1e-12)
    g0, J0 = tr.model(Y, tr.B)
    n = tr.model.rows.n_knot
    np.testing.assert_array_equal(g[:, :n - 1], g0[:, :n - 1])
    np.testing.assert_array_equal(J[:, :n], J0)
    # both turn rows at their bound <=> |v| + a^2 / 2J at the speed limit with its margin
    lo = tr.glo[r["turn_up"].start]
    assert lo == pytest.approx(tr.opts.speed_margin)
    mode, _, _ = tr.knot_value_scales()
    assert np.all(mode[r["speed"].cols] == 2) and np.all(mode[r["length_off"].cols] == 2)
    knot, _ = tr.all_row_values(g)
    vmax = (1 - tr.opts.speed_margin) * p.max_speed
    np.testing.assert_allclose(np.maximum(knot[:, r["turn_up"].cols], knot[:, r["turn_down"].cols]),
                               (np.abs(v) + a * a / (2 * p.max_jerk)) / vmax, rtol=1e-9)


def test_interval_rows_are_the_quintic_inside_the_interval(kin, rng):
    """length_mid, speed_mid, accel_q1 / accel_mid / accel_q3 and jerk_mid are the
    quintic through (l, v, a) at both knots at 1/2, 1/4, 1/2, 3/4 and 1/2 of the
    interval (solved here as a 6x6 system), scaled to the jerk rows' bounds."""
    tr, _ = _between(kin, K=6, dt=0.03)
    p, h, K, r = kin.platform, tr.dt, tr.K, tr.rows
    g = np.zeros((K, r.n_knot))
    L, V, A = (r[n].cols for n in ("length", "speed", "accel"))
    g[:, L] = p.min_length + 0.05 + 0.01 * rng.standard_normal((K, 6))
    g[:, V] = 0.1 * rng.standard_normal((K, 6))
    g[:, A] = rng.standard_normal((K, 6))
    g[:, r["length_off"].cols] = g[:, L] - 0.5 * (p.min_length + p.max_length)
    rows = tr.interval_jerk(g)

    def basis(s, d):
        return [math.factorial(n) / math.factorial(n - d) * s ** (n - d) if n >= d else 0.0
                for n in range(6)]
    M = np.array([basis(0, 0), basis(0, 1), basis(0, 2), basis(h, 0), basis(h, 1), basis(h, 2)])
    llo, lhi, _ = r.limits("length", p, tr.opts)
    vlim = r.limits("speed", p, tr.opts)[1]
    alim = r.limits("accel", p, tr.opts)[1]
    for k in range(K - 1):
        for leg in range(6):
            c = np.linalg.solve(M, [g[k, L][leg], g[k, V][leg], g[k, A][leg],
                                    g[k + 1, L][leg], g[k + 1, V][leg], g[k + 1, A][leg]])
            at = lambda s, d: float(np.dot(basis(s, d), c))       # noqa: E731
            want = {"length_mid": (at(h / 2, 0) - 0.5 * (llo + lhi)) * tr.jmax / (0.5 * (lhi - llo)),
                    "speed_mid": at(h / 2, 1) * tr.jmax / vlim,
                    "accel_q1": at(h / 4, 2) * tr.jmax / alim,
                    "accel_mid": at(h / 2, 2) * tr.jmax / alim,
                    "accel_q3": at(3 * h / 4, 2) * tr.jmax / alim,
                    "jerk_mid": at(h / 2, 3), "jerk_start": at(0, 3), "jerk_end": at(h, 3)}
            for name, w in want.items():
                assert rows[k, r[name].start + leg] == pytest.approx(w, rel=1e-7, abs=1e-9)


def test_between_rows_jacobian_is_their_central_difference(kin, rng):
    """Every row of a between-knot transcription (knot, turn, interval) at random states:
    jacobian_triplets equal central differences of g_values over the free points (but
    the singularity guard's, whose gradient is computed only near the guard)."""
    tr, d = _between(kin, K=8, dt=0.05, m=1, rng=rng)
    x = d[tr.free_cp].ravel()
    mode, _, _ = tr.knot_value_scales()
    keep = mode != 2
    keep[tr.rows["singularity"].start] = False
    sel = tr.select(np.broadcast_to(keep, (tr.K, tr.rows.n_knot)),
                    np.ones((tr.K - 1, tr.rows.n_interval), bool))
    Jd = np.zeros((sel.ng, tr.nx))
    Jd[tr.jac_rows(sel), tr.jac_cols(sel)] = tr.jacobian_triplets(x, sel)
    h = 1e-7
    fd = np.empty_like(Jd)
    for i in range(tr.nx):
        e = np.zeros(tr.nx)
        e[i] = h
        fd[:, i] = (tr.g_values(x + e, sel) - tr.g_values(x - e, sel)) / (2 * h)
    scale = np.abs(Jd).max(axis=1, keepdims=True) + 1e-12
    np.testing.assert_allclose(Jd / scale, fd / scale, atol=2e-5)


@pytest.mark.parametrize("m", [1, 2])
def test_turn_curvature_is_the_outer_product_of_the_acceleration_gradient(kin, rng, m):
    """TurnCurvature (IPOPT's Hessian term of the turn rows) is, summed over its
    entries, the upper triangle of sum_i max(-lambda_i, 0) grad a_i grad a_i^T /
    (j_max v_max) over the selected turn rows i, with grad a_i the central difference
    of the leg's acceleration row at that knot; the other rows add nothing."""
    tr, d = _between(kin, K=8, dt=0.05, m=m, rng=rng)
    x = d[tr.free_cp].ravel()
    r, p = tr.rows, kin.platform
    knot = np.zeros((tr.K, r.n_knot), bool)
    for name in ("length", "turn_up", "turn_down"):
        knot[:, r[name].cols] = rng.random((tr.K, 6)) < 0.7
    sel = tr.select(knot, rng.random((tr.K - 1, r.n_interval)) < 0.5)
    lam = rng.standard_normal(sel.ng)
    tc = TurnCurvature(tr, sel)
    assert tc.size == np.isin(sel.cc, np.r_[r["turn_up"].cols, r["turn_down"].cols]).sum() > 0
    H = np.zeros((tr.nx, tr.nx))
    np.add.at(H, (tc.rows, tc.cols), tc.values(x, lam))
    # the acceleration row of each selected turn row's leg and knot
    up = r["turn_up"].start
    leg = np.where(sel.cc >= r["turn_down"].start, sel.cc - r["turn_down"].start, sel.cc - up)
    turn = np.flatnonzero((sel.cc >= up) & (sel.cc < r["turn_down"].start + 6))
    acc = np.zeros((tr.K, r.n_knot), bool)
    acc[sel.kk[turn], r["accel"].start + leg[turn]] = True
    asel = tr.select(acc, np.zeros((tr.K - 1, r.n_interval), bool))
    h = 1e-7
    G = np.empty((asel.ng, tr.nx))
    for i in range(tr.nx):
        e = np.zeros(tr.nx)
        e[i] = h
        G[:, i] = (tr.g_values(x + e, asel) - tr.g_values(x - e, asel)) / (2 * h) * tr.gsc[asel.cc]
    want = np.zeros_like(H)
    for i in turn:
        a = np.flatnonzero((asel.kk == sel.kk[i]) & (asel.cc == r["accel"].start + leg[i]))[0]
        want += max(-lam[i], 0.0) / (p.max_jerk * p.max_speed) * np.outer(G[a], G[a])
    assert np.abs(want).max() > 0
    np.testing.assert_allclose(H, np.triu(want), atol=1e-6 * np.abs(want).max())


def test_compiled_between_rows_equal_the_numpy_path(kin, rng):
    """band_rows and all_row_values of ``_rows.c`` give the numpy path's numbers for the
    between-knot table (the interval rows read their columns from interval_columns)."""
    from stewart_plan.planner.compiled_rows import rows_lib
    if rows_lib() is None:
        pytest.skip("no C compiler")
    for m in (1, 3):
        tr, d = _between(kin, K=31, dt=0.03, m=m, rng=rng)
        x = d[tr.free_cp].ravel() + 1e-3 * rng.standard_normal(tr.nx)
        for q in (1.0, 0.4):
            sel = tr.select(rng.random((tr.K, tr.rows.n_knot)) < q,
                            rng.random((tr.K - 1, tr.rows.n_interval)) < q)
            vals, c0, Ar = tr.band_rows(x, sel)
            v_np, c0_np, Ar_np = tr.band_rows(x, sel, path="numpy")
            np.testing.assert_array_equal(c0, c0_np)
            np.testing.assert_allclose(vals, v_np, rtol=1e-12, atol=1e-9)
            np.testing.assert_allclose(Ar, Ar_np, rtol=1e-12, atol=1e-12 * np.abs(Ar_np).max())
        g = tr.evaluate_at(x)[1]
        knot, jerk = tr.all_row_values(g)
        np.testing.assert_allclose(jerk, np.abs(tr.interval_jerk(g)) / tr.jmax, rtol=1e-12)
        mode, a, dd = tr.knot_value_scales()
        want = np.where(mode == 0, np.abs(g - a) / dd, np.where(mode == 1, (1 - g) / dd, 0.0))
        np.testing.assert_allclose(knot, want, rtol=1e-14)


#: random problems of the robustness corpus whose plans kept every limit on coarse knots
#: while ruckig's setpoints through them were refused or late, by knot period
COARSE_CASES = [(0.02, 116), (0.02, 90), (0.03, 144), (0.05, 14), (0.05, 147)]


@pytest.mark.parametrize("dt,case", COARSE_CASES)
def test_a_plan_on_coarse_knots_gives_setpoints_that_keep_every_limit_on_time(dt, case, tmp_path):
    """Planned on 20-50 ms knots, a random problem's plan that keeps every limit gives
    setpoints (homing, ruckig through the knots, parking) that keep every limit and
    reach every knot on time."""
    from stewart_plan.robustness import load_generator, run_case
    gen = load_generator()
    c = gen.random_cases(0, case + 1)[case]
    text = gen.case_toml(c, 0)
    assert "dt_s = 0.01\n" in text
    path = tmp_path / f"{c.stem}.toml"
    path.write_text(text.replace("dt_s = 0.01\n", f"dt_s = {dt!r}\n"), encoding="utf-8")
    res = run_case(path, {}, setpoints=True)
    row = res.row
    assert res.result is not None and res.result.check.feasible, row
    assert row["breaks"] == 0, row
    assert row["sp_feasible"] == 1 and row["refused"] == 0, row["sp_break"]
    assert row["late_s"] == 0.0, row

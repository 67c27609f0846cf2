"""The Kalman filter in front of the predictor for telegram formats that round a DOF
coarsely (heave in whole centimetres): its model against independent formulas, its
jerk density against a process of known density, the forecast and the near-term
estimate of a staircase against the unfiltered predictor's, and csv left alone."""
from __future__ import annotations

import pickle
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from stewart_plan.control.predictors import Autoregressive, Oracle, make_predictor
from stewart_plan.control.quantised import (Filtered, ca_model, estimator_for, jerk_density,
                                            measurement_variance)
from stewart_plan.control.telegrams import RESOLUTION
from stewart_plan.control.simulate import simulate
from stewart_plan.options import ControllerOptions
from stewart_plan.problem import load_problem

from helpers import check_every_limit

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"

Q_STEP = 0.01       # psxn23's heave step, m


def test_measurement_variance_is_the_rounding_error_variance():
    """q²/12 is the variance of rounding a motion spread over many steps (measured
    here), plus the noise's; zero on the DOFs a format does not round."""
    y = np.linspace(-0.3, 0.3, 200_001) + 1e-4 * np.sin(np.arange(200_001))
    err = np.round(y / Q_STEP) * Q_STEP - y
    R = measurement_variance(RESOLUTION["psxn23"], np.zeros(6))
    assert R[2] == pytest.approx(np.var(err), rel=0.01)
    assert R[0] == R[1] == 0.0 and R[3] > 0
    Rn = measurement_variance(RESOLUTION["tss1"], np.full(6, 0.002))
    assert Rn[2] == pytest.approx(Q_STEP ** 2 / 12 + 0.002 ** 2)
    assert Rn[5] == 0.0                          # tss1 carries no heading
    assert not np.any(measurement_variance(RESOLUTION["csv"], np.full(6, 0.01)))


def test_ca_model_is_the_integrated_white_jerk():
    """F and Q against Van Loan's matrix exponential of the continuous model (jerk
    white, density S, into a triple integrator); F composes over time."""
    A = np.diag([1.0, 1.0], 1)
    B = np.array([[0.0], [0.0], [1.0]])
    S, T = 0.37, 0.02
    M = np.zeros((6, 6))
    M[:3, :3] = -A
    M[:3, 3:] = S * B @ B.T
    M[3:, 3:] = A.T
    E = expm(M * T)
    F_ref = E[3:, 3:].T
    Q_ref = F_ref @ E[:3, 3:]
    F, Q = ca_model(T, np.array([S]))
    np.testing.assert_allclose(F, F_ref, atol=1e-14)
    np.testing.assert_allclose(Q[0], Q_ref, rtol=1e-9, atol=1e-20)
    np.testing.assert_allclose(ca_model(0.03, [S])[0] @ ca_model(0.05, [S])[0],
                               ca_model(0.08, [S])[0], atol=1e-15)


def test_jerk_density_of_a_rounded_white_jerk_process():
    """Motions whose jerk is white with a known density (integrated three times on a
    1 ms grid, 60 s), sampled at 50 Hz and rounded to 1 cm: the density estimated from
    the staircase is the true one within 30 % on each (one realisation's own third
    differences scatter by about that much), within 10 % on their mean."""
    S, dt_f, n_sub = 20.0, 1e-3, 20
    R = Q_STEP ** 2 / 12
    ratios = []
    for seed in range(1, 7):
        jerk = np.random.default_rng(seed).standard_normal(60_000) * np.sqrt(S / dt_f)
        pose = np.cumsum(np.cumsum(np.cumsum(jerk) * dt_f) * dt_f) * dt_f
        y = np.round(pose[::n_sub] / Q_STEP) * Q_STEP
        ratios.append(jerk_density(y[:, None], dt_f * n_sub, np.array([R]))[0] / S)
    assert np.all(np.abs(np.array(ratios) - 1) < 0.3), ratios
    assert abs(np.mean(ratios) - 1) < 0.1, ratios
    # a history that spans no stride has no estimate
    assert np.isnan(jerk_density(y[:5, None], 0.02, np.array([R]))).all()


# a model-scale heave: five components of 2.6-5 s, 11 mm RMS
_W = 2 * np.pi / np.array([2.6, 3.1, 3.5, 4.2, 5.0])
_A = np.array([6.0, 9.0, 8.0, 6.0, 4.0]) * 1e-3
_PH = np.array([0.3, 1.9, 4.0, 2.2, 5.1])


def _heave(t, d=0):
    t = np.asarray(t, float)[..., None]
    return np.sum(_A * _W ** d * np.sin(_W * t + _PH + d * np.pi / 2), axis=-1)


def _staircase_runs(t_hist=30.0, t_eval=6.0, leads=(0.04, 0.1, 0.2, 0.3, 0.5)):
    """(errors of the filtered predictor, of the bare one): rms over the evaluation and
    the ``leads`` of the forecast's pose, acceleration and jerk (the acceleration's
    difference over 20 ms) (3,), SI, on the heave rounded to psxn23's 1 cm, 50 Hz."""
    c = ControllerOptions(predictor="ar", mru_format="psxn23")
    t = np.arange(0.0, t_hist + t_eval, 0.02)
    meas = np.zeros((t.size, 6))
    meas[:, 2] = np.round(_heave(t) / Q_STEP) * Q_STEP
    leads = np.asarray(leads)
    n = leads.size
    out = []
    for pr in (estimator_for(c), make_predictor(c)):
        E = []
        for i, ti in enumerate(t):
            pr.observe(ti, meas[i])
            if ti >= t_hist and i % 10 == 0:
                tt = ti + np.concatenate([leads, leads + 0.02])
                f = pr.predict(tt)
                jerk = (f.acc[n:, 2] - f.acc[:n, 2]) / 0.02
                E.append([f.pose[:n, 2] - _heave(tt[:n]), f.acc[:n, 2] - _heave(tt[:n], 2),
                          jerk - _heave(tt[:n] + 0.01, 3)])
        out.append(np.sqrt(np.mean(np.square(E), axis=(0, 2))))
    return out


@pytest.fixture(scope="module")
def staircase():
    return _staircase_runs()


def test_forecast_of_a_staircase_is_smooth(staircase):
    """Behind the filter the AR forecast's acceleration and jerk (what the MPC's leg
    rows see) are much closer to the true ones than those of the staircase's own
    forecast (0.04-0.5 s ahead), its pose about as close."""
    fil, bare = staircase
    assert fil[1] < 0.75 * bare[1] and fil[2] < 0.8 * bare[2], (fil, bare)
    assert fil[0] < 1.3 * bare[0], (fil, bare)


def test_near_term_estimate_of_a_staircase_from_a_cold_start():
    """From cold starts (2.5 s of staircase, from 12 start times): the near-term
    estimate 40 ms ahead, with the steps judged as noise from the start (the rounding's
    variance known), is never further off than the unfiltered predictor's, and over the
    starts clearly closer in pose and rate (where a short staircase sits on one step,
    the unfiltered predictor takes it for a motion at rest)."""
    c = ControllerOptions(predictor="ar", mru_format="psxn23")
    errs = []
    for t0 in np.arange(0.0, 6.0, 0.5):
        t = np.arange(t0, t0 + 2.5, 0.02)
        meas = np.zeros((t.size, 6))
        meas[:, 2] = np.round(_heave(t) / Q_STEP) * Q_STEP
        row = []
        for pr in (estimator_for(c), make_predictor(c)):
            e = []
            for i, ti in enumerate(t):
                pr.observe(ti, meas[i])
                if i >= 9:
                    n = pr.near_term(np.array([ti + 0.04]))
                    e.append([n.pose[0, 2] - _heave(ti + 0.04),
                              n.rate[0, 2] - _heave(ti + 0.04, 1)])
            row.append(np.sqrt(np.mean(np.square(e), axis=0)))
        errs.append(row)
    errs = np.array(errs)                      # (starts, filtered/bare, pose/rate)
    assert np.all(errs[:, 0] <= errs[:, 1] + 1e-12)
    mean = errs.mean(axis=0)
    assert mean[0, 0] < 0.92 * mean[1, 0] and mean[0, 1] < 0.7 * mean[1, 1], mean


def test_csv_and_the_oracle_are_not_filtered():
    """Full precision (csv): the predictor itself, judging noise from the measurements
    alone, so its runs are what they were; the oracle measures nothing."""
    pr = estimator_for(ControllerOptions(predictor="ar", mru_format="csv"))
    assert type(pr) is Autoregressive and pr.noise_variance is None
    assert type(estimator_for(ControllerOptions(predictor="oracle", mru_format="tss1"),
                              motion=object())) is Oracle
    f = estimator_for(ControllerOptions(predictor="ar", mru_format="tss1"))
    assert isinstance(f, Filtered) and f.dofs.tolist() == [2, 3, 4]


def test_filter_is_causal_deterministic_and_pickles():
    """The same measurements give the same forecasts; a copy pickled mid-stream (as the
    MPC's process receives a predictor) goes on identically; a forecast depends only
    on the measurements before it."""
    c = ControllerOptions(predictor="ar", mru_format="em3000")
    t = np.arange(0.0, 12.0, 0.02)
    meas = np.zeros((t.size, 6))
    meas[:, 2] = np.round(_heave(t) / Q_STEP) * Q_STEP
    a, b = estimator_for(c), estimator_for(c)
    for i in range(300):
        a.observe(t[i], meas[i])
        b.observe(t[i], meas[i])
    b = pickle.loads(pickle.dumps(b))
    at = t[400] + np.array([0.04, 0.3])
    for i in range(300, 400):
        a.observe(t[i], meas[i])
        b.observe(t[i], meas[i])
    pa, pb = a.predict(at), b.predict(at)
    np.testing.assert_array_equal(pa.pose, pb.pose)
    np.testing.assert_array_equal(a.near_term(at).rate, b.near_term(at).rate)
    # a later measurement, very different, does not change what was filtered before it
    hist = a.history[1].copy()
    a.observe(t[400], meas[400] + 1.0)
    np.testing.assert_array_equal(a.history[1][:-1], hist[-(a.history[1].shape[0] - 1):])


def _closed_loop(kin, fmt: str, T: float = 8.0):
    """The suite's model-scale sea state (base seed 11), T s from a cold start, AR at
    50 Hz, 20 ms latency, the MRU's telegrams of ``fmt``: (the run, z rms from 3 s, m)."""
    p = load_problem(PROBLEMS / "sea_state_model_scale_ok.toml").with_duration(T)
    p = replace(p, controller=replace(p.controller, predictor="ar", latency_s=0.02,
                                      rate_hz=50.0, mru_format=fmt))
    res = simulate(p, kin, references=False, threaded=False)
    late = res.t >= 3.0
    return res, float(np.sqrt(np.mean(res.residual[late, 2] ** 2)))


def test_closed_loop_through_a_centimetre_format(kin):
    """Heave in whole centimetres (psxn23) through the closed loop: the MPC's QP fails
    a handful of times in 8 s (about 70 with the forecast of the staircase itself) and
    the z residual from 3 s on is near the rounding's own 2.9 mm RMS (3.5 mm with it),
    every limit kept; csv (not filtered) tracks to a fraction of a millimetre."""
    res, z3 = _closed_loop(kin, "psxn23")
    assert res.ticks.qp_fail <= 12, res.ticks
    assert z3 < 3.0e-3, z3
    check_every_limit(res, kin)
    csv, z3_csv = _closed_loop(kin, "csv", 4.0)
    assert z3_csv < 0.3e-3 and csv.ticks.qp_fail == 0

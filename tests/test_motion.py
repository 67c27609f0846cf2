"""Base motions: analytic derivatives, spectrum normalisation, RAOs, Froude scaling,
recorded-log smoothing, and the [base] config factory."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from stewart_plan import motion as mo
from stewart_plan.errors import StewartInputError
from helpers import write

EPS = np.finfo(float).eps


# --------------------------------------------------------------------------- helpers

def cumtrapz(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Cumulative trapezoid along axis 0, starting at 0 (written here, not scipy's, to
    keep the integration rule explicit)."""
    dt = np.diff(t)[:, None]
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * dt, axis=0)
    return out


def assert_consistent(tr: mo.Trajectory, scale: np.ndarray | None = None):
    """Integrating rate gives pose and integrating acc gives rate, to the trapezoid bound.

    The composite trapezoid rule on a uniform grid errs by at most T dt²/12 max|f''|
    for the integrand f: for f = rate that is the jerk, for f = acc the snap, which
    we estimate by differencing acc (a bound estimate, so a safety factor 2).  A
    rounding floor of 100 eps N max|value| covers summation error.  The test also
    checks that the bound is tiny relative to the motion itself (``scale``), so
    it cannot pass vacuously.
    """
    t = tr.t
    T = t[-1] - t[0]
    dt = float(np.max(np.diff(t)))
    jerk = np.gradient(tr.acc, t, axis=0)
    snap = np.gradient(jerk, t, axis=0)
    n = t.size
    bound_p = 2 * T * dt ** 2 / 12 * np.max(np.abs(jerk), axis=0) \
        + 100 * EPS * n * np.max(np.abs(tr.pose), axis=0)
    bound_v = 2 * T * dt ** 2 / 12 * np.max(np.abs(snap), axis=0) \
        + 100 * EPS * n * np.max(np.abs(tr.rate), axis=0)
    err_p = np.max(np.abs(tr.pose[0] + cumtrapz(tr.rate, t) - tr.pose), axis=0)
    err_v = np.max(np.abs(tr.rate[0] + cumtrapz(tr.acc, t) - tr.rate), axis=0)
    assert np.all(err_p <= bound_p), (err_p, bound_p)
    assert np.all(err_v <= bound_v), (err_v, bound_v)
    if scale is not None:
        moving = scale > 0
        assert np.all(bound_p[moving] < 1e-3 * scale[moving]), (bound_p, scale)
    return err_p, err_v


# --------------------------------------------------------------------------- Trajectory

def test_trajectory_validates_shapes_and_values():
    t = np.linspace(0, 1, 5)
    z = np.zeros((5, 6))
    tr = mo.Trajectory(t, z, z, z)
    assert tr.n == 5 and tr.span == (0.0, 1.0)
    with pytest.raises(ValueError):
        tr.pose[0, 0] = 1.0                              # read-only: containers are immutable
    with pytest.raises(StewartInputError, match=r"Trajectory.pose.*\(5, 6\)"):
        mo.Trajectory(t, np.zeros((5, 5)), z, z)
    bad = z.copy()
    bad[2, 3] = np.nan
    with pytest.raises(StewartInputError, match="Trajectory.acc.*finite"):
        mo.Trajectory(t, z, z, bad)
    with pytest.raises(StewartInputError, match="strictly increasing"):
        mo.Trajectory(t[::-1], z, z, z)


def test_trajectory_sample_slice_shift():
    s = mo.Sines([("z", 0.03, 2.0, 0.4), ("ry", 0.05, 3.0, 0.0)])
    t = np.linspace(0, 6, 121)
    tr = s.evaluate(t)
    tn = np.linspace(0.3, 5.7, 37)
    # with a source: re-evaluated, so identical to evaluating directly
    np.testing.assert_array_equal(tr.sample(tn).pose, s.evaluate(tn).pose)
    # without a source: quintic Hermite interpolation, whose remainder is
    # f^(6)(xi)/6! (t-t0)^3 (t-t1)^3, so |error| <= h^6 max|f^(6)| / (64 * 720);
    # f^(6) of A sin(w t) is bounded by A w^6
    bare = mo.Trajectory(tr.t, tr.pose, tr.rate, tr.acc)
    got = bare.sample(tn)
    ref = s.evaluate(tn)
    h = t[1] - t[0]
    for j, (a, T) in ((2, (0.03, 2.0)), (4, (0.05, 3.0))):
        w = 2 * math.pi / T
        bound = h ** 6 * a * w ** 6 / (64 * 720)
        assert np.max(np.abs(got.pose[:, j] - ref.pose[:, j])) <= bound + 1e-15
        assert np.max(np.abs(got.pose[:, j] - ref.pose[:, j])) > 0      # really interpolated
    # the interpolant's own rate is consistent with its positions
    fine = bare.sample(np.linspace(0, 6, 6001))
    assert_consistent(fine)
    with pytest.raises(StewartInputError, match="outside"):
        bare.sample([-0.1, 1.0])
    sl = tr.slice(1.0, 2.0)
    assert sl.t[0] >= 1.0 and sl.t[-1] <= 2.0 and sl.n == 21
    with pytest.raises(StewartInputError, match="no samples"):
        tr.slice(7, 8)
    off = np.array([0.1, 0, 0.5, 0, 0.01, 0])
    sh = tr.shift(off)
    np.testing.assert_allclose(sh.pose - tr.pose, np.tile(off, (tr.n, 1)), atol=1e-15)
    np.testing.assert_array_equal(sh.rate, tr.rate)
    np.testing.assert_allclose(sh.sample(tn).pose, s.evaluate(tn).pose + off, atol=1e-15)


# --------------------------------------------------------------------------- sines

def test_sines_analytic_derivatives_match_central_differences():
    comps = [("x", 0.01, 7.0, 0.2), ("z", 0.03, 5.0, 1.0), ("z", 0.005, 1.3, 0.0),
             ("rx", math.radians(3), 6.0, -0.5), ("rz", math.radians(1), 11.0, 2.0)]
    s = mo.Sines(comps, offset=[0, 0, 0.1, 0, 0, 0])
    t = np.linspace(0.0, 12.0, 97)
    h = 1e-4
    tr, tp, tm = s.evaluate(t), s.evaluate(t + h), s.evaluate(t - h)
    fd_v = (tp.pose - tm.pose) / (2 * h)
    fd_a = (tp.pose - 2 * tr.pose + tm.pose) / h ** 2
    # central differences err by h²/6 max|f'''| (rate) and h²/12 max|f''''| (acc), plus
    # rounding eps*max|f|/h and 4 eps*max|f|/h²
    amax = np.zeros(6)
    w3 = np.zeros(6)
    w4 = np.zeros(6)
    for dof, a, T, _ in comps:
        j = mo.DOF_INDEX[dof]
        w = 2 * math.pi / T
        amax[j] += a
        w3[j] += a * w ** 3
        w4[j] += a * w ** 4
    fmax = amax + 0.1
    tol_v = h ** 2 / 6 * w3 + 4 * EPS * fmax / h
    tol_a = h ** 2 / 12 * w4 + 8 * EPS * fmax / h ** 2
    assert np.all(np.max(np.abs(fd_v - tr.rate), axis=0) <= tol_v)
    assert np.all(np.max(np.abs(fd_a - tr.acc), axis=0) <= tol_a)
    # y and ry are untouched
    assert np.all(tr.pose[:, [1, 4]] == 0) and np.all(tr.rate[:, [1, 4]] == 0)
    # a direct formula for one component
    np.testing.assert_allclose(tr.pose[:, 0], 0.01 * np.sin(2 * np.pi * t / 7 + 0.2), atol=1e-15)


def test_sines_rejects_bad_components():
    with pytest.raises(StewartInputError, match="not a DOF"):
        mo.Sines([("w", 0.01, 1.0, 0.0)])
    with pytest.raises(StewartInputError, match="period"):
        mo.Sines([("z", 0.01, 0.0, 0.0)])
    with pytest.raises(StewartInputError, match="amplitude"):
        mo.Sines([("z", -0.01, 1.0, 0.0)])


def test_rest_and_grid():
    r = mo.Rest([0, 0, 0.2, 0, 0, 0], duration_s=1.0)
    g = r.grid(0.1)
    assert g.size == 11 and abs(g[-1] - 1.0) < 1e-12
    tr = r.trajectory(0.1)
    assert np.all(tr.pose[:, 2] == 0.2) and not tr.rate.any() and not tr.acc.any()
    with pytest.raises(StewartInputError, match="dt_s"):
        r.grid(0.0)
    with pytest.raises(StewartInputError, match="duration"):
        mo.Rest().grid(0.1)


# --------------------------------------------------------------------------- JONSWAP

@pytest.mark.parametrize("gamma", [1.0, 2.0, 3.3, 7.0])
@pytest.mark.parametrize("hs,tp", [(2.5, 8.0), (0.1, 1.6)])
def test_jonswap_normalisation_and_peak(gamma, hs, tp):
    from scipy.integrate import quad
    wp = 2 * math.pi / tp
    f = lambda w: float(mo.jonswap(np.array([w]), hs, tp, gamma)[0])  # noqa: E731
    # adaptive quadrature with breakpoints at the peak (an independent integrator)
    m0 = sum(quad(f, a * wp, b * wp, limit=200, epsabs=0)[0]
             for a, b in ((0.2, 0.9), (0.9, 1.1), (1.1, 3.0), (3.0, 60.0)))
    assert abs(4 * math.sqrt(m0) - hs) / hs < 0.01
    w = np.linspace(0.5 * wp, 2 * wp, 200_001)
    w_peak = w[np.argmax(mo.jonswap(w, hs, tp, gamma))]
    assert abs(2 * math.pi / w_peak - tp) / tp < 1e-3


def test_jonswap_matches_closed_forms():
    hs, tp = 3.0, 9.0
    wp = 2 * math.pi / tp
    w = np.linspace(0.3 * wp, 5 * wp, 1001)
    # gamma = 1 is Pierson-Moskowitz, whose normalisation is exact in closed form
    pm = 5 / 16 * hs ** 2 * wp ** 4 * w ** -5 * np.exp(-1.25 * (wp / w) ** 4)
    np.testing.assert_allclose(mo.jonswap(w, hs, tp, 1.0), pm, rtol=1e-6)
    # DNV-RP-C205: S_J = (1 - 0.287 ln gamma) S_PM gamma^r, an approximation good to a
    # few percent for 1 <= gamma <= 7
    sig = np.where(w <= wp, 0.07, 0.09)
    r = np.exp(-(w - wp) ** 2 / (2 * sig ** 2 * wp ** 2))
    dnv = (1 - 0.287 * math.log(3.3)) * pm * 3.3 ** r
    np.testing.assert_allclose(mo.jonswap(w, hs, tp, 3.3), dnv, rtol=0.03)


# --------------------------------------------------------------------------- sea states

def test_sea_state_discretisation_energy_and_realised_hs():
    ss = mo.SeaState(2.0, 8.0, gamma=3.3, seed=3, n_components=300)
    # discrete variance sum a²/2 against m0 = (Hs/4)²: the band keeps all but ~0.2%
    m0 = (2.0 / 4) ** 2
    assert abs(np.sum(ss.amplitude ** 2) / 2 / m0 - 1) < 0.02
    # the record's own variance over a long time (components are incommensurate)
    t = np.arange(0, 3600.0, 0.25)
    eta = ss.elevation(t)
    assert abs(4 * eta.std() / 2.0 - 1) < 0.05
    assert np.all((ss.omega > 0.4 * 2 * np.pi / 8) & (ss.omega < 5 * 2 * np.pi / 8))


def test_sea_state_seed_reproducible():
    t = np.linspace(0, 30, 301)
    a = mo.SeaState(1.5, 7.0, heading_deg=120, seed=42).evaluate(t)
    b = mo.SeaState(1.5, 7.0, heading_deg=120, seed=42).evaluate(t)
    c = mo.SeaState(1.5, 7.0, heading_deg=120, seed=43).evaluate(t)
    np.testing.assert_array_equal(a.pose, b.pose)
    np.testing.assert_array_equal(a.acc, b.acc)
    assert np.max(np.abs(a.pose - c.pose)) > 1e-3


def test_sea_state_response_is_the_documented_sum():
    ss = mo.SeaState(2.0, 9.0, heading_deg=135, seed=5, n_components=40)
    t = np.linspace(0, 50, 26)
    tr = ss.evaluate(t)
    hd = math.radians(135)
    # direct formula: q_j = sum_k a_k |H_j| cos(w_k t + phi_k + arg H_j)
    for j, dof in enumerate(mo.DOFS):
        H = mo.DEFAULT_RAO[dof].response(dof, ss.omega, hd)
        q = (ss.amplitude * np.abs(H) * np.cos(np.outer(t, ss.omega) + ss.phase
                                                + np.angle(H))).sum(axis=1)
        np.testing.assert_allclose(tr.pose[:, j], q, atol=1e-12)


def test_parametric_rao_limits_and_headings():
    w = np.array([1e-7, 2 * math.pi / 8.0])   # at 1e-7 rad/s, |H - 1| ~ 2 zeta w / wn ~ 6e-8
    z = mo.ParametricRAO(1.0, 8.0, 0.25, 0.0)
    H = z.response("z", w, 0.3)
    assert abs(H[0] - 1.0) < 1e-6                     # long waves: heave follows the surface
    assert abs(abs(H[1]) - 1 / (2 * 0.25)) < 1e-12    # resonance: gain / (2 zeta)
    assert abs(np.angle(H[1]) + math.pi / 2) < 1e-12  # and lags by 90 deg
    rx = mo.ParametricRAO(1.0, 10.0, 0.1, 0.0)
    Hr = rx.response("rx", w, math.pi / 2)
    assert abs(Hr[0] - w[0] ** 2 / mo.G) < 1e-15      # long waves: follows the wave slope
    # heading factors: head seas give no roll, sway or yaw; beam seas no pitch, surge or yaw
    t = np.linspace(0, 60, 121)
    head = mo.SeaState(2.0, 8.0, heading_deg=180, seed=1).evaluate(t)
    beam = mo.SeaState(2.0, 8.0, heading_deg=90, seed=1).evaluate(t)
    for tr, zero, live in ((head, [1, 3, 5], [0, 2, 4]), (beam, [0, 4, 5], [1, 2, 3])):
        assert np.max(np.abs(tr.pose[:, zero])) < 1e-12
        assert np.all(np.max(np.abs(tr.pose[:, live]), axis=0) > 1e-3)


def test_froude_scaling_single_component():
    lam = 16.0
    fs = mo.froude_scale(lam)
    assert (fs.length, fs.time, fs.frequency) == (1 / 16, 1 / 4, 4.0)
    full = mo.SeaState(3.0, 10.0, heading_deg=135, seed=7, n_components=1)
    model = mo.SeaState(3.0, 10.0, heading_deg=135, seed=7, n_components=1, scale=lam)
    w = float(full.omega[0])
    T_full = 2 * math.pi / w
    t = np.linspace(0, 4 * T_full / 4, 2001)              # four model-scale periods
    m = model.evaluate(t)
    f = full.evaluate(t * 4.0)
    P = np.array([1 / lam] * 3 + [1.0] * 3)
    np.testing.assert_allclose(m.pose, f.pose * P, atol=1e-14)
    np.testing.assert_allclose(m.rate, f.rate * P * 4.0, atol=1e-13)
    np.testing.assert_allclose(m.acc, f.acc * P * 16.0, atol=1e-12)
    # measured directly: the model's heave is a sine of period T/sqrt(lam), amplitude /lam
    z = m.pose[:, 2]
    up = np.nonzero((z[:-1] < 0) & (z[1:] >= 0))[0]
    tc = t[up] - z[up] * (t[up + 1] - t[up]) / (z[up + 1] - z[up])
    assert abs(np.mean(np.diff(tc)) - T_full / 4.0) < 1e-4 * T_full
    amp_full = full.amplitude[0] * abs(mo.DEFAULT_RAO["z"].response("z", full.omega,
                                                                    math.radians(135))[0])
    assert abs(np.max(np.abs(z)) - amp_full / lam) < 1e-3 * amp_full / lam
    # roll keeps its amplitude in degrees
    assert abs(np.max(np.abs(m.pose[:, 3])) - np.max(np.abs(f.pose[:, 3]))) < 1e-3 * \
        np.max(np.abs(f.pose[:, 3]))
    assert_consistent(m, scale=np.max(np.abs(m.pose), axis=0))


def test_froude_scaled_wrapper_equals_scaled_sines():
    lam = 25.0
    s = mo.Sines([("z", 1.0, 8.0, 0.3), ("ry", 0.05, 6.0, 0.0)])
    direct = mo.Sines([("z", 1.0 / lam, 8.0 / 5.0, 0.3), ("ry", 0.05, 6.0 / 5.0, 0.0)])
    t = np.linspace(0, 5, 501)
    a, b = mo.FroudeScaled(s, lam).evaluate(t), direct.evaluate(t)
    np.testing.assert_allclose(a.pose, b.pose, atol=1e-14)
    np.testing.assert_allclose(a.rate, b.rate, atol=1e-13)
    np.testing.assert_allclose(a.acc, b.acc, atol=1e-12)
    with pytest.raises(StewartInputError, match="scale"):
        mo.froude_scale(0.0)


# --------------------------------------------------------------------------- consistency of every kind

def test_integrating_rates_gives_positions_sines_and_sea_state():
    t = np.linspace(0, 20, 20001)
    s = mo.Sines([("z", 0.03, 5.0, 0.0), ("rx", 0.05, 3.0, 1.0), ("x", 0.01, 1.1, 0.0)])
    tr = s.evaluate(t)
    assert_consistent(tr, scale=np.array([0.01, 0, 0.03, 0.05, 0, 0]))
    ss = mo.SeaState(2.0, 8.0, heading_deg=150, seed=11, scale=9.0)
    tr = ss.evaluate(t)
    assert_consistent(tr, scale=np.max(np.abs(tr.pose), axis=0))


def _smooth_truth():
    return mo.Sines([("x", 0.02, 4.0, 0.1), ("y", 0.01, 2.5, 0.0), ("z", 0.05, 6.0, 0.4),
                     ("rx", math.radians(4), 3.0, 0.0), ("ry", math.radians(2), 5.0, 1.0),
                     ("rz", math.radians(1), 9.0, 2.0)])


def test_recorded_log_noise_free_recovers_truth_and_is_consistent():
    truth = _smooth_truth()
    t_log = np.arange(0, 30.0001, 0.01)
    rec = mo.RecordedMotion(t_log, truth.evaluate(t_log).pose, cutoff_hz=2.0)
    t = np.arange(1.0, 29.0, 0.002)                      # interior, away from the one-sided ends
    got, ref = rec.evaluate(t), truth.evaluate(t)
    amp = np.array([0.02, 0.01, 0.05, *np.radians([4, 2, 1])])
    # periods >= 2.5 s are >= 5x the cut-off period 0.5 s: the pass band (gain 1 - 1e-6)
    assert np.all(np.max(np.abs(got.pose - ref.pose), axis=0) < 1e-5 * amp)
    w = 2 * np.pi / np.array([4.0, 2.5, 6.0, 3.0, 5.0, 9.0])
    assert np.all(np.max(np.abs(got.rate - ref.rate), axis=0) < 1e-4 * amp * w)
    assert np.all(np.max(np.abs(got.acc - ref.acc), axis=0) < 1e-3 * amp * w ** 2)
    assert_consistent(got, scale=amp)
    # evaluating right up to the ends works
    rec.evaluate([0.0, 30.0])


def test_recorded_log_with_noise_is_consistent_and_close():
    truth = _smooth_truth()
    t_log = np.arange(0, 30.0001, 0.01)
    rng = np.random.default_rng(0)
    amp = np.array([0.02, 0.01, 0.05, *np.radians([4, 2, 1])])
    noise = 0.01 * amp * rng.standard_normal((t_log.size, 6))          # 1% noise
    rec = mo.RecordedMotion(t_log, truth.evaluate(t_log).pose + noise, cutoff_hz=2.0)
    t = np.arange(0.0, 30.0, 0.0005)          # fine: the noise raises the jerk in the bound
    got = rec.evaluate(t)
    assert_consistent(got, scale=amp)
    inner = (t > 1) & (t < 29)
    err = np.sqrt(np.mean((got.pose[inner] - truth.evaluate(t[inner]).pose) ** 2, axis=0))
    # the filter passes the band below 2 Hz of white noise: RMS ~ sigma sqrt(2 fc dt) = 0.2 sigma
    assert np.all(err < 0.4 * 0.01 * amp)
    # and the fit residual is the removed noise: ~ sigma
    np.testing.assert_allclose(rec.fit_residual, 0.01 * amp, rtol=0.1)


def test_smoothing_filter_cutoff_as_documented():
    """Periods >= 1.5/fc pass within 0.1%; periods <= 0.75/fc are cut below 5%."""
    fc = 2.0
    t = np.arange(0, 60, 0.005)
    inner = (t > 5) & (t < 55)
    for period, lo, hi in ((1.5 / fc, 0.999, 1.001), (3.0 / fc, 0.999, 1.001),
                           (0.75 / fc, 0.0, 0.05), (0.5 / fc, 0.0, 0.05)):
        for phase in (0.0, 1.0):
            y = np.sin(2 * np.pi * t / period + phase)
            pose = np.zeros((t.size, 6))
            pose[:, 2] = y
            fit = mo.RecordedMotion(t, pose, cutoff_hz=fc).evaluate(t).pose[:, 2]
            gain = math.sqrt(np.mean(fit[inner] ** 2) / np.mean(y[inner] ** 2))
            assert lo <= gain <= hi, (period, phase, gain)


def test_spline_fit_matches_scipy_least_squares_spline():
    from scipy.interpolate import make_lsq_spline
    rng = np.random.default_rng(1)
    t = np.sort(rng.uniform(0, 10, 800))                   # irregular sampling
    y = np.sin(1.3 * t) + 0.1 * rng.standard_normal(t.size)
    x = t - t[0]
    # without the ridge: the same least-squares problem as scipy's (assembly + banded Cholesky)
    spl = mo.QuinticBSpline.fit(x, y[:, None], 0.5, ridge=0.0)
    k = 5
    knots = (np.arange(-k, spl.nint + k + 1)) * spl.h
    ref = make_lsq_spline(x, y, knots, k=k)
    xx = np.linspace(0, x[-1], 333)
    for d, tol in ((0, 1e-9), (1, 1e-8), (2, 1e-7)):
        np.testing.assert_allclose(spl(xx, d)[:, 0], ref(xx, d), atol=tol)
    # the default (what RecordedMotion uses): the 1e-10 ridge, there to bridge gaps, moves
    # the fit by < 1e-4 of the data scale (most at the ends, where outer basis functions
    # see few samples) and by < 1e-6 inside
    pose = np.zeros((t.size, 6))
    pose[:, 0] = y
    rec = mo.RecordedMotion(t, pose, cutoff_hz=1.0)
    got = rec.evaluate(xx)
    np.testing.assert_allclose(got.pose[:, 0], ref(xx), atol=1e-4)
    inner = (xx > 1) & (xx < x[-1] - 1)
    np.testing.assert_allclose(got.pose[inner, 0], ref(xx[inner]), atol=1e-6)


def test_spline_bridges_a_gap():
    t = np.r_[np.arange(0, 4, 0.01), np.arange(6, 10, 0.01)]   # 2 s without samples
    pose = np.zeros((t.size, 6))
    pose[:, 2] = 0.01 * t                                        # a ramp: the bridge is exact
    rec = mo.RecordedMotion(t, pose, cutoff_hz=5.0)
    tt = np.linspace(0, t[-1], 500)
    tr = rec.evaluate(tt)
    np.testing.assert_allclose(tr.pose[:, 2], 0.01 * tt, atol=1e-6)
    np.testing.assert_allclose(tr.rate[:, 2], 0.01, atol=1e-5)


def test_trajectory_from_samples():
    truth = _smooth_truth()
    t = np.arange(0.0, 10.0, 0.01)
    tr = mo.trajectory_from_samples(t, truth.evaluate(t).pose, cutoff_hz=3.0)
    np.testing.assert_array_equal(tr.t, t)
    inner = (t > 1) & (t < 9)
    ref = truth.evaluate(t)
    assert np.max(np.abs(tr.rate[inner] - ref.rate[inner])) < 1e-5
    # sample() evaluates the same spline between the samples
    tn = np.linspace(2.0, 3.0, 7)
    np.testing.assert_allclose(tr.sample(tn).pose, ref.sample(tn).pose, atol=1e-6)


# --------------------------------------------------------------------------- base CSV logs

def _log_text(t, pose, header="t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg", lin=1.0, ang=None):
    ang = (180 / math.pi) if ang is None else ang
    rows = [header]
    for ti, q in zip(t, pose):
        vals = [ti, *(q[:3] * lin), *(q[3:] * ang)]
        rows.append(",".join(f"{v:.12g}" for v in vals))
    return "\n".join(rows) + "\n"


def test_load_base_csv_units_offset_and_span(tmp_path):
    truth = _smooth_truth()
    t = np.arange(0, 20.0001, 0.01)
    q = truth.evaluate(t).pose
    a = mo.load_base_csv(write(tmp_path, _log_text(t, q), "a.csv"), cutoff_hz=3.0)
    b = mo.load_base_csv(write(tmp_path, _log_text(
        t, q, "t_s,x_mm,y_mm,z_mm,rx_rad,ry_rad,rz_rad", lin=1e3, ang=1.0), "b.csv"), cutoff_hz=3.0)
    tt = np.linspace(0, 20, 101)
    np.testing.assert_allclose(a.evaluate(tt).pose, b.evaluate(tt).pose, atol=1e-9)
    assert a.duration_s == pytest.approx(20.0) and a.span == pytest.approx((0.0, 20.0))
    c = mo.load_base_csv(tmp_path / "a.csv", cutoff_hz=3.0, time_offset_s=5.0)
    assert c.span == pytest.approx((-5.0, 15.0))
    np.testing.assert_allclose(c.evaluate([0.0, 10.0]).pose, a.evaluate([5.0, 15.0]).pose,
                               atol=1e-12)
    with pytest.raises(StewartInputError, match=r"a\.csv.*outside the log's span 0\.\.20 s"):
        a.evaluate(np.linspace(0, 25, 11))
    with pytest.raises(StewartInputError, match=r"a\.csv.*time_offset_s"):
        mo.load_base_csv(tmp_path / "a.csv", time_offset_s=20.0)


def test_load_base_csv_unwraps_yaw(tmp_path):
    t = np.arange(0, 10.0001, 0.01)
    yaw = np.radians(170) + 0.5 * t / 10 * np.radians(40)      # 170 -> 190 deg, slowly
    q = np.zeros((t.size, 6))
    q[:, 5] = np.angle(np.exp(1j * yaw))                        # as a sensor wraps it
    assert q[:, 5].min() < 0
    rec = mo.load_base_csv(write(tmp_path, _log_text(t, q), "yaw.csv"), cutoff_hz=2.0)
    tr = rec.evaluate(np.linspace(0.5, 9.5, 50))
    np.testing.assert_allclose(tr.rate[:, 5], np.radians(2.0), rtol=1e-6)
    assert tr.pose[:, 5].max() > math.pi


@pytest.mark.parametrize("text,match", [
    ("t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg\n0,0,0,0,0,0,0\n0.1,0,nan,0,0,0,0\n",
     r"bad\.csv:3.*y_m"),
    ("t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg\n0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n",
     r"bad\.csv:4.*increas"),
    ("t_s,x_m,y_m,z_m,rx_deg,ry_deg\n0,0,0,0,0,0\n0.1,0,0,0,0,0\n", r"bad\.csv.*rz"),
    ("t_s,x_m,y_m,z_m,rx_mm,ry_deg,rz_deg\n0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0\n",
     r"bad\.csv.*rx_mm"),
    ("t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg,heave_m\n0,0,0,0,0,0,0,0\n0.1,0,0,0,0,0,0,0\n",
     r"bad\.csv.*heave_m"),
    ("t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg\n0,0,0,0,0,0,0\n", r"bad\.csv.*too short to differentiate.*3 samples"),
])
def test_load_base_csv_errors(tmp_path, text, match):
    with pytest.raises(StewartInputError, match=match):
        mo.load_base_csv(write(tmp_path, text, "bad.csv"))


def test_recorded_motion_array_errors():
    t = np.linspace(0, 1, 11)
    q = np.zeros((11, 6))
    q[4, 2] = np.nan
    with pytest.raises(StewartInputError, match=r"log\.csv.*z of sample 4.*nan"):
        mo.RecordedMotion(t, q, source="log.csv")
    with pytest.raises(StewartInputError, match="increas"):
        mo.RecordedMotion(t[::-1], np.zeros((11, 6)))
    with pytest.raises(StewartInputError, match="cut-off"):
        mo.RecordedMotion(t, np.zeros((11, 6)), cutoff_hz=0.0)


# --------------------------------------------------------------------------- RAO tables

def test_rao_csv_loads_interpolates_and_drives_a_sea_state(tmp_path):
    hd = 150.0
    periods = np.arange(30.0, 1.45, -0.25)                     # descending periods: allowed
    w = 2 * np.pi / periods
    rows = ["# generated from the parametric defaults at 150 deg",
            "period_s," + ",".join(f"{d}_amp_{'m' if i < 3 else 'deg'}_m,{d}_phase_deg"
                                   for i, d in enumerate(mo.DOFS))]
    H = np.stack([mo.DEFAULT_RAO[d].response(d, w, math.radians(hd)) for d in mo.DOFS])
    for k in range(w.size):
        cells = [periods[k]]
        for j in range(6):
            f = 1.0 if j < 3 else 180 / math.pi
            cells += [abs(H[j, k]) * f, math.degrees(np.angle(H[j, k]))]
        rows.append(",".join(f"{c:.12g}" for c in cells))
    path = write(tmp_path, "\n".join(rows) + "\n", "rao.csv")
    tab = mo.load_rao_csv(path)
    np.testing.assert_allclose(tab.response(w), H, atol=1e-10)          # at the table's points
    # linear interpolation between points: midpoint amplitude is the mean of its neighbours
    mid = 0.5 * (tab.omega[10] + tab.omega[11])
    np.testing.assert_allclose(np.abs(tab.response([mid]))[:, 0],
                               0.5 * (tab.amp[:, 10] + tab.amp[:, 11]), rtol=1e-12)
    assert np.all(tab.response([0.01, 100.0]) == 0)                     # zero outside
    # a sea state on the table is close to one on the parametric RAOs it samples
    t = np.linspace(0, 60, 301)
    a = mo.SeaState(2.0, 8.0, heading_deg=hd, rao=tab, seed=4).evaluate(t)
    b = mo.SeaState(2.0, 8.0, heading_deg=hd, seed=4).evaluate(t)
    scale = np.max(np.abs(b.pose), axis=0)
    assert np.all(np.max(np.abs(a.pose - b.pose), axis=0) < 0.03 * scale)
    # the packaged example loads
    ex = Path(mo.__file__).parent.parent / "data" / "rao_example.csv"
    assert mo.load_rao_csv(ex).amp.shape[0] == 6


@pytest.mark.parametrize("text,match", [
    ("period_s,z_amp_m_m\n5,1\n10,1\n", r"rao\.csv:1.*'z_amp_m_m' needs.*z_phase_deg"),
    ("period_s,rx_amp_m_m,rx_phase_deg\n5,1,0\n10,1,0\n", r"rao\.csv:1.*rx_amp_m_m.*deg_m"),
    ("period_s,z_amp_m_m,z_phase_deg\n5,1,0\n10,-1,0\n", r"rao\.csv:3.*negative"),
    ("period_s,z_amp_m_m,z_phase_deg\n5,1,0\n10,1,0\n7,1,0\n", r"rao\.csv:4.*strictly"),
    ("period_s,z_amp_m_m,z_phase_deg\n5,1,0\n0,1,0\n", r"rao\.csv:3.*period_s.*> 0"),
    ("period_s,freq_hz,z_amp_m_m,z_phase_deg\n5,0.2,1,0\n10,0.1,1,0\n", r"rao\.csv:1.*exactly one"),
    ("period_s,heave_amp,z_amp_m_m,z_phase_deg\n5,1,1,0\n10,1,1,0\n",
     r"rao\.csv:1.*unexpected column 'heave_amp'"),
    ("freq_hz\n0.1\n0.2\n", r"rao\.csv.*no RAO columns"),
    ("period_s,z_amp_m_m,z_phase_deg\n5,1,abc\n", r"rao\.csv:2.*not a number"),
])
def test_rao_csv_errors(tmp_path, text, match):
    with pytest.raises(StewartInputError, match=match):
        mo.load_rao_csv(write(tmp_path, text, "rao.csv"))


# --------------------------------------------------------------------------- config factory

def test_config_builds_each_kind(tmp_path):
    src = tmp_path / "problem.toml"
    r = mo.base_from_config({}, src)
    assert isinstance(r, mo.Rest) and r.duration_s == mo.DEFAULT_DURATION_S
    s = mo.base_from_config({"kind": "sines", "duration_s": 10.0,
                             "offset_mm_deg": [0, 0, 10, 0, 0, 0],
                             "sines": [{"dof": "z", "amplitude_mm": 30, "period_s": 5},
                                       {"dof": "rx", "amplitude_deg": 2, "period_s": 4,
                                        "phase_deg": 90}]}, src)
    t = np.linspace(0, 10, 11)
    tr = s.evaluate(t)
    np.testing.assert_allclose(tr.pose[:, 2], 0.01 + 0.03 * np.sin(2 * np.pi * t / 5), atol=1e-15)
    np.testing.assert_allclose(tr.pose[:, 3], np.radians(2) * np.cos(2 * np.pi * t / 4),
                               atol=1e-15)
    assert s.duration_s == 10.0
    ss = mo.base_from_config({"kind": "sea_state", "hs_m": 2.0, "tp_s": 8.0, "seed": 3,
                              "scale": 4, "n_components": 50, "heading_deg": 120,
                              "rao": {"z": {"gain": 0.5}}}, src)
    assert isinstance(ss, mo.SeaState) and ss.scale == 4.0 and ss.omega.size == 50
    direct = mo.SeaState(2.0, 8.0, 3.3, 120.0, {"z": mo.ParametricRAO(0.5, 8.0, 0.3, 0.0)},
                         3, 4.0, 50)
    np.testing.assert_array_equal(ss.evaluate(t).pose, direct.evaluate(t).pose)
    write(tmp_path, "period_s,z_amp_m_m,z_phase_deg\n20,1,0\n2,0.1,-90\n", "rao.csv")
    st = mo.base_from_config({"kind": "sea_state", "hs_m": 2.0, "tp_s": 8.0,
                              "rao_file": "rao.csv"}, src)
    assert isinstance(st.rao, mo.RAOTable)
    assert not st.evaluate(t).pose[:, [0, 1, 3, 4, 5]].any()
    tl = np.arange(0, 12.0001, 0.01)
    write(tmp_path, _log_text(tl, _smooth_truth().evaluate(tl).pose), "log.csv")
    c = mo.base_from_config({"kind": "csv", "file": "log.csv", "time_offset_s": 2.0}, src)
    assert isinstance(c, mo.RecordedMotion) and c.duration_s == pytest.approx(10.0)
    c2 = mo.base_from_config({"kind": "csv", "file": "log.csv", "duration_s": 5.0,
                              "cutoff_hz": 3.0}, src)
    assert c2.duration_s == 5.0 and c2.cutoff_hz == 3.0


@pytest.mark.parametrize("table,match", [
    ({"kind": "wave"}, r"problem\.toml: \[base\] kind: 'wave' is not one of"),
    ({"kind": "rest", "amplitude": 1}, r"problem\.toml: \[base\] amplitude: unknown key"),
    ({"kind": "sines", "hs_m": 1.0, "sines": []}, r"\[base\] hs_m: key is not used by kind 'sines'"),
    ({"kind": "sines"}, r"\[base\] sines: kind 'sines' needs"),
    ({"kind": "sines", "sines": [{"dof": "rx", "amplitude_mm": 3, "period_s": 2}]},
     r"\[base.sines #1\] amplitude_mm: dof 'rx' is a rotation.*amplitude_deg"),
    ({"kind": "sines", "sines": [{"dof": "z", "amplitude_deg": 3, "period_s": 2}]},
     r"\[base.sines #1\] amplitude_deg: dof 'z' is a translation"),
    ({"kind": "sines", "sines": [{"dof": "z", "amplitude_mm": 3, "period_s": 0}]},
     r"\[base.sines #1\] period_s: expected a positive number"),
    ({"kind": "sines", "sines": [{"dof": "z", "amplitude_mm": 3, "period_s": 2},
                                 {"dof": "q", "amplitude_mm": 3, "period_s": 2}]},
     r"\[base.sines #2\] dof: 'q' is not one of"),
    ({"kind": "sines", "sines": [{"dof": "z", "amplitude_mm": 3, "period": 2}]},
     r"\[base.sines #1\] period: unknown key; did you mean 'period_s'"),
    ({"kind": "sines", "sines": [{"dof": "z", "amplitude_mm": 3}]},
     r"\[base.sines #1\]: missing key 'period_s'"),
    ({"kind": "sea_state", "tp_s": 8.0}, r"\[base\] hs_m: kind 'sea_state' needs"),
    ({"kind": "sea_state", "hs_m": 2.0, "tp_s": -8.0}, r"\[base\] tp_s: expected a positive"),
    ({"kind": "sea_state", "hs_m": 2.0, "tp_s": 8.0, "gamma": 0.5}, r"\[base\] gamma"),
    ({"kind": "sea_state", "hs_m": 2.0, "tp_s": 8.0, "n_components": 10.5},
     r"\[base\] n_components: expected an integer"),
    ({"kind": "sea_state", "hs_m": 2.0, "tp_s": 8.0, "scale": 0},
     r"\[base\] scale: expected a positive"),
    ({"kind": "sea_state", "hs_m": 2.0, "tp_s": 8.0, "rao": "ship"}, r"\[base\] rao: 'ship'"),
    ({"kind": "sea_state", "hs_m": 2.0, "tp_s": 8.0, "rao": {"heave": {"gain": 1}}},
     r"\[base.rao\] heave: 'heave' is not a DOF"),
    ({"kind": "sea_state", "hs_m": 2.0, "tp_s": 8.0, "rao": {"z": {"gian": 1}}},
     r"\[base.rao.z\] gian: unknown key; did you mean 'gain'"),
    ({"kind": "sea_state", "hs_m": 2.0, "tp_s": 8.0, "rao": {"z": {"natural_period_s": 0}}},
     r"\[base.rao.z\] natural_period_s: expected a positive"),
    ({"kind": "sea_state", "hs_m": 2.0, "tp_s": 8.0, "rao": {"z": {"damping": 0}}},
     r"\[base.rao.z\] damping: expected a positive"),
    ({"kind": "sea_state", "hs_m": 2.0, "tp_s": 8.0, "rao": {"z": {}}, "rao_file": "r.csv"},
     r"\[base\] rao_file: give either"),
    ({"kind": "sea_state", "hs_m": 2.0, "tp_s": 8.0, "rao_file": "nope.csv"},
     r"nope\.csv: file not found"),
    ({"kind": "csv"}, r"\[base\] file: kind 'csv' needs"),
    ({"kind": "csv", "file": "missing.csv"}, r"missing\.csv: file not found"),
    ({"kind": "csv", "file": "log.csv", "duration_s": 30.0},
     r"problem\.toml: \[base\] duration_s: .*longer than the log .*log\.csv.*span 0\.\.12 s"),
    ({"kind": "csv", "file": "log.csv", "time_offset_s": -1.0},
     r"\[base\] time_offset_s: expected a number >= 0"),
    ({"kind": "rest", "duration_s": 0}, r"\[base\] duration_s: expected a positive"),
    ({"kind": "rest", "offset_mm_deg": [0, 0, 1]}, r"\[base\] offset_mm_deg: expected 6"),
])
def test_config_errors(tmp_path, table, match):
    tl = np.arange(0, 12.0001, 0.05)
    write(tmp_path, _log_text(tl, np.zeros((tl.size, 6))), "log.csv")
    with pytest.raises(StewartInputError, match=match) as exc:
        mo.base_from_config(table, tmp_path / "problem.toml")
    assert "\n" not in str(exc.value)


def test_base_keys_document_every_accepted_key():
    for kind, keys in mo.KIND_KEYS.items():
        for k in keys:
            entry = mo.BASE_KEYS[k]
            assert set(entry) == {"unit", "default", "kinds", "meaning"} and entry["meaning"]
    for k in ("dof", "amplitude_mm", "amplitude_deg", "period_s", "phase_deg"):
        assert f"sines.{k}" in mo.BASE_KEYS
    for k in mo.RAO_KEYS:
        assert f"rao.<dof>.{k}" in mo.BASE_KEYS


def test_config_from_a_real_toml_file(tmp_path):
    """The nested tables a user writes ([[base.sines]], [base.rao.<dof>]) as tomllib parses them."""
    from stewart_plan import files
    p = write(tmp_path, """
[base]
kind = "sea_state"
hs_m = 1.5
tp_s = 7.0
heading_deg = 90
seed = 9
scale = 25
duration_s = 12.0

[base.rao.rx]
gain = 1.0
natural_period_s = 9.0
damping = 0.05
""", "p.toml")
    ss = mo.base_from_config(files.load_toml(p)["base"], p)
    assert ss.duration_s == 12.0 and ss.scale == 25.0
    ref = mo.SeaState(1.5, 7.0, 3.3, 90.0, {"rx": mo.ParametricRAO(1.0, 9.0, 0.05, -90.0)},
                      9, 25.0)
    tt = ss.grid(0.05)
    np.testing.assert_array_equal(ss.evaluate(tt).pose, ref.evaluate(tt).pose)
    p2 = write(tmp_path, """
[base]
kind = "sines"
[[base.sines]]
dof = "z"
amplitude_mm = 30
period_s = 5
[[base.sines]]
dof = "ry"
amplitude_deg = 3
period_s = 4
phase_deg = 45
""", "q.toml")
    s = mo.base_from_config(files.load_toml(p2)["base"], p2)
    assert [(c.dof, c.amplitude, c.period_s) for c in s.components] == \
        [("z", 0.03, 5.0), ("ry", pytest.approx(math.radians(3)), 4.0)]


def test_rao_table_warns_when_it_misses_the_spectrum(tmp_path):
    path = write(tmp_path, "period_s,z_amp_m_m,z_phase_deg\n30,1,0\n15,1,0\n", "narrow.csv")
    tab = mo.load_rao_csv(path)
    with pytest.warns(UserWarning, match=r"narrow\.csv: \d+% of the wave energy"):
        mo.SeaState(2.0, 8.0, rao=tab)


# --------------------------------------------------------------------------- banded solve

def _reference_chol_banded(ab):
    """Plain-loop banded Cholesky (the package's own before it used LAPACK), kept here as
    an independent reference: ``ab[d, j] = A[j + d, j]``; returns L[d, j] = L(j + d, j)."""
    p, n = ab.shape[0] - 1, ab.shape[1]
    L = np.zeros((n, p + 1))                               # L[i, d] = L(i, i - d)
    for i in range(n):
        for d in range(min(p, i), 0, -1):
            j = i - d
            s = ab[d, j] - sum(L[i, i - k] * L[j, j - k] for k in range(max(0, i - p), j))
            L[i, d] = s / L[j, 0]
        L[i, 0] = math.sqrt(ab[0, i] - sum(L[i, d] ** 2 for d in range(1, min(p, i) + 1)))
    out = np.zeros_like(ab)
    for d in range(p + 1):
        out[d, :n - d] = L[d:, d]
    return out


def test_spline_banded_solve_equals_the_plain_cholesky():
    """The smoothing spline's normal equations, solved by LAPACK (solveh_banded), agree
    with a plain banded Cholesky: factor and fitted curve to ~1e-15 of their scale, the
    coefficients to what the matrix's conditioning (~3e6) allows."""
    from scipy.linalg import cholesky_banded, solve_triangular
    t = np.arange(0, 20.0 + 1e-9, 0.01)
    y = np.column_stack([np.sin(0.3 * t + k) + 0.2 * np.cos(2.1 * t) for k in range(6)])
    spl, ab, rhs = mo.QuinticBSpline.normal_equations(t, y, 0.1)
    L_ref = _reference_chol_banded(ab)
    L = cholesky_banded(ab, lower=True)
    assert np.max(np.abs(L - L_ref)) <= 1e-14 * np.max(np.abs(L))
    # coefficients from the reference factor (dense triangular solves)
    n = ab.shape[1]
    Ld = np.zeros((n, n))
    for d in range(ab.shape[0]):
        Ld[np.arange(d, n), np.arange(n - d)] = L_ref[d, :n - d]
    c_ref = solve_triangular(Ld, solve_triangular(Ld, rhs, lower=True), lower=True, trans="T")
    fit = mo.QuinticBSpline.fit(t, y, 0.1)
    assert np.max(np.abs(fit.coef - c_ref)) <= 1e-10 * np.max(np.abs(c_ref))
    ref = mo.QuinticBSpline(spl.t0, spl.h, spl.nint, c_ref)
    assert np.max(np.abs(fit(t) - ref(t))) <= 1e-14 * np.max(np.abs(y))

"""Sea states as operability studies use them: Rayleigh amplitudes against the theory of
a Gaussian process, forward speed (the encounter frequency, its moments and the folding
of following seas), cos-2s spreading against a direct integral, the shipped RAO table's
coverage of the shipped seas, and the best-heading workability of a sweep."""
from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy import integrate
from scipy.special import gammaln

import stewart_plan.motion as mo
from stewart_plan.cli import main
from stewart_plan.errors import StewartInputError
from stewart_plan.motion.rao import rao_matrix
from stewart_plan.motion.waves import (DEFAULT_N_DIRECTIONS, cos2s_weights,
                                       encounter_frequency)

G = mo.G
REPO = Path(__file__).resolve().parent.parent


def band(tp):
    wp = 2 * math.pi / tp
    return 0.4 * wp, 5.0 * wp


def quad_spectrum(f, hs, tp, gamma=3.3, lo=None, hi=None):
    """integral of f(omega) S(omega) d omega by adaptive quadrature (independent of the
    sea state's discretisation)."""
    a, b = band(tp)
    lo = a if lo is None else lo
    hi = b if hi is None else hi
    wp = 2 * math.pi / tp
    pts = [p for p in (0.8 * wp, wp, 1.2 * wp) if lo < p < hi]
    v, _ = integrate.quad(lambda w: f(w) * mo.jonswap(np.array([w]), hs, tp, gamma)[0], lo,
                          hi, points=pts or None, limit=400, epsabs=0, epsrel=1e-10)
    return v


# --------------------------------------------------------------------------- amplitudes

def test_deterministic_is_the_default_and_rayleigh_keeps_the_phases():
    d = mo.SeaState(2.0, 8.0, seed=4)
    r = mo.SeaState(2.0, 8.0, seed=4, amplitudes="rayleigh")
    assert d.amplitudes == "deterministic"
    assert np.array_equal(d.omega, r.omega) and np.array_equal(d.phase, r.phase)
    assert not np.allclose(d.amplitude, r.amplitude)
    with pytest.raises(StewartInputError, match="amplitudes"):
        mo.SeaState(2.0, 8.0, amplitudes="gaussian")


def gaussian_variance_of_variance(hs, tp, T):
    """Var of the time average of eta² over a record of length T of a Gaussian process
    of spectrum S: (2 / T) integral_{-T}^{T} (1 - |tau| / T) R(tau)² d tau, with the
    autocovariance R(tau) = integral S(omega) cos(omega tau) d omega (scipy)."""
    lo, hi = band(tp)
    w = np.linspace(lo, hi, 20001)
    S = mo.jonswap(w, hs, tp)
    tau = np.linspace(0.0, T, 2001)
    R = integrate.trapezoid(S[None, :] * np.cos(np.outer(tau, w)), w, axis=1)
    return 2.0 / T * 2.0 * integrate.trapezoid((1 - tau / T) * R ** 2, tau)


def test_rayleigh_record_statistics_are_those_of_a_gaussian_sea():
    """Over seeds, the variance estimate of a record (the time average of eta² of the
    elevation itself) has mean m0 = Hs²/16 and the variance of a Gaussian process's
    (:func:`gaussian_variance_of_variance`).  The record is half the repeat time 2 pi / dw
    of the M components: longer, M amplitudes cannot hold more independent information.
    Fixed amplitudes spread far less."""
    hs, tp, m = 2.0, 8.0, 200
    lo, hi = band(tp)
    T = 0.5 * 2 * math.pi / ((hi - lo) / m)
    t = np.arange(0.0, T, 0.4)
    m0 = hs ** 2 / 16
    var_theory = gaussian_variance_of_variance(hs, tp, T)
    est = {}
    for am in ("rayleigh", "deterministic"):
        est[am] = np.array([np.mean(mo.SeaState(hs, tp, seed=s, amplitudes=am,
                                                n_components=m).elevation(t) ** 2)
                            for s in range(600)])
    v = est["rayleigh"]
    # the mean: within 4 standard errors of m0 (E[m0] is exact)
    assert abs(v.mean() - m0) < 4 * math.sqrt(var_theory / v.size)
    # the spread: the sample variance of 600 near-normal variables is within 6 % of the
    # true one (1 sigma); 20 % is over 3 sigma
    assert v.var(ddof=1) / var_theory == pytest.approx(1.0, abs=0.2)
    # Hs from the record, 4 sqrt(v): its relative spread is half that of v (delta method)
    hs_rel = np.std(4 * np.sqrt(v)) / hs
    assert hs_rel == pytest.approx(0.5 * math.sqrt(var_theory) / m0, rel=0.15)
    # fixed amplitudes: only the phases and jitter vary; less spread
    assert np.std(4 * np.sqrt(est["deterministic"])) < 0.9 * np.std(4 * np.sqrt(v))


def test_rayleigh_expected_m0_is_exact():
    """E[m0] of the components = Hs²/16 exactly: the mean of sum a²/2 over seeds is within
    its standard error; its spread is that of a sum of exponential variables (a²/2 of a
    Gaussian Fourier coefficient), variance sum of the bins' squared energies, which is
    dw integral S² (scipy); fixed amplitudes spread only by the jitter, over 4x less."""
    hs, tp, m = 3.0, 10.0, 50
    lo, hi = band(tp)
    dw = (hi - lo) / m
    m0 = {am: np.array([np.sum(mo.SeaState(hs, tp, seed=s, amplitudes=am,
                                           n_components=m).amplitude ** 2) / 2
                        for s in range(2000)]) for am in ("rayleigh", "deterministic")}
    r = m0["rayleigh"]
    se = r.std(ddof=1) / math.sqrt(r.size)
    assert abs(r.mean() - hs ** 2 / 16) < 4 * se
    var = dw * quad_spectrum(lambda w: mo.jonswap(np.array([w]), hs, tp)[0], hs, tp)
    assert r.var(ddof=1) / var == pytest.approx(1.0, abs=0.15)     # 2000 draws: SE 4 %
    assert m0["deterministic"].std() < 0.25 * r.std()


# --------------------------------------------------------------------------- spreading

def cos2s_density(theta, s):
    """The normalised cos-2s spreading function (1/rad)."""
    c = math.exp(gammaln(s + 1) - gammaln(s + 0.5)) / (2 * math.sqrt(math.pi))
    return c * np.cos(np.asarray(theta) / 2) ** (2 * s)


@pytest.mark.parametrize("s", [1.0, 3.5, 8.0])
def test_cos2s_weights_against_the_integral_of_the_density(s):
    theta, w = cos2s_weights(s, DEFAULT_N_DIRECTIONS)
    assert theta.size % 2 == 1 and theta[theta.size // 2] == 0.0
    assert w.sum() == pytest.approx(1.0, abs=1e-14)
    for f in (lambda th: np.cos(th), lambda th: np.cos(2 * th), lambda th: np.sin(th) ** 2):
        direct, _ = integrate.quad(lambda th: f(th) * cos2s_density(th, s), -math.pi,
                                   math.pi, epsabs=1e-13)
        assert np.sum(w * f(theta)) == pytest.approx(direct, abs=1e-6)
    # the closed form of the mean direction: E[cos theta] = s / (s + 1)
    assert np.sum(w * np.cos(theta)) == pytest.approx(s / (s + 1), abs=1e-6)


@pytest.mark.parametrize("heading", [90.0, 150.0])
def test_short_crested_response_variance_against_the_double_integral(heading):
    """Variance of each DOF of a short-crested sea: sum of |a H|²/2 over the components
    against integral of S(omega) D(theta) |H(omega, beta + theta)|² by scipy (the
    parametric RAOs, analytic in heading and frequency)."""
    hs, tp, s = 2.0, 8.0, 3.5
    sea = mo.SeaState(hs, tp, heading_deg=heading, spreading_exponent=s, n_components=4000)
    assert sea.omega.size == 4000 * DEFAULT_N_DIRECTIONS
    var = np.sum(np.abs(sea.response) ** 2, axis=1) / 2
    # energy: the spread sea has the long-crested deterministic sea's m0 (same quadrature)
    lo, hi = band(tp)
    m0_band = quad_spectrum(lambda w: 1.0, hs, tp)
    assert np.sum(sea.amplitude ** 2) / 2 == pytest.approx(m0_band, rel=2e-3)
    b0 = math.radians(heading)
    for j, dof in enumerate(mo.DOFS):
        def inner(w):
            f = lambda th: (np.abs(rao_matrix(None, np.array([w]), b0 + th)[j, 0]) ** 2
                            * cos2s_density(th, s))
            return integrate.quad(f, -math.pi, math.pi, epsabs=1e-12, limit=200)[0]
        direct = quad_spectrum(inner, hs, tp)
        assert var[j] == pytest.approx(direct, rel=1e-3, abs=1e-12), dof


def test_short_crested_barge_uses_the_interpolated_multi_heading_table():
    """With the shipped table: each direction's response is the table interpolated at
    that direction (as a long-crested sea at that heading), weighted by cos-2s."""
    rao = mo.load_rao_file("builtin:box_barge")
    s, k = 2.0, 7
    sea = mo.SeaState(2.0, 8.0, heading_deg=165.0, rao=rao, spreading_exponent=s,
                      n_directions=k, seed=3, n_components=40)
    theta, w = cos2s_weights(s, k)
    assert np.allclose(np.unique(np.round(sea.direction_deg, 9)),
                       np.sort(np.round(165.0 + np.degrees(theta), 9)))
    H = sea.response / (sea.amplitude * np.exp(1j * sea.phase))
    for d, b in enumerate(165.0 + np.degrees(theta)):
        sel = slice(d * 40, (d + 1) * 40)
        assert np.allclose(sea.direction_deg[sel], b)
        assert np.allclose(H[:, sel], rao.at_heading(b).response(sea.omega[sel]),
                           rtol=1e-12, atol=1e-15)
        a2 = sea.amplitude[sel] ** 2
        S = mo.jonswap(sea.omega[sel], 2.0, 8.0)
        dw = (band(8.0)[1] - band(8.0)[0]) / 40
        assert np.allclose(a2, 2 * S * dw * w[d], rtol=1e-12)


def test_spreading_refusals(tmp_path, capsys):
    one = mo.load_rao_file("builtin:example")
    with pytest.raises(StewartInputError, match="one heading"):
        mo.SeaState(2.0, 8.0, rao=one, spreading_exponent=2.0)
    barge = mo.load_rao_file("builtin:box_barge")
    sector = mo.HeadingRAOTable(barge.headings_deg[:7], barge.omega, barge.rao[:7], "sector")
    assert not sector.wraps
    with pytest.raises(StewartInputError, match="round the circle"):
        mo.SeaState(2.0, 8.0, heading_deg=90.0, rao=sector, spreading_exponent=2.0)
    with pytest.raises(StewartInputError, match="odd"):
        mo.SeaState(2.0, 8.0, spreading_exponent=2.0, n_directions=8)
    with pytest.raises(StewartInputError, match="n_directions needs spreading_exponent"):
        mo.SeaState(2.0, 8.0, n_directions=5)
    base = ('[platform]\npreset = "paper"\n[reference]\nkind = "hold"\n[base]\n'
            'kind = "sea_state"\nhs_m = 1.0\ntp_s = 8.0\nduration_s = 1.0\n')
    for extra, match in (('rao_file = "builtin:example"\nspreading_exponent = 2\n',
                          r"\[base\] spreading_exponent: a short-crested sea needs RAOs"),
                         ('spreading_exponent = 2\nn_directions = 4\n',
                          r"\[base\] n_directions: expected an odd number"),
                         ('n_directions = 5\n', r"\[base\] n_directions: n_directions needs"),
                         ('speed_m_s = 2\nspeed_kn = 4\n', r"\[base\] speed_kn: give either")):
        p = tmp_path / "p.toml"
        p.write_text(base + extra)
        assert main(["plan", str(p), "-o", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert "p.toml" in err and len(err.strip().splitlines()) == 1
        assert re.search(match, err), err


# --------------------------------------------------------------------------- forward speed

def moment_e(n, hs, tp, U, beta):
    """n-th moment of the encountered spectrum, integral |omega_e(omega)|^n S(omega) d
    omega (the change of variables of S_e(omega_e) d omega_e, over both branches of the
    fold), by scipy over the sea state's band."""
    c = U * math.cos(beta) / G
    return quad_spectrum(lambda w: abs(w - w * w * c) ** n, hs, tp)


@pytest.mark.parametrize("heading,U", [(180.0, 5.0), (150.0, 8.0), (0.0, 6.0), (30.0, 8.0),
                                       (90.0, 10.0)])
def test_encounter_moments_against_the_integral(heading, U):
    """The components' moments sum a²/2 |omega_e|^n against the integral, for head,
    following (the fold at omega = g / (U cos beta) lies inside the band) and beam seas."""
    hs, tp = 2.0, 8.0
    sea = mo.SeaState(hs, tp, heading_deg=heading, speed_m_s=U, n_components=20000)
    e = sea.amplitude ** 2 / 2
    for n in (0, 1, 2, 4):
        direct = moment_e(n, hs, tp, U, math.radians(heading))
        assert np.sum(e * np.abs(sea.omega_e) ** n) == pytest.approx(direct, rel=2e-4), n
    if heading in (0.0, 30.0):
        assert (sea.omega_e < 0).any() and (sea.omega_e > 0).any()        # folded
    if heading == 90.0:
        assert np.array_equal(sea.omega_e, encounter_frequency(sea.omega, math.pi / 2, U))


def test_elevation_is_that_at_the_moving_vessel_and_rates_follow():
    """eta at the moving origin x = U t of the earth-fixed wave field sum a cos(omega t -
    k x cos beta + phi), written out here; the response's rate is its time derivative
    (finite differences), and its spectrum's second moment matches the integral."""
    hs, tp, U, heading = 2.0, 7.0, 7.0, 20.0
    sea = mo.SeaState(hs, tp, heading_deg=heading, speed_m_s=U, seed=2, n_components=300)
    t = np.linspace(0.0, 200.0, 20001)
    k = sea.omega ** 2 / G
    b = np.radians(sea.direction_deg)
    x = U * t
    eta = np.cos(np.outer(t, sea.omega) - np.outer(x, k * np.cos(b)) + sea.phase) \
        @ sea.amplitude
    assert np.allclose(sea.elevation(t), eta, atol=1e-9)
    tr = sea.evaluate(t)
    h = t[1] - t[0]
    fd = (tr.pose[2:] - tr.pose[:-2]) / (2 * h)
    assert np.allclose(tr.rate[1:-1], fd, atol=2e-3 * np.abs(tr.rate).max())


def test_overtaken_waves_use_the_conjugate_rao():
    """A component with omega_e < 0 is, to the hull, the wave cos(|omega_e| t - phi): its
    response is a |H(|omega_e|)| cos(|omega_e| t - phi + arg H), written out here."""
    U, heading = 10.0, 0.0
    sea = mo.SeaState(1.0, 8.0, heading_deg=heading, speed_m_s=U, seed=1, n_components=60)
    neg = sea.omega_e < 0
    assert neg.any()
    we = np.abs(sea.omega_e)
    H = rao_matrix(None, we, 0.0)
    t = np.linspace(0.0, 30.0, 301)
    sign = np.where(neg, -1.0, 1.0)
    q = np.zeros((t.size, 6))
    for j in range(6):
        q[:, j] = (sea.amplitude * np.abs(H[j]) * np.cos(
            np.outer(t, we) + sign * sea.phase + np.angle(H[j]))).sum(axis=1)
    assert np.allclose(sea.evaluate(t).pose, q, atol=1e-10)
    # the elevation meets the hull the same way: cos(|omega_e| t - phi) for those
    eta = (sea.amplitude * np.cos(np.outer(t, we) + sign * sea.phase)).sum(axis=1)
    assert np.allclose(sea.elevation(t), eta, atol=1e-10)


def test_speed_keys_froude_scale_and_the_report_note(tmp_path):
    """speed_kn = speed_m_s x 1852/3600; the speed is full scale: at 1:25 the model-scale
    elevation is the full-scale one at t sqrt(25), / 25; the report says which RAOs."""
    import json
    text = ('[platform]\npreset = "paper"\n[reference]\nkind = "hold"\n[planner]\n'
            'dt_s = 0.02\n[base]\nkind = "sea_state"\nhs_m = 1.0\ntp_s = 8.0\n'
            'heading_deg = 180\nscale = 25\nduration_s = 1.0\nspeed_kn = 10\n')
    p = tmp_path / "p.toml"
    p.write_text(text)
    from stewart_plan.problem import load_problem
    sea = load_problem(p).base
    assert sea.speed_m_s == pytest.approx(10 * 1852 / 3600, rel=1e-15)
    full = mo.SeaState(1.0, 8.0, heading_deg=180, speed_m_s=10 * 1852 / 3600)
    t = np.linspace(0, 5, 11)
    assert np.allclose(sea.elevation(t), full.elevation(t * 5.0) / 25.0, atol=1e-12)
    assert main(["plan", str(p), "-o", str(tmp_path / "o")]) in (0, 1)
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    assert any("encounter frequency" in n for n in rep["problem"]["base_notes"])
    p.write_text(text.replace("speed_kn = 10\n", ""))
    assert main(["plan", str(p), "-o", str(tmp_path / "o2")]) in (0, 1)
    rep = json.loads((tmp_path / "o2" / "report.json").read_text())
    assert "base_notes" not in rep["problem"]


# --------------------------------------------------------------------------- the RAO table

@pytest.mark.parametrize("tp,limit_pct", [(5.0, 2.5), (7.0, 1.0), (9.0, 0.5)])
def test_shipped_table_covers_the_energy_of_the_shipped_seas(tp, limit_pct):
    """The operability example sweeps Tp 5..13 s, notebook 05 Tp 7..11 s: the share of the
    JONSWAP energy outside the shipped table's frequencies, by scipy."""
    rao = mo.load_rao_file("builtin:box_barge")
    total = quad_spectrum(lambda w: 1.0, 1.0, tp, lo=1e-3, hi=200.0)
    inside = quad_spectrum(lambda w: 1.0, 1.0, tp, lo=float(rao.omega[0]),
                           hi=float(rao.omega[-1]))
    assert 100 * (1 - inside / total) < limit_pct

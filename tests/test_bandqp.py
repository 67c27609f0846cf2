"""The banded interior-point QP solver against qpOASES (dense) on random banded QPs."""
import casadi as ca
import numpy as np
import pytest

from stewart_plan import bandqp

pytestmark = pytest.mark.skipif(not bandqp.available(), reason="no C compiler")


def random_qp(rng, n=200, b=7, W=5, m=150):
    H = np.zeros((n, n))
    for d in range(b + 1):
        v = rng.normal(size=n - d) * 0.1
        H += np.diag(v, -d) + (np.diag(v, d) if d else 0)
    H += 3 * np.eye(n)
    Hb = np.zeros((b + 1, n))
    for d in range(b + 1):
        Hb[d, :n - d] = np.diag(H, -d)
    q = rng.normal(size=n)
    c0 = rng.integers(0, n - W, size=m)
    Ar = rng.normal(size=(m, W))
    A = np.zeros((m, n))
    for r in range(m):
        A[r, c0[r]:c0[r] + W] = Ar[r]
    lo = -0.3 * np.ones(m)
    hi = 0.2 * np.ones(m)
    lo[::5] = -np.inf
    hi[::7] = np.inf
    return H, Hb, q, c0, Ar, A, lo, hi


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_qpoases(seed):
    rng = np.random.default_rng(seed)
    H, Hb, q, c0, Ar, A, lo, hi = random_qp(rng)
    x, zl, zu, status, it = bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(q.size))
    assert status == "Solve_Succeeded" and it < 60
    n, m = q.size, lo.size
    qp = ca.conic("q", "qpoases", {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)},
                  {"printLevel": "none"})
    r = qp(h=H, g=q, a=A, lba=np.where(np.isfinite(lo), lo, -1e20),
           uba=np.where(np.isfinite(hi), hi, 1e20))
    xr = np.asarray(r["x"]).ravel()
    assert np.max(np.abs(x - xr)) < 1e-5
    Ax = A @ x
    assert np.all(Ax <= hi + 1e-9) and np.all(Ax >= lo - 1e-9)
    # KKT: stationarity with the returned multipliers
    assert np.max(np.abs(H @ x + q - A.T @ (zl - zu))) < 1e-6


def test_unconstrained_is_the_linear_solve():
    rng = np.random.default_rng(5)
    H, Hb, q, *_ = random_qp(rng)
    x, *_ , status, _ = bandqp.solve(Hb, q, np.zeros(1, np.int64), np.zeros((1, 1)),
                                     np.array([-np.inf]), np.array([np.inf]), np.zeros(q.size))
    assert status == "Solve_Succeeded"
    np.testing.assert_allclose(x, np.linalg.solve(H, -q), atol=1e-8)


def test_band_matvec_is_the_dense_product():
    """band_matvec of a random symmetric band equals H @ v with H built densely."""
    rng = np.random.default_rng(3)
    n, b = 40, 5
    Hb = rng.standard_normal((b + 1, n))
    H = np.diag(Hb[0])
    for d in range(1, b + 1):
        H += np.diag(Hb[d, :n - d], -d) + np.diag(Hb[d, :n - d], d)
    v = rng.standard_normal(n)
    np.testing.assert_allclose(bandqp.band_matvec(Hb, v), H @ v, rtol=1e-12, atol=1e-12)


def test_vector_build_gives_the_same_bits(monkeypatch):
    """The solver built for the CPU's vector instructions (AVX2) returns exactly what
    the plain build returns: no multiply-add is fused, so only the speed differs."""
    from stewart_plan import cbuild
    host = cbuild.host_vector_flags()
    if not host:
        pytest.skip("no AVX2 here: only the plain build exists")
    rng = np.random.default_rng(3)
    H, Hb, q, c0, Ar, A, lo, hi = random_qp(rng, n=600, b=29, W=30, m=900)

    def run():
        monkeypatch.setattr(cbuild, "PACKAGE_LIBS", {})
        x, zl, zu, status, it = bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(q.size))
        assert status == "Solve_Succeeded"
        return x, zl, zu, it

    vec = run()
    monkeypatch.setattr(cbuild, "HOST_FLAGS", [])
    assert cbuild.host_vector_flags() == []
    plain = run()
    assert vec[3] == plain[3]
    for a, b in zip(vec[:3], plain[:3]):
        assert a.tobytes() == b.tobytes()

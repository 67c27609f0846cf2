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


def test_rows_sharing_their_columns_match_qpoases():
    """Rows in groups of one first column and width (as a knot's rows are), some of
    them narrower than the window, some empty: the grouped sweeps over A and A' solve
    the same QP as qpOASES."""
    rng = np.random.default_rng(7)
    H, Hb, q, c0, Ar, A, lo, hi = random_qp(rng, n=120, b=11, W=12, m=300)
    c0 = rng.choice(np.arange(0, 120 - 12, 6), size=c0.size)
    Ar[::3, 9:] = 0.0                       # narrower rows
    Ar[5::17] = 0.0                         # empty rows
    A = np.zeros_like(A)
    for r in range(c0.size):
        A[r, c0[r]:c0[r] + 12] = Ar[r]
    x, zl, zu, status, _ = bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(q.size))
    assert status == "Solve_Succeeded"
    n, m = q.size, lo.size
    qp = ca.conic("q", "qpoases", {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)},
                  {"printLevel": "none"})
    r = qp(h=H, g=q, a=A, lba=np.where(np.isfinite(lo), lo, -1e20),
           uba=np.where(np.isfinite(hi), hi, 1e20))
    assert np.max(np.abs(x - np.asarray(r["x"]).ravel())) < 1e-5
    assert np.max(np.abs(H @ x + q - A.T @ (zl - zu))) < 1e-6


def test_the_workspace_carries_nothing_between_solves():
    """The solver's arrays are kept per thread between calls: a QP solved after a larger
    one, twice in a row, after the workspace is released, or in threads at once (ctypes
    lets go of the GIL) gives the bits it gives first in a fresh thread."""
    import threading
    rng = np.random.default_rng(11)
    big = random_qp(rng, n=600, b=29, W=30, m=2000)
    small = random_qp(rng, n=200, b=7, W=5, m=150)

    def run(qp, out, key, warm=False):
        H, Hb, q, c0, Ar, A, lo, hi = qp
        z0 = (np.full(lo.size, 0.5), np.full(lo.size, 0.5)) if warm else None
        out[key] = bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(q.size), z0=z0, elastic=1e3)

    def fresh(qp, warm=False):
        out = {}
        t = threading.Thread(target=run, args=(qp, out, 0, warm))
        t.start()
        t.join()
        return out[0]

    ref_small, ref_big = fresh(small), fresh(big)
    ref_warm = fresh(small, warm=True)
    out = {}
    run(big, out, "big")
    run(small, out, "after_big")
    run(small, out, "again")
    run(small, out, "warm", warm=True)
    bandqp.release_workspace()
    run(big, out, "released")
    bandqp.release_workspace()
    bandqp.release_workspace()          # nothing to free: no harm
    threads = [threading.Thread(target=run, args=(qp, out, f"t{i}"))
               for i, qp in enumerate([big, small, big, small])]
    for t in threads:
        t.start()
    for t in threads:
        t.join()

    def same(a, b):
        assert a[3] == b[3] and a[4] == b[4]
        for u, v in zip(a[:3], b[:3]):
            assert u.tobytes() == v.tobytes()

    assert ref_small[3] == "Solve_Succeeded" and ref_big[3] == "Solve_Succeeded"
    for key, ref in [("big", ref_big), ("after_big", ref_small), ("again", ref_small),
                     ("warm", ref_warm), ("released", ref_big), ("t0", ref_big), ("t1", ref_small),
                     ("t2", ref_big), ("t3", ref_small)]:
        same(out[key], ref)


def test_empty_rows_that_give_way_change_nothing_else():
    """Elastic rows of no columns whose bounds exclude 0 give way at the penalty (their
    multipliers at it, at the solution): the step is the one of the QP without them,
    and stationarity holds with A's other rows.  Among rows grouped by first column,
    an empty row sits between the groups of two columns."""
    rng = np.random.default_rng(8)
    H, Hb, q, c0, Ar, A, lo, hi = random_qp(rng, n=120, b=11, W=12, m=300)
    c0 = rng.choice(np.arange(0, 120 - 12, 6), size=c0.size)
    empty = np.zeros(c0.size, bool)
    empty[4::13] = True
    Ar[empty] = 0.0
    lo[empty], hi[empty] = 0.1, 0.2              # a'x = 0 cannot keep them
    A = np.zeros_like(A)
    for r in range(c0.size):
        A[r, c0[r]:c0[r] + 12] = Ar[r]
    rho = 50.0
    x, zl, zu, status, _ = bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(q.size), elastic=rho,
                                        tol=1e-10)
    assert status == "Solve_Succeeded"
    assert np.all(zl[empty] > 0.99 * rho)
    keep = ~empty
    x2, *_, status2, _ = bandqp.solve(Hb, q, c0[keep], Ar[keep], lo[keep], hi[keep],
                                      np.zeros(q.size), elastic=rho, tol=1e-10)
    assert status2 == "Solve_Succeeded"
    assert np.max(np.abs(x - x2)) < 1e-7
    assert np.max(np.abs(H @ x + q - A.T @ (zl - zu))) < 1e-6

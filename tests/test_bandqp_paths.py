"""The code paths of the banded QP solver that the planner's QPs exercise, each against
an independent reference: rows grouped by first column with mixed widths and duplicate
(degenerate) rows, a Hessian with few nonzero diagonals, elastic rows of an infeasible
QP (against the explicit slack QP in qpOASES and the l1 KKT conditions), warm starts,
non-finite input, determinism."""
import casadi as ca
import numpy as np
import pytest

from stewart_plan import bandqp

pytestmark = pytest.mark.skipif(not bandqp.available(), reason="no C compiler")


def grouped_qp(rng, n=240, b=11, W=9, groups=30):
    """A QP shaped like the planner's: H couples only the diagonals 0, 3 and 6 of its
    band; rows come in groups that share a first column, with widths W and W - 3
    (trailing zeros), some with leading zeros, and some rows repeated."""
    H = np.zeros((n, n))
    for d in (0, 3, 6):
        v = rng.uniform(0.5, 2.0, n - d) if d == 0 else rng.normal(size=n - d) * 0.1
        H += np.diag(v, -d) + (np.diag(v, d) if d else 0)
    H += np.eye(n)
    Hb = np.zeros((b + 1, n))
    for d in range(b + 1):
        Hb[d, :n - d] = np.diag(H, -d)
    c0, Ar = [], []
    for c in rng.choice(n - W, size=groups, replace=False):
        for k in range(rng.integers(3, 9)):
            a = rng.normal(size=W)
            if k % 2:
                a[W - 3:] = 0              # a narrower row of the same group
            if k % 3 == 2:
                a[:2] = 0                  # leading zeros
            c0.append(c)
            Ar.append(a)
            if k == 0:                     # a duplicate row: its multiplier is not unique
                c0.append(c)
                Ar.append(a.copy())
    c0 = np.array(c0, dtype=np.int64)
    Ar = np.array(Ar)
    A = np.zeros((len(c0), n))
    for r in range(len(c0)):
        A[r, c0[r]:c0[r] + W] = Ar[r]
    q = rng.normal(size=n) * 3
    lo = -0.2 - rng.uniform(0, 0.2, len(c0))
    hi = 0.1 + rng.uniform(0, 0.2, len(c0))
    lo[::4] = -np.inf
    hi[1::5] = np.inf
    return H, Hb, q, c0, Ar, A, lo, hi


def qpoases(H, q, A, lo, hi, lbx=None):
    n, m = q.size, lo.size
    qp = ca.conic("q", "qpoases", {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity.dense(m, n)},
                  {"printLevel": "none"})
    kw = {} if lbx is None else {"lbx": lbx}
    r = qp(h=H, g=q, a=A, lba=np.where(np.isfinite(lo), lo, -1e20),
           uba=np.where(np.isfinite(hi), hi, 1e20), **kw)
    return np.asarray(r["x"]).ravel()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_grouped_rows_match_qpoases(seed):
    rng = np.random.default_rng(seed)
    H, Hb, q, c0, Ar, A, lo, hi = grouped_qp(rng)
    x, zl, zu, status, it = bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(q.size))
    assert status == "Solve_Succeeded" and it < 60
    np.testing.assert_allclose(x, qpoases(H, q, A, lo, hi), atol=1e-6)
    Ax = A @ x
    assert np.all(Ax <= hi + 1e-8) and np.all(Ax >= lo - 1e-8)
    assert np.max(np.abs(H @ x + q - A.T @ (zl - zu))) < 1e-6
    assert zl.min() >= 0 and zu.min() >= 0
    active = (zl > 1e-4) | (zu > 1e-4)
    assert active.any()              # the test means something: some rows bind


def test_elastic_rows_give_way_at_the_l1_price():
    """Rows with contradictory bounds: no x satisfies them; the elastic QP's solution is
    that of min 1/2 x'Hx + q'x + rho sum(t) s.t. l - t_l <= Ax <= u + t_u, t >= 0."""
    rng = np.random.default_rng(7)
    H, Hb, q, c0, Ar, A, lo, hi = grouped_qp(rng)
    m, n = lo.size, q.size
    clash = rng.choice(m, size=8, replace=False)
    lo, hi = lo.copy(), hi.copy()
    # each clashing row gets a twin whose bounds lie beyond its own
    c0 = np.concatenate([c0, c0[clash]])
    Ar = np.concatenate([Ar, Ar[clash]])
    A = np.concatenate([A, A[clash]])
    lo = np.concatenate([lo, np.full(clash.size, 1.0)])
    hi = np.concatenate([hi, np.full(clash.size, 2.0)])
    hi[clash] = np.minimum(np.where(np.isfinite(hi[clash]), hi[clash], 0.3), 0.3)
    rho = 50.0
    info = {}
    x, zl, zu, status, it = bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(n), elastic=rho,
                                         info=info)
    assert status == "Solve_Succeeded"
    # the explicit slack QP (t_l, t_u >= 0 for the finite sides), in qpOASES
    M = lo.size
    fl, fu = np.flatnonzero(np.isfinite(lo)), np.flatnonzero(np.isfinite(hi))
    nt = fl.size + fu.size
    HH = np.zeros((n + nt, n + nt))
    HH[:n, :n] = H
    HH[n:, n:] = 1e-12 * np.eye(nt)           # qpOASES wants no zero curvature
    qq = np.concatenate([q, np.full(nt, rho)])
    AA = np.zeros((fl.size + fu.size, n + nt))
    AA[:fl.size, :n] = A[fl]
    AA[np.arange(fl.size), n + np.arange(fl.size)] = 1.0           # a x + t_l >= l
    AA[fl.size:, :n] = A[fu]
    AA[fl.size + np.arange(fu.size), n + fl.size + np.arange(fu.size)] = -1.0  # a x - t_u <= u
    lb = np.concatenate([lo[fl], np.full(fu.size, -np.inf)])
    ub = np.concatenate([np.full(fl.size, np.inf), hi[fu]])
    xr = qpoases(HH, qq, AA, lb, ub, lbx=np.concatenate([np.full(n, -np.inf), np.zeros(nt)]))
    np.testing.assert_allclose(x, xr[:n], atol=1e-5)
    Ax = A @ x
    viol = np.maximum(np.maximum(lo - Ax, Ax - hi), 0)
    assert info["violation"] == pytest.approx(viol.max(), abs=1e-9)
    assert viol[m:].max() > 0.1          # the clashing rows do give way
    # l1 KKT: stationarity, 0 <= z <= rho, z = rho on a side that gives way
    assert np.max(np.abs(H @ x + q - A.T @ (zl - zu))) < 1e-5
    assert zl.min() >= 0 and zu.min() >= 0 and max(zl.max(), zu.max()) <= rho * (1 + 1e-9)
    gave = viol > 1e-4
    z_side = np.where(lo - Ax > 0, zl, zu)
    np.testing.assert_allclose(z_side[gave], rho, rtol=1e-4)


def test_warm_start_reaches_the_same_solution_sooner():
    """The multipliers of a slightly different QP (as the SQP's last steps have) start
    the solver close to the solution: the same x in fewer iterations."""
    rng = np.random.default_rng(3)
    H, Hb, q, c0, Ar, A, lo, hi = grouped_qp(rng)
    kw = dict(tol=1e-12, elastic=1e3)
    x1, zl1, zu1, st1, it1 = bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(q.size), **kw)
    q2 = q + 1e-6 * rng.normal(size=q.size)
    xc, *_, stc, itc = bandqp.solve(Hb, q2, c0, Ar, lo, hi, np.zeros(q.size), **kw)
    xw, *_, stw, itw = bandqp.solve(Hb, q2, c0, Ar, lo, hi, np.zeros(q.size), z0=(zl1, zu1),
                                    **kw)
    assert st1 == stc == stw == "Solve_Succeeded"
    xr = qpoases(H, q2, A, lo, hi)   # feasible: the elastic rows do not give way
    np.testing.assert_allclose(xc, xr, atol=1e-6)
    np.testing.assert_allclose(xw, xr, atol=1e-6)
    assert itw < itc


def test_non_finite_input_is_reported():
    rng = np.random.default_rng(4)
    H, Hb, q, c0, Ar, A, lo, hi = grouped_qp(rng)
    qn = q.copy()
    qn[17] = np.nan
    assert bandqp.solve(Hb, qn, c0, Ar, lo, hi, np.zeros(q.size))[3] == "Non_Finite"
    An = Ar.copy()
    An[5, 2] = np.inf
    for rho in (0.0, 100.0):
        assert bandqp.solve(Hb, q, c0, An, lo, hi, np.zeros(q.size),
                            elastic=rho)[3] == "Non_Finite"


def test_deterministic():
    rng = np.random.default_rng(5)
    H, Hb, q, c0, Ar, A, lo, hi = grouped_qp(rng)
    r1 = bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(q.size), elastic=100.0)
    r2 = bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(q.size), elastic=100.0)
    for a, b in zip(r1[:3], r2[:3]):
        assert np.array_equal(a, b)
    assert r1[3:] == r2[3:]


def test_singular_normal_matrix_takes_the_shifted_retry():
    """Columns that neither H nor any row touch make the normal matrix singular: the
    factorisation fails and is retried with a small diagonal shift (the block Cholesky
    of the retry path), which leaves those unknowns at 0 and solves the rest."""
    rng = np.random.default_rng(8)
    H, Hb, q, c0, Ar, A, lo, hi = grouped_qp(rng)
    free = np.setdiff1d(np.arange(q.size), np.flatnonzero(np.abs(A).sum(0)))[:5]
    assert free.size >= 2
    H, Hb, q = H.copy(), Hb.copy(), q.copy()
    H[free, :] = 0
    H[:, free] = 0
    for d in range(Hb.shape[0]):
        Hb[d, free] = 0                        # H[free + d, free]
        Hb[d, free[free >= d] - d] = 0          # H[free, free - d]
    q[free] = 0
    x, zl, zu, status, it = bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(q.size))
    assert status == "Solve_Succeeded"
    keep = np.setdiff1d(np.arange(q.size), free)
    xr = qpoases(H[np.ix_(keep, keep)], q[keep], A[:, keep], lo, hi)
    # the shifted steps stop short of tight tolerances
    np.testing.assert_allclose(x[keep], xr, atol=1e-5)
    np.testing.assert_array_equal(x[free], 0.0)


def test_indefinite_hessian_fails_the_factorisation():
    rng = np.random.default_rng(9)
    H, Hb, q, c0, Ar, A, lo, hi = grouped_qp(rng)
    Hb = Hb.copy()
    Hb[0, 10] = -50.0                      # a negative curvature no shift repairs
    assert bandqp.solve(Hb, q, c0, Ar, lo, hi, np.zeros(q.size))[3] == "Factorization_Failed"

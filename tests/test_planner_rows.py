"""The planner's named row blocks, its jerk rows and its typed statistics, each against
something independent: the IK of ``Kinematics.inverse``, a quintic polynomial solved
with numpy, a transcription built afresh, and the report keys of ``pipeline``."""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np
import pytest

from stewart_plan import bandqp
from stewart_plan.geometry import Platform, platform_parameters
from stewart_plan.kinematics import Kinematics
from stewart_plan.planner import (PlannerOptions, SolverStats, SolverStatus, hold_reference,
                                  n_control_points)
from stewart_plan.planner.rows import ROW_WIDTH, knot_model
from stewart_plan.planner.transcription import Transcription, stack_base

from helpers import random_knot_states


@pytest.mark.parametrize("joints", ["paper", "hardware"])
def test_row_blocks_name_what_the_ik_computes(joints, rng):
    """Every knot-row block holds, in its columns, the quantity it is named after."""
    kin = Kinematics(Platform.paper().with_joint_model(joints))
    model = knot_model(kin.platform)
    rows = model.rows
    Y, B = random_knot_states(kin, rng, 7)
    g, J = model(Y, B)
    legs = kin.inverse(Y[:, :6], B[:, :6], Y[:, 6:12], B[:, 6:12], Y[:, 12:], B[:, 12:])
    expect = {"length": legs.length, "psi": legs.psi, "gamma": legs.gamma,
              "speed": legs.velocity, "accel": legs.acceleration}
    if joints == "hardware":
        expect["cos_tilt"] = np.cos(legs.tilt)
    assert set(rows.ik) == set(expect)
    for name, v in expect.items():
        np.testing.assert_allclose(g[:, rows[name].cols], v, atol=1e-10, rtol=1e-10)
    # the blocks tile the knot rows exactly, the singularity guard last
    cols = np.concatenate([np.arange(b.start, b.start + b.size) for b in rows.knot_blocks()])
    assert np.array_equal(np.sort(cols), np.arange(rows.n_knot))
    assert rows["singularity"].start == rows.n_knot - 1 == g.shape[1] - 1
    np.testing.assert_array_equal(g[:, -1], 0.0)     # its slot, filled by the transcription
    # the leg-length Jacobian wrt the upper pose is the IK's J_U, and so is the model's
    # own J_U function (the singularity guard's finite differences), which equals
    # central differences of the IK's lengths too
    np.testing.assert_allclose(J[:, rows["length"].cols, :6], legs.jacobian_upper, atol=1e-9)
    JU = model.length_jacobian(Y, B)
    np.testing.assert_array_equal(JU, J[:, rows["length"].cols, :6])
    h = 1e-6
    for i in range(6):
        step = np.zeros(6)
        step[i] = h
        fd = (kin.legs(Y[:, :6] + step, B[:, :6]).length
              - kin.legs(Y[:, :6] - step, B[:, :6]).length) / (2 * h)
        np.testing.assert_allclose(JU[:, :, i], fd, atol=1e-7)


def _transcription(kin, K=6, dt=0.01, m=1):
    ref = hold_reference(np.arange(K) * dt, kin.platform.home_pose())
    z = np.zeros((K, 18))
    ncp = n_control_points(K, m)
    free = np.ones(ncp, bool)
    free[:3] = False
    return Transcription(knot_model(kin.platform), PlannerOptions(), dt, ref, z,
                         np.zeros((ncp, 6)), free, m)


def test_jerk_rows_are_the_end_jerks_of_the_quintic_through_the_knots(kin, rng):
    """jerk_start/jerk_end equal the third derivative at both ends of the quintic that
    matches (l, l', l'') at the two knots (solved here as a 6x6 linear system)."""
    tr = _transcription(kin)
    h, K = tr.dt, tr.K
    g = np.zeros((K, tr.rows.n_knot))
    L, V, A = (tr.rows[n].cols for n in ("length", "speed", "accel"))
    g[:, L] = 1.0 + 0.01 * rng.standard_normal((K, 6))
    g[:, V] = 0.1 * rng.standard_normal((K, 6))
    g[:, A] = rng.standard_normal((K, 6))
    jerk = tr.interval_jerk(g)
    assert jerk.shape == (K - 1, tr.rows.n_interval)

    def rows_at(s):  # value, 1st, 2nd derivative of sum c_n s^n, n = 0..5
        n = np.arange(6)
        return np.array([s ** n, n * s ** np.maximum(n - 1, 0),
                         n * (n - 1) * s ** np.maximum(n - 2, 0)])
    M = np.vstack([rows_at(0.0), rows_at(h)])
    for k in range(K - 1):
        for leg in range(6):
            rhs = [g[k, L][leg], g[k, V][leg], g[k, A][leg],
                   g[k + 1, L][leg], g[k + 1, V][leg], g[k + 1, A][leg]]
            c = np.linalg.solve(M, rhs)
            j = lambda s: 6 * c[3] + 24 * c[4] * s + 60 * c[5] * s ** 2
            got = jerk[k]
            assert got[tr.rows["jerk_start"].cols][leg] == pytest.approx(j(0.0), rel=1e-7)
            assert got[tr.rows["jerk_end"].cols][leg] == pytest.approx(j(h), rel=1e-7)


def test_rebase_equals_a_fresh_transcription(kin, rng):
    """Moving a transcription onto another window (the MPC's use) gives the rows and
    Jacobian of one built for that window."""
    K, dt, m = 31, 0.02, 3
    a = _transcription(kin, K, dt, m)
    ref = hold_reference(np.arange(K) * dt, kin.platform.home_pose() + 0.003)
    base = type("B", (), {})()
    _, Bst = random_knot_states(kin, rng, K)
    base.pose, base.rate, base.acc = Bst[:, :6], Bst[:, 6:12], Bst[:, 12:]
    d = 1e-3 * rng.standard_normal((a.ncp, 6))
    fresh = Transcription(a.model, a.opts, dt, ref, stack_base(base), d, a.free_cp, m)
    sel = (np.ones((K, a.rows.n_knot), bool), np.ones((K - 1, a.rows.n_interval), bool))
    sa = a.select(*sel)
    x = d[3:].ravel()
    a.g_values(x, sa)                        # fill the cache at the old window
    a.rebase(ref, stack_base(base), d)
    sf = fresh.select(*sel)
    np.testing.assert_array_equal(a.g_values(x, sa), fresh.g_values(x, sf))
    np.testing.assert_array_equal(a.jacobian_triplets(x, sa), fresh.jacobian_triplets(x, sf))
    # every selected row touches at most ROW_WIDTH consecutive columns (the QP's band)
    rows, cols_all = a.jac_rows(sa), a.jac_cols(sa)
    for r in np.unique(rows):
        cols = cols_all[rows == r]
        assert cols.max() - cols.min() < ROW_WIDTH
    with pytest.raises(ValueError):
        a.rebase(ref.window(slice(0, K - 1)), stack_base(base), d)


def test_row_windows_follow_the_selection_and_the_cached_points(kin, rng):
    """The selected rows' QP windows equal rows.row_windows of the triplets, after each
    change of selection (the same masks again keep the pattern); evaluate_at keeps two
    points, and both answer as a fresh evaluation does (the values alone until the
    Jacobian is asked for, the same values)."""
    from stewart_plan.planner.rows import row_windows
    K, dt, m = 31, 0.02, 3
    tr = _transcription(kin, K, dt, m)
    x = 1e-3 * rng.standard_normal(tr.nx)
    for p in (1.0, 0.3, 0.3, 0.6):
        sel_k = rng.random((K, tr.rows.n_knot)) < p
        sel_j = rng.random((K - 1, tr.rows.n_interval)) < p
        sel = tr.select(sel_k, sel_j)
        vals = tr.jacobian_triplets(x, sel)
        c0, Ar = tr.row_windows(vals, sel)
        c0r, Arr = row_windows(sel.ng, tr.nx, tr.jac_rows(sel), tr.jac_cols(sel), vals)
        np.testing.assert_array_equal(c0, c0r)
        np.testing.assert_array_equal(Ar, Arr)
        # the same masks: the same selection, with its pattern; the selection is frozen
        assert tr.select(sel_k.copy(), sel_j.copy()) is sel
        assert sel.ng == int(np.count_nonzero(sel.knot_rows[sel.kk, sel.cc])
                             + np.count_nonzero(sel.jerk_rows[sel.jk, sel.ji]))
        with pytest.raises(ValueError):
            sel.lbg[0] = 0.0
        with pytest.raises(AttributeError):
            sel.kk = sel.kk[:1]
    x, y = x + 2e-4, x + 1e-4                          # points not evaluated yet
    a, b = tr.evaluate_at(x), tr.evaluate_at(y)       # the values alone
    assert tr.evaluate_at(x) is a and tr.evaluate_at(y) is b
    assert a[2] is None and b[2] is None
    for point, got in ((x, a), (y, b)):
        want = tr.evaluate(tr.control_points(point))
        for u, v in zip(got[:2], want[:2]):             # the same values, bit for bit
            np.testing.assert_array_equal(u, v)
        full = tr.evaluate_at(point, jacobian=True)     # asked for: evaluated again
        assert full is not got and tr.evaluate_at(point) is full
        for u, v in zip(full, want):
            np.testing.assert_array_equal(u, v)


def test_solver_stats_report_keys_and_status_enum():
    s = SolverStats(status=SolverStatus.SUCCESS, success=True, iterations=3, rows=10,
                    variables=4, rounds=2, windows=((0.0, 1.0),), solver="sqp+bandqp")
    d = s.to_dict()
    assert d["status"] == "Solve_Succeeded" and d["success"] is True and d["rows"] == 10
    assert "qp_iterations" not in d and "sqp_fallback" not in d     # unset keys stay out
    assert s.iterations == 3 and s.wall_time_s is None and s.solver == "sqp+bandqp"
    assert not isinstance(s, Mapping)       # attributes, not a mapping of report keys
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.iterations = 4                    # built once by the solver
    f = s.failed("sqp", SolverStatus.LINE_SEARCH_FAILED)
    assert f.to_dict()["sqp_fallback"] == "Line_Search_Failed" and "sqp_fallback" not in d
    assert f.fallbacks == (("sqp", SolverStatus.LINE_SEARCH_FAILED),) and s.fallbacks == ()
    assert d["windows"] == [[0.0, 1.0]]     # tuples in the report as JSON lists
    # the enum is its report string
    assert SolverStatus.ITERATION_LIMIT == "Maximum_Iterations_Exceeded"
    assert f"{SolverStatus.ITERATION_LIMIT.qp()}" == "QP_Maximum_Iterations_Exceeded"
    assert SolverStatus.from_ipopt("Infeasible_Problem_Detected") is SolverStatus.INFEASIBLE
    assert SolverStatus.from_ipopt("Restoration_Failed") is SolverStatus.OTHER
    ruckig = pytest.importorskip("ruckig")
    assert SolverStatus.from_ruckig(ruckig.Result.Finished) is SolverStatus.SUCCESS
    assert SolverStatus.from_ruckig(ruckig.Result.ErrorInvalidInput) is \
        SolverStatus.INVALID_INPUT


def test_bandqp_status_is_the_enum():
    if not bandqp.available():
        pytest.skip("no C compiler")
    H = np.array([[2.0, 0.0], [0.0, 2.0]])
    Hb = np.array([np.diag(H), [0.0, 0.0]])
    x, _, _, st, _ = bandqp.solve(Hb, np.array([-2.0, -2.0]), np.zeros(1, np.int64),
                                  np.array([[1.0, 1.0]]), np.array([-np.inf]), np.array([1.0]),
                                  np.zeros(2))
    assert st is SolverStatus.SUCCESS
    np.testing.assert_allclose(x, [0.5, 0.5], atol=1e-7)   # min |x - 1|^2 s.t. x1 + x2 <= 1


def test_soft_conditioning_bounds_the_inverse_condition_number(rng):
    """The compiled guard against numpy's SVD: 6^(-1/4) / kappa <= c <= 1 / kappa
    (p = 4; the rotation columns scaled by r_U), equal to the numpy fallback, NaN for a
    non-finite J_U and 0 for a singular one; and on a view, as the planner passes it."""
    model = knot_model(Platform.paper())
    r = model.platform.radius_upper
    J = rng.normal(size=(200, 6, 6)) * np.geomspace(1.0, 1e-2, 6)   # well to badly conditioned
    c = model.soft_conditioning(J)
    A = J.copy()
    A[..., 3:] /= r
    s = np.linalg.svd(A, compute_uv=False)
    inv_kappa = s[:, -1] / s[:, 0]
    assert np.all(c <= inv_kappa * (1 + 1e-7))     # M = A'A squares kappa: roundoff
    assert np.all(c >= 6 ** -0.25 * inv_kappa * (1 - 1e-7))
    # the same as numpy's (to roundoff, which grows with kappa^2 near singular ones)
    cn = model.soft_conditioning_numpy(J)
    assert np.all(np.abs(c - cn) <= 1e-12 / inv_kappa ** 2 * cn)
    bad = rng.normal(size=(3, 6, 6))
    bad[1, :, 2] = 0.0                     # a leg-independent direction: singular
    bad[2, 4, 4] = np.nan
    out = model.soft_conditioning(bad)
    assert out[0] > 0 and out[1] == 0.0 and np.isnan(out[2])
    big = rng.normal(size=(40, 43, 18))
    np.testing.assert_allclose(model.soft_conditioning(big[:, :6, :6]),
                               model.soft_conditioning_numpy(big[:, :6, :6]), rtol=1e-9)


def test_soft_conditioning_blocks_give_the_scalar_bits(monkeypatch):
    """The compiled guard runs several knots at once in vector lanes: every knot gets
    exactly what a call on that knot alone gives it (its lane does not depend on its
    neighbours or on the padding of a last partial block), singular and non-finite ones
    included, and the AVX2 build (4 lanes) gives the plain one's bits (2 lanes)."""
    from stewart_plan import cbuild
    rng = np.random.default_rng(5)
    J = rng.normal(size=(203, 6, 6)) * np.geomspace(1.0, 1e-2, 6)
    J[5, :, 2] = 0.0          # singular: 0
    J[9, 4, 4] = np.nan       # non-finite: NaN
    J[10] = 0.0               # tr M = 0: 0
    J[11, 0, 0] = np.inf

    def run():
        monkeypatch.setattr(cbuild, "PACKAGE_LIBS", {})
        model = knot_model(Platform.paper())    # it looks its library up on each call
        batch = model.soft_conditioning(J)
        one = np.array([model.soft_conditioning(J[i:i + 1])[0] for i in range(len(J))])
        assert batch.tobytes() == one.tobytes()
        return batch

    vec = run()
    assert vec[5] == 0.0 and np.isnan(vec[9]) and vec[10] == 0.0 and np.isnan(vec[11])
    monkeypatch.setattr(cbuild, "HOST_FLAGS", [])
    assert run().tobytes() == vec.tobytes()


def test_knot_kernels_in_lanes_give_the_one_knot_bits(monkeypatch, rng):
    """The knot model's compiled kernels (values, Jacobian, J_U) run whole blocks of
    knots in vector lanes: every knot gets exactly what the one-knot loop gives it, in
    the AVX2 build and the plain one, and both builds agree."""
    from stewart_plan import cbuild
    from stewart_plan.planner.rows import KnotModel
    platform = Platform.paper()
    K = 11                                 # blocks of 4 (or 2) and a remainder
    Y = np.zeros((K, 18))
    Y[:, :6] = platform.home_pose() + 0.02 * rng.standard_normal((K, 6))
    Y[:, 6:] = 0.1 * rng.standard_normal((K, 12))
    B = 0.02 * rng.standard_normal((K, 18))

    def run():
        model = KnotModel(platform)
        got = []
        for ker in (model.kernel, model.kernel_v, model.kernel_ju):
            assert ker is not None and ker.lanes and ker.shared == 1
            batch = ker(Y, B, model.p)
            one = [ker(Y[i:i + 1], B[i:i + 1], model.p) for i in range(K)]
            for j, out in enumerate(batch):
                assert out.tobytes() == np.vstack([o[j] for o in one]).tobytes()
            got.append(batch)
        return got

    vec = run()
    monkeypatch.setattr(cbuild, "HOST_FLAGS", [])
    plain = run()
    for a, b in zip(vec, plain):
        for x, y in zip(a, b):
            assert x.tobytes() == y.tobytes()


def test_ik_kernels_in_lanes_give_the_one_pose_bits(rng):
    """The inverse kinematics' compiled kernels (the fast path with its branches on the
    joint angles, and the full one with rates and Jacobians) run in lanes too, every pose
    with the bits of its call alone (the full one's: the one-pose loop's)."""
    platform = Platform.paper()
    kin = Kinematics(platform, mode="compiled")
    n = 13
    qU = platform.home_pose() + 0.03 * rng.standard_normal((n, 6))
    qB = 0.03 * rng.standard_normal((n, 6))
    p = platform_parameters(platform)
    for name, ker in kin.kernels.items():
        assert ker.lanes and ker.shared == 1, name
        ins = [qU, qB] + [0.1 * rng.standard_normal((n, m)) for m in ker.sizes_in[2:-1]]
        batch = ker(*ins, p)
        one = [ker(*[a[i:i + 1] for a in ins], p) for i in range(n)]
        for j, out in enumerate(batch):
            assert out.tobytes() == np.vstack([o[j] for o in one]).tobytes(), (name, j)


def test_fast_ik_kernel_in_vector_maths_gives_a_pose_its_bits_wherever_it_stands(rng,
                                                                                 monkeypatch):
    """The fast path's kernel takes its sines, cosines and arcsines from libmvec where the
    host has it, every pose in lanes: a pose gets the same bits in any batch (its place,
    the batch's size, a last partial block's padding), within 1e-15 of the one-pose code
    (CasADi's own evaluation), whose bits it gives exactly without libmvec (also where the
    compiler cannot link it)."""
    from stewart_plan import cbuild
    platform = Platform.paper()
    n = 23
    qU = platform.home_pose() + 0.03 * rng.standard_normal((n, 6))
    qB = 0.03 * rng.standard_normal((n, 6))
    p = platform_parameters(platform)
    kin = Kinematics(platform, mode="compiled")
    one_pose = kin.legs(qU, qB, mode="map")
    names = ("length", "stroke", "psi", "gamma", "tilt")

    def check(ker):
        full = ker(qU, qB, p)
        for start, size in ((0, 1), (0, 2), (3, 5), (7, 13), (22, 1), (1, 22)):
            part = ker(qU[start:start + size], qB[start:start + size], p)
            for a, b in zip(part, full):
                assert a.tobytes() == b[start:start + size].tobytes(), (start, size)
        for a, name in zip(full, names):
            np.testing.assert_allclose(a, getattr(one_pose, name), rtol=0, atol=1e-15)
        return [a.tobytes() == getattr(one_pose, k).tobytes() for a, k in zip(full, names)]

    same = check(kin.kernels["sp_legs_fast"])
    if cbuild.vector_maths_flags():
        assert not any(same)                # libmvec's own rounding, in every output
    monkeypatch.setattr(cbuild, "VM_FLAGS", [])
    fast = kin.kernels["sp_legs_fast"].fn
    plain = cbuild.compile_kernels([fast], "sp_kin_plain", shared=1,
                                   vector_maths=("sp_legs_fast",))["sp_legs_fast"]
    assert all(check(plain))
    # a compiler that cannot link libmvec builds the same kernel without it
    monkeypatch.setattr(cbuild, "VM_FLAGS", ["-DSP_LIBMVEC", "-lstewart_plan_no_such_lib"])
    unlinked = cbuild.compile_kernels([fast], "sp_kin_plain", shared=1,
                                      vector_maths=("sp_legs_fast",))
    assert unlinked is not None and all(check(unlinked["sp_legs_fast"]))


def test_lanes_only_for_the_statements_they_know():
    """Arithmetic stays vector arithmetic, comparisons and selections go lane by lane,
    and a generated body with a statement the lanes do not know (a work array, another
    function) stays on the one-sample loop."""
    from stewart_plan import cbuild
    head = ("int f(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
            "casadi_real* w, int mem){\n  return casadi_f0(arg, res, iw, w, mem);\n}\n")
    body = ("static int casadi_f0(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
            "casadi_real* w, int mem) {{\n  casadi_real a0, a1;\n"
            "  a0=arg[0]? arg[0][0] : 0;\n  a1=-2.5e-01;\n  {}\n"
            "  if (res[0]!=0) res[0][0]=a1;\n  return 0;\n}}\n")
    ok = cbuild.lane_body(body.format("a1=(a1*a0);") + head, "f")
    assert ok is not None and "a1=SP_LANES(-2.5e-01);" in ok and "SP_LANES(0.)" in ok
    assert "a1=(a1*a0);" in ok                      # vector arithmetic as it stands
    ok = cbuild.lane_body(body.format("a1=(a1<a0);") + head, "f")
    assert "a1=SP_LANES(a1[l]<a0[l]);" in ok        # a comparison lane by lane
    ok = cbuild.lane_body(body.format("a1=(a0?a1:0);") + head, "f")
    assert "a1=SP_LANES(a0[l]?a1[l]:0);" in ok
    ok = cbuild.lane_body(body.format("a1=sin(a0);") + head, "f")
    assert "a1=SP_LANES(sin(a0[l]));" in ok         # a maths call lane by lane,
    ok = cbuild.lane_body(body.format("a1=sin(a0);") + head, "f", vector_maths=True)
    assert "a1=SP_VM(sin, a0);" in ok               # or on the vector (libmvec)
    assert cbuild.lane_body(body.format("w[0]=a1;") + head, "f") is None
    assert cbuild.lane_body(body.format("a1=casadi_dot(a0);") + head, "f") is None


def test_values_carried_by_row_id():
    """carried_by_id (the warm starts of the SQP, IPOPT's rounds and the MPC) takes the
    value of each row kept and 0 for a new one, also with no row before or none now."""
    from stewart_plan.planner.transcription import carried_by_id
    ids = np.array([2, 5, 9, 40])
    vals = np.array([1.0, -2.0, 3.0, 4.0])
    np.testing.assert_array_equal(carried_by_id(ids, vals, np.array([0, 5, 9, 41, 2])),
                                  [0.0, -2.0, 3.0, 0.0, 1.0])
    np.testing.assert_array_equal(carried_by_id(ids[:0], vals[:0], np.array([1, 2])), [0, 0])
    assert carried_by_id(ids, vals, np.array([], int)).size == 0



def test_known_row_ids_are_numpys_isin(rng):
    """known_ids (which rows of a screen's QP are new) is np.isin on random row ids,
    large (the band rows' offset ids) and small with repeats, and with no row before."""
    from stewart_plan.planner.row_selection import known_ids
    for t in range(100):
        top = 10 ** 12 if t % 2 else 50
        ids = np.unique(rng.integers(0, top, rng.integers(0, 40)))
        new = np.concatenate([rng.integers(0, top, rng.integers(0, 40)), ids[:3]])
        np.testing.assert_array_equal(known_ids(ids, new), np.isin(new, ids))
    assert known_ids(np.array([], np.int64), np.array([3, 4])).tolist() == [False, False]

@pytest.mark.parametrize("m", [1, 3])
def test_compiled_rows_equal_the_numpy_path(kin, rng, m):
    """band_rows (``_rows.c``) gives the values and QP windows of g_values and
    row_windows(jacobian_triplets), and all_row_values the normalised values of the
    row table, over random selections (jerk rows across two control intervals at m = 1,
    fixed control points at the start and in the middle)."""
    from stewart_plan.planner.compiled_rows import rows_lib
    if rows_lib() is None:
        pytest.skip("no C compiler")
    K, dt = 31, 0.02
    ref = hold_reference(np.arange(K) * dt, kin.platform.home_pose() + 0.002)
    _, Bst = random_knot_states(kin, rng, K)
    ncp = n_control_points(K, m)
    free = np.ones(ncp, bool)
    free[:3] = False
    free[ncp // 2] = False
    d = 1e-3 * rng.standard_normal((ncp, 6))
    tr = Transcription(knot_model(kin.platform), PlannerOptions(), dt, ref, Bst, d, free, m)
    x = d[free].ravel() + 1e-3 * rng.standard_normal(tr.nx)
    for p in (1.0, 0.3, 0.6):
        sel = tr.select(rng.random((K, tr.rows.n_knot)) < p,
                        rng.random((K - 1, tr.rows.n_interval)) < p)
        vals, c0, Ar = tr.band_rows(x, sel)
        v_np, c0_np, Ar_np = tr.band_rows(x, sel, path="numpy")
        np.testing.assert_array_equal(c0, c0_np)
        np.testing.assert_allclose(vals, v_np, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(Ar, Ar_np, rtol=1e-12, atol=1e-12 * np.abs(Ar_np).max())
        np.testing.assert_array_equal(Ar != 0, Ar_np != 0)
    g = tr.evaluate_at(x)[1]
    knot, jerk = tr.all_row_values(g)
    mode, a, dd = tr.knot_value_scales()
    want_k = np.where(mode == 0, np.abs(g - a) / dd, np.where(mode == 1, (1 - g) / dd, 0.0))
    np.testing.assert_allclose(knot, want_k, rtol=1e-14)
    np.testing.assert_allclose(jerk, np.abs(tr.interval_jerk(g)) / tr.jmax, rtol=1e-12)
    assert (knot > 0).any() and (jerk > 0).any()


@pytest.mark.parametrize("K", [61, 62, 66, 500])
def test_subdivision_gives_the_same_curve_on_half_the_interval(kin, rng, K):
    """The coarser level's subdivision: control points P C of a spline of interval h
    give, at every knot, the states (deviation, rate, acceleration) of the spline of
    interval 2h with points C, both evaluated by the transcription."""
    from stewart_plan.planner.spline import subdivision
    dt, m = 0.01, 3
    ref = hold_reference(np.arange(K) * dt, kin.platform.home_pose())
    z = np.zeros((K, 18))

    def spline(mm):
        ncp = n_control_points(K, mm)
        return Transcription(knot_model(kin.platform), PlannerOptions(), dt, ref, z,
                             np.zeros((ncp, 6)), np.ones(ncp, bool), mm)
    fine, coarse = spline(m), spline(2 * m)
    P = subdivision(fine.ncp)
    assert P.shape == (fine.ncp, coarse.ncp)
    C = rng.standard_normal((coarse.ncp, 6))
    Yf, Yc = fine.states(P @ C), coarse.states(C)
    np.testing.assert_allclose(Yf, Yc, atol=1e-9 * np.abs(Yc).max())

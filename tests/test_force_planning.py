"""The planner keeps the force and power limits, and sizing reports the motion's demand.

Every force here is checked with :class:`stewart_plan.dynamics.Dynamics` on the plan's
own states, independently of the planner's rows."""
from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from stewart_plan.dynamics import Dynamics
from stewart_plan.feasibility import check_poses
from stewart_plan.kinematics import Kinematics
from stewart_plan.payload import Payload
from stewart_plan.pipeline import plan_problem
from stewart_plan.planner import plan_motion
from stewart_plan.planner.initial import ride_states
from stewart_plan.planner.rows import knot_model
from stewart_plan.planner.force_check import ride_force_check
from stewart_plan.problem import parse_problem
from stewart_plan.status import SolverStatus

PAYLOAD = {"mass_kg": 30.0, "com_m": [0.0, 0.0, 0.05],
           "inertia_kg_m2": [0.3, 0.3, 0.5, 0.0, 0.0, 0.0]}


def _problem(platform: dict | None = None, seconds: float = 4.0, z_mm: float = 25.0,
             period_s: float = 1.0):
    """The paper's platform carrying a 30 kg payload up and down (``z_mm`` at
    ``period_s``) on a base that heaves 10 mm."""
    data = {"problem": {"name": "force_case"},
            "platform": dict({"preset": "paper"}, **(platform or {})),
            "payload": PAYLOAD,
            "base": {"kind": "sines", "duration_s": seconds, "ramp_s": 0.5,
                     "sines": [{"dof": "z", "amplitude_mm": 10.0, "period_s": 2.0}]},
            "reference": {"kind": "path", "pose_mm_deg": [0, 0, 492.349, 0, 0, 0],
                          "sines": [{"dof": "z", "amplitude_mm": z_mm,
                                     "period_s": period_s}]},
            "planner": {"dt_s": 0.01}}
    return parse_problem(data, "force_case")


def _loads(problem, plan):
    dyn = Dynamics(problem.platform, problem.payload, problem.gravity)
    return dyn.loads(plan.upper, plan.base, plan.upper_rate, plan.base_rate, plan.upper_acc,
                     plan.base_acc)


def _exact_loads(problem):
    base = problem.base_trajectory()
    ref = problem.reference(base)
    dyn = Dynamics(problem.platform, problem.payload, problem.gravity)
    return dyn.loads(ref.pose, base.pose, ref.rate, base.rate, ref.acc, base.acc)


@pytest.fixture(scope="module")
def exact():
    """The exact inversion's loads of the unconstrained case."""
    return _exact_loads(_problem())


def test_force_rows_match_the_dynamics_and_their_jacobian_finite_differences(exact):
    pr = _problem({"max_leg_power_W": 100.0, "max_total_power_W": 300.0})
    model = knot_model(pr.platform, pr.payload, pr.gravity)
    assert model.rows.forces == ("force", "leg_power", "total_power")
    base = pr.base_trajectory()
    ref = pr.reference(base)
    Y = np.hstack([ref.pose, ref.rate, ref.acc])[::25]
    B = np.hstack([base.pose, base.rate, base.acc])[::25]
    near = np.ones(Y.shape[0], bool)
    g, J = model(Y, B, near)
    L = _exact_loads(pr)
    F, P = L.force[::25], L.power[::25]
    rows = model.rows
    assert np.allclose(g[:, rows["force"].cols], F, rtol=1e-9, atol=1e-9)
    assert np.allclose(g[:, rows["leg_power"].cols], P, rtol=1e-9, atol=1e-9)
    # the smooth total power lies above the sum of max(P, 0), by at most 3 epsilon
    tot = g[:, rows["total_power"].start]
    eps = model.pd[-1]
    assert np.all(tot >= L.total_power[::25] - 1e-12)
    assert np.all(tot <= L.total_power[::25] + 3 * eps + 1e-12)
    h = 1e-6
    cols = np.r_[rows["force"].cols, rows["leg_power"].cols, rows["total_power"].cols]
    for j in range(18):                   # every pose, rate and acceleration entry
        Yp, Ym = Y.copy(), Y.copy()
        Yp[:, j] += h
        Ym[:, j] -= h
        fd = (model.values(Yp, B)[:, cols] - model.values(Ym, B)[:, cols]) / (2 * h)
        scale = np.maximum(1.0, np.abs(fd).max(axis=0))
        assert np.all(np.abs(J[:, cols, j] - fd) <= 1e-5 * np.abs(fd) + 1e-6 * scale), j


def test_no_force_rows_without_limits_or_mass():
    none = _problem({"preset": "none"})
    assert knot_model(none.platform, none.payload).rows.forces == ()
    massless = Payload()
    assert knot_model(none.platform.replace(max_push_force=10.0), massless).rows.forces == ()
    assert knot_model(none.platform.replace(max_push_force=10.0),
                      Payload(mass_kg=1.0)).rows.forces == ("force",)


def test_planner_keeps_the_push_limit(exact):
    peak = float(exact.force.max())
    static = float(_exact_loads(_problem(z_mm=0.0)).force.max())
    limit = static + 0.6 * (peak - static)
    pr = _problem({"max_push_force_N": limit})
    res = plan_problem(pr, with_baseline=False)
    plan = res.plan
    F = _loads(pr, plan).force
    assert peak > limit * 1.02                  # exact inversion breaks it ...
    assert F.max() <= limit * (1 + 1e-6)        # ... the plan keeps it (its margin too)
    assert F.max() <= limit * (1 - pr.planner.force_margin) * (1 + 1e-4)
    assert plan.solver.feasible
    assert np.abs(plan.residual[:, 2]).max() > 1e-4   # by leaving the reference
    chk = check_poses(Kinematics(pr.platform), plan.t, plan.upper, plan.base,
                      upper_rate=plan.upper_rate, upper_acc=plan.upper_acc,
                      lower_rate=plan.base_rate, lower_acc=plan.base_acc)
    assert all(m.status != "violated" for m in (m for _, m in chk.margins.items()))


def test_planner_keeps_the_leg_and_total_power_limits(exact):
    leg = 0.7 * float(np.abs(exact.power).max())
    total = 0.7 * float(exact.total_power.max())
    pr = _problem({"max_leg_power_W": leg, "max_total_power_W": total})
    plan = plan_problem(pr, with_baseline=False).plan
    L = _loads(pr, plan)
    assert np.abs(L.power).max() <= leg * (1 + 1e-6)
    assert L.total_power.max() <= total * (1 + 1e-6)
    assert plan.solver.feasible


def test_receding_horizon_keeps_the_push_limit(exact):
    peak = float(exact.force.max())
    static = float(_exact_loads(_problem(z_mm=0.0)).force.max())
    limit = static + 0.6 * (peak - static)
    pr = _problem({"max_push_force_N": limit})
    pr = replace(pr, planner=replace(pr.planner, horizon=2.0, step=1.0))
    plan = plan_problem(pr, with_baseline=False).plan
    assert _loads(pr, plan).force.max() <= limit * (1 + 1e-6)


def test_ipopt_keeps_the_push_limit(exact):
    peak = float(exact.force.max())
    static = float(_exact_loads(_problem(z_mm=0.0)).force.max())
    limit = static + 0.6 * (peak - static)
    pr = _problem({"max_push_force_N": limit}, seconds=2.0)
    pr = replace(pr, planner=replace(pr.planner, solver="ipopt"))
    plan = plan_problem(pr, with_baseline=False).plan
    assert _loads(pr, plan).force.max() <= limit * (1 + 1e-6)


def test_force_limit_below_the_static_load_is_the_best_compromise():
    static = float(_exact_loads(_problem(z_mm=0.0)).force.min())
    pr = _problem({"max_push_force_N": 0.5 * static}, seconds=2.0)
    kin = Kinematics(pr.platform)
    base = pr.base_trajectory()
    ref = pr.reference(base)
    plan = plan_motion(kin, base, ref, pr.planner, initial="auto")
    s = plan.solver
    assert not s.feasible
    assert s.status is SolverStatus.BEST_COMPROMISE or s.fallback == "ride_base_at_home"
    assert "force" in s.text
    # the compromise keeps every kinematic limit
    chk = check_poses(kin, plan.t, plan.upper, plan.base, upper_rate=plan.upper_rate,
                      upper_acc=plan.upper_acc, lower_rate=plan.base_rate,
                      lower_acc=plan.base_acc)
    assert chk.feasible
    # and breaks the force limit less than riding the base does
    ride = ride_states(kin, base)
    dyn = Dynamics(pr.platform, pr.payload, pr.gravity)
    F_ride = dyn.leg_forces(ride[:, :6], base.pose, ride[:, 6:12], base.rate, ride[:, 12:],
                            base.acc)
    assert _loads(pr, plan).force.max() <= F_ride.max() * (1 + 1e-9)


def test_riding_the_base_is_checked_against_the_force_limits():
    pr = _problem(seconds=2.0)
    kin = Kinematics(pr.platform)
    base = pr.base_trajectory()
    ride = ride_states(kin, base)
    dyn = Dynamics(pr.platform, pr.payload, pr.gravity)
    F = dyn.leg_forces(ride[:, :6], base.pose, ride[:, 6:12], base.rate, ride[:, 12:],
                       base.acc)
    t = pr.reference(base).t
    assert ride_force_check(kin, base, ride, pr.planner, t) is None
    low = replace(pr, platform=pr.platform.replace(max_push_force=0.9 * float(F.max())))
    text = ride_force_check(Kinematics(low.platform), base, ride, low.planner, t)
    k, leg = np.unravel_index(int(np.argmax(F)), F.shape)
    assert text is not None and f"leg {leg + 1}" in text and "force" in text
    excess = float(F.max()) - 0.9 * float(F.max())
    assert f"{excess:.4g} N" in text


def test_size_reports_the_exact_inversion_demand(tmp_path, exact):
    from stewart_plan.sizing import size_problem
    pr = _problem({"max_push_force_N": 1e4}, seconds=3.0)
    res = size_problem(pr)
    e = res.entries
    kin = Kinematics(pr.platform)
    base = pr.base_trajectory()
    ref = pr.reference(base)
    legs = kin.inverse(ref.pose, base.pose, ref.rate, base.rate, ref.acc, base.acc)
    L = _exact_loads(pr)
    assert e["push_force"].required == pytest.approx(L.force.max(), rel=1e-12)
    assert e["pull_force"].required == pytest.approx(max(-L.force.min(), 0.0), abs=1e-12)
    assert e["leg_power"].required == pytest.approx(np.abs(L.power).max(), rel=1e-12)
    assert e["total_power"].required == pytest.approx(L.total_power.max(), rel=1e-12)
    assert e["total_power"].mean == pytest.approx(L.total_power.mean())
    rms = np.sqrt(np.mean(L.power ** 2, axis=0))
    assert e["leg_power"].rms == pytest.approx(list(rms))
    assert e["stroke_max"].required == pytest.approx(legs.stroke.max(), rel=1e-12)
    assert e["stroke_min"].required == pytest.approx(legs.stroke.min(), rel=1e-12)
    assert e["speed"].required == pytest.approx(np.abs(legs.velocity).max(), rel=1e-12)
    assert e["psi"].required == pytest.approx(np.abs(legs.psi).max(), rel=1e-12)
    assert (e["stroke_max"].unit, e["psi"].unit, e["speed"].unit) == ("m", "rad", "m/s")
    assert e["stroke_max"].limit == pr.platform.stroke
    assert e["stroke_max"].margin == pytest.approx(pr.platform.stroke - legs.stroke.max())
    k, j = np.unravel_index(int(np.argmax(L.force)), L.force.shape)
    assert e["push_force"].leg == j + 1 and e["push_force"].t_s == pytest.approx(ref.t[k])
    assert e["push_force"].limit == 1e4 and e["push_force"].unit == "N"
    assert e["push_force"].margin == pytest.approx(1e4 - L.force.max())
    assert e["total_power"].leg is None
    # planned: the same figures of the plan itself
    Lp = _loads(pr, res.result.plan)
    assert e["push_force"].planned == pytest.approx(Lp.force.max(), rel=1e-12)
    assert e["leg_power"].planned == pytest.approx(np.abs(Lp.power).max(), rel=1e-12)
    assert e["leg_power"].planned_usage == pytest.approx(
        np.abs(Lp.power).max() / pr.platform.max_leg_power, rel=1e-12)


def test_size_results_are_si_and_size_json_is_in_report_units(tmp_path):
    """A sizing entry holds SI: the plan's peak stroke in m is the largest leg setpoint
    of plan.csv (mm) / 1000, the joint angle in rad is size.json's deg in rad, and the
    file's margin is its limit - peak in its own unit."""
    import csv
    from stewart_plan.cli import main
    from stewart_plan.problem import load_problem
    from stewart_plan.sizing import size_problem
    src = tmp_path / "p.toml"
    src.write_text(
        "[problem]\nname = \"sz\"\n[platform]\npreset = \"paper\"\n"
        "[base]\nkind = \"sines\"\nduration_s = 2.0\n[[base.sines]]\ndof = \"z\"\n"
        "amplitude_mm = 15.0\nperiod_s = 2.0\n[[base.sines]]\ndof = \"rx\"\n"
        "amplitude_deg = 1.0\nperiod_s = 3.0\n")
    assert main(["plan", str(src), "-o", str(tmp_path / "plan"), "--quiet"]) == 0
    with open(tmp_path / "plan" / "plan.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    stroke_mm = max(float(r[f"D{i}_mm"]) for r in rows for i in range(1, 7))
    res = size_problem(load_problem(src))
    e = res.entries
    assert e["stroke_max"].planned == pytest.approx(stroke_mm / 1000, rel=1e-9, abs=1e-9)
    assert main(["size", str(src), "-o", str(tmp_path / "size"), "--quiet"]) == 0
    d = json.loads((tmp_path / "size" / "size.json").read_text())["limits"]
    assert d["psi"]["unit"] == "deg" and d["stroke_max"]["unit"] == "mm"
    assert e["psi"].required == pytest.approx(math.radians(d["psi"]["required"]), rel=1e-12)
    assert e["psi"].limit == pytest.approx(math.radians(d["psi"]["limit"]), rel=1e-12)
    assert e["speed"].planned == pytest.approx(d["speed"]["planned"] / 1000, rel=1e-12)
    assert e["speed"].margin == pytest.approx(d["speed"]["margin"] / 1000, rel=1e-9)
    assert d["speed"]["margin"] == d["speed"]["limit"] - d["speed"]["required"]
    assert e["stroke_max"].per_leg == pytest.approx(
        [v / 1000 for v in d["stroke_max"]["per_leg"]["required"]], rel=1e-12)
    assert e["stroke_max"].usage == d["stroke_max"]["usage"]


def test_size_cli_writes_size_json(tmp_path):
    from stewart_plan.cli import main
    src = tmp_path / "p.toml"
    src.write_text(
        "[problem]\nname = \"sz\"\n[platform]\npreset = \"paper\"\n"
        "[payload]\nmass_kg = 30.0\n"
        "[base]\nkind = \"sines\"\nduration_s = 2.0\n[[base.sines]]\ndof = \"z\"\n"
        "amplitude_mm = 10.0\nperiod_s = 2.0\n")
    out = tmp_path / "out"
    assert main(["size", str(src), "-o", str(out), "--quiet"]) == 0
    d = json.loads((out / "size.json").read_text())
    for name in ("stroke_max", "stroke_min", "speed", "accel", "push_force", "pull_force",
                 "leg_power", "total_power"):
        e = d["limits"][name]
        assert set(e) >= {"required", "planned", "limit", "unit", "leg", "t_s"}
    assert d["limits"]["push_force"]["limit"] == 1000.0
    assert (out / "size_usage.png").stat().st_size > 0
    assert main(["size", str(tmp_path / "missing.toml"), "-o", str(out)]) == 2
    assert not math.isnan(d["limits"]["total_power"]["mean"]["required"])


def test_causal_mpc_builds_force_rows_with_their_jacobian_near_the_limit():
    """The causal MPC's model has the force rows, and where they come near their limit
    (each side against its own limit: a push limit of 1/0.9 of the static load beside a
    pull limit 20x larger) their Jacobian is there for its QPs."""
    from stewart_plan.planner import RecedingHorizonMPC
    from stewart_plan.planner.initial import base_window
    from stewart_plan.planner.transcription import stack_base
    static = float(_exact_loads(_problem(z_mm=0.0)).force.max())
    pr = _problem({"max_push_force_N": static / 0.9, "max_pull_force_N": 20 * static,
                   "max_leg_power_W": 1e5, "max_total_power_W": 1e5}, z_mm=5.0)
    kin = Kinematics(pr.platform)
    mpc = RecedingHorizonMPC(kin, 1.0, 0.02, options=pr.planner, control_every=5)
    assert mpc.model.rows.forces == ("force", "leg_power", "total_power")
    base = pr.base_trajectory()
    ref = pr.reference(base)
    sl = slice(0, mpc.K)
    tr = mpc.transcription
    tr.rebase(ref.window(sl), stack_base(base_window(base, sl)), np.zeros((mpc.ncp, 6)))
    _, g, J = tr.evaluate(np.zeros((mpc.ncp, 6)), jacobian=True)
    fc = mpc.model.force_cols
    assert np.all(mpc.model.force_share(g) > 0.8)
    # at every knot whose force rows the MPC can select: all but the first, which the
    # fixed start decides (no free point moves it)
    sel = tr.force_knots_only
    assert not sel[0] and sel[1:].all()
    assert np.all(np.abs(J[sel][:, fc, :]).sum(axis=(1, 2)) > 0)
    # far from every limit (the limits of the paper's preset): no Jacobian computed
    far = _problem(z_mm=5.0)
    m2 = knot_model(far.platform, far.payload, far.gravity)
    Y = np.hstack([ref.pose, ref.rate, ref.acc])[:20]
    B = stack_base(base)[:20]
    g2, J2 = m2(Y, B)
    assert np.all(m2.force_share(g2) < 0.25) and not J2[:, m2.force_cols, :].any()


def _near_push_window(**limits):
    """A window whose push limit is at 1/0.97 of the static load (every knot's force rows
    near it), with a leg-power limit and ``limits``: (its knot model, a maker of fresh
    Transcriptions of it, at zero deviation)."""
    from stewart_plan.planner.spline import n_control_points
    from stewart_plan.planner.transcription import Transcription, stack_base
    static = float(_exact_loads(_problem(z_mm=0.0)).force.max())
    pr = _problem({"max_push_force_N": static / 0.97, "max_leg_power_W": 1e5, **limits})
    base = pr.base_trajectory()
    ref = pr.reference(base)
    model = knot_model(pr.platform, pr.payload, pr.gravity)
    ncp = n_control_points(ref.t.size, 3)

    def transcription():
        return Transcription(model, pr.planner, 0.01, ref, stack_base(base),
                             np.zeros((ncp, 6)), np.ones(ncp, bool), 3)
    return pr, model, ncp, transcription


def test_first_selection_takes_the_force_rows_beyond_their_own_threshold():
    """The solves' first selections hold the force and power rows beyond ``force_select``
    x the threshold and every other row beyond its own threshold (the values normalised
    by the transcription, independently of the mask)."""
    from stewart_plan.planner.sqp import violation_mask
    pr, model, ncp, transcription = _near_push_window()
    tr = transcription()
    _, g, _ = tr.evaluate(np.zeros((ncp, 6)), jacobian=False)
    kv, jv = tr.all_row_values(g)
    fc = model.force_cols
    lo, hi = 0.95, pr.planner.sqp.force_select
    assert hi == 0.99
    k, j = violation_mask(tr, g, lo, hi)
    other = np.ones(kv.shape[1], bool)
    other[fc] = False
    assert np.array_equal(k[:, fc], kv[:, fc] > hi)
    assert np.array_equal(k[:, other], kv[:, other] > lo)
    assert np.array_equal(j, jv > lo)
    # the force rows between the two thresholds are left out: there are some here
    assert np.any((kv[:, fc] > lo) & (kv[:, fc] <= hi)) and k[:, fc].sum() < (kv[:, fc] > lo).sum()
    k0, _ = violation_mask(tr, g, lo)
    assert np.array_equal(k0, kv > lo)


def test_force_jacobian_follows_the_selection_at_the_same_point():
    """The force rows' Jacobian of an evaluation is there at every selected force row's
    knot, also for rows selected after the point was evaluated (a screen adds rows at the
    same point): the QP rows equal those of a transcription that selected them all at
    once (which computes it at every knot near a limit), and the Jacobian equals the
    model's at those knots."""
    from stewart_plan.planner.sqp import violation_mask
    _, model, _, transcription = _near_push_window()
    fc = model.force_cols
    tr = transcription()
    tr.force_jacobian_selected = True        # as the SQP's (the reference's: every knot)
    x = np.random.default_rng(3).normal(0.0, 1e-4, tr.nx)
    _, g, _ = tr.evaluate_at(x)
    k_all, j_all = violation_mask(tr, g, 0.95, 0.95)
    k_few = k_all.copy()
    knots = np.flatnonzero(k_all[:, fc].any(axis=1))
    assert knots.size > 20
    k_few[knots[knots.size // 2:], fc] = False          # half the force rows' knots
    tr.select(k_few, j_all)
    _, _, J = tr.evaluate_at(x, jacobian=True)
    late = knots[knots.size // 2:]
    later = late[~k_few[late][:, fc].any(axis=1)]
    assert later.size and not J[later][:, fc, :].any()  # not computed yet there
    sel = tr.select(k_all, j_all)
    vals, c0, Ar = tr.band_rows(x, sel)
    Y, _, J = tr.evaluate_at(x, jacobian=True)
    ref_tr = transcription()
    ref_tr.select(k_all, j_all)
    v2, c2, A2 = ref_tr.band_rows(x, ref_tr.select(k_all, j_all))
    assert np.array_equal(vals, v2) and np.array_equal(c0, c2) and np.array_equal(Ar, A2)
    assert ref_tr.evaluate_at(x, jacobian=True)[2][later][:, fc, :].any()
    Jm = model.force_jacobian(Y[knots], tr.B[knots])
    assert np.abs(Jm).sum() > 0
    np.testing.assert_allclose(J[knots][:, fc, :], Jm, rtol=1e-12, atol=1e-12)


def test_jacobian_evaluation_after_the_values_gives_the_same_rows():
    """An evaluation with the Jacobian at a point whose values alone were evaluated
    before (it takes their force rows) gives the rows and Jacobian of a fresh one."""
    _, model, _, transcription = _near_push_window(max_total_power_W=1e5)
    trs = [transcription() for _ in range(2)]
    x = np.random.default_rng(5).normal(0.0, 1e-4, trs[0].nx)
    _, gv, _ = trs[0].evaluate_at(x)
    _, g1, J1 = trs[0].evaluate_at(x, jacobian=True)
    _, g2, J2 = trs[1].evaluate_at(x, jacobian=True)
    fc = model.force_cols
    assert np.abs(g1[:, fc]).min() > 0
    assert np.array_equal(g1, g2) and np.array_equal(J1, J2) and np.array_equal(g1, gv)


def _local_qps(monkeypatch):
    """Record (columns, warm started) of every banded QP the SQP solves, and each SQP's
    number of variables: a screen's local QP has fewer columns than its SQP."""
    import stewart_plan.planner.sqp as sqp
    calls, sizes = [], []
    solve, init = sqp.bandqp.solve, sqp.SQPSolve.__init__

    def recorded(Hb, *args, **kw):
        calls.append((Hb.shape[1], kw.get("z0") is not None))
        return solve(Hb, *args, **kw)

    def recorded_init(self, prob, *args, **kw):
        sizes.append(prob.nx)
        init(self, prob, *args, **kw)
    monkeypatch.setattr(sqp.bandqp, "solve", recorded)
    monkeypatch.setattr(sqp.SQPSolve, "__init__", recorded_init)
    return calls, sizes


def test_force_screens_start_warm_after_small_steps_and_keep_the_plan(monkeypatch):
    """With force rows, a screen's local QP after a step below ``local_warm_step`` starts
    from the last QP's multipliers; the plan keeps the push and pull limits (checked
    with the dynamics) and is the plan with cold screens, to the QPs' tolerance (the
    500-knot force benchmark, whose push and pull limits bind at a tenth of the knots)."""
    from stewart_plan.bench import bench_problem
    from stewart_plan.bench_forces import force_variants
    pr = dict(force_variants(500, bench_problem))["limits_binding"]
    limit = pr.platform.max_push_force
    calls, sizes = _local_qps(monkeypatch)
    warm = plan_problem(pr, with_baseline=False).plan
    assert any(w for n, w in calls if n < max(sizes))      # warm local screens
    cold_pr = replace(pr, planner=replace(pr.planner, sqp=replace(pr.planner.sqp,
                                                                  local_warm_step=0.0)))
    calls.clear()
    cold = plan_problem(cold_pr, with_baseline=False).plan
    assert not any(w for n, w in calls if n < max(sizes))
    for plan in (warm, cold):
        assert np.abs(_loads(pr, plan).force).max() <= limit * (1 + 1e-6)
        assert plan.solver.feasible
    assert np.abs(warm.upper - cold.upper).max() < 1e-6      # m, rad
    rms = [float(np.sqrt(np.mean(p.residual ** 2))) for p in (warm, cold)]
    assert abs(rms[0] - rms[1]) <= 1e-6 * rms[1]


def test_screens_without_force_rows_stay_cold(monkeypatch):
    """Without force rows no screen's QP starts warm, whatever ``local_warm_step``."""
    pr = _problem({"preset": "none"}, z_mm=60.0, period_s=0.8)
    pr = replace(pr, planner=replace(pr.planner, sqp=replace(pr.planner.sqp,
                                                             local_warm_step=1e9)))
    assert knot_model(pr.platform, pr.payload, pr.gravity).rows.forces == ()
    calls, sizes = _local_qps(monkeypatch)
    plan_problem(pr, with_baseline=False)
    local = [w for n, w in calls if n < max(sizes)]
    assert local and not any(local)

"""Plans beyond the envelope when the solvers cannot keep up: a start that cannot be held,
the elastic penalty, the known-future MPC as the last resort before riding the base, and
the offline plan against the causal controller."""
from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
import ruckig

from stewart_plan import Kinematics, Platform, bandqp, feasibility, planner
from stewart_plan.errors import StewartInputError
from stewart_plan.motion import Sines
from stewart_plan.pipeline import plan_problem
from stewart_plan.planner import known_future
from stewart_plan.planner.initial import base_window, ride_states
from stewart_plan.planner.windows import plan_window
from stewart_plan.problem import load_problem, parse_problem
from stewart_plan.status import SolverStatus

DATA = Path(__file__).parent / "data"
UNHOLDABLE = DATA / "sea_beyond_envelope_unholdable_start.toml"


@pytest.fixture(scope="module")
def kin():
    return Kinematics(Platform.paper())


@pytest.fixture(scope="module")
def sea():
    """The beyond-envelope sea state (its platform's speed limit 199 mm/s): problem,
    kinematics, base motion, reference."""
    pb = load_problem(UNHOLDABLE)
    base = pb.base_trajectory()
    return pb, Kinematics(pb.platform), base, pb.reference(base)


def _keeps_every_limit(kin, plan, base) -> bool:
    chk = feasibility.check_poses(kin, plan.t, plan.upper, np.asarray(base.pose),
                                  upper_rate=plan.upper_rate, upper_acc=plan.upper_acc,
                                  lower_rate=np.asarray(base.rate),
                                  lower_acc=np.asarray(base.acc))
    return bool(chk.feasible)


def _ruckig_stop(v, a, A, J):
    """ruckig's fastest stop from (v, a): the furthest position reached, sampled."""
    otg, inp, tr = ruckig.Ruckig(1), ruckig.InputParameter(1), ruckig.Trajectory(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [v], [a]
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = [10.0], [A], [J]
    inp.control_interface = ruckig.ControlInterface.Velocity
    inp.target_velocity, inp.target_acceleration = [0.0], [0.0]
    otg.calculate(inp, tr)
    s = np.array([tr.at_time(t)[:2] for t in np.linspace(0, tr.duration, 3001)])[:, :, 0]
    return s[:, 0], np.abs(s[:, 1]).max()


def test_an_auto_start_that_cannot_be_held_is_chosen_by_the_planner(sea):
    """At t = 0 the reference keeps every limit, but leg 2 (147.4 mm, moving out at
    83 mm/s) cannot stop within the stroke: no plan from there keeps the limits.  The
    planner chooses the start, every window converges, and the plan compensates (riding
    the base at home leaves a z RMS of 53 mm, the causal controller 31 mm)."""
    pb, kin, base, ref = sea
    st = kin.inverse(ref.pose[:1], base.pose[:1], ref.rate[:1], base.rate[:1], ref.acc[:1],
                     base.acc[:1])
    p = kin.platform
    pos, _ = _ruckig_stop(st.velocity[0, 1], st.acceleration[0, 1], p.max_accel, p.max_jerk)
    assert st.length[0, 1] + pos.max() > p.min_length + p.stroke      # independently: no
    assert feasibility.check_poses(kin, ref.t[:1], ref.pose[:1], base.pose[:1]).feasible
    pr = plan_problem(pb, kin, with_baseline=False)
    s = pr.plan.solver
    assert s.initial.used == "optimized" and "cannot be held" in s.initial.reason
    assert "leg 2" in s.initial.reason
    assert s.success and s.fallback is None
    assert len(s.window_answers) == 5 and set(s.window_answers) <= {"sqp", "reference_feasible"}
    assert pr.check.feasible
    z_rms = float(np.sqrt(np.mean(pr.plan.residual[:, 2] ** 2)))
    assert z_rms < 0.015         # riding the base: 53 mm; the causal controller: 31 mm


def test_a_strict_reference_start_that_cannot_be_held_is_refused(sea):
    pb, kin, base, ref = sea
    with pytest.raises(StewartInputError, match=r"cannot be held.*leg 2.*beyond the stroke"):
        planner.plan_motion(kin, base, ref, pb.planner, initial="reference")


def test_the_elastic_penalty_stops_rising_where_rows_cannot_be_held(sea, monkeypatch):
    """From the unholdable start (one control point per knot, the first 2 s) the
    linearised stroke rows give way by the same 0.015 of the stroke at every penalty: a
    penalty raised tenfold per iteration on them reaches 1e10, where the QPs end at their
    iteration limit.  It stops after two raises that did not help, no QP ends the SQP,
    and the SQP stops where it cannot lead out of the broken limit."""
    pb, kin, base, ref = sea
    from dataclasses import replace
    opts = replace(pb.planner, control_every=1, ipopt_fallback=False)
    K = int(round(2.0 / opts.dt))              # the first 2 s of the first window
    seen = []
    real = bandqp.solve

    def spy(*a, **k):
        out = real(*a, **k)
        seen.append((k.get("elastic", 0.0), out[3]))
        return out
    monkeypatch.setattr(bandqp, "solve", spy)
    d, st = plan_window(kin, ref.window(slice(0, K)), base_window(base, slice(0, K)), opts,
                        np.zeros((3, 6)))          # from the reference's own state
    assert d is None and st.status is SolverStatus.NO_FEASIBLE_ITERATE
    assert "sqp: Infeasible_Problem_Detected" in st.text      # no QP ended the SQP
    assert max(e for e, _ in seen) <= 1.0001e7


def _heave_beyond_stroke(kin, duration=3.0, dt=0.02):
    t = np.arange(int(round(duration / dt)) + 1) * dt
    base = Sines((("z", 0.085, 4.0, 0.0),)).evaluate(t)
    return t, base, planner.hold_reference(t, kin.platform.home_pose())


def test_the_known_future_mpc_answers_when_no_solver_does(kin, monkeypatch):
    """With the banded QP broken and IPOPT off, the plan is the receding-horizon MPC's
    run through the window on the known base motion: every limit kept (checked
    independently), compensating (residual below riding the base's), and exactly the
    MPC's plans on the window's spline (each tick's state one control interval on is the
    MPC solution's)."""
    t, base, ref = _heave_beyond_stroke(kin)

    def broken(Hb, q, c0, Ar, *a, **k):
        m = Ar.shape[0]
        return np.full(q.size, np.nan), np.zeros(m), np.zeros(m), SolverStatus.NON_FINITE, 0
    monkeypatch.setattr(bandqp, "solve", broken)
    ticks = []
    real_step = known_future.RecedingHorizonMPC.step

    def step(self, ref_w, base_w, d_init, guess=None):
        d, st = real_step(self, ref_w, base_w, d_init, guess)
        ticks.append((self, d_init, d, st.success))
        return d, st
    monkeypatch.setattr(known_future.RecedingHorizonMPC, "step", step)
    opts = planner.PlannerOptions(dt=0.02, ipopt_fallback=False)
    plan = planner.plan_motion(kin, base, ref, opts)
    s = plan.solver
    assert not s.success and s.fallback is None
    assert "known-future MPC" in s.text
    assert _keeps_every_limit(kin, plan, base)
    ride = ride_states(kin, base)[:, :6] - ref.pose
    assert np.sqrt(np.mean(plan.residual[:, 2] ** 2)) < 0.5 * np.sqrt(np.mean(ride[:, 2] ** 2))
    # the window's spline follows each tick's MPC solution over one control interval
    # (the last attempt, with one control point per knot, is the one with the MPC)
    assert s.control_every_fallback == f"{opts.knots_per_interval(0.02)} -> 1"
    h = 0.02
    d = plan.control_points
    checked = 0
    for j, (mpc, d_init, d_mpc, ok) in enumerate(t for t in ticks if t[3]):
        if j + 4 > d.shape[0]:
            break
        a, b, c = d[j + 1], d[j + 2], d[j + 3]
        nxt = np.concatenate([(a + 4 * b + c) / 6, (c - a) / (2 * h), (a - 2 * b + c) / h ** 2])
        np.testing.assert_allclose(nxt, mpc.state_at(d_mpc, 1), atol=1e-9)
        checked += 1
    assert checked > 10


def _beyond_envelope_seed(seed: int, duration: float):
    data = tomllib.loads(UNHOLDABLE.read_text())
    data["base"].update(seed=seed, duration_s=duration)
    return parse_problem(data, source=f"{UNHOLDABLE.name} (seed {seed})")


def _clairvoyant_against_causal(seeds, duration):
    from stewart_plan.control.simulate import simulate
    rows = []
    for seed in seeds:
        rep = simulate(_beyond_envelope_seed(seed, duration),
                       references=("clairvoyant",)).report()
        rows.append((seed, rep["residual"]["z_mm"]["rms"],
                     rep["clairvoyant"]["residual"]["z_mm"]["rms"],
                     rep["clairvoyant"]["feasible"]))
    for seed, causal, clair, ok in rows:
        assert ok, seed
        # the plan minimises a dead-banded, jerk-weighted cost, not the z RMS: 5 % slack
        assert clair <= 1.05 * causal, (seed, clair, causal)
    return rows


def test_the_offline_plan_is_never_worse_than_the_causal_controller():
    """Knowing the future does not make the plan worse than the causal controller
    (z RMS of the residual, within 5 %), on two seeds of the beyond-envelope sea."""
    _clairvoyant_against_causal((216, 1), 8.0)


@pytest.mark.slow
def test_the_offline_plan_is_never_worse_than_the_causal_controller_on_eight_seeds():
    """The same on eight seeds (10 s each) whose sea goes beyond the envelope (exact
    inversion breaks a limit: the plan deviates from the reference somewhere)."""
    rows = _clairvoyant_against_causal((1, 2, 3, 5, 7, 10, 12, 13), 10.0)
    assert all(clair > 0.1 for _, _, clair, _ in rows)         # mm: beyond the envelope

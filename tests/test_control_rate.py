"""The causal controller's engage, its precision inside the envelope, the MPC at its own
rate (a fixed delay: the same run on a thread or inline), how misses and MPC overruns
are counted, and serve's setpoint stream over loopback."""
from __future__ import annotations

import socket
import threading
import time
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from stewart_plan import Kinematics, Platform
from stewart_plan.control import controller as C
from stewart_plan.control.mpc_worker import Plan
from stewart_plan.control.predictors import make_predictor
from stewart_plan.control.simulate import engage_time, simulate, timing_stats
from stewart_plan.planner import hold_reference
from stewart_plan.problem import load_problem, parse_problem

from helpers import check_every_limit, send_mru_csv, start_serve

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"


@pytest.fixture(scope="module")
def kin():
    return Kinematics(Platform.paper())


def model_scale(T: float, z_mm: float = 2.0, **controller):
    """The suite's model-scale sea state with [spec] z_mm and [controller] overrides."""
    p = load_problem(PROBLEMS / "sea_state_model_scale_ok.toml").with_duration(T)
    spec = np.zeros(6)
    spec[2] = z_mm * 1e-3
    return replace(p, spec=tuple(spec), controller=replace(p.controller, **controller))


def controller_500(kin, p):
    """The causal controller of problem ``p`` at 500 Hz, the MPC at 50 Hz inline."""
    return C.CausalController(kin, lambda t: hold_reference(t, p.reference_pose),
                              make_predictor(p.controller), rate_hz=500.0,
                              mpc_rate_hz=50.0, setpoint_rate_hz=1000.0,
                              options=p.planner, threaded=False)


def slack_loop(ctrl, t, base, prepare=True, shift=0.0) -> np.ndarray:
    """Run ``ctrl`` over the times ``t`` on the base ``base`` as ``simulate`` does (the
    MPC's hand-over after the setpoints; with ``prepare`` the next tick's targets, for
    that tick's time + ``shift``) and close it; returns the leg lengths (2 per tick)."""
    out = []
    try:
        for i, ti in enumerate(t):
            ctrl.observe(ti, base.pose[i])
            ctrl.control_tick(ti, wait=True, slack=True)
            for _ in range(2):
                out.append(ctrl.setpoint_tick().length.copy())
            nxt = t[i + 1] + shift if i + 1 < t.size else None
            ctrl.handover(nxt if prepare else None)
    finally:
        ctrl.close()
    return np.array(out)


# --------------------------------------------------------------------------- engage

def test_engage_time_is_the_first_time_within_spec_for_the_hold():
    t = np.arange(0, 6.0001, 0.01)
    r = np.zeros((t.size, 6))
    r[:, 2] = np.where(t < 1.0, 0.01, 0.0005)         # out of a 2 mm spec before 1 s
    r[(t > 2.0) & (t < 2.05), 2] = 0.003              # one excursion at 2 s
    spec = np.array([0, 0, 0.002, 0, 0, 0])
    # 1 s holds only until 2 s; from 2.05 s on it holds to the end (more than 2 s)
    assert engage_time(t, r, spec) == pytest.approx(2.05)
    assert engage_time(t[t < 3.5], r[t < 3.5], spec) is None    # too little run left
    r[:, 0] = 1.0                                     # x is not bounded: it does not count
    assert engage_time(t, r, spec) == pytest.approx(2.05)


def test_cold_start_engages_fast_and_as_fast_as_the_offline_plan_from_home(kin):
    """From mid-stroke at rest on the moving deck, the controller is within a 2 mm z spec
    (and stays there for 2 s) within 1.5 s, and within 1.5 x the offline plan's own
    transition from home (initial = "home"); the reactive baseline gets the same
    ruckig catch-up and reports its engage too."""
    from stewart_plan.pipeline import plan_problem
    p = model_scale(6.0)
    res = simulate(p, kin, references=("reactive",))
    e = res.report()["engage_s"]
    assert e is not None and e <= 1.5
    assert res.report()["reactive"]["engage_s"] is not None
    home = replace(p, initial="home")
    pr = plan_problem(home, kin, with_baseline=False)
    offline = engage_time(pr.plan.t, pr.plan.residual, p.spec)
    assert offline is not None and offline > 0
    assert e <= 1.5 * offline
    after = res.report()["after_engage"]
    assert after["from_s"] == e and after["within_spec_pct"]["z_mm"] == 100.0
    check_every_limit(res, kin)


# --------------------------------------------------------------------------- precision

@pytest.mark.slow
@pytest.mark.parametrize("rate", [50.0, 200.0])
def test_inside_the_envelope_the_top_is_held_to_a_fifth_of_a_millimetre(kin, rate):
    """No noise, 20 ms latency, on the suite's model-scale sea state (the offline plan
    leaves 0 mm there): after engage the z residual is at most 0.2 mm RMS and within
    2 mm everywhere, at 50 Hz and at 200 Hz (the MPC at 50 Hz)."""
    res = simulate(model_scale(10.0, rate_hz=rate), kin, references=False)
    e = res.report()["engage_s"]
    assert e is not None
    after = res.report()["after_engage"]
    assert after["residual"]["z_mm"]["rms"] <= 0.2
    assert after["within_spec_pct"]["z_mm"] == 100.0
    # and the controller's own floor once the AR model is fitted: well under 0.1 mm
    m = res.t >= 5.0
    assert np.sqrt(np.mean(res.residual[m, 2] ** 2)) < 1e-4


# --------------------------------------------------------------------------- rate

def test_the_mpc_at_its_own_rate_gives_the_same_run_on_a_thread_and_inline(kin):
    """200 Hz control, the MPC at 50 Hz: its plan is used one MPC period after its job
    began, however long the solve took, so the thread and the inline run (and two
    threaded runs) are the same run to the bit."""
    p = model_scale(1.5, rate_hz=200.0, mpc_rate_hz=50.0, noise=(2e-4,) * 3 + (1e-3,) * 3)
    a = simulate(p, kin, references=False, threaded=True)
    b = simulate(p, kin, references=False, threaded=True)
    c = simulate(p, kin, references=False, threaded=False)
    np.testing.assert_array_equal(a.setpoints.stroke, b.setpoints.stroke)
    np.testing.assert_array_equal(a.setpoints.stroke, c.setpoints.stroke)
    tm = a.report()["timing"]
    # one job per 4 ticks from the first sample's arrival (20 ms: tick 4) on; the last
    # one's plan would be due after the run
    assert tm["ticks"] == 300 and tm["mpc_jobs"] == 300 // 4 - 2
    assert a.report()["controller"]["mpc_rate_hz"] == 50.0
    check_every_limit(a, kin)


def test_mpc_rate_must_divide_the_control_rate(tmp_path):
    text = ('[base]\nkind = "rest"\n[smoothing]\nrate_hz = 1000\n[controller]\n'
            'rate_hz = 200\nmpc_rate_hz = 30\n')
    with pytest.raises(Exception) as ei:
        parse_problem(tomllib.loads(text), "p.toml")
    assert "mpc_rate_hz" in str(ei.value)


class _Clock:
    """A fake ``time`` for the controller's module: perf_counter and thread_time
    advance by ``step`` s per call."""

    def __init__(self):
        self.now = 0.0
        self.step = 1e-6

    def perf_counter(self):
        self.now += self.step
        return self.now

    thread_time = perf_counter


def test_misses_and_mpc_overruns_are_counted_apart(kin, monkeypatch):
    """A fast tick longer than its period is a deadline miss; an MPC job longer than
    its MPC period is an overrun, not a miss (its plan is still used at its time)."""
    rec = [C.TickRecord(0.0, 0, 0, s, "track", True, cpu_s=s) for s in
           (0.001, 0.0049, 0.0051, 0.012)]
    jobs = [Plan(0.0, 0.02, np.zeros((4, 18)), 0.005, *(np.zeros((1, 6)),) * 3, True,
                 total_s=s) for s in (0.004, 0.019, 0.021)]
    tm = timing_stats(rec, 0.005, jobs, 0.02).to_report()
    assert tm["deadline_misses"] == 2 and tm["mpc_overruns"] == 1
    assert tm["step_max_ms"] == pytest.approx(12.0) and tm["mpc_job_max_ms"] == pytest.approx(21.0)
    # in a run: the clock says every call takes 6 ms: each fast tick (two calls or more)
    # passes its 2 ms period, each job (four calls or more) its 20 ms period
    clock = _Clock()
    monkeypatch.setattr(C, "time", clock)
    p = model_scale(0.3, rate_hz=500.0, mpc_rate_hz=50.0)
    clock.step = 6e-3
    res = simulate(p, kin, references=False, threaded=False)
    tm = res.report()["timing"]
    assert tm["deadline_misses"] == tm["ticks"]
    assert tm["mpc_overruns"] == tm["mpc_jobs"] > 0
    assert res.report()["controller"]["ticks"]["mpc_overruns"] == tm["mpc_overruns"]


def test_a_late_plan_keeps_the_last_one_in_serve_mode(kin):
    """serve's loop does not wait: an MPC tick whose job is still running keeps the last
    plan (counted as skipped) and the fast loop goes on producing setpoints."""
    p = model_scale(1.0)
    gate = threading.Event()
    ctrl = C.CausalController(kin, lambda t: hold_reference(t, p.reference_pose),
                              make_predictor(p.controller), rate_hz=100.0, mpc_rate_hz=50.0, setpoint_rate_hz=1000.0,
                              options=p.planner, threaded=True)
    job = ctrl.worker.job

    def slow_job(*args):
        out = job(*args)
        if len(ctrl.mpc_records) >= 2:
            gate.wait(5.0)          # the third job and on: late until the gate opens
        return out
    ctrl.worker.job = slow_job
    try:
        t = np.arange(0, 1.0, 0.01)
        base = p.base.evaluate(t)
        start = time.monotonic()
        modes = []
        for i, ti in enumerate(t):            # in real time, as serve runs
            ctrl.observe(ti, base.pose[i])
            modes.append(ctrl.control_tick(ti, wait=False).mode)
            for _ in range(10):
                ctrl.setpoint_tick()
            time.sleep(max(0.0, start + ti + 0.01 - time.monotonic()))
        assert len(ctrl.mpc_records) == 2 and ctrl.counts["mpc_skipped"] > 10
        # it tracked on the plans it had, then (the last plan's span run out) braked
        assert "track" in modes and modes[-1] == "brake"
        assert ctrl.records[-1].reason == "plan stale"
    finally:
        gate.set()
        ctrl.close()


def test_a_due_plan_is_taken_a_period_before_the_next_jobs_hand_over(kin):
    """simulate's loop waits for a due plan (the same run whatever the solve took) in
    the period before the MPC tick, as it takes a plan that is ready then: no period
    both takes a plan and hands the next job over (with a job longer than its MPC
    period, every plan is waited for)."""
    p = model_scale(1.0)
    ctrl = C.CausalController(kin, lambda t: hold_reference(t, p.reference_pose),
                              make_predictor(p.controller), rate_hz=500.0,
                              mpc_rate_hz=50.0, setpoint_rate_hz=1000.0,
                              options=p.planner, threaded=True)
    w = ctrl.worker
    job, submit, collect = w.job, w.submit, w.collect
    calls = []

    def slow_job(*args):
        time.sleep(0.025)           # longer than the 20 ms MPC period
        return job(*args)

    def submitted(*args):
        calls.append(("submit", ctrl._tick))
        return submit(*args)

    def collected(wait=True):
        calls.append(("collect", ctrl._tick))
        return collect(wait=wait)
    w.job, w.submit, w.collect = slow_job, submitted, collected
    try:
        t = np.arange(0, 0.5, 0.002)
        base = p.base.evaluate(t)
        for i, ti in enumerate(t):
            ctrl.observe(ti, base.pose[i])
            ctrl.control_tick(ti, wait=True)
            for _ in range(2):
                ctrl.setpoint_tick()
    finally:
        ctrl.close()
    first = calls.index(("collect", calls[0][1]))    # the cold start's, at its own tick
    later = calls[first + 1:]
    assert len(later) > 20 and w.waited[0] > 0.1      # the plans were waited for
    assert {tick % 10 for what, tick in later if what == "collect"} == {9}
    assert {tick % 10 for what, tick in later if what == "submit"} == {0}


# --------------------------------------------------------------------------- serve

def test_the_hand_over_after_the_setpoints_gives_the_same_run(kin):
    """With ``slack`` the MPC's hand-over that a period's setpoints do not need (the
    next job sent, the plan due at the next MPC tick taken) runs after them
    (``handover``): every submit and collect after a cold start falls after its
    period's setpoints, the setpoints are those of the hand-over inside the tick bit
    for bit, and the hand-over's time is the record's ``after_s``."""
    p = model_scale(0.6)
    t = np.arange(0, 0.6, 0.002)
    base = p.base.evaluate(t)

    def run(slack):
        ctrl = C.CausalController(kin, lambda t: hold_reference(t, p.reference_pose),
                                  make_predictor(p.controller), rate_hz=500.0,
                                  mpc_rate_hz=50.0, setpoint_rate_hz=1000.0,
                                  options=p.planner, threaded=False)
        w = ctrl.worker
        submit, collect = w.submit, w.collect
        log = []
        w.submit = lambda *a: (log.append("submit"), submit(*a))[1]
        w.collect = lambda wait=True: (log.append("collect"), collect(wait=wait))[1]
        out = []
        try:
            for i, ti in enumerate(t):
                ctrl.observe(ti, base.pose[i])
                log.append("tick")
                ctrl.control_tick(ti, wait=True, slack=slack)
                for _ in range(2):
                    out.append(ctrl.setpoint_tick().length.copy())
                log.append("setpoints")
                if slack:
                    ctrl.handover()
        finally:
            ctrl.close()
        return np.array(out), log, ctrl
    inside, log_in, _ = run(False)
    after, log_after, ctrl = run(True)
    assert np.array_equal(inside, after)
    # the cold start's job and plan stay in their tick (the legs wait for it); after
    # it, every hand-over comes between a period's setpoints and the next tick
    first = log_after.index("setpoints", log_after.index("collect"))
    later = log_after[first:]
    moved = [i for i, x in enumerate(later) if x in ("submit", "collect")]
    assert len(moved) > 40
    assert all(later[i - 1] in ("setpoints", "submit", "collect") for i in moved)
    # in the tick without slack: some hand-over falls between a tick and its setpoints
    k = log_in.index("setpoints")
    assert any(log_in[i - 1] == "tick" and x in ("submit", "collect")
               for i, x in enumerate(log_in[k:], k))
    # inline, the job's own time is the MPC's share, not the hand-over's
    recs = ctrl.records
    assert sum(r.after_s > 0 for r in recs) > 40
    assert max(r.after_s for r in recs) < 0.02


def test_the_next_ticks_targets_made_in_the_slack_give_the_same_run(kin, monkeypatch):
    """``handover(prepare=t)`` makes tick t's targets and their own checks in the slack
    before it (:meth:`.targets.TickTargets._prepare`): the setpoints are those of the
    ticks that make them themselves bit for bit, the ticks take what was prepared (they
    make no target of their own on the estimate), and a tick whose time or plan is not
    the prepared one makes its own."""
    p = model_scale(0.6)
    t = np.arange(0, 0.6, 0.002)
    base = p.base.evaluate(t)
    made = {"tick": 0}
    aims = C.CausalController._aims

    def run(prepare, shift=0.0):
        ctrl = controller_500(kin, p)
        made["tick"] = 0
        in_tick = {"on": False}

        def counted(self, plan, ti):
            made["tick"] += in_tick["on"]
            return aims(self, plan, ti)
        monkeypatch.setattr(C.CausalController, "_aims", counted)
        fast = ctrl.fast_tick

        def fast_tick(ti):
            in_tick["on"] = True
            try:
                return fast(ti)
            finally:
                in_tick["on"] = False
        ctrl.fast_tick = fast_tick
        out = slack_loop(ctrl, t, base, prepare, shift)
        reasons = [r.reason for r in ctrl.records]
        return out, reasons, made["tick"], ctrl
    own, why_own, n_own, _ = run(False)
    slack, why_slack, n_slack, ctrl = run(True)
    np.testing.assert_array_equal(own, slack)
    assert why_own == why_slack
    assert any(r for r in why_own)          # the guard refused targets on the way
    assert n_own > 200
    # made in the slack: only the cold start's first tick (its plan taken inside it)
    # and the tick whose plan came with it make their own
    assert n_slack <= 2
    # prepared for other times: every tick makes its own, the same run again
    other, _, n_other, _ = run(True, shift=1e-9)
    np.testing.assert_array_equal(own, other)
    assert n_other == n_own


def test_the_tracking_path_warmed_ahead_of_need_gives_the_same_run(kin, monkeypatch):
    """The controller runs a tracking tick's work on a made-up plan when it is built and
    in each parked period's slack (:func:`.warm.warm_up`): the run is the same bit for
    bit as without it, the warm-up's moves are catch-ups (the path of a cold start's
    first tracking tick), and the guard's state between ticks is put back as it was."""
    from stewart_plan.control import warm
    p = model_scale(0.6)
    t = np.arange(0, 0.6, 0.002)
    base = p.base.evaluate(t)
    calls = {"warm": 0, "intercept": 0}
    intercept = C.LegMover.intercept

    def counted_intercept(self, *a, **k):
        calls["intercept"] += calls["in_warm"]
        return intercept(self, *a, **k)

    def run(warmed):
        calls.update(warm=0, intercept=0, in_warm=0)

        def counted_warm(ctrl, passes, bind=False):
            calls["warm"] += 1
            calls["in_warm"] = 1
            try:        # (not warmed: the kernels bound alone, as before warming)
                warm.warm_up(ctrl, passes if warmed else 0, bind)
            finally:
                calls["in_warm"] = 0
        monkeypatch.setattr(C, "warm_up", counted_warm)
        monkeypatch.setattr(C.LegMover, "intercept", counted_intercept)
        ctrl = controller_500(kin, p)
        out = slack_loop(ctrl, t, base)
        return out, [r.reason for r in ctrl.records], dict(calls)
    cold, why_cold, _ = run(False)
    warmed, why_warmed, n = run(True)
    np.testing.assert_array_equal(cold, warmed)
    assert why_cold == why_warmed
    assert any(why_cold)                    # the guard refused targets on the way
    assert n["warm"] >= 2                   # built, and a parked period at least
    assert n["intercept"] > 0               # its moves caught up
    # what the guard keeps between ticks, as it was
    ctrl = controller_500(kin, p)
    try:
        kept = (np.array(p.reference_pose), (np.zeros((2, 6)),) * 3, ("plan", 0.0, {}))
        ctrl._rel_last, ctrl._cand_samples, ctrl._prepared = kept
        warm.warm_up(ctrl, 1)
        now = (ctrl._rel_last, ctrl._cand_samples, ctrl._prepared)
        assert all(a is b for a, b in zip(now, kept))
    finally:
        ctrl.close()


def test_serve_keeps_its_setpoint_rate_over_loopback(tmp_path, kin):
    """200 Hz setpoints, control at 100 Hz, the MPC at 50 Hz on its thread, 2 s of a
    50 Hz MRU over loopback UDP: the stream keeps its rate (the setpoints sent, one per
    period, within a fifth of the count the duration holds) and every limit.  With serve's
    real-time set-up (its default), which keeps the rate on a loaded machine: at normal
    priority beside a dozen busy processes on two cores it sent a third of them, a
    measure of the machine's scheduler, not of serve."""
    p = model_scale(30.0, rate_hz=100.0, mpc_rate_hz=50.0)
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    th, port, result = start_serve(p, sink.getsockname(), rate_hz=200, duration=2.5,
                                   kin=kin, ready_s=60, realtime="auto")
    t0, first_sent = send_mru_csv(p, port, 2.3)
    th.join(60)
    assert not th.is_alive()
    rep = result["rep"]
    sent = rep["counts"]["sent"]
    span = t0 + 2.5 - first_sent                     # from the first sample to the end
    # (a loaded machine's scheduler delays some ticks: the loop does not burst to catch
    # up, so a late tick is a setpoint fewer)
    assert sent >= 0.8 * span * 200, (sent, span, rep["deadlines"])
    assert rep["feasible"], rep["violations"][:3]
    assert rep["controller"]["ticks"]["track"] > 50
    sink.close()

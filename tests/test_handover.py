"""The MPC's hand-over as flat buffers: plans and jobs arrive as they were sent, bit for
bit, through the MPC's process too; what does not fit the layout travels pickled."""
import multiprocessing
import pickle

import numpy as np
import pytest

from stewart_plan.control.handover import (HANDOVER, job_bytes, job_from_bytes, plan_bytes,
                                           plan_from_bytes)
from stewart_plan.control.legs import LegState
from stewart_plan.control.mpc_worker import MPCWorker, Plan


def _plan(rng, planned=True, headroom=None, reason="", counts=None, n_base=23):
    return Plan(start=1.234567, dt=0.02, dev=rng.normal(size=(4, 18)), base_dt=0.002,
                base_pose=rng.normal(size=(n_base, 6)), base_rate=rng.normal(size=(n_base, 6)),
                base_acc=rng.normal(size=(n_base, 6)), ok=True,
                planned_base=tuple(rng.normal(size=(n_base, 6)) for _ in range(3))
                if planned else None, mpc_s=0.00312, predict_s=0.0011, total_s=0.0049,
                reason=reason, counts={"qp_fail": 2, "reanchor": 1} if counts is None
                else counts, headroom=headroom)


def _same_plan(a: Plan, b: Plan) -> None:
    for name in ("start", "dt", "base_dt", "ok", "mpc_s", "predict_s", "total_s", "reason",
                 "counts", "headroom"):
        assert getattr(a, name) == getattr(b, name), name
    for name in ("dev", "base_pose", "base_rate", "base_acc"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert (a.planned_base is None) == (b.planned_base is None)
    for x, y in zip(a.planned_base or (), b.planned_base or ()):
        np.testing.assert_array_equal(x, y)
    # the same deviation and base along the plan (the fast loop's reads)
    taus = np.array([0.0013, 0.0517])
    np.testing.assert_array_equal(a.deviations(taus), b.deviations(taus))
    for x, y in zip(a.bases(taus, True), b.bases(taus, True)):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("planned,headroom", [(True, None), (False, 0.731), (True, 0.0)])
def test_a_plan_round_trips_bit_for_bit(rng, planned, headroom):
    a = _plan(rng, planned, headroom)
    data = plan_bytes(a)
    assert data is not None and len(data) < len(pickle.dumps(a))
    _same_plan(a, plan_from_bytes(data))


def test_what_does_not_fit_the_layout_is_left_to_pickle(rng):
    assert plan_bytes(_plan(rng, reason="error: ValueError")) is None
    assert plan_bytes(_plan(rng, counts={"qp_fail": 0, "reanchor": 0, "other": 1})) is None
    bad = _plan(rng)
    bad.base_rate = bad.base_rate.astype(np.float32)
    assert plan_bytes(bad) is None
    legs = LegState(np.ones(6), np.zeros(6), np.zeros(6))
    assert job_bytes(0.5, np.zeros((3, 7)), legs, False, object(), False) is None
    assert job_bytes(0.5, np.zeros((3, 6)), legs, False, None, False) is None


def test_a_job_round_trips_bit_for_bit(rng):
    legs = LegState(*rng.normal(size=(3, 6)))
    samples = rng.normal(size=(9, 7))
    for reanchor, now in ((False, False), (True, True)):
        t, s, lg, re_, pred, nw = job_from_bytes(
            job_bytes(0.1 + 0.2, samples, legs, reanchor, None, now))
        assert t == 0.1 + 0.2 and re_ is reanchor and nw is now and pred is None
        np.testing.assert_array_equal(s, samples)
        for name in ("length", "velocity", "acceleration"):
            np.testing.assert_array_equal(getattr(lg, name), getattr(legs, name))
    empty = job_from_bytes(job_bytes(0.0, np.zeros((0, 7)), legs, False, None))
    assert empty[1].shape == (0, 7)


def _job(t, samples, legs, reanchor, predictor, now):
    """A job whose plan is made of its arguments (and, for t < 0, one that fails)."""
    if t < 0:
        raise ValueError("negative tick")
    rng = np.random.default_rng(int(samples.shape[0]))
    p = _plan(rng, planned=not reanchor, headroom=float(legs.length[0]),
              n_base=max(23, samples.shape[0]),
              reason="error: ValueError" if samples.shape[0] == 3 else "")
    p.start = t
    return p


def test_the_mpc_process_hands_plans_over_packed_and_pickled_alike(rng):
    """Through the process, packed (a plain job) or pickled (a predictor handed over, a
    plan with a reason), each plan is the one the job made inline; an error still
    reaches the caller."""
    legs = LegState(*rng.normal(size=(3, 6)))
    w = MPCWorker(_job, process=True, codec=HANDOVER)
    try:
        for t, n, reanchor, pred in ((0.25, 5, False, None), (0.5, 7, True, None),
                                     (0.75, 3, False, {"a predictor": 1})):
            args = (t, rng.normal(size=(n, 7)), legs, reanchor, pred, False)
            w.submit(*args)
            _same_plan(w.collect(wait=True), _job(*args))
        w.submit(-1.0, np.zeros((1, 7)), legs, False, None, False)
        with pytest.raises(ValueError, match="negative tick"):
            w.collect(wait=True)
    finally:
        w.close()
    assert not [p for p in multiprocessing.active_children() if p.name == "stewart-plan-mpc"]


def test_a_plans_deviation_is_its_knots_cubic(rng):
    """Between knots the deviation is the cubic of the knot before with the interval's
    constant jerk: at the knots it is their rows, at an interval's end the next knot's
    acceleration, and its rate and acceleration are the central differences of its pose
    and rate."""
    p = _plan(rng)
    h, n = p.dt, p.dev.shape[0]
    knots = np.arange(n - 1) * h
    np.testing.assert_allclose(p.deviations(knots), p.dev[:-1], rtol=0, atol=1e-12)
    ends = np.arange(1, n) * h - 1e-7
    np.testing.assert_allclose(p.deviations(ends)[:, 12:18], p.dev[1:, 12:18], atol=1e-4)
    t, e = 0.0317, 1e-5
    lo, mid, hi = p.deviations([t - e, t, t + e])
    np.testing.assert_allclose((hi[0:12] - lo[0:12]) / (2 * e), mid[6:18], rtol=1e-6,
                               atol=1e-6)


def _slow_halves_job(t, samples, legs, reanchor, predictor, now):
    """:func:`_job`, in a process whose pipe writes stall 0.3 s after a lone message
    header (as a writer preempted between the two writes of a long message)."""
    import multiprocessing.connection as mc
    import time
    send = mc.Connection._send
    if not getattr(send, "stalls", False):
        def stalling(self, buf, write=None):
            if write is None:
                send(self, buf)
            else:
                send(self, buf, write)
            if len(buf) == 4:
                time.sleep(0.3)
        stalling.stalls = True
        mc.Connection._send = stalling
    return _job(t, samples, legs, reanchor, predictor, now)


@pytest.mark.parametrize("n_base", [23, 81, 3000])
def test_a_plan_once_ready_is_read_without_waiting(rng, n_base):
    """Once the pipe says a plan is there, reading it does not wait for the MPC's
    process: a plan of 500 Hz's size (81 fast-grid rows, 24 kB: past the pipe's 16 kB,
    which it sends in two writes) arrives whole even when the writer stalls between
    writes (the read, on a non-blocking pipe, finds all of it), and what does not fit
    the shared slot (3000 rows) still arrives, through the pipe, bit for bit."""
    import os
    import time
    from stewart_plan.control import mpc_worker as M
    legs = LegState(*rng.normal(size=(3, 6)))
    w = MPCWorker(_slow_halves_job, process=True, codec=HANDOVER)
    try:
        args = (0.25, rng.normal(size=(n_base, 7)), legs, False, None, False)
        want = _job(*args)
        big = len(plan_bytes(want)) > M.SLOT_BYTES
        w.submit(*args)
        deadline = time.monotonic() + 30
        while not w.ready():
            assert time.monotonic() < deadline
            time.sleep(1e-3)
        if big:
            got = w.collect(wait=True)
        else:
            os.set_blocking(w._conn.fileno(), False)
            got = w.collect(wait=False)
            os.set_blocking(w._conn.fileno(), True)
        _same_plan(want, got)
    finally:
        w.close()

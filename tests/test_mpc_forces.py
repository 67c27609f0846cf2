"""The causal controller under a push limit near the static load: the applied motion's
forces, computed here from the applied setpoints alone, stay within the limit, and
simulate's report counts the payload."""
from __future__ import annotations

import numpy as np
import pytest

from stewart_plan.control.simulate import simulate

from helpers import applied_forces, exact_hold_forces, payload_sea_problem

#: the catch-up from mid-stroke at rest to the tracking state (a time-optimal move at
#: the acceleration limit) loads the legs beyond any limit near the static load: the
#: check starts after it
SETTLED_S = 0.6


def problem(push: float | None = None):
    """The paper platform carrying 40 kg on a 1:10 model-scale sea that exact inversion
    compensates (:func:`helpers.payload_sea_problem`, 6 s)."""
    return payload_sea_problem(push, 6.0)


def exact_peak_push(pr) -> float:
    """The largest leg force exact inversion of the hold needs (N)."""
    return float(exact_hold_forces(pr).max())


@pytest.fixture(scope="module")
def tight():
    """The problem with a push limit at 98 % of exact inversion's peak, and its run."""
    peak = exact_peak_push(problem())
    pr = problem(0.98 * peak)
    return pr, simulate(pr, references=False, threaded=False)


def test_the_applied_forces_keep_a_push_limit_below_exact_inversions_peak(tight):
    pr, res = tight
    t, F = applied_forces(pr, res)
    settled = t >= SETTLED_S
    limit = pr.platform.max_push_force
    assert F[settled].max() <= limit, (F[settled].max(), limit)
    # every tick tracked: no brake (whose decelerations load the legs most), no QP failure
    assert res.ticks.brake == 0 and res.ticks.qp_fail == 0, res.ticks
    # the limit binds: exact inversion needs more than the plan applies
    assert exact_peak_push(pr) > F[settled].max()


def test_simulates_report_counts_the_payload(tight):
    pr, res = tight
    t, F = applied_forces(pr, res)
    m = res.report()["margins"]["push_force"]
    # the report's margin is that of the applied poses on the knot grid (the start-up's
    # catch-up included): the forces there, with the payload, within the differences'
    # accuracy
    knots = np.isin(np.round(t, 9), np.round(res.t, 9))
    independent = pr.platform.max_push_force - F[knots].max()
    assert m["margin"] == pytest.approx(independent, abs=0.02 * pr.platform.max_push_force)
    assert m["margin"] < 0 and res.report()["feasible"] is False


def test_beyond_the_limit_the_controller_tracks_and_gives_way_least():
    """A push limit at 95 % of exact inversion's peak: every tick tracks (a brake's
    decelerations would load the legs most), and the applied forces stay within what
    exact inversion needs."""
    peak = exact_peak_push(problem())
    pr = problem(0.95 * peak)
    res = simulate(pr, references=False, threaded=False)
    assert res.ticks.brake == 0 and res.ticks.qp_fail == 0, res.ticks
    t, F = applied_forces(pr, res)
    assert F[t >= SETTLED_S].max() <= 1.01 * peak, (F[t >= SETTLED_S].max(), peak)

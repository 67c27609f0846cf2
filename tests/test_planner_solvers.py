"""The two planner solvers (SQP on the banded QP, and IPOPT) reach the same optimum."""
import math

import numpy as np
import pytest

from stewart_plan import Kinematics, Platform, motion
from stewart_plan.feasibility import check_poses
from stewart_plan.planner import PlannerOptions, hold_reference, plan_motion


@pytest.fixture(scope="module")
def case():
    kin = Kinematics(Platform.paper())
    t = np.arange(0, 8.0 + 1e-9, 0.01)
    m = motion.RampedIn(motion.Sines((motion.SineComponent("z", 0.1, 6.0),
                                      motion.SineComponent("rx", math.radians(4), 4.0)),
                                     np.zeros(6)), 2.0, np.zeros(6))
    return kin, m.evaluate(t), hold_reference(t, kin.platform.home_pose())


def test_sqp_and_ipopt_agree(case):
    kin, base, ref = case
    a = plan_motion(kin, base, ref, PlannerOptions(solver="sqp"))
    b = plan_motion(kin, base, ref, PlannerOptions(solver="ipopt"))
    assert a.solver.get("solver") == "sqp+bandqp"
    assert "solver" not in b.solver or b.solver["solver"] != "sqp+bandqp"
    for p in (a, b):
        rep = check_poses(kin, p.t, p.upper, p.base, upper_rate=p.upper_rate,
                          upper_acc=p.upper_acc, lower_rate=p.base_rate, lower_acc=p.base_acc)
        assert rep.feasible
    ra = np.sqrt(np.mean(a.residual ** 2, axis=0))
    rb = np.sqrt(np.mean(b.residual ** 2, axis=0))
    # the same optimum: residual RMS within 0.1 % (IPOPT stops at its tolerance)
    assert np.all(np.abs(ra - rb) <= 1e-3 * np.maximum(ra, rb) + 1e-9)
    # and the same plan to 0.1 mm / 0.1 mrad: each solver stops at its own tolerance (the
    # SQP once a limit-keeping iterate's cost has fallen by < 1e-4 of itself over 5
    # iterations; here it ends 1.1e-4 above IPOPT's cost), and along the rows held at
    # their bounds the cost is flat to that level, so where the SQP stops depends on its
    # path: 51 um from IPOPT's plan with QPs to 1e-4 at first, 79 um with 1e-2 or 1e-3
    assert np.max(np.abs(a.upper - b.upper)) < 1e-4

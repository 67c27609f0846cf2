"""Helpers shared by the test modules: independent checks and the problem texts several
files plan.  (Fixtures live in ``conftest.py``; ``fuzz_harness.py`` holds the fuzzers.)"""
from __future__ import annotations

import numpy as np


def check_every_limit(res, kin):
    """Independent of the controller's guard: the applied strokes at the setpoint rate
    against the platform's numbers, and the joints of the FK poses by the IK."""
    p = kin.platform
    sp = res.setpoints
    assert sp.stroke.min() >= -1e-9 and sp.stroke.max() <= p.stroke + 1e-9
    assert np.abs(sp.velocity).max() <= p.max_speed * (1 + 1e-9)
    assert np.abs(sp.acceleration).max() <= p.max_accel * (1 + 1e-9)
    jerk = np.diff(sp.acceleration, axis=0) / np.diff(sp.t)[:, None]
    assert np.abs(jerk).max() <= p.max_jerk * (1 + 1e-6)
    st = kin.legs(res.upper, res.base)
    assert np.abs(st.psi).max() <= p.psi_limit and np.abs(st.gamma).max() <= p.gamma_limit
    assert res.report["feasible"]

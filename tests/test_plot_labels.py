"""The leg-quantity figures a user reads: every axis that draws data names its quantity
with a unit, a time axis is labelled where its numbers are shown, and the limits of the
platform are drawn as lines at their values."""
from __future__ import annotations

import re

import numpy as np
import pytest

from stewart_plan import Kinematics, Platform
from stewart_plan.feasibility import check_poses
from stewart_plan.plots import legs as plots_legs


@pytest.fixture(scope="module")
def figures(tmp_path_factory):
    platform = Platform.paper()
    kin = Kinematics(platform)
    t = np.arange(0.0, 2.0 + 1e-9, 0.01)
    upper = np.zeros((t.size, 6))
    upper[:, 2] = platform.home_pose()[2] + 0.03 * np.sin(2 * np.pi * t / 2.0)
    upper[:, 3] = np.radians(3.0) * np.sin(2 * np.pi * t / 3.0)
    report = check_poses(kin, t, upper, np.zeros((t.size, 6)))
    captured = {}
    real = plots_legs.savefig_atomic

    def keep(fig, path, **kw):
        captured[path.name] = fig
        return real(fig, path, **kw)

    mp = pytest.MonkeyPatch()
    mp.setattr(plots_legs, "savefig_atomic", keep)
    try:
        plots_legs.plot_leg_quantities(report, tmp_path_factory.mktemp("plots"))
    finally:
        mp.undo()
    return platform, captured


def test_every_axis_names_its_quantity_with_a_unit(figures):
    _, figs = figures
    assert {"leg_strokes.png", "leg_speeds.png", "leg_forces.png", "leg_power.png",
            "joint_angles.png", "conditioning.png"} <= set(figs)
    for name, fig in figs.items():
        for ax in fig.axes:
            if not ax.lines:
                continue
            assert re.search(r"\[[^\]]+\]", ax.get_ylabel()), (name, ax.get_ylabel())
            spec = ax.get_subplotspec()
            if ax.get_xlabel():
                # a shared time axis is labelled under its last row only, where the
                # numbers are
                assert spec is None or spec.is_last_row(), (name, ax.get_title())
                assert ax.get_xlabel() == "time t [s]"
            else:
                assert spec is not None and not spec.is_last_row(), (name, ax.get_title())


def test_limits_are_drawn_at_their_values(figures):
    platform, figs = figures

    def levels(fig):
        return {round(float(ln.get_ydata()[0]), 6) for ax in fig.axes for ln in ax.lines
                if len(set(np.asarray(ln.get_ydata(), float))) == 1}

    assert {0.0, platform.stroke * 1e3} <= levels(figs["leg_strokes.png"])
    assert {platform.max_speed * 1e3, -platform.max_speed * 1e3} <= levels(figs["leg_speeds.png"])
    assert {platform.max_leg_power, -platform.max_leg_power,
            platform.max_total_power} <= levels(figs["leg_power.png"])

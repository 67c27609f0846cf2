"""Draw docs/tool_point.png: the tip's residual when the plan holds the platform's centre
and when it holds the tip (problems/paper_tool_point_roll.toml).

    python docs/make_tool_point_figure.py [OUT.png]

The base rolls beyond the joint limits, so the platform must give way in rotation.  Both
plans keep every limit; the figure shows the world position of the point 0.4 m above
the upper joint plane minus where it is held, for the plan of the problem as it is
(``[reference] tool_point_m``: the tip held) and for the same problem holding the centre.
Prints the RMS and peak distance of each.
"""
from __future__ import annotations

import sys
import tomllib
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
PROBLEM = HERE.parent / "problems" / "paper_tool_point_roll.toml"


def tip_residuals():
    """(t (K,), {label: tip position - held position (K, 3) m}, tool point (3,) m)."""
    from stewart_plan.pipeline import plan_problem
    from stewart_plan.problem import load_problem, parse_problem
    from stewart_plan.tool_point import tool_residual
    tip = load_problem(PROBLEM)
    data = tomllib.loads(PROBLEM.read_text())
    del data["reference"]["tool_point_m"]           # the same problem, holding the centre
    centre = parse_problem(data, str(PROBLEM))
    c = tip.tool_point
    held = tip.reference().pose
    out = {}
    for label, problem in (("holding the centre", centre), ("holding the tip", tip)):
        plan = plan_problem(problem, with_baseline=False).plan
        out[label] = tool_residual(plan.upper, held, c)[:, :3]
    return plan.t, out, c


def draw(out: str | Path = HERE / "tool_point.png") -> Path:
    from stewart_plan.plots.plan import plot_tool_point_residual
    t, series, c = tip_residuals()
    for label, r in series.items():
        d = np.linalg.norm(r, axis=1) * 1e3
        print(f"{label}: tip RMS {np.sqrt(np.mean(d ** 2)):.3f} mm, peak {d.max():.3f} mm")
    title = ("Base roll 17° beyond the joint limits: the point ({:g}, {:g}, {:g}) m of the "
             "upper platform, world position minus held".format(*c))
    return plot_tool_point_residual(t, series, out, title)


if __name__ == "__main__":
    print(draw(*sys.argv[1:2]))

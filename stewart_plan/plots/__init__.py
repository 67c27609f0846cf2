"""Figures (PNG, matplotlib Agg, written atomically).

* :mod:`stewart_plan.plots.legs` — a motion's leg quantities over time with the limits
  drawn (the paper's Figs. 16–19).
"""

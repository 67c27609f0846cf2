"""Figures of ``stewart-plan simulate``: residual against time for the causal
controller, the clairvoyant plan and the reactive baseline, with the spec band; the
applied legs with their limits."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..files import POSE_DOFS
from ..geometry import DEG
from . import savefig_atomic

_SCALE = np.array([1e3] * 3 + [1 / DEG] * 3)


def plot_simulation(res, out) -> dict[str, Path]:
    """``simulate_residual.png`` and the ``simulate_leg_*.png`` figures; returns paths."""
    from .legs import plot_leg_quantities
    out = Path(out)
    fig = Figure(figsize=(11, 8), layout="constrained")
    axes = fig.subplots(3, 2, sharex=True).T.ravel()
    spec = np.asarray(res.problem.spec) * _SCALE
    series = [("causal", res.t, res.residual)] + \
        [(c.name, c.t, c.residual) for c in res.references]
    for j, ax in enumerate(axes):
        for name, t, r in series:
            ax.plot(t, r[:, j] * _SCALE[j], lw=0.8, label=name)
        if spec[j] > 0:
            ax.axhspan(-spec[j], spec[j], color="tab:green", alpha=0.12, label="spec")
        ax.set_ylabel(f"{POSE_DOFS[j]} [{'mm' if j < 3 else 'deg'}]")
        ax.grid(alpha=0.3)
    axes[2].set_xlabel("t [s]")
    axes[5].set_xlabel("t [s]")
    axes[0].legend(loc="upper right", fontsize=8)
    fig.suptitle("upper pose - reference (residual)")
    files = {"simulate_residual.png": savefig_atomic(fig, out / "simulate_residual.png")}
    for p in plot_leg_quantities(res.check.poses, out, prefix="simulate_"):
        files[Path(p).name] = p
    return files

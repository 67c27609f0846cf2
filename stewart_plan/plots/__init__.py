"""Figures (PNG, matplotlib Agg via the object-oriented API, written atomically).

* :mod:`stewart_plan.plots.legs` — a motion's leg quantities over time with the limits
  drawn (the paper's Figs. 16–19);
* :mod:`stewart_plan.plots.workspace` — vertical range, reachable regions, envelope
  (the paper's Figs. 10–12);
* :mod:`stewart_plan.plots.plan` — base motion, residual vs the baseline, 3-D snapshot.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..files import current_umask


def savefig_atomic(fig: Figure, path: str | os.PathLike, dpi: int = 120) -> Path:
    """Write ``fig`` as PNG to ``path`` via a temporary file in the same folder."""
    path = Path(path)
    FigureCanvasAgg(fig)
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=".tmp", dir=path.parent)
    os.fchmod(fd, 0o666 & ~current_umask())  # mkstemp makes 0600
    os.close(fd)
    try:
        fig.savefig(tmp, format="png", dpi=dpi)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path

"""The ``check`` benchmark (``stewart-plan bench --only check``): checking a long motion
CSV of each kind, with and without the figures, against reading the same file with
``numpy.loadtxt`` in the same run.

The files are written into a temporary folder first (not timed): a pose CSV at 100 Hz
(upper and lower poses, 13 columns, as a deck log with a planned path) and a leg-setpoint
CSV at 1 kHz in the format of ``setpoints.csv`` (19 columns).  Both move every leg well
inside the paper platform's limits, so the check walks every sample and finds nothing:
the time is the reader, the kinematics and the limit checks, not a report of violations.
"""
from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from .geometry import Platform

__all__ = ["write_motion_csv", "check_benchmark"]

#: a full run's rows per file, and the targets (s) of a check and of a check with figures
ROWS = 1_000_000
TARGET_CHECK_S = 10.0
TARGET_PLOTS_S = 30.0


def write_motion_csv(path, kind: str, rows: int, platform: Platform | None = None) -> Path:
    """Write a ``kind`` ("poses" or "setpoints") CSV of ``rows`` samples to ``path``.

    Poses: t at 100 Hz, the upper platform about its home pose (x 20 mm, z 20 mm plus
    the base's 10 mm heave, rx 2 deg) on a base that heaves and rolls (10 mm, 1.5 deg),
    ``%.12g`` as ``plan.csv``.  Setpoints: t at 1 kHz from -2 s, strokes about
    mid-stroke (30 mm, periods 4 s down to 2.7 s, one phase per leg) with their exact
    speeds and accelerations, in ``setpoints.csv``'s columns and number formats."""
    platform = platform or Platform.paper()
    path = Path(path)
    if kind == "poses":
        t = np.arange(rows) * 0.01
        w = 2 * np.pi / 8.0
        base = np.zeros((rows, 6))
        base[:, 2] = 0.01 * np.sin(0.5 * w * t)
        base[:, 3] = np.radians(1.5) * np.sin(0.6 * w * t)
        up = np.tile(platform.home_pose(), (rows, 1))
        up[:, 0] += 0.02 * np.sin(w * t)
        up[:, 2] += 0.02 * np.sin(0.7 * w * t + 0.3) + base[:, 2]
        up[:, 3] += np.radians(2.0) * np.sin(0.9 * w * t)

        def deg(q):
            return np.column_stack([q[:, :3], np.degrees(q[:, 3:])])
        data = np.column_stack([t, deg(up), deg(base)])
        names = ["x_m", "y_m", "z_m", "rx_deg", "ry_deg", "rz_deg"]
        header = ",".join(["t_s"] + names + ["base_" + n for n in names])
        fmt = "%.12g"
    elif kind == "setpoints":
        t = np.arange(rows) * 1e-3 - 2.0
        om = 2 * np.pi * 0.25 * (1 + 0.1 * np.arange(6))
        ph = om * t[:, None] + np.arange(6)
        A = 0.03
        D = platform.stroke / 2 + A * np.sin(ph)
        data = np.column_stack([t, 1e3 * D, 1e3 * A * om * np.cos(ph),
                                -1e3 * A * om ** 2 * np.sin(ph)])
        from .export import csv_header
        header = ",".join(csv_header("mm"))
        fmt = ["%.6f"] + ["%.10g"] * 18
    else:
        raise ValueError(f"kind must be 'poses' or 'setpoints', got {kind!r}")
    np.savetxt(path, data, delimiter=",", fmt=fmt, header=header, comments="")
    return path


def check_benchmark(rows: int = ROWS, kinds=("poses", "setpoints"),
                    plots: bool = True) -> list[dict]:
    """Wall and CPU seconds of checking a ``rows``-sample CSV of each kind.

    ``baseline_s`` is ``numpy.loadtxt`` of the same file (reading alone);
    ``check_s`` is :func:`~stewart_plan.feasibility.check_csv` as the CLI runs it (its
    Kinematics built, the file read strictly, every limit checked);
    ``plots_s`` the same check followed by the leg figures of ``check -o``.  Rows:
    ``kind, rows, columns, baseline_s, check_s, check_cpu_s, ratio_to_loadtxt,
    plots_s, plots_cpu_s, target_s, met, feasible, cores, load_1min``."""
    from .feasibility import check_csv
    from .plots.legs import plot_leg_quantities
    platform = Platform.paper()
    out = []
    with tempfile.TemporaryDirectory() as tmp:
        for kind in kinds:
            f = write_motion_csv(Path(tmp) / f"{kind}.csv", kind, rows, platform)
            load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
            t0 = time.perf_counter()
            base = np.loadtxt(f, delimiter=",", skiprows=1)
            baseline = time.perf_counter() - t0
            c0, t0 = time.process_time(), time.perf_counter()
            rep = check_csv(f, platform)
            check_s, check_cpu = time.perf_counter() - t0, time.process_time() - c0
            row = {"kind": kind, "rows": rows, "columns": base.shape[1], "baseline_s": baseline,
                   "check_s": check_s, "check_cpu_s": check_cpu,
                   "ratio_to_loadtxt": check_s / baseline, "feasible": rep.feasible}
            del rep, base
            if plots:
                figs = Path(tmp) / f"{kind}_plots"
                figs.mkdir()
                c0, t0 = time.process_time(), time.perf_counter()
                plot_leg_quantities(check_csv(f, platform), figs)
                row["plots_s"] = time.perf_counter() - t0
                row["plots_cpu_s"] = time.process_time() - c0
            met = check_s <= TARGET_CHECK_S and (not plots or row["plots_s"] <= TARGET_PLOTS_S)
            row.update({"target_s": f"{TARGET_CHECK_S:g}/{TARGET_PLOTS_S:g}", "met": met,
                        "cores": os.cpu_count(), "load_1min": load})
            f.unlink()
            out.append(row)
    return out

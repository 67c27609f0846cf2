"""Leg quantities of a motion over time, with the limits drawn (paper Figs. 16–19).

:func:`plot_leg_quantities` writes one PNG per quantity: strokes (mm) with 0 and S,
speeds (mm/s), accelerations (mm/s²) and jerks (mm/s³) with ±limit, ψ and γ (deg,
two panels) with ±limit, the spherical-joint tilt under the ``hardware`` model, and
the conditioning of J_U with the singularity guard.  Intervals in which a limit is
violated are shaded.  A long motion is drawn decimated (the min and max of each of
:data:`MAX_POINTS` bins, so every peak stays) and each figure says so.  Figures use the
object-oriented matplotlib API (no pyplot, so no global state and no display needed)
and are written atomically.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure

from ..geometry import DEG
from . import savefig_atomic

__all__ = ["plot_leg_quantities", "decimation_note", "MAX_POINTS"]

TO_DEG = 1 / DEG                # rad -> deg in the plots
_LEG_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")
_LIMIT_STYLE = dict(color="k", linestyle="--", linewidth=1.0)
_SHADE = dict(color="red", alpha=0.12, linewidth=0)
#: above twice this many samples, each leg is drawn as a min/max envelope of this many bins
MAX_POINTS = 4000


def _bin_size(n: int, max_points: int = MAX_POINTS) -> int:
    """Samples per drawn bin: 1 (every sample drawn) up to ``2 max_points`` samples."""
    return 1 if n <= 2 * max_points else int(math.ceil(n / max_points))


def decimation_note(n: int, max_points: int = MAX_POINTS) -> str | None:
    """What the figures of a motion of ``n`` samples say about their decimation, or None
    when every sample is drawn."""
    bs = _bin_size(n, max_points)
    if bs == 1:
        return None
    return (f"decimated for drawing: {n:,} samples as the min and max of every {bs} "
            "(every peak kept)")


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS):
    """Thin a long series for drawing while keeping every peak (min and max per bin)."""
    n = t.size
    bs = _bin_size(n, max_points)
    if bs == 1:
        return t, y
    nb = n // bs
    yy = y[: nb * bs].reshape(nb, bs)
    base = np.arange(nb) * bs
    i_lo = base + np.argmin(yy, axis=1)
    i_hi = base + np.argmax(yy, axis=1)
    idx = np.unique(np.concatenate([i_lo, i_hi, np.arange(nb * bs, n)]))
    return t[idx], y[idx]


def merge_spans(intervals, gap: float = 0.0) -> list[list[float]]:
    """Union of intervals ``[(a, b), ...]``; ones closer than ``gap`` (a drawn band's
    width) join too.  Sorted, as ``[[a, b], ...]``."""
    if len(intervals) == 0:
        return []
    iv = np.asarray(intervals, dtype=float).reshape(-1, 2)
    iv = iv[np.lexsort((iv[:, 1], iv[:, 0]))]
    reach = np.maximum.accumulate(iv[:, 1])
    # a new band where an interval starts beyond every earlier one's end (plus the gap)
    new = np.concatenate([[True], iv[1:, 0] > reach[:-1] + gap])
    first = np.flatnonzero(new)
    last = np.append(first[1:], iv.shape[0]) - 1
    return np.column_stack([iv[first, 0], reach[last]]).tolist()


def _shade(ax, violations, limits, t):
    spans = [(v.t_start_s, v.t_end_s) for v in violations if v.limit in limits]
    if not spans:
        return
    # a violation at a single sample still gets a visible band; bands closer than that
    # width are one band at the figure's resolution (one collection, however many)
    width = 0.002 * (t[-1] - t[0]) if t.size > 1 else 0.0
    verts = []
    for a, b in merge_spans(spans, width):
        if b - a < width:
            a, b = a - width / 2, b + width / 2
        verts.append([(a, 0.0), (a, 1.0), (b, 1.0), (b, 0.0)])
    ax.add_collection(PolyCollection(verts, transform=ax.get_xaxis_transform(), **_SHADE),
                      autolim=False)


def _note(ax, t) -> None:
    """Say in the figure that it is decimated."""
    note = decimation_note(t.size)
    if note:
        ax.text(0.995, 0.01, note, transform=ax.transAxes, ha="right", va="bottom",
                fontsize="x-small", color="0.3")


def _legs(ax, t, y, scale):
    for j in range(y.shape[1]):
        tt, yy = envelope(t, y[:, j] * scale)
        ax.plot(tt, yy, color=_LEG_COLORS[j % 6], linewidth=1.0, label=f"leg {j + 1}")


def _finish(ax, ylabel, title=None):
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)


def _legend(fig, ax, shaded: bool):
    handles, labels = ax.get_legend_handles_labels()
    if shaded:
        from matplotlib.patches import Patch
        handles.append(Patch(**_SHADE))
        labels.append("limit violated")
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), frameon=False,
               fontsize="small")


def _save(fig: Figure, path: Path) -> Path:
    return savefig_atomic(fig, path, dpi=110)


def plot_leg_quantities(report_or_traj, outdir, prefix: str = "", platform=None) -> list[Path]:
    """Write PNG figures of a motion's leg quantities into ``outdir``; returns their paths.

    ``report_or_traj`` is a :class:`~stewart_plan.feasibility.FeasibilityReport`
    (limits and violation shading come with it) or a
    :class:`~stewart_plan.feasibility.LegTrajectory` (then limits are drawn only if
    ``platform`` is given, and nothing is shaded).  File names:
    ``{prefix}leg_strokes.png``, ``leg_speeds.png``, ``leg_accelerations.png``,
    ``leg_jerks.png``, ``joint_angles.png``, ``joint_tilt.png`` (hardware model),
    ``conditioning.png``, ``leg_forces.png`` (push and pull limits), ``leg_power.png``
    (each leg's and the total power, with their limits) — each only when its quantity
    is known.
    """
    if hasattr(report_or_traj, "trajectory"):
        traj = report_or_traj.trajectory
        platform = report_or_traj.platform
        violations = report_or_traj.violations
    else:
        traj = report_or_traj
        violations = ()
    outdir = Path(outdir)
    t = np.asarray(traj.t, float)
    written: list[Path] = []
    src = f" — {Path(report_or_traj.source).name}" if getattr(report_or_traj, "source", None) else ""

    tp = np.asarray(traj.pose_times(), float)   # the times of the pose quantities

    def one(name, q, scale, ylabel, title, limits, lo=None, hi=None, tt=t):
        fig = Figure(figsize=(9, 4.8), layout="constrained")
        ax = fig.subplots()
        _legs(ax, tt, q, scale)
        for v in (lo, hi):
            if v is not None:
                ax.axhline(v, **_LIMIT_STYLE)
        _shade(ax, violations, limits, tt)
        _note(ax, tt)
        _finish(ax, ylabel, title + src)
        shaded = any(v.limit in limits for v in violations)
        _legend(fig, ax, shaded)
        fig.get_layout_engine().set(rect=(0, 0.06, 1, 0.94))
        written.append(_save(fig, outdir / f"{prefix}{name}.png"))

    S = None if platform is None else platform.stroke * 1e3
    one("leg_strokes", traj.stroke, 1e3, "stroke D = l − l_min [mm]",
        "Leg strokes" + ("" if S is None else f" (limits 0 and S = {S:g} mm)"),
        ("stroke_min", "stroke_max"), None if S is None else 0.0, S)
    for name, q, lim, unit, title, key in (
            ("leg_speeds", traj.velocity, "max_speed", "mm/s", "Leg speeds", "speed"),
            ("leg_accelerations", traj.acceleration, "max_accel", "mm/s²",
             "Leg accelerations", "accel"),
            ("leg_jerks", traj.jerk, "max_jerk", "mm/s³", "Leg jerks", "jerk")):
        if q is None:
            continue
        b = None if platform is None else getattr(platform, lim) * 1e3
        sym = {"speed": "leg speed dl/dt", "accel": "leg acceleration d²l/dt²",
               "jerk": "leg jerk d³l/dt³"}[key]
        one(name, q, 1e3, f"{sym} [{unit}]",
            title + ("" if b is None else f" (limit ±{b:g} {unit})"), (key,),
            None if b is None else -b, b)

    if traj.psi is not None and traj.gamma is not None:
        written.append(_save(_joint_angles_figure(tp, traj, platform, violations, src),
                             outdir / f"{prefix}joint_angles.png"))

    if traj.tilt is not None and platform is not None and platform.tilt_limit is not None:
        b = platform.tilt_limit * TO_DEG
        one("joint_tilt", traj.tilt, TO_DEG, "tilt [deg]",
            f"Spherical joint tilt (limit {b:g}°, hardware model)", ("tilt",), None, b,
            tt=tp)

    if traj.conditioning is not None:
        written.append(_save(_conditioning_figure(tp, traj, platform, violations, src),
                             outdir / f"{prefix}conditioning.png"))

    if traj.force is not None:
        push = None if platform is None else platform.max_push_force
        pull = None if platform is None else platform.max_pull_force
        scale, unit = _force_unit(traj.force, push, pull)
        lim = ", ".join(x for x in (
            None if push is None else f"push {push / scale:g} {unit}",
            None if pull is None else f"pull {pull / scale:g} {unit}") if x)
        one("leg_forces", traj.force, 1 / scale, f"actuator force F (push > 0) [{unit}]",
            "Leg forces" + (f" (limits {lim})" if lim else " (no limit set)"),
            ("push_force", "pull_force"), None if pull is None else -pull / scale,
            None if push is None else push / scale, tt=tp)
    if traj.power is not None:
        written.append(_save(_power_figure(tp, traj, platform, violations, src),
                             outdir / f"{prefix}leg_power.png"))
    return written


def _force_unit(q, *limits) -> tuple[float, str]:
    """(SI per drawn unit, unit): N, kN or MN by the largest value drawn."""
    big = max([float(np.max(np.abs(q))) if np.size(q) else 0.0]
              + [v for v in limits if v is not None])
    return (1e6, "MN") if big >= 1e6 else (1e3, "kN") if big >= 1e4 else (1.0, "N")


def _power_figure(t, traj, platform, violations, src: str) -> Figure:
    """Each leg's power F dl/dt with ±max_leg_power, and the total positive power with
    max_total_power."""
    leg_lim = None if platform is None else platform.max_leg_power
    tot_lim = None if platform is None else platform.max_total_power
    total = np.asarray(traj.total_power, float)
    big = max(float(np.max(np.abs(traj.power))), float(np.max(total)),
              *(v for v in (leg_lim, tot_lim) if v is not None))
    scale, unit = (1e6, "MW") if big >= 1e6 else (1e3, "kW") if big >= 1e4 else (1.0, "W")
    fig = Figure(figsize=(9, 7.0), layout="constrained")
    ax, ax2 = fig.subplots(2, 1, sharex=True)
    _legs(ax, t, traj.power, 1 / scale)
    if leg_lim is not None:
        ax.axhline(leg_lim / scale, **_LIMIT_STYLE)
        ax.axhline(-leg_lim / scale, **_LIMIT_STYLE)
    _shade(ax, violations, ("leg_power",), t)
    _finish(ax, f"leg power F·dl/dt [{unit}]", "Leg power" + (
        "" if leg_lim is None else f" (limit ±{leg_lim / scale:g} {unit})") + src)
    ax.set_xlabel("")            # the shared time axis is labelled once, under the total
    tt, yy = envelope(t, total / scale)
    ax2.plot(tt, yy, color="k", linewidth=1.0, label="total of max(F·dl/dt, 0)")
    if tot_lim is not None:
        ax2.axhline(tot_lim / scale, **_LIMIT_STYLE)
    _shade(ax2, violations, ("total_power",), t)
    _note(ax2, t)
    _finish(ax2, f"total power [{unit}]", "Total power drawn" + (
        "" if tot_lim is None else f" (limit {tot_lim / scale:g} {unit})"))
    _legend(fig, ax, any(v.limit in ("leg_power", "total_power") for v in violations))
    fig.get_layout_engine().set(rect=(0, 0.06, 1, 0.94))
    return fig


def _joint_angles_figure(t, traj, platform, violations, src: str) -> Figure:
    """ψ and γ of every leg side by side, with the joint model's limits."""
    fig = Figure(figsize=(12, 4.8), layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    for ax, q, key, sym in ((axes[0], traj.psi, "psi", "ψ"), (axes[1], traj.gamma, "gamma", "γ")):
        _legs(ax, t, q, TO_DEG)
        if platform is not None:
            b = getattr(platform, f"{key}_limit") * TO_DEG
            ax.axhline(b, **_LIMIT_STYLE)
            ax.axhline(-b, **_LIMIT_STYLE)
            title = f"Universal joint {sym} (limit ±{b:g}°, {platform.joint_model} model)"
        else:
            title = f"Universal joint {sym}"
        _shade(ax, violations, (key,), t)
        _note(ax, t)
        _finish(ax, f"{sym} [deg]", title)
    axes[1].tick_params(labelleft=True)
    _legend(fig, axes[0], any(v.limit in ("psi", "gamma") for v in violations))
    if src:
        fig.suptitle(src.lstrip(" —"), fontsize="small")
    fig.get_layout_engine().set(rect=(0, 0.06, 1, 0.94))
    return fig


def _conditioning_figure(t, traj, platform, violations, src: str) -> Figure:
    """The conditioning of the upper Jacobian against the singularity guard."""
    fig = Figure(figsize=(9, 4.0), layout="constrained")
    ax = fig.subplots()
    tt, cc = envelope(t, np.asarray(traj.conditioning, float))
    ax.plot(tt, cc, color="tab:blue", linewidth=1.0, label="1 / cond(J_U), scaled")
    if platform is not None:
        ax.axhline(platform.min_conditioning, **_LIMIT_STYLE)
    _shade(ax, violations, ("singularity",), t)
    _note(ax, t)
    _finish(ax, "inverse condition number [1]",
            "Conditioning of the upper Jacobian"
            + ("" if platform is None else f" (guard ≥ {platform.min_conditioning:g})") + src)
    ax.set_ylim(bottom=0)
    _legend(fig, ax, any(v.limit == "singularity" for v in violations))
    fig.get_layout_engine().set(rect=(0, 0.06, 1, 0.94))
    return fig

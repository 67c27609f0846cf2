"""The sweep's tables, summary and figures, from its records.

* ``operability.csv``: one row per record (:data:`RECORD_COLUMNS`);
* ``operability_table.csv``: one row per cell, the mean over its seeds, and the sizing
  per sea state: the largest share of each limit its seeds' motions demand by exact
  inversion (``required_<limit>``) and the limit of the largest (``binds_first``)
  (:data:`CELL_COLUMNS`);
* ``operability.json``: the overall operability (:func:`operability_summary`);
* ``operability_<heading>.png``: within-spec % over Hs x Tp per heading, annotated;
* ``operability_polar.png``: operability per heading, when more than two are swept.

The files are in their units (mm, deg, %) and are computed from the records' JSON
forms (as stored in ``OUT/records``, or :meth:`SweepRecord.to_dict`): the files'
numbers are those of a computation in their units, bit for bit; the typed summary
(:class:`OperabilitySummary`, SI) is read from ``operability.json``'s numbers.

With ``[reference] tool_point_m`` in the problem every record's residual and within-spec
% are the tool point's, and ``operability.json`` names it (``tool_point_m``).

**Cell operability** ``W_c``: the mean over the cell's seeds of the record's
within-spec % (the share of time the top is within ``[spec]`` in every DOF), where a
record that breaks a limit counts as 0 % and records that failed are left out; a cell
whose every record failed has no value (and counts as 0 % below).

**Overall operability** (``operability.json`` -> ``operability_pct``), with a scatter
of probabilities ``p_r`` for rows ``r = (Hs_r, Tp_r)`` (normalised to sum 1):

    O_h = sum_r p_r W(cell_h(r)),   O = (1 / H) sum_h O_h

over the H swept headings (equally likely: ``[sweep] heading_mode = "each"``).  With
``heading_mode = "best"`` the vessel takes the best swept heading in each sea state:
``W_best(i, j) = max_h W(cell_h(i, j))`` and ``O = sum_r p_r W_best(cell(r))`` (the
best heading of each (Hs, Tp) is in ``operability.json`` -> ``best_heading`` and
``operability_best.png``); ``by_heading_pct`` stays the per-heading ``O_h``.  ``cell_h(r)`` is the swept cell at heading
h whose Hs is the smallest swept Hs >= Hs_r (conservative: the next higher sea) and
whose Tp is the swept Tp nearest Tp_r; a row with Hs_r above every swept Hs counts as
0 % (the platform is not known to work there).  Without a scatter every cell is equally
likely: ``O_h`` is the plain mean of ``W_c`` over the cells of heading h.
"""
from __future__ import annotations

import csv
import io
import math
import tomllib
from pathlib import Path

import numpy as np

from ..files import write_json_atomic, write_text_atomic
from .records import DOFS, FAILED, REQUIRED_LIMITS, USAGE_LIMITS, SweepRecord
from .results import OperabilitySummary, summary_report

RECORD_COLUMNS = (["hs_m", "tp_s", "heading_deg", "seed", "status", "within_spec_pct",
                   "feasible"] + [f"rms_{d}" for d in DOFS] + [f"max_{d}" for d in DOFS]
                  + [f"usage_{k}" for k in USAGE_LIMITS]
                  + [f"required_{k}" for k in REQUIRED_LIMITS] + ["binds_first",
                                                                  "solve_time_s"])
#: the sizing columns: per cell the largest share over its seeds (what the actuators
#: must carry in that sea state), and the limit of the largest
_MAXES = [f"required_{k}" for k in REQUIRED_LIMITS]
#: numeric columns averaged per cell
_MEANS = ([f"rms_{d}" for d in DOFS] + [f"max_{d}" for d in DOFS]
          + [f"usage_{k}" for k in USAGE_LIMITS] + ["solve_time_s"])
CELL_COLUMNS = (["hs_m", "tp_s", "heading_deg", "records", "failed", "within_spec_pct",
                 "feasible_pct"] + _MEANS + _MAXES + ["binds_first"])
#: the numbers of a record's JSON form that may be stored as "nan", "inf" or "-inf"
_NUMBERS = ["within_spec_pct"] + _MEANS + _MAXES


def record_form(rec: SweepRecord | dict) -> dict:
    """A record's JSON form, in the files' units: a :class:`SweepRecord`'s
    (:meth:`~SweepRecord.to_dict`) or a stored one (a dict, as ``OUT/records`` holds it:
    the exact numbers) with its non-finite numbers as floats."""
    if isinstance(rec, SweepRecord):
        return rec.to_dict()
    return {**rec, **{k: float(rec[k]) for k in _NUMBERS if isinstance(rec.get(k), str)}}


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return "" if not math.isfinite(float(v)) else f"{float(v):.10g}"
    return str(v)


def _csv_text(columns, rows) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([_cell(r.get(c)) for c in columns])
    return buf.getvalue()


def record_value(rec: dict) -> float:
    """A record's (JSON form, :func:`record_form`) contribution to its cell: within-spec
    %, 0 if it breaks a limit, NaN if it failed."""
    if rec["status"] in FAILED:
        return math.nan
    return float(rec["within_spec_pct"]) if rec["feasible"] else 0.0


def cell_table(sweep, records: list[SweepRecord] | list[dict]) -> list[dict]:
    """One row per cell (sweep order): :data:`CELL_COLUMNS`, in the files' units, from
    the records (:func:`record_form`)."""
    by_cell: dict[tuple, list[dict]] = {}
    for r in map(record_form, records):
        by_cell.setdefault((r["hs_m"], r["tp_s"], r["heading_deg"]), []).append(r)
    rows = []
    for key in sweep.cells():
        rs = by_cell.get(key, [])
        good = [r for r in rs if r["status"] not in FAILED]
        vals = [record_value(r) for r in good]
        row = {"hs_m": key[0], "tp_s": key[1], "heading_deg": key[2], "records": len(rs),
               "failed": len(rs) - len(good),
               "within_spec_pct": float(np.mean(vals)) if vals else math.nan,
               "feasible_pct": 100.0 * float(np.mean([bool(r["feasible"]) for r in good]))
               if good else math.nan}
        for c in _MEANS:
            v = [float(r[c]) for r in good if r[c] is not None and math.isfinite(r[c])]
            row[c] = float(np.mean(v)) if v else math.nan
        top = (-math.inf, None)
        for c in _MAXES:       # the sizing: the record's own demand, failed or not
            v = [float(r[c]) for r in rs if r[c] is not None and math.isfinite(r[c])]
            row[c] = float(np.max(v)) if v else math.nan
            if v and row[c] > top[0]:
                top = (row[c], c[len("required_"):])
        row["binds_first"] = top[1]
        rows.append(row)
    return rows


def grid(sweep, cells: list[dict], heading: float) -> np.ndarray:
    """(len(hs_m), len(tp_s)) cell operability (%) at one heading, NaN where failed."""
    G = np.full((len(sweep.hs_m), len(sweep.tp_s)), math.nan)
    hi = {h: i for i, h in enumerate(sweep.hs_m)}
    ti = {t: j for j, t in enumerate(sweep.tp_s)}
    for c in cells:
        if c["heading_deg"] == heading:
            G[hi[c["hs_m"]], ti[c["tp_s"]]] = c["within_spec_pct"]
    return G


def scatter_cells(sweep) -> list[tuple[int | None, int, float]]:
    """Each scatter row -> (index into sorted swept Hs or None above them, index into
    swept Tp, probability): the assignment of the module docstring."""
    hs = np.array(sweep.hs_m)
    tp = np.array(sweep.tp_s)
    out = []
    for h, t, p in zip(sweep.scatter.hs_m, sweep.scatter.tp_s, sweep.scatter.probability):
        above = np.flatnonzero(hs >= h - 1e-9)
        i = int(above[np.argmin(hs[above])]) if above.size else None
        j = int(np.argmin(np.abs(tp - t)))
        out.append((i, j, float(p)))
    return out


def operability_summary(sweep, cells: list[dict], records: list[SweepRecord] | list[dict]
                        ) -> OperabilitySummary:
    """The typed summary (SI) of :func:`operability_report`."""
    return OperabilitySummary.from_report(operability_report(sweep, cells, records))


def operability_report(sweep, cells: list[dict], records: list[SweepRecord] | list[dict]
                       ) -> dict:
    """``operability.json``, in its units: ``operability_pct`` overall and
    ``by_heading_pct``, the formula, the scatter's coverage and the record counts, from
    the cells (:func:`cell_table`) and the records (:func:`record_form`)."""
    records = [record_form(r) for r in records]
    by_heading = {}
    beyond = failed_p = 0.0      # scatter probability above the sweep / on failed cells
    H = len(sweep.heading_deg)
    for h in sweep.heading_deg:
        G = grid(sweep, cells, h)
        if sweep.scatter is None:
            by_heading[h] = float(np.mean(np.nan_to_num(G, nan=0.0)))
            continue
        o = 0.0
        for i, j, p in scatter_cells(sweep):
            if i is None:
                beyond += p / H
            elif math.isnan(G[i, j]):
                failed_p += p / H
            else:
                o += p * G[i, j]
        by_heading[h] = float(o)
    overall = float(np.mean(list(by_heading.values())))
    heading_mode = getattr(sweep, "heading_mode", "each")
    statuses: dict[str, int] = {}
    for r in records:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    formula = ("O_h = sum_r p_r W(cell_h(r)), O = mean over headings of O_h; W_c = mean "
               "over the cell's seeds of within-spec % (0 when a limit is broken, failed "
               "records left out); cell_h(r): the smallest swept Hs >= Hs_r and the "
               "nearest swept Tp; Hs_r above the sweep counts 0"
               if sweep.scatter is not None else
               "O_h = mean over the cells of heading h of W_c, O = mean over headings; "
               "W_c = mean over the cell's seeds of within-spec % (0 when a limit is "
               "broken, failed records left out; a cell with no result counts 0)")
    best = None
    operability = overall
    if heading_mode == "best":
        best_grid, best = best_heading(sweep, cells)
        operability = _weighted(sweep, best_grid)
        formula = ("O = sum_r p_r W_best(cell(r)), W_best = max over the swept headings "
                   "of W_c (the vessel takes the best heading in each sea state); "
                   if sweep.scatter is not None else
                   "O = mean over the (Hs, Tp) cells of W_best, W_best = max over the "
                   "swept headings of W_c; ") + \
            "W_c = mean over the cell's seeds of within-spec % (0 when a limit is broken)"
    tool = tool_point_of_text(sweep.problem_text)
    return summary_report(
        operability_pct=operability, heading_deg=list(by_heading),
        by_heading_pct=list(by_heading.values()),
        weighted_by="scatter" if sweep.scatter is not None else "none (every cell "
                    "equally likely)",
        formula=formula, mode=sweep.mode, duration_s=sweep.duration_s,
        problem=sweep.problem_path, sweep=sweep.source, hs_m=list(sweep.hs_m),
        tp_s=list(sweep.tp_s), seeds=list(sweep.seeds), records=len(records),
        status_counts=statuses,
        failed=sum(r["status"] in FAILED for r in records), heading_mode=heading_mode,
        amplitudes=getattr(sweep, "amplitudes", "deterministic"),
        # which limit the motion of each sea state demands most of (exact inversion)
        binds_first_cells=_count(c.get("binds_first") for c in cells),
        # the records' residual and within-spec are at this point
        tool_point_m=tool,
        mean_over_headings_pct=overall if best is not None else None,
        best_heading=best,
        scatter=None if sweep.scatter is None else {
            "source": sweep.scatter.source, "rows": int(sweep.scatter.hs_m.size),
            "probability_beyond_sweep": beyond, "probability_failed_cells": failed_p})


def tool_point_of_text(problem_text: str) -> list[float] | None:
    """The problem's ``[reference] tool_point_m`` (m; None without one), from its text
    (checked when the sweep was read)."""
    ref = tomllib.loads(problem_text).get("reference", {})
    tool = ref.get("tool_point_m") if isinstance(ref, dict) else None
    return None if tool is None else [float(v) for v in tool]


def best_heading(sweep, cells: list[dict]) -> tuple[np.ndarray, list[dict]]:
    """(len(hs_m), len(tp_s)) best cell operability (%) over the headings (NaN where every
    heading failed) and one ``operability.json`` ``best_heading`` entry per (Hs, Tp), Tp
    fastest: ``{"hs_m", "tp_s", "heading_deg", "within_spec_pct"}`` (None where every
    heading failed)."""
    stack = np.stack([grid(sweep, cells, h) for h in sweep.heading_deg])
    G = np.full(stack.shape[1:], math.nan)
    rows = []
    for i, hs in enumerate(sweep.hs_m):
        for j, tp in enumerate(sweep.tp_s):
            v = stack[:, i, j]
            k = None if np.all(np.isnan(v)) else int(np.nanargmax(v))
            if k is not None:
                G[i, j] = v[k]
            rows.append({"hs_m": hs, "tp_s": tp,
                         "heading_deg": None if k is None else sweep.heading_deg[k],
                         "within_spec_pct": None if k is None else float(v[k])})
    return G, rows


def _weighted(sweep, G: np.ndarray) -> float:
    """Scatter-weighted (or plain mean) operability of one (Hs, Tp) grid, NaN = 0 %."""
    if sweep.scatter is None:
        return float(np.mean(np.nan_to_num(G, nan=0.0)))
    return float(sum(p * G[i, j] for i, j, p in scatter_cells(sweep)
                     if i is not None and not math.isnan(G[i, j])))


def _count(names) -> dict[str, int]:
    out: dict[str, int] = {}
    for n in names:
        if n is not None:
            out[n] = out.get(n, 0) + 1
    return out


def write_outputs(sweep, records: list[SweepRecord] | list[dict], out, figures: bool = True
                  ) -> tuple[dict[str, Path], OperabilitySummary]:
    """Write the tables, the summary and (``figures``) the PNGs of the records (typed, or
    their stored JSON forms: :func:`record_form`); ({name: path}, the typed summary)."""
    out = Path(out)
    forms = [record_form(r) for r in records]
    cells = cell_table(sweep, forms)
    files = {"operability.csv": out / "operability.csv",
             "operability_table.csv": out / "operability_table.csv",
             "operability.json": out / "operability.json"}
    write_text_atomic(files["operability.csv"], _csv_text(RECORD_COLUMNS, forms))
    write_text_atomic(files["operability_table.csv"], _csv_text(CELL_COLUMNS, cells))
    report = operability_report(sweep, cells, forms)
    write_json_atomic(files["operability.json"], report)
    summary = OperabilitySummary.from_report(report)
    if figures:
        for h in sweep.heading_deg:
            name = f"operability_{h:g}.png"
            files[name] = plot_heatmap(sweep, grid(sweep, cells, h), h, out / name)
        if summary.heading_mode == "best":
            G, rows = best_heading(sweep, cells)
            hd = np.array([math.nan if r["heading_deg"] is None else r["heading_deg"]
                           for r in rows]).reshape(G.shape)
            files["operability_best.png"] = plot_heatmap(sweep, G, None,
                                                         out / "operability_best.png", hd)
        if len(sweep.heading_deg) > 2:
            files["operability_polar.png"] = plot_polar(summary, out / "operability_polar.png")
    return files, summary


# --------------------------------------------------------------------------- figures

def plot_heatmap(sweep, G: np.ndarray, heading: float | None, path,
                 best: np.ndarray | None = None) -> Path:
    """Within-spec % over Hs (rows, rising downwards) x Tp (columns) at one heading (None:
    the best heading of each cell, ``best`` (nh, nt) deg, written under its value), each
    cell annotated, colour scale 0-100 %; a cell with no result is grey "n/a"."""
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    from ..plots import savefig_atomic
    nh, nt = G.shape
    fig = Figure(figsize=(max(5.0, 2.7 + 0.75 * nt), 1.6 + 0.5 * nh), layout="constrained")
    ax = fig.subplots()
    cmap = colormaps["RdYlGn"].with_extremes(bad="0.8")
    im = ax.imshow(np.ma.masked_invalid(G), cmap=cmap, vmin=0.0, vmax=100.0, aspect="auto")
    ax.set_xticks(range(nt), [f"{t:g}" for t in sweep.tp_s])
    ax.set_yticks(range(nh), [f"{h:g}" for h in sweep.hs_m])
    for i in range(nh):
        for j in range(nt):
            v = G[i, j]
            text = "n/a" if math.isnan(v) else f"{v:.0f}" if v >= 99.95 or v < 0.05 \
                else f"{v:.1f}"
            if best is not None and not math.isnan(best[i, j]):
                text += f"\n{best[i, j]:g}°"
            ax.text(j, i, text, ha="center", va="center", fontsize=8,
                    color="black" if math.isnan(v) or 25 <= v <= 85 else "white")
    ax.set_xlabel("peak period Tp [s]")
    ax.set_ylabel("significant wave height Hs [m]")
    where = "best heading" if heading is None else f"heading {heading:g} deg"
    ax.set_title(f"time within spec [%], {where}\n({sweep.mode}, "
                 f"{len(sweep.seeds)} seed{'s' if len(sweep.seeds) > 1 else ''} x "
                 f"{sweep.duration_s:g} s per cell)", fontsize=9)
    fig.colorbar(im, ax=ax, label="time within spec [%]")
    return savefig_atomic(fig, path)


def plot_polar(summary: OperabilitySummary, path) -> Path:
    """Operability (%) against heading on a polar plot: 180 deg (head seas, waves
    travelling aft) at the top, 90 deg (waves travelling to port) on the left."""
    from matplotlib.figure import Figure

    from ..plots import savefig_atomic
    items = sorted(zip(summary.heading_rad, summary.by_heading))
    th = np.array([h for h, _ in items])
    r = 100.0 * np.array([v for _, v in items])
    fig = Figure(figsize=(5.2, 5.2), layout="constrained")
    ax = fig.add_subplot(projection="polar")
    ax.set_theta_zero_location("S")          # 0 deg (following seas) at the bottom
    ax.set_theta_direction(-1)               # 90 deg (to port) on the left
    ax.plot(th, r, "o-", color="tab:blue")
    for t, v in zip(th, r):
        ax.annotate(f"{v:.0f} %", (t, v), textcoords="offset points", xytext=(4, 4),
                    fontsize=8)
    ax.set_ylim(0, 100)
    ax.set_rlabel_position(45)
    ax.set_xlabel("wave heading [deg] (direction of travel; 180 = head seas); radius: "
                  "operability [%]", fontsize=8)
    weighted = "scatter-weighted" if summary.weighted_by == "scatter" else "unweighted"
    ax.set_title(f"operability by heading ({weighted}), overall "
                 f"{100 * summary.operability:.1f} %", fontsize=9)
    return savefig_atomic(fig, path)

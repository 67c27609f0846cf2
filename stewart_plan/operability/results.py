"""The sweep's results, typed: :class:`OperabilitySummary` (``operability.json``),
:class:`SweepFiles` (the files written) and :class:`SweepResult` (what
:func:`~stewart_plan.operability.run.run_sweep` returns).

The results are SI: operability and within-spec figures are shares (0..1), headings in
rad, sea states in m and s.  ``operability.json`` carries percentages and degrees:
:func:`summary_report` is its layout, :meth:`OperabilitySummary.from_report` reads it
and :meth:`OperabilitySummary.to_report` writes it back.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

from .records import SweepRecord
from .sweep import Sweep

__all__ = ["BestHeading", "ScatterCoverage", "OperabilitySummary", "SweepFiles",
           "SweepResult", "summary_report"]


def _deg(rad: float | None) -> float | None:
    return None if rad is None else math.degrees(rad)


def _rad(deg: float | None) -> float | None:
    return None if deg is None else math.radians(deg)


def _pct(share: float | None) -> float | None:
    return None if share is None else share * 100.0


def _share(pct: float | None) -> float | None:
    return None if pct is None else pct / 100.0


@dataclass(frozen=True)
class BestHeading:
    """The best swept heading in one sea state (``heading_mode = "best"``): ``hs_m`` (m),
    ``tp_s`` (s), ``heading_rad`` (rad; the first swept of equals; None when every
    heading failed) and its cell operability ``within_spec`` (0..1; None then)."""

    hs_m: float
    tp_s: float
    heading_rad: float | None
    within_spec: float | None

    @classmethod
    def from_report(cls, d: dict) -> BestHeading:
        """The entry of ``operability.json``'s ``best_heading`` (deg, %)."""
        return cls(hs_m=d["hs_m"], tp_s=d["tp_s"], heading_rad=_rad(d["heading_deg"]),
                   within_spec=_share(d["within_spec_pct"]))

    def to_report(self) -> dict:
        """``{"hs_m", "tp_s", "heading_deg", "within_spec_pct"}`` (deg, %)."""
        return {"hs_m": self.hs_m, "tp_s": self.tp_s, "heading_deg": _deg(self.heading_rad),
                "within_spec_pct": _pct(self.within_spec)}


@dataclass(frozen=True)
class ScatterCoverage:
    """How the scatter meets the sweep: its ``source`` file and ``rows``, the
    probability (0..1) of its rows above every swept Hs (``probability_beyond_sweep``,
    counted 0 %) and on cells whose every record failed (``probability_failed_cells``)."""

    source: str
    rows: int
    probability_beyond_sweep: float
    probability_failed_cells: float

    def to_report(self) -> dict:
        return {"source": self.source, "rows": self.rows,
                "probability_beyond_sweep": self.probability_beyond_sweep,
                "probability_failed_cells": self.probability_failed_cells}


def summary_report(*, operability_pct, heading_deg, by_heading_pct, weighted_by, formula,
                   mode, duration_s, problem, sweep, hs_m, tp_s, seeds, records,
                   status_counts, failed, heading_mode, amplitudes, binds_first_cells,
                   tool_point_m=None, mean_over_headings_pct=None, best_heading=None,
                   scatter=None) -> dict:
    """``operability.json``, its keys in their order, of its numbers in its units (%,
    deg): ``heading_deg`` and ``by_heading_pct`` one per swept heading,
    ``status_counts`` and ``binds_first_cells`` {name: count}, ``best_heading`` the
    entries of :meth:`BestHeading.to_report` and ``scatter`` of
    :meth:`ScatterCoverage.to_report` (None: not written, as ``tool_point_m`` and
    ``mean_over_headings_pct``)."""
    out = {"operability_pct": operability_pct,
           "by_heading_pct": {f"{h:g}": v for h, v in zip(heading_deg, by_heading_pct)},
           "weighted_by": weighted_by, "formula": formula, "mode": mode,
           "duration_s": duration_s, "problem": problem, "sweep": sweep,
           "grid": {"hs_m": list(hs_m), "tp_s": list(tp_s), "heading_deg": list(heading_deg),
                    "seeds": list(seeds)},
           "records": records, "status_counts": dict(status_counts), "failed": failed,
           "heading_mode": heading_mode, "amplitudes": amplitudes,
           "binds_first_cells": dict(binds_first_cells)}
    if tool_point_m is not None:
        out["tool_point_m"] = list(tool_point_m)
    if best_heading is not None:
        out["mean_over_headings_pct"] = mean_over_headings_pct
        out["best_heading"] = list(best_heading)
    if scatter is not None:
        out["scatter"] = dict(scatter)
    return out


@dataclass(frozen=True)
class OperabilitySummary:
    """The overall operability of a sweep (``operability.json``; the formulas are in
    :mod:`stewart_plan.operability.outputs`), SI: shares 0..1, headings in rad.

    ``operability`` overall (with ``heading_mode = "best"``: with the best heading in
    each sea state); ``by_heading`` (H,) the operability at each swept heading
    ``heading_rad`` (H,) rad; ``mean_over_headings`` their mean and ``best_heading`` one
    :class:`BestHeading` per (Hs, Tp) (both None unless ``heading_mode = "best"``);
    ``weighted_by`` and ``formula`` say how it is computed; the sweep's ``mode``,
    ``duration_s`` (s), ``problem`` and ``sweep`` files, grid ``hs_m`` (m), ``tp_s`` (s),
    ``seeds``; ``records``, ``status_counts`` (status, records) and ``failed``;
    ``heading_mode``, ``amplitudes``; ``binds_first_cells`` (limit, cells whose motion
    demands most of it); ``tool_point_m`` (3,) m where the records are measured (None:
    the platform's centre); ``scatter`` its :class:`ScatterCoverage` (None without a
    scatter).
    """

    operability: float
    heading_rad: tuple[float, ...]
    by_heading: tuple[float, ...]
    weighted_by: str
    formula: str
    mode: str
    duration_s: float
    problem: str
    sweep: str | None
    hs_m: tuple[float, ...]
    tp_s: tuple[float, ...]
    seeds: tuple[int, ...]
    records: int
    status_counts: tuple[tuple[str, int], ...]
    failed: int
    heading_mode: str
    amplitudes: str
    binds_first_cells: tuple[tuple[str, int], ...]
    tool_point_m: tuple[float, ...] | None = None
    mean_over_headings: float | None = None
    best_heading: tuple[BestHeading, ...] | None = None
    scatter: ScatterCoverage | None = None

    @classmethod
    def from_report(cls, d: dict) -> OperabilitySummary:
        """The summary of ``operability.json`` (%, deg), in SI."""
        g = d["grid"]
        best = d.get("best_heading")
        sc = d.get("scatter")
        tool = d.get("tool_point_m")
        return cls(
            operability=_share(d["operability_pct"]),
            heading_rad=tuple(_rad(h) for h in g["heading_deg"]),
            by_heading=tuple(_share(v) for v in d["by_heading_pct"].values()),
            weighted_by=d["weighted_by"], formula=d["formula"], mode=d["mode"],
            duration_s=d["duration_s"], problem=d["problem"], sweep=d["sweep"],
            hs_m=tuple(g["hs_m"]), tp_s=tuple(g["tp_s"]), seeds=tuple(g["seeds"]),
            records=d["records"], status_counts=tuple(d["status_counts"].items()),
            failed=d["failed"], heading_mode=d["heading_mode"], amplitudes=d["amplitudes"],
            binds_first_cells=tuple(d["binds_first_cells"].items()),
            tool_point_m=None if tool is None else tuple(tool),
            mean_over_headings=_share(d.get("mean_over_headings_pct")),
            best_heading=None if best is None else tuple(BestHeading.from_report(b)
                                                         for b in best),
            scatter=None if sc is None else ScatterCoverage(**sc))

    def to_report(self) -> dict:
        """``operability.json`` (%, deg) of the SI fields (:func:`summary_report`).  The
        file is written from the records' stored numbers; a converted number of this may
        differ from it in its last bit."""
        return summary_report(
            operability_pct=_pct(self.operability),
            heading_deg=[_deg(h) for h in self.heading_rad],
            by_heading_pct=[_pct(v) for v in self.by_heading], weighted_by=self.weighted_by,
            formula=self.formula, mode=self.mode, duration_s=self.duration_s,
            problem=self.problem, sweep=self.sweep, hs_m=self.hs_m, tp_s=self.tp_s,
            seeds=self.seeds, records=self.records, status_counts=self.status_counts,
            failed=self.failed, heading_mode=self.heading_mode, amplitudes=self.amplitudes,
            binds_first_cells=self.binds_first_cells, tool_point_m=self.tool_point_m,
            mean_over_headings_pct=_pct(self.mean_over_headings),
            best_heading=None if self.best_heading is None else [
                b.to_report() for b in self.best_heading],
            scatter=None if self.scatter is None else self.scatter.to_report())


@dataclass(frozen=True)
class SweepFiles:
    """The output files of a sweep, each its path (None: not written).

    ``operability_csv``, ``operability_table_csv``, ``operability_json`` the tables and
    the summary; ``heatmaps`` one ``operability_<heading>.png`` per swept heading;
    ``best_png`` the best-heading heatmap; ``polar_png`` the polar plot.  Iterating gives
    the file names, :meth:`items` (name, path).
    """

    operability_csv: Path | None = None
    operability_table_csv: Path | None = None
    operability_json: Path | None = None
    heatmaps: tuple[Path, ...] = ()
    best_png: Path | None = None
    polar_png: Path | None = None

    def __iter__(self) -> Iterator[str]:
        return iter([n for n, _ in self.items()])

    def items(self) -> tuple[tuple[str, Path], ...]:
        """(file name, path) of each file written: tables, summary, figures."""
        named = [("operability.csv", self.operability_csv),
                 ("operability_table.csv", self.operability_table_csv),
                 ("operability.json", self.operability_json)]
        named += [(Path(p).name, p) for p in self.heatmaps]
        named += [("operability_best.png", self.best_png),
                  ("operability_polar.png", self.polar_png)]
        return tuple((n, p) for n, p in named if p is not None)

    @classmethod
    def written(cls, files: dict[str, Path]) -> SweepFiles:
        """The files of ``files`` (file name -> path, as the outputs are written)."""
        f = dict(files)
        fixed = {k: f.pop(n, None) for k, n in (
            ("operability_csv", "operability.csv"),
            ("operability_table_csv", "operability_table.csv"),
            ("operability_json", "operability.json"), ("best_png", "operability_best.png"),
            ("polar_png", "operability_polar.png"))}
        return cls(**fixed, heatmaps=tuple(f.values()))


@dataclass(frozen=True)
class SweepResult:
    """A sweep's outcome: the :class:`SweepRecord` of every record in sweep order, how
    many were ``computed`` now and ``reused`` (``--resume``), the ``files`` written and
    the ``summary``."""

    sweep: Sweep
    records: tuple[SweepRecord, ...]
    computed: int
    reused: int
    files: SweepFiles
    summary: OperabilitySummary

    @property
    def failed(self) -> int:
        """Records that failed (:data:`~stewart_plan.operability.records.FAILED`)."""
        return sum(r.failed for r in self.records)

    @property
    def exit_code(self) -> int:
        """0: every record computed; 1: some failed (they are in the outputs)."""
        return 0 if self.failed == 0 else 1

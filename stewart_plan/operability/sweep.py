"""The sweep file (``stewart-plan operability SWEEP.toml``): a ``[sweep]`` table.

::

    [sweep]
    problem = "vessel.toml"      # platform, reference, planner, spec, controller; [base] a sea_state
    hs_m = [0.5, 1.0, 1.5, 2.0]
    tp_s = [6, 8, 10, 12]
    heading_deg = [150, 180]
    seeds = [0, 1, 2]
    duration_s = 120             # per record, model time
    mode = "plan"                # "plan" (offline, clairvoyant) or "simulate" (causal controller)
    scatter = "scatter.csv"      # optional: hs_m,tp_s,probability (or counts)
    amplitudes = "rayleigh"      # the default: a Gaussian sea ("deterministic": fixed amplitudes)
    heading_mode = "each"        # "best": the vessel takes the best heading in each sea state

Every key, its unit and bound are in :data:`SWEEP_KEYS`; the total number of records
(cells x seeds) is at most :data:`MAX_RECORDS`.  Paths are relative to the sweep file.
Unknown keys and bad values raise :class:`StewartInputError` naming the file and key,
like every problem file.  The problem's ``[base]`` must be ``kind = "sea_state"``; each
record overrides its ``hs_m``, ``tp_s``, ``heading_deg``, ``seed``, ``duration_s``
(full-scale sea state, model-scale duration when the problem has a ``scale``) and
``amplitudes`` (``[sweep] amplitudes``, else the problem's, else ``"rayleigh"``); the
record stores these overrides (``base``), so the problem with them is the record.
"""
from __future__ import annotations

import itertools
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import StewartInputError, input_error
from ..files import load_toml, loads_toml, read_numeric_csv, read_text, reject_unknown

#: most records (cells x seeds) one sweep may hold: 20,000 records of 2 minutes are
#: already about two CPU-weeks of planning
MAX_RECORDS = 20_000
#: most values in one list of the grid
MAX_VALUES = {"hs_m": 40, "tp_s": 40, "heading_deg": 72, "seeds": 100}
#: bounds of the values (inclusive unless stated)
HS_RANGE_M = (0.0, 20.0)          # (0, 20]
TP_RANGE_S = (1.0, 30.0)
HEADING_RANGE_DEG = (-360.0, 360.0)
SEED_RANGE = (0, 2 ** 32 - 1)
DURATION_RANGE_S = (0.0, 3600.0)  # (0, 3600]
MODES = ("plan", "simulate")
HEADING_MODES = ("each", "best")
AMPLITUDES = ("rayleigh", "deterministic")

#: [sweep] key -> (unit, default, bound, meaning)
SWEEP_KEYS: dict[str, tuple[str, str, str, str]] = {
    "problem": ("", "(required)", "an existing problem file whose [base] is a sea_state",
                "the problem every record plans: platform, reference, planner, [spec], "
                "[controller]; relative to the sweep file"),
    "hs_m": ("m", "(required)", f"1..{MAX_VALUES['hs_m']} distinct values in (0, 20]",
             "significant wave heights (full scale)"),
    "tp_s": ("s", "(required)", f"1..{MAX_VALUES['tp_s']} distinct values in [1, 30]",
             "spectral peak periods (full scale)"),
    "heading_deg": ("deg", "the problem's heading", f"1..{MAX_VALUES['heading_deg']} distinct "
                    "values in [-360, 360]", "wave headings (direction of travel from the "
                    "bow; 180 head seas)"),
    "seeds": ("", "[0]", f"1..{MAX_VALUES['seeds']} distinct integers in [0, 2^32 - 1]",
              "random-phase seeds: one record per seed in every cell"),
    "duration_s": ("s", "the problem's duration_s", "(0, 3600]",
                   "length of each record (model time, as the problem's [base] duration_s)"),
    "mode": ("", "\"plan\"", "\"plan\" or \"simulate\"",
             "\"plan\": the offline (clairvoyant) plan; \"simulate\": the causal controller "
             "in closed loop (stewart-plan simulate)"),
    "scatter": ("", "(none)", "a CSV hs_m,tp_s,probability (or counts), rows >= 0, sum > 0",
                "occurrence of each sea state; weights the overall operability"),
    "amplitudes": ("", "the problem's [base] amplitudes, else \"rayleigh\"",
                   "\"rayleigh\" or \"deterministic\"",
                   "wave component amplitudes of every record ([base] amplitudes): "
                   "\"rayleigh\", a Gaussian sea, seed to seed as real records differ"),
    "heading_mode": ("", "\"each\"", "\"each\" or \"best\"",
                     "\"each\": operability_pct is the mean over the swept headings "
                     "(each equally likely); \"best\": the vessel takes, in each sea state, "
                     "the swept heading with the highest within-spec %"),
}


@dataclass(frozen=True)
class Scatter:
    """A wave scatter table: (R,) ``hs_m``, ``tp_s`` and ``probability`` (sums to 1)."""

    source: str
    hs_m: np.ndarray
    tp_s: np.ndarray
    probability: np.ndarray
    lines: np.ndarray


@dataclass(frozen=True)
class Sweep:
    """A parsed sweep file.  ``problem_text`` is the problem file's text, sent to the
    workers as plain data (they need not see the file system of the client)."""

    source: str | None
    problem_path: str
    problem_text: str
    hs_m: tuple[float, ...]
    tp_s: tuple[float, ...]
    heading_deg: tuple[float, ...]
    seeds: tuple[int, ...]
    duration_s: float
    mode: str
    scatter: Scatter | None
    amplitudes: str = "rayleigh"
    heading_mode: str = "each"

    @property
    def n_cells(self) -> int:
        return len(self.hs_m) * len(self.tp_s) * len(self.heading_deg)

    @property
    def n_records(self) -> int:
        return self.n_cells * len(self.seeds)

    def cells(self):
        """(hs_m, tp_s, heading_deg) of every cell, heading slowest, then Hs, then Tp."""
        return [(h, t, d) for d, h, t in itertools.product(self.heading_deg, self.hs_m,
                                                           self.tp_s)]

    def records(self) -> list[dict]:
        """The tasks (plain data, :func:`stewart_plan.operability.records.run_record`)."""
        from .records import make_task
        return [make_task(self, hs, tp, hd, seed) for hs, tp, hd in self.cells()
                for seed in self.seeds]


def _number_list(table, key, src, lo, hi, lo_open, integer=False, required=True,
                 default=None):
    label = f"[sweep] {key}"
    if key not in table:
        if required:
            raise input_error("missing (required)", src, key=label)
        return default
    v = table[key]
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        v = [v]
    if not isinstance(v, list) or not v:
        raise input_error(f"expected a non-empty list of numbers, got {v!r}", src, key=label)
    out = []
    for x in v:
        ok_type = isinstance(x, int) if integer else isinstance(x, (int, float))
        if not ok_type or isinstance(x, bool):
            raise input_error(f"expected {'integers' if integer else 'numbers'}, got {x!r}",
                              src, key=label)
        if not math.isfinite(x) or (x <= lo if lo_open else x < lo) or x > hi:
            raise input_error(f"expected values in {'(' if lo_open else '['}{lo:g}, {hi:g}], "
                              f"got {x!r}", src, key=label)
        out.append(int(x) if integer else float(x))
    if len(out) > MAX_VALUES[key]:
        raise input_error(f"at most {MAX_VALUES[key]} values, got {len(out)}", src, key=label)
    if len(set(out)) != len(out):
        dup = next(x for x in out if out.count(x) > 1)
        raise input_error(f"the value {dup:g} is given twice", src, key=label)
    return tuple(out)


def parse_sweep(data: dict, source: str | None) -> Sweep:
    """Build a :class:`Sweep` from parsed TOML (``source`` names the file)."""
    src = source
    reject_unknown(data, ("sweep",), src, "")
    table = data.get("sweep")
    if not isinstance(table, dict):
        raise input_error("expected a [sweep] table", src, key="[sweep]")
    reject_unknown(table, SWEEP_KEYS, src, "sweep")
    base_dir = Path(os.path.dirname(os.path.abspath(src)) if src else os.getcwd())

    if "problem" not in table:
        raise input_error("missing (required): the problem file", src, key="[sweep] problem")
    name = table["problem"]
    if not isinstance(name, str) or not name:
        raise input_error(f"expected a file name, got {name!r}", src, key="[sweep] problem")
    ppath = base_dir / name
    if not ppath.is_file():
        raise input_error(f"problem file '{ppath}' not found", src, key="[sweep] problem")
    problem_text = read_text(ppath, "a problem file (TOML)")
    pdata = load_toml(ppath)                   # malformed TOML: named by its file and line
    base = pdata.get("base", {})
    if not isinstance(base, dict) or base.get("kind") != "sea_state":
        raise input_error("the problem's [base] must be kind = \"sea_state\" (the sweep sets "
                          "its hs_m, tp_s, heading_deg and seed)", src, key="[sweep] problem")

    hs = _number_list(table, "hs_m", src, *HS_RANGE_M, lo_open=True)
    tp = _number_list(table, "tp_s", src, *TP_RANGE_S, lo_open=False)
    hd = _number_list(table, "heading_deg", src, *HEADING_RANGE_DEG, lo_open=False,
                      required=False, default=None)
    seeds = _number_list(table, "seeds", src, *SEED_RANGE, lo_open=False, integer=True,
                         required=False, default=(0,))
    if "duration_s" in table:
        d = table["duration_s"]
        if not isinstance(d, (int, float)) or isinstance(d, bool) or not math.isfinite(d) \
                or not DURATION_RANGE_S[0] < d <= DURATION_RANGE_S[1]:
            raise input_error(f"expected a duration in (0, 3600] s, got {d!r}", src,
                              key="[sweep] duration_s")
        duration = float(d)
    else:
        duration = None
    mode = table.get("mode", "plan")
    if mode not in MODES:
        raise input_error(f"{mode!r} is not one of: {', '.join(MODES)}", src,
                          key="[sweep] mode")

    amplitudes = table.get("amplitudes", base.get("amplitudes", "rayleigh"))
    if amplitudes not in AMPLITUDES:
        raise input_error(f"{amplitudes!r} is not one of: {', '.join(AMPLITUDES)}", src,
                          key="[sweep] amplitudes")
    heading_mode = table.get("heading_mode", "each")
    if heading_mode not in HEADING_MODES:
        raise input_error(f"{heading_mode!r} is not one of: {', '.join(HEADING_MODES)}", src,
                          key="[sweep] heading_mode")

    # the problem itself, checked once per heading with the sweep's overrides (a heading
    # that the RAO table does not cover is a bad value of this file, not a failed record)
    from ..problem import parse_problem
    problem = None
    for h in (hd or (None,)):
        over = dict(pdata)
        b = dict(base, hs_m=hs[0], tp_s=tp[0], seed=seeds[0], amplitudes=amplitudes)
        if h is not None:
            b["heading_deg"] = h
        if duration is not None:
            b["duration_s"] = duration
        over["base"] = b
        try:
            problem = parse_problem(over, str(ppath))
        except StewartInputError as exc:
            raise input_error(f"{exc}", src, key="[sweep] problem" if h is None
                              else "[sweep] heading_deg") from None
    if hd is None:
        hd = (float(base.get("heading_deg", 150.0)),)
    if duration is None:
        duration = float(problem.duration)
    if duration < 2 * problem.planner.dt:
        raise input_error(f"expected at least two knots ({2 * problem.planner.dt:g} s)", src,
                          key="[sweep] duration_s")
    n = len(hs) * len(tp) * len(hd) * len(seeds)
    if n > MAX_RECORDS:
        raise input_error(f"{n} records (hs_m x tp_s x heading_deg x seeds); at most "
                          f"{MAX_RECORDS}", src, key="[sweep]")
    scatter = None
    if "scatter" in table:
        sname = table["scatter"]
        if not isinstance(sname, str) or not sname:
            raise input_error(f"expected a file name, got {sname!r}", src,
                              key="[sweep] scatter")
        scatter = load_scatter(base_dir / sname)
    return Sweep(source=src, problem_path=str(ppath), problem_text=problem_text,
                 hs_m=hs, tp_s=tp, heading_deg=hd, seeds=seeds, duration_s=duration,
                 mode=mode, scatter=scatter, amplitudes=amplitudes,
                 heading_mode=heading_mode)


def load_sweep(path: str | os.PathLike) -> Sweep:
    """Read and validate a sweep file."""
    return parse_sweep(load_toml(path), str(path))


def loads_sweep(text: str, source: str) -> Sweep:
    """A sweep from TOML text; ``source`` is where relative paths start (a file path)."""
    return parse_sweep(loads_toml(text, source), source)


def load_scatter(path) -> Scatter:
    """A scatter CSV: ``hs_m,tp_s`` and one of ``probability`` or ``counts`` (each row
    >= 0, sum > 0; normalised to sum 1).  ``#`` lines are comments.  A (hs_m, tp_s) pair
    given twice is refused, naming the line."""
    table = read_numeric_csv(path)
    src = str(path)
    for c in ("hs_m", "tp_s"):
        if not table.has(c):
            raise input_error(f"missing column '{c}' (expected hs_m,tp_s,probability or "
                              "hs_m,tp_s,counts)", src, table.header_line)
    kinds = [c for c in ("probability", "counts") if table.has(c)]
    if len(kinds) != 1:
        raise input_error("expected exactly one of the columns 'probability' or 'counts'",
                          src, table.header_line)
    extra = [c for c in table.columns if c not in ("hs_m", "tp_s", kinds[0])]
    if extra:
        raise input_error(f"unknown column '{extra[0]}'", src, table.header_line)
    hs, tp, w = table.column("hs_m"), table.column("tp_s"), table.column(kinds[0])
    for name, v, ok in (("hs_m", hs, hs > 0), ("tp_s", tp, tp > 0), (kinds[0], w, w >= 0)):
        if not ok.all():
            k = int(np.argmin(ok))
            raise input_error(f"column '{name}': expected {'>= 0' if name == kinds[0] else '> 0'}"
                              f", got {v[k]:g}", src, int(table.lines[k]))
    seen = {}
    for k, pair in enumerate(zip(hs.tolist(), tp.tolist())):
        if pair in seen:
            raise input_error(f"hs_m = {pair[0]:g}, tp_s = {pair[1]:g} is already on line "
                              f"{seen[pair]}", src, int(table.lines[k]))
        seen[pair] = int(table.lines[k])
    if not w.sum() > 0:
        raise input_error(f"the '{kinds[0]}' column sums to 0", src, table.header_line)
    return Scatter(source=src, hs_m=hs, tp_s=tp, probability=w / w.sum(),
                   lines=np.asarray(table.lines))

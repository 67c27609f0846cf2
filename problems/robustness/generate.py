"""Write the robustness corpus: seeded problem files (and the CSV logs they read).

Usage::

    python problems/robustness/generate.py OUT_DIR [--seed N] [--quick]

or, from Python (what ``stewart-plan bench --only robustness`` and
``tests/test_robustness.py`` do)::

    write_corpus(folder, seed=0, subset=None) -> list[Path]

Nothing this writes is committed: the cases are written on the fly into ``folder``.
Each file is named ``<family>__<case>.toml`` (``family_of(path)`` gives the family),
and opens with a comment saying what it is.  The families (README.md beside this file):

* ``sea``: 1:10 model-scale JONSWAP sea states over a grid of Hs 0.2-3 m and Tp 5-14 s
  (full scale), every heading 0-180 deg in 45 deg steps, seeded phases; default
  ``[planner]`` options (initial "auto"); 15 s horizons.
* ``log``: recorded-log style 6-DOF multi-sine base motions written as base-CSV logs
  (``t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg``, 100 Hz, with sensor noise) that start
  mid-motion (random phases: nonzero rates at t = 0), at amplitudes from a fifth of the
  single-DOF compensation envelope to four times it; initial "auto", every fifth "home".
* ``limits``: sea states and logs under tight (50 mm/s, 300 mm/s^2) and loose
  (250 mm/s, 2500 mm/s^2, 50000 mm/s^3) actuator limits.
* ``receding``: sea states and logs planned in receding-horizon windows
  (``horizon_s`` 4-5 s, ``step_s`` 2-2.5 s), several starting out of reach.
* ``long``: 120 s horizons (12,001 knots), one of them in receding-horizon windows.
* ``random``: 200 seeded random problems of the kinds a user writes: sines or sea
  states at random sizes, actuator limits, tolerance specs, starts and horizons (to the
  millisecond, so most are not a whole number of knots), each also smoothed into
  setpoints with homing and parking (:func:`stewart_plan.robustness.run_case`).

The same ``seed`` gives the same files, byte for byte.  ``subset="quick"`` is a fast
subset (12 cases, 3-8 s horizons, every family); ``subset`` may also be a collection
of family names or case names (file stems) of the full corpus.
"""
from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

FAMILIES = ("sea", "log", "limits", "receding", "long", "random")
#: problems of the ``random`` family (the quick subset has RANDOM_QUICK, on shorter horizons)
RANDOM_CASES = 200
RANDOM_QUICK = 2
DOFS = ("x", "y", "z", "rx", "ry", "rz")
SCALE = 10.0                       # Froude scale of the sea states (1:10)
LOG_RATE_HZ = 100.0
LOG_LEAD_S = 1.0                   # log time before t = 0 (and after the horizon): the
#                                    smoothing spline's derivatives are one-sided at a
#                                    log's ends, so the problem skips this much
#: the single-DOF compensation envelope of the paper's platform (mm, deg) is computed
#: once per process by :func:`envelope` (what ``stewart-plan workspace --json`` prints)
_ENVELOPE: dict | None = None

TIGHT = {"max_speed_mm_s": 50.0, "max_accel_mm_s2": 300.0}
LOOSE = {"max_speed_mm_s": 250.0, "max_accel_mm_s2": 2500.0, "max_jerk_mm_s3": 50000.0}


@dataclass
class Case:
    """One problem: its file stem, family, TOML tables and an optional base log."""

    family: str
    name: str
    comment: str
    base: dict
    platform: dict = field(default_factory=dict)
    planner: dict = field(default_factory=dict)
    log: np.ndarray | None = None      # (N, 7) t_s, x_m .. z_m, rx_deg .. rz_deg
    spec: dict = field(default_factory=dict)

    @property
    def stem(self) -> str:
        return f"{self.family}__{self.name}"


def envelope() -> dict[str, float]:
    """Single-DOF compensation envelope of the paper's platform, the smaller of the two
    signs: ``{dof: amplitude}`` in mm (x, y, z) and deg (rx, ry, rz)."""
    global _ENVELOPE
    if _ENVELOPE is None:
        from stewart_plan import Kinematics, Platform
        from stewart_plan.workspace import compensation_envelope
        env = compensation_envelope(Kinematics(Platform.paper()))
        _ENVELOPE = {d: min(env[d]["+"], env[d]["-"]) for d in DOFS}
    return dict(_ENVELOPE)


def family_of(path) -> str:
    """The family of a corpus file (its name's part before ``__``)."""
    return Path(path).stem.split("__", 1)[0]


# --------------------------------------------------------------------------- base motions

def _sea(hs: float, tp: float, heading: float, seed: int, duration: float) -> dict:
    return {"kind": "sea_state", "hs_m": hs, "tp_s": tp, "heading_deg": heading,
            "scale": SCALE, "seed": int(seed), "duration_s": duration}


def multisine_log(rng: np.random.Generator, level: float, duration: float) -> np.ndarray:
    """A recorded-log style 6-DOF base motion, (N, 7): ``t_s``, x, y, z (m), rx, ry, rz
    (deg) at 100 Hz over ``-LOG_LEAD_S .. duration + LOG_LEAD_S`` (times from 0).

    Two sines per DOF with random phases (so the base moves at t = 0), model-scale
    periods 1.6-8 s, a slow drift, and sensor noise (0.05 mm, 0.005 deg).  ``level`` is
    the motion's size against the single-DOF envelope: the DOFs share it (random
    weights summing to 1), sum_dof amplitude_dof / envelope_dof = level, so at
    level < 1 the motion is inside a conservative (linear) estimate of the 6-DOF
    envelope and at level 4 far beyond it in every direction.
    """
    env = envelope()
    t = np.arange(0.0, duration + 2 * LOG_LEAD_S + 1e-9, 1.0 / LOG_RATE_HZ)
    share = rng.dirichlet(np.full(6, 2.0))
    out = np.empty((t.size, 7))
    out[:, 0] = t
    for j, dof in enumerate(DOFS):
        amp = level * share[j] * env[dof]            # mm or deg
        split = rng.uniform(0.55, 0.85)
        q = np.zeros_like(t)
        for a, period in ((amp * split, rng.uniform(2.5, 8.0)),
                          (amp * (1 - split), rng.uniform(1.6, 3.0))):
            q += a * np.sin(2 * np.pi * t / period + rng.uniform(0, 2 * np.pi))
        q += 0.02 * amp * np.sin(2 * np.pi * t / 60.0 + rng.uniform(0, 2 * np.pi))
        q += rng.normal(0.0, 0.05 if j < 3 else 0.005, t.size)
        out[:, 1 + j] = q * 1e-3 if j < 3 else q
    return out


def _log_base(file: str, duration: float) -> dict:
    return {"kind": "csv", "file": file, "time_offset_s": LOG_LEAD_S, "duration_s": duration,
            "cutoff_hz": 5.0}


# --------------------------------------------------------------------------- the corpus

def _cases(seed: int, quick: bool) -> list[Case]:
    rng = np.random.default_rng(seed)
    seeds = lambda: int(rng.integers(1, 10_000))  # noqa: E731
    cases: list[Case] = []

    def sea_case(family, name, hs, tp, heading, dur, platform=None, planner=None, note=""):
        cases.append(Case(family, name,
                          f"1:10 sea state Hs {hs:g} m, Tp {tp:g} s, heading {heading:g} deg"
                          f"{note}", _sea(hs, tp, heading, seeds(), dur),
                          dict(platform or {}), dict(planner or {})))

    def log_case(family, name, level, dur, platform=None, planner=None, note=""):
        data = multisine_log(rng, level, dur)
        cases.append(Case(family, name,
                          f"6-DOF multi-sine log at {level:g}x the single-DOF envelope, "
                          f"moving at t = 0{note}", _log_base(f"{family}__{name}.csv", dur),
                          dict(platform or {}), dict(planner or {}), log=data))

    if quick:
        sea_case("sea", "hs0.4_tp9_h135", 0.4, 9.0, 135.0, 5.0)
        sea_case("sea", "hs2_tp9_h90", 2.0, 9.0, 90.0, 5.0)
        sea_case("sea", "hs3_tp5_h180", 3.0, 5.0, 180.0, 5.0)
        log_case("log", "level0.5_auto", 0.5, 5.0)
        log_case("log", "level2.5_home", 2.5, 5.0, planner={"initial": "home"})
        sea_case("limits", "tight_sea_hs1", 1.0, 8.0, 45.0, 5.0, platform=TIGHT)
        log_case("limits", "loose_log_level1.5", 1.5, 5.0, platform=LOOSE)
        sea_case("receding", "sea_hs2_h2.5", 2.0, 10.0, 135.0, 5.0,
                 planner={"horizon_s": 2.5, "step_s": 1.25})
        log_case("receding", "log_level3_h2.5", 3.0, 5.0,
                 planner={"horizon_s": 2.5, "step_s": 1.25})
        sea_case("long", "sea_hs1.4_8s", 1.4, 11.0, 150.0, 8.0)
        return cases + random_cases(seed, RANDOM_QUICK, short=True)

    # (a) sea states: the full Hs x Tp grid, headings in a Latin square over it (each
    # heading meets every Hs and every Tp), then more seeds where it gets hard
    hs_grid = (0.2, 0.5, 0.9, 1.4, 2.0, 3.0)
    tp_grid = (5.0, 7.0, 9.0, 11.0, 14.0)
    headings = (0.0, 45.0, 90.0, 135.0, 180.0)
    for i, hs in enumerate(hs_grid):
        for j, tp in enumerate(tp_grid):
            h = headings[(i + j) % len(headings)]
            sea_case("sea", f"hs{hs:g}_tp{tp:g}_h{h:g}", hs, tp, h, 15.0)
    for k, (hs, tp, h) in enumerate(((0.9, 9.0, 135.0), (1.4, 12.8, 100.0),
                                     (1.4, 9.0, 45.0), (2.0, 11.4, 133.0),
                                     (2.0, 6.0, 90.0), (3.0, 9.0, 165.0),
                                     (0.5, 5.0, 90.0), (1.0, 7.5, 20.0),
                                     (2.5, 13.0, 160.0), (1.7, 8.0, 70.0))):
        sea_case("sea", f"hs{hs:g}_tp{tp:g}_h{h:g}_s{k}", hs, tp, h, 15.0)

    # (b) logs: 6 levels x 5 draws, every fifth from home
    for level in (0.2, 0.5, 0.8, 1.2, 2.0, 4.0):
        for k in range(5):
            home = k == 4
            log_case("log", f"level{level:g}_{k}" + ("_home" if home else ""), level, 15.0,
                     planner={"initial": "home"} if home else None,
                     note=", starting from home" if home else "")

    # (c) limits: the same kinds of motion under tight and loose actuators
    for tag, lim in (("tight", TIGHT), ("loose", LOOSE)):
        note = (f", {tag} actuators ({', '.join(f'{k} = {v:g}' for k, v in lim.items())})")
        for hs, tp, h in ((0.5, 9.0, 135.0), (1.0, 7.0, 90.0), (2.0, 11.0, 45.0),
                          (3.0, 14.0, 180.0)):
            sea_case("limits", f"{tag}_sea_hs{hs:g}_tp{tp:g}_h{h:g}", hs, tp, h, 15.0,
                     platform=lim, note=note)
        for level in (0.3, 0.8, 1.5, 3.0):
            log_case("limits", f"{tag}_log_level{level:g}", level, 15.0, platform=lim,
                     note=note)

    # (d) receding horizon, several starting out of reach
    for k, (hs, tp, h) in enumerate(((0.4, 9.0, 135.0), (0.9, 7.0, 0.0), (1.4, 12.8, 100.0),
                                     (2.0, 9.0, 90.0), (2.5, 11.0, 160.0),
                                     (3.0, 6.0, 45.0))):
        hz, st = (4.0, 2.0) if k % 2 == 0 else (5.0, 2.5)
        sea_case("receding", f"sea_hs{hs:g}_tp{tp:g}_h{h:g}_w{hz:g}", hs, tp, h, 20.0,
                 planner={"horizon_s": hz, "step_s": st},
                 note=f", receding horizon {hz:g} s, step {st:g} s")
    for k, level in enumerate((0.3, 0.8, 1.2, 2.0, 3.0, 4.0)):
        hz, st = (4.0, 2.0) if k % 2 == 0 else (5.0, 2.5)
        planner = {"horizon_s": hz, "step_s": st}
        if k == 3:
            planner["initial"] = "home"
        log_case("receding", f"log_level{level:g}_w{hz:g}" + ("_home" if k == 3 else ""),
                 level, 20.0, planner=planner,
                 note=f", receding horizon {hz:g} s, step {st:g} s"
                      + (", starting from home" if k == 3 else ""))

    # (e) long horizons: 120 s
    sea_case("long", "sea_hs0.6_tp9_h135_120s", 0.6, 9.0, 135.0, 120.0)
    sea_case("long", "sea_hs2_tp10_h90_120s", 2.0, 10.0, 90.0, 120.0)
    sea_case("long", "sea_hs1.4_tp11_h150_120s_w10", 1.4, 11.0, 150.0, 120.0,
             planner={"horizon_s": 10.0, "step_s": 5.0},
             note=", receding horizon 10 s, step 5 s")
    log_case("long", "log_level1.2_120s", 1.2, 120.0)
    return cases + random_cases(seed)


def random_cases(seed: int, n: int = RANDOM_CASES, short: bool = False) -> list[Case]:
    """``n`` random problems of the kinds a user writes (the ``random`` family), drawn
    from their own stream of ``seed`` (the other families' draws do not move).

    Each is, with the probabilities given: a base of 1-3 sines (periods 2.5-10 s, random
    phases, so the base moves at t = 0; together 0.2-2x the single-DOF envelope, shared
    as the logs share it) or a sea state (Hs 0.3-3 m, Tp 5-13 s, any heading, Froude
    scale 8-12), 1/2 each; actuator limits changed from the paper's (speed 80-350 mm/s,
    0.6; acceleration 600-3000 mm/s^2, 0.3; jerk 8000-60000 mm/s^3, 0.4); a tolerance
    spec on some DOFs (0.7); the start "auto" or "home" (3:1); a receding horizon of
    4-6 s (0.15, not with ``short``); a horizon of 5-25 s (``short``: 3-6 s) to the
    millisecond, so most horizons are not a whole number of 10 ms knots.
    """
    rng = np.random.default_rng([seed, 0x5EED])
    env = envelope()
    out = []
    for k in range(n):
        dur = round(float(rng.uniform(3.0, 6.0) if short else rng.uniform(5.0, 25.0)), 3)
        platform = {}
        for key, p, lo, hi in (("max_speed_mm_s", 0.6, 80.0, 350.0),
                               ("max_accel_mm_s2", 0.3, 600.0, 3000.0),
                               ("max_jerk_mm_s3", 0.4, 8000.0, 60000.0)):
            if rng.random() < p:
                platform[key] = round(float(rng.uniform(lo, hi)), 1)
        if rng.random() < 0.5:
            level = float(rng.uniform(0.2, 2.0))
            dofs = list(rng.choice(DOFS, int(rng.integers(1, 4)), replace=False))
            share = rng.dirichlet(np.full(len(dofs), 2.0))
            sines = []
            for d, w in zip(dofs, share):
                unit = "amplitude_mm" if d in ("x", "y", "z") else "amplitude_deg"
                sines.append({"dof": str(d), "period_s": round(float(rng.uniform(2.5, 10.0)), 3),
                              "phase_deg": round(float(rng.uniform(-180.0, 180.0)), 1),
                              unit: round(float(level * w * env[d]), 3)})
            base = {"kind": "sines", "duration_s": dur, "sines": sines}
            what = (f"{len(dofs)} sine(s) on {', '.join(str(d) for d in dofs)} at "
                    f"{level:.2f}x the single-DOF envelope")
        else:
            hs, tp = round(float(rng.uniform(0.3, 3.0)), 2), round(float(rng.uniform(5.0, 13.0)), 2)
            heading = round(float(rng.uniform(0.0, 180.0)), 1)
            base = {"kind": "sea_state", "hs_m": hs, "tp_s": tp, "heading_deg": heading,
                    "scale": round(float(rng.uniform(8.0, 12.0)), 2),
                    "seed": int(rng.integers(1, 1_000_000)), "duration_s": dur}
            what = f"sea state Hs {hs:g} m, Tp {tp:g} s, heading {heading:g} deg"
        spec = {}
        if rng.random() < 0.7:
            for d, lo, hi in (("x_mm", 5, 40), ("y_mm", 5, 40), ("z_mm", 2, 10),
                              ("rx_deg", 0.1, 1.0), ("ry_deg", 0.1, 1.0), ("rz_deg", 0.5, 5.0)):
                if rng.random() < 0.7:
                    spec[d] = round(float(rng.uniform(lo, hi)), 2)
        planner = {"initial": "home" if rng.random() < 0.25 else "auto"}
        if not short and rng.random() < 0.15:
            hz = round(float(rng.uniform(4.0, 6.0)), 1)
            planner.update(horizon_s=hz, step_s=round(hz / 2, 2))
        limits = ", ".join(f"{key} = {v:g}" for key, v in platform.items()) or "paper limits"
        out.append(Case("random", f"r{k:03d}", f"{what}, {dur:g} s, {limits}, start "
                                                f"{planner['initial']}"
                                                + (", receding horizon" if "horizon_s" in planner
                                                   else ""),
                        base, platform, planner, spec=spec))
    return out


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, int):
        return str(v)
    return repr(float(v))


def case_toml(case: Case, seed: int) -> str:
    """The problem file of ``case`` (text)."""
    lines = [f"# robustness corpus (problems/robustness/generate.py, seed {seed}), "
             f"family '{case.family}':", f"# {case.comment}.", "",
             "[problem]", f"name = {_toml_value(case.stem)}",
             f"description = {_toml_value(case.comment)}", ""]
    if case.platform:
        lines += ["[platform]", 'preset = "paper"']
        lines += [f"{k} = {_toml_value(v)}" for k, v in case.platform.items()] + [""]
    lines += ["[base]"] + [f"{k} = {_toml_value(v)}" for k, v in case.base.items()
                           if k != "sines"] + [""]
    for sine in case.base.get("sines", []):
        lines += ["[[base.sines]]"] + [f"{k} = {_toml_value(v)}" for k, v in sine.items()] + [""]
    lines += ["[reference]", 'kind = "hold"', ""]
    if case.spec:
        lines += ["[spec]"] + [f"{k} = {_toml_value(v)}" for k, v in case.spec.items()] + [""]
    lines += ["[planner]", "dt_s = 0.01"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in case.planner.items()]
    return "\n".join(lines) + "\n"


def write_corpus(folder, seed: int = 0, subset=None) -> list[Path]:
    """Write the corpus into ``folder`` (created if needed); returns the TOML paths.

    ``subset``: None (the full corpus, at least 300 cases), ``"quick"`` (the fast
    subset: 12 cases on 3-8 s horizons covering every family), or a collection of
    family names and/or case names (file stems) of the full corpus.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    quick = isinstance(subset, str) and subset == "quick"
    cases = _cases(seed, quick)
    if subset is not None and not quick:
        wanted = {subset} if isinstance(subset, str) else set(subset)
        unknown = wanted - {c.family for c in cases} - {c.stem for c in cases}
        if unknown:
            raise ValueError(f"unknown families or cases: {', '.join(sorted(unknown))}; "
                             f"families are {', '.join(FAMILIES)}")
        cases = [c for c in cases if c.family in wanted or c.stem in wanted]
    return write_cases(folder, cases, seed)


def write_cases(folder, cases: list[Case], seed: int = 0) -> list[Path]:
    """Write ``cases`` (problem files, and their logs) into ``folder`` (created if
    needed); returns the TOML paths.  ``seed`` is named in each file's comment."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for c in cases:
        if c.log is not None:
            np.savetxt(folder / c.base["file"], c.log, delimiter=",",
                       fmt=["%.2f"] + ["%.7f"] * 3 + ["%.6f"] * 3,
                       header="t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg", comments="")
        path = folder / f"{c.stem}.toml"
        path.write_text(case_toml(c, seed), encoding="utf-8")
        paths.append(path)
    return paths


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", help="where to write the problem files and logs")
    ap.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    ap.add_argument("--quick", action="store_true", help="the fast subset only")
    args = ap.parse_args(argv)
    paths = write_corpus(args.folder, seed=args.seed, subset="quick" if args.quick else None)
    counts = {f: sum(family_of(p) == f for p in paths) for f in FAMILIES}
    print(f"wrote {len(paths)} problems to {args.folder}: "
          + ", ".join(f"{f} {n}" for f, n in counts.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())

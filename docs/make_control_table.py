"""The causal controller's quality table of ``docs/controller.md``: on the problems suite's sea
states, the residual RMS of each predictor against `clairvoyant` (the offline plan) and
`reactive` (exact inversion of the delayed measurement, clipped, ruckig), and how the
AR controller degrades with latency and noise.

    python docs/make_control_table.py [--engage [--beyond-seeds 1,...,8]] [--duration S] [--predictors hold,constant_velocity,ar,oracle]
                                      [--latencies-ms 0,20,50,100] [--noise 1:0.05,1:1]
                                      [--settle S] [--write | --check]

Prints a markdown table; ``--write`` puts it into docs/controller.md between
``<!-- control-table:start -->`` and ``<!-- control-table:end -->``, ``--check`` exits 1
when the committed table differs (a run takes several minutes).  Setpoints at 100 Hz keep the runs short; the offline plan
(`clairvoyant`) is computed once per sea state (it knows neither latency nor noise);
`reactive` is recomputed with every latency and noise.  The predictors are compared at
the default latency (20 ms) without noise; the latency and noise rows are for AR, and the
history rows for AR given ``mru_history_s`` of MRU samples from before the start (with
the default model and with 30 lags fitted on 60 s).
"3-D" is the RMS over x, y, z together.  Each cell gives the whole run and, after the
slash, the run from ``--settle`` s on (default 5 s): both causal controllers start with
the legs at mid-stroke, at rest, on a moving base, while the offline plan starts
compensating; and AR predicts like constant_velocity until it has 3 x order lags of
history.
``--engage`` makes the engage and precision table instead (between
``<!-- engage-table:start -->`` and ``<!-- engage-table:end -->``): 30 s per base seed of
both sea states (11-14 within the envelope, ``--beyond-seeds``, default 1-8, beyond
it), ``[spec] z_mm = 2``, the engage time beside the offline plan's own from home, and z
RMS after engage.
"""
from __future__ import annotations

import argparse
import glob
import os
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _rms(t, res, t0, cols):
    """RMS (mm) over the DOFs ``cols`` together of residual (N, 6) m, from time t0 on."""
    m = t >= t0 - 1e-9
    return float(np.sqrt(np.mean(np.sum(res[m][:, cols] ** 2, axis=1)))) * 1e3


#: the engage table's runs: (problem, base seeds); ``--beyond-seeds`` replaces the second's
ENGAGE_SEAS = (("sea_state_model_scale_ok", (11, 12, 13, 14)),
               ("sea_state_beyond_envelope", (1, 2, 3, 4, 5, 6, 7, 8)))


def _seeded(root, name, seed, duration, **planner):
    """The suite problem ``name`` on base seed ``seed``, ``duration`` s, ``[spec] z_mm = 2``
    (``planner`` keys added to its ``[planner]``)."""
    from stewart_plan.files import load_toml
    from stewart_plan.problem import parse_problem
    d = load_toml(os.path.join(root, "problems", f"{name}.toml"))
    d["base"]["seed"] = seed
    d["base"]["duration_s"] = duration
    d["spec"] = {"z_mm": 2.0}
    d.setdefault("planner", {}).update(planner)
    return parse_problem(d, f"{name}.toml")


def engage_table(root, duration, seas=ENGAGE_SEAS) -> str:
    """The engage and precision table: per base seed of each sea state (``duration`` s,
    no noise, 20 ms, ``ar``, 50 Hz, ``[spec] z_mm = 2``), the engage time of the causal
    controller, of ``reactive`` and of the offline plan from home (``initial = "home"``),
    and z RMS from the controller's engage on; a mean row per sea state."""
    from stewart_plan.control.simulate import engage_time
    from stewart_plan.control.simulate import simulate
    from stewart_plan.kinematics import Kinematics
    from stewart_plan.pipeline import plan_problem

    def fmt(x, nd=2):
        return "never" if x is None else f"{x:.{nd}f}"

    rows = ["| seed | engage s: causal | reactive | offline from home: with / without dead band "
            "| causal / offline | "
            "z RMS after engage mm: causal / clairvoyant / reactive | "
            "causal / clairvoyant | causal / reactive | z max after engage mm |",
            "|---|--:|--:|--:|--:|---|--:|--:|--:|"]
    for name, seeds in seas:
        short = "model" if "model" in name else "beyond"
        acc = []
        for seed in seeds:
            pb = _seeded(root, name, seed, duration)
            kin = Kinematics(pb.platform)
            sim = simulate(pb, kin)
            home = _seeded(root, name, seed, duration, initial="home")
            pr = plan_problem(home, kin, with_baseline=False)
            off = engage_time(pr.plan.t, pr.plan.residual, home.spec)
            # the same plan without the spec's dead band (the least spec_margin leaves it
            # a hundredth of the spec): it holds the top on the reference, not in the band
            tight = _seeded(root, name, seed, duration, initial="home", spec_margin=0.99)
            pt = plan_problem(tight, kin, with_baseline=False)
            off_t = engage_time(pt.plan.t, pt.plan.residual, tight.spec)
            refs = {r.name: r for r in sim.references}
            e = sim.engage_s

            def z_after(t, res, e=e):
                m = np.asarray(t) >= (e if e is not None else 0.0) - 1e-9
                return float(np.sqrt(np.mean(np.asarray(res)[m, 2] ** 2))) * 1e3, \
                    float(np.max(np.abs(np.asarray(res)[m, 2]))) * 1e3
            zc, zmax = z_after(sim.t, sim.residual)
            zk = z_after(refs["clairvoyant"].t, refs["clairvoyant"].residual)[0]
            zr = z_after(refs["reactive"].t, refs["reactive"].residual)[0]
            er = engage_time(refs["reactive"].t, refs["reactive"].residual, pb.spec)
            ratio = " / ".join("" if e is None or not o else f"{e / o:.2f}" for o in (off, off_t))
            acc.append((zc, zk, zr))
            rows.append(f"| {short} {seed} | {fmt(e)} | {fmt(er)} | {fmt(off)} / {fmt(off_t)} "
                        f"| {ratio} "
                        f"| {zc:#.3g} / {zk:#.3g} / {zr:#.3g} "
                        f"| {'' if zk < 0.1 else f'{zc / zk:.2f}'} | {zc / zr:.2f} "
                        f"| {zmax:.2f} |")
            print(rows[-1], file=sys.stderr, flush=True)
        zc, zk, zr = (float(np.mean(v)) for v in zip(*acc))
        rows.append(f"| **{short} mean** | | | | | **{zc:#.3g}** / {zk:#.3g} / {zr:#.3g} "
                    f"| {'' if zk < 0.1 else f'{zc / zk:.2f}'} | {zc / zr:.2f} | |")
    return "\n".join(rows) + "\n"


def main(argv) -> int:
    from stewart_plan.control.simulate import simulate
    from stewart_plan.kinematics import Kinematics
    from stewart_plan.problem import load_problem
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--predictors", default="hold,constant_velocity,ar,oracle")
    ap.add_argument("--latencies-ms", default="0,20,50,100")
    ap.add_argument("--noise", default="1:0.05,1:1",
                    help="MRU noise rows (AR, 20 ms): MM:DEG standard deviations, "
                         "translations:rotations")
    ap.add_argument("--history", default="60:8:20,60:30:60",
                    help="AR rows with MRU history from before the start (20 ms, no noise): "
                         "HISTORY_S:ORDER:WINDOW_S, comma separated")
    ap.add_argument("--settle", type=float, default=5.0,
                    help="the second figure of each cell: from this time on, s")
    ap.add_argument("--engage", action="store_true",
                    help="the engage and precision table instead (30 s runs per base seed)")
    ap.add_argument("--beyond-seeds", default=",".join(str(x) for x in ENGAGE_SEAS[1][1]),
                    help="--engage: the base seeds of sea_state_beyond_envelope, comma separated")
    ap.add_argument("--write", action="store_true", help="write the table into docs/controller.md")
    ap.add_argument("--check", action="store_true", help="exit 1 if docs/controller.md differs")
    a = ap.parse_args(argv)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    flags = [f for f, on in (("--write", a.write), ("--check", a.check)) if on]
    if a.engage:
        sys.path.insert(0, os.path.join(root, "docs"))
        from doc_block import publish_block
        seas = (ENGAGE_SEAS[0], (ENGAGE_SEAS[1][0],
                                 tuple(int(x) for x in a.beyond_seeds.split(",") if x)))
        return publish_block(engage_table(root, 30.0, seas), Path(root) / "docs" / "controller.md",
                             "<!-- engage-table:start -->", "<!-- engage-table:end -->",
                             flags, "make_control_table.py --engage")
    rows = ["| sea state | predictor | latency ms | noise mm, deg | MRU history s | z RMS mm | "
            "reactive z RMS mm | clairvoyant z RMS mm | 3-D RMS / clairvoyant | "
            "3-D RMS / reactive | limits kept |",
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for path in sorted(glob.glob(os.path.join(root, "problems", "sea_state_*.toml"))):
        pb = load_problem(path).with_duration(a.duration)
        pb = replace(pb, smoothing=replace(pb.smoothing, rate_hz=100.0))
        kin = Kinematics(pb.platform)
        clair = None
        runs = [(p, 0.02, (0.0, 0.0), {}) for p in a.predictors.split(",")]
        runs += [("ar", float(x) / 1e3, (0.0, 0.0), {}) for x in a.latencies_ms.split(",")
                 if abs(float(x) - 20.0) > 1e-9]
        runs += [("ar", 0.02, tuple(float(v) for v in x.split(":")), {})
                 for x in a.noise.split(",") if x]
        for x in a.history.split(","):
            if x:
                h, order, window = x.split(":")
                runs.append(("ar", 0.02, (0.0, 0.0),
                             {"mru_history_s": float(h), "ar_order": int(order),
                              "ar_window_s": float(window)}))
        for pred, lat, nz, extra in runs:
            c = replace(pb.controller, predictor=pred, latency_s=lat,
                        noise=(nz[0] * 1e-3,) * 3 + (np.radians(nz[1]),) * 3, **extra)
            want = ("reactive",) if clair is not None else ("clairvoyant", "reactive")
            sim = simulate(replace(pb, controller=c), kin, references=want)
            refs = {r.name: (r.t, r.residual) for r in sim.references}
            if clair is None:
                clair = refs["clairvoyant"]
            series = {"causal": (sim.t, sim.residual), "reactive": refs["reactive"],
                      "clairvoyant": clair}

            def cell(name, cols, t0s=(0.0, a.settle)):
                return [_rms(*series[name], t0, cols) for t0 in t0s]

            def pair(v, fmt="{:.2f}"):
                return " / ".join(fmt.format(x) for x in v)

            z = {n: cell(n, [2]) for n in series}
            x3 = {n: cell(n, [0, 1, 2]) for n in series}
            rc = ["(0)" if k < 1e-3 else f"{q / k:.2f}"
                  for q, k in zip(x3["causal"], x3["clairvoyant"])]
            rr = [q / max(r, 1e-9) for q, r in zip(x3["causal"], x3["reactive"])]
            name = pred if not extra else \
                f"ar (up to {extra['ar_order']} lags, {extra['ar_window_s']:g} s)"
            rows.append(f"| {pb.name} | {name} | {lat * 1e3:g} | {nz[0]:g}, {nz[1]:g} "
                        f"| {c.mru_history_s:g} "
                        f"| {pair(z['causal'])} | {pair(z['reactive'])} | {pair(z['clairvoyant'])} "
                        f"| {' / '.join(rc)} | {pair(rr)} "
                        f"| {'yes' if sim.feasible else 'no'} |")
            print(rows[-1], file=sys.stderr, flush=True)
    table = "\n".join(rows) + "\n"
    sys.path.insert(0, os.path.join(root, "docs"))
    from doc_block import publish_block
    return publish_block(table, Path(root) / "docs" / "controller.md",
                         "<!-- control-table:start -->", "<!-- control-table:end -->", flags,
                         "make_control_table.py")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

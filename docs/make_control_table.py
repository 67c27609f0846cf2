"""The causal controller's quality table of ``docs/controller.md``: on the problems suite's sea
states, the residual RMS of each predictor against `clairvoyant` (the offline plan) and
`reactive` (exact inversion of the delayed measurement, clipped, ruckig), and how the
AR controller degrades with latency and noise.

    python docs/make_control_table.py [--duration S] [--predictors hold,constant_velocity,ar,oracle]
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
    ap.add_argument("--write", action="store_true", help="write the table into docs/controller.md")
    ap.add_argument("--check", action="store_true", help="exit 1 if docs/controller.md differs")
    a = ap.parse_args(argv)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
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
    flags = [f for f, on in (("--write", a.write), ("--check", a.check)) if on]
    return publish_block(table, Path(root) / "docs" / "controller.md",
                         "<!-- control-table:start -->", "<!-- control-table:end -->", flags,
                         "make_control_table.py")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

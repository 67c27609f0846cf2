"""The causal controller's quality table (issue 11 item 6): on the problems suite's sea
states, the residual RMS of each predictor against `clairvoyant` (the offline plan) and
`reactive` (exact inversion of the delayed measurement, clipped, ruckig), and how the
AR controller degrades with latency and noise.

    python docs/make_control_table.py [--duration S] [--predictors hold,constant_velocity,ar,oracle]
                                      [--latencies-ms 0,20,50,100] [--noise 1:0.05,1:1]

Prints a markdown table.  Setpoints at 100 Hz keep the runs short; the offline plan
(`clairvoyant`) is computed once per sea state (it knows neither latency nor noise);
`reactive` is recomputed with every latency and noise.  The predictors are compared at
the default latency (20 ms) without noise; the latency and noise rows are for AR.
"3-D" is the RMS over x, y, z together.
"""
from __future__ import annotations

import argparse
import glob
import os
import sys
from dataclasses import replace

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _tr(res) -> float:
    return float(np.sqrt(sum(res[k]["rms"] ** 2 for k in ("x_mm", "y_mm", "z_mm"))))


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
    a = ap.parse_args(argv)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    rows = ["| sea state | predictor | latency ms | noise mm, deg | z RMS mm | "
            "reactive z RMS mm | clairvoyant z RMS mm | 3-D RMS / clairvoyant | "
            "3-D RMS / reactive | limits kept |",
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for path in sorted(glob.glob(os.path.join(root, "problems", "sea_state_*.toml"))):
        pb = load_problem(path).with_duration(a.duration)
        pb = replace(pb, smoothing={**pb.smoothing, "rate_hz": 100.0})
        kin = Kinematics(pb.platform)
        clair = None
        runs = [(p, 0.02, (0.0, 0.0)) for p in a.predictors.split(",")]
        runs += [("ar", float(x) / 1e3, (0.0, 0.0)) for x in a.latencies_ms.split(",")
                 if abs(float(x) - 20.0) > 1e-9]
        runs += [("ar", 0.02, tuple(float(v) for v in x.split(":")))
                 for x in a.noise.split(",") if x]
        for pred, lat, nz in runs:
            c = {**pb.controller, "predictor": pred, "latency_s": lat,
                 "noise": (nz[0] * 1e-3,) * 3 + (np.radians(nz[1]),) * 3}
            want = ("reactive",) if clair is not None else ("clairvoyant", "reactive")
            r = simulate(replace(pb, controller=c), kin, references=want).report
            if clair is None:
                clair = r["clairvoyant"]["residual"]
            rea = r["reactive"]["residual"]
            q = r["residual"]
            kc = _tr(clair)
            ratio_c = f"{_tr(q) / kc:.2f}" if kc > 1e-3 else "(clairvoyant 0)"
            rows.append(f"| {pb.name} | {pred} | {lat * 1e3:g} | {nz[0]:g}, {nz[1]:g} | {q['z_mm']['rms']:.2f} "
                        f"| {rea['z_mm']['rms']:.2f} | {clair['z_mm']['rms']:.2f} | {ratio_c} "
                        f"| {_tr(q) / max(_tr(rea), 1e-9):.2f} "
                        f"| {'yes' if r['feasible'] else 'no'} |")
            print(rows[-1], file=sys.stderr, flush=True)
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

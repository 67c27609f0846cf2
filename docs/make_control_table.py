"""The causal controller's quality table (issue 11 item 6): on the problems suite's sea
states, the residual RMS (z in mm, and the worst DOF relative to clairvoyant) of each
predictor against `clairvoyant` (the offline plan) and `reactive` (exact inversion of
the delayed measurement, clipped, ruckig), and how it degrades with latency and noise.

    python docs/make_control_table.py [--duration S] [--predictors hold,ar] [--latencies-ms 0,20,50,100]
                                      [--noise 0,1]

Prints a markdown table (setpoints at 100 Hz to keep the runs short).
"""
from __future__ import annotations

import argparse
import glob
import os
import sys
from dataclasses import replace

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def main(argv) -> int:
    from stewart_plan.control.simulate import simulate
    from stewart_plan.kinematics import Kinematics
    from stewart_plan.problem import load_problem
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=20.0)
    ap.add_argument("--predictors", default="hold,constant_velocity,ar,oracle")
    ap.add_argument("--latencies-ms", default="0,20,50,100")
    ap.add_argument("--noise", default="0,1", help="noise_mm_deg values")
    a = ap.parse_args(argv)
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    rows = ["| sea state | predictor | latency ms | noise mm/deg | z RMS causal mm | "
            "clairvoyant | reactive | causal/clairvoyant (3-D RMS) | causal < reactive |",
            "|---|---|---:|---:|---:|---:|---:|---:|---|"]
    for path in sorted(glob.glob(os.path.join(root, "problems", "sea_state_*.toml"))):
        pb = load_problem(path).with_duration(a.duration)
        pb = replace(pb, smoothing={**pb.smoothing, "rate_hz": 100.0})
        kin = Kinematics(pb.platform)
        for pred in a.predictors.split(","):
            for lat in (float(x) / 1e3 for x in a.latencies_ms.split(",")):
                for nz in (float(x) for x in a.noise.split(",")):
                    c = {**pb.controller, "predictor": pred, "latency_s": lat,
                         "noise": (nz * 1e-3,) * 3 + (np.radians(nz),) * 3}
                    r = simulate(replace(pb, controller=c), kin).report

                    def tr(res):
                        return float(np.sqrt(sum(res[k]["rms"] ** 2 for k in ("x_mm", "y_mm", "z_mm"))))
                    cz, kz, rz = (r["residual"]["z_mm"]["rms"], r["clairvoyant"]["residual"]["z_mm"]["rms"],
                                  r["reactive"]["residual"]["z_mm"]["rms"])
                    ratio = tr(r["residual"]) / max(tr(r["clairvoyant"]["residual"]), 1e-9)
                    rows.append(f"| {pb.name} | {pred} | {lat * 1e3:g} | {nz:g} | {cz:.2f} | {kz:.2f} "
                                f"| {rz:.2f} | {ratio:.2f} | {'yes' if tr(r['residual']) < tr(r['reactive']['residual']) else 'no'} |")
                    print(rows[-1], file=sys.stderr, flush=True)
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

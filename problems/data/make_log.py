"""Generate ``deck_log.csv``: a realistic recorded deck-motion log (run once, seeded).

Model-scale deck motion of a small vessel in a moderate sea, as a motion reference unit
would log it: 100 Hz, 30 s, columns ``t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg`` (the base-CSV
format of docs/design.md §6).  Each DOF is a narrow-band sum of sines around the vessel's
response (heave near 2.5 s, roll near 3.5 s, pitch near 2.8 s: 8, 11 and 9 s at full
scale, divided by sqrt(10) at 1:10 model scale) with a
slowly varying envelope, plus white sensor noise (0.2 mm, 0.02 deg RMS) and a small slow
yaw wander.  The amplitudes stay inside the paper platform's compensation envelope, so
``recorded_log.toml`` is fully compensable.

Usage: ``python problems/data/make_log.py`` (rewrites ``deck_log.csv`` beside this file).
"""
from pathlib import Path

import numpy as np

SEED = 20240611
RATE_HZ = 100.0
DURATION_S = 30.0

# dof: (RMS amplitude of the motion in m or deg, centre period s, relative band width)
MOTION = {
    "x_m": (0.004, 3.0, 0.15),
    "y_m": (0.006, 3.5, 0.15),
    "z_m": (0.010, 2.5, 0.12),
    "rx_deg": (1.2, 3.5, 0.10),
    "ry_deg": (0.6, 2.8, 0.12),
    "rz_deg": (0.3, 8.0, 0.20),
}
NOISE = {"x_m": 2e-4, "y_m": 2e-4, "z_m": 2e-4,
         "rx_deg": 0.02, "ry_deg": 0.02, "rz_deg": 0.02}
N_COMPONENTS = 12


def make_log(rng: np.random.Generator) -> tuple[list[str], np.ndarray]:
    t = np.arange(int(round(DURATION_S * RATE_HZ)) + 1) / RATE_HZ
    cols = [t]
    for name, (rms, period, width) in MOTION.items():
        f0 = 1.0 / period
        f = f0 * (1 + width * rng.uniform(-1, 1, N_COMPONENTS))
        a = rng.rayleigh(1.0, N_COMPONENTS)
        a *= rms * np.sqrt(2.0) / np.sqrt(np.sum(a ** 2))  # RMS of the sum = rms
        ph = rng.uniform(0, 2 * np.pi, N_COMPONENTS)
        q = (a[:, None] * np.sin(2 * np.pi * f[:, None] * t + ph[:, None])).sum(axis=0)
        q += rng.normal(0.0, NOISE[name], t.size)
        cols.append(q)
    return ["t_s"] + list(MOTION), np.column_stack(cols)


def main() -> Path:
    header, data = make_log(np.random.default_rng(SEED))
    path = Path(__file__).with_name("deck_log.csv")
    fmt = ["%.2f"] + ["%.6f"] * 3 + ["%.4f"] * 3
    np.savetxt(path, data, delimiter=",", header=",".join(header), comments="", fmt=fmt)
    return path


if __name__ == "__main__":
    print(main())

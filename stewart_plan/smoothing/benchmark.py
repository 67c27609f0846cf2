"""Benchmark of the smoother: sine-moving actuators near their limits, timed.

Used by ``stewart-plan bench --only smoothing`` and the tests (SI units).
"""
from __future__ import annotations

import time

import numpy as np

from ..geometry import Platform
from .setpoints import KnotStates
from .smoother import smooth

__all__ = ["sine_knots", "benchmark_smoothing"]


def sine_knots(platform: Platform, seconds: float = 60.0, knot_hz: float = 100.0,
               fraction: float = 0.5, seed: int = 0) -> KnotStates:
    """Knots of smooth leg motions (one sine per leg) within ``fraction`` of each limit.

    Leg ``i`` follows ``l_mid + c sin(w t + phi)`` with ``w`` and ``c`` chosen so the
    amplitude (≤ a quarter stroke), speed, acceleration and jerk stay within
    ``fraction`` of the platform's limits; states are the exact derivatives.
    """
    rng = np.random.default_rng(seed)
    K = int(round(seconds * knot_hz)) + 1
    t = np.arange(K) / knot_hz
    w = 2 * np.pi * rng.uniform(0.2, 1.0, 6)
    c = np.minimum.reduce([np.full(6, 0.25 * platform.stroke),
                           fraction * platform.max_speed / w,
                           fraction * platform.max_accel / w ** 2,
                           fraction * platform.max_jerk / w ** 3])
    phi = rng.uniform(0, 2 * np.pi, 6)
    arg = w * t[:, None] + phi
    mid = platform.min_length + 0.5 * platform.stroke
    return KnotStates(t, mid + c * np.sin(arg), c * w * np.cos(arg), -c * w ** 2 * np.sin(arg))


def benchmark_smoothing(seconds: float = 60.0, rate_hz: float = 1000.0,
                        knot_hz: float = 100.0, platform: Platform | None = None) -> dict:
    """Time :func:`smooth` on ``seconds`` of six sine-moving actuators.

    Returns a dict: ``seconds``, ``rate_hz``, ``knot_hz``, ``n_samples``,
    ``ruckig_cycles``, ``us_per_ruckig_cycle`` (time inside ``calculate`` only),
    ``ruckig_time_s``, ``total_s`` (whole call, including sampling), ``us_per_sample``,
    ``max_knot_error_m``.
    """
    platform = platform or Platform.paper()
    knots = sine_knots(platform, seconds, knot_hz)
    t0 = time.perf_counter()
    sp = smooth(platform, knots, rate_hz, homing=False, parking=False)
    total = time.perf_counter() - t0
    return {
        "seconds": float(seconds), "rate_hz": float(rate_hz), "knot_hz": float(knot_hz),
        "n_samples": sp.n_samples, "ruckig_cycles": sp.ruckig_cycles,
        "us_per_ruckig_cycle": 1e6 * sp.ruckig_time_s / max(sp.ruckig_cycles, 1),
        "ruckig_time_s": sp.ruckig_time_s, "total_s": total,
        "us_per_sample": 1e6 * total / max(sp.n_samples, 1),
        "max_knot_error_m": float(np.max(sp.knot_error)),
    }

"""The settings of a run's stages after planning, as a problem file gives them (SI):
:class:`SmoothingOptions` (``[smoothing]``), :class:`ExportOptions` (``[export]``) and
:class:`ControllerOptions` (``[controller]``), beside the planner's
:class:`stewart_plan.planner.PlannerOptions`.  Each default is the one its key declares
(:mod:`stewart_plan.keys`)."""
from __future__ import annotations

from dataclasses import asdict, dataclass

from .keys import CONTROLLER, EXPORT, SMOOTHING

__all__ = ["SmoothingOptions", "ExportOptions", "ControllerOptions"]


@dataclass(frozen=True)
class SmoothingOptions:
    """``[smoothing]``: the setpoints' controller rate and the added moves.

    rate_hz: setpoint rate, Hz (a whole multiple of the knot rate)
    homing:  add a homing move from mid-stroke before t = 0
    parking: add a parking move to mid-stroke after the end
    """

    rate_hz: float = SMOOTHING["rate_hz"].default
    homing: bool = SMOOTHING["homing"].default
    parking: bool = SMOOTHING["parking"].default

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class ExportOptions:
    """``[export]``: which setpoint files to write and how.

    formats: names from ``csv``, ``json``, ``npz``, ``h``
    rate_hz: rate of the written files, Hz, dividing the setpoint rate (None: that rate)
    units:   ``mm`` or ``m`` in setpoints.csv and the C header
    c_type:  ``float`` or ``int32`` (micrometres) in setpoints.h
    """

    formats: tuple[str, ...] = EXPORT["formats"].default
    rate_hz: float | None = EXPORT["rate_hz"].default
    units: str = EXPORT["units"].default
    c_type: str = EXPORT["c_type"].default

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class ControllerOptions:
    """``[controller]``: the causal controller's settings (SI).

    rate_hz:     control rate, Hz (one leg target and one MRU sample per period)
    horizon_s:   MPC window, s
    latency_s:   MRU measurement delay, s
    noise:       (6,) MRU noise standard deviation, m (x, y, z) and rad (rx, ry, rz)
    predictor:   ``hold``, ``constant_velocity``, ``ar`` or ``oracle``
    ar_order:    ``ar``: the largest number of lags
    ar_window_s: ``ar``: fitting window, s
    ar_step_s:   ``ar``: lag spacing, s
    seed:        seed of the simulated MRU noise
    dead_band:   the MPC honours the planner's dead band
    mru_history_s: simulate: MRU samples given from before the start, s
    mru_format:  the MRU's telegram format (``csv``, ``psxn23``, ``em3000``, ``tss1``)
    mru_position_m: (3,) the MRU's position in the base frame, m
    mru_heading_ref: true heading of rz = 0, rad (None: the first heading taken)
    mpc_rate_hz: MPC rate, Hz (at most ``rate_hz``, dividing it)
    realtime:    the fast loop's real-time set-up: ``auto`` or ``off``
    """

    rate_hz: float = CONTROLLER["rate_hz"].default
    horizon_s: float = CONTROLLER["horizon_s"].default
    latency_s: float = CONTROLLER["latency_s"].default
    noise: tuple[float, ...] = CONTROLLER["noise_mm_deg"].default
    predictor: str = CONTROLLER["predictor"].default
    ar_order: int = CONTROLLER["ar_order"].default
    ar_window_s: float = CONTROLLER["ar_window_s"].default
    ar_step_s: float = CONTROLLER["ar_step_s"].default
    seed: int = CONTROLLER["seed"].default
    dead_band: bool = CONTROLLER["dead_band"].default
    mru_history_s: float = CONTROLLER["mru_history_s"].default
    mru_format: str = CONTROLLER["mru_format"].default
    mru_position_m: tuple[float, float, float] = CONTROLLER["mru_position_m"].default
    mru_heading_ref: float | None = CONTROLLER["mru_heading_ref_deg"].default
    mpc_rate_hz: float = CONTROLLER["mpc_rate_hz"].default
    realtime: str = CONTROLLER["realtime"].default

    def as_dict(self) -> dict:
        return asdict(self)

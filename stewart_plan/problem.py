"""Problem files (TOML, docs/design.md §7) -> the objects one run needs.

Every section and key is optional; paths are relative to the problem file.  Unknown
keys are refused with the file and key named.  :data:`PROBLEM_KEYS` documents every
key of the sections this module reads (unit, default, meaning); the ``[base]`` keys
are documented by :data:`stewart_plan.motion.BASE_KEYS` and the ``[platform]`` keys in
the README.
"""
from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from . import motion
from .errors import input_error
from .files import (POSE_DOFS, get_number, get_numbers, get_string, load_toml,
                    reject_unknown)
from .geometry import DEG, Platform
from .planner import PlannerOptions, Reference, apply_washout, hold_reference, path_reference
from .spec import SPEC_KEYS, SPEC_TO_SI

SECTIONS = ("platform", "base", "reference", "planner", "smoothing", "export", "problem",
            "spec", "controller")

#: key -> (unit, default, meaning), per section
PROBLEM_KEYS: dict[str, dict[str, tuple[str, str, str]]] = {
    "problem": {
        "name": ("", "file name", "a short name shown in reports"),
        "description": ("", "\"\"", "what the problem shows"),
    },
    "reference": {
        "kind": ("", "\"hold\"", "\"hold\" (a fixed world pose) or \"path\" (a task path)"),
        "pose_mm_deg": ("mm, deg", "home pose [0, 0, z_home, 0, 0, 0]",
                        "\"hold\": the pose held; \"path\" with sines: the path's centre"),
        "file": ("", "(none)", "\"path\": CSV of upper poses t_s,x_m,...,rz_deg (base-CSV "
                               "columns), must cover the horizon"),
        "cutoff_hz": ("Hz", "5", "\"path\" from a file: smoothing cut-off for its rates"),
        "sines": ("", "[]", "\"path\": [[reference.sines]] entries dof, amplitude_mm | "
                            "amplitude_deg, period_s, phase_deg, added to pose_mm_deg"),
        "washout": ("", "[]", "DOFs whose slow base motion the reference follows, e.g. "
                              "[\"x\", \"y\", \"rz\"]"),
        "washout_period_s": ("s", "20", "cut-off period of the washout low-pass"),
    },
    "planner": {
        "dt_s": ("s", "0.01", "knot period"),
        "weights": ("1/mm, 1/deg", "[1, 1, 1, 1, 1, 1]", "deviation weight per DOF"),
        "jerk_weight_s": ("s", "0.02", "tau: a deviation jerk J costs like a deviation "
                                       "J*tau^3"),
        "stroke_margin_mm": ("mm", "0.5", "kept from both stroke ends"),
        "joint_margin_deg": ("deg", "0.1", "kept from the joint limits"),
        "speed_margin": ("fraction", "0.01", "of the speed limit kept free"),
        "accel_margin": ("fraction", "0.01", "of the acceleration limit kept free"),
        "jerk_margin": ("fraction", "0.05", "of the jerk limit kept free between knots"),
        "spec_margin": ("fraction", "0.2", "of each [spec] tolerance kept free: the planner's "
                        "dead band is (1 - spec_margin) x the spec, so what a limit forces "
                        "beyond the band and the smoothing's error stay within spec"),
        "singularity_margin": ("fraction", "0.01", "kept above min_conditioning by the "
                                                   "planner's (smooth, conservative) guard"),
        "solver": ("", "\"sqp\"", "\"sqp\" (Gauss-Newton SQP on a banded interior-point QP "
                                    "solver) or \"ipopt\" (also the fallback)"),
        "control_interval_s": ("s", "0.03", "interval over which the deviation's jerk is "
                               "constant (rounded to whole knots); where it reacts too late "
                               "the planner retries with one knot"),
        "control_every": ("knots", "0 (from control_interval_s)", "knots per control "
                          "interval; overrides control_interval_s (1: jerk constant between "
                          "knots)"),
        "coarse_start": ("bool", "true", "the SQP first plans on one knot per control "
                         "interval (a free start first on a spline of twice the "
                         "interval), then on every knot from that plan (hard cases in "
                         "about half the time)"),
        "windows": ("bool", "true", "optimise only around where exact inversion breaks a "
                                    "limit"),
        "buffer_s": ("s", "1.5", "transition kept free on each side of such a place"),
        "horizon_s": ("s", "0 (single shot)", "receding-horizon window"),
        "step_s": ("s", "horizon_s / 2", "receding-horizon step"),
        "max_iter": ("", "200", "SQP (or IPOPT) iterations per solve"),
        "initial": ("", "\"auto\"", "\"auto\" (the reference's own state at t = 0 when it "
                                    "keeps every limit, else the planner chooses the start), "
                                    "\"reference\" (strict: refuse an unreachable start) or "
                                    "\"home\" (legs at mid-stroke, riding the base)"),
    },
    "smoothing": {
        "rate_hz": ("Hz", "1000", "controller rate of the setpoints"),
        "homing": ("bool", "true", "add a homing move from mid-stroke before t = 0"),
        "parking": ("bool", "true", "add a parking move to mid-stroke after the end"),
    },
    "export": {
        "formats": ("", "[\"csv\", \"json\", \"npz\", \"h\"]", "setpoint files to write"),
        "rate_hz": ("Hz", "controller rate", "rate of the exported files (must divide it)"),
        "units": ("", "\"mm\"", "\"mm\" or \"m\" in setpoints.csv and the C header"),
        "c_type": ("", "\"float\"", "\"float\" or \"int32\" (micrometres) in setpoints.h"),
    },
    "spec": SPEC_KEYS,
    "controller": {
        "rate_hz": ("Hz", "50", "control rate: one MPC step (and one MRU sample in simulate) per "
                                "period; must divide [smoothing] rate_hz"),
        "horizon_s": ("s", "2", "MPC window (at least 4 control periods, at most 30 s)"),
        "latency_s": ("s", "0.02", "measurement delay of the MRU (0..1 s)"),
        "noise_mm_deg": ("mm, deg", "0", "MRU noise standard deviation per DOF (one number or "
                                         "six: x, y, z in mm, rx, ry, rz in deg)"),
        "predictor": ("", "\"ar\"", "base prediction over the window from past measurements: "
                                    "\"hold\", \"constant_velocity\", \"ar\" (autoregressive, "
                                    "fitted online) or \"oracle\" (the true future)"),
        "ar_order": ("", "30", "\"ar\": the largest number of lags (1..64); the model uses "
                               "one lag per 20 lag-spaced samples of its history, at least "
                               "8 (or ar_order)"),
        "ar_window_s": ("s", "60", "\"ar\": sliding window the model is fitted on"),
        "ar_step_s": ("s", "0.1", "\"ar\": spacing of the lags (rounded to whole MRU periods)"),
        "seed": ("", "0", "seed of the simulated MRU noise"),
        "mru_history_s": ("s", "0", "simulate: MRU samples the predictor is given from before "
                                    "the start (the MRU ran before the controller did; a "
                                    "recorded log gives none before its first sample); 0: "
                                    "none, the controller starts cold"),
        "dead_band": ("", "false", "the MPC honours the planner's dead band ((1 - "
                                   "spec_margin) x [spec]) as the offline planner does; off "
                                   "by default: with every DOF banded its step is 1.6x slower "
                                   "(p99 4x) and it gave no more time within spec"),
    },
}


@dataclass(frozen=True)
class Problem:
    """A parsed problem file (SI inside).  Build the arrays with the methods below."""

    source: str | None
    name: str
    description: str
    platform: Platform
    base: motion.BaseMotion
    duration: float
    reference_kind: str
    reference_pose: np.ndarray
    reference_path: Any
    washout: tuple[str, ...]
    washout_period: float
    planner: PlannerOptions
    initial: str
    smoothing: dict
    export: dict
    #: [spec]: allowed |upper - reference| per DOF (6,) SI, 0 = exact
    spec: np.ndarray = field(default_factory=lambda: np.zeros(6))
    #: [controller]: the causal controller's settings (SI), see CONTROLLER_DEFAULTS
    controller: dict = field(default_factory=lambda: dict(CONTROLLER_DEFAULTS))

    # ---------------------------------------------------------------- arrays
    def knot_times(self) -> np.ndarray:
        dt = self.planner.dt
        n = int(math.floor(self.duration / dt + 1e-9))
        return np.arange(n + 1) * dt

    def base_trajectory(self) -> motion.Trajectory:
        return self.base.evaluate(self.knot_times())

    def reference(self, base: motion.Trajectory | None = None) -> Reference:
        t = self.knot_times()
        if self.reference_kind == "hold":
            ref = hold_reference(t, self.reference_pose)
        else:
            lo, hi = _span(self.reference_path)
            if t[0] < lo - 1e-9 or t[-1] > hi + 1e-9:
                raise input_error(f"the reference path covers {lo:g}..{hi:g} s but the "
                                  f"horizon is {t[0]:g}..{t[-1]:g} s", self.source,
                                  key="[reference] file")
            tr = self.reference_path.evaluate(t)
            ref = path_reference(t, tr.pose, tr.rate, tr.acc)
        if self.washout:
            b = base if base is not None else self.base_trajectory()
            ref = apply_washout(ref, b.pose, self.washout, self.washout_period)
        return ref

    def with_duration(self, seconds: float) -> "Problem":
        """The same problem on a shorter horizon (for tests and quick runs)."""
        from dataclasses import replace
        return replace(self, duration=min(self.duration, float(seconds)))


def _span(m) -> tuple[float, float]:
    if hasattr(m, "span"):
        return m.span
    return (0.0, float(getattr(m, "duration_s", math.inf) or math.inf))


def _bool(table, key, default, src, section):
    if key not in table:
        return default
    v = table[key]
    if not isinstance(v, bool):
        raise input_error(f"expected true or false, got {v!r}", src, key=f"[{section}] {key}")
    return v


def parse_problem(data: Mapping, source: str | None = None) -> Problem:
    """Build a :class:`Problem` from parsed TOML (``source`` names the file)."""
    src = source
    reject_unknown(data, SECTIONS, src, "")
    for sec in SECTIONS:
        if sec in data and not isinstance(data[sec], Mapping):
            raise input_error("expected a table", src, key=f"[{sec}]")
    meta = data.get("problem", {})
    reject_unknown(meta, PROBLEM_KEYS["problem"], src, "problem")
    name = get_string(meta, "name", Path(src).stem if src else "problem", src, "problem")
    desc = get_string(meta, "description", "", src, "problem")

    platform = Platform.from_mapping(data.get("platform", {}), src) if "platform" in data \
        else Platform.paper()

    # planner first: dt decides the grid
    pl = data.get("planner", {})
    reject_unknown(pl, PROBLEM_KEYS["planner"], src, "planner")
    dt = get_number(pl, "dt_s", 0.01, src, "planner", positive=True)
    w = get_numbers(pl, "weights", np.ones(6), src, "planner", length=6)
    if np.any(w < 0) or not np.any(w > 0):
        raise input_error("weights must be >= 0 and not all zero", src, key="[planner] weights")
    opts = PlannerOptions(
        dt=dt, weights=tuple(float(x) for x in w),
        jerk_weight=get_number(pl, "jerk_weight_s", 0.02, src, "planner", nonnegative=True),
        stroke_margin=get_number(pl, "stroke_margin_mm", 0.5, src, "planner",
                                 nonnegative=True) * 1e-3,
        joint_margin=get_number(pl, "joint_margin_deg", 0.1, src, "planner",
                                nonnegative=True) * DEG,
        speed_margin=_fraction(pl, "speed_margin", 0.01, src),
        accel_margin=_fraction(pl, "accel_margin", 0.01, src),
        jerk_margin=_fraction(pl, "jerk_margin", 0.05, src),
        singularity_margin=_fraction(pl, "singularity_margin", 0.01, src),
        control_every=get_number(pl, "control_every", 0, src, "planner", integer=True,
                                 nonnegative=True),
        control_interval=get_number(pl, "control_interval_s", 0.03, src, "planner",
                                    positive=True),
        solver=get_string(pl, "solver", "sqp", src, "planner", choices=("sqp", "ipopt")),
        windows=_bool(pl, "windows", True, src, "planner"),
        coarse_start=_bool(pl, "coarse_start", True, src, "planner"),
        buffer=get_number(pl, "buffer_s", 1.5, src, "planner", nonnegative=True),
        horizon=get_number(pl, "horizon_s", 0.0, src, "planner", nonnegative=True),
        step=get_number(pl, "step_s", 0.0, src, "planner", nonnegative=True),
        max_iter=get_number(pl, "max_iter", 200, src, "planner", integer=True, positive=True),
    )
    if 2 * opts.stroke_margin >= platform.stroke:
        raise input_error("the stroke margins leave no stroke", src,
                          key="[planner] stroke_margin_mm")
    if opts.horizon and opts.horizon < 4 * dt:
        raise input_error(f"horizon_s = {opts.horizon:g} s holds fewer than 4 knots of "
                          f"{dt:g} s", src, key="[planner] horizon_s")
    if opts.step and opts.horizon and opts.step >= opts.horizon:
        raise input_error("step_s must be shorter than horizon_s", src, key="[planner] step_s")
    initial = get_string(pl, "initial", "auto", src, "planner",
                         choices=("auto", "reference", "home"))

    base = motion.base_from_config(data.get("base", {}), src)
    duration = float(base.duration_s)
    if duration < dt:
        raise input_error(f"the horizon ({duration:g} s) is shorter than one knot "
                          f"({dt:g} s)", src, key="[base] duration_s")

    kind, pose, path, wo, wo_period = _parse_reference(data.get("reference", {}), platform,
                                                       dt, duration, src)
    smoothing = _parse_smoothing(data.get("smoothing", {}), dt, duration, base, src)
    rate = smoothing["rate_hz"]
    export = _parse_export(data.get("export", {}), rate, src)
    spec = _parse_spec(data.get("spec", {}), src)
    # the planner spends the platform's freedom where the spec is tight: a dead band
    band = (1.0 - _fraction(pl, "spec_margin", 0.2, src)) * spec
    opts = replace(opts, dead_band=tuple(float(v) for v in band))
    controller = _parse_controller(data.get("controller", {}), src, rate)
    return Problem(source=src, name=name, description=desc, platform=platform, base=base,
                   duration=duration, reference_kind=kind, reference_pose=pose,
                   reference_path=path, washout=tuple(wo), washout_period=wo_period,
                   planner=opts, initial=initial, smoothing=smoothing, export=export,
                   spec=spec, controller=controller)


def _parse_reference(ref: Mapping, platform: Platform, dt: float, duration: float, src):
    """``[reference]``: ``(kind, pose (6,) SI, path or None, washout DOFs, washout period s)``."""
    reject_unknown(ref, PROBLEM_KEYS["reference"], src, "reference")
    kind = get_string(ref, "kind", "hold", src, "reference", choices=("hold", "path"))
    pose = get_numbers(ref, "pose_mm_deg", None, src, "reference", length=6)
    pose = platform.home_pose() if pose is None else pose * np.array([1e-3] * 3 + [DEG] * 3)
    path = None
    if kind == "hold":
        for k in ("file", "sines", "cutoff_hz"):
            if k in ref:
                raise input_error("only used by kind = \"path\"", src, key=f"[reference] {k}")
    else:
        if ("file" in ref) == ("sines" in ref):
            raise input_error("kind = \"path\" needs exactly one of 'file' or 'sines'", src,
                              key="[reference] kind")
        if "file" in ref:
            fname = get_string(ref, "file", None, src, "reference")
            fpath = os.path.join(os.path.dirname(os.path.abspath(src)) if src else os.getcwd(),
                                 fname)
            fc = get_number(ref, "cutoff_hz", motion.DEFAULT_CUTOFF_HZ, src, "reference",
                            positive=True)
            path = motion.load_base_csv(fpath, cutoff_hz=fc)
        else:
            table = {"kind": "sines", "sines": ref["sines"], "duration_s": duration,
                     "offset_mm_deg": list(pose * np.array([1e3] * 3 + [1 / DEG] * 3))}
            path = motion.base_from_config(table, src, section="reference")
    wo = ref.get("washout", [])
    if not isinstance(wo, list) or not all(isinstance(d, str) and d in POSE_DOFS for d in wo):
        raise input_error(f"expected a list of DOF names from {list(POSE_DOFS)}, got {wo!r}",
                          src, key="[reference] washout")
    wo_period = get_number(ref, "washout_period_s", 20.0, src, "reference", positive=True)
    if wo and wo_period < 4 * dt:
        raise input_error("washout_period_s must span several knots", src,
                          key="[reference] washout_period_s")
    return kind, pose, path, wo, wo_period


def _parse_smoothing(sm: Mapping, dt: float, duration: float, base, src) -> dict:
    """``[smoothing]``: the controller rate (a whole multiple of ``1 / dt``) and the flags."""
    reject_unknown(sm, PROBLEM_KEYS["smoothing"], src, "smoothing")
    rate = get_number(sm, "rate_hz", 1000.0, src, "smoothing", positive=True)
    ticks = dt * rate
    if abs(ticks - round(ticks)) > 1e-6 or round(ticks) < 1:
        raise input_error(f"the controller rate {rate:g} Hz does not fit the knot period "
                          f"{dt:g} s (dt * rate = {ticks:g} must be a whole number)", src,
                          key="[smoothing] rate_hz")
    from .bounds import check_run_size, wave_components  # no run may allocate terabytes on a typo
    check_run_size(duration, dt, rate, src, wave_components(base))
    smoothing = {"rate_hz": rate, "homing": _bool(sm, "homing", True, src, "smoothing"),
                 "parking": _bool(sm, "parking", True, src, "smoothing")}
    return smoothing


def _parse_export(ex: Mapping, rate: float, src) -> dict:
    """``[export]``: formats, a rate dividing the controller ``rate`` (Hz), units, C type."""
    reject_unknown(ex, PROBLEM_KEYS["export"], src, "export")
    formats = ex.get("formats", ["csv", "json", "npz", "h"])
    if not isinstance(formats, list) or not formats or \
            not all(f in ("csv", "json", "npz", "h") for f in formats):
        raise input_error("expected a list from [\"csv\", \"json\", \"npz\", \"h\"]", src,
                          key="[export] formats")
    erate = get_number(ex, "rate_hz", rate, src, "export", positive=True)
    ratio = rate / erate
    if abs(ratio - round(ratio)) > 1e-9:
        raise input_error(f"the export rate {erate:g} Hz must divide the controller rate "
                          f"{rate:g} Hz", src, key="[export] rate_hz")
    export = {"formats": tuple(formats), "rate_hz": erate,
              "units": get_string(ex, "units", "mm", src, "export", choices=("mm", "m")),
              "c_type": get_string(ex, "c_type", "float", src, "export",
                                   choices=("float", "int32"))}
    return export


#: the [controller] settings in SI when a key is absent
CONTROLLER_DEFAULTS = {"rate_hz": 50.0, "horizon_s": 2.0, "latency_s": 0.02,
                       "noise": (0.0,) * 6, "predictor": "ar", "ar_order": 30,
                       "ar_window_s": 60.0, "ar_step_s": 0.1, "seed": 0, "dead_band": False,
                       "mru_history_s": 0.0}
PREDICTORS = ("hold", "constant_velocity", "ar", "oracle")


def _parse_spec(table, src) -> np.ndarray:
    """[spec] -> (6,) SI tolerances, each >= 0 (mm for x, y, z; deg for rx, ry, rz)."""
    reject_unknown(table, SPEC_KEYS, src, "spec")
    vals = []
    for j, key in enumerate(SPEC_KEYS):
        vals.append(get_number(table, key, 0.0, src, "spec", nonnegative=True))  # BOUNDS
    return np.array(vals) * SPEC_TO_SI


def _parse_controller(table, src, setpoint_rate: float) -> dict:
    """[controller] -> settings in SI (keys of CONTROLLER_DEFAULTS), bounds checked."""
    sec = "controller"
    reject_unknown(table, PROBLEM_KEYS[sec], src, sec)

    def num(key, integer=False):   # ranges: stewart_plan.bounds.BOUNDS
        return get_number(table, key, CONTROLLER_DEFAULTS[key], src, sec, integer=integer)

    rate = num("rate_hz")
    ratio = setpoint_rate / rate
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise input_error(f"the control rate {rate:g} Hz must divide the setpoint rate "
                          f"([smoothing] rate_hz = {setpoint_rate:g} Hz)", src,
                          key=f"[{sec}] rate_hz")
    horizon = num("horizon_s")
    if horizon < 4 / rate - 1e-9:
        raise input_error(f"horizon_s = {horizon:g} s holds fewer than 4 control periods of "
                          f"{1 / rate:g} s", src, key=f"[{sec}] horizon_s")
    latency = num("latency_s")
    noise = table.get("noise_mm_deg", 0.0)
    if isinstance(noise, (int, float)) and not isinstance(noise, bool):
        noise = [noise] * 6
    noise = get_numbers({"noise_mm_deg": noise}, "noise_mm_deg", None, src, sec, length=6)
    predictor = get_string(table, "predictor", CONTROLLER_DEFAULTS["predictor"], src, sec,
                           choices=PREDICTORS)
    order = int(num("ar_order", integer=True))
    step = num("ar_step_s")
    window = num("ar_window_s")
    if window < 3 * order * step:
        raise input_error(f"ar_window_s = {window:g} s is too short to fit {order} lags of "
                          f"{step:g} s (at least {3 * order * step:g} s)", src,
                          key=f"[{sec}] ar_window_s")
    seed = int(num("seed", integer=True))
    history = num("mru_history_s")
    band = _bool(table, "dead_band", CONTROLLER_DEFAULTS["dead_band"], src, sec)
    return {"rate_hz": rate, "horizon_s": horizon, "latency_s": latency,
            "noise": tuple(float(x) for x in noise * SPEC_TO_SI), "predictor": predictor,
            "ar_order": order, "ar_window_s": window, "ar_step_s": step, "seed": seed,
            "dead_band": band, "mru_history_s": history}


def _fraction(table, key, default, src):
    v = get_number(table, key, default, src, "planner", nonnegative=True)
    if v >= 1:
        raise input_error(f"expected a fraction in [0, 1), got {v:g}", src,
                          key=f"[planner] {key}")
    return v


def load_problem(path: str | os.PathLike) -> Problem:
    """Read and validate a problem file."""
    return parse_problem(load_toml(path), str(path))


#: The built-in default problem: the paper's platform on a model-scale sea state (1:10
#: Froude scale of Hs 0.6 m, Tp 9 s) under a gangway-like tolerance spec: tight heave,
#: roll and pitch, loose surge, sway and yaw.  Exact inversion cannot follow this sea
#: within the leg speed limit; the planner spends the loose DOFs' freedom (the spec is
#: its dead band) and the plan stays within spec everywhere, every limit kept: exit 0,
#: with a solver status other than reference_feasible.
DEFAULT_PROBLEM_TOML = """
[problem]
name = "default"
description = "Paper platform on a 1:10 model-scale sea state (Hs 0.6 m, Tp 9 s full scale) beyond exact inversion's reach, held within a gangway-like spec (z 5 mm, roll and pitch 0.5 deg)."

[platform]
preset = "paper"

[base]
kind = "sea_state"
hs_m = 0.6
tp_s = 9.0
heading_deg = 150.0
scale = 10.0
seed = 7
duration_s = 30.0

[reference]
kind = "hold"

[planner]
dt_s = 0.01

[spec]
x_mm = 30.0
y_mm = 30.0
z_mm = 5.0
rx_deg = 0.5
ry_deg = 0.5
rz_deg = 10.0

[smoothing]
rate_hz = 1000
"""


def default_problem() -> Problem:
    return parse_problem(tomllib.loads(DEFAULT_PROBLEM_TOML), None)

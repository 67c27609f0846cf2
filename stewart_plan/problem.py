"""Problem files (TOML, docs/design.md §7) -> the objects one run needs.

Every section and key is optional; paths are relative to the problem file.  Unknown
keys are refused with the file and key named.  Each key is declared once in
:mod:`stewart_plan.keys` (unit, SI factor, default, range, meaning, the field it fills)
and read through that declaration; :data:`PROBLEM_KEYS` is the (unit, default, meaning)
view of the sections this module reads, :data:`stewart_plan.motion.BASE_KEYS` that of
``[base]``.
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
from . import keys
from .files import POSE_DOFS, load_toml, reject_unknown
from .geometry import DEG, Platform
from .keys import (CONTROLLER, ENVIRONMENT, EXPORT, PLANNER, PROBLEM, REFERENCE, SMOOTHING,
                   SPEC)
from .keys import problem_table, read_fields
from .options import ControllerOptions, ExportOptions, SmoothingOptions
from .payload import Payload
from .planner import PlannerOptions, Reference, apply_washout, hold_reference, path_reference
from .spec import SPEC_TO_SI

SECTIONS = ("platform", "payload", "environment", "base", "reference", "planner",
            "smoothing", "export", "problem", "spec", "controller")

#: key -> (unit, default, meaning), per section: a view of the declarations in
#: :mod:`stewart_plan.keys`
PROBLEM_KEYS: dict[str, dict[str, tuple[str, str, str]]] = {
    sec: problem_table(keys.SECTIONS[sec]) for sec in keys.PROBLEM_SECTIONS}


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
    smoothing: SmoothingOptions
    export: ExportOptions
    #: [spec]: allowed |upper - reference| per DOF (6,) SI, 0 = exact
    spec: np.ndarray = field(default_factory=lambda: np.zeros(6))
    #: [controller]: the causal controller's settings (SI)
    controller: ControllerOptions = field(default_factory=ControllerOptions)
    #: [reference] tool_point_m: (3,) m in {U}, or None (the centre)
    tool_point: np.ndarray | None = None
    #: [payload]: what the upper platform carries (none: zero mass)
    payload: Payload = field(default_factory=Payload)
    #: [environment] gravity_m_s2: gravitational acceleration along world -z, m/s²
    gravity: float = ENVIRONMENT["gravity_m_s2"].default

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
            ref = hold_reference(t, self.reference_pose, self.tool_point)
        else:
            lo, hi = _span(self.reference_path)
            if t[0] < lo - 1e-9 or t[-1] > hi + 1e-9:
                raise input_error(f"the reference path covers {lo:g}..{hi:g} s but the "
                                  f"horizon is {t[0]:g}..{t[-1]:g} s", self.source,
                                  key="[reference] file")
            tr = self.reference_path.evaluate(t)
            ref = path_reference(t, tr.pose, tr.rate, tr.acc, self.tool_point)
        if self.washout:
            b = base if base is not None else self.base_trajectory()
            ref = apply_washout(ref, b.pose, self.washout, self.washout_period)
        return ref

    def dynamics(self, mode: str = "auto"):
        """The :class:`~stewart_plan.dynamics.Dynamics` of this problem's platform,
        ``[payload]`` and ``[environment] gravity_m_s2``."""
        from .dynamics import Dynamics
        return Dynamics(self.platform, self.payload, self.gravity, mode=mode)

    def with_duration(self, seconds: float) -> "Problem":
        """The same problem on a shorter horizon (for tests and quick runs): its first
        ``seconds`` s, at least two knots (a longer one keeps the whole horizon)."""
        from dataclasses import replace
        s = float(seconds)
        if not s >= 2 * self.planner.dt:
            raise input_error(f"expected a duration of at least two knots "
                              f"({2 * self.planner.dt:g} s), got {s:g} s", key="seconds")
        return replace(self, duration=min(self.duration, s))


def _span(m) -> tuple[float, float]:
    if hasattr(m, "span"):
        return m.span
    return (0.0, float(getattr(m, "duration_s", math.inf) or math.inf))


def parse_problem(data: Mapping, source: str | None = None) -> Problem:
    """Build a :class:`Problem` from parsed TOML (``source`` names the file)."""
    src = source
    reject_unknown(data, SECTIONS, src, "")
    for sec in SECTIONS:
        if sec in data and not isinstance(data[sec], Mapping):
            raise input_error("expected a table", src, key=f"[{sec}]")
    meta = data.get("problem", {})
    reject_unknown(meta, PROBLEM, src, "problem")
    name = PROBLEM["name"].read(meta, src, Path(src).stem if src else "problem")
    desc = PROBLEM["description"].read(meta, src)

    platform = Platform.from_mapping(data.get("platform", {}), src) if "platform" in data \
        else Platform.paper()

    # planner first: dt decides the grid
    pl = data.get("planner", {})
    reject_unknown(pl, PLANNER, src, "planner")
    dt = PLANNER["dt_s"].read(pl, src)
    w = np.asarray(PLANNER["weights"].read(pl, src), float)
    if np.any(w < 0) or not np.any(w > 0):
        raise input_error("weights must be >= 0 and not all zero", src, key="[planner] weights")
    opts = PlannerOptions(
        dt=dt, weights=tuple(float(x) for x in w),
        **read_fields(PLANNER, ("jerk_weight_s", "stroke_margin_mm", "joint_margin_deg",
                                "speed_margin", "accel_margin", "jerk_margin",
                                "singularity_margin", "force_margin", "power_margin",
                                "control_every", "control_interval_s",
                                "solver", "windows", "coarse_start", "buffer_s", "horizon_s",
                                "step_s", "max_iter"), pl, src))
    if 2 * opts.stroke_margin >= platform.stroke:
        # name the key the file gave: a stroke written in metres is the likelier typo
        key = "[platform] stroke_mm" if "stroke_mm" in data.get("platform", {}) \
            else "[planner] stroke_margin_mm"
        raise input_error(f"a stroke of {platform.stroke * 1e3:g} mm leaves nothing inside "
                          f"the stroke margins of {opts.stroke_margin * 1e3:g} mm at each end "
                          f"(the stroke is in mm: 150 for the paper's platform)", src, key=key)
    if opts.horizon and opts.horizon < 4 * dt:
        raise input_error(f"horizon_s = {opts.horizon:g} s holds fewer than 4 knots of "
                          f"{dt:g} s", src, key="[planner] horizon_s")
    if opts.step and opts.horizon and opts.step >= opts.horizon:
        raise input_error("step_s must be shorter than horizon_s", src, key="[planner] step_s")
    initial = PLANNER["initial"].read(pl, src)

    base = motion.base_from_config(data.get("base", {}), src)
    duration = float(base.duration_s)
    if duration < dt:
        raise input_error(f"the horizon ({duration:g} s) is shorter than one knot "
                          f"({dt:g} s)", src, key="[base] duration_s")

    kind, pose, path, wo, wo_period, tool = _parse_reference(data.get("reference", {}),
                                                             platform, dt, duration, src)
    smoothing = _parse_smoothing(data.get("smoothing", {}), dt, duration, base, src)
    rate = smoothing.rate_hz
    export = _parse_export(data.get("export", {}), rate, src)
    spec = _parse_spec(data.get("spec", {}), src)
    # the planner spends the platform's freedom where the spec is tight: a dead band
    band = (1.0 - PLANNER["spec_margin"].read(pl, src)) * spec
    opts = replace(opts, dead_band=tuple(float(v) for v in band),
                   tool_point=None if tool is None else tuple(float(v) for v in tool))
    controller = _parse_controller(data.get("controller", {}), src, rate)
    payload = Payload.from_mapping(data.get("payload", {}), src)
    env = data.get("environment", {})
    reject_unknown(env, ENVIRONMENT, src, "environment")
    gravity = ENVIRONMENT["gravity_m_s2"].read(env, src)
    # the planner keeps the force and power limits with the legs carrying the payload
    # (no payload: None, the options' default)
    opts = replace(opts, payload=None if payload == Payload() else payload, gravity=gravity)
    return Problem(source=src, name=name, description=desc, platform=platform, base=base,
                   duration=duration, reference_kind=kind, reference_pose=pose,
                   reference_path=path, washout=tuple(wo), washout_period=wo_period,
                   planner=opts, initial=initial, smoothing=smoothing, export=export,
                   spec=spec, controller=controller, tool_point=tool, payload=payload,
                   gravity=gravity)


def _parse_reference(ref: Mapping, platform: Platform, dt: float, duration: float, src):
    """``[reference]``: ``(kind, pose (6,) SI, path or None, washout DOFs, washout period s,
    tool point (3,) m or None)``."""
    K = REFERENCE
    reject_unknown(ref, K, src, "reference")
    kind = K["kind"].read(ref, src)
    tool = K["tool_point_m"].read(ref, src)
    tool = None if tool is None else np.asarray(tool, float)
    pose = K["pose_mm_deg"].read(ref, src)
    if pose is None:
        pose = platform.home_pose()
        if tool is not None:          # the tool point where it is at home
            pose = pose + np.concatenate([tool, np.zeros(3)])
    else:
        pose = pose * np.array([1e-3] * 3 + [DEG] * 3)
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
            fname = K["file"].read(ref, src)
            fpath = os.path.join(os.path.dirname(os.path.abspath(src)) if src else os.getcwd(),
                                 fname)
            fc = K["cutoff_hz"].read(ref, src)
            path = motion.load_base_csv(fpath, cutoff_hz=fc)
        else:
            table = {"kind": "sines", "sines": ref["sines"], "duration_s": duration,
                     "offset_mm_deg": list(pose * np.array([1e3] * 3 + [1 / DEG] * 3))}
            path = motion.base_from_config(table, src, section="reference")
    wo = ref.get("washout", list(K["washout"].default))
    if not isinstance(wo, list) or not all(isinstance(d, str) and d in POSE_DOFS for d in wo):
        raise input_error(f"expected a list of DOF names from {list(POSE_DOFS)}, got {wo!r}",
                          src, key="[reference] washout")
    wo_period = K["washout_period_s"].read(ref, src)
    if wo and wo_period < 4 * dt:
        raise input_error("washout_period_s must span several knots", src,
                          key="[reference] washout_period_s")
    return kind, pose, path, wo, wo_period, tool


def _parse_smoothing(sm: Mapping, dt: float, duration: float, base, src) -> SmoothingOptions:
    """``[smoothing]``: the controller rate (a whole multiple of ``1 / dt``) and the flags."""
    reject_unknown(sm, SMOOTHING, src, "smoothing")
    rate = SMOOTHING["rate_hz"].read(sm, src)
    ticks = dt * rate
    if abs(ticks - round(ticks)) > 1e-6 or round(ticks) < 1:
        raise input_error(f"the controller rate {rate:g} Hz does not fit the knot period "
                          f"{dt:g} s (dt * rate = {ticks:g} must be a whole number)", src,
                          key="[smoothing] rate_hz")
    from .bounds import check_run_size, wave_components  # no run may allocate terabytes on a typo
    check_run_size(duration, dt, rate, src, wave_components(base))
    return SmoothingOptions(rate_hz=rate, **read_fields(SMOOTHING, ("homing", "parking"), sm,
                                                        src))


def _parse_export(ex: Mapping, rate: float, src) -> ExportOptions:
    """``[export]``: formats, a rate dividing the controller ``rate`` (Hz), units, C type."""
    reject_unknown(ex, EXPORT, src, "export")
    formats = ex.get("formats", list(EXPORT["formats"].default))
    if not isinstance(formats, list) or not formats or \
            not all(f in keys.EXPORT_FORMATS for f in formats):
        raise input_error("expected a list from [\"csv\", \"json\", \"npz\", \"h\"]", src,
                          key="[export] formats")
    erate = EXPORT["rate_hz"].read(ex, src, rate)
    ratio = rate / erate
    if abs(ratio - round(ratio)) > 1e-9:
        raise input_error(f"the export rate {erate:g} Hz must divide the controller rate "
                          f"{rate:g} Hz", src, key="[export] rate_hz")
    return ExportOptions(formats=tuple(formats), rate_hz=erate,
                         **read_fields(EXPORT, ("units", "c_type"), ex, src))


def _parse_spec(table, src) -> np.ndarray:
    """[spec] -> (6,) SI tolerances, each >= 0 (mm for x, y, z; deg for rx, ry, rz)."""
    reject_unknown(table, SPEC, src, "spec")
    return np.array([k.read(table, src) for k in SPEC.values()])


def _parse_controller(table, src, setpoint_rate: float) -> ControllerOptions:
    """[controller] -> :class:`ControllerOptions` (SI), bounds checked."""
    sec = "controller"
    K = CONTROLLER
    reject_unknown(table, K, src, sec)
    rate = K["rate_hz"].read(table, src)
    ratio = setpoint_rate / rate
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        raise input_error(f"the control rate {rate:g} Hz must divide the setpoint rate "
                          f"([smoothing] rate_hz = {setpoint_rate:g} Hz)", src,
                          key=f"[{sec}] rate_hz")
    mpc_rate = K["mpc_rate_hz"].read(table, src)
    ratio = rate / min(mpc_rate, rate)
    if abs(ratio - round(ratio)) > 1e-6:
        raise input_error(f"the MPC rate {mpc_rate:g} Hz must divide the control rate "
                          f"([controller] rate_hz = {rate:g} Hz)", src,
                          key=f"[{sec}] mpc_rate_hz")
    horizon = K["horizon_s"].read(table, src)
    if horizon < 4 / min(mpc_rate, rate) - 1e-9:
        raise input_error(f"horizon_s = {horizon:g} s holds fewer than 4 MPC periods of "
                          f"{1 / min(mpc_rate, rate):g} s", src, key=f"[{sec}] horizon_s")
    latency = K["latency_s"].read(table, src)
    # one number for every DOF, or six
    noise = table.get("noise_mm_deg", 0.0)
    if isinstance(noise, (int, float)) and not isinstance(noise, bool):
        noise = [noise] * 6
    noise = replace(K["noise_mm_deg"], kind="numbers", length=6).read(
        {"noise_mm_deg": noise}, src)
    predictor = K["predictor"].read(table, src)
    order = int(K["ar_order"].read(table, src))
    step = K["ar_step_s"].read(table, src)
    window = K["ar_window_s"].read(table, src)
    if window < 3 * order * step:
        raise input_error(f"ar_window_s = {window:g} s is too short to fit {order} lags of "
                          f"{step:g} s (at least {3 * order * step:g} s)", src,
                          key=f"[{sec}] ar_window_s")
    seed = int(K["seed"].read(table, src))
    history = K["mru_history_s"].read(table, src)
    band = K["dead_band"].read(table, src)
    mru_position = tuple(float(x) for x in K["mru_position_m"].read(table, src))
    return ControllerOptions(rate_hz=rate, horizon_s=horizon, latency_s=latency,
                             noise=tuple(float(x) for x in noise * SPEC_TO_SI),
                             predictor=predictor, ar_order=order, ar_window_s=window,
                             ar_step_s=step, seed=seed, dead_band=band, mru_history_s=history,
                             mru_format=K["mru_format"].read(table, src),
                             mru_position_m=mru_position,
                             mru_heading_ref=K["mru_heading_ref_deg"].read(table, src),
                             mpc_rate_hz=mpc_rate,
                             realtime=K["realtime"].read(table, src))


def load_problem(path: str | os.PathLike) -> Problem:
    """Read and validate a problem file."""
    return parse_problem(load_toml(path), str(path))


#: The built-in default problem: the paper's platform on a model-scale sea state (1:10
#: Froude scale of Hs 0.6 m, Tp 9 s) under a gangway-like tolerance spec: tight heave,
#: roll and pitch, loose surge, sway and yaw.  Exact inversion cannot follow this sea
#: within the leg speed limit; the planner spends the loose DOFs' freedom (the spec is
#: its dead band) and the plan stays within spec everywhere, every limit kept: exit 0,
#: with a solver status other than reference_feasible.  The top carries a 40 kg payload
#: (a 0.5 m disc), so the run shows the actuators' force and power margins.
DEFAULT_PROBLEM_TOML = """
[problem]
name = "default"
description = "Paper platform on a 1:10 model-scale sea state (Hs 0.6 m, Tp 9 s full scale) beyond exact inversion's reach, held within a gangway-like spec (z 5 mm, roll and pitch 0.5 deg)."

[platform]
preset = "paper"

[payload]
mass_kg = 40.0
com_m = [0.0, 0.0, 0.05]
inertia_kg_m2 = [0.65, 0.65, 1.25, 0.0, 0.0, 0.0]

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

"""The key schema: every key of the ``[platform]`` table and of the problem file's
``[problem]``, ``[reference]``, ``[planner]``, ``[smoothing]``, ``[export]``, ``[spec]``
and ``[controller]`` sections, declared once.

A :class:`Key` (:mod:`stewart_plan.key_schema`) holds the key's name, unit, SI factor,
default, accepted range, documentation and the field it fills.  The loaders read values through it
(:meth:`Key.read`), the dataclasses take their defaults from it, the ranges of
:data:`stewart_plan.bounds.BOUNDS` come from it and ``docs/make_key_tables.py``
renders ``docs/keys.md`` from it.  Defaults are SI (what the field holds); ranges are in
the key's own unit, inclusive.
"""
from __future__ import annotations

import math

from .files import POSE_DOFS
# the schema's mechanism, re-exported: readers take every name of the schema from here
from .key_schema import DEG, KINDS, Key, problem_table, read_fields, section  # noqa: F401

# --------------------------------------------------------------------------- [platform]
#: the paper's platform (Mohamed & Ali, Table 1, §4.1)
PAPER_RADIUS = 0.184                                        # m
PAPER_ALPHA_U = (15.0, 105.0, 135.0, 225.0, 255.0, 345.0)   # deg
PAPER_ALPHA_B = (45.0, 75.0, 165.0, 195.0, 285.0, 315.0)    # deg
PAPER_Z_MIN = 0.415705     # lowest joint-plane height at zero rotation, m (paper §4.1)
PAPER_STROKE = 0.150       # m


def paper_min_length() -> float:
    """l_min from the paper's lowest height: every leg spans the same horizontal chord
    2 r sin(15 deg) at zero rotation, m."""
    chord = 2 * PAPER_RADIUS * math.sin(15 * DEG)
    return math.hypot(PAPER_Z_MIN, chord)


#: the paper preset's legs and actuator limits: our own assumptions for a small electric
#: linear actuator of the 150 mm stroke class (ball screw, ~100 mm/s): a 1.5 kg motor
#: and cylinder, a 0.4 kg rod, 1 kN each way, 150 W per leg and a 500 W supply
PAPER_LEG = {
    "cylinder_mass_kg": 1.5, "cylinder_com_m": 0.12, "cylinder_inertia_kg_m2": 0.012,
    "rod_mass_kg": 0.4, "rod_com_m": 0.12, "rod_inertia_kg_m2": 0.002,
    "max_push_force_N": 1000.0, "max_pull_force_N": 1000.0, "max_leg_power_W": 150.0,
    "max_total_power_W": 500.0,
}
PRESETS = ("paper", "offshore", "none")

_LIMIT = dict(unit="deg", si=DEG, range=(0.01, 90.0), sign="positive")
PLATFORM = section(
    "platform",
    Key("preset", "start from this platform, then apply the keys below: \"paper\" (the "
        "paper's platform with assumed small electric actuators), \"offshore\" (a "
        "full-scale gangway-class platform, docs/design.md) or \"none\" (the paper's "
        "geometry with massless legs and no force or power limits)",
        kind="string", default="paper", choices=PRESETS),
    Key("name", "a name shown in reports (\"custom\" once any geometry or limit key is "
        "given)", kind="string", default="paper", field="name"),
    Key("joint_model", "\"paper\" (|psi|, |gamma| <= joint_limit_deg) or \"hardware\" "
        "(|psi|, |gamma| <= universal_limit_deg and tilt <= spherical_limit_deg)",
        kind="string", default="paper", choices=("paper", "hardware"), field="joint_model"),
    Key("radius_mm", "sets both radius_upper_mm and radius_lower_mm", unit="mm", si=1e-3,
        range=(1.0, 1e5), sign="positive", shown="(unset)"),
    Key("radius_upper_mm", "r_U: radius of the upper anchor circle", unit="mm", si=1e-3,
        default=PAPER_RADIUS, range=(1.0, 1e5), sign="positive", field="radius_upper"),
    Key("radius_lower_mm", "r_B: radius of the lower anchor circle", unit="mm", si=1e-3,
        default=PAPER_RADIUS, range=(1.0, 1e5), sign="positive", field="radius_lower"),
    Key("anchors_upper_deg", "alpha_U1..alpha_U6: angles of the upper anchors P_i in the "
        "upper frame", unit="deg", si=DEG, kind="numbers",
        default=tuple(a * DEG for a in PAPER_ALPHA_U), range=(-720.0, 720.0),
        field="anchors_upper"),
    Key("anchors_lower_deg", "alpha_B1..alpha_B6: angles of the lower anchors O_i in the "
        "lower frame", unit="deg", si=DEG, kind="numbers",
        default=tuple(a * DEG for a in PAPER_ALPHA_B), range=(-720.0, 720.0),
        field="anchors_lower"),
    Key("min_length_mm", "l_min: joint-to-joint leg length at zero stroke", unit="mm",
        si=1e-3, default=paper_min_length(), range=(1.0, 1e5), sign="positive",
        field="min_length",
        shown=f"{paper_min_length() * 1e3:.6g} (from the paper's lowest height 415.705 mm)"),
    Key("stroke_mm", "S: actuator travel; stroke D_i = l_i - l_min must stay in [0, S]",
        unit="mm", si=1e-3, default=PAPER_STROKE, range=(0.01, 1e5), sign="positive",
        field="stroke"),
    Key("joint_limit_deg", "paper model: bound on |psi_i| and |gamma_i| (paper eq. 51)",
        default=24.25 * DEG, field="joint_limit", **_LIMIT),
    Key("universal_limit_deg", "hardware model: bound on |psi_i| and |gamma_i| (universal "
        "joint)", default=32.25 * DEG, field="universal_limit", **_LIMIT),
    Key("spherical_limit_deg", "hardware model: bound on the spherical-joint tilt",
        default=24.25 * DEG, field="spherical_limit", **_LIMIT),
    # a small electric linear actuator (150 mm stroke class, ball-screw, ~100 mm/s
    # no-load speed): the paper gives no actuator limits
    Key("max_speed_mm_s", "actuator speed limit |dl/dt|", unit="mm/s", si=1e-3,
        default=0.100, range=(1e-3, 1e6), sign="positive", field="max_speed"),
    Key("max_accel_mm_s2", "actuator acceleration limit |d2l/dt2|", unit="mm/s²", si=1e-3,
        default=1.000, range=(1e-3, 1e8), sign="positive", field="max_accel"),
    Key("max_jerk_mm_s3", "actuator jerk limit |d3l/dt3|", unit="mm/s³", si=1e-3,
        default=20.0, range=(1e-3, 1e10), sign="positive", field="max_jerk"),
    Key("min_conditioning", "singularity guard: smallest allowed inverse condition number "
        "of J_U (rotation columns scaled by r_U)", default=0.02, range_doc="[0, 1)",
        field="min_conditioning"),
    # the legs' two bodies (docs/design.md, "Dynamics"); the defaults are the paper
    # preset's assumed small electric actuator (PAPER_LEG); preset "none": massless legs
    Key("cylinder_mass_kg", "mass of a leg's cylinder (the body hinged at the lower joint)",
        unit="kg", default=PAPER_LEG["cylinder_mass_kg"], range=(0.0, 1e6),
        sign="nonnegative", field="cylinder_mass"),
    Key("cylinder_com_m", "distance of the cylinder's centre of mass from the lower joint, "
        "along the leg", unit="m", default=PAPER_LEG["cylinder_com_m"], range=(0.0, 100.0),
        sign="nonnegative", field="cylinder_com"),
    Key("cylinder_inertia_kg_m2", "the cylinder's transverse moment of inertia about its "
        "centre of mass (its spin about the leg axis carries none)", unit="kg m²",
        default=PAPER_LEG["cylinder_inertia_kg_m2"], range=(0.0, 1e8), sign="nonnegative",
        field="cylinder_inertia"),
    Key("rod_mass_kg", "mass of a leg's rod (the body hinged at the upper joint)",
        unit="kg", default=PAPER_LEG["rod_mass_kg"], range=(0.0, 1e6), sign="nonnegative",
        field="rod_mass"),
    Key("rod_com_m", "distance of the rod's centre of mass from the upper joint, along the "
        "leg", unit="m", default=PAPER_LEG["rod_com_m"], range=(0.0, 100.0),
        sign="nonnegative", field="rod_com"),
    Key("rod_inertia_kg_m2", "the rod's transverse moment of inertia about its centre of "
        "mass", unit="kg m²", default=PAPER_LEG["rod_inertia_kg_m2"], range=(0.0, 1e8),
        sign="nonnegative", field="rod_inertia"),
    Key("max_push_force_N", "actuator force limit pushing the joints apart (absent under "
        "preset \"none\": not checked)", unit="N", default=PAPER_LEG["max_push_force_N"],
        range=(1e-3, 1e9), sign="positive", field="max_push_force"),
    Key("max_pull_force_N", "actuator force limit pulling the joints together, a positive "
        "number", unit="N", default=PAPER_LEG["max_pull_force_N"], range=(1e-3, 1e9),
        sign="positive", field="max_pull_force"),
    Key("max_leg_power_W", "limit of |F dl/dt| per leg", unit="W",
        default=PAPER_LEG["max_leg_power_W"], range=(1e-3, 1e10), sign="positive",
        field="max_leg_power"),
    Key("max_total_power_W", "limit of the sum over the legs of max(F dl/dt, 0)", unit="W",
        default=PAPER_LEG["max_total_power_W"], range=(1e-3, 1e11), sign="positive",
        field="max_total_power"),
)

# --------------------------------------------------------------------------- [payload]
PAYLOAD = section(
    "payload",
    Key("mass_kg", "mass carried by the upper platform (its own and the load's)",
        unit="kg", default=0.0, range=(0.0, 1e8), sign="nonnegative", field="mass_kg"),
    Key("com_m", "its centre of mass [x, y, z] in the upper frame, from the centre of the "
        "upper joint plane", unit="m", kind="numbers", length=3, range=(-100.0, 100.0),
        default=(0.0, 0.0, 0.0), shown="[0, 0, 0]", field="com_m"),
    Key("inertia_kg_m2", "its inertia tensor about the centre of mass, upper frame: [Ixx, "
        "Iyy, Izz, Ixy, Ixz, Iyz], the tensor's own entries (not products of inertia of "
        "the opposite sign); positive semidefinite, each principal moment at most the sum "
        "of the other two", unit="kg m²", kind="numbers", length=6, range=(-1e10, 1e10),
        default=(0.0,) * 6, shown="[0, 0, 0, 0, 0, 0]", field="inertia_kg_m2"),
)

ENVIRONMENT = section(
    "environment",
    Key("gravity_m_s2", "gravitational acceleration, along world -z", unit="m/s²",
        default=9.80665, range=(0.0, 100.0), sign="nonnegative", field="gravity"),
)

# --------------------------------------------------------------------------- [problem]
PROBLEM = section(
    "problem",
    Key("name", "a short name shown in reports", kind="string", shown="file name",
        field="name"),
    Key("description", "what the problem shows", kind="string", default="",
        field="description"),
)

REFERENCE = section(
    "reference",
    Key("kind", "\"hold\" (a fixed world pose) or \"path\" (a task path)", kind="string",
        default="hold", choices=("hold", "path"), field="reference_kind"),
    Key("pose_mm_deg", "\"hold\": the pose held; \"path\" with sines: the path's centre",
        unit="mm, deg", kind="numbers", length=6, range=(-1e5, 1e5),
        shown="home pose [0, 0, z_home, 0, 0, 0] (of the tool point: + tool_point_m)",
        field="reference_pose"),
    Key("tool_point_m", "the point the reference is for (gangway tip, hook, sensor), in "
        "the upper-platform frame from the centre of its joint plane: the reference, the "
        "residual, [spec] and the planner's cost are then that point's pose (its world "
        "position, the platform's orientation)", unit="m", kind="numbers", length=3,
        range=(-1e4, 1e4), shown="(none: the centre)", field="tool_point"),
    Key("file", "\"path\": CSV of upper poses t_s,x_m,...,rz_deg (base-CSV columns), must "
        "cover the horizon", kind="string", shown="(none)"),
    Key("cutoff_hz", "\"path\" from a file: smoothing cut-off for its rates", unit="Hz",
        default=5.0, range=(1e-3, 1e4), sign="positive"),
    Key("sines", "\"path\": [[reference.sines]] entries dof, amplitude_mm | amplitude_deg, "
        "period_s, phase_deg, added to pose_mm_deg", kind="other", shown="[]"),
    Key("washout", "DOFs whose slow base motion the reference follows, e.g. "
        "[\"x\", \"y\", \"rz\"]", kind="other", default=(), shown="[]", field="washout"),
    Key("washout_period_s", "cut-off period of the washout low-pass", unit="s",
        default=20.0, range=(1e-3, 1e6), sign="positive", field="washout_period"),
)

_FRACTION = dict(unit="fraction", kind="fraction", range=(0.0, 0.99))
PLANNER = section(
    "planner",
    Key("dt_s", "knot period", unit="s", default=0.01, range=(1e-4, 1.0), sign="positive",
        field="dt"),
    Key("weights", "deviation weight per DOF", unit="1/mm, 1/deg", kind="numbers", length=6,
        default=(1.0,) * 6, range=(0.0, 1e6), field="weights"),
    Key("jerk_weight_s", "tau: a deviation jerk J costs like a deviation J*tau^3", unit="s",
        default=0.02, range=(0.0, 10.0), sign="nonnegative", field="jerk_weight"),
    Key("stroke_margin_mm", "kept from both stroke ends", unit="mm", si=1e-3, default=0.5e-3,
        range=(0.0, 1e4), sign="nonnegative", field="stroke_margin"),
    Key("joint_margin_deg", "kept from the joint limits", unit="deg", si=DEG,
        default=0.1 * DEG, range=(0.0, 45.0), sign="nonnegative", field="joint_margin"),
    Key("speed_margin", "of the speed limit kept free", default=0.01, field="speed_margin",
        **_FRACTION),
    Key("accel_margin", "of the acceleration limit kept free", default=0.01,
        field="accel_margin", **_FRACTION),
    Key("jerk_margin", "of the jerk limit kept free between knots", default=0.05,
        field="jerk_margin", **_FRACTION),
    Key("spec_margin", "of each [spec] tolerance kept free: the planner's dead band is "
        "(1 - spec_margin) x the spec, so what a limit forces beyond the band and the "
        "smoothing's error stay within spec", default=0.2, **_FRACTION),
    Key("singularity_margin", "kept above min_conditioning by the planner's (smooth, "
        "conservative) guard", default=0.01, field="singularity_margin", **_FRACTION),
    Key("force_margin", "of the push and pull force limits kept free", default=0.01,
        field="force_margin", **_FRACTION),
    Key("power_margin", "of the leg and total power limits kept free", default=0.01,
        field="power_margin", **_FRACTION),
    Key("solver", "\"sqp\" (Gauss-Newton SQP on a banded interior-point QP solver) or "
        "\"ipopt\" (also the fallback)", kind="string", default="sqp",
        choices=("sqp", "ipopt"), field="solver"),
    Key("control_interval_s", "interval over which the deviation's jerk is constant "
        "(rounded to whole knots); where it reacts too late the planner retries with one "
        "knot", unit="s", default=0.03, range=(0.0, 60.0), sign="positive",
        field="control_interval"),
    Key("control_every", "knots per control interval; overrides control_interval_s (1: "
        "jerk constant between knots)", unit="knots", kind="integer", default=0,
        range=(0, 10000), sign="nonnegative", shown="0 (from control_interval_s)",
        field="control_every"),
    Key("coarse_start", "the SQP first plans on one knot per control interval (a free "
        "start first on a spline of twice the interval), then on every knot from that plan "
        "(hard cases in about half the time)", unit="bool", kind="bool", default=True,
        field="coarse_start"),
    Key("windows", "optimise only around where exact inversion breaks a limit", unit="bool",
        kind="bool", default=True, field="windows"),
    Key("buffer_s", "transition kept free on each side of such a place", unit="s",
        default=1.5, range=(0.0, 3600.0), sign="nonnegative", field="buffer"),
    Key("horizon_s", "receding-horizon window", unit="s", default=0.0,
        range=(0.0, 86400.0), sign="nonnegative", shown="0 (single shot)", field="horizon"),
    Key("step_s", "receding-horizon step", unit="s", default=0.0, range=(0.0, 86400.0),
        sign="nonnegative", shown="horizon_s / 2", field="step"),
    Key("max_iter", "SQP (or IPOPT) iterations per solve", kind="integer", default=200,
        range=(1, 10000), sign="positive", field="max_iter"),
    Key("initial", "\"auto\" (the reference's own state at t = 0 when it keeps every limit, "
        "else the planner chooses the start), \"reference\" (strict: refuse an unreachable "
        "start) or \"home\" (legs at mid-stroke, riding the base)", kind="string",
        default="auto", choices=("auto", "reference", "home"), field="initial"),
)

SMOOTHING = section(
    "smoothing",
    Key("rate_hz", "controller rate of the setpoints", unit="Hz", default=1000.0,
        range=(1.0, 1e5), sign="positive", field="rate_hz"),
    Key("homing", "add a homing move from mid-stroke before t = 0", unit="bool", kind="bool",
        default=True, field="homing"),
    Key("parking", "add a parking move to mid-stroke after the end", unit="bool",
        kind="bool", default=True, field="parking"),
)

EXPORT_FORMATS = ("csv", "json", "npz", "h")
EXPORT = section(
    "export",
    Key("formats", "setpoint files to write", kind="other", default=EXPORT_FORMATS,
        field="formats"),
    Key("rate_hz", "rate of the exported files (must divide it)", unit="Hz",
        range=(1e-3, 1e5), sign="positive", shown="controller rate", field="rate_hz"),
    Key("units", "\"mm\" or \"m\" in setpoints.csv and the C header", kind="string",
        default="mm", choices=("mm", "m"), field="units"),
    Key("c_type", "\"float\" or \"int32\" (micrometres) in setpoints.h", kind="string",
        default="float", choices=("float", "int32"), field="c_type"),
)

#: [spec] tolerances, in POSE_DOFS order
SPEC = section(
    "spec",
    *(Key(f"{d}_{'mm' if j < 3 else 'deg'}",
          f"allowed |{d} - reference {d}| of the upper pose (0: exact)",
          unit="mm" if j < 3 else "deg", si=1e-3 if j < 3 else DEG, default=0.0,
          range=(0.0, 1000.0) if j < 3 else (0.0, 180.0), sign="nonnegative",
          shown="0 (exact)") for j, d in enumerate(POSE_DOFS)),
)

PREDICTORS = ("hold", "constant_velocity", "ar", "oracle")
#: the MRU telegram formats (stewart_plan.control.telegrams)
MRU_FORMATS = ("csv", "psxn23", "em3000", "tss1")
#: [controller] realtime: the set-up where the system permits it, or none
REALTIME_MODES = ("auto", "off")
CONTROLLER = section(
    "controller",
    Key("rate_hz", "control rate: one leg target (and one MRU sample in simulate) per "
        "period; must divide [smoothing] rate_hz", unit="Hz", default=50.0, range=(1e-3, 1000.0),
        field="rate_hz"),
    Key("mpc_rate_hz", "MPC rate: one plan per period, in its own process beside the "
        "control loop (used one MPC period after it began); at most rate_hz, which it "
        "must divide; the MPC's knot period", unit="Hz", default=50.0, range=(1e-3, 1000.0),
        shown="50 (at most rate_hz)", field="mpc_rate_hz"),
    Key("horizon_s", "MPC window (at least 4 control periods, at most 30 s)", unit="s",
        default=2.0, range=(1e-3, 30.0), field="horizon_s"),
    Key("latency_s", "measurement delay of the MRU (0..1 s)", unit="s", default=0.02,
        range=(0.0, 1.0), field="latency_s"),
    Key("noise_mm_deg", "MRU noise standard deviation per DOF (one number or six: x, y, z "
        "in mm, rx, ry, rz in deg)", unit="mm, deg", kind="other", default=(0.0,) * 6,
        range=(0.0, 1000.0), shown="0", field="noise"),
    Key("predictor", "base prediction over the window from past measurements: \"hold\", "
        "\"constant_velocity\", \"ar\" (autoregressive, fitted online) or \"oracle\" (the "
        "true future)", kind="string", default="ar", choices=PREDICTORS, field="predictor"),
    Key("ar_order", "\"ar\": the largest number of lags (1..64); the model uses one lag per "
        "6 lag-spaced samples of its history, at least 8 (or ar_order)", kind="integer",
        default=30, range=(1, 64), field="ar_order"),
    Key("ar_window_s", "\"ar\": sliding window the model is fitted on", unit="s",
        default=60.0, range=(1e-3, 3600.0), field="ar_window_s"),
    Key("ar_step_s", "\"ar\": spacing of the lags (rounded to whole MRU periods)", unit="s",
        default=0.1, range=(1e-3, 10.0), field="ar_step_s"),
    Key("seed", "seed of the simulated MRU noise", kind="integer", default=0,
        range=(0, 2**32 - 1), field="seed"),
    Key("mru_history_s", "simulate: MRU history the predictor has from before the start "
        "(a recorded log gives none before its first sample); 0: the controller starts "
        "cold", unit="s", default=0.0, range=(0.0, 3600.0), field="mru_history_s"),
    Key("dead_band", "the MPC honours the planner's dead band ((1 - spec_margin) x [spec]); "
        "off by default: with every DOF banded its step is 1.6x slower (p99 4x) for no "
        "more time within spec", kind="bool", default=False, field="dead_band"),
    Key("mru_format", "the MRU's telegrams: \"csv\" (t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg), "
        "\"psxn23\" (NMEA $PSXN,23), \"em3000\" (Kongsberg EM Attitude 3000 binary) or "
        "\"tss1\" (TSS1 ASCII); serve reads them (--mru-format overrides), simulate "
        "passes its MRU through the same encoder and parser (csv: unchanged)",
        kind="string", default="csv", choices=MRU_FORMATS, field="mru_format"),
    Key("mru_position_m", "where the MRU sits, in the base (deck) frame from the base's "
        "origin: its motion is carried to the base as a rigid body (serve), and simulate's "
        "MRU measures there", unit="m", kind="numbers", length=3, default=(0.0, 0.0, 0.0),
        range=(-1e4, 1e4), shown="[0, 0, 0]", field="mru_position_m"),
    Key("mru_heading_ref_deg", "the true heading (clockwise from north) of rz = 0 for the "
        "formats that carry an absolute heading (psxn23, em3000): rz = -(heading - this), "
        "wrapped to (-180, 180]", unit="deg", si=DEG, range=(0.0, 360.0),
        sign="nonnegative", shown="the first heading taken", field="mru_heading_ref"),
    Key("realtime", "the fast loop's real-time set-up, in serve and simulate --paced: "
        "\"auto\" (where the system permits it: memory locked, a core of its own, "
        "SCHED_FIFO; the MPC's process on the other cores, niced) or \"off\"",
        kind="string", default="auto", choices=REALTIME_MODES, field="realtime"),
)

# --------------------------------------------------------------------------- [base]
BASE_KINDS = ("rest", "sines", "sea_state", "csv")
_SEA = dict(kinds="sea_state")
BASE = section(
    "base",
    Key("kind", '"rest" | "sines" | "sea_state" | "csv"', kind="string", default="rest",
        choices=BASE_KINDS, shown="rest", kinds="all"),
    Key("duration_s", "planning horizon, from t = 0", unit="s", default=20.0,
        range=(1e-3, 86400.0), sign="positive", shown="20 (csv: to the log's end)",
        kinds="all"),
    Key("ramp_s", "fade the motion in from its offset (at rest) over this time", unit="s",
        default=0.0, range=(0.0, 86400.0), sign="nonnegative", shown="0 (no ramp)",
        kinds="sines, sea_state"),
    Key("offset_mm_deg", "mean base pose x, y, z (mm), rx, ry, rz (deg)", unit="mm, deg",
        kind="numbers", length=6, range=(-1e5, 1e5), shown="[0, 0, 0, 0, 0, 0]",
        kinds="rest, sines, sea_state"),
    Key("sines", "array of tables [[base.sines]], one sine each", kind="other", shown="[]",
        kinds="sines"),
    Key("hs_m", "significant wave height (full scale)", unit="m", range=(1e-6, 100.0),
        sign="positive", shown="(required)", **_SEA),
    Key("tp_s", "spectral peak period (full scale)", unit="s", range=(0.01, 1000.0),
        sign="positive", shown="(required)", **_SEA),
    Key("gamma", "JONSWAP peak enhancement, >= 1 (1 = Pierson-Moskowitz)", default=3.3,
        range=(1.0, 20.0), **_SEA),
    Key("heading_deg", "direction of wave travel relative to the vessel's x axis (0 "
        "following, 90 beam, 180 head seas)", unit="deg", default=150.0,
        range=(-3600.0, 3600.0), shown="150", **_SEA),
    Key("seed", "seed of the random phases and frequency jitter", kind="integer", default=0,
        range=(0, 2**32 - 1), sign="nonnegative", **_SEA),
    Key("scale", "Froude scale 1:lambda (lengths / lambda, times / sqrt(lambda))",
        default=1.0, range=(1e-3, 1e4), sign="positive", **_SEA),
    Key("n_components", "number of wave components", kind="integer", default=200,
        range=(1, 5000), sign="positive", **_SEA),
    Key("amplitudes", '"deterministic": a_k = sqrt(2 S(omega_k) dw); "rayleigh": '
        'Rayleigh-distributed, seeded (a Gaussian sea, expected m0 = Hs^2/16 exactly; the '
        'default of operability sweeps)', kind="string", default="deterministic",
        choices=("deterministic", "rayleigh"), **_SEA),
    Key("speed_m_s", "forward speed of the vessel along its +x (full scale): the waves "
        "are met at the encounter frequency omega - omega^2 U cos(heading) / g (or "
        "speed_kn)", unit="m/s", default=0.0, range=(0.0, 50.0), sign="nonnegative",
        shown="0", **_SEA),
    Key("speed_kn", "forward speed in knots (1 kn = 1852/3600 m/s)", unit="kn",
        si=1852.0 / 3600.0, range=(0.0, 100.0), sign="nonnegative", alias_of="speed_m_s",
        shown="0",
        **_SEA),
    Key("spreading_exponent", "s of the cos-2s directional spreading "
        "D ~ cos^(2s)((theta - heading_deg) / 2): a short-crested sea (needs a "
        "multi-heading rao_file or the parametric RAOs)", range=(1e-3, 1000.0),
        sign="positive", shown="(none: long-crested)", **_SEA),
    Key("n_directions", "directions of a short-crested sea, odd (the mean heading is one "
        "of them), spaced 360/n_directions deg round the circle; each carries "
        "n_components components", kind="integer", default=15, range=(1, 361),
        sign="positive", **_SEA),
    Key("rao", '"default" (generic parametric RAOs) or per-DOF override tables '
        '[base.rao.<dof>]', kind="other", shown='"default"', **_SEA),
    Key("rao_file", "RAO table CSV (period_s or freq_hz, <dof>_amp_<unit>_m, "
        "<dof>_phase_deg), relative to the problem file; with a heading_deg column (the "
        "rao.csv of stewart-plan rao) it is interpolated at heading_deg; "
        "\"builtin:box_barge\" is the shipped table of the default barge", kind="string",
        shown="(none)", **_SEA),
    Key("platform_position_m", "the platform base's origin relative to the point whose "
        "motion the kind gives (sea_state: the RAO reference point, the centre of gravity "
        "for stewart-plan rao tables), vessel frame x forward, y port, z up; sea_state: "
        "full scale", unit="m", kind="numbers", length=3, range=(-1e4, 1e4),
        shown="[0, 0, 0]", kinds="sines, sea_state, csv"),
    Key("file", "base log CSV t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg, relative to the "
        "problem file", kind="string", shown="(required)", kinds="csv"),
    Key("time_offset_s", "skip this much of the log: t = 0 is the log's first time plus "
        "this", unit="s", default=0.0, range=(0.0, 1e7), sign="nonnegative", kinds="csv"),
    Key("cutoff_hz", "smoothing cut-off for rates and accelerations", unit="Hz",
        default=5.0, range=(1e-3, 1e4), sign="positive", kinds="csv"),
)

#: each [[base.sines]] entry (also [[reference.sines]])
BASE_SINES = section(
    "base.sines",
    Key("dof", "x, y, z, rx, ry or rz", kind="string", choices=POSE_DOFS,
        shown="(required)", kinds="sines"),
    Key("amplitude_mm", "amplitude of a translation (or amplitude_m in m)", unit="mm",
        si=1e-3, range=(0.0, 1e5), sign="nonnegative", shown="(required for x, y, z)",
        kinds="sines"),
    Key("amplitude_m", "amplitude of a translation, m", unit="m", range=(0.0, 100.0),
        sign="nonnegative", alias_of="amplitude_mm", kinds="sines"),
    Key("amplitude_deg", "amplitude of a rotation (or amplitude_rad in rad)", unit="deg",
        si=DEG, range=(0.0, 360.0), sign="nonnegative", shown="(required for rx, ry, rz)",
        kinds="sines"),
    Key("amplitude_rad", "amplitude of a rotation, rad", unit="rad",
        range=(0.0, 2 * math.pi), sign="nonnegative", alias_of="amplitude_deg",
        kinds="sines"),
    Key("period_s", "period > 0", unit="s", range=(1e-3, 1e6), sign="positive",
        shown="(required)", kinds="sines"),
    Key("phase_deg", "phase: q = A sin(2 pi t / T + phase)", unit="deg", si=DEG,
        default=0.0, range=(-3600.0, 3600.0), kinds="sines"),
)

#: each [base.rao.<dof>] table; the defaults are the DOF's DEFAULT_RAO entry
BASE_RAO = section(
    "base.rao",
    Key("gain", "low-frequency gain of the parametric RAO",
        unit="m/m (x, y, z); rad per rad of wave slope (rx, ry, rz)", range=(0.0, 1e3),
        sign="nonnegative", shown="see DEFAULT_RAO", **_SEA),
    Key("natural_period_s", "natural period of the 2nd-order response", unit="s",
        range=(1e-3, 1e4), sign="positive", shown="see DEFAULT_RAO", **_SEA),
    Key("damping", "damping ratio zeta > 0", range=(1e-6, 100.0), sign="positive",
        shown="see DEFAULT_RAO", **_SEA),
    Key("phase_deg", "extra phase of the response", unit="deg", range=(-3600.0, 3600.0),
        shown="see DEFAULT_RAO", **_SEA),
)

# --------------------------------------------------------------------------- vessel files
#: the vessel file's ``[rao]`` keys declared here (``stewart_plan.bem.vessel`` reads them
#: through these; its other keys are listed in that module)
VESSEL_RAO = section(
    "rao",
    Key("forward_speed_m_s", "forward speed U of the vessel along its +x: radiation and "
        "diffraction are solved with capytaine's forward speed, at the encounter frequency "
        "omega - k U cos(heading) of each period and heading; the table is still indexed "
        "by wave period and heading, and a sea state at this speed uses it as it is",
        unit="m/s", default=0.0, range=(0.0, 50.0), sign="nonnegative", shown="0"),
)

#: every declared section, by name, in the order docs/keys.md shows them
SECTIONS: dict[str, dict[str, Key]] = {
    "platform": PLATFORM, "payload": PAYLOAD, "environment": ENVIRONMENT, "base": BASE,
    "base.sines": BASE_SINES, "base.rao": BASE_RAO, "problem": PROBLEM, "reference": REFERENCE, "planner": PLANNER,
    "smoothing": SMOOTHING, "export": EXPORT, "spec": SPEC, "controller": CONTROLLER,
}
#: the sections of a problem file other than [platform] and [base], with their own tables
PROBLEM_SECTIONS = ("problem", "reference", "planner", "smoothing", "export", "spec",
                    "controller")


def bounds() -> dict[tuple[str, str], tuple[float, float]]:
    """``{(section, key): (low, high)}`` of every declared key with a range."""
    return {(sec, k.name): k.range for sec, keys in SECTIONS.items()
            for k in keys.values() if k.range is not None}


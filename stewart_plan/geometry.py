"""The platform model: anchor geometry, stroke, joint and actuator limits.

All attributes are SI (m, rad, s).  Files carry units in their key names
(``radius_upper_mm``, ``joint_limit_deg`` ...) and :meth:`Platform.from_toml`
converts.  See docs/design.md §1–§2 for the conventions.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Mapping

import numpy as np

from .errors import input_error
from .files import finite_number, load_toml, reject_unknown, toml_dumps, write_text_atomic
from .keys import DEG, PLATFORM, PROBLEM_SECTIONS

JOINT_MODELS = PLATFORM["joint_model"].choices

#: Defaults for a small electric linear actuator (150 mm stroke class, ball-screw,
#: ~100 mm/s no-load speed), declared with the keys (:data:`stewart_plan.keys.PLATFORM`).
DEFAULT_MAX_SPEED = PLATFORM["max_speed_mm_s"].default      # m/s
DEFAULT_MAX_ACCEL = PLATFORM["max_accel_mm_s2"].default     # m/s^2
DEFAULT_MAX_JERK = PLATFORM["max_jerk_mm_s3"].default       # m/s^3
#: singularity guard: smallest allowed inverse condition number of the scaled J_U
DEFAULT_MIN_CONDITIONING = PLATFORM["min_conditioning"].default


def _rounded(v):
    """Floats (and nested lists/tuples of them) to 12 significant digits, for hashing."""
    if isinstance(v, float):
        return float(f"{v:.12g}")
    if isinstance(v, (list, tuple)):
        return type(v)(_rounded(x) for x in v)
    return v


#: The blocks of the parameter vector ``p`` the compiled kinematics and knot kernels take
#: (:func:`platform_parameters`), in order:
#: (name, size, unit, meaning).  Legs in order 0..5 inside each block; anchors lie in
#: their platform's plane (z = 0 in its frame).  Later blocks are appended, so the
#: offsets of these stay.
PARAMETER_BLOCKS = (
    ("upper_xy", 12, "m", "upper anchors P_i = (x, y), upper frame: x_0, y_0, x_1, ..."),
    ("lower_xy", 12, "m", "lower anchors O_i = (x, y), lower frame: x_0, y_0, x_1, ..."),
    ("lower_axes", 12, "1", "(cos a_Bi, sin a_Bi) of the lower anchor angles (the "
                            "universal joints' axes): c_0, s_0, c_1, ..."),
    ("min_length", 1, "m", "leg length at zero stroke"),
)
#: the length of ``p``
N_PARAMETERS = sum(b[1] for b in PARAMETER_BLOCKS)


def block_slices(blocks) -> dict[str, slice]:
    """{block name: slice of the parameter vector} of a table of ``(name, size, unit,
    meaning)`` blocks laid end to end (:data:`PARAMETER_BLOCKS`, the dynamics' blocks)."""
    out, at = {}, 0
    for name, size, _, _ in blocks:
        out[name] = slice(at, at + size)
        at += size
    return out


def parameter_slices() -> dict[str, slice]:
    """{block name: slice of ``p``} of :data:`PARAMETER_BLOCKS`."""
    return block_slices(PARAMETER_BLOCKS)


def platform_parameters(platform: Platform) -> np.ndarray:
    """The parameter vector ``p`` (N_PARAMETERS,) of ``platform`` (SI), laid out as
    :data:`PARAMETER_BLOCKS` says: the same numbers the geometry-constant build bakes
    into its kernels."""
    sl = parameter_slices()
    aB = np.asarray(platform.anchors_lower)
    p = np.empty(N_PARAMETERS)
    p[sl["upper_xy"]] = np.asarray(platform.upper_points)[:, :2].ravel()
    p[sl["lower_xy"]] = np.asarray(platform.lower_points)[:, :2].ravel()
    p[sl["lower_axes"]] = np.stack([np.cos(aB), np.sin(aB)], axis=1).ravel()
    p[sl["min_length"]] = platform.min_length
    return p


#: the keys of a ``[platform]`` table (declared in :data:`stewart_plan.keys.PLATFORM`)
TOML_KEYS = tuple(PLATFORM)


@dataclass(frozen=True)
class Platform:
    """Geometry and limits of a 6-UPS Stewart platform (SI units).

    Leg ``i`` (0..5 in arrays, 1..6 in files) joins the upper anchor
    ``P_i = r_U (cos a_Ui, sin a_Ui, 0)`` (upper frame) to the lower anchor
    ``O_i = r_B (cos a_Bi, sin a_Bi, 0)`` (lower frame).  Its length is
    ``l_i = l_min + D_i`` with stroke ``D_i`` in ``[0, stroke]``.

    Joint-limit models: ``paper`` bounds |psi|, |gamma| by ``joint_limit``
    (paper eq. 51); ``hardware`` bounds |psi|, |gamma| by ``universal_limit``
    and the spherical-joint tilt by ``spherical_limit``.
    """

    radius_upper: float = PLATFORM["radius_upper_mm"].default
    radius_lower: float = PLATFORM["radius_lower_mm"].default
    anchors_upper: tuple[float, ...] = PLATFORM["anchors_upper_deg"].default
    anchors_lower: tuple[float, ...] = PLATFORM["anchors_lower_deg"].default
    min_length: float = PLATFORM["min_length_mm"].default
    stroke: float = PLATFORM["stroke_mm"].default
    joint_model: str = PLATFORM["joint_model"].default
    joint_limit: float = PLATFORM["joint_limit_deg"].default
    universal_limit: float = PLATFORM["universal_limit_deg"].default
    spherical_limit: float = PLATFORM["spherical_limit_deg"].default
    max_speed: float = DEFAULT_MAX_SPEED
    max_accel: float = DEFAULT_MAX_ACCEL
    max_jerk: float = DEFAULT_MAX_JERK
    min_conditioning: float = DEFAULT_MIN_CONDITIONING
    name: str = PLATFORM["name"].default
    #: the legs' two bodies (kg, m, kg m²): a cylinder hinged at the lower joint, its
    #: centre of mass ``cylinder_com`` from that joint along the leg, and a rod hinged at
    #: the upper joint, ``rod_com`` from it; inertias transverse, about their own centres
    cylinder_mass: float = PLATFORM["cylinder_mass_kg"].default
    cylinder_com: float = PLATFORM["cylinder_com_m"].default
    cylinder_inertia: float = PLATFORM["cylinder_inertia_kg_m2"].default
    rod_mass: float = PLATFORM["rod_mass_kg"].default
    rod_com: float = PLATFORM["rod_com_m"].default
    rod_inertia: float = PLATFORM["rod_inertia_kg_m2"].default
    #: actuator force (N, both positive) and power (W) limits; None: not checked
    max_push_force: float | None = PLATFORM["max_push_force_N"].default
    max_pull_force: float | None = PLATFORM["max_pull_force_N"].default
    max_leg_power: float | None = PLATFORM["max_leg_power_W"].default
    max_total_power: float | None = PLATFORM["max_total_power_W"].default

    # ------------------------------------------------------------------ construction
    def __post_init__(self):
        for key in ("anchors_upper", "anchors_lower"):
            a = getattr(self, key)
            try:
                if isinstance(a, (str, bytes)):
                    raise TypeError
                vals = tuple(float(x) for x in a)
            except (TypeError, ValueError):
                raise input_error(f"expected 6 anchor angles in rad, got {a!r:.60}",
                                  key=key) from None
            object.__setattr__(self, key, vals)
        self.validate()

    @classmethod
    def paper(cls, **overrides) -> "Platform":
        """The platform of Mohamed & Ali (Table 1, eq. 51), docs/design.md §2, with the
        assumed legs and actuator limits of :data:`stewart_plan.keys.PAPER_LEG`."""
        return cls(**overrides)

    @classmethod
    def offshore(cls, **overrides) -> "Platform":
        """A full-scale platform of the offshore motion-compensated gangway class
        (:data:`OFFSHORE`: our own assumptions, not a vendor's data)."""
        return cls(**{**OFFSHORE, **overrides})

    @classmethod
    def preset(cls, name: str, **overrides) -> "Platform":
        """The platform of a ``[platform] preset``: "paper", "offshore" or "none" (the
        paper's geometry, massless legs, no force or power limits)."""
        if name not in PRESETS:
            raise input_error(f"'{name}' is not one of: {', '.join(PRESETS)}",
                              key="[platform] preset")
        return cls(**{**PRESETS[name], **overrides})

    def replace(self, **changes) -> "Platform":
        """A copy with some fields changed (validated again)."""
        return replace(self, **changes)

    def validate(self, source=None) -> None:
        """Raise :class:`StewartInputError` naming the offending field."""
        def bad(key, msg):
            raise input_error(msg, source, key=key)
        for key in ("radius_upper", "radius_lower", "min_length", "stroke", "max_speed",
                    "max_accel", "max_jerk", "joint_limit", "universal_limit",
                    "spherical_limit"):
            finite_number(getattr(self, key), key, source, positive=True)
        if not isinstance(self.name, str) or len(self.name) > 200:
            bad("name", f"expected a string of at most 200 characters, got {self.name!r:.60}")
        if not isinstance(self.joint_model, str):
            bad("joint_model", f"expected a string, got {self.joint_model!r:.40}")
        for key in ("cylinder_mass", "cylinder_com", "cylinder_inertia", "rod_mass",
                    "rod_com", "rod_inertia"):
            finite_number(getattr(self, key), key, source, nonnegative=True)
        for key in ("max_push_force", "max_pull_force", "max_leg_power", "max_total_power"):
            if getattr(self, key) is not None:
                finite_number(getattr(self, key), key, source, positive=True)
        mc = self.min_conditioning
        if isinstance(mc, bool) or not isinstance(mc, (int, float)) or not (0 <= mc < 1):
            bad("min_conditioning", f"must be in [0, 1), got {self.min_conditioning!r}")
        for key in ("anchors_upper", "anchors_lower"):
            a = getattr(self, key)
            if len(a) != 6:
                bad(key, f"expected 6 anchor angles (one per leg), got {len(a)}")
            if not all(math.isfinite(x) for x in a):
                bad(key, "anchor angles must be finite")
        if self.joint_model not in JOINT_MODELS:
            bad("joint_model", f"'{self.joint_model}' is not one of: {', '.join(JOINT_MODELS)}")
        for key, pts in (("anchors_upper", self.upper_points), ("anchors_lower", self.lower_points)):
            d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1)
            d[np.diag_indices(6)] = np.inf
            i, j = np.unravel_index(np.argmin(d), d.shape)
            if d[i, j] < 1e-4:
                bad(key, f"anchors of legs {i + 1} and {j + 1} coincide "
                         f"({d[i, j] * 1e3:.3g} mm apart); anchors must be distinct")
        for lim in ("joint_limit", "universal_limit", "spherical_limit"):
            if getattr(self, lim) >= math.pi / 2:
                bad(lim, "joint limits must be below 90 deg")
        # home pose: every leg within the stroke, joint angles within limits
        z = self.home_height()
        if z is None:
            raise input_error("no reachable home pose: at zero rotation no height puts every "
                              "leg within [min_length, min_length + stroke]", source,
                              key="min_length/stroke/radius")
        cond = self._home_conditioning(z)
        if not cond > 1e-6:
            raise input_error(
                f"singular home pose: the legs cannot hold the upper platform at the home "
                f"height {z * 1e3:.3f} mm (inverse condition number of J_U {cond:.3g}); "
                "choose anchor angles whose legs are not all parallel or concurrent",
                source, key="anchors_upper_deg/anchors_lower_deg")
        psi, gamma, tilt = self._home_joint_angles(z)
        worst = max(np.max(np.abs(psi)) - self.psi_limit, np.max(np.abs(gamma)) - self.gamma_limit,
                    (np.max(tilt) - self.tilt_limit) if self.tilt_limit is not None else -1.0)
        if worst > 0:
            raise input_error(
                f"no reachable home pose: at the home height {z * 1e3:.3f} mm the joint angles "
                f"(|psi| up to {np.degrees(np.max(np.abs(psi))):.2f} deg, |gamma| up to "
                f"{np.degrees(np.max(np.abs(gamma))):.2f} deg, tilt up to "
                f"{np.degrees(np.max(tilt)):.2f} deg) break the '{self.joint_model}' joint limits",
                source, key="joint_limit_deg/universal_limit_deg/spherical_limit_deg")

    def _home_conditioning(self, z: float) -> float:
        """Inverse condition number of J_U at the home pose (zero rotations, base at rest),
        rotation columns divided by r_U, as :meth:`Kinematics.conditioning_of`.  At zero
        rotation E_U = I, so row i of J_U is ``[e_i, (P_i x e_i)]`` (Plücker line of leg i)."""
        r = self.upper_points + np.array([0.0, 0.0, z]) - self.lower_points
        e = r / np.linalg.norm(r, axis=1, keepdims=True)
        J = np.hstack([e, np.cross(self.upper_points, e) / self.radius_upper])
        s = np.linalg.svd(J, compute_uv=False)
        return float(s[-1] / s[0]) if s[0] > 0 else 0.0

    def _home_joint_angles(self, z: float):
        """psi, gamma, tilt (6,) at the home pose (zero rotations, base at rest), rad.

        The same definitions as the IK (docs/design.md §1), written out for this one pose so
        that validation needs no kinematics."""
        r = self.upper_points + np.array([0.0, 0.0, z]) - self.lower_points
        e = r / np.linalg.norm(r, axis=1, keepdims=True)
        a = np.asarray(self.anchors_lower)
        gamma = np.arcsin(e[:, 0] * np.cos(a) + e[:, 1] * np.sin(a))
        psi = np.arctan2(e[:, 0] * np.sin(a) - e[:, 1] * np.cos(a), e[:, 2])
        tilt = np.arccos(np.clip(e[:, 2], -1.0, 1.0))
        return psi, gamma, tilt

    # ------------------------------------------------------------------ derived geometry
    @property
    def upper_points(self) -> np.ndarray:
        """(6, 3) upper anchors ``P_i`` in the upper frame, m."""
        a = np.asarray(self.anchors_upper)
        return self.radius_upper * np.stack([np.cos(a), np.sin(a), np.zeros(6)], axis=1)

    @property
    def lower_points(self) -> np.ndarray:
        """(6, 3) lower anchors ``O_i`` in the lower frame, m."""
        a = np.asarray(self.anchors_lower)
        return self.radius_lower * np.stack([np.cos(a), np.sin(a), np.zeros(6)], axis=1)

    @property
    def max_length(self) -> float:
        return self.min_length + self.stroke

    @property
    def psi_limit(self) -> float:
        """Bound on |psi_i| under the active joint model, rad."""
        return self.joint_limit if self.joint_model == "paper" else self.universal_limit

    @property
    def gamma_limit(self) -> float:
        """Bound on |gamma_i| under the active joint model, rad."""
        return self.psi_limit

    @property
    def tilt_limit(self) -> float | None:
        """Bound on the spherical-joint tilt, rad, or None when the model has none."""
        return None if self.joint_model == "paper" else self.spherical_limit

    def with_joint_model(self, model: str) -> "Platform":
        return self.replace(joint_model=model)

    def _chords(self) -> np.ndarray:
        """Horizontal distance of each leg's anchors at zero rotation, m."""
        return np.linalg.norm(self.upper_points[:, :2] - self.lower_points[:, :2], axis=1)

    def vertical_range(self) -> tuple[float, float]:
        """Lowest and highest joint-plane height at zero rotation with legs in stroke, m.

        Ignores joint angles (see :mod:`stewart_plan.workspace` for the full check).
        """
        c = self._chords()
        lo = float(np.max(np.sqrt(np.maximum(self.min_length ** 2 - c ** 2, 0.0))))
        hi = float(np.min(np.sqrt(np.maximum(self.max_length ** 2 - c ** 2, 0.0))))
        return lo, hi

    def home_height(self) -> float | None:
        """Height of the home pose: zero rotation, legs as close to mid-stroke as possible.

        For a symmetric platform (the paper's) every leg is exactly at mid-stroke.
        Returns None if no height keeps every leg within the stroke.
        """
        c = self._chords()
        if np.any(c >= self.max_length):
            return None
        lo, hi = self.vertical_range()
        if not lo <= hi:
            return None
        mid = self.min_length + 0.5 * self.stroke
        z = float(np.mean(np.sqrt(np.maximum(mid ** 2 - c ** 2, 0.0))))
        return min(max(z, lo), hi)

    def home_pose(self) -> np.ndarray:
        """(6,) home pose of the upper platform with the base at rest, SI."""
        return np.array([0.0, 0.0, self.home_height(), 0.0, 0.0, 0.0])

    # ------------------------------------------------------------------ files
    def limits_dict(self) -> dict:
        """Limits with unit-named keys, as written in report.json (docs/design.md §6)."""
        d = {
            "stroke_mm": [0.0, self.stroke * 1e3],
            "min_length_mm": self.min_length * 1e3,
            "max_speed_mm_s": self.max_speed * 1e3,
            "max_accel_mm_s2": self.max_accel * 1e3,
            "max_jerk_mm_s3": self.max_jerk * 1e3,
            "joint_model": self.joint_model,
            "joint_limit_deg": {"psi": self.psi_limit / DEG, "gamma": self.gamma_limit / DEG},
            "min_conditioning": self.min_conditioning,
        }
        if self.tilt_limit is not None:
            d["joint_limit_deg"]["tilt"] = self.tilt_limit / DEG
        for key, v in self._force_limits().items():
            d[key] = v
        return d

    def _force_limits(self) -> dict:
        """The set force and power limits with unit-named keys (N, W)."""
        return {k: v for k, v in (("max_push_force_N", self.max_push_force),
                                  ("max_pull_force_N", self.max_pull_force),
                                  ("max_leg_power_W", self.max_leg_power),
                                  ("max_total_power_W", self.max_total_power))
                if v is not None}

    def to_dict(self) -> dict:
        """The platform as the unit-named keys of a ``[platform]`` TOML table.

        A limit that is not checked (None) has no key; then ``preset = "none"`` leads the
        table, so that the file reads back without it (every other key is written)."""
        unset = len(self._force_limits()) < 4
        return {
            **({"preset": "none"} if unset else {}),
            "name": self.name,
            "joint_model": self.joint_model,
            "radius_upper_mm": self.radius_upper * 1e3,
            "radius_lower_mm": self.radius_lower * 1e3,
            "anchors_upper_deg": [a / DEG for a in self.anchors_upper],
            "anchors_lower_deg": [a / DEG for a in self.anchors_lower],
            "min_length_mm": self.min_length * 1e3,
            "stroke_mm": self.stroke * 1e3,
            "joint_limit_deg": self.joint_limit / DEG,
            "universal_limit_deg": self.universal_limit / DEG,
            "spherical_limit_deg": self.spherical_limit / DEG,
            "max_speed_mm_s": self.max_speed * 1e3,
            "max_accel_mm_s2": self.max_accel * 1e3,
            "max_jerk_mm_s3": self.max_jerk * 1e3,
            "min_conditioning": self.min_conditioning,
            "cylinder_mass_kg": self.cylinder_mass,
            "cylinder_com_m": self.cylinder_com,
            "cylinder_inertia_kg_m2": self.cylinder_inertia,
            "rod_mass_kg": self.rod_mass,
            "rod_com_m": self.rod_com,
            "rod_inertia_kg_m2": self.rod_inertia,
            **self._force_limits(),
        }

    def to_toml(self, path: str | Path | None = None) -> str:
        """TOML text of this platform (a ``[platform]`` table); written atomically if ``path``."""
        text = toml_dumps({"platform": self.to_dict()})
        if path is not None:
            write_text_atomic(path, text)
        return text

    def fingerprint(self) -> str:
        """Short hash of the geometry and limits (used to match files to platforms).

        Values are rounded to 12 significant digits, so a platform written to TOML and
        read back (mm <-> m conversions) keeps its fingerprint."""
        import hashlib
        g = self.to_dict()
        g.pop("name")
        return hashlib.sha1(repr(sorted((k, _rounded(v)) for k, v in g.items()))
                            .encode()).hexdigest()[:12]

    def geometry_fingerprint(self) -> str:
        """Short hash of what the kinematics depends on (anchors, radii, lengths) only.

        The geometry-constant builds of the compiled kernels (``geometry="constant"``)
        are named by it; the default builds take the geometry as parameters and serve
        every platform.
        """
        import hashlib
        key = (self.radius_upper, self.radius_lower, self.anchors_upper, self.anchors_lower,
               self.min_length)
        return hashlib.sha1(repr(_rounded(key)).encode()).hexdigest()[:12]

    @classmethod
    def from_mapping(cls, table: Mapping, source=None, section: str = "platform") -> "Platform":
        """Build from a ``[platform]`` table with unit-named keys
        (:data:`stewart_plan.keys.PLATFORM`, docs/keys.md)."""
        if not isinstance(table, Mapping):
            raise input_error("expected a table", source, key=f"[{section}]")
        reject_unknown(table, TOML_KEYS, source, section)
        K = PLATFORM

        def read(key):
            return K[key].read(table, source, default=None, section=section)
        preset = K["preset"].read(table, source, section=section)
        base = cls.preset(preset)
        kw = {}
        if "radius_mm" in table:
            kw["radius_upper"] = kw["radius_lower"] = read("radius_mm")
        for key in ("radius_upper_mm", "radius_lower_mm", "anchors_upper_deg",
                    "anchors_lower_deg", "min_length_mm", "stroke_mm", "joint_limit_deg",
                    "universal_limit_deg", "spherical_limit_deg", "max_speed_mm_s",
                    "max_accel_mm_s2", "max_jerk_mm_s3", "min_conditioning",
                    "cylinder_mass_kg", "cylinder_com_m", "cylinder_inertia_kg_m2",
                    "rod_mass_kg", "rod_com_m", "rod_inertia_kg_m2", "max_push_force_N",
                    "max_pull_force_N", "max_leg_power_W", "max_total_power_W"):
            v = read(key)
            if v is None:
                continue
            if K[key].kind == "numbers":
                if len(v) != 6:
                    raise input_error(f"expected 6 anchor angles (one per leg), got {len(v)}",
                                      source, key=f"[{section}] {key}")
                v = tuple(v)
            kw[K[key].field] = v
        changed = bool(kw)  # geometry or limits differ from the preset
        if preset != "paper" and not changed:
            kw["name"] = base.name
        kw["joint_model"] = K["joint_model"].read(table, source, base.joint_model, section)
        kw["name"] = K["name"].read(table, source, "custom" if changed else base.name, section)
        # validate with keys named as the file names them
        names = {k.field: k.name for k in K.values() if k.field and k.si != 1.0}
        try:
            return replace(base, **kw)
        except ValueError as exc:
            msg = str(exc)
            for attr, key in sorted(names.items(), key=lambda kv: -len(kv[0])):
                if msg.startswith(attr + ":"):
                    msg = msg[len(attr) + 1:].strip()
                    raise input_error(msg, source, key=f"[{section}] {key}") from None
            raise input_error(msg, source, key=f"[{section}]") from None

    @classmethod
    def from_toml(cls, path: str | Path) -> "Platform":
        """Load a platform file: either a ``[platform]`` table or the same keys at top level
        (beside which ``[payload]`` and ``[environment]`` may stand).  A problem file
        without ``[platform]`` (it has ``[base]`` or another problem table) is the
        default platform, as that problem plans it."""
        data = load_toml(path)
        problem_file = any(k in data for k in ("base", *PROBLEM_SECTIONS))
        # the other tables of a platform file ([payload], [environment]) are read by
        # their own loaders
        if "platform" in data or problem_file:
            table = data.get("platform", {})
        else:
            table = {k: v for k, v in data.items() if k not in ("payload", "environment")}
        return cls.from_mapping(table, source=str(path))


#: the ``offshore`` preset: a full-scale platform of the class of offshore
#: motion-compensated gangways.  Our own assumptions (no vendor's data): a 6 m base
#: circle, a 4 m upper circle, 2 m of stroke, hydraulic cylinders of 1 m/s, 2.5 m/s² and 25 m/s³,
#: 600 kN push and 400 kN pull (the rod side's smaller area), 300 kW per leg and a
#: 1 MW power unit; legs of 3.5 t (cylinder 2.5 t, rod 1 t).
OFFSHORE = dict(
    name="offshore", radius_upper=2.0, radius_lower=3.0, min_length=3.6, stroke=2.0,
    anchors_upper=tuple(math.radians(a) for a in (50.0, 70.0, 170.0, 190.0, 290.0, 310.0)),
    anchors_lower=tuple(math.radians(a) for a in (10.0, 110.0, 130.0, 230.0, 250.0, 350.0)),
    joint_model="hardware", universal_limit=math.radians(40.0),
    spherical_limit=math.radians(40.0), max_speed=1.0, max_accel=2.5, max_jerk=25.0,
    cylinder_mass=2500.0, cylinder_com=1.4, cylinder_inertia=2500.0, rod_mass=1000.0,
    rod_com=1.3, rod_inertia=700.0, max_push_force=0.6e6, max_pull_force=0.4e6,
    max_leg_power=0.3e6, max_total_power=1.0e6)
#: ``[platform] preset`` name -> the fields it sets over the dataclass defaults
PRESETS = {
    "paper": {},
    "offshore": OFFSHORE,
    "none": dict(name="none", cylinder_mass=0.0, cylinder_com=0.0, cylinder_inertia=0.0,
                 rod_mass=0.0, rod_com=0.0, rod_inertia=0.0, max_push_force=None,
                 max_pull_force=None, max_leg_power=None, max_total_power=None),
}

"""Leg-setpoint export: CSV, JSON metadata, NPZ and a C header (docs/design.md §6).

:func:`write_setpoints` writes, into one output folder,

* ``setpoints.csv`` -- header ``t_s,D1_mm,…,D6_mm,v1_mm_s,…,v6_mm_s,a1_mm_s2,…,a6_mm_s2``
  (with ``units="m"``: ``D1_m``, ``v1_m_s``, ``a1_m_s2``); ``t_s`` is the problem time
  (compensation starts at 0, homing is negative, parking follows the end);
* ``setpoints.json`` -- metadata: platform, limits with unit-named keys
  (``stroke_mm``, ``max_speed_mm_s``, ``max_accel_mm_s2``, ``max_jerk_mm_s3`` ...),
  controller rate, sample counts, time span, phases, knot errors and lateness, and
  whatever the caller passes in ``metadata`` (checks, residuals);
* ``setpoints.npz`` -- the arrays in SI (``t_s``, ``stroke_m``, ``velocity_m_s``,
  ``acceleration_m_s2``, ``jerk_m_s3``, ``phase``, knot data) and the metadata as a JSON
  string ``metadata_json``;
* ``setpoints.h`` -- a C header for a microcontroller: ``SP_N_SAMPLES``, ``SP_N_LEGS``,
  ``SP_RATE_HZ``, ``SP_T0_S`` (time of sample 0), phase indices, and the tables
  ``sp_stroke_<u>[SP_N_SAMPLES][SP_N_LEGS]`` and ``sp_speed_<u>_s[...]``.
  ``c_type="float"`` (default) writes ``float`` in the unit of ``units`` (mm or m);
  ``c_type="int32"`` writes ``int32_t`` micrometres and micrometres per second
  (rounded), for controllers without a floating-point unit.

Rate option: ``rate_hz`` re-samples the smoothed profile by decimation
(:meth:`Setpoints.decimated`); it must divide the controller rate.

Safe output: every file is first written to a temporary name in the output folder;
only when all of them are complete are they renamed over the final names.  If anything
fails before that, every temporary file is removed and earlier files of the same names
are untouched (the final renames are individually atomic; a failure *between* them,
e.g. the disk vanishing, is the only way to get a mixed set).

Safe by default: setpoints that break a limit are never written silently.  The verdict
is a :class:`~stewart_plan.feasibility.FeasibilityReport` of these very setpoints (the
caller's ``report``, or the exporter's own :func:`~stewart_plan.feasibility.check_setpoints`
when none is given); when it fails, :class:`ExportRefused` (carrying the report) is raised
and nothing is written, unless ``allow_violations``, and ``setpoints.json`` records it
(``"feasible"``).
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import tempfile
from pathlib import Path
from typing import Iterable, Mapping

import numpy as np

from .errors import OutputError, input_error
from .feasibility import FeasibilityReport, check_setpoints
from .files import json_default, ensure_output_dir, current_umask
from .geometry import Platform
from .smoothing import PHASES, Setpoints

__all__ = ["write_setpoints", "ExportRefused", "StagedFiles", "csv_header", "FORMATS"]

FORMATS = ("csv", "json", "npz", "h")
UNITS = ("mm", "m")
C_TYPES = ("float", "int32")
FILE_NAMES = {"csv": "setpoints.csv", "json": "setpoints.json", "npz": "setpoints.npz",
              "h": "setpoints.h"}
_FACTOR = {"mm": 1e3, "m": 1.0}

#: the setpoint files of every format (those a run or smooth did not write are stale)
SETPOINT_OUTPUTS = ("setpoints.csv", "setpoints.json", "setpoints.npz", "setpoints.h")


class ExportRefused(RuntimeError):
    """The setpoints break a limit and ``allow_violations`` was not given.

    ``report`` is the failing :class:`~stewart_plan.feasibility.FeasibilityReport` (the
    caller's, or the exporter's own check); the command line prints it and exits 1.
    Nothing is written.
    """

    def __init__(self, message: str, report=None):
        super().__init__(message)
        self.report = report


class StagedFiles:
    """Write several files atomically as a group.

    ``open(name)`` returns a file object on a temporary name beside ``folder/name``;
    ``commit()`` renames every staged file to its final name; ``abort()`` (or leaving
    the ``with`` block by an exception) removes every temporary file.
    """

    def __init__(self, folder: str | os.PathLike):
        self.folder = Path(folder)
        self._staged: list[tuple[str, Path]] = []
        self._handles: list = []

    def open(self, name: str, mode: str = "w", **kw):
        final = self.folder / name
        fd, tmp = tempfile.mkstemp(prefix="." + name + ".", suffix=".tmp", dir=self.folder)
        self._staged.append((tmp, final))
        # mkstemp makes the file private (0600); give it the usual permissions
        with contextlib.suppress(OSError):
            os.fchmod(fd, 0o666 & ~current_umask())
        fh = os.fdopen(fd, mode, **kw)
        self._handles.append(fh)
        return fh

    def write_text(self, name: str, text: str) -> None:
        with self.open(name, "w", newline="", encoding="utf-8") as fh:  # whatever the locale
            fh.write(text)

    def commit(self) -> list[Path]:
        for fh in self._handles:
            if not fh.closed:
                fh.close()
        for tmp, _ in self._staged:  # make the contents durable before the renames
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        done = []
        for tmp, final in self._staged:
            os.replace(tmp, final)
            done.append(final)
        self._staged.clear()
        return done

    def abort(self) -> None:
        for fh in self._handles:
            with contextlib.suppress(Exception):
                fh.close()
        for tmp, _ in self._staged:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        self._staged.clear()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is not None:
            self.abort()
        return False


# --------------------------------------------------------------------------- formats

def csv_header(units: str = "mm") -> list[str]:
    """The column names of ``setpoints.csv`` (docs/design.md §6)."""
    u = units
    return (["t_s"] + [f"D{i}_{u}" for i in range(1, 7)] + [f"v{i}_{u}_s" for i in range(1, 7)]
            + [f"a{i}_{u}_s2" for i in range(1, 7)])


def _csv_text(sp: Setpoints, units: str) -> str:
    f = _FACTOR[units]
    data = np.hstack([sp.t[:, None], sp.stroke * f, sp.velocity * f, sp.acceleration * f])
    buf = io.StringIO()
    buf.write(",".join(csv_header(units)) + "\n")
    # t to the microsecond (exact for controller rates that divide 1 MHz); values to
    # 10 significant digits (1e-7 mm at 150 mm)
    np.savetxt(buf, data, delimiter=",", fmt=["%.6f"] + ["%.10g"] * 18)
    return buf.getvalue()


def _c_table(arr: np.ndarray, c_type: str) -> str:
    buf = io.StringIO()
    if c_type == "float":
        # '%#.9g' always has a decimal point, so the 'f' suffix gives a valid float literal
        np.savetxt(buf, arr, fmt="%#.9gf", delimiter=", ", newline="},\n  {")
    else:
        np.savetxt(buf, arr, fmt="%d", delimiter=", ", newline="},\n  {")
    body = buf.getvalue()
    return "  {" + body[: -len("\n  {")] if body else ""


def header_text(sp: Setpoints, units: str, c_type: str, meta: dict) -> str:
    n = sp.n_samples
    rate = sp.rate_hz
    rate_txt = str(int(rate)) if float(rate).is_integer() else repr(float(rate))
    comp = sp.phase_slice("compensation")
    park = sp.phase_slice("parking")
    if c_type == "float":
        f = _FACTOR[units]
        su, vu = units, f"{units}_s"
        stroke, speed = sp.stroke * f, sp.velocity * f
        ctype = "float"
        unit_text = f"stroke {units}, speed {units}/s (float)"
    else:
        su, vu = "um", "um_s"
        stroke = np.rint(sp.stroke * 1e6).astype(np.int64)
        speed = np.rint(sp.velocity * 1e6).astype(np.int64)
        if max(np.max(np.abs(stroke)), np.max(np.abs(speed))) >= 2 ** 31:
            raise input_error("values do not fit int32 micrometres", key="c_type")
        ctype = "int32_t"
        unit_text = "stroke micrometres, speed micrometres/s (int32_t, rounded)"
    lines = [
        "/* setpoints.h -- leg setpoints of a 6-UPS Stewart platform, generated by stewart_plan.",
        " *",
        f" * {n} samples at {rate_txt} Hz; sample k is at time SP_T0_S + k / SP_RATE_HZ (s),",
        " * problem time: compensation starts at t = 0 (sample SP_INDEX_COMPENSATION), a homing",
        " * move occupies the samples before it and a parking move the samples from",
        " * SP_INDEX_PARKING on (= SP_N_SAMPLES when there is none).",
        f" * Units: {unit_text}.  Stroke D = leg length - SP_MIN_LENGTH_MM.",
        " * Legs 1..6 are columns 0..5.",
        f" * Platform fingerprint: {meta.get('platform_fingerprint', 'unknown')}; "
        f"feasible: {str(meta.get('feasible')).lower()}.",
        " */",
        "#ifndef STEWART_PLAN_SETPOINTS_H",
        "#define STEWART_PLAN_SETPOINTS_H",
        "",
    ]
    if c_type == "int32":
        lines += ["#include <stdint.h>", ""]
    lines += [
        f"#define SP_N_SAMPLES {n}",
        "#define SP_N_LEGS 6",
        f"#define SP_RATE_HZ {rate_txt}",
        f"#define SP_T0_S ({float(sp.t[0])!r})",
        f"#define SP_INDEX_COMPENSATION {comp.start}",
        f"#define SP_INDEX_PARKING {park.start if park.stop > park.start else n}",
        f"#define SP_MIN_LENGTH_MM ({sp.min_length * 1e3!r})",
        "",
        f"static const {ctype} sp_stroke_{su}[SP_N_SAMPLES][SP_N_LEGS] = {{",
        _c_table(stroke, c_type),
        "};",
        "",
        f"static const {ctype} sp_speed_{vu}[SP_N_SAMPLES][SP_N_LEGS] = {{",
        _c_table(speed, c_type),
        "};",
        "",
        "#endif /* STEWART_PLAN_SETPOINTS_H */",
        "",
    ]
    return "\n".join(lines)


def _phases(sp: Setpoints) -> dict:
    out = {}
    for name in PHASES:
        s = sp.phase_slice(name)
        if s.stop > s.start:
            out[name] = {"index": [s.start, s.stop], "t_start_s": float(sp.t[s.start]),
                         "t_end_s": float(sp.t[s.stop - 1]), "n_samples": s.stop - s.start}
    return out


def _metadata(sp: Setpoints, platform: Platform | None, units: str, c_type: str,
              feasible: bool, allow_violations: bool, files: list[str],
              extra: Mapping | None) -> dict:
    s = sp.summary
    late = np.nonzero(sp.lateness > 0)[0]
    meta = {
        "format": "stewart_plan setpoints",
        "format_version": 1,
        "feasible": bool(feasible),
        "allow_violations": bool(allow_violations),
        "platform": platform.to_dict() if platform is not None else None,
        "platform_fingerprint": platform.fingerprint() if platform is not None else None,
        "limits": platform.limits_dict() if platform is not None else None,
        "controller_rate_hz": float(sp.rate_hz),
        "smoothed_at_rate_hz": float(sp.rate_hz if s is None or s.decimated_from_hz is None
                                     else s.decimated_from_hz),
        "units": {"csv": {"t": "s", "stroke": units, "speed": f"{units}/s",
                          "acceleration": f"{units}/s^2"},
                  "npz": "SI (m, m/s, m/s^2, m/s^3, s)",
                  "h": ({"stroke": units, "speed": f"{units}/s", "type": "float"}
                        if c_type == "float" else
                        {"stroke": "um", "speed": "um/s", "type": "int32_t"})},
        "csv_columns": csv_header(units),
        "n_samples": sp.n_samples,
        "n_legs": 6,
        "t_start_s": float(sp.t[0]),
        "t_end_s": float(sp.t[-1]),
        "phases": _phases(sp),
        "knots": {
            "n": int(sp.knot_t.size),
            "period_s": float(np.nan if s is None else s.knot_period_s),
            "t_start_s": float(sp.knot_t[0]),
            "t_end_s": float(sp.knot_t[-1]),
            "max_error_mm": float(np.max(sp.knot_error) * 1e3),
            "on_time": bool(late.size == 0),
            "n_late": int(late.size),
            "max_lateness_s": float(np.max(sp.lateness)),
            "first_late_t_s": float(sp.knot_t[late[0]]) if late.size else None,
        },
        "smoothing": {
            "ruckig_cycles": int(sp.ruckig_cycles),
            "ruckig_time_s": float(sp.ruckig_time_s),
            "clamped_targets": None if s is None else s.clamped_targets,
            "stroke_reached_mm": [float(sp.stroke.min() * 1e3), float(sp.stroke.max() * 1e3)],
            "max_abs_speed_mm_s": float(np.max(np.abs(sp.velocity)) * 1e3),
            "max_abs_accel_mm_s2": float(np.max(np.abs(sp.acceleration)) * 1e3),
            "max_abs_jerk_mm_s3": float(np.max(np.abs(sp.jerk)) * 1e3),
        },
        "files": files,
    }
    if extra:
        clash = [k for k in extra if k in meta]
        if clash:
            raise ValueError(f"metadata keys {clash} are reserved by the exporter")
        meta.update(extra)
    return meta


# --------------------------------------------------------------------------- export

def write_setpoints(setpoints: Setpoints, outdir: str | os.PathLike, *,
                    platform: Platform | None = None, report: FeasibilityReport | None = None,
                    allow_violations: bool = False,
                    formats: Iterable[str] = FORMATS, rate_hz: float | None = None,
                    units: str = "mm", c_type: str = "float",
                    metadata: Mapping | None = None) -> dict[str, Path]:
    """Write the setpoints into ``outdir``; returns ``{format: path}``.

    Setpoints that break a limit are refused (:class:`ExportRefused`, nothing written)
    unless ``allow_violations``.  The verdict comes from ``report`` when given, else
    from checking the setpoints against ``platform`` here.  Each file is written to a
    temporary name and renamed; the folder's ``manifest.json`` is the command line's
    (its staged folder), not written here.

    Parameters
    ----------
    setpoints : Setpoints
        From :func:`stewart_plan.smoothing.smooth`.
    outdir : folder, created if needed (:class:`StewartInputError` if it cannot be
        created or written).
    platform : Platform
        The limits the setpoints are checked against when no ``report`` is given, and
        the platform recorded in the JSON (``platform``, ``limits`` with unit-named keys).
        Required unless ``report`` is given (then it defaults to the report's platform;
        with a passing report the two must agree).
    report : FeasibilityReport, optional
        A check of these setpoints, e.g. ``check_setpoints(platform, sp.t, sp.stroke,
        sp.velocity, sp.acceleration)``.  A passing report is accepted only if it checked
        exactly these times, strokes, speeds and accelerations (else
        :class:`StewartInputError`); a failing one (of any motion, e.g. the plan's check)
        refuses the export.
    allow_violations : export even when the verdict fails; ``setpoints.json`` then says
        ``"feasible": false``.
    formats : any of ``"csv"``, ``"json"``, ``"npz"``, ``"h"``.
    rate_hz : output rate, Hz; None = the controller rate.  Must divide it (decimation).
    units : ``"mm"`` (default) or ``"m"`` for the CSV and the float C header.
    c_type : ``"float"`` or ``"int32"`` (micrometres) for the C header.
    metadata : extra JSON-ready entries for ``setpoints.json`` (e.g. ``checks``,
        ``residual``); keys the exporter writes itself are refused.
    """
    if not isinstance(setpoints, Setpoints):
        raise input_error(f"expected Setpoints, got {type(setpoints).__name__}", key="setpoints")
    formats = tuple(formats)
    for f in formats:
        if f not in FORMATS:
            raise input_error(f"'{f}' is not one of: {', '.join(FORMATS)}", key="formats")
    if not formats:
        raise input_error("no output format selected", key="formats")
    if units not in UNITS:
        raise input_error(f"'{units}' is not one of: {', '.join(UNITS)}", key="units")
    if c_type not in C_TYPES:
        raise input_error(f"'{c_type}' is not one of: {', '.join(C_TYPES)}", key="c_type")
    if platform is not None and not isinstance(platform, Platform):
        raise input_error(f"expected a Platform, got {type(platform).__name__}", key="platform")
    # the rate first: a rate that does not divide is bad input, whatever the verdict
    sp = setpoints if rate_hz is None else setpoints.decimated(rate_hz)
    report = _verdict(setpoints, platform, report)  # every sample of the profile, not sp's
    if platform is None:
        platform = report.platform
    feasible = bool(report.feasible)
    if not feasible and not allow_violations:
        raise ExportRefused(f"the setpoints break a limit ({_first_violation(report)}); "
                            "nothing exported (pass allow_violations / --allow-violations "
                            "to export anyway)", report)
    out = ensure_output_dir(outdir)
    # dict.fromkeys: drop duplicates, keep order
    names = {f: FILE_NAMES[f] for f in dict.fromkeys(formats)}
    meta = _metadata(sp, platform, units, c_type, feasible, allow_violations,
                     list(names.values()), metadata)
    meta_json = json.dumps(meta, indent=2, default=json_default) + "\n"
    try:
        with StagedFiles(out) as staged:
            if "csv" in names:
                staged.write_text(names["csv"], _csv_text(sp, units))
            if "json" in names:
                staged.write_text(names["json"], meta_json)
            if "npz" in names:
                with staged.open(names["npz"], "wb") as fh:
                    np.savez(fh, t_s=sp.t, stroke_m=sp.stroke, velocity_m_s=sp.velocity,
                             acceleration_m_s2=sp.acceleration, jerk_m_s3=sp.jerk,
                             phase=sp.phase, phase_names=np.array(PHASES),
                             knot_t_s=sp.knot_t, knot_error_m=sp.knot_error,
                             lateness_s=sp.lateness, min_length_m=np.float64(sp.min_length),
                             rate_hz=np.float64(sp.rate_hz),
                             metadata_json=np.array(meta_json))
            if "h" in names:
                staged.write_text(names["h"], header_text(sp, units, c_type, meta))
            staged.commit()
    except OSError as exc:  # disk full, folder gone: exit 1 (not bad input)
        raise OutputError(f"{out}: cannot write the setpoint files "
                          f"({exc.strerror or exc})") from None
    return {f: out / n for f, n in names.items()}


def _verdict(sp: Setpoints, platform: Platform | None,
             report: FeasibilityReport | None) -> FeasibilityReport:
    """The feasibility report the export decision rests on (see :func:`write_setpoints`)."""
    if report is None:
        if platform is None:
            raise input_error("a platform is needed to check the setpoints before they are "
                              "exported (or pass report=, a passing check of them)",
                              key="platform")
        return check_setpoints(platform, sp.t, sp.stroke, sp.velocity, sp.acceleration,
                               source="setpoints")
    if not isinstance(report, FeasibilityReport):
        raise input_error(f"expected a FeasibilityReport, got {type(report).__name__}",
                          key="report")
    if not report.feasible:
        return report
    tr = report.trajectory
    same = (tr.kind == "setpoints"
            and all(a is not None and np.shape(a) == np.shape(b) and np.array_equal(a, b)
                    for a, b in ((tr.t, sp.t), (tr.stroke, sp.stroke),
                                 (tr.velocity, sp.velocity),
                                 (tr.acceleration, sp.acceleration))))
    if not same:
        raise input_error("the passing report is not a check of these setpoints (it must "
                          "cover their times, strokes, speeds and accelerations: "
                          "check_setpoints(platform, sp.t, sp.stroke, sp.velocity, "
                          "sp.acceleration))", key="report")
    if platform is not None and platform.fingerprint() != report.platform.fingerprint():
        raise input_error(f"the report checked platform '{report.platform.name}' "
                          f"({report.platform.fingerprint()}), not the platform given "
                          f"'{platform.name}' ({platform.fingerprint()})", key="report")
    return report


def _first_violation(report: FeasibilityReport) -> str:
    v = report.first_violation
    if v is None:
        return "see the report"
    leg = f" of leg {v.leg}" if v.leg is not None else ""
    d = v.to_dict()                          # in the report's unit, as report.json
    return (f"first: {v.limit}{leg}, t = {v.t_start_s:.3f}..{v.t_end_s:.3f} s, "
            f"worst {d['worst']:.6g} {d['unit']}")

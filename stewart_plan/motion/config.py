"""The problem file's ``[base]`` table: :data:`BASE_KEYS` and :func:`base_from_config`."""
from __future__ import annotations

import math
import os
from typing import Mapping

import numpy as np

from .. import files
from ..errors import input_error
from .recorded import DEFAULT_CUTOFF_HZ, load_base_csv
from .sines import SineComponent, Sines
from .trajectory import DOF_INDEX, DOFS, LINEAR, BaseMotion, DeckPoint, RampedIn, Rest
from .rao import (BUILTIN_PREFIX, DEFAULT_RAO, HeadingRAOTable, ParametricRAO,
                  builtin_rao_tables, load_rao_file)
from .waves import SeaState

DEFAULT_DURATION_S = 20.0                  # horizon of analytic motions in problem files

__all__ = ["BASE_KEYS", "KIND_KEYS", "RAO_KEYS", "base_from_config", "DEFAULT_DURATION_S"]


#: Keys of the problem file's ``[base]`` table: name -> unit, default, kinds, meaning.
BASE_KEYS: dict[str, dict] = {
    "kind": dict(unit="", default="rest", kinds="all",
                 meaning='"rest" | "sines" | "sea_state" | "csv"'),
    "duration_s": dict(unit="s", default=f"{DEFAULT_DURATION_S:g} (csv: to the log's end)",
                       kinds="all", meaning="planning horizon, from t = 0"),
    "ramp_s": dict(unit="s", default="0 (no ramp)", kinds="sines, sea_state",
                   meaning="fade the motion in from its offset (at rest) over this time"),
    "offset_mm_deg": dict(unit="mm, deg", default="[0, 0, 0, 0, 0, 0]",
                          kinds="rest, sines, sea_state",
                          meaning="mean base pose x, y, z (mm), rx, ry, rz (deg)"),
    "sines": dict(unit="", default="[]", kinds="sines",
                  meaning="array of tables [[base.sines]], one sine each"),
    "sines.dof": dict(unit="", default="(required)", kinds="sines",
                      meaning="x, y, z, rx, ry or rz"),
    "sines.amplitude_mm": dict(unit="mm", default="(required for x, y, z)", kinds="sines",
                               meaning="amplitude of a translation (or amplitude_m in m)"),
    "sines.amplitude_deg": dict(unit="deg", default="(required for rx, ry, rz)",
                                kinds="sines",
                                meaning="amplitude of a rotation (or amplitude_rad in rad)"),
    "sines.period_s": dict(unit="s", default="(required)", kinds="sines", meaning="period > 0"),
    "sines.phase_deg": dict(unit="deg", default="0", kinds="sines",
                            meaning="phase: q = A sin(2 pi t / T + phase)"),
    "hs_m": dict(unit="m", default="(required)", kinds="sea_state",
                 meaning="significant wave height (full scale)"),
    "tp_s": dict(unit="s", default="(required)", kinds="sea_state",
                 meaning="spectral peak period (full scale)"),
    "gamma": dict(unit="", default="3.3", kinds="sea_state",
                  meaning="JONSWAP peak enhancement, >= 1 (1 = Pierson-Moskowitz)"),
    "heading_deg": dict(unit="deg", default="150", kinds="sea_state",
                        meaning="direction of wave travel relative to the vessel's x axis "
                                "(0 following, 90 beam, 180 head seas)"),
    "seed": dict(unit="", default="0", kinds="sea_state",
                 meaning="seed of the random phases and frequency jitter"),
    "scale": dict(unit="", default="1", kinds="sea_state",
                  meaning="Froude scale 1:lambda (lengths / lambda, times / sqrt(lambda))"),
    "n_components": dict(unit="", default="200", kinds="sea_state",
                         meaning="number of wave components"),
    "rao": dict(unit="", default='"default"', kinds="sea_state",
                meaning='"default" (generic parametric RAOs) or per-DOF override tables '
                        '[base.rao.<dof>]'),
    "rao.<dof>.gain": dict(unit="m/m (x, y, z); rad per rad of wave slope (rx, ry, rz)",
                           default="see DEFAULT_RAO", kinds="sea_state",
                           meaning="low-frequency gain of the parametric RAO"),
    "rao.<dof>.natural_period_s": dict(unit="s", default="see DEFAULT_RAO", kinds="sea_state",
                                       meaning="natural period of the 2nd-order response"),
    "rao.<dof>.damping": dict(unit="", default="see DEFAULT_RAO", kinds="sea_state",
                              meaning="damping ratio zeta > 0"),
    "rao.<dof>.phase_deg": dict(unit="deg", default="see DEFAULT_RAO", kinds="sea_state",
                                meaning="extra phase of the response"),
    "rao_file": dict(unit="", default="(none)", kinds="sea_state",
                     meaning="RAO table CSV (period_s or freq_hz, <dof>_amp_<unit>_m, "
                             "<dof>_phase_deg), relative to the problem file; with a "
                             "heading_deg column (the rao.csv of stewart-plan rao) it is "
                             "interpolated at heading_deg; \"builtin:box_barge\" is the "
                             "shipped table of the default barge"),
    "platform_position_m": dict(unit="m", default="[0, 0, 0]", kinds="sines, sea_state, csv",
                                meaning="the platform base's origin relative to the point "
                                        "whose motion the kind gives (sea_state: the RAO "
                                        "reference point, the centre of gravity for "
                                        "stewart-plan rao tables), vessel frame x forward, "
                                        "y port, z up; sea_state: full scale"),
    "file": dict(unit="", default="(required)", kinds="csv",
                 meaning="base log CSV t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg, relative to "
                         "the problem file"),
    "time_offset_s": dict(unit="s", default="0", kinds="csv",
                          meaning="skip this much of the log: t = 0 is the log's first time "
                                  "plus this"),
    "cutoff_hz": dict(unit="Hz", default=f"{DEFAULT_CUTOFF_HZ:g}", kinds="csv",
                      meaning="smoothing cut-off for rates and accelerations"),
}

KIND_KEYS = {
    "rest": {"kind", "duration_s", "offset_mm_deg"},
    "sines": {"kind", "duration_s", "offset_mm_deg", "sines", "ramp_s", "platform_position_m"},
    "sea_state": {"kind", "duration_s", "offset_mm_deg", "hs_m", "tp_s", "gamma",
                  "heading_deg", "seed", "scale", "n_components", "rao", "rao_file",
                  "ramp_s", "platform_position_m"},
    "csv": {"kind", "duration_s", "file", "time_offset_s", "cutoff_hz", "platform_position_m"},
}
_ALL_KEYS = [k for k in BASE_KEYS if "." not in k]
RAO_KEYS = ("gain", "natural_period_s", "damping", "phase_deg")


def _offset(table, src, section) -> np.ndarray:
    v = files.get_numbers(table, "offset_mm_deg", None, src, section, length=6)
    if v is None:
        return np.zeros(6)
    return np.where(LINEAR, v * 1e-3, np.radians(v))


def _sines_from_config(entries, src, section) -> list[SineComponent]:
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise input_error(f"expected an array of tables [[{section}.sines]]", src,
                          key=f"[{section}] sines")
    if not entries:
        what = "kind 'path' with sines" if section == "reference" else "kind 'sines'"
        raise input_error(f"{what} needs at least one [[{section}.sines]] entry", src,
                          key=f"[{section}] sines")
    out = []
    for n, e in enumerate(entries, start=1):
        sec = f"{section}.sines #{n}"
        files.reject_unknown(e, ["dof", "amplitude_mm", "amplitude_m", "amplitude_deg",
                                 "amplitude_rad", "period_s", "phase_deg"], src, sec)
        if "dof" not in e:
            raise input_error("missing key 'dof' (x, y, z, rx, ry or rz)", src, key=f"[{sec}]")
        dof = files.get_string(e, "dof", None, src, sec, choices=DOFS)
        lin = files.POSE_KIND[dof] == "length"
        good = ("amplitude_mm", "amplitude_m") if lin else ("amplitude_deg", "amplitude_rad")
        wrong = ("amplitude_deg", "amplitude_rad") if lin else ("amplitude_mm", "amplitude_m")
        for w in wrong:
            if w in e:
                raise input_error(f"dof '{dof}' is a {'translation' if lin else 'rotation'}: "
                                  f"give {good[0]} (or {good[1]}), not {w}", src,
                                  key=f"[{sec}] {w}")
        given = [g for g in good if g in e]
        if len(given) != 1:
            raise input_error(f"give exactly one of {good[0]} or {good[1]}", src,
                              key=f"[{sec}]")
        amp = files.get_number(e, given[0], None, src, sec, nonnegative=True)
        amp *= {"amplitude_mm": 1e-3, "amplitude_m": 1.0, "amplitude_deg": math.pi / 180,
                "amplitude_rad": 1.0}[given[0]]
        if "period_s" not in e:
            raise input_error("missing key 'period_s'", src, key=f"[{sec}]")
        period = files.get_number(e, "period_s", None, src, sec, positive=True)
        phase = math.radians(files.get_number(e, "phase_deg", 0.0, src, sec))
        out.append(SineComponent(dof, amp, period, phase))
    return out


def _rao_from_config(table, src, section, base_dir):
    has_rao, has_file = "rao" in table, "rao_file" in table
    if has_file:
        if has_rao:
            raise input_error("give either rao (parametric) or rao_file (a table), not both",
                              src, key=f"[{section}] rao_file")
        name = files.get_string(table, "rao_file", None, src, section)
        if name.startswith(BUILTIN_PREFIX):
            if name[len(BUILTIN_PREFIX):] not in builtin_rao_tables():
                raise input_error(f"'{name}' is not a shipped RAO table; expected one of "
                                  + ", ".join(f'"{BUILTIN_PREFIX}{k}"'
                                              for k in builtin_rao_tables()),
                                  src, key=f"[{section}] rao_file")
            return load_rao_file(name)
        return load_rao_file(os.path.join(base_dir, name))
    if not has_rao:
        return None
    r = table["rao"]
    if isinstance(r, str):
        if r != "default":
            raise input_error(f"'{r}' is not 'default' (use rao_file for a table)", src,
                              key=f"[{section}] rao")
        return None
    if not isinstance(r, dict):
        raise input_error('expected "default" or tables [base.rao.<dof>]', src,
                          key=f"[{section}] rao")
    over = {}
    for dof, t in r.items():
        sec = f"{section}.rao.{dof}"
        if dof not in DOF_INDEX:
            raise input_error(f"'{dof}' is not a DOF (x, y, z, rx, ry, rz)", src,
                              key=f"[{section}.rao] {dof}")
        if not isinstance(t, dict):
            raise input_error(f"expected a table [{sec}] with keys {', '.join(RAO_KEYS)}",
                              src, key=f"[{section}.rao] {dof}")
        files.reject_unknown(t, RAO_KEYS, src, sec)
        d = DEFAULT_RAO[dof]
        over[dof] = ParametricRAO(
            files.get_number(t, "gain", d.gain, src, sec, nonnegative=True),
            files.get_number(t, "natural_period_s", d.natural_period_s, src, sec,
                             positive=True),
            files.get_number(t, "damping", d.damping_ratio, src, sec, positive=True),
            files.get_number(t, "phase_deg", d.phase_deg, src, sec))
    return over


def base_from_config(table: Mapping, source_path, section: str = "base") -> BaseMotion:
    """Build the base motion of a problem file's ``[base]`` table.

    ``source_path`` is the problem file (for messages and for resolving
    ``file``/``rao_file``).  Keys: :data:`BASE_KEYS`.  Keys that do not belong
    to the chosen kind, unknown keys, wrong units and impossible values raise
    :class:`StewartInputError` naming the file and key.  The result has
    ``duration_s`` set.
    """
    # A little over 80 lines: one branch per kind of motion, each only a few lines, kept
    # together so that the keys each kind accepts read in one place.
    src = None if source_path is None else str(source_path)
    base_dir = os.path.dirname(os.path.abspath(src)) if src else os.getcwd()
    if table is None:
        table = {}
    if not isinstance(table, Mapping):
        raise input_error("expected a table", src, key=f"[{section}]")
    files.reject_unknown(table, _ALL_KEYS, src, section)
    kind = files.get_string(table, "kind", "rest", src, section, choices=tuple(KIND_KEYS))
    for k in table:
        if k not in KIND_KEYS[kind]:
            users = [n for n, ks in KIND_KEYS.items() if k in ks]
            raise input_error(f"key is not used by kind '{kind}' (it belongs to "
                              f"{' / '.join(users)})", src, key=f"[{section}] {k}")
    duration = files.get_number(table, "duration_s", None, src, section, positive=True)
    position = files.get_numbers(table, "platform_position_m", None, src, section, length=3)

    def at_deck(m, length_scale):
        # the platform on deck: the motion of that point (exact rates and accelerations)
        if position is None or not np.any(position):
            return m
        return DeckPoint(m, np.asarray(position, float) * length_scale, m.duration_s)

    if kind == "csv":
        if "file" not in table:
            raise input_error("kind 'csv' needs key 'file' (the base log)", src,
                              key=f"[{section}] file")
        name = files.get_string(table, "file", None, src, section)
        off = files.get_number(table, "time_offset_s", 0.0, src, section, nonnegative=True)
        fc = files.get_number(table, "cutoff_hz", DEFAULT_CUTOFF_HZ, src, section,
                              positive=True)
        path = os.path.join(base_dir, name)
        rec = load_base_csv(path, cutoff_hz=fc, time_offset_s=off)
        lo, hi = rec.span
        if duration is None:
            duration = hi
        elif duration > hi * (1 + 1e-9):
            raise input_error(f"duration_s = {duration:g} s is longer than the log "
                              f"{rec.source} provides after time_offset_s = {off:g} s "
                              f"({hi:g} s; log span {rec.t_log[0]:g}..{rec.t_log[-1]:g} s)",
                              src, key=f"[{section}] duration_s")
        return at_deck(rec._with_duration(float(duration)), 1.0)

    if duration is None:
        duration = DEFAULT_DURATION_S
    offset = _offset(table, src, section)
    if kind == "rest":
        return Rest(offset, duration)
    ramp = files.get_number(table, "ramp_s", 0.0, src, section, nonnegative=True)

    def ramped(m):
        return RampedIn(m, ramp, offset, duration) if ramp > 0 else m
    if kind == "sines":
        comps = _sines_from_config(table.get("sines", []), src, section)
        return at_deck(ramped(Sines(tuple(comps), offset, duration)), 1.0)
    # sea_state
    for req in ("hs_m", "tp_s"):
        if req not in table:
            raise input_error(f"kind 'sea_state' needs key '{req}'", src,
                              key=f"[{section}] {req}")
    hs = files.get_number(table, "hs_m", None, src, section, positive=True)
    tp = files.get_number(table, "tp_s", None, src, section, positive=True)
    gamma = files.get_number(table, "gamma", 3.3, src, section)
    if gamma < 1:
        raise input_error(f"expected gamma >= 1, got {gamma:g}", src, key=f"[{section}] gamma")
    heading = files.get_number(table, "heading_deg", 150.0, src, section)
    seed = files.get_number(table, "seed", 0, src, section, integer=True, nonnegative=True)
    scale = files.get_number(table, "scale", 1.0, src, section, positive=True)
    ncomp = files.get_number(table, "n_components", 200, src, section, integer=True,
                             positive=True)
    rao = _rao_from_config(table, src, section, base_dir)
    if isinstance(rao, HeadingRAOTable) and not rao.covers(heading):
        lst = ", ".join(f"{v:g}" for v in rao.headings_deg)
        raise input_error(f"{heading:g} deg is outside the headings of {rao.source} ({lst} "
                          f"deg, which do not go round the circle)", src,
                          key=f"[{section}] heading_deg")
    # platform_position_m is full scale, like the sea state: 1/scale at model scale
    return at_deck(ramped(SeaState(hs, tp, gamma, heading, rao, seed, scale, ncomp, offset,
                                   duration)), 1.0 / scale)

"""Print the README's problem-file reference: every key with its unit and default.

The tables come from the code, so they cannot drift from what the loaders accept:

* ``[platform]``: :data:`stewart_plan.geometry.TOML_KEYS` (the keys
  ``Platform.from_mapping`` accepts), defaults from ``Platform.paper()``;
* ``[base]``: :data:`stewart_plan.motion.BASE_KEYS`;
* ``[problem]``, ``[reference]``, ``[planner]``, ``[smoothing]``, ``[export]``:
  :data:`stewart_plan.problem.PROBLEM_KEYS`.

Usage, from the repository root::

    python docs/make_key_tables.py            # print the block
    python docs/make_key_tables.py --write    # replace it in README.md
    python docs/make_key_tables.py --check    # exit 1 if README.md's copy is stale

The block sits in README.md between ``<!-- keys:start -->`` and ``<!-- keys:end -->``;
``tests/test_readme.py`` regenerates it and fails if the README's copy differs or a
key is missing.
"""
from __future__ import annotations

import sys
from pathlib import Path

START = "<!-- keys:start -->"
END = "<!-- keys:end -->"

#: what each [platform] key means; the unit is read off the key name and the default
#: off Platform.paper().  A key added to geometry.TOML_KEYS without an entry here makes
#: this script (and so the README test) fail.
PLATFORM_MEANING = {
    "preset": "start from this platform, then apply the keys below (only \"paper\")",
    "name": "a name shown in reports (\"custom\" once any geometry or limit key is given)",
    "joint_model": "\"paper\" (|psi|, |gamma| <= joint_limit_deg) or \"hardware\" "
                   "(|psi|, |gamma| <= universal_limit_deg and tilt <= spherical_limit_deg)",
    "radius_mm": "sets both radius_upper_mm and radius_lower_mm",
    "radius_upper_mm": "r_U: radius of the upper anchor circle",
    "radius_lower_mm": "r_B: radius of the lower anchor circle",
    "anchors_upper_deg": "alpha_U1..alpha_U6: angles of the upper anchors P_i in the upper frame",
    "anchors_lower_deg": "alpha_B1..alpha_B6: angles of the lower anchors O_i in the lower frame",
    "min_length_mm": "l_min: joint-to-joint leg length at zero stroke",
    "stroke_mm": "S: actuator travel; stroke D_i = l_i - l_min must stay in [0, S]",
    "joint_limit_deg": "paper model: bound on |psi_i| and |gamma_i| (paper eq. 51)",
    "universal_limit_deg": "hardware model: bound on |psi_i| and |gamma_i| (universal joint)",
    "spherical_limit_deg": "hardware model: bound on the spherical-joint tilt",
    "max_speed_mm_s": "actuator speed limit |dl/dt|",
    "max_accel_mm_s2": "actuator acceleration limit |d2l/dt2|",
    "max_jerk_mm_s3": "actuator jerk limit |d3l/dt3|",
    "min_conditioning": "singularity guard: smallest allowed inverse condition number of "
                        "J_U (rotation columns scaled by r_U)",
}

_UNIT_SUFFIX = (("_mm_s3", "mm/s³"), ("_mm_s2", "mm/s²"), ("_mm_s", "mm/s"),
                ("_deg", "deg"), ("_mm", "mm"))


def _unit(key: str) -> str:
    for suffix, unit in _UNIT_SUFFIX:
        if key.endswith(suffix):
            return unit
    return ""


def _num(x: float) -> str:
    return f"{x:.6g}"


def _platform_default(key: str, d: dict) -> str:
    if key == "preset":
        return "\"paper\""
    if key == "radius_mm":
        return "(unset)"
    if key == "min_length_mm":
        return f"{_num(d[key])} (from the paper's lowest height 415.705 mm)"
    v = d[key]
    if isinstance(v, str):
        return f"\"{v}\""
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_num(x) for x in v) + "]"
    return _num(v)


def _cell(text) -> str:
    """A table cell: '|' would split the cell, so escape it; '' becomes '-'."""
    s = str(text).replace("|", "\\|")
    if not s.startswith("`"):
        s = s.replace("<", "&lt;")  # else GitHub takes "<dof>" for an HTML tag
    return s if s else "–"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(_cell(c) for c in r) + " |" for r in rows]
    return out


def platform_rows() -> list[list[str]]:
    from stewart_plan.geometry import TOML_KEYS, Platform
    d = Platform.paper().to_dict()
    rows = []
    for key in TOML_KEYS:
        if key not in PLATFORM_MEANING:
            raise KeyError(f"[platform] key '{key}' has no meaning in docs/make_key_tables.py "
                           "PLATFORM_MEANING: add one")
        rows.append([f"`{key}`", _unit(key), _platform_default(key, d), _range("platform", key),
                     PLATFORM_MEANING[key]])
    return rows


def base_rows() -> list[list[str]]:
    from stewart_plan.motion import BASE_KEYS
    return [[f"`{k}`", v["unit"], v["default"], _range(*_base_key(k)), v["kinds"],
             v["meaning"]] for k, v in BASE_KEYS.items()]


def _base_key(k: str) -> tuple[str, str]:
    """'sines.period_s' -> ('base.sines', 'period_s'), 'rao.<dof>.gain' -> ('base.rao', ...)."""
    if k.startswith("sines."):
        return "base.sines", k.split(".", 1)[1]
    if k.startswith("rao.<dof>."):
        return "base.rao", k.rsplit(".", 1)[1]
    return "base", k


def _range(section: str, key: str) -> str:
    """The accepted range (stewart_plan.bounds), '–' for keys that are not numbers."""
    from stewart_plan.bounds import describe
    return describe(section, key) or "–"


def rao_rows() -> list[list[str]]:
    from stewart_plan.motion import DEFAULT_RAO
    return [[d, _num(r.gain), _num(r.natural_period_s), _num(r.damping_ratio),
             _num(r.phase_deg)] for d, r in DEFAULT_RAO.items()]


def problem_rows(section: str) -> list[list[str]]:
    from stewart_plan.problem import PROBLEM_KEYS
    return [[f"`{k}`", unit, default, _range(section, k), meaning]
            for k, (unit, default, meaning) in PROBLEM_KEYS[section].items()]


def render() -> str:
    """The Markdown block that goes between the markers (without the markers)."""
    from stewart_plan.problem import PROBLEM_KEYS
    cols = ["key", "unit", "default", "range", "meaning"]
    lines = ["<!-- generated by docs/make_key_tables.py: edit the code's key tables, "
             "then run it with --write -->", ""]
    lines += ["#### `[platform]`", "",
              "A platform file (`--platform P.toml`) holds the same keys in a `[platform]` "
              "table or at top level.", "",
              "`range` is the accepted range of each number, in the key's unit "
              "(`stewart_plan.bounds`); a value outside it is refused with the key named. "
              "A run may also create at most 200,000 knots (`duration_s / dt_s`) and "
              "5,000,000 controller samples (horizon plus homing and parking, times "
              "`rate_hz`), and a sea state at most 2e9 wave-component evaluations "
              "(samples times `n_components`).", ""]
    lines += _table(cols, platform_rows()) + [""]
    lines += ["#### `[base]`: the lower platform's motion in {abs}", "",
              "`kinds` says which `kind` uses the key; a key of another kind is refused. "
              "`sines.*` are the keys of each `[[base.sines]]` entry, `rao.<dof>.*` those "
              "of a `[base.rao.<dof>]` table (dof = x, y, z, rx, ry, rz).", ""]
    lines += _table(["key", "unit", "default", "range", "kinds", "meaning"], base_rows()) + [""]
    lines += ["`DEFAULT_RAO` (`rao = \"default\"`): generic second-order response per DOF "
              "(override any DOF with `[base.rao.<dof>]`, or give a "
              "measured table with `rao_file`), times the heading factor x cos β, y sin β, "
              "z 1, rx sin β, ry −cos β, rz −sin 2β (signed: with these phases the long-wave "
              "limits have the signs of a BEM table, see [Vessel RAOs](#vessel-raos)):", ""]
    lines += _table(["dof", "gain", "natural_period_s", "damping", "phase_deg"],
                    rao_rows()) + [""]
    titles = {"problem": "#### `[problem]`", "reference": "#### `[reference]`: what the "
              "upper platform should do in {abs}", "planner": "#### `[planner]`",
              "smoothing": "#### `[smoothing]`", "export": "#### `[export]`"}
    for section in ("problem", "reference", "planner", "smoothing", "export"):
        if section not in PROBLEM_KEYS:
            continue
        lines += [titles.get(section, f"#### `[{section}]`"), ""]
        lines += _table(cols, problem_rows(section)) + [""]
    for section in PROBLEM_KEYS:  # a section added later still gets a table
        if section not in titles:
            lines += [f"#### `[{section}]`", ""] + _table(cols, problem_rows(section)) + [""]
    return "\n".join(lines).rstrip() + "\n"


def main(argv: list[str]) -> int:
    """Print the tables; ``--write`` puts them into README.md, ``--check`` checks it."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from readme_block import publish
    return publish(render(), START, END, argv, "make_key_tables.py")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

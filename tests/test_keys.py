"""The key schema (stewart_plan.keys): every declared key is what the loaders read, the
dataclasses default to, the bounds check and the docs show."""
from __future__ import annotations

import math

import numpy as np
import pytest

from stewart_plan import bounds, keys, motion
from stewart_plan.errors import StewartInputError
from stewart_plan.geometry import Platform
from stewart_plan.options import ControllerOptions, ExportOptions, SmoothingOptions
from stewart_plan.planner import PlannerOptions
from stewart_plan.problem import parse_problem

#: section -> the dataclass its keys fill
TARGETS = {"platform": Platform, "planner": PlannerOptions, "smoothing": SmoothingOptions,
           "export": ExportOptions, "controller": ControllerOptions}
NUMERIC = ("number", "integer", "fraction")


def _parsed(section: str, table: dict):
    """The object a one-section problem fills."""
    pr = parse_problem({section: table}, "t.toml")
    if section == "platform":
        return pr.platform
    return getattr(pr, section)


@pytest.mark.parametrize("section", sorted(TARGETS))
def test_dataclass_defaults_are_the_declared_ones(section):
    cls = TARGETS[section]
    obj = cls()
    problem = parse_problem({}, "t.toml")
    for k in keys.SECTIONS[section].values():
        if k.field is not None and k.default is not None:
            # a key the section's dataclass does not hold fills the Problem itself
            holder = obj if hasattr(obj, k.field) else problem
            assert getattr(holder, k.field) == k.default, f"[{section}] {k.name}"


@pytest.mark.parametrize("section", sorted(TARGETS))
def test_an_empty_section_gives_the_dataclass_defaults(section):
    got = _parsed(section, {})
    want = TARGETS[section]()
    if section == "export":   # the export rate defaults to the setpoint rate
        want = ExportOptions(rate_hz=SmoothingOptions().rate_hz)
    if section == "planner":  # an empty [spec]: no dead band
        assert got.dead_band == (0.0,) * 6
    assert got == want


def _cases():
    for sec in TARGETS:
        for k in keys.SECTIONS[sec].values():
            if k.kind in NUMERIC and k.field and k.default is not None and k.shown is None:
                yield sec, k


@pytest.mark.parametrize("sec,key", list(_cases()), ids=lambda v: getattr(v, "name", v))
def test_the_documented_default_read_from_a_file_is_the_default(sec, key):
    """The docs' default (file units) written into a file reads back as the SI default:
    the SI factor, the default and its text agree."""
    shown = float(key.default_text)
    value = int(shown) if key.kind == "integer" else shown
    got = getattr(_parsed(sec, {key.name: value}), key.field)
    assert got == pytest.approx(key.default, rel=1e-5, abs=1e-12)


@pytest.mark.parametrize("sec,key", [(s, k) for s in keys.PROBLEM_SECTIONS
                                     for k in keys.SECTIONS[s].values()
                                     if k.range is not None and k.kind in NUMERIC],
                         ids=lambda v: getattr(v, "name", v))
def test_a_value_beyond_the_declared_range_is_refused_naming_the_key(sec, key):
    bad = key.range[1] * 2 + 1
    with pytest.raises(StewartInputError) as info:
        parse_problem({sec: {key.name: int(bad) if key.kind == "integer" else bad}}, "t.toml")
    assert f"[{sec}] {key.name}" in str(info.value)


def test_platform_ranges_are_checked_and_converted():
    for k in keys.PLATFORM.values():
        if k.range is None or k.kind not in NUMERIC:
            continue
        with pytest.raises(StewartInputError, match=f"{k.name}.*out of range"):
            Platform.from_mapping({k.name: k.range[1] * 2}, "p.toml")
    p = Platform.from_mapping({"stroke_mm": 120.0, "joint_limit_deg": 20.0}, "p.toml")
    assert p.stroke == pytest.approx(0.120) and p.joint_limit == pytest.approx(math.radians(20))


def test_bounds_hold_every_declared_range():
    for sec, table in keys.SECTIONS.items():
        for k in table.values():
            if k.range is not None:
                assert bounds.lookup(sec, k.name) == k.range
            else:
                assert bounds.lookup(sec, k.name) is None


def test_fractions_are_refused_at_one():
    with pytest.raises(StewartInputError, match=r"\[planner\] speed_margin"):
        parse_problem({"planner": {"speed_margin": 1.0}}, "t.toml")


def test_spec_factors_are_mm_and_deg():
    pr = parse_problem({"spec": {"x_mm": 2.0, "rz_deg": 3.0}}, "t.toml")
    np.testing.assert_allclose(pr.spec, [2e-3, 0, 0, 0, 0, math.radians(3.0)])


def test_the_reference_cutoff_default_is_the_base_csv_one():
    assert keys.REFERENCE["cutoff_hz"].default == motion.DEFAULT_CUTOFF_HZ


def test_a_key_is_declared_once():
    with pytest.raises(ValueError, match="twice"):
        keys.section("s", keys.Key("a", "x"), keys.Key("a", "y"))
    with pytest.raises(ValueError, match="kind"):
        keys.Key("a", "x", kind="float")


def test_base_keys_read_through_their_declarations():
    """[base] defaults and ranges come from keys.BASE (and its sines and RAO tables)."""
    pr = parse_problem({"base": {"kind": "sea_state", "hs_m": 1.0, "tp_s": 8.0,
                                 "duration_s": 2.0}}, "t.toml")
    sea = pr.base
    while not hasattr(sea, "n_components"):
        sea = sea.motion
    assert sea.n_components == keys.BASE["n_components"].default
    for sec, table, key in (("base", {"kind": "rest", "duration_s": 1e9}, "[base] duration_s"),
                            ("base", {"kind": "sines", "sines": [
                                {"dof": "z", "amplitude_mm": 1.0, "period_s": 1e9}]},
                             "[base.sines #1] period_s")):
        with pytest.raises(StewartInputError, match=r"out of range") as info:
            parse_problem({sec: table}, "t.toml")
        assert key in str(info.value)
    pr = parse_problem({"base": {"kind": "sines", "duration_s": 2.0, "sines": [
        {"dof": "rx", "amplitude_deg": 2.0, "period_s": 4.0, "phase_deg": 90.0}]}}, "t.toml")
    tr = pr.base.evaluate(np.array([0.0]))
    assert tr.pose[0, 3] == pytest.approx(math.radians(2.0))   # 2 deg * sin(90 deg)

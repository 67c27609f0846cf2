"""Platform: the paper's geometry, TOML round trip, and validation errors that name the field."""
import dataclasses

import numpy as np
import pytest

from stewart_plan.errors import StewartInputError
from stewart_plan.geometry import DEG, Platform



def test_paper_anchors_match_table_1(platform):
    a_U = [15, 105, 135, 225, 255, 345]
    a_B = [45, 75, 165, 195, 285, 315]
    for pts, ang in ((platform.upper_points, a_U), (platform.lower_points, a_B)):
        assert pts.shape == (6, 3)
        np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1]), 0.184, atol=1e-15)
        np.testing.assert_allclose(np.degrees(np.arctan2(pts[:, 1], pts[:, 0])) % 360, ang,
                                   atol=1e-12)
        np.testing.assert_array_equal(pts[:, 2], 0)
    assert platform.stroke == pytest.approx(0.150)
    assert platform.psi_limit == platform.gamma_limit == pytest.approx(24.25 * DEG)
    assert platform.tilt_limit is None
    hw = platform.with_joint_model("hardware")
    assert hw.psi_limit == pytest.approx(32.25 * DEG) and hw.tilt_limit == pytest.approx(24.25 * DEG)


def test_home_height_puts_every_leg_at_mid_stroke(platform):
    z = platform.home_pose()[2]
    L = np.linalg.norm(np.array([0, 0, z]) + platform.upper_points - platform.lower_points, axis=1)
    np.testing.assert_allclose(L, platform.min_length + platform.stroke / 2, atol=1e-15)


def _same(a: Platform, b: Platform):
    for f in dataclasses.fields(Platform):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, str):
            assert x == y, f.name
        else:
            np.testing.assert_allclose(y, x, rtol=1e-13, atol=0, err_msg=f.name)


def test_toml_round_trip(tmp_path, platform):
    custom = platform.replace(radius_upper=0.15, anchors_upper=tuple(np.radians(
        [10, 110, 130, 230, 250, 350])), stroke=0.2, joint_model="hardware",
        max_speed=0.25, max_accel=2.5, max_jerk=40.0, min_conditioning=0.05, name="bench rig")
    for p in (platform, custom):
        path = tmp_path / f"{p.name.replace(' ', '_')}.toml"
        text = p.to_toml(path)
        assert path.read_text() == text and text.startswith("[platform]")
        back = Platform.from_toml(path)
        _same(p, back)
    # the same keys at top level (no [platform] header) load too
    flat = tmp_path / "flat.toml"
    flat.write_text("stroke_mm = 120\nradius_mm = 170\n")
    p = Platform.from_toml(flat)
    assert p.stroke == pytest.approx(0.12)
    assert p.radius_upper == p.radius_lower == pytest.approx(0.17)


def test_a_problem_file_without_a_platform_table_is_the_default_platform(tmp_path):
    """`check --platform PROBLEM.toml` of a problem planned on the default platform: its
    tables are the problem's, not platform keys, and the platform is the one it plans on."""
    from stewart_plan.problem import load_problem
    f = tmp_path / "p.toml"
    f.write_text('[problem]\nname = "p"\n[base]\nkind = "rest"\nduration_s = 1.0\n'
                 '[reference]\nkind = "hold"\n')
    _same(load_problem(f).platform, Platform.from_toml(f))
    # a misspelled table in a platform file is still refused
    g = tmp_path / "q.toml"
    g.write_text("[platfrom]\nstroke_mm = 120\n")
    with pytest.raises(StewartInputError, match="platfrom"):
        Platform.from_toml(g)


def test_toml_preset_and_overrides(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text('[platform]\npreset = "paper"\njoint_model = "hardware"\nmax_speed_mm_s = 80\n')
    p = Platform.from_toml(f)
    assert p.joint_model == "hardware" and p.max_speed == pytest.approx(0.08)
    assert p.radius_upper == Platform.paper().radius_upper


@pytest.mark.parametrize("body, key, what", [
    ("anchors_upper_deg = [15, 105, 135, 225, 255]", "anchors_upper_deg", "6 anchor"),
    ("anchors_lower_deg = [45, 45, 165, 195, 285, 315]", "anchors_lower_deg", "coincide"),
    ("stroke_mm = -10", "stroke_mm", "positive number, got -10"),   # in the file's unit
    ("radius_mm = 0", "radius_mm", "positive"),
    ("radius_upper_mm = 0", "radius_upper_mm", "positive"),
    ("radius_lower_mm = -184", "radius_lower_mm", "positive"),
    ("strok_mm = 150", "strok_mm", "stroke_mm"),        # unknown key, with a hint
    ('stroke_mm = "150"', "stroke_mm", "expected a number"),
    ("anchors_upper_deg = 15", "anchors_upper_deg", "list of numbers"),
    ('joint_model = "soft"', "joint_model", "paper, hardware"),
    ("joint_limit_deg = 95", "joint_limit_deg", "90"),
    ("min_length_mm = 100\nstroke_mm = 10\nradius_lower_mm = 600", "min_length", "home pose"),
    ("max_speed_mm_s = 0", "max_speed_mm_s", "positive"),
    ("min_conditioning = 1.5", "min_conditioning", "[0, 1)"),
])
def test_invalid_platform_files_name_the_field(tmp_path, body, key, what):
    f = tmp_path / "bad.toml"
    f.write_text("[platform]\n" + body + "\n")
    with pytest.raises(StewartInputError) as exc:
        Platform.from_toml(f)
    msg = str(exc.value)
    assert "\n" not in msg
    assert str(f) in msg and key in msg and what in msg, msg


def test_malformed_toml_names_the_line(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text("[platform]\nstroke_mm = 150\nradius_mm = = 3\n")
    with pytest.raises(StewartInputError, match=r"broken\.toml:3: malformed TOML"):
        Platform.from_toml(f)
    with pytest.raises(StewartInputError, match="not found"):
        Platform.from_toml(tmp_path / "missing.toml")


@pytest.mark.parametrize("kw, key", [
    (dict(anchors_upper=(0.1, 0.2, 0.3)), "anchors_upper"),
    (dict(anchors_upper=(0.0, 0.0, 1.0, 2.0, 3.0, 4.0)), "anchors_upper"),
    (dict(stroke=-0.01), "stroke"),
    (dict(radius_lower=0.0), "radius_lower"),
    (dict(min_length=float("nan")), "min_length"),
    (dict(joint_model="soft"), "joint_model"),
    (dict(min_length=0.1, stroke=0.01, radius_lower=0.6), "min_length"),
])
def test_invalid_platform_in_python_names_the_field(kw, key):
    with pytest.raises(StewartInputError, match=key):
        Platform.paper(**kw)


def test_fingerprint_tracks_geometry(platform):
    assert platform.fingerprint() == Platform.paper().fingerprint()
    assert platform.fingerprint() != platform.replace(stroke=0.149).fingerprint()
    assert platform.fingerprint() == platform.replace(name="renamed").fingerprint()


def test_limits_dict_units(platform):
    d = platform.limits_dict()
    assert d["stroke_mm"] == pytest.approx([0, 150])
    assert d["joint_limit_deg"]["psi"] == pytest.approx(24.25)
    assert d["max_speed_mm_s"] == pytest.approx(platform.max_speed * 1e3)
    assert "tilt" in platform.with_joint_model("hardware").limits_dict()["joint_limit_deg"]

"""stewart_plan.bem without capytaine: vessel files, the rao.csv table, the shipped table
of the default barge (checked against wave physics), and the CLI's errors."""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from stewart_plan.bem import (COLUMNS, default_rao_table, default_rao_table_path, load_vessel,
                              read_rao_table, write_rao_csv)
from stewart_plan.bem.solve import MIRROR_SIGN, file_degrees, natural_period
from stewart_plan.cli import main
from stewart_plan.errors import StewartInputError
from helpers import write

REPO = Path(__file__).resolve().parents[1]
BARGE = REPO / "problems" / "vessels" / "box_barge.toml"
G = 9.80665

BOX = """
[hull]
kind = "box"
length_m = 40.0
beam_m = 12.0
draft_m = 4.0
cog_m = [0.0, 0.0, -1.0]
kxx_m = 4.2
kyy_m = 10.0
kzz_m = 10.5
[rao]
periods_s = [4.0, 8.0, 60.0]
headings_deg = [0, 90, 180]
"""


def test_default_barge_file_reads():
    v = load_vessel(BARGE)
    assert (v.kind, v.length_m, v.beam_m, v.draft_m) == ("box", 100.0, 30.0, 6.0)
    assert v.periods_s.size == 34 and v.periods_s[0] == 2.0 and v.periods_s[-1] == 33.0
    # six panels per wavelength at the shortest period (deep water, g T² / 2 pi)
    assert v.panel_size_m <= G * v.periods_s[0] ** 2 / (2 * math.pi) / 6
    assert list(v.headings_deg) == [0, 30, 60, 90, 120, 150, 180]
    assert math.isinf(v.water_depth_m) and v.roll_damping_ratio == 0.05
    assert v.mass_kg is None and v.box_volume_m3 == 18000.0


def test_file_degrees_are_the_vessel_files_values():
    """Headings in rad back in degrees: radians to degrees is not exact (30 deg comes back
    29.999999999999996), so each heading is the vessel file's value or its mirror image."""
    v = load_vessel(BARGE)
    given = np.asarray(v.headings_deg, float)
    mirrored = (360.0 - given[1:-1]) % 360.0
    rad = np.radians(np.concatenate([given, mirrored]))
    assert not np.array_equal(np.degrees(rad[:7]), given)     # the inexact round trip
    assert file_degrees(rad, v).tolist() == given.tolist() + [330, 300, 270, 240, 210]
    assert file_degrees((), v).size == 0


def test_fingerprint_is_the_hulls(tmp_path):
    base = load_vessel(write(tmp_path, BOX))
    same = load_vessel(write(tmp_path, BOX.replace("[hull]", "# comment\n[hull]"), "b.toml"))
    assert base.fingerprint() == same.fingerprint()
    # mass properties and the extra roll damping enter only the equation of motion
    other = BOX.replace("kxx_m = 4.2", "kxx_m = 5.0") + "roll_damping_ratio = 0.1\n"
    assert load_vessel(write(tmp_path, other, "c.toml")).fingerprint() == base.fingerprint()
    for old, new in (("draft_m = 4.0", "draft_m = 4.5"), ("[0.0, 0.0, -1.0]", "[0.0, 0.0, -0.5]"),
                     ("[0, 90, 180]", "[0, 90]"), ("60.0]", "50.0]")):
        v = load_vessel(write(tmp_path, BOX.replace(old, new), "d.toml"))
        assert v.fingerprint() != base.fingerprint(), old


def test_period_range_and_heading_wrap(tmp_path):
    v = load_vessel(write(tmp_path, BOX.replace("[4.0, 8.0, 60.0]", "{ from = 5, to = 7, step = 0.5 }")
                          .replace("[0, 90, 180]", "[-90, 0, 180]")))
    assert np.allclose(v.periods_s, [5, 5.5, 6, 6.5, 7])
    assert list(v.headings_deg) == [0, 180, 270]


@pytest.mark.parametrize("old,new,message", [
    ("kind = \"box\"", "kind = \"box\"\ncolour = 1", "[hull] colour: unknown key"),
    ("[rao]", "[rao]\nperiod_s = 3", "[rao] period_s: unknown key; did you mean 'periods_s'"),
    ("[hull]", "[ship]\n[hull]", "ship: unknown key"),
    ("kind = \"box\"", "kind = \"raft\"", "[hull] kind: 'raft' is not one of: box, mesh"),
    ("length_m = 40.0", "length_m = -40.0", "[hull] length_m: expected a value in [1, 1000] m"),
    ("draft_m = 4.0", "draft_m = 4.0\nfile = \"x.stl\"", "[hull] file: not a key of kind = \"box\""),
    ("kxx_m = 4.2\n", "", "[hull] kxx_m: missing required key"),
    ("beam_m = 12.0\n", "", "[hull] beam_m: missing required key for kind = \"box\""),
    ("[0, 90, 180]", "[0, 90, 450]", "[rao] headings_deg: expected a value in [-360, 360]"),
    ("[0, 90, 180]", "[0, 90, 360]", "[rao] headings_deg: headings repeat"),
    ("[4.0, 8.0, 60.0]", "[8.0, 4.0]", "[rao] periods_s: expected strictly increasing"),
    ("[4.0, 8.0, 60.0]", "[4.0]", "expected at least two periods"),
    ("[4.0, 8.0, 60.0]", "{ from = 4, to = 8 }", "[rao] periods_s.step: expected a table"),
    ("[4.0, 8.0, 60.0]", "{ from = 4, to = 8, step = 0.001 }", "at most 400"),
    ("[4.0, 8.0, 60.0]", "[4.0, 8.0, 60.0]\nwater_depth_m = 3.0",
     "[rao] water_depth_m: water depth 3 m is not below the keel"),
    ("[4.0, 8.0, 60.0]", "[4.0, 8.0, 60.0]\nroll_damping_ratio = 1.5",
     "[rao] roll_damping_ratio: expected a value in [0, 0.99]"),
    ("kxx_m = 4.2", "kxx_m = 4.2\nmass_kg = 1e6", "[hull] mass_kg: a floating box"),
    ("cog_m = [0.0, 0.0, -1.0]", "cog_m = [0.0, 0.0]", "[hull] cog_m: expected 3 numbers"),
])
def test_bad_vessel_files_name_file_and_key(tmp_path, old, new, message):
    assert old in BOX
    p = write(tmp_path, BOX.replace(old, new))
    with pytest.raises(StewartInputError) as e:
        load_vessel(p)
    text = str(e.value)
    assert text.startswith(str(p)) and message in text and "\n" not in text, text


def test_mesh_file_must_exist(tmp_path):
    text = BOX.replace('kind = "box"', 'kind = "mesh"\nfile = "hull.gdf"')
    for k in ("length_m = 40.0\n", "beam_m = 12.0\n", "draft_m = 4.0\n"):
        text = text.replace(k, "")
    with pytest.raises(StewartInputError, match=r"\[hull\] file: mesh file not found"):
        load_vessel(write(tmp_path, text))
    (tmp_path / "hull.gdf").write_text("x")
    v = load_vessel(write(tmp_path, text))
    assert v.kind == "mesh" and Path(v.mesh_file) == tmp_path / "hull.gdf"


def test_table_round_trip(tmp_path, rng):
    heads, periods = np.array([0.0, 45.0, 270.0]), np.array([3.0, 5.0, 9.0, 20.0])
    H = rng.normal(size=(3, 6, 4)) + 1j * rng.normal(size=(3, 6, 4))
    write_rao_csv(tmp_path / "rao.csv", heads, periods, H, ["a comment"])
    lines = (tmp_path / "rao.csv").read_text().splitlines()
    assert lines[0] == "# a comment" and lines[1] == ",".join(COLUMNS)
    t = read_rao_table(tmp_path / "rao.csv")
    assert np.array_equal(t.headings_deg, heads) and np.array_equal(t.periods_s, periods)
    assert np.allclose(t.rao, H, rtol=1e-7, atol=1e-9)
    # rx_amp_deg_m holds degrees: a 1 rad/m response is written as 57.3 deg/m
    row = np.loadtxt(tmp_path / "rao.csv", delimiter=",", skiprows=2)[0]
    assert row[COLUMNS.index("rx_amp_deg_m")] == pytest.approx(np.degrees(abs(H[0, 3, 0])), rel=1e-8)


@pytest.mark.parametrize("edit,message", [
    (lambda s: s.replace("heading_deg,", "heading_x,", 1), "missing column 'heading_deg'"),
    (lambda s: s.replace(",x_amp_m_m,", ",x_amp_mm_m,", 1), "unexpected column 'x_amp_mm_m'"),
    (lambda s: s.replace("\n45,9,", "\n45,4,", 1), "heading 45 deg: expected two or more strictly"),
    (lambda s: "\n".join(l for l in s.splitlines() if not l.startswith("45,9,")),
     "heading 45 deg: its periods differ"),
])
def test_table_errors_are_located(tmp_path, edit, message):
    H = np.ones((2, 6, 3), complex)
    write_rao_csv(tmp_path / "rao.csv", [0.0, 45.0], [3.0, 5.0, 9.0], H)
    p = tmp_path / "rao.csv"
    p.write_text(edit(p.read_text()))
    with pytest.raises(StewartInputError, match=message):
        read_rao_table(p)


# ------------------------------------------------------------------ the shipped table

@pytest.fixture(scope="module")
def shipped():
    return default_rao_table()


def test_shipped_table_is_the_default_barge(shipped):
    v = load_vessel(BARGE)
    assert np.allclose(shipped.periods_s, v.periods_s)
    assert list(shipped.headings_deg) == list(range(0, 360, 30))  # computed 0..180 + mirror
    meta = json.loads(default_rao_table_path().with_suffix(".json").read_text())
    assert meta["vessel"]["fingerprint"] == v.fingerprint()
    assert meta["headings_mirrored_deg"] == [210, 240, 270, 300, 330]


def test_shipped_table_follows_long_waves(shipped):
    """Long waves (33 s, 1.7 km): the barge rides the surface.  Heave -> 1 in phase; pitch
    -> the wave slope k cos(beta), roll -> k sin(beta) with the sign of the slope
    (exp(+i w t): eta = cos(wt - k x cos b - k y sin b), so ry = -d eta/dx
    = Re(i k cos b e^{iwt}) and rx = d eta/dy = Re(-i k sin b e^{iwt}))."""
    k = (2 * math.pi / shipped.periods_s[-1]) ** 2 / G
    for b in shipped.headings_deg:
        H = shipped.at_heading(b)[:, -1]
        br = math.radians(b)
        assert H[2] == pytest.approx(1.0, abs=0.01)
        assert H[4] == pytest.approx(1j * k * math.cos(br), abs=0.03 * k)
        assert H[3] == pytest.approx(-1j * k * math.sin(br), abs=0.06 * k)


def test_shipped_table_symmetry(shipped):
    """A port/starboard-symmetric hull in head or following seas: no sway, roll or yaw;
    waves from the other side mirror y, rx, rz."""
    for b in (0.0, 180.0):
        H = shipped.at_heading(b)
        assert np.abs(H[[1, 3, 5]]).max() == 0.0 and np.abs(H[2]).max() > 0.5
    for b in (30.0, 60.0, 90.0, 120.0, 150.0):
        assert np.allclose(shipped.at_heading(360 - b),
                           shipped.at_heading(b) * MIRROR_SIGN[:, None], rtol=1e-7, atol=1e-9)


def test_shipped_hydrostatics_match_the_box():
    """GM_T = KB + BM - KG = 3 + B²/(12 T) - 7.5 = 8.0 m and C33 = rho g L B for the barge;
    capytaine's panel integration of the waterplane is within 2% of them."""
    meta = json.loads(default_rao_table_path().with_suffix(".json").read_text())
    hs = meta["hydrostatics"]
    assert hs["GM_transverse_m"] == pytest.approx(3 + 30 ** 2 / 72 - 7.5, rel=0.02)
    assert hs["stiffness"]["C33_N_m"] == pytest.approx(1025 * G * 100 * 30, rel=1e-6)
    assert hs["displacement_kg"] == pytest.approx(1025 * 18000, rel=1e-9)
    T = meta["natural_periods_s"]
    assert 7 < T["heave"] < 9 and 8 < T["roll"] < 11 and 6 < T["pitch"] < 9


def test_natural_period_iteration():
    """T = 2 pi sqrt((m + a(w_n)) / c): with a linear a(w) the fixed point is found."""
    w = np.linspace(0.1, 3.0, 50)
    a = 2.0 + 0.5 * w
    T = natural_period(4.0, 30.0, w, a)
    wn = 2 * math.pi / T
    assert wn ** 2 * (4.0 + 2.0 + 0.5 * wn) == pytest.approx(30.0, rel=1e-9)
    assert math.isnan(natural_period(4.0, 0.0, w, a))


# ------------------------------------------------------------------ the command line

def test_rao_command_without_capytaine(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "capytaine", None)     # import capytaine -> ImportError
    monkeypatch.setenv("STEWART_PLAN_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "out"
    rc = main(["rao", str(write(tmp_path, BOX)), "-o", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1
    assert 'pip install -e ".[bem]"' in err
    assert not out.exists() or not any(out.iterdir())


def test_rao_command_bad_input(tmp_path, capsys):
    p = write(tmp_path, BOX.replace("beam_m", "width_m"))
    assert main(["rao", str(p), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("stewart-plan rao: error:") and "[hull] width_m" in err
    assert main(["rao", str(tmp_path / "missing.toml")]) == 2
    assert main(["rao", str(write(tmp_path, BOX)), "--jobs", "0"]) == 2


def test_hydrostatics_round_trip_the_shipped_json():
    """The shipped rao.json's hydrostatics read into Hydrostatics and written back are the
    same JSON, key order included (rao.json and the BEM cache use this form)."""
    from stewart_plan.bem.hydrostatics import Hydrostatics
    text = default_rao_table_path().with_suffix(".json").read_text()
    hs = json.loads(text)["hydrostatics"]
    h = Hydrostatics.from_dict(hs)
    assert h.C33_N_m == hs["stiffness"]["C33_N_m"] and h.centre_of_buoyancy_m[2] < 0
    assert json.dumps(h.to_dict()) == json.dumps(hs)
    with pytest.raises(KeyError, match="GM_transverse_m"):
        Hydrostatics.from_dict({k: v for k, v in hs.items() if k != "GM_transverse_m"})


def test_bem_cache_keeps_the_vessel_files_headings(tmp_path):
    """The cache holds the headings in degrees as the vessel file gives them (30, 60 and
    the 1e-9-rounded 100/3 included), and loads them back in rad."""
    from stewart_plan.bem.hydrostatics import Hydrostatics
    from stewart_plan.bem.solve import Hydrodynamics
    heads = np.array([0.0, 30.0, 60.0, round(100 / 3, 9)])
    hs = Hydrostatics.from_dict(json.loads(
        default_rao_table_path().with_suffix(".json").read_text())["hydrostatics"])
    k, h = 2, heads.size
    hydro = Hydrodynamics(np.array([0.5, 1.0]), np.radians(heads), np.zeros((k, 6, 6)),
                          np.zeros((k, 6, 6)), np.zeros((k, h, 6), complex), np.eye(6), hs,
                          10, 0.1, "x")
    hydro.save(tmp_path / "c.npz")
    with np.load(tmp_path / "c.npz") as z:
        assert z["headings_deg"].tolist() == heads.tolist()
    back = Hydrodynamics.load(tmp_path / "c.npz")
    assert np.array_equal(back.headings_rad, np.radians(heads)) and back.hydrostatics == hs

"""Messages name what the user typed."""
import json

import pytest

from stewart_plan.cli import main


def err_line(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def run_plan(tmp_path, text):
    f = tmp_path / "p.toml"
    f.write_text(text)
    return main(["plan", str(f), "-o", str(tmp_path / "o"), "--quiet"])


def test_infeasible_start_names_base_reference_and_the_limit(tmp_path, capsys):
    assert run_plan(tmp_path, "[platform]\nmax_speed_mm_s = 1\n[base]\nkind = 'sines'\n"
                    "duration_s = 1\n[[base.sines]]\ndof = 'z'\namplitude_mm = 20\n"
                    "period_s = 2\n[planner]\ninitial = 'reference'\n") == 2
    err = err_line(capsys)
    assert "[base]/[reference]" in err and "max_speed_mm_s" in err
    assert "[planner] initial:" not in err


def test_offset_out_of_the_workspace_names_the_stroke(tmp_path, capsys):
    assert run_plan(tmp_path, "[base]\nkind = 'rest'\nduration_s = 1\n"
                    "offset_mm_deg = [0, 0, 200, 0, 0, 0]\n[planner]\ninitial = 'reference'\n") == 2
    err = err_line(capsys)
    assert "[base]/[reference]" in err and "stroke_mm" in err


@pytest.mark.parametrize("body,expect", [
    ("sines = 5", "[[reference.sines]]"),
    ("sines = []", "[[reference.sines]]"),
    ("[[reference.sines]]\ndof = 'q'", "[reference.sines #1] dof"),
])
def test_reference_sines_errors_name_reference(tmp_path, capsys, body, expect):
    assert run_plan(tmp_path, f"[base]\nduration_s = 1\n[reference]\nkind = 'path'\n"
                              f"{body}\n") == 2
    err = err_line(capsys)
    assert expect in err and "base.sines" not in err


def test_tiny_period_is_refused_at_its_key(tmp_path, capsys):
    assert run_plan(tmp_path, "[base]\nkind = 'sines'\nduration_s = 1\n[[base.sines]]\n"
                              "dof = 'z'\namplitude_mm = 3\nperiod_s = 1e-300\n") == 2
    assert "[base.sines #1] period_s" in err_line(capsys)


@pytest.mark.parametrize("value", ["inf", "nan", "-5", "1e300"])
def test_workspace_heights_name_the_option(capsys, value):
    assert main(["workspace", "--heights-mm", value]) == 2
    err = err_line(capsys)
    assert "--heights-mm" in err and "row 0" not in err


def test_json_into_proc_names_the_file(tmp_path, capsys):
    motion = tmp_path / "m.csv"
    motion.write_text("t_s,D1_mm,D2_mm,D3_mm,D4_mm,D5_mm,D6_mm\n"
                      + "".join(f"{0.01 * i},75,75,75,75,75,75\n" for i in range(10)))
    rc = main(["check", str(motion), "--json", "/proc/x"])
    assert rc in (1, 2)
    err = err_line(capsys)
    assert "/proc/x" in err and ".tmp" not in err


@pytest.mark.parametrize("argv,key", [
    (["codegen", "-o", ""], "-o/--output"),
    (["check", "M", "--json", ""], "--json"),
    (["check", "M", "-o", ""], "-o/--outdir"),
    (["check", "M", "--platform", ""], "--platform"),
    (["workspace", "--json", ""], "--json"),
    (["run", "-o", ""], "-o/--out"),
    (["plan", "P", "-o", " "], "-o/--out"),
])
def test_empty_names_are_refused(tmp_path, capsys, argv, key):
    m = tmp_path / "m.csv"
    m.write_text("t_s,D1_mm,D2_mm,D3_mm,D4_mm,D5_mm,D6_mm\n0,75,75,75,75,75,75\n"
                 "0.01,75,75,75,75,75,75\n")
    p = tmp_path / "p.toml"
    p.write_text("[base]\nduration_s = 0.5\n")
    argv = [{"M": str(m), "P": str(p)}.get(a, a) for a in argv]
    assert main(argv) == 2
    assert key in err_line(capsys)


@pytest.mark.parametrize("body,key", [
    ("[platform]\nstroke_mm = 0.15\n", "[platform] stroke_mm"),        # metres in a mm key
    ("[planner]\nstroke_margin_mm = 80\n", "[planner] stroke_margin_mm"),
])
def test_no_stroke_inside_the_margins_names_the_key_given(tmp_path, capsys, body, key):
    assert run_plan(tmp_path, body + "[base]\nduration_s = 1\n") == 2
    err = err_line(capsys)
    assert f"p.toml: {key}: a stroke of" in err and "margins of" in err
    assert ("0.15 mm" in err) == ("stroke_mm = 0.15" in body)


def test_simulate_out_of_spec_says_the_share_within(tmp_path, capsys):
    # a heave beyond the stroke: the top leaves the 1 mm spec at every crest
    f = tmp_path / "s.toml"
    f.write_text("[base]\nkind = 'sines'\nduration_s = 3\n[[base.sines]]\ndof = 'z'\n"
                 "amplitude_mm = 100\nperiod_s = 3\n[spec]\nz_mm = 1\n")
    assert main(["simulate", str(f), "-o", str(tmp_path / "o"), "--no-figures"]) == 1
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("OUT OF SPEC"))
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    pct = rep["within_spec_pct"]["overall"]
    assert 0 <= pct < 100
    assert line.startswith(f"OUT OF SPEC: within [spec] {pct:.1f} % of the time;")


def test_an_unknown_unit_lists_every_unit_a_pose_column_takes(tmp_path, capsys):
    from stewart_plan.files import UNIT_FACTORS, UNIT_KIND
    f = tmp_path / "log.csv"
    f.write_text("t_s,x_cm,y_m,z_m,rx_deg,ry_deg,rz_deg,temp_C\n0,1,0,0.49,0,0,0,20\n")
    assert main(["check", str(f)]) == 2
    err = err_line(capsys)
    assert f"{f}:1: column 'temp_C': unknown unit suffix 'C'" in err
    listed = err.split("(known: ")[1].rstrip(")\n").split(", ")
    # every unit listed is converted, and x_cm above was read with one of them
    assert "cm" in listed and all(u in UNIT_FACTORS and UNIT_KIND[u] in ("length", "angle")
                                  for u in listed)


def test_a_csv_given_as_the_problem_file_is_named_so(tmp_path, capsys):
    f = tmp_path / "log.csv"
    f.write_text("t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg\n0,0,0,0.49,0,0,0\n")
    assert main(["plan", str(f), "-o", str(tmp_path / "o")]) == 2
    err = err_line(capsys)
    assert err.startswith(f"stewart-plan plan: error: {f}:1: malformed TOML: ")
    assert err.rstrip().endswith("this is a CSV file, expected a problem file (TOML)")
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("key,meant", [("roll_deg", "rx_deg"), ("pitch_deg", "ry_deg"),
                                       ("yaw_deg", "rz_deg"), ("heave_mm", "z_mm"),
                                       ("surge_mm", "x_mm"), ("Sway_mm", "y_mm")])
def test_a_ship_name_of_a_dof_suggests_the_key(tmp_path, capsys, key, meant):
    assert run_plan(tmp_path, f"[base]\nduration_s = 1\n[spec]\n{key} = 1\n") == 2
    assert f"[spec] {key}: unknown key; did you mean '{meant}'?" in err_line(capsys)


def test_a_ship_name_as_a_dof_value_says_which_it_is(tmp_path, capsys):
    assert run_plan(tmp_path, "[base]\nkind = 'sines'\nduration_s = 1\n[[base.sines]]\n"
                              "dof = 'heave'\namplitude_mm = 3\nperiod_s = 2\n") == 2
    err = err_line(capsys)
    assert "[base.sines #1] dof: 'heave' is not one of: x, y, z, rx, ry, rz ('heave' is 'z')" \
        in err

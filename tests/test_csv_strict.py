"""What a numeric CSV cell may hold (plain decimal or scientific numbers only) and where
range and format errors point: the file, the line of the file (header and comment lines
counted) and the column's name.

The reader's two parsers (``numpy.loadtxt`` after a byte-wise check, and the csv
module's for quoted cells) are held to one rule, the regular expression
``csvfile.NUMBER``, and to Python's ``float`` for the value of every accepted cell."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stewart_plan import csvfile
from stewart_plan.cli import main
from stewart_plan.errors import StewartInputError
from stewart_plan.files import knot_period, read_numeric_csv
from stewart_plan.geometry import Platform
from stewart_plan.kinematics import MAX_POSE_VALUE

DATA = Path(__file__).resolve().parent / "data" / "fuzz"
POSE_HEADER = "t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg"


def _read_cell(tmp_path: Path, cell: str, quoted: bool = False):
    """Read a two-column file whose second data row holds ``cell`` in column x_m."""
    c = f'"{cell}"' if quoted else cell
    f = tmp_path / "cell.csv"
    f.write_text(f"t_s,x_m\n0,1\n1,{c}\n2,3\n", encoding="utf-8", newline="")
    return f, read_numeric_csv(f)


def _strictly_a_number(cell: str) -> bool:
    c = cell.strip(" \t")
    return re.fullmatch(csvfile.NUMBER, c) is not None and np.isfinite(float(c))


@settings(max_examples=400, deadline=None)
@given(cell=st.text(alphabet="0123456789eE+-. \t", min_size=0, max_size=8),
       quoted=st.booleans())
def test_both_parsers_accept_exactly_plain_numbers(tmp_path_factory, cell, quoted):
    """Over the bytes a plain number is made of, a cell is read if and only if it is a
    plain number, and then as ``float`` reads it; otherwise the error names line 3 and
    column x_m."""
    tmp = tmp_path_factory.mktemp("cell")
    if _strictly_a_number(cell):
        f, tab = _read_cell(tmp, cell, quoted)
        assert tab.data[1, 1] == float(cell.strip(" \t"))
        assert tab.lines.tolist() == [2, 3, 4]
    else:
        with pytest.raises(StewartInputError) as exc:
            _read_cell(tmp, cell, quoted)
        msg = str(exc.value)
        assert re.match(r".*cell\.csv:3: (column 'x_m'|row has)", msg), msg


@pytest.mark.parametrize("cell", ["1_000", "1_0.5", "0x10", "0X1p3", "nan", "NaN", "inf",
                                  "-inf", "Infinity", "1e", "1e+", ".", "+", "-", "1d5",
                                  "1.2.3", "٣", "１", "1e5_0", "١٢", "0b101", "1j", "1 2",
                                  "e5", "--1", "1e400", "-1e999"])
@pytest.mark.parametrize("quoted", [False, True])
def test_what_float_would_take_is_refused(tmp_path, cell, quoted):
    with pytest.raises(StewartInputError) as exc:
        _read_cell(tmp_path, cell, quoted)
    msg = str(exc.value)
    assert msg.startswith(f"{tmp_path / 'cell.csv'}:3: column 'x_m': "), msg
    assert ("is not a number" in msg or "is not a finite number" in msg), msg


@pytest.mark.parametrize("cell,value", [("5.", 5.0), (".5", 0.5), ("+1", 1.0), ("-0", 0.0),
                                        ("-1.5e-3", -1.5e-3), ("1E+05", 1e5), (" 3 ", 3.0),
                                        ("\t7\t", 7.0), ("00012", 12.0), ("1e-400", 0.0)])
def test_plain_numbers_are_read(tmp_path, cell, value):
    for quoted in (False, True):
        _, tab = _read_cell(tmp_path, cell, quoted)
        assert tab.data[1, 1] == value


def test_the_line_is_the_files_line(tmp_path):
    """Comment lines, blank lines and a header below a preamble: the bad cell's line is
    the one an editor shows."""
    f = tmp_path / "log.csv"
    f.write_text("# deck log\n\n" + POSE_HEADER + "\n0,0,0,0.49,0,0,0\n# gap\n\n"
                 "0.01,0,0,0.49,0,0,0\n0.02,0,0,0.49,0x1,0,0\n")
    with pytest.raises(StewartInputError, match=r"log\.csv:8: column 'rx_deg': '0x1'"):
        read_numeric_csv(f)
    f.write_text(f.read_text().replace("0x1", "0"))
    assert read_numeric_csv(f).lines.tolist() == [4, 7, 8]


def test_a_bad_cell_deep_in_a_long_file_is_found(tmp_path):
    """100,000 rows, the bad cell near the end: named by line without the whole file
    going through the csv module (whose rows would be built first)."""
    n = 100_000
    rows = [f"{k * 0.01:.2f},0,0,0.49,0,0,0" for k in range(n)]
    rows[n - 10] = rows[n - 10].replace(",0,0,0.49,", ",0,1_0,0.49,", 1)
    f = tmp_path / "long.csv"
    f.write_text(POSE_HEADER + "\n" + "\n".join(rows) + "\n")
    with pytest.raises(StewartInputError,
                       match=rf"long\.csv:{n - 10 + 2}: column 'y_m': '1_0' is not a number"):
        read_numeric_csv(f)


def test_odd_blank_rows_are_skipped_and_numbered(tmp_path):
    """Rows of empty cells (``,,``) and spaces only are blank; loadtxt would refuse them,
    the row matcher skips them and the rows keep their lines."""
    f = tmp_path / "odd.csv"
    f.write_text("t_s,x_m\n0,1\n , \n,\n   \n1,2\n")
    tab = read_numeric_csv(f)
    assert tab.data.tolist() == [[0.0, 1.0], [1.0, 2.0]] and tab.lines.tolist() == [2, 6]


def test_pose_out_of_range_names_file_line_and_column(tmp_path):
    f = DATA / "csv_huge_value_line" / "poses.csv"
    with pytest.raises(StewartInputError) as exc:
        from stewart_plan.feasibility import check_csv
        check_csv(f, Platform.paper())
    assert str(exc.value).startswith(f"{f}:52: column 'x_m': 1e+300 is out of range")
    # in the column's own unit: a lower pose in mm
    g = tmp_path / "base_mm.csv"
    g.write_text(POSE_HEADER + ",base_x_m,base_y_m,base_z_mm,base_rx_deg,base_ry_deg,"
                 "base_rz_deg\n0,0,0,0.49,0,0,0,0,0,0,0,0,0\n0.01,0,0,0.49,0,0,0,0,0,2e9,0,0,0\n")
    limit = MAX_POSE_VALUE * 1e3
    with pytest.raises(StewartInputError,
                       match=re.escape(f"base_mm.csv:3: column 'base_z_mm': 2e+09 is out of "
                                       f"range (|value| <= {limit:g} mm)")):
        check_csv(g, Platform.paper())


def test_a_jump_names_the_line_and_column_of_the_rate(tmp_path):
    """A value that is in range but jumps (1000 m in one 10 ms sample): the rates the
    kinematics would refuse are named by line and column, not by an internal array."""
    from stewart_plan.feasibility import check_csv
    text = (DATA / "csv_underscore_number" / "poses.csv").read_text()
    f = tmp_path / "jump.csv"
    f.write_text(text.replace("0.050,1_000,", "0.050,1000,"))
    with pytest.raises(StewartInputError) as exc:
        check_csv(f, Platform.paper())
    msg = str(exc.value)
    # the jump is at line 7; the 5-sample stencils around it reach lines 5..9
    m = re.match(rf"{re.escape(str(f))}:(\d+): column 'x_m': the samples around this line "
                 r"give an? (rate|acceleration) of ([0-9.e+]+) m/s", msg)
    assert m and 5 <= int(m.group(1)) <= 9 and float(m.group(3)) > MAX_POSE_VALUE, msg


def test_knot_period_names_the_first_odd_step():
    t = np.arange(10) * 0.01
    t = np.delete(t, 4)                                   # knot 4 missing
    lines = np.arange(t.size) + 2
    with pytest.raises(StewartInputError,
                       match=r"^p\.csv:6: column 't_s': knots must be uniformly spaced: "
                             r"t = 0\.05 s comes 0\.02 s after the previous knot, the others "
                             r"0\.01 s apart$"):
        knot_period(t, "t_s", "p.csv", lines)
    # without lines (an array of the API) the key is named, as before
    with pytest.raises(StewartInputError, match=r"^knots\.t: knots must be uniformly"):
        knot_period(t, "knots.t")
    assert knot_period(np.arange(10) * 0.01, "t_s", "p.csv", lines) == pytest.approx(0.01)


def test_smooth_of_a_plan_with_missing_knots_names_the_line(tmp_path, capsys):
    f = DATA / "smooth_nonuniform_knots_line" / "plan.csv"
    assert main(["smooth", str(f), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert f"{f}:4: column 't_s': knots must be uniformly spaced" in err, err
    t = np.loadtxt(f, delimiter=",", skiprows=1, usecols=0)
    assert t[2] - t[1] == pytest.approx(0.016) and t[1] - t[0] == pytest.approx(0.008)


def test_check_refuses_an_underscore_number(capsys):
    f = DATA / "csv_underscore_number" / "poses.csv"
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith(f"{f}:7: column 'x_m': '1_000' is not a number (expected plain "
                        "decimal or scientific notation, e.g. -0.25 or 1.5e-3)"), err
    assert f.read_text().splitlines()[6].split(",")[1] == "1_000"


@pytest.mark.parametrize("cell", ["9" * 200_000, "1." + "9" * 200_000, "9" * 600 + "e" + "9" * 300])
def test_a_row_of_the_wrong_length_with_a_long_number_is_named_at_once(tmp_path, cell):
    """A 200,000-digit cell in a row one cell short: the row matcher gives up in linear
    time (atomic cells) and names the row (a hang guard, not a timing)."""
    from fuzz_harness import time_limit
    f = tmp_path / "long.csv"
    f.write_text(POSE_HEADER + "\n" + cell + ",-0.00413,-0.00857,0.50307,0.00200,-0.00519\n"
                 "0.01,0,0,0.49,0,0,0\n")
    with time_limit(30), pytest.raises(StewartInputError) as exc:
        read_numeric_csv(f)
    assert str(exc.value) == f"{f}:2: row has 6 cells, expected 7 (one per header column)"
    # one cell more: then the over-long (or overflowing) cell is what is wrong
    f.write_text(POSE_HEADER + "\n" + cell + ",0,-0.00413,-0.00857,0.50307,0.00200,-0.00519\n")
    what = (f"a cell of {len(cell)} characters, longer than 1000 characters" if len(cell) > 1000
            else "is not a finite number")
    with time_limit(30), pytest.raises(StewartInputError) as exc:
        read_numeric_csv(f)
    assert str(exc.value).startswith(f"{f}:2: column 't_s': ") and what in str(exc.value)


def test_a_wide_row_of_good_cells_is_read(tmp_path):
    """A row longer than a cell may be (300 columns) is matched cell by cell and kept."""
    f = tmp_path / "wide.csv"
    f.write_text(",".join(f"c{i}" for i in range(300)) + "\n" + ",".join(["1.25"] * 300) + "\n"
                 + ",".join(["-2e-3"] * 300) + "\n")
    tab = read_numeric_csv(f)
    assert tab.data.shape == (2, 300) and tab.lines.tolist() == [2, 3]
    assert np.all(tab.data[0] == 1.25) and np.all(tab.data[1] == -2e-3)


@settings(max_examples=300, deadline=None)
@given(cells=st.lists(st.lists(st.sampled_from(['1.5', '"2"', '"-3e2"', '""', '"1,5"', '"a"',
                                                '"4"5', '6"', ' "7"', '"8" ', '"9""', '"',
                                                '"1_0"', '"inf"', '0']),
                               min_size=2, max_size=2), min_size=1, max_size=5))
def test_cells_in_quotes_read_as_the_csv_module_reads_them(tmp_path_factory, cells):
    """Quotes that wrap whole cells are dropped before the fast path; any other quotes
    go to the csv module.  Either way: the same numbers, or the same error."""
    f = tmp_path_factory.mktemp("q") / "q.csv"
    f.write_text('"t_s",x_m\n' + "\n".join(",".join(r) for r in cells) + "\n")

    def outcome():
        try:
            tab = read_numeric_csv(f)
        except StewartInputError as exc:
            return str(exc)
        return tab.data.tolist(), tab.lines.tolist()
    fast = outcome()
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(csvfile, "unquoted", lambda body: None)
        assert outcome() == fast

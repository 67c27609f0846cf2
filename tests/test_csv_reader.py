"""The numeric CSV reader (files.read_numeric_csv): a fast path that agrees with the
cell-by-cell parser, and totality: every malformed file is a one-line StewartInputError
naming the file and line (CLI exit 2), whatever the line endings or the locale."""
from __future__ import annotations

import os
import re
import subprocess
import sys
import time

import numpy as np
import pytest

from stewart_plan import csvfile
from stewart_plan.cli import main
from stewart_plan.errors import StewartInputError
from stewart_plan.files import load_toml, read_numeric_csv

HEADER = "t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg"


def _log_text(n: int, seed: int = 0) -> tuple[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    data = np.column_stack([np.arange(n) * 0.01, 1e-3 * rng.standard_normal((n, 6))])
    rows = "\n".join(",".join(repr(float(v)) for v in row) for row in data)
    return HEADER + "\n" + rows + "\n", data


def test_fast_path_and_careful_parser_agree(tmp_path, monkeypatch):
    text, data = _log_text(500)
    # comments, blank lines, spaces around cells and a quoted header: all still read
    text = "# a deck log\n" + text.replace("\n0.05,", "\n\n# gap\n 0.05 ,", 1)
    f = tmp_path / "log.csv"
    f.write_text(text, encoding="utf-8")
    fast = read_numeric_csv(f)
    np.testing.assert_array_equal(fast.data, data)
    monkeypatch.setattr(csvfile, "fast_csv", lambda *a: None)
    careful = read_numeric_csv(f)
    assert careful.columns == fast.columns and careful.header_line == fast.header_line == 2
    np.testing.assert_array_equal(careful.data, fast.data)
    np.testing.assert_array_equal(careful.lines, fast.lines)
    # the line numbers are those of the file: row 5 (t = 0.05 s) follows a blank and a comment
    assert int(fast.lines[5]) == 2 + 1 + 5 + 2


def test_a_plain_log_takes_the_fast_path(tmp_path, monkeypatch):
    text, data = _log_text(2000)
    f = tmp_path / "log.csv"
    f.write_text(text)

    def refuse(*a):
        raise AssertionError("the cell-by-cell parser ran on a plain numeric file")
    monkeypatch.setattr(csvfile, "careful_csv", refuse)
    np.testing.assert_array_equal(read_numeric_csv(f).data, data)


def test_one_hour_log_reads_quickly(tmp_path):
    """360k rows x 7 columns (a 1-hour 100 Hz log) against ``numpy.loadtxt`` of the same
    file, timed in the same test (so that a loaded machine slows both): about 0.3 s, 1-3
    times loadtxt's time, where the cell-by-cell parser took 4-5 s, 15 times or more.
    Each the best of two reads."""
    rng = np.random.default_rng(1)
    data = np.column_stack([np.arange(360_001) * 0.01, rng.standard_normal((360_001, 6))])
    f = tmp_path / "hour.csv"
    with open(f, "w") as fh:
        fh.write(HEADER + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.9g")

    def best_of_two(read):
        times = []
        for _ in range(2):
            t0 = time.perf_counter()
            out = read()
            times.append(time.perf_counter() - t0)
        return out, min(times)
    tab, elapsed = best_of_two(lambda: read_numeric_csv(f))
    ref, baseline = best_of_two(lambda: np.loadtxt(f, delimiter=",", skiprows=1))
    assert tab.data.shape == (360_001, 7) and int(tab.lines[-1]) == 360_002
    np.testing.assert_array_equal(tab.data, ref)
    assert elapsed < 5.0 * baseline, f"{elapsed:.2f} s, loadtxt {baseline:.2f} s"


@pytest.mark.parametrize("newline", ["\n", "\r\n", "\r"])
def test_any_line_ending_reads_the_same(tmp_path, newline):
    text, data = _log_text(20)
    f = tmp_path / "log.csv"
    f.write_bytes(text.replace("\n", newline).encode())
    tab = read_numeric_csv(f)
    np.testing.assert_array_equal(tab.data, data)
    assert tab.lines.tolist() == list(range(2, 22))


@pytest.mark.parametrize("body,line,match", [
    (b"0,1\n1," + b"1" * 5000 + b"\n", 3, "5000 characters"),
    (b"0,1\n1," + b"1" * 200_000 + b"\n", 3, "longer than 1000 characters"),
    (b"0,1\n1,\"2\n3,4\n", 3, "quote"),
    (b"0,1\n1,\"2\"3\n", 3, "not a number|quote|malformed"),
    (b"0,1\n1,\x002\n", 3, "NUL byte"),
    (b"0,1\r1,\x002\r", 3, "NUL byte"),
    (b"0,1\n1,2\xe9\n", 3, "not UTF-8"),
    (b"0,1\n1,2 # note\n", 3, "'2 # note' is not a number"),
    (b"0,1\n1,1e999\n", 3, "not a finite number"),
    (b"0,1\n1\n", 3, "row has 1 cells"),
])
def test_malformed_csv_names_file_and_line(tmp_path, body, line, match):
    f = tmp_path / "bad.csv"
    f.write_bytes(b"t_s,x_m\n" + body)
    with pytest.raises(StewartInputError, match=match) as exc:
        read_numeric_csv(f)
    msg = str(exc.value)
    assert msg.startswith(f"{f}:{line}:") and "\n" not in msg and len(msg) < 300


def test_malformed_motion_csv_exits_2_with_one_line(tmp_path, capsys):
    f = tmp_path / "motion.csv"
    f.write_bytes((HEADER + "\n0,0,0,0.5,0,0,0\n0.01,0,0,\x000.5,0,0,0\n").encode())
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"{f}:3" in err and "NUL" in err


@pytest.mark.parametrize("sep", [";", "\t", "|"])
def test_another_separator_is_named_on_the_header_line(tmp_path, capsys, sep):
    # a spreadsheet's export: ';' (often with decimal commas), tabs or bars
    text, _ = _log_text(5)
    body = text.replace(",", sep)
    if sep == ";":
        body = body.replace(".", ",")
    f = tmp_path / "export.csv"
    f.write_bytes(("\ufeff# exported\r\n" + body.replace("\n", "\r\n")).encode())
    with pytest.raises(StewartInputError, match=re.escape(f"separated by {sep!r}, not by commas")):
        read_numeric_csv(f)
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"{f}:2: the header is separated by" in err


def test_a_toml_file_given_as_csv_is_named_so(tmp_path, capsys):
    f = tmp_path / "problem.toml"
    f.write_text("# my problem\n[platform]\npreset = 'paper'\n")
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert f"{f}:2: '[platform]' is a TOML table, not a CSV header" in err


def test_a_trailing_comma_is_named(tmp_path):
    text, _ = _log_text(3)
    f = tmp_path / "sheet.csv"
    f.write_text(text.replace("\n", ",\n"))
    with pytest.raises(StewartInputError, match=r"sheet.csv:1: empty column name at the end "
                                                r"of the header \(a trailing comma\?\)"):
        read_numeric_csv(f)
    f.write_text(text.replace("t_s,x_m", "t_s,,x_m", 1))
    with pytest.raises(StewartInputError, match=r"sheet.csv:1: empty column name in the header$"):
        read_numeric_csv(f)


def test_files_are_utf8_whatever_the_locale(tmp_path):
    """A UTF-8 comment (and a BOM) in a CSV and a TOML file, read under the C locale."""
    csv_file = tmp_path / "log.csv"
    csv_file.write_bytes("\ufeff# Messung: Deck, 20 °C\nt_s,x_m\n0,1\n1,2\n".encode())
    toml_file = tmp_path / "p.toml"
    toml_file.write_bytes("\ufeff# Plattform für Versuch\n[problem]\nname = \"Prüfstand\"\n"
                          .encode())
    code = ("import sys; from stewart_plan.files import read_numeric_csv, load_toml; "
            "t = read_numeric_csv(sys.argv[1]); d = load_toml(sys.argv[2]); "
            "print(t.columns, t.data.tolist(), d['problem']['name'].encode('utf-8').hex())")
    env = dict(os.environ, LC_ALL="C", LANG="C", PYTHONUTF8="0", PYTHONCOERCECLOCALE="0")
    out = subprocess.run([sys.executable, "-c", code, str(csv_file), str(toml_file)],
                         env=env, capture_output=True, text=True, check=True).stdout
    assert "('t_s', 'x_m') [[0.0, 1.0], [1.0, 2.0]]" in out
    assert "Prüfstand".encode().hex() in out
    assert load_toml(toml_file)["problem"]["name"] == "Prüfstand"

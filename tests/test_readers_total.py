"""Every reader is total.  Special files are refused before any open,
short logs get a clear message, TOML with a byte-order mark is read, huge and
out-of-range numbers are refused with the key named, and no run may create more than
the capped knots and samples."""
import os
import re
import socket
import threading
from pathlib import Path

import pytest

from stewart_plan import bounds
from stewart_plan.cli import main
from stewart_plan.errors import StewartInputError
from stewart_plan.files import check_input_file, load_toml, read_numeric_csv


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def special_files(tmp_path: Path) -> dict[str, str]:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    a, b = tmp_path / "a", tmp_path / "b"
    a.symlink_to(b)
    b.symlink_to(a)
    sock = tmp_path / "sock"
    s = socket.socket(socket.AF_UNIX)
    s.bind(str(sock))
    return {"FIFO": str(fifo), "device": "/dev/zero", "folder": str(tmp_path),
            "symbolic link loop": str(a), "socket": str(sock)}


@pytest.mark.parametrize("argv", [["check", "{f}"], ["plan", "{f}"], ["smooth", "{f}"],
                                  ["workspace", "--platform", "{f}"],
                                  ["check", "x.csv", "--platform", "{f}"]])
def test_special_files_are_refused_at_once(tmp_path, capsys, argv):
    for what, path in special_files(tmp_path).items():
        done = []
        t = threading.Thread(target=lambda: done.append(main([a.format(f=path) for a in argv])),
                             daemon=True)
        t.start()
        t.join(20)          # a blocking read of the FIFO would hang here
        assert done == [2], (what, argv)
        err = one_line_error(capsys)
        assert path in err and (what.split()[0] in err or "folder" in err), err


def test_pre_open_check_is_used_by_the_readers(tmp_path):
    fifo = tmp_path / "f"
    os.mkfifo(fifo)
    for reader in (read_numeric_csv, load_toml):
        with pytest.raises(StewartInputError, match="FIFO"):
            reader(fifo)
    with pytest.raises(StewartInputError, match="empty string"):
        check_input_file("")


def test_toml_with_a_byte_order_mark(tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_bytes(b"\xef\xbb\xbf[base]\nkind = 'rest'\nduration_s = 0.5\n")
    assert load_toml(f) == {"base": {"kind": "rest", "duration_s": 0.5}}
    assert main(["plan", str(f), "-o", str(tmp_path / "o"), "--quiet"]) == 0


@pytest.mark.parametrize("rows", [1, 2])
@pytest.mark.parametrize("kind", ["base", "path"])
def test_short_logs_are_too_short_to_differentiate(tmp_path, capsys, rows, kind):
    log = tmp_path / "log.csv"
    log.write_text("t_s,x_m,y_m,z_m,rx_deg,ry_deg,rz_deg\n"
                   + "".join(f"{0.01 * i},0,0,0.49,0,0,0\n" for i in range(rows)))
    f = tmp_path / "p.toml"
    f.write_text(f"[base]\nkind = 'csv'\nfile = '{log}'\n" if kind == "base" else
                 f"[base]\nduration_s = 0.01\n[reference]\nkind = 'path'\nfile = '{log}'\n")
    assert main(["plan", str(f), "-o", str(tmp_path / "o"), "--quiet"]) == 2
    assert "too short to differentiate" in one_line_error(capsys)


@pytest.mark.parametrize("section,key,value", [
    ("base", "duration_s", "1" + "0" * 400),
    ("base", "duration_s", "1e300"),
    ("planner", "dt_s", "1e-9"),
    ("planner", "control_every", "123456789012345678901234567890"),
    ("planner", "buffer_s", "1e12"),
    ("planner", "jerk_weight_s", "1e6"),
    ("smoothing", "rate_hz", "1e9"),
    ("export", "rate_hz", "1e9"),
    ("platform", "min_length_mm", "1e200"),
    ("platform", "anchors_lower_deg", "[0, 75, 165, 195, 285, " + "9" * 30 + "]"),
])
def test_out_of_range_numbers_name_the_key(tmp_path, capsys, section, key, value):
    f = tmp_path / "p.toml"
    f.write_text(f"[{section}]\n{key} = {value}\n")
    assert main(["plan", str(f), "-o", str(tmp_path / "o"), "--quiet"]) == 2
    err = one_line_error(capsys)
    assert f"[{section}] {key}" in err and "out of range" in err, err


def test_sea_state_components_are_bounded(tmp_path, capsys):
    f = tmp_path / "p.toml"
    f.write_text("[base]\nkind = 'sea_state'\nhs_m = 1\ntp_s = 8\nn_components = 100000\n")
    assert main(["plan", str(f), "-o", str(tmp_path / "o"), "--quiet"]) == 2
    assert "[base] n_components" in one_line_error(capsys)


@pytest.mark.parametrize("text,key", [
    ("[base]\nduration_s = 5000\n", "[base] duration_s"),                  # 500,001 knots
    ("[base]\nduration_s = 8000\n[planner]\ndt_s = 0.1\n[smoothing]\nrate_hz = 1000\n",
     "[base] duration_s"),                                                  # 8 M samples
])
def test_total_knots_and_samples_are_capped(tmp_path, capsys, text, key):
    f = tmp_path / "p.toml"
    f.write_text(text)
    assert main(["run", str(f), "-o", str(tmp_path / "o"), "--quiet"]) == 2
    err = one_line_error(capsys)
    assert key in err and ("knots" in err or "samples" in err)


@pytest.mark.parametrize("argv,key", [
    (["run", "--duration", "inf"], "--duration"),
    (["smooth", "PLAN", "--rate-hz", "1e12"], "--rate-hz"),
    (["smooth", "PLAN", "--rate-hz", "nan"], "--rate-hz"),
    (["smooth", "PLAN", "--export-rate-hz", "-5"], "--export-rate-hz"),
])
def test_command_line_numbers_are_bounded(tmp_path, capsys, argv, key):
    plan = tmp_path / "plan.csv"
    plan.write_text("t_s\n0\n")
    argv = [str(plan) if a == "PLAN" else a for a in argv] + ["-o", str(tmp_path / "o")]
    assert main(argv) == 2
    assert key in one_line_error(capsys)


def test_every_numeric_key_has_a_documented_range():
    """The key tables (docs/keys.md) show a range for every key whose default is a number."""
    text = (Path(__file__).resolve().parent.parent / "docs" / "keys.md").read_text(
        encoding="utf-8")
    block = text[text.index("## Problem files"):text.index("## Sweep files")]
    rows = [r for r in block.splitlines() if r.startswith("| `")]
    assert len(rows) > 50
    for r in rows:
        cells = [c.strip() for c in r.strip("|").split("|")]
        key, default, rng = cells[0], cells[2], cells[3]
        if re.match(r"^\[?-?\d", default) or key.strip("`").endswith(("_s", "_mm", "_deg", "_hz")):
            assert rng != "–", f"{key} has no documented range"
    assert bounds.MAX_KNOTS and bounds.MAX_SAMPLES

"""Tests of the setpoint export (stewart_plan.export)."""
from __future__ import annotations

import json
import os
import shutil
import subprocess

import numpy as np
import pytest

from stewart_plan import export as E
from stewart_plan.errors import StewartInputError
from stewart_plan.geometry import Platform

from helpers import mid_stroke_setpoints

P = Platform.paper()


@pytest.fixture(scope="module")
def sp():
    return mid_stroke_setpoints(P)


def _compiler():
    for cc in ("cc", "gcc", "clang"):
        if shutil.which(cc):
            return shutil.which(cc)
    return None


SPEC_HEADER = ("t_s,D1_mm,D2_mm,D3_mm,D4_mm,D5_mm,D6_mm,"
                 "v1_mm_s,v2_mm_s,v3_mm_s,v4_mm_s,v5_mm_s,v6_mm_s,"
                 "a1_mm_s2,a2_mm_s2,a3_mm_s2,a4_mm_s2,a5_mm_s2,a6_mm_s2")


def test_csv_header_and_round_trip(sp, tmp_path):
    paths = E.write_setpoints(sp, tmp_path, platform=P, formats=("csv",))
    text = paths["csv"].read_text()
    assert text.splitlines()[0] == SPEC_HEADER   # docs/design.md §6, literally
    data = np.loadtxt(paths["csv"], delimiter=",", skiprows=1)
    assert data.shape == (sp.n_samples, 19)
    np.testing.assert_allclose(data[:, 0], sp.t, atol=1e-9)
    np.testing.assert_allclose(data[:, 1:7], sp.stroke * 1e3, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(data[:, 7:13], sp.velocity * 1e3, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(data[:, 13:19], sp.acceleration * 1e3, rtol=1e-9, atol=1e-9)
    # homing at negative times, compensation from t = 0
    assert data[0, 0] < 0 and np.any(data[:, 0] == 0.0)
    assert os.stat(paths["csv"]).st_mode & 0o044  # readable by others under the usual umask


def test_csv_in_metres(sp, tmp_path):
    paths = E.write_setpoints(sp, tmp_path, platform=P, formats=("csv",), units="m")
    header = paths["csv"].read_text().splitlines()[0].split(",")
    assert header[:2] == ["t_s", "D1_m"] and header[7] == "v1_m_s" and header[13] == "a1_m_s2"
    data = np.loadtxt(paths["csv"], delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, 1:7], sp.stroke, rtol=1e-9, atol=1e-12)


def test_json_metadata(sp, tmp_path):
    extra = {"checks": {"stroke": "ok"}, "residual": {"x_mm": {"rms": 0.01, "max": 0.02}}}
    paths = E.write_setpoints(sp, tmp_path, platform=P, metadata=extra)
    meta = json.loads(paths["json"].read_text())
    lim = meta["limits"]
    for key in ("stroke_mm", "max_speed_mm_s", "max_accel_mm_s2", "max_jerk_mm_s3"):
        assert key in lim
    assert lim["max_speed_mm_s"] == pytest.approx(P.max_speed * 1e3)
    assert lim["stroke_mm"] == [0.0, pytest.approx(P.stroke * 1e3)]
    assert meta["platform"] == json.loads(json.dumps(P.to_dict()))
    assert meta["controller_rate_hz"] == 1000.0
    assert meta["n_samples"] == sp.n_samples
    assert meta["t_start_s"] == pytest.approx(sp.t[0]) and meta["t_end_s"] == pytest.approx(sp.t[-1])
    assert meta["checks"] == extra["checks"] and meta["residual"] == extra["residual"]
    assert meta["knots"]["max_error_mm"] == pytest.approx(np.max(sp.knot_error) * 1e3)
    assert meta["knots"]["on_time"] is True and meta["feasible"] is True
    assert meta["phases"]["compensation"]["t_start_s"] == 0.0
    assert set(meta["files"]) == {"setpoints.csv", "setpoints.json", "setpoints.npz", "setpoints.h"}
    with pytest.raises(ValueError, match="reserved"):
        E.write_setpoints(sp, tmp_path / "x", platform=P, metadata={"limits": {}})


def test_npz_loads(sp, tmp_path):
    paths = E.write_setpoints(sp, tmp_path, platform=P, formats=("npz",))
    with np.load(paths["npz"]) as z:
        np.testing.assert_array_equal(z["t_s"], sp.t)
        np.testing.assert_array_equal(z["stroke_m"], sp.stroke)
        np.testing.assert_array_equal(z["velocity_m_s"], sp.velocity)
        np.testing.assert_array_equal(z["jerk_m_s3"], sp.jerk)
        np.testing.assert_array_equal(z["phase"], sp.phase)
        meta = json.loads(str(z["metadata_json"]))
    assert meta["limits"]["max_jerk_mm_s3"] == pytest.approx(P.max_jerk * 1e3)


@pytest.mark.parametrize("c_type", ["float", "int32"])
def test_c_header_compiles_and_holds_rows(sp, tmp_path, c_type):
    cc = _compiler()
    if cc is None:
        pytest.skip("no C compiler")
    paths = E.write_setpoints(sp, tmp_path, platform=P, formats=("h",), c_type=c_type,
                             rate_hz=200)
    d = sp.decimated(200)
    arr = "sp_stroke_mm" if c_type == "float" else "sp_stroke_um"
    spd = "sp_speed_mm_s" if c_type == "float" else "sp_speed_um_s"
    src = tmp_path / "use.c"
    # the compiler checks the table sizes: a wrong row count fails to compile
    src.write_text(f"""
#include "setpoints.h"
#include <stdio.h>
typedef char check_rows[(sizeof {arr} / sizeof {arr}[0] == SP_N_SAMPLES) ? 1 : -1];
typedef char check_n[(SP_N_SAMPLES == {d.n_samples}) ? 1 : -1];
typedef char check_legs[(SP_N_LEGS == 6) ? 1 : -1];
int main(void) {{
  int k, i;
  for (k = 0; k < SP_N_SAMPLES; k++) {{
    printf("%.9g", (double)(SP_T0_S + (double)k / SP_RATE_HZ));
    for (i = 0; i < SP_N_LEGS; i++) printf(" %.9g", (double){arr}[k][i]);
    for (i = 0; i < SP_N_LEGS; i++) printf(" %.9g", (double){spd}[k][i]);
    printf("\\n");
  }}
  return SP_INDEX_COMPENSATION;
}}
""")
    exe = tmp_path / "use"
    subprocess.run([cc, "-std=c99", "-Wall", "-Werror", "-I", str(tmp_path), str(src), "-o",
                    str(exe)], check=True, capture_output=True)
    run = subprocess.run([str(exe)], capture_output=True, text=True)
    assert run.returncode == d.phase_slice("compensation").start
    out = np.loadtxt(run.stdout.splitlines())
    assert out.shape == (d.n_samples, 13)
    np.testing.assert_allclose(out[:, 0], d.t, atol=1e-9)
    if c_type == "float":
        np.testing.assert_allclose(out[:, 1:7], d.stroke * 1e3, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(out[:, 7:], d.velocity * 1e3, rtol=1e-6, atol=1e-6)
    else:
        np.testing.assert_allclose(out[:, 1:7], d.stroke * 1e6, atol=0.5)
        np.testing.assert_allclose(out[:, 7:], d.velocity * 1e6, atol=0.5)


def test_rate_option(sp, tmp_path):
    paths = E.write_setpoints(sp, tmp_path, platform=P, formats=("csv", "json"), rate_hz=50)
    data = np.loadtxt(paths["csv"], delimiter=",", skiprows=1)
    np.testing.assert_allclose(np.diff(data[:, 0]), 0.02, atol=1e-9)
    assert np.any(data[:, 0] == 0.0)
    meta = json.loads(paths["json"].read_text())
    assert meta["controller_rate_hz"] == 50.0 and meta["smoothed_at_rate_hz"] == 1000.0
    with pytest.raises(StewartInputError, match="does not divide"):
        E.write_setpoints(sp, tmp_path / "r", platform=P, rate_hz=300)
    assert not (tmp_path / "r").exists() or not any((tmp_path / "r").iterdir())


def test_refuses_infeasible_unless_allowed(sp, tmp_path):
    # a platform whose stroke ends 1 mm above the home position: the setpoints, about
    # mid-stroke (75 mm), leave it; the verdict comes from the exporter's own check
    short = P.replace(stroke=0.001)
    with pytest.raises(E.ExportRefused, match="stroke_max") as info:
        E.write_setpoints(sp, tmp_path / "a", platform=short)
    assert info.value.report.feasible is False
    assert info.value.report.first_violation.limit == "stroke_max"
    assert not (tmp_path / "a").exists()
    paths = E.write_setpoints(sp, tmp_path / "b", platform=short, allow_violations=True,
                              formats=("json",))
    meta = json.loads(paths["json"].read_text())
    assert meta["feasible"] is False and meta["allow_violations"] is True


def test_failure_mid_export_leaves_nothing(sp, tmp_path, monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("simulated failure while writing the header")
    monkeypatch.setattr(E, "header_text", boom)
    with pytest.raises(RuntimeError, match="simulated"):
        E.write_setpoints(sp, tmp_path, platform=P)
    assert list(tmp_path.iterdir()) == []      # no final file, no temporary file


def test_failure_keeps_previous_export(sp, tmp_path, monkeypatch):
    E.write_setpoints(sp, tmp_path, platform=P, formats=("csv", "json"))
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    orig = np.savez

    def boom(*a, **k):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(np, "savez", boom)
    from stewart_plan.errors import OutputError
    with pytest.raises(OutputError, match="cannot write the setpoint files"):
        E.write_setpoints(sp, tmp_path, platform=P, rate_hz=100)
    monkeypatch.setattr(np, "savez", orig)
    after = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert after == before


def test_unwritable_folder(sp, tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(StewartInputError, match="not a folder"):
        E.write_setpoints(sp, f, platform=P)
    with pytest.raises(StewartInputError):
        E.write_setpoints(sp, f / "sub", platform=P)
    if os.geteuid() != 0:  # root ignores permission bits
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        try:
            from stewart_plan.errors import OutputError
            with pytest.raises(OutputError, match="not writable"):
                E.write_setpoints(sp, ro, platform=P)
        finally:
            ro.chmod(0o700)


def test_bad_options(sp, tmp_path):
    with pytest.raises(StewartInputError, match="formats"):
        E.write_setpoints(sp, tmp_path, platform=P, formats=("xlsx",))
    with pytest.raises(StewartInputError, match="units"):
        E.write_setpoints(sp, tmp_path, platform=P, units="inch")
    with pytest.raises(StewartInputError, match="c_type"):
        E.write_setpoints(sp, tmp_path, platform=P, c_type="double")
    assert list(tmp_path.iterdir()) == []

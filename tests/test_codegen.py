"""Tests of the C code generation (stewart_plan.codegen, ``stewart-plan codegen``).

The generated program is compiled with the system compiler and compared with
:meth:`Kinematics.legs` over random moving-base poses.
"""
from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np
import pytest

from stewart_plan.cli import main
from stewart_plan.codegen import generate_c
from stewart_plan.geometry import Platform
from stewart_plan.kinematics import Kinematics


def _compiler():
    for cc in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cc and shutil.which(cc):
            return shutil.which(cc)
    return None


def random_poses(platform, n, seed):
    """Upper poses near home on a base that moves (translations and rotations)."""
    rng = np.random.default_rng(seed)
    base = np.hstack([rng.uniform(-0.05, 0.05, (n, 3)), rng.uniform(-0.2, 0.2, (n, 3))])
    upper = np.hstack([rng.uniform(-0.04, 0.04, (n, 2)),
                       platform.home_height() + rng.uniform(-0.05, 0.05, (n, 1)),
                       rng.uniform(-0.15, 0.15, (n, 3))])
    upper[:, :3] += base[:, :3]
    return upper, base


def build(cc, folder, exe):
    sources = sorted(str(p) for p in folder.glob("*.c"))
    subprocess.run([cc, "-std=c99", "-O2", *sources, "-lm", "-o", str(exe)], check=True,
                   capture_output=True)


@pytest.mark.parametrize("platform", [
    Platform.paper(),
    Platform.paper(radius_upper=0.15, radius_lower=0.21, name="custom",
                   anchors_upper=tuple(np.radians([10, 110, 130, 230, 250, 350])),
                   anchors_lower=tuple(np.radians([50, 70, 170, 190, 290, 310]))),
], ids=["paper", "custom"])
def test_generated_c_matches_python(platform, tmp_path):
    cc = _compiler()
    if cc is None:
        pytest.skip("no C compiler on this machine")
    out = tmp_path / "c"
    paths = generate_c(platform, out)
    assert {"stewart_ik.c", "stewart_ik.h", "main.c", "README.txt"} <= set(paths)
    assert not any(p.name.endswith(".tmp") for p in out.iterdir())
    exe = tmp_path / "ik"
    build(cc, out, exe)
    upper, base = random_poses(platform, 300, seed=len(platform.name))  # fixed per case
    text = "\n".join(" ".join(repr(float(x)) for x in row) for row in np.hstack([upper, base]))
    run = subprocess.run([str(exe)], input=text + "\n", capture_output=True, text=True,
                         check=True)
    got = np.loadtxt(run.stdout.splitlines())
    assert got.shape == (300, 18)
    ref = Kinematics(platform).legs(upper, base)
    np.testing.assert_allclose(got[:, :6], ref.length, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got[:, 6:12], ref.psi, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got[:, 12:], ref.gamma, rtol=0, atol=1e-12)
    # the base really moves in this test, and it matters to the result
    still = Kinematics(platform).legs(upper)
    assert np.max(np.abs(still.length - ref.length)) > 1e-3


def test_main_rejects_bad_lines_and_skips_comments(tmp_path):
    cc = _compiler()
    if cc is None:
        pytest.skip("no C compiler on this machine")
    plat = Platform.paper()
    generate_c(plat, tmp_path / "c")
    exe = tmp_path / "ik"
    build(cc, tmp_path / "c", exe)
    z = plat.home_height()
    ok = subprocess.run([str(exe)], input=f"# header\n\n0 0 {z} 0 0 0 0 0 0 0 0 0\n",
                        capture_output=True, text=True)
    assert ok.returncode == 0
    vals = np.array(ok.stdout.split(), float)
    assert vals.size == 18
    np.testing.assert_allclose(vals[:6], Kinematics(plat).legs(plat.home_pose()).length,
                               atol=1e-12)
    bad = subprocess.run([str(exe)], input=f"0 0 {z} 0 0 0\n", capture_output=True, text=True)
    assert bad.returncode == 2 and "stdin:1: expected 12 numbers" in bad.stderr
    bad = subprocess.run([str(exe)], input=f"0 0 {z} 0 0 0 0 0 0 0 0 0 7\n",
                         capture_output=True, text=True)
    assert bad.returncode == 2


def test_cli_codegen(tmp_path, capsys, monkeypatch):
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)      # nothing may be left in the working directory
    ptoml = tmp_path / "p.toml"
    ptoml.write_text("[platform]\npreset = \"paper\"\nradius_upper_mm = 170\n")
    out = tmp_path / "gen"
    rc = main(["codegen", "--platform", str(ptoml), "-o", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "cc" in text and str(out) in text
    src = (out / "stewart_ik.c").read_text()
    assert "stewart_ik" in src
    # the platform's geometry is baked in: different radius, different code
    generate_c(Platform.paper(), tmp_path / "paper")
    assert (tmp_path / "paper" / "stewart_ik.c").read_text() != src
    assert list(cwd.iterdir()) == []
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["manifest.json", "README.txt", "main.c", "stewart_ik.c", "stewart_ik.h", "stewart_ik_eval.c",
         "stewart_ik_eval.h"])
    readme = (out / "README.txt").read_text()
    assert "-lm" in readme and Platform.from_toml(ptoml).fingerprint() in readme


def test_cli_codegen_bad_input(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["codegen", "-o", str(f)]) == 2
    assert "not a folder" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[platform]\nradius_mm = -3\n")
    assert main(["codegen", "--platform", str(bad), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "radius" in err
    assert main(["codegen", "--platform", str(tmp_path / "missing.toml"), "-o",
                 str(tmp_path / "o")]) == 2
    assert not (tmp_path / "o").exists()

"""Any valid geometry gives working kernels; a degenerate one is a
one-line StewartInputError naming the key.  The cache of compiled kernels survives
truncation and reports an unwritable folder."""
import subprocess
import sys
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stewart_plan import Kinematics, Platform
from stewart_plan.errors import StewartInputError
from stewart_plan.rotations import rot_lower_np, rot_upper_np

DEG = np.pi / 180


def numpy_lengths(p: Platform, qU: np.ndarray, qB: np.ndarray) -> np.ndarray:
    """Leg lengths by plain numpy (independent of the CasADi model), (N, 6)."""
    RU = rot_upper_np(qU[:, 3:])
    RB = rot_lower_np(qB[:, 3:])
    r = (qU[:, None, :3] + np.einsum("nij,kj->nki", RU, p.upper_points)
         - qB[:, None, :3] - np.einsum("nij,kj->nki", RB, p.lower_points))
    return np.linalg.norm(r, axis=-1)


def _check_geometry(p: Platform, seed: int = 0) -> None:
    kin = Kinematics(p)
    rng = np.random.default_rng(seed)
    home = p.home_pose()
    qU = home + rng.normal(0, 1, (40, 6)) * [2e-3, 2e-3, 2e-3, 0.5 * DEG, 0.5 * DEG, 0.5 * DEG]
    qB = rng.normal(0, 1, (40, 6)) * [1e-3, 1e-3, 1e-3, 0.3 * DEG, 0.3 * DEG, 0.3 * DEG]
    st_ = kin.inverse(qU, qB, np.ones((40, 6)) * 1e-3)
    np.testing.assert_allclose(st_.length, numpy_lengths(p, qU, qB), rtol=0, atol=1e-12)
    np.testing.assert_allclose(kin.legs(qU, qB).length, st_.length, rtol=0, atol=1e-12)
    # the Jacobian against central differences of the numpy lengths
    h = 1e-7
    for j in range(6):
        d = np.zeros(6)
        d[j] = h
        fd = (numpy_lengths(p, qU + d, qB) - numpy_lengths(p, qU - d, qB)) / (2 * h)
        np.testing.assert_allclose(st_.jacobian_upper[:, :, j], fd, atol=1e-6)
    assert np.all(st_.conditioning > 0)


@pytest.mark.parametrize("lower", [
    [0, 75, 165, 195, 285, 315],        # an anchor at exactly 0 deg
    [0, 90, 165, 180, 270, 315],        # 0, 90, 180 and 270 deg together
    [0, 60, 120, 180, 240, 300],        # a regular hexagon with anchors on the axes
    [30, 90, 150, 210, 270, 330],       # a regular hexagon
])
def test_axis_aligned_anchors_work(lower):
    _check_geometry(Platform.paper(anchors_lower=tuple(np.radians(lower))))


def test_axis_aligned_upper_anchors_work():
    _check_geometry(Platform.paper(anchors_upper=tuple(np.radians([0, 90, 120, 180, 240, 300]))))


@pytest.mark.parametrize("kw,key", [
    (dict(anchors_upper=tuple(np.radians([0, 60, 120, 180, 240, 300])),
          anchors_lower=tuple(np.radians([0, 60, 120, 180, 240, 300]))), "anchors_upper_deg"),
    (dict(anchors_lower=tuple(np.radians([45, 45, 165, 195, 285, 315]))), "anchors_lower"),
])
def test_degenerate_geometry_is_refused(kw, key):
    with pytest.raises(StewartInputError) as e:
        Platform.paper(**kw)
    assert key in str(e.value) and "\n" not in str(e.value)


def test_singular_platform_file_exits_2(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[platform]\nanchors_upper_deg = [0, 60, 120, 180, 240, 300]\n"
                 "anchors_lower_deg = [0, 60, 120, 180, 240, 300]\n")
    from stewart_plan.cli import main
    assert main(["workspace", "--platform", str(f)]) == 2


angles = st.lists(st.sampled_from([0.0, 90.0, 180.0, 270.0]) | st.floats(0, 359.9),
                  min_size=6, max_size=6)


@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
@given(upper=angles, lower=angles, r=st.floats(120, 260))
def test_random_geometries_never_crash(upper, lower, r):
    """Either a one-line StewartInputError, or kernels that agree with numpy."""
    try:
        p = Platform.paper(anchors_upper=tuple(np.radians(upper)),
                           anchors_lower=tuple(np.radians(lower)), radius_upper=r * 1e-3)
    except StewartInputError as exc:
        assert "\n" not in str(exc)
        return
    _check_geometry(p)


# --------------------------------------------------------------------------- kernel cache

def _kin_mode(env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-W", "always", "-c",
                           "from stewart_plan import Kinematics, Platform;"
                           "print(Kinematics(Platform.paper()).mode)"],
                          capture_output=True, text=True, env=env, timeout=120)


def test_truncated_kernel_is_rebuilt(tmp_path, monkeypatch):
    import os
    env = dict(os.environ, STEWART_PLAN_CACHE=str(tmp_path))
    assert _kin_mode(env).stdout.strip() == "compiled"
    libs = list(tmp_path.glob("sp_kin_*.so"))
    assert libs
    for lib in libs:  # truncate: loading it as it is would be a SIGBUS
        lib.write_bytes(lib.read_bytes()[:1000])
    proc = _kin_mode(env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "compiled"
    assert all(lib.stat().st_size > 1000 for lib in libs)


def test_unwritable_cache_says_so(tmp_path):
    import os
    blocker = tmp_path / "file"
    blocker.write_text("")
    env = dict(os.environ, STEWART_PLAN_CACHE=str(blocker / "cache"))
    proc = _kin_mode(env)
    assert proc.returncode == 0
    assert proc.stdout.strip() == "map"
    assert "kernel cache folder" in proc.stderr and "not writable" in proc.stderr
    assert "no C compiler found" not in proc.stderr

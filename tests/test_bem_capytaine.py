"""The BEM solve with capytaine, validated against independent physics.

A small box (40 m x 12 m x 4 m draft, 2 m panels, five periods) keeps each solve to a
few seconds.  Skipped when capytaine is absent (pip install -e ".[test,bem]")."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytest.importorskip("capytaine", reason='the BEM tests need capytaine: pip install -e ".[bem]"')

from stewart_plan.bem import load_vessel, read_rao_table  # noqa: E402
from stewart_plan.bem.solve import MIRROR_SIGN, compute_raos, response, solve_hydrodynamics  # noqa: E402
from stewart_plan.cli import main  # noqa: E402

G = 9.80665
RHO = 1025.0
L, B, T, KG = 40.0, 12.0, 4.0, 2.0            # KG above the keel: cog at z = KG - T
KXX, KYY, KZZ = 4.2, 10.0, 10.5
PERIODS = [3.0, 5.0, 7.0, 12.0, 60.0]
HEADINGS = [0, 45, 90, 180, 315]              # 315 solved directly: the mirror of 45

VESSEL = f"""
[vessel]
name = "test_box"
[hull]
kind = "box"
length_m = {L}
beam_m = {B}
draft_m = {T}
panel_size_m = 2.0
cog_m = [0.0, 0.0, {KG - T}]
kxx_m = {KXX}
kyy_m = {KYY}
kzz_m = {KZZ}
[rao]
periods_s = {PERIODS}
headings_deg = {HEADINGS}
"""


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("bem_cache")


@pytest.fixture(scope="module")
def vessel_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("vessel") / "box.toml"
    p.write_text(VESSEL)
    return p


@pytest.fixture(scope="module")
def result(vessel_file, cache):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("STEWART_PLAN_CACHE", str(cache))
        return compute_raos(load_vessel(vessel_file), progress=False)


def test_heave_follows_long_waves(result):
    """T = 60 s (a 5.6 km wave over a 40 m box): heave RAO -> 1, in phase with the wave."""
    for b in np.degrees(result.headings_rad):
        assert result.at_heading(b)[2, -1] == pytest.approx(1.0, abs=0.01)


def test_pitch_and_roll_follow_the_wave_slope(result):
    """Long waves: the hull takes the slope of the surface, sign included
    (eta = cos(wt - k x cos b - k y sin b) -> ry = Re(i k cos b e^{iwt}),
    rx = Re(-i k sin b e^{iwt})); heading 0 = following seas, 180 = head seas."""
    k = (2 * math.pi / PERIODS[-1]) ** 2 / G
    for br in result.headings_rad:
        b = math.degrees(br)
        H = result.at_heading(b)[:, -1]
        assert H[4] == pytest.approx(1j * k * math.cos(br), abs=0.02 * k), b
        assert H[3] == pytest.approx(-1j * k * math.sin(br), abs=0.02 * k), b


def test_head_and_following_seas_excite_no_sway_roll_yaw(result):
    for b in (0, 180):
        H = result.at_heading(b)
        assert np.abs(H[[1, 3, 5]]).max() < 1e-8 * np.abs(H[[0, 2, 4]]).max()


def test_mirror_heading_matches_a_direct_solve(result):
    """315 deg was solved, 270 deg mirrored from 90: the mirror rule y, rx, rz -> -y, -rx, -rz
    reproduces the direct solve of 315 from 45."""
    assert result.mirrored_rad == (math.radians(270.0),)
    assert np.allclose(result.at_heading(315), result.at_heading(45) * MIRROR_SIGN[:, None],
                       rtol=1e-5, atol=1e-9)


def test_heave_natural_period_is_the_hydrostatic_estimate(result):
    """T_heave = 2 pi sqrt((m + A33(w_n)) / (rho g L B)), m = rho L B T, with capytaine's
    added mass at w_n (interpolated); the stiffness is the box's waterplane, exactly."""
    h = result.hydro
    assert h.stiffness[2, 2] == pytest.approx(RHO * G * L * B, rel=1e-9)
    Tn = result.natural_periods.heave_s
    wn = 2 * math.pi / Tn
    a33 = np.interp(wn, h.omega, h.added_mass[:, 2, 2])
    m = RHO * L * B * T
    assert Tn == pytest.approx(2 * math.pi * math.sqrt((m + a33) / (RHO * G * L * B)), rel=1e-6)
    # and the added mass is a plausible fraction of the mass for a flat box (0.5 .. 2)
    assert 0.5 * m < a33 < 2 * m


def test_roll_natural_period_from_gm_and_inertia(result):
    """T_roll = 2 pi sqrt((m kxx² + A44) / (m g GM)), GM = KB + BM - KG = T/2 + B²/(12 T) - KG
    (the box's exact hydrostatics); capytaine's panel waterplane gives BM within ~2%."""
    h = result.hydro
    m = RHO * L * B * T
    gm = T / 2 + B ** 2 / (12 * T) - KG
    Tn = result.natural_periods.roll_s
    a44 = np.interp(2 * math.pi / Tn, h.omega, h.added_mass[:, 3, 3])
    assert Tn == pytest.approx(2 * math.pi * math.sqrt((m * KXX ** 2 + a44) / (m * G * gm)),
                               rel=0.02)
    assert result.hydro.hydrostatics.GM_transverse_m == pytest.approx(gm, rel=0.04)


def test_extra_roll_damping_lowers_the_roll_peak(result):
    """B44 += 2 zeta sqrt(C44 (I44 + A44)) lowers beam-sea roll most near resonance and
    leaves heave (uncoupled from roll on this hull) unchanged."""
    import dataclasses
    damped = response(dataclasses.replace(result.vessel, roll_damping_ratio=0.2), result.hydro)
    h = result.hydro
    Tn = damped.natural_periods.roll_s
    a44 = np.interp(2 * math.pi / Tn, h.omega, h.added_mass[:, 3, 3])
    i44 = result.mass_matrix[3, 3]
    assert damped.roll_damping_added == pytest.approx(
        2 * 0.2 * math.sqrt(h.stiffness[3, 3] * (i44 + a44)), rel=1e-12)
    r0, r1 = result.at_heading(90), damped.at_heading(90)
    assert np.all(np.abs(r1[3]) <= np.abs(r0[3]) * (1 + 1e-12))
    assert np.allclose(r1[2], r0[2], rtol=1e-9)


def test_rerun_comes_from_the_cache(vessel_file, cache, result, monkeypatch):
    monkeypatch.setenv("STEWART_PLAN_CACHE", str(cache))
    assert list((cache / "bem").glob("test_box-*.npz"))
    again = solve_hydrodynamics(load_vessel(vessel_file), progress=False)
    assert again.cached
    assert np.array_equal(again.excitation, result.hydro.excitation)


def test_rao_command_writes_table_json_and_plots(vessel_file, cache, result, tmp_path,
                                                 monkeypatch, capsys):
    monkeypatch.setenv("STEWART_PLAN_CACHE", str(cache))
    out = tmp_path / "out"
    assert main(["rao", str(vessel_file), "-o", str(out), "--quiet"]) == 0
    assert capsys.readouterr().out == ""
    table = read_rao_table(out / "rao.csv")
    assert list(table.headings_deg) == [0, 45, 90, 180, 270, 315]
    assert np.allclose(table.rao, result.rao, rtol=1e-7, atol=1e-11)
    meta = json.loads((out / "rao.json").read_text())
    assert set(meta["natural_periods_s"]) == {"heave", "roll", "pitch"}
    assert meta["mass_properties"]["mass_kg"] == pytest.approx(RHO * L * B * T)
    assert meta["reference_point_m"] == [0.0, 0.0, KG - T]
    for d in ("x", "y", "z", "rx", "ry", "rz"):
        assert (out / f"rao_{d}.png").read_bytes()[:4] == b"\x89PNG"


def _box_gdf(path, nx=20, ny=6, nz=2):
    """A WAMIT .gdf of the same box, written here panel by panel (normals outwards)."""
    xs, ys, zs = np.linspace(-L / 2, L / 2, nx + 1), np.linspace(-B / 2, B / 2, ny + 1), \
        np.linspace(-T, 0, nz + 1)
    quads = []
    for i in range(nx):
        for j in range(ny):         # bottom, normal -z
            x0, x1, y0, y1 = xs[i], xs[i + 1], ys[j], ys[j + 1]
            quads.append([(x0, y0, -T), (x0, y1, -T), (x1, y1, -T), (x1, y0, -T)])
    for i in range(nx):
        for k in range(nz):         # sides y = +-B/2
            x0, x1, z0, z1 = xs[i], xs[i + 1], zs[k], zs[k + 1]
            quads.append([(x0, B / 2, z0), (x0, B / 2, z1), (x1, B / 2, z1), (x1, B / 2, z0)])
            quads.append([(x0, -B / 2, z0), (x0, -B / 2, z1), (x1, -B / 2, z1), (x1, -B / 2, z0)][::-1])
    for j in range(ny):
        for k in range(nz):         # ends x = +-L/2
            y0, y1, z0, z1 = ys[j], ys[j + 1], zs[k], zs[k + 1]
            quads.append([(L / 2, y0, z0), (L / 2, y0, z1), (L / 2, y1, z1), (L / 2, y1, z0)][::-1])
            quads.append([(-L / 2, y0, z0), (-L / 2, y0, z1), (-L / 2, y1, z1), (-L / 2, y1, z0)])
    lines = ["box written by test_bem_capytaine", f"1.0 {G}", "0 0", str(len(quads))]
    lines += [" ".join(f"{c:.6f}" for c in v) for q in quads for v in q]
    path.write_text("\n".join(lines) + "\n")


def test_mesh_hull_matches_the_box(tmp_path, result, monkeypatch):
    """kind = "mesh" with a .gdf of the same box gives the same RAOs (2 periods, 1 heading)."""
    monkeypatch.setenv("STEWART_PLAN_CACHE", str(tmp_path / "cache"))
    _box_gdf(tmp_path / "box.gdf")
    text = (VESSEL.replace('kind = "box"', 'kind = "mesh"\nfile = "box.gdf"')
            .replace(f"periods_s = {PERIODS}", "periods_s = [7.0, 12.0]")
            .replace(f"headings_deg = {HEADINGS}", "headings_deg = [45]"))
    for k in ("length_m", "beam_m", "draft_m", "panel_size_m"):
        text = "\n".join(line for line in text.splitlines() if not line.startswith(k))
    (tmp_path / "mesh.toml").write_text(text)
    v = load_vessel(tmp_path / "mesh.toml")
    r = compute_raos(v, progress=False)
    assert r.hydro.hydrostatics.displaced_volume_m3 == pytest.approx(L * B * T, rel=1e-9)
    assert r.mirrored_rad == ()      # a mesh is not assumed symmetric
    box = result.at_heading(45)[:, [2, 3]]       # periods 7 and 12 s
    mesh = r.at_heading(45)
    for j in (2, 3, 4):              # heave, roll, pitch: the motions that matter
        assert np.allclose(mesh[j], box[j], rtol=0.02, atol=0.01 * np.abs(box[j]).max())


def test_no_cache_solves_again_and_refreshes(vessel_file, result, tmp_path, monkeypatch):
    monkeypatch.setenv("STEWART_PLAN_CACHE", str(tmp_path / "c"))
    v = load_vessel(vessel_file)
    fresh = solve_hydrodynamics(v, progress=False, cache=False)
    assert not fresh.cached and np.allclose(fresh.excitation, result.hydro.excitation)
    assert solve_hydrodynamics(v, progress=False).cached


def test_a_solved_frequency_keeps_no_bem_matrix(vessel_file):
    """Memory stays flat over the frequencies: after each frequency no matrix of it is
    held (capytaine's class-level cache of the symmetric matrices is emptied), so a
    4,500-panel hull over 34 periods fits where it ran out of memory at 16."""
    import capytaine as cpt
    from capytaine.tools.block_circulant_matrices import NestedBlockCirculantMatrix

    from stewart_plan.bem.solve import bem_problems, solve_group, build_body
    v = load_vessel(vessel_file)
    body = build_body(v)
    solver = cpt.BEMSolver()
    for g in bem_problems(cpt, body, v, np.array([0.8, 1.2])):
        solve_group(solver, g)
        assert NestedBlockCirculantMatrix.to_BlockCirculantMatrix.cache_info().currsize == 0

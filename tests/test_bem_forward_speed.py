"""RAOs at forward speed: capytaine's problems at the encounter frequency, the RAO table
computed at a speed, and the sea states that use it.

The hull is a coarse box (40 m x 12 m x 4 m draft, 4 m panels) so that each solve takes a
second or two.  The checks are independent of the code under test: the encounter
frequency against omega - k U cos(beta), the incident wave against the real wave field
seen from the moving hull, the limit U -> 0 against zero-speed solves at the encounter
frequency, long-wave limits, and the port/starboard mirror."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from stewart_plan.bem import load_vessel, read_rao_table
from stewart_plan.bem.table import SPEED_COLUMN, default_rao_table_path, write_rao_csv
from stewart_plan.bem.vessel import wavelength_m
from stewart_plan.cli import main
from stewart_plan.errors import StewartInputError
import stewart_plan.motion as mo
from stewart_plan.motion.waves import encounter_frequency

G = 9.80665
L, B, T, KG = 40.0, 12.0, 4.0, 2.0


def vessel_text(periods, headings, speed=None, panel=4.0, depth=None):
    extra = "" if speed is None else f"forward_speed_m_s = {speed!r}\n"
    if depth is not None:
        extra += f"water_depth_m = {depth}\n"
    return (f'[vessel]\nname = "fwd_box"\n[hull]\nkind = "box"\nlength_m = {L}\n'
            f'beam_m = {B}\ndraft_m = {T}\npanel_size_m = {panel}\n'
            f'cog_m = [0.0, 0.0, {KG - T}]\nkxx_m = 4.2\nkyy_m = 10.0\nkzz_m = 10.5\n'
            f'[rao]\nperiods_s = {[float(p) for p in periods]}\n'
            f'headings_deg = {list(headings)}\n' + extra)


def vessel(tmp_path, name, *args, **kw):
    p = tmp_path / f"{name}.toml"
    p.write_text(vessel_text(*args, **kw))
    return load_vessel(p)


# --------------------------------------------------------------------------- no capytaine

def test_speed_is_read_checked_and_in_the_fingerprint_only_when_not_zero(tmp_path):
    at_rest = vessel(tmp_path, "a", [5.0, 8.0], [180])
    zero = vessel(tmp_path, "b", [5.0, 8.0], [180], speed=0.0)
    moving = vessel(tmp_path, "c", [5.0, 8.0], [180], speed=5.0)
    assert zero.forward_speed_m_s == 0.0 and moving.forward_speed_m_s == 5.0
    assert zero.fingerprint() == at_rest.fingerprint() != moving.fingerprint()
    assert "forward_speed_m_s" not in zero.to_dict()
    assert moving.to_dict()["forward_speed_m_s"] == 5.0
    with pytest.raises(StewartInputError, match=r"\[rao\] forward_speed_m_s"):
        vessel(tmp_path, "d", [5.0, 8.0], [180], speed=-1.0)
    # following seas at the wave's own speed: omega_e = 0 for T = 2 pi U / g
    ride = round(2 * math.pi * 5.0 / G, 9)
    with pytest.raises(StewartInputError, match=r"forward_speed_m_s: the wave of period"):
        vessel(tmp_path, "e", [ride, 8.0], [0, 180], speed=5.0)


def test_the_default_barge_keeps_the_shipped_tables_fingerprint():
    """The shipped table was computed at rest; the default vessel file (no speed) has
    the fingerprint written in its header, so the cache and the table stay valid."""
    from pathlib import Path
    repo = Path(__file__).resolve().parent.parent
    fp = load_vessel(repo / "problems" / "vessels" / "box_barge.toml").fingerprint()
    head = default_rao_table_path().read_text().splitlines()[0]
    assert head.endswith(f"fingerprint {fp}")
    assert read_rao_table(default_rao_table_path()).forward_speed_m_s == 0.0
    assert SPEED_COLUMN not in default_rao_table_path().read_text()


def _speed_table(tmp_path, speed, name="fwd.csv"):
    """A synthetic multi-heading table written at ``speed`` (independent numbers)."""
    periods = np.array([2.0, 3.0, 5.0, 8.0, 12.0, 20.0])
    heads = np.arange(0.0, 360.0, 45.0)
    rng = np.random.default_rng(3)
    H = (rng.uniform(0.2, 1.0, (heads.size, 6, periods.size))
         * np.exp(1j * rng.uniform(-3, 3, (heads.size, 6, periods.size))))
    p = tmp_path / name
    write_rao_csv(p, heads, periods, H, ["synthetic"], forward_speed_m_s=speed)
    return p, heads, periods, H


def test_a_table_at_speed_round_trips_and_its_speed_column_is_checked(tmp_path):
    p, heads, periods, H = _speed_table(tmp_path, 4.0)
    rs = read_rao_table(p)
    assert rs.forward_speed_m_s == 4.0
    assert np.allclose(rs.rao, H, rtol=1e-7, atol=1e-9)
    assert mo.load_rao_file(p).forward_speed_m_s == 4.0
    lines = p.read_text().splitlines()
    k = next(i for i, ln in enumerate(lines) if ln.startswith(SPEED_COLUMN))
    lines[k + 3] = "5" + lines[k + 3][1:]
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(StewartInputError, match=rf":{k + 4}: column '{SPEED_COLUMN}': 5 "
                                                r"differs from 4"):
        read_rao_table(p)


def test_a_sea_state_at_the_tables_speed_takes_it_at_the_wave_frequency(tmp_path):
    """Response of component k = a_k H(omega_k, beta) e^(i phi_k), H interpolated by hand
    from the table at the *wave* frequency (amplitude and unwrapped phase linear in
    omega), meeting the vessel at omega_e; no conjugation in following seas."""
    U = 4.0
    p, heads, periods, _ = _speed_table(tmp_path, U)
    H = read_rao_table(p).rao                  # the numbers as the file holds them
    rao = mo.load_rao_file(p)
    for heading in (0.0, 180.0):        # following seas: some components overtaken
        sea = mo.SeaState(1.0, 6.0, heading_deg=heading, rao=rao, speed_m_s=U, seed=4,
                          n_components=80)
        i = int(np.nonzero(heads == heading)[0][0])
        w_tab = (2 * math.pi / periods)[::-1]
        amp = np.abs(H[i][:, ::-1])
        ph = np.unwrap(np.angle(H[i][:, ::-1]), axis=1)
        inside = (sea.omega >= w_tab[0]) & (sea.omega <= w_tab[-1])
        want = np.zeros((6, sea.omega.size), complex)
        for j in range(6):
            want[j, inside] = (np.interp(sea.omega[inside], w_tab, amp[j])
                               * np.exp(1j * np.interp(sea.omega[inside], w_tab, ph[j])))
        want *= sea.amplitude * np.exp(1j * sea.phase)
        assert np.allclose(sea.response, want, rtol=1e-12, atol=1e-14)
        assert np.array_equal(sea.omega_e, encounter_frequency(sea.omega,
                                                               math.radians(heading), U))
        if heading == 0.0:
            assert np.any(sea.omega_e < 0)
        assert sea.notes == ("forward speed 4 m/s: RAOs of a table computed at 4 m/s "
                             "(capytaine forward speed), taken at the wave frequency",)
    zero = mo.SeaState(1.0, 6.0, heading_deg=180.0, speed_m_s=U)
    assert "zero-speed RAOs taken at the encounter frequency" in zero.notes[0]


@pytest.mark.parametrize("speed", [0.0, 2.0])
def test_a_table_at_another_speed_is_refused(tmp_path, speed):
    p, *_ = _speed_table(tmp_path, 4.0)
    with pytest.raises(StewartInputError, match=r"speed_m_s.*forward_speed_m_s = 4 m/s and "
                                                rf"the sea state's speed_m_s is {speed:g}"):
        mo.SeaState(1.0, 6.0, heading_deg=180.0, rao=mo.load_rao_file(p), speed_m_s=speed)


def test_a_problem_with_a_table_at_another_speed_exits_2_naming_both_keys(tmp_path,
                                                                         capsys):
    p, *_ = _speed_table(tmp_path, 4.0)
    prob = tmp_path / "p.toml"
    prob.write_text('[platform]\npreset = "paper"\n[reference]\nkind = "hold"\n[planner]\n'
                    'dt_s = 0.02\n[base]\nkind = "sea_state"\nhs_m = 1.0\ntp_s = 8.0\n'
                    'heading_deg = 180\nscale = 25\nduration_s = 1.0\nspeed_kn = 4\n'
                    f'rao_file = "{p.name}"\n')
    assert main(["plan", str(prob), "-o", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "p.toml" in err and "[base] speed_kn" in err and "forward_speed_m_s = 4 m/s" in err


# --------------------------------------------------------------------------- capytaine

capytaine = pytest.importorskip("capytaine",
                                reason='the BEM tests need capytaine: pip install -e ".[bem]"')

from stewart_plan.bem.forward import (encounter_groups, incident_velocity,  # noqa: E402
                                      signed_encounter_omega)
from stewart_plan.bem.solve import (CAPY_DOFS, MIRROR_SIGN, build_body,  # noqa: E402
                                    compute_raos)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("bem_cache_fwd")


@pytest.fixture()
def use_cache(cache, monkeypatch):
    monkeypatch.setenv("STEWART_PLAN_CACHE", str(cache))


def _problems(tmp_path, speed, periods, headings, depth=None):
    v = vessel(tmp_path, "g", periods, headings, speed=speed, depth=depth)
    common = dict(body=build_body(v), water_depth=v.water_depth_m,
                  rho=v.water_density_kg_m3, g=G)
    omega = np.sort(2 * math.pi / v.periods_s)
    return v, omega, encounter_groups(capytaine, omega, v.headings_deg, speed, common,
                                      CAPY_DOFS)


@pytest.mark.parametrize("depth", [None, 30.0])
def test_capytaines_encounter_frequency_is_omega_minus_k_U_cos_beta(tmp_path, depth):
    """Heading beta as the sea state's (180 deg head seas, the vessel moving along +x):
    capytaine's encounter frequency of every problem, signed (negative for the waves the
    vessel overtakes), is omega - k U cos(beta), k from the dispersion relation (deep
    water: omega² / g, the sea state's encounter_frequency)."""
    U = 5.0
    v, omega, (groups, members, we) = _problems(tmp_path, U, [2.5, 3.0, 6.0, 11.0],
                                                [0, 45, 90, 150, 180, 315], depth)
    heads = np.radians(v.headings_deg)
    k = np.array([2 * math.pi / wavelength_m(2 * math.pi / w, v.water_depth_m)
                  for w in omega])
    want = omega[:, None] - k[:, None] * U * np.cos(heads)[None, :]
    if depth is None:
        assert np.allclose(want, encounter_frequency(omega[:, None], heads[None, :], U),
                           rtol=1e-14, atol=1e-14)
    assert np.allclose(we, want, rtol=1e-9, atol=1e-12)
    assert np.any(we < 0) and np.any(we > 0)       # 2.5 and 3 s following seas overtaken
    for g, pairs in zip(groups, members):
        rad, dif = g[:6], g[6:]
        assert [p.radiating_dof for p in rad] == list(CAPY_DOFS)
        assert len(dif) == len(pairs)
        for pb, (i, h) in zip(dif, pairs):
            assert signed_encounter_omega(pb) == we[i, h]
            assert pb.forward_speed == U and float(pb.omega) == omega[i]
            for r in rad:                        # the radiation problems share |omega_e|
                assert float(r.encounter_omega) == pytest.approx(abs(we[i, h]), rel=1e-12)
    # 45 and 315 deg meet each wave at the same frequency: one group, one BEM matrix
    h45, h315 = list(v.headings_deg).index(45), list(v.headings_deg).index(315)
    assert all(any((i, h45) in m and (i, h315) in m for m in members)
               for i in range(omega.size))


def _wave_seen_from_the_hull(points, w, k, beta, U, depth, t):
    """Velocity (N, 3) and pressure / rho (N,) of the unit wave eta = cos(k X.d - w t) at
    the hull-frame points (X = x + U t e_x), real fields straight from linear wave
    theory."""
    x, y, z = points.T
    th = k * (x * math.cos(beta) + y * math.sin(beta)) - (w - k * U * math.cos(beta)) * t
    if depth is None:
        c = s = np.exp(k * z)
    else:
        c = np.cosh(k * (z + depth)) / np.cosh(k * depth)
        s = np.sinh(k * (z + depth)) / np.cosh(k * depth)
    amp = G * k / w
    vel = np.stack([amp * c * math.cos(beta) * np.cos(th), amp * c * math.sin(beta)
                    * np.cos(th), amp * s * np.sin(th)], axis=1)
    return vel, G * c * np.cos(th)


@pytest.mark.parametrize("period,heading,depth", [(3.0, 0.0, None), (2.5, 20.0, 30.0),
                                                  (8.0, 0.0, None), (6.0, 150.0, None)])
def test_incident_wave_and_froude_krylov_pressure_against_the_wave_seen_from_the_hull(
        tmp_path, period, heading, depth):
    """The diffraction problem's incident velocity (its body condition) and capytaine's
    Froude-Krylov pressure are the complex amplitudes, for capytaine's exp(-i |omega_e| t),
    of the real wave field seen from the moving hull, overtaken waves included (3 s
    following seas at 5 m/s)."""
    from capytaine.bem.airy_waves import airy_waves_pressure
    U = 5.0
    v, omega, (groups, members, we) = _problems(tmp_path, U, [period, 100.0], [heading],
                                                depth)
    pb = next(p for g in groups for p in g[6:]
              if float(p.omega) == pytest.approx(2 * math.pi / period))
    pts = np.array([[3.0, 1.0, -0.5], [-12.0, -4.0, -3.0], [17.0, 5.0, -1.5]])
    Om = abs(signed_encounter_omega(pb))
    k = float(pb.wavenumber)
    fields = [_wave_seen_from_the_hull(pts, float(pb.omega), k, math.radians(heading), U,
                                       depth, t) for t in (0.0, math.pi / (2 * Om))]
    vel = fields[0][0] + 1j * fields[1][0]       # Re[V e^(-i Om t)] at Om t = 0, pi/2
    pres = fields[0][1] + 1j * fields[1][1]
    assert np.allclose(incident_velocity(pts, pb), vel, rtol=1e-12, atol=1e-12)
    assert np.allclose(airy_waves_pressure(pts, pb) / pb.rho, pres, rtol=1e-12, atol=1e-12)
    n = pb.body.mesh.faces_normals
    want_bc = -(incident_velocity(pb.body.mesh.faces_centers, pb) * n).sum(axis=1)
    assert np.allclose(pb.boundary_condition[pb.body.hull_mask], want_bc, atol=1e-12)
    assert np.all(pb.boundary_condition[~pb.body.hull_mask] == 0)


def test_a_speed_of_zero_gives_the_table_at_rest_bit_for_bit(tmp_path, use_cache):
    """forward_speed_m_s = 0 is the zero-speed solve: same fingerprint, same numbers,
    the same rao.csv byte for byte, no speed column or rao.json entry."""
    base = tmp_path / "rest.toml"
    base.write_text(vessel_text([5.0, 9.0], [0, 135]))
    zero = tmp_path / "zero.toml"
    zero.write_text(vessel_text([5.0, 9.0], [0, 135], speed=0.0))
    outs = []
    for f in (base, zero):
        out = tmp_path / f"out_{f.stem}"
        assert main(["rao", str(f), "-o", str(out), "--quiet", "--no-figures"]) == 0
        outs.append(out)
    a, b = ((o / "rao.csv").read_bytes() for o in outs)
    assert a == b and SPEED_COLUMN.encode() not in a
    meta = json.loads((outs[1] / "rao.json").read_text())
    assert "forward_speed" not in meta and "forward_speed_m_s" not in meta["vessel"]


def test_a_vanishing_speed_gives_the_zero_speed_table(tmp_path, use_cache):
    """U = 1e-9 m/s takes the forward-speed path (one problem group per encounter
    frequency, the equation of motion per frequency and heading, the phase convention of
    the wave met) and must land on the zero-speed RAOs to round-off."""
    periods, heads = [4.0, 7.0, 12.0, 40.0], [0, 60, 90, 180]
    rest = compute_raos(vessel(tmp_path, "r", periods, heads), progress=False, n_jobs=1)
    tiny = compute_raos(vessel(tmp_path, "t", periods, heads, speed=1e-9), progress=False,
                        n_jobs=1)
    assert tiny.forward_speed_m_s == 1e-9
    scale = np.abs(rest.rao).max(axis=(0, 2))[None, :, None]
    assert np.allclose(tiny.rao / scale, rest.rao / scale, atol=1e-6, rtol=0)
    assert np.allclose(tiny.encounter_omega, rest.encounter_omega, rtol=1e-9)
    for name, t in rest.natural_periods.to_dict().items():
        assert getattr(tiny.natural_periods, f"{name}_s") == pytest.approx(t, rel=1e-6)


def test_forward_speed_raos_tend_to_zero_speed_raos_at_the_encounter_frequency(tmp_path,
                                                                              use_cache):
    """As U -> 0 the table at speed U approaches the zero-speed RAOs solved at each
    row's encounter frequency (a separate zero-speed solve at the periods 2 pi / omega_e),
    and the gap shrinks in proportion to U: continuity of the forward-speed model."""
    periods, heading = [6.0, 9.0, 14.0], 150
    gaps = []
    for U in (0.1, 0.2):
        moving = compute_raos(vessel(tmp_path, f"m{U}", periods, [heading], speed=U),
                              progress=False, n_jobs=1)
        w = 2 * math.pi / np.array(periods)
        we = encounter_frequency(w, math.radians(heading), U)
        at_enc = [float(x) for x in np.round(2 * math.pi / we, 9)]
        rest = compute_raos(vessel(tmp_path, f"z{U}", at_enc, [heading]), progress=False,
                            n_jobs=1)
        Hu, H0 = moving.at_heading(heading), rest.at_heading(heading)
        gaps.append(np.abs(Hu - H0).max(axis=1) / np.abs(H0).max(axis=1))
    small, large = gaps
    assert small.max() < 0.05
    for j in (0, 2, 3, 4):                     # surge, heave, roll, pitch: O(U)
        assert large[j] / small[j] == pytest.approx(2.0, rel=0.2), j


@pytest.fixture(scope="module")
def at_speed(tmp_path_factory, cache):
    """The coarse box at 5 m/s: head, quartering and following seas, 45 and 315 deg
    solved directly (their mirror images of each other), long waves to 60 s."""
    d = tmp_path_factory.mktemp("fwd")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("STEWART_PLAN_CACHE", str(cache))
        return compute_raos(vessel(d, "s", [3.0, 7.0, 60.0], [0, 45, 180, 315], speed=5.0),
                            progress=False, n_jobs=1)


def test_long_waves_at_speed_are_followed(at_speed):
    """T = 60 s at 5 m/s: the hull rides the surface (heave -> 1) and takes its slope
    (ry -> i k cos beta, rx -> -i k sin beta, k the wave's wavenumber), as at rest: the
    wave is long, whatever the speed."""
    k = (2 * math.pi / 60.0) ** 2 / G
    for br in at_speed.headings_rad:
        b = math.degrees(br)
        H = at_speed.at_heading(b)[:, -1]
        assert H[2] == pytest.approx(1.0, abs=0.01), b
        assert H[4] == pytest.approx(1j * k * math.cos(br), abs=0.03 * k), b
        assert H[3] == pytest.approx(-1j * k * math.sin(br), abs=0.03 * k), b


def test_mirror_headings_agree_at_speed(at_speed):
    """A box at speed along x is still symmetric port/starboard: 315 deg solved directly
    is 45 deg under y, rx, rz -> -y, -rx, -rz, overtaken 3 s waves included."""
    a, b = at_speed.at_heading(45), at_speed.at_heading(315)
    assert np.allclose(b, a * MIRROR_SIGN[:, None], rtol=1e-6, atol=1e-9 * np.abs(a).max())
    assert at_speed.encounter_omega[0, 0] < 0          # 0 deg, 3 s: overtaken


def test_head_and_following_seas_at_speed_excite_no_sway_roll_yaw(at_speed):
    for b in (0, 180):
        H = at_speed.at_heading(b)
        assert np.abs(H[[1, 3, 5]]).max() < 1e-6 * np.abs(H[[0, 2, 4]]).max()


def test_the_forward_speed_solve_is_cached_with_its_speed(tmp_path, use_cache, at_speed,
                                                          cache):
    again = compute_raos(vessel(tmp_path, "s", [3.0, 7.0, 60.0], [0, 45, 180, 315],
                                speed=5.0), progress=False, n_jobs=1)
    assert again.hydro.cached and again.hydro.forward_speed_m_s == 5.0
    assert np.array_equal(again.rao, at_speed.rao)
    assert np.array_equal(again.encounter_omega, at_speed.encounter_omega)


def _rao_at_3_m_s(tmp_path):
    v = tmp_path / "v.toml"
    v.write_text(vessel_text([4.0, 6.0, 8.0, 10.0, 13.0, 18.0, 25.0], [180], speed=3.0))
    out = tmp_path / "rao"
    assert main(["rao", str(v), "-o", str(out), "--quiet", "--no-figures"]) == 0
    return out


def test_rao_command_at_speed_records_the_speed(tmp_path, use_cache):
    """stewart-plan rao at 3 m/s: the speed in the csv column and rao.json, with the
    encounter frequency of every row and tau = U omega_e / g."""
    out = _rao_at_3_m_s(tmp_path)
    meta = json.loads((out / "rao.json").read_text())
    fs = meta["forward_speed"]
    assert fs["speed_m_s"] == 3.0 and meta["vessel"]["forward_speed_m_s"] == 3.0
    w = 2 * math.pi / np.array(meta["periods_s"])
    assert np.allclose(fs["encounter_omega_rad_s"]["180"], w + w ** 2 * 3.0 / G, rtol=1e-12)
    assert fs["tau_max"] == pytest.approx(3.0 * (w + w ** 2 * 3.0 / G).max() / G)
    assert read_rao_table(out / "rao.csv").forward_speed_m_s == 3.0
    assert "# forward speed 3 m/s along +x" in (out / "rao.csv").read_text()


@pytest.mark.slow
def test_rao_then_plan_at_speed(tmp_path, use_cache, capsys):
    """stewart-plan rao at 3 m/s, then plan a head sea at 3 m/s with its table: the
    report says the table's RAOs were used; the same table with the sea at 2 m/s exits 2."""
    out = _rao_at_3_m_s(tmp_path)
    prob = tmp_path / "p.toml"
    text = ('[platform]\npreset = "paper"\n[reference]\nkind = "hold"\n[planner]\n'
            'dt_s = 0.02\n[base]\nkind = "sea_state"\nhs_m = 1.0\ntp_s = 9.0\n'
            'heading_deg = 180\nscale = 25\nduration_s = 1.0\nspeed_m_s = 3\n'
            f'rao_file = "{out / "rao.csv"}"\n')
    prob.write_text(text)
    assert main(["plan", str(prob), "-o", str(tmp_path / "o")]) in (0, 1)
    rep = json.loads((tmp_path / "o" / "report.json").read_text())
    assert rep["problem"]["base_notes"] == [
        "forward speed 3 m/s: RAOs of a table computed at 3 m/s (capytaine forward speed), "
        "taken at the wave frequency"]
    prob.write_text(text.replace("speed_m_s = 3", "speed_m_s = 2"))
    capsys.readouterr()
    assert main(["plan", str(prob), "-o", str(tmp_path / "o2")]) == 2
    err = capsys.readouterr().err
    assert "[base] speed_m_s" in err and "forward_speed_m_s = 3 m/s" in err


def test_a_long_head_sea_at_speed_moves_the_hull_with_the_wave_it_meets(tmp_path,
                                                                        use_cache):
    """A long-period head sea (Tp 80 s over a 40 m box) at 5 m/s through the table
    computed at 5 m/s: heave is the elevation the moving vessel meets and pitch the slope
    of the *wave* (k = omega² / g of each component, not of its encounter frequency),
    built here from the sea state's components; zero-speed RAOs at the encounter
    frequency would take the slope of the shorter encounter wavelength."""
    from stewart_plan.bem import write_rao_outputs
    U = 5.0
    res = compute_raos(vessel(tmp_path, "long", [15.0, 25.0, 40.0, 60.0, 100.0, 200.0],
                              [180], speed=U), progress=False, n_jobs=1)
    write_rao_outputs(res, tmp_path, figures=False)
    rao = mo.load_rao_file(tmp_path / "rao.csv")
    sea = mo.SeaState(1.0, 80.0, heading_deg=180.0, rao=rao, speed_m_s=U, seed=7,
                      n_components=150)
    t = np.linspace(0.0, 1000.0, 1001)
    pose = sea.evaluate(t).pose
    eta = sea.elevation(t)
    assert np.abs(pose[:, 2] - eta).max() < 0.01 * np.abs(eta).max()
    k = sea.omega ** 2 / G
    slope = -(sea.amplitude * k * math.cos(math.pi)
              * np.sin(np.outer(t, sea.omega_e) + sea.phase)).sum(axis=1)
    assert np.abs(pose[:, 4] - slope).max() < 0.05 * np.abs(slope).max()   # hull ~ 0.95 k
    ke = sea.omega_e ** 2 / G
    enc_slope = -(sea.amplitude * ke * math.cos(math.pi)
                  * np.sin(np.outer(t, sea.omega_e) + sea.phase)).sum(axis=1)
    assert np.abs(pose[:, 4] - enc_slope).max() > 0.15 * np.abs(slope).max()

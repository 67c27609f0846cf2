"""plan.csv carries the plan's exact pose rates and accelerations, and ``check`` and
``smooth`` read them instead of differencing the poses.

* The columns: after the existing ones (those unchanged), the upper pose's then the
  base's rates and accelerations, in the poses' units per second (squared); they are
  the derivatives of the written poses (a piecewise-cubic plan obeys the cubic Hermite
  rule between knots exactly).
* Two plans whose first or last knot runs near the acceleration limit: ``check
  plan.csv`` gives the legs' acceleration there as an independent numpy IK on the
  plan's state does (and the jerk as the difference of those), so it checks clean;
  without the rate columns its one-sided stencils still report a false break.
* A motion whose last samples truly break the acceleration limit by 5 % is reported at
  its time and leg.
* Rates that are not those of the poses (a unit, an edited pose), a NaN, a missing
  column of a group: exit 2 with one line naming the file, the line or the column.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from stewart_plan import bandqp
from stewart_plan.cli import main
from stewart_plan.feasibility import check_csv
from stewart_plan.feasibility.pose_rates import PLAN_RATE_COLUMNS, rate_columns
from stewart_plan.files import POSE_COLUMNS, read_numeric_csv
from stewart_plan.geometry import Platform
from stewart_plan.pipeline import plan_problem, write_plan
from stewart_plan.problem import load_problem
from stewart_plan.reference_ik import numpy_legs

pytestmark = pytest.mark.skipif(not bandqp.available(), reason="no C compiler")

DATA = Path(__file__).parent / "data"
#: the last knot brakes leg 4 at 2262.7 mm/s^2 (limit 2285.6)
LAST_KNOT = DATA / "sea_horizon_ends_in_a_short_control_interval.toml"
#: the first knot accelerates leg 2 at 990 mm/s^2 (limit 1000)
FIRST_KNOT = DATA / "sway_sine_starts_near_the_accel_limit.toml"
DEG = np.pi / 180.0
TO_SI = np.array([1.0, 1.0, 1.0, DEG, DEG, DEG])
OLD_COLUMNS = 31            # t_s, two poses, strokes, forces, powers


@pytest.fixture(scope="module")
def plans(tmp_path_factory):
    """{problem path: (plan.csv path, PlanResult)}."""
    d = tmp_path_factory.mktemp("plans")
    out = {}
    for path in (LAST_KNOT, FIRST_KNOT):
        res = plan_problem(load_problem(path), with_baseline=False)
        files = write_plan(res, d / path.stem)
        out[path] = (files["plan.csv"], res)
    return out


def _file_state(table, k: int):
    """The pose, rate, acceleration (6,) SI of the upper and the base at sample k,
    read from the columns by name (not by the package's readers)."""
    def get(names):
        return np.array([table.column(c)[k] for c in names]) * TO_SI
    up = [get(POSE_COLUMNS), get(rate_columns("", 1)), get(rate_columns("", 2))]
    base = [get(["base_" + c for c in POSE_COLUMNS]), get(rate_columns("base_", 1)),
            get(rate_columns("base_", 2))]
    return up, base


def _leg_accel(platform, up, base, eps=1e-4):
    """(6,) m/s^2: the legs' acceleration from the poses' second-order Taylor paths by
    central differences of the numpy IK (independent of the CasADi kinematics)."""
    s = np.array([-eps, 0.0, eps])[:, None]
    U = up[0] + up[1] * s + up[2] * s ** 2 / 2
    B = base[0] + base[1] * s + base[2] * s ** 2 / 2
    L = numpy_legs(platform, U, B)["length"]
    return (L[2] - 2 * L[1] + L[0]) / eps ** 2


def _strip_rates(src: Path, dst: Path) -> Path:
    lines = src.read_text().splitlines()
    keep = len(lines[0].split(",")) - len(PLAN_RATE_COLUMNS)
    dst.write_text("\n".join(",".join(ln.split(",")[:keep]) for ln in lines) + "\n")
    return dst


# --------------------------------------------------------------------------- the columns

def test_the_rate_columns_follow_the_old_ones_and_are_the_poses_derivatives(plans):
    path, res = plans[LAST_KNOT]
    table = read_numeric_csv(path)
    cols = list(table.columns)
    assert cols[:OLD_COLUMNS] == (["t_s"] + list(POSE_COLUMNS)
                                  + ["base_" + c for c in POSE_COLUMNS]
                                  + [f"{q}{i}_{u}" for q, u in (("D", "mm"), ("F", "N"),
                                                               ("P", "W"))
                                     for i in range(1, 7)])
    assert cols[OLD_COLUMNS:] == list(PLAN_RATE_COLUMNS)
    assert PLAN_RATE_COLUMNS[:6] == ("x_m_s", "y_m_s", "z_m_s", "rx_deg_s", "ry_deg_s",
                                     "rz_deg_s")
    assert PLAN_RATE_COLUMNS[18:] == tuple("base_" + c for c in PLAN_RATE_COLUMNS[6:12])
    t = table.column("t_s")
    h = np.diff(t)[:, None]
    for pre, rel in (("", 1e-6), ("base_", 1e-3)):
        q = np.column_stack([table.column(pre + c) for c in POSE_COLUMNS])
        r = np.column_stack([table.column(c) for c in rate_columns(pre, 1)])
        a = np.column_stack([table.column(c) for c in rate_columns(pre, 2)])
        # the cubic Hermite rule with the end-derivative correction: exact for the
        # plan's piecewise cubic between knots, O(h^5) for the smooth base
        dq = np.diff(q, axis=0)
        rule = h * (r[:-1] + r[1:]) / 2 + h ** 2 * (a[:-1] - a[1:]) / 12
        scale = np.abs(r).max(axis=0) * h.max() + 1e-12
        assert np.all(np.abs(dq - rule) <= 1e-6 * scale), pre
        # and the rates are the accelerations' integral (trapezoid: exact for the
        # plan's piecewise-linear acceleration, O(h^3) for the base)
        dr = np.diff(r, axis=0)
        assert np.all(np.abs(dr - h * (a[:-1] + a[1:]) / 2)
                      <= rel * (np.abs(a).max(axis=0) * h.max() + 1e-12)), pre
    np.testing.assert_allclose(
        np.column_stack([table.column(c) for c in rate_columns("", 2)]) * TO_SI,
        res.plan.upper_acc, rtol=1e-11, atol=1e-11)


# --------------------------------------------------------------------------- the ends

@pytest.mark.parametrize("problem, k, leg, limit", [(LAST_KNOT, -1, 4, 2.2856),
                                                    (FIRST_KNOT, 0, 2, 1.0)])
def test_check_of_plan_csv_gives_the_exact_end_accelerations(plans, tmp_path, problem, k,
                                                             leg, limit):
    path, res = plans[problem]
    platform = res.problem.platform
    assert platform.max_accel == pytest.approx(limit)
    table = read_numeric_csv(path)
    up, base = _file_state(table, k)
    want = _leg_accel(platform, up, base)
    assert 0.95 * limit < abs(want[leg - 1]) < limit          # near the limit, within it
    rep = check_csv(path, platform)
    got = rep.trajectory.acceleration[k]
    np.testing.assert_allclose(got, want, rtol=0, atol=2e-5)
    # the jerk at the end: the difference of the end accelerations (the mean jerk of
    # the end interval, which never exceeds the leg's true extreme)
    k2 = 1 if k == 0 else -2
    want2 = _leg_accel(platform, *_file_state(table, k2))
    jerk = (want2 - want) / (table.column("t_s")[k2] - table.column("t_s")[k])
    np.testing.assert_allclose(rep.trajectory.jerk[k], jerk, rtol=0, atol=5e-3)
    assert rep.feasible and rep.violations == ()
    # the plan's own check says the same
    for name in ("accel", "jerk", "speed"):
        assert rep.margins[name].margin == pytest.approx(res.check.margins[name].margin,
                                                         rel=1e-7, abs=1e-9)
    pfile = tmp_path / "platform.toml"
    pfile.write_text(problem.read_text())
    assert main(["check", str(path), "--platform", str(pfile)]) == 0
    # the same poses without their rates: the one-sided stencils at the end report a
    # break that is not there
    bare = check_csv(_strip_rates(path, tmp_path / "bare.csv"), platform)
    assert not bare.feasible
    t_end = table.column("t_s")[k]
    assert any(v.limit in ("accel", "jerk") and t_end in (v.t_start_s, v.t_end_s)
               for v in bare.violations)


# --------------------------------------------------------------------------- a true break

def _ramp_motion(platform: Platform, over: float = 1.05, dt: float = 0.01, T: float = 1.0):
    """A pose CSV (text) of the platform at home moving along (1, 0.3, 0) with a
    position c (t - t0)^3 from t0 = T - 0.1 s, c set so that the largest leg
    acceleration at the last sample is about ``over`` times the limit; with its exact rates
    and accelerations.  Returns (text, t, the legs' acceleration (N, 6) by the numpy
    IK)."""
    t = np.round(np.arange(0.0, T + dt / 2, dt), 10)
    home = platform.home_pose()
    u = np.array([1.0, 0.3, 0.0, 0.0, 0.0, 0.0]) / np.hypot(1.0, 0.3)
    s = np.clip(t - (T - 0.1), 0.0, None)

    def legs_acc(c):
        q = home + np.outer(c * s ** 3, u)
        r = np.outer(3 * c * s ** 2, u)
        a = np.outer(6 * c * s, u)
        zero = np.zeros_like(q)
        eps = 1e-4
        L = [numpy_legs(platform, q + r * e + a * e ** 2 / 2, zero)["length"]
             for e in (-eps, 0.0, eps)]
        return q, r, a, (L[2] - 2 * L[1] + L[0]) / eps ** 2
    c = 1.0
    for _ in range(3):             # the legs' acceleration is nearly linear in c
        *_, acc = legs_acc(c)
        c *= over * platform.max_accel / np.abs(acc[-1]).max()
    q, r, a, acc = legs_acc(c)
    f = 1 / TO_SI
    head = (["t_s"] + list(POSE_COLUMNS) + list(rate_columns("", 1))
            + list(rate_columns("", 2)))
    rows = np.column_stack([t, q * f, r * f, a * f])
    text = ",".join(head) + "\n" + "\n".join(",".join(f"{v:.12g}" for v in row)
                                             for row in rows) + "\n"
    return text, t, acc


def test_a_true_break_at_the_last_samples_is_reported_at_its_time_and_leg(tmp_path):
    platform = Platform.paper()
    text, t, acc = _ramp_motion(platform)
    amax = platform.max_accel
    over = np.abs(acc) > amax
    assert over[-1].any() and not over[:-1].any()        # only the last sample breaks
    assert 1.04 * amax < np.abs(acc[-1]).max() < 1.06 * amax
    path = tmp_path / "ramp.csv"
    path.write_text(text)
    rep = check_csv(path, platform)
    np.testing.assert_allclose(rep.trajectory.acceleration, acc, rtol=0, atol=2e-5)
    acc_v = [v for v in rep.violations if v.limit == "accel"]
    legs = sorted(int(j) + 1 for j in np.flatnonzero(over[-1]))
    assert sorted(v.leg for v in acc_v) == legs
    for v in acc_v:
        assert v.t_end_s == pytest.approx(t[-1])
        j = v.leg - 1
        # the margin crosses zero between the last two samples, linearly interpolated
        m0, m1 = amax - abs(acc[-2, j]), amax - abs(acc[-1, j])
        assert v.t_start_s == pytest.approx(t[-2] + (t[-1] - t[-2]) * m0 / (m0 - m1),
                                          abs=1e-6)
        assert abs(v.worst) == pytest.approx(abs(acc[-1, j]), abs=2e-5)
    assert main(["check", str(path)]) == 1


def test_a_smooth_motion_on_coarse_samples_with_its_rates_is_accepted(tmp_path):
    """Sines sampled every 0.1 s with their exact rates: the given rates pass the check
    against the poses (whose 5-sample stencils would err by far more there), and the
    legs' acceleration is the numpy IK's on the exact state."""
    platform = Platform.paper()
    t = np.round(np.arange(0.0, 6.0 + 1e-9, 0.1), 10)
    w = 2 * np.pi / np.array([2.1, 2.5, 1.9, 3.0, 2.7, 3.3])
    amp = np.array([0.01, 0.012, 0.015, 0.03, 0.025, 0.04])
    ph = np.arange(6.0)
    arg = np.outer(t, w) + ph
    q = platform.home_pose() + amp * np.sin(arg)
    r = amp * w * np.cos(arg)
    a = -amp * w ** 2 * np.sin(arg)
    f = 1 / TO_SI
    head = (["t_s"] + list(POSE_COLUMNS) + list(rate_columns("", 1))
            + list(rate_columns("", 2)))
    rows = np.column_stack([t, q * f, r * f, a * f])
    path = tmp_path / "coarse.csv"
    path.write_text(",".join(head) + "\n" + "\n".join(",".join(f"{v:.12g}" for v in row)
                                                   for row in rows) + "\n")
    rep = check_csv(path, platform)
    zero = np.zeros(6)
    for k in (0, 30, t.size - 1):
        want = _leg_accel(platform, [q[k], r[k], a[k]], [zero, zero, zero])
        np.testing.assert_allclose(rep.trajectory.acceleration[k], want, rtol=0, atol=2e-5)


# --------------------------------------------------------------------------- bad input

def _edit(path: Path, dst: Path, fn) -> Path:
    lines = path.read_text().splitlines()
    head = lines[0].split(",")
    rows = [ln.split(",") for ln in lines[1:]]
    head, rows = fn(head, rows)
    dst.write_text("\n".join(",".join(r) for r in [head] + rows) + "\n")
    return dst


def _error(capsys, argv) -> str:
    assert main(argv) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1, err
    return err[0]


def test_rates_that_are_not_those_of_the_poses_are_refused(plans, tmp_path, capsys):
    path, _ = plans[LAST_KNOT]

    def radians(head, rows):          # deg/s header over rad/s values
        j = head.index("rz_deg_s")
        for r in rows:
            r[j] = repr(float(r[j]) * DEG)
        return head, rows
    bad = _edit(path, tmp_path / "rad.csv", radians)
    msg = _error(capsys, ["check", str(bad)])
    assert f"{bad}:" in msg and "column 'rz_deg_s'" in msg
    assert "the poses and their rates disagree" in msg

    def moved(head, rows):            # one pose edited by 5 mm, its rates not
        j = head.index("z_m")
        rows[700][j] = repr(float(rows[700][j]) + 5e-3)
        return head, rows
    bad = _edit(path, tmp_path / "moved.csv", moved)
    for argv in (["check", str(bad)], ["smooth", str(bad), "-o", str(tmp_path / "s")]):
        msg = _error(capsys, argv)
        line = int(msg.split(f"{bad}:")[1].split(":")[0])
        assert abs(line - 702) <= 2 and "column 'z_m_s'" in msg, msg


def test_a_missing_column_or_a_nan_in_a_rate_column_is_refused(plans, tmp_path, capsys):
    path, _ = plans[FIRST_KNOT]

    def drop(head, rows):
        j = head.index("base_ry_deg_s2")
        return head[:j] + head[j + 1:], [r[:j] + r[j + 1:] for r in rows]
    bad = _edit(path, tmp_path / "drop.csv", drop)
    for cmd in ("check", "smooth"):
        argv = [cmd, str(bad)] + (["-o", str(tmp_path / "s")] if cmd == "smooth" else [])
        msg = _error(capsys, argv)
        assert f"{bad}:1:" in msg and "base_ry_deg_s2" in msg and "all present" in msg

    def nan(head, rows):
        rows[4][head.index("x_m_s2")] = "nan"
        return head, rows
    bad = _edit(path, tmp_path / "nan.csv", nan)
    msg = _error(capsys, ["check", str(bad)])
    assert f"{bad}:6:" in msg and "'x_m_s2'" in msg

    def unit(head, rows):
        head[head.index("x_m_s")] = "x_deg_s"
        return head, rows
    bad = _edit(path, tmp_path / "unit.csv", unit)
    msg = _error(capsys, ["check", str(bad)])
    assert "column 'x_deg_s'" in msg and "m_s or mm_s" in msg


# --------------------------------------------------------------------------- smooth

def test_smooth_reads_the_plan_with_its_rates(plans, tmp_path):
    """smooth's knots are the plan's exact leg states: its check of the knots (an
    unreachable knot aside) is the plan's own, and a file without the rate columns is
    still read (stencil rates, its end knots then differ)."""
    from stewart_plan.kinematics import Kinematics
    from stewart_plan.plan_file import load_plan_csv
    path, res = plans[FIRST_KNOT]
    kin = Kinematics(res.problem.platform)
    t, upper, lower, legs = load_plan_csv(path, kin)
    plan = res.plan
    for name in ("velocity", "acceleration"):
        np.testing.assert_allclose(getattr(legs, name), getattr(plan.legs, name),
                                   rtol=0, atol=1e-9)
    _, _, _, bare = load_plan_csv(_strip_rates(path, tmp_path / "bare.csv"), kin)
    assert np.abs(bare.acceleration[0] - plan.legs.acceleration[0]).max() > 1e-2
    pfile = tmp_path / "platform.toml"
    pfile.write_text(FIRST_KNOT.read_text())
    rc = main(["smooth", str(path), "--platform", str(pfile), "-o", str(tmp_path / "sp"),
               "--formats", "csv"])
    rep = json.loads((tmp_path / "sp" / "report.json").read_text())
    assert rc in (0, 1) and "margins" in rep
    assert main(["smooth", str(tmp_path / "bare.csv"), "--platform", str(pfile), "-o",
                 str(tmp_path / "sp_bare"), "--formats", "csv"]) in (0, 1)


def test_setpoints_with_the_base_motion_read_its_rates(plans, tmp_path, capsys):
    """Leg setpoints with the base's motion as base_ columns: its rate columns are read
    and checked against its poses like a pose CSV's."""
    path, res = plans[FIRST_KNOT]
    table = read_numeric_csv(path)
    base_cols = ["base_" + c for c in POSE_COLUMNS] + list(PLAN_RATE_COLUMNS[12:])
    cols = ["t_s"] + [f"D{i}_mm" for i in range(1, 7)] + base_cols
    data = np.column_stack([table.column(c) for c in cols])

    def write(name, d):
        p = tmp_path / name
        p.write_text(",".join(cols) + "\n" + "\n".join(",".join(f"{v:.12g}" for v in r)
                                                       for r in d) + "\n")
        return p
    pfile = tmp_path / "platform.toml"
    pfile.write_text(FIRST_KNOT.read_text())
    good = write("sp.csv", data)
    rep = check_csv(good, res.problem.platform)
    assert rep.margins["psi"].status != "not checked"      # the base's motion was used
    bad = data.copy()
    bad[:, cols.index("base_y_m_s")] *= 2.0
    msg = _error(capsys, ["check", str(write("bad.csv", bad)), "--platform", str(pfile)])
    assert "column 'base_y_m_s'" in msg and "disagree" in msg

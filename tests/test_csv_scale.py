"""Long motion files: figures drawn decimated (every bin's min and max kept, and the
figure and the console say so), violation bands drawn as one collection, the check's
vectorised interval edges, and the benchmark's generated files (no timing here)."""
from __future__ import annotations

import numpy as np
import pytest

from stewart_plan.bench_check import check_benchmark, write_motion_csv
from stewart_plan.cli import main
from stewart_plan.feasibility import check_csv, check_setpoints
from stewart_plan.files import read_numeric_csv
from stewart_plan.geometry import Platform
from stewart_plan.plots import legs
from stewart_plan.plots.legs import MAX_POINTS, envelope, decimation_note


@pytest.fixture
def figures(monkeypatch):
    """The figures plot_leg_quantities draws, by file name, instead of PNGs."""
    got = {}

    def keep(fig, path, dpi=120):
        got[path.name] = fig
        return path
    monkeypatch.setattr(legs, "savefig_atomic", keep)
    return got


def test_envelope_keeps_every_bins_min_and_max():
    rng = np.random.default_rng(4)
    n = 100_003
    t = np.cumsum(rng.uniform(0.5, 1.5, n))
    y = np.cumsum(rng.standard_normal(n))
    tt, yy = envelope(t, y)
    bs = int(np.ceil(n / MAX_POINTS))
    assert tt.size <= 2 * (n // bs) + bs and np.all(np.diff(tt) > 0)
    # every drawn point is a sample, and each bin's extremes are among them
    k = np.searchsorted(t, tt)
    assert np.array_equal(t[k], tt) and np.array_equal(y[k], yy)
    nb = n // bs
    bins = y[:nb * bs].reshape(nb, bs)
    drawn = np.zeros(n, bool)
    drawn[k] = True
    idx = np.arange(nb * bs).reshape(nb, bs)
    for b in range(0, nb, 97):
        sel = idx[b][drawn[idx[b]]]
        assert y[sel].max() == bins[b].max() and y[sel].min() == bins[b].min()
    assert np.all(drawn[nb * bs:])                          # the tail drawn as it is
    # short series are drawn whole, and then nothing is said
    assert envelope(t[:2 * MAX_POINTS], y[:2 * MAX_POINTS])[0].size == 2 * MAX_POINTS
    assert decimation_note(2 * MAX_POINTS) is None
    assert decimation_note(n) == (f"decimated for drawing: {n:,} samples as the min and max "
                                  f"of every {bs} (every peak kept)")


def test_long_setpoints_check_draws_decimated_and_says_so(tmp_path, capsys, figures):
    """100,000 setpoints with one spike beyond the stroke and a burst of short speed
    violations: the spike is drawn, every violation lies in a drawn band, the bands are
    one collection, and figure and console name the decimation."""
    f = write_motion_csv(tmp_path / "sp.csv", "setpoints", 100_000)
    tab = read_numeric_csv(f)
    lines = f.read_text().splitlines()
    k_spike = 54_321
    cells = lines[k_spike + 1].split(",")
    cells[3] = "151.5"                                       # D3_mm beyond 150 mm
    lines[k_spike + 1] = ",".join(cells)
    for k in range(20_000, 21_000, 10):                      # v2 over 100 mm/s, 100 times
        cells = lines[k + 1].split(",")
        cells[8] = "120"
        lines[k + 1] = ",".join(cells)
    f.write_text("\n".join(lines) + "\n")
    assert main(["check", str(f), "-o", str(tmp_path / "figs")]) == 1
    out = capsys.readouterr().out
    note = decimation_note(tab.data.shape[0])
    assert f"plots {note}" in out
    strokes = figures["leg_strokes.png"]
    ax = strokes.axes[0]
    assert any(txt.get_text() == note for txt in ax.texts)
    leg3 = ax.lines[2]
    assert leg3.get_label() == "leg 3" and np.max(leg3.get_ydata()) == pytest.approx(151.5)
    assert all(len(line.get_xdata()) <= 2 * MAX_POINTS + 100 for line in ax.lines[:6])
    rep = check_csv(f, Platform.paper())
    speed = [v for v in rep.violations if v.limit == "speed"]
    assert len(speed) == 100 and {v.leg for v in speed} == {2}
    sp_ax = figures["leg_speeds.png"].axes[0]
    (bands,) = sp_ax.collections                              # one collection of bands
    spans = [(p.vertices[:, 0].min(), p.vertices[:, 0].max()) for p in bands.get_paths()]
    assert len(spans) < len(speed)                            # merged at the figure's scale
    for v in speed:
        assert any(a <= v.t_start_s and v.t_end_s <= b for a, b in spans)


def test_violation_edges_are_the_interpolated_crossings():
    """The vectorised interval edges against the crossing computed by hand, at the
    record's ends too."""
    p = Platform.paper()
    t = np.arange(11) * 0.1
    D = np.full((11, 6), 0.07)
    D[0:2, 0] = -0.001                          # from the start: t_start is t[0]
    D[4, 1] = 0.152                             # one sample beyond S = 0.15
    D[9:, 2] = 0.16                             # to the end: t_end is t[-1]
    rep = check_setpoints(p, t, D, np.zeros((11, 6)), np.zeros((11, 6)))
    got = {(v.limit, v.leg): (v.t_start_s, v.t_end_s, v.worst) for v in rep.violations}
    # margin of leg 1 (stroke_min): -0.001 at t = 0.1, 0.07 at t = 0.2
    assert got[("stroke_min", 1)] == pytest.approx((0.0, 0.1 + 0.1 * 0.001 / 0.071, -0.001))
    # leg 2: margin 0.08 at 0.3, -0.002 at 0.4, 0.08 at 0.5
    f = 0.08 / 0.082
    assert got[("stroke_max", 2)] == pytest.approx((0.3 + 0.1 * f, 0.4 + 0.1 * (1 - f), 0.152))
    assert got[("stroke_max", 3)] == pytest.approx((0.8 + 0.1 * 0.08 / 0.09, 1.0, 0.16))
    # the report's order: by start time, then limit order, then leg
    assert [(v.limit, v.leg) for v in rep.violations] == [("stroke_min", 1), ("stroke_max", 2),
                                                         ("stroke_max", 3)]


@pytest.mark.parametrize("kind", ["poses", "setpoints"])
def test_benchmark_files_are_feasible_motions_of_their_kind(tmp_path, kind):
    f = write_motion_csv(tmp_path / "m.csv", kind, 3000)
    rep = check_csv(f, Platform.paper())
    assert rep.feasible and rep.trajectory.kind == kind and rep.trajectory.t.size == 3000
    # every leg moves: the check walks real motion, not a constant
    assert np.ptp(rep.trajectory.stroke, axis=0).min() > 0.005
    rows = check_benchmark(rows=3000, kinds=(kind,), plots=False)
    assert rows[0]["kind"] == kind and rows[0]["rows"] == 3000 and rows[0]["feasible"]
    assert rows[0]["columns"] == (13 if kind == "poses" else 19)
    assert rows[0]["ratio_to_loadtxt"] == pytest.approx(rows[0]["check_s"] /
                                                        rows[0]["baseline_s"])


def test_bench_lists_the_check_section():
    from stewart_plan.bench import SECTIONS
    assert "check" in [s.name for s in SECTIONS]
    assert main(["bench", "--only", "check,nope"]) == 2


def test_report_order_rounds_start_times_as_python_does():
    """The sort key of the violations is Python's round(t, 9) for every time, ties at
    exact halves of a nanosecond and times beyond the fast path's range included."""
    from stewart_plan.feasibility.checks import round_ns
    rng = np.random.default_rng(6)
    for x in (rng.random(200_000) * 1e4 - 10, np.arange(200_000) * 5e-10 - 3e-5,
              np.round(rng.random(50_000) * 100, 10), rng.random(1000) * 1e9,
              np.array([0.5e-9, 1.5e-9, 2.5e-9, -0.5e-9, -2.5e-9, 1e300, -0.0, 7.0])):
        want = np.array([round(v, 9) for v in x.tolist()])
        assert np.array_equal(round_ns(x), want)


def test_violation_bands_are_the_union_at_the_drawing_gap():
    """Bands cover every interval, lie apart by more than the gap, and start and end
    where some interval does."""
    from stewart_plan.plots.legs import merge_spans
    rng = np.random.default_rng(7)
    assert merge_spans([]) == []
    for _ in range(200):
        n = int(rng.integers(1, 80))
        a = np.round(rng.random(n) * 10, 2)
        iv = list(zip(a.tolist(), (a + np.round(rng.random(n) * rng.choice([0.02, 1.0]), 2))
                      .tolist()))
        gap = float(rng.choice([0.0, 0.05, 0.5]))
        bands = merge_spans(iv, gap)
        assert all(b[0] > p[1] + gap for p, b in zip(bands, bands[1:]))
        for x, y in iv:
            assert sum(lo <= x and y <= hi for lo, hi in bands) == 1
        starts, ends = {x for x, _ in iv}, {y for _, y in iv}
        assert all(lo in starts and hi in ends for lo, hi in bands)

"""The reference pages of ``docs/`` stay true.

* every generated page (``keys.md``, ``cli.md``, ``report.md``, ``columns.md``) equals a
  fresh generation from the code, and holds every key, command and option;
* every field of the ``report.json`` that ``plan``, ``run``, ``check``, ``smooth`` and
  ``simulate`` write is documented in ``report.md``, and the CSV headers they write are
  the columns of ``columns.md``;
* the benchmark page's verdicts follow its numbers, and its blocks come from full runs;
* every ```python block of a page runs; every file, path and link of a page (and of the
  README) exists, anchors included.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
DOCS = REPO / "docs"
PAGES = sorted(DOCS.glob("*.md"))


def _load_script(name: str):
    path = DOCS / name
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _text(name: str) -> str:
    return (DOCS / name).read_text(encoding="utf-8")


# --------------------------------------------------------------------------- generated pages

@pytest.mark.parametrize("script,render,page", [
    ("make_key_tables.py", "render", "keys.md"),
    ("make_cli_reference.py", "render", "cli.md"),
    ("make_output_reference.py", "render_report", "report.md"),
    ("make_output_reference.py", "render_columns", "columns.md"),
])
def test_generated_page_is_fresh(script, render, page):
    gen = _load_script(script)
    assert _text(page) == getattr(gen, render)(), \
        f"docs/{page} is stale: run python docs/{script} --write"


def test_every_key_is_in_keys_md():
    from stewart_plan.bem import vessel
    from stewart_plan.geometry import TOML_KEYS
    from stewart_plan.motion import BASE_KEYS
    from stewart_plan.operability import SWEEP_KEYS
    from stewart_plan.problem import PROBLEM_KEYS
    sections = re.split(r"^### ", _text("keys.md"), flags=re.M)

    def section(title):
        found = [s for s in sections if s.startswith(f"`[{title}]`")]
        assert found, f"no table for [{title}]"
        return found[0]

    wanted = {"platform": list(TOML_KEYS), "base": list(BASE_KEYS), "sweep": list(SWEEP_KEYS),
              "vessel": list(vessel.VESSEL_KEYS), "hull": list(vessel.HULL_KEYS),
              "rao": list(vessel.RAO_KEYS)}
    wanted.update({sec: list(keys) for sec, keys in PROBLEM_KEYS.items()})
    for sec, keys in wanted.items():
        body = section(sec)
        for key in keys:
            assert re.search(rf"^\| `{re.escape(key)}` \|", body, re.M), \
                f"[{sec}] {key} is missing from docs/keys.md"


def test_key_generator_refuses_an_undocumented_key(monkeypatch):
    gen = _load_script("make_key_tables.py")
    import stewart_plan.bem.vessel as vessel
    import stewart_plan.geometry as geometry
    monkeypatch.setattr(geometry, "TOML_KEYS", geometry.TOML_KEYS + ("new_key_mm",))
    with pytest.raises(KeyError, match="new_key_mm"):
        gen.render()
    monkeypatch.undo()
    monkeypatch.setattr(vessel, "RAO_KEYS", vessel.RAO_KEYS + ("new_rao_key",))
    with pytest.raises(KeyError, match="new_rao_key"):
        gen.render()


def test_platform_defaults_in_the_tables_are_the_code_defaults():
    from stewart_plan.geometry import Platform
    p = Platform.paper()
    gen = _load_script("make_key_tables.py")
    rows = {r[0].strip("`"): r for r in gen.platform_rows()}
    assert float(rows["max_speed_mm_s"][2]) == pytest.approx(p.max_speed * 1e3)
    assert float(rows["max_accel_mm_s2"][2]) == pytest.approx(p.max_accel * 1e3)
    assert float(rows["max_jerk_mm_s3"][2]) == pytest.approx(p.max_jerk * 1e3)
    assert float(rows["stroke_mm"][2]) == pytest.approx(p.stroke * 1e3)
    assert float(rows["min_length_mm"][2].split()[0]) == pytest.approx(p.min_length * 1e3,
                                                                       abs=1e-3)
    assert rows["max_speed_mm_s"][1] == "mm/s" and rows["max_jerk_mm_s3"][1] == "mm/s³"


def test_sweep_keys_show_their_bounds():
    from stewart_plan.operability import MAX_RECORDS, SWEEP_KEYS
    text = _text("keys.md")
    section = text[text.index("### `[sweep]`"):text.index("## Vessel files")]
    for key, (_unit, _default, bound, _meaning) in SWEEP_KEYS.items():
        assert f"| `{key}` |" in section and bound in section, key
    assert f"{MAX_RECORDS:,}" in text


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    return _load_script("make_cli_reference.py").subcommands()


@pytest.mark.parametrize("name", sorted(_subcommands()))
def test_every_option_is_in_cli_md(name):
    text = _text("cli.md")
    start = text.index(f"## `stewart-plan {name}`")
    end = text.find("\n## ", start + 1)
    section = text[start:end if end > 0 else len(text)]
    for action in _subcommands()[name]._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        for spelling in action.option_strings or [action.metavar or action.dest]:
            assert f"`{spelling}`" in section, f"'{name}': {spelling} is not in docs/cli.md"


def test_cli_generator_refuses_an_option_without_help(monkeypatch):
    gen = _load_script("make_cli_reference.py")
    monkeypatch.setattr(gen, "NOTES", {})
    with pytest.raises(KeyError, match="no help text"):
        gen.render()


# --------------------------------------------------------------------------- outputs

@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    """The reports and CSV files of short runs of the commands that write report.json."""
    from stewart_plan.cli import main
    tmp = tmp_path_factory.mktemp("outputs")
    p = REPO / "problems"
    runs = {
        "run": ["run", str(p / "paper_scenario1_moving_base.toml"), "--duration", "3",
                "-o", str(tmp / "run"), "--no-figures", "--quiet"],
        "plan": ["plan", str(p / "storm_infeasible.toml"), "--duration", "4",
                 "-o", str(tmp / "plan"), "--quiet"],
        "check setpoints": ["check", str(tmp / "run" / "setpoints.csv"),
                            "--json", str(tmp / "check_sp.json")],
        "check poses": ["check", str(tmp / "run" / "plan.csv"),
                        "--json", str(tmp / "check_poses.json")],
        "smooth": ["smooth", str(tmp / "run" / "plan.csv"), "-o", str(tmp / "smooth")],
        "simulate": ["simulate", str(p / "sea_state_model_scale_ok.toml"), "--duration", "3",
                     "-o", str(tmp / "simulate"), "--no-figures", "--quiet"],
    }
    codes = {name: main(argv) for name, argv in runs.items()}
    assert all(c in (0, 1) for c in codes.values()), codes
    reports = {"run": tmp / "run" / "report.json", "plan": tmp / "plan" / "report.json",
               "check setpoints": tmp / "check_sp.json",
               "check poses": tmp / "check_poses.json",
               "smooth": tmp / "smooth" / "report.json",
               "simulate": tmp / "simulate" / "report.json"}
    return tmp, {k: json.loads(v.read_text()) for k, v in reports.items()}


@pytest.mark.parametrize("command", ["run", "plan", "check setpoints", "check poses", "smooth",
                                     "simulate"])
def test_every_report_field_is_documented(outputs, command):
    gen = _load_script("make_output_reference.py")
    missing = gen.undocumented(outputs[1][command])
    assert not missing, (f"report.json of '{command}' has fields not in docs/report.md: "
                         f"{missing}; add them to REPORT_FIELDS in "
                         "docs/make_output_reference.py and run it with --write")


def test_every_serve_report_field_is_documented(tmp_path):
    """``serve`` for two seconds on one second of MRU samples: it tracks, parks, reports."""
    import socket
    import threading
    import time

    import numpy as np

    from stewart_plan.control.serve import serve
    from stewart_plan.problem import load_problem
    problem = load_problem(REPO / "problems" / "sea_state_model_scale_ok.toml")
    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    ready, port, result = threading.Event(), {}, {}

    def run():
        result["report"] = serve(problem, ("127.0.0.1", 0), sink.getsockname(), duration=2.0,
                                 timeout_s=0.3, out=tmp_path, quiet=True,
                                 ready=lambda p: (port.setdefault("p", p), ready.set()))
    th = threading.Thread(target=run)
    th.start()
    try:
        assert ready.wait(60)
        mru = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for k in range(50):                                   # 1 s of a 50 Hz MRU
            q = problem.base.evaluate(np.array([0.02 * k])).pose[0]
            msg = f"{0.02 * k:.4f}," + ",".join(
                f"{x:.6f}" for x in np.concatenate([q[:3], np.degrees(q[3:])]))
            mru.sendto(msg.encode(), ("127.0.0.1", port["p"]))
            time.sleep(0.02)
        mru.close()
        th.join(60)
    finally:
        sink.close()
    report = result["report"]
    assert report["counts"]["sent"] > 0 and report["margins"]
    gen = _load_script("make_output_reference.py")
    assert not gen.undocumented(report), gen.undocumented(report)
    header = (tmp_path / "serve_log.csv").read_text().splitlines()[0]
    text = _text("columns.md")
    assert header == text[text.index("### `serve_log.csv`"):].split("```\n", 2)[1].strip()


def test_the_field_check_can_fail(outputs):
    gen = _load_script("make_output_reference.py")
    report = dict(outputs[1]["run"], new_field={"x_mm": 1.0})
    assert gen.undocumented(report) == ["new_field", "new_field.<dof>"]
    assert gen.undocumented({"margins": {"speed": {"new": 1}}}) == ["margins.<limit>.new"]


@pytest.mark.parametrize("name,path", [("plan.csv", "run/plan.csv"),
                                       ("setpoints.csv", "run/setpoints.csv"),
                                       ("simulate.csv", "simulate/simulate.csv")])
def test_written_headers_are_the_documented_columns(outputs, name, path):
    text = _text("columns.md")
    section = text[text.index(f"### `{name}`"):]
    documented = section.split("```\n", 2)[1].strip()
    header = (outputs[0] / path).read_text().splitlines()[0]
    assert header == documented, name


# --------------------------------------------------------------------------- benchmarks

def test_bench_table_states_each_target_honestly():
    """The verdicts follow the numbers (synthetic rows: one target met, one missed each)."""
    gen = _load_script("make_bench_table.py")
    ik = [{"mode": "numpy", "n": 10, "repeats": 1, "best_s": 1.0, "median_s": 1.0, "per_s": 10,
           "ratio_to_numpy": 1.0, "ratio_to_best_numpy": 1.0, "load_1min": 0.5, "cores": 2},
          {"mode": "compiled", "n": 10, "repeats": 1, "best_s": 0.6, "median_s": 0.7,
           "per_s": 16.7, "ratio_to_numpy": 1 / 0.6, "ratio_to_best_numpy": 1 / 0.6,
           "load_1min": 0.5, "cores": 2}]
    plan = [{"knots": k, "solve_s": s, "setup_s": 0.1, "iterations": 10, "rounds": 1,
             "rows": 100, "solve_ms_per_knot": 1e3 * s / k, "feasible": 1,
             "z_rms_over_clip": 1.01} for k, s in ((1000, 0.2), (2000, 0.4))]
    rec = [{"window_knots": 101, "steps": 5, "step_median_ms": 6.0, "step_p90_ms": 7.0,
            "qp_success": 5, "closed_loop_worst_violation": 0.0}]
    sm = [{"seconds": 60.0, "rate_hz": 1000.0, "knot_hz": 100.0, "n_samples": 60001,
           "ruckig_cycles": 6000, "us_per_ruckig_cycle": 10.0, "ruckig_time_s": 0.06,
           "total_s": 0.3, "us_per_sample": 5.0, "max_knot_error_m": 1e-12}]
    data = {"quick": False, "results": {"ik": ik, "plan": plan, "receding": rec,
                                        "smoothing": sm}}
    text = gen.render(data, machine="a test machine")
    assert "on a test machine (" in text
    paragraphs = {p.split("**")[1]: p for p in text.split("\n\n") if p.startswith("**")}
    assert "**NOT met** (1.67×" in paragraphs["Inverse kinematics"]
    assert "**met** (0.40 s" in paragraphs["Planner"]
    assert "**NOT met**" in paragraphs["Receding horizon (MPC)"]
    assert "**met**" in paragraphs["Smoothing (ruckig)"]
    assert "NOT" not in paragraphs["Smoothing (ruckig)"]


def _block(gen_start: str, gen_end: str) -> str:
    text = _text("bench.md")
    return text[text.index(gen_start) + len(gen_start): text.index(gen_end)]


def test_bench_page_names_the_machine_and_the_command():
    text = _text("bench.md")
    assert "stewart-plan bench --json" in text and "make_bench_table.py" in text
    gen = _load_script("make_bench_table.py")
    block = _block(gen.START, gen.END)
    first = block.strip().split("\n")[0]
    assert re.search(r"on .*machine.* \(\w+ [\d.]+\), 1-minute load average", first), first
    assert "--quick" not in block, "the benchmark figures must come from a full run"
    for heading in ("Inverse kinematics", "Planner", "Receding horizon (MPC)",
                    "Smoothing (ruckig)"):
        assert f"**{heading}**" in block


def _robust_rows(median, worst, exit2=0, breaking=0):
    case = {"kind": "case", "family": "sea", "case": "sea__x.toml", "exit_code": 2 if exit2 else 1,
            "status": "Solve_Succeeded", "converged": 1, "initial": "optimized", "knots": 501,
            "solve_s": worst * 0.501, "wall_s": 1.0, "solve_ms_per_knot": worst,
            "wall_ms_per_knot": 2.0, "breaks": breaking, "break_limits": "speed" if breaking
            else "", "nan": 0, "no_plan": 0, "error": ""}
    fam = {"cases": 1, "exit0": 0, "exit1": 1 - exit2, "exit2": exit2, "no_plan": 0,
           "cases_breaking": breaking, "breaks": breaking, "nan": 0, "not_converged": 0,
           "solved": 1, "solve_ms_per_knot_median": median, "solve_ms_per_knot_p95": worst,
           "solve_ms_per_knot_worst": worst, "wall_ms_per_knot_median": 2.0,
           "wall_ms_per_knot_p95": 2.0, "wall_ms_per_knot_worst": 2.0, "slow": 0,
           "seed": 0, "load_1min": 1.0, "cores": 2}
    return [case, dict(fam, kind="family", family="sea"), dict(fam, kind="family", family="all")]


def test_robustness_table_states_each_target_honestly():
    gen = _load_script("make_bench_table.py")
    good = gen.render_robustness({"results": {"robustness": _robust_rows(0.2, 0.9)}})
    targets = next(p for p in good.split("\n\n") if p.startswith("Targets"))
    assert "NOT" not in targets and targets.count("**met**") == 4
    assert "No case exits 2" in good
    bad = gen.render_robustness({"results": {"robustness": _robust_rows(0.5, 3.0, exit2=1,
                                                                        breaking=1)}})
    targets = next(p for p in bad.split("\n\n") if p.startswith("Targets"))
    assert targets.count("**NOT met**") == 4, targets
    assert "`sea__x`: exit 2, breaks speed, 3.00 ms/knot" in bad


def test_bench_page_robustness_block_is_from_a_full_run():
    gen = _load_script("make_bench_table.py")
    block = _block(gen.ROBUST_START, gen.ROBUST_END)
    assert "--quick" not in block, "the robustness figures must come from a full run"
    assert "**Robustness corpus**" in block and "| **all** |" in block
    total = int(block.split("| **all** | the whole corpus | ")[1].split(" |")[0])
    assert total >= 100


def _force_rows(ratio, median, worst):
    plans = [{"knots": 2000, "variant": v, "solve_s": 0.2 * r, "solve_ms_per_knot": 0.1 * r,
              "time_over_none": r, "repeats": 5, "status": "Solve_Succeeded", "feasible": 1,
              "peak_force_N": f, "push_limit_N": lim}
             for v, r, f, lim in (("none", 1.0, 0.0, "nan"), ("limits_set", 1.05, 41.0, 1000.0),
                                  ("limits_binding", ratio, 37.9, 38.2))]
    corpus = [{"corpus": c, "cases": 302, "solved": 222, "solve_ms_per_knot_median": median,
               "solve_ms_per_knot_p95": 0.5, "solve_ms_per_knot_worst": worst,
               "worst_case": "random__r199", "plan_cpu_ms_per_knot_median": median,
               "plan_cpu_ms_per_knot_worst": worst, "exit_0": 119, "exit_1": 183, "exit_2": 0}
              for c in ("no payload", "payload")]
    return {"results": {"forces": plans + corpus}}


def test_forces_block_states_each_target_honestly():
    """The force rows' verdicts follow the numbers: the benchmark's worst ratio with force
    rows against 1.5x, the payload corpus's median and worst against 0.3 and 1 ms."""
    gen = _load_script("make_bench_table.py")
    good = gen.render_forces(_force_rows(1.37, 0.13, 0.93))
    assert "**met** (1.37×)" in good and "NOT" not in good
    assert "**met** (0.13 ms)" in good and "**met** (0.93 ms, `random__r199`)" in good
    assert "| 0.200 | 0.100 | 1.00 | Solve_Succeeded | yes | 0.0 | – |" in good
    bad = gen.render_forces(_force_rows(1.6, 0.35, 1.2))
    assert bad.count("**NOT met**") == 3, bad
    block = _block(gen.FORCES_START, gen.FORCES_END)
    assert "--quick" not in block and "**Force and power rows**" in block
    assert block.count("\n| ") >= 7


def test_operability_block_renders_its_rows():
    gen = _load_script("make_bench_table.py")
    rows = [{"workers": w, "records": 24, "duration_s": 30.0, "records_per_min": r,
             "mean_record_s": 3.0, "failed": 0, "load_1min": 1.0,
             "ratio_to_1_worker": r / 18.0} for w, r in ((1, 18.0), (2, 27.0))]
    text = gen.render_operability({"results": {"operability": rows}})
    assert "| 2 | 24 | 27.0 | 1.50 | 3.0 | 0 | 1.0 |" in text
    block = _block(gen.OPER_START, gen.OPER_END)
    assert block.count("\n| ") >= 3 and "--quick" not in block


# --------------------------------------------------------------------------- every page

def _python_blocks(text: str) -> list[tuple[int, str]]:
    return [(text[: m.start()].count("\n") + 1, m.group(1))
            for m in re.finditer(r"^```python[ \t]*\n(.*?)^```[ \t]*$", text, re.S | re.M)]


PAGE_BLOCKS = [(page.name, line, code) for page in PAGES
               for line, code in _python_blocks(page.read_text(encoding="utf-8"))]


@pytest.mark.parametrize("page,line,code", PAGE_BLOCKS,
                         ids=[f"docs/{p}:{n}" for p, n, _ in PAGE_BLOCKS])
def test_page_python_block_runs(page, line, code, tmp_path, monkeypatch, capsys):
    (tmp_path / "problems").symlink_to(REPO / "problems", target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__docs__"}
    for p0, l0, c0 in PAGE_BLOCKS:  # the page's earlier blocks have run
        if p0 == page and l0 < line:
            exec(compile(c0, f"docs/{p0}:{l0}", "exec"), namespace)
    capsys.readouterr()
    exec(compile(code, f"docs/{page}:{line}", "exec"), namespace)
    assert capsys.readouterr().out.strip(), "an example should show what it computed"


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    s = heading.strip().lower().replace("`", "")
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


def _anchors(text: str) -> set[str]:
    body = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    return {slug(h) for h in re.findall(r"^#{1,6} (.+)$", body, re.M)}


ALL_PAGES = [REPO / "README.md"] + PAGES


@pytest.mark.parametrize("page", ALL_PAGES, ids=[p.name for p in ALL_PAGES])
def test_links_and_named_files_exist(page):
    text = page.read_text(encoding="utf-8")
    body = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    for target in re.findall(r"\]\(([^)\s]+)\)", body):
        if re.match(r"https?://", target):
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        assert dest.exists(), f"{page.name} links to {target}, which does not exist"
        if anchor and dest.suffix == ".md":
            assert anchor in _anchors(dest.read_text(encoding="utf-8")), \
                f"{page.name} links to {target}: no such heading"
    for rel in sorted(set(re.findall(r"`((?:problems|docs|notebooks|tests|stewart_plan)/"
                                     r"[\w./-]+)`", text))):
        if "*" in rel or "<" in rel:
            continue
        assert (REPO / rel).exists(), f"{page.name} names {rel}, which does not exist"


@pytest.mark.parametrize("page", ALL_PAGES, ids=[p.name for p in ALL_PAGES])
def test_pages_speak_of_the_product(page):
    """No development history: no numbered rounds of work, issue numbers or commit hashes."""
    text = page.read_text(encoding="utf-8")
    for pattern in (r"\b[Ss]ession \d+", r"\bsessions \d+", r"\b[Ii]ssue \d+",
                    r"`[0-9a-f]{7,40}`", r"\bcommit [0-9a-f]{7,40}\b"):
        m = re.search(pattern, text)
        assert not m, f"{page.name}: '{m.group(0)}' is development history"


def test_no_merge_conflict_markers_anywhere():
    """No text file of the repository keeps a merge's conflict markers."""
    marker = re.compile(r"^(<{7} |>{7} |={7}$)", re.M)
    found = []
    for path in sorted(REPO.rglob("*")):
        if path.suffix not in (".md", ".py", ".toml", ".c", ".txt", ".cfg") or \
                any(part.startswith(".") or part in ("build", "dist") for part in
                    path.relative_to(REPO).parts):
            continue
        if marker.search(path.read_text(encoding="utf-8", errors="replace")):
            found.append(str(path.relative_to(REPO)))
    assert not found, f"merge conflict markers in {found}"

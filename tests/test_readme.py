"""The README is the manual: keep it true.

* every ```python block runs (in a temporary folder, with ``problems/`` reachable as
  from the repository root), so the examples never rot;
* every ``stewart-plan <subcommand>`` it mentions exists, every subcommand has its own
  section, and every option of every subcommand is mentioned;
* the problem-file reference between ``<!-- keys:start -->`` and ``<!-- keys:end -->``
  is exactly what ``docs/make_key_tables.py`` generates, and holds every key of
  ``geometry.TOML_KEYS``, ``motion.BASE_KEYS`` and ``problem.PROBLEM_KEYS``;
* every ```toml block is a valid problem file;
* the two commands are there, and the test command is the one ``.ci/run`` runs;
* the files and paths it names exist, and the conventions figure is a PNG.
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import re
import tomllib
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
README = REPO / "README.md"
TEXT = README.read_text(encoding="utf-8")

INSTALL_RUN = ("python3 -m venv .venv && . .venv/bin/activate && pip install -e . && "
               "stewart-plan run -o out")
INSTALL_TEST = ("python3 -m venv .venv && . .venv/bin/activate && pip install -e \".[test,bem]\" "
                "&& python -m pytest -q")


def _blocks(lang: str) -> list[tuple[int, str]]:
    """(line number, code) of every fenced block of ``lang``."""
    out = []
    for m in re.finditer(rf"^```{lang}[ \t]*\n(.*?)^```[ \t]*$", TEXT, re.S | re.M):
        out.append((TEXT[: m.start()].count("\n") + 1, m.group(1)))
    return out


def _load_script(name: str):
    path = REPO / "docs" / name
    spec = importlib.util.spec_from_file_location(path.stem, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    from stewart_plan.cli import build_parser
    parser = build_parser()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    raise AssertionError("stewart-plan has no subcommands")


# --------------------------------------------------------------------------- examples

PYTHON_BLOCKS = _blocks("python")


def test_readme_has_python_examples():
    assert len(PYTHON_BLOCKS) >= 1


@pytest.mark.parametrize("line,code", PYTHON_BLOCKS,
                         ids=[f"README.md:{n}" for n, _ in PYTHON_BLOCKS])
def test_python_block_runs(line, code, tmp_path, monkeypatch, capsys):
    # the examples are written for the repository root: make problems/ reachable there
    (tmp_path / "problems").symlink_to(REPO / "problems", target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__readme__"}
    # like a session: the blocks before this one have run (a block may continue the last)
    for l0, c0 in PYTHON_BLOCKS:
        if l0 == line:
            break
        exec(compile(c0, f"{README}:{l0}", "exec"), namespace)
    capsys.readouterr()
    exec(compile(code, f"{README}:{line}", "exec"), namespace)
    printed = capsys.readouterr().out
    assert printed.strip() or code.count("\n") <= 12, \
        "a README example should show what it computed"
    # whatever an example writes stays in the temporary folder
    assert not (REPO / "out_scenario1").exists()


def test_first_example_plans_partial_and_feasible(tmp_path, monkeypatch, capsys):
    """The first example's prose says: partial compensation, every limit kept, files written."""
    monkeypatch.chdir(tmp_path)
    ns = {"__name__": "__readme__"}
    exec(compile(PYTHON_BLOCKS[0][1], "README example 1", "exec"), ns)
    exec(compile(PYTHON_BLOCKS[1][1], "README example 1, check and export", "exec"), ns)
    assert ns["plan"].compensated is False
    assert ns["report"].feasible
    worst = 1e3 * abs(ns["plan"].residual[:, 2]).max()
    m = re.search(r"gives way by about (\d+) mm", TEXT)
    assert m, "the sentence on the first example's residual is gone"
    assert abs(worst - float(m.group(1))) < 1.5, worst
    for name in ("setpoints.csv", "setpoints.json", "setpoints.npz", "setpoints.h"):
        assert (tmp_path / "out" / name).is_file()


# --------------------------------------------------------------------------- command line

def test_every_mentioned_subcommand_exists():
    subs = _subcommands()
    mentioned = set(re.findall(r"stewart-plan ([a-z][a-z_-]*)", TEXT))
    assert mentioned, "the README mentions no subcommand"
    unknown = sorted(mentioned - set(subs))
    assert not unknown, f"README mentions subcommands that do not exist: {unknown}"


def test_every_subcommand_has_a_section():
    for name in _subcommands():
        assert f"### `stewart-plan {name}`" in TEXT, f"no README section for '{name}'"


@pytest.mark.parametrize("name", sorted(_subcommands()))
def test_every_option_is_documented(name):
    sub = _subcommands()[name]
    start = TEXT.index(f"### `stewart-plan {name}`")
    end = TEXT.find("\n### ", start + 1)
    nxt = TEXT.find("\n## ", start + 1)
    end = min(e for e in (end, nxt, len(TEXT)) if e > 0)
    section = TEXT[start:end]
    for action in sub._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        names = action.option_strings       # e.g. ["-o", "--out"]: either spelling will do
        if not names:  # a positional: its metavar or name
            label = action.metavar or action.dest
            assert label in section or label.upper() in section, \
                f"'{name}': positional '{label}' is not in its README section"
            continue
        assert any(re.search(rf"(?<![\w-]){re.escape(o)}(?![\w-])", section) for o in names), \
            f"'{name}': option {names} is not in its README section"


# --------------------------------------------------------------------------- problem files

def test_key_tables_match_the_generator():
    gen = _load_script("make_key_tables.py")
    assert gen.START in TEXT and gen.END in TEXT
    block = TEXT[TEXT.index(gen.START) + len(gen.START): TEXT.index(gen.END)]
    assert block.strip() == gen.render().strip(), \
        "the README's key tables are stale: run python docs/make_key_tables.py --write"


def test_every_key_is_in_the_readme():
    from stewart_plan.geometry import TOML_KEYS
    from stewart_plan.motion import BASE_KEYS
    from stewart_plan.problem import PROBLEM_KEYS
    gen = _load_script("make_key_tables.py")
    block = TEXT[TEXT.index(gen.START): TEXT.index(gen.END)]
    sections = re.split(r"^#### ", block, flags=re.M)

    def section(title):
        found = [s for s in sections if s.startswith(f"`[{title}]`")]
        assert found, f"no table for [{title}]"
        return found[0]

    wanted = {"platform": list(TOML_KEYS), "base": list(BASE_KEYS)}
    wanted.update({sec: list(keys) for sec, keys in PROBLEM_KEYS.items()})
    for sec, keys in wanted.items():
        body = section(sec)
        for key in keys:
            assert re.search(rf"^\| `{re.escape(key)}` \|", body, re.M), \
                f"[{sec}] {key} is missing from the README"


def test_key_generator_refuses_an_undocumented_platform_key(monkeypatch):
    gen = _load_script("make_key_tables.py")
    import stewart_plan.geometry as geometry
    monkeypatch.setattr(geometry, "TOML_KEYS", geometry.TOML_KEYS + ("new_key_mm",))
    with pytest.raises(KeyError, match="new_key_mm"):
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


@pytest.mark.parametrize("line,code", _blocks("toml"),
                         ids=[f"README.md:{n}" for n, _ in _blocks("toml")])
def test_toml_block_is_a_valid_problem(line, code):
    from stewart_plan.problem import parse_problem
    problem = parse_problem(tomllib.loads(code), f"README.md:{line}")
    assert problem.platform is not None


def test_default_limits_table_matches_the_code():
    from stewart_plan.geometry import Platform
    p = Platform.paper()
    for value, unit, key in ((p.max_speed, "mm/s", "max_speed_mm_s"),
                             (p.max_accel, "mm/s²", "max_accel_mm_s2"),
                             (p.max_jerk, "mm/s³", "max_jerk_mm_s3")):
        assert re.search(rf"\| {value * 1e3:g} {re.escape(unit)} \| `{key}` \|", TEXT), key


# --------------------------------------------------------------------------- commands, files

def test_the_two_commands_are_at_the_top():
    i_run, i_test = TEXT.find(INSTALL_RUN), TEXT.find(INSTALL_TEST)
    assert i_run >= 0 and i_test >= 0
    first_section = TEXT.index("\n## ", TEXT.index("## The two commands") + 1)
    assert i_run < first_section and i_test < first_section


def test_ci_runs_the_readme_test_command():
    ci = (REPO / ".ci" / "run").read_text()
    install, test = INSTALL_TEST.split(" && ")[-2:]
    assert f"{install} && {test}" in ci
    assert "python3 -m venv" in ci  # a fresh environment


def test_named_files_exist():
    for rel in sorted(set(re.findall(r"`((?:problems|docs|notebooks|tests|stewart_plan)/"
                                     r"[\w./-]+)`", TEXT))):
        if "*" in rel:
            continue
        assert (REPO / rel).exists(), f"README names {rel}, which does not exist"
    for name in re.findall(r"`(\w+\.toml)`", TEXT):
        if name in ("PROBLEM.toml", "P.toml"):
            continue
        assert (REPO / "problems" / name).is_file(), f"problems/{name} is not there"


def test_every_problem_file_is_listed():
    for path in sorted((REPO / "problems").glob("*.toml")):
        assert f"`{path.name}`" in TEXT, f"{path.name} is not in the problems table"


def test_conventions_figure_is_committed_and_linked():
    png = REPO / "docs" / "conventions.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "](docs/conventions.png)" in TEXT


def test_conventions_figure_script_draws(tmp_path):
    fig = _load_script("make_conventions_figure.py")
    out = fig.draw(tmp_path / "c.png")
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 50_000
    assert list(tmp_path.iterdir()) == [out]  # nothing else left behind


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
    text = gen.render({"quick": False, "results": {"ik": ik, "plan": plan, "receding": rec,
                                                   "smoothing": sm}})
    paragraphs = {p.split("**")[1]: p for p in text.split("\n\n") if p.startswith("**")}
    assert "**NOT met** (1.67×" in paragraphs["Inverse kinematics"]
    assert "**met** (0.40 s" in paragraphs["Planner"]
    assert "**NOT met**" in paragraphs["Receding horizon (MPC)"]
    assert "**met**" in paragraphs["Smoothing (ruckig)"]
    assert "NOT" not in paragraphs["Smoothing (ruckig)"]


def test_readme_bench_block_is_filled_from_a_full_run():
    gen = _load_script("make_bench_table.py")
    block = TEXT[TEXT.index(gen.START) + len(gen.START): TEXT.index(gen.END)]
    assert "--quick" not in block, "the README's benchmark figures must come from a full run"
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


def test_readme_robustness_block_is_filled_from_a_full_run():
    gen = _load_script("make_bench_table.py")
    block = TEXT[TEXT.index(gen.ROBUST_START) + len(gen.ROBUST_START):
                 TEXT.index(gen.ROBUST_END)]
    assert "--quick" not in block, "the README's robustness figures must come from a full run"
    assert "**Robustness corpus**" in block and "| **all** |" in block
    total = int(block.split("| **all** | the whole corpus | ")[1].split(" |")[0])
    assert total >= 100

"""The README is the manual: keep it true.

* it stays a manual: at most 700 lines, its long reference material in ``docs/``
  (checked by ``tests/test_docs.py``);
* every ```python block runs (in a temporary folder, with ``problems/`` reachable as
  from the repository root), so the examples never rot;
* every ``stewart-plan <subcommand>`` it mentions exists, and every subcommand has its
  own section;
* every ```toml block is a valid problem file;
* the two commands are there, and the test command is the one ``.ci/run`` runs;
* the files it names exist, and the conventions figure is a PNG.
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


MAX_LINES = 700


def test_readme_is_a_manual_not_a_reference():
    n = TEXT.count("\n")
    assert n <= MAX_LINES, (f"README.md has {n} lines (at most {MAX_LINES}): move reference "
                            "material into docs/ and link it")


def test_readme_has_python_examples():
    assert len(PYTHON_BLOCKS) >= 1


@pytest.mark.parametrize("line,code", PYTHON_BLOCKS,
                         ids=[f"README.md:{n}" for n, _ in PYTHON_BLOCKS])
def test_python_block_runs(line, code, tmp_path, monkeypatch, capsys):
    # the examples are written for the repository root: make problems/ reachable there
    (tmp_path / "problems").symlink_to(REPO / "problems", target_is_directory=True)
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__readme__"}
    # the blocks before this one have run (a block may continue the last)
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


# --------------------------------------------------------------------------- problem files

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


def test_named_problem_files_exist():
    for name in re.findall(r"`(\w+\.toml)`", TEXT):
        if name in ("PROBLEM.toml", "P.toml"):
            continue
        assert (REPO / "problems" / name).is_file(), f"problems/{name} is not there"


def test_named_report_fields_are_documented():
    """Each ``report.json`` → `a.b` the README names is a field (or the start of one) of
    docs/report.md, so the README never sends a reader to a key that is not there."""
    fields = set(re.findall(r"^\| `([^`]+)` \|", (REPO / "docs" / "report.md").read_text(
        encoding="utf-8"), re.M))
    named = re.findall(r"`report\.json` → `([\w.]+)`", TEXT)
    assert named, "the README names no report.json field"
    for name in named:
        assert any(f == name or f.startswith(name + ".") or f.startswith(name + "[")
                   for f in fields), f"report.json field {name!r} is not in docs/report.md"


def test_reference_pages_are_linked():
    for page in ("keys.md", "cli.md", "report.md", "columns.md", "bench.md", "design.md"):
        assert f"](docs/{page})" in TEXT, f"the README does not link docs/{page}"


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

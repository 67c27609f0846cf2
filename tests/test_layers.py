"""The package's structure: the top-level API, a light start-up, the layers and no import
circle.

The layers are the import-linter contracts of pyproject.toml (docs/design.md,
"Architecture"); the import graph below is grimp's, the one import-linter reads (every
``import`` statement of every module, those inside functions included).
"""
import importlib
import inspect
import subprocess
import sys
from pathlib import Path

import grimp
import pytest

import stewart_plan

REPO = Path(__file__).resolve().parents[1]

#: the names the manual's Python example and the API promise at the top level
PROMISED = ("Platform", "Kinematics", "plan_motion", "smooth", "check_setpoints",
            "write_setpoints", "load_problem", "run_problem", "hold_reference", "Sines",
            "KnotStates", "Plan", "PlanResult", "RunResult", "SimResult",
            "FeasibilityReport", "Setpoints", "SolverStats", "StewartInputError",
            "SolverError")


@pytest.fixture(scope="module")
def graph():
    return grimp.build_graph("stewart_plan", include_external_packages=False, cache_dir=None)


# --------------------------------------------------------------------------- top-level API

def test_the_promised_names_are_in_the_api():
    missing = [n for n in PROMISED if n not in stewart_plan.__all__]
    assert not missing, f"not in stewart_plan.__all__: {missing}"
    assert len(set(stewart_plan.__all__)) == len(stewart_plan.__all__)


@pytest.mark.parametrize("name", stewart_plan.__all__)
def test_every_api_name_is_the_object_its_module_defines(name):
    obj = getattr(stewart_plan, name)
    assert name in dir(stewart_plan)
    # the object its own module defines (not a copy, not a wrapper)
    home = importlib.import_module(obj.__module__)
    assert obj.__module__.startswith("stewart_plan.")
    assert getattr(home, obj.__qualname__) is obj
    assert inspect.isclass(obj) or inspect.isfunction(obj)


def test_star_import_and_unknown_names():
    ns: dict = {}
    exec("from stewart_plan import *", ns)
    assert set(stewart_plan.__all__) <= set(ns)
    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        stewart_plan.no_such_name  # noqa: B018
    with pytest.raises(ImportError):
        exec("from stewart_plan import no_such_name", {})
    # a subpackage still comes through the package
    exec("from stewart_plan import feasibility, motion", ns)
    assert ns["motion"].Sines is stewart_plan.Sines


#: libraries whose import takes most of a start-up: none of them before the command line
#: has installed its signal handling (nor on `import stewart_plan`)
HEAVY = ("numpy", "scipy", "casadi", "matplotlib", "ruckig", "dask", "argparse", "daqp")


def test_importing_the_package_and_the_console_script_is_light():
    code = ("import sys, stewart_plan, stewart_plan._console\n"
            "print(' '.join(sorted(m for m in sys.modules if m.split('.')[0] in "
            f"{HEAVY!r} or m.startswith('stewart_plan'))))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=REPO).stdout.split()
    assert sorted(out) == ["stewart_plan", "stewart_plan._console", "stewart_plan._signals",
                           "stewart_plan.errors"]


def test_a_name_imports_its_own_module_only_on_first_use():
    code = ("import sys, stewart_plan\n"
            "assert 'stewart_plan.pipeline' not in sys.modules\n"
            "from stewart_plan import load_problem\n"
            "print('stewart_plan.pipeline' in sys.modules, 'stewart_plan.problem' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=REPO).stdout.split()
    assert out == ["False", "True"]


# --------------------------------------------------------------------------- layers

def test_the_import_linter_contracts_hold():
    """pyproject.toml's layers and acyclic-siblings contracts (as `lint-imports` in CI)."""
    proc = subprocess.run(
        [sys.executable, "-c",
         "import sys; from importlinter.cli import lint_imports; "
         "sys.exit(lint_imports(no_cache=True, no_logo=True))"],
        capture_output=True, text=True, cwd=REPO, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "0 broken" in proc.stdout


def _imports(graph) -> dict[str, set[str]]:
    return {m: set(graph.find_modules_directly_imported_by(m)) for m in graph.modules}


def _cycles(imports: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found = []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(imports[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for m in sorted(imports):
        if m not in index:
            visit(m)
    return found


def test_no_import_circle_between_any_modules(graph):
    """Any two modules, a package's __init__ included (which the acyclic-siblings
    contract does not look at)."""
    assert _cycles(_imports(graph)) == []


def test_the_cycle_finder_finds_a_circle(graph):
    imports = _imports(graph)
    imports["stewart_plan.errors"].add("stewart_plan.geometry")
    (circle,) = _cycles(imports)
    assert {"stewart_plan.errors", "stewart_plan.geometry", "stewart_plan.files"} <= set(circle)


def test_the_benchmarks_are_imported_by_the_command_line_only(graph):
    bench = graph.find_modules_that_directly_import("stewart_plan.bench")
    assert bench == {"stewart_plan.cli.bench"}
    # a package's own benchmark module: not by its __init__, nor by the package's modules
    for package in ("stewart_plan.smoothing",):
        users = graph.find_modules_that_directly_import(f"{package}.benchmark")
        assert users == {"stewart_plan.bench"}
    # the robustness corpus: run by its own script and by the benchmarks
    assert graph.find_modules_that_directly_import("stewart_plan.robustness") <= {
        "stewart_plan.bench", "stewart_plan.bench_forces", "stewart_plan.cli.bench"}
    # the forces and control sections' modules: by the benchmarks alone (the control
    # section takes the forces section's payload)
    assert graph.find_modules_that_directly_import("stewart_plan.bench_forces") <= {
        "stewart_plan.bench", "stewart_plan.bench_control"}
    assert graph.find_modules_that_directly_import("stewart_plan.bench_control") <= {
        "stewart_plan.bench"}


def test_no_test_imports_a_private_name():
    """Tests use the package's public names (and the shared helpers'): no
    ``from stewart_plan... import _name`` nor ``from helpers import _name``."""
    import ast
    local = {p.stem for p in (REPO / "tests").glob("*.py")}
    found = []
    for path in sorted((REPO / "tests").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom) or node.module is None:
                continue
            top = node.module.split(".")[0]
            if top not in ("stewart_plan", "tests") and top not in local:
                continue
            for alias in node.names:
                if alias.name.startswith("_") and not alias.name.startswith("__"):
                    found.append(f"{path.name}:{node.lineno} {node.module}.{alias.name}")
    assert not found, f"tests import private names: {found}"

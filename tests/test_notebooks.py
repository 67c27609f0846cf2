"""Execute every notebook in ``notebooks/`` top to bottom (nbclient, kernel python3).

The sources are jupytext percent-format scripts (``notebooks/NN_*.py``): plain Python,
linted here.  The ``.ipynb`` beside them are generated from them, outputs stripped
(``jupytext --update --to ipynb notebooks/0*.py``), and must match.  Each notebook runs
in a temporary working folder, so the files it writes never land in the repository;
``STEWART_PLAN_REPO`` tells it where ``problems/`` is.
"""
from __future__ import annotations

import io
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
jupytext = pytest.importorskip("jupytext")

REPO = Path(__file__).resolve().parent.parent
NB_DIR = REPO / "notebooks"
NOTEBOOKS = sorted(NB_DIR.glob("*.ipynb"))
SOURCES = sorted(NB_DIR.glob("[0-9]*.py"))
TIMEOUT_S = 300


def test_the_six_notebooks_exist():
    names = ["01_ik_and_workspace", "02_motion_compensation", "03_verify_your_trajectory",
             "04_vessel_raos", "05_operability", "06_forces_and_sizing"]
    assert [p.name for p in NOTEBOOKS] == [n + ".ipynb" for n in names]
    assert [p.name for p in SOURCES] == [n + ".py" for n in names]


@pytest.mark.parametrize("src", SOURCES, ids=[p.stem for p in SOURCES])
def test_notebook_source_is_plain_linted_python(src):
    """The percent-format source compiles as a script (magics are comments) and has no
    unused imports or undefined names."""
    text = src.read_text(encoding="utf-8")
    compile(text, str(src), "exec")
    pyflakes_api = pytest.importorskip("pyflakes.api")
    from pyflakes.reporter import Reporter
    out = io.StringIO()
    assert pyflakes_api.check(text, str(src), Reporter(out, out)) == 0, out.getvalue()


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_stripped_and_generated(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, \
                f"{path.name}: outputs must be stripped in git"
            assert "import *" not in cell.source, f"{path.name}: no star imports"
    built = jupytext.read(path.with_suffix(".py"))
    assert [(c.cell_type, c.source) for c in nb.cells] == \
        [(c.cell_type, c.source) for c in built.cells], \
        f"{path.name} differs from its source: run jupytext --update --to ipynb {path.stem}.py"


@pytest.mark.parametrize("path", [pytest.param(p, id=p.stem, marks=[pytest.mark.slow] * (p.stem == "05_operability"))
                                  for p in NOTEBOOKS])
def test_notebook_executes(path, tmp_path, monkeypatch):
    monkeypatch.setenv("STEWART_PLAN_REPO", str(REPO))
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    nb = jupytext.read(path.with_suffix(".py"))      # what runs is the source itself
    watched = [NB_DIR, REPO / "problems"]       # (other folders: other people's work)
    before = {p for d in watched for p in d.rglob("*")}
    client = nbclient.NotebookClient(nb, timeout=TIMEOUT_S, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if o.output_type == "error"]
    assert not errors
    images = sum("image/png" in o.get("data", {}) for c in nb.cells if c.cell_type == "code"
                 for o in c.outputs)
    assert images >= 1, f"{path.name}: expected inline figures"
    # everything it wrote went to the temporary folder, not next to the notebooks
    new = [p for d in watched for p in d.rglob("*")
           if p not in before and "__pycache__" not in p.parts]
    assert not new, new

"""Execute every notebook in ``notebooks/`` top to bottom (nbclient, kernel python3).

Each runs in a temporary working folder, so the files it writes never land in the
repository; ``STEWART_PLAN_REPO`` tells it where ``problems/`` is.  The notebooks in git
carry no outputs, and they are exactly what ``notebooks/_make.py`` generates.
"""
from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

REPO = Path(__file__).resolve().parent.parent
NB_DIR = REPO / "notebooks"
NOTEBOOKS = sorted(NB_DIR.glob("*.ipynb"))
TIMEOUT_S = 300


def _maker():
    spec = importlib.util.spec_from_file_location("nb_make", NB_DIR / "_make.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_three_notebooks_exist():
    names = [p.name for p in NOTEBOOKS]
    assert names == ["01_ik_and_workspace.ipynb", "02_motion_compensation.ipynb",
                     "03_verify_your_trajectory.ipynb"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_is_stripped_and_generated(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, \
                f"{path.name}: outputs must be stripped in git"
            assert "import *" not in cell.source, f"{path.name}: no star imports"
    built = _maker().build(path.name, _maker().NOTEBOOKS[path.name])
    assert [c.source for c in nb.cells] == [c.source for c in built.cells], \
        f"{path.name} differs from notebooks/_make.py: run python notebooks/_make.py"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path, tmp_path, monkeypatch):
    monkeypatch.setenv("STEWART_PLAN_REPO", str(REPO))
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    nb = nbformat.read(path, as_version=4)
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

"""The notebooks under notebooks/: each is stored with its outputs (a reader sees the
figures without running it), and each runs top to bottom in a fresh kernel, in a
temporary working directory, without an error, drawing its figures again."""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).resolve().parents[2] / "notebooks").glob("*.ipynb"))


def test_there_are_notebooks():
    assert NOTEBOOKS, "expected at least one notebook under notebooks/"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path, monkeypatch):
    # the inline backend is what a person sees; an inherited MPLBACKEND=Agg would hide the figures
    monkeypatch.delenv("MPLBACKEND", raising=False)
    notebook = nbformat.read(path, as_version=4)
    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    stored = sum("image/png" in output.get("data", {}) for cell in code for output in cell.get("outputs", []))
    assert stored > 0 and all(cell.get("execution_count") for cell in code), (
        f"{path.name}: expected it stored with its outputs (scripts/run_notebooks.py), found {stored} figures")
    for cell in code:  # run afresh: nothing stored may stand in for what this run draws
        cell.outputs, cell.execution_count = [], None
    client = NotebookClient(notebook, timeout=300, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}})
    client.execute()  # raises CellExecutionError, naming the cell and its traceback, on any error
    figures = sum("image/png" in output.get("data", {})
                  for cell in notebook.cells if cell.cell_type == "code" for output in cell.outputs)
    assert figures > 0, f"{path.name}: expected figures, got none"

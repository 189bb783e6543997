#!/usr/bin/env python3
"""Executes every notebook under notebooks/ in a fresh kernel (in a temporary working
directory) and stores it with its outputs, so that a reader sees the figures without
running it; tests/python/test_notebooks.py runs them again in CI.

    python scripts/run_notebooks.py            # all of them
    python scripts/run_notebooks.py notebooks/walkthrough.ipynb
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parent.parent


def main(argv: list) -> int:
    paths = [Path(p) for p in argv] or sorted((ROOT / "notebooks").glob("*.ipynb"))
    for path in paths:
        notebook = nbformat.read(path, as_version=4)
        with tempfile.TemporaryDirectory(prefix="mlr-notebook-") as work:
            NotebookClient(notebook, timeout=600, kernel_name="python3",
                           resources={"metadata": {"path": work}}).execute()
        nbformat.write(notebook, path)
        figures = sum("image/png" in o.get("data", {}) for c in notebook.cells if c.cell_type == "code"
                      for o in c.outputs)
        print(f"{path}: executed, {figures} figures stored")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

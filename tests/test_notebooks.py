"""Every notebook runs top to bottom (nbclient, the project's own kernel) with its small settings."""

from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_executes(path, tmp_path):
    notebook = nbformat.read(path, as_version=4)
    NotebookClient(notebook, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    errors = [o for c in notebook.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    assert not errors
    warnings = [o.text for c in notebook.cells if c.cell_type == "code" for o in c.get("outputs", [])
                if o.output_type == "stream" and o.name == "stderr" and "Warning" in o.text]
    assert not warnings, warnings


def test_there_are_five_notebooks():
    assert [p.stem for p in NOTEBOOKS] == ["01_quickstart", "02_compare_runs", "03_write_a_strategy", "04_retrain_termination",
                                          "05_learned_strategy"]

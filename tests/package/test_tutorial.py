"""examples/tutorial.ipynb runs from top to bottom in a fresh kernel, so that it cannot rot."""

from __future__ import annotations

from pathlib import Path

import nbformat
from ipykernel.kernelspec import write_kernel_spec
from nbclient import NotebookClient

NOTEBOOK = Path(__file__).resolve().parents[2] / "examples" / "tutorial.ipynb"


def test_the_committed_notebook_has_no_outputs():
    """Committed stripped (this test fills them): small diffs, no stale numbers."""
    nb = nbformat.read(NOTEBOOK, as_version=4)
    code = [cell for cell in nb.cells if cell.cell_type == "code"]
    assert code and all(not cell.outputs and cell.execution_count is None for cell in code)


def test_the_tutorial_runs_and_shows_its_figures(tmp_path, monkeypatch):
    """Every cell runs without an error (nbclient raises CellExecutionError on one), in a
    kernel of this interpreter, and every cell that calls plt.show() shows a figure."""
    write_kernel_spec(tmp_path / "jupyter" / "kernels" / "python3")  # argv: sys.executable -m ipykernel_launcher
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))  # searched before the user's kernels
    monkeypatch.setenv("TMPDIR", str(tmp_path))  # the notebook's recordings
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the kernel's own, inline one
    nb = nbformat.read(NOTEBOOK, as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    assert nb.metadata.kernelspec.name == "python3"
    for cell in nb.cells:
        if cell.cell_type == "code" and "plt.show()" in cell.source:
            shown = [o for o in cell.outputs if "image/png" in o.get("data", {})]
            assert len(shown) == 1, cell.source[:80]

"""The quickstart notebook (docs/quickstart.ipynb) runs from top to bottom, so it cannot rot."""

from __future__ import annotations

from pathlib import Path

import pytest

nbformat = pytest.importorskip(
    "nbformat", reason="nbformat is not installed (a dev dependency: pip install -e '.[dev]')"
)
nbclient = pytest.importorskip(
    "nbclient", reason="nbclient is not installed (a dev dependency: pip install -e '.[dev]')"
)
pytest.importorskip("ipykernel", reason="ipykernel is not installed (a dev dependency: pip install -e '.[dev]')")

NOTEBOOK = Path(__file__).resolve().parent.parent / "docs" / "quickstart.ipynb"


def _text(cell) -> str:
    """Everything a cell printed or displayed, as one string."""
    parts = []
    for output in cell.get("outputs", []):
        parts.append(output.get("text", ""))
        for kind in ("text/plain", "text/html", "text/markdown"):
            parts.append(str(output.get("data", {}).get(kind, "")))
    return "\n".join(parts)


def test_the_quickstart_notebook_runs_and_shows_what_it_says(tmp_path):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit the notebook without outputs"
    client = nbclient.NotebookClient(
        nb, timeout=240, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    )
    client.execute()  # raises CellExecutionError naming the cell if any cell fails
    text = "\n".join(_text(c) for c in nb.cells if c.cell_type == "code")
    assert "solved: True" in text
    assert "reaches the goal: True" in text
    assert "<iframe srcdoc=" in text  # the viewer, inline
    assert "4 runs" in text  # 2 planners x 2 trials
    assert "# Benchmark report" in text and "object-centric" in text
    images = [o for c in nb.cells for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
    assert len(images) >= 2  # the path with its tree, and at least one success plot

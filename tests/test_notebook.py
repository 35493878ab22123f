"""The example notebook notebooks/runs.ipynb runs from top to bottom (nbclient), on the small store it makes."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow  # a real sweep of 6 runs in a subprocess, and a Jupyter kernel
def test_the_runs_notebook_executes_and_compares_its_two_variants(tmp_path):
    """Every cell runs without error; the summary table has the two variants, three runs each."""
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(ROOT / "notebooks" / "runs.ipynb", as_version=4)
    env_before = os.environ.get("QPP_NOTEBOOK_DIR")
    os.environ["QPP_NOTEBOOK_DIR"] = str(tmp_path)
    try:
        NotebookClient(nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    finally:
        if env_before is None:
            os.environ.pop("QPP_NOTEBOOK_DIR", None)
        else:
            os.environ["QPP_NOTEBOOK_DIR"] = env_before
    summary = next(c for c in nb.cells if c.cell_type == "code" and c.source.startswith("summary ="))
    html = "".join(o.get("data", {}).get("text/html", "") for o in summary.outputs)
    assert "q[alpha=0.25]" in html and "<th>q</th>" in html
    text = "".join(o.get("data", {}).get("text/plain", "") for o in summary.outputs)
    rows = [line.split() for line in text.splitlines()[2:]]
    assert [(r[0], r[1], r[2]) for r in rows] == [("q", "3", "3"), ("q[alpha=0.25]", "3", "3")]

"""The catalog-browsing notebook runs top to bottom on a real Jupyter kernel (nbclient)."""

from __future__ import annotations

import os
from pathlib import Path

import nbformat
from nbclient import NotebookClient

REPO = Path(__file__).resolve().parents[1]


def test_catalog_browsing_notebook_executes(tmp_path, monkeypatch):
    monkeypatch.setenv("GRANXR_NOTEBOOK_CATALOG", str(tmp_path / "cat"))
    monkeypatch.setenv("GRANXR_REPO", str(REPO))
    nb = nbformat.read(REPO / "notebooks" / "catalog-browsing.ipynb", as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    html = [o["data"]["text/html"] for o in outputs if o.output_type == "execute_result" and "text/html" in o.get("data", {})]
    assert any("granxr catalog" in h and "2 complete runs" in h for h in html)
    assert os.path.isdir(tmp_path / "cat" / "runs")


def test_tutorial_notebook_executes_and_keeps_its_outputs():
    """The tutorial (written for a reader, outputs saved: notebooks/make_tutorial.py) runs top to
    bottom and draws its figure; the saved copy has its outputs."""
    saved = nbformat.read(REPO / "notebooks" / "tutorial.ipynb", as_version=4)
    assert any(o.get("data", {}).get("image/png") for c in saved.cells if c.cell_type == "code" for o in c.outputs)
    nb = nbformat.read(REPO / "notebooks" / "tutorial.ipynb", as_version=4)
    NotebookClient(nb, timeout=600, kernel_name="python3",
                   resources={"metadata": {"path": str(REPO / "notebooks")}}).execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert any("image/png" in o.get("data", {}) for o in outputs)
    assert [c.source for c in nb.cells] == [c.source for c in saved.cells]
    # what a reader sees: numbers, not dask's placeholders
    d_cell = next(c for c in nb.cells if c.cell_type == "code" and "gran.diffusion()" in c.source)
    text = "".join(o.get("data", {}).get("text/plain", "") for o in d_cell.outputs)
    assert "D " in text and "dask.array" not in text and "float64" in text, text

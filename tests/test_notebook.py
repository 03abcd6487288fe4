"""examples/notebook.ipynb runs top to bottom (nbclient, short runs)."""

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOK = ROOT / "examples" / "notebook.ipynb"


def test_the_notebook_runs_top_to_bottom(monkeypatch):
    nbformat = pytest.importorskip("nbformat", reason="the test extra is not installed")
    nbclient = pytest.importorskip("nbclient", reason="the test extra is not installed")
    from jupyter_client.kernelspec import NoSuchKernel

    monkeypatch.setenv("DELTA_ARC_NOTEBOOK_DURATION", "0.05")  # the kernel inherits it
    monkeypatch.setenv("MPLBACKEND", "Agg")
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(
        notebook, timeout=600, resources={"metadata": {"path": str(ROOT / "examples")}}
    )
    try:
        client.execute()
    except NoSuchKernel:
        pytest.fail("no Jupyter kernel 'python3': pip install -e '.[test]' (it brings ipykernel)")
    outputs = [
        out.get("text", "") for cell in notebook.cells if cell.cell_type == "code"
        for out in cell.outputs
    ]  # fmt: skip
    text = "".join(outputs)
    assert "identical: 200 ticks" in text  # 0.05 s at 4 kHz, rerun from its scenario.toml
    assert "rerun" in text  # the recording shown inline, or the command that opens it
    assert os.environ["DELTA_ARC_NOTEBOOK_DURATION"] == "0.05"

"""examples/cutctl_tour.ipynb runs from top to bottom (nbclient, a fresh kernel), so
that the API it shows cannot rot: generate over rho, check, execute, features against
the humans, a 2-iteration BO, each plot drawn inline."""

from __future__ import annotations

import os
from pathlib import Path

import nbclient
import nbformat

NOTEBOOK = Path(__file__).resolve().parents[2] / "examples" / "cutctl_tour.ipynb"
CELL_TIMEOUT_S = 600  # [s] the slowest cell: the BO's two trials on a loaded machine


def test_the_tour_notebook_executes(tmp_path: Path) -> None:
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    assert not any(cell.get("outputs") for cell in notebook.cells
                   if cell.cell_type == "code"), "commit the notebook without outputs"
    env_backend = os.environ.pop("MPLBACKEND", None)  # let %matplotlib inline draw
    try:
        client = nbclient.NotebookClient(notebook, timeout=CELL_TIMEOUT_S,
                                         kernel_name="python3",
                                         resources={"metadata": {"path": str(tmp_path)}})
        client.execute()
    finally:
        if env_backend is not None:
            os.environ["MPLBACKEND"] = env_backend
    code = [cell for cell in notebook.cells if cell.cell_type == "code"]
    errors = [out for cell in code for out in cell.outputs if out.output_type == "error"]
    assert not errors
    images = sum("image/png" in out.get("data", {}) for cell in code for out in cell.outputs)
    assert images == 4  # depth, forces, features, BO
    text = "".join(out.get("text", "") for cell in code for out in cell.outputs)
    assert "rho = 1: ok" in text and "rho = 10: ok" in text  # the FR3 check passed
    assert "best observed: rho = " in text

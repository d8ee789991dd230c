"""The notebook runs (on small settings), so it cannot rot. Cells are executed in order in one
namespace, without a Jupyter kernel; matplotlib draws off-screen."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

NOTEBOOK = Path(__file__).parent.parent / "notebooks" / "paper_replica.ipynb"


def test_paper_replica_notebook_runs(tmp_path, monkeypatch):
    matplotlib.use("Agg")
    monkeypatch.setenv("OED_NOTEBOOK_SMALL", "1")
    monkeypatch.setenv("OED_PROBLEMS", str(NOTEBOOK.parent.parent / "problems"))
    monkeypatch.chdir(tmp_path)
    cells = json.loads(NOTEBOOK.read_text())["cells"]
    namespace: dict = {}
    for number, cell in enumerate(cells):
        if cell["cell_type"] == "code":
            source = "".join(cell["source"])
            exec(compile(source, f"{NOTEBOOK.name}[cell {number}]", "exec"), namespace)  # noqa: S102
    medians = {name: namespace["summary"](namespace["campaign"])[name]["median"] for name in ("random", "optimal")}
    assert medians["optimal"]["lambda_min"] > medians["random"]["lambda_min"]
    assert (tmp_path / "paper_replica_figure.png").stat().st_size > 0

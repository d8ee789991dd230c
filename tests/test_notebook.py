"""The notebook runs (on small settings), so it cannot rot. Cells are executed in order in one
namespace, without a Jupyter kernel; matplotlib draws off-screen."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import matplotlib
import numpy as np
import pytest

#: These tests solve NLPs (designs, campaigns): `pytest -m "not slow"` leaves them out; CI runs all.
pytestmark = pytest.mark.slow

NOTEBOOK = Path(__file__).parent.parent / "notebooks" / "paper_replica.ipynb"


def _run(notebook: Path, tmp_path, monkeypatch) -> dict:
    """Execute the notebook's code cells in order, in one namespace, small settings; returns the namespace."""
    matplotlib.use("Agg")
    monkeypatch.setenv("OED_NOTEBOOK_SMALL", "1")
    monkeypatch.setenv("OED_PROBLEMS", str(NOTEBOOK.parent.parent / "problems"))
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for number, cell in enumerate(json.loads(notebook.read_text())["cells"]):
        if cell["cell_type"] == "code":
            source = "".join(cell["source"])
            exec(compile(source, f"{notebook.name}[cell {number}]", "exec"), namespace)  # noqa: S102
    return namespace


def test_paper_replica_notebook_runs(tmp_path, monkeypatch):
    namespace = _run(NOTEBOOK, tmp_path, monkeypatch)
    medians = {name: namespace["summary"](namespace["campaign"])[name]["median"] for name in ("random", "optimal")}
    assert medians["optimal"]["lambda_min"] > medians["random"]["lambda_min"]
    assert (tmp_path / "paper_replica_figure.png").stat().st_size > 0


CLOSING_THE_LOOP = NOTEBOOK.parent / "closing_the_loop.ipynb"


def test_closing_the_loop_notebook_runs(tmp_path, monkeypatch):
    namespace = _run(CLOSING_THE_LOOP, tmp_path, monkeypatch)
    # the loop finds exactly the effects hidden in the log, and nothing else
    assert set(namespace["found"]) == set(namespace["hidden"].names) == {"bias", "delay"}
    errors = namespace["errors"]
    assert errors["after"]["com"] < errors["before"]["com"]
    assert not namespace["payload"]["unexplained"]
    for name in ("residual", "spectrum", "autocorrelation"):
        assert (tmp_path / f"closing_the_loop_{name}.png").stat().st_size > 0


NEXT_EXPERIMENT = NOTEBOOK.parent / "next_experiment.ipynb"


def test_next_experiment_notebook_runs(tmp_path, monkeypatch):
    namespace = _run(NEXT_EXPERIMENT, tmp_path, monkeypatch)
    try:
        # the COM log's diagnosis is the prior: its effects become the inertia design's nuisance
        assert set(namespace["prior_spec"].nuisance) == {"bias", "delay"}
        assert namespace["payload"]["lambda_min_marginal"] > 0
        # both inertia designs were measured and diagnosed; which one wins is not asserted
        final = namespace["final"]
        assert set(final) == {"prior-aware", "ideal model"}
        for row in final.values():
            for key in ("inertia_error", "inertia_sigma", "mass_error", "com_error"):
                assert np.isfinite(row[key]) and row[key] >= 0
            assert row["inertia_error"] < 1e-3  # kg·m², against a truth of 3–5e-3
        # the notebook writes only into its own temporary folder
        assert not any(tmp_path.iterdir())
    finally:
        shutil.rmtree(namespace["OUT"], ignore_errors=True)

"""The seed's protocol on reduced settings: optimal beats random, from statistics of the runs."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from oed.cli import main
from oed.simulate.compare import run_campaign, summary
from oed.spec import parse_spec

#: These tests solve NLPs (designs, campaigns): `pytest -m "not slow"` leaves them out; CI runs all.
pytestmark = pytest.mark.slow

SMALL = {
    "name": "small_compare", "phase": "com", "criterion": "E", "duration": 4.0,
    "excitation": {"kind": "segments", "segments": 8, "omega_max": 1.0},
    "object": {"mass": 1.0, "com": [0.0, 0.0, 0.05], "inertia": [0.002, 0.002, 0.002]},
    "noise": {"force": 0.5, "torque": 0.02},
    "quadrature": {"nodes": 81}, "multistart": {"starts": 4, "seed": 3}, "output_rate": 250,
}


@pytest.fixture(scope="module")
def campaign():
    return run_campaign(parse_spec(SMALL, "<test>"), 4, threshold=0.005, jobs=1)


def _median_time(outcomes, horizon):
    return float(np.median([horizon if o.convergence_time_s is None else o.convergence_time_s
                            for o in outcomes]))


def test_optimal_beats_random(campaign):
    random, optimal = campaign.random, campaign.optimal
    assert np.median([o.lambda_min for o in optimal]) > 3 * np.median([o.lambda_min for o in random])
    assert np.median([o.lambda_max_P_final for o in optimal]) < np.median([o.lambda_max_P_final for o in random])
    final = {name: np.median([np.linalg.norm(o.error_final) for o in outcomes])
             for name, outcomes in (("random", random), ("optimal", optimal))}
    assert final["optimal"] < final["random"]
    assert _median_time(optimal, 4.0) < _median_time(random, 4.0)
    for pair in zip(random, optimal, strict=True):
        assert pair[1].lambda_min > pair[0].lambda_min  # every optimum beats its own start


def test_convergence_time_is_when_the_error_stays_below_threshold(campaign):
    for outcome in campaign.random + campaign.optimal:
        after = outcome.t >= (outcome.convergence_time_s if outcome.convergence_time_s is not None else np.inf)
        # (the series are decimated, so check on the kept samples)
        assert np.all(outcome.error_norm[after] < 0.005)
        assert outcome.error_norm[0] >= 0.005  # the prior (5 cm per axis) starts above it


def test_same_seed_same_results_whatever_the_number_of_workers(campaign):
    parallel = run_campaign(parse_spec(SMALL, "<test>"), 4, threshold=0.005, jobs=2)
    assert summary(parallel)["optimal"]["lambda_min"] == summary(campaign)["optimal"]["lambda_min"]
    assert summary(parallel)["random"]["error_final"] == summary(campaign)["random"]["error_final"]


def test_compare_cli_writes_the_contract(tmp_path):
    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump({**SMALL, "duration": 2.0, "excitation": {"kind": "segments", "segments": 4}}))
    out = tmp_path / "out"
    assert main(["compare", str(spec), "--random", "2", "--out", str(out), "--jobs", "1", "-q"]) == 0
    payload = json.loads((out / "summary.json").read_text())
    assert payload["threshold"] == 0.005 and payload["seed"] == 3
    for name in ("random", "optimal"):
        for key in ("lambda_min", "lambda_max_P_final", "error_final", "convergence_time_s"):
            assert len(payload[name][key]) == 2
        assert all(len(e) == 3 for e in payload[name]["error_final"])
    assert (out / "figure.png").stat().st_size > 0 and (out / "figure.svg").exists()


def test_dask_executor_gives_the_same_results(campaign):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        on_dask = run_campaign(parse_spec(SMALL, "<test>"), 4, threshold=0.005, scheduler=client)
    assert summary(on_dask)["optimal"]["lambda_min"] == summary(campaign)["optimal"]["lambda_min"]
    assert summary(on_dask)["random"]["convergence_time_s"] == summary(campaign)["random"]["convergence_time_s"]


def test_dask_executor_needs_a_scheduler(tmp_path, capsys):
    spec = tmp_path / "spec.yaml"
    spec.write_text(yaml.safe_dump(SMALL))
    assert main(["compare", str(spec), "--random", "2", "--out", str(tmp_path / "o"), "--executor", "dask"]) == 2
    assert "--scheduler" in capsys.readouterr().err and not (tmp_path / "o").exists()

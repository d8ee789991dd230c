"""`oed design --prior REPORT.json`: the next experiment designed for what `oed diagnose` found."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from support import TASK_SPACE, sinusoid_motion

from oed.cli import main
from oed.design.prior import apply_prior, read_prior
from oed.errors import SpecError
from oed.reports.output import write_trajectory_csv
from oed.spec import load_spec

#: These tests solve NLPs (designs, campaigns): `pytest -m "not slow"` leaves them out; CI runs all.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def diagnosed(tmp_path_factory, empty_robot):
    """A report of `oed diagnose` on a log with a hidden force/torque bias."""
    folder = tmp_path_factory.mktemp("prior")
    motion = sinusoid_motion(empty_robot, seed=2, duration=8.0, rate=250.0)
    write_trajectory_csv(folder / "trajectory.csv", motion.at(motion.times))
    log = folder / "run"
    assert main(["simulate", str(folder / "trajectory.csv"), "--out", str(log), "--mass", "1.3",
                 "--com", "0.02,-0.01,0.07", "--inertia", "0.004,0.005,0.003",
                 "--effect", "bias=0.8,-0.5,0.3,0.02,-0.03,0.01", "--seed", "1"]) == 0
    assert main(["diagnose", str(log) + ".csv", "--out", str(folder / "diagnosis"), "--quiet",
                 "--no-plots"]) == 0
    spec_path = folder / "spec.yaml"
    spec_path.write_text(yaml.safe_dump({**TASK_SPACE, "multistart": {"starts": 2, "seed": 0}}))
    return folder / "diagnosis" / "report.json", spec_path


def test_prior_sets_the_nominal_object_noise_and_nuisance(diagnosed):
    report_path, spec_path = diagnosed
    report = json.loads(report_path.read_text())
    assert [e["name"] for e in report["effects"]] == ["bias"]
    spec, notes = apply_prior(load_spec(spec_path), read_prior(report_path))
    assert spec.object.mass == report["after"]["mass"] == pytest.approx(1.3, rel=1e-2)
    assert spec.object.com == pytest.approx(report["after"]["com"])
    np.testing.assert_allclose(np.asarray(spec.object.inertia), report["after"]["inertia"], rtol=1e-12)
    sigma = report["after"]["noise_sigma"]
    assert spec.noise.force == pytest.approx((sum(s**2 for s in sigma[:3]) / 3) ** 0.5)
    assert spec.nuisance == ("bias",)


def test_design_with_prior_reports_the_marginal_criterion(diagnosed, tmp_path, capsys):
    report_path, spec_path = diagnosed
    out = tmp_path / "next"
    assert main(["design", str(spec_path), "--prior", str(report_path), "--out", str(out), "--quiet",
                 "--no-plots"]) == 0
    printed = capsys.readouterr()
    assert "nuisance bias" in printed.err and "nuisance bias" in printed.out
    result = json.loads((out / "result.json").read_text())
    assert result["nuisance"] == ["bias"]
    assert 0 < result["lambda_min_marginal"] <= result["lambda_min"] * (1 + 1e-9)


@pytest.mark.parametrize(("content", "pattern"), [
    ("{not json", "not a JSON report"),
    ('{"effects": [], "after": {}}', "identifiable: missing"),
    ('{"effects": [{"nom": 1}], "after": {}, "identifiable": {}}', "effects: expected a list"),
    ('{"effects": [], "after": {"mass": "heavy", "com": [0, 0, 0], "inertia": null}, '
     '"identifiable": {"mass": true, "com": true, "inertia": false}}', "after.mass: expected a finite number"),
    ('{"effects": [], "after": {"mass": 1.0, "com": [0, 0], "inertia": null}, '
     '"identifiable": {"mass": true, "com": true, "inertia": false}}', "after.com: expected a list of 3")])
def test_malformed_report_is_one_clear_error(tmp_path, capsys, content, pattern):
    path = tmp_path / "report.json"
    path.write_text(content)
    with pytest.raises(SpecError, match=pattern):
        read_prior(path)
    spec_path = tmp_path / "spec.yaml"
    spec_path.write_text(yaml.safe_dump(TASK_SPACE))
    assert main(["design", str(spec_path), "--prior", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()

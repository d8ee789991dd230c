"""The `oed design` command: the contract's files and keys, and clean failures on bad input."""

from __future__ import annotations

import csv
import json
import re

import numpy as np
import pytest
from support import TINY_PAPER, write_spec

from oed.cli import main

#: These tests solve NLPs (designs, campaigns): `pytest -m "not slow"` leaves them out; CI runs all.
pytestmark = pytest.mark.slow


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def test_design_writes_the_contract(tmp_path, capsys):
    spec = write_spec(tmp_path, TINY_PAPER)
    out = tmp_path / "out"
    assert main(["design", str(spec), "--out", str(out), "--quiet"]) == 0
    assert {"trajectory.csv", "result.json", "spectrum.png", "omega.png"} <= {p.name for p in out.iterdir()}
    result = json.loads((out / "result.json").read_text())
    for key in ("criterion", "phase", "lambda_min", "eigenvalues", "lambda_min_initial", "status",
                "iterations", "build_time_s", "solve_time_s", "max_violation"):
        assert key in result
    assert result["criterion"] == "E" and result["phase"] == "com"
    assert result["retime"]["applied"] == "keep"  # task space: nothing to retime
    assert result["eigenvalues"] == sorted(result["eigenvalues"])
    assert set(result["max_violation"]) == {"velocity"} and result["max_violation"]["velocity"] == 0
    with open(out / "trajectory.csv") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["t", "wx", "wy", "wz", "dwx", "dwy", "dwz"]
    data = np.array(rows[1:], dtype=float)
    assert len(data) == 2.0 * 500 + 1
    np.testing.assert_allclose(np.diff(data[:, 0]), 1 / 500, atol=1e-9)
    # λ_min of the file as written: trapezoid sum of H_cᵀ H_c / σ² over the CSV rows.
    mass, sigma = 0.8, 0.05
    weights = np.full(len(data), 1 / 500)
    weights[[0, -1]] /= 2
    G = sum(w * (mass * (_skew(dw) + _skew(wv) @ _skew(wv))).T @ (mass * (_skew(dw) + _skew(wv) @ _skew(wv)))
            for w, wv, dw in zip(weights, data[:, 1:4], data[:, 4:7], strict=True)) / sigma**2
    np.testing.assert_allclose(result["lambda_min"], np.linalg.eigvalsh(G)[0], rtol=1e-6)
    assert result["lambda_min"] > result["lambda_min_initial"]
    assert "λ_min" in capsys.readouterr().out


def test_same_seed_same_result(tmp_path):
    spec = write_spec(tmp_path, TINY_PAPER)
    for name in ("a", "b"):
        assert main(["design", str(spec), "--out", str(tmp_path / name), "--quiet", "--no-plots"]) == 0
    assert (tmp_path / "a" / "trajectory.csv").read_text() == (tmp_path / "b" / "trajectory.csv").read_text()


@pytest.mark.parametrize("change, pattern", [
    ({"duration": -1}, r"duration: expected a number > 0"),
    ({"limits": {"marginn": 0.1}}, r"limits\.marginn: unknown key"),
    ({"excitation": {"kind": "spline"}}, r"excitation\.kind: expected one of fourier, bspline, segments"),
])
def test_bad_spec_is_one_clear_error_and_writes_nothing(tmp_path, capsys, change, pattern):
    spec = write_spec(tmp_path, {**TINY_PAPER, **change})
    out = tmp_path / "out"
    assert main(["design", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert str(spec) in err
    assert re.search(pattern, err), err
    assert "Traceback" not in err
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [spec]


def test_bad_option_is_one_line_naming_it_exit_2(tmp_path, capsys):
    spec = write_spec(tmp_path, TINY_PAPER)
    assert main(["design", str(spec), "--out", str(tmp_path / "o"), "--starts", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("oed: error: argument --starts: expected an integer ≥ 1")
    assert "oed design --help" in err


@pytest.mark.parametrize("argv, pattern", [
    (["design"], "the following arguments are required: SPEC, --out"),
    (["design", "s.yaml", "--out", "o", "--wobble"], "unrecognized arguments: --wobble (see oed design --help)"),
    (["diagnose", "l.csv", "--out", "o", "--wat", "1"], "unrecognized arguments: --wat 1 (see oed diagnose --help)"),
    (["nonsense"], "invalid choice: 'nonsense'"),
    (["simulate", "t.csv", "--out", "o", "--form", "legs"], "argument --form: invalid choice: 'legs'"),
])
def test_any_bad_command_line_is_one_line_exit_2(capsys, argv, pattern):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("oed: error: ") and pattern in err, err


def test_help_teaches(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["design", "--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    for needle in ("trajectory.csv", "result.json", "λ_min", "example:", "--starts"):
        assert needle in text

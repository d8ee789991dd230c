"""The commands as a user meets them: --out checked before any work, replaced whole, global options
after the subcommand, one message per rule, and spec values as people write them."""

from __future__ import annotations

import pytest
import yaml
from support import JOINT_SPACE, TINY_PAPER, tiny_spec, write_spec

from oed.cli import main
from oed.design.problem import DesignProblem
from oed.errors import SpecError
from oed.spec import load_spec

#: These tests solve NLPs (designs, campaigns): `pytest -m "not slow"` leaves them out; CI runs all.
pytestmark = pytest.mark.slow


@pytest.mark.parametrize("where", ["file", "under_file", "foreign"])
def test_bad_out_is_one_line_before_any_work(tmp_path, capsys, monkeypatch, where):
    spec = write_spec(tmp_path, TINY_PAPER)
    (tmp_path / "afile").write_text("x")
    foreign = tmp_path / "notes"
    foreign.mkdir()
    (foreign / "thesis.tex").write_text("x")
    out = {"file": tmp_path / "afile", "under_file": tmp_path / "afile" / "out", "foreign": foreign}[where]
    import oed.design.problem

    def never(*args, **kwargs):
        raise AssertionError("the problem was built before --out was checked")

    monkeypatch.setattr(oed.design.problem.DesignProblem, "__init__", never)
    assert main(["design", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"--out {out}" in err and "Traceback" not in err
    assert (tmp_path / "afile").read_text() == "x" and (foreign / "thesis.tex").exists()


def test_an_earlier_output_is_replaced_whole_and_force_replaces_any(tmp_path, capsys):
    spec = write_spec(tmp_path, TINY_PAPER)
    out = tmp_path / "out"
    assert main(["design", str(spec), "--out", str(out), "--quiet"]) == 0
    (out / "joints.png").write_text("from an earlier joint-space run")  # a name design writes
    assert main(["design", str(spec), "--out", str(out), "--quiet"]) == 0
    assert "replacing the earlier oed design output" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["omega.png", "result.json", "spectrum.png",
                                                      "trajectory.csv"]
    (out / "thesis.tex").write_text("x")
    assert main(["design", str(spec), "--out", str(out), "--quiet", "--force", "--no-plots"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["result.json", "trajectory.csv"]


def test_verbose_works_before_and_after_the_subcommand():
    from oed.cli import build_parser

    parse = build_parser().parse_args
    for command in (["design", "spec.yaml", "--out", "o"], ["diagnose", "log.csv", "--out", "o"],
                    ["compare", "spec.yaml", "--random", "2", "--out", "o"]):
        assert parse(command).verbose is False
        assert parse(["-v", *command]).verbose is True
        assert parse([command[0], "-v", *command[1:]]).verbose is True


def test_one_message_for_the_starts_rule(tmp_path, capsys):
    spec = write_spec(tmp_path, TINY_PAPER)
    messages = []
    for value in ("0", "-2", "two"):
        assert main(["design", str(spec), "--out", str(tmp_path / "out"), "--starts", value]) == 2
        messages.append(capsys.readouterr().err.strip().splitlines()[-1].replace(repr(value), "V"))
    assert len(set(messages)) == 1 and "expected an integer ≥ 1" in messages[0]


def test_numbers_as_people_write_them(tmp_path):
    path = tmp_path / "spec.yaml"
    text = yaml.safe_dump({**TINY_PAPER, "output_rate": "RATE"}).replace("RATE", "1e3").replace("'", "")
    path.write_text(text.replace("duration: 2.0", "duration: 2.0e0"))
    spec = load_spec(path)
    assert spec.output_rate == 1000.0 and spec.duration == 2.0


def test_an_output_rate_the_machine_cannot_hold_is_refused_with_the_reason(tmp_path):
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(TINY_PAPER).replace("output_rate: 500", "output_rate: 1.0e+9"))
    with pytest.raises(SpecError, match=r"GiB.*expected at most") as error:
        load_spec(path)
    assert error.value.key == "output_rate"


def test_a_mistyped_sensor_frame_names_the_key_and_suggests_frames():
    with pytest.raises(SpecError, match="closest: panda_hand") as error:
        DesignProblem(tiny_spec(JOINT_SPACE, robot={"model": "panda", "sensor_frame": "panda_hnd"}))
    assert error.value.key == "robot.sensor_frame"


def test_a_home_outside_the_joint_range_names_the_joint():
    home = [0.0, -0.785, 0.0, -3.5, 0.0, 1.571, 0.785]
    with pytest.raises(SpecError, match=r"panda_joint4 = -3.5 rad is outside its range") as error:
        DesignProblem(tiny_spec(JOINT_SPACE, robot={"model": "panda", "sensor_frame": "panda_hand_tcp", "home": home}))
    assert error.value.key == "robot.home"


def test_a_run_is_reproducible_from_its_own_folder(tmp_path):
    """result.json carries the version, the seed and the spec it solved (overrides applied); that
    spec, written back as YAML, gives the same design."""
    import json

    from oed import __version__
    from oed.spec import parse_spec

    spec_path = write_spec(tmp_path, TINY_PAPER)
    first = tmp_path / "first"
    assert main(["design", str(spec_path), "--out", str(first), "--seed", "4", "--quiet", "--no-plots"]) == 0
    result = json.loads((first / "result.json").read_text())
    assert result["version"] == __version__ and result["seed"] == 4
    assert parse_spec(result["spec"], str(spec_path)) == parse_spec({**TINY_PAPER, "multistart": {
        "starts": 2, "seed": 4}}, str(spec_path))
    assert set(result["max_violation_units"]) == set(result["max_violation"])
    again = write_spec(tmp_path, result["spec"], "again.yaml")
    second = tmp_path / "second"
    assert main(["design", str(again), "--out", str(second), "--quiet", "--no-plots"]) == 0
    assert json.loads((second / "result.json").read_text())["coefficients"] == result["coefficients"]


def test_an_unreachable_dask_scheduler_is_one_line(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    import oed.simulate.compare

    monkeypatch.setattr(oed.simulate.compare, "SCHEDULER_TIMEOUT_S", 1.0)
    spec = write_spec(tmp_path, TINY_PAPER)
    assert main(["compare", str(spec), "--random", "2", "--executor", "dask", "--scheduler",
                 "tcp://127.0.0.1:9", "--out", str(tmp_path / "out"), "-q"]) == 2
    err = capsys.readouterr().err
    assert "--scheduler tcp://127.0.0.1:9: no Dask scheduler answered" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_simulate_from_a_design_folder_takes_its_spec_noise_and_object(tmp_path):
    """`oed simulate DIR` reads DIR/trajectory.csv and, from DIR/result.json's spec, the nominal
    object (the default truth) and the noise."""
    spec = write_spec(tmp_path, {**TINY_PAPER, "noise": {"force": 0.3, "torque": 0.01},
                             "object": {"mass": 1.7, "com": [0.01, 0.0, 0.03], "inertia": [0.002, 0.003, 0.004]}})
    out = tmp_path / "design"
    assert main(["design", str(spec), "--out", str(out), "--quiet", "--no-plots"]) == 0
    assert main(["simulate", str(out), "--out", str(tmp_path / "log"), "--seed", "1"]) == 0
    metadata = yaml.safe_load((tmp_path / "log.yaml").read_text())
    assert metadata["noise"] == {"force": 0.3, "torque": 0.01}
    import csv

    import numpy as np

    with open(tmp_path / "log.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len((out / "trajectory.csv").read_text().splitlines()) - 1
    assert np.isfinite(float(rows[0]["fx"]))

"""`oed diagnose` as a user meets it: a simulated log with a hidden effect through `oed simulate` and
`oed diagnose`, the contract's report.json, the report and its figures, and bad input."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from support import sinusoid_motion

from oed.cli import main
from oed.identify.logs import write_log
from oed.reports.output import write_trajectory_csv
from oed.simulate.measurements import Acquisition, Effects, GroundTruth, InjectedBias, simulate_measurements

ESTIMATE_KEYS = {"mass", "com", "inertia", "residual_rms", "residual_rms_holdout"}


@pytest.fixture(scope="module")
def trajectory_csv(tmp_path_factory, empty_robot):
    folder = tmp_path_factory.mktemp("trajectory")
    motion = sinusoid_motion(empty_robot, seed=2, duration=8.0, rate=250.0)
    write_trajectory_csv(folder / "trajectory.csv", motion.at(motion.times))
    return folder / "trajectory.csv"


def _check_contract(report):
    assert isinstance(report["effects"], list) and isinstance(report["unexplained"], bool)
    for e in report["effects"]:
        assert {"name", "parameters", "evidence"} <= set(e)
    for side in ("before", "after"):
        assert set(report[side]) >= ESTIMATE_KEYS
        inertia = np.asarray(report[side]["inertia"])
        assert inertia.shape == (3, 3) and np.allclose(inertia, inertia.T)
        for key in ("residual_rms", "residual_rms_holdout"):
            assert set(report[side][key]) == {"force", "torque"}
    assert {"mass", "com", "inertia"} <= set(report["identifiable"])


def test_simulate_then_diagnose_finds_the_hidden_delay(tmp_path, capsys, trajectory_csv):
    log = tmp_path / "run"
    assert main(["simulate", str(trajectory_csv), "--out", str(log), "--mass", "1.1", "--com", "0.02,0.01,0.06",
                 "--inertia", "0.004,0.005,0.003", "--effect", "delay=0.012", "--seed", "3"]) == 0
    out = tmp_path / "diagnosis"
    assert main(["diagnose", str(log) + ".csv", "--out", str(out)]) == 0
    printed = capsys.readouterr()
    assert "effects found: delay" in printed.out and "[" in printed.err  # stage messages on stderr
    report = json.loads((out / "report.json").read_text())
    _check_contract(report)
    (effect,) = report["effects"]
    assert effect["name"] == "delay" and abs(effect["parameters"]["delay_s"] - 0.012) < 1e-3
    assert report["after"]["mass"] == pytest.approx(1.1, rel=5e-3)
    assert report["after"]["residual_rms_holdout"]["force"] < report["before"]["residual_rms_holdout"]["force"]
    assert {p.name for p in out.iterdir()} == {"report.json", "report.md", "residual.png", "spectrum.png",
                                               "autocorrelation.png", "franka_load.json", "object.urdf"}
    assert report["robot_files"]["franka_load.json"]["frame"] == "panda_link8"
    assert json.loads((out / "franka_load.json").read_text())["mass"] == report["after"]["mass"]
    markdown = (out / "report.md").read_text()
    assert "`delay`" in markdown and "![residual](residual.png)" in markdown


def test_effects_none_and_no_plots(tmp_path, empty_robot):
    motion = sinusoid_motion(empty_robot, seed=1, duration=6.0, rate=200.0)
    log = simulate_measurements(motion, GroundTruth(0.8, (0.0, 0.01, 0.05), (1e-3, 1e-3, 1e-3)),
                                np.random.default_rng(0), Effects(bias=InjectedBias((0.4, 0.0, 0.0))), Acquisition())
    csv_path, _ = write_log(tmp_path / "biased", log)
    out = tmp_path / "plain"
    assert main(["diagnose", str(csv_path), "--out", str(out), "--effects", "none", "--no-plots", "-q",
                 "--holdout", "0.3"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["effects"] == [] and report["unexplained"] is True  # the bias is still there
    assert report["log"]["holdout_fraction"] == 0.3
    assert {p.name for p in out.iterdir()} == {"report.json", "report.md", "franka_load.json", "object.urdf"}


@pytest.mark.parametrize("extra, pattern", [
    (["--effects", "bias,wobble"], "unknown effect 'wobble'"),
    (["--effects", "bias,,delay"], "an empty effect name in 'bias,,delay'"),
    (["--effects", "bias,delay,bias"], "effect 'bias' given twice"),
    (["--holdout", "0.95"], "expected a fraction"),
    (["--mass", "-1"], "expected a number > 0"),
])
def test_bad_options_exit_2(tmp_path, capsys, extra, pattern):
    assert main(["diagnose", str(tmp_path / "x.csv"), "--out", str(tmp_path / "out"), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and pattern in err
    assert not (tmp_path / "out").exists()


def test_bad_log_is_one_line_naming_the_row(tmp_path, capsys):
    (tmp_path / "bad.yaml").write_text("kinematics: joints\n")
    header = "t,fx,fy,fz,tx,ty,tz," + ",".join(f"q{i}" for i in range(1, 8))
    rows = [",".join(["0"] * 14), ",".join(["0.01"] + ["0"] * 5 + ["oops"] + ["0"] * 7)]
    (tmp_path / "bad.csv").write_text("\n".join([header, *rows]) + "\n")
    assert main(["diagnose", str(tmp_path / "bad.csv"), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "row 3, column tz" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_a_clock_jump_and_a_too_short_log_are_clear_errors(tmp_path, capsys, empty_robot):
    motion = sinusoid_motion(empty_robot, seed=1, duration=2.0, rate=100.0)
    log = simulate_measurements(motion, GroundTruth(0.8, (0.0, 0.01, 0.05), (1e-3, 1e-3, 1e-3)),
                                np.random.default_rng(0), None, Acquisition())
    t = log.t.copy()
    t[150:] += 300.0  # the logger's clock jumped
    import dataclasses

    csv_path, _ = write_log(tmp_path / "jump", dataclasses.replace(log, t=t))
    assert main(["diagnose", str(csv_path), "--out", str(tmp_path / "a")]) == 2
    assert "row 152, column t: time jumps" in capsys.readouterr().err
    short = {f.name: getattr(log, f.name)[:40] for f in dataclasses.fields(log)
             if isinstance(getattr(log, f.name), np.ndarray)}
    csv_path, _ = write_log(tmp_path / "short", dataclasses.replace(log, **short))
    assert main(["diagnose", str(csv_path), "--out", str(tmp_path / "b")]) == 2
    assert "usable samples before the hold-out" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_static_holds_through_the_cli(tmp_path, capsys):
    """`oed simulate static-holds` then `oed diagnose`: a static-pose report (inertia null, the
    sample counts); with two orientations, one error line naming how many more, exit 2."""
    log = tmp_path / "holds"
    assert main(["simulate", "static-holds", "--poses", "8", "--out", str(log), "--form", "pose",
                 "--no-derivatives", "--mass", "0.7", "--effect", "bias=0.3,-0.2,0.1,0.01,0,0"]) == 0
    out = tmp_path / "diagnosis"
    capsys.readouterr()
    assert main(["diagnose", str(log) + ".csv", "--out", str(out), "-q"]) == 0
    printed = capsys.readouterr().out
    # the robot files the log cannot give are named on the console, with why
    assert "object.urdf not written: the log does not identify the inertia" in printed
    assert "franka_load.json not written: " in printed
    text = (out / "report.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    report = json.loads(text)
    _check_contract(report)
    assert report["static_poses"] and report["samples"] == {"rows": 8, "fit": 6, "holdout": 2, "estimate": 8}
    assert report["after"]["std"]["inertia"][0][0] is None and abs(report["after"]["mass"] - 0.7) < 0.01
    assert (out / "residual.png").is_file() and not (out / "spectrum.png").exists()
    # a diagnosis's own report.json is not a shape prior: one line says what --prior takes
    assert main(["diagnose", str(log) + ".csv", "--out", str(tmp_path / "again"), "-q",
                 "--prior", str(out / "report.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "diagnose --prior takes an oed design's result.json" in err
    assert not (tmp_path / "again").exists()
    two = tmp_path / "two"
    assert main(["simulate", "static-holds", "--poses", "2", "--out", str(two), "--form", "pose",
                 "--no-derivatives"]) == 0
    capsys.readouterr()
    assert main(["diagnose", str(two) + ".csv", "--out", str(tmp_path / "d2")]) == 2
    assert "hold 1 more orientation" in capsys.readouterr().err


def test_a_tared_log_before_its_bias_reads_not_determined(tmp_path, capsys, caplog, empty_robot):
    """A sensor zeroed with the load on it, twice over (bias −2 w(0)), on a hand that barely moves:
    the rigid body alone then fits m ≈ −m_true (closed form for a still hand: f = m(a − g) − 2m(a − g)
    = −m(a − g)). No body fits that; the report says "not determined" for it (null std and a note),
    not the closest body's 1e-9 kg and 1e7 m COM. The report names the kinematic sources its model
    uses. A projection that does not converge says so at most once."""
    motion = sinusoid_motion(empty_robot, seed=0, duration=10.0, rate=250.0, amplitude=0.003)
    truth = GroundTruth(1.2, (0.03, -0.02, 0.07), (4e-3, 7e-3, 9e-3))
    still = simulate_measurements(motion, truth, np.random.default_rng(0), None,
                                  Acquisition(force_std=0.0, torque_std=0.0)).wrench[0]
    tare = InjectedBias(tuple(-2 * still[:3]), tuple(-2 * still[3:]))
    log = simulate_measurements(motion, truth, np.random.default_rng(1), Effects(bias=tare), Acquisition())
    csv_path, _ = write_log(tmp_path / "tared", log)
    out = tmp_path / "diagnosis"
    assert main(["diagnose", str(csv_path), "--out", str(out), "--effects", "bias", "--no-plots", "-q"]) == 0
    printed = capsys.readouterr().out
    assert re.search(r"mass not determined → 1\.\d+ kg", printed)
    report = json.loads((out / "report.json").read_text())
    _check_contract(report)
    before = report["before"]
    assert before["unconstrained_mass"] == pytest.approx(-truth.mass, rel=0.02)
    assert before["determined"] == {"mass": False, "com": False, "inertia": False}
    assert before["std"]["mass"] is None and before["std"]["com"] == [None] * 3
    assert any(n.startswith("before.mass, before.com, before.inertia: not determined: the fit's mass is -1.2")
               for n in report["notes"])
    after = report["after"]
    assert after["determined"]["mass"] and abs(after["mass"] - truth.mass) < 3 * after["std"]["mass"]
    # the sources the model uses, and only those (the neglected ones' words: test_sources.py)
    kinematics = report["kinematics"]
    assert ("omega" in kinematics) == kinematics["inertial_terms"] != ("neglected" in kinematics)
    markdown = (out / "report.md").read_text()
    assert f"| mass [kg] | not determined | {after['mass']:.4g} ± " in markdown and f"{before['mass']:.4g}" not in markdown
    stops = [r for r in caplog.records if "did not converge" in r.getMessage()]
    assert len(stops) <= 1  # once however many projections stop (tests/identify/test_consistent.py)



def test_a_log_that_never_moves_with_a_dead_torque_channel_writes_its_report(tmp_path):
    """A robot standing still, its torque channels stuck at one value: the kinematic sources' held-out
    losses are ~0 against ~0 (rounding), so their ratios are not finite. The report.json holds null
    there (the contract) and report.md says n/a, rather than the command dying while writing it."""
    import dataclasses

    from oed.identify.logs import read_log

    source = tmp_path / "moving"
    assert main(["simulate", "stop-and-go", "--out", str(source), "--form", "pose", "--noise-force", "0.05",
                 "--noise-torque", "0.005", "--effect", "bias=0.4,-0.2,0.1,0.01,0,0", "--seed", "3"]) == 0
    log = read_log(str(source) + ".csv")
    streams = ("position", "quaternion", "omega", "acc", "domega", "torque")
    still = {name: np.repeat(getattr(log, name)[:1], len(log.t), axis=0) for name in streams}
    force = log.force[:1] + np.random.default_rng(0).normal(0.0, 0.05, log.force.shape)
    csv_path, _ = write_log(tmp_path / "still", dataclasses.replace(log, force=force, **still))
    out = tmp_path / "out"
    assert main(["diagnose", str(csv_path), "--out", str(out), "--no-plots", "-q"]) == 0
    report = json.loads((out / "report.json").read_text())
    _check_contract(report)
    assert report["identifiable"]["mass"] is False  # one orientation: m g and a bias are one number
    relative = [c["heldout_loss_relative"] for c in report["kinematics_selection"]["candidates"]]
    assert None in relative and all(r is None or np.isfinite(r) for r in relative)
    assert (out / "report.md").read_text().count("| n/a |") == relative.count(None)


def test_samples_count_the_logs_rows_when_rows_were_dropped(tmp_path, empty_robot):
    """A log with 5% of its rows dropped: the motion is on a uniform grid that fills the gaps, but
    report.json's samples count the log's rows (the contract: never more than the log has). The
    reference is the log's own time stamps against the hold-out boundary."""
    motion = sinusoid_motion(empty_robot, seed=1, duration=6.0, rate=200.0)
    log = simulate_measurements(motion, GroundTruth(0.8, (0.0, 0.01, 0.05), (1e-3, 1e-3, 1e-3)),
                                np.random.default_rng(0), None, Acquisition(drop=0.05))
    csv_path, _ = write_log(tmp_path / "dropped", log)
    out = tmp_path / "out"
    assert main(["diagnose", str(csv_path), "--out", str(out), "--no-plots", "-q", "--effects", "none"]) == 0
    samples = json.loads((out / "report.json").read_text())["samples"]
    boundary = log.t[0] + 0.8 * (log.t[-1] - log.t[0])
    before, after = int(np.sum(log.t < boundary)), int(np.sum(log.t >= boundary))
    assert samples["rows"] == len(log.t) == before + after
    assert 0.9 * before <= samples["fit"] <= before and 0.85 * after <= samples["holdout"] <= after
    assert samples["estimate"] <= samples["rows"] and samples["fit"] + samples["holdout"] <= samples["rows"]


@pytest.mark.parametrize("content, pattern", [
    (None, "cannot read the --prior file (No such file or directory)"),
    ("{not json", "not JSON"),
    ("[1, 2]", "expected a JSON object"),
])
def test_a_bad_prior_file_is_one_line_naming_it(tmp_path, capsys, empty_robot, content, pattern):
    motion = sinusoid_motion(empty_robot, seed=1, duration=4.0, rate=100.0)
    log = simulate_measurements(motion, GroundTruth(0.8, (0.0, 0.01, 0.05), (1e-3, 1e-3, 1e-3)),
                                np.random.default_rng(0), None, Acquisition())
    csv_path, _ = write_log(tmp_path / "run", log)
    prior = tmp_path / "result.json"
    if content is not None:
        prior.write_text(content)
    assert main(["diagnose", str(csv_path), "--out", str(tmp_path / "out"), "--prior", str(prior)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(prior) in err and pattern in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()

"""execute.yaml: a trajectory_msgs/JointTrajectory holding the numbers of execute.csv."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import yaml
from support import JOINT_SPACE, TINY_PAPER, write_spec

from oed.cli import main
from oed.model.trajectory import SampledTrajectory
from oed.reports.output import write_execute_csv
from oed.reports.ros_trajectory import write_joint_trajectory

JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


def _check_same_numbers(csv_path, yaml_path):
    """Every point of the YAML equals its row of the CSV, and the YAML is a valid ROS 2 message."""
    from rosbags.typesys import Stores, get_typestore

    message = yaml.safe_load(yaml_path.read_text())
    with open(csv_path) as handle:
        rows = list(csv.reader(handle))
    header, table = rows[0], np.array(rows[1:], dtype=float)
    n = len(message["joint_names"])
    columns = {name: [header.index(f"{prefix}{i}") for i in range(1, n + 1)]
               for name, prefix in (("positions", "q"), ("velocities", "dq"), ("accelerations", "ddq"))}
    assert len(message["points"]) == len(table)
    for point, row in zip(message["points"], table, strict=True):
        for name, index in columns.items():
            assert point[name] == row[index].tolist()
        stamp = point["time_from_start"]
        assert stamp["sec"] + stamp["nanosec"] * 1e-9 == pytest.approx(row[0], abs=1e-9)
    # the field names and types are those of trajectory_msgs/msg/JointTrajectory: it serialises
    store = get_typestore(Stores.ROS2_HUMBLE)
    types = store.types
    msg = types["trajectory_msgs/msg/JointTrajectory"](
        header=types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](**message["header"]["stamp"]),
                                            frame_id=message["header"]["frame_id"]),
        joint_names=message["joint_names"],
        points=[types["trajectory_msgs/msg/JointTrajectoryPoint"](
            **{k: np.asarray(p[k], dtype=float) for k in ("positions", "velocities", "accelerations", "effort")},
            time_from_start=types["builtin_interfaces/msg/Duration"](**p["time_from_start"]))
            for p in message["points"]])
    raw = store.serialize_cdr(msg, "trajectory_msgs/msg/JointTrajectory")
    back = store.deserialize_cdr(raw, "trajectory_msgs/msg/JointTrajectory")
    np.testing.assert_array_equal(back.points[-1].positions, message["points"][-1]["positions"])
    return message


def test_execute_yaml_holds_the_numbers_of_execute_csv(tmp_path):
    t = np.linspace(0.0, 2.0, 301)
    rng = np.random.default_rng(0)
    a, w = rng.uniform(0.1, 0.5, 7), rng.uniform(1, 3, 7)
    trajectory = SampledTrajectory(t=t, q=a * np.sin(w * t[:, None]), dq=a * w * np.cos(w * t[:, None]),
                                   ddq=-a * w**2 * np.sin(w * t[:, None]))
    write_execute_csv(tmp_path / "execute.csv", trajectory, np.ones(len(t)), np.zeros((len(t), 7)))
    write_joint_trajectory(tmp_path / "execute.yaml", trajectory, JOINTS)
    message = _check_same_numbers(tmp_path / "execute.csv", tmp_path / "execute.yaml")
    assert message["joint_names"] == JOINTS
    assert message["points"][-1]["time_from_start"] == {"sec": 2, "nanosec": 0}


def test_export_of_a_task_space_design_is_refused_before_solving(tmp_path, capsys):
    spec = write_spec(tmp_path, TINY_PAPER)
    assert main(["design", str(spec), "--out", str(tmp_path / "out"), "--export", "ros2"]) == 2
    assert "task-space problem: no joints" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_design_export_ros2(tmp_path):
    spec = write_spec(tmp_path, {**JOINT_SPACE, "multistart": {"starts": 1, "seed": 0}})
    out = tmp_path / "out"
    assert main(["design", str(spec), "--out", str(out), "--quiet", "--no-plots", "--export", "ros2"]) == 0
    message = _check_same_numbers(out / "execute.csv", out / "execute.yaml")
    assert message["joint_names"] == JOINTS

"""``execute.yaml``: the run of ``execute.csv`` as a ROS 2 ``trajectory_msgs/msg/JointTrajectory``.

The YAML is the message itself, in the form ``ros2 topic pub`` and ``ros2 action send_goal`` take,
so a ``joint_trajectory_controller`` runs it as it is:

    ros2 topic pub --once /joint_trajectory_controller/joint_trajectory \\
        trajectory_msgs/msg/JointTrajectory "$(cat execute.yaml)"

The header stamp is zero (start on receipt); each point holds the positions (rad), velocities
(rad/s) and accelerations (rad/s²) of one row of ``execute.csv``, with the same digits, and its
``time_from_start``; the joint names are the robot model's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from oed.model.trajectory import SampledTrajectory

#: ``oed design --export`` formats, and the file each writes.
EXPORTS = {"ros2": "execute.yaml"}


def _values(row: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.10g}" for v in row) + "]"


def joint_trajectory_yaml(trajectory: SampledTrajectory, joint_names: list[str]) -> str:
    """The YAML text of a JointTrajectory of a joint-space ``trajectory`` (t from 0 s)."""
    if not trajectory.joint_space or trajectory.q.shape[1] != len(joint_names):
        raise ValueError("a joint-space trajectory with one column per joint name")
    lines = ["# trajectory_msgs/msg/JointTrajectory written by oed design: the run of execute.csv",
             "# (approach, excitation, return). Send it with:",
             "#   ros2 topic pub --once /joint_trajectory_controller/joint_trajectory \\",
             '#       trajectory_msgs/msg/JointTrajectory "$(cat execute.yaml)"',
             "header:", "  stamp: {sec: 0, nanosec: 0}", "  frame_id: ''",
             "joint_names: [" + ", ".join(joint_names) + "]", "points:"]
    for t, q, dq, ddq in zip(trajectory.t, trajectory.q, trajectory.dq, trajectory.ddq, strict=True):
        ns = int(round(float(f"{t:.10g}") * 1e9))
        lines += [f"- positions: {_values(q)}", f"  velocities: {_values(dq)}",
                  f"  accelerations: {_values(ddq)}", "  effort: []",
                  f"  time_from_start: {{sec: {ns // 1_000_000_000}, nanosec: {ns % 1_000_000_000}}}"]
    return "\n".join(lines) + "\n"


def write_joint_trajectory(path: Path, trajectory: SampledTrajectory, joint_names: list[str]) -> None:
    """Write ``execute.yaml`` (see :func:`joint_trajectory_yaml`)."""
    Path(path).write_text(joint_trajectory_yaml(trajectory, joint_names), encoding="utf-8")


def export_writers(formats, report, problem) -> dict:
    """The writers of ``oed design --export`` FORMATS for a design report (file name → writer)."""
    writers = {}
    if "ros2" in formats:
        executed = report.executed
        if executed is None:
            from oed.errors import OedError

            raise OedError("--export ros2: a task-space design has no joints to send to a controller")
        names = list(problem.robot.bare_model.names)[1:]
        writers[EXPORTS["ros2"]] = lambda path: write_joint_trajectory(path, executed.trajectory, names)
    return writers

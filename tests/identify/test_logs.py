"""The measured-log format: round trips, the simulator against Pinocchio, and clear errors."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from oed.design.problem import DesignProblem
from oed.design.sampling import sample
from oed.errors import LogError
from oed.identify.logs import read_log, write_log
from oed.model.wrench import parameters_from_physical
from oed.simulate.measurements import simulate_log
from oed.spec import parse_spec

TRUE = parameters_from_physical(0.9, [0.01, 0.02, 0.04], np.diag([0.002, 0.003, 0.001]))

TASK = {"name": "log", "duration": 1.0, "excitation": {"kind": "segments", "segments": 3},
        "quadrature": {"nodes": 21}, "output_rate": 100}
JOINTS = {"name": "logj", "duration": 2.0, "robot": {}, "object": {"mass": 0.9},
          "excitation": {"kind": "fourier", "harmonics": 2}, "quadrature": {"nodes": 11},
          "output_rate": 50}


def _log(data, noise_free=False, seed=0):
    problem = DesignProblem(parse_spec(data, "<test>"))
    x = problem.random_start(np.random.default_rng(seed))
    trajectory = sample(problem, x, problem.spec.output_rate)
    stds = {"force_std": 1e-300, "torque_std": 1e-300} if noise_free else {}
    return problem, trajectory, simulate_log(problem, trajectory, TRUE, np.random.default_rng(seed), **stds)


@pytest.mark.parametrize("data", [TASK, JOINTS], ids=["pose", "joints"])
def test_round_trip(tmp_path, data):
    _, _, log = _log(data)
    csv_path, yaml_path = write_log(tmp_path / "run", log)
    assert csv_path.name == "run.csv" and yaml_path.exists()
    again = read_log(csv_path)
    assert again.metadata == log.metadata
    for name in ("t", "force", "torque", "q", "dq", "ddq", "position", "quaternion", "omega", "acc", "domega"):
        a, b = getattr(log, name), getattr(again, name)
        assert (a is None) == (b is None), name
        if a is not None:
            np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-12, err_msg=name)


def test_simulated_joint_wrench_matches_pinocchio():
    """Noise-free wrench = I a + v × I v of pin.Inertia, with a the frame's acceleration minus gravity."""
    problem, trajectory, log = _log(JOINTS, noise_free=True)
    model, data = problem.robot.model, problem.robot.model.createData()
    inertia = pin.Inertia.FromDynamicParameters(TRUE)
    frame_id = problem.robot.frame_id
    for k in range(0, len(trajectory.t), 7):
        q, dq, ddq = trajectory.q[k], trajectory.dq[k], trajectory.ddq[k]
        pin.forwardKinematics(model, data, q, dq, ddq)
        pin.updateFramePlacements(model, data)
        v = pin.getFrameVelocity(model, data, frame_id, pin.LOCAL)
        a = pin.getFrameAcceleration(model, data, frame_id, pin.LOCAL)
        g_local = data.oMf[frame_id].rotation.T @ model.gravity.linear
        a_minus_g = pin.Motion(a.linear - g_local, a.angular)
        expected = (inertia * a_minus_g + v.cross(inertia * v)).vector
        np.testing.assert_allclose(log.wrench[k], expected, atol=1e-9)


def test_simulated_pose_log_is_consistent():
    """Task space: gravity turns with the integrated orientation; the accelerometer is −Rᵀ g."""
    _, trajectory, log = _log(TASK, noise_free=True)
    from scipy.spatial.transform import Rotation

    rotations = Rotation.from_quat(log.quaternion[:, [1, 2, 3, 0]]).as_matrix()
    np.testing.assert_allclose(log.acc, -np.einsum("kji,j->ki", rotations, [0, 0, -9.81]), atol=1e-9)
    np.testing.assert_allclose(log.omega, trajectory.omega)
    # At the first sample (ω = ω̇ = 0 is not required): f = m (a − g) + m (S(ω̇) + S(ω)²) c.
    m, c = TRUE[0], TRUE[1:4] / TRUE[0]
    w, dw = log.omega[0], log.domega[0]
    expected_force = m * log.acc[0] + m * (np.cross(dw, c) + np.cross(w, np.cross(w, c)))
    np.testing.assert_allclose(log.force[0], expected_force, atol=1e-9)


def _write(tmp_path, csv_text, yaml_text="kinematics: pose\n"):
    (tmp_path / "bad.csv").write_text(csv_text)
    (tmp_path / "bad.yaml").write_text(yaml_text)
    return tmp_path / "bad.csv"


POSE_HEADER = "t,fx,fy,fz,tx,ty,tz,px,py,pz,qw,qx,qy,qz"
GOOD_ROW = "0,1,2,3,4,5,6,0,0,0,1,0,0,0"


@pytest.mark.parametrize("csv_text, yaml_text, pattern", [
    (f"{POSE_HEADER}\n{GOOD_ROW}\n0.1,1,2,x,4,5,6,0,0,0,1,0,0,0\n", "kinematics: pose\n",
     r"row 3, column fz: expected a number, got 'x'"),
    (f"{POSE_HEADER}\n{GOOD_ROW}\n{GOOD_ROW}\n", "kinematics: pose\n", r"row 3, column t: expected strictly increasing"),
    ("t,fx,fy,fz,tx,ty,px,py,pz,qw,qx,qy,qz\n0,1,2,3,4,5,0,0,0,1,0,0,0\n", "kinematics: pose\n",
     r"missing column\(s\) tz"),
    (f"{POSE_HEADER}\n0,1,2,3,4,5,6,0,0,0,2,0,0,0\n", "kinematics: pose\n", r"row 2, columns qw…qz: expected a unit"),
    (f"{POSE_HEADER},wx\n{GOOD_ROW},0\n", "kinematics: pose\n", r"missing column\(s\) wy, wz .*or none"),
    (f"{POSE_HEADER}\n{GOOD_ROW}\n", "kinematics: mocap\n", r"kinematics: expected joints or pose"),
    (f"{POSE_HEADER}\n{GOOD_ROW}\n", "kinematics: pose\nnoise: {force: -1}\n", r"noise\.force: expected a number > 0"),
    ("t,fx,fy,fz,tx,ty,tz,q1,q3\n0,1,2,3,4,5,6,0,0\n", "kinematics: joints\n", r"q1 … q2 without gaps"),
    (f"{POSE_HEADER}\n{GOOD_ROW},7\n", "kinematics: pose\n", r"row 2: 15 fields, expected 14"),
    (f"{POSE_HEADER}\n", "kinematics: pose\n", r"no samples after the header"),
])
def test_bad_logs_name_file_row_and_column(tmp_path, csv_text, yaml_text, pattern):
    path = _write(tmp_path, csv_text, yaml_text)
    with pytest.raises(LogError, match=pattern) as info:
        read_log(path)
    assert "bad." in str(info.value)


def test_missing_metadata_and_extra_columns(tmp_path):
    (tmp_path / "only.csv").write_text(f"{POSE_HEADER}\n{GOOD_ROW}\n")
    with pytest.raises(LogError, match=r"only\.yaml: no such file"):
        read_log(tmp_path / "only.csv")
    path = _write(tmp_path, f"{POSE_HEADER},temperature\n{GOOD_ROW},21.5\n", "kinematics: pose\noperator: x\n")
    log = read_log(path)
    assert log.force.tolist() == [[1.0, 2.0, 3.0]] and log.omega is None


def test_a_log_with_another_separator_says_so(tmp_path):
    """A semicolon-separated log (a spreadsheet's export): the header reads as one column; the error
    says which separator it looks like rather than listing every column as missing or not a number."""
    from oed.errors import LogError
    from oed.identify.logs import read_table

    path = tmp_path / "semicolon.csv"
    path.write_text("t;fx;fy;fz;tx;ty;tz\n0;1;2;3;4;5;6\n")
    with pytest.raises(LogError, match=r"row 1: one column 't;fx;fy;fz;tx;ty;tz'; expected comma-separated "
                                       r"columns \(the header looks separated by ';'\)"):
        read_table(path)
    single = tmp_path / "single.csv"  # one column and no other separator: read as it is
    single.write_text("t\n0\n1\n")
    assert read_table(single)[0] == ["t"]

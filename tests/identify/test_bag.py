"""oed import: real ROS 1 and ROS 2 (sqlite3, mcap) bags, written with rosbags' own writers, holding
logs that the simulator made; the import gives the simulated log back, and bad bags one error."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation
from support import (
    BAG_EPOCH_NS,
    BAG_KINDS,
    OBJECT_COM,
    OBJECT_INERTIA_COM,
    OBJECT_MASS,
    BagWriter,
    bag_path,
    sinusoid_motion,
)

from oed.cli import main
from oed.identify.bags import BagImport, Stamps, WrenchSign, import_bag, list_topics
from oed.identify.logs import read_log
from oed.simulate.measurements import Acquisition, Effects, GroundTruth, InjectedBias, simulate_measurements

JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
RATE = 1000.0  # the simulation's rows; each stream is published at a divisor of it
WRENCH_EVERY, POSE_EVERY, IMU_EVERY = 4, 2, 5  # 250 Hz, 500 Hz, 200 Hz
WRENCH_LATENCY_NS, JOINTS_LATENCY_NS = 3_000_000, 1_000_000  # receive time − header stamp


def _ns(t: np.ndarray) -> np.ndarray:
    return BAG_EPOCH_NS + np.round(np.asarray(t) * 1e9).astype(np.int64)


@pytest.fixture(scope="module")
def truth():
    return GroundTruth(OBJECT_MASS, tuple(OBJECT_COM), tuple(map(tuple, OBJECT_INERTIA_COM)))


@pytest.fixture(scope="module")
def joints_log(empty_robot, truth):
    """A 1 kHz joints log whose wrench updates every 4th row (250 Hz), a bias hidden in it."""
    motion = sinusoid_motion(empty_robot, seed=2, duration=1.5, rate=RATE)
    return simulate_measurements(motion, truth, np.random.default_rng(0),
                                 Effects(bias=InjectedBias((0.3, -0.2, 0.1), (0.01, 0.0, -0.02))),
                                 Acquisition(form="joints", hold=WRENCH_EVERY))


@pytest.fixture(scope="module")
def pose_log(empty_robot, truth):
    """A 1 kHz pose log with gyroscope and accelerometer."""
    motion = sinusoid_motion(empty_robot, seed=3, duration=1.5, rate=RATE)
    return simulate_measurements(motion, truth, np.random.default_rng(1), None,
                                 Acquisition(form="pose", kinematic_std=0.01))


def write_joints_bag(path, kind, log, names=None, wrench_frame="panda_hand_tcp", stamps=None):
    """The wrench at its fresh rows (250 Hz), the joints at every row (1 kHz) in another order with
    the fingers, header stamps (``stamps``, default the log's t) behind the receive times by each
    stream's latency."""
    bag = BagWriter(path, kind)
    receive = _ns(log.t)
    stamps = receive if stamps is None else stamps
    order = names or [*reversed(JOINTS), "panda_finger_joint1", "panda_finger_joint2"]
    index = [JOINTS.index(n) if n in JOINTS else None for n in order]
    for k in range(len(log.t)):
        if k % WRENCH_EVERY == 0:
            bag.add("/ft/wrench", "geometry_msgs/msg/WrenchStamped", receive[k] + WRENCH_LATENCY_NS,
                    bag.wrench(stamps[k], wrench_frame, log.wrench[k]))
        position = [log.q[k, i] if i is not None else 0.04 for i in index]
        velocity = [log.dq[k, i] if i is not None else 0.0 for i in index]
        bag.add("/joint_states", "sensor_msgs/msg/JointState", receive[k] + JOINTS_LATENCY_NS + (k % 3) * 100_000,
                bag.joint_state(stamps[k], order, position, velocity))
    return bag.close()


def _held(every: int, rows: np.ndarray) -> np.ndarray:
    """For each row index, the last index ≤ it that a stream published every ``every`` rows holds."""
    return (rows // every) * every


SENSOR_IN_MOCAP = (np.array([0.01, -0.02, 0.1]), Rotation.from_euler("xyz", [0.1, -0.2, 0.3]))
IMU_IN_SENSOR = Rotation.from_euler("xyz", [np.pi, 0.0, np.pi / 2])


def write_pose_bag(path, kind, log, source="tf"):
    """Pose (500 Hz) as /tf world → mocap (moving) with /tf_static mocap → ft_sensor, or as a
    PoseStamped of ft_sensor; the wrench at 250 Hz; the IMU at 200 Hz in imu_link (rotated from
    ft_sensor, in /tf_static)."""
    bag = BagWriter(path, kind)
    stamps = _ns(log.t)
    offset, rotation = SENSOR_IN_MOCAP
    static = [(stamps[0], "mocap", "ft_sensor", offset, np.roll(rotation.as_quat(), 1)),
              (stamps[0], "ft_sensor", "imu_link", np.zeros(3), np.roll(IMU_IN_SENSOR.as_quat(), 1))]
    bag.add("/tf_static", "tf2_msgs/msg/TFMessage", stamps[0], bag.tf(static))
    sensor = Rotation.from_quat(log.quaternion[:, [1, 2, 3, 0]])
    mocap = sensor * rotation.inv()
    mocap_position = log.position - mocap.apply(offset)
    for k in range(len(log.t)):
        if k % WRENCH_EVERY == 0:
            bag.add("/ft/wrench", "geometry_msgs/msg/WrenchStamped", stamps[k] + WRENCH_LATENCY_NS,
                    bag.wrench(stamps[k], "ft_sensor", log.wrench[k]))
        if k % POSE_EVERY == 0:
            if source == "tf":
                q = np.roll(mocap[k].as_quat(), 1)
                bag.add("/tf", "tf2_msgs/msg/TFMessage", stamps[k] + 500_000,
                        bag.tf([(stamps[k], "world", "mocap", mocap_position[k], q)]))
            else:
                bag.add("/mocap/pose", "geometry_msgs/msg/PoseStamped", stamps[k] + 500_000,
                        bag.pose(stamps[k], "world", log.position[k], log.quaternion[k]))
        if k % IMU_EVERY == 0:
            bag.add("/ft/imu", "sensor_msgs/msg/Imu", stamps[k] + 200_000,
                    bag.imu(stamps[k], "imu_link", IMU_IN_SENSOR.inv().apply(log.omega[k]),
                            IMU_IN_SENSOR.inv().apply(log.acc[k])))
    return bag.close()


def _run(capsys, *argv) -> tuple[int, str]:
    code = main(["import", *map(str, argv)])
    return code, capsys.readouterr().err


@pytest.mark.parametrize("kind", BAG_KINDS)
def test_joints_bag_gives_back_the_simulated_log(tmp_path, capsys, kind, joints_log):
    bag = write_joints_bag(bag_path(tmp_path, kind), kind, joints_log)
    out = tmp_path / "logs" / "run"
    code, err = _run(capsys, bag, "--out", out, "--wrench", "/ft/wrench", "--wrench-sign", "on-object",
                     "--joints", "/joint_states")
    assert code == 0, err
    log = read_log(out.with_suffix(".csv"))
    # rows from the first to the last wrench sample, at every joint stamp
    n = (len(joints_log.t) - 1) // WRENCH_EVERY * WRENCH_EVERY + 1
    assert len(log.t) == n
    np.testing.assert_allclose(log.t, joints_log.t[:n], atol=1e-9, rtol=0)
    for name in ("force", "torque", "q", "dq"):
        np.testing.assert_allclose(getattr(log, name), getattr(joints_log, name)[:n], rtol=1e-9, atol=1e-9,
                                   err_msg=name)
    assert log.ddq is None  # JointState carries no accelerations
    meta = yaml.safe_load(out.with_suffix(".yaml").read_text())
    assert meta["kinematics"] == "joints" and meta["robot"] == "panda"
    assert meta["sensor_frame"] == "panda_hand_tcp"
    assert meta["import"]["stamps"] == "header"
    assert meta["import"]["time_origin_ns"] == BAG_EPOCH_NS


def test_receive_stamps_carry_each_streams_latency(tmp_path, joints_log):
    bag = write_joints_bag(bag_path(tmp_path, "mcap"), "mcap", joints_log)
    settings = BagImport(wrench="/ft/wrench", wrench_sign=WrenchSign.ON_OBJECT, joints="/joint_states",
                         stamps=Stamps.RECEIVE)
    log, block = import_bag(bag, settings)
    assert block["stamps"] == "receive"
    # the first row is the first wrench's receive time (the later of the two streams' first)
    assert block["time_origin_ns"] == BAG_EPOCH_NS + WRENCH_LATENCY_NS
    fresh = np.flatnonzero(np.any(np.diff(log.force, axis=0) != 0, axis=1)) + 1
    # wrench rows are the header stamps shifted by the wrench latency, relative to the origin
    np.testing.assert_allclose(log.t[fresh[:5]], joints_log.t[WRENCH_EVERY:5 * WRENCH_EVERY + 1:WRENCH_EVERY],
                               atol=1e-9)


def test_on_sensor_sign_flips_the_wrench(tmp_path, joints_log):
    bag = write_joints_bag(bag_path(tmp_path, "ros1"), "ros1", joints_log)
    common = dict(wrench="/ft/wrench", joints="/joint_states")
    on_object, _ = import_bag(bag, BagImport(wrench_sign=WrenchSign.ON_OBJECT, **common))
    on_sensor, _ = import_bag(bag, BagImport(wrench_sign=WrenchSign.ON_SENSOR, **common))
    np.testing.assert_array_equal(on_sensor.wrench, -on_object.wrench)


def test_wrench_frame_transform_moves_the_wrench(tmp_path, joints_log):
    """A wrench published in ft_link, 5 cm along z and turned 90° about z from the sensor frame:
    --wrench-frame brings it back."""
    from oed.identify.bags import Transform

    placement = Transform.from_xyz_rpy((0.0, 0.0, 0.05, 0.0, 0.0, np.pi / 2))
    R, p = placement.rotation, placement.translation
    f_s, tau_s = joints_log.force, joints_log.torque
    f_w = f_s @ R  # rows of Rᵀ f
    tau_w = (tau_s - np.cross(p, f_s)) @ R
    moved = type(joints_log)(**{**joints_log.__dict__, "force": f_w, "torque": tau_w})
    bag = write_joints_bag(bag_path(tmp_path, "ros1"), "ros1", moved, wrench_frame="ft_link")
    log, block = import_bag(bag, BagImport(wrench="/ft/wrench", wrench_sign=WrenchSign.ON_OBJECT,
                                           joints="/joint_states", wrench_frame=placement))
    n = len(log.t)
    np.testing.assert_allclose(log.wrench, joints_log.wrench[:n], atol=1e-9)
    assert "ft_link" in block["notes"][0]


@pytest.mark.parametrize("kind", BAG_KINDS)
def test_tf_and_imu_bag_gives_back_the_simulated_log(tmp_path, capsys, kind, pose_log):
    bag = write_pose_bag(bag_path(tmp_path, kind), kind, pose_log)
    out = tmp_path / "mocap"
    code, err = _run(capsys, bag, "--out", out, "--wrench", "/ft/wrench", "--wrench-sign", "on-object",
                     "--tf", "world", "ft_sensor", "--imu", "/ft/imu")
    assert code == 0, err
    log = read_log(out.with_suffix(".csv"))
    rows = np.array([k for k in range(len(pose_log.t)) if k % POSE_EVERY == 0 or k % IMU_EVERY == 0])
    last = (len(pose_log.t) - 1) // WRENCH_EVERY * WRENCH_EVERY
    last = min(last, (len(pose_log.t) - 1) // IMU_EVERY * IMU_EVERY, (len(pose_log.t) - 1) // POSE_EVERY * POSE_EVERY)
    rows = rows[rows <= last]
    np.testing.assert_allclose(log.t, pose_log.t[rows], atol=1e-9, rtol=0)
    expected = {
        "force": pose_log.force[_held(WRENCH_EVERY, rows)], "torque": pose_log.torque[_held(WRENCH_EVERY, rows)],
        "position": pose_log.position[_held(POSE_EVERY, rows)],
        "quaternion": pose_log.quaternion[_held(POSE_EVERY, rows)],
        "omega": pose_log.omega[_held(IMU_EVERY, rows)], "acc": pose_log.acc[_held(IMU_EVERY, rows)]}
    for name, values in expected.items():
        np.testing.assert_allclose(getattr(log, name), values, rtol=1e-9, atol=1e-9, err_msg=name)
    meta = yaml.safe_load(out.with_suffix(".yaml").read_text())
    assert meta["kinematics"] == "pose"
    assert meta["import"]["topics"]["tf"] == "world → mocap → ft_sensor"
    assert any("imu_link" in note for note in meta["import"]["notes"])


def test_pose_topic(tmp_path, pose_log):
    bag = write_pose_bag(bag_path(tmp_path, "sqlite3"), "sqlite3", pose_log, source="pose")
    log, _ = import_bag(bag, BagImport(wrench="/ft/wrench", wrench_sign=WrenchSign.ON_OBJECT, pose="/mocap/pose",
                                       imu="/ft/imu", sensor_frame="ft_sensor"))
    rows = np.round(log.t * RATE).astype(int)
    np.testing.assert_allclose(log.quaternion, pose_log.quaternion[_held(POSE_EVERY, rows)], atol=1e-9)
    np.testing.assert_allclose(log.position, pose_log.position[_held(POSE_EVERY, rows)], atol=1e-9)


def test_window_and_list(tmp_path, capsys, joints_log):
    bag = write_joints_bag(bag_path(tmp_path, "mcap"), "mcap", joints_log)
    log, _ = import_bag(bag, BagImport(wrench="/ft/wrench", wrench_sign=WrenchSign.ON_OBJECT,
                                       joints="/joint_states", start=0.5, end=1.0))
    assert 0.49 <= log.t[-1] <= 0.5
    topics = {s.topic: s for s in list_topics(bag)}
    assert topics["/ft/wrench"].count == (len(joints_log.t) - 1) // WRENCH_EVERY + 1
    assert topics["/ft/wrench"].rate_hz == pytest.approx(RATE / WRENCH_EVERY, rel=1e-3)
    assert topics["/joint_states"].msgtype == "sensor_msgs/msg/JointState"
    assert main(["import", str(bag), "--list"]) == 0
    printed = capsys.readouterr().out
    assert "/ft/wrench" in printed and "geometry_msgs/WrenchStamped" in printed and "250 Hz" in printed


# --- bad bags: one error naming the file and the topic, exit 2, nothing written ----------------------

def _short_joints_log(joints_log, n=40):
    arrays = {k: (v[:n] if isinstance(v, np.ndarray) else v) for k, v in joints_log.__dict__.items()}
    return type(joints_log)(**arrays)


def _expect_error(capsys, tmp_path, bag, match, *options):
    out = tmp_path / "out" / "bad"
    options = options or ("--wrench", "/ft/wrench", "--wrench-sign", "on-object", "--joints", "/joint_states")
    code, err = _run(capsys, bag, "--out", out, *options)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("oed: error: ")
    import re

    assert re.search(match, lines[0]), lines[0]
    assert not (tmp_path / "out").exists()
    return lines[0]


@pytest.mark.parametrize("kind", BAG_KINDS)
def test_missing_topic(tmp_path, capsys, kind, joints_log):
    bag = write_joints_bag(bag_path(tmp_path, kind), kind, _short_joints_log(joints_log))
    line = _expect_error(capsys, tmp_path, bag, r"--wrench /wrench: no such topic in the bag; its topics: "
                         r"/ft/wrench \(geometry_msgs/WrenchStamped\)",
                         "--wrench", "/wrench", "--wrench-sign", "on-sensor", "--joints", "/joint_states")
    assert str(bag) in line


def test_wrong_type(tmp_path, capsys, joints_log):
    bag = write_joints_bag(bag_path(tmp_path, "ros1"), "ros1", _short_joints_log(joints_log))
    _expect_error(capsys, tmp_path, bag, r"run\.bag: --wrench /joint_states: type sensor_msgs/msg/JointState, "
                  r"expected geometry_msgs/WrenchStamped",
                  "--wrench", "/joint_states", "--wrench-sign", "on-object", "--joints", "/joint_states")


def test_unknown_joint_names(tmp_path, capsys, joints_log):
    names = [f"joint_{i}" for i in range(7)]
    bag = write_joints_bag(bag_path(tmp_path, "sqlite3"), "sqlite3", _short_joints_log(joints_log), names=names)
    _expect_error(capsys, tmp_path, bag, r"--joints /joint_states: message 1 names joints joint_0, .*the panda "
                  r"model's joints panda_joint1, .* are not among them")


def test_backwards_stamps(tmp_path, capsys, joints_log):
    short = _short_joints_log(joints_log)
    stamps = _ns(short.t)
    stamps[[8, 12]] = stamps[[12, 8]]  # the wrench's header stamps of messages 3 and 4 swapped
    bag = write_joints_bag(bag_path(tmp_path, "mcap"), "mcap", short, stamps=stamps)
    _expect_error(capsys, tmp_path, bag, r"--wrench /ft/wrench: header stamps do not increase: message 4 .* "
                  r"after message 3 .*\(try --stamps receive\)")


def test_frame_mismatch_names_both(tmp_path, capsys, joints_log):
    bag = write_joints_bag(bag_path(tmp_path, "ros1"), "ros1", _short_joints_log(joints_log), wrench_frame="ft_link")
    _expect_error(capsys, tmp_path, bag, r"the wrench is in frame 'ft_link', the sensor frame is 'panda_hand_tcp'.*"
                  r"--wrench-frame")


def test_too_short(tmp_path, capsys, joints_log):
    bag = write_joints_bag(bag_path(tmp_path, "ros1"), "ros1", _short_joints_log(joints_log))
    _expect_error(capsys, tmp_path, bag, r"--wrench /ft/wrench: 1 message\(s\) between --start 0.001 s and --end "
                  r"0.004 s, expected at least 2: the stream is too short",
                  "--wrench", "/ft/wrench", "--wrench-sign", "on-object", "--joints", "/joint_states",
                  "--start", "0.001", "--end", "0.004")


@pytest.mark.parametrize("kind", BAG_KINDS)
def test_truncated_bag(tmp_path, capsys, kind, joints_log):
    bag = write_joints_bag(bag_path(tmp_path, kind), kind, _short_joints_log(joints_log, 400))
    files = [bag] if kind == "ros1" else [p for p in bag.iterdir() if p.suffix in (".db3", ".mcap")]
    data = files[0].read_bytes()
    files[0].write_bytes(data[: len(data) // 2])
    _expect_error(capsys, tmp_path, files[0], r"(cannot read|truncated)")


def test_empty_bag_file(tmp_path, capsys):
    bag = tmp_path / "empty.bag"
    bag.write_bytes(b"")
    _expect_error(capsys, tmp_path, bag, r"empty\.bag: empty file, not a bag")


def test_sign_is_required(tmp_path, capsys, joints_log):
    bag = write_joints_bag(bag_path(tmp_path, "ros1"), "ros1", _short_joints_log(joints_log))
    _expect_error(capsys, tmp_path, bag, r"--wrench-sign: required", "--wrench", "/ft/wrench",
                  "--joints", "/joint_states")


def test_help_teaches_topics_frames_and_sign(capsys):
    with pytest.raises(SystemExit):
        main(["import", "--help"])
    text = capsys.readouterr().out
    for phrase in ("WrenchStamped", "JointState", "/tf_static", "--wrench-frame", "on-sensor", "fz ≈ −m·9.81",
                   "example:", "oed import run1.bag --out"):
        assert phrase in text, phrase


def test_import_then_diagnose_finds_the_hidden_bias(tmp_path, capsys, empty_robot, truth):
    """The three-command path: a bag of a biased sensor → oed import → oed diagnose finds the bias,
    the object, and writes franka_load.json and object.urdf."""
    import json

    motion = sinusoid_motion(empty_robot, seed=1, duration=6.0, rate=500.0)
    bias = (0.4, -0.3, 0.2, 0.02, -0.01, 0.015)
    log = simulate_measurements(motion, truth, np.random.default_rng(5), Effects(bias=InjectedBias(bias[:3], bias[3:])),
                                Acquisition(form="joints", hold=WRENCH_EVERY // 2))
    # on-sensor driver: the bag holds the negated wrench
    flipped = type(log)(**{**log.__dict__, "force": -log.force, "torque": -log.torque})
    bag = BagWriter(bag_path(tmp_path, "mcap"), "mcap")
    stamps = _ns(flipped.t)
    for k in range(len(flipped.t)):
        if k % 2 == 0:
            bag.add("/ft/wrench", "geometry_msgs/msg/WrenchStamped", stamps[k] + WRENCH_LATENCY_NS,
                    bag.wrench(stamps[k], "panda_hand_tcp", flipped.wrench[k]))
        bag.add("/joint_states", "sensor_msgs/msg/JointState", stamps[k] + JOINTS_LATENCY_NS,
                bag.joint_state(stamps[k], JOINTS, flipped.q[k], flipped.dq[k]))
    path = bag.close()
    out = tmp_path / "logs" / "run"
    assert main(["import", str(path), "--out", str(out), "--wrench", "/ft/wrench", "--wrench-sign", "on-sensor",
                 "--joints", "/joint_states"]) == 0
    report_dir = tmp_path / "diagnosis"
    assert main(["diagnose", str(out) + ".csv", "--out", str(report_dir), "--effects", "bias,delay", "--no-plots",
                 "-q"]) == 0
    capsys.readouterr()
    report = json.loads((report_dir / "report.json").read_text())
    assert [e["name"] for e in report["effects"]] == ["bias"]
    found = report["effects"][0]["parameters"]
    np.testing.assert_allclose(found["force"], bias[:3], atol=0.03)
    assert report["after"]["mass"] == pytest.approx(OBJECT_MASS, rel=0.01)
    load = json.loads((report_dir / "franka_load.json").read_text())
    assert load["flange_frame"] == "panda_link8" and len(load["F_x_Cload"]) == 3
    assert (report_dir / "object.urdf").is_file()
    assert report["imported"]["stamps"] == "header" and report["imported"]["topics"]["wrench"] == "/ft/wrench"
    assert "t is on the messages' header stamps" in (report_dir / "report.md").read_text()

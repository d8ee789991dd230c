"""What several test modules share: small specs, known motions and a known object.

Not a test module (pytest collects only ``test_*.py``); the fixtures built on these are in
``conftest.py``. Specs here are tiny on purpose: they check mechanisms, not figures.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from oed.spec import parse_spec

#: The shipped problem specs.
PROBLEMS = Path(__file__).resolve().parent.parent / "problems"

#: A non-trivial held object: 1.2 kg, COM off every axis, anisotropic inertia
#: about the COM (principal moments rotated off the sensor axes).
OBJECT_MASS = 1.2
OBJECT_COM = np.array([0.03, -0.02, 0.07])


def _object_inertia_com() -> np.ndarray:
    angle = 0.4
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array(
        [[1.0, 0.0, 0.0], [0.0, np.cos(0.3), -np.sin(0.3)], [0.0, np.sin(0.3), np.cos(0.3)]])
    return rot @ np.diag([4e-3, 7e-3, 9e-3]) @ rot.T


OBJECT_INERTIA_COM = _object_inertia_com()


TASK_SPACE = {
    "name": "tiny_task", "phase": "com", "criterion": "E", "duration": 4.0,
    "excitation": {"kind": "segments", "segments": 6, "omega_max": 1.0},
    "quadrature": {"rule": "trapezoid", "nodes": 49},
    "multistart": {"starts": 3, "seed": 3},
}

JOINT_SPACE = {
    "name": "tiny_panda", "phase": "com", "criterion": "E", "duration": 4.0,
    "robot": {"model": "panda", "sensor_frame": "panda_hand_tcp"},
    "excitation": {"kind": "fourier", "harmonics": 3, "center": "free", "center_range": 0.3},
    "limits": {"margin": 0.1, "table_height": 0.2},
    "quadrature": {"rule": "trapezoid", "nodes": 41},
    "solver": {"tol": 1e-6, "max_iter": 200},
    "multistart": {"starts": 2, "seed": 0},
    "output_rate": 200,
    # the tests of the design's other parts leave collisions to tests/collision/test_check.py, which
    # designs with the constraints on (the default) and off
    "collision": {"constrain": False},
}


def tiny_spec(base: dict, **changes):
    """``base`` with top-level ``changes``, parsed as a spec named ``<test>``."""
    data = {**base, **changes}
    return parse_spec(data, "<test>")


TINY_PAPER = {
    "name": "tiny_paper", "phase": "com", "criterion": "E", "duration": 2.0,
    "excitation": {"kind": "segments", "segments": 4, "omega_max": 1.0},
    "object": {"mass": 0.8, "com": [0.0, 0.01, 0.04], "inertia": [0.001, 0.001, 0.001]},
    "noise": {"force": 0.05, "torque": 0.005},
    "quadrature": {"rule": "trapezoid", "nodes": 41},
    "multistart": {"starts": 2, "seed": 0},
    "output_rate": 500,
}


def write_spec(tmp_path: Path, data: dict, name: str = "spec.yaml") -> Path:
    """``data`` as a YAML spec file in ``tmp_path``."""
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def random_states(model, n: int = 25, seed: int = 0):
    """``n`` random (q, dq, ddq): q uniform within the position limits, dq and ddq normal."""
    rng = np.random.default_rng(seed)
    lower, upper = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    states = []
    for _ in range(n):
        q = rng.uniform(lower, upper)
        dq = rng.normal(scale=1.5, size=model.nv)
        ddq = rng.normal(scale=3.0, size=model.nv)
        states.append((q, dq, ddq))
    return states


def sinusoid_motion(robot, seed: int = 0, duration: float = 10.0, rate: float = 250.0, amplitude: float = 0.6):
    """A Panda motion that rotates the hand briskly: q = home + A sin(2π f t + φ) per joint, exact at any t.

    A (0.5–1) × ``amplitude`` rad and f 0.15–0.6 Hz per joint, drawn from ``seed``; sampled at
    ``rate`` Hz over ``duration`` s. (The designs' random starts move too slowly to show a
    delay or a compliant mount within a short test log.)
    """
    from oed.model.robot import PANDA_HOME
    from oed.model.trajectory import SampledTrajectory
    from oed.simulate.measurements import Motion, uniform_times

    rng = np.random.default_rng(seed)
    w = 2 * np.pi * rng.uniform(0.15, 0.6, 7)
    phase = rng.uniform(0, 2 * np.pi, 7)
    A = amplitude * rng.uniform(0.5, 1.0, 7)

    def evaluate(t):
        arg = w * t[:, None] + phase
        return SampledTrajectory(t=t, q=PANDA_HOME + A * np.sin(arg), dq=A * w * np.cos(arg),
                                 ddq=-A * w**2 * np.sin(arg))

    return Motion(evaluate=evaluate, start=0.0, end=duration, times=uniform_times(0.0, duration, rate),
                  joint_space=True, robot=robot)


def sinusoidal_joints(nq: int, seed: int):
    """``joints(t, order)`` (nq,): the order-th time derivative (0–3) of q = 0.3 + A sin(2π f t + φ)
    per joint, A 0.2–0.6 rad and f 0.3–1.2 Hz drawn from ``seed``; exact, for finite-difference
    checks of rates along a smooth joint trajectory."""
    rng = np.random.default_rng(seed)
    amplitude, frequency, phase = rng.uniform(0.2, 0.6, nq), rng.uniform(0.3, 1.2, nq), rng.uniform(0, 6, nq)

    def joints(t: float, order: int) -> np.ndarray:
        w = 2 * np.pi * frequency
        return amplitude * w**order * np.sin(w * t + phase + order * np.pi / 2) + (order == 0) * 0.3

    return joints


#: Kinds of bag the tests write with rosbags' own writers: ROS 1, ROS 2 sqlite3, ROS 2 mcap.
BAG_KINDS = ("ros1", "sqlite3", "mcap")
#: An absolute clock origin for bags (2026-01-01 in ns): the stamps are far from 0, as real ones are.
BAG_EPOCH_NS = 1_767_225_600_000_000_000


class BagWriter:
    """Writes a real bag with rosbags' writers: ``kind`` in :data:`BAG_KINDS`, at ``path`` (a
    ``.bag`` file for ros1, a bag folder for ros2). Messages are given with their receive time
    and written in receive order on close.

    ``wrench``, ``joint_state``, ``pose``, ``imu``, ``tf`` build the messages (stamps int ns).
    """

    def __init__(self, path: Path, kind: str) -> None:
        from rosbags.typesys import Stores, get_typestore

        self.path, self.kind = Path(path), kind
        self.typestore = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
        if "tf2_msgs/msg/TFMessage" not in self.typestore.types:
            from rosbags.typesys import get_types_from_msg

            self.typestore.register(get_types_from_msg("geometry_msgs/TransformStamped[] transforms",
                                                       "tf2_msgs/msg/TFMessage"))
        self.pending: list[tuple[int, int, str, str, object]] = []

    def add(self, topic: str, msgtype: str, receive_ns: int, message) -> None:
        self.pending.append((int(receive_ns), len(self.pending), topic, msgtype, message))

    def _header(self, stamp_ns: int, frame: str):
        types = self.typestore.types
        stamp = types["builtin_interfaces/msg/Time"](sec=int(stamp_ns // 1_000_000_000),
                                                      nanosec=int(stamp_ns % 1_000_000_000))
        if self.kind == "ros1":
            return types["std_msgs/msg/Header"](seq=0, stamp=stamp, frame_id=frame)
        return types["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    def _vector(self, values):
        return self.typestore.types["geometry_msgs/msg/Vector3"](*(float(v) for v in values))

    def _quaternion(self, wxyz):
        w, x, y, z = (float(v) for v in wxyz)
        return self.typestore.types["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)

    def wrench(self, stamp_ns: int, frame: str, values):
        t = self.typestore.types
        return t["geometry_msgs/msg/WrenchStamped"](
            header=self._header(stamp_ns, frame),
            wrench=t["geometry_msgs/msg/Wrench"](force=self._vector(values[:3]), torque=self._vector(values[3:])))

    def joint_state(self, stamp_ns: int, names, position, velocity=()):
        t = self.typestore.types
        return t["sensor_msgs/msg/JointState"](
            header=self._header(stamp_ns, ""), name=list(names), position=np.asarray(position, dtype=float),
            velocity=np.asarray(velocity, dtype=float), effort=np.zeros(0))

    def pose(self, stamp_ns: int, frame: str, position, wxyz):
        t = self.typestore.types
        return t["geometry_msgs/msg/PoseStamped"](
            header=self._header(stamp_ns, frame),
            pose=t["geometry_msgs/msg/Pose"](position=t["geometry_msgs/msg/Point"](*(float(v) for v in position)),
                                             orientation=self._quaternion(wxyz)))

    def imu(self, stamp_ns: int, frame: str, omega, acc):
        t = self.typestore.types
        return t["sensor_msgs/msg/Imu"](
            header=self._header(stamp_ns, frame), orientation=self._quaternion((1, 0, 0, 0)),
            orientation_covariance=np.zeros(9), angular_velocity=self._vector(omega),
            angular_velocity_covariance=np.zeros(9), linear_acceleration=self._vector(acc),
            linear_acceleration_covariance=np.zeros(9))

    def tf(self, transforms):
        """A TFMessage of (stamp_ns, parent, child, translation (3,), quaternion wxyz (4,))."""
        t = self.typestore.types
        return t["tf2_msgs/msg/TFMessage"](transforms=[
            t["geometry_msgs/msg/TransformStamped"](
                header=self._header(stamp, parent), child_frame_id=child,
                transform=t["geometry_msgs/msg/Transform"](translation=self._vector(p), rotation=self._quaternion(q)))
            for stamp, parent, child, p, q in transforms])

    def close(self) -> Path:
        """Write the bag; returns the path to give ``oed import``."""
        self.pending.sort(key=lambda m: (m[0], m[1]))
        if self.kind == "ros1":
            from rosbags.rosbag1 import Writer

            writer = Writer(self.path)
            serialize = self.typestore.serialize_ros1
            kwargs: dict = {}
        else:
            from rosbags.rosbag2 import StoragePlugin, Writer

            plugin = StoragePlugin.SQLITE3 if self.kind == "sqlite3" else StoragePlugin.MCAP
            writer = Writer(self.path, version=9, storage_plugin=plugin)
            serialize = self.typestore.serialize_cdr
            kwargs = {}
        connections: dict[str, object] = {}
        with writer:
            for receive, _, topic, msgtype, message in self.pending:
                if topic not in connections:
                    connections[topic] = writer.add_connection(topic, msgtype, typestore=self.typestore, **kwargs)
                writer.write(connections[topic], receive, serialize(message, msgtype))
        return self.path


def bag_path(tmp_path: Path, kind: str, name: str = "run") -> Path:
    """Where a bag of ``kind`` goes: ``name.bag`` (ros1) or the folder ``name`` (ros2)."""
    return tmp_path / (f"{name}.bag" if kind == "ros1" else name)


def pinocchio_sensor_motion(robot, q, dq, ddq, gravity):
    """ω, ω̇ and a − g (3,) each of the sensor frame, sensor axes, at one joint state, by
    Pinocchio's own kinematics (frame velocity, acceleration and classical acceleration, LOCAL):
    an evaluation independent of oed's CasADi node function. ``robot``: an oed RobotModel."""
    import pinocchio as pin

    model, data = robot.model, robot.model.createData()
    pin.forwardKinematics(model, data, q, dq, ddq)
    pin.updateFramePlacements(model, data)
    omega = pin.getFrameVelocity(model, data, robot.frame_id, pin.LOCAL).angular
    domega = pin.getFrameAcceleration(model, data, robot.frame_id, pin.LOCAL).angular
    linear = pin.getFrameClassicalAcceleration(model, data, robot.frame_id, pin.LOCAL).linear
    return omega, domega, linear - data.oMf[robot.frame_id].rotation.T @ np.asarray(gravity)


def skew(v) -> np.ndarray:
    """S(v) (3, 3): S(v) u = v × u."""
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def linear_problem(seed: int = 0, samples: int = 600, rate: float = 100.0, sigma=None, noise=None, t0: float = 0.0,
                   bias: float = 0.0, delay_samples: float = 0.0):
    """A compact estimation problem (:class:`oed.identify.estimate.Regression`): smooth random regressors
    (M, 6, 10) of slow sines, the wrench they explain with random π, plus ``bias`` σ on every axis,
    a delay, and ``noise`` (M, 6) (white by default) times σ; the first and last 10 rows unused.
    Returns (problem, π)."""
    from oed.identify.estimate import Regression
    from oed.model.effects import Context
    from oed.model.signals import shift

    rng = np.random.default_rng(seed)
    sigma = np.r_[np.full(3, 0.1), np.full(3, 0.01)] if sigma is None else sigma
    t = t0 + np.arange(samples) / rate
    f, phase = rng.uniform(0.1, 1.5, (6, 10)), rng.uniform(0, 2 * np.pi, (6, 10))
    Y = np.sin(2 * np.pi * f[None] * (t - t0)[:, None, None] + phase[None])
    pi = rng.uniform(-1, 1, 10)
    clean = Y @ pi
    if delay_samples:
        clean = shift(clean, delay_samples)
    noise = rng.standard_normal((samples, 6)) if noise is None else noise
    wrench = clean + bias * sigma + sigma * noise
    rows = np.zeros(samples, dtype=bool)
    rows[10:-10] = True
    return Regression(Y=Y, wrench=wrench, rows=rows, ctx=Context(t, rate, float(t[0]))), pi

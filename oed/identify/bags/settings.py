"""What an import reads from a bag and how: topics, stamps, sign, frames (:class:`BagImport`)."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from oed.errors import LogError

WRENCH_TYPE = "geometry_msgs/msg/WrenchStamped"
JOINTS_TYPE = "sensor_msgs/msg/JointState"
POSE_TYPE = "geometry_msgs/msg/PoseStamped"
TF_TYPE = "tf2_msgs/msg/TFMessage"
IMU_TYPE = "sensor_msgs/msg/Imu"
TF_TOPICS = ("/tf", "/tf_static")
#: Fewest samples of a stream inside the window.
MIN_SAMPLES = 2


class WrenchSign(enum.Enum):
    """Whose force the wrench topic carries."""

    ON_OBJECT = "on-object"  # the sensor's force on the object (the log format's): at rest f = −m g_s
    ON_SENSOR = "on-sensor"  # the object's load on the sensor (most F/T drivers): at rest f = +m g_s


class Stamps(enum.Enum):
    """Which clock the rows are on."""

    HEADER = "header"  # each message's header.stamp (the sensor's or driver's clock)
    RECEIVE = "receive"  # when the recorder received it (the bag's own time stamps)


@dataclass(frozen=True)
class Transform:
    """A fixed placement of frame B in frame A: x_A = rotation · x_B + translation (m)."""

    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def from_xyz_rpy(cls, values) -> Transform:
        """From x, y, z (m), roll, pitch, yaw (rad, about the fixed x, y, z axes, as URDF)."""
        from scipy.spatial.transform import Rotation

        x, y, z, roll, pitch, yaw = (float(v) for v in values)
        return cls(Rotation.from_euler("xyz", [roll, pitch, yaw]).as_matrix(), np.array([x, y, z]))

    @classmethod
    def from_quaternion(cls, xyzw, translation) -> Transform:
        from scipy.spatial.transform import Rotation

        return cls(Rotation.from_quat(np.asarray(xyzw, dtype=float)).as_matrix(),
                   np.asarray(translation, dtype=float).reshape(3))

    def then(self, other: Transform) -> Transform:
        """This (B in A) composed with ``other`` (C in B): C in A."""
        return Transform(self.rotation @ other.rotation, self.rotation @ other.translation + self.translation)

    @property
    def is_identity(self) -> bool:
        return bool(np.allclose(self.rotation, np.eye(3), atol=1e-12) and not np.any(self.translation))


@dataclass(frozen=True)
class BagImport:
    """What to read from a bag and how.

    ``wrench``, ``joints``, ``pose``, ``imu``: topic names; ``tf``: (PARENT, CHILD). Exactly one
    of ``joints``, ``pose``, ``tf``. ``start``/``end``: s from the bag's first message, on the
    chosen stamps. ``sensor_frame``: the frame the log's wrench is in (default: panda_hand_tcp
    with joints, CHILD with tf, the wrench's frame_id with pose). ``wrench_frame``: the wrench's
    frame in the sensor frame, when they differ; ``imu_frame``: the IMU's frame in the sensor
    frame (default: found in /tf_static, or identity when the IMU's frame_id is the sensor's).
    """

    wrench: str
    wrench_sign: WrenchSign
    joints: str | None = None
    pose: str | None = None
    tf: tuple[str, str] | None = None
    imu: str | None = None
    stamps: Stamps = Stamps.HEADER
    start: float | None = None
    end: float | None = None
    robot: str = "panda"
    sensor_frame: str | None = None
    wrench_frame: Transform | None = None
    imu_frame: Transform | None = None
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)

    def __post_init__(self) -> None:
        sources = [name for name, value in (("--joints", self.joints), ("--pose", self.pose),
                                            ("--tf", self.tf)) if value is not None]
        if len(sources) != 1:
            raise LogError("the motion: give one of --joints TOPIC, --pose TOPIC or --tf PARENT CHILD"
                           + (f", not {' and '.join(sources)}" if sources else ""))
        if self.imu is not None and self.joints is not None:
            raise LogError("--imu: applies to a pose log (--pose or --tf); with --joints the joints give "
                           "the motion")
        if self.start is not None and self.end is not None and self.end <= self.start:
            raise LogError(f"--end {self.end:g}: expected after --start {self.start:g}")

    @property
    def kinematics(self) -> str:
        return "joints" if self.joints is not None else "pose"


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a bag: its type, message count, rate (Hz) and span (s from the bag's start)."""

    topic: str
    msgtype: str
    count: int
    rate_hz: float | None
    first_s: float | None
    last_s: float | None

"""ROS bags to measured logs: ROS 1 ``.bag``, ROS 2 ``.db3`` and ``.mcap`` (a file or a bag folder).

Read through ``rosbags`` (pure Python, no ROS installation). The user names the topics; each
stream's samples are taken at their header stamps (or their receive times) and the log's rows
are the union of the streams' stamps over the span where every stream has begun and none has
ended, each stream held between its own samples (zero-order hold), as ``docs/log-format.md``
allows. Time in the log is relative to its first row; the YAML's ``import`` block records the
absolute origin, the stamps used, the topics and the frames.

Conventions of the bag → the log's:

- the wrench: ``geometry_msgs/WrenchStamped`` in its ``header.frame_id``; that frame must be the
  sensor frame unless a fixed transform (the wrench frame in the sensor frame) is given; the
  sign is a required choice (:class:`WrenchSign`), the log's is the force on the object;
- joints: ``sensor_msgs/JointState`` mapped to the robot model's joints by name;
- pose: ``geometry_msgs/PoseStamped`` of the sensor frame, or the chain PARENT → CHILD of
  ``/tf`` and ``/tf_static`` (one moving transform at most, the rest static);
- IMU: ``sensor_msgs/Imu`` (REP 145: the accelerometer reads a − g), rotated from its frame to
  the sensor frame by a fixed transform given or found in ``/tf_static``.

Every bad input raises one :class:`~oed.errors.LogError` naming the bag and the topic.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from oed.errors import LogError
from oed.identify.logs import LogMetadata, MeasuredLog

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


@dataclass
class _Stream:
    """One stream's samples: stamps (n,) int ns, values (n, k)."""

    topic: str
    stamps: np.ndarray
    values: np.ndarray


def _open(path: Path):
    """An opened AnyReader of ``path``, errors as LogError naming the file."""
    from rosbags.highlevel import AnyReader

    if not path.exists():
        raise LogError(f"{path}: no such file or folder")
    if path.is_file() and path.suffix not in (".bag", ".db3", ".mcap"):
        raise LogError(f"{path}: expected a ROS 1 .bag, a ROS 2 .db3 or .mcap file, or a ROS 2 bag folder")
    if path.is_file() and path.stat().st_size == 0:
        raise LogError(f"{path}: empty file, not a bag")
    try:
        reader = AnyReader([path])
        reader.open()
    except Exception as exc:  # rosbags raises many kinds on a damaged file; all mean "unreadable"
        raise LogError(f"{path}: cannot read the bag ({_reason(exc)}); "
                       "is it truncated or not a bag?") from None
    return reader


def _reason(exc: Exception) -> str:
    text = " ".join(str(a) for a in exc.args) or type(exc).__name__
    return text if len(text) < 200 else text[:200] + "…"


def list_topics(path: str | Path) -> list[TopicSummary]:
    """Each topic of the bag with its type, count, rate and span (receive times)."""
    path = Path(path)
    reader = _open(path)
    try:
        origin = reader.start_time
        times: dict[str, list[int]] = {name: [] for name in reader.topics}
        try:
            for connection, stamp, _ in reader.messages():
                times[connection.topic].append(stamp)
        except Exception as exc:
            raise LogError(f"{path}: cannot read the messages ({_reason(exc)}); "
                           "is the bag truncated?") from None
        out = []
        for name, info in sorted(reader.topics.items()):
            t = np.asarray(times[name], dtype=np.int64)
            span = (t[-1] - t[0]) / 1e9 if len(t) else None
            out.append(TopicSummary(
                topic=name, msgtype=info.msgtype or "(several types)", count=len(t),
                rate_hz=(len(t) - 1) / span if span else None,
                first_s=(t[0] - origin) / 1e9 if len(t) else None,
                last_s=(t[-1] - origin) / 1e9 if len(t) else None))
        return out
    finally:
        reader.close()


def format_topics(path: str | Path, topics: Iterable[TopicSummary]) -> str:
    """The table ``oed import --list`` prints."""
    rows = [("topic", "type", "count", "rate", "span")]
    for s in topics:
        rate = "-" if s.rate_hz is None else f"{s.rate_hz:.4g} Hz"
        span = "-" if s.first_s is None else f"{s.first_s:.3f} … {s.last_s:.3f} s"
        rows.append((s.topic, s.msgtype.replace("/msg/", "/"), str(s.count), rate, span))
    widths = [max(len(r[i]) for r in rows) for i in range(5)]
    lines = [f"{path}: {len(rows) - 1} topics (span: receive times, from the bag's first message)"]
    lines += ["  " + "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    return "\n".join(lines)


def _stamp(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def import_bag(path: str | Path, settings: BagImport) -> tuple[MeasuredLog, dict]:
    """The measured log of ``settings``' topics, and the ``import`` block of its YAML.

    Raises :class:`LogError` naming the bag and the topic for a missing topic, a wrong type,
    an unreadable (empty, truncated) bag, joint names the model lacks, stamps that do not
    increase, a frame mismatch, or a stream too short in the window.
    """
    path = Path(path)
    s = settings
    joint_names = _model_joints(s) if s.joints is not None else None
    reader = _open(path)
    try:
        topics = reader.topics
        wanted = {s.wrench: ("--wrench", WRENCH_TYPE)}
        if s.joints is not None:
            wanted[s.joints] = ("--joints", JOINTS_TYPE)
        if s.pose is not None:
            wanted[s.pose] = ("--pose", POSE_TYPE)
        if s.imu is not None:
            wanted[s.imu] = ("--imu", IMU_TYPE)
        named = [(o, t, m) for o, t, m in (("--wrench", s.wrench, WRENCH_TYPE),
                                            ("--joints", s.joints, JOINTS_TYPE),
                                            ("--pose", s.pose, POSE_TYPE), ("--imu", s.imu, IMU_TYPE)) if t]
        for option, topic, msgtype in named:
            _check_topic(path, topics, topic, option, msgtype)
        if len(wanted) < len(named):
            raise LogError(f"{path}: one topic named for two streams ({', '.join(sorted(wanted))})")
        tf_topics = [t for t in TF_TOPICS if t in topics and topics[t].msgtype == TF_TYPE]
        if s.tf is not None and "/tf" not in tf_topics:
            _check_topic(path, topics, "/tf", "--tf", TF_TYPE)
        needs_static = s.imu is not None and s.imu_frame is None
        read_tf = s.tf is not None or needs_static
        connections = [c for c in reader.connections
                       if c.topic in wanted or (read_tf and c.topic in tf_topics)]
        raw = _read(path, reader, connections, s)
        origin = reader.start_time
    finally:
        reader.close()
    return _assemble(path, s, raw, origin, joint_names)


def _model_joints(s: BagImport) -> list[str]:
    """The names of the robot model's actuated joints, in its order; the sensor frame checked."""
    from oed.errors import ModelError
    from oed.model.robot import load_model

    try:
        model = load_model(s.robot)
    except ModelError as exc:
        raise LogError(f"--robot: {exc}") from None
    frame = s.sensor_frame or LogMetadata("joints").sensor_frame
    if not model.existFrame(frame):
        from oed.model.robot import closest_frames

        raise LogError(f"--sensor-frame: the {s.robot} model has no frame named {frame!r}"
                       f"{closest_frames(model, frame)}")
    return list(model.names)[1:]


def _check_topic(path: Path, topics: dict, topic: str, option: str, msgtype: str) -> None:
    if topic not in topics:
        present = ", ".join(f"{t} ({(i.msgtype or '?').replace('/msg/', '/')})"
                            for t, i in sorted(topics.items())[:12]) or "none"
        raise LogError(f"{path}: {option} {topic}: no such topic in the bag; its topics: {present}")
    got = topics[topic].msgtype
    if got != msgtype:
        raise LogError(f"{path}: {option} {topic}: type {got}, expected {msgtype.replace('/msg/', '/')}")
    if topics[topic].msgcount == 0:
        raise LogError(f"{path}: {option} {topic}: no messages")


@dataclass
class _Raw:
    """Per-stream lists as read (stamps int ns on the chosen clock)."""

    wrench: list = field(default_factory=list)
    wrench_frames: set = field(default_factory=set)
    joints: list = field(default_factory=list)
    joint_order: dict = field(default_factory=dict)  # names tuple → indices of the model joints, or None
    pose: list = field(default_factory=list)
    pose_frames: set = field(default_factory=set)
    imu: list = field(default_factory=list)
    imu_frames: set = field(default_factory=set)
    edges: dict = field(default_factory=dict)  # (parent, child) → list of (stamp, Transform)
    static: dict = field(default_factory=dict)  # child → (parent, Transform) from /tf_static
    joint_names: list | None = None


def _read(path: Path, reader, connections, s: BagImport) -> _Raw:
    """Every message of the connections, deserialised into the per-stream lists."""
    raw = _Raw()
    receive = s.stamps is Stamps.RECEIVE
    deserialize = reader.deserialize
    topic = None
    try:
        for connection, received, data in reader.messages(connections=connections):
            topic = connection.topic
            msg = deserialize(data, connection.msgtype)
            if topic in TF_TOPICS:
                static = topic == "/tf_static"
                for tf in msg.transforms:
                    parent, child = tf.header.frame_id.lstrip("/"), tf.child_frame_id.lstrip("/")
                    r, p = tf.transform.rotation, tf.transform.translation
                    placement = Transform.from_quaternion((r.x, r.y, r.z, r.w), (p.x, p.y, p.z))
                    if static:
                        raw.static[child] = (parent, placement)
                    else:
                        raw.edges.setdefault((parent, child), []).append(
                            (received if receive else _stamp(tf.header), placement))
                continue
            stamp = received if receive else _stamp(msg.header)
            if topic == s.wrench:
                f, t = msg.wrench.force, msg.wrench.torque
                raw.wrench.append((stamp, f.x, f.y, f.z, t.x, t.y, t.z))
                raw.wrench_frames.add(msg.header.frame_id.lstrip("/"))
            elif topic == s.joints:
                raw.joints.append((stamp, msg.name, msg.position, msg.velocity))
            elif topic == s.pose:
                p, r = msg.pose.position, msg.pose.orientation
                raw.pose.append((stamp, p.x, p.y, p.z, r.w, r.x, r.y, r.z))
                raw.pose_frames.add(msg.header.frame_id.lstrip("/"))
            elif topic == s.imu:
                w, a = msg.angular_velocity, msg.linear_acceleration
                raw.imu.append((stamp, w.x, w.y, w.z, a.x, a.y, a.z))
                raw.imu_frames.add(msg.header.frame_id.lstrip("/"))
    except LogError:
        raise
    except Exception as exc:
        raise LogError(f"{path}: topic {topic}: cannot read its messages ({_reason(exc)}); "
                       "is the bag truncated?") from None
    return raw


def _table(rows: list) -> tuple[np.ndarray, np.ndarray]:
    stamps = np.fromiter((r[0] for r in rows), dtype=np.int64, count=len(rows))
    values = np.array([r[1:] for r in rows], dtype=float).reshape(len(rows), -1)
    return stamps, values


def _joint_table(path: Path, s: BagImport, rows: list,
                 model_joints: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(stamps, [q (7), dq (7) or nan]) of JointState messages, mapped by name."""
    orders: dict[tuple, np.ndarray] = {}
    n = len(model_joints)
    stamps = np.empty(len(rows), dtype=np.int64)
    values = np.full((len(rows), 2 * n), np.nan)
    for k, (stamp, names, position, velocity) in enumerate(rows):
        key = tuple(names)
        order = orders.get(key)
        if order is None:
            missing = [j for j in model_joints if j not in key]
            if missing:
                raise LogError(f"{path}: --joints {s.joints}: message {k + 1} names joints "
                               f"{', '.join(key) or '(none)'}, but the {s.robot} model's joints "
                               f"{', '.join(missing)} are not among them")
            order = orders[key] = np.array([key.index(j) for j in model_joints])
        position = np.asarray(position, dtype=float)
        if len(position) != len(key):
            raise LogError(f"{path}: --joints {s.joints}: message {k + 1} has {len(key)} names and "
                           f"{len(position)} positions")
        stamps[k] = stamp
        values[k, :n] = position[order]
        velocity = np.asarray(velocity, dtype=float)
        if len(velocity) == len(key):
            values[k, n:] = velocity[order]
    return stamps, values


def _check_increasing(path: Path, option: str, topic: str, stamps: np.ndarray, s: BagImport) -> None:
    steps = np.diff(stamps)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0)) + 1
        clock = "header stamps" if s.stamps is Stamps.HEADER else "receive times"
        raise LogError(f"{path}: {option} {topic}: {clock} do not increase: message {k + 1} at "
                       f"{stamps[k] / 1e9:.9f} s after message {k} at {stamps[k - 1] / 1e9:.9f} s"
                       + (" (try --stamps receive)" if s.stamps is Stamps.HEADER else ""))


def _tf_chain(path: Path, raw: _Raw, parent: str, child: str) -> tuple[_Stream, str]:
    """The pose of CHILD in PARENT along /tf (one moving edge) and /tf_static: a stream of
    [p (3), q (4, w first)] at the moving edge's stamps, and a note of the chain."""
    tree = {c: (p, None) for c, p in (((c, v[0]) for c, v in raw.static.items()))}
    for (p, c) in raw.edges:
        tree[c] = (p, (p, c))
    chain, frame = [], child
    while frame != parent:
        if frame not in tree:
            known = ", ".join(sorted({f"{p}→{c}" for (p, c) in raw.edges})[:8]) or "none"
            raise LogError(f"{path}: --tf {parent} {child}: no chain of /tf and /tf_static transforms leads "
                           f"from {parent} to {child} (stuck at {frame}); moving transforms in /tf: {known}")
        up, edge = tree[frame]
        chain.append((frame, edge))
        frame = up
        if len(chain) > 64:
            raise LogError(f"{path}: --tf {parent} {child}: the transforms form a loop")
    chain.reverse()  # parent → child order
    moving = [edge for _, edge in chain if edge is not None]
    if len(moving) != 1:
        raise LogError(f"{path}: --tf {parent} {child}: the chain has {len(moving)} moving transforms in /tf"
                       + (f" ({', '.join(f'{p}→{c}' for p, c in moving)})" if moving else "")
                       + "; expected exactly one (the rest static): name the moving pair directly")
    samples = raw.edges[moving[0]]
    before, after = Transform(), Transform()
    seen_moving = False
    for frame, edge in chain:
        if edge is not None:
            seen_moving = True
        elif seen_moving:
            after = after.then(raw.static[frame][1])
        else:
            before = before.then(raw.static[frame][1])
    from scipy.spatial.transform import Rotation

    stamps = np.array([stamp for stamp, _ in samples], dtype=np.int64)
    rotation = np.array([tf.rotation for _, tf in samples])
    translation = np.array([tf.translation for _, tf in samples])
    rotation_total = before.rotation @ rotation @ after.rotation
    position = (before.translation + np.einsum("ij,njk,k->ni", before.rotation, rotation, after.translation)
                + translation @ before.rotation.T)
    quaternion = Rotation.from_matrix(rotation_total).as_quat()[:, [3, 0, 1, 2]]
    quaternion *= np.where(quaternion[:, :1] < 0, -1.0, 1.0)
    names = [parent] + [frame for frame, _ in chain]
    return _Stream("/tf", stamps, np.hstack([position, quaternion])), " → ".join(names)


def _static_placement(raw: _Raw, parent: str, child: str) -> Transform | None:
    """CHILD in PARENT from /tf_static alone, or None."""
    chain, frame = Transform(), child
    steps = []
    while frame != parent:
        if frame not in raw.static or len(steps) > 64:
            return None
        up, placement = raw.static[frame]
        steps.append(placement)
        frame = up
    for placement in reversed(steps):
        chain = chain.then(placement)
    return chain


def _window(path: Path, option: str, stream: _Stream, s: BagImport, origin: int) -> _Stream:
    keep = np.ones(len(stream.stamps), dtype=bool)
    if s.start is not None:
        keep &= stream.stamps >= origin + round(s.start * 1e9)
    if s.end is not None:
        keep &= stream.stamps <= origin + round(s.end * 1e9)
    if keep.sum() < MIN_SAMPLES:
        window = ""
        if s.start is not None or s.end is not None:
            window = (f" between --start {s.start if s.start is not None else 0:g} s and --end "
                      f"{s.end if s.end is not None else math.inf:g} s")
        raise LogError(f"{path}: {option} {stream.topic}: {int(keep.sum())} message(s){window}, "
                       f"expected at least {MIN_SAMPLES}: the stream is too short")
    return _Stream(stream.topic, stream.stamps[keep], stream.values[keep])


def _assemble(path: Path, s: BagImport, raw: _Raw, origin: int,
              model_joints: list[str] | None) -> tuple[MeasuredLog, dict]:
    notes: list[str] = []
    streams: dict[str, tuple[str, _Stream]] = {}
    if not raw.wrench:
        raise LogError(f"{path}: --wrench {s.wrench}: no messages")
    streams["wrench"] = ("--wrench", _Stream(s.wrench, *_table(raw.wrench)))
    chain = None
    if s.joints is not None:
        streams["joints"] = ("--joints", _Stream(s.joints, *_joint_table(path, s, raw.joints, model_joints)))
        sensor_frame = s.sensor_frame or LogMetadata("joints").sensor_frame
    elif s.pose is not None:
        streams["pose"] = ("--pose", _Stream(s.pose, *_table(raw.pose)))
        sensor_frame = s.sensor_frame or next(iter(raw.wrench_frames))
        if s.sensor_frame is None:
            notes.append(f"the pose topic {s.pose} is taken as the pose of the wrench's frame {sensor_frame}")
    else:
        parent, child = s.tf
        if s.sensor_frame is not None and s.sensor_frame != child:
            raise LogError(f"--tf {parent} {child}: CHILD must be the sensor frame {s.sensor_frame} "
                           "(the frame whose pose the log holds)")
        stream, chain = _tf_chain(path, raw, parent, child)
        streams["pose"] = ("--tf", stream)
        sensor_frame = child
    if s.imu is not None:
        streams["imu"] = ("--imu", _Stream(s.imu, *_table(raw.imu)))
    for option, stream in streams.values():
        _check_increasing(path, option, stream.topic, stream.stamps, s)

    # frames
    wrench_frame = _single(path, "--wrench", s.wrench, raw.wrench_frames)
    wrench_values = streams["wrench"][1].values
    if s.wrench_sign is WrenchSign.ON_SENSOR:
        wrench_values = -wrench_values
    if s.wrench_frame is not None:
        R, p = s.wrench_frame.rotation, s.wrench_frame.translation
        force = wrench_values[:, :3] @ R.T
        torque = wrench_values[:, 3:] @ R.T + np.cross(p, force)
        wrench_values = np.hstack([force, torque])
        notes.append(f"the wrench was moved from its frame {wrench_frame or '(empty frame_id)'} to the "
                     f"sensor frame {sensor_frame} by the --wrench-frame transform")
    elif wrench_frame != sensor_frame:
        raise LogError(f"{path}: --wrench {s.wrench}: the wrench is in frame "
                       f"{wrench_frame or '(empty frame_id)'!r}, the sensor frame is {sensor_frame!r}; give "
                       f"--sensor-frame {wrench_frame or 'FRAME'} if they are the same frame, or "
                       "--wrench-frame x,y,z,roll,pitch,yaw (the wrench's frame in the sensor frame) "
                       "to move it")
    streams["wrench"] = ("--wrench", _Stream(s.wrench, streams["wrench"][1].stamps, wrench_values))
    imu_note = None
    if s.imu is not None:
        imu_frame = _single(path, "--imu", s.imu, raw.imu_frames)
        placement = s.imu_frame
        if placement is None:
            placement = (Transform() if imu_frame == sensor_frame
                         else _static_placement(raw, sensor_frame, imu_frame))
            if placement is None:
                raise LogError(f"{path}: --imu {s.imu}: the IMU is in frame {imu_frame!r}, the sensor "
                               f"frame is {sensor_frame!r}, and /tf_static has no chain between them; give "
                               "--imu-frame x,y,z,roll,pitch,yaw (the IMU's frame in the sensor frame)")
        if not placement.is_identity:
            R = placement.rotation
            values = streams["imu"][1].values
            streams["imu"] = ("--imu", _Stream(s.imu, streams["imu"][1].stamps,
                                               np.hstack([values[:, :3] @ R.T, values[:, 3:] @ R.T])))
            imu_note = f"the IMU was rotated from its frame {imu_frame} to the sensor frame {sensor_frame}"
            offset = float(np.linalg.norm(placement.translation))
            if offset > 1e-3:
                imu_note += (f"; its accelerometer is {offset * 1000:.3g} mm from the sensor origin and is "
                             "taken as at the origin (the ω×(ω×r) + ω̇×r terms are not corrected)")
            notes.append(imu_note)

    windowed = {name: _window(path, option, stream, s, origin) for name, (option, stream) in streams.items()}
    first = max(w.stamps[0] for w in windowed.values())
    last = min(w.stamps[-1] for w in windowed.values())
    if last <= first:
        spans = "; ".join(f"{streams[n][0]} {w.topic} {w.stamps[0] / 1e9:.3f} … {w.stamps[-1] / 1e9:.3f} s"
                          for n, w in windowed.items())
        raise LogError(f"{path}: the streams do not overlap in time ({spans}); are their clocks the same? "
                       + ("try --stamps receive" if s.stamps is Stamps.HEADER else ""))
    times = np.unique(np.concatenate([w.stamps[(w.stamps >= first) & (w.stamps <= last)]
                                      for w in windowed.values()]))
    if len(times) < MIN_SAMPLES:
        raise LogError(f"{path}: only {len(times)} row(s) where every stream has samples: too short")

    def held(name: str) -> np.ndarray:
        w = windowed[name]
        return w.values[np.searchsorted(w.stamps, times, side="right") - 1]

    t = (times - times[0]) / 1e9
    wrench = held("wrench")
    columns: dict[str, np.ndarray | None] = {}
    if s.joints is not None:
        joints = held("joints")
        n = len(model_joints)
        velocity = joints[:, n:]
        columns["q"] = joints[:, :n]
        columns["dq"] = velocity if np.isfinite(velocity).all() else None
        if columns["dq"] is None:
            notes.append(f"{s.joints} carries no velocities in some messages: "
                         "dq is left to oed to differentiate")
        metadata = LogMetadata("joints", s.robot, sensor_frame, tuple(s.gravity))
    else:
        pose = held("pose")
        quaternion = pose[:, 3:]
        norms = np.linalg.norm(quaternion, axis=1)
        if np.any(np.abs(norms - 1) > 1e-3):
            k = int(np.argmax(np.abs(norms - 1) > 1e-3))
            option, stream = streams["pose"]
            raise LogError(f"{path}: {option} {stream.topic}: orientation at {times[k] / 1e9:.6f} s is "
                           f"not a unit quaternion (norm {norms[k]:.6g})")
        columns["position"] = pose[:, :3]
        columns["quaternion"] = quaternion / norms[:, None]
        if s.imu is not None:
            imu = held("imu")
            columns["omega"], columns["acc"] = imu[:, :3], imu[:, 3:]
        metadata = LogMetadata("pose", gravity=tuple(s.gravity))
    log = MeasuredLog(t=t, force=wrench[:, :3], torque=wrench[:, 3:], metadata=metadata, source=str(path),
                      **columns)
    topics = {"wrench": s.wrench}
    if s.joints is not None:
        topics["joints"] = s.joints
    if s.pose is not None:
        topics["pose"] = s.pose
    if s.tf is not None:
        topics["tf"] = chain
    if s.imu is not None:
        topics["imu"] = s.imu
    block = {
        "bag": str(path),
        "stamps": s.stamps.value,
        "time_origin_ns": int(times[0]),
        "topics": topics,
        "samples": {name: int(len(w.stamps)) for name, w in windowed.items()},
        "wrench_sign": s.wrench_sign.value,
        "wrench_frame": wrench_frame,
        "sensor_frame": sensor_frame,
        "notes": notes,
    }
    return log, block


def _single(path: Path, option: str, topic: str, frames: set) -> str:
    if len(frames) > 1:
        raise LogError(f"{path}: {option} {topic}: messages in several frames ({', '.join(sorted(frames))}); "
                       "expected one")
    return next(iter(frames))

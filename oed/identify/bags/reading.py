"""Reading a bag's streams through rosbags: topics, stamps, joint states, the /tf chain."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from oed.errors import LogError
from oed.identify.bags.settings import TF_TOPICS, BagImport, Stamps, TopicSummary, Transform
from oed.identify.logs import LogMetadata


@dataclass
class Stream:
    """One stream's samples: stamps (n,) int ns, values (n, k)."""

    topic: str
    stamps: np.ndarray
    values: np.ndarray


def open_bag(path: Path):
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
    reader = open_bag(path)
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


def robot_joint_names(s: BagImport) -> list[str]:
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


def check_topic(path: Path, topics: dict, topic: str, option: str, msgtype: str) -> None:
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
class Raw:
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


def read_messages(path: Path, reader, connections, s: BagImport) -> Raw:
    """Every message of the connections, deserialised into the per-stream lists."""
    raw = Raw()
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


def stamped_table(rows: list) -> tuple[np.ndarray, np.ndarray]:
    stamps = np.fromiter((r[0] for r in rows), dtype=np.int64, count=len(rows))
    values = np.array([r[1:] for r in rows], dtype=float).reshape(len(rows), -1)
    return stamps, values


def joint_table(path: Path, s: BagImport, rows: list,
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


def check_increasing(path: Path, option: str, topic: str, stamps: np.ndarray, s: BagImport) -> None:
    steps = np.diff(stamps)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0)) + 1
        clock = "header stamps" if s.stamps is Stamps.HEADER else "receive times"
        raise LogError(f"{path}: {option} {topic}: {clock} do not increase: message {k + 1} at "
                       f"{stamps[k] / 1e9:.9f} s after message {k} at {stamps[k - 1] / 1e9:.9f} s"
                       + (" (try --stamps receive)" if s.stamps is Stamps.HEADER else ""))


def tf_chain(path: Path, raw: Raw, parent: str, child: str) -> tuple[Stream, str]:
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
    return Stream("/tf", stamps, np.hstack([position, quaternion])), " → ".join(names)


def static_placement(raw: Raw, parent: str, child: str) -> Transform | None:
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

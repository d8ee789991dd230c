"""A bag's streams to one measured log: rows at the union of stamps, each stream held."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from oed.errors import LogError
from oed.identify.bags.reading import (
    Raw,
    Stream,
    check_increasing,
    check_topic,
    joint_table,
    open_bag,
    read_messages,
    robot_joint_names,
    stamped_table,
    static_placement,
    tf_chain,
)
from oed.identify.bags.settings import (
    IMU_TYPE,
    JOINTS_TYPE,
    MIN_SAMPLES,
    POSE_TYPE,
    TF_TOPICS,
    TF_TYPE,
    WRENCH_TYPE,
    BagImport,
    Stamps,
    Transform,
    WrenchSign,
)
from oed.identify.logs import LogMetadata, MeasuredLog


def import_bag(path: str | Path, settings: BagImport) -> tuple[MeasuredLog, dict]:
    """The measured log of ``settings``' topics, and the ``import`` block of its YAML.

    Raises :class:`LogError` naming the bag and the topic for a missing topic, a wrong type,
    an unreadable (empty, truncated) bag, joint names the model lacks, stamps that do not
    increase, a frame mismatch, or a stream too short in the window.
    """
    path = Path(path)
    s = settings
    joint_names = robot_joint_names(s) if s.joints is not None else None
    reader = open_bag(path)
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
            check_topic(path, topics, topic, option, msgtype)
        if len(wanted) < len(named):
            raise LogError(f"{path}: one topic named for two streams ({', '.join(sorted(wanted))})")
        tf_topics = [t for t in TF_TOPICS if t in topics and topics[t].msgtype == TF_TYPE]
        if s.tf is not None and "/tf" not in tf_topics:
            check_topic(path, topics, "/tf", "--tf", TF_TYPE)
        needs_static = s.imu is not None and s.imu_frame is None
        read_tf = s.tf is not None or needs_static
        connections = [c for c in reader.connections
                       if c.topic in wanted or (read_tf and c.topic in tf_topics)]
        raw = read_messages(path, reader, connections, s)
        origin = reader.start_time
    finally:
        reader.close()
    return _assemble(path, s, raw, origin, joint_names)


def _window(path: Path, option: str, stream: Stream, s: BagImport, origin: int) -> Stream:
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
    return Stream(stream.topic, stream.stamps[keep], stream.values[keep])


def _assemble(path: Path, s: BagImport, raw: Raw, origin: int,
              model_joints: list[str] | None) -> tuple[MeasuredLog, dict]:
    notes: list[str] = []
    streams: dict[str, tuple[str, Stream]] = {}
    if not raw.wrench:
        raise LogError(f"{path}: --wrench {s.wrench}: no messages")
    streams["wrench"] = ("--wrench", Stream(s.wrench, *stamped_table(raw.wrench)))
    chain = None
    if s.joints is not None:
        streams["joints"] = ("--joints", Stream(s.joints, *joint_table(path, s, raw.joints, model_joints)))
        sensor_frame = s.sensor_frame or LogMetadata("joints").sensor_frame
    elif s.pose is not None:
        streams["pose"] = ("--pose", Stream(s.pose, *stamped_table(raw.pose)))
        sensor_frame = s.sensor_frame or next(iter(raw.wrench_frames))
        if s.sensor_frame is None:
            notes.append(f"the pose topic {s.pose} is taken as the pose of the wrench's frame {sensor_frame}")
    else:
        parent, child = s.tf
        if s.sensor_frame is not None and s.sensor_frame != child:
            raise LogError(f"--tf {parent} {child}: CHILD must be the sensor frame {s.sensor_frame} "
                           "(the frame whose pose the log holds)")
        stream, chain = tf_chain(path, raw, parent, child)
        streams["pose"] = ("--tf", stream)
        sensor_frame = child
    if s.imu is not None:
        streams["imu"] = ("--imu", Stream(s.imu, *stamped_table(raw.imu)))
    for option, stream in streams.values():
        check_increasing(path, option, stream.topic, stream.stamps, s)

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
    streams["wrench"] = ("--wrench", Stream(s.wrench, streams["wrench"][1].stamps, wrench_values))
    imu_note = None
    if s.imu is not None:
        imu_frame = _single(path, "--imu", s.imu, raw.imu_frames)
        placement = s.imu_frame
        if placement is None:
            placement = (Transform() if imu_frame == sensor_frame
                         else static_placement(raw, sensor_frame, imu_frame))
            if placement is None:
                raise LogError(f"{path}: --imu {s.imu}: the IMU is in frame {imu_frame!r}, the sensor "
                               f"frame is {sensor_frame!r}, and /tf_static has no chain between them; give "
                               "--imu-frame x,y,z,roll,pitch,yaw (the IMU's frame in the sensor frame)")
        if not placement.is_identity:
            R = placement.rotation
            values = streams["imu"][1].values
            streams["imu"] = ("--imu", Stream(s.imu, streams["imu"][1].stamps,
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

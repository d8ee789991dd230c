"""Benchmark of `oed import`: a 60 s bag with a 1 kHz wrench and 1 kHz joints, beside reading the
same data from the measured log's CSV.

Writes a ROS 1 .bag and a ROS 2 .mcap and .db3 (rosbags' writers; not timed) of a WrenchStamped
and a JointState stream at 1 kHz each over 60 s, the joints' stamps half a period after the
wrench's (so the log has 120 000 rows, the union of the stamps). Times `oed import` (read,
deserialise, hold, write NAME.csv + NAME.yaml) of each, and `read_log` of the CSV it wrote; prints
the import time against the target (< 10 s on 2 cores) and against the CSV read, as ratios.

    python benchmarks/import_bag.py [--duration S] [--rate HZ]
"""

from __future__ import annotations

import argparse
import datetime
import tempfile
import time
from pathlib import Path

import numpy as np
from _machine import machine, version

from oed.identify.bags import BagImport, WrenchSign, import_bag
from oed.identify.logs import read_log, write_log

TARGET_S = 10.0
JOINTS = [f"panda_joint{i}" for i in range(1, 8)]


def write_bag(path: Path, kind: str, duration: float, rate: float) -> Path:
    """The bag: wrench and joints at ``rate`` Hz, sinusoids, real-looking absolute stamps."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.ROS2_HUMBLE)
    T = store.types
    if kind == "ros1":
        from rosbags.rosbag1 import Writer

        writer, serialize = Writer(path), store.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
        writer, serialize = Writer(path, version=9, storage_plugin=plugin), store.serialize_cdr
    n = int(duration * rate)
    epoch = 1_767_225_600_000_000_000
    step = int(1e9 / rate)
    rng = np.random.default_rng(0)
    phase = rng.uniform(0, 6, 13)

    def header(stamp, frame):
        time_ = T["builtin_interfaces/msg/Time"](sec=stamp // 1_000_000_000, nanosec=stamp % 1_000_000_000)
        if kind == "ros1":
            return T["std_msgs/msg/Header"](seq=0, stamp=time_, frame_id=frame)
        return T["std_msgs/msg/Header"](stamp=time_, frame_id=frame)

    vector = T["geometry_msgs/msg/Vector3"]
    with writer:
        wrench = writer.add_connection("/ft/wrench", "geometry_msgs/msg/WrenchStamped", typestore=store)
        joints = writer.add_connection("/joint_states", "sensor_msgs/msg/JointState", typestore=store)
        for k in range(n):
            stamp = epoch + k * step
            s = np.sin(2 * np.pi * 0.3 * k / rate + phase)
            msg = T["geometry_msgs/msg/WrenchStamped"](header=header(stamp, "panda_hand_tcp"), wrench=T[
                "geometry_msgs/msg/Wrench"](force=vector(*s[:3]), torque=vector(*(0.1 * s[3:6]))))
            writer.write(wrench, stamp + 300_000, serialize(msg, "geometry_msgs/msg/WrenchStamped"))
            stamp += step // 2
            msg = T["sensor_msgs/msg/JointState"](header=header(stamp, ""), name=JOINTS, position=s[6:],
                                                  velocity=np.cos(s[6:]), effort=np.zeros(0))
            writer.write(joints, stamp + 200_000, serialize(msg, "sensor_msgs/msg/JointState"))
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--rate", type=float, default=1000.0)
    args = parser.parse_args()
    print(f"# oed import benchmark, {datetime.date.today()}, {version()}")
    print(f"# {machine()}")
    print(f"# {args.duration:g} s bag, wrench and joints at {args.rate:g} Hz each")
    settings = BagImport(wrench="/ft/wrench", wrench_sign=WrenchSign.ON_SENSOR, joints="/joint_states")
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        for kind, name in (("ros1", "run.bag"), ("mcap", "run_mcap"), ("sqlite3", "run_db3")):
            bag = write_bag(folder / name, kind, args.duration, args.rate)
            start = time.perf_counter()
            log, block = import_bag(bag, settings)
            read_s = time.perf_counter() - start
            write_log(folder / f"{kind}_log", log, extra={"import": block})
            import_s = time.perf_counter() - start
            start = time.perf_counter()
            again = read_log(folder / f"{kind}_log.csv")
            csv_s = time.perf_counter() - start
            assert len(again.t) == len(log.t)
            print(f"{kind:8s} {len(log.t):7d} rows: import {import_s:6.2f} s (bag read {read_s:5.2f} s, "
                  f"CSV + YAML written {import_s - read_s:5.2f} s) = {import_s / TARGET_S:4.2f}× the "
                  f"{TARGET_S:g} s target; reading the same log from CSV {csv_s:5.2f} s: import / CSV read "
                  f"= {import_s / csv_s:4.2f}")


if __name__ == "__main__":
    main()

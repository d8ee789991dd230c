"""``oed import``: a ROS bag to a measured log (NAME.csv + NAME.yaml)."""

from __future__ import annotations

import argparse
import sys

from oed.cli.options import check_log_out, common, number, numbers

IMPORT_HELP = """\
Turn a ROS bag into a measured log (NAME.csv + NAME.yaml, docs/log-format.md) that
oed diagnose reads. BAG is a ROS 1 .bag, a ROS 2 .db3 or .mcap file, or a ROS 2 bag
folder (with metadata.yaml); no ROS installation is needed. Start with --list to see
each topic's type, message count, rate and time span.

Topics (you name them):
  --wrench TOPIC      geometry_msgs/WrenchStamped of the force/torque sensor
  and the motion, one of:
  --joints TOPIC      sensor_msgs/JointState (e.g. /joint_states, /franka_state_controller/
                      joint_states): mapped to the robot model's joints by name, not by
                      order (the fingers and other extra joints are ignored); velocities
                      are kept when every message has them. Gives a `kinematics: joints` log.
  --pose TOPIC        geometry_msgs/PoseStamped of the sensor frame in a world frame
                      (motion capture, a robot's pose output)
  --tf PARENT CHILD   the pose of CHILD (the sensor frame) in PARENT from /tf, through
                      /tf_static where the chain needs it (one moving transform at most)
  --imu TOPIC         optional with a pose: sensor_msgs/Imu, gyroscope and accelerometer
                      (REP 145: at rest it reads +9.81 up, i.e. a − g, as the log wants),
                      rotated from its frame_id to the sensor frame by --imu-frame or by
                      /tf_static

Time: each message's header.stamp (--stamps header, the default) or the time the
recorder received it (--stamps receive); the YAML's import block says which, with the
absolute time of the log's t = 0. A lag between the two clocks is itself a finding
(a delay for oed diagnose), so compare both when in doubt. The rows are the union of
the streams' stamps where all of them have begun, each stream held between its own
samples; --start/--end (s from the bag's first message) cut a window.

Frames: the wrench's header.frame_id must be the sensor frame (--sensor-frame;
default panda_hand_tcp with --joints, CHILD with --tf, the wrench's own frame with
--pose). If your sensor publishes in another frame, give --wrench-frame
x,y,z,roll,pitch,yaw: the wrench's frame in the sensor frame (m, rad; roll-pitch-yaw
about the fixed axes, as URDF and tf2 static_transform_publisher), and the wrench is
moved there (force rotated, torque rotated and shifted). Gravity is --gravity, world
frame (default 0,0,-9.81).

Sign (required): --wrench-sign on-object when the topic carries the force the sensor
applies to the held object (the log format's: at rest, f = −m g in sensor axes), or
on-sensor when it carries the load on the sensor (what most F/T drivers publish: at
rest, f = +m g). To tell: look at the bag while the robot holds the object still with
the sensor's z axis pointing up: a driver of the on-sensor kind reads fz ≈ −m·9.81
(the object pulls the sensor down), an on-object one reads fz ≈ +m·9.81. Tare the
sensor without the object, or let oed diagnose find the bias.

Bad input (a missing topic, a wrong type, an empty or truncated bag, joint names the
model lacks, stamps that go backwards, a stream too short, a frame mismatch) is one
error naming the file and the topic; nothing is written.

example:
  oed import run1.bag --list
  oed import run1.bag --out logs/run1 --wrench /ft_sensor/wrench --wrench-sign on-sensor \\
      --joints /franka_state_controller/joint_states --sensor-frame panda_hand_tcp
  oed import mocap_run/ --out logs/mocap --wrench /ft/wrench --wrench-sign on-sensor \\
      --tf world ft_sensor --imu /ft/imu --stamps receive --start 5 --end 65
  oed diagnose logs/run1.csv --out out/run1
"""


def add_parser(commands) -> None:
    from oed.identify.bags import Stamps, WrenchSign

    parser = commands.add_parser("import", parents=[common()],
                                 help="turn a ROS 1 or ROS 2 bag into a measured log",
                                 description=IMPORT_HELP,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("bag", metavar="BAG", help="a .bag, .db3 or .mcap file, or a ROS 2 bag folder")
    parser.add_argument("--list", action="store_true", help="print each topic's type, count, rate and span; "
                        "write nothing")
    parser.add_argument("--out", metavar="NAME", help="writes NAME.csv and NAME.yaml (folders created)")
    parser.add_argument("--force", action="store_true",
                        help="replace an existing NAME.csv / NAME.yaml (a measured log, perhaps)")
    parser.add_argument("--wrench", metavar="TOPIC", help="geometry_msgs/WrenchStamped topic")
    parser.add_argument("--wrench-sign", choices=[s.value for s in WrenchSign],
                        help="on-object: the sensor's force on the object (the log's); on-sensor: the load "
                             "on the sensor (most drivers); required, see above")
    parser.add_argument("--joints", metavar="TOPIC", help="sensor_msgs/JointState topic")
    parser.add_argument("--pose", metavar="TOPIC", help="geometry_msgs/PoseStamped topic of the sensor frame")
    parser.add_argument("--tf", nargs=2, metavar=("PARENT", "CHILD"),
                        help="the pose of CHILD (the sensor frame) in PARENT from /tf and /tf_static")
    parser.add_argument("--imu", metavar="TOPIC", help="sensor_msgs/Imu topic (with --pose or --tf)")
    parser.add_argument("--stamps", choices=[s.value for s in Stamps], default=Stamps.HEADER.value,
                        help="header: the messages' header stamps (default); receive: the recording times")
    parser.add_argument("--start", type=number(0.0), metavar="S", help="window start, s from the bag's start")
    parser.add_argument("--end", type=number(0.0, strict=True), metavar="S",
                        help="window end, s from the bag's start")
    parser.add_argument("--robot", metavar="NAME", default="panda",
                        help="with --joints: the robot model (default panda)")
    parser.add_argument("--sensor-frame", metavar="FRAME",
                        help="the frame of the log's wrench (default: see Frames above)")
    parser.add_argument("--wrench-frame", type=numbers(6), metavar="X,Y,Z,ROLL,PITCH,YAW",
                        help="the wrench topic's frame in the sensor frame, when they differ")
    parser.add_argument("--imu-frame", type=numbers(6), metavar="X,Y,Z,ROLL,PITCH,YAW",
                        help="the IMU's frame in the sensor frame (default: from /tf_static)")
    parser.add_argument("--gravity", type=numbers(3), metavar="GX,GY,GZ", default=(0.0, 0.0, -9.81),
                        help="world gravity, m/s² (default 0,0,-9.81)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from oed.errors import OedError
    from oed.identify.bags import (
        BagImport,
        Stamps,
        Transform,
        WrenchSign,
        format_topics,
        import_bag,
        list_topics,
    )
    from oed.identify.logs import write_log

    if args.list:
        print(format_topics(args.bag, list_topics(args.bag)))
        return 0
    required = (("--out", args.out), ("--wrench", args.wrench), ("--wrench-sign", args.wrench_sign))
    for option, value in required:
        if value is None:
            raise OedError(f"{option}: required to import (or --list to see the topics)")
    check_log_out(args.out, args.force)
    settings = BagImport(
        wrench=args.wrench, wrench_sign=WrenchSign(args.wrench_sign), joints=args.joints, pose=args.pose,
        tf=tuple(args.tf) if args.tf else None, imu=args.imu, stamps=Stamps(args.stamps), start=args.start,
        end=args.end, robot=args.robot, sensor_frame=args.sensor_frame,
        wrench_frame=None if args.wrench_frame is None else Transform.from_xyz_rpy(args.wrench_frame),
        imu_frame=None if args.imu_frame is None else Transform.from_xyz_rpy(args.imu_frame),
        gravity=tuple(args.gravity))
    log, block = import_bag(args.bag, settings)
    csv_path, yaml_path = write_log(args.out, log, extra={"import": block})
    rate = (len(log.t) - 1) / (log.t[-1] - log.t[0])
    print(f"wrote {csv_path} and {yaml_path}: {len(log.t)} rows over {log.t[-1]:.3f} s "
          f"(mean {rate:.4g} rows/s), "
          f"kinematics {log.metadata.kinematics}, {block['stamps']} stamps; "
          + ", ".join(f"{k} {v}" for k, v in block["samples"].items()) + " samples", file=sys.stderr)
    for note in block["notes"]:
        print(f"note: {note}", file=sys.stderr)
    return 0

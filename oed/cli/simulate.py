"""``oed simulate``: a measured log of a known object, with sensor effects hidden in it."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from oed.cli.options import check_log_out, common, fraction, non_negative_int, number, numbers, positive_int
from oed.errors import OedError

SIMULATE_HELP = """\
Simulate a measured log (NAME.csv + NAME.yaml, docs/log-format.md) of a
known object moved along a trajectory, with sensor effects hidden in the data.

SOURCE is an `oed design` output folder (its trajectory.csv, with the object, noise,
robot and sensor frame of the spec its result.json records as defaults), a
trajectory.csv written by `oed design` (t, q1..q7, dq1..dq7, ddq1..ddq7
or t, wx..wz, dwx..dwz) or a problem spec YAML; from a spec, the motion is its random
start number --start K (the initial guess of `oed design`'s start K), sampled at the
spec's output_rate. The true object is --mass/--com/--inertia, by default the spec's
nominal object (for a csv source: 1 kg, COM 0,0,0.05 m, inertia 0.002 kg·m² each).
The wrench is the one the sensor applies to the object, sensor frame, as the log
format says; the metadata gives kinematics, robot and sensor frame, gravity and the
nominal noise, and never names the injected effects: finding them is `oed diagnose`'s
job, so a simulated log is a test with a known answer.

Effects (--effect NAME=V1,V2,..., repeatable; SI units, sensor frame), applied from
the object to the logged number in this order:
  flexible=F,ZETA      a compliant grasp or tool: spring and damper in parallel between
                       sensor and object, H(s) = (2ζω s + ω²)/(s² + 2ζω s + ω²),
                       ω = 2π F (Hz), damping ratio ZETA; DC gain 1, it shows when the
                       motion has energy near F
  flexible=F,ZETA,GFX,GFY,GFZ,GTX,GTY,GTZ[,F,ZETA,G...]
                       several modes, each with its gain per axis:
                       logged = w + Σ_k g_k (H_k ∗ w − w)
  hinges=F1,Z1,F2,Z2,F3,Z3
                       a grasp compliant about three hinges (sensor x, y, z): three
                       modes, the torque about each hinge's axis through its own mode
  delay=D              the wrench stream lags the kinematics by D s (latency of the
                       sensor's filter and bus): the row at t holds the wrench of t − D
  misalignment=RX,RY,RZ
                       sensor mounted rotated by the rotation vector R (rad) from the
                       declared axes: logged force = Rᵀ f, torque = Rᵀ τ
  scale=GX,GY,GZ,GTX,GTY,GTZ
                       per-axis calibration gains (1 = none): logged_i = G_i · wrench_i
  bias=FX,FY,FZ,TX,TY,TZ
                       constant offset, N and N·m (sensor tared without the object)
  drift=FX,FY,FZ,TX,TY,TZ
                       offset growing linearly, N/s and N·m/s from the first row
                       (a sensor warming up)
Then white Gaussian noise per axis (--noise-force, --noise-torque), then the logger:
--hold N repeats each wrench sample over N rows (a slower sensor stream), --drop
removes a fraction of rows at random (never the first or last). --kinematic-noise
adds noise to q (rad) in a joints log, or to the gyroscope (rad/s) and accelerometer
(m/s²) columns of a pose log. Everything random comes from --seed: the same seed
gives the same files.

SOURCE may also name a built-in motion of the Panda (panda_hand_tcp): stop-and-go
(four minimum-jerk moves at rest at their ends, 10 s, at --rate, default 100 Hz; the form
of Nadeau, Giamou and Kelly's benchmark) or static-holds (--poses N static holds, 60 s
apart, one row each). --accelerometer-scale and --accelerometer-bias give the pose
log's accelerometer errors of its own (per-axis gains, offsets m/s²).

Forms: joints (q1..q7, and dq, ddq) or pose (px..pz, qw..qz of the sensor frame by
forward kinematics, and gyroscope wx..wz, accelerometer ax..az = a − g, angular
acceleration dwx..dwz); --no-derivatives writes q (or the pose) alone. A task-space
trajectory (ω) has no joints and gives the pose form only.

example:
  oed simulate out/panda_com/trajectory.csv --out logs/run1 \\
      --mass 0.8 --com 0.01,0,0.06 --inertia 0.003,0.004,0.002 \\
      --effect bias=0.4,-0.2,0.1,0.01,0,0 --effect delay=0.004 --seed 3
  oed simulate stop-and-go --out logs/sg --form pose --kinematic-noise 0.05 --seed 1
  oed simulate static-holds --poses 20 --out logs/holds --effect bias=0.4,-0.2,0.1,0.01,0,0
  oed simulate problems/panda_com.yaml --start 2 --out logs/flex \\
      --effect flexible=8,0.05 --hold 4 --drop 0.01 --form pose
"""


def add_parser(commands) -> None:
    simulate = commands.add_parser("simulate", parents=[common()],
                                   help="simulate a measured log with injected sensor effects",
                                   description=SIMULATE_HELP,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    simulate.add_argument("source", metavar="SOURCE",
                          help="trajectory.csv of oed design, a problem spec YAML, or stop-and-go / "
                               "static-holds")
    simulate.add_argument("--out", metavar="NAME", required=True,
                          help="writes NAME.csv and NAME.yaml (folders created)")
    simulate.add_argument("--force", action="store_true",
                          help="replace an existing NAME.csv / NAME.yaml (a measured log, perhaps)")
    simulate.add_argument("--start", type=non_negative_int, metavar="K",
                          help="spec source: its random start K (default 0)")
    simulate.add_argument("--mass", type=number(0.0, strict=True), metavar="M",
                          help="true mass, kg (default: the nominal object)")
    simulate.add_argument("--com", type=numbers(3), metavar="X,Y,Z",
                          help="true centre of mass, m, sensor axes")
    simulate.add_argument("--inertia", type=numbers(3, 6), metavar="IXX,IYY,IZZ[,IXY,IXZ,IYZ]",
                          help="true inertia about the COM, kg·m², sensor axes (3 or 6 values)")
    simulate.add_argument("--effect", action="append", metavar="NAME=V1,V2,...",
                          help="inject an effect (repeatable): bias=6 values, drift=6, delay=1, "
                               "misalignment=3, scale=6, flexible=F,ZETA (or 8 per mode), hinges=6; "
                               "see above")
    simulate.add_argument("--noise-force", type=number(0.0), metavar="STD",
                          help="force noise per axis, N (default: the spec's, else 0.05)")
    simulate.add_argument("--noise-torque", type=number(0.0), metavar="STD",
                          help="torque noise per axis, N·m (default: the spec's, else 0.005)")
    simulate.add_argument("--kinematic-noise", type=number(0.0), metavar="STD", default=0.0,
                          help="noise on q (rad), or on the gyroscope (rad/s) and accelerometer (m/s²) "
                               "(default 0)")
    simulate.add_argument("--hold", type=positive_int, metavar="N", default=1,
                          help="the wrench updates every N rows, held in between (default 1)")
    simulate.add_argument("--drop", type=fraction, metavar="FRACTION", default=0.0,
                          help="fraction of rows dropped at random, in [0, 1) (default 0)")
    simulate.add_argument("--form", choices=("joints", "pose"),
                          help="log columns (default: joints for joint trajectories, else pose)")
    simulate.add_argument("--no-derivatives", action="store_true",
                          help="write q (or the pose) without dq, ddq (or gyroscope, accelerometer, dw)")
    simulate.add_argument("--rate", type=number(0.0, strict=True), metavar="HZ",
                          help="resample the trajectory at HZ (default: its own rate)")
    simulate.add_argument("--poses", type=positive_int, metavar="N", default=7,
                          help="static-holds source: number of holds (default 7)")
    simulate.add_argument("--accelerometer-scale", type=numbers(3), metavar="GX,GY,GZ",
                          help="pose log: the accelerometer's own per-axis gains (default 1,1,1)")
    simulate.add_argument("--accelerometer-bias", type=numbers(3), metavar="AX,AY,AZ",
                          help="pose log: the accelerometer's own offsets, m/s² (default 0,0,0)")
    simulate.add_argument("--seed", type=non_negative_int, metavar="S", default=0,
                          help="seed of every random draw (default 0)")
    simulate.add_argument("--robot", metavar="NAME", help="csv source: robot model (default panda)")
    simulate.add_argument("--sensor-frame", metavar="FRAME",
                          help="csv source: frame holding the object (default panda_hand_tcp)")
    simulate.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from oed.identify.logs import write_log
    from oed.simulate.measurements import (
        Acquisition,
        parse_effects,
        simulate_measurements,
        uniform_times,
    )

    check_log_out(args.out, args.force)
    try:
        effects = parse_effects(args.effect or [])
    except OedError as exc:
        raise OedError(f"--effect: {exc}") from None
    motion, nominal, noise = _simulation_source(args)
    form = args.form or ("joints" if motion.joint_space else "pose")
    if form == "joints" and not motion.joint_space:
        raise OedError(f"--form joints: {args.source} is a task-space trajectory (ω), which has no joints; "
                       "use --form pose")
    acquisition = Acquisition(
        form=form, derivatives=not args.no_derivatives, hold=args.hold, drop=args.drop,
        force_std=noise[0] if args.noise_force is None else args.noise_force,
        torque_std=noise[1] if args.noise_torque is None else args.noise_torque,
        kinematic_std=args.kinematic_noise,
        accelerometer_scale=tuple(args.accelerometer_scale or (1.0, 1.0, 1.0)),
        accelerometer_bias=tuple(args.accelerometer_bias or (0.0, 0.0, 0.0)))
    truth = _simulation_truth(args, nominal)
    times = None if args.rate is None else uniform_times(motion.start, motion.end, args.rate)
    log = simulate_measurements(motion, truth, np.random.default_rng(args.seed), effects, acquisition, times)
    csv_path, yaml_path = write_log(args.out, log)
    print(f"wrote {csv_path} and {yaml_path}: {len(log.t)} rows, kinematics {form}; injected effects: "
          f"{', '.join(effects.names) or 'none'}", file=sys.stderr)
    return 0


#: SOURCE words for the built-in motions of :mod:`oed.simulate.motion`.
BUILT_IN = ("stop-and-go", "static-holds")


def _simulation_source(args: argparse.Namespace):
    """(motion, nominal object, (force, torque) noise defaults) of SOURCE."""
    from oed.reports.output import read_trajectory_csv
    from oed.simulate.measurements import motion_from_trajectory
    from oed.spec import NoiseSpec, ObjectSpec

    if args.source in BUILT_IN:
        from oed.model.robot import RobotModel, load_model
        from oed.simulate import motion as motions

        robot = RobotModel(load_model("panda"), args.sensor_frame or "panda_hand_tcp")
        if args.source == "stop-and-go":
            motion = motions.stop_and_go_motion(robot, seed=args.seed, rate=args.rate or 100.0)
        else:
            motion = motions.static_holds_motion(robot, poses=args.poses, seed=args.seed)
            args.rate = None  # one row per hold
        return motion, ObjectSpec(), (NoiseSpec.force, NoiseSpec.torque)
    source = Path(args.source)
    designed = None  # the spec of an oed design folder: its object, noise, robot and frame
    if not source.exists():
        raise OedError(f"{source}: no such file or folder; SOURCE is an oed design folder, its "
                       f"trajectory.csv, a problem spec .yaml, or one of {', '.join(BUILT_IN)}")
    if source.is_dir():
        if not (source / "trajectory.csv").is_file():
            raise OedError(f"{source}: a folder SOURCE must be an oed design output (with trajectory.csv)")
        designed = _design_folder_spec(source)
        source = source / "trajectory.csv"
    if source.suffix in (".yaml", ".yml"):
        for option, value in (("--robot", args.robot), ("--sensor-frame", args.sensor_frame)):
            if value is not None:
                raise OedError(f"{option}: applies to a trajectory.csv source; "
                               f"the spec {source} names its robot")
        from oed.design.problem import DesignProblem, random_starts
        from oed.simulate.measurements import motion_from_problem
        from oed.spec import load_spec

        spec = load_spec(source)
        start = 0 if args.start is None else args.start
        problem = DesignProblem(spec)
        x = random_starts(problem, start + 1, spec.multistart.seed)[start]
        return motion_from_problem(problem, x), spec.object, (spec.noise.force, spec.noise.torque)
    if source.suffix != ".csv":
        raise OedError(f"{source}: expected a trajectory.csv written by oed design or a problem spec .yaml")
    if args.start is not None:
        raise OedError(f"--start: applies to a spec source; {source} is a trajectory")
    trajectory = read_trajectory_csv(source)
    robot = None
    if trajectory.joint_space:
        from oed.model.robot import RobotModel, load_model

        spec_robot = designed.robot if designed is not None and designed.robot is not None else None
        name = args.robot or (spec_robot.model if spec_robot else "panda")
        frame = args.sensor_frame or (spec_robot.sensor_frame if spec_robot else "panda_hand_tcp")
        try:
            model = load_model(name)
        except OedError as exc:
            raise OedError(f"--robot: {exc}") from None
        try:
            robot = RobotModel(model, frame)
        except OedError as exc:
            raise OedError(f"--sensor-frame: {exc}") from None
        motion = motion_from_trajectory(trajectory, robot, robot_name=name)
    else:
        motion = motion_from_trajectory(trajectory)
    if designed is not None:
        return motion, designed.object, (designed.noise.force, designed.noise.torque)
    return motion, ObjectSpec(), (NoiseSpec.force, NoiseSpec.torque)


def _design_folder_spec(folder: Path):
    """The spec an ``oed design`` folder solved (its result.json's ``spec``), or None."""
    import json

    from oed.spec import parse_spec

    result = folder / "result.json"
    if not result.is_file():
        return None
    try:
        data = json.loads(result.read_text(encoding="utf-8"))
        return parse_spec(data["spec"], str(result)) if "spec" in data else None
    except (ValueError, KeyError, TypeError, OedError) as exc:
        raise OedError(f"{result}: not a result.json of oed design ({exc})") from None


def _simulation_truth(args: argparse.Namespace, nominal):
    """The true object: the options over the nominal object."""
    from oed.simulate.measurements import GroundTruth

    mass = nominal.mass if args.mass is None else args.mass
    com = nominal.com if args.com is None else args.com
    inertia = nominal.inertia
    if args.inertia is not None:
        values = args.inertia
        if len(values) == 3:
            inertia = values
        else:
            ixx, iyy, izz, ixy, ixz, iyz = values
            inertia = ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))
    try:
        return GroundTruth(mass, com, inertia)
    except OedError as exc:
        raise OedError(f"--inertia: {exc}") from None

"""The ``oed`` command line. The only module that knows about the terminal."""

from __future__ import annotations

import argparse
import dataclasses
import logging
import math
import os
import sys
import threading
from pathlib import Path

from oed import __version__
from oed.errors import OedError

DESIGN_HELP = """\
Design the motion that makes a held object's inertial parameters most observable.

Reads a YAML problem spec (see problems/*.yaml and the README), builds the
Constructibility Gramian G = ∫ Hᵀ R⁻¹ H dt of the spec's phase (com, inertia
or full) symbolically, and maximises its criterion (E: λ_min, D: log det,
A: −trace G⁻¹) with Ipopt from several random starts, under the spec's joint
position, velocity, acceleration, jerk, torque and torque-rate limits. In
joint space it avoids collisions: self-collision, the held object
(`object.shape`) and the obstacles (`collision.obstacles`: planes
`{kind: plane, height: h}`, the half-space below h m, and boxes, cylinders,
spheres), kept apart by `collision.margin` through a sphere proxy that never
exceeds the mesh distance; every written trajectory is checked against the
meshes (`collision.constrain: false` designs without avoiding them, faster).

With sensor effects to expect (the spec's `nuisance: [bias, delay]`, or the
effects of an `oed diagnose` report given by --prior), their parameters are
estimated with the object's and compete for the same information: the design
then maximises the criterion of the object block after marginalising them
(the Schur complement G_oo − G_on G_nn⁻¹ G_no). --prior also takes the
report's identified mass, COM and inertia as the nominal object, and its
residual noise as the design's noise: design the COM phase, run it, diagnose
the log, then design the inertia phase from that report.

Writes into DIR:
  trajectory.csv   the trajectory at the spec's output rate
                   (t, q1..q7, dq1..dq7, ddq1..ddq7; or t, wx..wz, dwx..dwz)
  execute.csv      joint space: the run to execute, approach from robot.approach_from
                   (default robot.home), trajectory, return, rest to rest inside every
                   limit, with the nominal object's torques tau1..tau7 and a segment column
  result.json      criterion, phase, lambda_min, eigenvalues, lambda_min_initial,
                   status, iterations, timings, max_violation per limit (collision
                   included), the closest approach of the meshes; with
                   nuisance effects also nuisance and lambda_min_marginal
  spectrum.png     eigenvalues of G, optimal vs initial, and λ_min of every start
  joints.png       joint space: q, dq, ddq, dddq, τ, dτ/dt and the sensor height
                   against their limits (dashed) and the design's margin (dotted)
  omega.png        task space: ω and ω̇ against the ω box

An existing DIR that holds an earlier oed design output is replaced whole;
any other non-empty DIR is refused unless --force. docs/outputs.md gives
every key of result.json.

example:
  oed design problems/panda_com.yaml --out out/panda_com
  oed design problems/paper_com.yaml --out out/paper --starts 4 --seed 1
  oed design problems/panda_inertia.yaml --prior out/com_log/report.json --out out/inertia
"""


def _design(args: argparse.Namespace) -> int:
    replacing = _check_out(args, "design")
    from oed.reports.design_report import design_report, write_design
    from oed.spec import load_spec

    spec = load_spec(args.spec)
    overrides = {}
    if args.starts is not None:
        overrides["starts"] = args.starts
    if args.seed is not None:
        overrides["seed"] = args.seed
    if overrides:
        spec = dataclasses.replace(spec, multistart=dataclasses.replace(spec.multistart, **overrides))
    if args.prior is not None:
        from oed.design.prior import apply_prior, read_prior

        spec, notes = apply_prior(spec, read_prior(args.prior))
        o = spec.object
        print(f"prior {args.prior}: mass {o.mass:.4g} kg, com [{', '.join(f'{c:.4g}' for c in o.com)}] m, "
              f"noise {spec.noise.force:.3g} N / {spec.noise.torque:.3g} N·m, "
              f"nuisance {', '.join(spec.nuisance) or 'none'}", file=sys.stderr)
        for note in notes:
            print(f"prior: {note}", file=sys.stderr)
    from tqdm import tqdm

    from oed.design.problem import DesignProblem, design

    starts = spec.multistart.starts
    print(f"building {spec.name}: phase {spec.phase.value}, criterion {spec.criterion.value}, "
          f"{starts} start{'s' if starts != 1 else ''}", file=sys.stderr)
    problem = DesignProblem(spec)
    with tqdm(total=spec.multistart.starts, desc="starts", unit="start", file=sys.stderr,
              disable=args.quiet) as bar:
        def progress(result) -> None:
            bar.set_postfix_str(f"{result.status}, λ_min {result.design_criteria['lambda_min']:.3g}")
            bar.update()

        result = design(spec, progress=progress, problem=problem)
    if not args.quiet:
        print(f"checking the best design on its {spec.output_rate:g} Hz trajectory"
              + ("" if spec.task_space else f" and timing it ({spec.retime.value})") + " …", file=sys.stderr)
    report = design_report(problem, result)
    write_design(Path(args.out), problem, result, report, plots=not args.no_plots)
    print(report.summary())
    _wrote(args, replacing)
    return 0


COMPARE_HELP = """\
Reproduce the seed paper's comparison: N random movements against N optimal ones.

Each random movement (drawn inside the spec's bounds) is also the initial guess of
one optimisation, so there are N random and N optimal movements. Each is timed
for execution (the spec's retime), its noisy wrench simulated for the spec's
nominal object (movement k's noise is the same for the random and the optimal
movement k), and replayed through the EKF of the spec's phase.

Writes into DIR:
  summary.json     per movement: lambda_min, lambda_max_P_final, error_final,
                   convergence_time_s (first time the error norm stays below
                   --threshold, null if never), plus threshold and seed
  figure.png/.svg  λ_max(P) over time, final error per axis, convergence

example:
  oed compare problems/paper_com.yaml --random 50 --out out/compare
  oed compare problems/panda_com.yaml --random 50 --out out/panda \\
      --executor dask --scheduler tcp://scheduler:8786
"""


def _check_out(args: argparse.Namespace, command: str) -> str | None:
    """--out checked before any work (see :func:`oed.output.check_output_folder`)."""
    from oed.reports.output import check_output_folder

    return check_output_folder(Path(args.out), command, args.force)


def _wrote(args: argparse.Namespace, replacing: str | None) -> None:
    print(f"wrote {args.out}/" + (f" ({replacing})" if replacing else ""), file=sys.stderr)


def _compare(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from oed.reports import plots
    from oed.reports.output import write_atomically, write_json
    from oed.simulate.compare import run_campaign, summary
    from oed.spec import load_spec

    if args.executor == "dask" and not args.scheduler:
        raise OedError("--executor dask needs --scheduler ADDRESS (e.g. tcp://127.0.0.1:8786)")
    replacing = _check_out(args, "compare")
    spec = load_spec(args.spec)
    if args.seed is not None:
        spec = dataclasses.replace(spec, multistart=dataclasses.replace(spec.multistart, seed=args.seed))
    threshold = args.threshold if args.threshold is not None else _default_threshold(spec)
    with tqdm(total=args.random, desc="movements", unit="pair", file=sys.stderr, disable=args.quiet) as bar:
        result = run_campaign(spec, args.random, threshold, jobs=args.jobs,
                              progress=lambda random, optimal: bar.update(),
                              scheduler=args.scheduler if args.executor == "dask" else None)
    payload = summary(result)
    unit = "m" if spec.phase.value == "com" else "SI"
    write_atomically(Path(args.out), {
        "summary.json": lambda path: write_json(path, payload),
        ("figure.png", "figure.svg"): lambda *paths: plots.campaign_figure(
            list(paths), result.random, result.optimal, threshold, unit,
            {name: payload[name]["median"]["convergence_time_s"] for name in ("random", "optimal")}),
    })
    for name in ("random", "optimal"):
        m = payload[name]["median"]
        time = "never" if m["convergence_time_s"] is None else f"{m['convergence_time_s']:.2f} s"
        print(f"{name:8s} median λ_min {m['lambda_min']:10.4g}  λ_max(P_T) {m['lambda_max_P_final']:.3g}  "
              f"final ‖error‖ {m['error_norm_final']:.3g}  time to stay < {threshold:g}: {time}")
    _wrote(args, replacing)
    return 0


def _default_threshold(spec) -> float:
    """5 mm for the centre of mass (the seed's); otherwise 10 % of the largest true parameter."""
    from oed.simulate.compare import truth_and_quantity

    if spec.phase.value == "com":
        return 0.005
    _, theta, _ = truth_and_quantity(spec)
    return 0.1 * float(abs(theta).max())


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

Forms: joints (q1..q7, and dq, ddq) or pose (px..pz, qw..qz of the sensor frame by
forward kinematics, and gyroscope wx..wz, accelerometer ax..az = a − g, angular
acceleration dwx..dwz); --no-derivatives writes q (or the pose) alone. A task-space
trajectory (ω) has no joints and gives the pose form only.

example:
  oed simulate out/panda_com/trajectory.csv --out logs/run1 \\
      --mass 0.8 --com 0.01,0,0.06 --inertia 0.003,0.004,0.002 \\
      --effect bias=0.4,-0.2,0.1,0.01,0,0 --effect delay=0.004 --seed 3
  oed simulate problems/panda_com.yaml --start 2 --out logs/flex \\
      --effect flexible=8,0.05 --hold 4 --drop 0.01 --form pose
"""


def _simulate(args: argparse.Namespace) -> int:
    import numpy as np

    from oed.identify.logs import write_log
    from oed.simulate.measurements import (
        Acquisition,
        parse_effects,
        simulate_measurements,
        uniform_times,
    )

    try:
        effects = parse_effects(args.effect or [])
    except OedError as exc:
        raise OedError(f"--effect: {exc}") from None
    force_std, torque_std, kinematic_std = (
        None if text is None else _option_number(option, text, low=0.0)
        for option, text in (("--noise-force", args.noise_force), ("--noise-torque", args.noise_torque),
                             ("--kinematic-noise", args.kinematic_noise)))
    hold = _option_integer("--hold", args.hold, low=1)
    drop = _option_number("--drop", args.drop, low=0.0)
    if drop >= 1:
        raise OedError(f"--drop: expected a fraction in [0, 1), got {args.drop!r}")
    rate = None if args.rate is None else _option_number("--rate", args.rate, low=0.0, strict=True)
    seed = _option_integer("--seed", args.seed, low=0)
    if args.form not in (None, "joints", "pose"):
        raise OedError(f"--form: expected joints or pose, got {args.form!r}")
    motion, nominal, noise = _simulation_source(args)
    form = args.form or ("joints" if motion.joint_space else "pose")
    if form == "joints" and not motion.joint_space:
        raise OedError(f"--form joints: {args.source} is a task-space trajectory (ω), which has no joints; "
                       "use --form pose")
    acquisition = Acquisition(
        form=form, derivatives=not args.no_derivatives, hold=hold, drop=drop,
        force_std=noise[0] if force_std is None else force_std,
        torque_std=noise[1] if torque_std is None else torque_std,
        kinematic_std=kinematic_std or 0.0)
    truth = _simulation_truth(args, nominal)
    times = None if rate is None else uniform_times(motion.start, motion.end, rate)
    log = simulate_measurements(motion, truth, np.random.default_rng(seed), effects, acquisition, times)
    csv_path, yaml_path = write_log(args.out, log)
    print(f"wrote {csv_path} and {yaml_path}: {len(log.t)} rows, kinematics {form}; injected effects: "
          f"{', '.join(effects.names) or 'none'}", file=sys.stderr)
    return 0


def _simulation_source(args: argparse.Namespace):
    """(motion, nominal object, (force, torque) noise defaults) of SOURCE."""
    from oed.reports.output import read_trajectory_csv
    from oed.simulate.measurements import motion_from_trajectory
    from oed.spec import NoiseSpec, ObjectSpec

    source = Path(args.source)
    designed = None  # the spec of an oed design folder: its object, noise, robot and frame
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
        start = 0 if args.start is None else _option_integer("--start", args.start, low=0)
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

    mass = nominal.mass if args.mass is None else _option_number("--mass", args.mass, low=0.0, strict=True)
    com = nominal.com if args.com is None else _option_numbers("--com", args.com, (3,))
    inertia = nominal.inertia
    if args.inertia is not None:
        values = _option_numbers("--inertia", args.inertia, (3, 6))
        if len(values) == 3:
            inertia = values
        else:
            ixx, iyy, izz, ixy, ixz, iyz = values
            inertia = ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))
    try:
        return GroundTruth(mass, com, inertia)
    except OedError as exc:
        raise OedError(f"--inertia: {exc}") from None


def _option_number(option: str, text: str, low: float | None = None, strict: bool = False) -> float:
    """A finite number of an option, or an OedError naming the option and the range."""
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    bound = "" if low is None else f" {'>' if strict else '≥'} {low:g}"
    if not math.isfinite(value) or (low is not None and (value <= low if strict else value < low)):
        raise OedError(f"{option}: expected a number{bound}, got {text!r}")
    return value


def _option_integer(option: str, text: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        value = low - 1
    if value < low:
        raise OedError(f"{option}: expected an integer ≥ {low}, got {text!r}")
    return value


def _option_numbers(option: str, text: str, counts: tuple[int, ...]) -> tuple[float, ...]:
    """Comma-separated numbers of an option, as many as one of ``counts``."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) not in counts or not all(math.isfinite(v) for v in values):
        expected = " or ".join(str(c) for c in counts)
        raise OedError(f"{option}: expected {expected} comma-separated numbers, got {text!r}")
    return values


OUT_HELP = "output folder (created; an earlier output of the same command there is replaced whole)"


def _common() -> argparse.ArgumentParser:
    """Options every subcommand takes after its name too: -v (SUPPRESS keeps the global value
    when it is not given there)."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                        help="log each solver start")
    return common


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="oed",
        description="Optimal excitation design for the inertial parameters of a grasped object.",
    )
    parser.add_argument("--version", action="version", version=f"oed {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log each solver start")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    design = commands.add_parser("design", parents=[_common()],
                                 help="design an optimal excitation trajectory",
                                 description=DESIGN_HELP,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    design.add_argument("spec", metavar="SPEC", help="problem spec, YAML (e.g. problems/panda_com.yaml)")
    design.add_argument("--out", metavar="DIR", required=True, help=OUT_HELP)
    design.add_argument("--force", action="store_true",
                        help="replace an existing --out folder whole, even one not written by oed")
    design.add_argument("--starts", type=_positive_int, metavar="N",
                        help="number of random starts (overrides multistart.starts)")
    design.add_argument("--seed", type=_non_negative_int, metavar="S",
                        help="random seed (overrides multistart.seed)")
    design.add_argument("--prior", metavar="REPORT.json",
                        help="design for what oed diagnose found: the report's identified mass, COM and "
                             "inertia become the nominal object, its effects nuisance parameters "
                             "(marginalised), its residual noise the design's noise")
    design.add_argument("--no-plots", action="store_true", help="write no figures")
    design.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    design.set_defaults(run=_design)
    compare = commands.add_parser("compare", parents=[_common()],
                                  help="random vs optimal movements through the EKF (Fig. 1)",
                                  description=COMPARE_HELP,
                                  formatter_class=argparse.RawDescriptionHelpFormatter)
    compare.add_argument("spec", metavar="SPEC", help="problem spec, YAML")
    compare.add_argument("--random", type=_positive_int, metavar="N", required=True,
                         help="number of random movements (and of optimal ones)")
    compare.add_argument("--out", metavar="DIR", required=True, help=OUT_HELP)
    compare.add_argument("--force", action="store_true",
                         help="replace an existing --out folder whole, even one not written by oed")
    compare.add_argument("--threshold", type=_positive_float, metavar="E",
                         help="error norm for the convergence time (default 0.005 m for com)")
    compare.add_argument("--jobs", type=_non_negative_int, default=0, metavar="J",
                         help="worker processes (default 0: one per core)")
    compare.add_argument("--executor", choices=["local", "dask"], default="local",
                         help="local worker processes (default) or a Dask cluster")
    compare.add_argument("--scheduler", metavar="ADDRESS",
                         help="Dask scheduler address, e.g. tcp://10.0.0.2:8786 (with --executor dask)")
    compare.add_argument("--seed", type=_non_negative_int, metavar="S", help="overrides multistart.seed")
    compare.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    compare.set_defaults(run=_compare)
    _add_simulate(commands)
    _add_diagnose(commands)
    return parser


DIAGNOSE_HELP = """\
Estimate the held object from a measured log, find what the model lacks, add it, and
report the error before and after.

Reads LOG.csv and LOG.yaml (the measured-log format: kinematics joints or pose).
The last --holdout fraction of the log is held out: it never chooses an effect or
fits a parameter, it only scores the models. On the rest:

  1. the rigid body is fitted (weighted least squares over m, m c, I);
  2. every candidate effect is tested by blocked cross-validation: the fitting part
     is cut into contiguous blocks, and the model with and without the effect,
     fitted to the other blocks, predicts each block; an effect counts when its
     held-out improvement is significant (one-sided t-test, p < 0.01 / candidates);
  3. the best effect that counts is added and everything is refitted jointly;
  4. effects added earlier are tested again without each; one that no longer
     counts is taken out;
  5. repeat until no candidate counts. If the residual still fails the whiteness
     test, the report says something remains unexplained.

Candidate effects (what each stands for physically):
  bias          the sensor's zero differs from its tare            force, torque [3]
  drift         the zero walks linearly in time (warm-up)           force_rate, torque_rate [3]
  delay         the wrench stream lags the kinematics (clocks, filters)  delay_s
  misalignment  the sensor axes are rotated from the model's        rotation_vector [3] rad
  scale         per-axis gains are off (calibration)                force, torque [3] gains
  flexible      a lightly damped mode between sensor and object
                (compliant grasp, ringing tool)                     frequency_hz, damping_ratio

Writes into DIR:
  report.json        effects found, before/after estimates, residual RMS in-sample
                     and on the hold-out, identifiable, unexplained (see cli-contract.md)
  report.md          the same for a person, with the evidence round by round
  residual.png       residual wrench over time, before and after
  spectrum.png       residual spectrum, before and after
  autocorrelation.png  residual autocorrelation, before and after

example:
  oed diagnose run1.csv --out out/run1
  oed diagnose run1.csv --out out/run1 --effects bias,delay --mass 1.2
  oed diagnose run1.csv --out out/plain --effects none
"""


def _diagnose(args: argparse.Namespace) -> int:
    import time

    from oed.identify.diagnose import DiagnoseOptions, diagnose
    from oed.identify.logs import read_log
    from oed.reports.diagnosis_report import write_diagnosis

    start = time.perf_counter()
    replacing = _check_out(args, "diagnose")
    log = read_log(args.log)
    options = DiagnoseOptions(holdout=args.holdout, candidates=args.effects, mass=args.mass)

    def progress(message: str) -> None:
        if not args.quiet:
            print(f"[{time.perf_counter() - start:6.1f} s] {message}", file=sys.stderr)

    progress(f"read {log.source}: {len(log.t)} rows, kinematics {log.metadata.kinematics}")
    diagnosis = diagnose(log, options, progress=progress)
    progress("writing the report")
    payload = write_diagnosis(Path(args.out), diagnosis, plots=not args.no_plots,
                              log_name=Path(log.source).name)
    found = ", ".join(e["name"] for e in payload["effects"]) or "none"
    before, after = payload["before"], payload["after"]
    print(f"effects found: {found}" + ("; something remains unexplained" if payload["unexplained"] else ""))
    print(f"mass {before['mass']:.4g} → {after['mass']:.4g} kg; residual RMS held out: force "
          f"{before['residual_rms_holdout']['force']:.3g} → {after['residual_rms_holdout']['force']:.3g} N, "
          f"torque {before['residual_rms_holdout']['torque']:.3g} → "
          f"{after['residual_rms_holdout']['torque']:.3g} N·m")
    _wrote(args, replacing)
    return 0


def _holdout_fraction(text: str) -> float:
    from oed.identify.diagnose import MAX_HOLDOUT

    expected = f"expected a fraction in (0, {MAX_HOLDOUT:g}) (the part held out), got {text!r}"
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(expected) from None
    if not 0.0 < value < MAX_HOLDOUT:
        raise argparse.ArgumentTypeError(expected)
    return value


def _effect_list(text: str) -> tuple[str, ...]:
    from oed.identify.effects import parse_effect_names

    try:
        return parse_effect_names(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _add_diagnose(commands) -> None:
    from oed.identify.effects import EFFECTS

    diagnose = commands.add_parser("diagnose", parents=[_common()],
                                   help="estimate the object from a measured log and find "
                                   "the effects the model lacks", description=DIAGNOSE_HELP,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    diagnose.add_argument("log", metavar="LOG", help="measured log: LOG.csv with LOG.yaml beside it")
    diagnose.add_argument("--out", metavar="DIR", required=True, help=OUT_HELP)
    diagnose.add_argument("--force", action="store_true",
                          help="replace an existing --out folder whole, even one not written by oed")
    diagnose.add_argument("--holdout", type=_holdout_fraction, default=0.2, metavar="F",
                          help="fraction of the duration at the end held out for scoring (default 0.2)")
    diagnose.add_argument("--effects", type=_effect_list, default=tuple(EFFECTS), metavar="LIST",
                          help="candidate effects, comma separated (default: all of "
                          f"{','.join(EFFECTS)}); 'none' for the plain rigid-body estimate")
    diagnose.add_argument("--mass", type=_positive_float, metavar="KG",
                          help="the object's mass when known (held fixed; makes a common gain identifiable)")
    diagnose.add_argument("--no-plots", action="store_true", help="write no figures")
    diagnose.add_argument("-q", "--quiet", action="store_true", help="no progress messages")
    diagnose.set_defaults(run=_diagnose)


def _add_simulate(commands) -> None:
    """The ``simulate`` subcommand. Values are parsed in :func:`_simulate`, so that a bad one
    is one line naming the option (exit 2) rather than argparse's usage text."""
    simulate = commands.add_parser("simulate", parents=[_common()],
                                   help="simulate a measured log with injected sensor effects",
                                   description=SIMULATE_HELP,
                                   formatter_class=argparse.RawDescriptionHelpFormatter)
    simulate.add_argument("source", metavar="SOURCE",
                          help="trajectory.csv of oed design, or a problem spec YAML")
    simulate.add_argument("--out", metavar="NAME", required=True,
                          help="writes NAME.csv and NAME.yaml (folders created)")
    simulate.add_argument("--start", metavar="K", help="spec source: its random start K (default 0)")
    simulate.add_argument("--mass", metavar="M", help="true mass, kg (default: the nominal object)")
    simulate.add_argument("--com", metavar="X,Y,Z", help="true centre of mass, m, sensor axes")
    simulate.add_argument("--inertia", metavar="IXX,IYY,IZZ[,IXY,IXZ,IYZ]",
                          help="true inertia about the COM, kg·m², sensor axes (3 or 6 values)")
    simulate.add_argument("--effect", action="append", metavar="NAME=V1,V2,...",
                          help="inject an effect (repeatable): bias=6 values, drift=6, delay=1, "
                               "misalignment=3, scale=6, flexible=F,ZETA; see above")
    simulate.add_argument("--noise-force", metavar="STD",
                          help="force noise per axis, N (default: the spec's, else 0.05)")
    simulate.add_argument("--noise-torque", metavar="STD",
                          help="torque noise per axis, N·m (default: the spec's, else 0.005)")
    simulate.add_argument("--kinematic-noise", metavar="STD", default="0",
                          help="noise on q (rad), or on the gyroscope (rad/s) and accelerometer (m/s²) "
                               "(default 0)")
    simulate.add_argument("--hold", metavar="N", default="1",
                          help="the wrench updates every N rows, held in between (default 1)")
    simulate.add_argument("--drop", metavar="FRACTION", default="0",
                          help="fraction of rows dropped at random, in [0, 1) (default 0)")
    simulate.add_argument("--form", metavar="joints|pose",
                          help="log columns (default: joints for joint trajectories, else pose)")
    simulate.add_argument("--no-derivatives", action="store_true",
                          help="write q (or the pose) without dq, ddq (or gyroscope, accelerometer, dw)")
    simulate.add_argument("--rate", metavar="HZ",
                          help="resample the trajectory at HZ (default: its own rate)")
    simulate.add_argument("--seed", metavar="S", default="0", help="seed of every random draw (default 0)")
    simulate.add_argument("--robot", metavar="NAME", help="csv source: robot model (default panda)")
    simulate.add_argument("--sensor-frame", metavar="FRAME",
                          help="csv source: frame holding the object (default panda_hand_tcp)")
    simulate.set_defaults(run=_simulate)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer ≥ 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer ≥ 1, got {text!r}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return value


def _non_negative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer ≥ 0, got {text!r}")
    return value


def main(argv: list[str] | None = None) -> int:
    from oed import interrupt

    # Ipopt's linear algebra (MUMPS over CasADi's bundled OpenBLAS) works on small dense blocks,
    # where BLAS threads cost more than they save (measured 10-20 % slower on 2 cores), and
    # `oed compare` already runs one process per core. OpenBLAS reads this when CasADi loads it,
    # at the first solver; the command line decides it, not the library. Set it to override.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    args = build_parser().parse_args(argv)
    previous = interrupt.install() if threading.current_thread() is threading.main_thread() else None
    try:
        return _run(args)
    finally:
        interrupt.restore(previous)


def _run(args: argparse.Namespace) -> int:
    from oed import interrupt

    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.run(args)
    except OedError as exc:
        print(f"oed: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("oed: interrupted; nothing was written", file=sys.stderr)
        return 130
    except RuntimeError as exc:  # CasADi wraps a Ctrl-C that arrives inside its own code
        if interrupt.requested() or "KeyboardInterrupt" in str(exc):
            print("oed: interrupted; nothing was written", file=sys.stderr)
            return 130
        raise


if __name__ == "__main__":
    sys.exit(main())

"""``oed design``: a spec to an optimal excitation, timed and checked, in one folder."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from oed.cli.options import OUT_HELP, check_out, common, non_negative_int, positive_int, wrote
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
spheres), kept apart by `collision.margin` through a capsule proxy (one
capsule around each body) that never exceeds the mesh distance; every
written trajectory is checked against the meshes (`collision.constrain:
false` designs without avoiding them, faster).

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
  execute.yaml     with --export ros2: execute.csv as a trajectory_msgs/JointTrajectory
                   (the model's joint names; positions, velocities, accelerations,
                   time_from_start) for a joint_trajectory_controller; at 1 kHz it is
                   megabytes, beyond a shell argument's 128 KiB, so publish it from a
                   node (rosidl_runtime_py's set_message_fields fills the message from
                   the YAML), not with ros2 topic pub "$(cat DIR/execute.yaml)"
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
  oed design problems/panda_com.yaml --out out/panda_com --export ros2
  oed design problems/panda_inertia.yaml --prior out/com_log/report.json --out out/inertia
"""


def add_parser(commands) -> None:
    design = commands.add_parser("design", parents=[common()],
                                 help="design an optimal excitation trajectory",
                                 description=DESIGN_HELP,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    design.add_argument("spec", metavar="SPEC", help="problem spec, YAML (e.g. problems/panda_com.yaml)")
    design.add_argument("--out", metavar="DIR", required=True, help=OUT_HELP)
    design.add_argument("--force", action="store_true",
                        help="replace an existing --out folder whole, even one not written by oed")
    design.add_argument("--starts", type=positive_int, metavar="N",
                        help="number of random starts (overrides multistart.starts)")
    design.add_argument("--seed", type=non_negative_int, metavar="S",
                        help="random seed (overrides multistart.seed)")
    design.add_argument("--jobs", type=non_negative_int, default=0, metavar="J",
                        help="worker processes for the starts (default 0: one per core; 1: one "
                             "after another here); the design is the same for any J")
    design.add_argument("--prior", metavar="REPORT.json",
                        help="design for what oed diagnose found: the report's identified mass, COM and "
                             "inertia become the nominal object, its effects nuisance parameters "
                             "(marginalised), its residual noise the design's noise")
    design.add_argument("--export", action="append", choices=["ros2"], default=[],
                        help="also write the run for a controller: ros2 = execute.yaml, a "
                             "trajectory_msgs/JointTrajectory of execute.csv (joint space)")
    design.add_argument("--no-plots", action="store_true", help="write no figures")
    design.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    design.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    replacing = check_out(args, "design")
    from oed.reports.design_report import design_report, write_design
    from oed.spec import load_spec

    spec = load_spec(args.spec)
    if args.export and spec.task_space:
        raise OedError(f"--export ros2: {args.spec} is a task-space problem: "
                       "no joints to send to a controller")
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

    tqdm.monitor_interval = 0  # no monitor thread: the starts' workers are forked from here

    from oed.design.multistart import design
    from oed.design.problem import DesignProblem
    from oed.execute.retime import retimed_criteria

    starts = spec.multistart.starts
    print(f"building {spec.name}: phase {spec.phase.value}, criterion {spec.criterion.value}, "
          f"{starts} start{'s' if starts != 1 else ''}", file=sys.stderr)
    problem = DesignProblem(spec)
    if not args.quiet:
        _show_compilation()
    problem.build_solver()  # before the bar: a first run of a problem structure compiles here
    with tqdm(total=spec.multistart.starts, desc="starts", unit="start", file=sys.stderr,
              disable=args.quiet) as bar:
        def progress(result) -> None:
            bar.set_postfix_str(f"{result.status}, λ_min {result.design_criteria['lambda_min']:.3g}")
            bar.update()

        # the best start is chosen on what will be written, its timing decided
        result = design(spec, progress=progress, problem=problem, written=retimed_criteria, jobs=args.jobs)
    if not args.quiet:
        print(f"checking the best design on its {spec.output_rate:g} Hz trajectory"
              + ("" if spec.task_space else f" and timing it ({spec.retime.value})") + " …", file=sys.stderr)
    report = design_report(problem, result)
    from oed.reports.ros_trajectory import export_writers

    write_design(Path(args.out), problem, result, report, plots=not args.no_plots,
                 extra=export_writers(args.export, report, problem))
    print(report.summary())
    wrote(args, replacing)
    return 0


def _show_compilation() -> None:
    """Print the library's notice of a compilation (the first run of a problem structure takes a
    minute there, before the first start's bar moves)."""
    import logging

    compile_log = logging.getLogger("oed.compile")
    if not compile_log.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("%(message)s"))
        compile_log.addHandler(handler)
    compile_log.setLevel(logging.INFO)
    compile_log.propagate = False

"""The ``oed`` command line. The only module that knows about the terminal."""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
from pathlib import Path

from . import __version__
from .errors import OedError

DESIGN_HELP = """\
Design the motion that makes a held object's inertial parameters most observable.

Reads a YAML problem spec (see problems/*.yaml and the README), builds the
Constructibility Gramian G = ∫ Hᵀ R⁻¹ H dt of the spec's phase (com, inertia
or full) symbolically, and maximises its criterion (E: λ_min, D: log det,
A: −trace G⁻¹) with Ipopt from several random starts, under the spec's joint
position, velocity, acceleration, jerk and torque limits.

Writes into DIR:
  trajectory.csv   the trajectory at the spec's output rate
                   (t, q1..q7, dq1..dq7, ddq1..ddq7; or t, wx..wz, dwx..dwz)
  result.json      criterion, phase, lambda_min, eigenvalues, lambda_min_initial,
                   status, iterations, timings, max_violation per limit
  spectrum.png     eigenvalues of G, optimal vs initial, and λ_min of every start
  joints.png       joint trajectories against their limits (joint-space problems)

example:
  oed design problems/panda_com.yaml --out out/panda_com
  oed design problems/paper_com.yaml --out out/paper --starts 4 --seed 1
"""


def _design(args: argparse.Namespace) -> int:
    from .report import design_report, write_design
    from .spec import load_spec

    spec = load_spec(args.spec)
    overrides = {}
    if args.starts is not None:
        overrides["starts"] = args.starts
    if args.seed is not None:
        overrides["seed"] = args.seed
    if overrides:
        spec = dataclasses.replace(spec, multistart=dataclasses.replace(spec.multistart, **overrides))
    from tqdm import tqdm

    from .design import DesignProblem, design

    print(f"building {spec.name}: phase {spec.phase.value}, criterion {spec.criterion.value}, "
          f"{spec.multistart.starts} starts", file=sys.stderr)
    problem = DesignProblem(spec)
    with tqdm(total=spec.multistart.starts, desc="starts", unit="start", file=sys.stderr,
              disable=args.quiet) as bar:
        def progress(result) -> None:
            bar.set_postfix_str(f"{result.status}, λ_min {result.criteria['lambda_min']:.3g}")
            bar.update()

        result = design(spec, progress=progress, problem=problem)
    report = design_report(problem, result)
    write_design(Path(args.out), problem, result, report, plots=not args.no_plots)
    print(report.summary())
    print(f"wrote {args.out}/", file=sys.stderr)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="oed",
        description="Optimal excitation design for the inertial parameters of a grasped object.",
    )
    parser.add_argument("--version", action="version", version=f"oed {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log each solver start")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    design = commands.add_parser("design", help="design an optimal excitation trajectory",
                                 description=DESIGN_HELP,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    design.add_argument("spec", metavar="SPEC", help="problem spec, YAML (e.g. problems/panda_com.yaml)")
    design.add_argument("--out", metavar="DIR", required=True, help="output folder (created)")
    design.add_argument("--starts", type=_positive_int, metavar="N",
                        help="number of random starts (overrides multistart.starts)")
    design.add_argument("--seed", type=_non_negative_int, metavar="S",
                        help="random seed (overrides multistart.seed)")
    design.add_argument("--no-plots", action="store_true", help="write no figures")
    design.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    design.set_defaults(run=_design)
    return parser


def _positive_int(text: str) -> int:
    value = _non_negative_int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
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
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.run(args)
    except OedError as exc:
        print(f"oed: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("oed: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

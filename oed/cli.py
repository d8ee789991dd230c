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


def _compare(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from . import plots
    from .campaign import run_campaign, summary
    from .output import write_atomically, write_json
    from .spec import load_spec

    if args.executor == "dask" and not args.scheduler:
        raise OedError("--executor dask needs --scheduler ADDRESS (e.g. tcp://127.0.0.1:8786)")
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
            list(paths), result.random, result.optimal, threshold, unit),
    })
    for name in ("random", "optimal"):
        m = payload[name]["median"]
        time = "never" if m["convergence_time_s"] is None else f"{m['convergence_time_s']:.2f} s"
        print(f"{name:8s} median λ_min {m['lambda_min']:10.4g}  λ_max(P_T) {m['lambda_max_P_final']:.3g}  "
              f"final ‖error‖ {m['error_norm_final']:.3g}  time to stay < {threshold:g}: {time}")
    print(f"wrote {args.out}/", file=sys.stderr)
    return 0


def _default_threshold(spec) -> float:
    """5 mm for the centre of mass (the seed's); otherwise 10 % of the largest true parameter."""
    from .campaign import truth_and_quantity

    if spec.phase.value == "com":
        return 0.005
    _, theta, _ = truth_and_quantity(spec)
    return 0.1 * float(abs(theta).max())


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
    compare = commands.add_parser("compare", help="random vs optimal movements through the EKF (Fig. 1)",
                                  description=COMPARE_HELP,
                                  formatter_class=argparse.RawDescriptionHelpFormatter)
    compare.add_argument("spec", metavar="SPEC", help="problem spec, YAML")
    compare.add_argument("--random", type=_positive_int, metavar="N", required=True,
                         help="number of random movements (and of optimal ones)")
    compare.add_argument("--out", metavar="DIR", required=True, help="output folder (created)")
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
    return parser


def _positive_int(text: str) -> int:
    value = _non_negative_int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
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

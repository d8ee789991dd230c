"""``oed compare``: N random movements against N optimal ones through the EKF (the seed's Fig. 1)."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from oed.cli.options import OUT_HELP, check_out, common, non_negative_int, positive_float, positive_int, wrote
from oed.errors import OedError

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


def add_parser(commands) -> None:
    compare = commands.add_parser("compare", parents=[common()],
                                  help="random vs optimal movements through the EKF (Fig. 1)",
                                  description=COMPARE_HELP,
                                  formatter_class=argparse.RawDescriptionHelpFormatter)
    compare.add_argument("spec", metavar="SPEC", help="problem spec, YAML")
    compare.add_argument("--random", type=positive_int, metavar="N", required=True,
                         help="number of random movements (and of optimal ones)")
    compare.add_argument("--out", metavar="DIR", required=True, help=OUT_HELP)
    compare.add_argument("--force", action="store_true",
                         help="replace an existing --out folder whole, even one not written by oed")
    compare.add_argument("--threshold", type=positive_float, metavar="E",
                         help="error norm for the convergence time (default 0.005 m for com)")
    compare.add_argument("--jobs", type=non_negative_int, default=0, metavar="J",
                         help="worker processes (default 0: one per core)")
    compare.add_argument("--executor", choices=["local", "dask"], default="local",
                         help="local worker processes (default) or a Dask cluster")
    compare.add_argument("--scheduler", metavar="ADDRESS",
                         help="Dask scheduler address, e.g. tcp://10.0.0.2:8786 (with --executor dask)")
    compare.add_argument("--seed", type=non_negative_int, metavar="S", help="overrides multistart.seed")
    compare.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    compare.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    tqdm.monitor_interval = 0  # no monitor thread: the starts' workers are forked from here

    from oed.reports import plots
    from oed.reports.output import write_atomically, write_json
    from oed.simulate.compare import run_campaign, summary
    from oed.spec import load_spec

    if args.executor == "dask" and not args.scheduler:
        raise OedError("--executor dask needs --scheduler ADDRESS (e.g. tcp://127.0.0.1:8786)")
    replacing = check_out(args, "compare")
    spec = load_spec(args.spec)
    if args.seed is not None:
        spec = dataclasses.replace(spec, multistart=dataclasses.replace(spec.multistart, seed=args.seed))
    threshold = args.threshold if args.threshold is not None else default_threshold(spec)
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
              f"final ‖error‖ {m['error_norm_final']:.3g} {unit}  "
              f"time to stay < {threshold:g} {unit}: {time}")
    wrote(args, replacing)
    return 0


def default_threshold(spec) -> float:
    """5 mm for the centre of mass (the seed's); otherwise 10 % of the largest true parameter."""
    from oed.simulate.compare import truth_and_quantity

    if spec.phase.value == "com":
        return 0.005
    _, theta, _ = truth_and_quantity(spec)
    return 0.1 * float(abs(theta).max())

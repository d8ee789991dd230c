"""Where a Panda start's iterations go, and whether another Ipopt setting would need fewer.

For one spec (default problems/panda_com.yaml) and the design's own first ``--starts`` random
starts and Gramian scale, it prints, in one run:

1. the shipped settings' iterations per start, split into the first solve and the refinement's
   warm-started rounds, with Ipopt's own time beside the function evaluations' time;
2. each variant of the Ipopt settings (the barrier strategy and its oracle, the linear solver's
   ordering and pivoting, the NLP scaling, the Gramian scale s) from the same starts: iterations,
   time per start, best and median λ_min, and how many starts converged, each as a ratio to the
   shipped settings (the baseline) in the same run.

A variant is only better if it needs fewer iterations *and* keeps λ_min: the design is nonconvex,
so a setting that lands other starts on other local optima changes λ_min as well.

    python benchmarks/iterations.py [SPEC] [--starts 4] [--variants barrier,ordering,...]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from _machine import machine, version  # noqa: E402

from oed.design.problem import DesignProblem  # noqa: E402
from oed.design.refine import refine  # noqa: E402
from oed.design.starts import random_starts  # noqa: E402
from oed.spec import load_spec  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

#: name → (Ipopt options to add, factor on the Gramian scale s)
VARIANTS: dict[str, tuple[dict, float]] = {
    "barrier monotone, μ₀ 0.1": ({"ipopt.mu_strategy": "monotone", "ipopt.mu_init": 0.1}, 1.0),
    "barrier monotone, μ₀ 1e-3": ({"ipopt.mu_strategy": "monotone", "ipopt.mu_init": 1e-3}, 1.0),
    "adaptive, oracle probing": ({"ipopt.mu_oracle": "probing"}, 1.0),
    "adaptive, oracle loqo": ({"ipopt.mu_oracle": "loqo"}, 1.0),
    "MUMPS ordering AMF": ({"ipopt.mumps_pivot_order": 2}, 1.0),
    "MUMPS ordering METIS": ({"ipopt.mumps_pivot_order": 5}, 1.0),
    "MUMPS pivot tolerance 1e-8": ({"ipopt.mumps_pivtol": 1e-8}, 1.0),
    "linear solver SPRAL": ({"ipopt.linear_solver": "spral"}, 1.0),
    "no NLP scaling": ({"ipopt.nlp_scaling_method": "none"}, 1.0),
    "NLP scaling max gradient 30": ({"ipopt.nlp_scaling_max_gradient": 30.0}, 1.0),
    "NLP scaling max gradient 10": ({"ipopt.nlp_scaling_max_gradient": 10.0}, 1.0),
    "NLP scaling max gradient 3": ({"ipopt.nlp_scaling_max_gradient": 3.0}, 1.0),
    "NLP scaling max gradient 1": ({"ipopt.nlp_scaling_max_gradient": 1.0}, 1.0),
    "inertia correction: decrease 0.9": ({"ipopt.perturb_dec_fact": 0.9}, 1.0),
    "inertia correction: decrease 0.1": ({"ipopt.perturb_dec_fact": 0.1}, 1.0),
    "inertia correction: decrease 0.03": ({"ipopt.perturb_dec_fact": 0.03}, 1.0),
    "Gramian scale s × 0.1": ({}, 0.1),
    "Gramian scale s × 10": ({}, 10.0),
    "Gramian scale s × 100": ({}, 100.0),
    "stop when acceptable: tol 1e-4 for 5 iterations": (
        {"ipopt.acceptable_tol": 1e-4, "ipopt.acceptable_iter": 5}, 1.0),
    "stop when acceptable: tol 1e-3, objective change 1e-5, 3 iterations": (
        {"ipopt.acceptable_tol": 1e-3, "ipopt.acceptable_iter": 3,
         "ipopt.acceptable_obj_change_tol": 1e-5}, 1.0),
}


def run_starts(problem: DesignProblem, starts: list[np.ndarray], scale: float) -> list[dict]:
    """Each start's first Ipopt solve (iterations, seconds, λ_min, converged)."""
    rows = []
    for x0 in starts:
        x, _, stats, seconds = problem.run_ipopt(x0, problem.nlp_parameter(x0, scale))
        rows.append({"iterations": int(stats["iter_count"]), "seconds": seconds,
                     "lambda_min": float(np.linalg.eigvalsh(problem.gramian(x))[0]),
                     "converged": bool(stats["success"]),
                     "function_s": sum(v for k, v in stats.items() if k.startswith("t_wall_nlp"))})
    return rows


def shipped_breakdown(problem: DesignProblem, starts: list[np.ndarray], scale: float) -> None:
    """The shipped settings: first solve and refinement rounds, Ipopt's time and the functions'."""
    print("\n| start | first solve: iterations | refinement rounds | their iterations | "
          "the start's wall s (solve and rounds) | first solve: function evaluations s | Ipopt's own s |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for k, x0 in enumerate(starts):
        first = run_starts(problem, [x0], scale)[0]
        started = time.perf_counter()
        refined = refine(problem, x0, problem.nlp_parameter(x0, scale))
        wall = time.perf_counter() - started
        rounds_iterations = refined.iterations - first["iterations"]
        print(f"| {k} | {first['iterations']} | {refined.rounds} | {rounds_iterations} | {wall:.2f} | "
              f"{first['function_s']:.2f} | {first['seconds'] - first['function_s']:.2f} |")


def summary(rows: list[dict]) -> dict:
    lam = [r["lambda_min"] for r in rows]
    return {"iterations": sum(r["iterations"] for r in rows) / len(rows),
            "seconds": float(np.median([r["seconds"] for r in rows])),
            "best": max(lam), "median": float(np.median(lam)),
            "converged": sum(r["converged"] for r in rows)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("spec", nargs="?", type=Path, default=ROOT / "problems" / "panda_com.yaml")
    parser.add_argument("--starts", type=int, default=4, help="the first N of the design's starts")
    parser.add_argument("--variants", default="", help="comma-separated substrings of variant names (all)")
    args = parser.parse_args()
    print(f"# {args.spec.name}: {version()}; {machine()}")
    spec = load_spec(args.spec)
    problem = DesignProblem(spec)
    shipped = problem.build_solver()
    starts = random_starts(problem, spec.multistart.starts, spec.multistart.seed)
    scale = problem.gramian_scale(starts)  # the design's own: over all its starts
    starts = starts[: args.starts]
    shipped_breakdown(problem, starts, scale)
    baseline = summary(run_starts(problem, starts, scale))
    wanted = [w.strip() for w in args.variants.split(",") if w.strip()]
    print(f"\n| settings ({len(starts)} starts) | iterations / start | ratio | time / start (median) | "
          "ratio | λ_min best | ratio | λ_min median | ratio | converged |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")

    def line(name: str, s: dict) -> None:
        print(f"| {name} | {s['iterations']:.0f} | {s['iterations'] / baseline['iterations']:.2f} | "
              f"{s['seconds']:.2f} s | {s['seconds'] / baseline['seconds']:.2f} | {s['best']:.4g} | "
              f"{s['best'] / baseline['best']:.3f} | {s['median']:.4g} | "
              f"{s['median'] / baseline['median']:.3f} | {s['converged']}/{len(starts)} |", flush=True)

    line("shipped (baseline)", baseline)
    for name, (options, factor) in VARIANTS.items():
        if wanted and not any(w in name for w in wanted):
            continue
        problem.ipopt = shipped.with_options(**options) if options else shipped
        line(name, summary(run_starts(problem, starts, scale * factor)))
    problem.ipopt = shipped


if __name__ == "__main__":
    main()

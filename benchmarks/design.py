"""Benchmark of `oed design`: build and solve times, λ_min optimal vs random, and SLSQP baseline.

For each spec (default: problems/panda_com.yaml and problems/paper_com.yaml) it prints, in one
run: the symbolic build time, the Ipopt solve time per start (median over --starts), λ_min of
the optimum vs the median random start, and the same problem (same nodes, limits and starts)
solved by scipy.optimize.minimize(method="SLSQP") with finite-difference gradients, as time and
λ_min ratios.

    python benchmarks/design.py [--starts 5] [--baseline-starts 2] [SPEC ...]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from oed.design import FEASIBILITY_TOLERANCE, DesignProblem, random_starts
from oed.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent


def slsqp(problem: DesignProblem, x0: np.ndarray, max_iter: int) -> tuple[float, float, bool]:
    """max λ_min(G(x)) under the node limits with SLSQP and finite differences: (λ_min, s, feasible)."""
    lower, upper = problem.limit_lower, problem.limit_upper
    finite_low, finite_up = np.isfinite(lower), np.isfinite(upper)
    scale = np.trace(problem.gramian(x0)) / problem.phase.n_parameters

    def objective(x):
        return -np.linalg.eigvalsh(problem.gramian(x))[0] / scale

    def inequalities(x):
        g = problem.limit_values(x)
        return np.r_[(g - lower)[finite_low], (upper - g)[finite_up]]

    bounds = list(zip(np.where(np.isfinite(problem._x_lower), problem._x_lower, None),
                      np.where(np.isfinite(problem._x_upper), problem._x_upper, None), strict=True))
    constraints = [{"type": "ineq", "fun": inequalities}] if lower.size else []
    started = time.perf_counter()
    result = minimize(objective, x0, method="SLSQP", bounds=bounds, constraints=constraints,
                      options={"maxiter": max_iter, "ftol": 1e-8})
    elapsed = time.perf_counter() - started
    x = np.clip(result.x, problem._x_lower, problem._x_upper)
    return float(np.linalg.eigvalsh(problem.gramian(x))[0]), elapsed, (
        problem.node_violation(x) <= FEASIBILITY_TOLERANCE)


def run(spec_path: Path, starts: int, baseline_starts: int, max_iter: int) -> None:
    spec = load_spec(spec_path)
    spec = dataclasses.replace(spec, multistart=dataclasses.replace(spec.multistart, starts=starts))
    problem = DesignProblem(spec)
    initial = random_starts(problem, starts, spec.multistart.seed)
    scale = problem.gramian_scale(initial)
    results = [problem.solve(x0, scale, k) for k, x0 in enumerate(initial)]
    random_lambda = np.array([r.criteria_initial["lambda_min"] for r in results])
    optimal_lambda = np.array([r.criteria["lambda_min"] for r in results])
    solve_times = np.array([r.solve_time_s for r in results])
    feasible = [r.node_violation <= FEASIBILITY_TOLERANCE for r in results]
    print(f"\n== {spec.name} ({spec_path}) ==")
    print(f"build time                 {problem.build_time_s:8.2f} s")
    print(f"Ipopt solve per start      {np.median(solve_times):8.2f} s median "
          f"(min {solve_times.min():.2f}, max {solve_times.max():.2f}, {starts} starts)")
    print(f"λ_min optimal (best)       {optimal_lambda.max():10.4g}")
    print(f"λ_min random (median)      {np.median(random_lambda):10.4g}   "
          f"ratio best/median random = {optimal_lambda.max() / np.median(random_lambda):.1f}×")
    print(f"λ_min optimal median       {np.median(optimal_lambda):10.4g}   "
          f"feasible {sum(feasible)}/{starts}, "
          f"statuses {sorted({r.status for r in results})}")
    print(f"-- SLSQP baseline (finite differences), first {baseline_starts} starts --")
    for k in range(baseline_starts):
        lam, seconds, ok = slsqp(problem, initial[k], max_iter)
        ours = results[k]
        print(f"start {k}: Ipopt {ours.solve_time_s:7.2f} s λ_min {ours.criteria['lambda_min']:10.4g} | "
              f"SLSQP {seconds:7.2f} s λ_min {lam:10.4g} feasible {ok} | "
              f"time ratio SLSQP/Ipopt {seconds / ours.solve_time_s:6.1f}×, "
              f"λ_min ratio Ipopt/SLSQP {ours.criteria['lambda_min'] / lam:6.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("specs", nargs="*", type=Path,
                        default=[ROOT / "problems" / "panda_com.yaml", ROOT / "problems" / "paper_com.yaml"])
    parser.add_argument("--starts", type=int, default=5)
    parser.add_argument("--baseline-starts", type=int, default=2)
    parser.add_argument("--slsqp-max-iter", type=int, default=200)
    args = parser.parse_args()
    for spec in args.specs:
        run(spec, args.starts, args.baseline_starts, args.slsqp_max_iter)


if __name__ == "__main__":
    main()

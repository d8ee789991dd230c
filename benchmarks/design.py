"""Benchmark of `oed design`: build and solve times, λ_min optimal vs random, and SLSQP baseline.

For each spec (default: every Panda spec and problems/paper_com.yaml) it prints, in one run:
the symbolic build time, the Ipopt solve time per start (median over --starts), λ_min of the
optimum vs the median random start, and, for the specs in --baseline (default panda_com and
paper_com), the same problem (same nodes, limits and starts) solved by
scipy.optimize.minimize(method="SLSQP") with finite-difference gradients, as time and λ_min
ratios. Every time is the fastest of --repeats runs of the same solve. A last table puts every
spec's time per start beside panda_com's, and, for panda_full, the same spec with its
parameters in raw SI units (parameter_scales all 1: the criterion before issue 8). Then
panda_com holding a 25 cm cylinder (--object-length), with collision constraints on and off:
time per start, λ_min and the closest mesh approach of every optimum, side by side, the proxy
covering each body with at most --capsules capsules (collision.capsules; default the spec's).
With --compiled (or alone with --compiled-only): every spec designed with its derivatives
compiled (oed.design.compiled, a cold cache, so the build includes the compilation) and in
CasADi's virtual machine, from the same starts: build, time per start, iterations, and λ_min
of the design and of the trajectory as written (after the spec's timing), side by side.

    python benchmarks/design.py [--starts 8] [--baseline-starts 8] [--object-length 0.25] [SPEC ...]
    python benchmarks/design.py --compiled-only --starts 2
    python benchmarks/design.py --collision-only --capsules 3 --starts 4 --repeats 1
    python benchmarks/design.py --jobs-only 2 --starts 8

With --jobs-only J: a whole design of each spec (--starts starts, built and compiled first) on
one process and on J worker processes (``oed design --jobs``), wall time side by side, and
whether every start came out the same.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # as the oed command sets it

import casadi as ca  # noqa: E402
import numpy as np  # noqa: E402
from _machine import machine, version  # noqa: E402
from scipy.optimize import minimize  # noqa: E402

from oed.collision.check import for_spec  # noqa: E402
from oed.design.multistart import design  # noqa: E402
from oed.design.problem import FEASIBILITY_TOLERANCE, DesignProblem, random_starts  # noqa: E402
from oed.design.sampling import proxy_samples, sample  # noqa: E402
from oed.reports.design_report import design_report  # noqa: E402
from oed.spec import Shape, load_spec  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def slsqp(problem: DesignProblem, x0: np.ndarray, max_iter: int) -> tuple[float, float, bool, str]:
    """max λ_min(G(x)) under the node limits with SLSQP and finite differences:
    (λ_min, seconds, feasible, SLSQP's exit message)."""
    lower, upper = problem.limit_lower, problem.limit_upper
    finite_low, finite_up = np.isfinite(lower), np.isfinite(upper)
    scale = np.trace(problem.gramian(x0)) / problem.phase.n_parameters

    def objective(x):
        return -np.linalg.eigvalsh(problem.gramian(x))[0] / scale

    def inequalities(x):
        g = problem.limit_values(x)
        return np.r_[(g - lower)[finite_low], (upper - g)[finite_up]]

    bounds = list(zip(np.where(np.isfinite(problem.x_lower), problem.x_lower, None),
                      np.where(np.isfinite(problem.x_upper), problem.x_upper, None), strict=True))
    constraints = [{"type": "ineq", "fun": inequalities}] if lower.size else []
    started = time.perf_counter()
    result = minimize(objective, x0, method="SLSQP", bounds=bounds, constraints=constraints,
                      options={"maxiter": max_iter, "ftol": 1e-8})
    elapsed = time.perf_counter() - started
    x = np.clip(result.x, problem.x_lower, problem.x_upper)
    return float(np.linalg.eigvalsh(problem.gramian(x))[0]), elapsed, (
        problem.node_violation(x) <= FEASIBILITY_TOLERANCE), str(result.message)


class _Iterates(ca.Callback):
    """Ipopt iteration callback that keeps every iterate's decision vector."""

    def __init__(self, sizes: dict[str, int]) -> None:
        ca.Callback.__init__(self)
        self.sizes, self.iterates = sizes, []
        self.construct("iterates", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense(self.sizes[ca.nlpsol_out(i)], 1)

    def eval(self, arg):
        self.iterates.append(np.asarray(arg[0]).reshape(-1).copy())
        return [0]


def time_to_reach(problem: DesignProblem, x0: np.ndarray, scale: float, target: float,
                  repeats: int) -> float | None:
    """Wall time s Ipopt needs, from x0, to its first iterate inside the node limits with
    λ_min ≥ target (None if no iterate of the first solve gets there).

    Ipopt is deterministic: one run records the iterates, and the time is that of a run
    stopped by max_iter at that iterate (fastest of ``repeats``), without the callback.
    """
    solver = problem.ipopt
    n_w, n_g = solver.solver.size_in("x0")[0], solver.solver.size_in("lbg")[0]
    sizes = {"x": n_w, "f": 1, "g": n_g, "lam_x": n_w, "lam_g": n_g, "lam_p": solver.solver.size_in("p")[0]}
    recorder = _Iterates(sizes)
    try:
        problem.ipopt = solver.with_options(iteration_callback=recorder)
        problem.run_ipopt(x0, scale)
        reached = None
        for k, w in enumerate(recorder.iterates):
            x = np.clip(w[: problem.n_x], problem.x_lower, problem.x_upper)
            if (problem.node_violation(x) <= FEASIBILITY_TOLERANCE
                    and np.linalg.eigvalsh(problem.gramian(x))[0] >= target):
                reached = k
                break
        if reached is None:
            return None
        problem.ipopt = solver.with_options(**{"ipopt.max_iter": max(reached, 1)})

        def stopped_run():
            x, _, _, seconds = problem.run_ipopt(x0, scale)
            return x, seconds

        x, seconds = best_of(repeats, stopped_run)
        assert np.allclose(x, np.clip(recorder.iterates[reached][: problem.n_x], problem.x_lower,
                                      problem.x_upper)), "the stopped run left the recorded path"
        return seconds
    finally:
        problem.ipopt = solver


def best_of(repeats: int, run_once):
    """The result of ``run_once()`` with the least time (its [1] item) over ``repeats`` runs."""
    return min((run_once() for _ in range(repeats)), key=lambda result: result[1])


def run(spec_path: Path, starts: int, baseline_starts: int, max_iter: int, repeats: int,
        raw: bool = False) -> dict:
    """One spec's figures (printed), returned for the summary table. ``raw``: the parameters in
    SI units (parameter_scales all 1)."""
    spec = load_spec(spec_path)
    spec = dataclasses.replace(spec, multistart=dataclasses.replace(spec.multistart, starts=starts))
    if raw:
        spec = dataclasses.replace(spec, name=f"{spec.name} (raw SI units)",
                                   parameter_scales=(1.0,) * spec.phase.n_parameters)
    problem = DesignProblem(spec)
    initial = random_starts(problem, starts, spec.multistart.seed)
    scale = problem.gramian_scale(initial)
    # Each start is solved `repeats` times and timed by its fastest run (the runs give the
    # same result; this VM's timings vary by up to 2× from run to run). SLSQP likewise.
    results = [best_of(repeats, lambda x0=x0, k=k: (r := problem.solve(x0, scale, k), r.solve_time_s))[0]
               for k, x0 in enumerate(initial)]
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
    figures = {"name": spec.name, "build": problem.build_time_s, "solve": float(np.median(solve_times)),
               "best": float(optimal_lambda.max()), "random": float(np.median(random_lambda)),
               "feasible": sum(feasible), "starts": starts}
    if baseline_starts == 0:
        return figures
    compared = min(baseline_starts, starts)
    print(f"-- SLSQP baseline (finite differences), first {compared} starts --")
    # Two comparisons. Whole solves: where SLSQP converged inside the limits to a λ_min ≤
    # Ipopt's, both times are times to an optimum and Ipopt's is at least as good. Time to
    # the same λ_min: wherever SLSQP ended inside the limits, the time Ipopt needs to an
    # iterate inside the limits at SLSQP's final λ_min, against SLSQP's time to get there.
    whole, same_level = [], []
    for k in range(compared):
        lam, seconds, ok, message = best_of(repeats, lambda k=k: slsqp(problem, initial[k], max_iter))
        ours = results[k]
        ours_lambda = ours.criteria["lambda_min"]
        if ok and message.startswith("Optimization terminated successfully") and ours_lambda >= lam:
            whole.append(seconds / ours.solve_time_s)
        reach = time_to_reach(problem, initial[k], scale, lam, repeats) if ok else None
        if reach is not None:
            same_level.append(seconds / reach)
        print(f"start {k}: Ipopt {ours.solve_time_s:6.3f} s λ_min {ours_lambda:10.4g} | "
              f"SLSQP {seconds:6.2f} s λ_min {lam:10.4g} {'inside' if ok else 'OUTSIDE'} the limits "
              f"({message}) | time SLSQP/Ipopt {seconds / ours.solve_time_s:5.1f}×, "
              f"λ_min Ipopt/SLSQP {ours_lambda / lam:5.2f}"
              + (f" | Ipopt at SLSQP's λ_min after {reach:6.3f} s: {seconds / reach:5.1f}×" if reach else ""))
    for label, ratios in (("whole solves, SLSQP converged to a λ_min ≤ Ipopt's", whole),
                          ("time to SLSQP's final λ_min inside the limits", same_level)):
        if ratios:
            print(f"Ipopt vs SLSQP, {label} ({len(ratios)} of {compared} starts): "
                  f"median {np.median(ratios):.1f}×, min {min(ratios):.1f}×, max {max(ratios):.1f}×")
        else:
            print(f"Ipopt vs SLSQP, {label}: no start to compare")
    return figures


def collision_on_off(spec_path: Path, length: float, starts: int, repeats: int,
                     capsules: int | None = None) -> None:
    """The spec holding a cylinder of ``length`` m (radius 3 cm) along the sensor's z axis, designed
    with collision constraints on and off from the same starts, the proxy with at most
    ``capsules`` per body (``collision.capsules``): the build (with any compilation), per start
    the solve time, λ_min and the closest approach of the meshes (coal, at the output rate),
    then the ratios."""
    base = load_spec(spec_path)
    capsules = base.collision.capsules if capsules is None else capsules
    rod = Shape("cylinder", (0.03, length), (0.0, 0.0, length / 2))
    base = dataclasses.replace(base, object=dataclasses.replace(base.object, shape=rod),
                               multistart=dataclasses.replace(base.multistart, starts=starts),
                               collision=dataclasses.replace(base.collision, capsules=capsules))
    print(f"\n== {base.name} holding a {100 * length:.0f} cm cylinder: collision constraints on and off, "
          f"collision.capsules: {capsules} (at most {capsules} capsule{'s' * (capsules > 1)} per body "
          "and capsule pairs per row) ==")
    figures = {}
    for constrain in (True, False):
        spec = dataclasses.replace(base, collision=dataclasses.replace(base.collision, constrain=constrain))
        problem = DesignProblem(spec)
        problem.build_solver()  # the derivatives, compiled unless cached: apart from the starts' times
        print(f"constraints {'on ' if constrain else 'off'}: build {problem.build_time_s:.1f} s "
              "(with the compilation unless the cache held it)")
        initial = random_starts(problem, starts, spec.multistart.seed)
        scale = problem.gramian_scale(initial)
        meshes = for_spec(spec)
        rows = []
        for k, x0 in enumerate(initial):
            def solve_once(x0=x0, k=k, problem=problem, scale=scale):
                result = problem.solve(x0, scale, k)
                return result, result.solve_time_s

            result = best_of(repeats, solve_once)[0]
            trajectory = sample(problem, result.x, spec.output_rate)
            closest = meshes.closest(trajectory.t, trajectory.q)
            proxy = proxy_samples(problem, trajectory).get("collision_proxy")
            least = float(proxy[0].min()) if proxy else np.nan
            rows.append((result.solve_time_s, result.criteria["lambda_min"], closest.distance_m,
                         result.node_violation <= FEASIBILITY_TOLERANCE, least))
            print(f"constraints {'on ' if constrain else 'off'} start {k}: {result.solve_time_s:6.2f} s, "
                  f"λ_min {result.criteria['lambda_min']:10.4g}, closest {closest.distance_m * 1000:7.1f} mm "
                  f"({'–'.join(closest.pair)} at {closest.time_s:.2f} s), {result.status}"
                  + (f", proxy's least {1000 * least:.1f} mm" if proxy else ""))
        figures[constrain] = np.array(rows)
    on, off = figures[True], figures[False]
    margin = base.collision.margin
    for label, f in (("on", on), ("off", off)):
        print(f"constraints {label:3s}: solve per start {np.median(f[:, 0]):6.2f} s median, "
              f"λ_min best {f[:, 1].max():10.4g}, optima closer than the {1000 * margin:.0f} mm margin "
              f"{int(np.sum(f[:, 2] < margin))}/{starts}")
    print(f"on/off: time per start {np.median(on[:, 0]) / np.median(off[:, 0]):.2f}×, "
          f"λ_min best {on[:, 1].max() / off[:, 1].max():.2f}×")
    # where the proxy reaches the margin (within 1 mm) the constraint binds: the meshes' clearance
    # above the margin there is the proxy's conservatism
    binding = on[:, 4] <= margin + 1e-3
    excess = 1000 * (on[binding, 2] - margin)
    print(f"constraints on: the proxy binds at {int(binding.sum())}/{starts} optima; there the meshes clear "
          f"the margin by {', '.join(f'{e:.1f}' for e in excess)} mm, within 20 mm: "
          f"{int(np.sum(excess <= 20))}/{int(binding.sum())}")


def compiled_against_vm(spec_path: Path, starts: int, capsules: int | None = None) -> list[dict]:
    """One spec designed from the same ``starts`` with compiled derivatives (a cold cache) and in
    the virtual machine (``capsules``: its collision.capsules, None for the spec's): its figures
    for the table, printed as they come."""
    base = load_spec(spec_path)
    spec = dataclasses.replace(base, multistart=dataclasses.replace(base.multistart, starts=starts))
    if capsules is not None:
        spec = dataclasses.replace(spec, collision=dataclasses.replace(spec.collision, capsules=capsules))
    rows = []
    with tempfile.TemporaryDirectory() as cache:
        os.environ["OED_CACHE_DIR"] = cache
        for setting, label in (("1", "compiled"), ("0", "virtual machine")):
            os.environ["OED_COMPILE"] = setting
            problem = DesignProblem(spec)
            result = design(spec, problem=problem)
            written = design_report(problem, result).payload
            times = [s.solve_time_s for s in result.starts]
            row = {"name": spec.name, "how": label, "build": problem.build_time_s,
                   "solve": float(np.median(times)), "iterations": [s.iterations for s in result.starts],
                   "designed": result.best.design_criteria["lambda_min"], "written": written["lambda_min"]}
            print(f"{spec.name} {label:15s}: build {row['build']:6.1f} s, per start {row['solve']:6.2f} s "
                  f"median, iterations {row['iterations']}, λ_min designed {row['designed']:.6g}, "
                  f"written {row['written']:.6g}")
            rows.append(row)
    os.environ.pop("OED_CACHE_DIR")
    os.environ.pop("OED_COMPILE")
    return rows


def compiled_table(rows: list[dict], default_starts: int = 8) -> None:
    """The table; a default design on a new machine is estimated as the build (with the
    compilation, the cache being cold) plus ``default_starts`` times the median start."""
    print("\n| spec | build compiled / VM | per start compiled / VM | VM ÷ compiled | iterations "
          f"(same?) | λ_min designed | λ_min written | a first design of {default_starts} starts, compiled "
          "(cold cache) / VM | VM ÷ compiled |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for fast, vm in zip(rows[::2], rows[1::2], strict=True):
        same = "same" if fast["iterations"] == vm["iterations"] else "DIFFER"
        first_fast = fast["build"] + default_starts * fast["solve"]
        first_vm = vm["build"] + default_starts * vm["solve"]
        print(f"| {vm['name']} | {fast['build']:.1f} / {vm['build']:.1f} s | "
              f"{fast['solve']:.2f} / {vm['solve']:.2f} s | {vm['solve'] / fast['solve']:.1f}× | "
              f"{same} | {fast['designed']:.6g} / {vm['designed']:.6g} | "
              f"{fast['written']:.6g} / {vm['written']:.6g} | {first_fast:.0f} / {first_vm:.0f} s | "
              f"{first_vm / first_fast:.2f}× |")


def jobs_against_one(spec_path: Path, starts: int, jobs: int) -> dict:
    """A whole multistart design (``starts`` starts, the problem built and compiled beforehand)
    on one process and on ``jobs`` worker processes: wall time of each and whether every start
    came out the same."""
    spec = load_spec(spec_path)
    spec = dataclasses.replace(spec, multistart=dataclasses.replace(spec.multistart, starts=starts))
    DesignProblem(spec).build_solver()  # the compilation, once (cached), outside both timings
    timed = {}
    for count in (1, jobs):
        problem = DesignProblem(spec)  # fresh: nothing built by one run is inherited by the other
        problem.build_solver()
        started = time.perf_counter()
        result = design(spec, problem=problem, jobs=count)
        timed[count] = (time.perf_counter() - started, result)
    (one, serial), (many, parallel) = timed[1], timed[jobs]
    same = all(np.array_equal(a.x, b.x) for a, b in zip(serial.starts, parallel.starts, strict=True))
    print(f"{spec_path.stem}: {starts} starts, 1 process {one:.1f} s, {jobs} processes {many:.1f} s, "
          f"same starts: {same}", flush=True)
    return {"name": spec_path.stem, "one": one, "many": many, "same": same,
            "best": serial.best.design_criteria["lambda_min"]}


def jobs_table(rows: list[dict], jobs: int) -> None:
    print(f"\n| spec | whole design, 1 process | {jobs} worker processes | 1 ÷ {jobs} | "
          "every start the same | λ_min best |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        print(f"| {r['name']} | {r['one']:.1f} s | {r['many']:.1f} s | {r['one'] / r['many']:.2f}× | "
              f"{'yes' if r['same'] else 'NO'} | {r['best']:.6g} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    names = ("panda_com", "panda_com_bspline", "panda_inertia", "panda_full", "paper_com")
    parser.add_argument("specs", nargs="*", type=Path,
                        default=[ROOT / "problems" / f"{n}.yaml" for n in names])
    parser.add_argument("--baseline", nargs="*", default=["panda_com", "paper_com"],
                        help="specs (by name) that also get the SLSQP baseline")
    parser.add_argument("--no-raw-full", action="store_true",
                        help="skip panda_full in raw SI units (the criterion before issue 8)")
    parser.add_argument("--starts", type=int, default=8)
    parser.add_argument("--baseline-starts", type=int, default=8)
    parser.add_argument("--slsqp-max-iter", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3,
                        help="time each solve (both methods) as the fastest of this many runs")
    parser.add_argument("--object-length", type=float, default=0.25,
                        help="m, the cylinder panda_com holds for the collision on/off table (0: skip it)")
    parser.add_argument("--collision-only", action="store_true", help="only the collision on/off table")
    parser.add_argument("--capsules", type=int, choices=(1, 2, 3), default=None,
                        help="collision.capsules (capsules at most per body and capsule pairs per row) "
                             "for the collision on/off and compiled tables (default: the spec's)")
    parser.add_argument("--compiled", action="store_true",
                        help="also the compiled-against-virtual-machine table for every spec")
    parser.add_argument("--compiled-only", action="store_true", help="only that table")
    parser.add_argument("--jobs-only", type=int, metavar="J", default=0,
                        help="only a whole design of every spec (--starts starts) on 1 process and on J")
    args = parser.parse_args()
    print(f"# benchmarks/design.py: {version()}; {machine()}")
    if args.jobs_only:
        rows = [jobs_against_one(spec, args.starts, args.jobs_only) for spec in args.specs]
        jobs_table(rows, args.jobs_only)
        return
    if args.compiled or args.compiled_only:
        rows = [row for spec in args.specs for row in compiled_against_vm(spec, args.starts, args.capsules)]
        compiled_table(rows)
        if args.compiled_only:
            return
    if args.collision_only:
        collision_on_off(ROOT / "problems" / "panda_com.yaml", args.object_length, args.starts, args.repeats,
                         args.capsules)
        return
    rows = []
    for spec in args.specs:
        baseline = args.baseline_starts if spec.stem in args.baseline else 0
        rows.append(run(spec, args.starts, baseline, args.slsqp_max_iter, args.repeats))
        if spec.stem == "panda_full" and not args.no_raw_full:
            rows.append(run(spec, args.starts, 0, args.slsqp_max_iter, args.repeats, raw=True))
    com = next((r for r in rows if r["name"] == "panda_com"), None)
    print("\n| spec | build | solve / start (median) | vs panda_com per start | λ_min best / median random "
          "| feasible |")
    print("| --- | --- | --- | --- | --- | --- |")
    for r in rows:
        versus = f"{r['solve'] / com['solve']:.1f}×" if com else "–"
        print(f"| {r['name']} | {r['build']:.2f} s | {r['solve']:.2f} s | {versus} | "
              f"{r['best']:.4g} / {r['random']:.4g} = {r['best'] / r['random']:.3g}× | "
              f"{r['feasible']}/{r['starts']} |")
    if args.object_length > 0:
        collision_on_off(ROOT / "problems" / "panda_com.yaml", args.object_length, args.starts, args.repeats,
                         args.capsules)


if __name__ == "__main__":
    main()

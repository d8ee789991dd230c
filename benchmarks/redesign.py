"""Benchmark of nuisance-aware design: the object's errors after `oed diagnose`, plain vs aware design.

For each of bias, delay and misalignment it designs the spec twice (the plain design, the
same for every effect, and the nuisance-aware one: the same spec with ``nuisance: [that
effect]``, which maximises λ_min of the object block's Schur complement), simulates logs of
a known object along each design (one period at the spec's output rate, joint form in joint
space; `oed.simulate.measurements.simulate_measurements`) with the effect injected at a small and at a
large size, runs the measured-data loop (`oed.identify.diagnose.diagnose`, default options: every
candidate effect, mass unknown) on each log and prints, per (effect, size) row, the medians
over the noise seeds of the mass, COM and inertia errors for both designs side by side, with
their ratio plain / aware (> 1: the aware design is better). The noise seeds are the same
for both designs of a row (paired: same effect, same noise draw, only the motion differs).
Beside them, the design-side figure: λ_min of the object's marginal information (Schur
complement after the effect's parameters), both designs evaluated with the nuisance-aware
problem. Issue's target: aware lower in every row, ≥ 2× lower where the effect is large.
Also printed: the standard deviations the loop reports for its estimates (a steadier figure
than a few seeds' errors), and the errors per seed.

Designs are computed once per (effect, design kind) in this process; nothing is cached on
disk.

    python benchmarks/redesign.py [--seeds 3] [--starts 3] [--quick] [--spec problems/panda_com.yaml]
"""

from __future__ import annotations

import os

# As oed/__init__.py does (set here too, before numpy loads): BLAS threads cost more than
# they save on the loop's small dense blocks on this 2-core machine.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import datetime  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from _machine import machine, version  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

from oed.design.multistart import design
from oed.design.problem import FEASIBILITY_TOLERANCE, DesignProblem
from oed.errors import OedError
from oed.identify.diagnose import diagnose, report_payload
from oed.simulate.measurements import (
    Acquisition,
    GroundTruth,
    motion_from_problem,
    parse_effects,
    simulate_measurements,
)
from oed.spec import load_spec

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_SPEC = ROOT / "problems" / "panda_com.yaml"

# The true object (as benchmarks/diagnose.py): off-axis principal axes, and not the spec's
# nominal object (1 kg, COM (0, 0, 5 cm)) the designs linearise about.
TRUE_INERTIA = (Rotation.from_rotvec([0.3, -0.2, 0.4]).as_matrix() @ np.diag([4e-3, 7e-3, 9e-3])
                @ Rotation.from_rotvec([0.3, -0.2, 0.4]).as_matrix().T)
TRUTH = GroundTruth(mass=1.2, com=(0.03, -0.02, 0.07), inertia=TRUE_INERTIA)

# Fixed unit directions (no axis-aligned special case).
FORCE_AXIS = np.array([2.0, -1.0, 2.0]) / 3.0
TORQUE_AXIS = np.array([1.0, 2.0, -2.0]) / 3.0
ROTATION_AXIS = np.array([1.0, 2.0, 2.0]) / 3.0


def bias_text(force: float, torque: float) -> str:
    return "bias=" + ",".join(f"{v:.6g}" for v in np.r_[force * FORCE_AXIS, torque * TORQUE_AXIS])


def misalignment_text(degrees: float) -> str:
    return "misalignment=" + ",".join(f"{v:.6g}" for v in np.deg2rad(degrees) * ROTATION_AXIS)


# (effect, size label, large?, effect in `oed simulate --effect` syntax, SI units)
ROWS = [
    ("bias", "0.5 N, 0.02 N·m", False, bias_text(0.5, 0.02)),
    ("bias", "5 N, 0.2 N·m", True, bias_text(5.0, 0.2)),
    ("delay", "2 ms", False, "delay=0.002"),
    ("delay", "20 ms", True, "delay=0.02"),
    ("misalignment", "0.5°", False, misalignment_text(0.5)),
    ("misalignment", "5°", True, misalignment_text(5.0)),
]
EFFECTS = tuple(dict.fromkeys(row[0] for row in ROWS))


def errors(estimate: dict) -> tuple[float, float, float]:
    """(mass error g, COM error mm (norm), inertia error ‖I − I_true‖_F / ‖I_true‖_F, about the COM)."""
    mass = abs(estimate["mass"] - TRUTH.mass) * 1e3
    com = float(np.linalg.norm(np.asarray(estimate["com"]) - np.asarray(TRUTH.com))) * 1e3
    true_inertia = np.asarray(TRUTH.inertia)
    inertia = float(np.linalg.norm(np.asarray(estimate["inertia"], dtype=float) - true_inertia)
                    / np.linalg.norm(true_inertia))
    return mass, com, inertia


def reported_sigma(estimate: dict) -> tuple[float, float]:
    """(mass σ g, COM ‖σ‖ mm) the loop reports for its estimate (nan where unbounded)."""
    std = estimate["std"]
    mass = np.nan if std["mass"] is None else std["mass"] * 1e3
    com = np.nan if any(v is None for v in std["com"]) else float(np.linalg.norm(std["com"])) * 1e3
    return mass, com


def table(header: list[str], rows: list[list[str]]) -> None:
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join(" --- " for _ in header) + "|")
    for row in rows:
        print("| " + " | ".join(row) + " |")


def with_starts(spec, starts: int, nuisance: tuple[str, ...]):
    return dataclasses.replace(spec, nuisance=nuisance,
                               multistart=dataclasses.replace(spec.multistart, starts=starts))


def run_design(spec) -> tuple[DesignProblem, np.ndarray, dict]:
    """(problem, best x, summary) of one multistart design."""
    started = time.perf_counter()
    problem = DesignProblem(spec)
    result = design(spec, problem=problem)
    seconds = time.perf_counter() - started
    best = result.best
    summary = {"seconds": seconds, "status": best.status, "converged": sum(r.success for r in result.starts),
               "starts": len(result.starts), "dense_violation": best.dense_violation,
               "node_violation": best.node_violation,
               "feasible": sum(r.node_violation <= FEASIBILITY_TOLERANCE for r in result.starts)}
    return problem, best.x, summary


def lambda_min(matrix: np.ndarray) -> float:
    return float(np.linalg.eigvalsh(0.5 * (matrix + matrix.T))[0])


def ratio(plain: float, aware: float) -> float:
    return plain / aware if aware > 0 else float("inf")



def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--spec", type=Path, default=DEFAULT_SPEC,
                        help="design spec (default: problems/panda_com.yaml)")
    parser.add_argument("--seeds", type=int, default=3, help="noise seeds per row (default 3, at least 1)")
    parser.add_argument("--first-seed", type=int, default=0, help="first noise seed (default 0)")
    parser.add_argument("--starts", type=int, default=3, help="multistart starts per design (default 3)")
    parser.add_argument("--quick", action="store_true", help="1 start per design and the large rows only")
    parser.add_argument("--noise-force", type=float, default=None, help="N per axis (default: the spec's)")
    parser.add_argument("--noise-torque", type=float, default=None, help="N·m per axis (default: the spec's)")
    args = parser.parse_args()
    if args.seeds < 1 or args.starts < 1:
        parser.error("--seeds and --starts must be at least 1")
    wall = time.perf_counter()
    starts = 1 if args.quick else args.starts
    rows = [row for row in ROWS if row[2]] if args.quick else ROWS
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    base = load_spec(args.spec)
    noise = Acquisition(form="pose" if base.task_space else "joints",
                        force_std=base.noise.force if args.noise_force is None else args.noise_force,
                        torque_std=base.noise.torque if args.noise_torque is None else args.noise_torque)

    print(f"# oed nuisance-aware design benchmark, {datetime.datetime.now().isoformat(timespec='minutes')}, "
          f"{machine()}, OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}, {version()}")
    print(f"\nSpec {args.spec.name} ({base.phase.value} phase, criterion {base.criterion.value}, "
          f"{'task' if base.task_space else 'joint'} space, {base.duration:g} s at {base.output_rate:g} Hz), "
          f"multistart {starts} start(s), seed {base.multistart.seed}; noise seeds {seeds}, the same for "
          f"both designs of a row; noise {noise.force_std:g} N, {noise.torque_std:g} N·m per axis; "
          f"true object mass {TRUTH.mass} kg, COM {TRUTH.com} m, inertia about the COM diag(4e-3, 7e-3, "
          "9e-3) kg·m² rotated by the rotation vector (0.3, −0.2, 0.4) rad. Bias along "
          f"{np.round(FORCE_AXIS, 3).tolist()} (force) and {np.round(TORQUE_AXIS, 3).tolist()} (torque); "
          f"misalignment about {np.round(ROTATION_AXIS, 3).tolist()}.\n")

    # --- designs: the plain one once, the aware one once per effect --------------------------
    designs, summaries = {}, {}
    for kind in ("plain", *(e for e in EFFECTS if any(r[0] == e for r in rows))):
        nuisance = () if kind == "plain" else (kind,)
        try:
            designs[kind] = run_design(with_starts(base, starts, nuisance))
        except OedError as exc:  # a failed design is a result: print it, go on without its rows
            print(f"design {kind}: failed: {exc}")
            continue
        summaries[kind] = designs[kind][2]
    design_rows = []
    for kind, s in summaries.items():
        design_rows.append([kind if kind == "plain" else f"nuisance: [{kind}]", f"{s['seconds']:.0f}",
                            f"{s['converged']}/{s['starts']}", f"{s['feasible']}/{s['starts']}", s["status"],
                            f"{s['node_violation']:.1e}", f"{s['dense_violation']:.1e}"])
    print("## Designs\n")
    table(["design", "time s (build + all starts)", "starts converged", "starts feasible at nodes",
           "best start's status", "best node violation", "best dense violation"], design_rows)

    # --- design side: marginal λ_min of both designs under each aware problem -----------------
    plain_problem, plain_x, _ = designs.get("plain", (None, None, None))
    gains = {}
    for effect in EFFECTS:
        if effect not in designs or plain_problem is None:
            continue
        aware_problem, aware_x, _ = designs[effect]
        gains[effect] = (lambda_min(aware_problem.marginal_gramian(plain_x)),
                         lambda_min(aware_problem.marginal_gramian(aware_x)),
                         lambda_min(plain_problem.gramian(plain_x)),
                         lambda_min(plain_problem.gramian(aware_x)))

    # --- estimation side ------------------------------------------------------------------------
    motions = {kind: motion_from_problem(problem, x) for kind, (problem, x, _) in designs.items()}
    results, seed_rows, diagnose_times, sigmas = [], [], [], {}
    for effect, size, large, text in rows:
        if effect not in designs or "plain" not in designs:
            continue
        effects = parse_effects([text])
        per = {"plain": [], "aware": []}
        sigmas[(effect, size)] = {"plain": [], "aware": []}
        for seed in seeds:
            cells = {}
            for label, kind in (("plain", "plain"), ("aware", effect)):
                log = simulate_measurements(motions[kind], TRUTH, np.random.default_rng(seed), effects, noise)
                started = time.perf_counter()
                try:
                    payload = report_payload(diagnose(log))
                except OedError as exc:
                    print(f"{effect} {size} seed {seed} {label}: diagnose failed: {exc}")
                    continue
                diagnose_times.append(time.perf_counter() - started)
                found = tuple(e["name"] for e in payload["effects"])
                e = errors(payload["after"])
                per[label].append((found, *e))
                sigmas[(effect, size)][label].append(reported_sigma(payload["after"]))
                cells[label] = (found, e)
            if len(cells) == 2:
                (fp, ep), (fa, ea) = cells["plain"], cells["aware"]
                seed_rows.append([effect, size, str(seed), ", ".join(fp) or "none", ", ".join(fa) or "none",
                                  *(f"{p:.3g} / {a:.3g}" for p, a in zip(ep, ea, strict=True))])
        results.append((effect, size, large, per))

    print("\n## Object errors after `oed diagnose`, medians over the seeds: plain | aware | plain / aware\n")
    print("Mass |Δm| g (of 1200 g); COM ‖Δc‖ mm; inertia ‖ΔI_c‖_F / ‖I_c‖_F (about the COM, relative). "
          "Found: in how many seeds the loop found exactly the injected effect (plain, aware). "
          "Marginal λ_min: of the Schur complement of the object block after the effect's "
          "parameters, both designs evaluated with the nuisance-aware problem (spec's units), "
          "and its gain aware / plain.\n")
    summary_rows, verdicts = [], []
    for effect, size, large, per in results:
        if not per["plain"] or not per["aware"]:
            continue
        medians = {k: np.median(np.array([v[1:] for v in per[k]]), axis=0) for k in per}
        exact = {k: sum(set(v[0]) == {effect} for v in per[k]) for k in per}
        ratios = [ratio(p, a) for p, a in zip(medians["plain"], medians["aware"], strict=True)]
        lower = all(r > 1 for r in ratios)
        target = lower and (not large or all(r >= 2 for r in ratios))
        verdicts.append(target)
        m_plain, m_aware = gains[effect][:2]
        cells = [effect, size, f"{exact['plain']}/{len(per['plain'])}, {exact['aware']}/{len(per['aware'])}"]
        for j, digits in enumerate((3, 3, 3)):
            cells += [f"{medians['plain'][j]:.{digits}g}", f"{medians['aware'][j]:.{digits}g}",
                      f"{ratios[j]:.2f}×"]
        cells += [f"{m_plain:.4g} → {m_aware:.4g} ({ratio(m_aware, m_plain):.2f}×)",
                  "yes" if lower else "no", ("yes" if target else "no") if large else "—"]
        summary_rows.append(cells)
    table(["effect", "size", "found exactly", "mass g plain", "aware", "ratio", "COM mm plain", "aware",
           "ratio", "inertia plain", "aware", "ratio", "marginal λ_min plain → aware (gain)",
           "aware lower in all three", "≥ 2× in all three (large)"], summary_rows)
    met = all(verdicts) and len(verdicts) == len(rows)
    print(f"\nTarget (aware lower in every row, ≥ 2× where large, on all three errors): "
          f"{'met' if met else 'not met'} ({sum(verdicts)}/{len(rows)} rows).")

    print("\n## Reported 1σ after `oed diagnose` (its own covariance), medians over the seeds\n")
    print("What the loop says its estimate is worth on each design's log: nearly independent of the "
          "noise draw, so a steadier comparison of the designs than the errors of a few seeds. "
          "Mass σ g; COM ‖σ‖ mm (norm of the three standard deviations).\n")
    sigma_rows = []
    for effect, size, _, _per in results:
        got = sigmas[(effect, size)]
        if not got["plain"] or not got["aware"]:
            continue
        medians = {k: np.nanmedian(np.array(v, dtype=float), axis=0) for k, v in got.items()}
        cells = [effect, size]
        for j in range(2):
            cells += [f"{medians['plain'][j]:.3g}", f"{medians['aware'][j]:.3g}",
                      f"{ratio(medians['plain'][j], medians['aware'][j]):.2f}×"]
        sigma_rows.append(cells)
    table(["effect", "size", "mass σ g plain", "aware", "ratio", "COM ‖σ‖ mm plain", "aware", "ratio"],
          sigma_rows)

    print("\n## Design side: λ_min per design\n")
    table(["effect", "marginal λ_min, plain design", "marginal λ_min, aware design", "gain",
           "plain λ_min (no nuisance), plain design", "plain λ_min, aware design"],
          [[effect, f"{a:.4g}", f"{b:.4g}", f"{ratio(b, a):.2f}×", f"{c:.4g}", f"{d:.4g}"]
           for effect, (a, b, c, d) in gains.items()])
    for effect, (a, b, c, d) in gains.items():
        if d > c:  # the multistart found only a local optimum of the plain criterion
            print(f"\nNote: the [{effect}]-aware design has a higher plain λ_min ({d:.4g}) than the plain "
                  f"design ({c:.4g}): with {starts} start(s) the plain design is a local optimum, so the "
                  "two designs differ by more than the nuisance term.")
        if b < a:
            status = summaries[effect]["status"]
            why = ("a local optimum" if status == "Solve_Succeeded" else
                   f"its best start ended with {status} ({summaries[effect]['converged']}/"
                   f"{summaries[effect]['starts']} starts converged), so the design is not an optimum")
            print(f"\nNote: the [{effect}]-aware design has a lower marginal λ_min ({b:.4g}) than the plain "
                  f"design ({a:.4g}), the quantity it maximises: {why}.")

    print("\n## Per seed: found (plain, aware) and errors plain / aware\n")
    table(["effect", "size", "seed", "found, plain", "found, aware", "mass g", "COM mm", "inertia rel"],
          seed_rows)
    total = time.perf_counter() - wall
    design_time = sum(s["seconds"] for s in summaries.values())
    print(f"\nTime: {total:.0f} s in all; designs {design_time:.0f} s; {len(diagnose_times)} diagnose runs, "
          f"median {np.median(diagnose_times) if diagnose_times else float('nan'):.1f} s, "
          f"total {sum(diagnose_times):.0f} s.")


if __name__ == "__main__":
    main()

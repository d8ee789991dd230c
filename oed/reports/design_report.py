"""From a :class:`~oed.design.problem.DesignResult` to the files and the summary of ``oed design``.

The run itself (its timing, the approach and return, the collision checks) is planned by
:func:`oed.execute.run.plan_run`; this module turns it and the design into result.json's
payload, the console summary and the files.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from oed import __version__
from oed.design.limits import Margin
from oed.design.nuisance import marginal
from oed.design.problem import DesignProblem, DesignResult
from oed.design.sampling import limit_samples, sample, sampled_gramian, sampled_information, torques
from oed.execute.approach import Executed
from oed.execute.run import COLLISION_UNIT, Run, plan_run
from oed.model.gramian import criteria
from oed.model.trajectory import SampledTrajectory
from oed.reports.output import write_atomically, write_execute_csv, write_json, write_trajectory_csv
from oed.spec import spec_to_dict


@dataclass(frozen=True)
class DesignReport:
    """The designed trajectory as written, its Gramian and checks, and result.json's payload."""

    trajectory: SampledTrajectory
    trajectory_initial: SampledTrajectory
    gramian: np.ndarray
    payload: dict
    run: Run | None = None  # the run planned for it: timing, checks, approach and return

    @property
    def executed(self) -> Executed | None:
        """Joint space: approach, excitation and return on one clock (execute.csv); else None."""
        return None if self.run is None else self.run.executed

    def summary(self) -> str:
        p = self.payload
        ratio = p["lambda_min"] / p["lambda_min_initial"] if p["lambda_min_initial"] > 0 else float("inf")
        units = p.get("max_violation_units", {})
        broken_real = {k: v for k, v in p["max_violation"].items() if v > 0}
        violations = ", ".join(f"{k} {v:.3g} {units.get(k, '')}".rstrip()
                               for k, v in broken_real.items()) or "none"
        lines = [
            f"{p['name']}: phase {p['phase']}, criterion {p['criterion']}, solver {p['status']} "
            f"after {p['iterations']} iterations",
            f"  λ_min(G) {p['lambda_min']:.4g} (initial guess {p['lambda_min_initial']:.4g}, ×{ratio:.3g}; "
            f"median random start {p['random_starts']['lambda_min_median']:.4g})",
            f"  condition number {p['condition_number']:.3g}, eigenvalues "
            + " ".join(f"{v:.3g}" for v in p["eigenvalues"]),
            f"  build {p['build_time_s']:.2f} s, solve {p['solve_time_s']:.2f} s "
            f"(median per start {p['solve_time_median_s']:.2f} s)",
            _timing_line(p),
            f"  limit violations on the {p['output_rate']:g} Hz trajectory: {violations}",
        ]
        budget = "solver.max_cpu_time" if "CpuTime" in p["status"] else "solver.max_iter"
        if not p["success"]:
            lines.append(f"  the best start did not converge (Ipopt: {p['status']}): it may lie far from an "
                         f"optimum; add starts (--starts, multistart.starts) or raise {budget}")
        if broken_real:
            constrained = (p["spec"].get("collision") or {}).get("constrain", True)
            collision_off = "collision" in broken_real and not constrained
            advice = ("set collision.constrain: true to design clear of it" if collision_off
                      else f"add starts or raise {budget}" if not p["success"]
                      else "raise quadrature.nodes or the margins (limits.margin), or retime: slow")
            lines.append("  WARNING: the written trajectory breaks a real limit (above): do not run it "
                         f"on the arm; {advice}")
        if p.get("limit_use"):
            margin = p["spec"]["limits"]["margin"]
            lines.append("  largest share of each limit used: "
                         + ", ".join(f"{k} {100 * v:.1f} %" for k, v in p["limit_use"].items())
                         + (" (ω's box is the design's own bound, kept whole)" if "robot" not in p["spec"]
                            else f" (the margin keeps {100 * (1 - margin):.0f} %)"))
            broken = {k: v for k, v in p["margin_violation"].items() if v > 0 and k in p["limit_use"]
                      and p["limit_use"][k] > (1 - margin) * (1 + 1e-6)}
            if broken:
                lines.append("  over the margined limit: " + ", ".join(
                    f"{k} by {v:.3g} {units.get(k, '')}".rstrip() for k, v in broken.items()))
        if "collision" in p:
            c = p["collision"]
            lines.append(f"  closest approach: {c['pair'][0]} – {c['pair'][1]} at {c['time_s']:.2f} s, "
                         f"{c['distance_m'] * 1e3:.1f} mm (safety distance {c['margin_m'] * 1e3:.0f} mm)"
                         + (" — COLLISION" if c["distance_m"] < c["margin_m"] else ""))
            if c.get("constrained"):
                lines.append(f"  avoided in the design: its capsule proxy (never above the mesh distance) "
                             f"comes to {c['proxy_min_m'] * 1e3:.1f} mm "
                             f"({c['proxy_pair']} at {c['proxy_time_s']:.2f} s)"
                             + ("" if c["proxy_holds"] else
                                f" — UNDER the {c['margin_m'] * 1e3:.0f} mm margin between the nodes"))
            else:
                lines.append("  collision.constrain is off: the design does not avoid collisions")
            run = p.get("execute", {}).get("collision")
            if run is not None and run["distance_m"] < run["margin_m"] <= c["distance_m"]:
                lines.append(f"  execute.csv's approach or return (not designed, only checked) brings "
                             f"{run['pair'][0]} – {run['pair'][1]} to {run['distance_m'] * 1e3:.1f} mm at "
                             f"{run['time_s']:.2f} s — COLLISION; choose another robot.approach_from")
        if any(v != 1 for v in p["parameter_scales"]):
            lines.append("  parameters over their magnitudes ("
                         + ", ".join(f"{v:.3g}" for v in p["parameter_scales"])
                         + f"); in SI units λ_min {p['lambda_min_raw']:.4g}, eigenvalues "
                         + " ".join(f"{v:.3g}" for v in p["eigenvalues_raw"]))
        if p.get("nuisance"):
            lines.append(f"  nuisance {', '.join(p['nuisance'])}: λ_min of the object block after "
                         f"marginalising them {p['lambda_min_marginal']:.4g} (initial guess "
                         f"{p['lambda_min_marginal_initial']:.4g})")
        return "\n".join(lines)


def _timing_line(p: dict) -> str:
    r = p["retime"]
    line = (f"  timing: {r['applied']} ({r['duration_s']:.2f} s"
            + (f", the designed timing slowed ×{r['slowing']:.4g}" if r["applied"] == "slow" else "")
            + f"); λ_min designed {p['lambda_min_designed']:.4g}, written {p['lambda_min']:.4g}")
    if r.get("forced_by"):
        forced = ", ".join(
            f"{f['limit']} ({100 * (f['use'] - 1):.2g} % over its margined limit; "
            + ("no slowing brings it in)" if f["slowing"] is None else f"×{f['slowing']:.4g} brings it in)")
            for f in r["forced_by"])
        candidates = ", ".join(f"{name} {c['duration_s']:.2f} s λ_min {c['lambda_min']:.4g}"
                               + ("" if c["keeps_limits"] else " (breaks a limit)")
                               for name, c in r["candidates"].items())
        line += f"\n    the designed timing breaks {forced}; candidates {candidates}"
    return line


def retime_payload(spec, retimed) -> dict:
    """result.json's ``retime``: what was asked and applied, and, for ``auto``, which margined limits
    forced a change (by how much, and the uniform slowing each alone needs) and each candidate."""
    return {"requested": spec.retime.value, "applied": retimed.mode.value, "duration_s": retimed.duration_s,
            "time_optimal_duration_s": retimed.time_optimal_duration_s, "slowing": retimed.slowing,
            "forced_by": [{"limit": f.limit, "use": f.use,
                           "slowing": f.slowing if np.isfinite(f.slowing) else None}
                          for f in retimed.forced_by],
            "candidates": {c.name: {"duration_s": c.duration_s, "lambda_min": c.lambda_min,
                                    "criterion": c.criterion, "keeps_limits": c.holds, "use": c.use}
                           for c in retimed.candidates}}


def design_report(problem: DesignProblem, result: DesignResult) -> DesignReport:
    """Plan the best design's run (:func:`oed.execute.run.plan_run`), sample its initial guess at
    the output rate, recompute G on the samples, and gather result.json's payload."""
    spec = problem.spec
    best = result.best
    run = plan_run(problem, best.x)
    trajectory, retimed = run.trajectory, run.retimed
    initial = sample(problem, best.x_initial, spec.output_rate)
    G = sampled_gramian(problem, trajectory)
    values = criteria(G)
    values_initial = criteria(sampled_gramian(problem, initial))
    random_lambdas = [r.criteria_initial["lambda_min"] for r in result.starts]
    units = {**{limit.name: limit.unit for limit in problem.space.limit_table}, "collision": COLLISION_UNIT}
    payload = {
        "version": __version__,
        "name": spec.name,
        "seed": spec.multistart.seed,
        "spec_source": spec.source,
        "spec": spec_to_dict(spec),
        "criterion": spec.criterion.value,
        "phase": spec.phase.value,
        "parameters": list(spec.phase.parameter_names),
        "lambda_min": values["lambda_min"],
        "eigenvalues": values["eigenvalues"],
        "lambda_min_initial": values_initial["lambda_min"],
        "eigenvalues_initial": values_initial["eigenvalues"],
        "log_det": values["log_det"],
        "trace_inverse": values["trace_inverse"],
        "condition_number": values["condition_number"],
        "gramian": G.tolist(),
        "status": best.status,
        "success": best.success,
        "iterations": best.iterations,
        "build_time_s": result.build_time_s,
        "solve_time_s": best.solve_time_s,
        "solve_time_median_s": float(np.median([r.solve_time_s for r in result.starts])),
        "max_violation": dict(run.violations),
        "max_violation_units": {name: units[name] for name in run.violations},
        "lambda_min_designed": criteria(sampled_gramian(problem, run.designed))["lambda_min"],
        "margin_violation": dict(run.checks.margin_violations),
        "limit_use": dict(run.checks.use),
        "retime": retime_payload(spec, retimed),
        "output_rate": spec.output_rate,
        "duration": retimed.duration_s,
        "coefficients": problem.coefficients(best.x).tolist(),
        "random_starts": {
            "lambda_min": random_lambdas,
            "lambda_min_median": float(np.median(random_lambdas)),
            "lambda_min_optimal": [r.criteria["lambda_min"] for r in result.starts],
            "status": [r.status for r in result.starts],
        },
    }
    raw = criteria(problem.raw(G))
    payload["parameter_scales"] = problem.scales.tolist()
    payload["lambda_min_raw"], payload["eigenvalues_raw"] = raw["lambda_min"], raw["eigenvalues"]
    if spec.nuisance:
        n_nuisance = problem.n_nuisance
        payload["nuisance"] = list(spec.nuisance)
        payload["lambda_min_marginal"] = criteria(marginal(sampled_information(problem, trajectory),
                                                           n_nuisance))["lambda_min"]
        payload["lambda_min_marginal_initial"] = criteria(marginal(sampled_information(problem, initial),
                                                                   n_nuisance))["lambda_min"]
        payload["random_starts"]["lambda_min_marginal"] = [
            r.criteria_marginal_initial["lambda_min"] for r in result.starts]
    if run.closest is not None:
        payload["collision"] = {**_approach_payload(run.closest), "constrained": spec.collision.constrain}
        if run.proxy is not None:
            payload["collision"]["proxy_min_m"] = run.proxy.distance_m
            payload["collision"]["proxy_pair"] = run.proxy.pair
            payload["collision"]["proxy_time_s"] = run.proxy.time_s
            payload["collision"]["proxy_holds"] = run.proxy.holds
    executed = run.executed
    if executed is not None:
        payload["execute"] = {"file": "execute.csv", "from": executed.start.tolist(),
                              "approach_s": executed.approach_s, "return_s": executed.return_s,
                              "duration_s": float(executed.trajectory.t[-1]),
                              "max_violation": dict(run.executed_violations),
                              "margin_violation": dict(run.executed_checks.margin_violations),
                              "limit_use": dict(run.executed_checks.use),
                              **({"collision": _approach_payload(run.executed_closest)}
                                 if run.executed_closest is not None else {})}
    return DesignReport(trajectory=trajectory, trajectory_initial=initial, gramian=G, payload=payload,
                        run=run)


def write_design(out_dir: Path, problem: DesignProblem, result: DesignResult, report: DesignReport,
                 plots: bool = True, extra: dict | None = None) -> None:
    """Write trajectory.csv, result.json and the figures into out_dir, all or nothing (with ``extra``
    writers, file name → writer(path), too)."""
    from oed.reports import plots as figures

    writers = {
        "trajectory.csv": lambda path: write_trajectory_csv(path, report.trajectory),
        "result.json": lambda path: write_json(path, report.payload),
    }
    if report.executed is not None:
        executed = report.executed
        writers["execute.csv"] = lambda path: write_execute_csv(
            path, executed.trajectory, executed.segment, torques(problem.robot, executed.trajectory))
    if plots:
        p = report.payload
        writers["spectrum.png"] = lambda path: figures.gramian_spectrum(
            path, p["eigenvalues"], p["eigenvalues_initial"], p["parameters"],
            p["random_starts"]["lambda_min"])
        writers["joints.png" if report.trajectory.joint_space else "omega.png"] = (
            lambda path: _trajectory_figure(path, problem, report.trajectory))
    writers.update(extra or {})
    write_atomically(out_dir, writers)


def _approach_payload(closest) -> dict:
    return {"pair": list(closest.pair), "time_s": closest.time_s, "distance_m": closest.distance_m,
            "margin_m": closest.margin_m}


def _trajectory_figure(path: Path, problem: DesignProblem, trajectory: SampledTrajectory) -> None:
    """Every limited quantity of the written trajectory against its limit and the design's
    margined limit (joints.png), or ω and ω̇ with the ω box (omega.png)."""
    from oed.reports import plots as figures

    spec = problem.spec
    if not trajectory.joint_space:
        (box,) = problem.space.limit_table  # the ω box
        omega, lower, upper = limit_samples(problem, trajectory)[box.name]
        figures.joint_trajectories(path, trajectory.t, {box.label: omega, "ω̇ [rad/s²]": trajectory.domega},
                                   {box.label: (lower, upper)}, channels=["ωx", "ωy", "ωz"])
        return
    samples = limit_samples(problem, trajectory)
    if "position" not in samples:  # drawn against the joint range even when the design leaves it free
        limits = problem.robot.limits
        samples = {"position": (trajectory.q, limits.lower, limits.upper), **samples}
    series, bounds, kept = {}, {}, {}
    for limit in (limit for limit in problem.space.limit_table if limit.label and limit.name in samples):
        values, lower, upper = samples[limit.name]
        series[limit.label], bounds[limit.label] = values, (lower, upper)
        if limit.margin is not Margin.NONE:  # a limit kept as it is (the table height): no second line
            kept[limit.label] = limit.margined(lower, upper, spec.limits.margin)
    figures.joint_trajectories(path, trajectory.t, series, bounds, kept)

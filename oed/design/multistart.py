"""The multistart: one design problem solved from many random starts, and the best start chosen.

:func:`design` draws ``multistart.starts`` random starts (:mod:`oed.design.starts`), solves each
with :meth:`oed.design.problem.DesignProblem.solve` and keeps the best feasible one, judged on
what will be written when a ``written`` judge is given; :func:`pinned_parameter` warns of a
criterion that no motion can change. Numeric only.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator
from dataclasses import replace

import numpy as np

from oed.design.limits import FEASIBILITY_TOLERANCE
from oed.design.objective import criterion_value
from oed.design.problem import DesignProblem, DesignResult, StartResult
from oed.design.starts import random_starts
from oed.errors import InfeasibleDesignError, SolverFailureError
from oed.spec import Spec
from oed.spec.enums import Criterion
from oed.workers import built_once, forget, process_map, worker_count

__all__ = ["PINNED_SPREAD", "design", "pinned_parameter"]

log = logging.getLogger("oed")


def design(spec: Spec, progress: Callable[[StartResult], None] | None = None,
           problem: DesignProblem | None = None,
           written: Callable[[DesignProblem, np.ndarray], dict] | None = None,
           jobs: int = 1) -> DesignResult:
    """Build the problem (unless given) and solve it from ``spec.multistart.starts`` random starts,
    on ``jobs`` worker processes (0: one per core; 1: here, one start after another). The result
    is the same for any ``jobs``: start k's initial guess depends only on (seed, k), the Gramian
    scale on the starts asked for (not on ``jobs``), and Ipopt is deterministic
    (unless a start reaches ``solver.max_cpu_time``, which the machine's load decides). The
    torque-rate twin a start may need (:meth:`DesignProblem.solve`) is built by each worker that
    needs it.

    The best start is the one with the best criterion among those that satisfy the margined
    limits at the nodes (to FEASIBILITY_TOLERANCE), those that also keep every margined limit
    and the collision proxy on the dense trajectory first, then converged ones. ``written``
    (``oed.execute.retime.retimed_criteria``: the criteria of the trajectory as it will be
    written, its timing decided) judges each such start when given, so that a start whose
    timing must change is weighed on what is left of it; without it, the designed criteria.
    Raises :class:`InfeasibleDesignError` or :class:`SolverFailureError` with advice when no
    start is feasible.
    """
    problem = problem or DesignProblem(spec)
    starts = random_starts(problem, spec.multistart.starts, spec.multistart.seed)
    scale = problem.gramian_scale(starts)
    solved: list[StartResult | None] = [None] * len(starts)
    for k, result in _solved_starts(problem, starts, scale, jobs):
        if written is not None and result.node_violation <= FEASIBILITY_TOLERANCE:
            result = replace(result, criteria_written=written(problem, result.x))
        log.info("start %d: %s, criterion %.4g → %.4g in %.2f s", k, result.status,
                 criterion_value(spec.criterion, result.design_criteria_initial),
                 criterion_value(spec.criterion, result.design_criteria), result.solve_time_s)
        solved[k] = result
        if progress:
            progress(result)
    results = [r for r in solved if r is not None]
    feasible = [r for r in results if r.node_violation <= FEASIBILITY_TOLERANCE]
    if not feasible:
        statuses = sorted({r.status for r in results})
        if any("Infeasible" in s for s in statuses):
            raise InfeasibleDesignError(
                f"{spec.source}: no start reached a point that satisfies the limits (Ipopt: "
                f"{', '.join(statuses)}); relax limits.margin or limits.table_height"
                + (", lower collision.margin or move the obstacles (or collision.constrain: false to "
                   "design without avoiding collisions)" if spec.collision.constrain else "")
                + ", lengthen duration, or lower excitation.harmonics")
        raise SolverFailureError(
            f"{spec.source}: Ipopt ended every start away from a feasible point ({', '.join(statuses)}); "
            "raise solver.max_iter or solver.max_cpu_time, or add multistart.starts")
    # Prefer optima that keep every target on the dense trajectory too, then converged ones, then
    # the criterion of what will be written.
    best = max(feasible, key=lambda r: (r.dense_violation <= 0, r.success, criterion_value(
        spec.criterion, r.design_criteria if r.criteria_written is None else r.criteria_written)))
    pinned = pinned_parameter(problem, results, best.x)
    if pinned is not None:
        log.warning("%s: λ_min hardly changes from the random starts to the optima (under %g %%): "
                    "it is pinned by %s, which no motion here can change; set parameter_scales or "
                    "object.size so the criterion compares like with like",
                    spec.source, 100 * PINNED_SPREAD, pinned)
    return DesignResult(spec=spec, best=best, starts=results, build_time_s=problem.build_time_s,
                        gramian=problem.gramian(best.x))


#: The name under which a process keeps the problem its starts are solved with (:func:`built_once`).
_PROBLEM = "design problem"


def _solved_starts(problem: DesignProblem, starts: list[np.ndarray], scale: float,
                   jobs: int) -> Iterator[tuple[int, StartResult]]:
    """``(k, start k solved)`` in the order they finish, on ``jobs`` processes (:func:`process_map`;
    with one, here, in order, by the same :func:`_solve_start`)."""
    if worker_count(jobs, len(starts)) > 1:
        problem.build_solver().build_warm()  # compiled once here, warm twin too; forked workers inherit them
    forget(_PROBLEM)  # this problem, not one an earlier design of an equal spec left
    built_once(_PROBLEM, problem.spec, lambda: problem)
    try:
        tasks = [(problem.spec, k, x0, scale) for k, x0 in enumerate(starts)]
        yield from process_map(_solve_start, tasks, jobs)
    finally:
        forget(_PROBLEM)


def _solve_start(task: tuple[Spec, int, np.ndarray, float]) -> StartResult:
    """A worker's start: with the problem it inherited, or one it builds (spawned workers)."""
    spec, k, x0, scale = task
    return built_once(_PROBLEM, spec, lambda: DesignProblem(spec)).solve(x0, scale, k)


#: λ_min counts as pinned when it spreads less than this (relative) over every start and optimum.
PINNED_SPREAD = 0.01


def pinned_parameter(problem: DesignProblem, results: list[StartResult], x: np.ndarray) -> str | None:
    """The parameter that pins λ_min, when no motion changes it, or None.

    Pinned (criterion E, two starts or more): λ_min spreads less than 1 % over every random
    start and every optimum, so the
    criterion cannot rank motions (for example the mass in raw SI units, whose information
    T g²/σ_f² is the same for every motion). The parameter is the one with the largest weight
    in the eigenvector of λ_min at x.
    """
    if problem.spec.criterion is not Criterion.E or len(results) < 2:
        return None  # λ_min is E's criterion; one start cannot tell a pinned λ_min from a stuck start
    values = [v for r in results for v in (r.design_criteria_initial["lambda_min"],
                                           r.design_criteria["lambda_min"])]
    if min(values) <= 0 or max(values) > (1 + PINNED_SPREAD) * min(values):
        return None
    _, vectors = np.linalg.eigh(problem.marginal_gramian(x))
    return problem.phase.parameter_names[int(np.argmax(np.abs(vectors[:, 0])))]

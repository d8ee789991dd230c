"""The seed paper's protocol: N random movements against N optimal ones.

Each random movement is also the initial guess of one optimisation, so there are
N random and N optimal movements. Every movement is timed for execution
(:mod:`oed.execute.retime`, the spec's ``retime``), its noisy wrench simulated for the
spec's nominal object with the noise of movement k shared by the random and the
optimal movement k, and replayed through the EKF. Movement k depends only on
(seed, k), so results are the same whatever the number of worker processes.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from oed.design.problem import DesignProblem, random_starts
from oed.design.sampling import sampled_gramian
from oed.errors import OedError
from oed.execute.retime import retime
from oed.identify.ekf import Ekf, Quantity, output_model
from oed.model.gramian import criteria
from oed.model.wrench import parameters_from_physical
from oed.simulate.measurements import body_signals, simulate_log
from oed.spec import Spec
from oed.spec.enums import Phase
from oed.workers import built_once, process_map

#: Prior standard deviations of the EKF, per quantity (units of θ).
PRIOR_STD = {
    Quantity.COM: np.full(3, 0.05),  # m
    Quantity.INERTIA: np.full(6, 0.01),  # kg·m²
    Quantity.FULL: np.r_[0.5, np.full(3, 0.05), np.full(6, 0.01)],  # kg, kg·m, kg·m²
}
_QUANTITY = {Phase.COM: Quantity.COM, Phase.INERTIA: Quantity.INERTIA, Phase.FULL: Quantity.FULL}
_TRACE_STEP = 10  # keep every 10th sample of the time series for the figure


@dataclass(frozen=True)
class MovementOutcome:
    """One movement replayed through the EKF. Time series are decimated for plotting."""

    kind: str  # "random" or "optimal"
    index: int
    lambda_min: float  # of the Gramian of the executed trajectory
    lambda_max_P_final: float
    error_final: np.ndarray  # (n,) |θ̂(T) − θ| per parameter (per body axis for com)
    convergence_time_s: float | None  # first time the error norm stays below the threshold
    t: np.ndarray
    error_norm: np.ndarray
    lambda_max_P: np.ndarray
    status: str = ""  # the solver's word (optimal movements)


@dataclass(frozen=True)
class CampaignResult:
    spec: Spec
    random: list[MovementOutcome]
    optimal: list[MovementOutcome]
    threshold: float
    seed: int


def truth_and_quantity(spec: Spec) -> tuple[Quantity, np.ndarray, np.ndarray]:
    """The EKF quantity of the phase, its true θ, and the full π (10,) of the simulated object."""
    pi = parameters_from_physical(spec.object.mass, spec.object.com, spec.object.inertia)
    quantity = _QUANTITY[spec.phase]
    theta = {Quantity.COM: np.asarray(spec.object.com, dtype=float), Quantity.INERTIA: pi[4:],
             Quantity.FULL: pi}[quantity]
    return quantity, theta, pi


def replay(problem: DesignProblem, x: np.ndarray, kind: str, index: int, threshold: float,
           ekf: Ekf | None = None) -> MovementOutcome:
    """Time, simulate and replay one movement (decision vector x); noise from (seed, index)."""
    spec = problem.spec
    quantity, theta, pi = truth_and_quantity(spec)
    ekf = ekf or campaign_ekf(spec)
    trajectory = retime(problem, x, spec.retime, spec.output_rate).trajectory
    rng = np.random.default_rng([spec.multistart.seed, index, 7])
    prior_std = PRIOR_STD[quantity]
    theta0 = theta + rng.standard_normal(theta.size) * prior_std
    log = simulate_log(problem, trajectory, pi, rng)
    omega, domega, specific_force, _ = body_signals(problem, trajectory)
    run = ekf.run(log.t, np.hstack([omega, domega, specific_force]), log.wrench, theta0,
                  np.diag(prior_std**2))
    error = run.theta - theta
    norm = np.linalg.norm(error, axis=1)
    above = np.nonzero(norm >= threshold)[0]
    if above.size == 0:
        converged: float | None = float(run.t[0])
    elif above[-1] + 1 < len(run.t):
        converged = float(run.t[above[-1] + 1])
    else:
        converged = None
    lambda_max = np.linalg.eigvalsh(run.P[::_TRACE_STEP])[:, -1]
    return MovementOutcome(
        kind=kind, index=index, lambda_min=criteria(sampled_gramian(problem, trajectory))["lambda_min"],
        lambda_max_P_final=float(np.linalg.eigvalsh(run.P[-1])[-1]), error_final=np.abs(error[-1]),
        convergence_time_s=converged, t=run.t[::_TRACE_STEP], error_norm=norm[::_TRACE_STEP],
        lambda_max_P=lambda_max)


def campaign_ekf(spec: Spec) -> Ekf:
    """The EKF of the spec's phase, with the nominal mass and COM as the known values."""
    quantity = _QUANTITY[spec.phase]
    return Ekf(output_model(quantity, spec.object.mass, spec.object.com, spec.noise.force, spec.noise.torque))


#: The name under which a process keeps its campaign's problem and EKF (:func:`built_once`).
_CAMPAIGN = "campaign problem and EKF"


def _worker_problem(spec: Spec) -> tuple[DesignProblem, Ekf]:
    """This process's problem and EKF of the spec, built once (:func:`built_once`)."""
    return built_once(_CAMPAIGN, spec, lambda: (DesignProblem(spec), campaign_ekf(spec)))


def _pair(spec: Spec, index: int, x0: np.ndarray, scale: float, threshold: float):
    """Movement ``index``: its random start and the optimum reached from it, both replayed."""
    problem, ekf = _worker_problem(spec)
    solved = problem.solve(x0, scale, index)
    random = replay(problem, x0, "random", index, threshold, ekf)
    optimal = replay(problem, solved.x, "optimal", index, threshold, ekf)
    return random, dataclasses.replace(optimal, status=solved.status)


def _task_pair(task: tuple) -> tuple:
    return _pair(*task)


def run_campaign(spec: Spec, count: int, threshold: float = 0.005, jobs: int = 1,
                 progress: Callable[[MovementOutcome, MovementOutcome], None] | None = None,
                 scheduler: str | None = None) -> CampaignResult:
    """``count`` random and ``count`` optimal movements.

    Runs on ``jobs`` local worker processes (0: one per core), or, with ``scheduler``
    (a Dask scheduler address, or a ``distributed.Client``), on that Dask cluster.
    """
    problem, _ = _worker_problem(spec)
    starts = random_starts(problem, count, spec.multistart.seed)
    scale = problem.gramian_scale(starts)
    pairs: list = [None] * count
    if scheduler is not None:
        _run_on_dask(scheduler, spec, starts, scale, threshold, pairs, progress)
    else:
        # on local worker processes (workers ignore Ctrl-C; it or any error stops them all), which
        # inherit the solver where they fork: built (and compiled, the first time) once, here
        problem.build_solver()
        tasks = [(spec, k, x0, scale, threshold) for k, x0 in enumerate(starts)]
        for k, pair in process_map(_task_pair, tasks, jobs):
            pairs[k] = pair
            if progress:
                progress(*pair)
    return CampaignResult(spec=spec, random=[p[0] for p in pairs], optimal=[p[1] for p in pairs],
                          threshold=threshold, seed=spec.multistart.seed)


#: s to wait for a Dask scheduler to answer.
SCHEDULER_TIMEOUT_S = 10.0


def _run_on_dask(scheduler, spec: Spec, starts: list[np.ndarray], scale: float, threshold: float,
                 pairs: list, progress) -> None:
    """Submit every pair to a Dask cluster (the optional ``distributed`` package)."""
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise OedError("the Dask executor needs the 'distributed' package: "
                       "pip install 'oed[dask]'") from None
    if isinstance(scheduler, Client):
        client = scheduler
    else:
        try:
            client = Client(scheduler, timeout=SCHEDULER_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:
            raise OedError(f"--scheduler {scheduler}: no Dask scheduler answered within "
                           f"{SCHEDULER_TIMEOUT_S:g} s ({type(exc).__name__}); start one with "
                           "'dask scheduler' or check the address") from None
    try:
        futures = [client.submit(_pair, spec, k, x0, scale, threshold, pure=False)
                   for k, x0 in enumerate(starts)]
        index = {future.key: k for k, future in enumerate(futures)}
        for future in dask_completed(futures):
            pairs[index[future.key]] = future.result()
            if progress:
                progress(*pairs[index[future.key]])
    finally:
        if client is not scheduler:
            client.close()


def summary(result: CampaignResult) -> dict:
    """``summary.json`` as the CLI contract says, plus medians."""
    def block(outcomes: list[MovementOutcome]) -> dict:
        return {
            "lambda_min": [o.lambda_min for o in outcomes],
            "lambda_max_P_final": [o.lambda_max_P_final for o in outcomes],
            "error_final": [o.error_final.tolist() for o in outcomes],
            "convergence_time_s": [o.convergence_time_s for o in outcomes],
            "status": [o.status for o in outcomes],
            "median": {
                "lambda_min": float(np.median([o.lambda_min for o in outcomes])),
                "lambda_max_P_final": float(np.median([o.lambda_max_P_final for o in outcomes])),
                "error_norm_final": float(np.median([np.linalg.norm(o.error_final) for o in outcomes])),
                "convergence_time_s": _median_time(outcomes),
            },
        }

    return {"spec": result.spec.name, "phase": result.spec.phase.value, "threshold": result.threshold,
            "seed": result.seed, "count": len(result.random),
            "random": block(result.random), "optimal": block(result.optimal)}


def _median_time(outcomes: list[MovementOutcome]) -> float | None:
    """Median convergence time, a movement that never converges counting as +∞; None if the median is."""
    times = sorted(np.inf if o.convergence_time_s is None else o.convergence_time_s for o in outcomes)
    value = float(np.median(times))
    return None if not np.isfinite(value) else value

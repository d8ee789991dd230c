"""Time parameterisation of a designed joint path, and its dense checks.

The designed trajectory fixes a geometric path q(s) and a timing. Three timings of the same
path are on offer:

- the designed timing itself;
- the designed timing slowed uniformly by the least factor k that brings every margined
  limit inside on every output sample (:func:`least_slowing`: velocity falls as 1/k,
  acceleration 1/k², jerk 1/k³, torque as g(q) + (τ − g(q))/k² and the torque rate as
  (ġ + (τ̇ − ġ)/k²)/k, each limit's :meth:`oed.design.limits.Limit.slowed`);
- TOPPRA's: the fastest timing of the path under the joint velocity and acceleration limits
  and the torque limits of the arm carrying the nominal object (inverse dynamics by
  Pinocchio's ``rnea``), rest to rest, with the spline parameterisation that keeps the
  acceleration continuous, stretched uniformly to the designed duration. TOPPRA holds its
  limits at its grid points and has no jerk limit, so its timing is then checked on every
  output sample and slowed uniformly, when needed, until every margined limit holds.

``auto`` writes the designed timing when it keeps every margined limit, and otherwise the
one of the other two, among those that keep them, with the best criterion (λ_min for E) on
the samples that will be written: TOPPRA's speed profile (fast where the limits allow, slow
elsewhere) is a different motion from the designed one and usually carries much less
information than a slightly slowed design.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from oed.design.limits import JOINT_LIMITS, Samples
from oed.design.nuisance import marginal
from oed.design.objective import criterion_value
from oed.design.sampling import limit_samples, sample, sampled_gramian, sampled_information
from oed.errors import InfeasibleDesignError
from oed.model.gramian import criteria
from oed.model.trajectory import SampledTrajectory, output_times
from oed.spec.enums import RetimeMode

log = logging.getLogger("oed")

#: The limits that a new timing of the same path changes (:attr:`oed.design.limits.Limit.timing`).
TIMING_LIMITS = tuple(limit.name for limit in JOINT_LIMITS if limit.timing)
#: A timing keeps a margined limit when it uses at most this fraction of it on every sample
#: (Ipopt keeps the node bounds to ~1e-8 relative; the samples at the nodes repeat them).
HOLDS = 1.0 + 1e-6
#: The slowest uniform slowing :func:`least_slowing` looks at.
MAX_SLOWING = 10.0
#: Names of the candidate timings of ``auto``, in result.json's ``retime.candidates``.
DESIGNED, SLOWED, STRETCHED = "designed", "slowed", "stretched"


@dataclass(frozen=True)
class Candidate:
    """One timing of the designed path that ``auto`` weighs.

    Attributes:
        name: DESIGNED, SLOWED or STRETCHED.
        trajectory: at the output rate.
        duration_s: its duration.
        holds: whether it keeps every margined timing limit on its samples.
        criterion: the design criterion on its samples (λ_min for E; of the marginal with nuisance
            effects), the figure the choice is made on.
        lambda_min: λ_min of its plain Gramian on the samples (whitened, as result.json's).
        use: timing limit → the largest fraction of its margined limit used on the samples.
    """

    name: str
    trajectory: SampledTrajectory = field(repr=False)
    duration_s: float
    holds: bool
    criterion: float
    lambda_min: float
    use: dict


@dataclass(frozen=True)
class Forcing:
    """A margined limit that the designed timing breaks on the dense trajectory.

    Attributes:
        limit: its name; use: the largest fraction of the margined limit used (> 1);
        slowing: the least uniform slowing that brings it alone inside (inf: none does).
    """

    limit: str
    use: float
    slowing: float


@dataclass(frozen=True)
class Retimed:
    """A retimed trajectory at the output rate and what was done to it.

    Attributes:
        trajectory: what trajectory.csv holds.
        mode: the mode actually applied (AUTO resolves to KEEP, SLOW, STRETCH or TIME_OPTIMAL).
        duration_s: its duration; time_optimal_duration_s: TOPPRA's own, when TOPPRA ran.
        slowing: the uniform slowing of the designed timing (SLOW; else 1).
        forced_by: the margined limits the designed timing breaks (AUTO; empty when it keeps them).
        candidates: the timings AUTO weighed, the designed one first (only it when it keeps
            every limit); empty for the other modes.
    """

    trajectory: SampledTrajectory
    mode: RetimeMode
    duration_s: float
    time_optimal_duration_s: float | None
    slowing: float = 1.0
    forced_by: tuple[Forcing, ...] = ()
    candidates: tuple[Candidate, ...] = ()


def written_criteria(problem, trajectory: SampledTrajectory) -> dict:
    """The criteria the design optimises, on the samples of ``trajectory``: of G, or with nuisance
    effects of the object block's Schur complement (whitened, :func:`oed.model.gramian.criteria`)."""
    if problem.n_nuisance:
        return criteria(marginal(sampled_information(problem, trajectory), problem.n_nuisance))
    return criteria(sampled_gramian(problem, trajectory))


def retimed_criteria(problem, x: np.ndarray) -> dict:
    """The criteria of what trajectory.csv would hold for decision vector x: its trajectory
    retimed as the spec says, at the output rate (:func:`written_criteria`); ``design``'s
    ``written`` judge."""
    spec = problem.spec
    return written_criteria(problem, retime(problem, x, spec.retime, spec.output_rate).trajectory)


def timing_use(problem, trajectory: SampledTrajectory) -> dict[str, float]:
    """Each enabled timing limit → the largest fraction of its margined bound that the samples use
    (1: at the bound; the margined bounds are symmetric)."""
    samples = limit_samples(problem, trajectory, margined=True)
    return {name: float(np.max(np.abs(values) / np.maximum(upper, 1e-300)))
            for name, (values, _, upper) in samples.items() if name in TIMING_LIMITS}


def least_slowing(problem, trajectory: SampledTrajectory) -> tuple[float, dict[str, float]]:
    """The least uniform slowing k ≥ 1 of ``trajectory`` (at its own timing) that keeps every
    margined timing limit on its samples, and the least that each alone needs: (k, name → k_name);
    inf where no slowing up to MAX_SLOWING does (a torque that gravity alone breaks).

    Each limit's values on the slowed trajectory follow from the samples (:meth:`Limit.slowed`);
    k is found by a 5 % scan and bisection to 1e-7 relative (the torque rate need not be
    monotone in k).
    """
    space, margin = problem.space, problem.spec.limits.margin
    samples = Samples(space, trajectory)
    margined = {limit.name: (limit, limit.margined(*limit.bounds(space), margin)[1])
                for limit in space.limit_table if limit.timing and limit.real and limit.enabled(space)}

    def holds(names, k: float) -> bool:
        return all(np.max(np.abs(limit.slowed(samples, k)) / np.maximum(upper, 1e-300)) <= 1.0
                   for limit, upper in (margined[name] for name in names))

    each = {name: _least(lambda k, name=name: holds((name,), k)) for name in margined}
    overall = _least(lambda k: holds(margined, k), start=max(each.values(), default=1.0))
    return overall, each


def _least(holds, start: float = 1.0) -> float:
    """The least k ≥ start where ``holds(k)``, by a 5 % scan and bisection (inf past MAX_SLOWING)."""
    if not np.isfinite(start):
        return np.inf
    if holds(start):
        return start
    low = start
    while low < MAX_SLOWING:
        high = low * 1.05
        if holds(high):
            while high - low > 1e-7 * high:
                middle = 0.5 * (low + high)
                low, high = (low, middle) if holds(middle) else (middle, high)
            return high
        low = high
    return np.inf


def slowed(problem, x: np.ndarray, rate: float, attempts: int = 20) -> tuple[SampledTrajectory, float]:
    """The designed timing of x slowed uniformly by the least factor that keeps every margined
    timing limit on its own samples at ``rate`` Hz: (trajectory, k); k = inf (and the designed
    trajectory) when no slowing does.

    The factor comes from the designed samples (:func:`least_slowing`); the slowed trajectory's
    samples lie between those, so it is checked on them and slowed 0.02 % more until it holds.
    """
    designed = sample(problem, x, rate)
    k, _ = least_slowing(problem, designed)
    if not np.isfinite(k):
        return designed, k
    trajectory = sample(problem, x, rate, k) if k > 1 else designed
    for _ in range(attempts):
        if max(timing_use(problem, trajectory).values(), default=0.0) <= HOLDS:
            break
        k *= 1.0002
        trajectory = sample(problem, x, rate, k)
    return trajectory, k


def _path_samples(problem, x: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """Waypoints of the designed path by arc length: s (M,) rad (joint-space distance), q (M, nq).

    The designed path is rest to rest, so in its own time q'(t) vanishes at both ends;
    parameterised by arc length, |q'(s)| = 1 and TOPPRA is well conditioned.
    """
    t = np.linspace(0.0, problem.spec.duration, count)
    q = problem.excitation.basis(t, 0) @ problem.coefficients(x)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))]
    keep = np.r_[True, np.diff(s) > 1e-9 * max(s[-1], 1e-12)]
    return s[keep], q[keep]


def time_optimal(problem, x: np.ndarray, waypoints: int = 2001, gridpoints: int = 800):
    """TOPPRA on the designed path: a callable joint trajectory (toppra's) and its duration s."""
    import toppra as ta
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    limits, keep = problem.robot.limits, 1.0 - problem.spec.limits.margin
    s, q = _path_samples(problem, x, waypoints)
    path = ta.SplineInterpolator(s, q)
    velocity = keep * limits.velocity
    acceleration = keep * limits.acceleration
    constraints = [constraint.JointVelocityConstraint(np.column_stack([-velocity, velocity])),
                   constraint.JointAccelerationConstraint(np.column_stack([-acceleration, acceleration]))]
    if problem.spec.limits.torque:
        model, data = problem.robot.model, problem.robot.model.createData()

        def inverse_dynamics(qs, dqs, ddqs):
            """rnea on one state (nq,) or on a stack (N, nq), shape kept."""
            if np.ndim(qs) == 1:
                return pin.rnea(model, data, qs, dqs, ddqs).copy()
            return np.array([pin.rnea(model, data, a, b, c) for a, b, c in zip(qs, dqs, ddqs, strict=True)])

        effort = keep * limits.effort
        constraints.append(constraint.JointTorqueConstraint(
            inverse_dynamics, np.column_stack([-effort, effort]), np.zeros(problem.robot.nq),
            discretization_scheme=constraint.DiscretizationType.Interpolation))
    grid = np.linspace(0.0, s[-1], gridpoints + 1)
    instance = algo.TOPPRA(constraints, path, gridpoints=grid, parametrizer="ParametrizeSpline")
    trajectory = instance.compute_trajectory(0.0, 0.0)
    if trajectory is None:
        raise InfeasibleDesignError(
            f"{problem.spec.source}: TOPPRA found no feasible timing of the designed path "
            "(the path itself breaks a torque limit at rest?); lower limits.margin or raise "
            "limits.table_height")
    return trajectory, float(trajectory.duration)


def retime(problem, x: np.ndarray, mode: RetimeMode, rate: float) -> Retimed:
    """The trajectory of decision vector x at ``rate`` Hz, retimed as ``mode`` says (joint space;
    see the module doc for ``auto``)."""
    designed = sample(problem, x, rate)
    duration = problem.spec.duration
    if problem.spec.task_space or mode is RetimeMode.KEEP:
        return Retimed(designed, RetimeMode.KEEP, duration, None)
    if mode is RetimeMode.SLOW:
        trajectory, k = slowed(problem, x, rate)
        if not np.isfinite(k):
            raise InfeasibleDesignError(
                f"{problem.spec.source}: no uniform slowing of the designed timing keeps the torque "
                "limits (gravity alone breaks them); lower limits.margin or choose retime: auto")
        return Retimed(trajectory, RetimeMode.SLOW, duration * k, None, slowing=k)
    if mode is not RetimeMode.AUTO:
        return _toppra(problem, x, mode, rate)
    return _auto(problem, x, rate, designed)


def _candidate(problem, name: str, trajectory: SampledTrajectory) -> Candidate:
    values = written_criteria(problem, trajectory)
    use = timing_use(problem, trajectory)
    plain = values if not problem.n_nuisance else criteria(sampled_gramian(problem, trajectory))
    return Candidate(name, trajectory, float(trajectory.t[-1]), max(use.values(), default=0.0) <= HOLDS,
                     criterion_value(problem.spec.criterion, values), plain["lambda_min"], use)


def _auto(problem, x: np.ndarray, rate: float, designed: SampledTrajectory) -> Retimed:
    """AUTO: the designed timing when it keeps every margined timing limit; else the best of the
    uniformly slowed design and TOPPRA's stretched timing among those that keep them."""
    duration = problem.spec.duration
    first = _candidate(problem, DESIGNED, designed)
    if first.holds:
        return Retimed(designed, RetimeMode.KEEP, duration, None, candidates=(first,))
    _, each = least_slowing(problem, designed)
    forced = tuple(Forcing(name, first.use[name], each[name])
                   for name in sorted(each, key=lambda n: -each[n]) if first.use[name] > HOLDS)
    candidates = [first]
    trajectory, k = slowed(problem, x, rate)
    if np.isfinite(k):
        candidates.append(_candidate(problem, SLOWED, trajectory))
    try:
        stretched = _toppra(problem, x, RetimeMode.STRETCH, rate)
        candidates.append(_candidate(problem, STRETCHED, stretched.trajectory))
    except InfeasibleDesignError as error:
        log.info("no TOPPRA timing of the designed path: %s", error)
        stretched = None
    kept = [c for c in candidates[1:] if c.holds] or candidates[1:] or [first]
    best = max(kept, key=lambda c: c.criterion)
    log.info("the designed timing breaks %s; %s", ", ".join(f"{f.limit} ({100 * (f.use - 1):.2g} % over its "
             f"margined limit)" for f in forced),
             ", ".join(f"{c.name} {c.duration_s:.2f} s criterion {c.criterion:.4g}"
                       + ("" if c.holds else " (breaks a limit)") for c in candidates))
    common = {"forced_by": forced, "candidates": tuple(candidates)}
    if best.name == SLOWED:
        return Retimed(best.trajectory, RetimeMode.SLOW, best.duration_s, None if stretched is None
                       else stretched.time_optimal_duration_s, slowing=k, **common)
    if best.name == STRETCHED:
        return Retimed(best.trajectory, stretched.mode, best.duration_s, stretched.time_optimal_duration_s,
                       **common)
    return Retimed(designed, RetimeMode.KEEP, duration, None, **common)


def _toppra(problem, x: np.ndarray, mode: RetimeMode, rate: float) -> Retimed:
    """TIME_OPTIMAL or STRETCH: TOPPRA's timing (stretched to the designed duration), slowed into
    the margined limits on every sample."""
    toppra_trajectory, fastest = time_optimal(problem, x)
    applied = RetimeMode.TIME_OPTIMAL if mode is RetimeMode.TIME_OPTIMAL else RetimeMode.STRETCH
    duration = fastest
    if applied is RetimeMode.STRETCH:
        if fastest > problem.spec.duration:
            log.warning("the time-optimal timing (%.2f s) is longer than the designed %.2f s; "
                        "keeping the time-optimal one", fastest, problem.spec.duration)
            applied = RetimeMode.TIME_OPTIMAL
        else:
            duration = problem.spec.duration
    trajectory = _resample(toppra_trajectory, fastest, duration, rate)
    trajectory, duration = _slow_into_limits(problem, toppra_trajectory, fastest, duration, trajectory, rate)
    return Retimed(trajectory, applied, duration, fastest)


def _resample(toppra_trajectory, fastest: float, duration: float, rate: float) -> SampledTrajectory:
    """TOPPRA's timing (``fastest`` s) slowed uniformly to ``duration`` s, at ``rate`` Hz."""
    factor = fastest / duration  # time-optimal time per retimed second
    t = output_times(duration, rate)
    tau = np.minimum(t * factor, fastest)
    q, dq, ddq = (np.asarray(toppra_trajectory(tau, order)) * factor**order for order in range(3))
    # toppra's trajectory has no third derivative: the jerk is differentiated at the output rate.
    return SampledTrajectory(t=t, q=q, dq=dq, ddq=ddq, dddq=np.gradient(ddq, t, axis=0))


def _slow_into_limits(problem, toppra_trajectory, fastest: float, duration: float,
                      trajectory: SampledTrajectory, rate: float,
                      attempts: int = 30) -> tuple[SampledTrajectory, float]:
    """A uniform slowing of TOPPRA's timing (``trajectory``, ``duration`` s long), slowed
    further until it keeps the margined limits on every sample: (trajectory, duration s).

    TOPPRA bounds velocity, acceleration and torque at its grid points only, and not the
    jerk; its spline can exceed them in between. Slowing by k divides velocity by k,
    acceleration by k² and jerk by k³, so each step slows by the largest of those ratios
    (0.1 % more, as the samples move); torque, whose gravity part does not scale, by 2 %. The
    torque rate ``∂τ/∂q dq + ∂τ/∂dq ddq + M dddq`` falls as 1/k to 1/k³, so by the cube root of
    its ratio (never further than needed; the loop repeats until it is inside).
    """
    limits, spec_limits, keep = problem.robot.limits, problem.spec.limits, 1.0 - problem.spec.limits.margin
    start = duration
    for _ in range(attempts):
        needed = [np.max(np.abs(trajectory.dq) / (keep * limits.velocity)),
                  np.sqrt(np.max(np.abs(trajectory.ddq) / (keep * limits.acceleration)))]
        if spec_limits.jerk:
            needed.append(np.cbrt(np.max(np.abs(trajectory.dddq) / (keep * limits.jerk))))
        if spec_limits.torque_rate is not None:
            rates, _, bound = limit_samples(problem, trajectory)["torque_rate"]
            needed.append(np.cbrt(np.max(np.abs(rates) / (keep * bound))))
        slowing = float(max(needed))
        if slowing > 1.0:
            slowing *= 1.001
        elif spec_limits.torque and _torque_ratio(problem, trajectory) > keep:
            slowing = 1.02
        else:
            break
        duration *= slowing
        trajectory = _resample(toppra_trajectory, fastest, duration, rate)
    else:
        log.warning("slowing the timing to %.2f s did not bring every timing limit inside its "
                    "margin; result.json's max_violation gives what remains", duration)
    if duration > start:
        log.info("the %.2f s timing exceeds a limit between TOPPRA's grid points; slowed to %.2f s",
                 start, duration)
    return trajectory, duration


def _torque_ratio(problem, trajectory: SampledTrajectory) -> float:
    """Largest |τ| / effort limit on the samples (inverse dynamics with the nominal object)."""
    tau, _, effort = limit_samples(problem, trajectory)["torque"]
    return float(np.max(np.abs(tau) / effort))

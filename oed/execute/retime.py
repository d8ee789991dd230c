"""Time parameterisation of a designed joint path with TOPPRA, and its dense checks.

The designed trajectory fixes a geometric path q(s) and a timing. TOPPRA finds the
fastest timing of the same path under the joint velocity and acceleration limits
and the torque limits of the arm carrying the nominal object (inverse dynamics by
Pinocchio's ``rnea``), rest to rest; the spline parameterisation keeps the
acceleration continuous. ``stretch`` then slows that timing uniformly to the
designed duration. TOPPRA holds its limits at its grid points and has no jerk limit,
so either timing is then checked on every output sample and slowed uniformly, when
needed, until velocity, acceleration, jerk and torque keep their margined limits.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from oed.design.limits import JOINT_LIMITS
from oed.design.sampling import dense_violations, limit_samples, sample
from oed.errors import InfeasibleDesignError
from oed.model.trajectory import SampledTrajectory, output_times
from oed.spec.enums import RetimeMode

log = logging.getLogger("oed")

#: The limits that a new timing of the same path changes (:attr:`oed.design.limits.Limit.timing`).
TIMING_LIMITS = tuple(limit.name for limit in JOINT_LIMITS if limit.timing)


@dataclass(frozen=True)
class Retimed:
    """A retimed trajectory at the output rate and what was done to it."""

    trajectory: SampledTrajectory
    mode: RetimeMode  # the mode actually applied (AUTO resolves to KEEP or STRETCH)
    duration_s: float
    time_optimal_duration_s: float | None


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
    """The trajectory of decision vector x at ``rate`` Hz, retimed as ``mode`` says (joint space)."""
    designed = sample(problem, x, rate)
    if problem.spec.task_space or mode is RetimeMode.KEEP:
        return Retimed(designed, RetimeMode.KEEP, problem.spec.duration, None)
    if mode is RetimeMode.AUTO:
        # Retiming can mend velocity, acceleration, jerk and torque, not the path's positions.
        violations = dense_violations(problem, designed)
        if max((v for k, v in violations.items() if k in TIMING_LIMITS), default=0.0) == 0:
            return Retimed(designed, RetimeMode.KEEP, problem.spec.duration, None)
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

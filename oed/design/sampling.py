"""Dense sampling of a designed trajectory, its Gramian on the samples, and dense limit checks.

Numeric only: the symbolic graph lives in :mod:`oed.design`. Torques and the
sensor height on the samples come from the robot's node function (the CasADi
Newton–Euler pass, tested against Pinocchio's ``rnea``), mapped over samples; which
limits are checked, and how, is each :class:`oed.design.limits.Limit`'s.
"""

from __future__ import annotations

import numpy as np

from oed.design.limits import Samples
from oed.model.rotations import integrate_orientation, quaternion_to_rotation
from oed.model.trajectory import SampledTrajectory, output_times
from oed.spec.enums import Phase


def sample(problem, x: np.ndarray, rate: float, slowing: float = 1.0) -> SampledTrajectory:
    """Sample the trajectory of decision vector x (n_x,) of a DesignProblem at ``rate`` Hz;
    ``slowing`` k ≥ 1: the same motion slowed uniformly, q_k(t) = q(t/k) over k times the
    designed duration (its order-th derivative divided by k^order)."""
    duration = problem.spec.duration
    t = output_times(duration * slowing, rate)
    own = t / slowing if slowing != 1.0 else t
    C = problem.coefficients(x)
    ex = problem.excitation
    if problem.spec.task_space:
        return SampledTrajectory(t=t, omega=ex.basis(own, 0) @ C / slowing,
                                 domega=ex.basis(own, 1) @ C / slowing**2,
                                 ddomega=ex.basis(own, 2) @ C / slowing**3)
    q, dq, ddq, dddq = (ex.basis(own, d) @ C / slowing**d for d in range(4))
    return SampledTrajectory(t=t, q=q, dq=dq, ddq=ddq, dddq=dddq)


def body_motion(problem, trajectory: SampledTrajectory):
    """ω, ω̇, a − g at the samples (each (N, 3), sensor frame), through the robot's node function."""
    if not trajectory.joint_space:
        zeros = np.zeros_like(trajectory.omega)
        return trajectory.omega, trajectory.domega, zeros
    n = len(trajectory.t)
    _, omega, domega, specific_force, _ = problem.robot.node_function.map(n)(
        trajectory.q.T, trajectory.dq.T, trajectory.ddq.T)
    return (np.asarray(omega).T, np.asarray(domega).T, np.asarray(specific_force).T)


def sampled_gramian(problem, trajectory: SampledTrajectory) -> np.ndarray:
    """G = ∫ Hᵀ R⁻¹ H dt (n, n) by the trapezoid rule over the samples, whitened by the spec's noise."""
    omega, domega, specific_force = body_motion(problem, trajectory)
    if problem.spec.phase is Phase.FULL and not trajectory.joint_space:
        specific_force = -task_space_gravity(problem, trajectory)
    weights = np.full(len(trajectory.t), trajectory.t[1] - trajectory.t[0])
    weights[[0, -1]] /= 2
    G = problem.information.gramian(omega.T, domega.T, specific_force.T, np.zeros_like(omega).T, weights)
    return np.asarray(G)


def sampled_information(problem, trajectory: SampledTrajectory) -> np.ndarray:
    """G̃ (n_ν + n, n_ν + n) on the samples with the problem's nuisance effects first (trapezoid
    rule, whitened by the spec's noise); the plain G when the problem has none."""
    augmented = problem.augmented
    if augmented is None:
        return sampled_gramian(problem, trajectory)
    omega, domega, specific_force = body_motion(problem, trajectory)
    n = len(trajectory.t)
    if trajectory.joint_space:
        ddomega, rate = (np.asarray(v).T for v in problem.robot.motion_rate_function.map(n)(
            trajectory.q.T, trajectory.dq.T, trajectory.ddq.T, trajectory.dddq.T))
    else:
        ddomega = (trajectory.ddomega if trajectory.ddomega is not None
                   else np.gradient(trajectory.domega, trajectory.t, axis=0))
        if problem.space.uses_gravity:
            specific_force = -task_space_gravity(problem, trajectory)
            rate = -np.cross(omega, specific_force)
        else:
            rate = np.zeros_like(omega)
    weights = np.full(n, trajectory.t[1] - trajectory.t[0])
    weights[[0, -1]] /= 2
    # the drift column's t is the time since the trajectory's start (oed.design.nuisance), not its clock
    return np.asarray(augmented.gramian(omega.T, domega.T, ddomega.T,
                                        specific_force.T, rate.T, trajectory.t - trajectory.t[0], weights))


def task_space_rotations(problem, trajectory: SampledTrajectory) -> np.ndarray:
    """Sensor → world rotations (N, 3, 3) of a task-space trajectory, integrated from ω."""
    start = quaternion_to_rotation(problem.spec.excitation.initial_orientation)
    return integrate_orientation(trajectory.omega, trajectory.t, start)


def task_space_gravity(problem, trajectory: SampledTrajectory, rotations: np.ndarray | None = None):
    """Gravity in the body frame (N, 3) m/s², orientation integrated from ω (task space)."""
    rotations = task_space_rotations(problem, trajectory) if rotations is None else rotations
    return np.einsum("kji,j->ki", rotations, np.asarray(problem.spec.gravity))


def limit_samples(problem, trajectory: SampledTrajectory, real: bool = True,
                  margined: bool = False) -> dict[str, tuple[np.ndarray, ...]]:
    """Each enforced limit on the samples: name → (values (N, channels), lower, upper (channels,)).

    The limits of the problem's table (:data:`oed.design.limits.JOINT_LIMITS` or
    :data:`~oed.design.limits.TASK_LIMITS`) that its spec enables, in the table's order, with
    the limits themselves as bounds (not the margined ones). Joint space: ``position``,
    ``velocity``, ``acceleration``, ``jerk``, ``torque``, ``torque_rate`` (nq channels each), and
    ``table`` (1 channel, the sensor height, no upper bound). Task space: ``velocity``, the ω box
    (3 channels). ``real=False``: the design's own conditions instead (:func:`proxy_samples`).
    ``margined``: with the bounds the design keeps (:meth:`oed.design.limits.Limit.margined` at
    ``limits.margin``) instead of the limits.
    """
    space = problem.space
    samples = Samples(space, trajectory)
    margin = problem.spec.limits.margin
    out = {}
    for limit in space.limit_table:
        if limit.real == real and limit.enabled(space):
            bounds = limit.bounds(space)
            bounds = limit.margined(*bounds, margin) if margined else bounds
            out[limit.name] = (limit.dense(samples), *bounds)
    return out


def target_samples(problem, trajectory: SampledTrajectory) -> dict[str, tuple[np.ndarray, ...]]:
    """What the design keeps, on the samples: every real limit with its margined bounds, and the
    collision proxy above ``collision.margin`` (the refinement's dense targets; like
    :func:`limit_samples`)."""
    return {**limit_samples(problem, trajectory, margined=True), **proxy_samples(problem, trajectory)}


def limit_use(samples: dict[str, tuple[np.ndarray, ...]]) -> dict[str, float]:
    """The largest fraction of each two-sided limit that the samples use: max |v − c| / h over
    samples and channels, c and h the middle and half-width of [lower, upper] (|v| / limit for
    a symmetric one; the joint range from its middle). 1 is at the limit. One-sided limits
    (the table height) have no fraction and are left out. ``samples``: :func:`limit_samples`."""
    out = {}
    for name, (values, lower, upper) in samples.items():
        if np.all(np.isfinite(lower)) and np.all(np.isfinite(upper)) and values.size:
            middle, half = 0.5 * (upper + lower), np.maximum(0.5 * (upper - lower), 1e-300)
            out[name] = float(np.max(np.abs(values - middle) / half))
    return out


def proxy_samples(problem, trajectory: SampledTrajectory) -> dict[str, tuple[np.ndarray, ...]]:
    """The collision proxy on the samples, like :func:`limit_samples`: ``{"collision_proxy": (values
    (N, rows) m, lower = collision.margin (rows,), upper = inf)}``, or {} when the design does not keep
    it (task space, ``collision.constrain`` off). It is the NLP's row, not a real limit: the
    meshes are checked by :mod:`oed.collision`."""
    return limit_samples(problem, trajectory, real=False)


def torques(robot, trajectory: SampledTrajectory) -> np.ndarray:
    """τ (N, nq) N·m on the samples: Newton–Euler with the nominal object (``robot.node_function``)."""
    n = len(trajectory.t)
    tau = robot.node_function.map(n)(trajectory.q.T, trajectory.dq.T, trajectory.ddq.T)[4]
    return np.asarray(tau).T


def torque_rates(robot, trajectory: SampledTrajectory) -> np.ndarray:
    """dτ/dt (N, nq) N·m/s on the samples, nominal object included (``robot.torque_rate_function``)."""
    n = len(trajectory.t)
    return np.asarray(robot.torque_rate_function.map(n)(
        trajectory.q.T, trajectory.dq.T, trajectory.ddq.T, trajectory.dddq.T)).T


def channel_excess(samples: dict[str, tuple[np.ndarray, ...]]) -> dict[str, np.ndarray]:
    """Largest excess over each limit of :func:`limit_samples` output, per channel (≥ 0)."""
    return {name: np.maximum(np.maximum(values - upper, lower - values).max(axis=0), 0.0)
            for name, (values, lower, upper) in samples.items()}


def dense_excess(problem, trajectory: SampledTrajectory) -> dict[str, np.ndarray]:
    """Largest excess over each limit (not the margined one) on the samples, per channel.

    The keys of :func:`limit_samples`; values (channels,) ≥ 0, 0 where the limit holds
    everywhere.
    """
    return channel_excess(limit_samples(problem, trajectory))


def dense_violations(problem, trajectory: SampledTrajectory) -> dict[str, float]:
    """Largest excess over each limit on the samples, the keys of :func:`dense_excess`; 0 when none."""
    return {name: float(values.max()) for name, values in dense_excess(problem, trajectory).items()}

"""Measurement simulator: the wrench of a true object along a trajectory, with noise.

The output is a :class:`~oed.logs.MeasuredLog`, so the same files feed the
estimator and the measured-data loop. Joint-space trajectories are logged with
``kinematics: joints`` (q, dq, ddq); task-space ones with ``kinematics: pose``
(the sensor origin held at the world origin, the orientation integrated from ω,
and the gyroscope, accelerometer and angular acceleration streams).
"""

from __future__ import annotations

import numpy as np

from .excitation import rotation_to_quaternion
from .logs import LogMetadata, MeasuredLog
from .sampling import SampledTrajectory, body_motion, task_space_gravity, task_space_rotations
from .wrench import regressor_samples


def body_signals(problem, trajectory: SampledTrajectory):
    """ω, ω̇, a − g at the samples (each (N, 3), sensor frame) and the rotations (N, 3, 3) or None.

    Task space: the origin is still, so a − g = −Rᵀ g_world with R integrated from ω.
    """
    omega, domega, specific_force = body_motion(problem, trajectory)
    rotations = None
    if not trajectory.joint_space:
        rotations = task_space_rotations(problem, trajectory)
        specific_force = -task_space_gravity(problem, trajectory, rotations)
    return omega, domega, specific_force, rotations


def simulate_log(problem, trajectory: SampledTrajectory, true_parameters: np.ndarray,
                 rng: np.random.Generator, force_std: float | None = None,
                 torque_std: float | None = None) -> MeasuredLog:
    """Noisy wrench of an object with parameters π (10,) along ``trajectory``.

    Noise is white Gaussian with per-axis standard deviations (default: the spec's noise),
    N and N·m, drawn from ``rng``.
    """
    spec = problem.spec
    force_std = spec.noise.force if force_std is None else force_std
    torque_std = spec.noise.torque if torque_std is None else torque_std
    omega, domega, specific_force, rotations = body_signals(problem, trajectory)
    Y = regressor_samples(omega, domega, specific_force, np.zeros_like(omega))
    wrench = Y @ np.asarray(true_parameters, dtype=float)
    noise = rng.standard_normal(wrench.shape) * np.r_[np.full(3, force_std), np.full(3, torque_std)]
    wrench = wrench + noise
    if trajectory.joint_space:
        rs = spec.robot
        metadata = LogMetadata("joints", rs.model, rs.sensor_frame, tuple(spec.gravity),
                               force_std, torque_std)
        return MeasuredLog(t=trajectory.t, force=wrench[:, :3], torque=wrench[:, 3:], metadata=metadata,
                           q=trajectory.q, dq=trajectory.dq, ddq=trajectory.ddq)
    metadata = LogMetadata("pose", gravity=tuple(spec.gravity), noise_force=force_std,
                           noise_torque=torque_std)
    return MeasuredLog(
        t=trajectory.t, force=wrench[:, :3], torque=wrench[:, 3:], metadata=metadata,
        position=np.zeros((len(trajectory.t), 3)),
        quaternion=np.array([rotation_to_quaternion(R) for R in rotations]),
        omega=omega, acc=specific_force, domega=domega)

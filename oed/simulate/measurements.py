"""Measurement simulator: the wrench of a true object along a trajectory, with noise and effects.

The output is a :class:`~oed.identify.logs.MeasuredLog`, so the same files feed the
estimator and the measured-data loop. Joint-space trajectories are logged with
``kinematics: joints`` (q, dq, ddq) or ``pose`` (forward kinematics); task-space
ones with ``kinematics: pose`` (the sensor origin held at the world origin, the
orientation integrated from ω, and the gyroscope, accelerometer and angular
acceleration streams). The injected effects are in :mod:`oed.simulate.injected`, the motion in
:mod:`oed.simulate.motion`; their names are re-exported here.

:func:`simulate_log` is the plain noisy log of a sampled design (the campaign's).
:func:`simulate_measurements` adds what real logs carry and their metadata never
declares: injected effects (:class:`InjectedBias`, :class:`InjectedDrift`, :class:`InjectedDelay`,
:class:`InjectedMisalignment`, :class:`InjectedScale`, :class:`InjectedFlexible`; names and parameters as in
``docs/outputs.md``), kinematic noise, a sample-and-hold wrench
stream and dropped rows, all drawn from one seeded generator. It evaluates the
true motion at any time (:class:`Motion`: the excitation basis of a design, or
cubic splines through a ``trajectory.csv``; :mod:`oed.simulate.motion`), so a delay is simulated exactly,
independently of any interpolation of the estimator. Numeric only; scipy (installed
with toppra) is imported where it is used, so importing this module stays cheap.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, fields

import numpy as np

from oed.design.sampling import body_motion, task_space_gravity, task_space_rotations
from oed.errors import SimulationError
from oed.identify.logs import LogMetadata, MeasuredLog
from oed.model.rotations import rotation_to_quaternion
from oed.model.trajectory import SampledTrajectory
from oed.model.wrench import parameters_from_physical, regressor_samples
from oed.simulate.injected import (  # noqa: F401 (re-exported: the simulator's public names)
    Effects,
    InjectedBias,
    InjectedDelay,
    InjectedDrift,
    InjectedFlexible,
    InjectedMisalignment,
    InjectedModes,
    InjectedScale,
    _finite_number,
    _finite_vector,
    apply_effects,
    effect_from_values,
    flexible_response,
    parse_effect,
    parse_effects,
)
from oed.simulate.motion import (  # noqa: F401 (re-exported)
    Motion,
    SensorMotion,
    motion_from_problem,
    motion_from_trajectory,
    rigid_wrench,
    sensor_motion,
    uniform_times,
)
from oed.spec.inertia import inertia_matrix, physical_inertia_problem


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


# --- the measurement simulator with injected effects ------------------------------------------
#
# From the object to the logged number: the rigid wrench of the true object, then the
# effects (flexible, delay, misalignment, scale, bias and drift), then white noise, then
# the logger (sample-and-hold, dropped rows). The log's metadata never names the effects.



@dataclass(frozen=True)
class GroundTruth:
    """The true object: ``mass`` kg, ``com`` (3,) m and ``inertia`` (3, 3) kg·m² about the COM, sensor axes.

    ``inertia`` may be given as its 3 diagonal values. It must be physical (positive
    definite, triangle inequality on its principal moments).
    """

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, ...], ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", _finite_number("mass", self.mass, 0.0, strict=True))
        object.__setattr__(self, "com", _finite_vector("com", self.com, 3))
        inertia = inertia_matrix(self.inertia)
        if inertia is None:
            raise SimulationError(f"inertia: expected 3 diagonal values or a symmetric 3x3 matrix, kg·m², "
                                  f"got {self.inertia!r}")
        problem = physical_inertia_problem(inertia)
        if problem:
            raise SimulationError(f"inertia: {problem}")
        object.__setattr__(self, "inertia", tuple(tuple(row) for row in inertia.tolist()))

    @property
    def parameters(self) -> np.ndarray:
        """π (10,) about the sensor origin, :mod:`oed.model.wrench`'s order."""
        return parameters_from_physical(self.mass, self.com, np.array(self.inertia))


@dataclass(frozen=True)
class Acquisition:
    """How the log is acquired and written.

    Args:
        form: ``"joints"`` (q, and dq, ddq) or ``"pose"`` (position, quaternion, and gyroscope,
            accelerometer, angular acceleration) columns.
        derivatives: write dq, ddq (joints) or the gyroscope, accelerometer and angular
            acceleration (pose).
        force_std, torque_std: white Gaussian wrench noise per axis, N and N·m (0: none).
        kinematic_std: noise added to q (rad, joints) or to the gyroscope (rad/s) and the
            accelerometer (m/s²) columns (pose).
        accelerometer_std, angular_acceleration_std: white noise on the accelerometer (m/s²) and
            on the logged angular acceleration (rad/s²) columns (pose), on top of kinematic_std.
        accelerometer_rotation: the accelerometer's axes rotated from the sensor frame by this
            rotation vector (rad): it logs Rᵀ (a − g) before its gains and offsets.
        accelerometer_scale, accelerometer_bias: the accelerometer's own per-axis gains (a number:
            one for its three axes) and offset (m/s², sensor axes), errors of the IMU, not of the motion.
        hold: the wrench updates every ``hold`` rows and repeats its value in between (≥ 1).
        drop: fraction of rows removed at random, never the first or the last (0 ≤ drop < 1).
    """

    form: str = "joints"
    derivatives: bool = True
    force_std: float = 0.05
    torque_std: float = 0.005
    kinematic_std: float = 0.0
    accelerometer_std: float = 0.0
    angular_acceleration_std: float = 0.0
    accelerometer_rotation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accelerometer_scale: float | tuple[float, float, float] = 1.0
    accelerometer_bias: tuple[float, float, float] = (0.0, 0.0, 0.0)
    hold: int = 1
    drop: float = 0.0

    def __post_init__(self) -> None:
        if self.form not in ("joints", "pose"):
            raise SimulationError(f"form: expected joints or pose, got {self.form!r}")
        for name in ("force_std", "torque_std", "kinematic_std", "accelerometer_std",
                     "angular_acceleration_std"):
            object.__setattr__(self, name, _finite_number(name, getattr(self, name), 0.0))
        if isinstance(self.hold, bool) or not isinstance(self.hold, int | np.integer) or self.hold < 1:
            raise SimulationError(f"hold: expected an integer ≥ 1, got {self.hold!r}")
        drop = _finite_number("drop", self.drop, 0.0)
        if drop >= 1:
            raise SimulationError(f"drop: expected a fraction in [0, 1), got {self.drop!r}")
        object.__setattr__(self, "drop", drop)



def sample_and_hold(values: np.ndarray, hold: int) -> np.ndarray:
    """Rows 0, hold, 2·hold, … of ``values`` (N, k), each repeated until the next update."""
    return values[(np.arange(len(values)) // hold) * hold]


def kept_rows(n: int, drop: float, rng: np.random.Generator) -> np.ndarray:
    """Indices of the rows kept after dropping round(drop · n) of them, never the first or last."""
    count = min(int(round(drop * n)), max(n - 2, 0))
    if count == 0:
        return np.arange(n)
    dropped = rng.choice(np.arange(1, n - 1), size=count, replace=False)
    return np.setdiff1d(np.arange(n), dropped)


def simulate_measurements(motion: Motion, truth: GroundTruth, rng: np.random.Generator,
                          effects: Effects | None = None, acquisition: Acquisition | None = None,
                          times: np.ndarray | None = None) -> MeasuredLog:
    """A measured log of ``truth`` held along ``motion``, with injected ``effects`` and noise.

    ``times`` (N,) s, increasing (default: the motion's own samples). From the object to the
    logged number: the rigid wrench, evaluated at t − delay_s (the kinematics exactly there),
    then flexible, misalignment, scale, bias and drift (:func:`apply_effects`), white noise,
    sample-and-hold and dropped rows; the kinematic columns are the motion at t plus
    kinematic noise. Draws from ``rng`` in a fixed order (wrench noise (N, 6), kinematic
    noise, dropped rows), so a seed reproduces the log whatever the effects. The metadata
    carries the nominal noise and never the effects.
    """
    effects = Effects() if effects is None else effects
    acquisition = Acquisition() if acquisition is None else acquisition
    if acquisition.form == "joints" and not motion.joint_space:
        raise SimulationError("form joints: a task-space trajectory (ω) has no joints; use form pose")
    times = motion.times if times is None else np.asarray(times, dtype=float).reshape(-1)
    if len(times) < 2 or np.any(np.diff(times) <= 0):
        raise SimulationError("times: expected at least 2 strictly increasing sample times")
    rows = sensor_motion(motion, times)
    delay = 0.0 if effects.delay is None else effects.delay.delay_s
    shifted = rows if delay == 0 else sensor_motion(motion, times - delay)
    wrench = apply_effects(rigid_wrench(shifted, truth.parameters), times, effects)
    stds = np.r_[np.full(3, acquisition.force_std), np.full(3, acquisition.torque_std)]
    wrench = sample_and_hold(wrench + rng.standard_normal(wrench.shape) * stds, acquisition.hold)
    log = _assemble_log(motion, rows, wrench, acquisition, rng)
    keep = kept_rows(len(times), acquisition.drop, rng)
    if len(keep) == len(times):
        return log
    arrays = {f.name: getattr(log, f.name)[keep] for f in fields(log)
              if isinstance(getattr(log, f.name), np.ndarray)}
    return dataclasses.replace(log, **arrays)


def _assemble_log(motion: Motion, rows: SensorMotion, wrench: np.ndarray, acquisition: Acquisition,
                  rng: np.random.Generator) -> MeasuredLog:
    """The log's columns and metadata at every row (before dropping rows)."""
    noise = (acquisition.force_std or None, acquisition.torque_std or None)
    t, std, derivatives = rows.trajectory.t, acquisition.kinematic_std, acquisition.derivatives
    common = dict(t=t, force=wrench[:, :3], torque=wrench[:, 3:])
    if acquisition.form == "joints":
        trajectory = rows.trajectory
        q = trajectory.q + rng.standard_normal(trajectory.q.shape) * std
        metadata = LogMetadata("joints", motion.robot_name, motion.robot.sensor_frame, motion.gravity, *noise)
        return MeasuredLog(**common, metadata=metadata, q=q, dq=trajectory.dq if derivatives else None,
                           ddq=trajectory.ddq if derivatives else None)
    from scipy.spatial.transform import Rotation

    imu = rng.standard_normal((len(t), 6)) * std
    quaternion = Rotation.from_matrix(rows.rotation).as_quat()[:, [3, 0, 1, 2]]  # [w, x, y, z]
    quaternion *= np.where(quaternion[:, :1] < 0, -1.0, 1.0)
    metadata = LogMetadata("pose", gravity=motion.gravity, noise_force=noise[0], noise_torque=noise[1])
    streams = {}
    if derivatives:
        tilt = Rotation.from_rotvec(np.asarray(acquisition.accelerometer_rotation, dtype=float)).as_matrix()
        gains = np.asarray(acquisition.accelerometer_scale, dtype=float)
        offsets = np.asarray(acquisition.accelerometer_bias, dtype=float)
        accelerometer = gains * (rows.specific_force @ tilt) + offsets
        # drawn only when asked for, so that a seed gives the same log as before these existed
        extra = np.zeros((len(t), 6))
        if acquisition.accelerometer_std or acquisition.angular_acceleration_std:
            stds = np.r_[np.full(3, acquisition.accelerometer_std),
                         np.full(3, acquisition.angular_acceleration_std)]
            extra = rng.standard_normal((len(t), 6)) * stds
        streams = dict(omega=rows.omega + imu[:, :3], acc=accelerometer + imu[:, 3:] + extra[:, :3],
                       domega=rows.domega + extra[:, 3:])
    return MeasuredLog(**common, metadata=metadata, position=rows.position, quaternion=quaternion, **streams)

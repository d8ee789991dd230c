"""Measurement simulator: the wrench of a true object along a trajectory, with noise and effects.

The output is a :class:`~oed.logs.MeasuredLog`, so the same files feed the
estimator and the measured-data loop. Joint-space trajectories are logged with
``kinematics: joints`` (q, dq, ddq) or ``pose`` (forward kinematics); task-space
ones with ``kinematics: pose`` (the sensor origin held at the world origin, the
orientation integrated from ω, and the gyroscope, accelerometer and angular
acceleration streams).

:func:`simulate_log` is the plain noisy log of a sampled design (the campaign's).
:func:`simulate_measurements` adds what real logs carry and their metadata never
declares: injected effects (:class:`Bias`, :class:`Drift`, :class:`Delay`,
:class:`Misalignment`, :class:`Scale`, :class:`Flexible`; names and parameters as in
``docs/outputs.md``), kinematic noise, a sample-and-hold wrench
stream and dropped rows, all drawn from one seeded generator. It evaluates the
true motion at any time (:class:`Motion`: the excitation basis of a design, or
cubic splines through a ``trajectory.csv``), so a delay is simulated exactly,
independently of any interpolation of the estimator. Numeric only; scipy (installed
with toppra) is imported where it is used, so importing this module stays cheap.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING

import numpy as np

from oed.design.sampling import body_motion, task_space_gravity, task_space_rotations
from oed.errors import SimulationError
from oed.identify.logs import LogMetadata, MeasuredLog
from oed.model.rotations import integrate_orientation, quaternion_to_rotation, rotation_to_quaternion
from oed.model.trajectory import SampledTrajectory
from oed.model.wrench import parameters_from_physical, regressor_samples

if TYPE_CHECKING:
    from oed.model.robot import RobotModel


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


def _finite_vector(name: str, values, length: int) -> tuple[float, ...]:
    """``values`` as a tuple of ``length`` finite floats, or a :class:`SimulationError` naming ``name``."""
    try:
        array = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        array = np.array([np.nan])
    if array.size != length or not np.all(np.isfinite(array)):
        raise SimulationError(f"{name}: expected {length} finite number(s), got {values!r}")
    return tuple(float(v) for v in array)


def _finite_number(name: str, value, low: float | None = None, strict: bool = False) -> float:
    number = _finite_vector(name, value, 1)[0]
    if low is not None and (number <= low if strict else number < low):
        raise SimulationError(f"{name}: expected a number {'>' if strict else '≥'} {low:g}, got {value!r}")
    return number


@dataclass(frozen=True)
class Bias:
    """A constant offset added to the wrench (a sensor tared without the object, thermal offset).

    ``force`` (3,) N and ``torque`` (3,) N·m, sensor frame.
    """

    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", _finite_vector("bias.force", self.force, 3))
        object.__setattr__(self, "torque", _finite_vector("bias.torque", self.torque, 3))


@dataclass(frozen=True)
class Drift:
    """A bias that grows linearly in time (the sensor warming up): logged += rate · (t − t_first_row).

    ``force_rate`` (3,) N/s and ``torque_rate`` (3,) N·m/s, sensor frame.
    """

    force_rate: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque_rate: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "force_rate", _finite_vector("drift.force_rate", self.force_rate, 3))
        object.__setattr__(self, "torque_rate", _finite_vector("drift.torque_rate", self.torque_rate, 3))


@dataclass(frozen=True)
class Delay:
    """The wrench stream lags the kinematics by ``delay_s`` s.

    Positive when the row at t holds the wrench of t − delay_s. Physically: the sensor's
    filter and transport latency against the robot's joint encoders.
    """

    delay_s: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "delay_s", _finite_number("delay.delay_s", self.delay_s))


@dataclass(frozen=True)
class Misalignment:
    """The real sensor axes are rotated from the declared ones by ``rotation_vector`` (3,) rad.

    The logged force is Rᵀ f and the logged torque Rᵀ τ, R = exp(S(rotation_vector)), f and τ
    in the declared axes (a sensor mounted a few degrees off its drawing).
    """

    rotation_vector: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "rotation_vector",
                           _finite_vector("misalignment.rotation_vector", self.rotation_vector, 3))

    @property
    def rotation(self) -> np.ndarray:
        """R (3, 3), real axes → declared axes."""
        from scipy.spatial.transform import Rotation

        return Rotation.from_rotvec(np.array(self.rotation_vector)).as_matrix()


@dataclass(frozen=True)
class Scale:
    """Per-axis gains of the wrench (a wrong calibration matrix diagonal): logged_i = gain_i · wrench_i.

    ``force`` (3,) and ``torque`` (3,), dimensionless; 1 is none.
    """

    force: tuple[float, float, float] = (1.0, 1.0, 1.0)
    torque: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", _finite_vector("scale.force", self.force, 3))
        object.__setattr__(self, "torque", _finite_vector("scale.torque", self.torque, 3))


@dataclass(frozen=True)
class Flexible:
    """A compliant mode between sensor and object: a spring and a damper in parallel.

    The object's wrench u reaches the sensor through
    ``H(s) = (2ζω s + ω²) / (s² + 2ζω s + ω²)``, ω = 2π ``frequency_hz`` (Hz), ζ =
    ``damping_ratio``; DC gain 1, so it shows only when the motion has energy near the mode
    (a soft grasp, a long tool).
    """

    frequency_hz: float
    damping_ratio: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "frequency_hz",
                           _finite_number("flexible.frequency_hz", self.frequency_hz, 0.0, strict=True))
        object.__setattr__(self, "damping_ratio",
                           _finite_number("flexible.damping_ratio", self.damping_ratio, 0.0))

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, C, D) of one channel (controllable canonical form of H)."""
        w, z = 2 * np.pi * self.frequency_hz, self.damping_ratio
        A = np.array([[0.0, 1.0], [-w * w, -2 * z * w]])
        return A, np.array([[0.0], [1.0]]), np.array([[w * w, 2 * z * w]]), np.zeros((1, 1))


#: Effect name → (type, number of values on the command line), in the order they act.
EFFECTS: dict[str, tuple[type, int]] = {
    "flexible": (Flexible, 2), "delay": (Delay, 1), "misalignment": (Misalignment, 3),
    "scale": (Scale, 6), "bias": (Bias, 6), "drift": (Drift, 6),
}


@dataclass(frozen=True)
class Effects:
    """The injected effects, each None when absent (names and parameters: the cli contract's)."""

    flexible: Flexible | None = None
    delay: Delay | None = None
    misalignment: Misalignment | None = None
    scale: Scale | None = None
    bias: Bias | None = None
    drift: Drift | None = None

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the effects present, in the order they act."""
        return tuple(name for name in EFFECTS if getattr(self, name) is not None)


def effect_from_values(name: str, values) -> Flexible | Delay | Misalignment | Scale | Bias | Drift:
    """An effect from its name and a flat list of values (``bias``: fx fy fz tx ty tz, SI units).

    ``bias``, ``drift``, ``scale``: 6 values (force axes, then torque axes); ``delay``: 1 (s);
    ``misalignment``: 3 (rad); ``flexible``: 2 (Hz, damping ratio).
    """
    if name not in EFFECTS:
        raise SimulationError(f"unknown effect {name!r}; expected one of {', '.join(EFFECTS)}")
    kind, count = EFFECTS[name]
    values = _finite_vector(name, values, count)
    if count == 6:
        return kind(values[:3], values[3:])
    if count == 3:
        return kind(values)
    return kind(*values)


def parse_effect(text: str) -> tuple[str, Flexible | Delay | Misalignment | Scale | Bias | Drift]:
    """``"NAME=V1,V2,..."`` → (name, effect); e.g. ``"delay=0.004"``, ``"bias=0.5,0,0,0,0,0.01"``."""
    name, sep, values = text.partition("=")
    name = name.strip()
    if not sep or not values.strip():
        raise SimulationError(f"{text!r}: expected NAME=V1,V2,... with NAME one of {', '.join(EFFECTS)}")
    if name not in EFFECTS:
        raise SimulationError(f"unknown effect {name!r}; expected one of {', '.join(EFFECTS)}")
    try:
        numbers = [float(v) for v in values.split(",")]
    except ValueError:
        raise SimulationError(f"{name}: expected {EFFECTS[name][1]} comma-separated numbers, "
                              f"got {values!r}") from None
    return name, effect_from_values(name, numbers)


def parse_effects(texts) -> Effects:
    """:class:`Effects` from ``"NAME=V1,..."`` strings (each name at most once)."""
    found: dict[str, object] = {}
    for text in texts:
        name, effect = parse_effect(text)
        if name in found:
            raise SimulationError(f"{name}: given twice; give each effect at most once")
        found[name] = effect
    return Effects(**found)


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
        inertia = np.asarray(self.inertia, dtype=float)
        if inertia.shape == (3,):
            inertia = np.diag(inertia)
        if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)) or not np.allclose(inertia, inertia.T):
            raise SimulationError(f"inertia: expected 3 diagonal values or a symmetric 3x3 matrix, kg·m², "
                                  f"got {self.inertia!r}")
        moments = np.linalg.eigvalsh(inertia)
        if moments[0] <= 0 or moments[2] > moments[0] + moments[1] + 1e-12:
            raise SimulationError(f"inertia: expected a physical inertia (positive, triangle inequality), "
                                  f"principal moments {moments.round(6).tolist()}")
        object.__setattr__(self, "inertia", tuple(tuple(row) for row in inertia.tolist()))

    @property
    def parameters(self) -> np.ndarray:
        """π (10,) about the sensor origin, :mod:`oed.wrench`'s order."""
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


@dataclass(frozen=True, eq=False)
class Motion:
    """The true motion, which can be evaluated at any time (held at its ends outside [start, end]).

    ``evaluate(t)`` maps times (N,) s inside [start, end] to a :class:`SampledTrajectory`
    (q, dq, ddq in joint space; ω, ω̇ body frame in task space). ``times`` (N,) s are the
    trajectory's own sample times. Joint space needs ``robot`` (its sensor frame is the
    logged one); task space integrates the orientation from ω, starting at
    ``initial_rotation`` (3, 3) sensor → world at ``start``, with the sensor origin at rest.
    """

    evaluate: Callable[[np.ndarray], SampledTrajectory]
    start: float
    end: float
    times: np.ndarray
    joint_space: bool
    robot: RobotModel | None = None
    robot_name: str = "panda"
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    initial_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def at(self, times) -> SampledTrajectory:
        """The trajectory at ``times`` (N,) s, each clipped to [start, end]."""
        return self.evaluate(np.clip(np.asarray(times, dtype=float).reshape(-1), self.start, self.end))


def uniform_times(start: float, end: float, rate: float) -> np.ndarray:
    """Sample times from ``start`` to ``end`` s at ``rate`` Hz (the last one at most ``end``)."""
    rate = _finite_number("rate", rate, 0.0, strict=True)
    t = start + np.arange(int(round((end - start) * rate)) + 1) / rate
    t[-1] = min(t[-1], end)
    return t


def motion_from_problem(problem, x: np.ndarray) -> Motion:
    """The motion of decision vector x (n_x,) of a DesignProblem, exact at any time.

    q (or ω) and its derivatives are ``problem.excitation.basis(t, order) @ C``; the times
    are clipped to [0, duration]; the sample times are at the spec's ``output_rate``.
    """
    spec, ex = problem.spec, problem.excitation
    C = problem.coefficients(x)
    if spec.task_space:
        def evaluate(t: np.ndarray) -> SampledTrajectory:
            return SampledTrajectory(t=t, omega=ex.basis(t, 0) @ C, domega=ex.basis(t, 1) @ C)
    else:
        def evaluate(t: np.ndarray) -> SampledTrajectory:
            return SampledTrajectory(t=t, q=ex.basis(t, 0) @ C, dq=ex.basis(t, 1) @ C, ddq=ex.basis(t, 2) @ C)
    return Motion(evaluate=evaluate, start=0.0, end=spec.duration,
                  times=uniform_times(0.0, spec.duration, spec.output_rate),
                  joint_space=not spec.task_space, robot=problem.robot,
                  robot_name=spec.robot.model if spec.robot else "panda", gravity=tuple(spec.gravity),
                  initial_rotation=quaternion_to_rotation(spec.excitation.initial_orientation))


def motion_from_trajectory(trajectory: SampledTrajectory, robot: RobotModel | None = None,
                           robot_name: str = "panda", gravity=(0.0, 0.0, -9.81),
                           initial_rotation: np.ndarray | None = None) -> Motion:
    """The motion through the samples of a trajectory (e.g. a ``trajectory.csv``).

    Between samples: a scipy ``CubicSpline`` of each stream through its own samples (q, dq
    and ddq; or ω and ω̇), so the file's samples come back exactly. A spline's derivatives
    would amplify the file's rounding (10 digits) by 1/h²: at 200 Hz, ddq off by ~1e-4 rad/s²
    where the spline of ddq is off by the rounding alone. Joint space needs ``robot``.
    """
    from scipy.interpolate import CubicSpline

    t = np.asarray(trajectory.t, dtype=float)
    if trajectory.joint_space:
        if robot is None:
            raise SimulationError("a joint-space trajectory needs the robot model to reach the sensor frame")
        if trajectory.q.shape[1] != robot.nq:
            raise SimulationError(f"the trajectory has {trajectory.q.shape[1]} joints, the robot {robot.nq}")
        q, dq, ddq = (CubicSpline(t, v, axis=0) for v in (trajectory.q, trajectory.dq, trajectory.ddq))

        def evaluate(times: np.ndarray) -> SampledTrajectory:
            return SampledTrajectory(t=times, q=q(times), dq=dq(times), ddq=ddq(times))
    else:
        omega, domega = (CubicSpline(t, v, axis=0) for v in (trajectory.omega, trajectory.domega))

        def evaluate(times: np.ndarray) -> SampledTrajectory:
            return SampledTrajectory(t=times, omega=omega(times), domega=domega(times))
    rotation = np.eye(3) if initial_rotation is None else np.asarray(initial_rotation, dtype=float)
    return Motion(evaluate=evaluate, start=float(t[0]), end=float(t[-1]), times=t,
                  joint_space=trajectory.joint_space, robot=robot, robot_name=robot_name,
                  gravity=tuple(float(v) for v in gravity), initial_rotation=rotation)




@dataclass(frozen=True)
class SensorMotion:
    """The sensor frame's motion at N times.

    ``trajectory``: the joint (or ω) samples; ``position`` (N, 3) m, world; ``rotation``
    (N, 3, 3) sensor → world; ``omega`` (N, 3) rad/s, ``domega`` (N, 3) rad/s² and
    ``specific_force`` (N, 3) m/s² (a − g: classical acceleration minus gravity), sensor axes.
    """

    trajectory: SampledTrajectory
    position: np.ndarray
    rotation: np.ndarray
    omega: np.ndarray
    domega: np.ndarray
    specific_force: np.ndarray


def sensor_motion(motion: Motion, times) -> SensorMotion:
    """The sensor frame's motion at ``times`` (N,) s, nondecreasing, each clipped to [start, end].

    Joint space: the robot's forward kinematics (``kinematics_function``). Task space: R
    integrated from ω (:func:`~oed.excitation.integrate_orientation`) from ``start``, origin
    at rest, so a − g = −Rᵀ g.
    """
    trajectory = motion.at(times)
    n = len(trajectory.t)
    if motion.joint_space:
        outputs = motion.robot.kinematics_function.map(n)(trajectory.q.T, trajectory.dq.T, trajectory.ddq.T)
        position, rotation, omega, domega, acc, gravity = (np.asarray(v) for v in outputs)
        return SensorMotion(trajectory, position.T, rotation.reshape(3, n, 3).transpose(1, 0, 2),
                            omega.T, domega.T, (acc - gravity).T)
    grid = np.r_[motion.start, trajectory.t]
    omega = np.vstack([motion.at([motion.start]).omega, trajectory.omega])
    rotations = integrate_orientation(omega, grid, motion.initial_rotation)[1:]
    gravity_body = np.einsum("kji,j->ki", rotations, np.asarray(motion.gravity))
    return SensorMotion(trajectory, np.zeros((n, 3)), rotations, trajectory.omega, trajectory.domega,
                        -gravity_body)


def rigid_wrench(sensor: SensorMotion, parameters: np.ndarray) -> np.ndarray:
    """Wrench (N, 6) [f N; τ N·m] that the sensor applies to an object of π (10,), sensor frame."""
    Y = regressor_samples(sensor.omega, sensor.domega, sensor.specific_force, np.zeros_like(sensor.omega))
    return Y @ np.asarray(parameters, dtype=float).reshape(10)


def flexible_response(wrench: np.ndarray, t: np.ndarray, mode: Flexible) -> np.ndarray:
    """The wrench (N, 6) after the mode ``H(s)`` of :class:`Flexible`, per channel.

    Continuous-time simulation (``scipy.signal.lsim``, input linear between samples) from
    the steady state of the first sample, at the times ``t`` (N,) s, increasing. lsim needs
    even steps, so each run of equal steps is one call, carrying the state to the next
    (a retimed trajectory's last step is often shorter).
    """
    from scipy.signal import lsim

    t = np.asarray(t, dtype=float)
    wrench = np.asarray(wrench, dtype=float)
    A1, B1, C1, D1 = mode.state_space()
    eye = np.eye(wrench.shape[1])
    A, B, C, D = (np.kron(eye, M) for M in (A1, B1, C1, D1))
    state = -np.linalg.solve(A, B @ wrench[0])  # steady state: A x + B u = 0
    out = np.empty_like(wrench)
    out[0] = C @ state + D @ wrench[0]
    for first, last in _even_runs(t):
        _, response, states = lsim((A, B, C, D), wrench[first:last + 1], t[first:last + 1] - t[first],
                                   X0=state)
        out[first + 1:last + 1] = np.asarray(response).reshape(-1, wrench.shape[1])[1:]
        state = np.asarray(states).reshape(-1, A.shape[0])[-1]
    return out


def _even_runs(t: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) sample indices of the runs of equal steps of ``t`` (to 1e-6 of the step)."""
    runs, first = [], 0
    steps = np.diff(t)
    for k in range(1, len(steps)):
        if abs(steps[k] - steps[first]) > 1e-6 * steps[first]:
            runs.append((first, k))
            first = k
    if len(steps):
        runs.append((first, len(steps)))
    return runs


def apply_effects(wrench: np.ndarray, t: np.ndarray, effects: Effects) -> np.ndarray:
    """The effects after the delay, in order: flexible, misalignment, scale, bias and drift.

    ``wrench`` (N, 6) is the rigid wrench at the delayed times t − delay_s already; the mode
    is time invariant, so filtering the delayed wrench is delaying the filtered one.
    """
    out = np.array(wrench, dtype=float)
    if effects.flexible is not None:
        out = flexible_response(out, t, effects.flexible)
    if effects.misalignment is not None:
        R = effects.misalignment.rotation
        out = np.hstack([out[:, :3] @ R, out[:, 3:] @ R])  # rows of Rᵀ w
    if effects.scale is not None:
        out = out * np.r_[effects.scale.force, effects.scale.torque]
    if effects.bias is not None:
        out = out + np.r_[effects.bias.force, effects.bias.torque]
    if effects.drift is not None:
        out = out + np.outer(t - t[0], np.r_[effects.drift.force_rate, effects.drift.torque_rate])
    return out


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

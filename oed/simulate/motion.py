"""The true motion of a simulated log, evaluated at any time, and what the sensor frame does along it.

:class:`Motion` (the excitation basis of a design, cubic splines through a ``trajectory.csv``,
or one of the built-in motions below: stop-and-go moves, static holds) maps times to joint or
body trajectories; :func:`sensor_motion` gives the sensor frame's pose, ω, ω̇ and a − g there.
Exact at any time, so the simulator's kinematics carry no differentiation error of their own.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from oed.errors import SimulationError
from oed.model.rotations import integrate_orientation, quaternion_to_rotation
from oed.model.trajectory import SampledTrajectory
from oed.model.wrench import regressor_samples
from oed.simulate.injected import _finite_number

if TYPE_CHECKING:
    from oed.model.robot import RobotModel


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
    integrated from ω (:func:`~oed.model.rotations.integrate_orientation`) from ``start``, origin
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


# --- built-in motions ---------------------------------------------------------------------------

def _minimum_jerk(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s, ds/dτ, d²s/dτ² of 10τ³ − 15τ⁴ + 6τ⁵ (0 → 1, at rest at both ends)."""
    return (10 * tau**3 - 15 * tau**4 + 6 * tau**5, 30 * tau**2 - 60 * tau**3 + 30 * tau**4,
            60 * tau - 180 * tau**2 + 120 * tau**3)


def stop_and_go_motion(robot, seed: int = 0, duration: float = 10.0, rate: float = 100.0,
                       segments: int = 4, amplitude: float = 0.8) -> Motion:
    """A Panda motion of ``segments`` equal moves between random joint waypoints, at rest at each end.

    Each move is a minimum-jerk blend (zero velocity and acceleration at both ends), as in the
    stop-and-go benchmark of Nadeau, Giamou and Kelly (ICRA 2023): 10 s at 100 Hz, four moves.
    Waypoints: the Panda's home pose + U(−amplitude, amplitude) rad per joint, from ``seed``.
    """
    from oed.model.robot import PANDA_HOME

    rng = np.random.default_rng(seed)
    waypoints = PANDA_HOME + rng.uniform(-amplitude, amplitude, (segments + 1, len(PANDA_HOME)))
    length = duration / segments

    def evaluate(t):
        t = np.asarray(t, dtype=float)
        k = np.clip((t // length).astype(int), 0, segments - 1)
        tau = np.clip((t - k * length) / length, 0.0, 1.0)
        s, ds, dds = _minimum_jerk(tau)
        step = waypoints[k + 1] - waypoints[k]
        return SampledTrajectory(t=t, q=waypoints[k] + step * s[:, None], dq=step * (ds / length)[:, None],
                                 ddq=step * (dds / length**2)[:, None])

    return Motion(evaluate=evaluate, start=0.0, end=duration, times=uniform_times(0.0, duration, rate),
                  joint_space=True, robot=robot)


def static_holds_motion(robot, poses: int = 7, spacing: float = 60.0, seed: int = 0,
                        amplitude: float = 1.2) -> Motion:
    """``poses`` static holds of the Panda, ``spacing`` s apart, one sample each, at rest.

    The joints of hold k are the home pose + U(−amplitude, amplitude) rad, from ``seed``; between
    holds nothing is logged, as when a person calibrates a wrist sensor's payload.
    """
    from oed.model.robot import PANDA_HOME

    rng = np.random.default_rng(seed)
    holds = PANDA_HOME + rng.uniform(-amplitude, amplitude, (poses, len(PANDA_HOME)))
    times = spacing * np.arange(poses, dtype=float)

    def evaluate(t):
        t = np.asarray(t, dtype=float)
        k = np.clip(np.rint(t / spacing).astype(int), 0, poses - 1)
        zero = np.zeros((len(t), len(PANDA_HOME)))
        return SampledTrajectory(t=t, q=holds[k], dq=zero, ddq=zero)

    return Motion(evaluate=evaluate, start=0.0, end=float(times[-1]), times=times, joint_space=True,
                  robot=robot)

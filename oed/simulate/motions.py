"""Known motions for simulated logs that the measured-data loop must handle: stop-and-go segments.

Exact at any time (positions, velocities and accelerations in closed form), so the simulator's
kinematics carry no differentiation error of their own: it is the test oracle.
"""

from __future__ import annotations

import numpy as np

from oed.model.trajectory import SampledTrajectory
from oed.simulate.measurements import Motion, uniform_times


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

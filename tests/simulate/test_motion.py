"""The stop-and-go motion: its velocities and accelerations are the derivatives of its positions
(central differences, the reference), and it is at rest at the end of every move."""

from __future__ import annotations

import numpy as np

from oed.simulate.motion import stop_and_go_motion


def test_stop_and_go_derivatives_and_rests(empty_robot):
    motion = stop_and_go_motion(empty_robot, seed=3, duration=8.0, segments=4)
    t = np.linspace(0.13, 7.9, 37)  # off the segment boundaries (the jerk jumps there)
    h = 1e-5
    at, up, down = motion.at(t), motion.at(t + h), motion.at(t - h)
    np.testing.assert_allclose(at.dq, (up.q - down.q) / (2 * h), atol=1e-6)
    np.testing.assert_allclose(at.ddq, (up.dq - down.dq) / (2 * h), atol=1e-5)
    ends = motion.at(np.array([0.0, 2.0 - 1e-9, 2.0, 4.0, 8.0]))
    np.testing.assert_allclose(ends.dq, 0.0, atol=1e-6)
    np.testing.assert_allclose(ends.ddq, 0.0, atol=1e-3)

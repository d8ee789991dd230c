"""Shared fixtures of the oed tests."""

from __future__ import annotations

import os

# As the command line does (oed.cli.main): one BLAS thread for Ipopt's small dense blocks.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import pytest

from oed.model.robot import RobotModel, load_model
from oed.model.wrench import parameters_from_physical

#: A non-trivial held object: 1.2 kg, COM off every axis, anisotropic inertia
#: about the COM (principal moments rotated off the sensor axes).
OBJECT_MASS = 1.2
OBJECT_COM = np.array([0.03, -0.02, 0.07])


def _object_inertia_com() -> np.ndarray:
    angle = 0.4
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array(
        [[1.0, 0.0, 0.0], [0.0, np.cos(0.3), -np.sin(0.3)], [0.0, np.sin(0.3), np.cos(0.3)]])
    return rot @ np.diag([4e-3, 7e-3, 9e-3]) @ rot.T


OBJECT_INERTIA_COM = _object_inertia_com()


@pytest.fixture(scope="session")
def object_parameters() -> np.ndarray:
    return parameters_from_physical(OBJECT_MASS, OBJECT_COM, OBJECT_INERTIA_COM)


@pytest.fixture(scope="session")
def bare_model():
    return load_model()


@pytest.fixture(scope="session")
def robot(bare_model, object_parameters) -> RobotModel:
    """The Panda with the nominal object held in ``panda_hand_tcp``."""
    return RobotModel(bare_model, object_parameters=object_parameters)


@pytest.fixture(scope="session")
def empty_robot(bare_model) -> RobotModel:
    """The Panda with no object."""
    return RobotModel(bare_model)


def random_states(model, n: int = 25, seed: int = 0):
    """``n`` random (q, dq, ddq): q uniform within the position limits, dq and ddq normal."""
    rng = np.random.default_rng(seed)
    lower, upper = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    states = []
    for _ in range(n):
        q = rng.uniform(lower, upper)
        dq = rng.normal(scale=1.5, size=model.nv)
        ddq = rng.normal(scale=3.0, size=model.nv)
        states.append((q, dq, ddq))
    return states


@pytest.fixture(scope="session")
def states(bare_model):
    """25 random (q, dq, ddq) of the Panda (seeded)."""
    return random_states(bare_model, n=25, seed=7)


def sinusoid_motion(robot, seed: int = 0, duration: float = 10.0, rate: float = 250.0, amplitude: float = 0.6):
    """A Panda motion that rotates the hand briskly: q = home + A sin(2π f t + φ) per joint, exact at any t.

    A (0.5–1) × ``amplitude`` rad and f 0.15–0.6 Hz per joint, drawn from ``seed``; sampled at
    ``rate`` Hz over ``duration`` s. (The designs' random starts move too slowly to show a
    delay or a compliant mount within a short test log.)
    """
    from oed.model.robot import PANDA_HOME
    from oed.model.trajectory import SampledTrajectory
    from oed.simulate.measurements import Motion, uniform_times

    rng = np.random.default_rng(seed)
    w = 2 * np.pi * rng.uniform(0.15, 0.6, 7)
    phase = rng.uniform(0, 2 * np.pi, 7)
    A = amplitude * rng.uniform(0.5, 1.0, 7)

    def evaluate(t):
        arg = w * t[:, None] + phase
        return SampledTrajectory(t=t, q=PANDA_HOME + A * np.sin(arg), dq=A * w * np.cos(arg),
                                 ddq=-A * w**2 * np.sin(arg))

    return Motion(evaluate=evaluate, start=0.0, end=duration, times=uniform_times(0.0, duration, rate),
                  joint_space=True, robot=robot)


def sinusoidal_joints(nq: int, seed: int):
    """``joints(t, order)`` (nq,): the order-th time derivative (0–3) of q = 0.3 + A sin(2π f t + φ)
    per joint, A 0.2–0.6 rad and f 0.3–1.2 Hz drawn from ``seed``; exact, for finite-difference
    checks of rates along a smooth joint trajectory."""
    rng = np.random.default_rng(seed)
    amplitude, frequency, phase = rng.uniform(0.2, 0.6, nq), rng.uniform(0.3, 1.2, nq), rng.uniform(0, 6, nq)

    def joints(t: float, order: int) -> np.ndarray:
        w = 2 * np.pi * frequency
        return amplitude * w**order * np.sin(w * t + phase + order * np.pi / 2) + (order == 0) * 0.3

    return joints

"""What several test modules share: small specs, known motions and a known object.

Not a test module (pytest collects only ``test_*.py``); the fixtures built on these are in
``conftest.py``. Specs here are tiny on purpose: they check mechanisms, not figures.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from oed.spec import parse_spec

#: The shipped problem specs.
PROBLEMS = Path(__file__).resolve().parent.parent / "problems"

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


TASK_SPACE = {
    "name": "tiny_task", "phase": "com", "criterion": "E", "duration": 4.0,
    "excitation": {"kind": "segments", "segments": 6, "omega_max": 1.0},
    "quadrature": {"rule": "trapezoid", "nodes": 49},
    "multistart": {"starts": 3, "seed": 3},
}

JOINT_SPACE = {
    "name": "tiny_panda", "phase": "com", "criterion": "E", "duration": 4.0,
    "robot": {"model": "panda", "sensor_frame": "panda_hand_tcp"},
    "excitation": {"kind": "fourier", "harmonics": 3, "center": "free", "center_range": 0.3},
    "limits": {"margin": 0.1, "table_height": 0.2},
    "quadrature": {"rule": "trapezoid", "nodes": 41},
    "solver": {"tol": 1e-6, "max_iter": 200},
    "multistart": {"starts": 2, "seed": 0},
    "output_rate": 200,
    # the tests of the design's other parts leave collisions to tests/test_collision.py, which
    # designs with the constraints on (the default) and off
    "collision": {"constrain": False},
}


def tiny_spec(base: dict, **changes):
    """``base`` with top-level ``changes``, parsed as a spec named ``<test>``."""
    data = {**base, **changes}
    return parse_spec(data, "<test>")


TINY_PAPER = {
    "name": "tiny_paper", "phase": "com", "criterion": "E", "duration": 2.0,
    "excitation": {"kind": "segments", "segments": 4, "omega_max": 1.0},
    "object": {"mass": 0.8, "com": [0.0, 0.01, 0.04], "inertia": [0.001, 0.001, 0.001]},
    "noise": {"force": 0.05, "torque": 0.005},
    "quadrature": {"rule": "trapezoid", "nodes": 41},
    "multistart": {"starts": 2, "seed": 0},
    "output_rate": 500,
}


def write_spec(tmp_path: Path, data: dict, name: str = "spec.yaml") -> Path:
    """``data`` as a YAML spec file in ``tmp_path``."""
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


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

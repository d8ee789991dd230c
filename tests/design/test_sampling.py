"""The Gramians of a sampled trajectory (what trajectory.csv holds): the trapezoid rule over its
samples, whatever their rate, and the drift column's time measured from the trajectory's start.

References: SciPy's trapezoid rule over the samples' own times, and each sample's information
term rebuilt from Pinocchio's kinematics (the com phase's closed form m (S(ω̇) + S(ω)²)).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import trapezoid
from support import JOINT_SPACE, pinocchio_sensor_motion, skew, tiny_spec

from oed.design.problem import DesignProblem, random_starts
from oed.design.sampling import sample, sampled_gramian, sampled_information
from oed.model.trajectory import SampledTrajectory

RATE = 150.0  # Hz: not the spec's output rate (200 Hz), so that a step taken from it is wrong


def _terms(problem, trajectory, drift: bool) -> np.ndarray:
    """Hᵀ R⁻¹ H (N, n, n) at each sample: H = [(t − t₀) I,] m (S(ω̇) + S(ω)²) (com phase)."""
    spec, out = problem.spec, []
    for t, q, dq, ddq in zip(trajectory.t, trajectory.q, trajectory.dq, trajectory.ddq, strict=True):
        omega, domega, _ = pinocchio_sensor_motion(problem.robot, q, dq, ddq, spec.gravity)
        H = spec.object.mass * (skew(domega) + skew(omega) @ skew(omega))
        if drift:
            H = np.hstack([(t - trajectory.t[0]) * np.eye(3), H])
        out.append(H.T @ H / spec.noise.force**2)
    return np.array(out)


@pytest.fixture(scope="module")
def motion():
    problem = DesignProblem(tiny_spec(JOINT_SPACE, nuisance=["drift"]))
    return problem, sample(problem, random_starts(problem, 1, 1)[0], RATE)


def _late(trajectory: SampledTrajectory, offset: float) -> SampledTrajectory:
    return SampledTrajectory(t=trajectory.t + offset, q=trajectory.q, dq=trajectory.dq, ddq=trajectory.ddq,
                             dddq=trajectory.dddq)


def test_the_sampled_gramian_is_the_trapezoid_rule_over_the_samples(motion):
    problem, trajectory = motion
    expected = trapezoid(_terms(problem, trajectory, drift=False), trajectory.t, axis=0)
    np.testing.assert_allclose(sampled_gramian(problem, trajectory), expected, rtol=1e-7,
                               atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("offset", [0.0, 100.0])
def test_the_sampled_information_is_the_trapezoid_rule_with_drift_from_the_start(motion, offset):
    """G̃ with a drift (and no bias, which would absorb a wrong time origin): the trapezoid rule
    over the samples, the drift's t measured from the first sample, so that a trajectory whose
    clock starts at 100 s carries the same information as the one starting at 0 s."""
    problem, trajectory = motion
    late = _late(trajectory, offset)
    expected = trapezoid(_terms(problem, late, drift=True), late.t, axis=0)
    np.testing.assert_allclose(sampled_information(problem, late), expected, rtol=1e-7,
                               atol=1e-9 * np.abs(expected).max())

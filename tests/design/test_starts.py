"""The random starts and the Gramian scale: starts keep the margined limits (their centres the
margined joint range) and are seeded per start; the scale is NumPy's median trace/n, or the
median λ_min where the spectrum is wide."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from support import JOINT_SPACE, tiny_spec

from oed.design.problem import DesignProblem
from oed.design.starts import WIDE_SPECTRUM, gramian_scale, random_start, random_starts


def _stub(matrices: list[np.ndarray], marginal: list[np.ndarray] | None = None):
    """A problem whose start k has Gramian matrices[k] (and marginal Gramian marginal[k])."""
    lookup = dict(enumerate(matrices))
    return SimpleNamespace(phase=SimpleNamespace(n_parameters=matrices[0].shape[0]),
                           gramian=lambda x: lookup[int(x[0])], n_nuisance=0 if marginal is None else 1,
                           marginal_gramian=lambda x: marginal[int(x[0])])


def _starts(count: int) -> list[np.ndarray]:
    return [np.array([float(k)]) for k in range(count)]


def test_a_narrow_spectrum_is_scaled_by_the_median_trace_per_parameter():
    matrices = [s * np.diag([1.0, 2.0, 4.0]) for s in (1.0, 3.0, 10.0)]
    expected = np.median([np.trace(G) / 3 for G in matrices])
    assert gramian_scale(_stub(matrices), _starts(3)) == pytest.approx(expected, rel=1e-12)


def test_a_wide_spectrum_is_scaled_by_the_median_least_eigenvalue():
    """λ_min/(trace/n) below WIDE_SPECTRUM (the full phase's case): the median λ_min, of the
    marginal Gramian when there are nuisance parameters."""
    rotation = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))[0]
    matrices = [rotation @ np.diag([s * 1e-2 * WIDE_SPECTRUM, s, 2 * s]) @ rotation.T for s in (1.0, 2.0, 5.0)]
    expected = np.median([np.linalg.eigvalsh(G)[0] for G in matrices])
    assert gramian_scale(_stub(matrices), _starts(3)) == pytest.approx(expected, rel=1e-6)
    marginal = [0.5 * G for G in matrices]
    assert gramian_scale(_stub(matrices, marginal), _starts(3)) == pytest.approx(0.5 * expected, rel=1e-6)


@pytest.fixture(scope="module")
def near_a_limit():
    """The small Panda spec with home 0.05 rad inside joint 4's upper limit (−0.0698 rad): a
    centre drawn near home would leave the margined range unless clipped to it."""
    home = [0.0, -0.785, 0.0, -0.12, 0.0, 1.571, 0.785]
    return DesignProblem(tiny_spec(JOINT_SPACE, robot={**JOINT_SPACE["robot"], "home": home},
                                   limits={"margin": 0.1, "torque_rate": False}))


def test_a_start_keeps_every_margined_limit_and_its_centre_the_margined_range(near_a_limit):
    problem = near_a_limit
    model, margin = problem.robot.model, problem.spec.limits.margin
    span = model.upperPositionLimit - model.lowerPositionLimit
    lower, upper = model.lowerPositionLimit + margin / 2 * span, model.upperPositionLimit - margin / 2 * span
    for k, x in enumerate(random_starts(problem, 3, 5)):
        centre = problem.coefficients(x)[0]
        assert np.all((centre >= lower - 1e-12) & (centre <= upper + 1e-12)), k
        assert problem.node_violation(x) == 0
    np.testing.assert_array_equal(random_starts(problem, 3, 5)[2],
                                  random_start(problem, np.random.default_rng([5, 2])))

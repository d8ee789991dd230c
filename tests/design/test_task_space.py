"""The task space: the ω box is a bound on every control point, and the design's ω keeps it."""

from __future__ import annotations

import numpy as np
from support import TASK_SPACE, tiny_spec

from oed.design.problem import DesignProblem, random_starts
from oed.design.sampling import sample


def test_every_control_point_is_bounded_by_omega_max_and_so_is_the_motion():
    """Control points in ±omega_max; ω between them (a cosine blend, a convex combination) too."""
    problem = DesignProblem(tiny_spec(TASK_SPACE, excitation={**TASK_SPACE["excitation"], "omega_max": 0.7}))
    lower, upper = problem.space.coefficient_bounds()
    np.testing.assert_array_equal(upper, np.full(problem.n_x, 0.7))
    np.testing.assert_array_equal(lower, -upper)
    x = random_starts(problem, 1, 0)[0]
    assert np.all(np.abs(x) <= 0.7)
    omega = sample(problem, x, 200.0).omega
    assert np.all(np.abs(omega) <= 0.7 + 1e-12)

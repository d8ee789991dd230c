"""The planned run (oed.execute.run): its parts agree with the checks made directly on them."""

from __future__ import annotations

import numpy as np
import pytest
from support import JOINT_SPACE, TASK_SPACE, tiny_spec

from oed.collision.check import ClosestApproach, for_spec
from oed.design.problem import DesignProblem, random_starts
from oed.design.sampling import dense_violations, sample
from oed.execute.approach import APPROACH, EXCITATION, RETURN
from oed.execute.run import plan_run

#: These tests solve NLPs (designs, campaigns): `pytest -m "not slow"` leaves them out; CI runs all.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def joint_run():
    # approach_from away from home, so that the approach and return are real moves
    spec = tiny_spec(JOINT_SPACE, retime="keep", robot={**JOINT_SPACE["robot"],
                                                        "approach_from": [0.3, -0.5, 0.2, -2.0, 0.1, 1.8, 0.5]})
    problem = DesignProblem(spec)
    x = random_starts(problem, 1, 0)[0]
    return problem, x, plan_run(problem, x)


def test_the_run_of_a_joint_space_design(joint_run):
    problem, x, run = joint_run
    spec = problem.spec
    designed = sample(problem, x, spec.output_rate)
    np.testing.assert_array_equal(run.designed.q, designed.q)
    assert run.trajectory is run.retimed.trajectory and run.retimed.mode.value == "keep"
    collisions = for_spec(spec)
    closest = collisions.closest(run.trajectory.t, run.trajectory.q)
    assert isinstance(run.closest, ClosestApproach) and run.closest == closest
    assert run.violations == {**dense_violations(problem, run.trajectory), "collision": closest.violation_m}
    assert run.proxy is None  # collision.constrain is off: no proxy in the design
    executed = run.executed
    start = np.asarray(spec.robot.approach_from)
    np.testing.assert_allclose(executed.trajectory.q[[0, -1]], [start, start], atol=1e-12)
    np.testing.assert_array_equal(np.unique(executed.segment), [APPROACH, EXCITATION, RETURN])
    np.testing.assert_allclose(executed.trajectory.q[executed.segment == EXCITATION], run.trajectory.q[1:],
                               atol=1e-12)
    whole = collisions.closest(executed.trajectory.t, executed.trajectory.q)
    assert run.executed_closest.distance_m == pytest.approx(whole.distance_m, abs=1e-9)
    assert run.executed_closest.distance_m <= run.closest.distance_m
    assert run.executed_violations == {**dense_violations(problem, executed.trajectory),
                                       "collision": run.executed_closest.violation_m}


def test_the_run_of_a_task_space_design_is_its_trajectory():
    problem = DesignProblem(tiny_spec(TASK_SPACE))
    x = random_starts(problem, 1, 0)[0]
    run = plan_run(problem, x)
    assert run.executed is None and run.closest is None and run.proxy is None
    assert list(run.violations) == ["velocity"]
    np.testing.assert_array_equal(run.trajectory.omega, sample(problem, x, problem.spec.output_rate).omega)

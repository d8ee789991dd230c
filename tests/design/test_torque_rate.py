"""The torque-rate limit (Franka: 1000 N·m/s per joint): its value against Pinocchio, its spec key,
its dense check, and a design that must respect a low limit."""

from __future__ import annotations

import numpy as np
import pytest
from support import JOINT_SPACE, TASK_SPACE, sinusoidal_joints, tiny_spec

from oed.design.multistart import design
from oed.design.problem import DesignProblem, random_starts
from oed.design.sampling import limit_samples, sample, torque_rates
from oed.errors import SpecError
from oed.spec import PANDA_TORQUE_RATE_LIMIT

#: These tests solve NLPs (designs, campaigns): `pytest -m "not slow"` leaves them out; CI runs all.
pytestmark = pytest.mark.slow


def test_torque_rate_equals_finite_differences_of_pinocchio_rnea(robot):
    """dτ/dt along a smooth joint trajectory = central differences in time of pin.rnea (the
    robot carrying the nominal object)."""
    import pinocchio as pin

    joints = sinusoidal_joints(robot.nq, seed=3)

    model, data = robot.model, robot.model.createData()

    def tau(t):
        return pin.rnea(model, data, joints(t, 0), joints(t, 1), joints(t, 2)).copy()

    h = 1e-5
    for t in np.linspace(0.1, 3.0, 7):
        expected = (tau(t + h) - tau(t - h)) / (2 * h)
        mine = np.asarray(robot.torque_rate_function(*(joints(t, d) for d in range(4)))).ravel()
        np.testing.assert_allclose(mine, expected, rtol=1e-6, atol=1e-6 * np.abs(expected).max())


def test_panda_limits_the_torque_rate_by_default_and_the_key_sets_or_removes_it():
    assert tiny_spec(JOINT_SPACE).limits.torque_rate == PANDA_TORQUE_RATE_LIMIT == 1000.0
    assert tiny_spec(JOINT_SPACE, limits={"torque_rate": 250}).limits.torque_rate == 250.0
    assert tiny_spec(JOINT_SPACE, limits={"torque_rate": False}).limits.torque_rate is None
    assert tiny_spec(TASK_SPACE).limits.torque_rate is None


@pytest.mark.parametrize(("base", "value", "pattern"), [
    (JOINT_SPACE, -5, "expected true, false or a limit"), (JOINT_SPACE, "fast", "expected true, false"),
    (TASK_SPACE, True, "task-space problem has no joint torques")])
def test_bad_torque_rate_is_named(base, value, pattern):
    with pytest.raises(SpecError, match=pattern) as error:
        tiny_spec(base, limits={"torque_rate": value})
    assert error.value.key == "limits.torque_rate"


def test_dense_check_reports_the_torque_rate():
    """The dense check's central differences of the torques agree with the analytic rate."""
    problem = DesignProblem(tiny_spec(JOINT_SPACE))
    trajectory = sample(problem, random_starts(problem, 1, 0)[0], 1000.0)
    values, lower, upper = limit_samples(problem, trajectory)["torque_rate"]
    analytic = torque_rates(problem.robot, trajectory)
    np.testing.assert_allclose(values[1:-1], analytic[1:-1], rtol=0, atol=1e-3 * np.abs(analytic).max())
    np.testing.assert_array_equal(upper, np.full(problem.robot.nq, 1000.0))
    np.testing.assert_array_equal(lower, -upper)


def test_a_low_torque_rate_limit_is_kept_on_the_dense_trajectory():
    """At 60 N·m/s the unconstrained optimum breaks the limit; the design re-solves with the
    torque rate limited at the nodes and ends inside it at the output rate."""
    # 25 nodes, not the small spec's 41: the mechanism, at a third of the cost
    nodes = {"rule": "trapezoid", "nodes": 25}
    free = tiny_spec(JOINT_SPACE, multistart={"starts": 1, "seed": 0}, quadrature=nodes,
                     limits={"margin": 0.1, "table_height": 0.2, "torque_rate": False})
    limited = tiny_spec(JOINT_SPACE, multistart={"starts": 1, "seed": 0}, quadrature=nodes,
                        limits={"margin": 0.1, "table_height": 0.2, "torque_rate": 60})
    unconstrained = design(free)
    problem = DesignProblem(limited)
    rates_free = torque_rates(problem.robot, sample(problem, unconstrained.best.x, limited.output_rate))
    assert np.abs(rates_free).max() > 60
    result = design(limited, problem=problem)
    rates = torque_rates(problem.robot, sample(problem, result.best.x, limited.output_rate))
    assert np.abs(rates).max() <= 60 * (1 + 1e-6)
    assert result.best.dense_violation <= 1e-6 * 60  # rounding-level excess at most
    assert result.best.criteria["lambda_min"] > result.best.criteria_initial["lambda_min"]

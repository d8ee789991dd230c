"""The Limit table: each limit's node rows and dense check against an independent evaluation.

References: Pinocchio's ``rnea`` (torque), central differences of ``rnea`` along the trajectory
(torque rate) and of each lower derivative of q (velocity, acceleration, jerk), Pinocchio's
forward kinematics (sensor height), and the NumPy distances of the collision proxy
(:meth:`ProxyRows.distances`).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from support import JOINT_SPACE, TASK_SPACE, tiny_spec

from oed.collision.rows import CENTRE_EPSILON
from oed.design.limits import JOINT_LIMITS, LIMITS, TASK_LIMITS, Margin
from oed.design.problem import DesignProblem, random_starts
from oed.design.sampling import limit_samples, proxy_samples, sample
from oed.execute.retime import TIMING_LIMITS

#: Every limit of the joint table on: torque rate at the nodes, the table, the collision proxy.
EVERY_LIMIT = {**JOINT_SPACE, "quadrature": {"rule": "trapezoid", "nodes": 9},
               "object": {"mass": 1.0, "shape": {"kind": "box", "size": [0.05, 0.05, 0.2],
                                                 "position": [0, 0, 0.1]}},
               "collision": {"constrain": True, "margin": 0.01, "capsules": 1,  # cheaper derivatives
                             "obstacles": [{"kind": "box", "size": [0.3, 0.3, 0.3], "position": [0.6, 0, 0.15]}]}}
STEP = 1e-5  # s, central differences


@pytest.fixture(scope="module", params=[0, 7], ids=["lifted", "grid"])
def problem_and_x(request):
    spec = tiny_spec(EVERY_LIMIT, limits={"margin": 0.1, "table_height": 0.2, "grid": request.param})
    problem = DesignProblem(spec, torque_rate_rows=True)
    return problem, random_starts(problem, 1, 0)[0]


def _reference(problem, x: np.ndarray, t: np.ndarray) -> dict[str, np.ndarray]:
    """Each limited quantity at times t (len(t), channels), evaluated without the Limit table."""
    C, ex, robot = problem.coefficients(x), problem.excitation, problem.robot
    model, data = robot.model, robot.model.createData()

    def joints(order: int, times: np.ndarray) -> np.ndarray:
        return ex.basis(times, order) @ C

    def rate(order: int) -> np.ndarray:
        """The order-th derivative of q as the central difference of the (order − 1)-th."""
        return (joints(order - 1, t + STEP) - joints(order - 1, t - STEP)) / (2 * STEP)

    def rnea(times: np.ndarray) -> np.ndarray:
        states = zip(*(joints(order, times) for order in range(3)), strict=True)
        return np.array([pin.rnea(model, data, q, dq, ddq) for q, dq, ddq in states])

    q = joints(0, t)
    heights = []
    for qk in q:
        pin.framesForwardKinematics(model, data, qk)
        heights.append(data.oMf[robot.frame_id].translation[2])
    return {"position": q, "velocity": rate(1), "acceleration": rate(2), "jerk": rate(3),
            "torque": rnea(t), "torque_rate": (rnea(t + STEP) - rnea(t - STEP)) / (2 * STEP),
            "table": np.array(heights).reshape(-1, 1),
            "collision_proxy": np.array([problem.space.proxy.distances(qk) for qk in q])}


def _close(mine: np.ndarray, expected: np.ndarray, rtol: float, name: str = "") -> None:
    """Within rtol of the largest |value|; the proxy's CasADi rows also within the ε of their
    regularised norms (oed.collision.rows.CENTRE_EPSILON) of the NumPy distances."""
    atol = rtol * max(np.abs(expected).max(), 1e-3) + (2 * CENTRE_EPSILON if name == "collision_proxy" else 0)
    np.testing.assert_allclose(mine, expected, rtol=0, atol=atol)


def test_every_limit_of_the_table_has_node_rows(problem_and_x):
    problem, _ = problem_and_x
    assert [block.name for block in problem.limit_blocks] == [limit.name for limit in JOINT_LIMITS]


def test_node_rows_equal_a_direct_evaluation(problem_and_x):
    """The NLP's limit rows at the nodes (or grid times) against the references, and their
    bounds the record's margined limit at every column."""
    problem, x = problem_and_x
    values, margin = problem.limit_values(x), problem.spec.limits.margin
    for block in problem.limit_blocks:
        limit = LIMITS[block.name]
        shape = (block.channels, len(block.times))
        mine = values[block.rows].reshape(shape, order="F").T
        _close(mine, _reference(problem, x, block.times)[block.name], 1e-7, block.name)
        lower, upper = limit.margined(*limit.bounds(problem.space), margin)
        np.testing.assert_array_equal(block.lower.reshape(shape, order="F"), np.repeat(
            np.reshape(lower, (-1, 1)), shape[1], axis=1))
        np.testing.assert_array_equal(block.upper.reshape(shape, order="F"), np.repeat(
            np.reshape(upper, (-1, 1)), shape[1], axis=1))
        assert block.per_node == (limit.order is None)
        if block.lifted is not None:  # a bound on the lifted node states: at the nodes, in z
            np.testing.assert_allclose(np.asarray(problem.lift @ x).ravel()[block.lifted], values[block.rows],
                                       rtol=0, atol=1e-12)


def test_dense_checks_equal_a_direct_evaluation(problem_and_x):
    """The dense check of every limit on the output-rate samples against the references; the
    torque rate is a central difference of the samples (np.gradient), one-sided at both ends."""
    problem, x = problem_and_x
    trajectory = sample(problem, x, problem.spec.output_rate)
    samples = {**limit_samples(problem, trajectory), **proxy_samples(problem, trajectory)}
    assert list(samples) == [limit.name for limit in JOINT_LIMITS]
    assert "collision_proxy" not in limit_samples(problem, trajectory)  # not a real limit
    reference = _reference(problem, x, trajectory.t)
    for name, (values, lower, upper) in samples.items():
        np.testing.assert_array_equal(np.c_[lower, upper], np.c_[LIMITS[name].bounds(problem.space)])
        if name == "torque_rate":
            _close(values[1:-1], reference[name][1:-1], 1e-3)
            _close(values, reference[name], 3e-2)
        else:
            _close(values, reference[name], 1e-7, name)


def test_the_omega_box_is_the_task_space_table():
    problem = DesignProblem(tiny_spec(TASK_SPACE))
    x = random_starts(problem, 1, 0)[0]
    trajectory = sample(problem, x, 100.0)
    (box,) = TASK_LIMITS
    values, lower, upper = limit_samples(problem, trajectory)[box.name]
    np.testing.assert_array_equal(values, problem.excitation.basis(trajectory.t, 0) @ problem.coefficients(x))
    omega_max = problem.spec.excitation.omega_max
    np.testing.assert_array_equal(upper, np.full(3, omega_max))
    np.testing.assert_array_equal(lower, -upper)
    assert problem.limit_blocks == [] and proxy_samples(problem, trajectory) == {}
    np.testing.assert_array_equal(problem.x_upper, omega_max)


def test_the_table_is_well_formed():
    """Names unique, every limit with a unit, figure labels unique, the margin rules the spec
    documents (the range at both ends, rates scaled, the table and the proxy kept as they are)."""
    names = [limit.name for limit in JOINT_LIMITS]
    assert len(set(names)) == len(names)
    labels = [limit.label for limit in JOINT_LIMITS + TASK_LIMITS if limit.label]
    assert len(set(labels)) == len(labels)
    assert all(limit.unit for limit in JOINT_LIMITS + TASK_LIMITS)
    assert TIMING_LIMITS == ("velocity", "acceleration", "jerk", "torque", "torque_rate")
    assert [limit.name for limit in JOINT_LIMITS if limit.margin is Margin.NONE] == ["table", "collision_proxy"]
    lower, upper = np.array([-2.0]), np.array([4.0])
    np.testing.assert_allclose(LIMITS["position"].margined(lower, upper, 0.1), ([-1.7], [3.7]))
    np.testing.assert_allclose(LIMITS["velocity"].margined(lower, upper, 0.1), ([-1.8], [3.6]))
    assert LIMITS["table"].margined(lower, upper, 0.1) == (lower, upper)


def test_the_nlp_keeps_each_limit_at_its_margined_bound(problem_and_x):
    """Every block of the NLP's limit rows, against the URDF's limits (Pinocchio's model) and the
    spec: the joint range shrunk by margin/2 of its width at each end, the rates, torque and torque
    rate at ±(1 − margin) of theirs, the table height as it is and the proxy at collision.margin."""
    problem, _ = problem_and_x
    spec, model, limits = problem.spec, problem.robot.model, problem.robot.limits
    margin, keep = spec.limits.margin, 1 - spec.limits.margin
    span = model.upperPositionLimit - model.lowerPositionLimit
    expected = {
        "position": (model.lowerPositionLimit + margin / 2 * span, model.upperPositionLimit - margin / 2 * span),
        "velocity": (-keep * model.velocityLimit, keep * model.velocityLimit),
        "acceleration": (-keep * limits.acceleration, keep * limits.acceleration),
        "jerk": (-keep * limits.jerk, keep * limits.jerk),
        "torque": (-keep * model.effortLimit, keep * model.effortLimit),
        "torque_rate": (np.full(7, -keep * spec.limits.torque_rate), np.full(7, keep * spec.limits.torque_rate)),
        "table": (np.array([spec.limits.table_height]), np.array([np.inf])),
        "collision_proxy": (np.full(len(problem.space.proxy.rows), spec.collision.margin),
                            np.full(len(problem.space.proxy.rows), np.inf))}
    blocks = {block.name: block for block in problem.limit_blocks}
    assert set(blocks) == set(expected)
    for name, (lower, upper) in expected.items():
        block = blocks[name]
        columns = block.lower.size // lower.size
        np.testing.assert_allclose(block.lower, np.tile(lower, columns), rtol=1e-12, err_msg=name)
        np.testing.assert_allclose(block.upper, np.tile(upper, columns), rtol=1e-12, err_msg=name)


@pytest.mark.parametrize("k", [1.0, 1.37, 2.5])
def test_each_timing_limit_on_a_uniformly_slowed_trajectory_is_that_of_the_slowed_motion(problem_and_x, k):
    """Limit.slowed(samples, k) against the slowed motion itself, q_k(t) = q(t/k) sampled at k t_i
    (oed's sampling at rate/k): the rates from its own derivatives, its torques from Pinocchio's
    rnea on (q, dq/k, ddq/k²), its torque rates their central differences in its own time."""
    from oed.design.limits import Samples

    problem, x = problem_and_x
    rate = 200.0
    designed = sample(problem, x, rate)
    slowed = sample(problem, x, rate / k, k)
    np.testing.assert_allclose(slowed.t, k * designed.t, rtol=1e-12, atol=1e-12)
    model, data = problem.robot.model, problem.robot.model.createData()
    tau = np.array([pin.rnea(model, data, q, dq, ddq) for q, dq, ddq in
                    zip(slowed.q, slowed.dq, slowed.ddq, strict=True)])
    reference = {"velocity": slowed.dq, "acceleration": slowed.ddq, "jerk": slowed.dddq, "torque": tau,
                 "torque_rate": np.gradient(tau, slowed.t, axis=0)}
    samples = Samples(problem.space, designed)
    for name, expected in reference.items():
        _close(LIMITS[name].slowed(samples, k), expected, 1e-9, name)

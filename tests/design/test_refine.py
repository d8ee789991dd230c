"""The dense-check refinement: its targets are the margined limits and the proxy above
collision.margin, and it brings a design that leaves them between nodes back inside."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from support import JOINT_SPACE, tiny_spec

from oed.design.problem import FEASIBILITY_TOLERANCE, DesignProblem, random_starts
from oed.design.refine import DENSE_TOLERANCE
from oed.design.sampling import limit_samples, sample, target_samples

#: These tests solve NLPs (designs, campaigns): `pytest -m "not slow"` leaves them out; CI runs all.
pytestmark = pytest.mark.slow

#: The small Panda spec with its collision proxy kept (the arm's own links).
#: One capsule per body: the refinement is the same with three, whose derivatives cost more.
COLLIDING = {**JOINT_SPACE, "collision": {"constrain": True, "margin": 0.02, "capsules": 1}}


@pytest.fixture(scope="module")
def proxied():
    problem = DesignProblem(tiny_spec(COLLIDING))
    return problem, sample(problem, random_starts(problem, 1, 0)[0], problem.spec.output_rate)


def test_the_dense_targets_are_the_margined_limits(proxied):
    """Velocity … torque rate at (1 − margin) of the URDF's (and the spec's) limits, the joint
    range shrunk by margin/2 at each end, the table height as it is, and the proxy above
    collision.margin: the same bounds as the NLP's own rows at the nodes."""
    problem, trajectory = proxied
    spec, model = problem.spec, problem.robot.model
    keep = 1 - spec.limits.margin
    targets = target_samples(problem, trajectory)
    expected_upper = {"velocity": keep * model.velocityLimit, "torque": keep * model.effortLimit,
                      "torque_rate": np.full(7, keep * spec.limits.torque_rate)}
    for name, upper in expected_upper.items():
        np.testing.assert_allclose(targets[name][2], upper, rtol=1e-12, err_msg=name)
        np.testing.assert_allclose(targets[name][1], -upper, rtol=1e-12, err_msg=name)
    span = model.upperPositionLimit - model.lowerPositionLimit
    np.testing.assert_allclose(targets["position"][1], model.lowerPositionLimit + spec.limits.margin / 2 * span)
    np.testing.assert_allclose(targets["position"][2], model.upperPositionLimit - spec.limits.margin / 2 * span)
    assert targets["table"][1].tolist() == [spec.limits.table_height]
    proxy_lower = targets["collision_proxy"][1]
    np.testing.assert_array_equal(proxy_lower, spec.collision.margin)
    # the NLP's own rows: the proxy kept above collision.margin at the nodes, the torque at (1 − margin)
    blocks = {block.name: block for block in problem.limit_blocks}
    np.testing.assert_array_equal(blocks["collision_proxy"].lower, spec.collision.margin)
    assert np.all(np.isinf(blocks["collision_proxy"].upper))
    np.testing.assert_allclose(blocks["torque"].upper, np.tile(expected_upper["torque"], len(problem.nodes)))


def test_no_margin_targets_the_limits_themselves():
    problem = DesignProblem(tiny_spec(JOINT_SPACE, limits={"margin": 0.0, "table_height": 0.2}))
    trajectory = sample(problem, random_starts(problem, 1, 0)[0], 50.0)
    real, targets = limit_samples(problem, trajectory), target_samples(problem, trajectory)
    assert set(real) == set(targets)
    for name in real:
        for mine, limit in zip(targets[name][1:], real[name][1:], strict=True):
            np.testing.assert_array_equal(mine, limit, err_msg=name)


def _use(problem, trajectory) -> float:
    """The largest fraction of the real velocity and torque limits used on the samples, the
    torques from Pinocchio's rnea (not oed's own Newton–Euler)."""
    model, data = problem.robot.model, problem.robot.model.createData()
    tau = np.array([pin.rnea(model, data, q, dq, ddq) for q, dq, ddq in
                    zip(trajectory.q, trajectory.dq, trajectory.ddq, strict=True)])
    return max(np.max(np.abs(trajectory.dq) / model.velocityLimit), np.max(np.abs(tau) / model.effortLimit))


def test_refinement_keeps_the_margined_limits_between_nodes():
    """With 13 nodes the optimum leaves its margined limits between nodes (it uses more than
    90 % of its velocity or torque limits, the margin being 10 %); refinement re-solves with
    tightened node bounds until the dense trajectory keeps them (rnea for the torques)."""
    outcomes = {}
    for refinements in (0, 3):
        spec = tiny_spec(JOINT_SPACE, quadrature={"rule": "trapezoid", "nodes": 13},
                         limits={"margin": 0.1, "table_height": 0.2, "refinements": refinements})
        problem = DesignProblem(spec)
        x0 = random_starts(problem, 1, 0)[0]
        result = problem.solve(x0, problem.gramian_scale([x0]))
        assert result.node_violation <= FEASIBILITY_TOLERANCE
        outcomes[refinements] = (result, _use(problem, sample(problem, result.x, spec.output_rate)))
    (before, use_before), (after, use_after) = outcomes[0], outcomes[3]
    assert before.refinements == 0 and before.dense_violation > 1e-3 and use_before > 0.9 * (1 + 1e-3)
    assert 1 <= after.refinements <= 3 and after.dense_violation == 0.0
    assert use_after <= 0.9 * (1 + DENSE_TOLERANCE)

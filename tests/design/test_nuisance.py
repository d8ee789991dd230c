"""Nuisance parameters in the design: the Schur-complement criterion, its columns, its derivatives,
and a design that marginalises a bias beating the plain design at its own criterion."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from support import JOINT_SPACE, TASK_SPACE, sinusoidal_joints, tiny_spec

from oed.design.multistart import design
from oed.design.nuisance import marginal
from oed.design.objective import CriterionSlack
from oed.design.problem import DesignProblem, random_starts
from oed.design.validate import validate_spec
from oed.errors import SpecError
from oed.model import wrench
from oed.spec.enums import Criterion


def _random_information(rng, total: int) -> np.ndarray:
    A = rng.normal(size=(total, total))
    return A @ A.T + 0.1 * np.eye(total)


def test_marginal_is_the_inverse_of_the_object_block_of_the_inverse():
    rng = np.random.default_rng(0)
    for n_nuisance, n_object in ((1, 3), (6, 3), (3, 6), (7, 10)):
        G = _random_information(rng, n_nuisance + n_object)
        covariance = np.linalg.inv(G)[n_nuisance:, n_nuisance:]
        np.testing.assert_allclose(marginal(G, n_nuisance), np.linalg.inv(covariance), rtol=1e-9, atol=1e-9)
    G = _random_information(rng, 3)
    np.testing.assert_array_equal(marginal(G, 0), G)


def _slack_functions(slack: CriterionSlack):
    return ca.Function("slack", [slack.variables], [slack.matrix, slack.objective, slack.rows])


@pytest.mark.parametrize("n_nuisance", [0, 1, 4])
def test_slack_formulations_give_the_schur_complement_criteria(n_nuisance):
    """At a Cholesky point of each formulation, the slack matrix reproduces Gs and the objective
    is the criterion of the Schur complement S: −λ_min(S), −log det S, trace S⁻¹."""
    rng = np.random.default_rng(n_nuisance)
    n = 3
    total = n + n_nuisance
    Gs = _random_information(rng, total)
    S = marginal(Gs, n_nuisance)
    tril = np.tril_indices(total)
    shift = np.diag(np.r_[np.zeros(n_nuisance), np.ones(n)])
    # E: t* = λ_min(S) is the largest t with Gs − t diag(0, I) ⪰ 0 (the Schur-complement lemma).
    t_star = np.linalg.eigvalsh(S)[0]
    assert np.linalg.eigvalsh(Gs - t_star * shift)[0] > -1e-9
    assert np.linalg.eigvalsh(Gs - 1.001 * t_star * shift)[0] < 0
    slack = CriterionSlack(Criterion.E, n, n_nuisance)
    L = np.linalg.cholesky(Gs - 0.999 * t_star * shift)
    matrix, objective, _ = _slack_functions(slack)(np.r_[0.999 * t_star, L[tril]])
    np.testing.assert_allclose(np.asarray(matrix), Gs, rtol=1e-10, atol=1e-10)
    assert float(objective) == pytest.approx(-0.999 * t_star)
    # D: −2 Σ log (L_oo)_ii = −log det S.
    L = np.linalg.cholesky(Gs)
    matrix, objective, _ = _slack_functions(CriterionSlack(Criterion.D, n, n_nuisance))(L[tril])
    np.testing.assert_allclose(np.asarray(matrix), Gs, rtol=1e-10, atol=1e-10)
    assert float(objective) == pytest.approx(-np.linalg.slogdet(S)[1], rel=1e-10)
    # A: ‖M‖² with L_oo M = I is trace S⁻¹.
    slack = CriterionSlack(Criterion.A, n, n_nuisance)
    M = np.linalg.inv(L[n_nuisance:, n_nuisance:])
    matrix, objective, rows = _slack_functions(slack)(np.r_[L[tril], M[np.tril_indices(n)]])
    np.testing.assert_allclose(np.asarray(rows), 0, atol=1e-10)
    assert float(objective) == pytest.approx(np.trace(np.linalg.inv(S)), rel=1e-10)
    # The initial guess is consistent with Gs for every criterion.
    for criterion in Criterion:
        slack = CriterionSlack(criterion, n, n_nuisance)
        eigen_min = t_star if criterion is Criterion.E else np.linalg.eigvalsh(Gs)[0]
        matrix, _, rows = _slack_functions(slack)(slack.initial_guess(Gs, eigen_min))
        np.testing.assert_allclose(np.asarray(matrix), Gs, rtol=1e-8, atol=1e-8)
        np.testing.assert_allclose(np.asarray(rows), 0, atol=1e-8)


def _skew(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def _pinocchio_sensor_motion(problem, C: np.ndarray, data, t: float):
    """ω, ω̇ and a − g of the sensor (sensor axes) at time t of coefficients C, by Pinocchio's own
    kinematics (frame velocity, acceleration and classical acceleration, LOCAL)."""
    import pinocchio as pin

    robot = problem.robot
    q, dq, ddq = (problem.excitation.basis(np.array([t]), d)[0] @ C for d in range(3))
    pin.forwardKinematics(robot.model, data, q, dq, ddq)
    pin.updateFramePlacements(robot.model, data)
    omega = pin.getFrameVelocity(robot.model, data, robot.frame_id, pin.LOCAL).angular
    domega = pin.getFrameAcceleration(robot.model, data, robot.frame_id, pin.LOCAL).angular
    linear = pin.getFrameClassicalAcceleration(robot.model, data, robot.frame_id, pin.LOCAL).linear
    gravity = data.oMf[robot.frame_id].rotation.T @ np.asarray(problem.spec.gravity)
    return omega, domega, linear - gravity


def test_joint_space_nuisance_columns_match_pinocchio_and_finite_differences():
    """G̃ at the nodes, rebuilt from Pinocchio's kinematics: bias I, drift t I, delay −ẇ (central
    differences in time of the nominal wrench), misalignment S(f), scale diag(f)."""

    names = ["bias", "drift", "delay", "misalignment", "scale"]
    problem = DesignProblem(tiny_spec(JOINT_SPACE, nuisance=names, limits={"margin": 0.1, "table_height": 0.2,
                                                                        "torque_rate": False}))
    x = random_starts(problem, 1, 4)[0]
    robot, C, spec = problem.robot, problem.coefficients(x), problem.spec
    data = robot.model.createData()
    pi = problem.object_parameters
    mass, sigma = spec.object.mass, spec.noise.force

    def motion(t):
        return _pinocchio_sensor_motion(problem, C, data, t)

    def force(t):
        omega, domega, specific_force = motion(t)
        return (wrench.regressor_samples(omega, domega, specific_force, np.zeros(3))[0] @ pi)[:3]

    h = 1e-5
    expected = np.zeros((3 + 3 + 1 + 3 + 3 + 3,) * 2)
    for t, weight in zip(problem.nodes, problem.weights, strict=True):
        omega, domega, _ = motion(t)
        f = force(t)
        rate = (force(t + h) - force(t - h)) / (2 * h)
        H_object = mass * (_skew(domega) + _skew(omega) @ _skew(omega))
        H = np.hstack([np.eye(3), t * np.eye(3), -rate[:, None], _skew(f), np.diag(f), H_object])
        expected += weight * H.T @ H / sigma**2
    G = problem.full_information(x)
    scale = np.sqrt(np.outer(np.diag(expected), np.diag(expected)))
    np.testing.assert_allclose(G / scale, expected / scale, rtol=0, atol=1e-6)
    np.testing.assert_allclose(problem.gramian(x), expected[-3:, -3:], rtol=1e-9)


NUISANCE_CASES = [("joint", "E", "com", ["bias", "delay"]), ("joint", "D", "inertia", ["misalignment"]),
                  ("task", "E", "com", ["bias", "drift"]), ("task", "A", "inertia", ["delay", "scale"]),
                  ("task", "D", "full", ["bias"])]


def _nuisance_problem(space, criterion, phase, names, **extra) -> DesignProblem:
    base = {"joint": JOINT_SPACE, "task": TASK_SPACE}[space]
    return DesignProblem(tiny_spec(base, criterion=criterion, phase=phase, nuisance=names, **extra))


@pytest.mark.parametrize(("space", "criterion", "phase", "names"), NUISANCE_CASES)
def test_nuisance_derivatives_equal_casadi_and_finite_differences(space, criterion, phase, names):
    """The node-by-node Jacobian and Hessian with nuisance columns (and their scaling) equal
    CasADi's own; the Jacobian also equals central differences of the constraints."""
    problem = _nuisance_problem(space, criterion, phase, names)
    solver = problem.solver
    rng = np.random.default_rng(5)
    n_w, n_g = problem.layout.n_w, solver.size_in("lbg")[0]
    w = rng.normal(size=n_w) * 0.3
    if criterion == "D":
        diagonal = problem.layout.slack.start + np.array(problem.slack.diagonal)
        w[diagonal] = rng.uniform(0.5, 1.5, len(diagonal))
    p = np.r_[2.5, rng.uniform(0.5, 2.0, problem.n_nuisance)]
    g = solver.get_function("nlp_g")
    symbol = ca.MX.sym("w", n_w)
    g_expression = g(x=symbol, p=p)["g"]
    reference = ca.Function("reference", [symbol], [ca.jacobian(g_expression, symbol)])
    expected = np.asarray(ca.densify(reference(w)))
    hand_built = not getattr(problem.space, "uses_gravity", False)  # else CasADi's own derivatives
    if hand_built:
        mine = np.asarray(ca.densify(solver.get_function("nlp_jac_g")(w, p)[1]))
        np.testing.assert_allclose(mine, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())
    direction = rng.normal(size=n_w)
    step = 1e-6
    difference = (np.asarray(g(x=w + step * direction, p=p)["g"])
                  - np.asarray(g(x=w - step * direction, p=p)["g"]))
    np.testing.assert_allclose(difference.ravel() / (2 * step), expected @ direction, rtol=1e-5,
                               atol=1e-6 * np.abs(expected @ direction).max())
    lam_g = rng.normal(size=n_g)
    f = solver.get_function("nlp_f")(x=symbol, p=p)["f"]
    lagrangian = 0.7 * f + ca.dot(ca.DM(lam_g), g_expression)
    expected = np.triu(np.asarray(ca.Function("reference", [symbol], [ca.hessian(lagrangian, symbol)[0]])(w)))
    if hand_built:
        mine = np.asarray(ca.densify(solver.get_function("nlp_hess_l")(w, p, 0.7, lam_g)))
        np.testing.assert_allclose(mine, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def test_bias_aware_design_beats_the_plain_design_at_the_marginal_criterion():
    """Designed with ``nuisance: [bias]``, the motion leaves the COM more information once the
    bias is estimated too than the plain design does, evaluated the same way."""
    aware = DesignProblem(tiny_spec(TASK_SPACE, nuisance=["bias"]))
    plain = DesignProblem(tiny_spec(TASK_SPACE))
    aware_result, plain_result = design(aware.spec, problem=aware), design(plain.spec, problem=plain)
    aware_marginal = np.linalg.eigvalsh(aware.marginal_gramian(aware_result.best.x))[0]
    plain_marginal = np.linalg.eigvalsh(aware.marginal_gramian(plain_result.best.x))[0]
    assert aware_result.best.criteria_marginal["lambda_min"] == pytest.approx(aware_marginal, rel=1e-9)
    assert aware_marginal > 1.02 * plain_marginal
    # the marginal never exceeds the plain information (marginalising only loses information)
    assert aware_marginal <= aware_result.best.criteria["lambda_min"] * (1 + 1e-9)


@pytest.mark.parametrize(("value", "pattern"), [
    (["bias", "wobble"], "unknown effect 'wobble'"), (["flexible"], "flexible mode"),
    (["bias", "bias"], "listed twice"), (3, "expected a list of effect names")])
def test_bad_nuisance_key_is_named(value, pattern):
    """Caught when parsed (the list's form) or in the one validation step that knows the effects."""
    with pytest.raises(SpecError, match=pattern) as error:
        validate_spec(tiny_spec(TASK_SPACE, nuisance=value))
    assert error.value.key == "nuisance" and error.value.source == "<test>"


def test_nuisance_columns_follow_one_order():
    spec = validate_spec(tiny_spec(TASK_SPACE, nuisance=["delay", "bias"]))
    assert spec.nuisance == ("bias", "delay")
    assert DesignProblem(tiny_spec(TASK_SPACE, nuisance=["delay", "bias"])).spec.nuisance == ("bias", "delay")


def test_motion_rates_equal_finite_differences_in_time(robot):
    """ω̈ and d(a − g)/dt of the sensor (sensor axes) = central differences in time of ω̇ and a − g."""
    joints = sinusoidal_joints(robot.nq, seed=8)

    def motion(t):
        _, _, domega, specific_force, _ = robot.node_function(*(joints(t, d) for d in range(3)))
        return np.asarray(domega).ravel(), np.asarray(specific_force).ravel()

    h = 1e-5
    for t in np.linspace(0.2, 2.5, 5):
        ddomega, rate = (np.asarray(v).ravel() for v in robot.motion_rate_function(*(joints(t, d) for d in range(4))))
        (d_plus, s_plus), (d_minus, s_minus) = motion(t + h), motion(t - h)
        np.testing.assert_allclose(ddomega, (d_plus - d_minus) / (2 * h), rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(rate, (s_plus - s_minus) / (2 * h), rtol=1e-6, atol=1e-6)


def test_marginal_on_samples_matches_the_nodes():
    """The dense G̃ of the written trajectory (trapezoid at 1 kHz, rates from the CasADi motion
    rates) agrees with the node quadrature the NLP uses."""
    from oed.design.sampling import sample, sampled_information

    problem = DesignProblem(tiny_spec(JOINT_SPACE, nuisance=["bias", "delay"],
                                  quadrature={"rule": "trapezoid", "nodes": 161}))
    x = random_starts(problem, 1, 2)[0]
    dense = sampled_information(problem, sample(problem, x, 1000.0))
    nodes = problem.full_information(x)
    assert np.linalg.norm(dense - nodes) / np.linalg.norm(dense) < 0.02
    np.testing.assert_allclose(np.linalg.eigvalsh(marginal(dense, 4))[0],
                               np.linalg.eigvalsh(problem.marginal_gramian(x))[0], rtol=0.05)


def test_full_phase_columns_match_pinocchio_with_one_rotation_for_force_and_torque():
    """Full phase: bias I₆, misalignment [S(f); S(τ)] (one rotation turns both), scale diag(w) with
    the force gains' geometric mean at 1, and the object's Y diag(scales); w = Y π from Pinocchio."""

    problem = DesignProblem(tiny_spec(JOINT_SPACE, phase="full", nuisance=["bias", "misalignment", "scale"],
                                  limits={"margin": 0.1, "table_height": 0.2, "torque_rate": False}))
    x = random_starts(problem, 1, 1)[0]
    robot, C, spec = problem.robot, problem.coefficients(x), problem.spec
    data = robot.model.createData()
    whitening = np.r_[[spec.noise.force**-2] * 3, [spec.noise.torque**-2] * 3]
    gauge = np.zeros((6, 5))
    gauge[0, 0], gauge[2, 0], gauge[1, 1], gauge[2, 1] = 1, -1, 1, -1
    gauge[3:, 2:] = np.eye(3)
    expected = np.zeros((6 + 3 + 5 + 10,) * 2)
    for t, weight in zip(problem.nodes, problem.weights, strict=True):
        omega, domega, specific_force = _pinocchio_sensor_motion(problem, C, data, t)
        Y = wrench.regressor_samples(omega, domega, specific_force, np.zeros(3))[0]
        w = Y @ problem.object_parameters
        H = np.hstack([np.eye(6), np.vstack([_skew(w[:3]), _skew(w[3:])]), np.diag(w) @ gauge,
                       Y * problem.scales])
        expected += weight * H.T @ (whitening[:, None] * H)
    G = problem.full_information(x)
    scale = np.sqrt(np.outer(np.diag(expected), np.diag(expected)))
    np.testing.assert_allclose(G / scale, expected / scale, rtol=0, atol=1e-9)
    # the gauge leaves the object identifiable: the marginal is not singular
    assert np.linalg.eigvalsh(problem.marginal_gramian(x))[0] > 1e-6 * np.linalg.eigvalsh(problem.gramian(x))[0]


def test_the_scale_gauge_keeps_the_force_gains_geometric_mean_at_one():
    """In the full phase the log gains the design marginalises are every direction with
    Σ log g_force = 0 (the force gains' geometric mean at 1) and any torque gains: a basis of
    that 5-dimensional space, so exp(B z) has force gains whose product is 1 for every z. In com
    and inertia, every one of the three gains."""
    from oed.design.nuisance import nuisance_size
    from oed.model.effects.scale import scale_gauge
    from oed.spec.enums import Phase

    B = np.asarray(scale_gauge(Phase.FULL))
    common = np.r_[np.ones(3), np.zeros(3)]  # a gain common to the force axes: a heavier object
    assert B.shape == (6, 5) and nuisance_size("scale", Phase.FULL) == 5
    np.testing.assert_allclose(common @ B, 0, atol=1e-15)
    assert np.linalg.matrix_rank(np.c_[B, common]) == 6
    gains = np.exp(B @ np.random.default_rng(0).normal(size=(5, 20)))
    np.testing.assert_allclose(np.prod(gains[:3], axis=0), 1.0, rtol=1e-12)
    for phase in (Phase.COM, Phase.INERTIA):
        np.testing.assert_array_equal(np.asarray(scale_gauge(phase)), np.eye(3))
        assert nuisance_size("scale", phase) == 3


def test_full_phase_scale_columns_are_the_wrench_on_the_gauge():
    """diag(w) B (6, 5): each column a log-gain direction of the gauge applied to the wrench,
    so the columns' force part, divided by the force, sums to zero."""
    from oed.design.nuisance import nuisance_columns
    from oed.spec.enums import Phase

    w = np.array([1.5, -2.0, 9.0, 0.2, -0.1, 0.05])
    H = np.asarray(nuisance_columns(("scale",), Phase.FULL, ca.DM(w), ca.DM.zeros(6), 0.0))
    assert H.shape == (6, 5)
    directions = H / w[:, None]
    np.testing.assert_allclose(directions[:3].sum(axis=0), 0, atol=1e-12)
    assert np.linalg.matrix_rank(directions) == 5

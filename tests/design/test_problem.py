"""The design NLP on small problems: it beats every random start and keeps every limit."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from support import JOINT_SPACE, PROBLEMS, TASK_SPACE, tiny_spec, write_spec

from oed.design.multistart import design
from oed.design.problem import FEASIBILITY_TOLERANCE, DesignProblem, random_starts
from oed.design.sampling import dense_violations, sample, sampled_gramian
from oed.model.gramian import criteria
from oed.spec import load_spec

#: These tests solve NLPs (designs, campaigns): `pytest -m "not slow"` leaves them out; CI runs all.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def task_result():
    spec = tiny_spec(TASK_SPACE)
    problem = DesignProblem(spec)
    return problem, design(spec, problem=problem)


BSPLINE_SPACE = {**JOINT_SPACE, "name": "tiny_panda_bspline",
                 "excitation": {"kind": "bspline", "control_points": 4, "center": "free", "center_range": 0.3}}


@pytest.fixture(scope="module")
def bspline_result():
    spec = tiny_spec(BSPLINE_SPACE)
    problem = DesignProblem(spec)
    return problem, design(spec, problem=problem)


@pytest.fixture(scope="module")
def joint_result():
    spec = tiny_spec(JOINT_SPACE)
    problem = DesignProblem(spec)
    return problem, design(spec, problem=problem)


@pytest.mark.parametrize("fixture", ["task_result", "joint_result", "bspline_result"])
def test_optimum_beats_every_random_start_and_keeps_limits(fixture, request):
    problem, result = request.getfixturevalue(fixture)
    best = result.best.criteria["lambda_min"]
    initial = [s.criteria_initial["lambda_min"] for s in result.starts]
    assert result.best.success, result.best.status
    assert best > max(initial) * 1.5
    # The optimum satisfies the margined limits at the nodes...
    assert problem.node_violation(result.best.x) <= FEASIBILITY_TOLERANCE
    # ...and the real limits on the dense trajectory.
    trajectory = sample(problem, result.best.x, problem.spec.output_rate)
    violations = dense_violations(problem, trajectory)
    assert violations and max(violations.values()) == 0.0, violations
    if problem.robot is not None:  # torques and sensor height again, with Pinocchio's own algorithms
        import pinocchio as pin

        model, data = problem.robot.model, problem.robot.model.createData()
        for q, dq, ddq in zip(trajectory.q, trajectory.dq, trajectory.ddq, strict=True):
            assert np.all(np.abs(pin.rnea(model, data, q, dq, ddq)) <= problem.robot.limits.effort)
            pin.framesForwardKinematics(model, data, q)
            assert data.oMf[problem.robot.frame_id].translation[2] >= problem.spec.limits.table_height


def test_random_starts_are_feasible_and_seeded(joint_result):
    problem, result = joint_result
    for start in result.starts:
        assert problem.node_violation(start.x_initial) <= FEASIBILITY_TOLERANCE
    # the same starts again, and the same solve of the first (at the design's scale of all its starts)
    multistart = problem.spec.multistart
    starts = random_starts(problem, multistart.starts, multistart.seed)
    np.testing.assert_array_equal(starts[0], result.starts[0].x_initial)
    again = problem.solve(starts[0], problem.gramian_scale(starts), 0)
    np.testing.assert_allclose(again.x, result.starts[0].x, rtol=1e-9, atol=1e-12)


def test_paper_com_quadrature_is_within_its_stated_accuracy():
    """paper_com's 100 Gauss nodes give G within 2e-4 of the trapezoid rule on 20 kHz samples
    (whose own error is ~1e-8), at random starts: the accuracy its spec states."""
    problem = DesignProblem(load_spec(PROBLEMS / "paper_com.yaml"))
    for x in random_starts(problem, 3, 5):
        dense = sampled_gramian(problem, sample(problem, x, 20000.0))
        assert np.abs(problem.gramian(x) - dense).max() < 2e-4 * np.abs(dense).max()


def test_node_gramian_matches_dense_quadrature(task_result, joint_result):
    """The symbolic quadrature at the nodes agrees with the trapezoid rule on 1 kHz samples."""
    for problem, result in (task_result, joint_result):
        dense = sampled_gramian(problem, sample(problem, result.best.x, 1000.0))
        nodes = problem.gramian(result.best.x)
        assert np.linalg.norm(nodes - dense) / np.linalg.norm(dense) < 0.05


def test_joint_space_gramian_matches_pinocchio(joint_result):
    """G at the nodes from Pinocchio's frame velocity and acceleration (independent kinematics)."""
    import pinocchio as pin

    problem, result = joint_result
    robot = problem.robot
    data = robot.model.createData()
    C = problem.coefficients(result.best.x)
    mass = problem.spec.object.mass
    sigma = problem.spec.noise.force
    G = np.zeros((3, 3))
    for t, w in zip(problem.nodes, problem.weights, strict=True):
        q, dq, ddq = (problem.excitation.basis(np.array([t]), d)[0] @ C for d in range(3))
        pin.forwardKinematics(robot.model, data, q, dq, ddq)
        omega = pin.getFrameVelocity(robot.model, data, robot.frame_id, pin.LOCAL).angular
        domega = pin.getFrameAcceleration(robot.model, data, robot.frame_id, pin.LOCAL).angular
        S = np.array([[0, -omega[2], omega[1]], [omega[2], 0, -omega[0]], [-omega[1], omega[0], 0]])
        D = np.array([[0, -domega[2], domega[1]], [domega[2], 0, -domega[0]], [-domega[1], domega[0], 0]])
        H = mass * (D + S @ S)
        G += w * H.T @ H / sigma**2
    np.testing.assert_allclose(problem.gramian(result.best.x), G, rtol=1e-9, atol=1e-9 * np.abs(G).max())


@pytest.mark.parametrize("criterion, key, better", [("D", "log_det", max), ("A", "trace_inverse", min)])
def test_other_criteria_improve_their_own_value(criterion, key, better):
    spec = tiny_spec(TASK_SPACE, criterion=criterion, multistart={"starts": 2, "seed": 1})
    result = design(spec)
    initial = [s.criteria_initial[key] for s in result.starts]
    value = result.best.criteria[key]
    assert better(value, *initial) == value and value not in initial
    np.testing.assert_allclose(criteria(result.gramian)[key], value)


def test_full_phase_task_space_runs_and_improves():
    spec = tiny_spec(TASK_SPACE, phase="full", multistart={"starts": 2, "seed": 0})
    result = design(spec)
    assert result.best.criteria["lambda_min"] > max(s.criteria_initial["lambda_min"] for s in result.starts)


ASSEMBLED = [("joint", "E", "com"), ("joint", "D", "full"), ("joint", "A", "com"), ("bspline", "E", "inertia"),
             ("collision", "E", "com"), ("task", "E", "com"), ("task", "D", "inertia"), ("task", "A", "com")]
#: JOINT_SPACE with collision rows of every kind: arm pairs, a held box, a table plane and a box
#: (5 nodes: the assembly is the same at any number, and CasADi's reference Hessian is dear).
COLLISION_SPACE = {**JOINT_SPACE, "quadrature": {"rule": "trapezoid", "nodes": 5}, "object": {"mass": 1.0, "shape": {"kind": "box", "size": [0.05, 0.05, 0.25],
                                                                    "position": [0, 0, 0.125]}},
                   # one capsule per body: the assembly is the same with three, their Hessian dearer
                   "collision": {"constrain": True, "capsules": 1, "obstacles": [
                       {"kind": "plane", "height": -0.05},
                       {"kind": "box", "size": [0.3, 0.3, 0.3], "position": [0.6, 0, 0.15], "rpy": [0, 0, 0.4]}]}}


@functools.cache  # the Hessian's and the Jacobian's test share each problem (on one worker)
def _assembled_problem(space: str, criterion: str, phase: str) -> DesignProblem:
    base = {"joint": JOINT_SPACE, "bspline": BSPLINE_SPACE, "collision": COLLISION_SPACE, "task": TASK_SPACE}[space]
    return DesignProblem(tiny_spec(base, criterion=criterion, phase=phase))


@pytest.mark.parametrize(("space", "criterion", "phase"), ASSEMBLED)
def test_node_by_node_hessian_equals_casadi_hessian(space, criterion, phase):
    """The hand-assembled Hessian of the Lagrangian equals CasADi's own, at a random point."""
    import casadi as ca

    problem = _assembled_problem(space, criterion, phase)
    nlp_hessian = problem.solver.get_function("nlp_hess_l")
    rng = np.random.default_rng(7)
    n_w = problem.layout.n_w
    n_g = problem.solver.size_in("lbg")[0]
    w = rng.normal(size=n_w) * 0.3
    if criterion == "D":
        diagonal = problem.layout.slack.start + np.array(problem.slack.diagonal)
        w[diagonal] = rng.uniform(0.5, 1.5, len(diagonal))
    lam_g = rng.normal(size=n_g)
    mine = np.asarray(ca.densify(nlp_hessian(w, 2.5, 0.7, lam_g)))
    # CasADi's reference: the exact Hessian of σ f + λᵀ g built from the solver's own functions.
    x = ca.MX.sym("x", n_w)
    f = problem.solver.get_function("nlp_f")(x=x, p=2.5)["f"]
    g = problem.solver.get_function("nlp_g")(x=x, p=2.5)["g"]
    reference = ca.Function("ref", [x], [ca.hessian(0.7 * f + ca.dot(ca.DM(lam_g), g), x)[0]])
    expected = np.triu(np.asarray(reference(w)))
    np.testing.assert_allclose(mine, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


@pytest.mark.parametrize("path", sorted((PROBLEMS).glob("*.yaml")),
                         ids=lambda p: p.stem)
def test_every_problem_builds_and_its_random_start_is_feasible(path):
    problem = DesignProblem(load_spec(path))
    x0 = random_starts(problem, 1, 0)[0]
    assert problem.node_violation(x0) <= FEASIBILITY_TOLERANCE
    G = problem.gramian(x0)
    np.testing.assert_allclose(G, G.T, rtol=1e-12, atol=1e-12 * np.abs(G).max())
    assert np.linalg.eigvalsh(G)[0] > 0


@pytest.mark.parametrize(("space", "criterion", "phase"), ASSEMBLED)
def test_node_by_node_jacobian_equals_casadi_jacobian(space, criterion, phase):
    """The hand-assembled constraint Jacobian equals CasADi's own, at a random point."""
    import casadi as ca

    problem = _assembled_problem(space, criterion, phase)
    n_w = problem.layout.n_w
    w = np.random.default_rng(11).normal(size=n_w) * 0.3
    values, mine = problem.solver.get_function("nlp_jac_g")(w, 2.5)
    x = ca.MX.sym("x", n_w)
    g = problem.solver.get_function("nlp_g")(x=x, p=2.5)["g"]
    reference = ca.Function("ref", [x], [g, ca.jacobian(g, x)])
    expected_values, expected = (np.asarray(ca.densify(v)) for v in reference(w))
    np.testing.assert_allclose(np.asarray(values), expected_values, rtol=1e-12, atol=1e-12)
    mine = np.asarray(ca.densify(mine))
    np.testing.assert_allclose(mine, expected, rtol=1e-9, atol=1e-9 * np.abs(expected).max())


def test_tightening_moves_only_the_two_nodes_around_an_excess():
    """A torque sample 0.3 N·m over its limit between nodes j and j+1, on joint 2: exactly
    those two node bounds move to 1.25 × 0.3 inside the nodes' current torques."""
    from oed.design.refine import tighten
    from oed.design.sampling import limit_samples

    problem = DesignProblem(tiny_spec(JOINT_SPACE))
    x = random_starts(problem, 1, 0)[0]
    trajectory = sample(problem, x, problem.spec.output_rate)
    samples = limit_samples(problem, trajectory)
    dense, lower, upper = samples["torque"]
    j, joint = 7, 2
    i = int(np.searchsorted(trajectory.t, 0.5 * (problem.nodes[j] + problem.nodes[j + 1])))
    faked = dense.copy()
    faked[i, joint] = upper[joint] + 0.3
    shifts = tighten(problem.limit_values(x), problem.limit_blocks, trajectory.t,
                     {**samples, "torque": (faked, lower, upper)}, {})
    block = next(b for b in problem.limit_blocks if b.name == "torque")
    new_lower, new_upper = block.tightened(shifts["torque"])
    node_torque = problem.limit_values(x)[block.rows]
    nq = problem.robot.nq
    moved = [k * nq + joint for k in (j, j + 1)]
    np.testing.assert_allclose(new_upper[moved], node_torque[moved] - 0.375, rtol=0, atol=1e-12)
    others = np.setdiff1d(np.arange(block.upper.size), moved)
    np.testing.assert_array_equal(new_upper[others], block.upper[others])
    np.testing.assert_array_equal(new_lower, block.lower)


def test_relative_excess_is_unit_free():
    """Excess over each limit divided by its range (or its one finite bound)."""
    from oed.design.refine import relative_excess as _relative_excess

    samples = {
        "velocity": (np.array([[2.1, 0.0], [-1.0, -3.3]]), np.array([-2.0, -3.0]), np.array([2.0, 3.0])),
        "table": (np.array([[0.135], [0.2]]), np.array([0.15]), np.array([np.inf])),
    }
    assert _relative_excess(samples) == pytest.approx(max(0.1 / 4.0, 0.3 / 6.0, 0.015 / 0.15))
    inside = {"velocity": (np.array([[1.0, 0.0]]), np.array([-2.0, -3.0]), np.array([2.0, 3.0]))}
    assert _relative_excess(inside) == 0.0


def test_tightened_bounds_never_cross():
    """Shifts that would cross a lower and an upper bound leave both at their middle."""
    from oed.design.limits import LimitBlock

    block = LimitBlock("velocity", slice(0, 3), np.array([-1.0, -2.0, -3.0]), np.array([1.0, 2.0, 3.0]),
                       channels=3, times=np.array([0.0]))
    lower, upper = block.tightened((np.array([0.5, 2.5, 0.0]), np.array([0.2, 2.5, 1.0])))
    np.testing.assert_allclose(lower, [-0.5, 0.0, -3.0])  # entry 1: 0.5 and -0.5 cross
    np.testing.assert_allclose(upper, [0.8, 0.0, 2.0])
    assert block.tightened(None) == (block.lower, block.upper)


def test_the_solver_is_built_only_when_a_start_is_solved(monkeypatch, tmp_path):
    """Drawing starts and simulating a spec's start assemble no derivatives and compile nothing;
    the first solve builds the solver once, and its time counts in build_time_s."""
    import oed.design.problem as problem_module
    from oed.cli import main

    built = []
    real = problem_module.Ipopt
    monkeypatch.setattr(problem_module, "Ipopt", lambda *a, **k: built.append(1) or real(*a, **k))
    spec = tiny_spec(TASK_SPACE)
    problem = DesignProblem(spec)
    before = problem.build_time_s
    random_starts(problem, 2, 0)
    assert main(["simulate", str(write_spec(tmp_path, TASK_SPACE)), "--out", str(tmp_path / "log")]) == 0
    assert built == []
    result = design(spec, problem=problem)
    assert built == [1] and result.build_time_s > before
    design(spec, problem=problem)
    assert built == [1]


def test_the_best_start_is_chosen_on_what_will_be_written():
    """Given a judge of what will be written (here one that ranks the starts the other way round),
    design picks the start the judge ranks first among those that keep every target, not the
    start with the best designed λ_min, and keeps each start's written criteria."""
    spec = tiny_spec(TASK_SPACE)

    def reversed_judge(problem, x):
        return {"lambda_min": -criteria(problem.gramian(x))["lambda_min"]}

    problem = DesignProblem(spec)
    plain = design(spec, problem=problem)
    judged = design(spec, problem=problem, written=reversed_judge)
    group = [r for r in judged.starts if (r.dense_violation <= 0, r.success)
             == (judged.best.dense_violation <= 0, judged.best.success)]
    assert len(group) >= 2  # the judge has a choice to make
    assert judged.best.index == min(group, key=lambda r: r.criteria["lambda_min"]).index
    assert judged.best.index != plain.best.index
    assert all(r.criteria_written == reversed_judge(problem, r.x) for r in judged.starts)
    assert all(r.criteria_written is None for r in plain.starts)


def test_starts_on_worker_processes_give_the_same_design(task_result):
    """Two worker processes solve the same starts to the same bits as one after another, and the
    same best start; a worker that must build its own problem (a spawned one) solves it alike.
    (The small task-space problem: the mechanism is the same for every space.)"""
    import oed.design.multistart as multistart
    import oed.workers

    problem, serial = task_result
    parallel = design(problem.spec, problem=problem, jobs=2)
    assert [r.index for r in parallel.starts] == [r.index for r in serial.starts]
    for one, other in zip(serial.starts, parallel.starts, strict=True):
        np.testing.assert_array_equal(one.x, other.x)
        assert (one.status, one.iterations) == (other.status, other.iterations)
    assert parallel.best.index == serial.best.index
    assert multistart._PROBLEM not in oed.workers._BUILT  # nothing of the pool is left behind
    x0 = random_starts(problem, 1, problem.spec.multistart.seed)[0]
    scale = problem.gramian_scale(random_starts(problem, problem.spec.multistart.starts,
                                                problem.spec.multistart.seed))
    built = multistart._solve_start((problem.spec, 0, x0, scale))
    oed.workers.forget(multistart._PROBLEM)
    np.testing.assert_array_equal(built.x, serial.starts[0].x)


"""The NLP's Layout: its blocks partition w and g, match the CasADi expressions' sizes, and hold
what they say (checked on the values of the solver's own g); the spaces satisfy DesignSpace."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from support import JOINT_SPACE, TASK_SPACE, tiny_spec

from oed.design.joint_space import JointSpace
from oed.design.layout import Layout
from oed.design.problem import DesignProblem, random_starts
from oed.design.space import DesignSpace
from oed.design.task_space import TaskSpace
from oed.model.gramian import vech

#: These tests solve NLPs (designs, campaigns): `pytest -m "not slow"` leaves them out; CI runs all.
pytestmark = pytest.mark.slow

CASES = {
    "joint_E": lambda: DesignProblem(tiny_spec(JOINT_SPACE)),
    "joint_A_grid": lambda: DesignProblem(tiny_spec(JOINT_SPACE, criterion="A",
                                                    limits={"margin": 0.1, "table_height": 0.2, "grid": 9})),
    "joint_rate_nuisance": lambda: DesignProblem(tiny_spec(JOINT_SPACE, nuisance=["bias"]), torque_rate_rows=True),
    "task_D": lambda: DesignProblem(tiny_spec(TASK_SPACE, criterion="D")),
    "task_A_nuisance": lambda: DesignProblem(tiny_spec(TASK_SPACE, criterion="A", nuisance=["bias"])),
}


@pytest.fixture(scope="module", params=sorted(CASES))
def problem(request):
    return CASES[request.param]()


def _partition(slices: list[slice], stop: int, start: int = 0) -> None:
    """The slices follow each other from start to stop with no gap and no overlap."""
    covered = np.concatenate([np.arange(stop)[s] for s in slices] + [np.zeros(0, int)])
    np.testing.assert_array_equal(covered, np.arange(start, stop))
    assert sum(s.stop - s.start for s in slices) == stop - start


def test_the_blocks_partition_w_and_g(problem):
    layout, solver = problem.layout, problem.solver
    assert layout.n_w == solver.size_in("x0")[0] and layout.n_g == solver.size_in("lbg")[0]
    _partition([layout.x, layout.z, layout.slack], layout.n_w)
    _partition([layout.residual, layout.slack_rows, layout.lift, layout.limits], layout.n_g)
    _partition([layout.limit(name) for name, _ in layout.limit_rows], layout.n_g, layout.n_equalities)
    assert layout.limits.start == layout.n_equalities
    with pytest.raises(KeyError, match="no limit rows named 'nothing'"):
        layout.limit("nothing")


def test_the_blocks_match_the_casadi_expressions(problem):
    layout, space, slack = problem.layout, problem.space, problem.slack
    assert layout.n_x == space.x.numel() == problem.n_x
    assert layout.n_z == space.z.numel() == problem.lift.shape[0]
    assert layout.n_slack == slack.variables.numel()
    assert layout.n_tri == vech(slack.matrix).numel() == vech(space.G).numel()
    assert layout.n_slack_rows == slack.rows.numel()
    rows = [(block.name, block.rows.stop - block.rows.start) for block in problem.limit_blocks
            if block.lifted is None]
    assert list(layout.limit_rows) == rows
    with pytest.raises(ValueError, match="layout has"):
        layout.constraints(ca.MX.zeros(layout.n_tri + 1), slack.rows, space.z, ca.MX.zeros(layout.n_g
                                                                                            - layout.n_equalities))


def test_each_block_of_g_holds_what_it_says(problem):
    """At w = (x, B x, v), the solver's g is vech(G/s − matrix(v)), rows(v), 0 and each limit's
    values; at z = B x + δ its lift block is δ."""
    layout, solver = problem.layout, problem.solver
    rng = np.random.default_rng(3)
    x = random_starts(problem, 1, 0)[0]
    v = rng.uniform(0.5, 1.5, layout.n_slack)
    p = np.asarray(problem.nlp_parameter(x, 2.0), dtype=float).reshape(-1)
    delta = rng.normal(size=layout.n_z)
    lifted = np.asarray(problem.lift @ x).ravel()
    g = np.asarray(solver.get_function("nlp_g")(np.r_[x, lifted, v], p)).ravel()
    d = np.r_[p[1:], np.ones(problem.phase.n_parameters)] if problem.n_nuisance else np.ones(1)
    matrix = ca.Function("matrix", [problem.slack.variables], [problem.slack.matrix, problem.slack.rows])
    expected_matrix, expected_rows = (np.asarray(a) for a in matrix(v))
    scaled = problem.full_information(x) * np.outer(d, d) / p[0]
    np.testing.assert_allclose(g[layout.residual], np.asarray(vech(ca.DM(scaled - expected_matrix))).ravel(),
                               rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(g[layout.slack_rows], expected_rows.ravel(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(g[layout.lift], 0.0, rtol=0, atol=1e-12)
    moved = np.asarray(solver.get_function("nlp_g")(np.r_[x, lifted + delta, v], p)).ravel()
    np.testing.assert_allclose(moved[layout.lift], delta, rtol=0, atol=1e-12)
    values = problem.limit_values(x)
    for block in problem.limit_blocks:
        if block.lifted is None:
            np.testing.assert_allclose(g[layout.limit(block.name)], values[block.rows], rtol=1e-12, atol=1e-12)


def test_the_spaces_satisfy_the_protocol(problem):
    assert isinstance(problem.space, DesignSpace)
    assert isinstance(problem.space, JointSpace if problem.robot is not None else TaskSpace)


def test_the_slack_block_of_the_hessian_equals_casadis_hessian_of_the_slack_constraint(problem):
    """The slack block of the hand-built Lagrangian Hessian (CriterionSlack.lagrangian_hessian,
    written once for both spaces) against CasADi's Hessian in v of σ f + λᵀ g built from the
    solver's own f and g, at a random point."""
    if "hess_lag" not in {**problem.ipopt.options}:
        pytest.skip("CasADi builds this NLP's Hessian itself")
    layout, solver = problem.layout, problem.solver
    rng = np.random.default_rng(8)
    w = rng.normal(size=layout.n_w) * 0.3
    w[layout.slack] = rng.uniform(0.5, 1.5, layout.n_slack)  # D's log L_ii needs L_ii > 0
    p = np.asarray(problem.nlp_parameter(w[layout.x], 2.0), dtype=float).reshape(-1)
    lam_g = rng.normal(size=layout.n_g)
    mine = np.asarray(ca.densify(solver.get_function("nlp_hess_l")(w, p, 0.7, lam_g)))[layout.slack, layout.slack]
    v = ca.MX.sym("v", layout.n_slack)
    whole = ca.vertcat(ca.DM(w[:layout.slack.start]), v)
    lagrangian = (0.7 * solver.get_function("nlp_f")(x=whole, p=p)["f"]
                  + ca.dot(ca.DM(lam_g), solver.get_function("nlp_g")(x=whole, p=p)["g"]))
    expected = np.triu(np.asarray(ca.Function("reference", [v], [ca.hessian(lagrangian, v)[0]])(w[layout.slack])))
    np.testing.assert_allclose(mine, expected, rtol=1e-10, atol=1e-10 * max(np.abs(expected).max(), 1.0))


def test_a_layout_from_sizes():
    layout = Layout(n_x=4, n_z=6, n_slack=7, n_tri=6, n_slack_rows=0, limit_rows=(("jerk", 5), ("torque", 3)))
    assert (layout.n_w, layout.n_equalities, layout.n_g) == (17, 12, 20)
    assert layout.limit("torque") == slice(17, 20) and layout.lift == slice(6, 12)

"""result.json's dense figures: the share of each limit used, the excess over the margined limits,
the timing's reasons, and the collision proxy's dip named with its pair and time."""

from __future__ import annotations

import copy

import numpy as np
import pinocchio as pin
import pytest
from support import JOINT_SPACE, tiny_spec

from oed.design.problem import DesignProblem, DesignResult, StartResult, random_starts
from oed.model.gramian import criteria
from oed.reports.design_report import design_report


@pytest.fixture(scope="module")
def report():
    """The report of the small Panda spec's first random start, taken as the design (no solve):
    it is scaled to touch a margined limit at the nodes, so between them it may leave it."""
    problem = DesignProblem(tiny_spec(JOINT_SPACE, retime="keep"))
    x = random_starts(problem, 1, 0)[0]
    values = criteria(problem.gramian(x))
    start = StartResult(index=0, x_initial=x, x=x, criteria_initial=values, criteria=values,
                        status="Solve_Succeeded", success=True, iterations=0, solve_time_s=0.0,
                        node_violation=0.0)
    result = DesignResult(spec=problem.spec, best=start, starts=[start], build_time_s=0.0,
                          gramian=problem.gramian(x))
    return problem, design_report(problem, result)


def test_limit_use_and_margin_violations_are_pinocchios(report):
    """limit_use is max |v| / limit (the joint range from its middle), margin_violation the excess
    over (1 − margin) of the limit, on trajectory.csv's samples, the torques by Pinocchio's rnea."""
    problem, made = report
    payload, trajectory = made.payload, made.trajectory
    model, data = problem.robot.model, problem.robot.model.createData()
    tau = np.array([pin.rnea(model, data, q, dq, ddq) for q, dq, ddq in
                    zip(trajectory.q, trajectory.dq, trajectory.ddq, strict=True)])
    middle = 0.5 * (model.upperPositionLimit + model.lowerPositionLimit)
    half = 0.5 * (model.upperPositionLimit - model.lowerPositionLimit)
    expected = {"position": np.max(np.abs(trajectory.q - middle) / half),
                "velocity": np.max(np.abs(trajectory.dq) / model.velocityLimit),
                "torque": np.max(np.abs(tau) / model.effortLimit)}
    for name, value in expected.items():
        assert payload["limit_use"][name] == pytest.approx(value, rel=1e-9), name
    keep = 1 - problem.spec.limits.margin
    assert payload["margin_violation"]["velocity"] == pytest.approx(
        max(np.max(np.abs(trajectory.dq) - keep * model.velocityLimit), 0.0), abs=1e-12)
    assert payload["margin_violation"]["torque"] == pytest.approx(
        max(np.max(np.abs(tau) - keep * model.effortLimit), 0.0), abs=1e-9)
    assert "table" not in payload["limit_use"]  # one-sided: no fraction
    assert set(payload["execute"]["limit_use"]) == set(payload["limit_use"])
    retime = payload["retime"]
    assert retime["applied"] == "keep" and retime["forced_by"] == [] and retime["slowing"] == 1.0
    assert "share of each limit used" in made.summary()


def test_a_proxy_under_its_margin_is_named_with_its_pair_and_time(report):
    _, made = report
    payload = copy.deepcopy(made.payload)
    payload["collision"] = {"pair": ["panda_link5_0", "panda_hand_0"], "time_s": 1.0, "distance_m": 0.04,
                            "margin_m": 0.01, "constrained": True, "proxy_min_m": 0.0065,
                            "proxy_pair": "panda_link5–panda_leftfinger", "proxy_time_s": 9.25,
                            "proxy_holds": False}
    summary = type(made)(made.trajectory, made.trajectory_initial, made.gramian, payload).summary()
    assert "6.5 mm (panda_link5–panda_leftfinger at 9.25 s) — UNDER the 10 mm margin" in summary


def test_a_design_that_did_not_converge_or_breaks_a_real_limit_says_so(report):
    """The console summary names a real limit broken with its unit and warns not to run it, and
    says when the best start did not converge; a converged design inside its limits says neither."""
    _, made = report

    def summary_of(payload: dict) -> str:
        return type(made)(made.trajectory, made.trajectory_initial, made.gramian, payload).summary()

    inside = copy.deepcopy(made.payload)  # the start may leave a real limit between its nodes
    inside["max_violation"] = dict.fromkeys(inside["max_violation"], 0.0)
    clean = summary_of(inside)
    assert "WARNING" not in clean and "did not converge" not in clean and "violations on the" in clean
    payload = copy.deepcopy(made.payload)
    payload.update(success=False, status="Maximum_Iterations_Exceeded")
    payload["max_violation"] = {**dict.fromkeys(payload["max_violation"], 0.0), "table": 0.0346}
    payload["max_violation_units"] = {**payload["max_violation_units"], "table": "m"}
    summary = summary_of(payload)
    assert "table 0.0346 m" in summary
    assert "the best start did not converge (Ipopt: Maximum_Iterations_Exceeded)" in summary
    assert "WARNING: the written trajectory breaks a real limit" in summary
    assert "add starts or raise solver.max_iter" in summary
    # out of CPU time: its own budget; a collision with the constraints off: turn them on
    payload.update(status="Maximum_CpuTime_Exceeded")
    payload["max_violation"] = {**payload["max_violation"], "collision": 0.02}
    payload["spec"] = {**payload["spec"], "collision": {**payload["spec"]["collision"], "constrain": False}}
    summary = summary_of(payload)
    assert "or raise solver.max_cpu_time" in summary and "set collision.constrain: true" in summary


def test_joints_png_draws_the_limits_and_the_margined_limits_the_design_keeps(report, monkeypatch):
    """What joints.png is given: per row, the URDF's limit (Pinocchio's model) dashed, and, but for
    the table height, the margined limit dotted (the joint range shrunk by margin/2 at each end,
    the rates and torques at 1 − margin)."""
    import oed.reports.plots as figures
    from oed.reports.design_report import _trajectory_figure

    problem, rep = report
    drawn = {}

    def capture(path, t, series, limits, margined=None, channels=None):
        drawn.update(series=series, limits=limits, margined=margined)

    monkeypatch.setattr(figures, "joint_trajectories", capture)
    _trajectory_figure(None, problem, rep.trajectory)
    model, margin = problem.robot.model, problem.spec.limits.margin
    span = model.upperPositionLimit - model.lowerPositionLimit
    q_label, dq_label, tau_label = "q [rad]", "dq [rad/s]", "τ [N·m]"
    np.testing.assert_array_equal(drawn["limits"][q_label][0], model.lowerPositionLimit)
    np.testing.assert_allclose(drawn["margined"][q_label][0], model.lowerPositionLimit + margin / 2 * span)
    np.testing.assert_allclose(drawn["margined"][q_label][1], model.upperPositionLimit - margin / 2 * span)
    np.testing.assert_allclose(drawn["margined"][dq_label][1], (1 - margin) * model.velocityLimit)
    np.testing.assert_allclose(drawn["margined"][tau_label][0], -(1 - margin) * model.effortLimit)
    np.testing.assert_array_equal(drawn["limits"][tau_label][1], model.effortLimit)
    assert "sensor z [m]" in drawn["limits"] and "sensor z [m]" not in drawn["margined"]

"""TOPPRA retiming: the same path, faster or stretched, inside the limits; Gramian recomputed."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from oed.design.problem import DesignProblem
from oed.design.sampling import dense_violations, sample
from oed.execute.retime import TIMING_LIMITS, retime
from oed.spec import parse_spec
from oed.spec.enums import RetimeMode

SPEC = {
    "name": "retime", "phase": "com", "duration": 4.0, "robot": {},
    "excitation": {"kind": "fourier", "harmonics": 3, "center_range": 0.3},
    "limits": {"margin": 0.1}, "quadrature": {"nodes": 41}, "output_rate": 250,
}


@pytest.fixture(scope="module")
def designed():
    problem = DesignProblem(parse_spec(SPEC, "<test>"))
    x = problem.random_start(np.random.default_rng(2))
    return problem, x


@pytest.fixture(scope="module")
def fastest(designed):
    problem, x = designed
    return retime(problem, x, RetimeMode.TIME_OPTIMAL, 250.0)


def test_time_optimal_follows_the_same_path_rest_to_rest(designed, fastest):
    problem, x = designed
    path = sample(problem, x, 2000.0).q
    distances = np.min(np.linalg.norm(fastest.trajectory.q[:, None, :] - path[None, ::4, :], axis=2), axis=1)
    assert distances.max() < 5e-3
    np.testing.assert_allclose(fastest.trajectory.q[[0, -1]], path[[0, -1]], atol=1e-6)
    np.testing.assert_allclose(fastest.trajectory.dq[[0, -1]], 0.0, atol=1e-6)


def test_time_optimal_is_faster_and_keeps_velocity_and_torque(designed, fastest):
    problem, _ = designed
    # The random start scaled to its largest feasible amplitude touches a limit, so the
    # time-optimal timing of its path is about as long, never much longer.
    assert fastest.time_optimal_duration_s <= problem.spec.duration * 1.05
    limits = problem.robot.limits
    traj = fastest.trajectory
    assert np.all(np.abs(traj.dq) <= limits.velocity)
    model, data = problem.robot.model, problem.robot.model.createData()
    for q, dq, ddq in zip(traj.q[::5], traj.dq[::5], traj.ddq[::5], strict=True):
        assert np.all(np.abs(pin.rnea(model, data, q, dq, ddq)) <= limits.effort)


def test_stretch_restores_the_designed_duration_and_slows_down(designed, fastest):
    problem, x = designed
    stretched = retime(problem, x, RetimeMode.STRETCH, 250.0)
    assert stretched.mode is RetimeMode.STRETCH
    assert stretched.trajectory.t[-1] == pytest.approx(problem.spec.duration)
    factor = fastest.duration_s / problem.spec.duration
    np.testing.assert_allclose(np.abs(stretched.trajectory.dq).max(axis=0),
                               np.abs(fastest.trajectory.dq).max(axis=0) * factor, rtol=0.05)


def test_auto_keeps_a_feasible_design(designed):
    problem, x = designed
    kept = retime(problem, x, RetimeMode.AUTO, 250.0)
    violations = dense_violations(problem, sample(problem, x, 250.0))
    if max(violations[k] for k in TIMING_LIMITS) == 0:
        assert kept.mode is RetimeMode.KEEP
        np.testing.assert_array_equal(kept.trajectory.q, sample(problem, x, 250.0).q)
    else:
        assert kept.mode is RetimeMode.STRETCH


def test_time_optimal_keeps_every_margined_timing_limit_densely(designed, fastest):
    """TOPPRA bounds velocity, acceleration and torque at its grid points and neither the jerk nor
    the torque rate; the output is slowed just enough to keep all five on every sample (the torque
    rate checked by central differences of Pinocchio's rnea, to their accuracy)."""
    problem, _ = designed
    limits, keep = problem.robot.limits, 1.0 - problem.spec.limits.margin
    traj = fastest.trajectory
    assert fastest.duration_s >= fastest.time_optimal_duration_s
    assert traj.t[-1] == pytest.approx(fastest.duration_s)
    jerk = np.gradient(traj.ddq, traj.t, axis=0)
    model, data = problem.robot.model, problem.robot.model.createData()
    tau = np.array([pin.rnea(model, data, q, dq, ddq) for q, dq, ddq in zip(traj.q, traj.dq, traj.ddq, strict=True)])
    ratios = {"velocity": np.max(np.abs(traj.dq) / (keep * limits.velocity)),
              "acceleration": np.max(np.abs(traj.ddq) / (keep * limits.acceleration)),
              "jerk": np.max(np.abs(jerk) / (keep * limits.jerk)),
              "torque": np.max(np.abs(tau) / (keep * limits.effort))}
    assert max(ratios.values()) <= 1.0 + 1e-9, ratios
    torque_rate = np.gradient(tau, traj.t, axis=0)
    ratios["torque_rate"] = np.max(np.abs(torque_rate) / (keep * problem.spec.limits.torque_rate))
    assert ratios["torque_rate"] <= 1.01, ratios
    if fastest.duration_s > fastest.time_optimal_duration_s * 1.001:  # slowed: no slower than needed
        assert max(ratios.values()) > 0.9, ratios

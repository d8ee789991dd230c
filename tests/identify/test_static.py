"""Static-pose logs: a few to a hundred holds far apart in time give mass, COM and bias (the
reference: the simulator's injected truth), say the inertia is not identifiable and the timing
and dynamics not determinable, find a misalignment by leave-one-pose-out evidence, and refuse
fewer than three orientations in one clear error."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from oed.errors import LogError
from oed.identify.diagnose import DiagnoseOptions, diagnose, report_payload
from oed.identify.static import orientation_groups, reads_as_static, rest_specific_force
from oed.simulate.measurements import (
    Acquisition,
    Effects,
    GroundTruth,
    InjectedBias,
    InjectedMisalignment,
    simulate_measurements,
)
from oed.simulate.motion import static_holds_motion

TRUTH = GroundTruth(0.5, (-0.01, 0.04, 0.10), (1e-3, 2e-3, 1.5e-3))
BIAS = InjectedBias((0.5, -0.3, 0.2), (0.02, -0.01, 0.015))


def _holds(robot, poses, effects, seed=0, form="pose"):
    motion = static_holds_motion(robot, poses=poses, seed=seed)
    return simulate_measurements(motion, TRUTH, np.random.default_rng(seed), effects,
                                 Acquisition(form=form, derivatives=False))


@pytest.mark.parametrize("form", ["pose", "joints"])
def test_seven_holds_give_mass_com_and_bias(empty_robot, form):
    log = _holds(empty_robot, 7, Effects(bias=BIAS), form=form)
    payload = report_payload(diagnose(log))
    assert payload["static_poses"] and payload["orientations"] == 7
    assert [e["name"] for e in payload["effects"]] == ["bias"]
    after, std = payload["after"], payload["after"]["std"]
    assert abs(after["mass"] - TRUTH.mass) <= 3 * std["mass"]
    assert np.all(np.abs(np.subtract(after["com"], TRUTH.com)) <= 3 * np.asarray(std["com"]))
    assert payload["identifiable"]["inertia"] is False and std["inertia"][0][0] is None
    assert {"delay", "drift", "flexible"} <= set(payload["not_determinable"])
    assert payload["samples"]["estimate"] == 7


def test_a_bias_is_in_the_model_of_a_few_holds_whatever_its_test(empty_robot):
    """Seven holds, five before the hold-out: a leave-one-pose-out t-test of a 0.4 N bias has four
    degrees of freedom and cannot pass, yet mass, COM and bias are what static poses give. The
    bias is in the model from the start (its evidence reported, marked so), within 3σ of the
    injected one, and the hold-out is predicted as well as by plain least squares of the rigid
    body + bias on the same poses (numpy's lstsq, the reference)."""
    from oed.model.rotations import quaternion_to_rotation

    bias = InjectedBias((0.4, -0.2, 0.1), (0.01, 0.0, 0.0))
    log = _holds(empty_robot, 7, Effects(bias=bias), seed=16)
    d = diagnose(log)
    payload = report_payload(d)
    (found,) = payload["effects"]
    assert found["name"] == "bias" and "static-pose" in found["evidence"]["included"]
    assert found["evidence"]["p_value"] > found["evidence"]["p_threshold"]  # the test alone: no bias
    np.testing.assert_array_less(np.abs(np.subtract(found["parameters"]["force"], bias.force)),
                                 3 * np.asarray(found["std"]["force"]))
    rotations = np.array([quaternion_to_rotation(q) for q in log.quaternion])
    g_s = np.einsum("nji,j->ni", rotations, np.asarray(log.metadata.gravity, dtype=float))
    rows = np.zeros((len(g_s), 3, 4))
    rows[:, :, 0] = -g_s  # f = −m g_s + b_f (the torque rows give the COM; the force rows suffice here)
    X = np.concatenate([rows, np.broadcast_to(np.eye(3), (len(g_s), 3, 3))], axis=2)
    fit_rows, held = np.asarray(d.fit_rows), np.asarray(d.holdout_rows)
    theta = np.linalg.lstsq(X[fit_rows].reshape(-1, 7), log.force[fit_rows].reshape(-1), rcond=None)[0]
    baseline = float(np.sqrt(np.mean((log.force[held] - X[held] @ theta) ** 2)))
    assert payload["after"]["residual_rms_holdout"]["force"] <= 1.1 * baseline


def test_a_hundred_holds_find_a_misalignment(empty_robot):
    true = np.array([0.03, -0.02, 0.01])
    log = _holds(empty_robot, 100, Effects(bias=BIAS, misalignment=InjectedMisalignment(tuple(true))), seed=1)
    payload = report_payload(diagnose(log))
    found = {e["name"]: e for e in payload["effects"]}
    assert set(found) == {"bias", "misalignment"}
    assert np.linalg.norm(np.subtract(found["misalignment"]["parameters"]["rotation_vector"], true)) < 0.1 * 0.038
    assert "delay" not in payload["candidates"] or all(c["name"] != "delay" for c in payload["rounds"][0])


def test_two_orientations_are_one_clear_error(empty_robot):
    log = _holds(empty_robot, 4, Effects())
    repeat = np.array([0, 1, 0, 1])  # two orientations, each held twice
    log = dataclasses.replace(log, quaternion=log.quaternion[repeat], position=log.position[repeat])
    with pytest.raises(LogError, match=r"2 distinct orientations .* at least 3: hold 1 more orientation$"):
        diagnose(log, DiagnoseOptions(static=True))


def test_a_motion_does_not_read_as_holds(empty_robot):
    from support import sinusoid_motion

    motion = sinusoid_motion(empty_robot, seed=0, duration=4.0, rate=100.0)
    log = simulate_measurements(motion, TRUTH, np.random.default_rng(0), Effects(), Acquisition(form="pose"))
    rest = rest_specific_force(log)
    assert not reads_as_static(rest)
    assert reads_as_static(rest_specific_force(_holds(empty_robot, 5, Effects())))
    assert len(np.unique(orientation_groups(rest[:1]))) == 1


def test_sixty_holds_find_the_gains_by_leave_one_pose_out(empty_robot):
    """Per-axis force gains from static poses (reference: the injected gains, relative to their
    geometric mean, which without a known mass is all a log can tell)."""
    from oed.simulate.measurements import InjectedScale

    true = np.array([1.05, 0.97, 1.0])
    log = _holds(empty_robot, 60, Effects(bias=BIAS, scale=InjectedScale(tuple(true), (1.0, 1.04, 0.96))), seed=0)
    payload = report_payload(diagnose(log))
    found = {e["name"]: e for e in payload["effects"]}
    assert {"bias", "scale"} <= set(found)
    gains = np.asarray(found["scale"]["parameters"]["force"])
    np.testing.assert_allclose(gains, true / np.exp(np.mean(np.log(true))), atol=0.01)

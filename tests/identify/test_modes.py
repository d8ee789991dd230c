"""Modes that differ by axis: a grasp compliant about three hinges, simulated by the injected twin
(:class:`oed.simulate.injected.InjectedModes`, continuous-time, written apart from the estimator),
is found as three modes near the injected frequencies, and predicts the hold-out better than one
mode; a single shared mode stays one mode."""

from __future__ import annotations

import numpy as np
import pytest
from support import sinusoid_motion

from oed.identify.diagnose import DiagnoseOptions, diagnose, report_payload
from oed.simulate.measurements import (
    Acquisition,
    Effects,
    GroundTruth,
    InjectedFlexible,
    InjectedModes,
    simulate_measurements,
)

OBJECT = GroundTruth(1.2, (0.03, -0.02, 0.07), ((4e-3, 5e-4, -3e-4), (5e-4, 7e-3, 2e-4), (-3e-4, 2e-4, 9e-3)))
HINGES = (3.5, 0.04, 2.5, 0.04, 1.5, 0.04)  # Hz and damping ratio about the sensor's x, y, z


@pytest.fixture(scope="module")
def motion(empty_robot):
    return sinusoid_motion(empty_robot, seed=0, duration=10.0, rate=100.0)


def test_three_hinges_are_three_modes(motion):
    log = simulate_measurements(motion, OBJECT, np.random.default_rng(100),
                                Effects(flexible=InjectedModes.hinges(HINGES)), Acquisition(torque_std=0.002))
    payload = report_payload(diagnose(log, DiagnoseOptions(candidates=("flexible",))))
    (found,) = payload["effects"]
    parameters = found["parameters"]
    order = np.argsort(parameters["frequency_hz"])[::-1]  # the injected order: x 3.5, y 2.5, z 1.5 Hz
    np.testing.assert_allclose(np.asarray(parameters["frequency_hz"])[order], HINGES[::2], rtol=0.02)
    np.testing.assert_allclose(np.asarray(parameters["damping_ratio"])[order], HINGES[1::2], rtol=0.3)
    gains = np.asarray(parameters["axis_gains"])[order]
    np.testing.assert_allclose(gains[:, 3:], np.eye(3), atol=0.1)  # each hinge on its own torque axis
    modes = payload["flexible_modes"]
    assert modes["modes"] == 3
    one, three = modes["tried"][0], modes["tried"][-1]
    assert three["residual_rms_holdout"]["torque"] < 0.5 * one["residual_rms_holdout"]["torque"]
    assert payload["after"]["residual_rms_holdout"]["torque"] < 1.5 * 0.002  # down to the noise


def test_one_shared_mode_stays_one_mode(motion):
    log = simulate_measurements(motion, OBJECT, np.random.default_rng(101),
                                Effects(flexible=InjectedFlexible(3.0, 0.05)), Acquisition())
    payload = report_payload(diagnose(log, DiagnoseOptions(candidates=("flexible",))))
    (found,) = payload["effects"]
    assert found["parameters"]["frequency_hz"] == [pytest.approx(3.0, rel=0.03)]
    assert "axis_gains" not in found["parameters"]
    assert payload["flexible_modes"]["modes"] == 1

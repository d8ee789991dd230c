"""Kinematics of a log against Pinocchio and the simulator's exact motion: joints and pose, with and
without derivatives, sample-and-hold repeats, dropped rows and noisy kinematic streams."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from support import sinusoid_motion

from oed.errors import LogError
from oed.identify.kinematics import log_motion
from oed.identify.logs import LogMetadata, MeasuredLog
from oed.simulate.measurements import Acquisition, GroundTruth, sensor_motion, simulate_measurements

TRUTH = GroundTruth(1.0, (0.0, 0.0, 0.05), (0.002, 0.002, 0.002))


def _exact(motion, t):
    """ω, ω̇, a − g of the sensor frame at t from Pinocchio directly (independent of oed.model.robot)."""
    model = motion.robot.model
    data = model.createData()
    frame = motion.robot.frame_id
    trajectory = motion.at(t)
    out = []
    for q, dq, ddq in zip(trajectory.q, trajectory.dq, trajectory.ddq, strict=True):
        pin.forwardKinematics(model, data, q, dq, ddq)
        pin.updateFramePlacements(model, data)
        v = pin.getFrameVelocity(model, data, frame, pin.LOCAL)
        a = pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL)
        g = data.oMf[frame].rotation.T @ model.gravity.linear
        out.append(np.r_[v.angular, a.angular, a.linear - g])
    out = np.array(out)
    return out[:, :3], out[:, 3:6], out[:, 6:]


@pytest.fixture(scope="module")
def motion(empty_robot):
    return sinusoid_motion(empty_robot, seed=3, duration=6.0, rate=500.0)


def _log(motion, **acquisition):
    return simulate_measurements(motion, TRUTH, np.random.default_rng(0),
                                 acquisition=Acquisition(force_std=0.0, torque_std=0.0, **acquisition))


def _compare(result, motion, tolerances):
    inner = (result.t > 0.5) & (result.t < result.t[-1] - 0.5)  # the smoother's edges aside
    exact = _exact(motion, result.t[inner])
    for name, got, want, tol in zip(("omega", "domega", "a - g"),
                                    (result.omega, result.domega, result.specific_force), exact, tolerances,
                                    strict=True):
        error = np.sqrt(np.mean((got[inner] - want) ** 2))
        scale = np.sqrt(np.mean(want**2))
        assert error < tol * scale, f"{name}: rms error {error:.3g} vs scale {scale:.3g}"


@pytest.mark.parametrize("form", ["joints", "pose"])
@pytest.mark.parametrize("derivatives", [True, False], ids=["derivatives", "differentiated"])
def test_motion_of_a_log_matches_pinocchio(motion, empty_robot, form, derivatives):
    result = log_motion(_log(motion, form=form, derivatives=derivatives), empty_robot)
    tolerances = (1e-6, 1e-6, 1e-6) if derivatives else (1e-3, 1e-2, 1e-2)
    _compare(result, motion, tolerances)


def test_uneven_rows_and_sample_and_hold_do_not_bias(motion, empty_robot):
    """Dropped rows and a pose stream that holds each value for 3 rows: derivatives come from fresh samples
    only, so ω shows no lag (a lag would show as a nonzero least-squares time shift against the truth)."""
    log = _log(motion, form="pose", derivatives=False, drop=0.1)
    fresh = (np.arange(len(log.t)) // 3) * 3
    held = dataclasses.replace(log, position=log.position[fresh], quaternion=log.quaternion[fresh])
    result = log_motion(held, empty_robot)
    _compare(result, motion, (5e-3, 3e-2, 3e-2))
    inner = (result.t > 0.5) & (result.t < result.t[-1] - 0.5)
    exact_omega = _exact(motion, result.t[inner])[0]
    rate_of_change = np.gradient(exact_omega, result.t[inner], axis=0)
    lag = -np.sum((result.omega[inner] - exact_omega) * rate_of_change) / np.sum(rate_of_change**2)
    assert abs(lag) < 0.1 / result.rate, f"ω lags by {lag * 1e3:.3g} ms"


def test_the_cleaner_source_of_specific_force_is_used(motion, empty_robot):
    noisy_imu = _log(motion, form="pose", derivatives=True, kinematic_std=0.5)
    result = log_motion(noisy_imu, empty_robot)
    assert result.sources["specific_force"] == "differentiated position and pose"
    clean_imu = _log(motion, form="pose", derivatives=True)
    rng = np.random.default_rng(4)
    noisy_pose = dataclasses.replace(clean_imu, position=clean_imu.position
                                     + 2e-3 * rng.standard_normal(clean_imu.position.shape))
    assert log_motion(noisy_pose, empty_robot).sources["specific_force"] == "accelerometer, smoothed"


def test_noisy_accelerometer_is_smoothed(motion, empty_robot):
    """A 0.3 m/s² accelerometer noise at 500 Hz is mostly out of the motion's band: after the zero-phase
    smoothing the error is a small fraction of it (the errors-in-variables bias shrinks with its square)."""
    log = _log(motion, form="pose", derivatives=True, kinematic_std=0.3)
    noise = 0.02 * np.random.default_rng(5).standard_normal(log.position.shape)
    log = dataclasses.replace(log, position=log.position + noise)  # a poor position stream
    result = log_motion(log, empty_robot)
    assert result.sources["specific_force"] == "accelerometer, smoothed"
    inner = (result.t > 0.5) & (result.t < result.t[-1] - 0.5)
    error = result.specific_force[inner] - _exact(motion, result.t[inner])[2]
    assert np.sqrt(np.mean(error**2)) < 0.3 / 3


def test_unknown_sensor_frame_names_the_key_and_suggests(tmp_path):
    t = np.arange(20) / 100.0
    log = MeasuredLog(t=t, force=np.zeros((20, 3)), torque=np.zeros((20, 3)),
                      metadata=LogMetadata("joints", sensor_frame="panda_hnd"), q=np.zeros((20, 7)),
                      source=str(tmp_path / "run.csv"))
    with pytest.raises(LogError, match=r"run\.yaml: sensor_frame: .*'panda_hnd'.*closest: panda_hand"):
        log_motion(log)


def test_wrong_joint_count_is_a_log_error(tmp_path):
    t = np.arange(20) / 100.0
    log = MeasuredLog(t=t, force=np.zeros((20, 3)), torque=np.zeros((20, 3)),
                      metadata=LogMetadata("joints"), q=np.zeros((20, 6)), source=str(tmp_path / "run.csv"))
    with pytest.raises(LogError, match="6 joint columns.*expected 7"):
        log_motion(log)


def test_sensor_motion_of_the_simulator_agrees_with_pinocchio(motion):
    """The reference used above is itself consistent with the simulator's forward kinematics."""
    t = np.linspace(0.5, 5.5, 7)
    exact = _exact(motion, t)
    simulated = sensor_motion(motion, t)
    np.testing.assert_allclose(simulated.omega, exact[0], atol=1e-9)
    np.testing.assert_allclose(simulated.specific_force, exact[2], atol=1e-9)


@pytest.mark.parametrize("kind", ["moving", "at rest"])
def test_the_ends_are_kept_at_rest_and_left_out_where_the_padding_shows(empty_robot, kind):
    """A pose log without derivatives (every derivative from the filtered pose): at the ends of a
    log that moves through them, the samples that depend on the filters' padding are left out and
    the rest match Pinocchio's exact motion (the reference); a stop-and-go log, at rest at its ends,
    keeps all but the difference stencils."""
    from oed.simulate.motion import stop_and_go_motion

    motion = (sinusoid_motion(empty_robot, seed=4, duration=6.0, rate=100.0) if kind == "moving"
              else stop_and_go_motion(empty_robot, seed=4, duration=6.0, rate=100.0, segments=3))
    log = simulate_measurements(motion, TRUTH, np.random.default_rng(0), acquisition=Acquisition(
        form="pose", derivatives=False, force_std=0.0, torque_std=0.0))
    m = log_motion(log)
    omega, domega, specific_force = _exact(motion, m.t)
    valid = m.valid
    scale = np.sqrt(np.mean(np.sum(domega**2, axis=1)))
    assert np.abs(m.domega - domega)[valid].max() < 0.05 * scale
    assert np.abs(m.specific_force - specific_force)[valid].max() < 0.05 * np.sqrt(np.mean(
        np.sum(specific_force**2, axis=1)))
    if kind == "at rest":
        assert valid.sum() >= len(valid) - 4
    else:
        assert valid.sum() < len(valid) - 4  # something was left out at the moving ends

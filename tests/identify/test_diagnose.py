"""The measured-data loop on simulated logs with hidden effects: it finds the right ones (nothing on clean
logs), estimates their size, and the object's error after is far below the error before. Logs come from
the simulator (:mod:`oed.simulate`), whose effects are written independently of the estimator's."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from support import sinusoid_motion

from oed.identify.consistent import is_physical
from oed.identify.diagnose import DiagnoseOptions, diagnose, report_payload
from oed.simulate.measurements import (
    Acquisition,
    Effects,
    GroundTruth,
    InjectedBias,
    InjectedDelay,
    InjectedDrift,
    InjectedFlexible,
    InjectedMisalignment,
    InjectedScale,
    simulate_measurements,
)

RATE = 250.0
OBJECTS = {
    "A": GroundTruth(1.2, (0.03, -0.02, 0.07), ((4e-3, 5e-4, -3e-4), (5e-4, 7e-3, 2e-4), (-3e-4, 2e-4, 9e-3))),
    "B": GroundTruth(0.5, (-0.01, 0.04, 0.10), (1e-3, 2e-3, 1.5e-3)),
}
BIAS = InjectedBias((0.5, -0.3, 0.2), (0.02, -0.01, 0.015))
CASES = {  # id: (effects, object, seed, acquisition)
    "clean-joints": (Effects(), "A", 0, {}),
    "clean-pose-differentiated": (Effects(), "B", 1, {"form": "pose", "derivatives": False}),
    "clean-joints-held-differentiated": (Effects(), "A", 2, {"derivatives": False, "hold": 2}),
    "clean-pose-noisy-imu": (Effects(), "B", 3, {"form": "pose", "kinematic_std": 0.02}),
    "bias-joints": (Effects(bias=BIAS), "A", 0, {}),
    "bias-small-pose": (Effects(bias=InjectedBias((0.1, 0.05, -0.08), (0.004, 0.0, -0.003))), "B", 1,
                        {"form": "pose", "derivatives": False}),
    "drift-joints": (Effects(drift=InjectedDrift((0.03, -0.02, 0.02), (2e-3, 1e-3, -2e-3))), "B", 2, {}),
    "drift-pose": (Effects(drift=InjectedDrift((0.02, 0.0, -0.03), (0.0, 1e-3, 1e-3))), "A", 0, {"form": "pose"}),
    "delay-joints": (Effects(delay=InjectedDelay(0.008)), "A", 1, {}),
    "delay-subsample-pose": (Effects(delay=InjectedDelay(0.003)), "B", 0, {"form": "pose", "derivatives": False}),
    "misalignment-joints": (Effects(misalignment=InjectedMisalignment((0.03, -0.02, 0.01))), "B", 0, {}),
    "misalignment-pose": (Effects(misalignment=InjectedMisalignment((0.0, 0.015, -0.01))), "A", 2, {"form": "pose"}),
    "scale-joints": (Effects(scale=InjectedScale((1.03, 0.98, 1.02), (1.0, 1.04, 0.97))), "A", 3, {}),
    "scale-pose": (Effects(scale=InjectedScale((0.97, 1.0, 1.03), (1.02, 1.0, 0.98))), "B", 1, {"form": "pose"}),
    "flexible-joints": (Effects(flexible=InjectedFlexible(4.0, 0.05)), "A", 0, {}),
    "flexible-pose": (Effects(flexible=InjectedFlexible(6.0, 0.1)), "B", 2, {"form": "pose"}),
    "bias-delay-joints": (Effects(bias=BIAS, delay=InjectedDelay(0.008)), "A", 1, {}),
    "bias-delay-pose": (Effects(bias=BIAS, delay=InjectedDelay(0.005)), "B", 3, {"form": "pose", "derivatives": False}),
}


@pytest.fixture(scope="module")
def motions(empty_robot):
    return {seed: sinusoid_motion(empty_robot, seed=seed, duration=10.0, rate=RATE) for seed in range(4)}


def _log(motions, effects, obj, seed, acquisition):
    return simulate_measurements(motions[seed], OBJECTS[obj], np.random.default_rng(100 + seed), effects,
                                 Acquisition(**acquisition))


def _com_error(estimate, truth):
    return float(np.linalg.norm(np.asarray(estimate["com"]) - np.asarray(truth.com)))


def _check_size(name, found, truth):
    p = found["parameters"]
    if name == "bias":
        np.testing.assert_allclose(np.r_[p["force"], p["torque"]], np.r_[truth.force, truth.torque],
                                   atol=0.02, rtol=0.05)
    elif name == "drift":
        np.testing.assert_allclose(np.r_[p["force_rate"], p["torque_rate"]],
                                   np.r_[truth.force_rate, truth.torque_rate], atol=2e-3, rtol=0.1)
    elif name == "delay":
        assert abs(p["delay_s"] - truth.delay_s) < 0.25 / RATE  # within a quarter of a sample period
    elif name == "misalignment":
        true = np.asarray(truth.rotation_vector)
        assert np.linalg.norm(np.asarray(p["rotation_vector"]) - true) < 0.1 * np.linalg.norm(true)
    elif name == "scale":  # without the mass, the gains relative to their mean
        gains, true = np.r_[p["force"], p["torque"]], np.r_[truth.force, truth.torque]
        np.testing.assert_allclose(gains / gains.mean(), true / true.mean(), atol=6e-3)  # ±0.6 %
    elif name == "flexible":
        assert p["frequency_hz"][0] == pytest.approx(truth.frequency_hz, rel=0.05)
        assert p["damping_ratio"][0] == pytest.approx(truth.damping_ratio, rel=0.3)


@pytest.mark.parametrize("case", list(CASES))
def test_the_loop_finds_the_hidden_effect(motions, case):
    effects, obj, seed, acquisition = CASES[case]
    log = _log(motions, effects, obj, seed, acquisition)
    payload = report_payload(diagnose(log))
    found = {e["name"]: e for e in payload["effects"]}
    assert set(found) == set(effects.names), payload["rounds"]
    for name in effects.names:
        _check_size(name, found[name], getattr(effects, name))
    truth = OBJECTS[obj]
    after = payload["after"]
    assert after["mass"] == pytest.approx(truth.mass, rel=0.01 if "scale" in found else 2e-3)
    if effects.names:
        clean = report_payload(diagnose(_log(motions, Effects(), obj, seed, acquisition)))
        before_error = _com_error(payload["before"], truth)
        after_error = _com_error(after, truth)
        clean_error = _com_error(clean["after"], truth)
        spread = float(np.linalg.norm(after["std"]["com"]))  # an effect's parameters cost information
        # after the loop: within 2× of the same log without the effect (up to its own uncertainty) ...
        assert after_error < 2 * clean_error + 3 * spread
        if before_error > 10 * spread:  # ... and far below the error before, where that was significant
            assert after_error < 0.25 * before_error
        assert after["residual_rms_holdout"]["force"] < payload["before"]["residual_rms_holdout"]["force"]
    assert not payload["unexplained"]


def test_an_effect_outside_the_candidates_is_reported_unexplained(motions):
    """A delay, but only bias and drift allowed: nothing is forced in, and the residual says so."""
    log = _log(motions, Effects(delay=InjectedDelay(0.012)), "A", 1, {})
    payload = report_payload(diagnose(log, DiagnoseOptions(candidates=("bias", "drift"))))
    assert payload["effects"] == [] and payload["unexplained"]


def test_an_effect_the_library_lacks_is_reported_unexplained(motions):
    """A sensor whose force reading saturates softly (f − k f³) is none of the six effects."""
    log = _log(motions, Effects(), "A", 0, {})
    force = log.force - 2e-3 * log.force**3
    payload = report_payload(diagnose(dataclasses.replace(log, force=force)))
    assert payload["unexplained"]


def test_effects_none_is_the_plain_estimate(motions):
    log = _log(motions, Effects(bias=BIAS), "A", 0, {})
    payload = report_payload(diagnose(log, DiagnoseOptions(candidates=())))
    assert payload["effects"] == [] and payload["rounds"] == []
    assert payload["after"]["mass"] == payload["before"]["mass"]


def test_a_known_mass_makes_a_common_gain_identifiable(motions):
    truth = InjectedScale((1.05, 1.05, 1.05), (1.05, 1.05, 1.05))
    log = _log(motions, Effects(scale=truth), "A", 3, {})
    payload = report_payload(diagnose(log, DiagnoseOptions(mass=1.2, candidates=("scale",))))
    (effect,) = payload["effects"]
    np.testing.assert_allclose(effect["parameters"]["force"] + effect["parameters"]["torque"], 1.05, atol=2e-3)
    assert payload["after"]["mass"] == 1.2
    # without the mass, a common gain is exactly a heavier object: nothing to find
    unknown = report_payload(diagnose(log, DiagnoseOptions(candidates=("scale",))))
    assert unknown["effects"] == []
    assert unknown["after"]["mass"] == pytest.approx(1.2 * 1.05, rel=2e-3)


def test_per_axis_gains_without_the_mass_leave_mass_and_inertia_unidentifiable(motions):
    log = _log(motions, *CASES["scale-joints"][:1], "A", 3, {})
    payload = report_payload(diagnose(log, DiagnoseOptions(candidates=("scale",))))
    assert [e["name"] for e in payload["effects"]] == ["scale"]
    identifiable = payload["identifiable"]
    assert identifiable["mass"] is False and identifiable["inertia"] is False and identifiable["com"] is True


def test_little_rotation_cannot_tell_the_inertia(empty_robot):
    """Small joint motions barely rotate the hand: the inertia is not identifiable (and the estimate
    reported is still a physical body), while mass and COM are."""
    motion = sinusoid_motion(empty_robot, seed=0, duration=10.0, rate=RATE, amplitude=0.003)
    log = simulate_measurements(motion, OBJECTS["A"], np.random.default_rng(0), None, Acquisition())
    d = diagnose(log)
    payload = report_payload(d)
    assert payload["identifiable"]["inertia"] is False
    assert payload["identifiable"]["mass"] is True
    # the unconstrained inertia is not a body here; the reported one is, and it predicts as well
    assert not is_physical(d.after.pi) and is_physical(d.after_pi)
    assert payload["after"]["physically_consistent_projection"] is True
    unconstrained = np.sqrt(np.mean(d.after.residual(d.problem)[d.fit_rows, :3] ** 2))
    assert payload["after"]["residual_rms"]["force"] < 1.01 * unconstrained
    np.testing.assert_allclose(payload["after"]["mass"], OBJECTS["A"].mass, rtol=2e-3)


def _translation_only_log(seed=0):
    """The sensor translates (0.2 m at 0.5–0.9 Hz per axis) without turning: f = m (a − g), τ = m c × (a − g)."""
    from oed.identify.logs import LogMetadata, MeasuredLog

    t = np.arange(2501) / RATE
    w = 2 * np.pi * np.array([0.5, 0.7, 0.9])
    position = 0.2 * np.sin(w * t[:, None])
    specific_force = -0.2 * w**2 * np.sin(w * t[:, None]) - np.array([0.0, 0.0, -9.81])
    truth = OBJECTS["A"]
    force = truth.mass * specific_force
    torque = truth.mass * np.cross(np.asarray(truth.com), specific_force)
    rng = np.random.default_rng(seed)
    force += 0.05 * rng.standard_normal(force.shape)
    torque += 0.005 * rng.standard_normal(torque.shape)
    quaternion = np.tile([1.0, 0.0, 0.0, 0.0], (len(t), 1))
    return MeasuredLog(t=t, force=force, torque=torque, metadata=LogMetadata("pose", noise_force=0.05,
                       noise_torque=0.005), position=position, quaternion=quaternion)


def test_a_log_without_rotation_cannot_tell_the_inertia_at_all():
    """No rotation: the inertia's columns are zero. It is not identifiable, its spread unbounded
    (not a tiny number from a pseudo-inverse), while mass and COM are found."""
    payload = report_payload(diagnose(_translation_only_log()))
    identifiable = payload["identifiable"]
    assert identifiable["inertia"] is False and identifiable["relative_std"]["inertia"] is None
    assert identifiable["mass"] is True and identifiable["com"] is True
    assert payload["after"]["std"]["inertia"][0][0] is None
    np.testing.assert_allclose(payload["after"]["com"], OBJECTS["A"].com, atol=2e-3)


def test_a_static_log_cannot_tell_the_com_along_gravity(empty_robot):
    """Held still in one pose: the COM along gravity and the inertia are unseen."""
    from oed.model.robot import PANDA_HOME
    from oed.model.trajectory import SampledTrajectory
    from oed.simulate.measurements import Motion, uniform_times

    def still(t):
        zeros = np.zeros((len(t), 7))
        return SampledTrajectory(t=t, q=PANDA_HOME + zeros, dq=zeros, ddq=zeros)

    motion = Motion(evaluate=still, start=0.0, end=10.0, times=uniform_times(0.0, 10.0, RATE), joint_space=True,
                    robot=empty_robot)
    log = simulate_measurements(motion, OBJECTS["A"], np.random.default_rng(0), None, Acquisition())
    payload = report_payload(diagnose(log))
    identifiable = payload["identifiable"]
    assert identifiable["mass"] is True
    assert identifiable["com"] is False and identifiable["inertia"] is False


def test_the_held_out_part_never_reaches_the_fit(motions):
    """Noise added to the kinematics and the wrench of the held-out part only: the fitted object,
    the effects and their parameters do not move (the hold-out only scores)."""
    log = _log(motions, Effects(bias=BIAS), "A", 0, {"derivatives": False})
    late = log.t >= 8.0  # the last 20 % of 10 s
    rng = np.random.default_rng(9)
    spoiled = dataclasses.replace(log, q=log.q + np.where(late[:, None], 1e-3 * rng.standard_normal(log.q.shape), 0),
                                  force=log.force + np.where(late[:, None], 0.5, 0.0))
    clean, other = diagnose(log), diagnose(spoiled)
    # equal to rounding (the arrays differ, so summation order may differ in the last bit)
    np.testing.assert_allclose(clean.after.pi, other.after.pi, rtol=1e-11, atol=1e-15)
    np.testing.assert_allclose(clean.after.linear["bias"], other.after.linear["bias"], rtol=1e-11, atol=1e-15)
    assert [n for n, _ in clean.added] == [n for n, _ in other.added]
    assert report_payload(other)["after"]["residual_rms_holdout"]["force"] > 0.4  # and it does score


@pytest.mark.parametrize("coloring", ["sensor low-pass 30 Hz", "AR(1) 0.9"])
def test_colored_sensor_noise_alone_is_not_a_model_error(motions, coloring):
    """Real sensors filter their output: a clean log with correlated noise gets no effect and passes."""
    from scipy import signal as sps

    log = _log(motions, Effects(), "A", 0, {"force_std": 0.0, "torque_std": 0.0})
    e = np.random.default_rng(11).standard_normal((len(log.t), 6))
    if coloring.startswith("sensor"):
        e = sps.lfilter(*sps.butter(2, 30.0, fs=RATE), e, axis=0)
    else:
        e = sps.lfilter([1.0], [1.0, -0.9], e, axis=0)
    e *= np.r_[np.full(3, 0.05), np.full(3, 0.005)] / e.std(axis=0)
    payload = report_payload(diagnose(dataclasses.replace(log, force=log.force + e[:, :3],
                                                          torque=log.torque + e[:, 3:])))
    assert payload["effects"] == [] and not payload["unexplained"]


def test_a_mode_already_ringing_when_the_log_starts(motions):
    """A log cut from a longer run starts mid-motion with the mode ringing, unlike the simulator's
    steady start: the mode's free response is fitted too, and the mode is still found."""
    log = _log(motions, Effects(flexible=InjectedFlexible(4.0, 0.05)), "A", 0, {})
    late = log.t >= 1.0
    arrays = {f.name: getattr(log, f.name)[late] for f in dataclasses.fields(log)
              if isinstance(getattr(log, f.name), np.ndarray)}
    payload = report_payload(diagnose(dataclasses.replace(log, **arrays)))
    found = {e["name"]: e for e in payload["effects"]}
    assert set(found) == {"flexible"}
    assert found["flexible"]["parameters"]["frequency_hz"][0] == pytest.approx(4.0, rel=0.06)
    assert found["flexible"]["parameters"]["damping_ratio"][0] < 0.1


def test_a_noisy_accelerometer_does_not_bias_the_mass(motions):
    """Errors in variables: a 1 m/s² accelerometer noise at 250 Hz biases plain least squares towards a
    smaller mass (by σ²/(σ² + var(a − g)) per axis); the smoothed regressor does not."""
    from oed.model.wrench import regressor_samples

    log = _log(motions, Effects(), "A", 2, {"form": "pose"})
    rng = np.random.default_rng(5)
    noisy = dataclasses.replace(log, acc=log.acc + 1.0 * rng.standard_normal(log.acc.shape),
                                position=log.position + 0.01 * rng.standard_normal(log.position.shape))
    d = diagnose(noisy, DiagnoseOptions(candidates=()))
    assert d.motion.sources["specific_force"].startswith("accelerometer, smoothed")
    truth = OBJECTS["A"].mass
    # the same fit with the raw accelerometer in the regressor
    Y = regressor_samples(noisy.omega, noisy.domega, noisy.acc, np.zeros_like(noisy.omega))
    raw = np.linalg.lstsq((Y / d.before.sigma[None, :, None]).reshape(-1, 10),
                          (noisy.wrench / d.before.sigma).reshape(-1), rcond=None)[0][0]
    smoothed = report_payload(d)["after"]["mass"]
    assert raw < truth * 0.99  # biased low
    assert abs(smoothed - truth) < 0.2 * abs(raw - truth)


def test_a_stop_and_go_log_is_used_whole(empty_robot):
    """10 s at 100 Hz, four moves at rest at their ends (Nadeau et al.'s benchmark form): the
    reported estimate uses ≥ 95 % of the rows, and the mass and COM are within 3σ of the truth."""
    from oed.simulate.motion import stop_and_go_motion

    truth = OBJECTS["B"]
    log = simulate_measurements(stop_and_go_motion(empty_robot, seed=1), truth, np.random.default_rng(5),
                                Effects(), Acquisition(force_std=0.1, torque_std=0.005))
    payload = report_payload(diagnose(log, DiagnoseOptions(candidates=("bias",))))
    samples = payload["samples"]
    assert samples["rows"] == 1001 and samples["estimate"] >= 0.95 * samples["rows"]
    after = payload["after"]
    assert abs(after["mass"] - truth.mass) <= 3 * after["std"]["mass"]
    assert np.all(np.abs(np.subtract(after["com"], truth.com)) <= 3 * np.asarray(after["std"]["com"]))


def test_an_overdamped_mode_gives_way_to_the_delay_it_stands_for(motions):
    """A delayed log fitted with a flexible mode at its damping bound: the comparison keeps a delay,
    and it is the injected one (the reference), within a quarter of a sample period."""
    from oed.identify.diagnose import flexible_or_delay, folds_for
    from oed.identify.estimate import Regression, fit, regressor_of
    from oed.identify.kinematics import log_motion
    from oed.model.effects import Context

    log = _log(motions, Effects(delay=InjectedDelay(0.012)), "A", 1, {})
    m = log_motion(log)
    problem = Regression(Y=regressor_of(m.omega, m.domega, m.specific_force), wrench=m.wrench, rows=m.valid,
                      ctx=Context(t=m.t, rate=m.rate, t0=float(m.t[0])))
    sigma = np.r_[np.full(3, 0.05), np.full(3, 0.005)]
    mode = fit(problem, ("flexible",), sigma, {"flexible": np.array([np.log(4.0), np.log(0.999 / 0.001)])})
    kept, comparison = flexible_or_delay(problem, mode, folds_for(int(problem.rows.sum()), 20))
    assert comparison["kept"] == "delay" and comparison["damping_ratio"] > 0.99
    assert abs(kept.transforms["delay"][0] - 0.012) < 0.25 / RATE


def test_a_mode_whose_free_response_dwarfs_the_wrench_is_not_a_fit(motions):
    """The free response of a fitted mode is bounded by the measured wrench: on a real mode it is a
    fraction of the wrench's range (reference: the injected mode of the simulator, found as itself)."""
    from oed.identify.diagnose import free_response_excess
    from oed.identify.estimate import Regression, fit, regressor_of
    from oed.identify.kinematics import log_motion
    from oed.model.effects import Context

    log = _log(motions, Effects(flexible=InjectedFlexible(4.0, 0.05)), "A", 0, {})
    m = log_motion(log)
    problem = Regression(Y=regressor_of(m.omega, m.domega, m.specific_force), wrench=m.wrench, rows=m.valid,
                      ctx=Context(t=m.t, rate=m.rate, t0=float(m.t[0])))
    sigma = np.r_[np.full(3, 0.05), np.full(3, 0.005)]
    mode = fit(problem, ("flexible",), sigma, {"flexible": np.array([np.log(4.0), np.log(0.05 / 0.95)])})
    assert 0.0 <= free_response_excess(problem, mode) < 1.0
    assert free_response_excess(problem, fit(problem, (), sigma)) == 0.0


def test_an_effect_the_final_model_does_not_determine_is_taken_out():
    """The end of the search keeps only determined effects: on a log with a bias and no drift, a
    model holding both whose drift does not stand out of its covariance (a seed chosen so) ends
    as the bias alone, refitted (reference: the direct fit with the bias alone), and the drift is
    listed as rejected with the reason."""
    from support import linear_problem

    from oed.identify.diagnose import _undetermined_out, undetermined
    from oed.identify.estimate import fit
    from oed.identify.evidence import Candidate

    sigma = np.r_[np.full(3, 0.1), np.full(3, 0.01)]
    for seed in range(20):
        problem, _ = linear_problem(seed, bias=20.0)
        both = fit(problem, ("bias", "drift"), sigma)
        if undetermined(both, "drift", problem) and not undetermined(both, "bias", problem):
            break
    else:
        pytest.fail("no seed with an undetermined drift")
    entries = [(n, Candidate(n, 0.1, 5.0, 1e-4, 0.01, np.zeros(6))) for n in ("bias", "drift")]
    rejected: list = []
    kept, added = _undetermined_out(problem, both, entries, rejected, lambda message: None)
    assert [n for n, _ in added] == ["bias"] and kept.effects == ("bias",)
    alone = fit(problem, ("bias",), sigma)
    np.testing.assert_allclose(kept.linear["bias"], alone.linear["bias"], rtol=1e-9)
    assert rejected[0]["name"] == "drift" and "no longer determined" in rejected[0]["reason"]

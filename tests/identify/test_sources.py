"""Kinematic sources chosen by held-out prediction: a systematic accelerometer error is not chosen
over the pose, and the inertial terms are kept where the motion excites them. References: the
injected truth of the simulator (its accelerometer errors are its own, not the estimator's)."""

from __future__ import annotations

import numpy as np
import pytest
from support import sinusoid_motion

from oed.identify.diagnose import DiagnoseOptions, diagnose, finite_payload, undetermined
from oed.simulate.measurements import Acquisition, Effects, GroundTruth, InjectedBias, simulate_measurements

TRUTH = GroundTruth(1.2, (0.03, -0.02, 0.07), ((4e-3, 5e-4, -3e-4), (5e-4, 7e-3, 2e-4), (-3e-4, 2e-4, 9e-3)))


@pytest.fixture(scope="module")
def motion(empty_robot):
    return sinusoid_motion(empty_robot, seed=0, duration=8.0, rate=200.0)


def _diagnose(motion, **acquisition):
    log = simulate_measurements(motion, TRUTH, np.random.default_rng(0), Effects(bias=InjectedBias((0.3, -0.2, 0.1),
                                (0.01, 0.0, -0.01))), Acquisition(form="pose", **acquisition))
    return diagnose(log, DiagnoseOptions(candidates=("bias",)))


def test_a_miscalibrated_accelerometer_is_not_chosen(motion):
    d = _diagnose(motion, accelerometer_scale=(1.0, 1.0, 1.12), accelerometer_bias=(0.3, -0.2, 0.4))
    assert d.motion.chosen["specific_force"] != "accelerometer"
    # the truth's mass, which a 12 % accelerometer gain on z would drag by about as much
    assert abs(d.after_pi[0] - TRUTH.mass) < 0.02 * TRUTH.mass


def test_noisy_tilted_accelerometer_does_not_drag_the_mass(motion):
    """Errors in variables: 2 m/s² of accelerometer noise, its axes 3° off and its gains 10 % high;
    the mass after the loop is within 1 % of the truth (the issue's target)."""
    tilt = tuple(np.radians(3.0) * np.array([1.0, -1.0, 0.5]) / np.linalg.norm([1.0, -1.0, 0.5]))
    d = _diagnose(motion, accelerometer_std=2.0, accelerometer_rotation=tilt, accelerometer_scale=1.1)
    assert abs(d.final_pi[0] - TRUTH.mass) < 0.01 * TRUTH.mass


def test_the_inertial_terms_are_kept_where_the_motion_excites_them(motion):
    d = _diagnose(motion, derivatives=False)
    chosen = d.motion.chosen
    assert chosen["inertial_terms"] and chosen["specific_force"] == "position"
    payload = d.sources.as_dict()
    assert payload["heldout_loss_reduction_vs_baseline"] > 0.1  # better than the gravity-only model
    assert abs(d.after_pi[0] - TRUTH.mass) < 0.01 * TRUTH.mass


def test_a_payload_holds_no_inf_or_nan():
    out = finite_payload({"a": [1.0, float("inf")], "b": {"c": float("nan"), "d": np.float64(2.0)}})
    assert out["a"] == [1.0, None] and out["b"] == {"c": None, "d": 2.0}
    assert len(out["notes"]) == 2 and out["notes"][0].startswith("a[1]")


def test_an_effect_within_its_standard_deviation_is_not_added():
    class FakeFit:  # the fields undetermined reads: θ and its covariance
        layout = {"delay": slice(0, 1)}
        linear: dict = {}

        def __init__(self, theta, variance):
            self.transforms = {"delay": np.array([theta])}
            self.covariance = np.array([[variance]])

    assert undetermined(FakeFit(0.01, 1e-6), "delay") is None
    assert "within its standard deviation" in undetermined(FakeFit(0.001, 1e-4), "delay")
    assert "infinite" in undetermined(FakeFit(0.01, np.inf), "delay")


def test_an_effect_is_judged_in_its_own_covariance():
    """Two gains, one the data fix (σ 1e-3) and one they hardly see (σ 1): θ = (0.05, 0.05) stands
    out (θᵀ Σ⁻¹ θ = 2500 + 0.0025 > 2, closed form) although the standard deviation along θ
    (0.707) exceeds its size (0.0707); θ = (0.009, 0.009) with σ 0.01 each does not (1.62 < 2: each
    component within its σ, as two pure-noise gains would be, though ‖θ‖ = 0.0127 > σ)."""
    class FakeFit:
        def __init__(self, theta, covariance):
            self.layout = {"scale": slice(0, 2)}
            self.linear: dict = {}
            self.transforms = {"scale": np.asarray(theta, dtype=float)}
            self.covariance = np.asarray(covariance, dtype=float)

    assert undetermined(FakeFit([0.05, 0.05], np.diag([1e-6, 1.0])), "scale") is None
    reason = undetermined(FakeFit([0.009, 0.009], np.diag([1e-4, 1e-4])), "scale")
    assert "θᵀ Σ⁺ θ = 1.62, not above its 2 parameters" in reason
    # a best-determined direction is not a rounding zero: σ² 1e-13 beside 1 (θᵀ Σ⁻¹ θ = 1000)
    assert undetermined(FakeFit([0.0, 1e-5], np.diag([1.0, 1e-13])), "scale") is None
    # a direction the pseudo-inverse covariance gives no variance (unseen) has no say
    assert "not above" in undetermined(FakeFit([1e-3, 0.2], np.diag([1.0, 0.0])), "scale")


def test_a_gain_beyond_its_prior_or_an_undetermined_mode_is_not_added():
    """The issue's 4× torque gains are refused (3σ of the ln s ~ N(0, 0.1²) prior: a gain of 1.35),
    and so is a mode whose frequency's σ exceeds the frequency (σ of ln f ≥ 1)."""
    class FakeFit:
        def __init__(self, name, theta, covariance):
            self.layout = {name: slice(0, len(theta))}
            self.linear: dict = {}
            self.transforms = {name: np.asarray(theta, dtype=float)}
            self.covariance = np.asarray(covariance, dtype=float)

    gains = np.log([1.0, 1.0, 1.0, 2.46, 2.84, 4.45])
    assert "beyond three standard deviations" in undetermined(FakeFit("scale", gains, np.eye(6) * 1e-6), "scale")
    assert undetermined(FakeFit("scale", np.log([1.02, 0.98, 1.0, 1.03, 1.0, 0.97]), np.eye(6) * 1e-8),
                        "scale") is None
    mode = [np.log(4.0), 5.0]
    assert "frequency is not determined" in undetermined(FakeFit("flexible", mode, np.diag([4.0, 1.0])),
                                                         "flexible")
    assert undetermined(FakeFit("flexible", mode, np.diag([1e-4, 1.0])), "flexible") is None


def test_the_source_comparison_is_scipys_one_sided_t_test_on_the_log_loss_ratios():
    from scipy import stats

    from oed.identify.sources import _significant

    rng = np.random.default_rng(6)
    current = rng.uniform(1.0, 2.0, 10)
    candidate = current * np.exp(-rng.normal(0.04, 0.1, 10))
    reference = stats.ttest_1samp(np.log(current / candidate), 0.0, alternative="greater").pvalue
    significant, p_value = _significant(current, candidate, 0.5)
    assert p_value == pytest.approx(reference, rel=1e-10)
    assert significant == bool(candidate.sum() < current.sum() and reference < 0.5)


def test_neglected_signals_are_named_so_and_no_source_is_claimed_for_them():
    """The gravity-only configuration (ω and ω̇ neglected): the contract's words leave out the
    sources of ω and ω̇ and list them as neglected, and the sources people read say so."""
    from oed.identify.sources import NEGLECTED, Configuration, described_sources

    config = Configuration(NEGLECTED, NEGLECTED, "quasi-static")
    words = config.as_dict()
    assert "omega" not in words and "domega" not in words
    assert words["neglected"] == ["omega", "domega"] and words["inertial_terms"] is False
    sources = described_sources({"omega": "gyroscope", "domega": "logged", "specific_force": "accelerometer"},
                                config)
    assert sources["omega"] == sources["domega"] == "neglected (taken as 0)"
    assert sources["specific_force"].startswith("neglected (quasi-static")
    moving = Configuration("gyro", "logged", "accelerometer 4.5").as_dict()
    assert moving["omega"] == "gyro" and moving["accelerometer_cutoff_hz"] == 4.5 and moving["inertial_terms"]


@pytest.mark.parametrize("source, extra, hidden", [
    # 8 blocks, half of them at rest: no per-block test has power (a test kept gravity only, 13× worse)
    ("stop-and-go", ["--rate", "50", "--seed", "1"], set()),
    # an unmodelled delay and gains swamp the inertial terms in the fitting part (0.6 % lower loss):
    # a margin kept them out, and the loop then found neither effect (2.8× worse); since the
    # projection keeps the effects' prediction it no longer loses, but it still missed the delay
    ("panda_inertia.yaml", ["--start", "2", "--rate", "250", "--effect", "delay=0.008",
                            "--effect", "scale=1.05,0.97,1,1,1,1.04", "--seed", "4"], {"delay", "scale"}),
])
def test_the_loop_predicts_as_well_as_plain_least_squares(tmp_path, source, extra, hidden):
    """The loop's held-out force RMS is no worse than plain least squares of the rigid body + bias
    with the logged gyroscope, angular acceleration and accelerometer, fitted on the same first
    80 % (the reference, by numpy's lstsq), on two logs where choosing the kinematic sources by a
    test or a margin made it lose; and it finds the effects hidden in the log (an inertia design
    rotates the object briskly: the inertial terms it keeps are what let the delay show)."""
    import json

    from support import PROBLEMS

    from oed.cli import main
    from oed.identify.logs import read_log
    from oed.model.wrench import regressor_samples

    source = str(PROBLEMS / source) if source.endswith(".yaml") else source
    log_path = tmp_path / "log"
    assert main(["simulate", source, "--form", "pose", "--noise-force", "0.05", "--noise-torque",
                 "0.005", *extra, "--out", str(log_path)]) == 0
    assert main(["diagnose", f"{log_path}.csv", "--out", str(tmp_path / "out"), "--no-plots", "-q"]) == 0
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert hidden <= {effect["name"] for effect in report["effects"]}
    loop = report["after"]["residual_rms_holdout"]
    log = read_log(f"{log_path}.csv")
    Y = regressor_samples(log.omega, log.domega, log.acc, np.zeros_like(log.omega))
    X = np.concatenate([Y, np.broadcast_to(np.eye(6), (len(Y), 6, 6))], axis=2)
    split = int(0.8 * len(Y))
    weights = np.r_[np.full(3, 1 / 0.05), np.full(3, 1 / 0.005)]
    theta = np.linalg.lstsq((X[:split] * weights[None, :, None]).reshape(-1, 16),
                            (log.wrench[:split] * weights).reshape(-1), rcond=None)[0]
    error = log.wrench[split:] - X[split:] @ theta
    baseline = float(np.sqrt(np.mean(error[:, :3] ** 2)))
    assert loop["force"] <= 1.1 * baseline


def test_near_copies_of_a_noise_free_source_do_not_hide_the_inertial_terms(empty_robot):
    """A stop-and-go log (pose form, noise-free pose and gyro, noisy logged ω̇ and accelerometer):
    four ω sources, two pairs of near-copies. With the level split equally among them the
    inertial terms (which lower the held-out loss by 14 %) were neglected and the COM, fitted
    without ω × (ω × m c) and ω̇ × m c, came out 3.5σ off the truth on z; kept, it is within 3σ."""
    from oed.identify.diagnose import report_payload
    from oed.simulate.motion import stop_and_go_motion

    size, com = np.array([0.25, 0.2, 0.02]), (0.03, -0.02, 0.04)
    truth = GroundTruth(0.6, com, 0.6 / 12 * np.diag([size[1]**2 + size[2]**2, size[0]**2 + size[2]**2,
                                                       size[0]**2 + size[1]**2]))
    log = simulate_measurements(stop_and_go_motion(empty_robot, seed=1), truth, np.random.default_rng(101),
                                Effects(), Acquisition(form="pose", force_std=0.1, torque_std=0.005,
                                                       accelerometer_std=0.05, angular_acceleration_std=0.5))
    payload = report_payload(diagnose(log))
    assert payload["kinematics"]["inertial_terms"]
    after = payload["after"]
    assert np.all(np.abs(np.subtract(after["com"], com)) <= 3 * np.asarray(after["std"]["com"]))


@pytest.mark.parametrize("frequency, outside", [(0.04, True), (12.0, True), (2.0, False)])
def test_a_mode_the_samples_cannot_resolve_is_not_added(frequency, outside, monkeypatch):
    """A log of 20 s at 20 Hz resolves modes between one period over its span (0.05 Hz) and its
    Nyquist frequency (10 Hz): a 0.04 Hz "mode" is a trend, a 12 Hz one aliases; a 2 Hz mode with a
    determined frequency stands."""
    from types import SimpleNamespace

    from oed.model.effects.flexible import theta_of

    theta = theta_of([(frequency, 0.05, np.ones(6))])
    fake = SimpleNamespace(layout={"flexible": slice(0, 8)}, linear={}, transforms={"flexible": theta},
                           covariance=np.eye(8) * 1e-6)
    t = np.arange(0.0, 20.0 + 1e-9, 0.05)  # 401 samples at 20 Hz, 20 s
    problem = SimpleNamespace(ctx=SimpleNamespace(t=t, rate=20.0, t0=0.0), rows=np.ones(len(t), bool))
    import oed.identify.acceptance as acceptance

    monkeypatch.setattr(acceptance, "free_response_excess", lambda problem, result: 0.0)  # no transient
    if outside:
        assert "outside what the samples resolve" in undetermined(fake, "flexible", problem)
    else:
        assert undetermined(fake, "flexible", problem) is None  # the band's check passes it

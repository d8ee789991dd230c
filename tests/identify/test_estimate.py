"""Estimation against independent references: numpy least squares, Monte Carlo spreads, closed forms,
and the consistent projection against point-mass bodies and its own optimality."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import signal as sps
from support import linear_problem, sinusoid_motion

from oed.identify.consistent import is_physical, physically_consistent, pseudo_inertia
from oed.identify.estimate import Regression, fit
from oed.identify.kinematics import log_motion
from oed.identify.residuals import integrated_autocorrelation_time
from oed.model.effects import Context
from oed.model.wrench import parameters_from_physical, regressor_samples
from oed.simulate.measurements import (
    Acquisition,
    Effects,
    GroundTruth,
    InjectedDelay,
    InjectedFlexible,
    InjectedMisalignment,
    simulate_measurements,
)

TRUTH = GroundTruth(1.2, (0.03, -0.02, 0.07), ((4e-3, 1e-4, 0), (1e-4, 7e-3, 0), (0, 0, 9e-3)))
SIGMA = np.r_[np.full(3, 0.05), np.full(3, 0.005)]


def _problem(log, robot, mass=None):
    motion = log_motion(log, robot)
    Y = regressor_samples(motion.omega, motion.domega, motion.specific_force, np.zeros_like(motion.omega))
    ctx = Context(motion.t, motion.rate, float(motion.t[0]))
    return Regression(Y=Y, wrench=motion.wrench, rows=motion.valid, ctx=ctx, mass=mass)


@pytest.fixture(scope="module")
def motion(empty_robot):
    return sinusoid_motion(empty_robot, seed=1, duration=4.0, rate=200.0)


def _log(motion, seed=0, effects=None, **acquisition):
    return simulate_measurements(motion, TRUTH, np.random.default_rng(seed), effects,
                                 Acquisition(**acquisition))


def test_rigid_fit_is_weighted_least_squares(motion, empty_robot):
    problem = _problem(_log(motion), empty_robot)
    result = fit(problem, (), SIGMA)
    rows = problem.rows
    A = (problem.Y[rows] / SIGMA[None, :, None]).reshape(-1, 10)
    b = (problem.wrench[rows] / SIGMA).reshape(-1)
    reference = np.linalg.lstsq(A, b, rcond=None)[0]
    np.testing.assert_allclose(result.pi, reference, rtol=1e-7, atol=1e-10)
    assert np.all(np.abs(result.pi - TRUTH.parameters) < 5 * np.sqrt(np.diag(result.pi_covariance)))


def test_known_mass_is_held(motion, empty_robot):
    result = fit(_problem(_log(motion), empty_robot, mass=1.2), (), SIGMA)
    assert result.pi[0] == 1.2
    assert result.pi_covariance[0, 0] == 0.0


def test_covariance_matches_the_monte_carlo_spread(motion, empty_robot):
    estimates, predicted = [], []
    for seed in range(40):
        result = fit(_problem(_log(motion, seed), empty_robot), (), SIGMA)
        estimates.append(result.pi)
        predicted.append(np.sqrt(np.diag(result.pi_covariance)))
    ratio = np.std(estimates, axis=0, ddof=1) / np.mean(predicted, axis=0)
    # 40 draws: the sample std is within ±35 % of the true one with high probability
    assert np.all((ratio > 0.65) & (ratio < 1.35)), ratio.round(2)


def test_autocorrelation_time_of_an_ar1_process():
    rho, n = 0.8, 200000
    rng = np.random.default_rng(2)
    e = rng.standard_normal(n)
    x = np.empty(n)
    x[0] = e[0]
    for k in range(1, n):
        x[k] = rho * x[k - 1] + e[k]
    assert integrated_autocorrelation_time(x[:, None]) == pytest.approx((1 + rho) / (1 - rho), rel=0.08)
    assert integrated_autocorrelation_time(e[:, None]) == pytest.approx(1.0, abs=0.05)


@pytest.mark.parametrize("name, effects, start, expected", [
    ("delay", Effects(delay=InjectedDelay(0.006)), {"delay": np.array([0.0])}, 0.006),
    ("misalignment", Effects(misalignment=InjectedMisalignment((0.03, -0.02, 0.01))), {"misalignment": np.zeros(3)},
     np.array([0.03, -0.02, 0.01])),
    ("flexible", Effects(flexible=InjectedFlexible(6.0, 0.08)), {"flexible": np.array([np.log(5.0), np.log(0.1 / 0.9)])},
     np.array([6.0, 0.08])),
])
def test_gauss_newton_recovers_transforms_on_noise_free_logs(motion, empty_robot, name, effects, start, expected):
    log = _log(motion, effects=effects, force_std=0.0, torque_std=0.0)
    result = fit(_problem(log, empty_robot), (name,), SIGMA, start)
    parameters = result.transforms[name]
    if name == "flexible":
        parameters = np.array([np.exp(parameters[0]), 1 / (1 + np.exp(-parameters[1]))])
    # the estimator's bilinear mode against the simulator's continuous one: 1 % at 200 Hz
    np.testing.assert_allclose(parameters, expected, rtol=1e-2 if name == "flexible" else 1e-4, atol=2e-6)
    np.testing.assert_allclose(result.pi, TRUTH.parameters, rtol=2e-3, atol=1e-6)


def test_pseudo_inertia_of_point_masses_is_their_second_moment():
    """J = Σ m_i [r_i; 1][r_i; 1]ᵀ for point masses: a closed form, PSD by construction."""
    rng = np.random.default_rng(3)
    masses, points = rng.uniform(0.1, 1.0, 5), rng.normal(scale=0.1, size=(5, 3))
    mass = masses.sum()
    com = (masses[:, None] * points).sum(axis=0) / mass
    offsets = points - com
    inertia_com = sum(m * (r @ r * np.eye(3) - np.outer(r, r)) for m, r in zip(masses, offsets, strict=True))
    pi = parameters_from_physical(mass, com, inertia_com)
    homogeneous = np.hstack([points, np.ones((5, 1))])
    reference = (masses[:, None, None] * np.einsum("ij,ik->ijk", homogeneous, homogeneous)).sum(axis=0)
    np.testing.assert_allclose(pseudo_inertia(pi), reference, atol=1e-12)
    assert is_physical(pi)


def test_consistent_projection_is_physical_optimal_and_idempotent():
    pi_true = TRUTH.parameters
    rng = np.random.default_rng(4)
    F = np.diag(1.0 / np.r_[1e-3, np.full(3, 1e-3), np.full(6, 1e-4)] ** 2)
    bad = pi_true.copy()
    bad[[4, 6, 9]] = [-2e-3, 1e-2, 1e-3]  # I_xx about the origin negative: not a body
    assert not is_physical(bad)
    projected = physically_consistent(bad, F)
    assert is_physical(projected)
    value = (projected - bad) @ F @ (projected - bad)
    for _ in range(200):  # no physical body nearby is closer in the metric F
        trial = projected + rng.normal(scale=1e-4, size=10) * np.r_[1, np.full(3, 0.1), np.full(6, 0.01)]
        if is_physical(trial):
            assert (trial - bad) @ F @ (trial - bad) >= value * (1 - 1e-6)
    np.testing.assert_allclose(physically_consistent(pi_true, F), pi_true, rtol=1e-6, atol=1e-9)
    held = physically_consistent(bad, F, mass=1.2)
    assert held[0] == pytest.approx(1.2, rel=1e-9) and is_physical(held)


def test_covariance_matches_the_monte_carlo_spread_under_ar1_noise():
    """AR(1) noise (ρ = 0.7) on slow regressors: the spread of π is √κ = √((1 + ρ)/(1 − ρ)) ≈ 2.4
    times the white-noise one, and the covariance, inflated by κ, says so."""
    rho, samples, estimates, predicted = 0.7, 600, [], []
    for seed in range(40):
        e = np.random.default_rng(100 + seed).standard_normal((samples, 6)) * np.sqrt(1 - rho**2)
        noise = sps.lfilter([1.0], [1.0, -rho], e, axis=0)
        problem, _ = linear_problem(0, samples, noise=noise)
        result = fit(problem, (), problem_sigma(problem))
        estimates.append(result.pi)
        predicted.append(np.sqrt(np.diag(result.pi_covariance)))
    ratio = np.std(estimates, axis=0, ddof=1) / np.mean(predicted, axis=0)
    assert np.all((ratio > 0.65) & (ratio < 1.35)), ratio.round(2)


def problem_sigma(problem):
    return np.r_[np.full(3, 0.1), np.full(3, 0.01)]


def test_the_scale_gauge_holds_the_force_gains_geometric_mean_at_one():
    problem, _ = linear_problem(3)
    log_gains = np.array([0.05, -0.02, 0.03, 0.02, -0.01, 0.04])
    wrench = problem.wrench + (np.exp(log_gains) - 1) * (problem.wrench - 0)
    problem = dataclasses.replace(problem, wrench=wrench)
    result = fit(problem, ("scale",), problem_sigma(problem), {"scale": np.zeros(6)})
    assert abs(result.transforms["scale"][:3].sum()) < 1e-12
    np.testing.assert_allclose(result.transforms["scale"][3:], log_gains[3:] - log_gains[:3].mean(), atol=5e-3)


def test_a_gain_on_an_axis_the_motion_barely_excites_is_held_at_its_prior():
    """Axis 5's wrench is a thousandth of its noise: its gain is the prior's, ln s = 0, from a start of
    0.2 (what the screening of a noisy axis may give); the seen axes keep their gains."""
    problem, _ = linear_problem(4)
    Y = problem.Y.copy()
    Y[:, 5] *= 1e-5
    problem = dataclasses.replace(problem, Y=Y, wrench=Y @ np.linspace(-1, 1, 10)
                                  + problem_sigma(problem) * np.random.default_rng(5).standard_normal((600, 6)))
    start = np.r_[0.0, 0.0, 0.0, 0.0, 0.0, 0.2]
    result = fit(dataclasses.replace(problem, mass=None), ("scale",), problem_sigma(problem), {"scale": start})
    assert abs(result.transforms["scale"][5]) < 0.01


def test_a_gain_held_by_its_prior_reports_the_posterior_spread(motion, empty_robot):
    """A simulated log whose torque is buried in noise (50 N·m): the data barely see the torque gains,
    their prior holds them. The reported spread is the posterior's, against the closed form of a
    Gaussian prior combined with least squares, block by block (the Schur complement):
    Σ_post⁻¹ = Σ_data⁻¹ + I/σ_prior² on the gains' θ = ln s; for these nearly lone torque gains
    1/σ² ≈ 1/σ_data² + 1/σ_prior², i.e. about the prior's σ, not the data's."""
    from oed.identify.payload import effect_parameters
    from oed.model.effects import GAIN_PRIOR_STD

    log = _log(motion, seed=3, torque_std=50.0)
    problem = _problem(log, empty_robot, mass=TRUTH.mass)
    sigma = np.r_[np.full(3, 0.05), np.full(3, 50.0)]
    result = fit(problem, ("scale",), sigma, {"scale": np.zeros(6)})
    block = result.layout["scale"]
    data = result.covariance[block, block]
    reference = np.linalg.inv(np.linalg.inv(data) + np.eye(6) / GAIN_PRIOR_STD**2)
    np.testing.assert_allclose(result.posterior_covariance[block, block], reference, rtol=1e-6,
                               atol=1e-12 * np.abs(reference).max())
    data_std, posterior_std = np.sqrt(np.diag(data)), result.posterior_std("scale")
    assert np.all(data_std[3:] > 10 * GAIN_PRIOR_STD)  # the data alone do not hold the torque gains
    lone = 1.0 / np.sqrt(1.0 / data_std[3:] ** 2 + 1.0 / GAIN_PRIOR_STD**2)
    np.testing.assert_allclose(posterior_std[3:], lone, rtol=0.02)
    np.testing.assert_allclose(result.parameter_std("scale"), data_std)  # the data's, for decisions
    gains = np.exp(result.transforms["scale"])
    _, reported = effect_parameters(result, "scale")
    np.testing.assert_allclose(reported["torque"], gains[3:] * np.expm1(posterior_std[3:]), rtol=1e-9)


def test_pi_information_is_how_the_loss_grows_when_pi_alone_moves():
    """``Fit.pi_information`` (the projection's metric): moving π by Δ with the effects' fitted
    values kept (as the report predicts a projected π, :func:`oed.identify.payload.prediction_with`)
    raises the weighted loss by exactly κ Δᵀ I Δ, measured on the prediction itself; π's marginal
    covariance, which lets the effects follow, would not."""
    from oed.identify.estimate import rigid_prediction
    from oed.model.effects import apply_transforms

    sigma = np.r_[np.full(3, 0.1), np.full(3, 0.01)]
    problem, _ = linear_problem(seed=3, sigma=sigma, bias=2.0, delay_samples=0.6)
    result = fit(problem, ("bias", "delay"), sigma, {"delay": np.array([0.004])})
    assert set(result.transforms) == {"delay"}

    def loss(prediction: np.ndarray) -> float:
        return float(np.sum(((problem.wrench - prediction)[problem.rows] / sigma) ** 2))

    rng = np.random.default_rng(5)
    marginal = np.linalg.pinv(result.pi_covariance) * result.kappa
    for _ in range(5):
        delta = rng.normal(scale=0.01, size=10)
        moved = result.prediction + apply_transforms(rigid_prediction(problem, delta), result.transforms,
                                                     problem.ctx)
        growth = loss(moved) - loss(result.prediction)
        assert growth == pytest.approx(result.kappa * delta @ result.pi_information @ delta, rel=1e-6)
        assert growth >= delta @ marginal @ delta * (1 - 1e-9)  # the marginal metric never more


def test_the_projection_keeps_the_reported_prediction_closest_to_the_fit():
    """The physically consistent π of a non-physical fit (random π) with a scale effect, whose gains
    the data fix only jointly with π: the report predicts it with the effects' fitted values, and
    the projection (in π's information with the effects held) raises that prediction's loss least.
    Projected in π's marginal covariance instead, the loss grows by about a fifth more."""
    from oed.identify.diagnose import _consistent
    from oed.identify.estimate import rigid_prediction
    from oed.model.effects import apply_transforms

    sigma = np.r_[np.full(3, 0.1), np.full(3, 0.01)]
    problem, _ = linear_problem(seed=3, sigma=sigma, bias=2.0)
    result = fit(problem, ("bias", "scale"), sigma, {"scale": np.zeros(6)})
    assert not is_physical(result.pi)

    def growth(pi: np.ndarray) -> float:
        moved = result.prediction + apply_transforms(rigid_prediction(problem, pi - result.pi),
                                                     result.transforms, problem.ctx)
        return float(np.sum(((problem.wrench - moved)[problem.rows] / sigma) ** 2)) - result.loss

    projected = _consistent(result, None)
    assert projected[0] > 0 and np.linalg.eigvalsh(pseudo_inertia(projected)).min() >= -1e-9 * projected[0]
    marginal = physically_consistent(result.pi, np.linalg.pinv(result.pi_covariance), None, None, None)
    assert growth(projected) < 0.9 * growth(marginal)


def test_each_effects_slice_of_the_covariance_is_its_own_with_a_ringing_mode():
    """With a flexible mode the fit has its free-response columns (12 per mode) between the additive
    effects and the transforms' θ; each layout slice must address its own block: the mode's θ is the
    covariance's last two entries, its standard deviations theirs, and the slices tile it."""
    sigma = np.r_[np.full(3, 0.1), np.full(3, 0.01)]
    problem, _ = linear_problem(seed=3, sigma=sigma, bias=2.0)
    result = fit(problem, ("bias", "flexible"), sigma, {"flexible": np.array([np.log(2.0), np.log(0.2 / 0.8)])})
    n = len(result.covariance)
    assert result.layout["flexible"] == slice(n - 2, n)
    np.testing.assert_array_equal(result.parameter_std("flexible"),
                                  np.sqrt(np.maximum(np.diag(result.covariance)[-2:], 0.0)))
    covered = np.concatenate([np.arange(n)[s] for s in result.layout.values()])
    np.testing.assert_array_equal(np.sort(covered), np.arange(n))  # every entry once
    assert result.layout["free"].stop - result.layout["free"].start == 12

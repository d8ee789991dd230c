"""The EKF against batch weighted least squares, the Gramian, and NEES statistics."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import chi2

from oed.design.problem import DesignProblem
from oed.design.sampling import sample, sampled_gramian
from oed.identify.ekf import Ekf, output_model
from oed.model.excitation import AngularVelocitySegments
from oed.model.wrench import parameters_from_physical
from oed.simulate.measurements import body_signals, simulate_log
from oed.spec import parse_spec

MASS, COM = 1.3, np.array([0.02, -0.01, 0.06])
INERTIA_COM = np.array([[0.004, 0.0002, 0.0], [0.0002, 0.003, 0.0001], [0.0, 0.0001, 0.002]])
TRUE = parameters_from_physical(MASS, COM, INERTIA_COM)
FORCE_STD, TORQUE_STD = 0.05, 0.005

SPEC = {
    "name": "ekf", "phase": "com", "duration": 2.0,
    "excitation": {"kind": "segments", "segments": 4, "omega_max": 1.0},
    "object": {"mass": MASS, "com": COM.tolist(), "inertia": np.diag(INERTIA_COM).tolist()},
    "noise": {"force": FORCE_STD, "torque": TORQUE_STD},
    "quadrature": {"nodes": 41}, "output_rate": 200,
}


@pytest.fixture(scope="module")
def problem():
    return DesignProblem(parse_spec(SPEC, "<test>"))


@pytest.fixture(scope="module")
def trajectory(problem):
    points = AngularVelocitySegments(4, 2.0).random_coefficients(np.random.default_rng(4), 1.0)
    x = points.reshape(-1, order="F")
    return sample(problem, x, problem.spec.output_rate)


def _truth(quantity):
    return {"com": COM, "mass_com": np.r_[MASS, COM], "inertia": TRUE[4:], "full": TRUE}[quantity]


def _signals(problem, trajectory):
    omega, domega, specific_force, _ = body_signals(problem, trajectory)
    return np.hstack([omega, domega, specific_force])


@pytest.mark.parametrize("quantity", ["com", "inertia", "full"])
def test_linear_ekf_equals_batch_weighted_least_squares(problem, trajectory, quantity):
    log = simulate_log(problem, trajectory, TRUE, np.random.default_rng(1))
    model = output_model(quantity, MASS, COM, FORCE_STD, TORQUE_STD)
    signals = _signals(problem, trajectory)
    n = model.n_state
    theta0 = _truth(quantity) + 0.1
    P0 = np.eye(n) * 0.5
    run = Ekf(model).run(log.t, signals, log.wrench, theta0, P0)
    # Batch WLS with the same prior: y - h(0) = H θ (h is affine in θ).
    rows = list(model.rows)
    weights = 1.0 / model.noise_std**2
    information, vector = np.linalg.inv(P0), np.linalg.inv(P0) @ theta0
    for u, w in zip(signals, log.wrench, strict=True):
        offset = np.asarray(model.h(np.zeros(n), u)).reshape(-1)
        H = np.column_stack([np.asarray(model.h(e, u)).reshape(-1) - offset for e in np.eye(n)])
        information += H.T @ (weights[:, None] * H)
        vector += H.T @ (weights * (w[rows] - offset))
    expected = np.linalg.solve(information, vector)
    np.testing.assert_allclose(run.theta[-1], expected, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(np.linalg.inv(run.P[-1]), information, rtol=1e-8,
                               atol=1e-8 * np.abs(information).max())


def test_final_information_is_the_gramian_times_the_rate(problem, trajectory):
    """P(T)⁻¹ − P0⁻¹ = Σ_k H_kᵀ R⁻¹ H_k ≈ f_s ∫ Hᵀ R⁻¹ H dt (the whitened Gramian)."""
    log = simulate_log(problem, trajectory, TRUE, np.random.default_rng(2))
    model = output_model("com", MASS, COM, FORCE_STD, TORQUE_STD)
    P0 = np.eye(3) * 1e3
    run = Ekf(model).run(log.t, _signals(problem, trajectory), log.wrench, np.zeros(3), P0)
    information = np.linalg.inv(run.P[-1]) - np.linalg.inv(P0)
    expected = sampled_gramian(problem, trajectory) * problem.spec.output_rate
    np.testing.assert_allclose(information, expected, rtol=2e-2, atol=2e-2 * np.abs(expected).max())


@pytest.mark.parametrize("quantity", ["com", "mass_com"])
def test_nees_stays_in_its_chi_square_band(problem, trajectory, quantity):
    """Over a Monte Carlo of runs, the summed final NEES is χ²(M n) distributed (99 % band)."""
    model = output_model(quantity, MASS, COM, FORCE_STD, TORQUE_STD)
    ekf = Ekf(model)
    signals = _signals(problem, trajectory)
    n, runs = model.n_state, 40
    truth = _truth(quantity)
    P0 = np.eye(n) * 0.01**2
    rng = np.random.default_rng(5)
    total = 0.0
    for _ in range(runs):
        theta0 = truth + rng.multivariate_normal(np.zeros(n), P0)
        log = simulate_log(problem, trajectory, TRUE, rng)
        total += ekf.run(log.t, signals, log.wrench, theta0, P0).nees(truth)[-1]
    low, high = chi2.ppf([0.005, 0.995], runs * n)
    assert low <= total <= high, (low, total, high)


def test_mass_and_com_converge(problem, trajectory):
    model = output_model("mass_com", MASS, COM, FORCE_STD, TORQUE_STD)
    log = simulate_log(problem, trajectory, TRUE, np.random.default_rng(9))
    run = Ekf(model).run(log.t, _signals(problem, trajectory), log.wrench,
                         np.r_[1.0, 0.0, 0.0, 0.0], np.diag([1.0, 0.01, 0.01, 0.01]))
    error = run.theta[-1] - np.r_[MASS, COM]
    sigma = np.sqrt(np.diag(run.P[-1]))
    assert np.all(np.abs(error) < 4 * sigma), (error, sigma)
    assert sigma[0] < 0.01 and np.all(sigma[1:] < 0.005)


def test_process_noise_keeps_the_covariance_larger(problem, trajectory):
    """A random-walk state never ends more certain than a constant one (Loewner order), and
    with no measurements P grows by exactly Q·T."""
    log = simulate_log(problem, trajectory, TRUE, np.random.default_rng(3))
    model = output_model("com", MASS, COM, FORCE_STD, TORQUE_STD)
    signals = _signals(problem, trajectory)
    P0 = np.eye(3) * 1e-2
    constant = Ekf(model).run(log.t, signals, log.wrench, COM, P0)
    drifting = Ekf(model, process_noise=np.full(3, 1e-6)).run(log.t, signals, log.wrench, COM, P0)
    assert np.linalg.eigvalsh(drifting.P[-1] - constant.P[-1]).min() > 0
    blind = output_model("com", MASS, COM, 1e150, 1e150)  # measurements carry no information
    run = Ekf(blind, process_noise=np.full(3, 1e-6)).run(log.t, signals, log.wrench, COM, P0)
    np.testing.assert_allclose(run.P[-1], P0 + np.eye(3) * 1e-6 * (log.t[-1] - log.t[0]), rtol=1e-9, atol=1e-15)

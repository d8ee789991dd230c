"""oed.model.gramian against exact integrals, numpy sums of closed-form regressors and closed-form Gramians."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from oed.model.excitation import AngularVelocitySegments
from oed.model.gramian import InformationTerm, criteria, noise_whitening, quadrature
from oed.model.wrench import regressor_samples
from oed.spec.enums import Phase, QuadratureRule

try:
    from hypothesis import given, settings
    from hypothesis import strategies as st
    from hypothesis.extra import numpy as hnp
except ImportError:  # pragma: no cover - hypothesis is an optional test dependency
    given = None

FORCE_STD, TORQUE_STD = 0.05, 0.005
MASS = 1.3

# --- quadrature ---------------------------------------------------------------------------------

RULE_CASES = [
    (QuadratureRule.TRAPEZOID, 11, 1), (QuadratureRule.TRAPEZOID, 101, 1),
    (QuadratureRule.SIMPSON, 3, 1), (QuadratureRule.SIMPSON, 41, 1),
    (QuadratureRule.GAUSS_LEGENDRE, 3, 1), (QuadratureRule.GAUSS_LEGENDRE, 12, 3),
    (QuadratureRule.GAUSS_LEGENDRE, 20, 5), (QuadratureRule.GAUSS_LEGENDRE, 10, 2),
]


def _exact_degree(rule: QuadratureRule, order: int) -> int:
    return {QuadratureRule.TRAPEZOID: 1, QuadratureRule.SIMPSON: 3}.get(rule, 2 * order - 1)


def _monomial_integral(degree: int, duration: float) -> float:
    return duration ** (degree + 1) / (degree + 1)


@pytest.mark.parametrize(("rule", "nodes", "order"), RULE_CASES)
@pytest.mark.parametrize("duration", [1.0, 7.5])
def test_weights_sum_to_duration(rule, nodes, order, duration):
    t, w = quadrature(rule, nodes, duration, order)
    assert t.shape == w.shape == (nodes,)
    assert np.sum(w) == pytest.approx(duration, rel=1e-13)
    assert np.all(w > 0)
    assert np.all(np.diff(t) > 0) and t[0] >= 0 and t[-1] <= duration


def test_rule_nodes():
    t, w = quadrature(QuadratureRule.TRAPEZOID, 5, 2.0)
    np.testing.assert_allclose(t, [0, 0.5, 1, 1.5, 2])
    np.testing.assert_allclose(w, [0.25, 0.5, 0.5, 0.5, 0.25])
    t, w = quadrature(QuadratureRule.SIMPSON, 5, 2.0)
    np.testing.assert_allclose(t, [0, 0.5, 1, 1.5, 2])
    np.testing.assert_allclose(w, np.array([1, 4, 2, 4, 1]) * 0.5 / 3)
    # two-point Gauss on each of two intervals of [0, 2]: centres ± h/(2√3)
    t, w = quadrature(QuadratureRule.GAUSS_LEGENDRE, 4, 2.0, order=2)
    offset = 0.5 / np.sqrt(3)
    np.testing.assert_allclose(t, [0.5 - offset, 0.5 + offset, 1.5 - offset, 1.5 + offset])
    np.testing.assert_allclose(w, [0.5] * 4)
    with pytest.raises(ValueError, match="odd"):
        quadrature(QuadratureRule.SIMPSON, 4, 1.0)


@pytest.mark.parametrize(("rule", "nodes", "order"), RULE_CASES)
def test_rules_are_exact_for_polynomials_up_to_their_degree(rule, nodes, order):
    duration = 2.7
    t, w = quadrature(rule, nodes, duration, order)
    degree = _exact_degree(rule, order)
    rng = np.random.default_rng(degree + nodes)
    coefficients = rng.normal(size=degree + 1)
    value = np.polynomial.polynomial.polyval(t, coefficients) @ w
    exact = sum(c * _monomial_integral(k, duration) for k, c in enumerate(coefficients))
    assert value == pytest.approx(exact, rel=1e-12, abs=1e-12)
    # and not one degree more (the degree claimed is the rule's true degree)
    one_more = t ** (degree + 1) @ w
    assert abs(one_more - _monomial_integral(degree + 1, duration)) > 1e-13 * _monomial_integral(
        degree + 1, duration)


def test_trapezoid_error_on_a_parabola_is_the_closed_form():
    """∫₀ᵀ t² by the trapezoid rule overestimates by T h² / 6."""
    duration, nodes = 3.0, 31
    t, w = quadrature(QuadratureRule.TRAPEZOID, nodes, duration)
    h = duration / (nodes - 1)
    assert t**2 @ w - duration**3 / 3 == pytest.approx(duration * h**2 / 6, rel=1e-9)


@pytest.mark.parametrize(("rule", "order", "rate"), [
    (QuadratureRule.TRAPEZOID, 1, 2), (QuadratureRule.SIMPSON, 1, 4),
    (QuadratureRule.GAUSS_LEGENDRE, 1, 2), (QuadratureRule.GAUSS_LEGENDRE, 2, 4),
    (QuadratureRule.GAUSS_LEGENDRE, 3, 6),
])
def test_rules_converge_for_sin_squared(rule, order, rate):
    duration = 2.3  # not a multiple of π, so the trapezoid rule gets no periodic super-convergence

    def error(intervals: int) -> float:
        nodes = intervals * order if rule is QuadratureRule.GAUSS_LEGENDRE else intervals + 1
        t, w = quadrature(rule, nodes, duration, order)
        exact = duration / 2 - np.sin(2 * duration) / 4
        return abs(np.sin(t) ** 2 @ w - exact)

    coarse, fine = error(8), error(16)
    assert fine < coarse
    assert 2**rate * 0.7 < coarse / fine < 2**rate * 1.4
    assert error(64) < 1e-3


# --- the information term against numpy sums ---------------------------------------------------


@cache
def _term(phase: Phase, mass: float = MASS) -> InformationTerm:
    return InformationTerm.build(phase, noise_whitening(phase, FORCE_STD, TORQUE_STD), mass)


def _whitening(phase: Phase) -> np.ndarray:
    """diag R⁻¹ written out: forces then torques."""
    force, torque = np.full(3, 1 / FORCE_STD**2), np.full(3, 1 / TORQUE_STD**2)
    return {Phase.COM: force, Phase.INERTIA: torque, Phase.FULL: np.r_[force, torque]}[phase]


def _skew(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


#: The six inertia components [Ixx, Ixy, Iyy, Ixz, Iyz, Izz] as unit symmetric matrices.
_UNIT_INERTIAS = []
for _i, _j in [(0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2)]:
    _unit = np.zeros((3, 3))
    _unit[_i, _j] = _unit[_j, _i] = 1.0
    _UNIT_INERTIAS.append(_unit)


def _inertia_map(w) -> np.ndarray:
    """L(w) (3, 6) with I w = L(w) vech-like(I), built column by column from the definition."""
    return np.column_stack([unit @ w for unit in _UNIT_INERTIAS])


def _h_com(omega, domega, mass) -> np.ndarray:
    return mass * (_skew(domega) + _skew(omega) @ _skew(omega))


def _h_inertia(omega, domega) -> np.ndarray:
    return _inertia_map(domega) + _skew(omega) @ _inertia_map(omega)


def _reference_gramian(phase: Phase, omega, domega, acc, gravity, weights, mass=MASS) -> np.ndarray:
    """Σ_k w_k H_kᵀ diag(R⁻¹) H_k with numpy (inputs (3, N))."""
    n = phase.n_parameters
    G = np.zeros((n, n))
    if phase is Phase.FULL:
        H_all = regressor_samples(omega.T, domega.T, acc.T, gravity.T)
    for k, weight in enumerate(weights):
        if phase is Phase.COM:
            H = _h_com(omega[:, k], domega[:, k], mass)
        elif phase is Phase.INERTIA:
            H = _h_inertia(omega[:, k], domega[:, k])
        else:
            H = H_all[k]
        G += weight * H.T @ np.diag(_whitening(phase)) @ H
    return G


def _gramian(phase: Phase, omega, domega, acc, gravity, weights, mass=MASS) -> np.ndarray:
    return np.asarray(_term(phase, mass).gramian(omega, domega, acc, gravity, weights), dtype=float)


def _random_samples(rng, n: int):
    omega = rng.uniform(-2, 2, (3, n))
    domega = rng.uniform(-3, 3, (3, n))
    acc = rng.uniform(-4, 4, (3, n))
    gravity = np.tile(Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()
                      @ [0.0, 0.0, -9.81], (n, 1)).T
    return omega, domega, acc, gravity


def test_closed_form_blocks_are_the_newton_euler_terms():
    """The test's own H_c and H_i reproduce the force and torque terms with cross products."""
    rng = np.random.default_rng(0)
    omega, domega, c = rng.normal(size=(3, 3))
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    inertia = q @ np.diag([1.0, 2.0, 2.5]) @ q.T
    theta = inertia[[0, 0, 1, 0, 1, 2], [0, 1, 1, 2, 2, 2]]  # [Ixx, Ixy, Iyy, Ixz, Iyz, Izz]
    np.testing.assert_allclose(_h_com(omega, domega, MASS) @ c,
                               MASS * (np.cross(domega, c) + np.cross(omega, np.cross(omega, c))))
    np.testing.assert_allclose(_h_inertia(omega, domega) @ theta,
                               inertia @ domega + np.cross(omega, inertia @ omega))


def test_noise_whitening():
    for phase in Phase:
        np.testing.assert_allclose(noise_whitening(phase, FORCE_STD, TORQUE_STD), _whitening(phase),
                                   rtol=1e-15)


@pytest.mark.parametrize("phase", list(Phase))
def test_gramian_matches_numpy_sum(phase):
    rng = np.random.default_rng(1)
    n = 17
    omega, domega, acc, gravity = _random_samples(rng, n)
    weights = rng.uniform(0.01, 0.3, n)
    G = _gramian(phase, omega, domega, acc, gravity, weights)
    assert G.shape == (phase.n_parameters, phase.n_parameters)
    expected = _reference_gramian(phase, omega, domega, acc, gravity, weights)
    np.testing.assert_allclose(G, expected, rtol=1e-12, atol=1e-12 * np.max(np.abs(expected)))


@pytest.mark.parametrize("phase", list(Phase))
def test_gramian_on_a_quadrature_of_a_segment_trajectory(phase):
    """A real use: nodes and weights of a rule, ω and ω̇ from the segment basis."""
    rng = np.random.default_rng(2)
    seg = AngularVelocitySegments(6, 4.0)
    t, w = quadrature(QuadratureRule.SIMPSON, 61, 4.0)
    points = seg.random_coefficients(rng, 1.0)
    omega, domega = (seg.basis(t, order) @ points for order in (0, 1))
    acc = rng.normal(size=(t.size, 3))
    gravity = np.tile([0.0, 0.0, -9.81], (t.size, 1))
    G = _gramian(phase, omega.T, domega.T, acc.T, gravity.T, w)
    expected = _reference_gramian(phase, omega.T, domega.T, acc.T, gravity.T, w)
    np.testing.assert_allclose(G, expected, rtol=1e-12, atol=1e-12 * np.max(np.abs(expected)))


def test_com_gramian_scales_with_mass_squared_and_inverse_variance():
    rng = np.random.default_rng(3)
    omega, domega, acc, gravity = _random_samples(rng, 9)
    weights = np.full(9, 0.1)
    G1 = _gramian(Phase.COM, omega, domega, acc, gravity, weights, mass=1.0)
    G2 = _gramian(Phase.COM, omega, domega, acc, gravity, weights, mass=2.0)
    np.testing.assert_allclose(G2, 4 * G1, rtol=1e-13)
    noisy = InformationTerm.build(Phase.COM, noise_whitening(Phase.COM, 2 * FORCE_STD, TORQUE_STD), 1.0)
    G3 = np.asarray(noisy.gramian(omega, domega, acc, gravity, weights), dtype=float)
    np.testing.assert_allclose(G3, G1 / 4, rtol=1e-13)


def _assert_symmetric_psd(G: np.ndarray) -> None:
    np.testing.assert_array_equal(G, G.T)
    eigenvalues = np.linalg.eigvalsh(G)
    assert eigenvalues[0] >= -1e-10 * max(1.0, eigenvalues[-1])


if given is not None:
    _finite = st.floats(-5, 5, allow_nan=False, allow_infinity=False)

    @st.composite
    def _samples(draw):
        n = draw(st.integers(1, 8))
        arrays = [draw(hnp.arrays(np.float64, (3, n), elements=_finite)) for _ in range(4)]
        weights = draw(hnp.arrays(np.float64, (n,), elements=st.floats(0, 2, allow_nan=False)))
        return (*arrays, weights)

    @pytest.mark.parametrize("phase", list(Phase))
    @settings(max_examples=25, deadline=None, database=None)
    @given(samples=_samples())
    def test_gramian_is_symmetric_psd(phase, samples):
        omega, domega, acc, gravity, weights = samples
        G = _gramian(phase, omega, domega, acc, gravity, weights)
        _assert_symmetric_psd(G)
        expected = _reference_gramian(phase, omega, domega, acc, gravity, weights)
        np.testing.assert_allclose(G, expected, rtol=1e-10, atol=1e-10 * max(1.0, np.max(np.abs(expected))))


@pytest.mark.parametrize("phase", list(Phase))
def test_gramian_is_symmetric_psd_seeded(phase):
    """The same property on seeded samples (runs without hypothesis too)."""
    rng = np.random.default_rng(4)
    for _ in range(10):
        n = int(rng.integers(1, 10))
        omega, domega, acc, gravity = _random_samples(rng, n)
        _assert_symmetric_psd(_gramian(phase, omega, domega, acc, gravity, rng.uniform(0, 1, n)))


@pytest.mark.parametrize("phase", list(Phase))
def test_lambda_min_never_decreases_when_samples_are_added(phase):
    rng = np.random.default_rng(5)
    n = 30
    omega, domega, acc, gravity = _random_samples(rng, n)
    weights = rng.uniform(0.05, 0.5, n)
    previous = -np.inf
    history = []
    for k in range(1, n + 1):
        G = _gramian(phase, omega[:, :k], domega[:, :k], acc[:, :k], gravity[:, :k], weights[:k])
        lam = np.linalg.eigvalsh(G)[0]
        assert lam >= previous - 1e-9 * max(1.0, abs(previous)), k
        previous = lam
        history.append(lam)
    # the design does become informative: the last λ_min is clearly positive
    assert history[-1] > 1e-3 * np.linalg.eigvalsh(G)[-1]
    # a node of zero weight changes nothing
    extra = [np.c_[x, rng.normal(size=(3, 1))] for x in (omega, domega, acc, gravity)]
    G_zero = _gramian(phase, *extra, np.r_[weights, 0.0])
    np.testing.assert_allclose(G_zero, G, rtol=1e-13, atol=1e-13 * np.max(np.abs(G)))


# --- criteria -----------------------------------------------------------------------------------


def _with_eigenvalues(eigenvalues, seed: int = 0) -> np.ndarray:
    q = Rotation.random(random_state=seed).as_matrix() if len(eigenvalues) == 3 else np.linalg.qr(
        np.random.default_rng(seed).normal(size=(len(eigenvalues),) * 2))[0]
    return q @ np.diag(eigenvalues) @ q.T


@pytest.mark.parametrize("eigenvalues", [[0.5, 2.0, 3.0], [1e-3, 4.0, 4.0, 10.0, 7.0, 0.2], [5.0, 5.0, 5.0]])
def test_criteria_of_a_positive_definite_gramian(eigenvalues):
    G = _with_eigenvalues(eigenvalues, seed=len(eigenvalues))
    result = criteria(G)
    expected = np.sort(eigenvalues)
    np.testing.assert_allclose(result["eigenvalues"], expected, rtol=0, atol=1e-13 * expected[-1])
    assert result["lambda_min"] == pytest.approx(expected[0], rel=1e-10)
    assert result["log_det"] == pytest.approx(np.sum(np.log(eigenvalues)), rel=1e-12, abs=1e-12)
    assert result["log_det"] == pytest.approx(np.linalg.slogdet(G)[1], rel=1e-10, abs=1e-10)
    assert result["trace_inverse"] == pytest.approx(np.trace(np.linalg.inv(G)), rel=1e-10)
    assert result["trace_inverse"] == pytest.approx(np.sum(1 / np.asarray(eigenvalues)), rel=1e-10)
    assert result["condition_number"] == pytest.approx(max(eigenvalues) / min(eigenvalues), rel=1e-10)
    assert result["condition_number"] == pytest.approx(np.linalg.cond(G), rel=1e-8)
    assert all(isinstance(result[k], float) for k in ("lambda_min", "log_det", "trace_inverse",
                                                     "condition_number"))


def test_criteria_eigenvalues_are_ascending():
    result = criteria(np.diag([3.0, 1.0, 2.0]))
    assert result["eigenvalues"] == [1.0, 2.0, 3.0]
    assert result["lambda_min"] == 1.0


def test_criteria_symmetrises_its_input():
    G = np.array([[2.0, 1.0], [0.0, 2.0]])  # symmetric part [[2, .5], [.5, 2]]: eigenvalues 1.5, 2.5
    np.testing.assert_allclose(criteria(G)["eigenvalues"], [1.5, 2.5], rtol=1e-14)


@pytest.mark.parametrize("G", [np.diag([0.0, 1.0, 2.0]), np.zeros((3, 3)),
                               np.array([[1.0, 1.0], [1.0, 1.0]])])
def test_criteria_of_a_singular_gramian(G):
    result = criteria(G)
    assert result["lambda_min"] == pytest.approx(0.0, abs=1e-15)
    assert result["log_det"] == -np.inf
    assert result["trace_inverse"] == np.inf
    assert result["condition_number"] == np.inf


def _tilted_rotation_gramian() -> np.ndarray:
    """COM Gramian of a constant 1 rad/s rotation about (1, 2, 2)/3, m = 1 kg, T = 2 s: rank 2."""
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    t, w = quadrature(QuadratureRule.TRAPEZOID, 21, 2.0)
    omega = np.tile(axis[:, None], (1, t.size))
    zeros = np.zeros_like(omega)
    return _gramian(Phase.COM, omega, zeros, zeros, zeros, w, mass=1.0)


def test_tilted_rotation_gramian_closed_form():
    """c along the rotation axis is unobservable: G = m² |ω|⁴ T / σ² (I - n nᵀ)."""
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    G = _tilted_rotation_gramian()
    expected = 1.0 * 2.0 / FORCE_STD**2 * (np.eye(3) - np.outer(axis, axis))
    np.testing.assert_allclose(G, expected, rtol=1e-12, atol=1e-10)
    np.testing.assert_allclose(G @ axis, 0.0, atol=1e-10)
    result = criteria(G)
    assert result["lambda_min"] == pytest.approx(0.0, abs=1e-12 * result["eigenvalues"][-1])
    np.testing.assert_allclose(result["eigenvalues"][1:], [800.0, 800.0], rtol=1e-12)


def test_criteria_of_a_numerically_singular_gramian():
    result = criteria(_tilted_rotation_gramian())
    assert result["log_det"] == -np.inf
    assert result["trace_inverse"] == np.inf
    assert result["condition_number"] == np.inf


# --- closed-form Gramians -----------------------------------------------------------------------


def test_static_object_gives_a_zero_com_gramian():
    """Without rotation the force is m (a - g) whatever c is: the COM is unobservable."""
    rng = np.random.default_rng(6)
    t, w = quadrature(QuadratureRule.TRAPEZOID, 25, 5.0)
    zeros = np.zeros((3, t.size))
    acc, gravity = rng.normal(size=(3, t.size)), np.tile([[0.0], [0.0], [-9.81]], (1, t.size))
    np.testing.assert_array_equal(_gramian(Phase.COM, zeros, zeros, acc, gravity, w), 0.0)
    np.testing.assert_array_equal(_gramian(Phase.INERTIA, zeros, zeros, acc, gravity, w), 0.0)
    assert criteria(_gramian(Phase.COM, zeros, zeros, acc, gravity, w))["lambda_min"] == 0.0


@pytest.mark.parametrize("rule", list(QuadratureRule))
@pytest.mark.parametrize(("axis", "rate", "duration"), [(2, 0.7, 4.0), (2, 1.5, 10.0), (0, 1.2, 3.0),
                                                        (1, 0.4, 6.0)])
def test_constant_rotation_com_gramian_closed_form(rule, axis, rate, duration):
    """ω = rate e_axis: H = m S(ω)² = -m rate² (I - e eᵀ), so G = m² rate⁴ T / σ² (I - e eᵀ)."""
    t, w = quadrature(rule, 21, duration, order=3)  # gauss-legendre: 7 intervals of 3 points
    omega = np.zeros((3, t.size))
    omega[axis] = rate
    zeros = np.zeros_like(omega)
    G = _gramian(Phase.COM, omega, zeros, zeros, zeros, w)
    value = MASS**2 * rate**4 * duration / FORCE_STD**2
    others = [i for i in range(3) if i != axis]
    assert G[axis, axis] == pytest.approx(0.0, abs=1e-12 * value)  # c along the axis is unobservable
    for i in others:
        assert G[i, i] == pytest.approx(value, rel=1e-12)
    expected = value * (np.eye(3) - np.outer(np.eye(3)[axis], np.eye(3)[axis]))
    np.testing.assert_allclose(G, expected, rtol=1e-12, atol=1e-12 * value)
    assert criteria(G)["lambda_min"] == pytest.approx(0.0, abs=1e-12 * value)


def test_constant_rotation_about_z_paper_values():
    """The paper's setting: m = 1 kg, σ_f = 0.05 N, T = 10 s, ω = 1 rad/s about z → G_xx = 4000."""
    term = InformationTerm.build(Phase.COM, noise_whitening(Phase.COM, 0.05, 0.005), 1.0)
    t, w = quadrature(QuadratureRule.TRAPEZOID, 201, 10.0)
    omega = np.tile([[0.0], [0.0], [1.0]], (1, t.size))
    zeros = np.zeros_like(omega)
    G = np.asarray(term.gramian(omega, zeros, zeros, zeros, w), dtype=float)
    assert G[0, 0] == pytest.approx(1.0**2 * 1.0**4 * 10.0 / 0.05**2, rel=1e-12)
    assert G[0, 0] == pytest.approx(4000.0, rel=1e-12)
    assert G[2, 2] == 0.0


def test_pure_angular_acceleration_com_gramian_closed_form():
    """ω = 0, ω̇ = α e_z: H = m S(ω̇), Hᵀ H = m² α² (I - e_z e_zᵀ)."""
    alpha, duration = 2.5, 3.0
    t, w = quadrature(QuadratureRule.SIMPSON, 11, duration)
    domega = np.tile([[0.0], [0.0], [alpha]], (1, t.size))
    zeros = np.zeros_like(domega)
    G = _gramian(Phase.COM, zeros, domega, zeros, zeros, w)
    value = MASS**2 * alpha**2 * duration / FORCE_STD**2
    np.testing.assert_allclose(G, np.diag([value, value, 0.0]), rtol=1e-12, atol=1e-12 * value)

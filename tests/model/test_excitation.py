"""oed.model.excitation against finite differences, closed forms and scipy's rotations."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from oed.model.excitation import AngularVelocitySegments, BSplineJoints, FourierJoints
from oed.model.rotations import exp_so3, integrate_orientation

STEP = 1e-5  # s, central finite-difference step


def _central_difference(basis, t: np.ndarray, order: int) -> np.ndarray:
    """d/dt of the ``order``-th derivative basis, by a central difference (N, n_basis)."""
    return (basis(t + STEP, order) - basis(t - STEP, order)) / (2 * STEP)


def _assert_relative(actual, expected, rtol: float) -> None:
    """Entry-wise close, relative to the largest magnitude of the reference."""
    scale = max(float(np.max(np.abs(expected))), 1e-300)
    np.testing.assert_allclose(actual, expected, rtol=rtol, atol=rtol * scale)


def _skew(v) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


# --- FourierJoints ------------------------------------------------------------------------------

FOURIER_CASES = [(7, 5, 10.0), (2, 2, 1.5), (3, 8, 4.0)]  # (joints, harmonics, duration s)


def _fourier_closed_form(coefficients: np.ndarray, harmonics: int, duration: float, t: np.ndarray):
    """q(t) (N, n_joints) written out: q_c + Σ a_l sin(l ω t) + b_l (1 - cos(l ω t)), a_1, b_1 eliminated."""
    wf = 2 * np.pi / duration
    half = harmonics - 1
    qc, a_rest, b_rest = coefficients[0], coefficients[1:1 + half], coefficients[1 + half:]
    ls = np.arange(2, harmonics + 1)
    a = np.vstack([-(ls[:, None] * a_rest).sum(axis=0), a_rest])  # a_1 = -Σ l a_l
    b = np.vstack([-(ls[:, None] ** 2 * b_rest).sum(axis=0), b_rest])  # b_1 = -Σ l² b_l
    q = np.tile(qc, (t.size, 1))
    for index, harmonic in enumerate(range(1, harmonics + 1)):
        q += np.outer(np.sin(harmonic * wf * t), a[index]) + np.outer(1 - np.cos(harmonic * wf * t), b[index])
    return q


@pytest.mark.parametrize(("joints", "harmonics", "duration"), FOURIER_CASES)
def test_fourier_shape(joints, harmonics, duration):
    fourier = FourierJoints(joints, harmonics, duration)
    assert fourier.n_basis == 2 * harmonics - 1
    assert fourier.base_frequency == pytest.approx(2 * np.pi / duration, rel=1e-15)
    assert fourier.basis(np.linspace(0, duration, 11), 2).shape == (11, 2 * harmonics - 1)


@pytest.mark.parametrize(("joints", "harmonics", "duration"), FOURIER_CASES)
def test_fourier_position_matches_closed_form(joints, harmonics, duration):
    rng = np.random.default_rng(1)
    fourier = FourierJoints(joints, harmonics, duration)
    coefficients = rng.normal(size=(fourier.n_basis, joints))
    t = rng.uniform(-duration, 2 * duration, 200)
    _assert_relative(fourier.basis(t) @ coefficients,
                     _fourier_closed_form(coefficients, harmonics, duration, t), 1e-12)


@pytest.mark.parametrize(("joints", "harmonics", "duration"), FOURIER_CASES)
@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_fourier_derivatives_match_finite_differences(joints, harmonics, duration, order):
    rng = np.random.default_rng(10 * order + harmonics)
    fourier = FourierJoints(joints, harmonics, duration)
    coefficients = rng.normal(size=(fourier.n_basis, joints))
    t = rng.uniform(0, duration, 300)
    analytic = fourier.basis(t, order) @ coefficients
    numeric = _central_difference(fourier.basis, t, order - 1) @ coefficients
    _assert_relative(analytic, numeric, 1e-6)
    # and the basis itself, column by column
    _assert_relative(fourier.basis(t, order), _central_difference(fourier.basis, t, order - 1), 1e-6)


@pytest.mark.parametrize(("joints", "harmonics", "duration"), FOURIER_CASES)
def test_fourier_velocity_of_closed_form(joints, harmonics, duration):
    """The first derivative against a finite difference of the written-out series."""
    rng = np.random.default_rng(3)
    fourier = FourierJoints(joints, harmonics, duration)
    coefficients = rng.normal(size=(fourier.n_basis, joints))
    t = rng.uniform(0, duration, 100)
    numeric = (_fourier_closed_form(coefficients, harmonics, duration, t + STEP)
               - _fourier_closed_form(coefficients, harmonics, duration, t - STEP)) / (2 * STEP)
    _assert_relative(fourier.basis(t, 1) @ coefficients, numeric, 1e-6)


@pytest.mark.parametrize(("joints", "harmonics", "duration"), FOURIER_CASES)
def test_fourier_is_rest_to_rest(joints, harmonics, duration):
    rng = np.random.default_rng(4)
    fourier = FourierJoints(joints, harmonics, duration)
    for _ in range(5):
        coefficients = rng.normal(size=(fourier.n_basis, joints))
        ends = np.array([0.0, duration])
        q, dq, ddq = (fourier.basis(ends, order) @ coefficients for order in range(3))
        np.testing.assert_allclose(q, np.tile(coefficients[0], (2, 1)), rtol=0, atol=1e-12)
        np.testing.assert_allclose(dq, 0.0, atol=1e-12)
        np.testing.assert_allclose(ddq, 0.0, atol=1e-10)
        # the motion is not trivially zero in between
        assert np.max(np.abs(fourier.basis(np.linspace(0, duration, 50), 1) @ coefficients)) > 1e-2


def test_fourier_jerk_is_not_zero_at_the_ends():
    """Only position, velocity and acceleration are pinned; a jerk of 0 would mean a degenerate basis."""
    fourier = FourierJoints(1, 3, 2.0)
    jerk = fourier.basis(np.array([0.0]), 3)[0]
    wf = np.pi
    # d³/dt³ [sin(l ω t) - l sin(ω t)] at 0 = -(l ω)³ + l ω³; cos terms: (1-cos)''' at 0 = 0
    np.testing.assert_allclose(jerk, [0.0, -(2 * wf) ** 3 + 2 * wf**3, -(3 * wf) ** 3 + 3 * wf**3, 0.0, 0.0],
                               atol=1e-9)


def test_fourier_random_direction():
    fourier = FourierJoints(7, 5, 10.0)
    direction = fourier.random_direction(np.random.default_rng(0))
    assert direction.shape == (fourier.n_basis, 7)
    np.testing.assert_array_equal(direction[0], 0.0)  # no offset
    bound = np.tile(1.0 / np.arange(2, 6) ** 2, 2)[:, None]
    assert np.all(np.abs(direction[1:]) <= bound) and np.any(np.abs(direction[1:]) > 0.5 * bound)


# --- AngularVelocitySegments --------------------------------------------------------------------

SEGMENT_CASES = [(20, 10.0, False), (5, 2.0, True), (1, 3.0, False), (3, 1.0, True)]


def _knots(segments: int, duration: float) -> np.ndarray:
    return np.arange(segments + 1) * duration / segments


def _control_points(seg: AngularVelocitySegments, coefficients: np.ndarray) -> np.ndarray:
    """All K+1 control points (K+1, 3), with the pinned zeros of rest_to_rest."""
    if seg.rest_to_rest:
        zero = np.zeros((1, coefficients.shape[1]))
        return np.vstack([zero, coefficients, zero])
    return coefficients


def _away_from_knots(rng, segments: int, duration: float, n: int) -> np.ndarray:
    """Random times at least 10 FD steps from every knot."""
    h = duration / segments
    s = rng.uniform(10 * STEP / h, 1 - 10 * STEP / h, n)
    return (rng.integers(0, segments, n) + s) * h


@pytest.mark.parametrize(("segments", "duration", "rest"), SEGMENT_CASES)
def test_segments_shape(segments, duration, rest):
    seg = AngularVelocitySegments(segments, duration, rest)
    assert seg.n_basis == segments + 1 - (2 if rest else 0)
    assert seg.basis(np.linspace(0, duration, 7), 1).shape == (7, seg.n_basis)
    with pytest.raises(ValueError, match="no continuous derivative"):
        seg.basis(np.array([0.1]), 3)


@pytest.mark.parametrize(("segments", "duration", "rest"), SEGMENT_CASES)
@pytest.mark.parametrize("order", [1, 2])
def test_segments_derivatives_match_finite_differences(segments, duration, rest, order):
    rng = np.random.default_rng(order + 7 * segments)
    seg = AngularVelocitySegments(segments, duration, rest)
    coefficients = rng.uniform(-1, 1, (seg.n_basis, 3))
    t = _away_from_knots(rng, segments, duration, 300)
    analytic = seg.basis(t, order) @ coefficients
    numeric = _central_difference(seg.basis, t, order - 1) @ coefficients
    _assert_relative(analytic, numeric, 1e-6)
    _assert_relative(seg.basis(t, order), _central_difference(seg.basis, t, order - 1), 1e-6)


@pytest.mark.parametrize(("segments", "duration", "rest"), [c for c in SEGMENT_CASES if c[0] > 1])
def test_segments_velocity_matches_finite_differences_across_knots(segments, duration, rest):
    """ω is C¹, so the central difference of ω agrees with ω̇ at the knots too."""
    rng = np.random.default_rng(5)
    seg = AngularVelocitySegments(segments, duration, rest)
    coefficients = rng.uniform(-1, 1, (seg.n_basis, 3))
    t = _knots(segments, duration)[1:-1]
    numeric = _central_difference(seg.basis, t, 0) @ coefficients
    # ω̈ jumps at a knot by at most 2 (π/h)² for points in ±1: the difference is then off by ≤ jump·step/4
    h = duration / segments
    np.testing.assert_allclose(seg.basis(t, 1) @ coefficients, numeric, atol=(np.pi / h) ** 2 * STEP / 2)


@pytest.mark.parametrize(("segments", "duration", "rest"), SEGMENT_CASES)
def test_segments_interpolate_the_control_points(segments, duration, rest):
    rng = np.random.default_rng(6)
    seg = AngularVelocitySegments(segments, duration, rest)
    coefficients = rng.uniform(-2, 2, (seg.n_basis, 3))
    omega = seg.basis(_knots(segments, duration)) @ coefficients
    np.testing.assert_allclose(omega, _control_points(seg, coefficients), atol=1e-12)


@pytest.mark.parametrize(("segments", "duration", "rest"), SEGMENT_CASES)
def test_segments_stay_in_the_box(segments, duration, rest):
    rng = np.random.default_rng(8)
    seg = AngularVelocitySegments(segments, duration, rest)
    t = np.linspace(0, duration, 4001)
    for bound in (0.3, 1.0, 2.5):
        for _ in range(5):
            coefficients = rng.uniform(-bound, bound, (seg.n_basis, 3))
            omega = seg.basis(t) @ coefficients
            assert np.max(np.abs(omega)) <= bound * (1 + 1e-12)
        # the box is attained: all control points on a corner
        corner = np.full((seg.n_basis, 3), bound)
        omega = seg.basis(t) @ corner
        assert np.max(np.abs(omega)) == pytest.approx(bound, rel=1e-12)


def test_random_coefficients_in_the_box():
    seg = AngularVelocitySegments(20, 10.0)
    coefficients = seg.random_coefficients(np.random.default_rng(0), 0.7)
    assert coefficients.shape == (21, 3)
    assert np.all(np.abs(coefficients) <= 0.7) and np.max(np.abs(coefficients)) > 0.6


@pytest.mark.parametrize(("segments", "duration", "rest"), SEGMENT_CASES)
def test_segments_angular_acceleration_is_continuous_and_zero_at_knots(segments, duration, rest):
    rng = np.random.default_rng(9)
    seg = AngularVelocitySegments(segments, duration, rest)
    coefficients = rng.uniform(-1, 1, (seg.n_basis, 3))
    knots = _knots(segments, duration)
    np.testing.assert_allclose(seg.basis(knots, 1) @ coefficients, 0.0, atol=1e-12)
    h = duration / segments
    scale = np.pi / (2 * h) * 2.0  # the largest possible |ω̇| for points in ±1
    for eps in (1e-6, 1e-9):
        left = seg.basis(knots[1:] - eps, 1) @ coefficients
        right = seg.basis(knots[:-1] + eps, 1) @ coefficients
        # |ω̇| ≤ π/(2h) |ΔW| sin(π eps / h) → 0 on both sides of each knot
        bound = scale * np.sin(np.pi * eps / h) * (1 + 1e-6)
        assert np.max(np.abs(left)) <= bound and np.max(np.abs(right)) <= bound


@pytest.mark.parametrize(("segments", "duration"), [(2, 1.0), (5, 2.0), (20, 10.0)])
def test_rest_to_rest_segments_start_and_end_at_rest(segments, duration):
    rng = np.random.default_rng(11)
    seg = AngularVelocitySegments(segments, duration, rest_to_rest=True)
    for _ in range(5):
        coefficients = rng.uniform(-1, 1, (seg.n_basis, 3))
        ends = np.array([0.0, duration])
        np.testing.assert_allclose(seg.basis(ends) @ coefficients, 0.0, atol=1e-15)
        np.testing.assert_allclose(seg.basis(ends, 1) @ coefficients, 0.0, atol=1e-12)
        # the interior is moving
        assert np.max(np.abs(seg.basis(np.linspace(0, duration, 101)) @ coefficients)) > 0.1


def test_one_segment_closed_form():
    duration = 3.0
    w0, w1 = np.array([0.2, -0.5, 1.0]), np.array([-0.4, 0.3, 0.6])
    seg = AngularVelocitySegments(1, duration)
    coefficients = np.vstack([w0, w1])
    mid = np.array([duration / 2])
    np.testing.assert_allclose(seg.basis(mid) @ coefficients, [(w0 + w1) / 2], atol=1e-15)
    # ω(t) = W0 + (W1 - W0)(1 - cos(π t / T)) / 2 → ω̇(T/2) = π/(2T) (W1 - W0), ω̈(0) = π²/(2T²) (W1 - W0)
    np.testing.assert_allclose(seg.basis(mid, 1) @ coefficients, [np.pi / (2 * duration) * (w1 - w0)],
                               atol=1e-14)
    np.testing.assert_allclose(seg.basis(np.array([0.0]), 2) @ coefficients,
                               [np.pi**2 / (2 * duration**2) * (w1 - w0)], atol=1e-14)
    t = np.linspace(0, duration, 37)
    expected = w0 + np.outer((1 - np.cos(np.pi * t / duration)) / 2, w1 - w0)
    np.testing.assert_allclose(seg.basis(t) @ coefficients, expected, atol=1e-14)


def test_segment_midpoints_are_averages_of_neighbours():
    seg = AngularVelocitySegments(4, 2.0)
    points = np.random.default_rng(12).uniform(-1, 1, (5, 3))
    mids = (np.arange(4) + 0.5) * 0.5
    np.testing.assert_allclose(seg.basis(mids) @ points, (points[:-1] + points[1:]) / 2, atol=1e-15)


# --- orientation --------------------------------------------------------------------------------


def _rotvecs(rng, n: int) -> np.ndarray:
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.r_[rng.uniform(0, 3 * np.pi, n - 6), 0.0, 1e-14, 1e-9, 1e-5, np.pi, np.pi - 1e-7]
    return axes * angles[:, None]


def test_exp_so3_matches_scipy():
    for phi in _rotvecs(np.random.default_rng(13), 60):
        np.testing.assert_allclose(exp_so3(phi), Rotation.from_rotvec(phi).as_matrix(), atol=1e-12)


def test_exp_so3_is_a_rotation_about_its_axis():
    rng = np.random.default_rng(14)
    for phi in _rotvecs(rng, 30):
        rotation = exp_so3(phi)
        np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
        assert np.linalg.det(rotation) == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(rotation @ phi, phi, atol=1e-12)  # the axis is fixed
    np.testing.assert_allclose(exp_so3(np.array([0.0, 0.0, np.pi / 2])),
                               [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)


@pytest.mark.parametrize("omega", [[0.0, 0.0, 1.0], [0.3, -0.8, 0.5], [2.0, 1.0, -3.0]])
def test_integrate_constant_omega_is_exact(omega):
    omega = np.array(omega)
    t = np.sort(np.r_[0.0, np.random.default_rng(15).uniform(0, 5.0, 80)])  # non-uniform grid
    rotations = integrate_orientation(np.tile(omega, (t.size, 1)), t)
    expected = Rotation.from_rotvec(np.outer(t, omega)).as_matrix()
    np.testing.assert_allclose(rotations, expected, atol=1e-11)


def test_integrate_from_an_initial_rotation():
    omega = np.array([0.4, 0.1, -0.7])
    initial = Rotation.from_rotvec([0.5, -1.0, 0.2]).as_matrix()
    t = np.linspace(0, 4.0, 51)
    rotations = integrate_orientation(np.tile(omega, (t.size, 1)), t, initial)
    np.testing.assert_allclose(rotations[0], initial, atol=1e-15)
    # body-frame angular velocity: R(t) = R0 exp(S(ω t)), not exp(S(ω t)) R0
    expected = initial @ Rotation.from_rotvec(np.outer(t, omega)).as_matrix()
    np.testing.assert_allclose(rotations, expected, atol=1e-11)


def test_integrate_composes_in_the_body_frame():
    """ω_a for t1 then ω_b for t2 gives exp(S(ω_a t1)) exp(S(ω_b t2)) (a zero-length step at the switch)."""
    omega_a, omega_b = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.5])
    t1, t2 = 0.8, 1.1
    t = np.r_[np.linspace(0, t1, 9), t1 + np.linspace(0, t2, 12)]
    omega = np.vstack([np.tile(omega_a, (9, 1)), np.tile(omega_b, (12, 1))])
    rotations = integrate_orientation(omega, t)
    expected = (Rotation.from_rotvec(omega_a * t1) * Rotation.from_rotvec(omega_b * t2)).as_matrix()
    np.testing.assert_allclose(rotations[-1], expected, atol=1e-12)
    wrong_order = (Rotation.from_rotvec(omega_b * t2) * Rotation.from_rotvec(omega_a * t1)).as_matrix()
    assert np.max(np.abs(rotations[-1] - wrong_order)) > 0.1


def test_integrate_fixed_axis_varying_rate_converges():
    """ω(t) = f(t) n has R(t) = exp(S(n ∫f)); the midpoint rule is second order."""
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    duration = 3.0

    def error(n: int) -> float:
        t = np.linspace(0, duration, n)
        rate = 1.0 + np.sin(2 * t)
        rotations = integrate_orientation(np.outer(rate, axis), t)
        angle = duration + (1 - np.cos(2 * duration)) / 2  # ∫₀ᵀ (1 + sin 2t) dt
        return float(np.max(np.abs(rotations[-1] - Rotation.from_rotvec(angle * axis).as_matrix())))

    coarse, fine = error(101), error(201)
    assert fine < 1e-4
    assert 3.0 < coarse / fine < 5.0  # ≈ 4: second order


def test_integrated_rotations_stay_orthonormal():
    rng = np.random.default_rng(16)
    seg = AngularVelocitySegments(20, 10.0)
    t = np.linspace(0, 10.0, 2001)
    omega = seg.basis(t) @ seg.random_coefficients(rng, 2.0)
    initial = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    rotations = integrate_orientation(omega, t, initial)
    assert rotations.shape == (t.size, 3, 3)
    gram = np.einsum("nji,njk->nik", rotations, rotations)
    np.testing.assert_allclose(gram, np.broadcast_to(np.eye(3), gram.shape), atol=1e-11)
    np.testing.assert_allclose(np.linalg.det(rotations), 1.0, atol=1e-11)
    # the body-frame kinematics Ṙ = R S(ω) hold to the grid's accuracy
    dt = t[1] - t[0]
    derivative = (rotations[2:] - rotations[:-2]) / (2 * dt)
    expected = np.einsum("nij,njk->nik", rotations[1:-1], np.array([_skew(w) for w in omega[1:-1]]))
    np.testing.assert_allclose(derivative, expected, atol=1e-3)


# --- quintic B-splines -------------------------------------------------------------------------

BSPLINES = [(7, 8, 10.0), (2, 1, 3.0), (3, 13, 4.5)]


def _de_boor(knots: np.ndarray, coefficients: np.ndarray, degree: int, t: float) -> float:
    """The textbook de Boor evaluation of one spline at t, an independent reference."""
    k = min(np.searchsorted(knots, t, side="right") - 1, len(knots) - degree - 2)
    d = [coefficients[j + k - degree] for j in range(degree + 1)]
    for r in range(1, degree + 1):
        for j in range(degree, r - 1, -1):
            i = j + k - degree
            alpha = (t - knots[i]) / (knots[i + degree + 1 - r] - knots[i])
            d[j] = (1 - alpha) * d[j - 1] + alpha * d[j]
    return d[degree]


@pytest.mark.parametrize(("joints", "points", "duration"), BSPLINES)
def test_bspline_values_match_de_boor(joints, points, duration):
    spline = BSplineJoints(joints, points, duration)
    rng = np.random.default_rng(points)
    center, interior = rng.normal(), rng.normal(size=points)
    # Full control polygon: four copies of the centre at each end, centre + d inside.
    polygon = np.r_[np.full(4, center), center + interior, np.full(4, center)]
    t = np.r_[0.0, rng.uniform(0, duration, 20), duration]
    values = spline.basis(t) @ np.r_[center, interior]
    expected = [_de_boor(spline.knots, polygon, 5, ti) for ti in t]
    np.testing.assert_allclose(values, expected, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(("joints", "points", "duration"), BSPLINES)
@pytest.mark.parametrize("order", [1, 2, 3])
def test_bspline_derivatives_match_finite_differences(joints, points, duration, order):
    spline = BSplineJoints(joints, points, duration)
    t = np.linspace(0.05 * duration, 0.95 * duration, 37)
    h = 1e-5 * duration
    central = (spline.basis(t + h, order - 1) - spline.basis(t - h, order - 1)) / (2 * h)
    np.testing.assert_allclose(spline.basis(t, order), central, rtol=1e-6,
                               atol=1e-6 * np.abs(central).max())


@pytest.mark.parametrize(("joints", "points", "duration"), BSPLINES)
def test_bspline_is_rest_to_rest_up_to_jerk_and_local(joints, points, duration):
    spline = BSplineJoints(joints, points, duration)
    ends = np.array([0.0, duration])
    assert spline.basis(ends).shape == (2, points + 1)
    np.testing.assert_array_equal(spline.basis(ends)[:, 1:], 0.0)  # q(0) = q(T) = q_c
    for order in (1, 2, 3):
        np.testing.assert_allclose(spline.basis(ends, order), 0.0, atol=1e-9)
    t = np.linspace(0, duration, 501)
    np.testing.assert_array_equal(spline.basis(t)[:, 0], 1.0)
    assert (spline.basis(t)[:, 1:] != 0).sum(axis=1).max() <= 6  # local support


def test_bspline_random_direction():
    spline = BSplineJoints(7, 8, 10.0)
    direction = spline.random_direction(np.random.default_rng(0))
    assert direction.shape == (9, 7)
    np.testing.assert_array_equal(direction[0], 0.0)
    assert np.abs(direction).max() <= 1.0 and np.abs(direction[1:]).min() > 0

"""oed.model.wrench against Pinocchio's regressors, closed forms and finite differences."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from oed.model.wrench import (
    COM_SLICE,
    INERTIA_SLICE,
    N_PARAMETERS,
    body_regressor,
    com_block,
    inertia_block,
    inertia_map,
    parameters_from_physical,
    physical_from_parameters,
    regressor_function,
    regressor_samples,
    skew,
)
from oed.spec.enums import PARAMETER_NAMES

N_SAMPLES = 25


def _np(x) -> np.ndarray:
    return np.asarray(x, dtype=float)


def _regressor(omega, domega, acc, gravity) -> np.ndarray:
    return _np(body_regressor(omega, domega, acc, gravity))


def _random_inertia_com(rng) -> np.ndarray:
    """A random physically valid (positive definite, triangle inequality) inertia about the COM."""
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return q @ np.diag(rng.uniform(1e-3, 1e-2, size=3)) @ q.T


def _random_object(rng):
    mass = rng.uniform(0.2, 3.0)
    com = rng.normal(scale=0.1, size=3)
    return mass, com, _random_inertia_com(rng)


def _sym(iv) -> np.ndarray:
    ixx, ixy, iyy, ixz, iyz, izz = iv
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def _closed_form_wrench(pi, omega, domega, acc, gravity) -> np.ndarray:
    """Newton–Euler about the sensor origin, written out with numpy."""
    m, mc, inertia_o = pi[0], pi[COM_SLICE], _sym(pi[INERTIA_SLICE])
    sf = acc - gravity
    force = m * sf + np.cross(domega, mc) + np.cross(omega, np.cross(omega, mc))
    torque = np.cross(mc, sf) + inertia_o @ domega + np.cross(omega, inertia_o @ omega)
    return np.concatenate([force, torque])


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


def test_parameter_layout():
    assert N_PARAMETERS == len(PARAMETER_NAMES) == 10
    assert PARAMETER_NAMES[COM_SLICE] == ("mcx", "mcy", "mcz")
    assert PARAMETER_NAMES[INERTIA_SLICE] == ("Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")


def test_skew_and_inertia_map(rng):
    for _ in range(5):
        v, x, iv = rng.normal(size=3), rng.normal(size=3), rng.normal(size=6)
        np.testing.assert_allclose(_np(skew(v)) @ x, np.cross(v, x), atol=1e-14)
        np.testing.assert_allclose(_np(inertia_map(x)) @ iv, _sym(iv) @ x, atol=1e-14)


def test_body_regressor_equals_pinocchio_body_regressor(rng):
    """Y(ω, ω̇, a, g) is Pinocchio's bodyRegressor(v, a_spatial - g) for any v_lin."""
    for _ in range(N_SAMPLES):
        omega, domega = rng.normal(scale=2.0, size=3), rng.normal(scale=5.0, size=3)
        acc, gravity = rng.normal(scale=5.0, size=3), rng.normal(scale=5.0, size=3)
        ours = _regressor(omega, domega, acc, gravity)
        mass, com, inertia_c = _random_object(rng)
        inertia = pin.Inertia(mass, com, inertia_c)
        pi = inertia.toDynamicParameters()
        for v_lin in (np.zeros(3), rng.normal(scale=2.0, size=3), rng.normal(scale=2.0, size=3)):
            v = pin.Motion(v_lin, omega)
            a_sp = pin.Motion(acc - np.cross(omega, v_lin) - gravity, domega)
            np.testing.assert_allclose(ours, pin.bodyRegressor(v, a_sp), rtol=0, atol=1e-10)
            wrench = (inertia * a_sp + v.cross(inertia * v)).vector
            np.testing.assert_allclose(ours @ pi, wrench, rtol=0, atol=1e-10)


@pytest.mark.parametrize("with_gravity", [False, True])
def test_body_regressor_equals_frame_body_regressor_on_panda(bare_model, states, with_gravity):
    """pin.frameBodyRegressor at the Panda's TCP vs Y(ω, ω̇, a, g) with frame quantities.

    frameBodyRegressor reads ``data.a_gf`` (acceleration minus gravity), which rnea
    fills (and forwardKinematics does not); the frame getters read ``data.a``, which
    forwardKinematics fills (and rnea does not), so both are run. With a
    zero-gravity model, a_gf is the plain spatial acceleration and g = 0.
    """
    model = bare_model.copy()
    if not with_gravity:
        model.gravity = pin.Motion.Zero()
    data = model.createData()
    frame_id = model.getFrameId("panda_hand_tcp")
    for q, dq, ddq in states:
        pin.forwardKinematics(model, data, q, dq, ddq)
        pin.rnea(model, data, q, dq, ddq)
        pin.updateFramePlacements(model, data)
        omega = pin.getFrameVelocity(model, data, frame_id, pin.LOCAL).angular
        domega = pin.getFrameAcceleration(model, data, frame_id, pin.LOCAL).angular
        acc = pin.getFrameClassicalAcceleration(model, data, frame_id, pin.LOCAL).linear
        gravity = data.oMf[frame_id].rotation.T @ model.gravity.linear
        expected = pin.frameBodyRegressor(model, data, frame_id)
        np.testing.assert_allclose(_regressor(omega, domega, acc, gravity), expected,
                                   rtol=0, atol=1e-9)


def test_closed_form_and_blocks(rng):
    for _ in range(N_SAMPLES):
        omega, domega = rng.normal(scale=2.0, size=3), rng.normal(scale=5.0, size=3)
        acc, gravity = rng.normal(scale=5.0, size=3), rng.normal(scale=5.0, size=3)
        pi = parameters_from_physical(*_random_object(rng))
        m, c, iv = pi[0], pi[COM_SLICE] / pi[0], pi[INERTIA_SLICE]
        wrench = _regressor(omega, domega, acc, gravity) @ pi
        np.testing.assert_allclose(wrench, _closed_form_wrench(pi, omega, domega, acc, gravity),
                                   rtol=0, atol=1e-11)
        sf = acc - gravity
        hc, hi = _np(com_block(omega, domega, m)), _np(inertia_block(omega, domega))
        assert hc.shape == (3, 3) and hi.shape == (3, 6)
        np.testing.assert_allclose(hc @ c, wrench[:3] - m * sf, rtol=0, atol=1e-11)
        np.testing.assert_allclose(hc @ c, m * (np.cross(domega, c) + np.cross(omega, np.cross(omega, c))),
                                   rtol=0, atol=1e-11)
        np.testing.assert_allclose(hi @ iv, wrench[3:] - m * np.cross(c, sf), rtol=0, atol=1e-11)
        inertia_o = _sym(iv)
        np.testing.assert_allclose(hi @ iv, inertia_o @ domega + np.cross(omega, inertia_o @ omega),
                                   rtol=0, atol=1e-11)


def test_regressor_columns_by_central_differences_of_pinocchio_wrench(rng):
    """d w / d π_k, w from Pinocchio's Inertia arithmetic, reproduces the columns of Y."""
    omega, domega = rng.normal(scale=2.0, size=3), rng.normal(scale=5.0, size=3)
    acc, gravity = rng.normal(scale=5.0, size=3), np.array([0.0, 0.0, -9.81])
    v_lin = rng.normal(size=3)
    v = pin.Motion(v_lin, omega)
    a_sp = pin.Motion(acc - np.cross(omega, v_lin) - gravity, domega)

    def wrench(pi):
        inertia = pin.Inertia.FromDynamicParameters(pi)
        return (inertia * a_sp + v.cross(inertia * v)).vector

    pi0 = parameters_from_physical(*_random_object(rng))
    ours = _regressor(omega, domega, acc, gravity)
    h = 1e-4
    for k in range(N_PARAMETERS):
        step = np.zeros(N_PARAMETERS)
        step[k] = h
        column = (wrench(pi0 + step) - wrench(pi0 - step)) / (2 * h)
        np.testing.assert_allclose(column, ours[:, k], rtol=0, atol=1e-8, err_msg=PARAMETER_NAMES[k])


def _rot(axis: str, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _vee(s: np.ndarray) -> np.ndarray:
    return np.array([s[2, 1] - s[1, 2], s[0, 2] - s[2, 0], s[1, 0] - s[0, 1]]) / 2


def _derivative(f, t, h=1e-3):
    """Five-point central difference."""
    return (-f(t + 2 * h) + 8 * f(t + h) - 8 * f(t - h) + f(t - 2 * h)) / (12 * h)


def test_wrench_is_rate_of_momentum_along_a_trajectory(rng):
    """Y π equals Newton–Euler from finite differences of world momenta of a moving body."""
    mass, com, inertia_c = _random_object(rng)
    pi = parameters_from_physical(mass, com, inertia_c)
    gravity_w = np.array([0.0, 0.0, -9.81])

    def rotation(t):
        return _rot("z", 0.7 * t + 0.4 * t**2) @ _rot("y", np.sin(1.3 * t)) @ _rot("x", 0.5 - 0.9 * t**2)

    def position(t):
        return np.array([0.3 * t**2, np.sin(2 * t), 0.1 * t**3 - 0.2 * t])

    def omega_w(t):
        return _vee(_derivative(rotation, t) @ rotation(t).T)

    def com_w(t):
        return position(t) + rotation(t) @ com

    def momentum(t):
        return mass * _derivative(com_w, t)

    def angular_momentum_about_com(t):
        r = rotation(t)
        return r @ inertia_c @ r.T @ omega_w(t)

    for t in (-0.4, 0.2, 0.9):
        r = rotation(t)
        force_w = _derivative(momentum, t) - mass * gravity_w
        torque_w = _derivative(angular_momentum_about_com, t) + np.cross(r @ com, force_w)
        omega_b = r.T @ omega_w(t)
        domega_b = r.T @ _derivative(omega_w, t)
        acc_b = r.T @ _derivative(lambda s: _derivative(position, s), t)
        ours = _regressor(omega_b, domega_b, acc_b, r.T @ gravity_w) @ pi
        np.testing.assert_allclose(ours, np.concatenate([r.T @ force_w, r.T @ torque_w]),
                                   rtol=0, atol=1e-6)


def test_steady_rotation_about_principal_axis_and_statics():
    """ω̇ = 0, ω along a principal axis, origin at the COM: zero wrench; at rest: gravity only."""
    rot = _rot("z", 0.3) @ _rot("x", -0.8)
    inertia_c = rot @ np.diag([2e-3, 5e-3, 8e-3]) @ rot.T
    mass = 1.5
    pi_at_com = parameters_from_physical(mass, np.zeros(3), inertia_c)
    zero = np.zeros(3)
    for k in range(3):
        omega = 3.0 * rot[:, k]
        w = _regressor(omega, zero, zero, zero) @ pi_at_com
        np.testing.assert_allclose(w, np.zeros(6), atol=1e-12)
    # Not about a principal axis: the gyroscopic torque ω × (I ω) is non-zero.
    omega = 3.0 * (rot[:, 0] + rot[:, 1])
    w = _regressor(omega, zero, zero, zero) @ pi_at_com
    np.testing.assert_allclose(w[3:], np.cross(omega, inertia_c @ omega), atol=1e-12)
    assert np.linalg.norm(w[3:]) > 1e-3
    # Statics with an offset COM.
    com = np.array([0.02, -0.05, 0.1])
    pi = parameters_from_physical(mass, com, inertia_c)
    g = np.array([1.0, -2.0, -9.5])
    w = _regressor(zero, zero, zero, g) @ pi
    np.testing.assert_allclose(w[:3], -mass * g, atol=1e-12)
    np.testing.assert_allclose(w[3:], mass * np.cross(com, -g), atol=1e-12)


def test_parameters_round_trip_and_pinocchio(rng):
    for _ in range(10):
        mass, com, inertia_c = _random_object(rng)
        pi = parameters_from_physical(mass, com, inertia_c)
        assert pi.shape == (10,)
        np.testing.assert_allclose(pi, pin.Inertia(mass, com, inertia_c).toDynamicParameters(),
                                   rtol=0, atol=1e-14)
        mass2, com2, inertia2 = physical_from_parameters(pi)
        assert mass2 == pytest.approx(mass, abs=1e-14)
        np.testing.assert_allclose(com2, com, atol=1e-14)
        np.testing.assert_allclose(inertia2, inertia_c, atol=1e-14)
        ref = pin.Inertia.FromDynamicParameters(pi)
        np.testing.assert_allclose(com2, ref.lever, atol=1e-14)
        np.testing.assert_allclose(inertia2, ref.inertia, atol=1e-14)
    # The textbook parallel axis for a point-like offset along x.
    pi = parameters_from_physical(2.0, [0.1, 0.0, 0.0], np.zeros((3, 3)))
    np.testing.assert_allclose(pi, [2.0, 0.2, 0, 0, 0.0, 0, 0.02, 0, 0, 0.02], atol=1e-15)


def test_regressor_samples_matches_per_sample(rng):
    n = 9
    omega, domega, acc, gravity = (rng.normal(scale=3.0, size=(n, 3)) for _ in range(4))
    batch = regressor_samples(omega, domega, acc, gravity)
    assert batch.shape == (n, 6, 10)
    for i in range(n):
        expected = _regressor(omega[i], domega[i], acc[i], gravity[i])
        np.testing.assert_allclose(batch[i], expected, rtol=0, atol=1e-13)
        compiled = _np(regressor_function()(omega[i], domega[i], acc[i], gravity[i]))
        np.testing.assert_allclose(compiled, expected, rtol=0, atol=1e-13)
    single = regressor_samples(omega[0], domega[0], acc[0], gravity[0])
    assert single.shape == (1, 6, 10)
    np.testing.assert_allclose(single[0], batch[0], atol=1e-13)

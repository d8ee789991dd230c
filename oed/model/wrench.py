"""Rigid-body wrench regressor of a held object, in its body (sensor) frame.

The measured wrench is the external wrench that the sensor applies to the
object, expressed in the sensor frame (see ``measured-log.md``)::

    f = m (a - g) + ω̇ × (m c) + ω × (ω × (m c))
    τ = (m c) × (a - g) + I_o ω̇ + ω × (I_o ω)

so that ``w = [f; τ] = Y(ω, ω̇, a, g) π`` with

* ``ω``  (3,) rad/s   angular velocity of the sensor frame, sensor axes;
* ``ω̇``  (3,) rad/s²  its angular acceleration, sensor axes;
* ``a``  (3,) m/s²    classical linear acceleration of the sensor origin, sensor axes;
* ``g``  (3,) m/s²    gravity, sensor axes (so at rest ``f = -m g``).

Parameter order (the same as Pinocchio's ``Inertia.toDynamicParameters``)::

    π = [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]

with ``c`` the centre of mass and ``I_o`` the inertia about the sensor origin,
both in sensor axes; units kg, kg·m, kg·m².

The functions here build CasADi expressions; they accept CasADi symbols or
numbers alike (:func:`regressor_function` wraps them as a ``casadi.Function``); numeric arrays
of samples go through :func:`regressor_samples`, the same rows in numpy (the tests compare both).
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np

from oed.spec.enums import COM_SLICE, INERTIA_SLICE, N_PARAMETERS


def skew(v):
    """Skew-symmetric matrix ``S(v)`` with ``S(v) x = v × x``; v: (3,) → (3, 3)."""
    return ca.vertcat(
        ca.horzcat(0, -v[2], v[1]),
        ca.horzcat(v[2], 0, -v[0]),
        ca.horzcat(-v[1], v[0], 0),
    )


def inertia_map(w):
    """Matrix ``L(w)`` (3, 6) with ``I w = L(w) [I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]``."""
    return ca.vertcat(
        ca.horzcat(w[0], w[1], 0, w[2], 0, 0),
        ca.horzcat(0, w[0], w[1], 0, w[2], 0),
        ca.horzcat(0, 0, 0, w[0], w[1], w[2]),
    )


def com_block(omega, domega, mass):
    """``H_c`` (3, 3): force per metre of centre of mass, given the mass (kg).

    ``f = m (a - g) + H_c c``; depends on ω (rad/s) and ω̇ (rad/s²) only.
    """
    return mass * (skew(domega) + skew(omega) @ skew(omega))


def inertia_block(omega, domega):
    """``H_i`` (3, 6): torque per unit of the six inertia components about the origin.

    ``τ = (m c) × (a - g) + H_i [I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]``;
    depends on ω and ω̇ only.
    """
    return inertia_map(domega) + skew(omega) @ inertia_map(omega)


def body_regressor(omega, domega, acc, gravity):
    """Full regressor ``Y`` (6, 10) with ``[f; τ] = Y π`` (sensor frame, SI units)."""
    specific_force = acc - gravity
    force_rows = ca.horzcat(specific_force, skew(domega) + skew(omega) @ skew(omega), ca.DM.zeros(3, 6))
    torque_rows = ca.horzcat(ca.DM.zeros(3, 1), -skew(specific_force), inertia_block(omega, domega))
    return ca.vertcat(force_rows, torque_rows)


@cache
def regressor_function() -> ca.Function:
    """``Y = f(omega, domega, acc, gravity)`` as a compiled CasADi Function (6, 10)."""
    w, dw, a, g = (ca.SX.sym(name, 3) for name in ("omega", "domega", "acc", "gravity"))
    return ca.Function(
        "body_regressor", [w, dw, a, g], [body_regressor(w, dw, a, g)],
        ["omega", "domega", "acc", "gravity"], ["Y"],
    )


def regressor_samples(omega: np.ndarray, domega: np.ndarray, acc: np.ndarray,
                      gravity: np.ndarray) -> np.ndarray:
    """Regressors of N samples; each input (N, 3), or (3,) for one sample or a value every sample
    shares (a gravity), sensor frame; returns (N, 6, 10).

    The same rows as :func:`body_regressor`, written out in numpy: the loop of ``oed diagnose``
    builds the regressor of every configuration it compares, and CasADi's map over the samples
    (with its copy back to numpy) cost that loop more than its least squares.
    """
    omega, domega, acc, gravity = np.broadcast_arrays(*(np.atleast_2d(np.asarray(a, dtype=float))
                                                        for a in (omega, domega, acc, gravity)))
    n = omega.shape[0]
    specific_force = acc - gravity
    Y = np.zeros((n, 6, N_PARAMETERS))
    Y[:, :3, 0] = specific_force
    omega_skew = _skew_samples(omega)
    Y[:, :3, COM_SLICE] = _skew_samples(domega) + omega_skew @ omega_skew
    Y[:, 3:, COM_SLICE] = -_skew_samples(specific_force)
    Y[:, 3:, INERTIA_SLICE] = _inertia_map_samples(domega) + omega_skew @ _inertia_map_samples(omega)
    return Y


def _skew_samples(v: np.ndarray) -> np.ndarray:
    """(N, 3, 3): :func:`skew` of each row of v (N, 3)."""
    out = np.zeros((len(v), 3, 3))
    out[:, 0, 1], out[:, 0, 2], out[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    out[:, 1, 0], out[:, 2, 0], out[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return out


def _inertia_map_samples(w: np.ndarray) -> np.ndarray:
    """(N, 3, 6): :func:`inertia_map` of each row of w (N, 3)."""
    out = np.zeros((len(w), 3, 6))
    out[:, 0, 0], out[:, 0, 1], out[:, 0, 3] = w[:, 0], w[:, 1], w[:, 2]
    out[:, 1, 1], out[:, 1, 2], out[:, 1, 4] = w[:, 0], w[:, 1], w[:, 2]
    out[:, 2, 3], out[:, 2, 4], out[:, 2, 5] = w[:, 0], w[:, 1], w[:, 2]
    return out


def parameters_from_physical(mass: float, com, inertia_com) -> np.ndarray:
    """π (10,) from mass (kg), COM c (3,) m and inertia about the COM (3, 3) kg·m², sensor axes."""
    c = np.asarray(com, dtype=float).reshape(3)
    inertia_c = np.asarray(inertia_com, dtype=float).reshape(3, 3)
    inertia_o = inertia_c + mass * (c @ c * np.eye(3) - np.outer(c, c))
    return np.array([
        mass, *(mass * c),
        inertia_o[0, 0], inertia_o[0, 1], inertia_o[1, 1],
        inertia_o[0, 2], inertia_o[1, 2], inertia_o[2, 2],
    ])


def inertia_matrix(six) -> np.ndarray:
    """Symmetric (3, 3) from [I_xx, I_xy, I_yy, I_xz, I_yz, I_zz] (the order of π's inertia part)."""
    ixx, ixy, iyy, ixz, iyz, izz = np.asarray(six, dtype=float).reshape(6)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def physical_from_parameters(pi) -> tuple[float, np.ndarray, np.ndarray]:
    """Inverse of :func:`parameters_from_physical`: (mass, com (3,), inertia about COM (3, 3))."""
    pi = np.asarray(pi, dtype=float).reshape(N_PARAMETERS)
    mass = float(pi[0])
    c = pi[COM_SLICE] / mass
    inertia_o = inertia_matrix(pi[INERTIA_SLICE])
    inertia_c = inertia_o - mass * (c @ c * np.eye(3) - np.outer(c, c))
    return mass, c, inertia_c

"""A CasADi extended Kalman filter that replays a trajectory's wrench measurements.

The state θ holds the inertial parameters of one estimation phase; it is
constant, with optional process noise (random walk, covariance density ``Q``
per second). Each sample's wrench is processed one scalar component at a time
(R is diagonal), which makes the update exact for a linear output and
relinearises a nonlinear one between components; the covariance update is in
Joseph form, ``P⁺ = (I − K H) P (I − K H)ᵀ + K r Kᵀ``. The whole replay is a
CasADi ``mapaccum`` of one step, so 10 s at 1 kHz runs in compiled code.

Quantities (the output model ``y = h(θ; ω, ω̇, a − g)``, sensor frame):

* ``com``: θ = c (3,) m, given m: ``f = m (a − g) + m (S(ω̇) + S(ω)²) c`` (linear);
* ``mass_com``: θ = (m, c) (4,): the same force, bilinear in (m, c) (nonlinear);
* ``inertia``: θ = (I_xx, I_xy, I_yy, I_xz, I_yz, I_zz) kg·m² about the sensor origin,
  given m and c: ``τ = m c × (a − g) + H_i(ω, ω̇) θ`` (linear);
* ``full``: θ = π (10,): ``w = Y(ω, ω̇, a − g) π`` (linear).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import casadi as ca
import numpy as np

from oed.model import wrench
from oed.spec.enums import INERTIA_SLICE, PARAMETER_NAMES


class Quantity(enum.Enum):
    COM = "com"
    MASS_COM = "mass_com"
    INERTIA = "inertia"
    FULL = "full"


@dataclass(frozen=True)
class OutputModel:
    """``h(θ, u)`` with u = [ω, ω̇, a − g] (9,), the wrench rows it predicts, and their noise."""

    quantity: Quantity
    names: tuple[str, ...]
    rows: tuple[int, ...]  # indices into [fx, fy, fz, tx, ty, tz]
    noise_std: np.ndarray  # (len(rows),)
    h: ca.Function  # (theta, u) -> y (len(rows),)

    @property
    def n_state(self) -> int:
        return len(self.names)


def output_model(quantity: Quantity | str, mass: float, com, force_std: float,
                 torque_std: float) -> OutputModel:
    """The output model of a quantity; ``mass`` kg and ``com`` (3,) m are the known values."""
    quantity = Quantity(quantity)
    u = ca.SX.sym("u", 9)
    omega, domega, specific_force = u[:3], u[3:6], u[6:]
    c_known = ca.DM(np.asarray(com, dtype=float).reshape(3))
    if quantity is Quantity.COM:
        theta = ca.SX.sym("c", 3)
        y = mass * specific_force + wrench.com_block(omega, domega, mass) @ theta
        names, rows = ("cx", "cy", "cz"), (0, 1, 2)
    elif quantity is Quantity.MASS_COM:
        theta = ca.SX.sym("mc", 4)
        m = theta[0]
        y = m * specific_force + wrench.com_block(omega, domega, m) @ theta[1:]
        names, rows = ("m", "cx", "cy", "cz"), (0, 1, 2)
    elif quantity is Quantity.INERTIA:
        theta = ca.SX.sym("I", 6)
        y = ca.cross(mass * c_known, specific_force) + wrench.inertia_block(omega, domega) @ theta
        names, rows = PARAMETER_NAMES[INERTIA_SLICE], (3, 4, 5)
    else:
        theta = ca.SX.sym("pi", 10)
        y = wrench.body_regressor(omega, domega, specific_force, ca.DM.zeros(3)) @ theta
        names, rows = PARAMETER_NAMES, (0, 1, 2, 3, 4, 5)
    stds = np.array([force_std if r < 3 else torque_std for r in rows], dtype=float)
    return OutputModel(quantity, tuple(names), rows, stds,
                       ca.Function("h", [theta, u], [y], ["theta", "u"], ["y"]))


@dataclass(frozen=True)
class EkfRun:
    """A replay: estimates θ(t) (N, n) and covariances P(t) (N, n, n) after each sample."""

    t: np.ndarray
    theta: np.ndarray
    P: np.ndarray
    names: tuple[str, ...]

    def nees(self, truth: np.ndarray) -> np.ndarray:
        """Normalised estimation error squared eᵀ P⁻¹ e at each sample (N,)."""
        error = self.theta - np.asarray(truth, dtype=float)
        return np.einsum("ki,ki->k", error, np.linalg.solve(self.P, error[..., None])[..., 0])


class Ekf:
    """The EKF of an :class:`OutputModel`, built once and replayed on many logs.

    Args:
        model: the output model.
        process_noise: random-walk covariance density (n,) per second, or None for a
            constant state.
    """

    def __init__(self, model: OutputModel, process_noise: np.ndarray | None = None) -> None:
        self.model = model
        n, m = model.n_state, len(model.rows)
        q = np.zeros(n) if process_noise is None else np.asarray(process_noise, dtype=float).reshape(n)
        x = ca.SX.sym("x", n + n * n)  # [θ; vec(P)]
        w = ca.SX.sym("w", 9 + m + 1)  # [u; y; dt]
        theta, P = x[:n], ca.reshape(x[n:], n, n)
        u, y, dt = w[:9], w[9:9 + m], w[9 + m]
        P = P + ca.diag(ca.DM(q)) * dt
        identity = ca.DM.eye(n)
        theta_sym, u_sym = ca.SX.sym("theta", n), ca.SX.sym("u", 9)
        y_sym = model.h(theta_sym, u_sym)
        output_and_jacobian = ca.Function("h_and_jacobian", [theta_sym, u_sym],
                                          [y_sym, ca.jacobian(y_sym, theta_sym)])
        for j, r in enumerate(model.noise_std**2):
            predicted, jacobian = output_and_jacobian(theta, u)  # at the current estimate
            predicted, H = predicted[j], jacobian[j, :]
            PH = P @ H.T
            gain = PH / (H @ PH + r)
            theta = theta + gain * (y[j] - predicted)
            A = identity - gain @ H
            P = A @ P @ A.T + r * (gain @ gain.T)  # Joseph form
        P = 0.5 * (P + P.T)
        self.step = ca.Function("ekf_step", [x, w], [ca.vertcat(theta, ca.vec(P))], ["x", "w"], ["x_next"])
        self._replays: dict[int, ca.Function] = {}

    def run(self, t: np.ndarray, signals: np.ndarray, wrench_samples: np.ndarray,
            theta0: np.ndarray, P0: np.ndarray) -> EkfRun:
        """Replay N samples.

        Args:
            t: (N,) s, increasing (the first sample has no prediction step).
            signals: (N, 9) [ω rad/s, ω̇ rad/s², a − g m/s²], sensor frame.
            wrench_samples: (N, 6) measured [f N; τ N·m], sensor frame.
            theta0: (n,) prior mean; P0: (n, n) prior covariance.
        """
        model, n = self.model, self.model.n_state
        t = np.asarray(t, dtype=float)
        count = len(t)
        dt = np.r_[0.0, np.diff(t)]
        inputs = np.column_stack([signals, np.asarray(wrench_samples)[:, list(model.rows)], dt]).T
        if count not in self._replays:
            self._replays[count] = self.step.mapaccum("ekf_replay", count)
        x0 = np.r_[np.asarray(theta0, dtype=float), np.asarray(P0, dtype=float).reshape(-1, order="F")]
        states = np.asarray(self._replays[count](x0, inputs))
        theta = states[:n].T
        P = states[n:].T.reshape(count, n, n, order="F")
        return EkfRun(t=t, theta=theta, P=P, names=model.names)

"""Trajectory parameterisations, linear in their coefficients, with closed-form derivatives.

Each parameterisation writes a channel ``y_j(t)`` (a joint angle, or a
component of the body angular velocity) as ``y_j(t) = Φ(t) C[:, j]`` with a
numeric basis row ``Φ(t)`` and a coefficient matrix ``C`` (n_basis, n_channels).
Derivatives of any order are basis rows too, so positions, velocities,
accelerations and jerks at the quadrature nodes are matrix products, and the
symbolic graph stays small. The decision vector of the optimiser is
``vec(C)``, channel after channel (CasADi's column-major order).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _sin_derivative(k: float, t: np.ndarray, order: int) -> np.ndarray:
    """d^order/dt^order of sin(k t)."""
    return k**order * np.sin(k * t + order * np.pi / 2)


def _one_minus_cos_derivative(k: float, t: np.ndarray, order: int) -> np.ndarray:
    """d^order/dt^order of 1 - cos(k t)."""
    if order == 0:
        return 1.0 - np.cos(k * t)
    return -(k**order) * np.cos(k * t + order * np.pi / 2)


@dataclass(frozen=True)
class FourierJoints:
    """Rest-to-rest Fourier series of joint angles, in the style of Swevers et al.

    Each joint follows, over one period ``T = duration``::

        q(t) = q_c + Σ_{l=1..L} a_l sin(l ω_f t) + b_l (1 - cos(l ω_f t)),   ω_f = 2π / T

    so ``q(0) = q(T) = q_c``. Rest to rest (``dq = ddq = 0`` at both ends) holds by
    construction: ``a_1 = -Σ_{l≥2} l a_l`` and ``b_1 = -Σ_{l≥2} l² b_l`` are
    eliminated, leaving per joint the basis ``[1, sin-terms l=2..L, cos-terms l=2..L]``.
    Units: q in rad, t in s.
    """

    n_channels: int
    harmonics: int
    duration: float

    @property
    def n_basis(self) -> int:
        return 1 + 2 * (self.harmonics - 1)

    @property
    def base_frequency(self) -> float:
        """ω_f, rad/s."""
        return 2 * np.pi / self.duration

    def basis(self, t: np.ndarray, order: int = 0) -> np.ndarray:
        """Basis matrix (N, n_basis) of the ``order``-th time derivative at times t (N,) s."""
        t = np.asarray(t, dtype=float).reshape(-1)
        wf = self.base_frequency
        columns = [np.ones_like(t) if order == 0 else np.zeros_like(t)]
        for harmonic in range(2, self.harmonics + 1):
            columns.append(_sin_derivative(harmonic * wf, t, order)
                           - harmonic * _sin_derivative(wf, t, order))
        for harmonic in range(2, self.harmonics + 1):
            columns.append(_one_minus_cos_derivative(harmonic * wf, t, order)
                           - harmonic**2 * _one_minus_cos_derivative(wf, t, order))
        return np.stack(columns, axis=1)

    def random_direction(self, rng: np.random.Generator) -> np.ndarray:
        """Random oscillation coefficients (n_basis, n_channels), zero offset, amplitudes ∝ 1/l²."""
        coefficients = np.zeros((self.n_basis, self.n_channels))
        decay = 1.0 / np.arange(2, self.harmonics + 1) ** 2
        half = self.harmonics - 1
        coefficients[1:1 + half] = rng.uniform(-1, 1, (half, self.n_channels)) * decay[:, None]
        coefficients[1 + half:] = rng.uniform(-1, 1, (half, self.n_channels)) * decay[:, None]
        return coefficients


def _bspline_basis(knots: np.ndarray, t: np.ndarray, degree: int, order: int) -> np.ndarray:
    """d^order/dt^order of every B-spline basis function of ``degree`` on ``knots``: (N, n).

    Cox–de Boor for the values; each derivative lowers the degree by one
    (``N'_{i,p} = p (N_{i,p-1} / (u_{i+p} - u_i) - N_{i+1,p-1} / (u_{i+p+1} - u_{i+1}))``).
    The last interval is closed, so t = knots[-1] belongs to it.
    """
    n = len(knots) - degree - 1
    if order > 0:
        lower = _bspline_basis(knots, t, degree - 1, order - 1)  # (N, n + 1)
        result = np.zeros((t.size, n))
        for i in range(n):
            for column, (a, b), sign in ((i, (i, i + degree), 1.0), (i + 1, (i + 1, i + degree + 1), -1.0)):
                span = knots[b] - knots[a]
                if span > 0:
                    result[:, i] += sign * degree / span * lower[:, column]
        return result
    last = np.flatnonzero(knots < knots[-1])[-1]  # the last non-empty interval
    values = np.zeros((t.size, len(knots) - 1))
    for i in range(len(knots) - 1):
        inside = (knots[i] <= t) & (t < knots[i + 1])
        if i == last:
            inside |= t == knots[-1]
        values[inside, i] = 1.0
    for p in range(1, degree + 1):
        new = np.zeros((t.size, len(knots) - p - 1))
        for i in range(len(knots) - p - 1):
            left, right = knots[i + p] - knots[i], knots[i + p + 1] - knots[i + 1]
            if left > 0:
                new[:, i] += (t - knots[i]) / left * values[:, i]
            if right > 0:
                new[:, i] += (knots[i + p + 1] - t) / right * values[:, i + 1]
        values = new
    return values


@dataclass(frozen=True)
class BSplineJoints:
    """Rest-to-rest quintic B-splines of joint angles, with local support.

    Each joint follows ``q(t) = Σ_i c_i N_i(t)`` on a clamped uniform knot vector over
    ``[0, T]`` (degree 5: jerk continuous). The first and last four control points equal
    the centre ``q_c``, so ``q(0) = q(T) = q_c`` and velocity, acceleration and jerk vanish
    at both ends; the ``control_points`` interior ones are ``q_c + d_i``. Since the basis
    sums to one, per joint the basis is ``[1, N_4 … N_{n-5}]`` with coefficients
    ``[q_c, d_1 … d_m]``, the same layout as :class:`FourierJoints`. At any time only six
    basis functions are nonzero, so each quadrature node depends on few coefficients and
    the NLP's derivatives are sparse. Units: q in rad, t in s.
    """

    n_channels: int
    control_points: int
    duration: float
    degree: int = 5

    @property
    def n_basis(self) -> int:
        return 1 + self.control_points

    @property
    def knots(self) -> np.ndarray:
        """Clamped uniform knot vector (n + degree + 1,) s, n = control_points + 8."""
        n = self.control_points + 8
        interior = np.linspace(0.0, self.duration, n - self.degree + 1)[1:-1]
        return np.r_[np.zeros(self.degree + 1), interior, np.full(self.degree + 1, self.duration)]

    def basis(self, t: np.ndarray, order: int = 0) -> np.ndarray:
        """Basis matrix (N, n_basis) of the ``order``-th time derivative at times t (N,) s."""
        t = np.clip(np.asarray(t, dtype=float).reshape(-1), 0.0, self.duration)
        full = _bspline_basis(self.knots, t, self.degree, order)
        constant = np.ones((t.size, 1)) if order == 0 else np.zeros((t.size, 1))
        return np.hstack([constant, full[:, 4:-4]])

    def random_direction(self, rng: np.random.Generator) -> np.ndarray:
        """Random interior deviations (n_basis, n_channels), zero offset, uniform in ±1 rad."""
        coefficients = np.zeros((self.n_basis, self.n_channels))
        coefficients[1:] = rng.uniform(-1, 1, (self.control_points, self.n_channels))
        return coefficients


@dataclass(frozen=True)
class AngularVelocitySegments:
    """The seed paper's body angular velocity: sinusoidal blends between control points.

    With control points ``W_k`` (3,) rad/s at ``t_k = k T / K``, on segment k::

        ω(t) = W_k + (W_{k+1} - W_k) (1 - cos(π s)) / 2,   s = (t - t_k) / (T / K)

    so ω is a convex combination of neighbouring control points (a box bound
    on the points bounds ω everywhere) and ω̇ is continuous, zero at the knots.
    With ``rest_to_rest`` the first and last control points are 0 and are not
    coefficients. ω and ω̇ are in the body (sensor) frame.
    """

    segments: int
    duration: float
    rest_to_rest: bool = False
    n_channels: int = 3

    @property
    def n_basis(self) -> int:
        return self.segments + 1 - (2 if self.rest_to_rest else 0)

    def basis(self, t: np.ndarray, order: int = 0) -> np.ndarray:
        """Basis matrix (N, n_basis) of the ``order``-th derivative (order ≤ 2) at times t (N,) s."""
        if order > 2:
            raise ValueError("the segment parameterisation has no continuous derivative beyond ω̈")
        t = np.asarray(t, dtype=float).reshape(-1)
        h = self.duration / self.segments
        position = np.clip(t / h, 0, self.segments)
        segment = np.minimum(np.floor(position).astype(int), self.segments - 1)
        s = position - segment
        if order == 0:
            blend = (1 - np.cos(np.pi * s)) / 2
        elif order == 1:
            blend = np.pi / (2 * h) * np.sin(np.pi * s)
        else:
            blend = (np.pi / h) ** 2 / 2 * np.cos(np.pi * s)
        full = np.zeros((t.size, self.segments + 1))
        rows = np.arange(t.size)
        full[rows, segment] = (1.0 if order == 0 else 0.0) - blend
        full[rows, segment + 1] += blend
        return full[:, 1:-1] if self.rest_to_rest else full

    def random_coefficients(self, rng: np.random.Generator, bound: float) -> np.ndarray:
        """Control points drawn uniformly in the box ±bound rad/s: (n_basis, 3)."""
        return rng.uniform(-bound, bound, (self.n_basis, self.n_channels))



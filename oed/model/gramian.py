"""The Constructibility Gramian, its quadrature, and the design criteria.

For a constant parameter vector θ observed through ``y = H(t) θ + v`` with
noise covariance R, the Gramian ``G = ∫ Hᵀ R⁻¹ H dt`` is the information
matrix: the inverse of the covariance P of an EKF (or of batch weighted least
squares) that starts with no prior. With samples at rate f_s and per-sample
covariance R, the sum over samples is ``f_s ∫ Hᵀ R⁻¹ H dt``; oed reports
``G`` per unit time (``∫``), whitened by the spec's noise.

Phases (the block-triangular structure of the wrench regressor):

* ``com``: forces vs the centre of mass c, given the mass: ``H = H_c(ω, ω̇; m)`` (3, 3);
* ``inertia``: torques vs the six inertia components about the sensor origin,
  given c: ``H = H_i(ω, ω̇)`` (3, 6);
* ``full``: the whole wrench vs all ten parameters: ``H = Y(ω, ω̇, a, g)`` (6, 10).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from oed.model import wrench
from oed.spec.enums import Phase, QuadratureRule


def quadrature(rule: QuadratureRule, nodes: int, duration: float, order: int = 3):
    """Nodes t (N,) s and weights w (N,) s of a rule on [0, duration]; Σ w = duration."""
    if rule is QuadratureRule.TRAPEZOID:
        t = np.linspace(0.0, duration, nodes)
        w = np.full(nodes, duration / (nodes - 1))
        w[[0, -1]] /= 2
        return t, w
    if rule is QuadratureRule.SIMPSON:
        if nodes % 2 == 0:
            raise ValueError("Simpson's rule needs an odd number of nodes")
        t = np.linspace(0.0, duration, nodes)
        w = np.ones(nodes)
        w[1:-1:2], w[2:-1:2] = 4, 2
        return t, w * duration / (nodes - 1) / 3
    intervals = nodes // order
    x, wx = np.polynomial.legendre.leggauss(order)
    h = duration / intervals
    starts = np.arange(intervals) * h
    t = (starts[:, None] + (x[None, :] + 1) * h / 2).reshape(-1)
    w = np.tile(wx * h / 2, intervals)
    return t, w


def noise_whitening(phase: Phase, force_std: float, torque_std: float) -> np.ndarray:
    """Diagonal of R⁻¹ for the outputs the phase uses (forces N, torques N·m)."""
    if phase is Phase.COM:
        return np.full(3, force_std**-2)
    if phase is Phase.INERTIA:
        return np.full(3, torque_std**-2)
    return np.r_[np.full(3, force_std**-2), np.full(3, torque_std**-2)]


def output_matrix(phase: Phase, omega, domega, acc, gravity, mass: float):
    """H (n_out, n_par) of a phase, on CasADi expressions or numbers (sensor frame)."""
    if phase is Phase.COM:
        return wrench.com_block(omega, domega, mass)
    if phase is Phase.INERTIA:
        return wrench.inertia_block(omega, domega)
    return wrench.body_regressor(omega, domega, acc, gravity)


def characteristic_size(mass: float, inertia_com) -> float:
    """L (m): the nominal object's radius of gyration, ``sqrt(trace(I_c) / m)``, so m L² = trace I_c."""
    return float(np.sqrt(np.trace(np.asarray(inertia_com, dtype=float)) / mass))


def parameter_scales(phase: Phase, mass: float, size: float) -> np.ndarray:
    """Characteristic magnitudes of the full phase's parameters: [m, m L ×3, m L² ×6] (kg, kg·m,
    kg·m²), so that λ_min of the scaled information is the worst *relative* precision.

    Only the full phase mixes units; com (all m) and inertia (all kg·m²) keep scale 1, where a
    common factor would change the reported numbers but not the design.
    """
    if phase is not Phase.FULL:
        return np.ones(phase.n_parameters)
    return np.r_[mass, np.full(3, mass * size), np.full(6, mass * size**2)]


def spec_parameter_scales(spec) -> np.ndarray:
    """The parameters' characteristic magnitudes (n,) of a spec: its ``parameter_scales``, or the
    phase's defaults from the nominal object (:func:`parameter_scales`)."""
    if spec.parameter_scales is not None:
        return np.asarray(spec.parameter_scales, dtype=float)
    size = spec.object.size or characteristic_size(spec.object.mass, spec.object.inertia)
    return parameter_scales(spec.phase, spec.object.mass, size)


def triangle_indices(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the lower triangle of an n×n matrix, row by row."""
    return np.tril_indices(n)


def vech(matrix):
    """Lower triangle of a square CasADi matrix, row by row (column vector)."""
    rows, cols = triangle_indices(matrix.shape[0])
    return ca.vertcat(*[matrix[int(i), int(j)] for i, j in zip(rows, cols, strict=True)])


@dataclass(frozen=True)
class InformationTerm:
    """``(omega, domega, acc, gravity) ↦ vech(Hᵀ R⁻¹ H)`` as a CasADi Function (one node)."""

    phase: Phase
    function: ca.Function

    @classmethod
    def build(cls, phase: Phase, whitening: np.ndarray, mass: float,
              scales: np.ndarray | None = None) -> InformationTerm:
        """``scales`` (n,): the parameters' characteristic magnitudes; the term is then that of
        the scaled parameters θ/scales, ``diag(scales) Hᵀ R⁻¹ H diag(scales)`` (see
        :func:`parameter_scales`)."""
        w, dw, a, g = (ca.SX.sym(n, 3) for n in ("omega", "domega", "acc", "gravity"))
        H = output_matrix(phase, w, dw, a, g, mass)
        if scales is not None:
            H = H @ ca.diag(ca.DM(np.asarray(scales, dtype=float)))
        info = H.T @ ca.diag(ca.DM(whitening)) @ H
        fn = ca.Function("information_term", [w, dw, a, g], [vech(info)],
                         ["omega", "domega", "acc", "gravity"], ["vech"])
        return cls(phase, fn)

    def gramian(self, omega, domega, acc, gravity, weights):
        """G (n, n) from node samples (3, N) each (CasADi or numpy) and weights (N,) s."""
        n_nodes = len(weights)
        terms = self.function.map(n_nodes)(omega, domega, acc, gravity)
        return unvech(terms @ ca.DM(weights), self.phase.n_parameters)


def unvech(vector, n: int):
    """Symmetric (n, n) matrix from its lower triangle, row by row (CasADi expression)."""
    rows, cols = triangle_indices(n)
    entries = [[None] * n for _ in range(n)]
    for k, (i, j) in enumerate(zip(rows, cols, strict=True)):
        entries[i][j] = entries[j][i] = vector[k]
    return ca.vertcat(*[ca.horzcat(*row) for row in entries])


def criteria(G: np.ndarray) -> dict:
    """The numbers reported for a Gramian G (n, n): eigenvalues ascending, λ_min, log det, …"""
    G = 0.5 * (np.asarray(G, dtype=float) + np.asarray(G, dtype=float).T)
    eigenvalues = np.linalg.eigvalsh(G)
    lam_min = float(eigenvalues[0])
    # Eigenvalues within rounding of zero (relative to the largest) count as singular.
    positive = lam_min > 64 * np.finfo(float).eps * max(abs(float(eigenvalues[-1])), np.finfo(float).tiny)
    return {
        "lambda_min": lam_min,
        "eigenvalues": eigenvalues.tolist(),
        "log_det": float(np.sum(np.log(eigenvalues))) if positive else float("-inf"),
        "trace_inverse": float(np.sum(1.0 / eigenvalues)) if positive else float("inf"),
        "condition_number": float(eigenvalues[-1] / lam_min) if positive else float("inf"),
    }

"""The criteria of the design as smooth NLP pieces: epigraph and slack formulations.

A criterion of the scaled Gramian ``Gs = G/s`` (s a fixed scale that brings it to order one)
becomes an equality with slack variables that Ipopt can differentiate twice:

* E (the seed paper's, max λ_min): ``Gs − t I = L Lᵀ``, maximise t;
* D (max log det): ``Gs = L Lᵀ``, log det = 2 Σ log L_ii;
* A (min trace Gs⁻¹): ``Gs = L Lᵀ`` with ``L M = I`` (M lower triangular), trace Gs⁻¹ = ‖M‖²_F.

With nuisance parameters (:mod:`oed.design.nuisance`) ordered first, ``Gs = [[G_nn, G_no], [G_on, G_oo]]``
and the criterion is of the object block's Schur complement ``S = G_oo − G_on G_nn⁻¹ G_no``. The
formulations stay exact: for a lower-triangular ``L = [[L_nn, 0], [L_on, L_oo]]`` with
``Gs = L Lᵀ``, block multiplication gives ``G_nn = L_nn L_nnᵀ``, ``G_on = L_on L_nnᵀ`` and so
``S = L_oo L_ooᵀ``. Hence

* E: ``Gs − t diag(0, I_o) = L Lᵀ`` ⇔ ``[[G_nn, G_no], [G_on, G_oo − t I]] ⪰ 0`` ⇔ (G_nn ≻ 0)
  ``S − t I ⪰ 0`` (the Schur-complement lemma), i.e. λ_min(S) ≥ t;
* D: ``log det S = 2 Σ log (L_oo)_ii``;
* A: ``trace S⁻¹ = ‖L_oo⁻¹‖²_F`` with ``L_oo M = I``.

The nuisance block needs no criterion of its own; Ipopt sees the same smooth equalities.

Symbolic construction only (CasADi MX); :func:`criterion_value` reads the numeric criteria.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from oed.model.gramian import vech
from oed.spec.enums import Criterion


def criterion_value(criterion: Criterion, values: dict) -> float:
    """The value to maximise: λ_min, log det, or −trace(G⁻¹)."""
    if criterion is Criterion.E:
        return values["lambda_min"]
    if criterion is Criterion.D:
        return values["log_det"]
    return -values["trace_inverse"]


def lower_from_vech(vector: ca.MX, n: int) -> ca.MX:
    """Lower-triangular (n, n) from its entries row by row."""
    rows, cols = np.tril_indices(n)
    entries = [[0] * n for _ in range(n)]
    for k, (i, j) in enumerate(zip(rows, cols, strict=True)):
        entries[i][j] = vector[k]
    return ca.vertcat(*[ca.horzcat(*row) for row in entries])


class CriterionSlack:
    """Slack variables that turn a criterion of ``Gs = G/s`` into a smooth NLP.

    ``Gs − matrix(v) = 0`` is imposed, with ``rows(v) = 0`` and objective ``objective(v)``:

    * E: v = (t, L),    matrix = t I + L Lᵀ,   objective −t           (so λ_min(Gs) ≥ t)
    * D: v = L,         matrix = L Lᵀ,         objective −2 Σ log L_ii (L_ii > 0)
    * A: v = (L, M),    matrix = L Lᵀ,  rows = tril(L M − I),  objective ‖M‖²_F = trace(Gs⁻¹)
    """

    def __init__(self, criterion: Criterion, n: int, n_nuisance: int = 0) -> None:
        """``n`` object parameters, after ``n_nuisance`` nuisance parameters (see the module doc)."""
        self.criterion, self.n, self.n_nuisance = criterion, n, n_nuisance
        total = n + n_nuisance
        n_tri, n_tri_object = total * (total + 1) // 2, n * (n + 1) // 2
        self.n_tri = n_tri  # entries of vech(matrix): the criterion residual's rows
        rows, cols = np.tril_indices(total)
        self.diagonal = [k for k, (i, j) in enumerate(zip(rows, cols, strict=True)) if i == j]
        lvec = ca.MX.sym("l", n_tri)
        L = lower_from_vech(lvec, total)
        L_object = L[n_nuisance:, n_nuisance:]
        object_identity = ca.diag(ca.DM(np.r_[np.zeros(n_nuisance), np.ones(n)]))
        self.rows = ca.MX.zeros(0, 1)
        if criterion is Criterion.E:
            t = ca.MX.sym("t")
            self.variables = ca.vertcat(t, lvec)
            self.matrix = t * (object_identity if n_nuisance else ca.DM.eye(n)) + L @ L.T
            self.objective = -t
            self.lower = np.full(1 + n_tri, -np.inf)
        elif criterion is Criterion.D:
            self.variables = lvec
            self.matrix = L @ L.T
            self.objective = -2 * ca.sum1(ca.log(ca.vertcat(*[lvec[k] for k in self.diagonal[n_nuisance:]])))
            self.lower = np.array([1e-8 if k in self.diagonal else -np.inf for k in range(n_tri)])
        else:
            mvec = ca.MX.sym("m", n_tri_object)
            self.variables = ca.vertcat(lvec, mvec)
            self.matrix = L @ L.T
            self.rows = vech(L_object @ lower_from_vech(mvec, n) - ca.DM.eye(n))
            self.objective = ca.sumsqr(mvec)
            self.lower = np.full(n_tri + n_tri_object, -np.inf)

    def lagrangian_hessian(self) -> ca.Function:
        """``(v, σ, μ, λ) ↦ ∇²_v (σ objective(v) − μᵀ vech(matrix(v)) + λᵀ rows(v))``: the slack's
        block of the NLP's Lagrangian Hessian (full, symmetric), μ the multipliers of the
        criterion residual (n_tri,), λ those of the slack rows."""
        sigma, mu = ca.MX.sym("sigma"), ca.MX.sym("mu", self.n_tri)
        lam_rows = ca.MX.sym("lr", self.rows.numel())
        lagrangian = sigma * self.objective - ca.dot(mu, vech(self.matrix)) + ca.dot(lam_rows, self.rows)
        return ca.Function("slack_hessian", [self.variables, sigma, mu, lam_rows],
                           [ca.hessian(lagrangian, self.variables)[0]])

    def initial_guess(self, Gs: np.ndarray, eigen_min: float) -> np.ndarray:
        """Slack values consistent with Gs (n_total, n_total) at the initial guess, ``eigen_min``
        the criterion's λ_min there (of the Schur complement with nuisance parameters)."""
        n, total = self.n, self.n + self.n_nuisance
        tril = np.tril_indices(total)
        if self.criterion is Criterion.E:
            t0 = 0.9 * eigen_min if eigen_min > 0 else eigen_min - 1e-3
            shift = np.diag(np.r_[np.zeros(self.n_nuisance), np.ones(n)])
            return np.r_[t0, np.linalg.cholesky(Gs - t0 * shift + 1e-12 * np.eye(total))[tril]]
        L0 = np.linalg.cholesky(Gs + max(0.0, 1e-6 - eigen_min) * np.eye(total))
        if self.criterion is Criterion.D:
            return L0[tril]
        object_inverse = np.linalg.inv(L0[self.n_nuisance:, self.n_nuisance:])
        return np.r_[L0[tril], object_inverse[np.tril_indices(n)]]

"""The criteria as NLP pieces: each slack formulation, at a point built from NumPy's own
eigenvalues, Cholesky factors and inverses, gives the criterion of the Schur complement of the
object block, and ``criterion_value`` is what the design maximises."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from oed.design.objective import CriterionSlack, criterion_value
from oed.model.gramian import criteria
from oed.spec.enums import Criterion

N_OBJECT = 4


def _information(rng, total: int) -> np.ndarray:
    A = rng.normal(size=(total, total))
    return A @ A.T + 0.2 * np.eye(total)


def _schur(G: np.ndarray, n_nuisance: int) -> np.ndarray:
    """The object block's precision once the nuisance is unknown: inv of the object block of inv(G)."""
    return np.linalg.inv(np.linalg.inv(G)[n_nuisance:, n_nuisance:])


def _evaluate(slack: CriterionSlack, v: np.ndarray):
    f = ca.Function("slack", [slack.variables], [slack.matrix, slack.objective, slack.rows])
    matrix, objective, rows = f(v)
    return np.asarray(matrix), float(objective), np.asarray(rows).ravel()


def _tril(L: np.ndarray) -> np.ndarray:
    return L[np.tril_indices(L.shape[0])]


@pytest.mark.parametrize("n_nuisance", [0, 3])
def test_the_e_slack_is_feasible_exactly_below_the_least_eigenvalue_of_the_schur_complement(n_nuisance):
    """Gs − t diag(0, I) = L Lᵀ holds with a real L for t just below λ_min(S), and no PSD matrix
    can be written so for t just above it; the objective is −t."""
    rng = np.random.default_rng(n_nuisance)
    G = _information(rng, N_OBJECT + n_nuisance)
    smallest = np.linalg.eigvalsh(_schur(G, n_nuisance))[0]
    shift = np.diag(np.r_[np.zeros(n_nuisance), np.ones(N_OBJECT)])
    slack = CriterionSlack(Criterion.E, N_OBJECT, n_nuisance)
    t = (1 - 1e-6) * smallest
    L = np.linalg.cholesky(G - t * shift)
    matrix, objective, rows = _evaluate(slack, np.r_[t, _tril(L)])
    np.testing.assert_allclose(matrix, G, rtol=0, atol=1e-10)
    assert objective == pytest.approx(-t) and rows.size == 0
    assert np.linalg.eigvalsh(G - (1 + 1e-6) * smallest * shift)[0] < 0


@pytest.mark.parametrize("n_nuisance", [0, 3])
def test_the_d_slack_objective_is_minus_log_det_of_the_schur_complement(n_nuisance):
    rng = np.random.default_rng(10 + n_nuisance)
    G = _information(rng, N_OBJECT + n_nuisance)
    slack = CriterionSlack(Criterion.D, N_OBJECT, n_nuisance)
    matrix, objective, _ = _evaluate(slack, _tril(np.linalg.cholesky(G)))
    np.testing.assert_allclose(matrix, G, rtol=0, atol=1e-10)
    assert objective == pytest.approx(-np.linalg.slogdet(_schur(G, n_nuisance))[1], rel=1e-10)


@pytest.mark.parametrize("n_nuisance", [0, 3])
def test_the_a_slack_objective_is_the_trace_of_the_schur_complements_inverse(n_nuisance):
    rng = np.random.default_rng(20 + n_nuisance)
    G = _information(rng, N_OBJECT + n_nuisance)
    L = np.linalg.cholesky(G)
    M = np.linalg.inv(L[n_nuisance:, n_nuisance:])
    slack = CriterionSlack(Criterion.A, N_OBJECT, n_nuisance)
    matrix, objective, rows = _evaluate(slack, np.r_[_tril(L), _tril(M)])
    np.testing.assert_allclose(matrix, G, rtol=0, atol=1e-10)
    np.testing.assert_allclose(rows, 0, atol=1e-10)
    assert objective == pytest.approx(np.trace(np.linalg.inv(_schur(G, n_nuisance))), rel=1e-10)


@pytest.mark.parametrize("criterion", list(Criterion))
def test_criterion_value_is_larger_for_more_information(criterion):
    """λ_min, log det and −trace G⁻¹ (NumPy's), each larger when information is added."""
    rng = np.random.default_rng(3)
    G = _information(rng, N_OBJECT)
    more = G + _information(rng, N_OBJECT)
    expected = {Criterion.E: np.linalg.eigvalsh(G)[0], Criterion.D: np.linalg.slogdet(G)[1],
                Criterion.A: -np.trace(np.linalg.inv(G))}[criterion]
    assert criterion_value(criterion, criteria(G)) == pytest.approx(expected, rel=1e-9)
    assert criterion_value(criterion, criteria(more)) > criterion_value(criterion, criteria(G))

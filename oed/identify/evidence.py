"""Blocked cross-validation: the evidence for a candidate effect against the current model.

The fitting part is cut into contiguous blocks (or given blocks: the poses of a static-pose log);
for each block the current model, with and without the candidate, is fitted to the other blocks
and predicts it. The evidence is a one-sided t-test on the per-block log ratios of the held-out
losses (:mod:`oed.identify.diagnose`, step 3). A delay is judged by a line search over delays
inside the cross-validation (:func:`delay_losses`), not by its first-order column.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

from oed.identify.estimate import (
    Fit,
    Regression,
    design_columns,
    pack_transforms,
    rigid_prediction,
    sensitivities,
    solve_normal_matrix,
    whitened,
)
from oed.identify.residuals import (
    ALPHA,
)
from oed.model.effects import ADDITIVE_ORDER, EFFECTS, TRANSFORM_ORDER

#: Contiguous blocks of the fitting part for cross-validation (fewer on short logs, see :func:`folds_for`).
FOLDS = 20
#: Fewest samples in one cross-validation block.
MIN_BLOCK_SAMPLES = 50


def folds_for(samples: int, folds: int) -> int:
    """Blocks for ``samples`` fit rows: ``folds``, fewer if a block would hold < MIN_BLOCK_SAMPLES (≥ 3)."""
    return int(max(min(folds, samples // MIN_BLOCK_SAMPLES), 3))


@dataclass(frozen=True)
class Candidate:
    """The cross-validated evidence for one candidate in one round."""

    name: str
    loss_reduction: float  # held-out loss reduction over all blocks, relative to the current model's
    t_statistic: float
    p_value: float
    threshold: float
    coefficients: np.ndarray
    included: str = ""  # why it is in the model from the start, whatever its evidence ('' if not)

    @property
    def supported(self) -> bool:
        return self.loss_reduction > 0 and self.p_value < self.threshold

    def evidence(self) -> dict:
        out = {"test": "blocked cross-validation, one-sided t-test on per-block log held-out loss ratios",
               "heldout_loss_reduction": self.loss_reduction, "t_statistic": self.t_statistic,
               "p_value": self.p_value, "p_threshold": self.threshold}
        if self.included:
            out["included"] = self.included
        return out


def base_columns(problem: Regression, current: Fit) -> tuple[np.ndarray, np.ndarray]:
    """Columns (M, 6, p) of the current model, linearised in its transforms, and the target."""
    X, y = design_columns(problem, current.effects, current.transforms)
    names, z = pack_transforms(current.effects, current.transforms)
    if names:
        rigid = rigid_prediction(problem, current.pi)
        X = np.concatenate([X, sensitivities(problem, names, z, rigid, current.transforms)], axis=2)
    return X, y


def candidate_columns(problem: Regression, current: Fit, name: str) -> np.ndarray:
    effect = EFFECTS[name]
    if effect.linear:
        return np.asarray(effect.columns(problem.ctx))
    return effect.screening_columns(current.prediction, problem.ctx)


def blocks_of(problem: Regression, folds) -> list[np.ndarray]:
    """The cross-validation blocks: ``folds`` contiguous blocks of the rows used, or ``folds``
    itself (a list of row-index arrays, such as the poses of a static-pose log), kept to the rows used."""
    if isinstance(folds, int | np.integer):
        return np.array_split(np.nonzero(problem.rows)[0], int(folds))
    return [block[problem.rows[block]] for block in folds if problem.rows[block].any()]


def block_statistics(problem: Regression, X: np.ndarray, y: np.ndarray, sigma: np.ndarray, folds: int):
    """Per block of the fit rows: normal matrix (K, p, p), right side (K, p), ‖y‖² (K,), whitened."""
    return normal_equations_by_block(X, y, blocks_of(problem, folds), sigma)


def normal_equations_by_block(X: np.ndarray, y: np.ndarray, blocks: list[np.ndarray], sigma: np.ndarray):
    """Per block (row-index arrays): normal matrix (K, p, p), right side (K, p), ‖y‖² (K,), whitened."""
    return _from_whitened(whitened(X, y, block, sigma) for block in blocks)


def _from_whitened(whitened_blocks):
    """Normal matrices (K, p, p), right sides (K, p) and ‖b‖² (K,) of whitened blocks (A_k, b_k),
    an iterable (a generator holds one block's copy at a time)."""
    N, v, s = [], [], []
    for A, b in whitened_blocks:
        N.append(A.T @ A)
        v.append(A.T @ b)
        s.append(b @ b)
    return np.array(N), np.array(v), np.array(s)


def heldout_losses(N, v, s, columns: np.ndarray | None = None) -> np.ndarray:
    """Held-out loss (K,) of each block for the model made of ``columns`` (indices; all when None),
    each block predicted by the fit to the other blocks."""
    if columns is not None:
        N, v = N[:, columns][:, :, columns], v[:, columns]
    return _leave_one_block_out(N, v, s)[0]


def _leave_one_block_out(N, v, s) -> tuple[np.ndarray, np.ndarray]:
    """(held-out loss (K,), training loss (K,)) of each block's fit to the other blocks, from the
    per-block normal matrices (K, p, p), right sides (K, p) and ‖y‖² (K,). The columns are
    normalised by every block's norms (:func:`~oed.identify.estimate.solve_normal_matrix`)."""
    total_N, total_v, total_s = N.sum(axis=0), v.sum(axis=0), s.sum()
    norms = np.sqrt(np.maximum(np.diag(total_N), 0.0))
    held, train = np.empty(len(s)), np.empty(len(s))
    for k in range(len(s)):
        Nk, vk = total_N - N[k], total_v - v[k]
        beta = solve_normal_matrix(Nk, vk, norms)[0]
        train[k] = (total_s - s[k]) - 2 * beta @ vk + beta @ Nk @ beta
        held[k] = s[k] - 2 * beta @ v[k] + beta @ N[k] @ beta
    return held, train


def heldout_t_test(base_losses: np.ndarray, candidate_losses: np.ndarray) -> tuple[float, float]:
    """(t, p): the one-sided t-test that a candidate predicts held-out blocks better than the base.

    On the per-block log ratios r_k = ln(L_base,k / L_candidate,k) (K,) of held-out losses (K,):
    t = mean(r) / (s(r) / √K), s the sample standard deviation, p = P(T_{K−1} ≥ t) (H0: mean ≤ 0).
    Ratios rather than differences: blocks differ in how much the motion excites an effect, and
    ratios are far more alike across blocks than differences.

    Zero spread (every block's ratio the same, r, up to rounding): the limit of t as the spread
    vanishes at that mean, t = +∞ and p = 0 for r > 0 (every block improves alike), t = −∞ and
    p = 1 for r < 0 (every block gets worse), and t = 0, p = 1/2 for r = 0 (the two predict every
    block alike: no evidence either way).
    """
    ratios = np.log(np.maximum(base_losses, 1e-300) / np.maximum(candidate_losses, 1e-300))
    mean, spread = float(ratios.mean()), float(ratios.std(ddof=1))
    if spread > 8 * np.finfo(float).eps * float(np.abs(ratios).max()):  # above rounding: a spread
        t_stat = mean / (spread / np.sqrt(len(ratios)))
    else:
        t_stat = float(np.sign(mean)) * np.inf if mean != 0 else 0.0
    return float(t_stat), float(stats.t.sf(t_stat, len(ratios) - 1))


def candidate_from_losses(name, base_losses, candidate_losses, threshold, coefficients) -> Candidate:
    """The evidence of a candidate from its per-block held-out losses and those of the current model
    (:func:`heldout_t_test`)."""
    t_stat, p_value = heldout_t_test(base_losses, candidate_losses)
    relative = float((base_losses - candidate_losses).sum() / max(base_losses.sum(), 1e-300))
    return Candidate(name=name, loss_reduction=relative, t_statistic=float(t_stat), p_value=p_value,
                     threshold=threshold, coefficients=np.asarray(coefficients, dtype=float))


def delay_grid(rate: float, fit_samples: int, folds: int) -> np.ndarray:
    """Delays (s) the line search tries: ± a quarter sample to a quarter of a block, geometric.

    The range is the log's own: a delay longer than a fraction of a cross-validation block
    would be judged on the block's neighbours rather than on itself.
    """
    longest = max(fit_samples / (4.0 * folds), 1.0)
    samples = np.geomspace(0.25, longest, int(np.ceil(8 * np.log2(4 * longest))) + 1)
    return np.r_[-samples[::-1], samples] / rate


def delay_losses(problem: Regression, current: Fit, base: np.ndarray, y: np.ndarray, sigma: np.ndarray,
                  folds: int) -> tuple[np.ndarray, np.ndarray]:
    """Held-out losses (K,) of the current model with a delay, and the delay's screening coefficient.

    For each delay d of :func:`delay_grid` the candidate column is the exact change that d makes,
    ``shift(p, d) − p`` of the current prediction p (its coefficient near 1 when d is right), so a
    delay that is a sizeable part of the motion's period is represented as well as a small one.
    Within each fold the delay is chosen on the other blocks only (the smallest training loss),
    then predicts the held-out block: a line search inside the cross-validation. The
    coefficient returned is d·c at the delay the whole fitting part prefers, a start for
    Gauss–Newton in the delay's units (:meth:`~oed.model.effects.delay.Delay.from_screening`).
    """
    from oed.model.signals import shift

    blocks = blocks_of(problem, folds)
    grid = delay_grid(problem.ctx.rate, int(problem.rows.sum()), len(blocks))
    prediction = current.prediction
    # the base columns' normal equations once; each delay adds one column, so only its products
    weighted_blocks = [whitened(base, y, block, sigma) for block in blocks]
    N_base, v_base, s = _from_whitened(weighted_blocks)
    p = base.shape[2]
    N, v = np.zeros((len(blocks), p + 1, p + 1)), np.zeros((len(blocks), p + 1))
    N[:, :p, :p], v[:, :p] = N_base, v_base
    total_s = s.sum()
    train = np.empty((len(grid), len(blocks)))
    held = np.empty((len(grid), len(blocks)))
    whole = np.empty(len(grid))
    coefficient = np.empty(len(grid))
    for i, d in enumerate(grid):
        column = shift(prediction, d * problem.ctx.rate) - prediction  # (M, 6)
        for k, (block, (A, b)) in enumerate(zip(blocks, weighted_blocks, strict=True)):
            c = (column[block] * (1.0 / sigma)).reshape(-1)  # as whitened() weighs
            N[k, :p, p] = N[k, p, :p] = A.T @ c
            N[k, p, p], v[k, p] = c @ c, c @ b
        total_N, total_v = N.sum(axis=0), v.sum(axis=0)
        beta_all = solve_normal_matrix(total_N, total_v)[0]
        whole[i] = total_s - beta_all @ total_v
        coefficient[i] = beta_all[-1]
        held[i], train[i] = _leave_one_block_out(N, v, s)
    chosen = np.argmin(train, axis=0)
    best = int(np.argmin(whole))
    return held[chosen, np.arange(len(blocks))], np.array([grid[best] * coefficient[best]])


def screen(problem: Regression, current: Fit, candidates: list[str], folds: int) -> list[Candidate]:
    """Cross-validated evidence for each candidate against the current model (module doc, step 3)."""
    sigma = current.sigma
    base, y = base_columns(problem, current)
    extra = [candidate_columns(problem, current, name) for name in candidates]
    X = np.concatenate([base] + extra, axis=2)
    N, v, s = block_statistics(problem, X, y, sigma, folds)
    p_base = base.shape[2]
    base_index = np.arange(p_base)
    base_losses = heldout_losses(N, v, s, base_index)
    threshold = ALPHA / max(len(candidates), 1)
    out, start = [], p_base
    for name, columns in zip(candidates, extra, strict=True):
        index = np.r_[base_index, np.arange(start, start + columns.shape[2])]
        start += columns.shape[2]
        if name == "delay":  # the delay itself, not its first-order column (see delay_losses)
            candidate_losses, coefficients = delay_losses(problem, current, base, y, sigma, folds)
            out.append(candidate_from_losses(name, base_losses, candidate_losses, threshold, coefficients))
            continue
        candidate_losses = heldout_losses(N, v, s, index)
        total = solve_normal_matrix(N.sum(axis=0)[np.ix_(index, index)], v.sum(axis=0)[index])[0]
        out.append(candidate_from_losses(name, base_losses, candidate_losses, threshold, total[p_base:]))
    return out


def ordered(effects) -> tuple[str, ...]:
    return tuple(n for n in TRANSFORM_ORDER + ADDITIVE_ORDER if n in effects)



"""Blocked cross-validation against independent references: the held-out losses against an explicit
leave-one-block-out least-squares fit, the evidence's p-value against SciPy's one-sided t-test, the
threshold divided among the candidates, and the delay's line search chosen on the training blocks."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy import stats
from support import linear_problem

from oed.identify.estimate import fit
from oed.identify.evidence import (
    block_statistics,
    blocks_of,
    candidate_from_losses,
    delay_grid,
    delay_losses,
    heldout_losses,
    heldout_t_test,
    screen,
)
from oed.identify.residuals import ALPHA
from oed.model.signals import shift

RATE = 100.0
M = 600
FOLDS = 6
SIGMA = np.r_[np.full(3, 0.1), np.full(3, 0.01)]


def _problem(seed=0, bias=0.0, delay_samples=0.0):
    return linear_problem(seed, M, RATE, SIGMA, bias=bias, delay_samples=delay_samples)[0]


def _leave_one_block_out(problem, X, y, blocks):
    """Held-out loss of each block for the least-squares fit (numpy's) to the other blocks."""
    used = np.concatenate(blocks)
    out = []
    for block in blocks:
        train = np.setdiff1d(used, block)
        A = (X[train] / SIGMA[None, :, None]).reshape(-1, X.shape[2])
        b = (y[train] / SIGMA).reshape(-1)
        beta = np.linalg.lstsq(A, b, rcond=None)[0]
        r = (y[block] - X[block] @ beta) / SIGMA
        out.append(float(np.sum(r**2)))
    return np.array(out)


def test_heldout_losses_are_those_of_an_explicit_leave_one_block_out_fit():
    problem = _problem(bias=0.5)
    X = np.concatenate([problem.Y, np.broadcast_to(np.eye(6), (M, 6, 6))], axis=2)
    blocks = blocks_of(problem, FOLDS)
    assert len(blocks) == FOLDS and np.array_equal(np.concatenate(blocks), np.nonzero(problem.rows)[0])
    N, v, s = block_statistics(problem, X, problem.wrench, SIGMA, FOLDS)
    for columns in (np.arange(10), np.arange(16)):
        reference = _leave_one_block_out(problem, X[:, :, columns], problem.wrench, blocks)
        np.testing.assert_allclose(heldout_losses(N, v, s, columns), reference, rtol=1e-8)


def test_a_column_only_the_held_out_block_holds_is_not_estimated_from_the_others():
    """A mode's free response lives at the log's start: a column that decays within the first
    block to 3e-7 of its size. Held out with that block, the other blocks do not determine its
    coefficient, which is then 0 (the block is predicted as by numpy's lstsq on the other blocks
    without the column); normalised by the other blocks' traces of it alone, it had been scaled
    up and predicted that block 1e9 times worse (on panda_optoforce's two-mode fit, 4e18 times).
    Every other block, whose fit sees the start, keeps it."""
    problem = _problem(bias=0.5)
    t = problem.ctx.t - problem.ctx.t[0]
    ringing = np.exp(-t / 0.06)[:, None] * np.sin(2 * np.pi * 15 * t)[:, None] * np.ones(6)  # (M, 6)
    X = np.concatenate([problem.Y, np.broadcast_to(np.eye(6), (M, 6, 6)), ringing[:, :, None]], axis=2)
    y = problem.wrench + 3.0 * ringing
    blocks = blocks_of(problem, FOLDS)
    assert np.abs(ringing[blocks[1][0]:]).max() < 1e-6  # next to nothing past the first block
    N, v, s = block_statistics(problem, X, y, SIGMA, FOLDS)
    losses = heldout_losses(N, v, s)
    first = _leave_one_block_out(problem, X[:, :, :16], y, blocks)[0]
    np.testing.assert_allclose(losses[0], first, rtol=1e-6)
    np.testing.assert_allclose(losses[1:], _leave_one_block_out(problem, X, y, blocks)[1:], rtol=1e-8)


def test_the_evidence_is_scipys_one_sided_t_test_on_the_log_loss_ratios():
    rng = np.random.default_rng(4)
    base = rng.uniform(1.0, 2.0, 12)
    better = base * np.exp(-rng.normal(0.05, 0.1, 12))
    candidate = candidate_from_losses("bias", base, better, 0.004, np.zeros(6))
    reference = stats.ttest_1samp(np.log(base / better), 0.0, alternative="greater")
    assert candidate.t_statistic == pytest.approx(reference.statistic, rel=1e-10)
    assert candidate.p_value == pytest.approx(reference.pvalue, rel=1e-10)
    assert candidate.loss_reduction == pytest.approx(1 - better.sum() / base.sum(), rel=1e-12)


def test_the_one_heldout_t_test_is_scipys_and_decides_zero_spread_by_its_limits():
    """Effects, the kinematic sources and the mode against a delay share one test: SciPy's one-sided
    t-test on the log loss ratios; where every block's ratio is the same (zero spread), the limit
    of t as the spread vanishes: +∞ (p = 0) for a positive ratio, −∞ (p = 1) for a negative one
    (SciPy's own values there), and t = 0, p = 1/2 for identical losses (SciPy: undefined)."""
    from oed.identify.sources import _significant

    rng = np.random.default_rng(8)
    base = rng.uniform(1.0, 2.0, 15)
    for shift_ in (0.05, 0.0, -0.05):
        candidate = base * np.exp(-rng.normal(shift_, 0.1, 15))
        reference = stats.ttest_1samp(np.log(base / candidate), 0.0, alternative="greater")
        t_stat, p_value = heldout_t_test(base, candidate)
        assert t_stat == pytest.approx(reference.statistic, rel=1e-10)
        assert p_value == pytest.approx(reference.pvalue, rel=1e-10)
    for ratio, expected_t, expected_p in ((0.2, np.inf, 0.0), (-0.2, -np.inf, 1.0), (0.0, 0.0, 0.5)):
        candidate = base * np.exp(-ratio)
        assert heldout_t_test(base, candidate) == (expected_t, expected_p)
        if ratio:  # SciPy's limit (its rounding leaves a spread of 1e-17, and it warns of precision loss)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                reference = stats.ttest_1samp(np.full(15, ratio), 0.0, alternative="greater").pvalue
            assert reference == pytest.approx(expected_p, abs=1e-100)
        evidence = candidate_from_losses("bias", base, candidate, 0.01, np.zeros(6))
        assert (evidence.t_statistic, evidence.p_value) == (expected_t, expected_p)
        assert evidence.supported == (ratio > 0)
        assert _significant(base, candidate, 0.01) == (ratio > 0, expected_p)


def test_screen_scores_each_candidate_by_its_leave_one_block_out_fits_at_alpha_over_the_candidates():
    """The losses of the current model and of model + candidate against explicit refits, the p-value
    against SciPy's, and the level ALPHA divided by the number of candidates (Bonferroni)."""
    problem = _problem(seed=1, bias=0.3)
    current = fit(problem, (), SIGMA)
    out = screen(problem, current, ["bias", "drift"], FOLDS)
    blocks = blocks_of(problem, FOLDS)
    base = _leave_one_block_out(problem, problem.Y, problem.wrench, blocks)
    t = problem.ctx.t - problem.ctx.t[0]
    extra = {"bias": np.broadcast_to(np.eye(6), (M, 6, 6)), "drift": np.eye(6)[None] * t[:, None, None]}
    for candidate in out:
        X = np.concatenate([problem.Y, extra[candidate.name]], axis=2)
        losses = _leave_one_block_out(problem, X, problem.wrench, blocks)
        reference = stats.ttest_1samp(np.log(base / losses), 0.0, alternative="greater")
        assert candidate.p_value == pytest.approx(reference.pvalue, rel=1e-6, abs=1e-300)
        assert candidate.loss_reduction == pytest.approx(1 - losses.sum() / base.sum(), rel=1e-6)
        assert candidate.threshold == ALPHA / 2
    assert out[0].supported  # a 0.3 σ bias over 580 rows: found


def test_the_delay_is_chosen_on_the_training_blocks_only():
    """The line search's held-out losses: for each block, the delay of the grid with the least loss
    on the other blocks, scored on that block (an explicit refit per block and delay)."""
    problem = _problem(seed=2, delay_samples=0.6)
    current = fit(problem, (), SIGMA)
    held, _ = delay_losses(problem, current, problem.Y, problem.wrench, SIGMA, FOLDS)
    blocks = blocks_of(problem, FOLDS)
    grid = delay_grid(RATE, int(problem.rows.sum()), FOLDS)
    used = np.concatenate(blocks)
    reference = []
    for block in (blocks[0], blocks[3]):  # two blocks keep it cheap (a refit per delay of the grid)
        train = np.setdiff1d(used, block)
        best = None
        for d in grid:
            column = shift(current.prediction, d * RATE) - current.prediction
            X = np.concatenate([problem.Y, column[:, :, None]], axis=2)
            A = (X[train] / SIGMA[None, :, None]).reshape(-1, X.shape[2])
            b = (problem.wrench[train] / SIGMA).reshape(-1)
            beta = np.linalg.lstsq(A, b, rcond=None)[0]
            train_loss = float(np.sum((A @ beta - b) ** 2))
            if best is None or train_loss < best[0]:
                r = (problem.wrench[block] - X[block] @ beta) / SIGMA
                best = (train_loss, float(np.sum(r**2)))
        reference.append(best[1])
    np.testing.assert_allclose(held[[0, 3]], reference, rtol=1e-6)

"""How many modes: one shared mode, or up to three with a gain per axis, chosen by blocked
cross-validation.

A grasp compliant about three hinges rings at three frequencies, each mode reaching the axes its
hinge passes through. The loop adds ``flexible`` when its per-axis screening counts
(:mod:`oed.identify.evidence`); this module then fits it with one shared mode (θ of length 2, the
simple case) and, one at a time, with 2 and 3 modes with per-axis gains
(:mod:`oed.model.effects.flexible`). A further mode is kept only when the model with it predicts
held-out blocks significantly better than the one without (the same blocked cross-validation and
one-sided t-test at ALPHA as every other decision; both models linearised in all their
parameters, so each fold re-estimates everything). No threshold on a peak or a frequency decides.

Each new mode is started from every seed — the residual's spectral peaks
(:func:`~oed.identify.residuals.spectral_peaks`), the frequencies the axes' screening coefficients
point at, and a grid from 0.5 Hz to 0.4 × the rate — with its gains by least squares against the
residual; the few best by that linear gain are evaluated exactly and the lowest loss is refined
by Gauss–Newton (a spectral seed alone can trap Gauss–Newton: the grid stays).
"""

from __future__ import annotations

import numpy as np

from oed.identify.estimate import (
    Fit,
    Regression,
    design_columns,
    evaluate_loss,
    fit,
    noise_sigma,
    solve_normal_matrix,
    whitened,
)
from oed.identify.evidence import (
    Candidate,
    base_columns,
    block_statistics,
    candidate_from_losses,
    heldout_losses,
    ordered,
)
from oed.identify.residuals import ALPHA, spectral_peaks
from oed.model.effects import EFFECTS
from oed.model.effects.flexible import MAX_MODES, modes_of, theta_of
from oed.model.signals import flexible_filter

#: Damping ratios a new mode is started at.
SEED_DAMPING = (0.03, 0.1, 0.3)
#: Starts of a new mode evaluated exactly (the best by the linearised gain).
EXACT_STARTS = 6


def cv_losses(problem: Regression, result: Fit, sigma: np.ndarray, folds) -> np.ndarray:
    """Per-block held-out losses (K,) of a model linearised in all its parameters (the screening's
    columns of the current model), whitened by ``sigma``.

    The modes' free responses from their initial states are held at their fit on all blocks: they
    decay within the first blocks, so a fold without the first block would extrapolate them from
    their faint tails (a held-out loss of 10⁸); both models compared keep theirs the same way.
    """
    X, y = base_columns(problem, result)
    free = EFFECTS["flexible"].free_columns(result.transforms["flexible"], problem.ctx)
    X_design, _ = design_columns(problem, result.effects, result.transforms)
    A, b = whitened(X_design, y, problem.rows, sigma)
    beta = solve_normal_matrix(A.T @ A, A.T @ b)[0]
    first, count = X_design.shape[2] - free.shape[2], free.shape[2]
    y = y - free @ beta[first:]
    X = np.delete(X, np.arange(first, first + count), axis=2)
    N, v, s = block_statistics(problem, X, y, sigma, folds)
    return heldout_losses(N, v, s, np.arange(X.shape[2]))


def seeds(problem: Regression, current: Fit, coefficients: np.ndarray, known: list[float]) -> list[float]:
    """Frequencies (Hz) a new mode is started from: the residual's spectral peaks, the axes'
    screening frequencies, the modes found so far, and a grid (0.5 Hz to 0.4 × the rate)."""
    rows = problem.rows
    peaks = [p["frequency_hz"] for p in spectral_peaks(current.residual(problem)[rows], current.sigma,
                                                       problem.ctx.rate, count=6)]
    axes = EFFECTS["flexible"].axis_frequencies(coefficients) if len(coefficients) == 12 else []
    grid = list(np.geomspace(0.5, 0.4 * problem.ctx.rate, 16))
    top = 0.45 * problem.ctx.rate
    return [f for f in peaks + axes + known + grid if 0.05 < f < top]


def _new_mode_starts(problem: Regression, current: Fit, previous: list, frequencies: list[float],
                     sigma) -> list[np.ndarray]:
    """θ of the previous modes plus one new mode at each seed, its gains by least squares on the
    current residual; the EXACT_STARTS best by that linear gain."""
    rows = problem.rows
    rigid = problem.Y @ current.pi
    residual = current.residual(problem)[rows] / sigma
    scored = []
    for f in frequencies:
        for z in SEED_DAMPING:
            change = (flexible_filter(rigid, problem.ctx.rate, f, z) - rigid)[rows] / sigma
            energy = np.sum(change**2, axis=0)
            gains = np.where(energy > 0, np.sum(change * residual, axis=0) / np.maximum(energy, 1e-300), 0.0)
            gain = float(np.sum(gains * np.sum(change * residual, axis=0)))
            scored.append((gain, f, z, gains))
    scored.sort(key=lambda item: -item[0])
    return [theta_of(previous + [(f, z, g)]) for _, f, z, g in scored[:EXACT_STARTS]]


def _pursuit_start(problem: Regression, base: Fit, frequencies: list[float], count: int,
                   sigma: np.ndarray) -> np.ndarray:
    """``count`` modes picked one after another (matching pursuit) against the residual of the model
    without a mode: each the seed whose per-axis least-squares gains lower it most, its share then
    taken out. Independent of the modes fitted so far (a first mode that landed as an overdamped
    filter would otherwise carry into every start)."""
    rows = problem.rows
    rigid = problem.Y @ base.pi
    residual = base.residual(problem)[rows] / sigma
    picked = []
    changes = {(f, z): (flexible_filter(rigid, problem.ctx.rate, f, z) - rigid)[rows] / sigma
               for f in frequencies for z in SEED_DAMPING}
    for _ in range(count):
        best = None
        for (f, z), change in changes.items():
            if any(abs(np.log(f / p[0])) < 0.05 for p in picked):
                continue
            energy = np.maximum(np.sum(change**2, axis=0), 1e-300)
            gains = np.sum(change * residual, axis=0) / energy
            gain = float(np.sum(gains * np.sum(change * residual, axis=0)))
            if best is None or gain > best[0]:
                best = (gain, f, z, gains)
        if best is None:
            break
        picked.append(best[1:])
        residual = residual - changes[(best[1], best[2])] * best[3]
    return theta_of(picked)


def choose_modes(problem: Regression, current: Fit, candidate: Candidate,
                 folds) -> tuple[Fit, dict, list[Fit]]:
    """``current`` with ``flexible`` added: one shared mode, or more modes while a further one
    predicts held-out blocks significantly better (module doc). Returns (the fit, the selection
    for the report: per number of modes its loss and evidence, the fit of each number of modes
    tried)."""
    effects = ordered(current.effects + ("flexible",))
    sigma = noise_sigma(current, problem)
    effect = EFFECTS["flexible"]
    starts = effect.starts(candidate.coefficients, problem.ctx)
    losses = [evaluate_loss(problem, effects, dict(current.transforms, flexible=theta), sigma)
              for theta in starts]
    chosen = fit(problem, effects, sigma, dict(current.transforms, flexible=starts[int(np.argmin(losses))]))
    chosen_losses = cv_losses(problem, chosen, sigma, folds)
    fits = [chosen]
    tried = [{"modes": 1, "loss": chosen.loss,
              "frequency_hz": effect.parameters(chosen.transforms["flexible"])["frequency_hz"], "kept": True}]
    for count in range(2, MAX_MODES + 1):
        previous = [(f, z, g) for f, z, g in modes_of(chosen.transforms["flexible"])]
        known = [f for f, _, _ in previous]
        frequencies = seeds(problem, chosen, candidate.coefficients, [])
        frequencies = [f for f in frequencies if all(abs(np.log(f / k)) > 0.05 for k in known)]
        starts = _new_mode_starts(problem, chosen, previous, frequencies, sigma)
        starts.append(_pursuit_start(problem, current, seeds(problem, current, candidate.coefficients, []),
                                     count, sigma))
        if not starts:
            break
        losses = [evaluate_loss(problem, effects, dict(chosen.transforms, flexible=theta), sigma)
                  for theta in starts]
        more = fit(problem, effects, sigma, dict(chosen.transforms, flexible=starts[int(np.argmin(losses))]))
        more_losses = cv_losses(problem, more, sigma, folds)
        fits.append(more)
        evidence = candidate_from_losses("flexible", chosen_losses, more_losses, ALPHA, np.zeros(0))
        kept = bool(evidence.supported and more.loss < chosen.loss)
        tried.append({"modes": count, "loss": more.loss,
                      "frequency_hz": effect.parameters(more.transforms["flexible"])["frequency_hz"],
                      "kept": kept, **evidence.evidence()})
        if not kept:
            break
        chosen, chosen_losses = more, more_losses
    selection = {"test": "blocked cross-validation of k + 1 modes against k, one-sided t-test on per-block "
                         "log held-out loss ratios (both models linearised in all their parameters)",
                 "modes": len(modes_of(chosen.transforms["flexible"])), "tried": tried}
    return chosen, selection, fits

"""Effects the data determine, or none; and a mode at its damping bound against the delay it acts as.

An effect that counted in the screening (:mod:`oed.identify.evidence`) is added only when its
joint fit determines it (:func:`undetermined`: finite standard deviations, a size that stands
out of them, a gain inside its prior, a mode's free response inside the measured wrench). A
flexible mode at ζ → 1 is a low-pass, which in the motion's band is a lag: it is compared with a
delay by the same blocked cross-validation, and the simpler one that predicts as well is kept
(:func:`flexible_or_delay`).
"""

from __future__ import annotations

import numpy as np

from oed.identify.estimate import (
    Fit,
    Regression,
    design_columns,
    evaluate_loss,
    fit,
    solve_normal_matrix,
    whitened,
)
from oed.identify.evidence import (
    block_statistics,
    blocks_of,
    candidate_from_losses,
    delay_grid,
    heldout_losses,
    ordered,
)
from oed.identify.residuals import (
    ALPHA,
    motion_band,
)
from oed.model.effects import EFFECTS
from oed.model.effects.flexible import modes_of

#: A damping ratio this close to its bound of 1 is at the bound: the mode acts as a filter.
DAMPING_BOUND = 0.99


def _fold_losses(problem: Regression, result: Fit, folds: int) -> np.ndarray:
    """Per-block held-out losses (K,) of a model, its transforms held at their fitted θ."""
    X, y = design_columns(problem, result.effects, result.transforms)
    N, v, s = block_statistics(problem, X, y, result.sigma, folds)
    return heldout_losses(N, v, s, np.arange(X.shape[2]))


def equivalent_lag(frequency_hz: float, damping_ratio: float, band_hz: float) -> float:
    """The lag (s) that a mode's transfer H(s) = (2ζω s + ω²)/(s² + 2ζω s + ω²) acts as at ``band_hz``:
    −arg H(2πj f)/(2π f)."""
    omega, s = 2 * np.pi * frequency_hz, 2j * np.pi * band_hz
    response = (2 * damping_ratio * omega * s + omega**2) / (s**2 + 2 * damping_ratio * omega * s + omega**2)
    return float(-np.angle(response) / (2 * np.pi * band_hz))


def flexible_or_delay(problem: Regression, current: Fit, folds: int) -> tuple[Fit, dict | None]:
    """A flexible mode at its damping bound against a delay: the simpler one that predicts as well.

    At ζ → 1 the mode is a low-pass, and in the motion's band a low-pass acts as a lag. The
    model with the mode replaced by a delay (one parameter, where the mode has two and the
    initial states twelve) is fitted from the mode's equivalent lag; both are scored by the
    same blocked cross-validation, and the delay is kept unless the mode predicts held-out
    blocks significantly better (one-sided t-test at ALPHA). Returns (the model kept, the
    comparison for the report), or (current, None) when the mode is not at its bound.
    """
    parameters = EFFECTS["flexible"].parameters(current.transforms["flexible"])
    if len(parameters["frequency_hz"]) > 1:  # several modes: each lightly damped where it was needed
        return current, None
    frequency, damping = parameters["frequency_hz"][0], parameters["damping_ratio"][0]
    if damping < DAMPING_BOUND:
        return current, None
    band = motion_band(current.prediction[problem.rows], current.sigma, problem.ctx.rate)
    lag = equivalent_lag(frequency, damping, band)
    effects = ordered(tuple(e for e in current.effects if e != "flexible") + ("delay",))
    transforms = {k: v for k, v in current.transforms.items() if k != "flexible"}
    # started from the mode's equivalent lag and from the best delay of the line search's grid
    starts = np.r_[lag, delay_grid(problem.ctx.rate, int(problem.rows.sum()), len(blocks_of(problem, folds)))]
    losses = [evaluate_loss(problem, effects, dict(transforms, delay=np.array([d])), current.sigma)
              for d in starts]
    start = starts[int(np.argmin(losses))]
    delayed = fit(problem, effects, current.sigma, dict(transforms, delay=np.array([start])))
    mode_losses, delay_losses = _fold_losses(problem, current, folds), _fold_losses(problem, delayed, folds)
    evidence = candidate_from_losses("flexible", delay_losses, mode_losses, ALPHA, np.zeros(0))
    kept = "flexible" if evidence.supported else "delay"
    comparison = {"test": "blocked cross-validation of the mode against a delay, one-sided t-test that the "
                          "mode predicts better", "frequency_hz": frequency, "damping_ratio": damping,
                  "equivalent_lag_s": lag, "motion_band_hz": band,
                  "delay_s": float(delayed.transforms["delay"][0]),
                  "heldout_loss_reduction_of_mode": evidence.loss_reduction, "p_value": evidence.p_value,
                  "kept": kept}
    return (current if kept == "flexible" else delayed), comparison


def free_response_excess(problem: Regression, result: Fit) -> float:
    """The largest ratio, over the six axes, of a mode's free response from its fitted initial
    state (on the rows used) to the measured wrench's own range there; 0 without a mode."""
    if "flexible" not in result.transforms:
        return 0.0
    X, y = design_columns(problem, result.effects, result.transforms)
    A, b = whitened(X, y, problem.rows, result.sigma)
    beta = solve_normal_matrix(A.T @ A, A.T @ b)[0]
    free = EFFECTS["flexible"].free_columns(result.transforms["flexible"], problem.ctx)
    response = (free @ beta[-free.shape[2]:])[problem.rows]
    span = np.ptp(problem.wrench[problem.rows], axis=0)
    return float(np.max(np.abs(response).max(axis=0) / np.maximum(span, 1e-300)))


def _resolvable_band(problem: Regression) -> tuple[float, float]:
    """(lowest, highest) frequency (Hz) a mode fitted to ``problem``'s rows can be told at: one period
    over the time the rows span (a slower "mode" is a trend, a drift's or a bias's), and the Nyquist
    frequency of the grid (a faster one aliases)."""
    t = problem.ctx.t[problem.rows]
    span = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    return (1.0 / span if span > 0 else np.inf), 0.5 * problem.ctx.rate


def undetermined(result: Fit, name: str, problem: Regression | None = None) -> str | None:
    """Why the fit does not determine effect ``name`` (None when it does).

    An effect is kept only when every standard deviation of its parameters is finite and its size
    stands out of its own uncertainty: the Wald statistic θᵀ Σ⁺ θ of its distance from "no
    effect" exceeds its number of parameters (for one parameter, |θ| > σ). A flexible mode also needs its
    frequency determined (σ of ln f below 1, i.e. σ_f < f) and, given ``problem``, its free
    response from the fitted initial state within the measured wrench's range
    (:func:`free_response_excess`). A scale whose gains leave three
    prior standard deviations (:data:`~oed.model.effects.scale.GAIN_PRIOR_STD`) contradicts its
    prior: the data ask for something other than a calibration error.
    """
    from oed.model.effects import GAIN_PRIOR_STD

    theta, covariance = _parameters_and_covariance(result, name)
    if not (np.all(np.isfinite(covariance)) and np.all(np.isfinite(theta))):
        return "a standard deviation of its parameters is infinite or undefined"
    if name == "flexible":
        step = 2 if len(theta) == 2 else 8  # θ = [ln f, logit ζ] or, per mode, [ln f, logit ζ, gains]
        for k in range(0, len(theta), step):
            std_log_f = float(np.sqrt(max(covariance[k, k], 0.0)))
            if not std_log_f < 1.0:
                which = "its frequency" if len(theta) == 2 else f"mode {k // step + 1}'s frequency"
                return f"{which} is not determined (σ of ln f = {std_log_f:.3g} ≥ 1: σ_f > f)"
        if problem is not None:
            resolvable = _resolvable_band(problem)
            for k, (frequency, _, _) in enumerate(modes_of(theta)):
                if not resolvable[0] < frequency < resolvable[1]:
                    which = "its frequency" if len(theta) == 2 else f"mode {k + 1}'s frequency"
                    return (f"{which} ({frequency:.3g} Hz) lies outside what the samples resolve "
                            f"({resolvable[0]:.3g} Hz, one period over the fitted time, to "
                            f"{resolvable[1]:.3g} Hz, half the sampling rate)")
        excess = 0.0 if problem is None else free_response_excess(problem, result)
        if excess > 1.0:  # a transient larger than everything measured is not a fit of the data
            return (f"its free response from the fitted initial state is {excess:.3g}× the measured "
                    "wrench's range")
        return None
    if name == "scale" and np.abs(theta).max() > 3 * GAIN_PRIOR_STD:
        gain = float(np.exp(theta[np.argmax(np.abs(theta))]))
        return (f"a gain of {gain:.3g} lies beyond three standard deviations of the gain prior "
                f"(ln s ~ N(0, {GAIN_PRIOR_STD:g}²)): not a calibration error")
    size = float(np.linalg.norm(theta))
    if size == 0.0:
        return "its parameters are zero"
    # The Wald statistic θᵀ Σ⁺ θ against its number of parameters k, what noise alone gives on
    # average (χ²_k has mean k); for one parameter, |θ| > σ. Measured in θ's own covariance, a
    # direction the data hardly see (a common torque gain against the COM's size) weighs by what
    # the data say of it, rather than spreading its variance over the effect's whole size.
    wald = _wald(theta, covariance)
    if not wald > len(theta):
        direction = theta / size
        std = float(np.sqrt(max(direction @ covariance @ direction, 0.0)))
        return (f"its size ({size:.3g}) is within its standard deviation ({std:.3g} along it; "
                f"θᵀ Σ⁺ θ = {wald:.3g}, not above its {len(theta)} parameters)")
    return None


def wald_per_parameter(result: Fit, name: str) -> float:
    """θᵀ Σ⁺ θ / k of effect ``name``'s k parameters θ in the fit's covariance Σ (data only): how far
    the effect stands from "none" in its own uncertainty, per parameter (about 1 for pure noise).
    Σ⁺ keeps every direction with positive variance, down to rounding (a direction the log does
    not see has none in the pseudo-inverse covariance, and no say here)."""
    theta, covariance = _parameters_and_covariance(result, name)
    if not (np.all(np.isfinite(covariance)) and np.all(np.isfinite(theta))):
        return 0.0
    return _wald(theta, covariance) / len(theta)


def _parameters_and_covariance(result: Fit, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Effect ``name``'s θ (k,) and its data-only covariance (k, k) in ``result``."""
    layout = result.layout[name]
    theta = result.linear[name] if EFFECTS[name].linear else result.transforms[name]
    return np.asarray(theta, dtype=float), result.covariance[layout, layout]


def _wald(theta: np.ndarray, covariance: np.ndarray) -> float:
    """θᵀ Σ⁺ θ over the directions of Σ with positive variance, down to rounding (finite inputs)."""
    values, vectors = np.linalg.eigh(0.5 * (covariance + covariance.T))
    keep = values > len(theta) * np.finfo(float).eps * max(float(values.max()), 0.0)
    projections = vectors[:, keep].T @ theta
    return float(np.sum(projections**2 / values[keep]))



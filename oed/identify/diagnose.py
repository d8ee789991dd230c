"""The measured-data loop: estimate, find what the model lacks, add it, report before and after.

1. The log is split in time: the last ``holdout`` fraction is held out and never used to
   choose an effect or fit a parameter; it only scores the models (contract).
2. The rigid body is fitted to the first part (:mod:`oed.estimate`).
3. Every candidate effect is tested by **blocked cross-validation** on the first part:
   it is cut into ``folds`` contiguous blocks; for each block the current model, with and
   without the candidate, is fitted to the other blocks and predicts the block. The
   candidate's columns are its first-order change of the logged wrench about "no effect"
   (:mod:`oed.effects`); the current model's transforms enter with their sensitivities,
   so every fold re-estimates everything jointly. Blocks, not samples, are the unit:
   the residual is autocorrelated, so a random split or a likelihood ratio over all
   samples would overstate the evidence. The evidence of a candidate is a one-sided
   t-test on the per-block log ratios of the held-out losses without and with it; a candidate counts only if
   its p-value is below ALPHA divided by the number of candidates (Bonferroni).
4. The candidate with the largest held-out loss reduction among those that count is
   added; everything is refitted jointly (Gauss–Newton from the screening estimate).
5. The effects added before are tested again against the model without each (backward
   step): one that no longer counts now that others explain the data is taken out.
6. Repeat until no candidate counts. The final residual's whiteness (:mod:`oed.residuals`)
   says whether something remains ``unexplained``.

Nothing here prints or plots; :func:`diagnose` returns a :class:`Diagnosis`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from oed.errors import LogError, OedError
from oed.identify import static
from oed.identify.effects import ADDITIVE_ORDER, EFFECTS, TRANSFORM_ORDER, Context, apply_transforms
from oed.identify.estimate import (
    Fit,
    Problem,
    design_columns,
    evaluate_loss,
    fit,
    is_physical,
    noise_sigma,
    pack_transforms,
    physical_covariance,
    physically_consistent,
    regressor_of,
    rigid_prediction,
    sensitivities,
    solve_normal_matrix,
    whitened,
)
from oed.identify.kinematics import LogMotion, log_motion, robot_for_log
from oed.identify.logs import MeasuredLog
from oed.identify.residuals import (
    ALPHA,
    Whiteness,
    autocorrelation,
    cross_correlation,
    motion_band,
    spectral_peaks,
    whiteness,
)
from oed.identify.sources import SourceChoice, choose_sources, gravity_only, motion_for
from oed.model.wrench import inertia_matrix

#: The largest fraction of a log that may be held out (the rest must still fit the model).
MAX_HOLDOUT = 0.9
#: Contiguous blocks of the fitting part for cross-validation (fewer on short logs, see :func:`folds_for`).
FOLDS = 20
#: Fewest samples in one cross-validation block.
MIN_BLOCK_SAMPLES = 50
#: Scale floors for identifiability: a 1 cm object (physical, not tuned to any data).
LENGTH_FLOOR_M = 0.01
#: A quantity is identifiable when its standard error is below this fraction of its scale (z ≥ 3).
IDENTIFIABLE_RELATIVE_STD = 1.0 / 3.0


@dataclass(frozen=True)
class DiagnoseOptions:
    """``holdout``: fraction at the end held out; ``candidates``: effects that may be added;
    ``mass``: a known mass (kg) or None; ``folds``: cross-validation blocks."""

    holdout: float = 0.2
    candidates: tuple[str, ...] = tuple(EFFECTS)
    mass: float | None = None
    folds: int = FOLDS
    static: bool | None = None  # a log of static poses: True, False, or None to tell from the rows

    def __post_init__(self) -> None:
        if not 0.0 < self.holdout < MAX_HOLDOUT:
            raise OedError(f"holdout: expected a fraction in (0, {MAX_HOLDOUT:g}), got {self.holdout!r}")
        unknown = [n for n in self.candidates if n not in EFFECTS]
        if unknown:
            raise OedError(f"candidates: unknown effect {unknown[0]!r}; expected some of "
                           f"{', '.join(EFFECTS)}")
        if self.mass is not None and not self.mass > 0:
            raise OedError(f"mass: expected a number > 0 (kg), got {self.mass!r}")
        if self.folds < 3:
            raise OedError(f"folds: expected at least 3 cross-validation blocks, got {self.folds!r}")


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

    @property
    def supported(self) -> bool:
        return self.loss_reduction > 0 and self.p_value < self.threshold

    def evidence(self) -> dict:
        return {"test": "blocked cross-validation, one-sided t-test on per-block log held-out loss ratios",
                "heldout_loss_reduction": self.loss_reduction, "t_statistic": self.t_statistic,
                "p_value": self.p_value, "p_threshold": self.threshold}


@dataclass(frozen=True)
class Diagnosis:
    """What the loop found: the fits before and after, the rounds, the residual statistics."""

    motion: LogMotion
    problem: Problem
    fit_rows: np.ndarray
    holdout_rows: np.ndarray
    before: Fit
    after: Fit
    added: list[tuple[str, Candidate]]
    rounds: list[list[Candidate]]
    whiteness_before: Whiteness | None  # None for a static-pose log (rows far apart in time)
    whiteness_after: Whiteness | None
    after_pi: np.ndarray  # the reported π: physically consistent
    before_pi: np.ndarray
    options: DiagnoseOptions
    removed: list[tuple[str, Candidate]] = field(default_factory=list)
    analysis: dict = field(default_factory=dict)
    sources: SourceChoice | None = None
    rejected: list = field(default_factory=list)  # supported, but the joint fit does not determine them
    final: Fit | None = None  # the chosen model refitted on every usable sample (the reported object)
    final_pi: np.ndarray | None = None
    before_final: Fit | None = None  # the rigid body alone, refitted on every usable sample
    before_final_pi: np.ndarray | None = None
    rows_in_log: int = 0
    flexible_vs_delay: dict | None = None
    static_labels: np.ndarray | None = None  # a static-pose log: the pose of each row

    @property
    def static(self) -> bool:
        return self.static_labels is not None

    @property
    def unexplained(self) -> bool:
        if self.whiteness_after is None:
            test = self.analysis.get("static_test")
            return bool(test is not None and not test["passed"])
        return not self.whiteness_after.passed


def _initial_sigma(log: MeasuredLog) -> np.ndarray:
    force = log.metadata.noise_force or 1.0
    torque = log.metadata.noise_torque or 0.1
    return np.r_[np.full(3, force), np.full(3, torque)]


def holdout_boundary(t: np.ndarray, holdout: float) -> float:
    """Time (s) from which the last ``holdout`` fraction of the duration of times t is held out."""
    return float(t[0] + (1.0 - holdout) * (t[-1] - t[0]))


def split_rows(motion: LogMotion, boundary: float) -> tuple[np.ndarray, np.ndarray]:
    """(fit rows, held-out rows) (M,) bool: grid times from ``boundary`` (s) on are held out."""
    fit_rows = motion.valid & (motion.t < boundary)
    return fit_rows, motion.valid & ~fit_rows


def _base_columns(problem: Problem, current: Fit) -> tuple[np.ndarray, np.ndarray]:
    """Columns (M, 6, p) of the current model, linearised in its transforms, and the target."""
    X, y = design_columns(problem, current.effects, current.transforms)
    names, z = pack_transforms(current.effects, current.transforms)
    if names:
        rigid = rigid_prediction(problem, current.pi)
        X = np.concatenate([X, sensitivities(problem, names, z, rigid)], axis=2)
    return X, y


def _candidate_columns(problem: Problem, current: Fit, name: str) -> np.ndarray:
    effect = EFFECTS[name]
    if effect.linear:
        return np.asarray(effect.columns(problem.ctx))
    return effect.screening_columns(current.prediction, problem.ctx)


def _blocks(problem: Problem, folds) -> list[np.ndarray]:
    """The cross-validation blocks: ``folds`` contiguous blocks of the rows used, or ``folds``
    itself (a list of row-index arrays, such as the poses of a static-pose log), kept to the rows used."""
    if isinstance(folds, int | np.integer):
        return np.array_split(np.nonzero(problem.rows)[0], int(folds))
    return [block[problem.rows[block]] for block in folds if problem.rows[block].any()]


def _block_statistics(problem: Problem, X: np.ndarray, y: np.ndarray, sigma: np.ndarray, folds: int):
    """Per block of the fit rows: normal matrix (K, p, p), right side (K, p), ‖y‖² (K,), whitened."""
    N, v, s = [], [], []
    for block in _blocks(problem, folds):
        A, b = whitened(X, y, block, sigma)
        N.append(A.T @ A)
        v.append(A.T @ b)
        s.append(b @ b)
    return np.array(N), np.array(v), np.array(s)


def _heldout_losses(N, v, s, columns: np.ndarray) -> np.ndarray:
    """Held-out loss (K,) of each block for the model made of ``columns`` (indices)."""
    N, v = N[:, columns][:, :, columns], v[:, columns]
    total_N, total_v = N.sum(axis=0), v.sum(axis=0)
    losses = np.empty(len(s))
    for k in range(len(s)):
        beta = solve_normal_matrix(total_N - N[k], total_v - v[k])[0]
        losses[k] = s[k] - 2 * beta @ v[k] + beta @ N[k] @ beta
    return losses


def _candidate(name, base_losses, candidate_losses, threshold, coefficients) -> Candidate:
    """The evidence of a candidate from its per-block held-out losses and those of the current model."""
    ratios = np.log(np.maximum(base_losses, 1e-300) / np.maximum(candidate_losses, 1e-300))
    mean, spread = ratios.mean(), ratios.std(ddof=1)
    t_stat = mean / (spread / np.sqrt(len(ratios))) if spread > 0 else (np.inf if mean > 0 else 0.0)
    p_value = float(stats.t.sf(t_stat, len(ratios) - 1))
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


def _delay_losses(problem: Problem, current: Fit, base: np.ndarray, y: np.ndarray, sigma: np.ndarray,
                  folds: int) -> tuple[np.ndarray, np.ndarray]:
    """Held-out losses (K,) of the current model with a delay, and the delay's screening coefficient.

    For each delay d of :func:`delay_grid` the candidate column is the exact change that d makes,
    ``shift(p, d) − p`` of the current prediction p (its coefficient near 1 when d is right), so a
    delay that is a sizeable part of the motion's period is represented as well as a small one.
    Within each fold the delay is chosen on the other blocks only (the smallest training loss),
    then predicts the held-out block: a line search inside the cross-validation. The
    coefficient returned is d·c at the delay the whole fitting part prefers, a start for
    Gauss–Newton in the delay's units (:meth:`~oed.identify.effects.Delay.from_screening`).
    """
    from oed.identify.signals import shift

    grid = delay_grid(problem.ctx.rate, int(problem.rows.sum()), len(_blocks(problem, folds)))
    prediction = current.prediction
    blocks = _blocks(problem, folds)
    train = np.empty((len(grid), len(blocks)))
    held = np.empty((len(grid), len(blocks)))
    whole = np.empty(len(grid))
    coefficient = np.empty(len(grid))
    for i, d in enumerate(grid):
        column = (shift(prediction, d * problem.ctx.rate) - prediction)[:, :, None]
        N, v, s = _block_statistics(problem, np.concatenate([base, column], axis=2), y, sigma, folds)
        total_N, total_v, total_s = N.sum(axis=0), v.sum(axis=0), s.sum()
        beta_all = solve_normal_matrix(total_N, total_v)[0]
        whole[i] = total_s - beta_all @ total_v
        coefficient[i] = beta_all[-1]
        for k in range(len(blocks)):
            Nk, vk = total_N - N[k], total_v - v[k]
            beta = solve_normal_matrix(Nk, vk)[0]
            train[i, k] = (total_s - s[k]) - 2 * beta @ vk + beta @ Nk @ beta
            held[i, k] = s[k] - 2 * beta @ v[k] + beta @ N[k] @ beta
    chosen = np.argmin(train, axis=0)
    best = int(np.argmin(whole))
    return held[chosen, np.arange(len(blocks))], np.array([grid[best] * coefficient[best]])


def screen(problem: Problem, current: Fit, candidates: list[str], folds: int) -> list[Candidate]:
    """Cross-validated evidence for each candidate against the current model (module doc, step 3)."""
    sigma = current.sigma
    base, y = _base_columns(problem, current)
    extra = [_candidate_columns(problem, current, name) for name in candidates]
    X = np.concatenate([base] + extra, axis=2)
    N, v, s = _block_statistics(problem, X, y, sigma, folds)
    p_base = base.shape[2]
    base_index = np.arange(p_base)
    base_losses = _heldout_losses(N, v, s, base_index)
    threshold = ALPHA / max(len(candidates), 1)
    out, start = [], p_base
    for name, columns in zip(candidates, extra, strict=True):
        index = np.r_[base_index, np.arange(start, start + columns.shape[2])]
        start += columns.shape[2]
        if name == "delay":  # the delay itself, not its first-order column (see _delay_losses)
            candidate_losses, coefficients = _delay_losses(problem, current, base, y, sigma, folds)
            out.append(_candidate(name, base_losses, candidate_losses, threshold, coefficients))
            continue
        candidate_losses = _heldout_losses(N, v, s, index)
        reductions = base_losses - candidate_losses
        # the test is on log loss ratios: blocks differ in how much the motion excites an
        # effect, and ratios are far more alike across blocks than differences
        ratios = np.log(np.maximum(base_losses, 1e-300) / np.maximum(candidate_losses, 1e-300))
        mean, spread = ratios.mean(), ratios.std(ddof=1)
        t_stat = mean / (spread / np.sqrt(len(ratios))) if spread > 0 else (np.inf if mean > 0 else 0.0)
        p_value = float(stats.t.sf(t_stat, len(ratios) - 1))
        total = solve_normal_matrix(N.sum(axis=0)[np.ix_(index, index)], v.sum(axis=0)[index])[0]
        coefficients = total[p_base:]
        relative = float(reductions.sum() / max(base_losses.sum(), 1e-300))
        out.append(Candidate(name=name, loss_reduction=relative,
                             t_statistic=float(t_stat), p_value=p_value, threshold=threshold,
                             coefficients=coefficients))
    return out


def _ordered(effects) -> tuple[str, ...]:
    return tuple(n for n in TRANSFORM_ORDER + ADDITIVE_ORDER if n in effects)


def _refit(problem: Problem, current: Fit, candidate: Candidate) -> Fit:
    """Everything refitted jointly with the candidate added, from the best of its starts."""
    effects = _ordered(current.effects + (candidate.name,))
    sigma = noise_sigma(current, problem)
    effect = EFFECTS[candidate.name]
    if effect.linear:
        return fit(problem, effects, sigma, current.transforms)
    starts = effect.starts(candidate.coefficients, problem.ctx)
    losses = [evaluate_loss(problem, effects, dict(current.transforms, **{candidate.name: theta}), sigma)
              for theta in starts]
    best = starts[int(np.argmin(losses))]
    return fit(problem, effects, sigma, dict(current.transforms, **{candidate.name: best}))


def _prune(problem: Problem, current: Fit, added: list, folds: int, removed: list,
           report: Callable[[str], None]) -> tuple[Fit, list]:
    """The backward step: an effect added earlier that no longer counts, now that others are in, goes.

    Each earlier effect is tested as a candidate against the current model without it (the same
    blocked cross-validation, at the level ALPHA). One that is not supported is taken out for
    good (it does not return to the candidates, so the loop cannot cycle).
    """
    for name, _ in list(added[:-1]):
        effects = tuple(e for e in current.effects if e != name)
        transforms = {k: v for k, v in current.transforms.items() if k != name}
        reduced = fit(problem, effects, current.sigma, transforms)
        (evidence,) = screen(problem, reduced, [name], folds)
        if not evidence.supported:
            report(f"removing {name}: with the others in, it no longer counts")
            current = reduced
            added = [(n, c) for n, c in added if n != name]
            removed.append((name, evidence))
    return current, added


#: A damping ratio this close to its bound of 1 is at the bound: the mode acts as a filter.
DAMPING_BOUND = 0.99


def _fold_losses(problem: Problem, result: Fit, folds: int) -> np.ndarray:
    """Per-block held-out losses (K,) of a model, its transforms held at their fitted θ."""
    X, y = design_columns(problem, result.effects, result.transforms)
    N, v, s = _block_statistics(problem, X, y, result.sigma, folds)
    return _heldout_losses(N, v, s, np.arange(X.shape[2]))


def equivalent_lag(frequency_hz: float, damping_ratio: float, band_hz: float) -> float:
    """The lag (s) that a mode's transfer H(s) = (2ζω s + ω²)/(s² + 2ζω s + ω²) acts as at ``band_hz``:
    −arg H(2πj f)/(2π f)."""
    omega, s = 2 * np.pi * frequency_hz, 2j * np.pi * band_hz
    response = (2 * damping_ratio * omega * s + omega**2) / (s**2 + 2 * damping_ratio * omega * s + omega**2)
    return float(-np.angle(response) / (2 * np.pi * band_hz))


def flexible_or_delay(problem: Problem, current: Fit, folds: int) -> tuple[Fit, dict | None]:
    """A flexible mode at its damping bound against a delay: the simpler one that predicts as well.

    At ζ → 1 the mode is a low-pass, and in the motion's band a low-pass acts as a lag. The
    model with the mode replaced by a delay (one parameter, where the mode has two and the
    initial states twelve) is fitted from the mode's equivalent lag; both are scored by the
    same blocked cross-validation, and the delay is kept unless the mode predicts held-out
    blocks significantly better (one-sided t-test at ALPHA). Returns (the model kept, the
    comparison for the report), or (current, None) when the mode is not at its bound.
    """
    parameters = EFFECTS["flexible"].parameters(current.transforms["flexible"])
    frequency, damping = parameters["frequency_hz"][0], parameters["damping_ratio"][0]
    if damping < DAMPING_BOUND:
        return current, None
    band = motion_band(current.prediction[problem.rows], current.sigma, problem.ctx.rate)
    lag = equivalent_lag(frequency, damping, band)
    effects = _ordered(tuple(e for e in current.effects if e != "flexible") + ("delay",))
    transforms = {k: v for k, v in current.transforms.items() if k != "flexible"}
    # started from the mode's equivalent lag and from the best delay of the line search's grid
    starts = np.r_[lag, delay_grid(problem.ctx.rate, int(problem.rows.sum()), len(_blocks(problem, folds)))]
    losses = [evaluate_loss(problem, effects, dict(transforms, delay=np.array([d])), current.sigma)
              for d in starts]
    start = starts[int(np.argmin(losses))]
    delayed = fit(problem, effects, current.sigma, dict(transforms, delay=np.array([start])))
    mode_losses, delay_losses = _fold_losses(problem, current, folds), _fold_losses(problem, delayed, folds)
    evidence = _candidate("flexible", delay_losses, mode_losses, ALPHA, np.zeros(0))
    kept = "flexible" if evidence.supported else "delay"
    comparison = {"test": "blocked cross-validation of the mode against a delay, one-sided t-test that the "
                          "mode predicts better", "frequency_hz": frequency, "damping_ratio": damping,
                  "equivalent_lag_s": lag, "motion_band_hz": band,
                  "delay_s": float(delayed.transforms["delay"][0]),
                  "heldout_loss_reduction_of_mode": evidence.loss_reduction, "p_value": evidence.p_value,
                  "kept": kept}
    return (current if kept == "flexible" else delayed), comparison


def free_response_excess(problem: Problem, result: Fit) -> float:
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


def undetermined(result: Fit, name: str, problem: Problem | None = None) -> str | None:
    """Why the fit does not determine effect ``name`` (None when it does).

    An effect is kept only when every standard deviation of its parameters is finite and its size
    stands out of its own uncertainty: the norm of θ (its distance from "no effect") is larger
    than the standard deviation of θ along that direction. A flexible mode also needs its
    frequency determined (σ of ln f below 1, i.e. σ_f < f) and, given ``problem``, its free
    response from the fitted initial state within the measured wrench's range
    (:func:`free_response_excess`). A scale whose gains leave three
    prior standard deviations (:data:`~oed.identify.effects.GAIN_PRIOR_STD`) contradicts its
    prior: the data ask for something other than a calibration error.
    """
    from oed.identify.effects import GAIN_PRIOR_STD

    layout = result.layout[name]
    covariance = result.covariance[layout, layout]
    theta = result.linear[name] if EFFECTS[name].linear else result.transforms[name]
    theta = np.asarray(theta, dtype=float)
    if not (np.all(np.isfinite(covariance)) and np.all(np.isfinite(theta))):
        return "a standard deviation of its parameters is infinite or undefined"
    if name == "flexible":
        std_log_f = float(np.sqrt(max(covariance[0, 0], 0.0)))
        if not std_log_f < 1.0:
            return f"its frequency is not determined (σ of ln f = {std_log_f:.3g} ≥ 1: σ_f > f)"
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
    direction = theta / size
    std = float(np.sqrt(max(direction @ covariance @ direction, 0.0)))
    if not std < size:
        return f"its size ({size:.3g}) is within its standard deviation ({std:.3g})"
    return None


def _rigid_fit(problem: Problem, sigma: np.ndarray) -> Fit:
    first = fit(problem, (), sigma)
    return fit(problem, (), noise_sigma(first, problem))


def diagnose(log: MeasuredLog, options: DiagnoseOptions = DiagnoseOptions(), robot=None,
             progress: Callable[[str], None] | None = None) -> Diagnosis:
    """Run the loop of the module doc on ``log``; ``progress(message)`` is told of each stage.

    A log of static poses (``options.static``, or when its rows read as holds,
    :func:`~oed.identify.static.reads_as_static`) is read row by row (:mod:`oed.identify.static`).
    """
    report = progress or (lambda message: None)
    if len(log.t) < 1:
        raise LogError(f"{log.source}: no samples")
    if log.metadata.kinematics == "joints" and robot is None:
        robot = robot_for_log(log)
    rest = static.rest_specific_force(log, robot)
    if options.static if options.static is not None else static.reads_as_static(rest):
        return _diagnose_static(log, options, rest, report)
    report("kinematics")
    boundary = holdout_boundary(log.t, options.holdout)
    motion = log_motion(log, robot, boundary=boundary)
    fit_rows, holdout_rows = split_rows(motion, boundary)
    needed = 3 * MIN_BLOCK_SAMPLES
    if fit_rows.sum() < needed or not holdout_rows.any():
        raise LogError(f"{log.source}: {int(fit_rows.sum())} usable samples before the hold-out and "
                       f"{int(holdout_rows.sum())} in it; at least {needed} before it (three "
                       "cross-validation blocks) and one in it are needed (a longer log, another "
                       "--holdout, or --static for a log of static poses)")
    ctx = Context(t=motion.t, rate=motion.rate, t0=float(motion.t[0]))
    folds = folds_for(int(fit_rows.sum()), options.folds)
    report("choosing the kinematic sources")
    baseline = motion_for(motion, gravity_only(motion))
    Y0 = regressor_of(baseline.omega, baseline.domega, baseline.specific_force)
    gravity = fit(Problem(Y=Y0, wrench=motion.wrench, rows=fit_rows, ctx=ctx, mass=options.mass),
                  ("bias",), _initial_sigma(log))
    weights = noise_sigma(gravity, Problem(Y=Y0, wrench=motion.wrench, rows=fit_rows, ctx=ctx))
    sources = choose_sources(motion, fit_rows, weights, folds, ctx)
    motion = motion_for(motion, sources.chosen)
    report(f"kinematics: {sources.chosen.label()}")
    candidates = [n for n in EFFECTS if n in options.candidates]
    return _search(log, options, motion, fit_rows, holdout_rows, ctx, folds, candidates, report,
                   sources=sources)


def _diagnose_static(log: MeasuredLog, options: DiagnoseOptions, rest: np.ndarray,
                     report: Callable[[str], None]) -> Diagnosis:
    """The loop on a static-pose log: rows as they are, leave-one-pose-out evidence (module
    :mod:`oed.identify.static`)."""
    report("static poses: each row on its own")
    labels = static.orientation_groups(rest)
    static.check_orientations(log.source, labels)
    motion = static.static_motion(log, rest)
    boundary = holdout_boundary(motion.t, options.holdout) if len(motion.t) > 1 else np.inf
    fit_rows, holdout_rows = split_rows(motion, boundary)
    static.check_orientations(log.source, labels[fit_rows], "the part before the hold-out (another "
                              "--holdout, or more poses)")
    if not holdout_rows.any():
        raise LogError(f"{log.source}: no pose in the last {options.holdout:g} of the log's duration to "
                       "score the model (another --holdout)")
    ctx = Context(t=motion.t, rate=motion.rate, t0=float(motion.t[0]))
    poses = [np.nonzero(labels == k)[0] for k in np.unique(labels[fit_rows])]
    candidates = [n for n in EFFECTS if n in options.candidates and n not in static.NOT_DETERMINABLE]
    return _search(log, options, motion, fit_rows, holdout_rows, ctx, poses, candidates, report,
                   static_labels=labels)


def _search(log, options, motion, fit_rows, holdout_rows, ctx, folds, candidates, report,
            sources=None, static_labels=None) -> Diagnosis:
    """Steps 2–6 of the module doc on a motion whose sources are chosen. ``folds``: a number of
    contiguous blocks, or the blocks themselves (row indices; the poses of a static-pose log)."""
    Y = regressor_of(motion.omega, motion.domega, motion.specific_force)
    problem = Problem(Y=Y, wrench=motion.wrench, rows=fit_rows, ctx=ctx, mass=options.mass)
    report("rigid-body fit")
    before = _rigid_fit(problem, _initial_sigma(log))
    current, added, rounds, removed, rejected = before, [], [], [], []
    remaining = list(candidates)
    while remaining:
        report(f"testing {', '.join(remaining)}")
        results = screen(problem, current, remaining, folds)
        rounds.append(results)
        supported = sorted((c for c in results if c.supported), key=lambda c: -c.loss_reduction)
        for best in supported:  # the best supported candidate whose joint fit does lower the loss
            report(f"adding {best.name}")
            refitted = _refit(problem, current, best)
            reason = undetermined(refitted, best.name, problem)
            if reason:
                report(f"not adding {best.name}: {reason}")
                rejected.append({"name": best.name, "reason": reason, **best.evidence()})
                remaining.remove(best.name)
                continue
            if refitted.loss < evaluate_loss(problem, current.effects, current.transforms, refitted.sigma):
                current = refitted
                added.append((best.name, best))
                remaining.remove(best.name)
                current, added = _prune(problem, current, added, folds, removed, report)
                break
        else:
            break
    comparison = None
    if "flexible" in current.effects and "delay" not in current.effects:
        current, comparison = flexible_or_delay(problem, current, folds)
        if comparison and comparison["kept"] == "delay":
            report("a delay predicts as well as the overdamped mode: keeping the delay")
            entry = next(c for n, c in added if n == "flexible")
            added = [(n, c) if n != "flexible" else ("delay", dataclasses.replace(entry, name="delay"))
                     for n, c in added]
    # the last weights follow the last model (no effect added: the rigid fit as it is)
    after = before
    if added:
        after = fit(problem, current.effects, noise_sigma(current, problem), current.transforms)
    if static_labels is None:
        band = motion_band(after.prediction[fit_rows], after.sigma, motion.rate)
        white_before = whiteness(before.residual(problem)[fit_rows], before.sigma, motion.rate, band)
        white_after = whiteness(after.residual(problem)[fit_rows], after.sigma, motion.rate, band)
    else:
        white_before = white_after = None
    # the model was chosen on the fitting part and scored on the hold-out; the object reported is
    # then refitted, with the same effects, on every usable sample
    report("refitting the object on every usable sample")
    usable = dataclasses.replace(problem, rows=motion.valid.copy())
    final = fit(usable, after.effects, after.sigma, after.transforms)
    before_final = final if not added else fit(usable, (), before.sigma)
    diagnosis = Diagnosis(motion=motion, problem=problem, fit_rows=fit_rows, holdout_rows=holdout_rows,
                          before=before, after=after, added=added, rounds=rounds,
                          whiteness_before=white_before, whiteness_after=white_after,
                          after_pi=_consistent(after, options.mass),
                          before_pi=_consistent(before, options.mass),
                          options=options, removed=removed, sources=sources, rejected=rejected,
                          final=final, final_pi=_consistent(final, options.mass),
                          before_final=before_final,
                          before_final_pi=_consistent(before_final, options.mass),
                          rows_in_log=len(log.t), flexible_vs_delay=comparison,
                          static_labels=static_labels)
    if static_labels is None:
        diagnosis.analysis.update(_analysis(diagnosis))
    else:
        diagnosis.analysis.update(_static_test(diagnosis, log))
    return diagnosis


def _static_test(d: Diagnosis, log: MeasuredLog) -> dict:
    """Whether the static model explains the poses: χ² of the final residual on the fitting part
    against the metadata's nominal noise (a whiteness test means nothing on rows far apart)."""
    force, torque = log.metadata.noise_force, log.metadata.noise_torque
    if not force or not torque:
        return {"static_test": None, "static_test_note": "the log's metadata gives no nominal noise, so "
                "there is nothing to test the residual against"}
    sigma = np.r_[np.full(3, force), np.full(3, torque)]
    residual = d.after.residual(d.problem)[d.fit_rows] / sigma
    dof = max(residual.size - np.linalg.matrix_rank(d.after.covariance), 1)
    chi2 = float(np.sum(residual**2))
    p_value = float(stats.chi2.sf(chi2, dof))
    return {"static_test": {"test": "χ² of the residual against the nominal noise of the metadata",
                            "chi2": chi2, "dof": int(dof), "p_value": p_value, "alpha": ALPHA,
                            "passed": bool(p_value >= ALPHA)}}


def _consistent(result: Fit, mass: float | None) -> np.ndarray:
    if is_physical(result.pi):
        return result.pi
    information = np.linalg.pinv(result.pi_covariance)
    if mass is not None:
        information[0, 0] = 1.0
    return physically_consistent(result.pi, information, mass)


def _analysis(d: Diagnosis) -> dict:
    out = {}
    for label, result in (("before", d.before), ("after", d.after)):
        residual = result.residual(d.problem)[d.fit_rows]
        out[label] = {
            "spectral_peaks": spectral_peaks(residual, result.sigma, d.motion.rate),
            # whitened, so that N and N·m weigh alike
            "cross_correlation": cross_correlation(
                residual / result.sigma, result.prediction[d.fit_rows] / result.sigma, d.motion.rate),
            "explained_by_effect": _explained(d, result),
        }
    return out


def _explained(d: Diagnosis, result: Fit) -> dict:
    """Fraction of the whitened residual's energy (fit rows) that each effect's columns explain.

    The in-sample correlation of the residual with each candidate's regressor: a quick look
    at which effect the residual resembles (the loop's decisions use held-out blocks instead).
    """
    residual = result.residual(d.problem)
    out = {}
    for name in EFFECTS:
        A, b = whitened(_candidate_columns(d.problem, result, name), residual, d.fit_rows, result.sigma)
        total = float(b @ b)
        coefficients = np.linalg.lstsq(A, b, rcond=None)[0]
        out[name] = float(1.0 - np.sum((b - A @ coefficients) ** 2) / max(total, 1e-300))
    return out


# --- the report's numbers -------------------------------------------------------------------

def _rms(residual: np.ndarray, rows: np.ndarray) -> dict:
    """RMS over the rows and the three axes of force (N) and of torque (N·m)."""
    r = residual[rows]
    return {"force": float(np.sqrt(np.mean(r[:, :3] ** 2))), "torque": float(np.sqrt(np.mean(r[:, 3:] ** 2)))}


def identifiability(pi: np.ndarray, result: Fit, mass_known: bool) -> dict:
    """Which of mass, COM and inertia the log determines (z ≥ 3 against their scale), with the figures.

    Scales: |m| for the mass; max(‖c‖, 1 cm) for the COM; max(λ_max(I_c), m (1 cm)²) for
    the inertia about the COM. The relative standard error of each group is its largest
    standard deviation over its scale; a group with a component along a direction the log
    does not see at all (:func:`~oed.estimate.physical_covariance`) has none (``null``). A
    gain common to all six axes fitted without a known mass is such a direction: it is the
    object's scale, so mass and inertia are then known only up to it.
    """
    values, covariance, unseen = physical_covariance(pi, result.pi_covariance, result.pi_null)
    std = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    mass = abs(values[0])
    inertia = inertia_matrix(values[4:])
    scales = {"mass": max(mass, 1e-12), "com": max(np.linalg.norm(values[1:4]), LENGTH_FLOOR_M),
              "inertia": max(np.abs(np.linalg.eigvalsh(inertia)).max(), mass * LENGTH_FLOOR_M**2, 1e-12)}
    groups = {"mass": slice(0, 1), "com": slice(1, 4), "inertia": slice(4, 10)}
    relative = {}
    for name, rows in groups.items():
        if name == "mass" and mass_known:
            relative[name] = 0.0
        elif unseen[rows].any():
            relative[name] = None
        else:
            relative[name] = float(std[rows].max() / scales[name])
    out = {name: bool(value is not None and value < IDENTIFIABLE_RELATIVE_STD)
           for name, value in relative.items()}
    return out | {"relative_std": relative, "rule": "standard error below 1/3 of the quantity's scale"}


def _estimate(d: Diagnosis, result: Fit, pi: np.ndarray, reported: Fit | None = None,
              reported_pi: np.ndarray | None = None) -> dict:
    """The numbers of one model: the residual RMS of ``result`` (fitted on the fitting part, so the
    hold-out figures are predictions), the object and its standard errors from ``reported`` (the
    same model refitted on every usable sample) when given."""
    source, source_pi = (result, pi) if reported is None else (reported, reported_pi)
    values, covariance, unseen = physical_covariance(source_pi, source.pi_covariance, source.pi_null)
    std = [None if hidden else float(s) for s, hidden in
           zip(np.sqrt(np.maximum(np.diag(covariance), 0.0)), unseen, strict=True)]
    residual = d.problem.wrench - prediction_with(d, result, pi)
    sxx, sxy, syy, sxz, syz, szz = std[4:]
    return {
        "mass": float(values[0]), "com": values[1:4].tolist(),
        "inertia": inertia_matrix(values[4:]).tolist(),
        "std": {"mass": std[0], "com": std[1:4],
                "inertia": [[sxx, sxy, sxz], [sxy, syy, syz], [sxz, syz, szz]]},
        "physically_consistent_projection": bool(not np.allclose(source_pi, source.pi)),
        "residual_rms": _rms(residual, d.fit_rows),
        "residual_rms_holdout": _rms(residual, d.holdout_rows),
        "noise_sigma": result.sigma.tolist(),
    }


def prediction_with(d: Diagnosis, result: Fit, pi: np.ndarray) -> np.ndarray:
    """Prediction of a fit with π replaced (the consistent projection keeps the effects' values)."""
    if np.allclose(pi, result.pi):
        return result.prediction
    delta = apply_transforms(rigid_prediction(d.problem, pi - result.pi), result.transforms, d.problem.ctx)
    return result.prediction + delta


def effect_parameters(result: Fit, name: str) -> tuple[dict, dict]:
    """(parameters, their standard deviations) of an effect of a fit, in the contract's names."""
    effect = EFFECTS[name]
    theta = result.linear[name] if effect.linear else result.transforms[name]
    std_theta = result.parameter_std(name)
    parameters = effect.parameters(theta)
    if name == "flexible":  # θ = [ln f, logit ζ]: σ_f = f σ_ln f, σ_ζ = ζ (1 − ζ) σ_logit ζ
        f, z = parameters["frequency_hz"][0], parameters["damping_ratio"][0]
        return parameters, {"frequency_hz": [float(f * std_theta[0])],
                            "damping_ratio": [float(z * (1 - z) * std_theta[1])]}
    spread = effect.parameters(theta + std_theta)
    return parameters, {k: np.abs(np.asarray(spread[k]) - np.asarray(v)).tolist()
                        for k, v in parameters.items()}


def report_payload(d: Diagnosis) -> dict:
    """``report.json`` as ``docs/outputs.md`` says, with more keys for people."""
    effects = []
    for name, candidate in d.added:
        parameters, stds = effect_parameters(d.final or d.after, name)
        entry = {"name": name, "parameters": parameters, "std": stds, "evidence": candidate.evidence()}
        if name == "flexible" and parameters["damping_ratio"][0] > 0.99:
            entry["note"] = ("damping ratio at its bound: the data ask for an overdamped, filter-like "
                             "dynamic rather than a lightly damped mode")
        if name == "delay" and (d.flexible_vs_delay or {}).get("kept") == "delay":
            entry["note"] = ("entered as a flexible mode at its damping bound; a delay predicts as well "
                             "and is simpler (flexible_vs_delay); the evidence is the mode's screening")
        effects.append(entry)
    rounds = [[{"name": c.name, **c.evidence(), "supported": c.supported} for c in round_]
              for round_ in d.rounds]
    return finite_payload({
        "effects": effects,
        "unexplained": d.unexplained,
        "before": _estimate(d, d.before, d.before_pi, d.before_final, d.before_final_pi),
        "after": _estimate(d, d.after, d.after_pi, d.final, d.final_pi),
        "identifiable": identifiability(d.final_pi if d.final is not None else d.after_pi,
                                        d.final or d.after, d.options.mass is not None),
        "samples": {"rows": d.rows_in_log or int(len(d.motion.t)), "fit": int(d.fit_rows.sum()),
                    "holdout": int(d.holdout_rows.sum()),
                    "estimate": int(d.motion.valid.sum() if d.final is not None else d.fit_rows.sum())},
        "static_poses": d.static,
        "not_determinable": dict(static.NOT_DETERMINABLE) if d.static else {},
        "orientations": None if not d.static else int(len(np.unique(d.static_labels))),
        "prior": None,
        "removed": [{"name": name, **c.evidence()} for name, c in d.removed],
        "whiteness": None if d.static else {"before": d.whiteness_before.as_dict(),
                                            "after": d.whiteness_after.as_dict()},
        "rounds": rounds,
        "residual_analysis": d.analysis,
        "log": {"samples": int(len(d.motion.t)), "rate_hz": d.motion.rate,
                "duration_s": float(d.motion.t[-1] - d.motion.t[0]),
                "fit_samples": int(d.fit_rows.sum()), "holdout_samples": int(d.holdout_rows.sum()),
                "holdout_fraction": d.options.holdout, "motion_bandwidth_hz": d.motion.bandwidth_hz,
                "sources": d.motion.sources},
        "kinematics": dict(d.motion.chosen),
        "kinematics_selection": None if d.sources is None else d.sources.as_dict(),
        "mass_known": d.options.mass,
        "candidates": list(d.options.candidates),
        "rejected": d.rejected,
        "flexible_vs_delay": d.flexible_vs_delay,
    })


def finite_payload(payload: dict) -> dict:
    """A copy of ``payload`` with every inf or NaN replaced by null, and a note per key path why.

    ``report.json`` never holds a number JSON cannot (contract); ``notes`` lists each path
    replaced (``after.std.mass: not finite (inf)``).
    """
    notes: list[str] = list(payload.get("notes", []))

    def clean(value, path):
        if isinstance(value, dict):
            return {k: clean(v, f"{path}.{k}" if path else str(k)) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [clean(v, f"{path}[{i}]") for i, v in enumerate(value)]
        if isinstance(value, np.ndarray):
            return clean(value.tolist(), path)
        if isinstance(value, np.generic):
            value = value.item()
        if isinstance(value, float) and not np.isfinite(value):
            notes.append(f"{path}: no finite value ({value}); written as null")
            return None
        return value

    out = clean({k: v for k, v in payload.items() if k != "notes"}, "")
    out["notes"] = notes
    return out


def residual_autocorrelation(d: Diagnosis, result: Fit,
                             max_lag_s: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """(lags (L,) s, autocorrelation (L, 6)) of a fit's residual on the fit rows."""
    lags = int(min(max_lag_s * d.motion.rate, d.fit_rows.sum() // 4))
    r = (result.residual(d.problem)[d.fit_rows]) / result.sigma
    return np.arange(lags + 1) / d.motion.rate, autocorrelation(r, lags)

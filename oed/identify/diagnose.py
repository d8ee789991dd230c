"""The measured-data loop: estimate, find what the model lacks, add it, report before and after.

1. The log is split in time: the last ``holdout`` fraction is held out and never used to
   choose an effect or fit a parameter; it only scores the models (contract).
2. Each kinematic signal's source is chosen by blocked cross-validation of the rigid body +
   bias on the first part, starting from the gravity-only model (:mod:`oed.identify.sources`).
   Then the rigid body is fitted to the first part (:mod:`oed.identify.estimate`).
3. Every candidate effect is tested by **blocked cross-validation** on the first part
   (:mod:`oed.identify.evidence`): it is cut into ``folds`` contiguous blocks; for each block
   the current model, with and without the candidate, is fitted to the other blocks and
   predicts the block. The candidate's columns are its first-order change of the logged
   wrench about "no effect" (:mod:`oed.model.effects`), a delay's the exact change of
   each delay of a line search; the current model's transforms enter with their
   sensitivities, so every fold re-estimates everything jointly. Blocks, not samples, are
   the unit: the residual is autocorrelated, so a random split or a likelihood ratio over
   all samples would overstate the evidence. The evidence of a candidate is a one-sided
   t-test on the per-block log ratios of the held-out losses without and with it; a
   candidate counts only if its p-value is below ALPHA divided by the number of candidates.
4. The candidate with the largest held-out loss reduction among those that count is
   added if its joint fit determines it (:mod:`oed.identify.acceptance`); everything is
   refitted jointly (Gauss–Newton from the screening estimate).
5. The effects added before are tested again against the model without each (backward
   step): one that no longer counts now that others explain the data is taken out.
6. Repeat until no candidate counts. A mode at its damping bound is compared with a delay.
   The final residual's whiteness (:mod:`oed.identify.residuals`) says whether something
   remains ``unexplained``. The reported object is refitted on every usable sample.

A log of static poses takes the same steps on its rows, with the poses as the blocks
(leave-one-pose-out) and only the effects static poses can tell (:mod:`oed.identify.static`).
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
from oed.identify.acceptance import (  # noqa: F401 (re-exported)
    DAMPING_BOUND,
    equivalent_lag,
    flexible_or_delay,
    free_response_excess,
    undetermined,
    wald_per_parameter,
)
from oed.identify.consistent import is_physical, physically_consistent, projection_notes
from oed.identify.estimate import Fit, Regression, evaluate_loss, fit, noise_sigma, regressor_of
from oed.identify.evidence import (  # noqa: F401 (re-exported)
    FOLDS,
    MIN_BLOCK_SAMPLES,
    Candidate,
    blocks_of,
    delay_grid,
    folds_for,
    ordered,
    screen,
)
from oed.identify.kinematics import LogMotion, log_motion, robot_for_log
from oed.identify.logs import MeasuredLog
from oed.identify.modes import choose_modes
from oed.identify.payload import (  # noqa: F401 (re-exported)
    _analysis,
    effect_parameters,
    finite_payload,
    identifiability,
    prediction_with,
    report_payload,
    residual_autocorrelation,
)
from oed.identify.residuals import (
    ALPHA,
    Whiteness,
    motion_band,
    whiteness,
)
from oed.identify.shape_prior import constraint_rows, uniform_solid
from oed.identify.sources import SourceChoice, choose_sources, gravity_only, motion_for
from oed.model.effects import EFFECTS, Context
from oed.spec.shapes import Shape

#: The largest fraction of a log that may be held out (the rest must still fit the model).
MAX_HOLDOUT = 0.9


@dataclass(frozen=True)
class DiagnoseOptions:
    """``holdout``: fraction at the end held out; ``candidates``: effects that may be added;
    ``mass``: a known mass (kg) or None; ``folds``: cross-validation blocks."""

    holdout: float = 0.2
    candidates: tuple[str, ...] = tuple(EFFECTS)
    mass: float | None = None
    folds: int = FOLDS
    static: bool | None = None  # a log of static poses: True, False, or None to tell from the rows
    shape: Shape | None = None  # a shape prior: the object's mass inside this solid (sensor frame)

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


@dataclass(frozen=True)
class Diagnosis:
    """What the loop found: the fits before and after, the rounds, the residual statistics."""

    motion: LogMotion
    problem: Regression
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
    log_t: np.ndarray | None = None  # the log's own time stamps (the motion is on a uniform grid)
    flexible_vs_delay: dict | None = None
    static_labels: np.ndarray | None = None  # a static-pose log: the pose of each row
    modes: dict | None = None  # how many modes the flexible fit has, and the evidence (modes.py)
    mode_fits: list = field(default_factory=list)  # the fit of each number of modes tried
    projection_notes: list = field(default_factory=list)  # consistent projections that did not converge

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


def _refit(problem: Regression, current: Fit, candidate: Candidate, folds=None,
           selections: dict | None = None) -> Fit:
    """Everything refitted jointly with the candidate added, from the best of its starts; a mode
    with its number of modes chosen by blocked cross-validation (:mod:`oed.identify.modes`), the
    choice recorded in ``selections``."""
    if candidate.name == "flexible" and folds is not None:
        result, selection, fits = choose_modes(problem, current, candidate, folds)
        if selections is not None:
            selections["flexible"] = selection
            selections["flexible_fits"] = fits
        return result
    effects = ordered(current.effects + (candidate.name,))
    sigma = noise_sigma(current, problem)
    effect = EFFECTS[candidate.name]
    if effect.linear:
        return fit(problem, effects, sigma, current.transforms)
    starts = effect.starts(candidate.coefficients, problem.ctx)
    losses = [evaluate_loss(problem, effects, dict(current.transforms, **{candidate.name: theta}), sigma)
              for theta in starts]
    best = starts[int(np.argmin(losses))]
    return fit(problem, effects, sigma, dict(current.transforms, **{candidate.name: best}))


def _prune(problem: Regression, current: Fit, added: list, folds: int, removed: list,
           report: Callable[[str], None], included: tuple[str, ...] = ()) -> tuple[Fit, list]:
    """The backward step: an effect added earlier that no longer counts, now that others are in, goes.

    Each earlier effect is tested as a candidate against the current model without it (the same
    blocked cross-validation, at the level ALPHA). One that is not supported is taken out for
    good (it does not return to the candidates, so the loop cannot cycle).
    """
    for name, _ in list(added[:-1]):
        if name in included:  # in the model by construction (a static-pose log's bias)
            continue
        reduced = _without(problem, current, name)
        (evidence,) = screen(problem, reduced, [name], folds)
        if not evidence.supported:
            report(f"removing {name}: with the others in, it no longer counts")
            current = reduced
            added = [(n, c) for n, c in added if n != name]
            removed.append((name, evidence))
    return current, added


def _undetermined_out(problem: Regression, current: Fit, added: list, rejected: list,
                      report: Callable[[str], None], included: tuple[str, ...] = ()) -> tuple[Fit, list]:
    """The final model holds only effects its data determine: an effect that the backward step left
    undetermined (a mode whose frequency the data no longer fix once the scale it leaned on was
    taken out) goes too, the rest refitted, until every effect left is determined."""
    while True:
        reasons = {name: undetermined(current, name, problem) for name, _ in added if name not in included}
        failing = [n for n, r in reasons.items() if r]
        if not failing:
            return current, added
        # the least determined first: taking it out may leave the others determined
        name = min(failing, key=lambda n: wald_per_parameter(current, n))
        report(f"removing {name}: with the model as it ended, {reasons[name]}")
        entry = next(c for n, c in added if n == name)
        rejected.append({"name": name, "reason": f"no longer determined in the final model: {reasons[name]}",
                         "stage": "final", **entry.evidence()})
        added = [(n, c) for n, c in added if n != name]
        current = _without(problem, current, name)


def _without(problem: Regression, current: Fit, name: str) -> Fit:
    """``current`` refitted without effect ``name`` (the others' θ as the start, the same weights)."""
    effects = tuple(e for e in current.effects if e != name)
    transforms = {k: v for k, v in current.transforms.items() if k != name}
    return fit(problem, effects, current.sigma, transforms)


def _rigid_fit(problem: Regression, sigma: np.ndarray) -> Fit:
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
    # sources are compared pairwise on the times valid for both (choose_sources)
    usable = motion.valid if motion.base_valid is None else motion.base_valid
    candidate_rows = usable & (motion.t < boundary)
    baseline = motion_for(motion, gravity_only(motion))
    Y0 = regressor_of(baseline.omega, baseline.domega, baseline.specific_force)
    gravity = fit(Regression(Y=Y0, wrench=motion.wrench, rows=fit_rows, ctx=ctx, mass=options.mass),
                  ("bias",), _initial_sigma(log))
    weights = noise_sigma(gravity, Regression(Y=Y0, wrench=motion.wrench, rows=fit_rows, ctx=ctx))
    sources = choose_sources(motion, candidate_rows, weights, folds, ctx)
    motion = motion_for(motion, sources.chosen)
    fit_rows, holdout_rows = split_rows(motion, boundary)  # the chosen sources' own valid times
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
                   static_labels=labels, included=tuple(n for n in static.STATIC_MODEL if n in candidates))


def _search(log, options, motion, fit_rows, holdout_rows, ctx, folds, candidates, report,
            sources=None, static_labels=None, included: tuple[str, ...] = ()) -> Diagnosis:
    """Steps 2–6 of the module doc on a motion whose sources are chosen. ``folds``: a number of
    contiguous blocks, or the blocks themselves (row indices; the poses of a static-pose log).
    ``included``: effects in the model from the start (their evidence reported, never pruned)."""
    Y = regressor_of(motion.omega, motion.domega, motion.specific_force)
    problem = Regression(Y=Y, wrench=motion.wrench, rows=fit_rows, ctx=ctx, mass=options.mass)
    report("rigid-body fit")
    before = _rigid_fit(problem, _initial_sigma(log))
    current, added, rounds, removed, rejected = before, [], [], [], []
    selections: dict = {}
    remaining = list(candidates)
    if included:
        report(f"in the model from the start: {', '.join(included)}")
        evidence = screen(problem, before, list(included), folds)
        current = fit(problem, ordered(included), noise_sigma(before, problem))
        why = "in a static-pose log's model from the start: mass, COM and bias are what static poses give"
        added = [(c.name, dataclasses.replace(c, included=why)) for c in evidence]
        remaining = [n for n in remaining if n not in included]
    while remaining:
        report(f"testing {', '.join(remaining)}")
        results = screen(problem, current, remaining, folds)
        rounds.append(results)
        supported = sorted((c for c in results if c.supported), key=lambda c: -c.loss_reduction)
        for best in supported:  # the best supported candidate whose joint fit does lower the loss
            report(f"adding {best.name}")
            refitted = _refit(problem, current, best, folds, selections)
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
                current, added = _prune(problem, current, added, folds, removed, report, included)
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
    current, added = _undetermined_out(problem, current, added, rejected, report, included)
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
    stops: dict = {}  # the projections that stopped short of converging: label → (status, fit's mass)
    diagnosis = Diagnosis(motion=motion, problem=problem, fit_rows=fit_rows, holdout_rows=holdout_rows,
                          before=before, after=after, added=added, rounds=rounds,
                          whiteness_before=white_before, whiteness_after=white_after,
                          after_pi=_consistent(after, options.mass, options.shape, stops, "after"),
                          before_pi=_consistent(before, options.mass, None, stops, "before"),
                          options=options, removed=removed, sources=sources, rejected=rejected,
                          final=final, final_pi=_consistent(final, options.mass, options.shape, stops,
                                                            "after"),
                          before_final=before_final,
                          before_final_pi=_consistent(before_final, options.mass, None, stops, "before"),
                          projection_notes=projection_notes(stops),
                          rows_in_log=len(log.t), log_t=np.asarray(log.t), flexible_vs_delay=comparison,
                          static_labels=static_labels,
                          modes=selections.get("flexible") if "flexible" in after.effects else None,
                          mode_fits=(selections.get("flexible_fits", []) if "flexible" in after.effects
                                     else []))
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


def _consistent(result: Fit, mass: float | None, shape: Shape | None = None, stops: dict | None = None,
                label: str = "") -> np.ndarray:
    """The consistent π closest to the fit's in its information metric; with a shape prior, also
    with its mass inside the shape (:mod:`oed.identify.shape_prior`). A projection that stops short
    of converging is recorded in ``stops`` under ``label`` (status, the fit's mass) rather than
    logged, so that a run says so once (:func:`~oed.identify.consistent.projection_notes`)."""
    rows = None if shape is None else constraint_rows(shape)
    if is_physical(result.pi) and (rows is None or np.all(rows @ result.pi >= 0)):
        return result.pi
    # the metric of π alone, the effects held: the report predicts with the projected π and the
    # effects' values as fitted (payload.prediction_with), so the projection keeps that prediction
    # closest to the fit's. π's marginal covariance would let π slide, cheaply, along directions
    # the data fix only jointly with an effect (a mass against a mode's gains) and wreck it.
    information = result.pi_information.copy()
    if mass is not None:
        information[0, 0] = 1.0
    interior = None if shape is None else uniform_solid(shape, mass or max(float(result.pi[0]), 1e-6))

    def stopped(status: str) -> None:
        if stops is not None:
            stops.setdefault(label, (status, float(result.pi[0])))

    return physically_consistent(result.pi, information, mass, rows, interior,
                                 on_stop=stopped if stops is not None else None)



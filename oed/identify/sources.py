"""Choosing where each kinematic signal comes from, by held-out prediction.

A log may offer two or three sources of one signal (:attr:`LogMotion.alternatives`): ω from a
gyroscope or from the differentiated pose; ω̇ logged or differentiated; a − g from an
accelerometer (smoothed at one of several cutoffs), from the differentiated position, or
neglected (``quasi-static``: gravity from the orientation alone). A noise floor cannot see a
systematic error of a source (an accelerometer's own gain, offset or tilt, a lag between two
clocks); a held-out prediction can. So every source is a candidate in the blocked
cross-validation that chooses the effects (:mod:`oed.identify.diagnose`), scored with the
rigid body + bias model:

1. The starting model is the simplest one the loop could choose: the **gravity-only** rigid
   body + bias (a − g quasi-static, ω and ω̇ neglected), the baseline a person would fit first.
2. For a − g, then for ω with ω̇, each alternative is tried with the others held (passes repeat
   until nothing changes, so an a − g chosen without the inertial terms is judged again with
   them), and the one with the smallest held-out loss over all blocks replaces the current
   choice when that loss is lower than the current choice's. Choosing the kinematics is
   choosing how to predict, not a claim that an effect exists, and the held-out loss already
   charges a model for its parameters (the inertial terms' six are paid for in the blocks they
   do not help), so no test or margin guards the switch. Each was tried on the logs of a
   robustness sweep: a test at a Bonferroni share of 1 % kept the gravity-only model on a 50 Hz
   stop-and-go log (8 blocks, half at rest; the accelerometer 85 % better held out, p 0.006) that
   then predicted its hold-out 13× worse than plain least squares with the accelerometer; a
   one-standard-error margin (t > 1) kept the inertial terms out of a log whose unmodelled
   delay and gains swamped them in the fitting part (0.6 % lower held-out loss, p 0.37), so the
   loop found neither effect and predicted its hold-out 2.8× worse than that baseline. Without a
   margin, the inertial terms of a hand that barely moves are taken on a 0.1 % lower loss: no
   harm to the prediction, and the report then calls the inertia not identifiable. Each
   alternative's one-sided t-test p-value against the current choice (the same test as an
   effect's) is reported, and ties go to what each source's noise floor prefers (log_motion's
   first guess, fixed before any held-out loss is seen): among the current choice and the
   alternatives with a lower loss, those as good as the best (not significantly worse at
   ``ALPHA`` over their number).
3. Every choice is fitted with the same channel weights (those of the gravity-only fit), and two
   choices are compared on the grid times valid for both, so the losses compare.

The result says which source won and by how much (:class:`SourceChoice`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from oed.identify.estimate import regressor_of
from oed.identify.evidence import heldout_losses, heldout_t_test, normal_equations_by_block
from oed.identify.kinematics import LogMotion
from oed.identify.residuals import ALPHA
from oed.model.effects import EFFECTS

#: Passes of the coordinate search over the signals (it stops earlier when a pass changes nothing).
MAX_PASSES = 3
#: The name of the model with the inertial terms neglected (ω = ω̇ = 0).
NEGLECTED = "neglected"


@dataclass(frozen=True)
class Configuration:
    """One choice of sources: names of :attr:`LogMotion.alternatives` (``omega`` may be ``neglected``)."""

    omega: str
    domega: str
    specific_force: str
    orientation: str = "pose"  # where the orientation came from: pose or joints

    def label(self) -> str:
        if self.omega == NEGLECTED:
            return f"a − g: {self.specific_force}; ω, ω̇ neglected"
        return f"a − g: {self.specific_force}; ω: {self.omega}; ω̇: {self.domega}"

    def as_dict(self) -> dict:
        """The contract's words (``docs/outputs.md``), the cutoff of an accelerometer kept apart.

        ω and ω̇ neglected come from no source: ``omega`` and ``domega`` are then absent (the
        contract names a source for each, and none was used), ``neglected`` lists them and
        ``inertial_terms`` is false."""
        source = self.specific_force.split(" ")[0]
        out = {"omega": self.omega, "domega": self.domega, "specific_force": source,
               "inertial_terms": self.omega != NEGLECTED}
        if self.omega == NEGLECTED:
            del out["omega"], out["domega"]
            out.update(neglected=["omega", "domega"],
                       note="ω and ω̇ neglected (taken as 0): no source of them predicted held-out "
                            "blocks better")
        if self.specific_force != source:
            out["accelerometer_cutoff_hz"] = float(self.specific_force.split(" ")[1])
        return out


@dataclass(frozen=True)
class SourceChoice:
    """The chosen configuration and the evidence: each tried configuration's held-out loss."""

    chosen: Configuration
    baseline: Configuration
    scores: list  # [{"sources": label, "heldout_loss_relative": L / L_baseline, "chosen": bool, ...}]
    improvement: float  # 1 − L_chosen / L_baseline over all blocks

    def as_dict(self) -> dict:
        return {"test": "blocked cross-validation of the rigid body + bias: the lower held-out loss over all "
                        "blocks decides, ties going to the noise floor's first guess; each candidate's "
                        "one-sided t-test p-value on per-block log held-out loss ratios against the current "
                        "choice is reported",
                "baseline": self.baseline.label(), "chosen": self.chosen.label(),
                "heldout_loss_reduction_vs_baseline": self.improvement, "candidates": self.scores}


def gravity_only(motion: LogMotion) -> Configuration:
    """The simplest model's sources: a − g quasi-static, ω and ω̇ neglected."""
    orientation = "joints" if "joints" in motion.alternatives["omega"] else "pose"
    return Configuration(NEGLECTED, NEGLECTED, "quasi-static", orientation)


def motion_for(motion: LogMotion, config: Configuration) -> LogMotion:
    """The log's motion with the signals of ``config`` (its ``sources`` described to match)."""
    sources = described_sources(motion.sources, config)
    if config.omega == NEGLECTED:
        zero = np.zeros_like(motion.omega)
        sf = motion.alternatives["specific_force"][config.specific_force]
        return dataclasses.replace(motion, omega=zero, domega=zero, specific_force=sf,
                                   valid=motion.valid_for([("specific_force", config.specific_force)]),
                                   chosen=config.as_dict(), sources=sources)
    out = motion.with_sources(config.omega, config.domega, config.specific_force)
    return dataclasses.replace(out, chosen=config.as_dict(), sources=sources)


def described_sources(sources: dict, config: Configuration) -> dict:
    """:attr:`LogMotion.sources` (the first guess's words for people) rewritten for ``config``: the
    signals it neglects say so, and a pose log's ω, ω̇ and a − g name the alternative chosen."""
    out = dict(sources)
    specific_force = config.specific_force.split(" ")
    if specific_force[0] == "quasi-static":
        out["specific_force"] = "neglected (quasi-static: gravity from the orientation alone)"
    elif specific_force[0] == "accelerometer":
        out["specific_force"] = "accelerometer, smoothed" + (
            f" below {specific_force[1]} Hz" if len(specific_force) > 1 else "")
    elif config.orientation == "pose":
        out["specific_force"] = "differentiated position and pose"
    if config.omega == NEGLECTED:
        out["omega"] = out["domega"] = "neglected (taken as 0)"
    elif config.orientation == "pose":
        out["omega"] = "gyroscope, smoothed" if config.omega == "gyro" else "differentiated pose"
        out["domega"] = "logged, smoothed" if config.domega == "logged" else f"differentiated {config.omega}"
    return out


def _losses(motion: LogMotion, config: Configuration, rows: np.ndarray, sigma: np.ndarray,
            blocks: list[np.ndarray], ctx) -> np.ndarray:
    """Held-out loss (K,) of each block for the rigid body + bias with ``config``'s signals."""
    m = motion_for(motion, config)
    Y = regressor_of(m.omega, m.domega, m.specific_force)
    X = np.concatenate([Y, EFFECTS["bias"].columns(ctx)], axis=2)
    return heldout_losses(*normal_equations_by_block(X, motion.wrench, blocks, sigma))


def _significant(current: np.ndarray, candidate: np.ndarray, threshold: float) -> tuple[bool, float]:
    """Whether per-block held-out losses ``candidate`` (K,) beat ``current`` (K,): a lower total and
    the one-sided t-test of an effect's evidence (:func:`~oed.identify.evidence.heldout_t_test`)
    below ``threshold``; and its p-value."""
    _, p_value = heldout_t_test(current, candidate)
    return bool(candidate.sum() < current.sum() and p_value < threshold), p_value


def _agrees(config: Configuration, default: Configuration, stage: str) -> bool:
    if stage == "specific_force":
        return config.specific_force == default.specific_force
    return (config.omega, config.domega) == (default.omega, default.domega)


def _pairs(config: Configuration) -> list[tuple[str, str]]:
    """The alternatives (signal, name) a configuration uses (:meth:`LogMotion.valid_for`)."""
    if config.omega == NEGLECTED:
        return [("specific_force", config.specific_force)]
    domega = "logged" if config.domega == "logged" else f"differentiated {config.omega}"
    return [("omega", config.omega), ("domega", domega), ("specific_force", config.specific_force)]


def choose_sources(motion: LogMotion, rows: np.ndarray, sigma: np.ndarray, folds: int, ctx) -> SourceChoice:
    """The sources that predict held-out blocks of ``rows`` best (module doc). σ (6,) channel weights.

    Two configurations are compared on the grid times of ``rows`` valid for both (a source whose
    filter depends on its padding near an end leaves those times out, :func:`log_motion`), cut
    into ``folds`` blocks.
    """
    alt = motion.alternatives
    baseline = gravity_only(motion)
    cache: dict = {}

    def compare(a: Configuration, b: Configuration) -> tuple[np.ndarray, np.ndarray]:
        """Per-block held-out losses of a and of b on the rows valid for both."""
        key = frozenset((a, b))
        if key not in cache:
            common = rows & motion.valid_for(_pairs(a) + _pairs(b))
            if common.sum() < 3 * folds:
                common = rows
            blocks = np.array_split(np.nonzero(common)[0], folds)
            cache[key] = {c: _losses(motion, c, common, sigma, blocks, ctx) for c in (a, b)}
        return cache[key][a], cache[key][b]

    def reduction(a: Configuration, b: Configuration) -> float:
        """1 − L_b / L_a over all blocks: how much better b predicts than a."""
        la, lb = compare(a, b)
        with np.errstate(over="ignore"):  # ~0 against ~0 (a log that never moves): not finite, said so
            return float(1.0 - lb.sum() / max(la.sum(), np.finfo(float).tiny))

    def significant(a: Configuration, b: Configuration, threshold: float) -> tuple[bool, float]:
        """Whether b predicts significantly better than a (and the p-value)."""
        return _significant(*compare(a, b), threshold)

    guess = motion.chosen or {}
    default = Configuration(guess.get("omega", ""), guess.get("domega", ""), guess.get("specific_force", ""))
    current = baseline
    p_values: dict[Configuration, float] = {}
    tried: set[Configuration] = set()
    omegas = [(o, "differentiated") for o in alt["omega"]] + [(o, "logged") for o in alt["omega"]
                                                                if "logged" in alt["domega"]]
    for _ in range(MAX_PASSES):  # coordinate search: a − g, then ω with ω̇, until neither changes
        start = current
        for stage in ("specific_force", "omega"):
            if stage == "specific_force":
                options = [dataclasses.replace(current, specific_force=s) for s in alt["specific_force"]]
            else:
                options = [Configuration(o, d, current.specific_force, current.orientation)
                           for o, d in omegas]
                options.append(dataclasses.replace(current, omega=NEGLECTED, domega=NEGLECTED))
            options = [c for c in options if c != current]
            if not options:
                continue
            tried.update(options)
            passing = []
            for c in options:
                p_values[c] = heldout_t_test(*compare(current, c))[1]
                if reduction(current, c) > 0:
                    passing.append(c)
            if not passing:
                continue
            best = max(passing, key=lambda c: reduction(current, c))
            # among the current choice and the options that count, those that predict as well as
            # the best (not significantly worse): the one each source's noise floor prefers
            # (log_motion's first guess), which the current choice may be
            tie = ALPHA / len(options)
            tied = [c for c in [current, *passing] if c == best or not significant(c, best, tie)[0]]
            preferred = [c for c in tied if _agrees(c, default, stage)]
            current = preferred[0] if preferred else best
        if current == start:
            break
    tried.add(baseline)
    relative = {c: 1.0 - reduction(baseline, c) if c != baseline else 1.0 for c in tried}
    scores = [{"sources": c.label(), **c.as_dict(), "heldout_loss_relative": float(relative[c]),
               "p_value_vs_current": p_values.get(c), "chosen": c == current}
              for c in sorted(tried, key=lambda c: relative[c])]
    return SourceChoice(chosen=current, baseline=baseline, scores=scores,
                        improvement=float(1.0 - relative[current]))

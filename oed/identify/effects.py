"""The effect library: augmentations of the rigid-body measurement model, each with its cause.

The rigid model predicts the wrench ``p(t) = Y(t) π`` (:mod:`oed.wrench`). A real
sensor logs that wrench after a chain of effects, applied in this order (the
physical order from the object to the logged number)::

    logged(t) = S · blockdiag(Rᵀ, Rᵀ) · [H ∗ p](t − d) + b + ḃ (t − t₀)
                scale  misalignment      flexible  delay   bias  drift

Every effect is linear in the wrench it acts on, so the logged wrench stays linear
in π for fixed effect parameters: ``logged = Ỹ(θ) π + b + ḃ (t − t₀)`` with ``Ỹ`` the
regressor passed through the chain. ``bias`` and ``drift`` are linear parameters
(their columns are constant); the others are *transforms* with parameters θ that
enter nonlinearly, fitted by Gauss–Newton with their sensitivities
(:mod:`oed.estimate`). Each transform also gives *screening columns*: the first-order
change of the logged wrench that its presence would cause about "no effect", which
is how the loop tests a candidate linearly before fitting it (:mod:`oed.diagnose`).

Parameter names and units follow ``docs/outputs.md`` (SI, sensor frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from oed.identify.signals import derivative, flexible_filter, lowpass, shift
from oed.model.rotations import exp_so3


@dataclass(frozen=True)
class Context:
    """What effects need to know about the grid: times (M,) s, rate Hz, t₀ s (log start)."""

    t: np.ndarray
    rate: float
    t0: float


class Effect:
    """One augmentation of the measurement model (see the module doc)."""

    name: str = ""
    size: int = 0  # number of parameters θ
    linear: bool = False  # True: additive columns, linear parameters

    def parameters(self, theta: np.ndarray) -> dict:
        """θ in the contract's names and SI units."""
        raise NotImplementedError

    def columns(self, ctx: Context) -> np.ndarray:
        """Linear effects: additive columns (M, 6, size) with logged += columns @ θ."""
        raise NotImplementedError

    def transform(self, theta: np.ndarray, x: np.ndarray, ctx: Context) -> np.ndarray:
        """Transforms: the logged version of wrench signals x (M, 6, ...)."""
        raise NotImplementedError

    def screening_columns(self, prediction: np.ndarray, ctx: Context) -> np.ndarray:
        """Transforms: first-order change (M, 6, k) of the logged wrench about no effect."""
        raise NotImplementedError

    def from_screening(self, coefficients: np.ndarray) -> np.ndarray:
        """Transforms: θ from the least-squares coefficients of :meth:`screening_columns`."""
        raise NotImplementedError

    def perturbation(self, ctx: Context) -> np.ndarray:
        """Transforms: step (size,) of the central differences that give the sensitivities."""
        raise NotImplementedError

    def free_columns(self, theta: np.ndarray, ctx: Context) -> np.ndarray | None:
        """Transforms with a state: columns (M, 6, k) of their free response from unknown initial
        states, fitted as linear parameters; None for a transform without a state."""
        return None

    def prior_std(self) -> float | None:
        """Transforms: the standard deviation of a weak Gaussian prior on θ about 0, or None."""
        return None

    def starts(self, coefficients: np.ndarray, ctx: Context) -> list[np.ndarray]:
        """Transforms: starting θ for the joint fit; the best of them (lowest loss) is refined."""
        return [self.from_screening(coefficients)]


class Bias(Effect):
    """Constant offset of the sensor: ``logged = w + [b_f; b_τ]``.

    Physical cause: the F/T sensor's zero differs from the last tare (temperature,
    mounting preload, a tare taken with something attached); every session has its own.
    """

    name, size, linear = "bias", 6, True

    def parameters(self, theta):
        return {"force": theta[:3].tolist(), "torque": theta[3:].tolist()}

    def columns(self, ctx):
        return np.broadcast_to(np.eye(6), (len(ctx.t), 6, 6))


class Drift(Effect):
    """Offset that changes linearly in time: ``logged = w + ḃ (t − t₀)``, t₀ the log's start.

    Physical cause: the strain gauges warm up (or cool down) during the experiment, so
    the zero walks away from the tare taken at the start.
    """

    name, size, linear = "drift", 6, True

    def parameters(self, theta):
        return {"force_rate": theta[:3].tolist(), "torque_rate": theta[3:].tolist()}

    def columns(self, ctx):
        return np.eye(6)[None, :, :] * (ctx.t - ctx.t0)[:, None, None]


class Delay(Effect):
    """The wrench stream lags the kinematics: the row at t holds the wrench of t − d (θ = [d] s).

    Physical cause: different clocks, buffers and filters on the two paths (an F/T
    amplifier's low-pass, a network hop, a controller that logs kinematics of the next
    cycle). Continuous, so sub-sample delays are estimated too.
    """

    name, size = "delay", 1

    def parameters(self, theta):
        return {"delay_s": float(theta[0])}

    def transform(self, theta, x, ctx):
        return shift(x, float(theta[0]) * ctx.rate)

    def screening_columns(self, prediction, ctx):
        return -derivative(prediction, ctx.rate)[:, :, None]

    def from_screening(self, coefficients):
        return np.array([coefficients[0]])

    def perturbation(self, ctx):
        return np.array([0.1 / ctx.rate])


def _rotate_wrench(rotation: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Apply ``rotation`` (3, 3) to the force and torque blocks of x (M, 6, ...)."""
    out = np.empty_like(x)
    out[:, :3] = np.einsum("ij,nj...->ni...", rotation, x[:, :3])
    out[:, 3:] = np.einsum("ij,nj...->ni...", rotation, x[:, 3:])
    return out


class Misalignment(Effect):
    """The sensor axes are rotated from where the model puts them (θ = rotation vector φ, rad).

    ``logged = Rᵀ w`` for force and torque, R = exp(S(φ)): the real sensor axes relative
    to the declared ones. Physical cause: a sensor mounted a few degrees off its drawing
    (a flange bolt pattern with several positions, an adapter plate, a wrong URDF frame).
    """

    name, size = "misalignment", 3

    def parameters(self, theta):
        return {"rotation_vector": theta.tolist()}

    def transform(self, theta, x, ctx):
        return _rotate_wrench(exp_so3(theta).T, x)

    def screening_columns(self, prediction, ctx):
        # Rᵀ w ≈ w − φ × w = w + S(w) φ, for the force and the torque
        columns = np.zeros(prediction.shape + (3,))
        for block in (slice(0, 3), slice(3, 6)):
            v = prediction[:, block]
            columns[:, block] = np.stack([
                np.stack([np.zeros_like(v[:, 0]), -v[:, 2], v[:, 1]], axis=1),
                np.stack([v[:, 2], np.zeros_like(v[:, 0]), -v[:, 0]], axis=1),
                np.stack([-v[:, 1], v[:, 0], np.zeros_like(v[:, 0])], axis=1),
            ], axis=1)
        return columns

    def from_screening(self, coefficients):
        return np.asarray(coefficients, dtype=float).copy()

    def perturbation(self, ctx):
        return np.full(3, 1e-4)


class Scale(Effect):
    """Per-axis gains: ``logged_i = s_i w_i`` (θ = ln s, six values; contract: the gains s).

    Physical cause: a calibration matrix that is off (an old calibration, the wrong
    sensor's file, a gain set by hand). A gain common to all six axes is the same as
    a heavier object unless the mass is known (``--mass``); without it the force gains are
    reported with their geometric mean at 1 (the mass takes a common force gain). Gains in
    logarithms stay positive.
    """

    name, size = "scale", 6

    def parameters(self, theta):
        gains = np.exp(np.clip(theta, -MAX_LOG_GAIN, MAX_LOG_GAIN))
        return {"force": gains[:3].tolist(), "torque": gains[3:].tolist()}

    def transform(self, theta, x, ctx):
        # bounded in the exponent: a trial step of Gauss–Newton never overflows, and no gain leaves
        # MAX_LOG_GAIN (far outside the prior; such a fit is refused, see oed.identify.diagnose)
        gains = np.exp(np.clip(theta, -MAX_LOG_GAIN, MAX_LOG_GAIN)).reshape((1, 6) + (1,) * (x.ndim - 2))
        return gains * x

    def screening_columns(self, prediction, ctx):
        return prediction[:, :, None] * np.eye(6)[None, :, :]

    def from_screening(self, coefficients):
        # the screening coefficients are ds = s − 1 ≈ d ln s at first order
        return np.asarray(coefficients, dtype=float).copy()

    def perturbation(self, ctx):
        return np.full(6, 1e-4)

    def prior_std(self):
        """ln s ~ N(0, 0.1²): a calibration is rarely off by more than about ten percent. The prior
        is weak where the motion sees a gain (a percent-level gain is determined to a fraction of
        a percent) and holds at 1 a gain whose axis the rigid model predicts as nearly zero, which
        least squares alone would let run off to fit noise."""
        return GAIN_PRIOR_STD


def _logistic(x: float) -> float:
    return float(1.0 / (1.0 + np.exp(-x)))


class Flexible(Effect):
    """A lightly damped mode between sensor and object (θ = [ln f_n, logit ζ], so 0 < ζ < 1).

    ``logged = H ∗ w`` with ``H(s) = (2ζω s + ω²)/(s² + 2ζω s + ω²)``, ω = 2π f_n: the
    wrench that a spring and a damper in parallel pass on to the object
    (:func:`oed.signals.flexible_filter`). Physical cause: a compliant grasp (soft
    fingertips, a gripper that yields), a long tool or a bracket that rings.
    Its low-frequency signature is ``−p̈/ω² + 2ζ p⃛/ω³``: unlike a delay, it starts
    with the *second* derivative of the wrench.
    """

    name, size = "flexible", 2

    def parameters(self, theta):
        return {"frequency_hz": [float(np.exp(theta[0]))], "damping_ratio": [float(_logistic(theta[1]))]}

    def transform(self, theta, x, ctx):
        return flexible_filter(x, ctx.rate, float(np.exp(theta[0])), float(_logistic(theta[1])))

    def screening_columns(self, prediction, ctx):
        band = 0.25 * ctx.rate
        second = lowpass(derivative(derivative(prediction, ctx.rate), ctx.rate), ctx.rate, band)
        third = lowpass(derivative(second, ctx.rate), ctx.rate, band)
        return np.stack([-second, third], axis=2)

    def from_screening(self, coefficients):
        c2, c3 = float(coefficients[0]), float(coefficients[1])
        omega = 1.0 / np.sqrt(c2) if c2 > 0 else 2 * np.pi * 10.0
        damping = float(np.clip(0.5 * c3 * omega**3, 0.01, 0.9))
        return np.array([np.log(omega / (2 * np.pi)), np.log(damping / (1.0 - damping))])

    def perturbation(self, ctx):
        return np.array([1e-3, 1e-3])

    def free_columns(self, theta, ctx):
        """The mode's free response from its two initial states, per axis (12 columns).

        A log rarely starts with the mode at rest: it may already ring. The filter starts in the
        steady state of the first sample, and these columns add whatever it was really doing;
        their span is closed under the delay and the constant rotation and gains that follow.
        """
        n = len(ctx.t)
        impulse = np.zeros((n, 2))
        for k in range(2):
            state = np.zeros((2, 1))
            state[k] = 1.0
            impulse[:, k] = flexible_filter(np.zeros((n, 1)), ctx.rate, float(np.exp(theta[0])),
                                            float(_logistic(theta[1])), initial_state=state)[:, 0]
        columns = np.zeros((n, 6, 12))
        for axis in range(6):
            columns[:, axis, 2 * axis:2 * axis + 2] = impulse
        return columns

    def starts(self, coefficients, ctx):
        """The screening estimate, and a grid of modes from 0.5 Hz to 0.4 × the rate (ζ 0.05, 0.2, 0.6):
        the low-frequency signature cannot tell a mode far above the motion, so the fit is started
        from the best of them."""
        grid = [np.array([np.log(f), np.log(z / (1 - z))])
                for f in np.geomspace(0.5, 0.4 * ctx.rate, 12) for z in (0.05, 0.2, 0.6)]
        return [self.from_screening(coefficients)] + grid


#: Prior standard deviation of a sensor's log gain (see :meth:`Scale.prior_std`).
GAIN_PRIOR_STD = 0.1
#: The largest |ln s| a scale fit may take: ten prior standard deviations (gains 0.37 … 2.7).
MAX_LOG_GAIN = 10 * GAIN_PRIOR_STD

EFFECTS: dict[str, Effect] = {e.name: e for e in (Bias(), Drift(), Delay(), Misalignment(), Scale(),
                                                   Flexible())}
#: The order in which transforms act on the rigid wrench (object → logged number).
TRANSFORM_ORDER = ("flexible", "delay", "misalignment", "scale")
#: The additive effects, in the order of their columns.
ADDITIVE_ORDER = ("bias", "drift")


def parse_effect_names(text: str) -> tuple[str, ...]:
    """``"bias,delay"`` → ("bias", "delay"); ``"none"`` → (); ``"all"`` → every effect.

    Raises ValueError naming an unknown effect.
    """
    text = text.strip()
    if text == "none":
        return ()
    if text == "all":
        return tuple(EFFECTS)
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    unknown = [n for n in names if n not in EFFECTS]
    if unknown or not names:
        raise ValueError(f"unknown effect {unknown[0] if unknown else text!r}; "
                         f"expected a comma-separated list of {', '.join(EFFECTS)}, or none, or all")
    return names


def apply_transforms(x: np.ndarray, theta: dict[str, np.ndarray], ctx: Context) -> np.ndarray:
    """Pass wrench signals x (M, 6, ...) through the transforms in ``theta`` (name → θ), in order."""
    for name in TRANSFORM_ORDER:
        if name in theta:
            x = EFFECTS[name].transform(theta[name], x, ctx)
    return x

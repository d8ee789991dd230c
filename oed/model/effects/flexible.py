"""``flexible``: lightly damped modes between the sensor and the object (one shared, or up to three
with a gain per axis)."""

from __future__ import annotations

import numpy as np

from oed.model.effects.base import Effect
from oed.model.signals import derivative, flexible_filter, lowpass

#: The most modes the loop fits (a grasp compliant about its three principal axes).
MAX_MODES = 3
#: Parameters of one mode with per-axis gains: ln f, logit ζ, six gains.
MODE_SIZE = 8


def _logistic(x):
    from scipy.special import expit  # no overflow at either end

    return expit(np.asarray(x, dtype=float))


def mode_count(theta) -> int:
    """Number of modes in θ: 1 for the shared mode (len 2), k for k modes with gains (len 8k)."""
    n = len(theta)
    return 1 if n == 2 else n // MODE_SIZE


def modes_of(theta) -> list[tuple[float, float, np.ndarray]]:
    """θ as a list of (frequency Hz, damping ratio, gains (6,)); the shared mode has gains 1."""
    theta = np.asarray(theta, dtype=float)
    if len(theta) == 2:
        return [(float(np.exp(theta[0])), float(_logistic(theta[1])), np.ones(6))]
    if len(theta) % MODE_SIZE or not len(theta):
        raise ValueError(f"flexible: θ of length {len(theta)}; expected 2, or 8 per mode")
    return [(float(np.exp(m[0])), float(_logistic(m[1])), m[2:].copy())
            for m in theta.reshape(-1, MODE_SIZE)]


def theta_of(modes) -> np.ndarray:
    """The inverse of :func:`modes_of` for modes with gains: [(f Hz, ζ, gains (6,)), ...] → θ (8k,)."""
    def logit(z):
        z = float(np.clip(z, 1e-9, 1.0 - 1e-12))  # a mode at its bound stays at its bound
        return np.log(z / (1.0 - z))

    return np.concatenate([np.r_[np.log(f), logit(z), np.asarray(g, dtype=float)] for f, z, g in modes])


def with_gains(theta) -> np.ndarray:
    """θ with gains: the shared mode (len 2) as one mode of gain 1 on every axis."""
    return theta_of(modes_of(theta))


class Flexible(Effect):
    """Lightly damped modes between sensor and object.

    θ = [ln f_n, logit ζ] (length 2): one mode on every axis, ``logged = H ∗ w`` with
    ``H(s) = (2ζω s + ω²)/(s² + 2ζω s + ω²)``, ω = 2π f_n: the wrench that a spring and a
    damper in parallel pass on to the object (:func:`oed.model.signals.flexible_filter`).

    θ = [ln f_k, logit ζ_k, g_k (6)] per mode (length 8k, k ≤ :data:`MAX_MODES`): modes that
    reach the axes in their own measure, ``logged_a = w_a + Σ_k g_ka (H_k ∗ w_a − w_a)``: a grasp
    compliant about three hinges is three modes, each at its own frequency, each with its gain
    on the axes its hinge passes through (the shared mode is one mode with all gains 1).

    Physical cause: a compliant grasp (soft fingertips, a gripper that yields), a long tool or a
    bracket that rings. Its low-frequency signature is ``g (−p̈/ω² + 2ζ p⃛/ω³)`` per axis: unlike
    a delay, it starts with the *second* derivative of the wrench.
    """

    name, size = "flexible", 2
    units = (("frequency_hz", "Hz"), ("damping_ratio", "1"), ("axis_gains", "1, [k][6], with several modes"))
    cause = ("lightly damped modes between sensor and object (compliant grasp, ringing tool): one on "
             "every axis, or up to three with a gain per axis")
    not_marginalised = "a flexible mode is not linear in a parameter the design can marginalise"

    def parameters(self, theta):
        modes = modes_of(theta)
        out = {"frequency_hz": [f for f, _, _ in modes], "damping_ratio": [z for _, z, _ in modes]}
        if len(theta) != 2:
            out["axis_gains"] = [g.tolist() for _, _, g in modes]
        return out

    def transform(self, theta, x, ctx):
        if len(theta) == 2:
            return flexible_filter(x, ctx.rate, float(np.exp(theta[0])), float(_logistic(theta[1])))
        out = np.array(x, dtype=float)
        shape = (1, 6) + (1,) * (x.ndim - 2)
        for f, z, g in modes_of(theta):
            out += g.reshape(shape) * (flexible_filter(x, ctx.rate, f, z) - x)
        return out

    def screening_columns(self, prediction, ctx):
        """Per axis, the mode's first-order signature −p̈_a and p⃛_a (12 columns, axis a's pair at
        2a, 2a + 1): modes that differ by axis show in their own axes' coefficients."""
        band = 0.25 * ctx.rate
        second = lowpass(derivative(derivative(prediction, ctx.rate), ctx.rate), ctx.rate, band)
        third = lowpass(derivative(second, ctx.rate), ctx.rate, band)
        columns = np.zeros(prediction.shape[:2] + (12,))
        for axis in range(6):
            columns[:, axis, 2 * axis] = -second[:, axis]
            columns[:, axis, 2 * axis + 1] = third[:, axis]
        return columns

    def from_screening(self, coefficients):
        """The shared mode from the per-axis coefficients: the axes whose −p̈ coefficient is positive
        (a mode below the sampling band), their median ω."""
        c = np.asarray(coefficients, dtype=float).reshape(-1, 2)
        omegas = [(1.0 / np.sqrt(c2), c3) for c2, c3 in c if c2 > 0]
        if not omegas:
            return np.array([np.log(10.0), np.log(0.2 / 0.8)])
        omega = float(np.median([w for w, _ in omegas]))
        c3 = float(np.median([c3 for _, c3 in omegas]))
        damping = float(np.clip(0.5 * c3 * omega**3, 0.01, 0.9))
        return np.array([np.log(omega / (2 * np.pi)), np.log(damping / (1.0 - damping))])

    def axis_frequencies(self, coefficients) -> list[float]:
        """The frequencies (Hz) that the axes' screening coefficients point at, one per axis whose
        −p̈ coefficient is positive: seeds for modes that differ by axis."""
        c = np.asarray(coefficients, dtype=float).reshape(-1, 2)
        return [float(1.0 / np.sqrt(c2) / (2 * np.pi)) for c2, _ in c if c2 > 0]

    def perturbation(self, ctx):
        return np.array([1e-3, 1e-3])

    def perturbation_for(self, theta, ctx) -> np.ndarray:
        """Central-difference steps (len θ,) for θ of any number of modes."""
        if len(theta) == 2:
            return self.perturbation(ctx)
        return np.tile(np.r_[1e-3, 1e-3, np.full(6, 1e-4)], mode_count(theta))

    def free_columns(self, theta, ctx):
        """Each mode's free response from its two initial states, per axis (12 columns per mode).

        A log rarely starts with the mode at rest: it may already ring. The filter starts in the
        steady state of the first sample, and these columns add whatever it was really doing;
        their span is closed under the delay and the constant rotation and gains that follow.
        """
        n = len(ctx.t)
        blocks = []
        for f, z, _ in modes_of(theta):
            impulse = np.zeros((n, 2))
            for k in range(2):
                state = np.zeros((2, 1))
                state[k] = 1.0
                impulse[:, k] = flexible_filter(np.zeros((n, 1)), ctx.rate, f, z, initial_state=state)[:, 0]
            columns = np.zeros((n, 6, 12))
            for axis in range(6):
                columns[:, axis, 2 * axis:2 * axis + 2] = impulse
            blocks.append(columns)
        return np.concatenate(blocks, axis=2)

    def starts(self, coefficients, ctx):
        """The screening estimate, and a grid of modes from 0.5 Hz to 0.4 × the rate (ζ 0.05, 0.2, 0.6):
        the low-frequency signature cannot tell a mode far above the motion, so the fit is started
        from the best of them."""
        return [self.from_screening(coefficients)] + grid_starts(ctx.rate)


def grid_starts(rate: float) -> list[np.ndarray]:
    """One shared mode at each of 12 frequencies from 0.5 Hz to 0.4 × rate, ζ 0.05, 0.2, 0.6."""
    return [np.array([np.log(f), np.log(z / (1 - z))])
            for f in np.geomspace(0.5, 0.4 * rate, 12) for z in (0.05, 0.2, 0.6)]

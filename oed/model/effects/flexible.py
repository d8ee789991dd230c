"""``flexible``: a lightly damped mode between the sensor and the object."""

from __future__ import annotations

import numpy as np

from oed.model.effects.base import Effect
from oed.model.signals import derivative, flexible_filter, lowpass


def _logistic(x: float) -> float:
    return float(1.0 / (1.0 + np.exp(-x)))


class Flexible(Effect):
    """A lightly damped mode between sensor and object (θ = [ln f_n, logit ζ], so 0 < ζ < 1).

    ``logged = H ∗ w`` with ``H(s) = (2ζω s + ω²)/(s² + 2ζω s + ω²)``, ω = 2π f_n: the
    wrench that a spring and a damper in parallel pass on to the object
    (:func:`oed.model.signals.flexible_filter`). Physical cause: a compliant grasp (soft
    fingertips, a gripper that yields), a long tool or a bracket that rings.
    Its low-frequency signature is ``−p̈/ω² + 2ζ p⃛/ω³``: unlike a delay, it starts
    with the *second* derivative of the wrench.
    """

    name, size = "flexible", 2
    units = (("frequency_hz", "Hz"), ("damping_ratio", "1"))
    cause = "a lightly damped mode between sensor and object (compliant grasp, ringing tool)"
    not_marginalised = "a flexible mode is not linear in a parameter the design can marginalise"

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

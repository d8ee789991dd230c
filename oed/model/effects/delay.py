"""``delay``: the wrench stream lags the kinematics."""

from __future__ import annotations

import numpy as np

from oed.model.effects.base import Effect
from oed.model.signals import derivative, shift


class Delay(Effect):
    """The wrench stream lags the kinematics: the row at t holds the wrench of t − d (θ = [d] s).

    Physical cause: different clocks, buffers and filters on the two paths (an F/T
    amplifier's low-pass, a network hop, a controller that logs kinematics of the next
    cycle). Continuous, so sub-sample delays are estimated too.
    """

    name, size = "delay", 1
    units = (("delay_s", "s"),)
    cause = "the wrench stream lags the kinematics (clocks, filters)"
    needs_rates = needs_wrench = True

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

    def design_size(self, phase):
        return 1

    def design_columns(self, phase, wrench, wrench_rate, t):
        return -wrench_rate

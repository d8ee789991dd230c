"""``bias``: a constant offset of the sensor."""

from __future__ import annotations

import casadi as ca
import numpy as np

from oed.model.effects.base import Context, Effect, output_rows


class Bias(Effect):
    """Constant offset of the sensor: ``logged = w + [b_f; b_τ]``.

    Physical cause: the F/T sensor's zero differs from the last tare (temperature,
    mounting preload, a tare taken with something attached); every session has its own.
    """

    name, size, linear = "bias", 6, True
    units = (("force", "N"), ("torque", "N·m"))
    cause = "the sensor's zero differs from its tare"

    def parameters(self, theta):
        return {"force": theta[:3].tolist(), "torque": theta[3:].tolist()}

    def columns(self, ctx: Context):
        return np.broadcast_to(np.eye(6), (len(ctx.t), 6, 6))

    def design_size(self, phase):
        rows = output_rows(phase)
        return rows.stop - rows.start

    def design_columns(self, phase, wrench, wrench_rate, t):
        return ca.DM.eye(self.design_size(phase))

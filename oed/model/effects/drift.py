"""``drift``: an offset that walks linearly in time."""

from __future__ import annotations

import casadi as ca
import numpy as np

from oed.model.effects.base import Context, Effect, output_rows


class Drift(Effect):
    """Offset that changes linearly in time: ``logged = w + ḃ (t − t₀)``, t₀ the log's start.

    Physical cause: the strain gauges warm up (or cool down) during the experiment, so
    the zero walks away from the tare taken at the start.
    """

    name, size, linear = "drift", 6, True
    units = (("force_rate", "N/s"), ("torque_rate", "N·m/s"))
    cause = "the zero walks linearly in time (warm-up)"

    def parameters(self, theta):
        return {"force_rate": theta[:3].tolist(), "torque_rate": theta[3:].tolist()}

    def columns(self, ctx: Context):
        return np.eye(6)[None, :, :] * (ctx.t - ctx.t0)[:, None, None]

    def design_size(self, phase):
        rows = output_rows(phase)
        return rows.stop - rows.start

    def design_columns(self, phase, wrench, wrench_rate, t):
        return t * ca.DM.eye(self.design_size(phase))

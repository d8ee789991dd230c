"""``scale``: per-axis calibration gains."""

from __future__ import annotations

import casadi as ca
import numpy as np

from oed.model.effects.base import Effect
from oed.spec.enums import Phase

#: Prior standard deviation of a sensor's log gain (see :meth:`Scale.prior_std`).
GAIN_PRIOR_STD = 0.1
#: The largest |ln s| a scale fit may take: ten prior standard deviations (gains 0.37 … 2.7).
MAX_LOG_GAIN = 10 * GAIN_PRIOR_STD


def scale_gauge(phase: Phase):
    """The gains a design marginalises, as a basis (n_out, k) of log-gain directions.

    In the full phase the wrench is linear in all ten parameters, so a gain common to all six
    axes is a heavier object (Σ diag(w) e_i = w = Y π): the force gains are taken with their
    geometric mean at 1, as ``oed diagnose`` reports them (5 directions). In com and inertia
    the known part of the wrench (m (a − g), or m c × (a − g)) tells every gain (3 directions).
    """
    if phase is not Phase.FULL:
        return ca.DM.eye(3)
    basis = np.zeros((6, 5))
    basis[0, 0], basis[2, 0] = 1.0, -1.0
    basis[1, 1], basis[2, 1] = 1.0, -1.0
    basis[3:, 2:] = np.eye(3)
    return ca.DM(basis)


class Scale(Effect):
    """Per-axis gains: ``logged_i = s_i w_i`` (θ = ln s, six values; contract: the gains s).

    Physical cause: a calibration matrix that is off (an old calibration, the wrong
    sensor's file, a gain set by hand). A gain common to all six axes is the same as
    a heavier object unless the mass is known (``--mass``); without it the force gains are
    reported with their geometric mean at 1 (the mass takes a common force gain). Gains in
    logarithms stay positive.
    """

    name, size = "scale", 6
    units = (("force", "gain"), ("torque", "gain"))
    cause = "per-axis gains are off (calibration)"
    needs_wrench = True

    def parameters(self, theta):
        gains = np.exp(np.clip(theta, -MAX_LOG_GAIN, MAX_LOG_GAIN))
        return {"force": gains[:3].tolist(), "torque": gains[3:].tolist()}

    def transform(self, theta, x, ctx):
        # bounded in the exponent: a trial step of Gauss–Newton never overflows, and no gain leaves
        # MAX_LOG_GAIN (far outside the prior; such a fit is refused, see oed.identify.acceptance)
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

    def design_size(self, phase):
        return int(scale_gauge(phase).shape[1])

    def design_columns(self, phase, wrench, wrench_rate, t):
        return ca.diag(wrench) @ scale_gauge(phase)

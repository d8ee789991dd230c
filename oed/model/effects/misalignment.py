"""``misalignment``: the sensor axes rotated from the model's."""

from __future__ import annotations

import casadi as ca
import numpy as np

from oed.model import wrench as rigid
from oed.model.effects.base import Effect
from oed.model.rotations import exp_so3


def rotate_wrench(rotation: np.ndarray, x: np.ndarray) -> np.ndarray:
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
    units = (("rotation_vector", "rad"),)
    cause = "the sensor axes are rotated from the model's"
    needs_wrench = True

    def parameters(self, theta):
        return {"rotation_vector": theta.tolist()}

    def transform(self, theta, x, ctx):
        return rotate_wrench(exp_so3(theta).T, x)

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

    def design_size(self, phase):
        return 3

    def design_columns(self, phase, wrench, wrench_rate, t):
        # the same first order as the screening: Rᵀ w ≈ w + S(w) φ, per 3-vector block
        return ca.vertcat(*[rigid.skew(wrench[k:k + 3]) for k in range(0, wrench.shape[0], 3)])

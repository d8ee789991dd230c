"""The spec's shapes: their rotation helper against Pinocchio's."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from oed.spec.shapes import rpy_matrix


def test_rpy_matrix_is_pinocchios_urdf_rotation():
    rng = np.random.default_rng(4)
    for roll, pitch, yaw in rng.uniform(-np.pi, np.pi, size=(40, 3)):
        np.testing.assert_allclose(rpy_matrix(roll, pitch, yaw), pin.rpy.rpyToMatrix(roll, pitch, yaw),
                                   rtol=0, atol=1e-14)
    # the URDF's order: roll about x first, then pitch about y, then yaw about z (fixed axes)
    quarter = np.pi / 2
    np.testing.assert_allclose(rpy_matrix(quarter, 0.0, 0.0) @ [0, 1, 0], [0, 0, 1], atol=1e-15)
    np.testing.assert_allclose(rpy_matrix(0.0, 0.0, quarter) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    # x: roll leaves it, then yaw turns it to y (the other order would give z)
    np.testing.assert_allclose(rpy_matrix(quarter, 0.0, quarter) @ [1, 0, 0], [0, 1, 0], atol=1e-15)

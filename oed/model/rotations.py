"""SO(3) helpers: the exponential map, quaternions, and orientation integrated from ω.

Numeric only (NumPy). Quaternions are [w, x, y, z] (Hamilton); rotations are (3, 3)
matrices that map body (sensor) axes to world axes.
"""

from __future__ import annotations

import numpy as np


def integrate_orientation(omega: np.ndarray, t: np.ndarray, initial=None) -> np.ndarray:
    """Rotations R(t) (N, 3, 3), body → world, from body angular velocities ω (N, 3) rad/s.

    Integrates ``Ṙ = R S(ω)`` with the exact exponential of the mid-interval ω,
    which is second-order accurate on a dense grid.
    """
    rotation = np.eye(3) if initial is None else np.asarray(initial, dtype=float)
    out = np.empty((len(t), 3, 3))
    out[0] = rotation
    for k in range(1, len(t)):
        rotation = rotation @ exp_so3(0.5 * (omega[k] + omega[k - 1]) * (t[k] - t[k - 1]))
        out[k] = rotation
    return out


def exp_so3(phi: np.ndarray) -> np.ndarray:
    """Rotation matrix exp(S(φ)) of a rotation vector φ (3,) rad (Rodrigues)."""
    angle = float(np.linalg.norm(phi))
    k = np.array([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]])
    if angle < 1e-12:
        return np.eye(3) + k
    return np.eye(3) + np.sin(angle) / angle * k + (1 - np.cos(angle)) / angle**2 * (k @ k)


def quaternion_to_rotation(q) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion [w, x, y, z] (Hamilton)."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def rotation_to_quaternion(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternion [w, x, y, z] (Hamilton, w ≥ 0) of a rotation matrix (3, 3)."""
    R = np.asarray(rotation, dtype=float)
    trace = np.trace(R)
    if trace > 0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = np.empty(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q

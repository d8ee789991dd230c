"""The one check of an inertia tensor that every input of one goes through (a spec's object, a
simulated ground truth)."""

from __future__ import annotations

import numpy as np


def inertia_matrix(values) -> np.ndarray | None:
    """A symmetric (3, 3) kg·m² from 3 diagonal entries or a 3x3 matrix; None when it is neither
    (wrong shape, not finite, not symmetric)."""
    try:
        inertia = np.array(values, dtype=float)
    except (TypeError, ValueError):
        return None
    if inertia.shape == (3,):
        inertia = np.diag(inertia)
    if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)) or not np.allclose(inertia, inertia.T):
        return None
    return inertia


def physical_inertia_problem(inertia: np.ndarray) -> str | None:
    """Why a symmetric inertia about the COM is not a body's (positive principal moments, each no
    larger than the sum of the other two), or None when it is one."""
    moments = np.linalg.eigvalsh(inertia)
    if moments[0] <= 0 or moments[2] > moments[0] + moments[1] + 1e-12:
        return (f"expected a physical inertia (positive, triangle inequality); principal moments "
                f"{moments.round(6).tolist()}")
    return None

"""A shape prior: the object's mass lies inside a known solid (Wensing, Kim & Slotine, RA-L 2017).

The pseudo-inertia ``J = ∫ [x; 1][x; 1]ᵀ dm`` (4×4, :func:`~oed.identify.consistent.pseudo_inertia`)
is linear in π. For an ellipsoid ``{x : (x − c)ᵀ A (x − c) ≤ 1}`` (A ⪰ 0, sensor frame),
``Q = [[−A, A c], [cᵀA, 1 − cᵀ A c]]`` gives ``[x; 1]ᵀ Q [x; 1] = 1 − (x − c)ᵀ A (x − c)``, so a
body whose mass lies inside the ellipsoid has ``tr(Q J) = ∫ (1 − (x − c)ᵀA(x − c)) dm ≥ 0``.
A box is three slabs, each a degenerate ellipsoid ``A = r rᵀ/h²`` (r a box axis, h its half
edge); a cylinder is a radial one (``A = (1 − e eᵀ)/r²``) and a slab along its axis; a sphere is
one. Each condition is linear in π (``tr(Q J(π)) = qᵀ π``), so the prior is a set of linear
inequalities beside J ⪰ 0, enforced in the consistent projection's Ipopt problem
(:func:`~oed.identify.consistent.physically_consistent`).
"""

from __future__ import annotations

import numpy as np

from oed.spec.shapes import Shape, rpy_matrix

#: Constraints of a shape: at most three (a box's slabs).
MAX_CONSTRAINTS = 3


def ellipsoid_q(A: np.ndarray, centre: np.ndarray) -> np.ndarray:
    """Q (4, 4) of the (possibly degenerate) ellipsoid (x − c)ᵀ A (x − c) ≤ 1: tr(Q J) ≥ 0 inside."""
    A, c = np.asarray(A, dtype=float), np.asarray(centre, dtype=float)
    Q = np.zeros((4, 4))
    Q[:3, :3] = -A
    Q[:3, 3] = Q[3, :3] = A @ c
    Q[3, 3] = 1.0 - c @ A @ c
    return Q


def shape_constraints(shape: Shape) -> list[np.ndarray]:
    """The Q matrices (each (4, 4)) whose conditions tr(Q J) ≥ 0 say the mass lies inside ``shape``."""
    R, c = rpy_matrix(*shape.rpy), np.asarray(shape.position, dtype=float)
    if shape.kind == "box":
        return [ellipsoid_q(np.outer(R[:, i], R[:, i]) / (0.5 * shape.size[i]) ** 2, c) for i in range(3)]
    if shape.kind == "cylinder":
        radius, length = shape.size
        axis = R[:, 2]
        return [ellipsoid_q((np.eye(3) - np.outer(axis, axis)) / radius**2, c),
                ellipsoid_q(np.outer(axis, axis) / (0.5 * length) ** 2, c)]
    if shape.kind == "sphere":
        return [ellipsoid_q(np.eye(3) / shape.size[0] ** 2, c)]
    raise ValueError(f"a {shape.kind} bounds no mass")


def constraint_rows(shape: Shape) -> np.ndarray:
    """q (k, 10) with tr(Q_i J(π)) = q_i · π for each constraint of ``shape``."""
    from oed.identify.consistent import pseudo_inertia

    rows = []
    for Q in shape_constraints(shape):
        rows.append([np.trace(Q @ pseudo_inertia(np.eye(10)[j])) for j in range(10)])
    return np.array(rows)


def constrained_covariance(covariance: np.ndarray, pi: np.ndarray, shape: Shape,
                           tolerance: float = 1e-6) -> tuple[np.ndarray, list[bool]]:
    """The covariance (10, 10) of π under the prior: with the constraints active at π (equalities
    to first order), ``Σ − Σ Gᵀ (G Σ Gᵀ)⁺ G Σ``, G their rows; inactive ones change nothing.

    Returns (covariance, active per constraint). A constraint is active when its value is within
    ``tolerance`` of the mass (tr(Q J) ≤ tolerance · m).
    """
    G = constraint_rows(shape)
    values = G @ pi
    active = [bool(v <= tolerance * max(abs(pi[0]), 1e-12)) for v in values]
    if not any(active):
        return covariance, active
    Ga = G[np.array(active)]
    S = Ga @ covariance @ Ga.T
    reduced = covariance - covariance @ Ga.T @ np.linalg.pinv(S) @ Ga @ covariance
    return 0.5 * (reduced + reduced.T), active


def uniform_solid(shape: Shape, mass: float) -> np.ndarray:
    """π (10,) of ``shape`` filled uniformly with ``mass`` kg (inertia about the sensor origin): a
    body strictly inside the prior (each slab's value 2m/3)."""
    c = np.asarray(shape.position, dtype=float)
    inertia = shape.inertia_about_centre(mass) + mass * (c @ c * np.eye(3) - np.outer(c, c))
    return np.r_[mass, mass * c, inertia[0, 0], inertia[0, 1], inertia[1, 1], inertia[0, 2], inertia[1, 2],
                 inertia[2, 2]]


def shape_dict(shape: Shape) -> dict:
    """The shape in the spec's ``object.shape`` form."""
    return {"kind": shape.kind, "size": list(shape.size), "position": list(shape.position),
            "rpy": list(shape.rpy)}

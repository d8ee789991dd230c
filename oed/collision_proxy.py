"""Spheres that contain the arm's collision meshes: a smooth, conservative distance proxy.

For the NLP (issue 10, part 3), mesh distances are neither smooth nor cheap. Each collision
geometry is replaced by spheres whose union contains it, so that the distance between two
sphere sets, ``min |c_a − c_b| − r_a − r_b``, never exceeds the distance between the meshes
(a sphere distance is smooth wherever the centres differ).

The fit, per geometry: the vertices' principal axis gives a segment [a, b] spanning their
projections, and r, the largest distance of a vertex to that segment, makes the capsule
(segment ⊕ ball r) contain every vertex, hence their convex hull, hence the mesh. K centres
evenly spaced on the segment, both ends included, at spacing h, with radius √(r² + (h/2)²),
cover that capsule: a capsule point is within r of its closest segment point s, at right angles
to the axis (or within r of an end, itself a centre), and s is within h/2 of a centre. K is the
smallest with h ≤ r, so each radius is at most 1.12 r. Numeric only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SphereSet:
    """Spheres (in the geometry's own frame) whose union contains one collision geometry."""

    name: str
    centres: np.ndarray  # (K, 3) m
    radii: np.ndarray  # (K,) m


def fit_spheres(name: str, vertices: np.ndarray) -> SphereSet:
    """The covering spheres of a mesh given by its vertices (V, 3) m (see the module doc)."""
    vertices = np.asarray(vertices, dtype=float)
    mean = vertices.mean(axis=0)
    _, _, axes = np.linalg.svd(vertices - mean, full_matrices=False)
    axis = axes[0]
    along = (vertices - mean) @ axis
    start, end = mean + along.min() * axis, mean + along.max() * axis
    length = float(along.max() - along.min())
    # r: the largest distance of a vertex to the segment [start, end]
    clipped = np.clip(along, along.min(), along.max())
    r = float(np.max(np.linalg.norm(vertices - (mean + clipped[:, None] * axis), axis=1)))
    r = max(r, 1e-6)
    count = max(2, int(np.ceil(length / r)) + 1)
    spacing = length / (count - 1)
    centres = start + np.linspace(0.0, 1.0, count)[:, None] * (end - start)
    radius = float(np.sqrt(r**2 + (spacing / 2) ** 2))
    return SphereSet(name, centres, np.full(count, radius))


def sphere_sets(collision_model) -> dict[int, SphereSet]:
    """Covering spheres of every mesh of a :class:`oed.collision.CollisionModel`, by geometry index."""
    out = {}
    for index, geometry_object in enumerate(collision_model.geometry.geometryObjects):
        shape = geometry_object.geometry
        if hasattr(shape, "vertices") and shape.num_vertices > 0:
            out[index] = fit_spheres(geometry_object.name, np.asarray(shape.vertices()))
    return out


def proxy_distances(collision_model, spheres: dict[int, SphereSet], q: np.ndarray) -> np.ndarray:
    """(pairs,) m: the sphere-set distance of each collision pair of the model at q (nan where a
    geometry has no spheres: a primitive shape, measured exactly by coal)."""
    import pinocchio as pin

    model, geometry = collision_model.model, collision_model.geometry
    data, geometry_data = collision_model.data, collision_model.geometry_data
    pin.framesForwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, geometry, geometry_data)
    world = {}
    for index, sphere_set in spheres.items():
        placement = geometry_data.oMg[index]
        world[index] = sphere_set.centres @ placement.rotation.T + placement.translation
    out = np.full(len(geometry.collisionPairs), np.nan)
    for k, pair in enumerate(geometry.collisionPairs):
        if pair.first in world and pair.second in world:
            a, b = world[pair.first], world[pair.second]
            gaps = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
            radii = spheres[pair.first].radii[:, None] + spheres[pair.second].radii[None, :]
            out[k] = float(np.min(gaps - radii))
    return out

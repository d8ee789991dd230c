"""Spheres that cover the collision geometry: a smooth, conservative distance proxy for the NLP.

Mesh distances are neither smooth nor cheap, so the design keeps distances between spheres
instead. Each body's surface is covered by a few spheres (:func:`cover_surface`). Two disjoint
solids are at least as far apart as their sphere unions, ``min |c_a − c_b| − r_a − r_b``,
because their closest points lie on their surfaces, each inside some sphere. So the proxy
never exceeds the mesh distance, and where the surfaces cross it is negative too.

The fit, per body (a geometry, or the parts of one finger, in the frame of the joint they move
with):

* its triangles are split at their edge midpoints until no edge is longer than
  :data:`LONGEST_EDGE` (or 1/30 of the body's extent, for large objects);
* the centroids are grouped into :data:`SPHERES_PER_GEOMETRY` clusters (k-means from
  farthest-point seeds, deterministic);
* each cluster gets one sphere that encloses every corner of its triangles (Bădoiu–Clarkson,
  the radius measured exactly for the final centre). A ball holding a triangle's three corners
  holds the triangle, since a ball is convex.

A box object is its 12 triangles, a cylinder the prism on the polygon circumscribed about its
caps, and a sphere its own cover. On the Panda, the link radii come out at 5–10 cm, and the
fingers' at 2 cm. Where two bodies are within 8 cm, the proxy lies a median 4.2 cm below coal's
mesh distance, 90 % of the time under 7.4 cm (400 random configurations). Two spheres per
geometry give 5.3 cm; four give 4.3 cm, at 1.6× the cost per node; so three it is.
tests/collision/test_proxy.py checks the bound.

The rows (:class:`ProxyRows`) are one per pair of bodies that :class:`oed.collision.check.CollisionModel`
pairs: the SRDF-enabled self pairs, the object against the arm, and each obstacle against what
moves. Each row is the soft minimum :func:`softmin` over its sphere pairs, which is never above
their minimum. Obstacles are exact: a sphere's signed distance to the plane, box, cylinder or
sphere, minus its radius (:func:`obstacle_distance`). Numeric only; the CasADi rows are in
:mod:`oed.collision.rows`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from oed.collision.shapes import frame, half_extents
from oed.errors import ModelError
from oed.spec.shapes import Shape

#: Spheres per geometry (fewer where a geometry has fewer triangles).
SPHERES_PER_GEOMETRY = 3
#: m: triangles are split until no edge is longer than this (or than 1/30 of a large body's
#: extent), so that clusters can share out a surface.
LONGEST_EDGE = 0.03
#: Bădoiu–Clarkson steps of each enclosing sphere (its radius is within about R/√steps of the least).
ENCLOSING_STEPS = 300
#: m: the soft minimum's length scale; it lies at most SOFTMIN_LENGTH·ln(terms) below the minimum.
SOFTMIN_LENGTH = 0.002
#: Sides of the polygon circumscribed about a cylinder's caps (its prism contains the cylinder).
CYLINDER_SIDES = 16


@dataclass(frozen=True)
class SphereSet:
    """Spheres (in the geometry's own frame) whose union covers one geometry's surface."""

    name: str
    centres: np.ndarray  # (K, 3) m
    radii: np.ndarray  # (K,) m


def _split(triangles: np.ndarray, longest: float) -> np.ndarray:
    """Triangles (M, 3, 3) m, split 4-way at their edge midpoints until no edge exceeds ``longest``."""
    done, pending = [], np.asarray(triangles, dtype=float)
    while len(pending):
        a, b, c = pending[:, 0], pending[:, 1], pending[:, 2]
        edges = np.stack([np.linalg.norm(a - b, axis=1), np.linalg.norm(b - c, axis=1),
                          np.linalg.norm(c - a, axis=1)]).max(axis=0)
        small = edges <= longest
        done.append(pending[small])
        a, b, c = a[~small], b[~small], c[~small]
        ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
        pending = np.concatenate([np.stack(t, axis=1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c),
                                                                 (ab, bc, ca))])
    return np.concatenate(done)


def _enclosing_sphere(points: np.ndarray) -> tuple[np.ndarray, float]:
    """A near-minimal sphere (centre (3,), radius) holding every point (P, 3): Bădoiu–Clarkson
    steps from the bounding box's centre; the radius is exact for the centre it ends at."""
    distinct = np.unique(points.round(9), axis=0)  # the split triangles share corners
    centre = 0.5 * (distinct.min(axis=0) + distinct.max(axis=0))
    for step in range(1, ENCLOSING_STEPS):
        farthest = distinct[np.argmax(np.linalg.norm(distinct - centre, axis=1))]
        centre = centre + (farthest - centre) / (step + 1)
    return centre, float(np.linalg.norm(points - centre, axis=1).max())


def cover_surface(name: str, triangles: np.ndarray, count: int = SPHERES_PER_GEOMETRY,
                  longest: float = LONGEST_EDGE) -> SphereSet:
    """Spheres whose union holds every triangle of a surface (see the module doc).

    Args:
        triangles: (T, 3, 3) m, each triangle's corners.
        count: the number of spheres (at most one per split triangle).
    """
    corners = np.asarray(triangles, dtype=float).reshape(-1, 3)
    extent = float(np.linalg.norm(corners.max(axis=0) - corners.min(axis=0)))
    pieces = _split(triangles, max(longest, extent / 30))
    centroids = pieces.mean(axis=1)
    count = min(count, len(pieces))
    seeds, reach = [0], np.linalg.norm(centroids - centroids[0], axis=1)
    for _ in range(count - 1):
        seeds.append(int(np.argmax(reach)))
        reach = np.minimum(reach, np.linalg.norm(centroids - centroids[seeds[-1]], axis=1))
    means, label = centroids[seeds], None
    for _ in range(50):  # Lloyd's iterations, until no centroid changes cluster
        squared = (centroids**2).sum(axis=1)[:, None] - 2 * centroids @ means.T + (means**2).sum(axis=1)
        new_label = np.argmin(squared, axis=1)
        if label is not None and np.array_equal(new_label, label):
            break
        label = new_label
        means = np.array([centroids[label == k].mean(axis=0) if np.any(label == k) else means[k]
                          for k in range(count)])
    spheres = [_enclosing_sphere(pieces[label == k].reshape(-1, 3))
               for k in range(count) if np.any(label == k)]
    return SphereSet(name, np.array([c for c, _ in spheres]), np.array([r for _, r in spheres]))


def box_surface(half_sides: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 8 corners (8, 3) m and 12 triangles (12, 3) of a box centred at the origin."""
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    corners *= np.asarray(half_sides, dtype=float)
    # index = 4 (x > 0) + 2 (y > 0) + (z > 0); each face two triangles
    faces = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    triangles = [t for a, b, c, d in faces for t in ((a, b, c), (a, c, d))]
    return corners, np.array(triangles)


def cylinder_surface(radius: float, length: float) -> tuple[np.ndarray, np.ndarray]:
    """A prism on the polygon circumscribed about the cylinder's caps (axis z, centred): vertices
    (2 S + 2, 3) m and triangles; the prism contains the cylinder."""
    sides = CYLINDER_SIDES
    corner = radius / np.cos(np.pi / sides)
    angles = 2 * np.pi * np.arange(sides) / sides
    ring = np.c_[corner * np.cos(angles), corner * np.sin(angles)]
    vertices = np.vstack([np.c_[ring, np.full(sides, -length / 2)], np.c_[ring, np.full(sides, length / 2)],
                          [[0, 0, -length / 2], [0, 0, length / 2]]])
    triangles = []
    for k in range(sides):
        n = (k + 1) % sides
        triangles += [(k, n, sides + n), (k, sides + n, sides + k), (2 * sides, n, k),
                      (2 * sides + 1, sides + k, sides + n)]
    return vertices, np.array(triangles)


def surface_triangles(shape) -> np.ndarray | None:
    """The surface of a coal geometry (a mesh, box or cylinder) as triangles (T, 3, 3) m, in its
    own frame, or None for a sphere (its own cover)."""
    kind = type(shape).__name__
    if kind == "Sphere":
        return None
    if kind == "Box":
        vertices, triangles = box_surface(np.asarray(shape.halfSide))
    elif kind == "Cylinder":
        vertices, triangles = cylinder_surface(float(shape.radius), 2 * float(shape.halfLength))
    elif hasattr(shape, "tri_indices"):
        vertices = np.asarray(shape.vertices())
        triangles = np.array([[shape.tri_indices(k)[i] for i in range(3)] for k in range(shape.num_tris)])
    else:
        raise ModelError(f"no sphere cover for a coal {kind}: the collision proxy covers meshes, boxes, "
                         "cylinders and spheres (collision.constrain: false designs without it)")
    return vertices[triangles]


def body_cover(name: str, geometry_objects: list) -> SphereSet:
    """The covering spheres of a body, in the frame of the joint its geometries move with: the
    union of their surfaces covered as one (a sphere geometry is its own cover)."""
    surfaces, spheres = [], []
    for geometry_object in geometry_objects:
        placement = geometry_object.placement
        triangles = surface_triangles(geometry_object.geometry)
        if triangles is None:
            spheres.append((placement.translation.copy(), float(geometry_object.geometry.radius)))
        else:
            surfaces.append(triangles @ placement.rotation.T + placement.translation)
    centres = [c for c, _ in spheres]
    radii = [r for _, r in spheres]
    if surfaces:
        cover = cover_surface(name, np.concatenate(surfaces))
        centres += list(cover.centres)
        radii += list(cover.radii)
    return SphereSet(name, np.array(centres), np.array(radii))


def body_name(geometry_name: str) -> str:
    """The body a geometry belongs to: its name without Pinocchio's ``_k`` suffix
    (``panda_leftfinger_2`` → ``panda_leftfinger``)."""
    return re.sub(r"_\d+$", "", geometry_name)


@dataclass(frozen=True)
class Side:
    """One end of a proxy row: a body's spheres, fixed to one joint (0: the world)."""

    joint: int
    centres: np.ndarray  # (K, 3) m, in that joint's frame
    radii: np.ndarray  # (K,) m


@dataclass(frozen=True)
class ProxyRow:
    """One row: the soft minimum of the sphere distances between two bodies, or between one body's
    spheres and an exact obstacle (``second`` None)."""

    name: str  # "body_a–body_b"
    first: Side
    second: Side | None
    obstacle: Shape | None = None


def softmin(values: np.ndarray, length: float = SOFTMIN_LENGTH) -> float:
    """``−ℓ log Σ exp(−v/ℓ)``, shifted by the minimum for range: smooth, ≤ min v, > min v − ℓ ln n."""
    low = float(np.min(values))
    return low - length * float(np.log(np.sum(np.exp(-(np.asarray(values) - low) / length))))


def obstacle_distance(obstacle: Shape, points: np.ndarray) -> np.ndarray:
    """(P,) m: the signed distance of world points (P, 3) to an obstacle's solid (negative inside:
    minus the depth to its nearest face), so that it has a gradient inside too."""
    rotation, translation = frame(obstacle)
    half = half_extents(obstacle)
    local = (np.asarray(points, dtype=float) - translation) @ rotation
    if obstacle.kind == "plane":
        return local[:, 2]
    if obstacle.kind == "sphere":
        return np.linalg.norm(local, axis=1) - half[0]
    if obstacle.kind == "box":
        excess = np.abs(local) - np.asarray(half)
    else:  # cylinder: radial and axial excess
        excess = np.c_[np.linalg.norm(local[:, :2], axis=1) - half[0], np.abs(local[:, 2]) - half[1]]
    outside = np.linalg.norm(np.maximum(excess, 0.0), axis=1)
    return outside + np.minimum(excess.max(axis=1), 0.0)


class ProxyRows:
    """The proxy's rows for one :class:`oed.collision.check.CollisionModel` (see the module doc)."""

    def __init__(self, collision_model) -> None:
        geometry = collision_model.geometry
        objects = geometry.geometryObjects
        obstacles = collision_model.obstacles
        self.collision_model = collision_model
        members: dict[str, list[int]] = {}
        for k, geometry_object in enumerate(objects):
            if k not in obstacles:
                members.setdefault(body_name(geometry_object.name), []).append(k)
        for name, ks in members.items():
            joints = sorted({int(objects[k].parentJoint) for k in ks})
            if len(joints) > 1:
                geometries = ", ".join(objects[k].name for k in ks)
                joint_names = ", ".join(collision_model.model.names[j] for j in joints)
                raise ModelError(
                    f"robot.model: the collision geometries of body {name} ({geometries}) move with "
                    f"different joints ({joint_names}), and the collision proxy covers a body with "
                    "spheres on one joint (collision.constrain: false designs without the proxy)")
        #: body name → its covering spheres, in the frame of the joint it moves with
        self.bodies = {}
        for name, ks in members.items():
            cover = body_cover(name, [objects[k] for k in ks])
            self.bodies[name] = Side(int(objects[ks[0]].parentJoint), cover.centres, cover.radii)
        rows: dict[tuple[str, str], ProxyRow] = {}
        for pair in geometry.collisionPairs:
            first, second = pair.first, pair.second
            if first in obstacles:
                first, second = second, first
            a = body_name(objects[first].name)
            if second in obstacles:
                key = (a, objects[second].name)
                rows.setdefault(key, ProxyRow(f"{a}–{key[1]}", self.bodies[a], None, obstacles[second]))
                continue
            b = body_name(objects[second].name)
            key = (b, a) if (b, a) in rows else (a, b)
            rows.setdefault(key, ProxyRow(f"{key[0]}–{key[1]}", self.bodies[key[0]], self.bodies[key[1]]))
        self.rows = list(rows.values())

    @property
    def names(self) -> list[str]:
        return [row.name for row in self.rows]

    def distances(self, q: np.ndarray) -> np.ndarray:
        """(rows,) m at configuration q: each row's soft minimum, through Pinocchio's forward
        kinematics (the reference for the CasADi rows)."""
        import pinocchio as pin

        model, data = self.collision_model.model, self.collision_model.data
        pin.forwardKinematics(model, data, q)

        def world(side: Side) -> np.ndarray:
            placement = data.oMi[side.joint]
            return side.centres @ placement.rotation.T + placement.translation

        out = np.empty(len(self.rows))
        for k, row in enumerate(self.rows):
            a = world(row.first)
            if row.second is not None:
                gaps = (np.linalg.norm(a[:, None] - world(row.second)[None], axis=2)
                        - row.first.radii[:, None] - row.second.radii[None, :])
            else:
                gaps = obstacle_distance(row.obstacle, a) - row.first.radii
            out[k] = softmin(np.ravel(gaps))
        return out


def proxy_for_spec(spec) -> ProxyRows | None:
    """The proxy rows of a joint-space spec with ``collision.constrain`` (else None); built once
    per robot, object shape and obstacles (about 1 s). The rows are distances: the margin they
    keep is the spec's ``collision.margin``."""
    if spec.robot is None or not spec.collision.constrain:
        return None
    rs = spec.robot
    return _proxy_rows(rs.model, tuple(rs.locked_joints), rs.sensor_frame, spec.object.shape,
                       tuple(spec.collision.obstacles))


@lru_cache(maxsize=8)
def _proxy_rows(robot_model, locked_joints, sensor_frame, object_shape, obstacles) -> ProxyRows:
    from oed.collision.check import CollisionModel

    return ProxyRows(CollisionModel(robot_model, locked_joints, sensor_frame, object_shape, obstacles, 0.0))

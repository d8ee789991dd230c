"""Capsules that hold the collision geometry: the fit behind the distance proxy (:mod:`oed.collision.proxy`).

A capsule is a segment swept by a ball: the points within ``r`` of the segment from ``start`` to
``end`` (a sphere when they coincide). Each body (a geometry, or the parts of one finger, in the
frame of the joint they move with) gets one capsule that holds every corner of its triangles
(:func:`enclosing_capsule`); a capsule is convex, so it holds the triangles too. Its axis is
the least-volume one of :data:`AXES` directions and the principal axes; its line passes through
the centre of the least circle (Bădoiu–Clarkson) of the hull's projections; its radius is the
largest distance from that line, and its segment the shortest that keeps every corner within
it. A sphere geometry is its own cover; a box object is its 12 triangles, a cylinder the prism
on the polygon circumscribed about its caps.

The Panda's links are rounded tubes, so a capsule hugs them where a sphere must reach past the
tube's wall to hold its length: link radii 4.7–7.6 cm (link 0 10.5 cm), fingers 1.7 cm. Two
capsules per body, cut across the axis where that saves 15 % of the volume, were never chosen
on the Panda, and three k-means capsules per body left the proxy further below the meshes
(2.5 cm median against 2.0 cm, in the first fit), so one it is. Numeric only.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from oed.errors import ModelError

#: Bădoiu–Clarkson steps of each enclosing ball (its radius is within about R/√steps of the least).
ENCLOSING_STEPS = 300
#: Directions (over a hemisphere) tried as a capsule's axis, beside the principal axes.
AXES = 200
#: Sides of the polygon circumscribed about a cylinder's caps (its prism contains the cylinder).
CYLINDER_SIDES = 16
#: m: a capsule's segment shorter than this is a sphere at its midpoint (the segment distances
#: divide by the squared length).
SHORTEST_SEGMENT = 1e-3


@dataclass(frozen=True)
class Cover:
    """Capsules (in the geometry's own frame) whose union holds one geometry's surface; a capsule
    whose start is its end is a sphere."""

    name: str
    starts: np.ndarray  # (K, 3) m
    ends: np.ndarray  # (K, 3) m
    radii: np.ndarray  # (K,) m
    # (H, 3) m: the corners of the body's convex hull (a plane's exact distance), or None
    hull: np.ndarray | None = None


def _directions(count: int) -> np.ndarray:
    """(count, 3) unit vectors spread evenly over a hemisphere (a Fibonacci lattice)."""
    k = np.arange(count) + 0.5
    z = 1 - k / count
    angle = np.pi * (1 + 5**0.5) * k
    return np.c_[np.sqrt(1 - z**2) * np.cos(angle), np.sqrt(1 - z**2) * np.sin(angle), z]


def _capsules_along(points: np.ndarray, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The capsule along each unit axis (D, 3) that holds the points (P, 3): its line through the
    centre of the least circle of their projections (Bădoiu–Clarkson, every axis at once), its
    radius their largest distance from that line, and its segment the shortest that keeps every
    point within that radius: starts (D, 3), ends (D, 3), radii (D,)."""
    helper = np.where(np.abs(axes[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    u = np.cross(axes, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(axes, u)
    plane = np.stack([points @ u.T, points @ v.T], axis=2).transpose(1, 0, 2)  # (D, P, 2)
    centre = 0.5 * (plane.min(axis=1) + plane.max(axis=1))
    rows = np.arange(len(axes))
    for step in range(1, ENCLOSING_STEPS):
        farthest = plane[rows, np.argmax(np.linalg.norm(plane - centre[:, None], axis=2), axis=1)]
        centre = centre + (farthest - centre) / (step + 1)
    across = np.linalg.norm(plane - centre[:, None], axis=2)  # (D, P)
    radius = across.max(axis=1)
    along = points @ axes.T  # (P, D)
    reach = np.sqrt(np.maximum(radius[:, None] ** 2 - across**2, 0.0)).T
    # a point at s along the axis is within the radius of a segment end e with |s − e| ≤ reach
    low, high = np.min(along + reach, axis=0), np.max(along - reach, axis=0)
    low, high = np.minimum(low, 0.5 * (low + high)), np.maximum(high, 0.5 * (low + high))
    origin = centre[:, :1] * u + centre[:, 1:] * v
    return origin + low[:, None] * axes, origin + high[:, None] * axes, radius


def enclosing_capsule(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """A small capsule (start (3,), end (3,), radius m) holding every point (P, 3): of the capsules
    along :data:`AXES` directions and the points' principal axes (:func:`_capsules_along`), the
    least in volume. Only the points' convex hull matters (a capsule is convex). Its radius is
    measured for the segment it ends with, so it holds the points exactly."""
    points = np.unique(np.asarray(points, dtype=float).round(9), axis=0)
    with contextlib.suppress(QhullError):  # flat or too few points: all of them
        points = points[ConvexHull(points).vertices]
    principal = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)[2]
    axes = np.vstack([principal, _directions(AXES)])
    starts, ends, radii = _capsules_along(points, axes)
    lengths = np.linalg.norm(ends - starts, axis=1)
    k = int(np.argmin(np.pi * radii**2 * lengths + 4 / 3 * np.pi * radii**3))
    start, end = starts[k], ends[k]
    if lengths[k] < SHORTEST_SEGMENT:
        start = end = 0.5 * (start + end)
    return start, end, float(segment_point_distance(start, end, points).max())


def segment_point_distance(start: np.ndarray, end: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(P,) m: the distance of each point (P, 3) from the segment start–end (3,) (a point if equal)."""
    direction = end - start
    squared = float(direction @ direction)
    t = np.zeros(len(points)) if squared == 0 else np.clip((points - start) @ direction / squared, 0, 1)
    return np.linalg.norm(points - start - t[:, None] * direction, axis=1)


def cover_surface(name: str, triangles: np.ndarray) -> Cover:
    """The capsule that holds every triangle (T, 3, 3) m of a surface (see the module doc)."""
    start, end, radius = enclosing_capsule(np.asarray(triangles, dtype=float).reshape(-1, 3))
    return Cover(name, start[None], end[None], np.array([radius]))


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
        raise ModelError(f"no capsule cover for a coal {kind}: the collision proxy covers meshes, boxes, "
                         "cylinders and spheres (collision.constrain: false designs without it)")
    return vertices[triangles]


def body_cover(name: str, geometry_objects: list) -> Cover:
    """The capsules of a body, in the frame of the joint its geometries move with: one capsule
    that holds the union of their surfaces, and each sphere geometry as itself."""
    surfaces, starts, ends, radii = [], [], [], []
    for geometry_object in geometry_objects:
        placement = geometry_object.placement
        triangles = surface_triangles(geometry_object.geometry)
        if triangles is None:
            starts.append(placement.translation.copy())
            ends.append(placement.translation.copy())
            radii.append(float(geometry_object.geometry.radius))
        else:
            surfaces.append(triangles @ placement.rotation.T + placement.translation)
    hull = None
    if surfaces:
        cover = cover_surface(name, np.concatenate(surfaces))
        starts += list(cover.starts)
        ends += list(cover.ends)
        radii += list(cover.radii)
        if not radii[:-1]:  # meshes only: their hull's corners are what a plane comes closest to
            corners = np.unique(np.concatenate(surfaces).reshape(-1, 3).round(9), axis=0)
            with contextlib.suppress(QhullError):
                hull = corners[ConvexHull(corners).vertices]
    return Cover(name, np.array(starts), np.array(ends), np.array(radii), hull)

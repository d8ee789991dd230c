"""Capsules that hold the collision geometry: the fit behind the distance proxy (:mod:`oed.collision.proxy`).

A capsule is a segment swept by a ball: the points within ``r`` of the segment from ``start`` to
``end`` (a sphere when they coincide). Each body (a geometry, or the parts of one finger, in the
frame of the joint they move with) gets at most ``capsules`` capsules (the spec's
``collision.capsules``: 1 to :data:`oed.spec.types.MOST_CAPSULES`, 3 by default) whose union
holds its convex hull, so every corner of its triangles and, a capsule being convex, the triangles:

* One capsule (:func:`enclosing_capsule`): its axis the least-volume one of :data:`AXES`
  directions and the principal axes; its line through the centre of the least circle
  (Bădoiu–Clarkson) of the hull's projections; its radius the largest distance from that line,
  and its segment the shortest that keeps every corner within it.
* Then, while it pays and the body has fewer than ``capsules``, one piece is cut in two by a
  plane (:func:`split_capsules`: planes of :data:`CUT_NORMALS` normals about the piece's axis at
  :data:`CUT_OFFSETS`, each side of the piece's hull held by a capsule along that axis or the
  side's principal axis) and each side gets its own capsule. The statistic is how deep the
  body's surface lies inside the cover, on average over the surface (:func:`surface_depth`):
  where the surface touches another body, the proxy falls short of the mesh distance by about
  that depth. The cut and piece that leave the surface least deep are taken, while they lessen
  the depth at all.

A sphere geometry is its own cover; a box object is its 12 triangles, a cylinder the prism on
the polygon circumscribed about its caps.

The Panda's links are rounded tubes between two joint housings set across each other, so one
capsule hugs their sides but overhangs their housings and flat ends (link radii 4.7–7.6 cm,
link 0 10.5 cm, fingers 1.7 cm). Their surfaces lie a mean 7.2–25.5 mm deep in that capsule;
with ``capsules: 3`` (the default), in two or three they lie 4.9–19.0 mm deep (link 5 11.3 →
8.9 mm, link 6 16.7 → 9.4 mm, the hand 12.7 → 5.5 mm), and a held rod stays one capsule. A body
keeps every cover it passed through (:func:`body_covers`: one capsule, two, three), and a row
of the proxy takes, for each of its two bodies, the covers whose depths sum least within
``capsules`` capsule pairs (:func:`oed.collision.proxy.pair_sides`): three pairs where nine
would hold every piece against every piece. A split cover is not inside the one capsule (its
pieces' axes are their own), so the row is also kept no lower than the one-capsule pair's
(:func:`oed.collision.proxy.smooth_max`). Their soft minimum
(:func:`oed.collision.proxy.softmin`) may lie up to 2 mm·ln 3 below the least, but the pairs are
seldom within a few millimetres of each other.
A split fit takes about 0.5 s per body.
Numeric only.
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
#: Normals of the cutting planes tried for a two-capsule cover (over a hemisphere about the one
#: capsule's axis: across it, oblique, and along it).
CUT_NORMALS = 24
#: Offsets of each cutting plane from the middle of the body, as fractions of its extent along the normal.
CUT_OFFSETS = (-0.3, -0.15, 0.0, 0.15, 0.3)
#: Points of a surface on which the depth of a cover is averaged.
SURFACE_SAMPLES = 2000
#: Bădoiu–Clarkson steps of the capsules tried for the cuts (the one chosen is refitted with
#: :data:`ENCLOSING_STEPS`).
SEARCH_STEPS = 100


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
    #: m: how deep the body's surface lies in the cover on average (:func:`surface_depth`);
    #: 0 for spheres alone, NaN where not measured
    depth: float = np.nan


def _directions(count: int) -> np.ndarray:
    """(count, 3) unit vectors spread evenly over a hemisphere (a Fibonacci lattice)."""
    k = np.arange(count) + 0.5
    z = 1 - k / count
    angle = np.pi * (1 + 5**0.5) * k
    return np.c_[np.sqrt(1 - z**2) * np.cos(angle), np.sqrt(1 - z**2) * np.sin(angle), z]


def _capsules_along(points: np.ndarray, axes: np.ndarray,
                    steps: int = ENCLOSING_STEPS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The capsule along each unit axis (D, 3) that holds its points (D, P, 3) (or the same
    (P, 3) for every axis): its line through the centre of the least circle of the points'
    projections (``steps`` Bădoiu–Clarkson steps, every axis at once), its radius their largest
    distance from that line, and its segment the shortest that keeps every point within that
    radius: starts (D, 3), ends (D, 3), radii (D,)."""
    points = np.broadcast_to(points, (len(axes), *np.shape(points)[-2:]))
    helper = np.where(np.abs(axes[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    u = np.cross(axes, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(axes, u)
    x, y = np.einsum("dpi,di->dp", points, u), np.einsum("dpi,di->dp", points, v)  # (D, P) each
    cx, cy = 0.5 * (x.min(axis=1) + x.max(axis=1)), 0.5 * (y.min(axis=1) + y.max(axis=1))
    rows = np.arange(len(axes))
    for step in range(1, steps):
        farthest = np.argmax((x - cx[:, None]) ** 2 + (y - cy[:, None]) ** 2, axis=1)
        cx = cx + (x[rows, farthest] - cx) / (step + 1)
        cy = cy + (y[rows, farthest] - cy) / (step + 1)
    across = np.hypot(x - cx[:, None], y - cy[:, None])  # (D, P)
    radius = across.max(axis=1)
    along = np.einsum("dpi,di->dp", points, axes)
    reach = np.sqrt(np.maximum(radius[:, None] ** 2 - across**2, 0.0))
    # a point at s along the axis is within the radius of a segment end e with |s − e| ≤ reach
    low, high = np.min(along + reach, axis=1), np.max(along - reach, axis=1)
    low, high = np.minimum(low, 0.5 * (low + high)), np.maximum(high, 0.5 * (low + high))
    origin = cx[:, None] * u + cy[:, None] * v
    return origin + low[:, None] * axes, origin + high[:, None] * axes, radius


def hull_corners(points: np.ndarray) -> np.ndarray:
    """(H, 3) m: the distinct points (P, 3) that are corners of their convex hull (all of them
    where the hull is flat or there are too few)."""
    points = np.unique(np.asarray(points, dtype=float).round(9), axis=0)
    with contextlib.suppress(QhullError):
        points = points[ConvexHull(points).vertices]
    return points


def enclosing_capsule(points: np.ndarray,
                      axes: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """A small capsule (start (3,), end (3,), radius m) holding every point (P, 3): of the capsules
    along the unit ``axes`` (D, 3) (default :data:`AXES` directions) and the points' principal
    axes (:func:`_capsules_along`), the least in volume. Only the points' convex hull matters (a
    capsule is convex). Its radius is measured for the segment it ends with, so it holds the
    points exactly."""
    points = hull_corners(points)
    principal = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)[2]
    axes = np.vstack([principal, _directions(AXES) if axes is None else axes])
    starts, ends, radii = _capsules_along(points, axes)
    lengths = np.linalg.norm(ends - starts, axis=1)
    k = int(np.argmin(np.pi * radii**2 * lengths + 4 / 3 * np.pi * radii**3))
    start, end = starts[k], ends[k]
    if lengths[k] < SHORTEST_SEGMENT:
        start = end = 0.5 * (start + end)
    return start, end, float(segment_point_distance(start, end, points).max())


def _segment_distances(starts: np.ndarray, ends: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, P) m: the distance of each point (N, P, 3) from its segment starts[n]–ends[n] (N, 3)
    (:func:`segment_point_distance` for N segments at once)."""
    direction = ends - starts
    squared = np.einsum("ni,ni->n", direction, direction)
    offset = points - starts[:, None]
    along = np.einsum("npi,ni->np", offset, direction)
    t = np.clip(along / np.where(squared > 0, squared, 1.0)[:, None], 0, 1)
    return np.linalg.norm(offset - t[..., None] * direction[:, None], axis=2)


def segment_point_distance(start: np.ndarray, end: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(P,) m: the distance of each point (P, 3) from the segment start–end (3,) (a point if equal)."""
    direction = end - start
    squared = float(direction @ direction)
    t = np.zeros(len(points)) if squared == 0 else np.clip((points - start) @ direction / squared, 0, 1)
    return np.linalg.norm(points - start - t[:, None] * direction, axis=1)


def _capsule_volumes(starts: np.ndarray, ends: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(K,) m³: the volume of each capsule (K, 3), (K, 3), (K,)."""
    return np.pi * radii**2 * np.linalg.norm(ends - starts, axis=1) + 4 / 3 * np.pi * radii**3


def _cut_planes(corners: np.ndarray, axis: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """The cutting planes tried for points (H, 3) m whose one capsule lies along the unit ``axis``:
    (normal (3,), offset m) for :data:`CUT_NORMALS` normals about the axis at :data:`CUT_OFFSETS`."""
    u = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    frame = np.column_stack([u, np.cross(axis, u), axis])
    planes = []
    for normal in _directions(CUT_NORMALS) @ frame.T:
        across = corners @ normal
        middle, extent = 0.5 * (across.min() + across.max()), across.max() - across.min()
        planes += [(normal, float(middle + fraction * extent)) for fraction in CUT_OFFSETS]
    return planes


def _cut_sides(corners: np.ndarray, axis: np.ndarray) -> list[np.ndarray]:
    """The points of the two sides of the convex hull of ``corners`` (H ≥ 4, 3) m for each plane of
    :func:`_cut_planes` (sides 2k and 2k + 1 of plane k): the hull's corners on that side and
    where its edges cross the plane, so a capsule that holds them holds that side of the hull."""
    faces = ConvexHull(corners).simplices
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    sides = []
    for normal, offset in _cut_planes(corners, axis):
        height = corners @ normal - offset
        first, second = height[edges[:, 0]], height[edges[:, 1]]
        crossing = first * second < 0
        w = first[crossing] / (first[crossing] - second[crossing])
        a, b = corners[edges[crossing, 0]], corners[edges[crossing, 1]]
        on_plane = a + w[:, None] * (b - a)
        sides += [np.vstack([corners[height <= 0], on_plane]), np.vstack([corners[height >= 0], on_plane])]
    return sides


def surface_samples(triangles: np.ndarray, count: int = SURFACE_SAMPLES) -> np.ndarray:
    """(count, 3) m: points spread over a surface (T, 3, 3) by area (a fixed seed: the fit is
    the same in every process)."""
    rng = np.random.default_rng(0)
    edges = triangles[:, 1:] - triangles[:, :1]
    areas = 0.5 * np.linalg.norm(np.cross(edges[:, 0], edges[:, 1]), axis=1)
    chosen = rng.choice(len(triangles), size=count, p=areas / areas.sum()) if areas.sum() > 0 else \
        rng.integers(len(triangles), size=count)
    weights = rng.dirichlet(np.ones(3), size=count)
    return np.einsum("sv,svi->si", weights, triangles[chosen])


def surface_depth(starts: np.ndarray, ends: np.ndarray, radii: np.ndarray, samples: np.ndarray) -> float:
    """m: how deep the surface lies inside the capsules (K, 3), (K, 3), (K,) that hold it, on
    average over its points ``samples`` (S, 3) (:func:`surface_samples`): the mean of
    max_k (r_k − |p − segment_k|), each point's distance to the union's boundary. A body that
    touches the union there is about that much further from the surface: the proxy's
    shortfall, on average over the surface."""
    return float(np.mean(_depths(starts, ends, radii, samples)))


def _depths(starts: np.ndarray, ends: np.ndarray, radii: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """(S,) m: each sample's depth inside the union of the capsules (see :func:`surface_depth`)."""
    return np.max([radius - segment_point_distance(a, b, samples)
                   for a, b, radius in zip(starts, ends, radii, strict=True)], axis=0)


def split_capsules(corners: np.ndarray, start: np.ndarray, end: np.ndarray, samples: np.ndarray,
                   others: np.ndarray) -> tuple[tuple, tuple]:
    """Two capsules that hold the convex hull of points (H, 3) m between them, cut in two by a
    plane (:func:`_cut_sides`, about the axis start–end of their one capsule): each side held by
    the less voluminous of its capsules along that axis and along the side's principal axis
    (every side fitted at once, :data:`SEARCH_STEPS`); the cut whose pair leaves the body's
    surface ``samples`` least deep (:func:`surface_depth`; ``others`` (S,) m: their depth in
    the body's other capsules), its sides then refitted by :func:`enclosing_capsule` if that is
    less deep. Each radius is measured exactly for its final segment. Returns the capsules
    (starts (2, 3), ends (2, 3), radii (2,)) and the two sides' points."""
    axis = (end - start) / np.linalg.norm(end - start) if np.any(end != start) else np.array([0.0, 0.0, 1.0])
    sides = _cut_sides(corners, axis)
    # every side padded to one size with copies of its first point (which change no enclosing circle)
    size = max(len(side) for side in sides)
    padded = np.stack([np.vstack([side, np.repeat(side[:1], size - len(side), axis=0)]) for side in sides])
    principal = np.array([np.linalg.svd(side - side.mean(axis=0), full_matrices=False)[2][0]
                          for side in sides])
    starts, ends, _ = _capsules_along(np.concatenate([padded, padded]),
                                      np.vstack([np.repeat(axis[None], len(sides), axis=0), principal]),
                                      SEARCH_STEPS)
    radii = _segment_distances(starts, ends, np.concatenate([padded, padded])).max(axis=1)
    along_principal = _capsule_volumes(starts, ends, radii).reshape(2, -1).argmin(axis=0)
    pick = np.arange(len(sides)) + len(sides) * along_principal
    starts, ends, radii = starts[pick], ends[pick], radii[pick]

    def depth(capsules) -> float:
        return float(np.mean(np.maximum(_depths(*capsules, samples), others)))

    every = np.broadcast_to(samples, (len(sides), *samples.shape))
    inside = radii[:, None] - _segment_distances(starts, ends, every)
    k = 2 * int(np.argmin(np.mean(np.maximum(np.maximum(inside[0::2], inside[1::2]), others), axis=1)))
    searched = (starts[k:k + 2], ends[k:k + 2], radii[k:k + 2])
    refitted = tuple(np.array(c)
                     for c in zip(*(enclosing_capsule(side) for side in sides[k:k + 2]), strict=True))
    return min(searched, refitted, key=depth), tuple(sides[k:k + 2])


def nested_covers(triangles: np.ndarray,
                  capsules: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, float]]:
    """The covers of a surface (T, 3, 3) m with one capsule, then two, … up to ``capsules`` (≥ 1):
    one :func:`enclosing_capsule`, then, again and again, the previous cover with the piece whose
    split (:func:`split_capsules`) leaves the surface least deep inside the cover
    (:func:`surface_depth`), while that lessens the depth. Each is (starts (K, 3), ends (K, 3),
    radii (K,), its surface depth m), K = 1, 2, …; fewer than ``capsules`` where no split pays.
    With ``capsules`` 1, the one capsule alone and its depth NaN (no surface samples drawn)."""
    if capsules < 1:
        raise ValueError(f"a cover has at least one capsule, not {capsules}")
    if capsules == 1:
        start, end, radius = enclosing_capsule(triangles.reshape(-1, 3))
        return [(start[None], end[None], np.array([radius]), np.nan)]
    corners = hull_corners(triangles.reshape(-1, 3))
    start, end, radius = enclosing_capsule(corners)
    samples = surface_samples(triangles)
    pieces = [(corners, start, end, radius)]  # each piece's points and capsule
    splits: list = [None]  # each piece's two halves, once tried (False: it cannot be cut)

    def arrays(cover: list) -> tuple:
        return tuple(np.array(c) for c in zip(*(piece[1:] for piece in cover), strict=True))

    def depth(cover: list) -> float:
        return surface_depth(*arrays(cover), samples)

    covers = [(*arrays(pieces), depth(pieces))]
    while len(pieces) < capsules:
        for k, piece in enumerate(pieces):
            if splits[k] is None:
                rest = pieces[:k] + pieces[k + 1:]
                others = _depths(*arrays(rest), samples) if rest else np.full(len(samples), -np.inf)
                try:
                    (starts, ends, radii), sides = split_capsules(*piece[:3], samples, others)
                except (QhullError, ValueError):  # a flat piece, or too few corners: kept whole
                    splits[k] = False
                    continue
                splits[k] = list(zip(sides, starts, ends, radii, strict=True))
        candidates = [k for k in range(len(pieces)) if splits[k]]
        if not candidates:
            break
        split_depth, best = min((depth(pieces[:k] + splits[k] + pieces[k + 1:]), k) for k in candidates)
        if split_depth >= covers[-1][3]:
            break
        pieces = pieces[:best] + splits[best] + pieces[best + 1:]
        splits = splits[:best] + [None, None] + splits[best + 1:]  # the halves are new
        covers.append((*arrays(pieces), split_depth))
    return covers


def cover_points(triangles: np.ndarray, capsules: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Capsules (starts (K, 3), ends (K, 3), radii (K,), K ≤ ``capsules``) whose union holds the
    convex hull of a surface (T, 3, 3) m: the last of :func:`nested_covers`."""
    return nested_covers(triangles, capsules)[-1][:3]


def cover_surface(name: str, triangles: np.ndarray, capsules: int) -> Cover:
    """At most ``capsules`` capsules that hold every triangle (T, 3, 3) m of a surface
    (:func:`cover_points`: a capsule is convex, so one that holds a triangle's corners holds the
    triangle)."""
    return Cover(name, *cover_points(np.asarray(triangles, dtype=float), capsules))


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


def body_covers(name: str, geometry_objects: list, capsules: int) -> list[Cover]:
    """A body's covers with one capsule, two, … up to ``capsules`` (:func:`nested_covers` of the
    union of its surfaces), in the frame of the joint its geometries move with; each sphere
    geometry is itself in every one. Each cover's ``depth`` is its surface depth, m (0 for a
    body of spheres alone)."""
    surfaces, spheres = [], []
    for geometry_object in geometry_objects:
        placement = geometry_object.placement
        triangles = surface_triangles(geometry_object.geometry)
        if triangles is None:
            spheres.append((placement.translation.copy(), float(geometry_object.geometry.radius)))
        else:
            surfaces.append(triangles @ placement.rotation.T + placement.translation)
    centres = np.array([c for c, _ in spheres]).reshape(-1, 3)
    sphere_radii = np.array([r for _, r in spheres])
    if not surfaces:
        return [Cover(name, centres, centres.copy(), sphere_radii, depth=0.0)]
    triangles = np.concatenate(surfaces)
    hull = None if spheres else hull_corners(triangles.reshape(-1, 3))  # what a plane comes closest to
    return [Cover(name, np.vstack([centres, starts]), np.vstack([centres, ends]),
                  np.concatenate([sphere_radii, radii]), hull, depth)
            for starts, ends, radii, depth in nested_covers(triangles, capsules)]


def body_cover(name: str, geometry_objects: list, capsules: int) -> Cover:
    """The capsules of a body, in the frame of the joint its geometries move with: at most
    ``capsules`` that hold the union of their surfaces (the last of :func:`body_covers`), and
    each sphere geometry as itself."""
    return body_covers(name, geometry_objects, capsules)[-1]

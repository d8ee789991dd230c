"""Capsules that hold the collision geometry: a smooth, conservative distance proxy for the NLP.

Mesh distances are neither smooth nor cheap, so the design keeps distances between capsules
instead (a capsule: the points within r of a segment; a sphere when the segment is a point).
Each body's surface is held by one capsule, or up to three (``collision.capsules``, 3 by
default; :mod:`oed.collision.cover`), and a row between two bodies splits their meshes into
at most that many pairs of pieces, spent where they gain the most (:func:`pair_sides`). Two
disjoint solids are at least as far apart as any capsule covers of theirs,
``min dist(segment_a, segment_b) − r_a − r_b``, because their closest points lie on
their surfaces, each inside some capsule. So the proxy never exceeds the mesh distance, and
where the surfaces cross it is negative too.

The segment distance (:func:`segment_distances`) is the closed form of the closest points of two
segments (Ericson, *Real-Time Collision Detection*, 5.1.9): the parameter of the first from the
unconstrained optimum, clamped, the second's from it, clamped, and the first's again from that.
Where two bodies are within 8 cm (565 such pairs in 600 random configurations, the
Panda holding a 25 cm rod), the proxy lies a median 1.6 cm below coal's mesh distance with the
default (90 % of the time under 2.4 cm), 2.0 cm (3.1 cm) with one capsule per body; the worst
rows are link 0's against links 5–7 and the hand (1.9–3.1 cm). tests/collision/test_proxy.py
checks the bound for one, two and three, and the segment distance against coal's capsule
distance.

The rows (:class:`ProxyRows`) are one per pair of bodies that :class:`oed.collision.check.CollisionModel`
pairs: the SRDF-enabled self pairs, the object against the arm, and each obstacle against what
moves. Each row is the soft minimum :func:`softmin` over its capsule pairs, which is never above
their minimum, and, where its covers are split, the smooth maximum (:func:`smooth_max`) of that
and the same row's with the one capsule of each body. Obstacles are exact for a plane (a
capsule's lower end) and a sphere (the segment's distance from its centre); against a box or
cylinder a capsule is points every :data:`OBSTACLE_STEP` along its segment, each counted half a
step closer than it is, since a signed distance changes no faster than the point moves
(:func:`obstacle_side`). Numeric only; the CasADi rows are in :mod:`oed.collision.rows`.
"""

from __future__ import annotations

import operator
import re
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from oed.collision.cover import body_covers
from oed.collision.shapes import frame, half_extents
from oed.errors import ModelError
from oed.spec.shapes import Shape

#: m: the soft minimum's length scale; it lies at most SOFTMIN_LENGTH·ln(terms) below the minimum.
SOFTMIN_LENGTH = 0.002
#: m: against a box or cylinder obstacle, a capsule's segment is points at most this far apart.
OBSTACLE_STEP = 0.02
#: The segments' closest points divide by a e − b² (a, e their squared lengths, b the dot product
#: of their directions); it is held at least this share of a e (parallel within 1e-6 rad).
PARALLEL = 1e-12


def segment_distances(a1, b1, a2, b2) -> np.ndarray:
    """(K, L) m: the distance between each segment a1[k]–b1[k] and each a2[l]–b2[l] (ends (K, 3)
    and (L, 3) m; a segment whose ends coincide is a point)."""
    d1, d2 = (np.asarray(b) - np.asarray(a) for a, b in ((a1, b1), (a2, b2)))
    r = np.asarray(a1)[:, None] - np.asarray(a2)[None]
    a, e = (d1 * d1).sum(axis=1)[:, None], (d2 * d2).sum(axis=1)[None]
    b = d1 @ d2.T
    c, f = np.einsum("ki,kli->kl", d1, r), np.einsum("li,kli->kl", d2, r)
    denominator = np.maximum(a * e - b * b, PARALLEL * a * e)
    safe = np.where(denominator > 0, denominator, 1.0)
    s = np.where(denominator > 0, np.clip((b * f - c * e) / safe, 0, 1), 0.0)
    t = np.where(e > 0, np.clip((b * s + f) / np.where(e > 0, e, 1.0), 0, 1), 0.0)
    s = np.where(a > 0, np.clip((b * t - c) / np.where(a > 0, a, 1.0), 0, 1), 0.0)
    gap = r + s[..., None] * d1[:, None] - t[..., None] * d2[None]
    return np.linalg.norm(gap, axis=2)


def body_name(geometry_name: str) -> str:
    """The body a geometry belongs to: its name without Pinocchio's ``_k`` suffix
    (``panda_leftfinger_2`` → ``panda_leftfinger``)."""
    return re.sub(r"_\d+$", "", geometry_name)


@dataclass(frozen=True)
class Side:
    """One end of a proxy row: a body's capsules, fixed to one joint (0: the world)."""

    joint: int
    starts: np.ndarray  # (K, 3) m, in that joint's frame
    ends: np.ndarray  # (K, 3) m (a capsule whose end is its start is a sphere)
    radii: np.ndarray  # (K,) m
    hull: np.ndarray | None = None  # (H, 3) m, the corners of the body's convex hull, or None

    @property
    def spheres(self) -> np.ndarray:
        """(K,) bool: which capsules are spheres."""
        return np.all(self.starts == self.ends, axis=1)


@dataclass(frozen=True)
class ProxyRow:
    """One row: the soft minimum of the capsule distances between two bodies, or between one
    body's spheres and an exact obstacle (``second`` None; see :func:`obstacle_side`); with a
    ``coarse`` row, the smooth maximum of the two."""

    name: str  # "body_a–body_b"
    first: Side
    second: Side | None
    obstacle: Shape | None = None
    #: the same row with the bodies' one-capsule covers, where the row's own are finer: the row
    #: is then the smooth maximum (:func:`smooth_max`) of the two soft minima, each a lower bound
    #: of the mesh distance, since a split cover is not inside the one capsule and is at places
    #: the lower
    coarse: ProxyRow | None = None


def obstacle_side(side: Side, obstacle: Shape) -> tuple[Side, Side | None]:
    """A body's capsules as a row against an obstacle wants them: against a plane, the corners of
    the body's hull (exact), or, for a body with sphere geometries, the spheres at each capsule's
    ends (the lower end is the capsule's distance); against a sphere, the body's
    capsules and the obstacle as a sphere of the world (``second``, exact); against a box or a
    cylinder, spheres at most :data:`OBSTACLE_STEP` apart along each segment, each grown by half
    their spacing (a signed distance is 1-Lipschitz, so the nearest sphere is at most that much
    closer than the segment)."""
    if obstacle.kind == "plane" and side.hull is not None:
        # a solid's closest point to a plane is a corner of its hull: exact (the capsules' round
        # ends would reach up to a radius below a link's flat end)
        return Side(side.joint, side.hull, side.hull, np.zeros(len(side.hull))), None
    if obstacle.kind == "sphere":
        centre = np.asarray(obstacle.position, dtype=float)[None]
        return side, Side(0, centre, centre, np.array(half_extents(obstacle)[:1], dtype=float))
    points, radii = [], []
    for start, end, radius in zip(side.starts, side.ends, side.radii, strict=True):
        length = float(np.linalg.norm(end - start))
        if length == 0 or obstacle.kind == "plane":
            count = 1 if length == 0 else 2
        else:
            count = int(np.ceil(length / OBSTACLE_STEP)) + 1
        fractions = np.linspace(0.0, 1.0, count) if count > 1 else np.zeros(1)
        points += list(start + fractions[:, None] * (end - start))
        grown = 0.0 if count == 1 or obstacle.kind == "plane" else 0.5 * length / (count - 1)
        radii += [radius + grown] * count
    points = np.array(points)
    return Side(side.joint, points, points, np.array(radii)), None


def pair_sides(first: list[tuple[Side, float]], second: list[tuple[Side, float]],
               capsules: int) -> tuple[Side, Side]:
    """The covers of two bodies that a row between them uses: of each body's covers with i and j
    capsules (:func:`oed.collision.cover.body_covers`, their surface depths d_i, d_j m), the pair
    with i·j ≤ ``capsules`` whose depths sum least (fewer pieces on a tie; a depth not measured
    counts as infinite). Where two surfaces touch, the proxy falls short of their distance by
    about the two depths there, so the budget goes to the body whose split gains the more: link 0
    against the hand is the hand in three (12.7 → 5.5 mm deep) and link 0 whole (25.5 → 19.0
    mm), link 0 against a finger link 0 in three.
    The budget counts the pieces of the bodies' meshes: a sphere geometry is one more capsule
    in every cover of its body. Any cover of each body keeps the proxy below the mesh distance.
    The depths are means over random surface points, so two covers within a few µm of each
    other (a finger against link 5) are chosen by that sampling (fixed: the same in every run)."""
    choices = [(np.inf if np.isnan(d_i + d_j) else d_i + d_j, (i + 1) * (j + 1), i, j)
               for i, (_, d_i) in enumerate(first) for j, (_, d_j) in enumerate(second)
               if (i + 1) * (j + 1) <= capsules]
    _, _, i, j = min(choices)
    return first[i][0], second[j][0]


def smooth_max(a: float, b: float, length: float = SOFTMIN_LENGTH) -> float:
    """``(a + b)/2 + (sqrt((a − b)² + ℓ²) − ℓ)/2``: smooth, never above max(a, b), and within ℓ/2
    of it (at a = b it is a)."""
    return 0.5 * (a + b) + 0.5 * (np.hypot(a - b, length) - length)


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

    def __init__(self, collision_model, capsules: int = 3) -> None:
        """``capsules``: the most capsules per body (:func:`oed.collision.cover.body_covers`) and
        per row's pair of bodies (:func:`pair_sides`)."""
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
                    "capsules on one joint (collision.constrain: false designs without the proxy)")
        #: body name → its covers with one capsule, two, … (their surface depths, m), in the
        #: frame of the joint it moves with
        self.covers: dict[str, list[tuple[Side, float]]] = {}
        for name, ks in members.items():
            joint = int(objects[ks[0]].parentJoint)
            self.covers[name] = [(Side(joint, c.starts, c.ends, c.radii, c.hull), c.depth)
                                 for c in body_covers(name, [objects[k] for k in ks], capsules)]
        #: body name → its finest cover (what a row against an obstacle uses)
        self.bodies = {name: covers[-1][0] for name, covers in self.covers.items()}
        rows: dict[tuple[str, str], ProxyRow] = {}
        for pair in geometry.collisionPairs:
            first, second = pair.first, pair.second
            if first in obstacles:
                first, second = second, first
            a = body_name(objects[first].name)
            if second in obstacles:
                key = (a, objects[second].name)
                if key not in rows:
                    rows[key] = self._obstacle_row(f"{a}–{key[1]}", self.covers[a], obstacles[second])
                continue
            b = body_name(objects[second].name)
            key = (b, a) if (b, a) in rows else (a, b)
            if key not in rows:
                name = f"{key[0]}–{key[1]}"
                first_covers, second_covers = self.covers[key[0]], self.covers[key[1]]
                sides = pair_sides(first_covers, second_covers, capsules)
                coarse = (first_covers[0][0], second_covers[0][0])
                rows[key] = ProxyRow(name, *sides, coarse=None if all(map(operator.is_, sides, coarse))
                                     else ProxyRow(name, *coarse))
        self.rows = list(rows.values())

    @staticmethod
    def _obstacle_row(name: str, covers: list[tuple[Side, float]], obstacle: Shape) -> ProxyRow:
        """A body's row against an obstacle (:func:`obstacle_side`) with its finest cover, and,
        where that is split, the same row with its one capsule beside it (``coarse``); against a
        plane the hull's corners are exact whatever the cover."""
        def row(side: Side) -> ProxyRow:
            near, far = obstacle_side(side, obstacle)
            return ProxyRow(name, near, far, None if far else obstacle)

        finest, one = covers[-1][0], covers[0][0]
        exact = obstacle.kind == "plane" and finest.hull is not None
        return replace(row(finest), coarse=None if finest is one or exact else row(one))

    @property
    def names(self) -> list[str]:
        return [row.name for row in self.rows]

    def distances(self, q: np.ndarray) -> np.ndarray:
        """(rows,) m at configuration q: each row's soft minimum (with its one-capsule row's, the
        smooth maximum of the two), through Pinocchio's forward kinematics (the reference for
        the CasADi rows)."""
        import pinocchio as pin

        model, data = self.collision_model.model, self.collision_model.data
        pin.forwardKinematics(model, data, q)

        def world(side: Side) -> tuple[np.ndarray, np.ndarray]:
            placement = data.oMi[side.joint]
            return tuple(p @ placement.rotation.T + placement.translation for p in (side.starts, side.ends))

        def value(row: ProxyRow) -> float:
            if row.second is None:
                own = softmin(obstacle_distance(row.obstacle, world(row.first)[0]) - row.first.radii)
            else:
                gaps = segment_distances(*world(row.first), *world(row.second))
                own = softmin(np.ravel(gaps - row.first.radii[:, None] - row.second.radii[None, :]))
            return own if row.coarse is None else smooth_max(own, value(row.coarse))

        return np.array([value(row) for row in self.rows])


def proxy_for_spec(spec) -> ProxyRows | None:
    """The proxy rows of a joint-space spec with ``collision.constrain`` (else None); built once
    per robot, object shape, obstacles and ``collision.capsules`` (about 0.2 s for one capsule
    per body, 3 s for three on the Panda). The rows are distances: the margin they keep is the spec's
    ``collision.margin``."""
    if spec.robot is None or not spec.collision.constrain:
        return None
    rs = spec.robot
    return _proxy_rows(rs.model, tuple(rs.locked_joints), rs.sensor_frame, spec.object.shape,
                       tuple(spec.collision.obstacles), spec.collision.capsules)


@lru_cache(maxsize=8)
def _proxy_rows(robot_model, locked_joints, sensor_frame, object_shape, obstacles, capsules) -> ProxyRows:
    from oed.collision.check import CollisionModel

    return ProxyRows(CollisionModel(robot_model, locked_joints, sensor_frame, object_shape, obstacles, 0.0),
                     capsules)

"""Collision checks of a joint trajectory: the arm's meshes, the held object and the workspace.

The arm's collision meshes and the pairs its SRDF leaves enabled come from example-robot-data
through Pinocchio's collision support (the ``coal`` library the ``pin`` wheels ship). The held
object is a simple shape in the sensor frame (``object.shape``) and the workspace a list of
obstacles (``collision.obstacles``: planes, which are coal half-spaces, boxes, cylinders,
spheres), all :class:`oed.spec.Shape`. Pairs:

* self: every pair of arm geometries the SRDF does not disable;
* object: the object against every arm geometry on another joint than the one that carries
  it (the hand, the fingers and link 7 move with it, so their distance never changes);
* workspace: every obstacle against the object and every arm geometry not fixed to the base.

:class:`CollisionModel` checks samples with coal's collision test inflated by the safety
distance ``collision.margin`` (cheap: about 0.1 ms per configuration for the Panda), and
measures distances (about 6 ms per configuration) only where that test fires, and on a coarse
grid for the closest approach. Numeric only.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from types import MappingProxyType

import numpy as np
import pinocchio as pin

from oed.collision.shapes import coal_geometry, placement
from oed.errors import ModelError
from oed.model.robot import find_urdf, load_model
from oed.spec.shapes import Shape

#: Samples between two closest-approach distance evaluations.
DISTANCE_STRIDE = 50


@dataclass(frozen=True)
class ClosestApproach:
    """The closest approach of a trajectory: its pair, time and distance (m; < 0: penetration)."""

    pair: tuple[str, str]
    time_s: float
    distance_m: float
    margin_m: float

    @property
    def violation_m(self) -> float:
        """How far inside the safety distance the pair came (0 when it kept it)."""
        return max(0.0, self.margin_m - self.distance_m)


def _package_dirs(urdf: str) -> list[str]:
    """Folders that resolve the URDF's ``package://example-robot-data/...`` mesh paths."""
    robots = urdf.split(os.sep + "panda_description")[0]
    share = os.path.dirname(os.path.dirname(robots))
    return [share, os.path.dirname(robots)]


def for_spec(spec) -> CollisionModel | None:
    """The collision model of a joint-space spec with ``collision.check`` (else None)."""
    if spec.robot is None or not spec.collision.check:
        return None
    rs = spec.robot
    return CollisionModel(rs.model, rs.locked_joints, rs.sensor_frame, spec.object.shape,
                          spec.collision.obstacles, spec.collision.margin)


@dataclass(frozen=True)
class CollisionGeometry:
    """The loaded geometry of one robot, object shape and set of obstacles (shared, read only)."""

    model: pin.Model  # the reduced robot model (locked joints fixed)
    geometry: pin.GeometryModel  # the arm's meshes, the object and the obstacles, with their pairs
    object_index: int | None  # the object's geometry index
    obstacles: Mapping[int, Shape]  # geometry index → the obstacle's shape (for the NLP's proxy)
    names: tuple[tuple[str, str], ...]  # each pair's two geometry names


@lru_cache(maxsize=8)
def collision_geometry(robot_model: str, locked_joints: tuple[str, ...], sensor_frame: str,
                       object_shape: Shape | None, obstacles: tuple[Shape, ...]) -> CollisionGeometry:
    """The meshes, read once per robot, object shape and obstacles (the check and the proxy share
    them); an unknown locked joint is refused as :func:`oed.model.robot.load_model` refuses it."""
    urdf = find_urdf(robot_model)
    model = load_model(robot_model, locked_joints)
    # On the reduced model, buildGeomFromUrdf gives what buildReducedModel makes of the full
    # model's geometry, exactly (the same objects, parents and placements).
    geometry = pin.buildGeomFromUrdf(model, urdf, pin.GeometryType.COLLISION,
                                     package_dirs=_package_dirs(urdf))
    geometry.addAllCollisionPairs()
    srdf = os.path.join(os.path.dirname(os.path.dirname(urdf)), "srdf", f"{robot_model}.srdf")
    if not os.path.isfile(srdf):
        raise ModelError(f"cannot find the SRDF {srdf} that lists the pairs that cannot collide")
    pin.removeCollisionPairs(model, geometry, srdf)
    arm = list(range(geometry.ngeoms))
    frame = model.frames[model.getFrameId(sensor_frame)]
    carrier = frame.parentJoint
    object_index = None
    if object_shape is not None and object_shape.kind == "plane":
        raise ValueError("the held object is a solid, not a plane")
    if object_shape is not None:
        object_index = geometry.addGeometryObject(pin.GeometryObject(
            "object", carrier, model.getFrameId(sensor_frame), frame.placement * placement(object_shape),
            coal_geometry(object_shape)))
        for k in arm:
            if geometry.geometryObjects[k].parentJoint != carrier:
                geometry.addCollisionPair(pin.CollisionPair(k, object_index))
    movers = [k for k in arm if geometry.geometryObjects[k].parentJoint != 0]
    if object_index is not None:
        movers.append(object_index)
    indices = {}
    for number, shape in enumerate(obstacles):
        index = geometry.addGeometryObject(pin.GeometryObject(
            f"obstacle{number}", 0, 0, placement(shape), coal_geometry(shape)))
        for k in movers:
            geometry.addCollisionPair(pin.CollisionPair(k, index))
        indices[index] = shape
    names = tuple((geometry.geometryObjects[p.first].name, geometry.geometryObjects[p.second].name)
                  for p in geometry.collisionPairs)
    return CollisionGeometry(model, geometry, object_index, MappingProxyType(indices), names)


class CollisionModel:
    """The collision geometry of one spec (see the module doc), with its own work data."""

    def __init__(self, robot_model: str, locked_joints: tuple[str, ...], sensor_frame: str,
                 object_shape: Shape | None, obstacles: tuple[Shape, ...], margin: float) -> None:
        loaded = collision_geometry(robot_model, tuple(locked_joints), sensor_frame, object_shape,
                                    tuple(obstacles))
        self.model, self.geometry, self.margin = loaded.model, loaded.geometry, margin
        self.object_index, self.obstacles = loaded.object_index, loaded.obstacles
        self.names = list(loaded.names)
        self.data, self.geometry_data = self.model.createData(), pin.GeometryData(self.geometry)
        for request in self.geometry_data.collisionRequests:
            request.security_margin = margin

    def within_margin(self, q: np.ndarray) -> np.ndarray:
        """(pairs,) bool: which pairs come closer than the safety distance at configuration q."""
        pin.computeCollisions(self.model, self.data, self.geometry, self.geometry_data, q, False)
        return np.array([r.isCollision() for r in self.geometry_data.collisionResults])

    def distances(self, q: np.ndarray) -> np.ndarray:
        """(pairs,) m: each pair's distance at q (negative inside, where coal measures it)."""
        pin.computeDistances(self.model, self.data, self.geometry, self.geometry_data, q)
        return np.array([r.min_distance for r in self.geometry_data.distanceResults])

    def closest(self, t: np.ndarray, q: np.ndarray) -> ClosestApproach:
        """The closest approach over the samples q (N, nq) at times t (N,): every sample is tested
        against the safety distance; where the test fires, the distances of the pairs it flags
        are measured (every other pair keeps the safety distance), and on every
        DISTANCE_STRIDE-th sample those of all pairs."""
        grid = set(range(0, len(t), DISTANCE_STRIDE)) | {len(t) - 1}
        best = (np.inf, 0, 0)
        for k in range(len(t)):
            flagged = np.flatnonzero(self.within_margin(q[k]))  # also places the geometries at q[k]
            if k in grid:
                pairs, d = np.arange(len(self.names)), self.distances(q[k])
            elif flagged.size:
                pairs = flagged
                d = np.array([pin.computeDistance(self.geometry, self.geometry_data, int(p)).min_distance
                              for p in flagged])
            else:
                continue
            i = int(np.argmin(d))
            if d[i] < best[0]:
                best = (float(d[i]), k, int(pairs[i]))
        distance, k, pair = best
        return ClosestApproach(self.names[pair], float(t[k]), distance, self.margin)

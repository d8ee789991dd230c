"""Collision checks of a joint trajectory: the arm's meshes, the held object and the workspace.

The arm's collision meshes and the pairs its SRDF leaves enabled come from example-robot-data
through Pinocchio's collision support (the ``coal`` library the ``pin`` wheels ship). The held
object is a simple shape in the sensor frame (``object.shape``) and the workspace a list of
obstacles (``collision.obstacles``: a horizontal plane, boxes), both from the spec. Pairs:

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
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from oed.collision.shapes import Obstacle, Shape
from oed.errors import ModelError
from oed.model.robot import find_urdf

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
    return model_of(rs.model, rs.locked_joints, rs.sensor_frame, spec.object.shape, spec.collision.obstacles,
                    spec.collision.margin)


def model_of(robot_model: str, locked_joints: tuple[str, ...], sensor_frame: str, object_shape,
             obstacles: tuple, margin: float) -> CollisionModel:
    """The collision model for shapes given as :class:`oed.spec.ShapeSpec` (or None)."""

    def shape(s) -> Shape:
        return Shape(s.kind, tuple(s.size), tuple(s.position), tuple(s.rpy))

    return CollisionModel(robot_model, locked_joints, sensor_frame,
                          shape(object_shape) if object_shape is not None else None,
                          tuple(shape(o) for o in obstacles), margin)


class CollisionModel:
    """The collision geometry of one spec (see the module doc)."""

    def __init__(self, robot_model: str, locked_joints: tuple[str, ...], sensor_frame: str,
                 object_shape: Shape | None, obstacles: tuple[Shape, ...], margin: float) -> None:
        urdf = find_urdf(robot_model)
        full = pin.buildModelFromUrdf(urdf)
        geometry = pin.buildGeomFromUrdf(full, urdf, pin.GeometryType.COLLISION,
                                         package_dirs=_package_dirs(urdf))
        ids = [full.getJointId(name) for name in locked_joints if full.existJointName(name)]
        if ids:
            model, (geometry,) = pin.buildReducedModel(full, [geometry], ids, pin.neutral(full))
        else:
            model = full
        geometry.addAllCollisionPairs()
        srdf = os.path.join(os.path.dirname(os.path.dirname(urdf)), "srdf", f"{robot_model}.srdf")
        if not os.path.isfile(srdf):
            raise ModelError(f"cannot find the SRDF {srdf} that lists the pairs that cannot collide")
        pin.removeCollisionPairs(model, geometry, srdf)
        arm = list(range(geometry.ngeoms))
        frame = model.frames[model.getFrameId(sensor_frame)]
        carrier = frame.parentJoint
        self.object_index = None
        if object_shape is not None:
            self.object_index = geometry.addGeometryObject(pin.GeometryObject(
                "object", carrier, model.getFrameId(sensor_frame), frame.placement * object_shape.placement(),
                object_shape.geometry()))
            for k in arm:
                if geometry.geometryObjects[k].parentJoint != carrier:
                    geometry.addCollisionPair(pin.CollisionPair(k, self.object_index))
        movers = [k for k in arm if geometry.geometryObjects[k].parentJoint != 0]
        if self.object_index is not None:
            movers.append(self.object_index)
        # geometry index → the obstacle's exact description (for the NLP's proxy)
        self.obstacles: dict[int, Obstacle] = {}
        for number, shape in enumerate(obstacles):
            index = geometry.addGeometryObject(pin.GeometryObject(
                f"obstacle{number}", 0, 0, shape.placement(), shape.geometry()))
            for k in movers:
                geometry.addCollisionPair(pin.CollisionPair(k, index))
            self.obstacles[index] = shape.obstacle()
        self.model, self.geometry, self.margin = model, geometry, margin
        self.data, self.geometry_data = model.createData(), pin.GeometryData(geometry)
        for request in self.geometry_data.collisionRequests:
            request.security_margin = margin
        self.names = [(geometry.geometryObjects[p.first].name, geometry.geometryObjects[p.second].name)
                      for p in geometry.collisionPairs]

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

"""The solids of the collision model: the held object's shape and the workspace obstacles.

Numeric only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from oed.spec.parse import PLANE_EXTENT, PLANE_THICKNESS


@dataclass(frozen=True)
class Shape:
    """A simple solid: ``box`` (size = full edge lengths x, y, z), ``cylinder`` (size = radius,
    length along z) or ``sphere`` (size = radius); placed by position (3,) m and roll-pitch-yaw
    rpy (3,) rad in its frame (the sensor frame for the object, the world for an obstacle)."""

    kind: str
    size: tuple[float, ...]
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def geometry(self):
        import coal

        if self.kind == "box":
            return coal.Box(*self.size)
        if self.kind == "cylinder":
            return coal.Cylinder(*self.size)
        return coal.Sphere(*self.size)

    def placement(self) -> pin.SE3:
        return pin.SE3(pin.rpy.rpyToMatrix(*self.rpy), np.asarray(self.position, dtype=float))

    def obstacle(self) -> Obstacle:
        """The shape as an exact obstacle of the NLP's proxy (a :func:`plane` stays a plane)."""
        placement = self.placement()
        rotation, translation = placement.rotation.copy(), placement.translation.copy()
        if self.kind == "box" and not np.any(self.rpy) and tuple(self.size) == (
                PLANE_EXTENT, PLANE_EXTENT, PLANE_THICKNESS):
            return Obstacle("plane", np.eye(3), np.array([0.0, 0.0, self.position[2] + PLANE_THICKNESS / 2]))
        if self.kind == "box":
            return Obstacle("box", rotation, translation, tuple(s / 2 for s in self.size))
        if self.kind == "cylinder":
            return Obstacle("cylinder", rotation, translation, (self.size[0], self.size[1] / 2))
        return Obstacle("sphere", rotation, translation, (self.size[0],))


def plane(height: float) -> Shape:
    """The half-space z ≤ height (world), as a wide box whose top is at ``height``."""
    return Shape("box", (PLANE_EXTENT, PLANE_EXTENT, PLANE_THICKNESS),
                 (0.0, 0.0, height - PLANE_THICKNESS / 2))


@dataclass(frozen=True)
class Obstacle:
    """A workspace obstacle, measured exactly by its signed distance (:func:`obstacle_distance`).

    kind: ``plane`` (the half-space below ``translation[2]``), ``box`` (size = half sides (3,)),
    ``cylinder`` (size = radius, half length along its z) or ``sphere`` (size = radius), placed
    by rotation (3, 3) (obstacle → world) and translation (3,) m.
    """

    kind: str
    rotation: np.ndarray
    translation: np.ndarray
    size: tuple[float, ...] = ()

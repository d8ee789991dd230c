"""The spec's solids (:class:`oed.spec.Shape`) as the collision code needs them: coal geometry and
a placement for the mesh check, a frame and half extents for the proxy's exact obstacle distances.

Numeric only.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from oed.spec.shapes import Shape, rpy_matrix


def coal_geometry(shape: Shape):
    """The coal geometry of a shape, in its own frame: a plane is coal's half-space z ≤ 0."""
    import coal

    if shape.kind == "plane":
        return coal.Halfspace(np.array([0.0, 0.0, 1.0]), 0.0)
    if shape.kind == "box":
        return coal.Box(*shape.size)
    if shape.kind == "cylinder":
        return coal.Cylinder(*shape.size)
    return coal.Sphere(*shape.size)


def placement(shape: Shape) -> pin.SE3:
    """The shape's frame in its parent's (the sensor frame's or the world's)."""
    rotation, translation = frame(shape)
    return pin.SE3(rotation, translation)


def frame(shape: Shape) -> tuple[np.ndarray, np.ndarray]:
    """The shape's rotation (3, 3) (shape → parent) and translation (3,) m."""
    return rpy_matrix(*shape.rpy), np.asarray(shape.position, dtype=float)


def half_extents(shape: Shape) -> tuple[float, ...]:
    """What the proxy's signed distance measures from the shape's centre, m: a box's half sides
    (3), a cylinder's radius and half length, a sphere's radius; a plane has none."""
    if shape.kind == "box":
        return tuple(s / 2 for s in shape.size)
    if shape.kind == "cylinder":
        return (shape.size[0], shape.size[1] / 2)
    return tuple(shape.size)

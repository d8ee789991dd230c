"""The solids of a spec: the held object's shape and the workspace obstacles.

One type, :class:`Shape`, for every solid; the collision code converts it to coal geometry and
to the proxy's distance functions (:mod:`oed.collision.shapes`). Pure Python and NumPy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: The number of size entries of each solid kind (a plane has none).
SHAPE_SIZES = {"box": 3, "cylinder": 2, "sphere": 1}
#: Every kind: the solids, and the plane (an obstacle only).
SHAPE_KINDS = (*SHAPE_SIZES, "plane")


@dataclass(frozen=True)
class Shape:
    """A solid, placed by ``position`` (3,) m and roll-pitch-yaw ``rpy`` (3,) rad in its frame
    (the sensor frame for the held object, the world for an obstacle).

    kind and size:

    * ``box``: full edge lengths x, y, z m;
    * ``cylinder``: radius and length along its z, m;
    * ``sphere``: radius m;
    * ``plane``: no size; the half-space z ≤ ``height`` of the world (horizontal: placed at
      (0, 0, height) with no rotation), built by :meth:`plane`.
    """

    kind: str
    size: tuple[float, ...] = ()
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        # Programming errors only: a spec's shapes are validated, with their key paths, by the parser.
        if self.kind not in SHAPE_KINDS:
            raise ValueError(f"unknown shape kind {self.kind!r}; expected one of {', '.join(SHAPE_KINDS)}")
        count = SHAPE_SIZES.get(self.kind, 0)
        if len(self.size) != count:
            raise ValueError(f"a {self.kind} takes {count} size entries, got {self.size}")
        if self.kind == "plane" and (any(self.rpy) or any(self.position[:2])):
            raise ValueError("a plane is horizontal: build it with Shape.plane(height)")

    @classmethod
    def plane(cls, height: float) -> Shape:
        """The half-space z ≤ ``height`` m (world): a table top or the floor."""
        return cls("plane", (), (0.0, 0.0, float(height)))

    @property
    def height(self) -> float:
        """m: a plane's height (the top of the half-space it bounds)."""
        if self.kind != "plane":
            raise ValueError(f"a {self.kind} has no height; only a plane has")
        return self.position[2]

    def inertia_about_centre(self, mass: float) -> np.ndarray:
        """(3, 3) kg·m² of a uniform solid of ``mass`` about its centre, in the placing frame."""
        if self.kind == "box":
            x, y, z = self.size
            local = mass / 12 * np.diag([y**2 + z**2, x**2 + z**2, x**2 + y**2])
        elif self.kind == "cylinder":
            r, h = self.size
            side = mass * (3 * r**2 + h**2) / 12
            local = np.diag([side, side, mass * r**2 / 2])
        elif self.kind == "sphere":
            local = np.eye(3) * 2 / 5 * mass * self.size[0] ** 2
        else:
            raise ValueError("a plane has no inertia")
        rotation = rpy_matrix(*self.rpy)
        return rotation @ local @ rotation.T


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) (3, 3), the URDF convention."""
    def about(axis: int, angle: float) -> np.ndarray:
        c, s = np.cos(angle), np.sin(angle)
        i, j = [k for k in range(3) if k != axis]
        R = np.eye(3)
        R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
        return R if axis != 1 else R.T  # about y the signs of the sines swap

    return about(2, yaw) @ about(1, pitch) @ about(0, roll)

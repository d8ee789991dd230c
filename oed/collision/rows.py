"""The collision proxy as CasADi rows of the joint angles, for the design NLP.

Each row of :class:`oed.collision.proxy.ProxyRows` becomes a function of q: capsule ends placed
by the robot's own forward kinematics (:meth:`oed.model.robot.RobotModel.joint_placements`), the
closest points of two segments in closed form (:func:`oed.collision.proxy.segment_distances`,
its numeric twin: clamped parameters, so the distance is once differentiable and its curvature
jumps where a closest point reaches a segment's end), distances regularised at zero by
:data:`CENTRE_EPSILON`, the soft minimum over the row's capsule pairs, and, where the row's
covers are split, the smooth maximum of that and the one-capsule pair's. A segment's squared
length is a constant of its body, so only the dot products move with q. The tests compare the
rows with ProxyRows' Pinocchio evaluation. Symbolic construction only.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from oed.collision.proxy import PARALLEL, SOFTMIN_LENGTH, ProxyRow, ProxyRows, Side
from oed.collision.shapes import frame, half_extents
from oed.errors import ModelError
from oed.spec.shapes import Shape

#: m: distances are sqrt(|Δ|² + ε²) − ε, smooth where |Δ| vanishes (deep inside a collision).
CENTRE_EPSILON = 1e-6


def softmin(values: ca.SX, length: float = SOFTMIN_LENGTH) -> ca.SX:
    """``−ℓ log Σ exp(−v/ℓ)`` of a column, shifted by its minimum for range (the shift cancels in
    the value and its derivatives): smooth, at most the minimum, above it by less than ℓ ln n."""
    low = ca.mmin(values)
    return low - length * ca.log(ca.sum1(ca.exp(-(values - low) / length)))


def smooth_max(a: ca.SX, b: ca.SX, length: float = SOFTMIN_LENGTH) -> ca.SX:
    """``(a + b)/2 + (sqrt((a − b)² + ℓ²) − ℓ)/2`` (:func:`oed.collision.proxy.smooth_max`)."""
    return 0.5 * (a + b) + 0.5 * (ca.sqrt((a - b) ** 2 + length**2) - length)


def _norm(vector) -> ca.SX:
    """|v| regularised where v vanishes: sqrt(|v|² + ε²) − ε, smooth, never above |v|."""
    return ca.sqrt(ca.sumsqr(vector) + CENTRE_EPSILON**2) - CENTRE_EPSILON


def _world_ends(placements: list, side: Side) -> list:
    """The side's capsules in the world: (start (3,), end (3,) or None for a sphere, its squared
    length a number) each."""
    rotation, translation = placements[side.joint]
    out = []
    for start, end, sphere in zip(side.starts, side.ends, side.spheres, strict=True):
        a = rotation @ ca.DM(start) + translation
        out.append((a, None, 0.0) if sphere else (a, rotation @ ca.DM(end) + translation,
                                                  float(np.sum((end - start) ** 2))))
    return out


def _clamp(value) -> ca.SX:
    return ca.fmin(ca.fmax(value, 0), 1)


def capsule_gap(first: tuple, second: tuple):
    """The distance between two world segments (or points) of :func:`_world_ends`, regularised."""
    (a1, b1, a), (a2, b2, e) = first, second
    if b1 is None and b2 is None:
        return _norm(a1 - a2)
    if b1 is None or b2 is None:  # a point and a segment
        point, (start, end, squared) = (a1, second) if b1 is None else (a2, first)
        direction = end - start
        t = _clamp(ca.dot(point - start, direction) / squared)
        return _norm(point - start - t * direction)
    d1, d2, r = b1 - a1, b2 - a2, a1 - a2
    b, c, f = ca.dot(d1, d2), ca.dot(d1, r), ca.dot(d2, r)
    s = _clamp((b * f - c * e) / ca.fmax(a * e - b * b, PARALLEL * a * e))
    t = _clamp((b * s + f) / e)
    s = _clamp((b * t - c) / a)
    return _norm(r + s * d1 - t * d2)


def obstacle_distance(obstacle: Shape, point) -> ca.SX:
    """The signed distance of a world point (3,) to an obstacle's solid, negative inside (see
    :func:`oed.collision.proxy.obstacle_distance`, its numeric twin)."""
    rotation, translation = frame(obstacle)
    half = half_extents(obstacle)
    local = ca.DM(rotation).T @ (point - ca.DM(translation))
    if obstacle.kind == "plane":
        return local[2]
    if obstacle.kind == "sphere":
        return _norm(local) - half[0]
    if obstacle.kind == "box":
        excess = ca.fabs(local) - ca.DM(half)
    else:  # cylinder
        excess = ca.vertcat(_norm(local[:2]) - half[0], ca.fabs(local[2]) - half[1])
    return _norm(ca.fmax(excess, 0)) + ca.fmin(ca.mmax(excess), 0)


def proxy_rows(robot, rows: ProxyRows, q) -> ca.SX:
    """(rows,) m: each proxy row's soft minimum at joint angles q (nq,) (SX or MX), with its
    one-capsule row's the smooth maximum of the two (:class:`oed.collision.proxy.ProxyRow`)."""
    placements = robot.joint_placements(q)

    def value(row: ProxyRow) -> ca.SX:
        first = _world_ends(placements, row.first)
        if row.second is None:
            gaps = [obstacle_distance(row.obstacle, a) - r
                    for (a, _, _), r in zip(first, row.first.radii, strict=True)]
        else:
            gaps = [capsule_gap(a, b) - ra - rb for a, ra in zip(first, row.first.radii, strict=True)
                    for b, rb in zip(_world_ends(placements, row.second), row.second.radii, strict=True)]
        own = softmin(ca.vertcat(*gaps))
        return own if row.coarse is None else smooth_max(own, value(row.coarse))

    return ca.vertcat(*[value(row) for row in rows.rows])


def check_joints(robot, rows: ProxyRows) -> None:
    """The collision model and the robot name their joints alike (the rows index one by the other's)."""
    mine, theirs = list(robot.model.names), list(rows.collision_model.model.names)
    if mine != theirs:
        raise ModelError(f"the collision model's joints {theirs} differ from the robot's {mine}")


def proxy_function(robot, rows: ProxyRows) -> ca.Function:
    """``q ↦ proxy rows`` (rows,) m, SX inside."""
    check_joints(robot, rows)
    q = ca.SX.sym("q", robot.nq)
    return ca.Function("collision_proxy", [q], [proxy_rows(robot, rows, q)], ["q"], ["distance"])

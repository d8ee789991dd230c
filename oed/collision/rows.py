"""The collision proxy as CasADi rows of the joint angles, for the design NLP.

Each row of :class:`oed.collision.proxy.ProxyRows` becomes a smooth function of q: sphere
centres placed by the robot's own forward kinematics (:meth:`oed.model.robot.RobotModel.joint_placements`),
centre distances regularised at zero by :data:`CENTRE_EPSILON`, and the soft minimum over the
row's sphere pairs. The tests compare the rows with ProxyRows' Pinocchio evaluation. Symbolic
construction only.
"""

from __future__ import annotations

import casadi as ca

from oed.collision.proxy import SOFTMIN_LENGTH, ProxyRows, Side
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


def _norm(vector) -> ca.SX:
    """|v| regularised where v vanishes: sqrt(|v|² + ε²) − ε, smooth, never above |v|."""
    return ca.sqrt(ca.sumsqr(vector) + CENTRE_EPSILON**2) - CENTRE_EPSILON


def _world_centres(placements: list, side: Side) -> list:
    """The side's sphere centres in the world, one (3,) expression each."""
    rotation, translation = placements[side.joint]
    return [rotation @ ca.DM(c) + translation for c in side.centres]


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
    """(rows,) m: each proxy row's soft minimum at joint angles q (nq,) (SX or MX)."""
    placements = robot.joint_placements(q)
    out = []
    for row in rows.rows:
        first = _world_centres(placements, row.first)
        if row.second is not None:
            second = _world_centres(placements, row.second)
            gaps = [_norm(a - b) - ra - rb for a, ra in zip(first, row.first.radii, strict=True)
                    for b, rb in zip(second, row.second.radii, strict=True)]
        else:
            gaps = [obstacle_distance(row.obstacle, a) - r
                    for a, r in zip(first, row.first.radii, strict=True)]
        out.append(softmin(ca.vertcat(*gaps)))
    return ca.vertcat(*out)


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

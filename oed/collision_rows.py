"""The collision proxy as CasADi rows of the joint angles, for the design NLP.

Each row of :class:`oed.collision_proxy.ProxyRows` becomes a smooth function of q: sphere
centres placed by the robot's own forward kinematics (:meth:`oed.robot.RobotModel.joint_placements`),
centre distances regularised at zero by :data:`CENTRE_EPSILON`, and the soft minimum over the
row's sphere pairs. The tests compare the rows with ProxyRows' Pinocchio evaluation. Symbolic
construction only.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .collision_proxy import SOFTMIN_LENGTH, ProxyRows, Side

#: m: centre distances are sqrt(|Δ|² + ε²), smooth where two centres meet (deep inside a collision).
CENTRE_EPSILON = 1e-6


def softmin(values: ca.SX, length: float = SOFTMIN_LENGTH) -> ca.SX:
    """``−ℓ log Σ exp(−v/ℓ)`` of a column, shifted by its minimum for range (the shift cancels in
    the value and its derivatives): smooth, at most the minimum, above it by less than ℓ ln n."""
    low = ca.mmin(values)
    return low - length * ca.log(ca.sum1(ca.exp(-(values - low) / length)))


def _world_centres(placements: list, side: Side) -> list:
    """The side's sphere centres in the world, one (3,) expression each."""
    return [placements[int(j)][0] @ ca.DM(c) + placements[int(j)][1]
            for j, c in zip(side.joints, side.centres, strict=True)]


def proxy_rows(robot, rows: ProxyRows, q) -> ca.SX:
    """(rows,) m: each proxy row's soft minimum at joint angles q (nq,) (SX or MX)."""
    placements = robot.joint_placements(q)
    out = []
    for row in rows.rows:
        first = _world_centres(placements, row.first)
        gaps = []
        if row.second is not None:
            second = _world_centres(placements, row.second)
            for a, ra in zip(first, row.first.radii, strict=True):
                for b, rb in zip(second, row.second.radii, strict=True):
                    gaps.append(ca.sqrt(ca.sumsqr(a - b) + CENTRE_EPSILON**2) - ra - rb)
        elif row.obstacle.plane_height is not None:
            gaps = [a[2] - row.obstacle.plane_height - r for a, r in zip(first, row.first.radii, strict=True)]
        else:
            obstacle = row.obstacle
            for a, r in zip(first, row.first.radii, strict=True):
                local = ca.DM(obstacle.rotation).T @ (a - ca.DM(obstacle.translation))
                outside = ca.fmax(ca.fabs(local) - ca.DM(np.asarray(obstacle.half_sides)), 0)
                gaps.append(ca.sqrt(ca.sumsqr(outside) + CENTRE_EPSILON**2) - r)
        out.append(softmin(ca.vertcat(*gaps)))
    return ca.vertcat(*out)


def proxy_function(robot, rows: ProxyRows) -> ca.Function:
    """``q ↦ proxy rows`` (rows,) m, SX inside."""
    q = ca.SX.sym("q", robot.nq)
    return ca.Function("collision_proxy", [q], [proxy_rows(robot, rows, q)], ["q"], ["distance"])

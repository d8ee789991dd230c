"""The limits of a design: one :class:`Limit` record each, the rows they give the NLP at the
nodes, their margins and bounds, and their dense check on a sampled trajectory.

:data:`JOINT_LIMITS` (joint space) and :data:`TASK_LIMITS` (task space) are the tables every
other module reads: the NLP's rows (:mod:`oed.design.joint_space`), the dense checks
(:func:`oed.design.sampling.limit_samples`), the retiming (:mod:`oed.execute.retime`), and the
units and figure rows of the design report. A new limit is one record in a table.

The records build symbolic rows (CasADi MX at the nodes, SX at one node) and evaluate numeric
checks (on samples), through the small :class:`NodeRows`, :class:`NodeState` and
:class:`Samples` views handed to them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

#: Largest excess over a margined limit at the nodes that still counts as feasible (SI units);
#: Ipopt relaxes bounds by about 1e-8 relative, far inside the margin.
FEASIBILITY_TOLERANCE = 1e-5


class Margin(Enum):
    """How ``limits.margin`` moves a limit inwards for the design (the dense check uses the limit itself)."""

    RANGE = "range"  # the joint range shrunk by margin/2 of its width at each end
    SCALE = "scale"  # (1 − margin) of its value: velocity … torque rate
    NONE = "none"  # as it is: the table height, the collision proxy (whose margin is collision.margin)


@dataclass(frozen=True)
class NodeRows:
    """What a nonlinear limit's rows at the quadrature nodes are built from (MX, joint space).

    Attributes:
        space: the :class:`oed.design.joint_space.JointSpace` being built.
        joints: q, dq, ddq, dddq at the nodes, each (nq, N) (rad, rad/s, …).
        position: the sensor origin at the nodes (3, N) m, world frame.
        tau: the joint torques at the nodes (nq, N) N·m, nominal object included.
        mapped: name ↦ that limit's one-node rows (:attr:`Limit.node`) mapped over the nodes.
    """

    space: Any
    joints: list
    position: ca.MX
    tau: ca.MX
    mapped: Callable[[str], ca.MX]


@dataclass(frozen=True)
class NodeState:
    """One node's state and what depends on it (SX), for a nonlinear limit's exact derivatives.

    Attributes:
        space: the :class:`oed.design.joint_space.JointSpace` being built.
        q: (nq,) rad; state: (q, dq, ddq) (3 nq,); state_rate: its time derivative
            (dq, ddq, dddq) (3 nq,), or None when the node states stop at ddq.
        position: the sensor origin (3,) m, world frame; tau: the joint torques (nq,) N·m.
    """

    space: Any
    q: ca.SX
    state: ca.SX
    state_rate: ca.SX | None
    position: ca.SX
    tau: ca.SX


class Samples:
    """A sampled trajectory for the dense checks, its dynamics evaluated once when first asked (numeric).

    Attributes:
        space: the problem's design space; trajectory: the samples (N of them).
    """

    def __init__(self, space, trajectory) -> None:
        self.space, self.trajectory = space, trajectory

    @cached_property
    def _dynamics(self) -> tuple[np.ndarray, np.ndarray]:
        trajectory = self.trajectory
        position, _, _, _, tau = self.space.robot.node_function.map(len(trajectory.t))(
            trajectory.q.T, trajectory.dq.T, trajectory.ddq.T)
        return np.asarray(position), np.asarray(tau).T

    @property
    def position(self) -> np.ndarray:
        """The sensor origin (3, N) m, world frame (Newton–Euler's node function)."""
        return self._dynamics[0]

    @property
    def tau(self) -> np.ndarray:
        """The joint torques (N, nq) N·m, nominal object included."""
        return self._dynamics[1]

    @cached_property
    def gravity_tau(self) -> np.ndarray:
        """The joint torques at rest in the same configurations, g(q) (N, nq) N·m: the part of τ
        that a uniform slowing leaves as it is."""
        q = self.trajectory.q
        zeros = np.zeros_like(q.T)
        return np.asarray(self.space.robot.node_function.map(len(self.trajectory.t))(q.T, zeros, zeros)[4]).T


def _always(space) -> bool:
    return True


@dataclass(frozen=True)
class Limit:
    """One limit: its name, unit and figure label, its rows at the nodes, its dense check.

    A limit is linear in the decision vector (``order``: it bounds the order-th derivative of
    q, enforced on ``limits.grid`` or as bounds on the lifted node states) or a nonlinear
    function of one node's state (``rows`` at every node in MX, ``node`` at one node in SX
    for the exact derivatives).

    Attributes:
        name: its name in the NLP's limit blocks, the dense checks and result.json's max_violation.
        unit: of its values and excess (result.json's max_violation_units).
        label: the row label of joints.png / omega.png, or None (not drawn).
        enabled: whether the design (the space) keeps it, checked densely too.
        bounds: the limit itself, (lower, upper) (channels,) each; the design keeps
            :meth:`margined` of it at the nodes.
        dense: its values (N, channels) on a sampled trajectory (:class:`Samples`).
        margin: how ``limits.margin`` moves it inwards.
        order, rows, node: how its node rows are built (see above).
        at_nodes: whether its rows enter the NLP, when enabled (the torque rate only in the twin
            that limits it there; otherwise it is checked densely only).
        timing: whether a new timing of the same path changes it (retiming can mend it).
        real: a limit of the arm or the workspace (result.json's max_violation), not a design's
            own sufficient condition (the collision proxy, whose real check is the meshes').
        slowing: its values on a uniformly slowed trajectory (see :meth:`slowed`), when they are
            not the order-th derivative's.
    """

    name: str
    unit: str
    label: str | None
    enabled: Callable[[Any], bool]
    bounds: Callable[[Any], tuple[np.ndarray, np.ndarray]]
    dense: Callable[[Samples], np.ndarray]
    margin: Margin = Margin.SCALE
    order: int | None = None
    rows: Callable[[NodeRows], ca.MX] | None = None
    node: Callable[[NodeState], ca.SX] | None = None
    at_nodes: Callable[[Any], bool] = _always
    timing: bool = False
    real: bool = True
    slowing: Callable[[Samples, float], np.ndarray] | None = None

    def slowed(self, samples: Samples, k: float) -> np.ndarray:
        """Its values (N, channels) on the trajectory slowed uniformly by k ≥ 1 (q_k(t) = q(t/k),
        k times as long), sample i of which is sample i of ``samples`` at k t_i. The order-th
        derivative of q scales as 1/k^order (the position and what depends on it alone stay);
        a limit with a ``slowing`` says how it changes."""
        if self.slowing is not None:
            return self.slowing(samples, k)
        values = self.dense(samples)
        return values if not self.order else values / k**self.order

    def margined(self, lower: np.ndarray, upper: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
        """The bounds the design keeps for this limit's (lower, upper) at ``limits.margin``."""
        if self.margin is Margin.RANGE:
            half = margin / 2 * (upper - lower)
            return lower + half, upper - half
        if self.margin is Margin.NONE:
            return lower, upper
        return (1.0 - margin) * lower, (1.0 - margin) * upper


def _symmetric(values) -> tuple[np.ndarray, np.ndarray]:
    values = np.asarray(values, dtype=float)
    return -values, values


def _rate(name: str, order: int, unit: str, label: str, trajectory_field: str) -> Limit:
    """Velocity, acceleration or jerk: ±the robot's limit on the order-th derivative of q."""
    return Limit(name, unit, label, enabled=lambda space: getattr(space.spec.limits, name),
                 bounds=lambda space: _symmetric(getattr(space.robot.limits, name)),
                 dense=lambda s: getattr(s.trajectory, trajectory_field), order=order, timing=True)


def _torque_rate_dense(s: Samples) -> np.ndarray:
    # Central differences of the dense torques: at the output rate their error (dt² τ⃛ / 6) is far
    # below the limit's scale, and they cost nothing beside the analytic rate (sampling.torque_rates),
    # whose third-derivative graph takes ~50 µs a sample.
    return np.gradient(s.tau, s.trajectory.t, axis=0)


def _torque_slowed(s: Samples, k: float) -> np.ndarray:
    # τ(q, dq/k, ddq/k²) = (M ddq + C(q, dq) dq)/k² + g(q): the Coriolis term is quadratic in dq.
    gravity = s.gravity_tau
    return gravity + (s.tau - gravity) / k**2


def _torque_rate_slowed(s: Samples, k: float) -> np.ndarray:
    # d/dt of the slowed torque at k t: (ġ + (τ̇ − ġ)/k²)/k, the rates differenced as the dense check does.
    gravity_rate = np.gradient(s.gravity_tau, s.trajectory.t, axis=0)
    return (gravity_rate + (_torque_rate_dense(s) - gravity_rate) / k**2) / k


def _proxy_bounds(space) -> tuple[np.ndarray, np.ndarray]:
    count = len(space.proxy.rows)
    return np.full(count, space.spec.collision.margin), np.full(count, np.inf)


#: The limits of a joint-space design, in the order of the NLP's limit rows.
JOINT_LIMITS: tuple[Limit, ...] = (
    Limit("position", "rad", "q [rad]", enabled=lambda space: space.spec.limits.position,
          bounds=lambda space: (space.robot.limits.lower, space.robot.limits.upper),
          dense=lambda s: s.trajectory.q, margin=Margin.RANGE, order=0),
    _rate("velocity", 1, "rad/s", "dq [rad/s]", "dq"),
    _rate("acceleration", 2, "rad/s²", "ddq [rad/s²]", "ddq"),
    _rate("jerk", 3, "rad/s³", "dddq [rad/s³]", "dddq"),
    Limit("torque", "N·m", "τ [N·m]", enabled=lambda space: space.spec.limits.torque,
          bounds=lambda space: _symmetric(space.robot.limits.effort), dense=lambda s: s.tau,
          rows=lambda n: n.tau, node=lambda n: n.tau, timing=True, slowing=_torque_slowed),
    Limit("torque_rate", "N·m/s", "dτ/dt [N·m/s]",
          enabled=lambda space: space.spec.limits.torque_rate is not None,
          bounds=lambda space: _symmetric(np.full(space.robot.nq, space.spec.limits.torque_rate)),
          dense=_torque_rate_dense, rows=lambda n: n.mapped("torque_rate"),
          # d/dt of a function of (q, dq, ddq) is its directional derivative along (dq, ddq, dddq).
          node=lambda n: ca.jtimes(n.tau, n.state, n.state_rate),
          at_nodes=lambda space: space.torque_rate_rows, timing=True, slowing=_torque_rate_slowed),
    Limit("table", "m", "sensor z [m]", enabled=lambda space: space.spec.limits.table_height is not None,
          bounds=lambda space: (np.array([space.spec.limits.table_height]), np.array([np.inf])),
          dense=lambda s: s.position[2].reshape(-1, 1), margin=Margin.NONE,
          rows=lambda n: n.position[2, :], node=lambda n: n.position[2]),
    Limit("collision_proxy", "m", None, enabled=lambda space: space.proxy is not None,
          bounds=_proxy_bounds,
          dense=lambda s: np.asarray(s.space.proxy_function.map(len(s.trajectory.t))(s.trajectory.q.T)).T,
          margin=Margin.NONE, rows=lambda n: n.space.proxy_function.map(len(n.space.nodes))(n.joints[0]),
          node=lambda n: n.space.proxy_function(n.q), real=False),
)

#: The limits of a task-space design: the ω box, a bound on the control points (no rows).
TASK_LIMITS: tuple[Limit, ...] = (
    Limit("velocity", "rad/s", "ω [rad/s]", enabled=_always,
          bounds=lambda space: _symmetric(np.full(3, space.spec.excitation.omega_max)),
          dense=lambda s: s.trajectory.omega, margin=Margin.NONE),
)

#: Every limit by name (a name means the same quantity in both tables but velocity: dq or ω).
LIMITS: dict[str, Limit] = {limit.name: limit for limit in JOINT_LIMITS}


@dataclass(frozen=True)
class LimitBlock:
    """Rows of the node constraints that belong to one limit (for reports)."""

    name: str  # position, velocity, acceleration, jerk, torque, table
    rows: slice  # in :meth:`DesignProblem.limit_values`
    lower: np.ndarray
    upper: np.ndarray
    lifted: np.ndarray | None = None  # indices of z it bounds directly, if it is z itself
    channels: int = 1  # joints (or 1): entry i belongs to channel i % channels
    times: np.ndarray | None = None  # s, the time of each column (entry i is at times[i // channels])
    per_node: bool = False  # a function of one node's state (derivatives node by node), not linear in x

    def tightened(self, shifts: tuple[np.ndarray, np.ndarray] | None) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) moved inwards entry by entry by ``shifts = (up, down)`` ≥ 0, never
        crossing (where they would, both sit at the middle), or as they are."""
        if shifts is None:
            return self.lower, self.upper
        lower, upper = self.lower + shifts[0], self.upper - shifts[1]
        middle = 0.5 * (lower + upper)
        crossed = lower > upper
        return np.where(crossed, middle, lower), np.where(crossed, middle, upper)


class LimitRows:
    """The limit rows of one NLP, built block by block.

    Each block is a matrix expression (channels, columns) with lower and upper bounds that
    broadcast to it; a block whose entries are lifted decision variables (``lifted``, their
    indices in z) becomes simple bounds on z, the others constraint rows.
    """

    def __init__(self, nodes: np.ndarray) -> None:
        self.nodes = nodes
        self.expressions: list[ca.MX] = []
        self.blocks: list[LimitBlock] = []

    def add(self, name: str, expression: ca.MX, lower: np.ndarray, upper: np.ndarray,
            lifted: np.ndarray | None = None, times: np.ndarray | None = None,
            per_node: bool = False) -> None:
        start = sum(int(r.numel()) for r in self.expressions)
        flat = ca.vec(expression)
        self.expressions.append(flat)
        count = int(flat.numel())
        self.blocks.append(LimitBlock(
            name, slice(start, start + count),
            np.broadcast_to(lower, expression.shape).reshape(-1, order="F").copy(),
            np.broadcast_to(upper, expression.shape).reshape(-1, order="F").copy(), lifted,
            int(expression.shape[0]), self.nodes if times is None else times, per_node))

    @property
    def expression(self) -> ca.MX:
        """Every limited quantity at the nodes, stacked (the rows of :meth:`DesignProblem.limit_values`)."""
        return ca.vertcat(*self.expressions) if self.expressions else ca.MX.zeros(0, 1)

    @property
    def lower(self) -> np.ndarray:
        return np.concatenate([b.lower for b in self.blocks]) if self.blocks else np.zeros(0)

    @property
    def upper(self) -> np.ndarray:
        return np.concatenate([b.upper for b in self.blocks]) if self.blocks else np.zeros(0)

    def constraint_blocks(self, values: ca.MX) -> list[tuple[LimitBlock, ca.MX]]:
        """The blocks that are constraint rows (not bounds on z), each with its rows of ``values``."""
        return [(block, values[block.rows]) for block in self.blocks if block.lifted is None]


def node_bounds(blocks: list[LimitBlock], n_z: int,
                tightening: dict[str, tuple[np.ndarray, np.ndarray]] | None = None):
    """Bounds of the lifted states z and of the constraint rows, each limit block moved
    inwards by ``tightening[name]`` (see :meth:`LimitBlock.tightened`):
    (z_lower, z_upper, row_lower, row_upper)."""
    tightening = tightening or {}
    z_lower, z_upper = np.full(n_z, -np.inf), np.full(n_z, np.inf)
    row_lower, row_upper = [np.zeros(0)], [np.zeros(0)]
    for block in blocks:
        lower, upper = block.tightened(tightening.get(block.name))
        if block.lifted is None:
            row_lower.append(lower)
            row_upper.append(upper)
        else:
            z_lower[block.lifted], z_upper[block.lifted] = lower, upper
    return z_lower, z_upper, np.concatenate(row_lower), np.concatenate(row_upper)


def limit_excess(values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> float:
    """Largest excess of ``values`` over [lower, upper] entry by entry (0 when inside)."""
    if values.size == 0:
        return 0.0
    return float(max(np.maximum(lower - values, 0).max(), np.maximum(values - upper, 0).max()))

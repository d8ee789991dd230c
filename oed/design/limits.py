"""The limits of a design as NLP rows at the nodes: which exist, their margins, their bounds.

Symbolic construction (CasADi MX rows) and the numeric bounds that go with them. The same
limits are checked densely, on the real (not margined) values, by :mod:`oed.sampling`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

#: Largest excess over a margined limit at the nodes that still counts as feasible (SI units);
#: Ipopt relaxes bounds by about 1e-8 relative, far inside the margin.
FEASIBILITY_TOLERANCE = 1e-5


def margined(name: str, lower: np.ndarray, upper: np.ndarray, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """The bounds a design keeps for a limit of :func:`oed.sampling.limit_samples`: the joint range
    shrunk by margin/2 of its width at each end, the table height as it is, every rate limit
    (velocity … torque rate) at (1 − margin) of its value."""
    if name == "position":
        half = margin / 2 * (upper - lower)
        return lower + half, upper - half
    if name == "table":
        return lower, upper
    return (1.0 - margin) * lower, (1.0 - margin) * upper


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
            lifted: np.ndarray | None = None, times: np.ndarray | None = None) -> None:
        start = sum(int(r.numel()) for r in self.expressions)
        flat = ca.vec(expression)
        self.expressions.append(flat)
        count = int(flat.numel())
        self.blocks.append(LimitBlock(
            name, slice(start, start + count),
            np.broadcast_to(lower, expression.shape).reshape(-1, order="F").copy(),
            np.broadcast_to(upper, expression.shape).reshape(-1, order="F").copy(), lifted,
            int(expression.shape[0]), self.nodes if times is None else times))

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

"""The dense-check refinement: where a design exceeds a limit between its nodes, tighten the nodes.

Numeric only. :func:`tighten` moves the bounds of the two nodes around each excess;
:func:`relative_excess` judges progress across limits of different units.
"""

from __future__ import annotations

import numpy as np

#: A node's new bound lies this many times the excess inside its current value.
TIGHTENING_FACTOR = 1.25


def relative_excess(samples: dict) -> float:
    """Largest excess over a limit on the samples, relative to that limit's range (or to its
    one finite bound): a unit-free measure across limits. 0 when every limit holds."""
    worst = 0.0
    for values, lower, upper in samples.values():
        finite = np.isfinite(lower) & np.isfinite(upper)
        one_sided = np.where(np.isfinite(lower), np.abs(lower), np.abs(upper))
        scale = np.maximum(np.where(finite, upper - lower, one_sided), 1e-9)
        worst = max(worst, float(np.max(np.maximum(values - upper, lower - values) / scale)))
    return worst


def tighten(values: np.ndarray, blocks, t: np.ndarray, samples: dict, tightening: dict) -> dict:
    """Node bounds moved inwards where the dense trajectory exceeds a limit.

    Each sample at t that exceeds a limit by e gives the two nodes (or grid times) around
    it a bound 1.25 e inside their current value, so the trajectory is pulled in there
    whether or not those nodes were at their bound; elsewhere bounds stay.

    Args:
        values: the limited quantities at the nodes (``DesignProblem.limit_values(x)``).
        blocks: the problem's limit blocks (name, rows, times, channels, lower, upper).
        t: sample times (S,) s; samples: :func:`oed.sampling.limit_samples` at t.
        tightening: the shifts so far, name → (up, down), each like ``LimitBlock.lower``.
    """
    out = dict(tightening)
    for block in blocks:
        if block.name not in samples:
            continue
        dense, lower, upper = samples[block.name]  # (S, channels), (channels,), (channels,)
        shape = (block.channels, len(block.times))

        def grid(flat: np.ndarray, shape=shape) -> np.ndarray:
            return flat.reshape(shape, order="F").copy()

        node_values = grid(values[block.rows])
        up, down = (grid(a) for a in out.get(block.name, (np.zeros(block.lower.size),) * 2))
        after = np.clip(np.searchsorted(block.times, t), 1, shape[1] - 1)
        for excess, shift, bound, sign in ((dense - upper, down, grid(block.upper), 1.0),
                                           (lower - dense, up, grid(block.lower), -1.0)):
            sample_index, channel = np.nonzero(excess > 0)
            amount = TIGHTENING_FACTOR * excess[sample_index, channel]
            for node in (after[sample_index] - 1, after[sample_index]):
                # The bound that puts this node 1.25 e inside its current value.
                wanted = sign * (bound[channel, node] - node_values[channel, node]) + amount
                np.maximum.at(shift, (channel, node), wanted)
        out[block.name] = (up.reshape(-1, order="F"), down.reshape(-1, order="F"))
    return out

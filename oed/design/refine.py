"""The dense-check refinement: where a design leaves what it keeps between its nodes, tighten the nodes.

What a design keeps (its dense targets, :func:`oed.design.sampling.target_samples`) is every
margined limit, not only the limit itself, and its collision proxy above ``collision.margin``:
the margin is what keeps a run clear of the robot's own reflexes when the object's real mass
differs from the nominal one. Numeric only. :func:`refine` re-solves while the dense trajectory
leaves a target; :func:`tighten` moves the bounds of the two nodes around each excess;
:func:`relative_excess` judges progress across limits of different units.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from oed.design.sampling import channel_excess, sample, target_samples

log = logging.getLogger("oed")

#: A node's new bound lies this many times the excess inside its current value.
TIGHTENING_FACTOR = 1.25
#: m: the scale of a one-sided limit (sensor height, collision proxy) in :func:`relative_excess`,
#: at least, so that a bound at or near zero still gives a finite relative excess.
ONE_SIDED_SCALE = 0.1
#: A round counts as progress when it lowers the worst relative excess below this share of the last.
PROGRESS = 0.99
#: A target holds on the dense trajectory when its relative excess (:func:`relative_excess`) is at
#: most this: Ipopt keeps the node bounds to ~1e-8 relative, and the samples at the nodes repeat them.
DENSE_TOLERANCE = 1e-6


@dataclass(frozen=True)
class Refined:
    """The outcome of a solve and its refinement rounds."""

    x: np.ndarray  # (n_x,) the kept solution
    stats: dict  # Ipopt's stats of the run that gave x
    iterations: int  # over every run
    rounds: int  # re-solves with tightened node bounds
    # largest excess over a margined limit at the output rate, or of the collision proxy below
    # collision.margin (the design's sufficient condition for clearance); 0 when every target
    # holds (to DENSE_TOLERANCE)
    dense_violation: float
    solve_time_s: float  # over every run
    # target name → its largest excess at the output rate, its units (joint space; {} in task space)
    limit_excess: dict


def refine(problem, x0: np.ndarray, scale: float) -> Refined:
    """Run Ipopt from x0 (n_x,), then, in joint space, check the solution on the trajectory at
    the output rate against its dense targets (the margined limits and the collision proxy,
    :func:`oed.design.sampling.target_samples`); where one is left between nodes, move the bounds of the nodes
    around the excess inwards (:func:`tighten`) and warm-start Ipopt from the solution (primal
    and dual), up to ``limits.refinements`` times, while each round lowers the worst relative
    excess by at least 1 %. A round that makes it worse is undone.

    ``problem`` is a :class:`oed.design.problem.DesignProblem` (``run_ipopt``, ``limit_values``,
    ``limit_blocks``, ``spec``).
    """
    tightening: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    x, solution, stats, elapsed = problem.run_ipopt(x0, scale, tightening)
    iterations, rounds, excess, previous = int(stats.get("iter_count", -1)), 0, {}, np.inf
    kept = (x, stats, excess)
    spec = problem.spec
    if not spec.task_space:
        while True:
            trajectory = sample(problem, x, spec.output_rate)
            samples = target_samples(problem, trajectory)
            relative = relative_excess(samples)
            excess = {name: float(e.max()) if relative_excess({name: samples[name]}) > DENSE_TOLERANCE
                      else 0.0
                      for name, e in channel_excess(samples).items()}
            log.debug("refinement round %d: %d iterations so far, worst relative excess %.3g (%s)", rounds,
                      iterations, relative, ", ".join(f"{k} {v:.3g}" for k, v in excess.items() if v > 0))
            # Stop when inside, out of rounds, or when tightening no longer helps (progress is
            # judged on excess relative to each limit's range: the limits have different units).
            if (relative <= DENSE_TOLERANCE or rounds >= spec.limits.refinements
                    or relative >= PROGRESS * previous):
                if relative > previous:  # the last round made it worse: keep the round before
                    x, stats, excess = kept
                break
            previous, kept = relative, (x, stats, excess)
            tightening = tighten(problem.limit_values(x), problem.limit_blocks, trajectory.t, samples,
                                 tightening)
            x, solution, stats, seconds = problem.run_ipopt(x, scale, tightening, solution)
            elapsed += seconds
            iterations += int(stats.get("iter_count", 0))
            rounds += 1
    return Refined(x=x, stats=stats, iterations=iterations, rounds=rounds,
                   dense_violation=max(excess.values(), default=0.0), limit_excess=excess,
                   solve_time_s=elapsed)


def relative_excess(samples: dict) -> float:
    """Largest excess over a limit on the samples, relative to that limit's range (or to its
    one finite bound, and at least ONE_SIDED_SCALE for those: both are lengths in metres): a
    unit-free measure across limits. 0 when every limit holds."""
    worst = 0.0
    for values, lower, upper in samples.values():
        finite = np.isfinite(lower) & np.isfinite(upper)
        one_sided = np.maximum(np.where(np.isfinite(lower), np.abs(lower), np.abs(upper)), ONE_SIDED_SCALE)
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
        t: sample times (S,) s; samples: :func:`oed.design.sampling.limit_samples` at t.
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

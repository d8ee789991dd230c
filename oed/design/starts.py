"""Random starts of the multistart (the seed's random movements) and the Gramian scale.

Numeric only: each start is an initial guess of one optimisation and, in ``oed compare``,
the random movement the optimum is compared against.
"""

from __future__ import annotations

import numpy as np

from oed.design.limits import LIMITS
from oed.errors import InfeasibleDesignError

#: Amplitude multipliers tried when bracketing the largest feasible oscillation, and bisections.
AMPLITUDE_CEILING = 1e4
BISECTIONS = 40
#: Random directions tried before giving up.
DIRECTION_TRIES = 100


def random_start(problem, rng: np.random.Generator) -> np.ndarray:
    """A random movement inside the bounds of a DesignProblem: the initial guess of one optimisation.

    Task space: control points uniform in the ±omega_max box (the seed's protocol).
    Joint space: a random offset near home and a random oscillation direction, scaled to
    the largest amplitude that satisfies every margined limit at the nodes.
    """
    spec = problem.spec
    if spec.task_space:
        return problem.excitation.random_coefficients(rng, spec.excitation.omega_max).reshape(-1, order="F")
    ex, limits = problem.excitation, problem.robot.limits
    lo, hi = LIMITS["position"].margined(limits.lower, limits.upper, spec.limits.margin)
    for _ in range(DIRECTION_TRIES):
        C = ex.random_direction(rng)
        if spec.excitation.center == "home":
            C[0] = problem.home
        else:
            spread = spec.excitation.center_range
            C[0] = np.clip(problem.home + rng.uniform(-spread, spread, ex.n_channels), lo, hi)
        direction = C.copy()
        direction[0] = 0
        center = C - direction

        def feasible(alpha: float, center=center, direction=direction) -> bool:
            return problem.node_violation((center + alpha * direction).reshape(-1, order="F")) == 0

        if not feasible(0.0):
            continue
        high = 1.0
        while feasible(high) and high < AMPLITUDE_CEILING:
            high *= 2
        low = 0.0
        for _ in range(BISECTIONS):
            mid = 0.5 * (low + high)
            low, high = (mid, high) if feasible(mid) else (low, mid)
        if low > 0:
            return (center + low * direction).reshape(-1, order="F")
    raise InfeasibleDesignError(
        f"{spec.source}: no random start satisfies the limits near the home configuration "
        "(check robot.home, limits.table_height and limits.margin"
        + (", and collision.margin and the obstacles, which the start keeps clear by the design's "
           "capsule proxy" if spec.collision.constrain else "") + ")")


def random_starts(problem, count: int, seed: int) -> list[np.ndarray]:
    """``count`` random movements; start k depends only on (seed, k), not on the others."""
    return [random_start(problem, np.random.default_rng([seed, k])) for k in range(count)]


#: Below this λ_min / (trace/n) at the starts, the Gramian is scaled by λ_min instead of trace/n.
WIDE_SPECTRUM = 1e-3


def gramian_scale(problem, starts: list[np.ndarray]) -> float:
    """A fixed scale s for G that brings the criterion's variables to order one.

    The median of trace(G)/n over the starts; but where the spectrum spans many decades (the
    median λ_min below 1e-3 trace/n, as in the full phase, whose mass is known 1e5 times better
    relative to its size than the products of inertia are), the median λ_min: with trace/n the
    epigraph variable t would sit near Ipopt's tolerance and Ipopt would stop at points no
    better than the start.
    """
    n = problem.phase.n_parameters
    matrices = [problem.gramian(x) for x in starts]
    traces = np.median([np.trace(G) / n for G in matrices])
    # With nuisance effects the criterion is of the Schur complement, whose λ_min can be far below G's.
    criterion_matrices = ([problem.marginal_gramian(x) for x in starts] if problem.n_nuisance
                          else matrices)
    smallest = np.median([np.linalg.eigvalsh(0.5 * (G + G.T))[0] for G in criterion_matrices])
    scale = traces if smallest >= WIDE_SPECTRUM * traces else max(smallest, 1e-9 * traces)
    return float(max(scale, 1e-12))

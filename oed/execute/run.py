"""The run a design asks of the robot: its timing, the moves to its start and back, and the checks along it.

:func:`plan_run` takes a designed decision vector to a :class:`Run`: the trajectory retimed as
the spec says (:mod:`oed.execute.retime`), its dense limit checks, the closest approach of the
arm's meshes (:mod:`oed.collision.check`) and the design's capsule proxy along it, and, in joint
space, the whole run with the approach from ``robot.approach_from`` and the return
(:mod:`oed.execute.approach`), checked the same way. Numeric only; the design report writes it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from oed.collision.check import ClosestApproach, for_spec
from oed.design.sampling import channel_excess, limit_samples, limit_use, sample, target_samples
from oed.execute.approach import APPROACH, RETURN, Executed, executable
from oed.execute.retime import Retimed, retime
from oed.model.trajectory import SampledTrajectory

#: The unit of the meshes' ``collision`` excess (how far inside the safety distance a pair came).
COLLISION_UNIT = "m"


@dataclass(frozen=True)
class ProxyClearance:
    """The smallest row of the design's collision proxy along the excitation: its value (m), its
    pair of bodies, when (s, on the excitation's clock), and the margin it is kept above (m)."""

    distance_m: float
    pair: str
    time_s: float = 0.0
    margin_m: float = 0.0

    @property
    def holds(self) -> bool:
        """Whether the proxy stays at or above the margin (to 1 µm, Ipopt's tolerance far inside it)."""
        return self.distance_m >= self.margin_m - 1e-6


@dataclass(frozen=True)
class Checks:
    """A trajectory's dense checks against the limits and against what the design keeps.

    Attributes:
        violations: real limit → its largest excess over the limit (the limit's units; 0 when none).
        margin_violations: like ``violations``, over the margined limits, and ``collision_proxy``
            (m, how far the proxy comes under collision.margin) when the design keeps it.
        use: two-sided limit → the largest fraction of the limit used (1: at the limit), see
            :func:`oed.design.sampling.limit_use`.
    """

    violations: dict[str, float]
    margin_violations: dict[str, float]
    use: dict[str, float]


def dense_checks(problem, trajectory: SampledTrajectory) -> Checks:
    """The :class:`Checks` of ``trajectory`` at its samples."""
    real = limit_samples(problem, trajectory)
    targets = target_samples(problem, trajectory)
    return Checks({name: float(e.max()) for name, e in channel_excess(real).items()},
                  {name: float(e.max()) for name, e in channel_excess(targets).items()}, limit_use(real))


@dataclass(frozen=True)
class Run:
    """A design made runnable, and what its checks found (see the module doc).

    Attributes:
        designed: the trajectory at the designed timing, at the output rate.
        retimed: the timing the robot runs (trajectory.csv), and how it was chosen.
        violations: largest excess over each real limit on the retimed excitation (its units
            are the limits'), and ``collision`` (m) when the meshes are checked.
        checks: the retimed excitation's :class:`Checks` (margins and limit use too).
        closest: the meshes' closest approach along the excitation, or None (not checked).
        proxy: the design's capsule proxy along the excitation, or None (not kept).
        executed: joint space: approach, excitation and return on one clock; else None.
        executed_violations: like ``violations``, over the whole run (or None).
        executed_closest: the meshes' closest approach over the whole run (or None).
        executed_checks: the whole run's :class:`Checks` (or None).
    """

    designed: SampledTrajectory
    retimed: Retimed
    violations: dict[str, float]
    checks: Checks
    closest: ClosestApproach | None = None
    proxy: ProxyClearance | None = None
    executed: Executed | None = None
    executed_violations: dict[str, float] | None = None
    executed_closest: ClosestApproach | None = None
    executed_checks: Checks | None = None

    @property
    def trajectory(self) -> SampledTrajectory:
        """The excitation as the robot runs it (retimed), at the output rate."""
        return self.retimed.trajectory


def plan_run(problem, x: np.ndarray) -> Run:
    """The run of decision vector x (n_x,) of a :class:`oed.design.problem.DesignProblem` at the spec's
    output rate: retimed, approached and returned from, and checked (see :class:`Run`)."""
    spec = problem.spec
    designed = sample(problem, x, spec.output_rate)
    retimed = retime(problem, x, spec.retime, spec.output_rate)
    trajectory = retimed.trajectory
    checks = dense_checks(problem, trajectory)
    violations = dict(checks.violations)
    collisions = for_spec(spec)
    closest = clearance = None
    if collisions is not None:
        closest = collisions.closest(trajectory.t, trajectory.q)
        violations["collision"] = closest.violation_m
        proxy = limit_samples(problem, trajectory, real=False).get("collision_proxy")
        if proxy is not None:
            sample_index, row = np.unravel_index(np.argmin(proxy[0]), proxy[0].shape)
            clearance = ProxyClearance(float(proxy[0][sample_index, row]), problem.space.proxy.names[row],
                                       float(trajectory.t[sample_index]), float(proxy[1][row]))
    if not trajectory.joint_space:
        return Run(designed, retimed, violations, checks, closest, clearance)
    start = spec.robot.approach_from or spec.robot.home
    start = problem.home if start is None else np.asarray(start, dtype=float)
    executed = executable(problem, trajectory, start, spec.output_rate)
    executed_checks = dense_checks(problem, executed.trajectory)
    whole = dict(executed_checks.violations)
    run_closest = None
    if collisions is not None:
        run_closest = _run_closest(collisions, executed, closest)
        whole["collision"] = run_closest.violation_m
    return Run(designed, retimed, violations, checks, closest, clearance, executed, whole, run_closest,
               executed_checks)


def _run_closest(collisions, executed: Executed, excitation: ClosestApproach) -> ClosestApproach:
    """The closest approach of the whole run: the approach and return moves checked here, the
    excitation's own (``excitation``, already checked sample by sample) on the run's clock."""
    run = executed.trajectory
    found = [dataclasses.replace(excitation, time_s=excitation.time_s + executed.approach_s)]
    for code in (APPROACH, RETURN):
        part = executed.segment == code
        if part.any():
            found.append(collisions.closest(run.t[part], run.q[part]))
    return min(found, key=lambda approach: approach.distance_m)

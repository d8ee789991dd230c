"""The run a design asks of the robot: its timing, the moves to its start and back, and the checks along it.

:func:`plan_run` takes a designed decision vector to a :class:`Run`: the trajectory retimed as
the spec says (:mod:`oed.execute.retime`), its dense limit checks, the closest approach of the
arm's meshes (:mod:`oed.collision.check`) and the design's sphere proxy along it, and, in joint
space, the whole run with the approach from ``robot.approach_from`` and the return
(:mod:`oed.execute.approach`), checked the same way. Numeric only; the design report writes it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from oed.collision.check import ClosestApproach, for_spec
from oed.design.sampling import dense_violations, proxy_samples, sample
from oed.execute.approach import APPROACH, RETURN, Executed, executable
from oed.execute.retime import Retimed, retime
from oed.model.trajectory import SampledTrajectory

#: The unit of the meshes' ``collision`` excess (how far inside the safety distance a pair came).
COLLISION_UNIT = "m"


@dataclass(frozen=True)
class ProxyClearance:
    """The smallest row of the design's collision proxy along the excitation (m) and its pair."""

    distance_m: float
    pair: str


@dataclass(frozen=True)
class Run:
    """A design made runnable, and what its checks found (see the module doc).

    Attributes:
        designed: the trajectory at the designed timing, at the output rate.
        retimed: the timing the robot runs (trajectory.csv), and how it was chosen.
        violations: largest excess over each real limit on the retimed excitation (its units
            are the limits'), and ``collision`` (m) when the meshes are checked.
        closest: the meshes' closest approach along the excitation, or None (not checked).
        proxy: the design's sphere proxy along the excitation, or None (not kept).
        executed: joint space: approach, excitation and return on one clock; else None.
        executed_violations: like ``violations``, over the whole run (or None).
        executed_closest: the meshes' closest approach over the whole run (or None).
    """

    designed: SampledTrajectory
    retimed: Retimed
    violations: dict[str, float]
    closest: ClosestApproach | None = None
    proxy: ProxyClearance | None = None
    executed: Executed | None = None
    executed_violations: dict[str, float] | None = None
    executed_closest: ClosestApproach | None = None

    @property
    def trajectory(self) -> SampledTrajectory:
        """The excitation as the robot runs it (retimed), at the output rate."""
        return self.retimed.trajectory


def plan_run(problem, x: np.ndarray) -> Run:
    """The run of decision vector x (n_x,) of a :class:`oed.design.DesignProblem` at the spec's
    output rate: retimed, approached and returned from, and checked (see :class:`Run`)."""
    spec = problem.spec
    designed = sample(problem, x, spec.output_rate)
    retimed = retime(problem, x, spec.retime, spec.output_rate)
    trajectory = retimed.trajectory
    violations = dense_violations(problem, trajectory)
    collisions = for_spec(spec)
    closest = clearance = None
    if collisions is not None:
        closest = collisions.closest(trajectory.t, trajectory.q)
        violations["collision"] = closest.violation_m
        proxy = proxy_samples(problem, trajectory).get("collision_proxy")
        if proxy is not None:
            sample_index, row = np.unravel_index(np.argmin(proxy[0]), proxy[0].shape)
            clearance = ProxyClearance(float(proxy[0][sample_index, row]), problem.space.proxy.names[row])
    if not trajectory.joint_space:
        return Run(designed, retimed, violations, closest, clearance)
    start = spec.robot.approach_from or spec.robot.home
    start = problem.home if start is None else np.asarray(start, dtype=float)
    executed = executable(problem, trajectory, start, spec.output_rate)
    whole = dense_violations(problem, executed.trajectory)
    run_closest = None
    if collisions is not None:
        run_closest = _run_closest(collisions, executed, closest)
        whole["collision"] = run_closest.violation_m
    return Run(designed, retimed, violations, closest, clearance, executed, whole, run_closest)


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

"""What a robot needs to run a design: the move from a rest configuration to its start and back.

The designed (and retimed) trajectory starts and ends at rest, but away from where the arm
stands. :func:`executable` puts before it a rest-to-rest move from the approach configuration
(the spec's ``robot.approach_from``, by default ``robot.home``) to its first sample, and after
it the move from its last sample back, each a minimum-jerk (quintic) joint path whose duration
is the shortest that keeps the margined velocity, acceleration and jerk limits, lengthened
until torque and torque rate keep theirs on every sample. Numeric only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from oed.design.limits import LIMITS
from oed.design.sampling import channel_excess, limit_samples
from oed.errors import InfeasibleDesignError
from oed.model.trajectory import SampledTrajectory

#: Peaks of the minimum-jerk profile s(τ) = 10τ³ − 15τ⁴ + 6τ⁵ and its derivatives on [0, 1].
PEAK_VELOCITY, PEAK_ACCELERATION, PEAK_JERK = 1.875, 10 / np.sqrt(3), 60.0
#: Each lengthening of a move that breaks its torque or torque-rate limit.
SLOWING = 1.1
SLOWINGS = 40
#: Segment codes of execute.csv's ``segment`` column.
APPROACH, EXCITATION, RETURN = 0, 1, 2


@dataclass(frozen=True)
class Executed:
    """The whole run at the output rate: approach, excitation, return."""

    trajectory: SampledTrajectory  # t from 0 s; q, dq, ddq, dddq (N, nq)
    segment: np.ndarray  # (N,) APPROACH, EXCITATION or RETURN
    approach_s: float
    return_s: float
    start: np.ndarray  # (nq,) rad, where the approach starts and the return ends


def minimum_jerk(q_from: np.ndarray, q_to: np.ndarray, duration: float, t: np.ndarray):
    """q, dq, ddq, dddq (len(t), nq) of the rest-to-rest quintic from q_from to q_to in ``duration`` s."""
    tau = np.clip(np.asarray(t, dtype=float) / duration, 0.0, 1.0)[:, None]
    delta = (np.asarray(q_to) - np.asarray(q_from))[None, :]
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    ds = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration
    dds = (60 * tau - 180 * tau**2 + 120 * tau**3) / duration**2
    ddds = (60 - 360 * tau + 360 * tau**2) / duration**3
    return q_from[None, :] + s * delta, ds * delta, dds * delta, ddds * delta


def _move(problem, q_from: np.ndarray, q_to: np.ndarray, rate: float, what: str) -> SampledTrajectory:
    """The quickest minimum-jerk move from q_from to q_to inside every margined limit."""
    limits, keep = problem.robot.limits, 1.0 - problem.spec.limits.margin
    distance = np.abs(q_to - q_from)
    duration = max(float(np.max(PEAK_VELOCITY * distance / (keep * limits.velocity))),
                   float(np.sqrt(np.max(PEAK_ACCELERATION * distance / (keep * limits.acceleration)))),
                   float(np.cbrt(np.max(PEAK_JERK * distance / (keep * limits.jerk)))), 1.0 / rate)
    for _ in range(SLOWINGS):
        t = np.arange(int(np.ceil(duration * rate)) + 1) / rate
        duration = t[-1] if t[-1] > 0 else duration
        q, dq, ddq, dddq = minimum_jerk(q_from, q_to, duration, t)
        move = SampledTrajectory(t=t, q=q, dq=dq, ddq=ddq, dddq=dddq)
        samples = limit_samples(problem, move)
        # A straight joint path between two configurations in range stays in range.
        margin = problem.spec.limits.margin
        excess = channel_excess({name: (values, *LIMITS[name].margined(lower, upper, margin))
                                 for name, (values, lower, upper) in samples.items() if name != "position"})
        if "table" in excess and excess["table"].max() > 0:
            raise InfeasibleDesignError(
                f"{problem.spec.source}: the {what} passes the sensor below limits.table_height "
                f"(by {excess['table'].max():.3g} m); choose another robot.approach_from")
        if all(values.max() <= 0 for values in excess.values()):
            return move
        duration *= SLOWING
    raise InfeasibleDesignError(f"{problem.spec.source}: no duration of the {what} keeps the torque limits; "
                                "choose another robot.approach_from")


def executable(problem, trajectory: SampledTrajectory, start: np.ndarray, rate: float) -> Executed:
    """The approach from ``start`` (nq,) rad to the trajectory's first sample, the trajectory, and
    the return to ``start``, at ``rate`` Hz, one time axis from 0 s."""
    start = np.asarray(start, dtype=float)
    approach = _move(problem, start, trajectory.q[0], rate, "approach from robot.approach_from")
    back = _move(problem, trajectory.q[-1], start, rate, "return to robot.approach_from")
    parts = [(approach, APPROACH), (trajectory, EXCITATION), (back, RETURN)]
    arrays = {name: [] for name in ("t", "q", "dq", "ddq", "dddq")}
    segment, offset = [], 0.0
    for number, (part, code) in enumerate(parts):
        keep = slice(0 if number == 0 else 1, None)  # the shared boundary sample once
        arrays["t"].append(part.t[keep] - part.t[0] + offset)
        for name in ("q", "dq", "ddq", "dddq"):
            arrays[name].append(getattr(part, name)[keep])
        segment.append(np.full(len(part.t[keep]), code))
        offset += part.t[-1] - part.t[0]
    whole = SampledTrajectory(**{name: np.concatenate(values) for name, values in arrays.items()})
    return Executed(trajectory=whole, segment=np.concatenate(segment), approach_s=float(approach.t[-1]),
                    return_s=float(back.t[-1]), start=start)

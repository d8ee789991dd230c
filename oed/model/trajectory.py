"""A trajectory sampled at a fixed rate, and its sample times.

Numeric only: plain arrays in a frozen dataclass that every later stage passes on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SampledTrajectory:
    """A trajectory at a fixed rate.

    Joint space: ``q, dq, ddq, dddq`` (N, nq) rad, rad/s, rad/s², rad/s³.
    Task space: ``omega, domega, ddomega`` (N, 3) rad/s, rad/s², rad/s³, body frame; joint
    arrays are None.
    """

    t: np.ndarray
    q: np.ndarray | None = None
    dq: np.ndarray | None = None
    ddq: np.ndarray | None = None
    dddq: np.ndarray | None = None
    omega: np.ndarray | None = None
    domega: np.ndarray | None = None
    ddomega: np.ndarray | None = None

    @property
    def joint_space(self) -> bool:
        return self.q is not None


def output_times(duration: float, rate: float) -> np.ndarray:
    """Sample times (N,) s at ``rate`` Hz from 0 to exactly ``duration``: the last interval is
    shortened (never dropped) when the duration is not a whole number of periods, so a
    trajectory always ends at its final rest."""
    count = int(np.ceil(duration * rate - 1e-9))
    t = np.arange(count + 1) / rate
    t[-1] = duration
    return t

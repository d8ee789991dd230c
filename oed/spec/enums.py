"""The vocabulary of a spec: its enums and the order of the inertial parameters.

Pure Python, so that the spec layer (and anything that only reads a spec) imports no
CasADi, Pinocchio or coal. The parameter order is the one :mod:`oed.model.wrench` documents.
"""

from __future__ import annotations

import enum

PARAMETER_NAMES: tuple[str, ...] = (
    "m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz",
)
N_PARAMETERS = 10
COM_SLICE = slice(1, 4)
INERTIA_SLICE = slice(4, 10)


class Criterion(enum.Enum):
    """Optimal-design criteria on the Gramian G."""

    E = "E"  # max λ_min(G)   (the seed paper's)
    D = "D"  # max log det(G)
    A = "A"  # min trace(G⁻¹)


class Phase(enum.Enum):
    """Which parameters are estimated (see the module docstring)."""

    COM = "com"
    INERTIA = "inertia"
    FULL = "full"

    @property
    def n_parameters(self) -> int:
        return {"com": 3, "inertia": 6, "full": 10}[self.value]

    @property
    def parameter_names(self) -> tuple[str, ...]:
        if self is Phase.COM:
            return ("cx", "cy", "cz")
        if self is Phase.INERTIA:
            return PARAMETER_NAMES[INERTIA_SLICE]
        return PARAMETER_NAMES


class QuadratureRule(enum.Enum):
    TRAPEZOID = "trapezoid"  # uniform nodes incl. both ends, weights h/2, h, …, h, h/2
    SIMPSON = "simpson"  # uniform nodes (odd count), weights h/3 [1, 4, 2, …, 4, 1]
    GAUSS_LEGENDRE = "gauss-legendre"  # `order` Gauss points on each of nodes/order intervals


class RetimeMode(enum.Enum):
    # of the designed timing, that timing slowed uniformly into the limits and TOPPRA's stretched,
    # the one with the best criterion among those that keep every margined limit
    AUTO = "auto"
    KEEP = "keep"  # the designed timing as it is
    SLOW = "slow"  # the designed timing slowed uniformly by the least factor that keeps every margined limit
    TIME_OPTIMAL = "time-optimal"  # the fastest timing of the path under the limits
    STRETCH = "stretch"  # the time-optimal timing slowed to the designed duration

"""The exception hierarchy of oed.

Every error a user can cause names the place it comes from (a file and a key
path, a row or a column) and what was expected, so that the command-line tool
can print it as one line and exit non-zero without a traceback.
"""

from __future__ import annotations


class OedError(Exception):
    """Base class of every error oed raises on purpose."""


class SpecError(OedError):
    """An invalid problem specification.

    Args:
        source: the file (or ``"<spec>"`` for an in-memory mapping).
        key: the dotted key path, e.g. ``"limits.margin"``; empty for the whole file.
        message: what was expected.
    """

    def __init__(self, source: str, key: str, message: str) -> None:
        self.source = source
        self.key = key
        self.message = message
        where = f"{source}: {key}" if key else source
        super().__init__(f"{where}: {message}")


class LogError(OedError):
    """An invalid measured log (file, row or column named in the message)."""


class ModelError(OedError):
    """A robot model that oed cannot use (missing file, unsupported joint, unknown frame)."""


class InfeasibleDesignError(OedError):
    """The design problem has no feasible point that the solver could find."""


class SolverFailureError(OedError):
    """The solver stopped without a usable result."""


class SimulationError(OedError):
    """Invalid simulator input: a trajectory file, an effect or a setting (named in the message)."""

"""Ctrl-C during long numerical work: a flag that the solver loops check.

CasADi runs Ipopt with its own check for Ctrl-C, which turns the signal into an exception
*inside* Ipopt; Ipopt then ends that run as ``NonIpopt_Exception_Thrown`` and returns, and the
caller would carry on with the next start. :func:`install` (called by the command line, the
only part of oed that owns the terminal) records the signal here as well, so that the design
loops stop promptly by raising :class:`KeyboardInterrupt` (:func:`check`).
"""

from __future__ import annotations

import signal

_REQUESTED = False


def install():
    """Record SIGINT (and still raise KeyboardInterrupt, as Python's default handler does), from
    a clean flag; returns the previous handler, for :func:`restore`."""
    global _REQUESTED
    _REQUESTED = False

    def handler(signum, frame):
        global _REQUESTED
        _REQUESTED = True
        raise KeyboardInterrupt

    return signal.signal(signal.SIGINT, handler)


def restore(previous) -> None:
    """Put back the handler :func:`install` replaced, and clear the flag."""
    global _REQUESTED
    _REQUESTED = False
    if previous is not None:
        signal.signal(signal.SIGINT, previous)


def requested() -> bool:
    """Whether Ctrl-C arrived since :func:`install`."""
    return _REQUESTED


def check() -> None:
    """Raise KeyboardInterrupt when Ctrl-C arrived (for loops around code that swallows it)."""
    if _REQUESTED:
        raise KeyboardInterrupt

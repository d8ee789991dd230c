"""Independent tasks on local worker processes, with Ctrl-C and errors stopping every worker.

:func:`process_map` runs ``function(task)`` for each task on ``jobs`` processes of
:mod:`multiprocessing`'s default context and yields ``(index, result)`` as each finishes. The
workers ignore Ctrl-C: it reaches the caller (as :class:`KeyboardInterrupt`), which terminates
the pool at once, as it does on any error, so no worker runs on after the command has stopped.

On POSIX the workers are forked (whatever Python's default start method, which is
``forkserver`` on Linux from 3.14), so they inherit the caller's memory: anything built before
the call (a design problem, its compiled functions) is theirs without pickling. Where there is no
fork (Windows), they are spawned, and ``function`` must be able to build what it needs from its
task: :func:`built_once` keeps what a worker builds for a key (a spec) for its later tasks.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Iterator, Sequence
from typing import Any, TypeVar

__all__ = ["built_once", "cores", "forget", "process_map", "worker_count"]

T = TypeVar("T")

#: Per process: name → (key, value) of :func:`built_once`.
_BUILT: dict[str, tuple[Any, Any]] = {}


def cores() -> int:
    """The cores this process may run on (its CPU affinity where the system tells it)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def worker_count(jobs: int, tasks: int) -> int:
    """Processes to use for ``tasks`` tasks: ``jobs`` (0: one per core), at most one per task."""
    if jobs < 0:
        raise ValueError(f"jobs: expected 0 (one per core) or a positive count, got {jobs}")
    wanted = cores() if jobs == 0 else jobs
    return max(1, min(wanted, tasks))


def built_once(name: str, key: Any, build: Callable[[], T]) -> T:
    """What ``build()`` gave in this process for ``key`` under ``name``, built at the first call
    with that key (a task's spec arrives as its own pickled copy, so keys are compared by
    equality). A forked worker inherits what its parent built before :func:`process_map`."""
    entry = _BUILT.get(name)
    if entry is None or entry[0] != key:
        entry = _BUILT[name] = (key, build())
    return entry[1]


def forget(name: str) -> None:
    """Drop what :func:`built_once` keeps under ``name`` in this process."""
    _BUILT.pop(name, None)


def _context():
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else None)


def _ignore_interrupts() -> None:
    """Worker initializer: Ctrl-C goes to the caller, which stops the pool."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _indexed(call: tuple[Callable[[Any], Any], int, Any]) -> tuple[int, Any]:
    function, index, task = call
    return index, function(task)


def process_map(function: Callable[[Any], Any], tasks: Sequence[Any], jobs: int) -> Iterator[tuple[int, Any]]:
    """``(index, function(tasks[index]))`` for every task, in the order they finish.

    ``function`` must be picklable (a module-level function); with ``worker_count(jobs, ...)``
    of 1 the tasks run here, in order, with no process started.
    """
    processes = worker_count(jobs, len(tasks))
    if processes == 1:
        for index, task in enumerate(tasks):
            yield index, function(task)
        return
    pool = _context().Pool(processes, initializer=_ignore_interrupts)
    try:
        yield from pool.imap_unordered(_indexed, [(function, k, task) for k, task in enumerate(tasks)])
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()

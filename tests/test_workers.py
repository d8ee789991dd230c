"""oed.workers: tasks on worker processes give what they give here, and errors stop the pool."""

from __future__ import annotations

import os
import time

import pytest

from oed.workers import cores, process_map, worker_count


def _square_and_pid(task: int) -> tuple[int, int]:
    time.sleep(0.2)  # long enough that the second worker takes tasks too
    return task * task, os.getpid()


def _fail_on_three(task: int) -> int:
    if task == 3:
        raise ValueError("task 3")
    return task


def test_every_task_is_done_once_with_its_own_index():
    tasks = list(range(9))
    done = dict(process_map(_square_and_pid, tasks, jobs=2))
    assert sorted(done) == tasks
    assert [done[k][0] for k in tasks] == [k * k for k in tasks]  # closed form
    pids = {pid for _, pid in done.values()}
    assert os.getpid() not in pids and len(pids) == 2  # on two workers, not here


def test_one_job_runs_here_in_order():
    done = list(process_map(_square_and_pid, [2, 1, 0], jobs=1))
    assert [k for k, _ in done] == [0, 1, 2]
    assert {pid for _, (_, pid) in done} == {os.getpid()}


def test_an_error_in_a_worker_reaches_the_caller():
    with pytest.raises(ValueError, match="task 3"):
        list(process_map(_fail_on_three, list(range(6)), jobs=2))


def test_worker_count():
    assert worker_count(0, 100) == cores() == len(os.sched_getaffinity(0))
    assert worker_count(4, 2) == 2  # no more processes than tasks
    assert worker_count(3, 0) == 1
    with pytest.raises(ValueError, match="jobs"):
        worker_count(-1, 4)

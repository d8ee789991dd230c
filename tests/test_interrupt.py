"""Ctrl-C, with a real signal: every command stops promptly, stops its workers, writes nothing,
and exits 130."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from support import JOINT_SPACE

pytestmark = [pytest.mark.skipif(not sys.platform.startswith("linux"), reason="POSIX signals, /proc"), pytest.mark.slow]


def _start(arguments: list[str], tmp_path: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "oed.cli", *arguments], cwd=tmp_path, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)


def _wait_for_children(process: subprocess.Popen, count: int, timeout: float = 60.0) -> list[int]:
    deadline = time.monotonic() + timeout
    path = Path(f"/proc/{process.pid}/task/{process.pid}/children")
    while time.monotonic() < deadline:
        children = [int(c) for c in path.read_text().split()] if path.exists() else []
        if len(children) >= count:
            return children
        time.sleep(0.2)
    raise AssertionError("the workers did not start")


def _spec(tmp_path: Path, starts: int) -> Path:
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump({**JOINT_SPACE, "multistart": {"starts": starts, "seed": 0}}))
    return path


def test_ctrl_c_to_the_process_group_stops_a_design(tmp_path):
    process = _start(["design", str(_spec(tmp_path, 4)), "--out", "out", "-q"], tmp_path)
    time.sleep(6.0)  # well inside the first solves (each start takes several seconds)
    assert process.poll() is None
    os.killpg(process.pid, signal.SIGINT)
    sent = time.monotonic()
    _, err = process.communicate(timeout=30)
    assert time.monotonic() - sent < 5.0
    assert process.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("command", ["compare", "design"])
def test_ctrl_c_to_the_parent_stops_the_command_and_its_workers(command, tmp_path):
    arguments = (["compare", str(_spec(tmp_path, 1)), "--random", "6"] if command == "compare"
                 else ["design", str(_spec(tmp_path, 6))])
    process = _start([*arguments, "--jobs", "2", "--out", "out", "-q"], tmp_path)
    workers = _wait_for_children(process, 2)
    time.sleep(3.0)
    os.kill(process.pid, signal.SIGINT)  # the parent only, as a supervisor would
    sent = time.monotonic()
    _, err = process.communicate(timeout=30)
    assert time.monotonic() - sent < 5.0
    assert process.returncode == 130, err
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()
    time.sleep(0.5)
    for pid in workers:
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)

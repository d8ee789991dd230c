"""Writing the machine-readable outputs of ``docs/outputs.md``, atomically.

Files are written into a temporary folder beside the target and moved in
only when all of them are complete, so a failure never leaves a half-written
output.
"""

from __future__ import annotations

import contextlib
import csv
import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from oed.errors import OedError, SimulationError
from oed.identify.logs import read_table
from oed.model.trajectory import SampledTrajectory

#: The files each command writes into its --out folder: a folder holding only these (and at
#: least one of them) is an earlier output of that command, which a new run replaces whole.
OUTPUT_FILES = {
    "design": {"trajectory.csv", "execute.csv", "execute.yaml", "result.json", "spectrum.png", "joints.png",
               "omega.png"},
    "compare": {"summary.json", "figure.png", "figure.svg"},
    "diagnose": {"report.json", "report.md", "residual.png", "spectrum.png", "autocorrelation.png",
                 "franka_load.json", "object.urdf"},
}


def check_output_folder(out_dir: Path, command: str, force: bool = False) -> str | None:
    """Check ``--out`` before any work: one :class:`OedError` naming the path when it cannot be
    written, or when it is a non-empty folder that is not an earlier output of ``command``
    (unless ``force``). Returns a note when an existing folder will be replaced whole.

    The output is made beside the folder and swapped in, so it is the folder's parent that must
    be writable. ``--force`` never replaces a folder holding subfolders (no oed output has one),
    the working folder or one of its ancestors.
    """
    out_dir = Path(out_dir).expanduser()
    if out_dir.exists() and not out_dir.is_dir():
        raise OedError(f"--out {out_dir}: exists and is not a folder; choose a folder name")
    target = out_dir.resolve()
    ancestor = target.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OedError(f"--out {out_dir}: {ancestor} is a file, so no folder can be made under it")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OedError(f"--out {out_dir}: {ancestor} is not writable")
    if not target.exists():
        return None
    present = {p.name for p in target.iterdir()}
    if not present:
        return None
    known = OUTPUT_FILES[command]
    if present <= known:
        return f"replacing the earlier oed {command} output in {out_dir}"
    cwd = Path.cwd().resolve()
    if force and (target == cwd or target in cwd.parents or any(p.is_dir() for p in target.iterdir())):
        raise OedError(f"--out {out_dir}: --force replaces only a folder of files, not the working folder, "
                       "one of its parents, or a folder holding subfolders; choose another folder")
    if force:
        return f"--force: replacing {out_dir} whole"
    foreign = sorted(present - known)
    raise OedError(f"--out {out_dir}: the folder holds files that oed {command} does not write "
                   f"({', '.join(foreign[:3])}{', …' if len(foreign) > 3 else ''}); choose another folder, "
                   "or pass --force to replace it whole")


def trajectory_columns(trajectory: SampledTrajectory) -> tuple[list[str], np.ndarray]:
    """Header and rows (N, k) of ``trajectory.csv``."""
    if trajectory.joint_space:
        header = trajectory_header(trajectory.q.shape[1])
        rows = np.column_stack([trajectory.t, trajectory.q, trajectory.dq, trajectory.ddq])
    else:
        header = trajectory_header(None)
        rows = np.column_stack([trajectory.t, trajectory.omega, trajectory.domega])
    return list(header), rows


def write_trajectory_csv(path: Path, trajectory: SampledTrajectory) -> None:
    header, rows = trajectory_columns(trajectory)
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows([f"{v:.10g}" for v in row] for row in rows)


def write_execute_csv(path: Path, trajectory: SampledTrajectory, segment: np.ndarray,
                      tau: np.ndarray) -> None:
    """``execute.csv``: t, q, dq, ddq of the whole run, the nominal object's joint torques
    tau1..tau7 (N·m) and the segment (0 approach, 1 excitation, 2 return)."""
    header, rows = trajectory_columns(trajectory)
    n = tau.shape[1]
    header = [*header, *(f"tau{i + 1}" for i in range(n)), "segment"]
    rows = np.column_stack([rows, tau, segment])
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows([*(f"{v:.10g}" for v in row[:-1]), str(int(row[-1]))] for row in rows)


def write_json(path: Path, payload: dict) -> None:
    with open(path, "w") as handle:
        json.dump(payload, handle, indent=2, allow_nan=False, default=_plain)
        handle.write("\n")


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


def write_atomically(out_dir: Path, writers: dict) -> None:
    """Run each writer into a temporary folder, then put it in place of out_dir whole (an
    earlier out_dir is removed, so two runs' files never mix).

    ``writers`` maps a file name to ``writer(path)``, or a tuple of names to
    ``writer(*paths)`` for one piece of work that writes several files. A symbolic link is
    followed (its target is replaced); the swap runs with Ctrl-C held off and, should the second
    rename fail, the earlier folder is put back.
    """
    out_dir = Path(out_dir).expanduser().resolve()
    parent = out_dir.parent
    parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=parent))
    try:
        for key, writer in writers.items():
            group = (key,) if isinstance(key, str) else tuple(key)
            writer(*(staging / name for name in group))
        mode = (out_dir.stat().st_mode & 0o7777) if out_dir.is_dir() else (0o777 & ~_umask())
        os.chmod(staging, mode)
        with _sigint_held():
            if out_dir.is_dir():
                retired = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old.", dir=parent))
                os.replace(out_dir, retired / out_dir.name)
                try:
                    os.replace(staging, out_dir)
                except OSError:
                    os.replace(retired / out_dir.name, out_dir)  # put the earlier output back
                    raise
                shutil.rmtree(retired, ignore_errors=True)
            else:
                os.replace(staging, out_dir)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


@contextlib.contextmanager
def _sigint_held():
    """Hold SIGINT off (POSIX, main thread) for the few system calls of a swap."""
    import signal
    import threading

    if not hasattr(signal, "pthread_sigmask") or threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def trajectory_header(joints: int | None) -> tuple[str, ...]:
    """``trajectory.csv``'s header: ``t, q1..qn, dq1..dqn, ddq1..ddqn`` for ``joints`` joints, or
    ``t, wx, wy, wz, dwx, dwy, dwz`` (task space) when None."""
    if joints is None:
        return ("t", "wx", "wy", "wz", "dwx", "dwy", "dwz")
    return ("t", *(f"q{i}" for i in range(1, joints + 1)), *(f"dq{i}" for i in range(1, joints + 1)),
            *(f"ddq{i}" for i in range(1, joints + 1)))


def read_trajectory_csv(path: str | Path) -> SampledTrajectory:
    """Read a ``trajectory.csv`` of ``oed design`` (``t, q1..q7, dq1..dq7, ddq1..ddq7`` or
    ``t, wx, wy, wz, dwx, dwy, dwz``); raises :class:`SimulationError` naming the file and row."""
    path = Path(path)
    names, table = read_table(path, SimulationError)
    header = tuple(names)
    n = (len(header) - 1) // 3
    task_header = trajectory_header(None)
    if header != task_header and (n < 1 or header != trajectory_header(n)):
        got = ", ".join(header) or "nothing"
        raise SimulationError(f"{path}: header: expected t, q1..q7, dq1..dq7, ddq1..ddq7 or "
                              f"{', '.join(task_header)} (as oed design writes), got {got}")
    if len(table) < 2:
        raise SimulationError(f"{path}: expected at least 2 samples after the header, got {len(table)}")
    if not np.all(np.isfinite(table)):
        r = int(np.argwhere(~np.isfinite(table))[0, 0])
        raise SimulationError(f"{path}: row {r + 2}: expected finite numbers")
    t = table[:, 0]
    if np.any(np.diff(t) <= 0):
        r = int(np.argmax(np.diff(t) <= 0)) + 1
        raise SimulationError(f"{path}: row {r + 2}, column t: expected strictly increasing time, "
                              f"got {t[r]} after {t[r - 1]}")
    if header == task_header:
        return SampledTrajectory(t=t, omega=table[:, 1:4], domega=table[:, 4:7])
    return SampledTrajectory(t=t, q=table[:, 1:1 + n], dq=table[:, 1 + n:1 + 2 * n], ddq=table[:, 1 + 2 * n:])

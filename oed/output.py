"""Writing the machine-readable outputs of ``../shared/docs/cli-contract.md``, atomically.

Files are written into a temporary folder beside the target and moved in
only when all of them are complete, so a failure never leaves a half-written
output.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from .sampling import SampledTrajectory


def trajectory_columns(trajectory: SampledTrajectory) -> tuple[list[str], np.ndarray]:
    """Header and rows (N, k) of ``trajectory.csv``."""
    if trajectory.joint_space:
        n = trajectory.q.shape[1]
        header = ["t", *(f"q{i + 1}" for i in range(n)), *(f"dq{i + 1}" for i in range(n)),
                  *(f"ddq{i + 1}" for i in range(n))]
        rows = np.column_stack([trajectory.t, trajectory.q, trajectory.dq, trajectory.ddq])
    else:
        header = ["t", "wx", "wy", "wz", "dwx", "dwy", "dwz"]
        rows = np.column_stack([trajectory.t, trajectory.omega, trajectory.domega])
    return header, rows


def write_trajectory_csv(path: Path, trajectory: SampledTrajectory) -> None:
    header, rows = trajectory_columns(trajectory)
    with open(path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows([f"{v:.10g}" for v in row] for row in rows)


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
    """Run each writer into a temporary folder, then move the files into out_dir.

    ``writers`` maps a file name to ``writer(path)``, or a tuple of names to
    ``writer(*paths)`` for one piece of work that writes several files.
    """
    out_dir = Path(out_dir)
    parent = out_dir.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=parent))
    try:
        names: list[str] = []
        for key, writer in writers.items():
            group = (key,) if isinstance(key, str) else tuple(key)
            writer(*(staging / name for name in group))
            names += group
        out_dir.mkdir(parents=True, exist_ok=True)
        for name in names:
            os.replace(staging / name, out_dir / name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)

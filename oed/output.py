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

from .errors import OedError
from .sampling import SampledTrajectory

#: The files each command writes into its --out folder: a folder holding only these (and at
#: least one of them) is an earlier output of that command, which a new run replaces whole.
OUTPUT_FILES = {
    "design": {"trajectory.csv", "execute.csv", "result.json", "spectrum.png", "joints.png", "omega.png"},
    "compare": {"summary.json", "figure.png", "figure.svg"},
    "diagnose": {"report.json", "report.md", "residual.png", "spectrum.png", "autocorrelation.png"},
}


def check_output_folder(out_dir: Path, command: str, force: bool = False) -> str | None:
    """Check ``--out`` before any work: one :class:`OedError` naming the path when it cannot be
    written, or when it is a non-empty folder that is not an earlier output of ``command``
    (unless ``force``). Returns a note when an existing folder will be replaced whole."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise OedError(f"--out {out_dir}: exists and is not a folder; choose a folder name")
    ancestor = out_dir.absolute()
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OedError(f"--out {out_dir}: {ancestor} is a file, so no folder can be made under it")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise OedError(f"--out {out_dir}: {ancestor} is not writable")
    if not out_dir.exists():
        return None
    present = {p.name for p in out_dir.iterdir()}
    if not present:
        return None
    known = OUTPUT_FILES[command]
    if present <= known:
        return f"replacing the earlier oed {command} output in {out_dir}"
    if force:
        return f"--force: replacing {out_dir} whole"
    foreign = sorted(present - known)
    raise OedError(f"--out {out_dir}: the folder holds files that oed {command} does not write "
                   f"({', '.join(foreign[:3])}{', …' if len(foreign) > 3 else ''}); choose another folder, "
                   "or pass --force to replace it whole")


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
    ``writer(*paths)`` for one piece of work that writes several files.
    """
    out_dir = Path(out_dir)
    parent = out_dir.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=parent))
    try:
        for key, writer in writers.items():
            group = (key,) if isinstance(key, str) else tuple(key)
            writer(*(staging / name for name in group))
        if out_dir.is_dir():
            retired = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.old.", dir=parent))
            os.replace(out_dir, retired / out_dir.name)
            os.replace(staging, out_dir)
            shutil.rmtree(retired, ignore_errors=True)
        else:
            os.replace(staging, out_dir)
        os.chmod(out_dir, 0o777 & ~_umask())
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask

"""Measured logs: the ``NAME.csv`` + ``NAME.yaml`` format of ``docs/log-format.md``.

The reader accepts the format as written and rejects anything else with a
:class:`~oed.errors.LogError` naming the file, the row or column, or the key,
and what was expected. Extra columns and keys are ignored. Rows are numbered
as in the file (the header is row 1).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from oed.errors import LogError

WRENCH_COLUMNS = ("fx", "fy", "fz", "tx", "ty", "tz")
JOINT_GROUPS = {"q": True, "dq": False, "ddq": False}  # prefix: required
POSE_GROUPS = {
    "position": (("px", "py", "pz"), True),
    "quaternion": (("qw", "qx", "qy", "qz"), True),
    "omega": (("wx", "wy", "wz"), False),
    "acc": (("ax", "ay", "az"), False),
    "domega": (("dwx", "dwy", "dwz"), False),
}


@dataclass(frozen=True)
class LogMetadata:
    """The YAML side of a log (units SI; noise standard deviations per axis, or None)."""

    kinematics: str  # "joints" | "pose"
    robot: str = "panda"
    sensor_frame: str = "panda_hand_tcp"
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    noise_force: float | None = None  # N
    noise_torque: float | None = None  # N·m


@dataclass(frozen=True)
class MeasuredLog:
    """Samples of a log. Arrays are (N, k); optional streams are None when absent.

    ``force`` N and ``torque`` N·m: the wrench the sensor applies to the object, sensor frame.
    Joints: ``q`` (N, nq) rad, ``dq`` rad/s, ``ddq`` rad/s². Pose: ``position`` (N, 3) m and
    ``quaternion`` (N, 4) [w, x, y, z] of the sensor frame in the world; ``omega`` rad/s,
    ``acc`` m/s² (linear acceleration minus gravity), ``domega`` rad/s², sensor frame.
    """

    t: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    metadata: LogMetadata
    q: np.ndarray | None = None
    dq: np.ndarray | None = None
    ddq: np.ndarray | None = None
    position: np.ndarray | None = None
    quaternion: np.ndarray | None = None
    omega: np.ndarray | None = None
    acc: np.ndarray | None = None
    domega: np.ndarray | None = None
    source: str = field(default="<log>", compare=False)

    @property
    def wrench(self) -> np.ndarray:
        """(N, 6): [f; τ]."""
        return np.hstack([self.force, self.torque])


def log_paths(path: str | Path) -> tuple[Path, Path]:
    """NAME.csv and NAME.yaml of a log named NAME (or NAME.csv, NAME.yaml)."""
    path = Path(path)
    stem = path.with_suffix("") if path.suffix in (".csv", ".yaml", ".yml") else path
    return stem.with_suffix(".csv"), stem.with_suffix(".yaml")


def read_metadata(path: Path) -> LogMetadata:
    """Parse and validate NAME.yaml."""
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise LogError(f"{path}: no such file; a log is NAME.csv with NAME.yaml beside it") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise LogError(f"{path}: cannot read the file ({exc})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark else ""
        raise LogError(f"{path}: not valid YAML{where}") from None
    if not isinstance(data, dict):
        raise LogError(f"{path}: expected a mapping with at least 'kinematics: joints|pose'")
    kinematics = data.get("kinematics")
    if kinematics not in ("joints", "pose"):
        raise LogError(f"{path}: kinematics: expected joints or pose, got {kinematics!r}")
    gravity = data.get("gravity", [0.0, 0.0, -9.81])
    if (not isinstance(gravity, list) or len(gravity) != 3
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in gravity)):
        raise LogError(f"{path}: gravity: expected a list of 3 numbers (m/s², world), got {gravity!r}")
    noise = data.get("noise", {}) or {}
    if not isinstance(noise, dict):
        raise LogError(f"{path}: noise: expected a mapping with force and torque, got {noise!r}")
    for key in ("force", "torque"):
        value = noise.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, int | float)
                                  or value <= 0):
            raise LogError(f"{path}: noise.{key}: expected a number > 0, got {value!r}")
    for key in ("robot", "sensor_frame"):
        if key in data and (not isinstance(data[key], str) or not data[key]):
            raise LogError(f"{path}: {key}: expected a name, got {data[key]!r}")
    return LogMetadata(kinematics=kinematics, robot=data.get("robot", "panda"),
                       sensor_frame=data.get("sensor_frame", "panda_hand_tcp"),
                       gravity=tuple(float(v) for v in gravity),
                       noise_force=noise.get("force"), noise_torque=noise.get("torque"))


def read_table(path: Path, error: type[Exception] = LogError) -> tuple[list[str], np.ndarray]:
    """A numeric CSV with one header row: (header names, values (rows, columns)).

    Raises ``error`` naming the file, and the row (numbered as in the file, header = row 1)
    and column of the first cell that is not a number.
    """
    try:
        with open(path, newline="", encoding="utf-8") as handle:
            rows = list(csv.reader(handle))
    except FileNotFoundError:
        raise error(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot read the file ({exc})") from None
    if not rows:
        raise error(f"{path}: empty file; expected a header row and samples")
    header = [name.strip() for name in rows[0]]
    if len(header) == 1:  # another separator: the whole header read as one column name
        found = [sep for sep in (";", "\t", "|", " ")  # one that splits it into several names
                 if sum(1 for part in header[0].split(sep) if part.strip()) > 1]
        if found:
            name = header[0] if len(header[0]) <= 40 else header[0][:40] + "…"
            raise error(f"{path}: row 1: one column {name!r}; expected comma-separated "
                        f"columns (the header looks separated by {found[0]!r})")
    body = rows[1:]
    if not body:
        raise error(f"{path}: no samples after the header row")
    table = np.empty((len(body), len(header)))
    for r, row in enumerate(body):
        if len(row) != len(header):
            raise error(f"{path}: row {r + 2}: {len(row)} fields, expected {len(header)} as in the header")
        for c, cell in enumerate(row):
            try:
                value = float(cell)
            except ValueError:
                raise error(f"{path}: row {r + 2}, column {header[c]}: expected a number, "
                            f"got {cell!r}") from None
            table[r, c] = value
    return header, table


def _group(path: Path, header: list[str], table: np.ndarray, names: tuple[str, ...],
           required: bool) -> np.ndarray | None:
    present = [n for n in names if n in header]
    if not present and not required:
        return None
    missing = [n for n in names if n not in header]
    if missing:
        raise LogError(f"{path}: missing column(s) {', '.join(missing)}"
                       + ("" if required else f" (give all of {', '.join(names)} or none)"))
    block = table[:, [header.index(n) for n in names]]
    bad = ~np.isfinite(block)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise LogError(f"{path}: row {r + 2}, column {names[c]}: expected a finite number, got {block[r, c]}")
    return block


def read_log(path: str | Path) -> MeasuredLog:
    """Read NAME.csv and NAME.yaml (``path`` may name either, or the stem)."""
    csv_path, yaml_path = log_paths(path)
    if not csv_path.is_file():
        raise LogError(f"{csv_path}: no such file; a log is NAME.csv with NAME.yaml beside it")
    metadata = read_metadata(yaml_path)
    header, table = read_table(csv_path)
    duplicates = sorted({n for n in header if header.count(n) > 1})
    if duplicates:
        raise LogError(f"{csv_path}: column(s) {', '.join(duplicates)} appear more than once")
    t = _group(csv_path, header, table, ("t",), True)[:, 0]
    steps = np.diff(t)
    if np.any(steps <= 0):
        r = int(np.argmax(steps <= 0)) + 1
        raise LogError(f"{csv_path}: row {r + 2}, column t: expected strictly increasing time, "
                       f"got {t[r]} after {t[r - 1]}")
    force = _group(csv_path, header, table, WRENCH_COLUMNS[:3], True)
    torque = _group(csv_path, header, table, WRENCH_COLUMNS[3:], True)
    streams: dict[str, np.ndarray | None] = {}
    if metadata.kinematics == "joints":
        q_names = tuple(sorted((n for n in header if n[1:].isdigit() and n.startswith("q")),
                               key=lambda n: int(n[1:])))
        if not q_names:
            raise LogError(f"{csv_path}: kinematics is joints, expected columns q1 … q7")
        nq = len(q_names)
        if q_names != tuple(f"q{i}" for i in range(1, nq + 1)):
            raise LogError(f"{csv_path}: joint columns must be q1 … q{nq} without gaps, "
                           f"got {', '.join(q_names)}")
        for prefix, required in JOINT_GROUPS.items():
            streams[prefix] = _group(csv_path, header, table,
                                     tuple(f"{prefix}{i}" for i in range(1, nq + 1)), required)
    else:
        for name, (columns, required) in POSE_GROUPS.items():
            streams[name] = _group(csv_path, header, table, columns, required)
        norms = np.linalg.norm(streams["quaternion"], axis=1)
        off = np.abs(norms - 1) > 1e-3
        if off.any():
            r = int(np.argmax(off))
            raise LogError(f"{csv_path}: row {r + 2}, columns qw…qz: expected a unit quaternion, "
                           f"norm {norms[r]:.6g}")
        streams["quaternion"] = streams["quaternion"] / norms[:, None]
    return MeasuredLog(t=t, force=force, torque=torque, metadata=metadata, source=str(csv_path), **streams)


def write_log(path: str | Path, log: MeasuredLog, extra: dict | None = None) -> tuple[Path, Path]:
    """Write NAME.csv and NAME.yaml; returns their paths. Writes each file whole, then renames.

    ``extra``: more keys for NAME.yaml (how the log was made; readers ignore them)."""
    csv_path, yaml_path = log_paths(path)
    csv_path.parent.mkdir(parents=True, exist_ok=True)
    columns: list[tuple[str, np.ndarray]] = [("t", log.t[:, None])]
    columns += [(n, log.force[:, [i]]) for i, n in enumerate(WRENCH_COLUMNS[:3])]
    columns += [(n, log.torque[:, [i]]) for i, n in enumerate(WRENCH_COLUMNS[3:])]
    if log.metadata.kinematics == "joints":
        for prefix in JOINT_GROUPS:
            values = getattr(log, prefix)
            if values is not None:
                columns += [(f"{prefix}{i + 1}", values[:, [i]]) for i in range(values.shape[1])]
    else:
        for name, (names, _) in POSE_GROUPS.items():
            values = getattr(log, name)
            if values is not None:
                columns += [(n, values[:, [i]]) for i, n in enumerate(names)]
    header = [name for name, _ in columns]
    data = np.hstack([values for _, values in columns])
    temporary = csv_path.with_name(f".{csv_path.name}.tmp")
    with open(temporary, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        writer.writerows([f"{v:.10g}" for v in row] for row in data)
    meta = log.metadata
    payload: dict = {"kinematics": meta.kinematics}
    if meta.kinematics == "joints":
        payload.update(robot=meta.robot, sensor_frame=meta.sensor_frame)
    payload["gravity"] = [float(v) for v in meta.gravity]
    if meta.noise_force is not None or meta.noise_torque is not None:
        payload["noise"] = {k: float(v) for k, v in (("force", meta.noise_force),
                                                     ("torque", meta.noise_torque)) if v is not None}
    payload.update(extra or {})
    temporary_yaml = yaml_path.with_name(f".{yaml_path.name}.tmp")
    temporary_yaml.write_text(yaml.safe_dump(payload, sort_keys=False))
    temporary.replace(csv_path)
    temporary_yaml.replace(yaml_path)
    return csv_path, yaml_path



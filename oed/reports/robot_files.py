"""What the arm's software reads, from an ``oed diagnose`` report: ``franka_load.json`` and ``object.urdf``.

``franka_load.json`` holds the load as libfranka's ``Robot::setLoad(mass, F_x_Cload, load_inertia)``
and the ``SetLoad`` services of franka_ros and franka_ros2 take it: the mass (kg), the centre of
mass in the flange frame ``F_x_Cload`` (m) and the inertia about the centre of mass in the flange's
axes, 9 numbers column-major (kg·m²). The report's estimate is in the sensor frame; the sensor
frame's placement in the flange comes from the robot model (the Panda's flange is
``panda_link8``) or from ``--flange-transform``. ``object.urdf`` is one ``<link>`` with the
``<inertial>`` block in the sensor frame.

Each is written only when the log identifies what it holds (mass and COM; the inertia is
``null`` in ``franka_load.json`` when only it is not identified); otherwise the report says why.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from oed.errors import ModelError
from oed.reports.output import write_json

#: The flange frame of each known robot model: where libfranka's F frame is.
FLANGE_FRAMES = {"panda": "panda_link8"}
FRANKA_LOAD = "franka_load.json"
OBJECT_URDF = "object.urdf"
OBJECT_LINK = "oed_object"


@dataclass(frozen=True)
class Flange:
    """The sensor frame's placement in the flange frame: x_flange = rotation · x_sensor + translation (m).

    ``name``: the flange frame's name; ``source``: where the placement came from (said in the files)."""

    name: str
    rotation: np.ndarray
    translation: np.ndarray
    source: str


@dataclass(frozen=True)
class RobotFiles:
    """What the writers need besides the report: the sensor frame's name, and the flange (or why none)."""

    sensor_frame: str
    flange: Flange | None = None
    no_flange: str = ""  # why there is no flange, when flange is None
    log_name: str = field(default="log", compare=False)
    imported: dict | None = None  # the log's YAML import block (oed import): the bag, topics, stamps


def flange_from_model(robot: str, sensor_frame: str) -> Flange:
    """The placement of ``sensor_frame`` in the flange of the robot model ``robot`` (fingers locked).

    Raises :class:`ModelError` when the model has no known flange, or the two frames are not
    fixed to the same body (then no fixed transform exists).
    """
    import pinocchio as pin

    from oed.model.robot import load_model

    if robot not in FLANGE_FRAMES:
        raise ModelError(f"the {robot} model has no known flange frame (known: "
                         f"{', '.join(f'{r}: {f}' for r, f in FLANGE_FRAMES.items())})")
    flange = FLANGE_FRAMES[robot]
    model = load_model(robot)
    for name in (flange, sensor_frame):
        if not model.existFrame(name):
            raise ModelError(f"the {robot} model has no frame named {name!r}")
    f, s = model.getFrameId(flange), model.getFrameId(sensor_frame)
    if model.frames[f].parentJoint != model.frames[s].parentJoint:
        raise ModelError(f"{sensor_frame} and {flange} move relative to each other in the {robot} model; "
                         "no fixed sensor-to-flange transform")
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    placement = data.oMf[f].inverse() * data.oMf[s]
    return Flange(flange, np.array(placement.rotation), np.array(placement.translation),
                  f"the {robot} model: {sensor_frame} in {flange}")


def flange_from_xyz_rpy(values, name: str = "flange") -> Flange:
    """``--flange-transform x,y,z,roll,pitch,yaw``: the sensor frame in the flange frame (m; rad about
    the fixed x, y, z axes, as URDF)."""
    from scipy.spatial.transform import Rotation

    x, y, z, roll, pitch, yaw = (float(v) for v in values)
    text = ",".join(f"{v:g}" for v in values)
    return Flange(name, Rotation.from_euler("xyz", [roll, pitch, yaw]).as_matrix(), np.array([x, y, z]),
                  f"--flange-transform {text}")


def robot_files_for(log, flange_transform=None) -> RobotFiles:
    """The RobotFiles of a measured log: its sensor frame, and the flange from ``flange_transform``
    (six numbers) or else from the robot model a joints log names."""
    import yaml

    meta = log.metadata
    name = Path(log.source).name
    try:  # a log of oed import says where it came from (and, for a pose log, the sensor frame's name)
        block = yaml.safe_load(Path(log.source).with_suffix(".yaml").read_text(encoding="utf-8"))
        block = block.get("import") if isinstance(block, dict) else None
    except (OSError, yaml.YAMLError):
        block = None
    block = block if isinstance(block, dict) else None
    if meta.kinematics == "joints":
        sensor_frame = meta.sensor_frame
    else:  # a pose log names no frame
        sensor_frame = str((block or {}).get("sensor_frame") or "sensor")
    common = {"log_name": name, "imported": block}
    if flange_transform is not None:
        return RobotFiles(sensor_frame, flange_from_xyz_rpy(flange_transform), **common)
    if meta.kinematics != "joints":
        return RobotFiles(sensor_frame, None, "the log's kinematics is pose: it names no robot, so the "
                          "sensor frame's place on the flange is unknown; give --flange-transform "
                          "x,y,z,roll,pitch,yaw", **common)
    try:
        return RobotFiles(sensor_frame, flange_from_model(meta.robot, sensor_frame), **common)
    except ModelError as exc:
        return RobotFiles(sensor_frame, None, f"{exc}; give --flange-transform x,y,z,roll,pitch,yaw",
                          **common)


def franka_load(estimate: dict, flange: Flange, inertia_identified: bool = True) -> dict:
    """``franka_load.json`` of a report's estimate (``mass`` kg, ``com`` (3,) m and ``inertia``
    (3, 3) kg·m² about the COM, sensor frame): the COM in the flange frame, the inertia in the
    flange's axes (still about the COM: a rotation, no parallel-axis shift), column-major."""
    R, p = flange.rotation, flange.translation
    com = R @ np.asarray(estimate["com"], dtype=float) + p
    inertia = R @ np.asarray(estimate["inertia"], dtype=float) @ R.T
    inertia = 0.5 * (inertia + inertia.T)
    return {
        "mass": float(estimate["mass"]),
        "F_x_Cload": com.tolist(),
        "load_inertia": inertia.flatten(order="F").tolist() if inertia_identified else None,
        "flange_frame": flange.name,
        "sensor_in_flange": {"translation": p.tolist(), "rotation": R.tolist(), "source": flange.source},
        "note": ("as libfranka's Robot::setLoad(mass, F_x_Cload, load_inertia) and the SetLoad services "
                 "of franka_ros (F_x_center_load) and franka_ros2 (center_of_mass) take them: COM in the "
                 "flange frame (m), inertia about the COM in flange axes, column-major (kg·m²)"
                 + ("" if inertia_identified else "; load_inertia is null: this log does not identify the "
                    "inertia (use zeros for a point mass, or a CAD value)")),
    }


def _number(value: float) -> str:
    return f"{float(value):.12g}"


def object_urdf(estimate: dict, sensor_frame: str, log_name: str = "log",
                inertia_identified: bool = True) -> str:
    """A URDF robot of one link, ``oed_object``, whose frame is the sensor frame, with the object's
    ``<inertial>``: the COM as its origin (axes the sensor's) and the inertia about the COM."""
    c = [_number(v) for v in estimate["com"]]
    inertia = np.asarray(estimate["inertia"], dtype=float) if inertia_identified else np.zeros((3, 3))
    names = {"ixx": (0, 0), "ixy": (0, 1), "ixz": (0, 2), "iyy": (1, 1), "iyz": (1, 2), "izz": (2, 2)}
    attributes = " ".join(f'{k}="{_number(inertia[i, j])}"' for k, (i, j) in names.items())
    missing = ("" if inertia_identified else
               "\n     The log does not identify the inertia: it is written as zeros (a point mass).")
    return f"""<?xml version="1.0"?>
<!-- oed diagnose of {log_name}: the held object, in the sensor frame {sensor_frame}
     (the link's frame is {sensor_frame}: same origin, same axes; the inertia is about the COM).{missing}
     To attach it, paste the link into your URDF with a fixed joint:
       <joint name="{OBJECT_LINK}_joint" type="fixed">
         <parent link="{sensor_frame}"/>
         <child link="{OBJECT_LINK}"/>
         <origin xyz="0 0 0" rpy="0 0 0"/>
       </joint> -->
<robot name="{OBJECT_LINK}">
  <link name="{OBJECT_LINK}">
    <inertial>
      <origin xyz="{' '.join(c)}" rpy="0 0 0"/>
      <mass value="{_number(estimate['mass'])}"/>
      <inertia {attributes}/>
    </inertial>
  </link>
</robot>
"""


def add_robot_files(writers: dict, payload: dict, files: RobotFiles) -> None:
    """Add the writers of franka_load.json and object.urdf to ``writers`` where the report's
    ``identifiable`` allows, ``payload["robot_files"]`` (what was written, in which frame, or why
    not), and a section to report.md (its writer, already in ``writers``, is wrapped)."""
    ident = payload["identifiable"]
    after = payload["after"]
    entries: dict = {}
    unidentified = [k for k in ("mass", "com") if not ident.get(k, False)]
    if unidentified:
        why = (f"the log does not identify the {' and '.join(unidentified)} "
               f"(relative standard error {', '.join(_relative(ident, k) for k in unidentified)})")
        entries[FRANKA_LOAD] = {"written": False, "why": why}
        entries[OBJECT_URDF] = {"written": False, "why": why}
    else:
        inertia = bool(ident.get("inertia", False))
        if files.flange is None:
            entries[FRANKA_LOAD] = {"written": False, "why": files.no_flange}
        else:
            load = franka_load(after, files.flange, inertia)
            writers[FRANKA_LOAD] = lambda path: write_json(path, load)
            entries[FRANKA_LOAD] = {"written": True, "frame": files.flange.name, "inertia": inertia,
                                    "sensor_in_flange_from": files.flange.source}
        if inertia:
            text = object_urdf(after, files.sensor_frame, files.log_name, inertia)
            writers[OBJECT_URDF] = lambda path: path.write_text(text, encoding="utf-8")
            entries[OBJECT_URDF] = {"written": True, "frame": files.sensor_frame, "link": OBJECT_LINK,
                                    "inertia": inertia}
        else:
            # a URDF <inertial> needs an inertia, and zeros break most simulators and planners
            entries[OBJECT_URDF] = {"written": False, "why": (
                "the log does not identify the inertia (relative standard error "
                f"{_relative(ident, 'inertia')}), and a URDF <inertial> needs one; add it from CAD, or "
                "log a motion that turns the object")}
            if entries[FRANKA_LOAD]["written"]:
                entries[FRANKA_LOAD]["note"] = ("the inertia is not identified by this log: load_inertia "
                                                "is null")
    payload["robot_files"] = entries
    if files.imported is not None:
        keys = ("bag", "stamps", "time_origin_ns", "topics", "wrench_sign", "notes")
        payload["imported"] = {k: files.imported[k] for k in keys if k in files.imported}
    if "report.md" in writers:
        report = writers["report.md"]
        section = robot_files_markdown(entries, payload.get("imported"))

        def report_with_robot_files(path: Path) -> None:
            report(path)
            with open(path, "a", encoding="utf-8") as handle:
                handle.write(section)
        writers["report.md"] = report_with_robot_files


def _relative(ident: dict, key: str) -> str:
    value = ident.get("relative_std", {}).get(key)
    return "unbounded" if value is None else f"{value:.2g}"


def robot_files_markdown(entries: dict, imported: dict | None = None) -> str:
    """The report.md section on the files for the robot's software (and where an imported log came from)."""
    lines = []
    if imported:
        clock = {"header": "the messages' header stamps", "receive": "the recorder's receive times"}
        topics = ", ".join(f"{k} `{v}`" for k, v in (imported.get("topics") or {}).items())
        lines += ["", "## Where the log came from", "",
                  f"Imported by `oed import` from `{imported.get('bag')}` ({topics}); t is on "
                  f"{clock.get(imported.get('stamps'), imported.get('stamps'))}. A lag between the header "
                  "stamps and the receive times shows as a `delay`: import with the other `--stamps` to "
                  "compare."]
    lines += ["", "## For the robot's software", ""]
    what = {FRANKA_LOAD: "the load for libfranka's `Robot::setLoad` and franka_ros(2)'s `SetLoad`",
            OBJECT_URDF: "a URDF `<link>` with the object's `<inertial>`"}
    for name, entry in entries.items():
        if entry["written"]:
            lines.append(f"- `{name}`: {what[name]}, in the frame `{entry['frame']}`"
                         + (f" (sensor placement from {entry['sensor_in_flange_from']})"
                            if "sensor_in_flange_from" in entry else "")
                         + (f"; {entry['note']}" if entry.get("note") else "") + ".")
        else:
            lines.append(f"- `{name}`: not written: {entry['why']}.")
    return "\n".join(lines) + "\n"


"""franka_load.json and object.urdf: checked against Pinocchio's placement of the flange, the
parallel-axis theorem, and Pinocchio's own URDF parser."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from support import OBJECT_COM, OBJECT_INERTIA_COM, OBJECT_MASS, random_states

from oed.reports.robot_files import (
    FRANKA_LOAD,
    OBJECT_URDF,
    RobotFiles,
    add_robot_files,
    flange_from_model,
    flange_from_xyz_rpy,
    franka_load,
    object_urdf,
)

ESTIMATE = {"mass": OBJECT_MASS, "com": OBJECT_COM.tolist(), "inertia": OBJECT_INERTIA_COM.tolist()}
IDENTIFIED = {"mass": True, "com": True, "inertia": True, "relative_std": {"mass": 0.01, "com": 0.02, "inertia": 0.1}}


def test_the_panda_flange_placement():
    """panda_hand_tcp sits 0.1034 m along the flange's z, turned −45° about it (franka_description)."""
    flange = flange_from_model("panda", "panda_hand_tcp")
    assert flange.name == "panda_link8"
    np.testing.assert_allclose(flange.translation, [0.0, 0.0, 0.1034], atol=1e-12)
    c, s = np.cos(-np.pi / 4), np.sin(-np.pi / 4)
    np.testing.assert_allclose(flange.rotation, [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-12)


def test_franka_load_against_pinocchio_and_the_parallel_axis_theorem(bare_model):
    """At a random configuration: the object's COM, placed in the world through panda_hand_tcp and
    read back in panda_link8, and its inertia about the flange origin (the angular block of
    Pinocchio's spatial inertia there) shifted to the COM by the parallel-axis theorem."""
    load = franka_load(ESTIMATE, flange_from_model("panda", "panda_hand_tcp"))
    data = bare_model.createData()
    q, _, _ = random_states(bare_model, n=1, seed=11)[0]
    pin.framesForwardKinematics(bare_model, data, q)
    world_sensor = data.oMf[bare_model.getFrameId("panda_hand_tcp")]
    world_flange = data.oMf[bare_model.getFrameId("panda_link8")]
    com_flange = world_flange.actInv(world_sensor.act(OBJECT_COM))
    np.testing.assert_allclose(load["F_x_Cload"], com_flange, atol=1e-12)
    body = pin.Inertia(OBJECT_MASS, OBJECT_COM, OBJECT_INERTIA_COM)
    at_flange = (world_flange.inverse() * world_sensor).act(body)
    about_origin = at_flange.matrix()[3:, 3:]  # inertia about the flange origin, flange axes
    c = com_flange
    about_com = about_origin - OBJECT_MASS * (c @ c * np.eye(3) - np.outer(c, c))
    np.testing.assert_allclose(np.reshape(load["load_inertia"], (3, 3), order="F"), about_com, atol=1e-12)
    assert load["mass"] == OBJECT_MASS and load["flange_frame"] == "panda_link8"


def test_franka_load_from_a_flange_transform():
    flange = flange_from_xyz_rpy((0.0, 0.0, 0.1, np.pi, 0.0, 0.0))
    load = franka_load(ESTIMATE, flange)
    x, y, z = OBJECT_COM
    np.testing.assert_allclose(load["F_x_Cload"], [x, -y, 0.1 - z], atol=1e-12)
    assert load["flange_frame"] == "flange" and "--flange-transform" in load["sensor_in_flange"]["source"]


def _parsed_inertia(urdf: str) -> pin.Inertia:
    """The object's inertia as Pinocchio reads it: its <link> put in a small model, on a joint whose
    frame is the sensor frame."""
    link = ET.tostring(ET.fromstring(urdf).find("link"), encoding="unicode")
    model = pin.buildModelFromXML(f"""<robot name="holder">
      <link name="panda_hand_tcp"/>
      <joint name="grasp" type="revolute">
        <parent link="panda_hand_tcp"/><child link="oed_object"/>
        <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
        <limit lower="-1" upper="1" effort="1" velocity="1"/>
      </joint>
      {link}
    </robot>""")
    return model.inertias[model.getJointId("grasp")]


def test_urdf_parsed_back_by_pinocchio_gives_the_same_inertia():
    parsed = _parsed_inertia(object_urdf(ESTIMATE, "panda_hand_tcp", "run.csv"))
    assert parsed.mass == pytest.approx(OBJECT_MASS, rel=1e-11)
    np.testing.assert_allclose(parsed.lever, OBJECT_COM, atol=1e-12)
    np.testing.assert_allclose(parsed.inertia, OBJECT_INERTIA_COM, atol=1e-12)


def _written(payload, files):
    writers = {"report.md": lambda path: path.write_text("# report\n")}
    add_robot_files(writers, payload, files)
    return writers


def test_written_only_for_what_the_log_identifies(tmp_path):
    files = RobotFiles("panda_hand_tcp", flange_from_model("panda", "panda_hand_tcp"), log_name="run.csv")
    payload = {"identifiable": IDENTIFIED, "after": ESTIMATE}
    writers = _written(payload, files)
    assert {FRANKA_LOAD, OBJECT_URDF} <= set(writers)
    assert payload["robot_files"][FRANKA_LOAD] == {"written": True, "frame": "panda_link8", "inertia": True,
                                                   "sensor_in_flange_from": "the panda model: panda_hand_tcp in "
                                                                            "panda_link8"}
    assert payload["robot_files"][OBJECT_URDF]["frame"] == "panda_hand_tcp"
    writers["report.md"](tmp_path / "report.md")
    text = (tmp_path / "report.md").read_text()
    assert "`franka_load.json`" in text and "`panda_link8`" in text and "`object.urdf`" in text

    no_inertia = {"identifiable": {**IDENTIFIED, "inertia": False}, "after": ESTIMATE}
    writers = _written(no_inertia, files)
    writers[FRANKA_LOAD](tmp_path / FRANKA_LOAD)
    assert json.loads((tmp_path / FRANKA_LOAD).read_text())["load_inertia"] is None
    assert OBJECT_URDF not in writers  # a URDF <inertial> needs an inertia: none is better than zeros
    assert no_inertia["robot_files"][OBJECT_URDF]["written"] is False
    assert "does not identify the inertia" in no_inertia["robot_files"][OBJECT_URDF]["why"]
    assert no_inertia["robot_files"][FRANKA_LOAD]["note"].endswith("load_inertia is null")

    no_com = {"identifiable": {**IDENTIFIED, "com": False, "relative_std": {"com": None}}, "after": ESTIMATE}
    writers = _written(no_com, files)
    assert FRANKA_LOAD not in writers and OBJECT_URDF not in writers
    assert no_com["robot_files"][FRANKA_LOAD] == {"written": False, "why": "the log does not identify the com "
                                                  "(relative standard error unbounded)"}

    no_flange = {"identifiable": IDENTIFIED, "after": ESTIMATE}
    writers = _written(no_flange, RobotFiles("ft_sensor", None, "the log names no robot"))
    assert FRANKA_LOAD not in writers and OBJECT_URDF in writers
    assert no_flange["robot_files"][FRANKA_LOAD]["why"] == "the log names no robot"

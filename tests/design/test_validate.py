"""The spec checks that need a model: effect names against the effect models, the robot keys
against Pinocchio's model of the arm."""

from __future__ import annotations

import numpy as np
import pytest
from support import JOINT_SPACE, tiny_spec

from oed.design.problem import DesignProblem
from oed.design.validate import validate_against_robot
from oed.errors import SpecError
from oed.model.robot import load_model


@pytest.fixture(scope="module")
def panda():
    return load_model()


def _robot(**changes) -> dict:
    return {**JOINT_SPACE["robot"], **changes}


@pytest.mark.parametrize("changes, key, pattern", [
    ({"sensor_frame": "panda_hand_tpc"}, "robot.sensor_frame", r"no frame named 'panda_hand_tpc'.*panda_hand_tcp"),
])
def test_robot_keys_the_model_refuses_are_named(panda, changes, key, pattern):
    spec = tiny_spec(JOINT_SPACE, robot=_robot(**changes))
    with pytest.raises(SpecError, match=pattern) as error:
        validate_against_robot(spec, panda)
    assert error.value.key == key
    with pytest.raises(SpecError, match=pattern):  # the same check when the problem is built
        DesignProblem(spec)


def test_home_of_another_length_than_the_model_is_refused():
    """With joint 7 locked the model has 6 joints: a 7-angle home (the parser's Panda length) is refused."""
    reduced = load_model("panda", ("panda_finger_joint1", "panda_finger_joint2", "panda_joint7"))
    assert reduced.nq == 6
    spec = tiny_spec(JOINT_SPACE, robot=_robot(home=[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]))
    with pytest.raises(SpecError, match=r"expected 6 joint angles \(rad\), got 7") as error:
        validate_against_robot(spec, reduced)
    assert error.value.key == "robot.home"


def test_an_angle_outside_its_range_names_the_joint_and_the_range(panda):
    """Against Pinocchio's own limits: 1e-3 rad past joint 4's upper limit is refused, 1e-3 inside kept."""
    upper = np.asarray(panda.upperPositionLimit)
    home = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    inside, outside = home.copy(), home.copy()
    inside[3], outside[3] = upper[3] - 1e-3, upper[3] + 1e-3
    validate_against_robot(tiny_spec(JOINT_SPACE, robot=_robot(home=inside.tolist())), panda)
    with pytest.raises(SpecError, match=rf"panda_joint4 = {outside[3]:.4g} rad is outside its range "
                                        rf"\[{panda.lowerPositionLimit[3]:.4g}, {upper[3]:.4g}\] rad"):
        validate_against_robot(tiny_spec(JOINT_SPACE, robot=_robot(home=outside.tolist())), panda)

"""The joint space's own checks and bounds: a home configuration whose collision proxy lies under
collision.margin (an error when the motion is centred there, a warning otherwise), and the centre
coefficients' bounds (the joint range, or home itself). The proxy's reference values are its NumPy
distances through Pinocchio's forward kinematics (:meth:`ProxyRows.distances`)."""

from __future__ import annotations

import logging

import numpy as np
import pytest
from support import JOINT_SPACE, tiny_spec

from oed.collision.proxy import proxy_for_spec
from oed.design.problem import DesignProblem
from oed.errors import SpecError
from oed.model.robot import PANDA_HOME


def _spec(margin: float, center: str):
    return tiny_spec(JOINT_SPACE, collision={"constrain": True, "margin": margin},
                     excitation={**JOINT_SPACE["excitation"], "center": center})


@pytest.fixture(scope="module")
def closest_at_home():
    """(the proxy's least row at home, its name), from the NumPy rows."""
    spec = _spec(0.01, "home")
    rows = proxy_for_spec(spec)
    assert spec.robot.home is None  # the Panda's own home
    distances = rows.distances(PANDA_HOME)
    return float(distances.min()), rows.names[int(np.argmin(distances))]


def test_a_home_under_the_collision_margin_is_an_error_when_the_motion_is_centred_there(closest_at_home):
    closest, name = closest_at_home
    with pytest.raises(SpecError, match="under collision.margin") as error:
        DesignProblem(_spec(closest + 0.005, "home"))
    assert name in str(error.value) and error.value.key == "collision"
    DesignProblem(_spec(closest - 0.005, "home"))  # just above the margin: fine


def test_a_home_under_the_collision_margin_is_a_warning_when_the_centre_is_free(closest_at_home, caplog):
    closest, name = closest_at_home
    with caplog.at_level(logging.WARNING, logger="oed"):
        DesignProblem(_spec(closest + 0.005, "free"))
    assert any("under collision.margin" in r.message and name in r.message for r in caplog.records)


def test_the_centre_lies_in_the_joint_range_or_at_home():
    free = DesignProblem(tiny_spec(JOINT_SPACE))
    model, n = free.robot.model, free.excitation.n_basis
    lower, upper = (b.reshape(n, -1, order="F") for b in free.space.coefficient_bounds())
    np.testing.assert_array_equal(lower[0], model.lowerPositionLimit)
    np.testing.assert_array_equal(upper[0], model.upperPositionLimit)
    assert np.all(np.isinf(lower[1:])) and np.all(np.isinf(upper[1:]))
    home = DesignProblem(tiny_spec(JOINT_SPACE, excitation={**JOINT_SPACE["excitation"], "center": "home"}))
    lower, upper = (b.reshape(n, -1, order="F") for b in home.space.coefficient_bounds())
    np.testing.assert_array_equal(lower[0], PANDA_HOME)
    np.testing.assert_array_equal(upper[0], PANDA_HOME)

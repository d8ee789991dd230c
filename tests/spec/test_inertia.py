"""The one inertia check, against closed forms: a uniform box is a body, a rod at its limit too,
and a tensor that breaks the triangle inequality is refused by the spec and the simulator alike."""

from __future__ import annotations

import numpy as np
import pytest

from oed.errors import SimulationError, SpecError
from oed.simulate.measurements import GroundTruth
from oed.spec import parse_spec
from oed.spec.inertia import inertia_matrix, physical_inertia_problem

TASK = {"name": "t", "phase": "com", "criterion": "E", "duration": 2.0,
        "excitation": {"kind": "segments", "segments": 4, "omega_max": 1.0}}


def _box(m, a, b, c):
    return np.diag([m * (b**2 + c**2) / 12, m * (a**2 + c**2) / 12, m * (a**2 + b**2) / 12])


def test_a_uniform_box_and_a_thin_rod_are_bodies_and_beyond_the_rod_is_not():
    assert physical_inertia_problem(_box(1.0, 0.3, 0.1, 0.05)) is None
    rod = np.diag([1.0, 1.0, 0.0]) * 1e-3 + np.diag([0, 0, 1e-9])  # I_zz tiny, I_xx = I_yy: I_xx ≤ I_yy + I_zz
    assert physical_inertia_problem(rod) is None
    assert "triangle inequality" in physical_inertia_problem(np.diag([1e-3, 1e-3, 2.5e-3]))
    assert "triangle inequality" in physical_inertia_problem(np.diag([1e-3, -1e-4, 1e-3]))


def test_shapes_the_check_takes_and_refuses():
    np.testing.assert_array_equal(inertia_matrix([1, 2, 3]), np.diag([1.0, 2.0, 3.0]))
    assert inertia_matrix([[1, 0.1, 0], [0, 1, 0], [0, 0, 1]]) is None  # not symmetric
    assert inertia_matrix([1, 2]) is None and inertia_matrix("heavy") is None
    assert inertia_matrix([1, np.nan, 1]) is None


@pytest.mark.parametrize("inertia", [[1e-3, 1e-3, 2.5e-3], [1e-3, -1e-4, 1e-3]])
def test_the_spec_and_the_simulator_refuse_the_same_tensors(inertia):
    with pytest.raises(SpecError, match="expected a physical inertia") as spec_error:
        parse_spec({**TASK, "object": {"mass": 1.0, "com": [0, 0, 0], "inertia": inertia}})
    with pytest.raises(SimulationError, match="expected a physical inertia") as sim_error:
        GroundTruth(1.0, (0.0, 0.0, 0.0), tuple(inertia))
    assert spec_error.value.key == "object.inertia"
    assert str(sim_error.value).split("moments")[1] == str(spec_error.value).split("moments")[1]

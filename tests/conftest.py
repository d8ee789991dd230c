"""Shared fixtures of the oed tests."""

from __future__ import annotations

import os

# As the command line does (oed.cli.main): one BLAS thread for Ipopt's small dense blocks.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# The suite builds dozens of problem structures, each compiled once for a few solves: the virtual
# machine is faster there. tests/design/test_compiled.py compiles and compares both.
os.environ.setdefault("OED_COMPILE", "0")

import numpy as np
import pytest
from support import OBJECT_COM, OBJECT_INERTIA_COM, OBJECT_MASS, random_states

from oed.model.robot import RobotModel, load_model
from oed.model.wrench import parameters_from_physical


@pytest.fixture(scope="session")
def object_parameters() -> np.ndarray:
    return parameters_from_physical(OBJECT_MASS, OBJECT_COM, OBJECT_INERTIA_COM)


@pytest.fixture(scope="session")
def bare_model():
    return load_model()


@pytest.fixture(scope="session")
def robot(bare_model, object_parameters) -> RobotModel:
    """The Panda with the nominal object held in ``panda_hand_tcp``."""
    return RobotModel(bare_model, object_parameters=object_parameters)


@pytest.fixture(scope="session")
def empty_robot(bare_model) -> RobotModel:
    """The Panda with no object."""
    return RobotModel(bare_model)


def pytest_collection_modifyitems(config, items):
    """The tests that solve NLPs (marker ``slow``) first, in their order, then the others: with
    one worker per core, the long tests start early and the short ones fill the gaps, rather than
    a long test starting last and running alone (the suite's wall time is bound by its tail)."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


@pytest.fixture(scope="session")
def states(bare_model):
    """25 random (q, dq, ddq) of the Panda (seeded)."""
    return random_states(bare_model, n=25, seed=7)



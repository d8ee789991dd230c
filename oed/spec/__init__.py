"""Problem specifications: YAML → frozen, validated dataclasses, and the spec's vocabulary.

``types`` holds the dataclasses, ``shapes`` the solids, ``parse`` reads YAML into them (with
``section``), ``dump`` writes them back, ``enums`` names the choices. Imports no CasADi,
Pinocchio or coal, so anything that only reads a spec stays light.
"""

from oed.spec.dump import spec_to_dict
from oed.spec.enums import Criterion, Phase, QuadratureRule, RetimeMode
from oed.spec.parse import PANDA_TORQUE_RATE_LIMIT, load_spec, parse_spec
from oed.spec.shapes import SHAPE_KINDS, SHAPE_SIZES, Shape, rpy_matrix
from oed.spec.types import (
    CollisionSpec,
    ExcitationSpec,
    LimitsSpec,
    MultistartSpec,
    NoiseSpec,
    ObjectSpec,
    QuadratureSpec,
    RobotSpec,
    SolverSpec,
    Spec,
)

__all__ = [
    "PANDA_TORQUE_RATE_LIMIT", "SHAPE_KINDS", "SHAPE_SIZES", "CollisionSpec", "Criterion", "ExcitationSpec",
    "LimitsSpec", "MultistartSpec", "NoiseSpec", "ObjectSpec", "Phase", "QuadratureRule", "QuadratureSpec",
    "RetimeMode", "RobotSpec", "Shape", "SolverSpec", "Spec", "load_spec", "parse_spec", "rpy_matrix",
    "spec_to_dict",
]

"""Problem specifications: YAML → frozen, validated dataclasses, and the spec's vocabulary.

Imports no CasADi, Pinocchio or coal, so anything that only reads a spec stays light.
"""

from oed.spec.enums import Criterion, Phase, QuadratureRule, RetimeMode
from oed.spec.parse import (
    PANDA_TORQUE_RATE_LIMIT,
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
    load_spec,
    parse_spec,
    spec_to_dict,
)
from oed.spec.shapes import SHAPE_KINDS, SHAPE_SIZES, Shape, rpy_matrix

__all__ = [
    "PANDA_TORQUE_RATE_LIMIT", "SHAPE_KINDS", "SHAPE_SIZES", "CollisionSpec", "Criterion", "ExcitationSpec",
    "LimitsSpec", "MultistartSpec", "NoiseSpec", "ObjectSpec", "Phase", "QuadratureRule", "QuadratureSpec",
    "RetimeMode", "RobotSpec", "Shape", "SolverSpec", "Spec", "load_spec", "parse_spec", "rpy_matrix",
    "spec_to_dict",
]

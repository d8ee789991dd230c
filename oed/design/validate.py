"""The validation of a spec that needs the design's models, in one place.

The spec layer checks everything it can on its own when it is parsed (:mod:`oed.spec`). What
needs a model lives here, called when a design problem is built: :func:`validate_spec` against
the effect models, :func:`validate_against_robot` against the robot model. Every error is still
a :class:`~oed.errors.SpecError` naming the file and the key.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from oed.design.nuisance import NUISANCE_EFFECTS
from oed.errors import SpecError
from oed.model.effects import EFFECTS
from oed.model.robot import closest_frames
from oed.spec import Spec


def validate_spec(spec: Spec) -> Spec:
    """``spec`` checked against the effect models, with its nuisance effects in the one fixed
    order of the design's columns (:data:`~oed.design.nuisance.NUISANCE_EFFECTS`)."""
    for name in spec.nuisance:
        if name not in NUISANCE_EFFECTS:
            hint = f" ({EFFECTS[name].not_marginalised})" if name in EFFECTS else ""
            raise SpecError(spec.source, "nuisance", f"unknown effect {name!r}{hint}; expected some of "
                            f"{', '.join(NUISANCE_EFFECTS)}")
    ordered = tuple(name for name in NUISANCE_EFFECTS if name in spec.nuisance)
    return spec if ordered == spec.nuisance else dataclasses.replace(spec, nuisance=ordered)


def validate_against_robot(spec: Spec, model) -> None:
    """``robot.sensor_frame`` is a frame of the (reduced) Pinocchio ``model``, and ``robot.home`` and
    ``robot.approach_from`` have one angle per joint, each inside its range."""
    rs = spec.robot
    if not model.existFrame(rs.sensor_frame):
        raise SpecError(spec.source, "robot.sensor_frame", f"the {rs.model} model has no frame named "
                        f"{rs.sensor_frame!r}{closest_frames(model, rs.sensor_frame)}")
    lower, upper = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    for key, value in (("home", rs.home), ("approach_from", rs.approach_from)):
        if value is None:
            continue
        angles = np.asarray(value, dtype=float)
        if angles.size != model.nq:
            raise SpecError(spec.source, f"robot.{key}",
                            f"expected {model.nq} joint angles (rad), got {angles.size}")
        outside = np.flatnonzero((angles < lower) | (angles > upper))
        if outside.size:
            j = int(outside[0])
            name = model.names[j + 1]  # joint 0 is the universe
            raise SpecError(spec.source, f"robot.{key}", f"{name} = {angles[j]:.4g} rad is outside its "
                            f"range [{lower[j]:.4g}, {upper[j]:.4g}] rad")

"""The one validation step of a spec that needs the design's models.

The spec layer checks everything it can on its own when it is parsed (:mod:`oed.spec`). What
needs a model lives here and is called once, when a design problem is built: every error is
still a :class:`~oed.errors.SpecError` naming the file and the key.
"""

from __future__ import annotations

import dataclasses

from oed.design.nuisance import NUISANCE_EFFECTS
from oed.errors import SpecError
from oed.spec import Spec


def validate_spec(spec: Spec) -> Spec:
    """``spec`` checked against the effect models, with its nuisance effects in the one fixed
    order of the design's columns (:data:`~oed.design.nuisance.NUISANCE_EFFECTS`)."""
    for name in spec.nuisance:
        if name not in NUISANCE_EFFECTS:
            hint = (" (a flexible mode is not linear in a parameter the design can marginalise)"
                    if name == "flexible" else "")
            raise SpecError(spec.source, "nuisance", f"unknown effect {name!r}{hint}; expected some of "
                            f"{', '.join(NUISANCE_EFFECTS)}")
    ordered = tuple(name for name in NUISANCE_EFFECTS if name in spec.nuisance)
    return spec if ordered == spec.nuisance else dataclasses.replace(spec, nuisance=ordered)

"""The sensor effects: one module per effect, one registry.

Each effect is one class (:class:`~oed.model.effects.base.Effect`) that owns its name, parameter
names and units, physical cause, its transform of the wrench and screening columns (for
``oed diagnose``), and its design columns (for a design that marginalises it). The estimator
(:mod:`oed.identify`), the design (:mod:`oed.design.nuisance`), the spec's validation and the
command line all read this registry. To add an effect: write its module here, add it to
:data:`CHAIN` at its place in the physical chain, and give the simulator its injected twin
(:mod:`oed.simulate.injected`, kept independent: it is the test oracle).
"""

from __future__ import annotations

import numpy as np

from oed.model.effects.base import Context, Effect, output_rows
from oed.model.effects.bias import Bias
from oed.model.effects.delay import Delay
from oed.model.effects.drift import Drift
from oed.model.effects.flexible import Flexible
from oed.model.effects.misalignment import Misalignment
from oed.model.effects.scale import GAIN_PRIOR_STD, MAX_LOG_GAIN, Scale, scale_gauge

#: Every effect, in the physical order from the object to the logged number: the transforms act on
#: the rigid wrench first to last, then the additive effects are added.
CHAIN: tuple[Effect, ...] = (Flexible(), Delay(), Misalignment(), Scale(), Bias(), Drift())

#: The effects by name, in the order the loop tries them and reports them (and a design's
#: nuisance columns follow): the additive ones, then the transforms, the mode (the costliest
#: to fit) last.
EFFECTS: dict[str, Effect] = {e.name: e for e in sorted(
    CHAIN, key=lambda e: (not e.linear, isinstance(e, Flexible), CHAIN.index(e)))}
#: The order in which transforms act on the rigid wrench (object → logged number).
TRANSFORM_ORDER = tuple(e.name for e in CHAIN if not e.linear)
#: The additive effects, in the order of their columns.
ADDITIVE_ORDER = tuple(e.name for e in CHAIN if e.linear)
#: The effects a design can marginalise, in the order of their columns.
MARGINALISABLE = tuple(name for name, e in EFFECTS.items() if e.marginalisable)

__all__ = ["ADDITIVE_ORDER", "CHAIN", "EFFECTS", "GAIN_PRIOR_STD", "MARGINALISABLE", "MAX_LOG_GAIN",
           "TRANSFORM_ORDER", "Context", "Effect", "apply_transforms", "help_table", "output_rows",
           "parse_effect_names", "scale_gauge"]


def parse_effect_names(text: str) -> tuple[str, ...]:
    """``"bias,delay"`` → ("bias", "delay"); ``"none"`` → (); ``"all"`` → every effect.

    Raises ValueError naming an unknown effect, an empty name (``"bias,,delay"``) or one given twice.
    """
    text = text.strip()
    if text == "none":
        return ()
    if text == "all":
        return tuple(EFFECTS)
    expected = f"expected a comma-separated list of {', '.join(EFFECTS)}, or none, or all"
    names = tuple(n.strip() for n in text.split(","))
    if not any(names) or "" in names:
        raise ValueError(f"an empty effect name in {text!r}; {expected}")
    unknown = [n for n in names if n not in EFFECTS]
    if unknown:
        raise ValueError(f"unknown effect {unknown[0]!r}; {expected}")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"effect {repeated[0]!r} given twice in {text!r}; {expected}")
    return names


def apply_transforms(x: np.ndarray, theta: dict[str, np.ndarray], ctx: Context) -> np.ndarray:
    """Pass wrench signals x (M, 6, ...) through the transforms in ``theta`` (name → θ), in order."""
    for name in TRANSFORM_ORDER:
        if name in theta:
            x = EFFECTS[name].transform(theta[name], x, ctx)
    return x


def help_table() -> str:
    """The effects for ``--help``: each one's name, physical cause and parameters with units."""
    return "\n".join(e.help_line() for e in EFFECTS.values())

"""What every sensor effect is: one record that owns its name, parameters and units, physical
cause, its transform of the wrench (for estimation), and its columns in a design.

The rigid model predicts the wrench ``p(t) = Y(t) π`` (:mod:`oed.model.wrench`). A real sensor
logs that wrench after a chain of effects, applied in the physical order from the object to the
logged number (:data:`oed.model.effects.CHAIN`)::

    logged(t) = S · blockdiag(Rᵀ, Rᵀ) · [H ∗ p](t − d) + b + ḃ (t − t₀)
                scale  misalignment      flexible  delay   bias  drift

Every effect is linear in the wrench it acts on, so the logged wrench stays linear in π for fixed
effect parameters: ``logged = Ỹ(θ) π + b + ḃ (t − t₀)`` with ``Ỹ`` the regressor passed through
the chain. *Additive* effects (bias, drift) have constant columns and linear parameters; the
others are *transforms* with parameters θ that enter nonlinearly, fitted by Gauss–Newton
(:mod:`oed.identify.estimate`). A transform's *screening columns* are the first-order change of
the logged wrench about "no effect", how the loop tests a candidate linearly before fitting it.

An effect a design can marginalise also gives its *design columns*: ``H_n`` at one node, the
derivative of the measured wrench with respect to its design parameters ν at ν = 0, built from
CasADi expressions or numbers alike (:mod:`oed.design.nuisance`).

Estimation (numeric, NumPy) and design columns (CasADi expressions of given symbols) are the two
faces of one physical model; neither creates symbols.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from oed.spec.enums import Phase


@dataclass(frozen=True)
class Context:
    """What effects need to know about the grid: times (M,) s, rate Hz, t₀ s (log start)."""

    t: np.ndarray
    rate: float
    t0: float


def output_rows(phase: Phase) -> slice:
    """The wrench rows a phase measures: forces (com), torques (inertia) or both (full)."""
    return {Phase.COM: slice(0, 3), Phase.INERTIA: slice(3, 6), Phase.FULL: slice(0, 6)}[phase]


class Effect:
    """One augmentation of the measurement model (see the module doc).

    Class attributes:
        name: its name in the contract and on the command line.
        size: number of parameters θ (estimation).
        linear: True for additive columns with linear parameters.
        units: the contract's parameter names with their units, for help and docs.
        cause: what it stands for physically, one line (``oed diagnose --help``).
        needs_rates: its design columns read the wrench's time derivative.
        needs_wrench: its design columns are made of the nominal wrench (so of gravity too).
        not_marginalised: why a design cannot marginalise it ('' when it can).
    """

    name: ClassVar[str] = ""
    size: ClassVar[int] = 0
    linear: ClassVar[bool] = False
    units: ClassVar[tuple[tuple[str, str], ...]] = ()
    cause: ClassVar[str] = ""
    needs_rates: ClassVar[bool] = False
    needs_wrench: ClassVar[bool] = False
    not_marginalised: ClassVar[str] = ""

    # --- estimation (numeric) ---------------------------------------------------------------

    def parameters(self, theta: np.ndarray) -> dict:
        """θ in the contract's names and SI units."""
        raise NotImplementedError

    def columns(self, ctx: Context) -> np.ndarray:
        """Linear effects: additive columns (M, 6, size) with logged += columns @ θ."""
        raise NotImplementedError

    def transform(self, theta: np.ndarray, x: np.ndarray, ctx: Context) -> np.ndarray:
        """Transforms: the logged version of wrench signals x (M, 6, ...)."""
        raise NotImplementedError

    def screening_columns(self, prediction: np.ndarray, ctx: Context) -> np.ndarray:
        """Transforms: first-order change (M, 6, k) of the logged wrench about no effect."""
        raise NotImplementedError

    def from_screening(self, coefficients: np.ndarray) -> np.ndarray:
        """Transforms: θ from the least-squares coefficients of :meth:`screening_columns`."""
        raise NotImplementedError

    def perturbation(self, ctx: Context) -> np.ndarray:
        """Transforms: step (size,) of the central differences that give the sensitivities."""
        raise NotImplementedError

    def perturbation_for(self, theta: np.ndarray, ctx: Context) -> np.ndarray:
        """Steps (len θ,) of the central differences at θ (an effect whose θ length varies, such
        as several modes, overrides it)."""
        return self.perturbation(ctx)

    def free_columns(self, theta: np.ndarray, ctx: Context) -> np.ndarray | None:
        """Transforms with a state: columns (M, 6, k) of their free response from unknown initial
        states, fitted as linear parameters; None for a transform without a state."""
        return None

    def prior_std(self) -> float | None:
        """Transforms: the standard deviation of a weak Gaussian prior on θ about 0, or None."""
        return None

    def starts(self, coefficients: np.ndarray, ctx: Context) -> list[np.ndarray]:
        """Transforms: starting θ for the joint fit; the best of them (lowest loss) is refined."""
        return [self.from_screening(coefficients)]

    # --- design (expressions) ---------------------------------------------------------------

    @property
    def marginalisable(self) -> bool:
        return not self.not_marginalised

    def design_size(self, phase: Phase) -> int:
        """Number of design parameters ν in a design of ``phase``."""
        raise NotImplementedError(f"{self.name}: {self.not_marginalised}")

    def design_columns(self, phase: Phase, wrench, wrench_rate, t):
        """``H_n`` (n_out, design_size) at one node: ∂(measured wrench rows)/∂ν at ν = 0.

        Args:
            wrench: the nominal rigid wrench's rows of the phase (n_out,) N, N·m.
            wrench_rate: their time derivative (n_out,) per s.
            t: the node's time, s from the trajectory's start.
        """
        raise NotImplementedError(f"{self.name}: {self.not_marginalised}")

    def help_line(self) -> str:
        """``name  cause  parameters [units]`` for ``--help``."""
        params = ", ".join(f"{p} [{u}]" for p, u in self.units)
        return f"  {self.name:13s} {self.cause}\n  {'':13s}   {params}"

"""Nuisance parameters in the design: the sensor effects' columns of the information matrix.

When the sensor has an effect (:mod:`oed.model.effects`), its parameters ν are estimated together
with the object's θ, and they compete for the same information: a constant bias looks like
a constant gravity term, a slow motion hides a delay. With ``y = H_o θ + H_n ν + noise`` the
information matrix of (ν, θ) per unit time is ``G = ∫ [H_n H_o]ᵀ R⁻¹ [H_n H_o] dt``, and the
precision that is left for θ once ν is unknown is the Schur complement

    G_oo − G_on G_nn⁻¹ G_no      (= the inverse of the θ block of G⁻¹).

The columns ``H_n`` at one node, for the outputs of the phase (forces, torques or both):

* ``bias``: I, one parameter per output (N or N·m);
* ``drift``: t I (N/s or N·m/s), t the time since the trajectory's start;
* ``delay``: −ẇ, the nominal wrench's time derivative (one parameter, s): logged(t) = w(t − d)
  ≈ w − d ẇ;
* ``misalignment``: S(f) and S(τ), the rotated wrench's first-order change (rad): Rᵀ w ≈
  w + S(w) φ;
* ``scale``: diag(w), the per-axis log gains (in the full phase with the force gains' geometric
  mean at 1, see :func:`oed.model.effects.scale.scale_gauge`).

The effects that enter nonlinearly (delay, misalignment, scale) are linearised about no
effect. About a prior value instead, the information is the same to first order: a delay
shifts the whole trajectory in time (the integral changes only at its ends), a rotation of
the sensor axes leaves ``Hᵀ R⁻¹ H`` unchanged when the noise is isotropic within forces and
within torques (as the spec's is), and gains near one change the columns by their deviation.
The nominal wrench w is the rigid-body prediction ``Y(ω, ω̇, a − g) π`` of the nominal object.
Symbolic construction only.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from oed.model import wrench
from oed.model.effects import EFFECTS, MARGINALISABLE, output_rows
from oed.model.gramian import output_matrix, vech
from oed.spec.enums import Phase

#: The effects a design can marginalise, in the order of their columns (the registry's).
NUISANCE_EFFECTS = MARGINALISABLE


def needs_wrench(names: tuple[str, ...]) -> bool:
    """Whether any of ``names`` has columns made of the nominal wrench (so of gravity too)."""
    return any(EFFECTS[name].needs_wrench for name in names)


def nuisance_size(name: str, phase: Phase) -> int:
    """Number of parameters of effect ``name`` in a design of ``phase``."""
    return EFFECTS[name].design_size(phase)


def nuisance_parameter_names(names: tuple[str, ...], phase: Phase) -> list[str]:
    """``bias[0]``, … for each nuisance parameter, in column order."""
    return [f"{name}[{k}]" for name in names for k in range(nuisance_size(name, phase))]


def nuisance_columns(names: tuple[str, ...], phase: Phase, nominal_wrench, wrench_rate, t):
    """``H_n`` (n_out, n_ν): the design columns of ``names`` (in that order) at one node
    (:meth:`oed.model.effects.base.Effect.design_columns`).

    Args:
        nominal_wrench: w (6,) N, N·m, the rigid-body prediction of the nominal object.
        wrench_rate: ẇ (6,) per s (only read by effects that need it, e.g. ``delay``).
        t: s, the node's time (only read by effects that need it, e.g. ``drift``).
    """
    rows = output_rows(phase)
    return ca.horzcat(*[EFFECTS[name].design_columns(phase, nominal_wrench[rows], wrench_rate[rows], t)
                        for name in names])


@dataclass(frozen=True)
class AugmentedInformation:
    """``(ω, ω̇, ω̈, a − g, d(a − g)/dt, t) ↦ vech(H̃ᵀ R⁻¹ H̃)`` at one node, ``H̃ = [H_n, H_o]``.

    The nuisance parameters come first, so that the Cholesky factor of the full matrix holds
    the Schur complement of the object block in its last diagonal block (:mod:`oed.design.objective`).
    Vectors in sensor axes; ``d(a − g)/dt`` is the body-frame derivative of the specific
    force's coordinates.
    """

    phase: Phase
    names: tuple[str, ...]
    n_nuisance: int
    function: ca.Function

    @property
    def n_object(self) -> int:
        return self.phase.n_parameters

    @property
    def n_total(self) -> int:
        return self.n_nuisance + self.n_object

    @property
    def needs_rates(self) -> bool:
        return any(EFFECTS[name].needs_rates for name in self.names)

    @classmethod
    def build(cls, phase: Phase, whitening: np.ndarray, mass: float, nominal_parameters: np.ndarray,
              names: tuple[str, ...], scales: np.ndarray | None = None) -> AugmentedInformation:
        """``scales``: the object parameters' magnitudes, as in :meth:`InformationTerm.build`."""
        w, dw, ddw, s, ds = (ca.SX.sym(n, 3) for n in ("omega", "domega", "ddomega", "sf", "dsf"))
        t = ca.SX.sym("t")
        zero = ca.DM.zeros(3)
        H_object = output_matrix(phase, w, dw, s, zero, mass)
        if scales is not None:
            H_object = H_object @ ca.diag(ca.DM(np.asarray(scales, dtype=float)))
        nominal = wrench.body_regressor(w, dw, s, zero) @ ca.DM(nominal_parameters)
        rate = ca.jtimes(nominal, ca.vertcat(w, dw, s), ca.vertcat(dw, ddw, ds))
        H = ca.horzcat(nuisance_columns(names, phase, nominal, rate, t), H_object)
        info = H.T @ ca.diag(ca.DM(whitening)) @ H
        fn = ca.Function("augmented_information", [w, dw, ddw, s, ds, t], [vech(info)],
                         ["omega", "domega", "ddomega", "specific_force", "specific_force_rate", "t"],
                         ["vech"])
        n_nuisance = sum(nuisance_size(name, phase) for name in names)
        return cls(phase, tuple(names), n_nuisance, fn)

    def gramian(self, omega, domega, ddomega, specific_force, specific_force_rate, t, weights):
        """G̃ (n_total, n_total) from node samples (3, N) each, times t (N,) s and weights (N,) s."""
        from oed.model.gramian import unvech

        terms = self.function.map(len(weights))(omega, domega, ddomega, specific_force, specific_force_rate,
                                                ca.DM(np.asarray(t, dtype=float)).T)
        return unvech(terms @ ca.DM(weights), self.n_total)


def marginal(G: np.ndarray, n_nuisance: int) -> np.ndarray:
    """The Schur complement ``G_oo − G_on G_nn⁻¹ G_no`` (n_o, n_o) of G (nuisance first).

    Uses the pseudo-inverse of G_nn, so a nuisance direction the motion does not see costs
    the object nothing (it is not estimable, nor does it take information from θ).
    """
    G = 0.5 * (np.asarray(G, dtype=float) + np.asarray(G, dtype=float).T)
    if n_nuisance == 0:
        return G
    nn, no, oo = G[:n_nuisance, :n_nuisance], G[:n_nuisance, n_nuisance:], G[n_nuisance:, n_nuisance:]
    return oo - no.T @ np.linalg.pinv(nn, rcond=1e-12, hermitian=True) @ no

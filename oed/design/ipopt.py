"""The design NLP handed to Ipopt: its layout, its options, cold and warm runs.

The NLP's decision vector is ``w = [x, z, v]`` (the trajectory's coefficients, the lifted
node states, the criterion's slack variables) and its constraints ``g = [vech(G/s − matrix(v)),
slack rows, z − B x, limit rows]``, with the Gramian scale s as the NLP's parameter.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from oed.spec import SolverSpec

#: Ipopt's warm start from a previous solution: a small barrier and small pushes off the bounds.
WARM_START_OPTIONS = {"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-5,
                      "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6}


@dataclass(frozen=True)
class Layout:
    """Sizes of the parts of the NLP's variables and of its equality constraints."""

    n_x: int  # trajectory coefficients
    n_z: int  # lifted node states (0 in task space)
    n_slack: int  # criterion slack variables
    n_residual: int  # vech(G/s − matrix(v)) and the slack rows: equalities

    @property
    def x(self) -> slice:
        return slice(0, self.n_x)

    @property
    def z(self) -> slice:
        return slice(self.n_x, self.n_x + self.n_z)

    @property
    def slack(self) -> slice:
        return slice(self.n_x + self.n_z, self.n_x + self.n_z + self.n_slack)

    @property
    def n_w(self) -> int:
        return self.n_x + self.n_z + self.n_slack

    @property
    def n_equalities(self) -> int:
        """The rows with zero bounds: the criterion residual, the slack rows and the lift."""
        return self.n_residual + self.n_z


def ipopt_options(solver: SolverSpec, barrier: str, expand: bool) -> dict:
    """CasADi/Ipopt options of a spec's ``solver`` section; ``barrier`` resolves ``auto``."""
    options = {
        "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
        "ipopt.max_iter": solver.max_iter, "ipopt.tol": solver.tol,
        "ipopt.max_cpu_time": solver.max_cpu_time,
        "ipopt.hessian_approximation": solver.hessian,
    }
    strategy = solver.barrier if solver.barrier != "auto" else barrier
    options["ipopt.mu_strategy"] = strategy
    if strategy == "monotone":
        options["ipopt.mu_init"] = solver.mu_init
    if expand:
        options["expand"] = True
    return options


class Ipopt:
    """An Ipopt solver of one NLP, with a warm-start twin built on first use."""

    def __init__(self, nlp: dict, options: dict, name: str = "oed_design") -> None:
        self.nlp, self.options, self.name = nlp, options, name
        self.solver = ca.nlpsol(name, "ipopt", nlp, options)
        self._warm: ca.Function | None = None

    def with_options(self, **extra) -> Ipopt:
        """The same NLP with some options added or changed (for example an iteration callback)."""
        return Ipopt(self.nlp, {**self.options, **extra}, self.name)

    @property
    def warm_solver(self) -> ca.Function:
        """The same NLP with Ipopt's warm start from primal and dual values."""
        if self._warm is None:
            options = {**self.options, **WARM_START_OPTIONS}
            self._warm = ca.nlpsol(f"{self.name}_warm", "ipopt", self.nlp, options)
        return self._warm

    def run(self, w0: np.ndarray, bounds: dict, previous: dict | None = None):
        """One run from ``w0`` (cold) or from a previous solution's primal and dual values
        (warm): (solution, Ipopt's stats, wall time s). ``bounds``: p, lbx, ubx, lbg, ubg."""
        started = time.perf_counter()
        if previous is None:
            solver = self.solver
            solution = solver(x0=w0, **bounds)
        else:
            solver = self.warm_solver
            solution = solver(x0=previous["x"], lam_x0=previous["lam_x"], lam_g0=previous["lam_g"], **bounds)
        return solution, solver.stats(), time.perf_counter() - started

"""The design NLP handed to Ipopt: its options, cold and warm runs.

Where each block of the NLP's variables and constraints sits is :class:`oed.design.layout.Layout`'s;
the NLP's parameter is the Gramian scale s (and the nuisance scales).
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from oed.spec import SolverSpec

#: Ipopt's warm start from a previous solution: a small barrier and small pushes off the bounds.
WARM_START_OPTIONS = {"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-5,
                      "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6}


def ipopt_options(solver: SolverSpec, barrier: str, expand: bool) -> dict:
    """CasADi/Ipopt options of a spec's ``solver`` section; ``barrier`` resolves ``auto``."""
    options = {
        "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
        # A NaN at a trial point of the line search is Ipopt's to handle (it shortens the step);
        # CasADi's warning for each such evaluation would only alarm (the result is still checked).
        "show_eval_warnings": False,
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

    def build_warm(self) -> ca.Function:
        """Build the warm-start twin now (it is otherwise built on first use)."""
        return self.warm_solver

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

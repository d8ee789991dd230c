"""Ipopt's options from a spec's solver section, and the warm-start twin."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from oed.design.ipopt import WARM_START_OPTIONS, Ipopt, ipopt_options
from oed.spec.types import SolverSpec


@pytest.mark.parametrize(("barrier", "resolved", "mu_init"), [
    ("auto", "monotone", 0.05), ("auto", "adaptive", None), ("monotone", "monotone", 0.05),
    ("adaptive", "adaptive", None)])
def test_the_barrier_the_spec_asks_for_or_auto_resolves_and_its_initial_value(barrier, resolved, mu_init):
    """``auto`` takes the space's barrier; the monotone update, asked for or resolved, starts at
    the spec's mu_init; every other field is the spec's."""
    solver = SolverSpec(max_iter=17, tol=1e-5, hessian="limited-memory", max_cpu_time=9.0, barrier=barrier,
                        mu_init=0.05)
    space_barrier = resolved if barrier == "auto" else ("adaptive" if resolved == "monotone" else "monotone")
    options = ipopt_options(solver, space_barrier, expand=False)
    assert options["ipopt.mu_strategy"] == resolved
    assert options.get("ipopt.mu_init") == mu_init
    assert (options["ipopt.max_iter"], options["ipopt.tol"], options["ipopt.max_cpu_time"]) == (17, 1e-5, 9.0)
    assert options["ipopt.hessian_approximation"] == "limited-memory"
    assert "expand" not in options and ipopt_options(solver, space_barrier, expand=True)["expand"] is True


def test_a_warm_run_starts_from_the_previous_solution():
    """min (x − 2)² s.t. x ≥ 1: cold and warm runs agree; the warm twin has the warm-start options."""
    x = ca.MX.sym("x")
    solver = Ipopt({"x": x, "f": (x - 2) ** 2, "g": x}, ipopt_options(SolverSpec(), "adaptive", expand=False))
    bounds = {"lbx": -np.inf, "ubx": np.inf, "lbg": 1.0, "ubg": np.inf}
    cold, stats, seconds = solver.run(np.array([5.0]), bounds)
    assert stats["success"] and seconds >= 0
    warm, _, _ = solver.run(np.array([5.0]), bounds, previous=cold)
    assert float(cold["x"]) == pytest.approx(2.0, abs=1e-6) and float(warm["x"]) == pytest.approx(2.0, abs=1e-6)
    assert WARM_START_OPTIONS["ipopt.warm_start_init_point"] == "yes"
    assert solver.with_options(**{"ipopt.max_iter": 3}).options["ipopt.max_iter"] == 3

"""The optimal-excitation design problem: one NLP per spec, solvable from many starts.

For the E criterion (the seed paper's) the problem ``max λ_min(G(x))`` is
written as the epigraph ``max t  s.t.  G(x)/s − t I ⪰ 0`` and the matrix
inequality as a smooth equality with a Cholesky slack (:mod:`oed.design.objective`), so
that Ipopt sees a smooth NLP with exact first and second derivatives. ``s`` is a
fixed scale (a parameter of the NLP, computed from the random starts) that brings
G to order one.

The pieces: :mod:`oed.design.joint_space` or :mod:`oed.design.task_space` builds G(x), the limit
rows and their node-wise derivatives; :mod:`oed.design.objective` the slack formulation;
:mod:`oed.design.ipopt` the solver; :mod:`oed.design.starts` the random starts; :mod:`oed.design.refine`
the dense-check refinement. :class:`DesignProblem` composes them once per spec;
:func:`oed.design.multistart.design` runs the multistart.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from oed import interrupt
from oed.design.compiled import compiled_nlp
from oed.design.ipopt import Ipopt, ipopt_options
from oed.design.joint_space import JointSpace
from oed.design.layout import Layout
from oed.design.limits import FEASIBILITY_TOLERANCE, LimitBlock, limit_excess, node_bounds
from oed.design.nuisance import AugmentedInformation, marginal
from oed.design.objective import CriterionSlack, criterion_value
from oed.design.refine import Refined, refine
from oed.design.space import DesignSpace
from oed.design.starts import gramian_scale, random_start, random_starts
from oed.design.task_space import TaskSpace
from oed.design.validate import validate_spec
from oed.model import wrench
from oed.model.gramian import (
    InformationTerm,
    criteria,
    noise_whitening,
    quadrature,
    spec_parameter_scales,
    vech,
)
from oed.spec import Spec

__all__ = ["FEASIBILITY_TOLERANCE", "DesignProblem", "DesignResult", "LimitBlock", "StartResult",
           "random_starts"]

log = logging.getLogger("oed")


@dataclass(frozen=True)
class StartResult:
    """One start of the multistart: its initial guess and what Ipopt made of it."""

    index: int
    x_initial: np.ndarray
    x: np.ndarray
    criteria_initial: dict
    criteria: dict
    status: str
    success: bool
    iterations: int
    solve_time_s: float
    node_violation: float  # largest excess over the margined limits at the nodes
    refinements: int = 0  # re-solves with node bounds tightened by the dense check
    # largest excess over a real limit at the output rate, or of the collision proxy under its
    # margin (joint space; see oed.design.refine.Refined)
    dense_violation: float = 0.0
    # With nuisance effects: the criteria of the object block's Schur complement (what is optimised)
    criteria_marginal_initial: dict | None = None
    criteria_marginal: dict | None = None
    # The design criteria of what would be written for this start (its timing decided, on the
    # output samples; see :func:`oed.design.multistart.design`'s ``written``), or None when not judged
    criteria_written: dict | None = None

    @property
    def design_criteria(self) -> dict:
        """The criteria the design optimises: of the Schur complement with nuisance effects."""
        return self.criteria if self.criteria_marginal is None else self.criteria_marginal

    @property
    def design_criteria_initial(self) -> dict:
        marginal_initial = self.criteria_marginal_initial
        return self.criteria_initial if marginal_initial is None else marginal_initial


@dataclass(frozen=True)
class DesignResult:
    """The outcome of a multistart design."""

    spec: Spec
    best: StartResult
    starts: list[StartResult]
    build_time_s: float
    gramian: np.ndarray = field(repr=False)

    @property
    def criterion_value(self) -> float:
        return criterion_value(self.spec.criterion, self.best.design_criteria)


class DesignProblem:
    """The symbolic design problem of a spec, built once, solvable from many starts.

    Attributes:
        space: the :class:`JointSpace` or :class:`TaskSpace` pieces (a :class:`DesignSpace`).
        excitation: the parameterisation; decision vector ``x = vec(C)``, C (n_basis, n_channels).
        robot: the :class:`RobotModel` (joint-space problems) or None (task space).
        nodes, weights: quadrature nodes (N,) s and weights (N,) s.
        limit_blocks: which rows of :meth:`limit_values` hold which limit.
        layout: where each block of the NLP's variables and constraints sits (:class:`Layout`).
        x_lower, x_upper: the bounds of the decision vector (n_x,).
        ipopt: the solver (:class:`oed.design.ipopt.Ipopt`), built on first use.
    """

    def __init__(self, spec: Spec, torque_rate_rows: bool = False) -> None:
        """``torque_rate_rows``: limit the torque rate at the nodes too, not only on the dense
        trajectory (:meth:`solve` builds this twin when a design needs it)."""
        started = time.perf_counter()
        spec = validate_spec(spec)
        self.spec, self.phase = spec, spec.phase
        rule = spec.quadrature
        self.nodes, self.weights = quadrature(rule.rule, rule.nodes, spec.duration, rule.order)
        self.object_parameters = wrench.parameters_from_physical(
            spec.object.mass, spec.object.com, spec.object.inertia)
        whitening = noise_whitening(spec.phase, spec.noise.force, spec.noise.torque)
        # The criterion compares like with like: G of the parameters over their magnitudes
        # (the full phase mixes kg, kg·m and kg·m²; see oed.model.gramian.parameter_scales).
        self.scales = spec_parameter_scales(spec)
        scales = None if np.all(self.scales == 1.0) else self.scales
        self.information = InformationTerm.build(spec.phase, whitening, spec.object.mass, scales)
        self.augmented = None
        if spec.nuisance:
            self.augmented = AugmentedInformation.build(spec.phase, whitening, spec.object.mass,
                                                        self.object_parameters, spec.nuisance, scales)
        self.n_nuisance = 0 if self.augmented is None else self.augmented.n_nuisance
        self.space: DesignSpace
        if spec.task_space:
            self.space = TaskSpace(spec, self.information, self.nodes, self.weights, self.augmented)
        else:
            self.space = JointSpace(spec, self.information, self.nodes, self.weights, self.object_parameters,
                                    self.augmented, torque_rate_rows)
            self.home = self.space.home
        self._torque_rate_twin: DesignProblem | None = None
        space = self.space
        self.robot, self.excitation, self.n_x = space.robot, space.excitation, space.n_x
        self.lift, self.limit_blocks = space.lift, space.limits.blocks
        x, z, G, limit_rows = space.x, space.z, space.G, space.limits.expression
        lifted = ca.Function("lifted", [x, z], [G, limit_rows])
        G_x = lifted(x, self.lift @ x)[0]
        n_n = self.n_nuisance
        # G: the object block (the plain Gramian); G̃: with the nuisance parameters first.
        self.gramian_function = ca.Function("gramian", [x], [G_x[n_n:, n_n:]], ["x"], ["G"])
        self.information_function = ca.Function("information", [x], [G_x], ["x"], ["G_full"])
        self.limit_function = ca.Function("limits", [x], [lifted(x, self.lift @ x)[1]], ["x"], ["g"])
        self.limit_lower, self.limit_upper = space.limits.lower, space.limits.upper
        self.x_lower, self.x_upper = space.coefficient_bounds()
        self._build_solver(G, limit_rows)
        self.build_time_s = time.perf_counter() - started

    def _build_solver(self, G: ca.MX, limit_rows: ca.MX) -> None:
        """The NLP and its solver. Its parameter p is the Gramian scale s, followed, with
        nuisance effects, by a scale d_i per nuisance parameter: Ipopt sees ``D G̃ D / s`` with
        D = diag(d, 1), which leaves the object block's Schur complement at S/s whatever d is
        (d only brings the nuisance block to order one)."""
        n, n_n = self.phase.n_parameters, self.n_nuisance
        space = self.space
        parameter = ca.MX.sym("scale") if n_n == 0 else ca.MX.sym("p", 1 + n_n)
        scale = parameter[0] if n_n else parameter
        self.slack = slack = CriterionSlack(self.spec.criterion, n, n_n)
        entry_factor = None
        if n_n:
            d = ca.vertcat(parameter[1:], ca.DM.ones(n))
            entry_factor = vech(d @ d.T)
            residual_vech = vech(G) * entry_factor / scale - vech(slack.matrix)
        else:
            residual_vech = vech(G / scale - slack.matrix)
        # Limits on lifted node states are simple bounds on z (see node_bounds); the others
        # are constraint rows.
        constraint_blocks = space.limits.constraint_blocks(limit_rows)
        rows = ca.vertcat(*[r for _, r in constraint_blocks]) if constraint_blocks else ca.MX.zeros(0, 1)
        x, z = space.x, space.z
        self.layout = layout = Layout.build(self.n_x, int(z.numel()), slack,
                                            [block for block, _ in constraint_blocks])
        g = layout.constraints(residual_vech, slack.rows, z - self.lift @ x, rows)
        nlp = {"x": layout.variables(x, z, slack.variables), "p": parameter, "f": slack.objective, "g": g}
        options = {**ipopt_options(self.spec.solver, space.barrier, space.expand), **space.solver_options}

        def build() -> Ipopt:
            derivatives = space.derivatives(slack, parameter, g, layout, constraint_blocks,
                                            hessian=self.spec.solver.hessian == "exact",
                                            entry_factor=entry_factor)
            if self.spec.task_space:
                return Ipopt(nlp, {**options, **derivatives})
            # the node-by-node constraints and derivatives dominate a joint-space start: compiled,
            # cached per machine
            compiled_problem, compiled_options = compiled_nlp(nlp, derivatives)
            return Ipopt(compiled_problem, {**options, **compiled_options})

        self._ipopt, self._build_ipopt = None, build

    @property
    def ipopt(self) -> Ipopt:
        """The solver (:class:`oed.design.ipopt.Ipopt`), built when first needed: drawing starts,
        sampling or simulating a problem never assembles its derivatives nor compiles them. Its
        build time is added to :attr:`build_time_s`."""
        if self._ipopt is None:
            started = time.perf_counter()
            self._ipopt = self._build_ipopt()
            self.build_time_s += time.perf_counter() - started
        return self._ipopt

    @ipopt.setter
    def ipopt(self, solver: Ipopt) -> None:
        self._ipopt = solver

    def build_solver(self) -> Ipopt:
        """Build the solver now (it is otherwise built at the first solve): its derivatives, and
        their compilation the first time this problem structure is seen on this machine."""
        return self.ipopt

    @property
    def solver(self) -> ca.Function:
        """Ipopt's CasADi function (cold start)."""
        return self.ipopt.solver

    # --- numerics ---------------------------------------------------------------------------

    def coefficients(self, x: np.ndarray) -> np.ndarray:
        """C (n_basis, n_channels) from the decision vector x (n_x,)."""
        return np.asarray(x, dtype=float).reshape(self.excitation.n_basis, self.excitation.n_channels,
                                                  order="F")

    def gramian(self, x: np.ndarray) -> np.ndarray:
        """G (n, n) at the nodes for decision vector x: the object's (plain) Gramian, of the
        parameters over their magnitudes :attr:`scales` (1 but in the full phase)."""
        return np.asarray(self.gramian_function(x))

    def raw(self, G: np.ndarray) -> np.ndarray:
        """A Gramian of the scaled parameters back in SI units: ``D⁻¹ G D⁻¹``, D = diag(scales)."""
        return np.asarray(G) / np.outer(self.scales, self.scales)

    def full_information(self, x: np.ndarray) -> np.ndarray:
        """G̃ (n_ν + n, n_ν + n) at the nodes: nuisance parameters first, then the object's."""
        return np.asarray(self.information_function(x))

    def marginal_gramian(self, x: np.ndarray) -> np.ndarray:
        """The object block's Schur complement (n, n) at the nodes (G itself without nuisance)."""
        return marginal(self.full_information(x), self.n_nuisance)

    def nlp_parameter(self, x0: np.ndarray, scale: float | np.ndarray) -> float | np.ndarray:
        """The NLP's parameter p for Gramian scale s: s itself, or with nuisance effects
        (s, d) with ``d_i = sqrt(s / G̃_ii(x0))`` (an array p passes through unchanged)."""
        if self.n_nuisance == 0 or np.ndim(scale) > 0:
            return scale
        diagonal = np.diag(self.full_information(x0))[: self.n_nuisance]
        tiny = 1e-12 * max(float(np.max(np.abs(diagonal))), 1e-300)
        return np.r_[scale, np.sqrt(scale / np.maximum(diagonal, tiny))]

    def limit_values(self, x: np.ndarray) -> np.ndarray:
        """The limited quantities at the nodes (the rows of :attr:`limit_blocks`), SI units."""
        return np.asarray(self.limit_function(x)).reshape(-1)

    def node_violation(self, x: np.ndarray) -> float:
        """Largest excess over the margined limits at the nodes (0 when feasible); x in bounds too."""
        values = np.zeros(0) if self.limit_lower.size == 0 else self.limit_values(x)
        return max(limit_excess(values, self.limit_lower, self.limit_upper),
                   limit_excess(np.asarray(x, dtype=float), self.x_lower, self.x_upper))

    def random_start(self, rng: np.random.Generator) -> np.ndarray:
        """A random movement inside the bounds (see :func:`oed.design.starts.random_start`)."""
        return random_start(self, rng)

    def gramian_scale(self, starts: list[np.ndarray]) -> float:
        """A fixed scale s for G: the median of trace(G)/n over the starts."""
        return gramian_scale(self, starts)

    def node_bounds(self, tightening: dict[str, tuple[np.ndarray, np.ndarray]] | None = None):
        """(z_lower, z_upper, row_lower, row_upper), see :func:`oed.design.limits.node_bounds`."""
        return node_bounds(self.limit_blocks, self.layout.n_z, tightening)

    def run_ipopt(self, x0: np.ndarray, scale: float | np.ndarray,
                  tightening: dict[str, tuple[np.ndarray, np.ndarray]] | None = None,
                  previous: dict | None = None):
        """One Ipopt run from x0 (n_x,), or warm-started from a previous solution's primal and
        dual values: (x (n_x,), the solution, Ipopt's stats, wall time s). ``scale``: the
        Gramian scale s, or the NLP's whole parameter (:meth:`nlp_parameter`)."""
        layout = self.layout
        parameter = self.nlp_parameter(x0, scale)
        z_lower, z_upper, row_lower, row_upper = self.node_bounds(tightening)
        lbx = np.r_[self.x_lower, z_lower, self.slack.lower]
        ubx = np.r_[self.x_upper, z_upper, np.full(layout.n_slack, np.inf)]
        equalities = np.zeros(layout.n_equalities)
        bounds = {"p": parameter, "lbx": lbx, "ubx": ubx, "lbg": np.r_[equalities, row_lower],
                  "ubg": np.r_[equalities, row_upper]}
        w0 = None
        if previous is None:
            if self.n_nuisance:
                d = np.r_[parameter[1:], np.ones(self.phase.n_parameters)]
                Gs = self.full_information(x0) * np.outer(d, d) / parameter[0]
                Gs = 0.5 * (Gs + Gs.T)
                criterion_matrix = Gs if self.spec.criterion.value != "E" else marginal(Gs, self.n_nuisance)
                slack0 = self.slack.initial_guess(Gs, np.linalg.eigvalsh(criterion_matrix)[0])
            else:
                Gs = self.gramian(x0) / scale
                slack0 = self.slack.initial_guess(Gs, np.linalg.eigvalsh(0.5 * (Gs + Gs.T))[0])
            w0 = np.r_[x0, np.asarray(self.lift @ x0).reshape(-1), slack0]
        solution, stats, elapsed = self.ipopt.run(w0, bounds, previous)
        interrupt.check()  # Ipopt ends a run on Ctrl-C and returns; stop here instead of going on
        # Ipopt relaxes bounds by ~1e-8; the box bounds on x are exact, so clip onto them.
        x = np.clip(np.asarray(solution["x"]).reshape(-1)[layout.x], self.x_lower, self.x_upper)
        return x, solution, stats, elapsed

    def _needs_torque_rate_rows(self, refined: Refined) -> bool:
        """Whether the refined design exceeds the torque-rate limit on the dense trajectory while
        this problem limits the torque rate there only."""
        if self.spec.task_space or self.spec.limits.torque_rate is None or self.space.torque_rate_rows:
            return False
        return refined.limit_excess.get("torque_rate", 0.0) > 0

    def solve(self, x0: np.ndarray, scale: float, index: int = 0) -> StartResult:
        """Run Ipopt from x0 (n_x,) with Gramian scale ``scale``, refined by the dense check
        in joint space (:func:`oed.design.refine.refine`); when the dense torque rate exceeds its limit,
        re-solved from there with the torque rate limited at the nodes as well."""
        parameter = self.nlp_parameter(x0, scale)
        refined = refine(self, x0, parameter)
        solver = self
        if self._needs_torque_rate_rows(refined):
            # Jerk and torque limits nearly always keep the torque rate far inside its limit, and
            # limiting it at the nodes (third derivatives of Newton–Euler) makes every iteration
            # several times dearer, so its node rows are added only for a design that needs them.
            if self._torque_rate_twin is None:
                self._torque_rate_twin = DesignProblem(self.spec, torque_rate_rows=True)
            solver = self._torque_rate_twin
            again = refine(solver, refined.x, parameter)
            refined = replace(again, iterations=refined.iterations + again.iterations,
                              rounds=refined.rounds + again.rounds,
                              solve_time_s=refined.solve_time_s + again.solve_time_s)
        x, stats = refined.x, refined.stats
        marginal_criteria = {}
        if self.n_nuisance:
            marginal_criteria = {"criteria_marginal_initial": criteria(self.marginal_gramian(x0)),
                                 "criteria_marginal": criteria(self.marginal_gramian(x))}
        return StartResult(
            index=index, x_initial=np.asarray(x0, dtype=float), x=x,
            criteria_initial=criteria(self.gramian(x0)), criteria=criteria(self.gramian(x)),
            status=str(stats.get("return_status", "unknown")), success=bool(stats.get("success", False)),
            iterations=refined.iterations, solve_time_s=refined.solve_time_s,
            node_violation=solver.node_violation(x), refinements=refined.rounds,
            dense_violation=refined.dense_violation, **marginal_criteria)

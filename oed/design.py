"""The optimal-excitation NLP: maximise a criterion of the Gramian under limits.

For the E criterion (the seed paper's) the problem ``max λ_min(G(x))`` is
written as the epigraph ``max t  s.t.  G(x)/s − t I ⪰ 0`` and the matrix
inequality as a smooth equality with a Cholesky slack,
``G(x)/s − t I = L Lᵀ`` (L lower triangular, free), so that Ipopt sees a
smooth NLP with exact first and second derivatives. ``s`` is a fixed scale
(a parameter of the NLP, computed from the random starts) that brings G to
order one. D uses ``G/s = L Lᵀ`` with ``log det = 2 Σ log L_ii``; A uses a
slack ``Z`` with ``(G Z + Z G)/2 = I`` and minimises ``trace Z``.

The graph is built once per problem (:class:`DesignProblem`) and the solver
is called from every start.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import node_maps, wrench
from .criteria import CriterionSlack, criterion_value
from .errors import InfeasibleDesignError, SolverFailureError
from .excitation import AngularVelocitySegments, BSplineJoints, FourierJoints, quaternion_to_rotation
from .gramian import InformationTerm, Phase, criteria, noise_whitening, quadrature, vech
from .refine import relative_excess, tighten
from .robot import PANDA_HOME, RobotModel, load_model
from .sampling import channel_excess, limit_samples, sample
from .spec import Spec

log = logging.getLogger("oed")

#: Largest excess over a margined limit at the nodes that still counts as feasible (SI units);
#: Ipopt relaxes bounds by about 1e-8 relative, far inside the margin.
FEASIBILITY_TOLERANCE = 1e-5


@dataclass(frozen=True)
class LimitBlock:
    """Rows of the node constraints that belong to one limit (for reports)."""

    name: str  # position, velocity, acceleration, jerk, torque, table
    rows: slice  # in :meth:`DesignProblem.limit_values`
    lower: np.ndarray
    upper: np.ndarray
    lifted: np.ndarray | None = None  # indices of z it bounds directly, if it is z itself
    channels: int = 1  # joints (or 1): entry i belongs to channel i % channels
    times: np.ndarray | None = None  # s, the time of each column (entry i is at times[i // channels])

    def tightened(self, shifts: tuple[np.ndarray, np.ndarray] | None) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) moved inwards entry by entry by ``shifts = (up, down)`` ≥ 0, never
        crossing (where they would, both sit at the middle), or as they are."""
        if shifts is None:
            return self.lower, self.upper
        lower, upper = self.lower + shifts[0], self.upper - shifts[1]
        middle = 0.5 * (lower + upper)
        crossed = lower > upper
        return np.where(crossed, middle, lower), np.where(crossed, middle, upper)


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
    dense_violation: float = 0.0  # largest excess over a real limit at the output rate (joint space)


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
        return criterion_value(self.spec.criterion, self.best.criteria)


def _so3_step() -> ca.Function:
    """``R_next = R exp(S(ω dt))`` for the orientation of the task-space problem."""
    R = ca.SX.sym("R", 3, 3)
    phi = ca.SX.sym("phi", 3)
    angle = ca.sqrt(ca.sumsqr(phi) + 1e-30)
    K = wrench.skew(phi)
    step = ca.DM.eye(3) + ca.sin(angle) / angle * K + (1 - ca.cos(angle)) / angle**2 * (K @ K)
    return ca.Function("so3_step", [R, phi], [R @ step])


class DesignProblem:
    """The symbolic design problem of a spec, built once, solvable from many starts.

    Attributes:
        excitation: the parameterisation; decision vector ``x = vec(C)``, C (n_basis, n_channels).
        robot: the :class:`RobotModel` (joint-space problems) or None (task space).
        nodes, weights: quadrature nodes (N,) s and weights (N,) s.
        limit_blocks: which rows of :meth:`limit_values` hold which limit.
    """

    def __init__(self, spec: Spec) -> None:
        started = time.perf_counter()
        self.spec = spec
        self.phase = spec.phase
        q = spec.quadrature
        self.nodes, self.weights = quadrature(q.rule, q.nodes, spec.duration, q.order)
        n_nodes = len(self.nodes)
        self.object_parameters = wrench.parameters_from_physical(
            spec.object.mass, spec.object.com, spec.object.inertia)
        whitening = noise_whitening(spec.phase, spec.noise.force, spec.noise.torque)
        self.information = InformationTerm.build(spec.phase, whitening, spec.object.mass)
        if spec.task_space:
            ex = spec.excitation
            self.robot = None
            self.excitation = AngularVelocitySegments(ex.segments, spec.duration, ex.rest_to_rest)
        else:
            rs = spec.robot
            self.robot = RobotModel(load_model(rs.model, rs.locked_joints), rs.sensor_frame,
                                    self.object_parameters, spec.gravity)
            if spec.excitation.kind == "bspline":
                self.excitation = BSplineJoints(self.robot.nq, spec.excitation.control_points, spec.duration)
            else:
                self.excitation = FourierJoints(self.robot.nq, spec.excitation.harmonics, spec.duration)
            self.home = np.array(rs.home) if rs.home is not None else PANDA_HOME[: self.robot.nq].copy()
        ex = self.excitation
        self.n_x = ex.n_basis * ex.n_channels
        x = ca.MX.sym("x", self.n_x)
        C = ca.reshape(x, ex.n_basis, ex.n_channels)
        basis = [ca.sparsify(ca.DM(ex.basis(self.nodes, d))) for d in range(4 if not spec.task_space else 2)]
        limit_rows: list[ca.MX] = []
        self.limit_blocks: list[LimitBlock] = []

        def add_limit(name: str, expression: ca.MX, lower: np.ndarray, upper: np.ndarray,
                      lifted: np.ndarray | None = None, times: np.ndarray | None = None) -> None:
            start = sum(int(r.numel()) for r in limit_rows)
            flat = ca.vec(expression)
            limit_rows.append(flat)
            count = int(flat.numel())
            self.limit_blocks.append(LimitBlock(
                name, slice(start, start + count),
                np.broadcast_to(lower, expression.shape).reshape(-1, order="F").copy(),
                np.broadcast_to(upper, expression.shape).reshape(-1, order="F").copy(), lifted,
                int(expression.shape[0]), self.nodes if times is None else times))

        if spec.task_space:
            omega = (basis[0] @ C).T
            domega = (basis[1] @ C).T
            acc = ca.DM.zeros(3, n_nodes)
            gravity = self._task_space_gravity(C) if spec.phase is Phase.FULL else ca.DM.zeros(3, n_nodes)
            z = ca.MX.sym("z", 0)
            self.lift = ca.DM(0, self.n_x)
        else:
            # Lift the joint states at the nodes into decision variables z = B x: the nonlinear
            # functions (kinematics, torques) then act on separate nodes, so their derivatives
            # are block sparse and cheap, instead of dense in the Fourier coefficients.
            nq = self.robot.nq
            exact = [(basis[d] @ C).T for d in range(3)]  # (nq, N) each
            # z is node-major: z_k = [q_k, dq_k, ddq_k], so the Hessian is block diagonal.
            self.lift = ca.sparsify(ca.DM(ca.Function("lift", [x], [ca.jacobian(
                ca.vec(ca.vertcat(*exact)), x)])(np.zeros(self.n_x))))
            z = ca.MX.sym("z", 3 * nq * n_nodes)
            nodes_z = ca.reshape(z, 3 * nq, n_nodes)
            joints = [nodes_z[d * nq:(d + 1) * nq, :] for d in range(3)] + [(basis[3] @ C).T]
            position, omega, domega, acc, tau = self.robot.node_function.map(n_nodes)(*joints[:3])
            gravity = ca.DM.zeros(3, n_nodes)  # acc is already the specific force a − g
            self._add_joint_limits(add_limit, C, joints, position, tau)
        G = self.information.gramian(omega, domega, acc, gravity, self.weights)
        g_limits = ca.vertcat(*limit_rows) if limit_rows else ca.MX.zeros(0, 1)
        lifted = ca.Function("lifted", [x, z], [G, g_limits])
        self.gramian_function = ca.Function("gramian", [x], [lifted(x, self.lift @ x)[0]], ["x"], ["G"])
        self.limit_function = ca.Function("limits", [x], [lifted(x, self.lift @ x)[1]], ["x"], ["g"])
        self._z = z
        self.limit_lower = np.concatenate([b.lower for b in self.limit_blocks]) if limit_rows else np.zeros(0)
        self.limit_upper = np.concatenate([b.upper for b in self.limit_blocks]) if limit_rows else np.zeros(0)
        # Limits on lifted node states are simple bounds on z (see node_bounds); the others
        # are constraint rows.
        rows, self._row_offsets, offset = [], {}, 0
        self._row_blocks: list[tuple[LimitBlock, ca.MX]] = []
        for block in self.limit_blocks:
            if block.lifted is None:
                rows.append(g_limits[block.rows])
                self._row_blocks.append((block, rows[-1]))
                self._row_offsets[block.name] = offset
                offset += block.rows.stop - block.rows.start
        self._build_solver(x, G, ca.vertcat(*rows) if rows else ca.MX.zeros(0, 1))
        self.build_time_s = time.perf_counter() - started

    # --- construction ---------------------------------------------------------------------

    def _task_space_gravity(self, C: ca.MX) -> ca.MX:
        """Gravity in the body frame at the nodes (3, N), R integrated from ω(C)."""
        ex, nodes = self.excitation, self.nodes
        middles = 0.5 * (nodes[1:] + nodes[:-1])
        omega_mid = (ca.DM(ex.basis(middles, 0)) @ C).T  # (3, N-1)
        steps = omega_mid * ca.repmat(ca.DM(np.diff(nodes)).T, 3, 1)
        start = ca.DM(quaternion_to_rotation(self.spec.excitation.initial_orientation))
        rotations = _so3_step().mapaccum(len(nodes) - 1)(start, steps)  # (3, 3(N-1))
        g_world = ca.DM(self.spec.gravity)
        columns = [start.T @ g_world]
        for k in range(len(nodes) - 1):
            columns.append(rotations[:, 3 * k: 3 * k + 3].T @ g_world)
        return ca.horzcat(*columns)

    def _add_joint_limits(self, add_limit: Callable, coefficients: ca.MX, joints: list, position: ca.MX,
                          tau: ca.MX) -> None:
        limits, spec_limits = self.robot.limits, self.spec.limits
        keep = 1.0 - spec_limits.margin
        n_nodes, nq = len(self.nodes), self.robot.nq

        def block(order: int) -> np.ndarray:
            """Indices in z of the order-th derivative at every node, as vec of (nq, N)."""
            return (np.arange(n_nodes)[:, None] * 3 * nq + order * nq + np.arange(nq)[None, :]).reshape(-1)

        def column(v):
            return (np.asarray(v, dtype=float).reshape(-1, 1))

        # Position to jerk are linear in x: enforce them on a dense grid (cheap, constant
        # Jacobian) unless limits.grid is 0, then as bounds on the lifted node states.
        grid = spec_limits.grid
        times = np.linspace(0.0, self.spec.duration, grid) if grid else None

        def linear(order: int):
            if times is None:
                return joints[order], (block(order) if order < 3 else None)
            return (ca.sparsify(ca.DM(self.excitation.basis(times, order))) @ coefficients).T, None

        if spec_limits.position:
            half_margin = spec_limits.margin / 2 * (limits.upper - limits.lower)
            expression, lifted = linear(0)
            add_limit("position", expression, column(limits.lower + half_margin),
                      column(limits.upper - half_margin), lifted=lifted, times=times)
        for name, values, order in (("velocity", limits.velocity, 1),
                                    ("acceleration", limits.acceleration, 2),
                                    ("jerk", limits.jerk, 3)):
            if getattr(spec_limits, name):
                expression, lifted = linear(order)
                add_limit(name, expression, -keep * column(values), keep * column(values), lifted=lifted,
                          times=times)
        if spec_limits.torque:
            add_limit("torque", tau, -keep * column(limits.effort), keep * column(limits.effort))
        if spec_limits.table_height is not None:
            add_limit("table", position[2, :], np.array([[spec_limits.table_height]]), np.array([[np.inf]]))

    def _build_solver(self, x: ca.MX, G: ca.MX, g_limits: ca.MX) -> None:
        n = self.phase.n_parameters
        n_tri = n * (n + 1) // 2
        scale = ca.MX.sym("scale")
        slack = CriterionSlack(self.spec.criterion, n)
        residual_vech = vech(G / scale - slack.matrix)
        self._slack = slack
        self._n_extra = int(slack.variables.numel())
        self._n_residual = n_tri + int(slack.rows.numel())
        z = self._z
        self._n_z = int(z.numel())
        nlp = {"x": ca.vertcat(x, z, slack.variables), "p": scale, "f": slack.objective,
               "g": ca.densify(ca.vertcat(residual_vech, slack.rows, z - self.lift @ x, g_limits))}
        s = self.spec.solver
        options = {
            "ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.max_iter": s.max_iter, "ipopt.tol": s.tol,
            "ipopt.max_cpu_time": s.max_cpu_time,
            "ipopt.hessian_approximation": s.hessian,
        }
        barrier = s.barrier if s.barrier != "auto" else ("monotone" if self.spec.task_space else "adaptive")
        options["ipopt.mu_strategy"] = barrier
        if barrier == "monotone":
            options["ipopt.mu_init"] = s.mu_init
        if self.spec.task_space:
            # The task-space graph is small: expanded to SX, its derivatives run ~10x faster.
            options["expand"] = True
            if self.phase is not Phase.FULL and s.hessian == "exact":
                # com and inertia: G depends on x only through (ω_k, ω̇_k), linear in x, so
                # its derivatives are per-node blocks mapped through constant sparse maps.
                options["jac_g"], options["hess_lag"] = self._task_space_derivatives(
                    x, slack, scale, nlp["g"])
        else:
            options["jac_g"] = self._constraint_jacobian(x, z, slack, scale, nlp["g"])
            if s.hessian == "exact":
                options["hess_lag"] = self._lagrangian_hessian(int(nlp["g"].numel()))
        self.solver = ca.nlpsol("oed_design", "ipopt", nlp, options)
        self._nlp, self._options, self._warm_solver = nlp, options, None
        if self.spec.task_space:
            bound = self.spec.excitation.omega_max
            self._x_lower, self._x_upper = np.full(self.n_x, -bound), np.full(self.n_x, bound)
        else:
            self._x_lower, self._x_upper = self._coefficient_bounds()

    def _task_space_derivatives(self, x: ca.MX, slack: CriterionSlack, scale: ca.MX,
                                g: ca.MX) -> tuple[ca.Function, ca.Function]:
        """Constraint Jacobian and Lagrangian Hessian of the task-space com/inertia NLP.

        The node inputs ``v_k = (ω_k, ω̇_k)`` (6,) are ``B_k x``; vech(Hᵀ R⁻¹ H) and its first
        and second derivatives in v_k are mapped over the nodes and summed into x by the
        constant maps of :mod:`oed.node_maps`. CasADi's generic Hessian of the same graph
        takes about ten times the instructions.
        """
        n_nodes, ex = len(self.nodes), self.excitation
        n_tri = self.phase.n_parameters * (self.phase.n_parameters + 1) // 2
        lift = np.zeros((6 * n_nodes, self.n_x))
        for order in range(2):
            values = ex.basis(self.nodes, order)  # (N, n_basis)
            for axis in range(3):
                lift[order * 3 + axis::6, axis * ex.n_basis:(axis + 1) * ex.n_basis] = values
        v = ca.SX.sym("v", 6)
        info = self.information.function(v[:3], v[3:], ca.DM.zeros(3), ca.DM.zeros(3))
        mu_node = ca.SX.sym("mu", n_tri)
        node_jacobian = ca.Function("node_jacobian", [v], [ca.jacobian(info, v)])
        node_hessian = ca.Function("node_hessian", [v, mu_node],
                                   [ca.hessian(ca.dot(mu_node, info), v)[0]])
        nodes_v = ca.reshape(ca.mtimes(ca.sparsify(ca.DM(lift)), x), 6, n_nodes)
        jacobian_map = node_maps.jacobian_assembly(lift, self.weights, n_tri)
        hessian_map = node_maps.hessian_assembly(lift, self.weights)
        variables, n_rows = slack.variables, int(slack.rows.numel())
        jacobian = ca.vertcat(
            ca.horzcat(jacobian_map.apply(node_jacobian.map(n_nodes)(nodes_v)) / scale,
                       -ca.jacobian(vech(slack.matrix), variables)),
            ca.horzcat(ca.MX(n_rows, self.n_x), ca.jacobian(slack.rows, variables)))
        w = ca.vertcat(x, variables)
        jac_g = ca.Function("nlp_jac_g", [w, scale], [g, jacobian], ["x", "p"], ["g", "jac_g_x"])

        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_tri + n_rows)
        mu = lam_g[:n_tri]
        blocks = node_hessian.map(n_nodes)(nodes_v, ca.repmat(mu, 1, n_nodes))
        slack_lagrangian = (lam_f * slack.objective - ca.dot(mu, vech(slack.matrix))
                            + ca.dot(lam_g[n_tri:], slack.rows))
        hessian = ca.diagcat(hessian_map.apply(blocks) / scale,
                             ca.triu(ca.hessian(slack_lagrangian, variables)[0]))
        hess_lag = ca.Function("nlp_hess_l", [w, scale, lam_f, lam_g], [hessian],
                               ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        return jac_g.expand(), hess_lag

    def _lagrangian_hessian(self, n_g: int) -> ca.Function:
        """Exact Hessian of the Lagrangian, assembled node by node (joint space).

        The Lagrangian ``σ f + λᵀ g`` depends on the lifted node states only through
        ``Σ_k (w_k / s) μᵀ vech(Hᵀ R⁻¹ H)(z_k) + λ_τ,kᵀ τ(z_k) + λ_h,k z_sensor(z_k)``, so its
        Hessian in z is block diagonal with one (3nq, 3nq) block per node: a small SX
        Hessian mapped over the nodes. The criterion's slack variables add their own block;
        x enters linearly. CasADi's generic Hessian of the same graph is several times slower.
        """
        n_nodes, nq = len(self.nodes), self.robot.nq
        n_tri = self.phase.n_parameters * (self.phase.n_parameters + 1) // 2
        zk, info, tau, height = self._node_outputs()
        info_weight, lam_tau, lam_height = ca.SX.sym("c", n_tri), ca.SX.sym("lt", nq), ca.SX.sym("lh")
        lagrangian = ca.dot(info_weight, info) + ca.dot(lam_tau, tau) + lam_height * height
        node_hessian = ca.Function("node_hessian", [zk, info_weight, lam_tau, lam_height],
                                   [ca.hessian(lagrangian, zk)[0]])
        w = ca.MX.sym("x", self.n_x + self._n_z + self._n_extra)
        scale, lam_f, lam_g = ca.MX.sym("p"), ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g)
        mu = lam_g[:n_tri]
        rows_start = self._n_residual + self._n_z

        def multipliers(name: str, height: int) -> ca.MX:
            if name not in self._row_offsets:
                return ca.MX.zeros(height, n_nodes)
            first = rows_start + self._row_offsets[name]
            return ca.reshape(lam_g[first:first + height * n_nodes], height, n_nodes)

        z = ca.reshape(w[self.n_x:self.n_x + self._n_z], 3 * nq, n_nodes)
        blocks = node_hessian.map(n_nodes)(z, mu @ ca.DM(self.weights).T / scale,
                                           multipliers("torque", nq), multipliers("table", 1))
        slack = self._slack
        sigma, mu_s = ca.MX.sym("sigma"), ca.MX.sym("mu", n_tri)
        lam_rows = ca.MX.sym("lr", slack.rows.numel())
        slack_lagrangian = (sigma * slack.objective - ca.dot(mu_s, vech(slack.matrix))
                            + ca.dot(lam_rows, slack.rows))
        slack_hessian = ca.Function("slack_hessian", [slack.variables, sigma, mu_s, lam_rows],
                                    [ca.hessian(slack_lagrangian, slack.variables)[0]])
        hessian = ca.diagcat(ca.MX(self.n_x, self.n_x), *ca.horzsplit(blocks, 3 * nq),
                             slack_hessian(w[self.n_x + self._n_z:], lam_f, mu,
                                           lam_g[n_tri:self._n_residual]))
        return ca.Function("nlp_hess_l", [w, scale, lam_f, lam_g], [ca.triu(hessian)],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])

    def _node_outputs(self):
        """One node's state z_k = [q, dq, ddq] (SX) and what depends on it nonlinearly:
        vech(Hᵀ R⁻¹ H), the joint torques and the sensor height."""
        nq = self.robot.nq
        zk = ca.SX.sym("z_k", 3 * nq)
        position, omega, domega, specific_force, tau = self.robot.node_expressions(
            zk[:nq], zk[nq:2 * nq], zk[2 * nq:])
        info = self.information.function(omega, domega, specific_force, ca.DM.zeros(3))
        return zk, info, tau, position[2]

    def _constraint_jacobian(self, x: ca.MX, z: ca.MX, slack: CriterionSlack, scale: ca.MX,
                             g: ca.MX) -> ca.Function:
        """Jacobian of the constraints (joint space), assembled from per-node Jacobians.

        Rows: the criterion residual (per-node blocks of ∂vech(Hᵀ R⁻¹ H)/∂z_k, weighted),
        the slack rows, the lift ``z − B x`` (constant), rows linear in x (constant), and the
        torque and height rows (block diagonal in z). CasADi's generic Jacobian of the mapped
        graph is several times slower.
        """
        n_nodes, nq = len(self.nodes), self.robot.nq
        width = 3 * nq
        zk, info, tau, height = self._node_outputs()
        node_jacobian = ca.Function("node_jacobian", [zk], [ca.jacobian(info, zk), ca.jacobian(tau, zk),
                                                            ca.jacobian(height, zk)])
        info_jac, tau_jac, height_jac = node_jacobian.map(n_nodes)(ca.reshape(z, width, n_nodes))
        column_weights = ca.DM(np.repeat(self.weights, width)).T
        n_x, n_z, n_v = self.n_x, int(z.numel()), int(slack.variables.numel())
        zero = ca.MX

        def per_node_rows(blocks: ca.MX, height_: int) -> ca.MX:
            return ca.horzcat(zero(height_ * n_nodes, n_x), ca.diagcat(*ca.horzsplit(blocks, width)),
                              zero(height_ * n_nodes, n_v))

        n_tri = int(info.numel())
        v = slack.variables
        parts = [
            ca.horzcat(zero(n_tri, n_x), info_jac * ca.repmat(column_weights, n_tri, 1) / scale,
                       -ca.jacobian(vech(slack.matrix), v)),
            ca.horzcat(zero(slack.rows.numel(), n_x + n_z), ca.jacobian(slack.rows, v)),
            ca.horzcat(-self.lift, ca.DM.eye(n_z), zero(n_z, n_v)),
        ]
        for block, expression in self._row_blocks:
            if block.name == "torque":
                parts.append(per_node_rows(tau_jac, nq))
            elif block.name == "table":
                parts.append(per_node_rows(height_jac, 1))
            else:  # linear in x: a constant matrix
                constant = ca.Function("linear_rows", [x], [ca.jacobian(expression, x)])(np.zeros(n_x))
                parts.append(ca.horzcat(ca.DM(constant), zero(constant.shape[0], n_z + n_v)))
        jacobian = ca.vertcat(*parts)
        w = ca.vertcat(x, z, v)
        return ca.Function("nlp_jac_g", [w, scale], [g, jacobian], ["x", "p"], ["g", "jac_g_x"])

    def _coefficient_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint space: centres within the joint range (or fixed at home); the other coefficients free."""
        ex, limits = self.excitation, self.robot.limits
        lower = np.full((ex.n_basis, ex.n_channels), -np.inf)
        upper = np.full((ex.n_basis, ex.n_channels), np.inf)
        if self.spec.excitation.center == "home":
            lower[0] = upper[0] = self.home
        else:
            lower[0], upper[0] = limits.lower, limits.upper
        return lower.reshape(-1, order="F"), upper.reshape(-1, order="F")

    # --- numerics ---------------------------------------------------------------------------

    def coefficients(self, x: np.ndarray) -> np.ndarray:
        """C (n_basis, n_channels) from the decision vector x (n_x,)."""
        return np.asarray(x, dtype=float).reshape(self.excitation.n_basis, self.excitation.n_channels,
                                                  order="F")

    def gramian(self, x: np.ndarray) -> np.ndarray:
        """G (n, n) at the nodes for decision vector x."""
        return np.asarray(self.gramian_function(x))

    def limit_values(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(self.limit_function(x)).reshape(-1)

    def node_violation(self, x: np.ndarray) -> float:
        """Largest excess over the margined limits at the nodes (0 when feasible); x in bounds too."""
        values = np.zeros(0) if self.limit_lower.size == 0 else self.limit_values(x)
        excess = [np.maximum(self.limit_lower - values, 0), np.maximum(values - self.limit_upper, 0),
                  np.maximum(self._x_lower - x, 0), np.maximum(x - self._x_upper, 0)]
        return float(max((e.max() if e.size else 0.0) for e in excess))

    def random_start(self, rng: np.random.Generator) -> np.ndarray:
        """A random movement inside the bounds: the initial guess of one optimisation.

        Task space: control points uniform in the ±omega_max box (the seed's protocol).
        Joint space: a random offset near home and a random oscillation direction, scaled to
        the largest amplitude that satisfies every margined limit at the nodes.
        """
        if self.spec.task_space:
            return self.excitation.random_coefficients(rng, self.spec.excitation.omega_max).reshape(
                -1, order="F")
        ex, limits = self.excitation, self.robot.limits
        lo = limits.lower + self.spec.limits.margin / 2 * (limits.upper - limits.lower)
        hi = limits.upper - self.spec.limits.margin / 2 * (limits.upper - limits.lower)
        for _ in range(100):
            C = ex.random_direction(rng)
            if self.spec.excitation.center == "home":
                C[0] = self.home
            else:
                spread = self.spec.excitation.center_range
                C[0] = np.clip(self.home + rng.uniform(-spread, spread, ex.n_channels), lo, hi)
            direction = C.copy()
            direction[0] = 0
            center = C - direction

            def feasible(alpha: float, center=center, direction=direction) -> bool:
                return self.node_violation((center + alpha * direction).reshape(-1, order="F")) == 0

            if not feasible(0.0):
                continue
            high = 1.0
            while feasible(high) and high < 1e4:
                high *= 2
            low = 0.0
            for _ in range(40):
                mid = 0.5 * (low + high)
                low, high = (mid, high) if feasible(mid) else (low, mid)
            if low > 0:
                return (center + low * direction).reshape(-1, order="F")
        raise InfeasibleDesignError(
            f"{self.spec.source}: no random start satisfies the limits near the home configuration "
            "(check robot.home, limits.table_height and limits.margin)")

    def gramian_scale(self, starts: list[np.ndarray]) -> float:
        """A fixed scale s for G: the median of trace(G)/n over the starts."""
        n = self.phase.n_parameters
        traces = [np.trace(self.gramian(x)) / n for x in starts]
        return float(max(np.median(traces), 1e-12))

    def node_bounds(self, tightening: dict[str, tuple[np.ndarray, np.ndarray]] | None = None):
        """Bounds of the lifted states z and of the constraint rows, each limit block moved
        inwards by ``tightening[name]`` (see :meth:`LimitBlock.tightened`):
        (z_lower, z_upper, row_lower, row_upper)."""
        tightening = tightening or {}
        z_lower, z_upper = np.full(self._n_z, -np.inf), np.full(self._n_z, np.inf)
        row_lower, row_upper = [np.zeros(0)], [np.zeros(0)]
        for block in self.limit_blocks:
            lower, upper = block.tightened(tightening.get(block.name))
            if block.lifted is None:
                row_lower.append(lower)
                row_upper.append(upper)
            else:
                z_lower[block.lifted], z_upper[block.lifted] = lower, upper
        return z_lower, z_upper, np.concatenate(row_lower), np.concatenate(row_upper)

    @property
    def warm_solver(self):
        """The same NLP with Ipopt's warm start from primal and dual values (built on first use)."""
        if self._warm_solver is None:
            options = {**self._options, "ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-5,
                       "ipopt.warm_start_bound_push": 1e-6, "ipopt.warm_start_mult_bound_push": 1e-6}
            self._warm_solver = ca.nlpsol("oed_design_warm", "ipopt", self._nlp, options)
        return self._warm_solver

    def _run_ipopt(self, x0: np.ndarray, scale: float, tightening: dict[str, tuple[np.ndarray, np.ndarray]],
                   previous: dict | None = None):
        """One Ipopt run from x0, or warm-started from a previous solution's primal and dual
        values: (x (n_x,), the solution, Ipopt's stats, wall time s)."""
        z_lower, z_upper, row_lower, row_upper = self.node_bounds(tightening)
        lbx = np.r_[self._x_lower, z_lower, self._slack.lower]
        ubx = np.r_[self._x_upper, z_upper, np.full(self._n_extra, np.inf)]
        lbg = np.r_[np.zeros(self._n_residual + self._n_z), row_lower]
        ubg = np.r_[np.zeros(self._n_residual + self._n_z), row_upper]
        bounds = {"p": scale, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
        started = time.perf_counter()
        if previous is None:
            Gs = self.gramian(x0) / scale
            extra0 = self._slack.initial_guess(Gs, np.linalg.eigvalsh(0.5 * (Gs + Gs.T))[0])
            z0 = np.asarray(self.lift @ x0).reshape(-1)
            solver = self.solver
            solution = solver(x0=np.r_[x0, z0, extra0], **bounds)
        else:
            solver = self.warm_solver
            solution = solver(x0=previous["x"], lam_x0=previous["lam_x"], lam_g0=previous["lam_g"], **bounds)
        elapsed = time.perf_counter() - started
        # Ipopt relaxes bounds by ~1e-8; the box bounds on x are exact, so clip onto them.
        x = np.clip(np.asarray(solution["x"]).reshape(-1)[: self.n_x], self._x_lower, self._x_upper)
        return x, solution, solver.stats(), elapsed

    def _tightening(self, x: np.ndarray, t: np.ndarray, samples: dict, tightening: dict) -> dict:
        """Node bounds moved inwards where the dense trajectory exceeds a limit (see
        :func:`oed.refine.tighten`)."""
        return tighten(self.limit_values(x), self.limit_blocks, t, samples, tightening)

    def solve(self, x0: np.ndarray, scale: float, index: int = 0) -> StartResult:
        """Run Ipopt from x0 (n_x,) with Gramian scale ``scale``.

        Joint space: the limits hold at the nodes only, so the solution is then checked on
        the trajectory at the output rate; where a limit is exceeded between nodes, the
        bounds of the nodes around the excess move inwards (:meth:`_tightening`) and Ipopt
        is warm-started from the solution (primal and dual), up to ``limits.refinements`` times,
        while each round lowers the worst excess by at least 1 %.
        """
        tightening: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        x, solution, stats, elapsed = self._run_ipopt(x0, scale, tightening)
        iterations, rounds, worst, previous = int(stats.get("iter_count", -1)), 0, 0.0, np.inf
        kept = (x, stats, worst)
        while not self.spec.task_space:
            trajectory = sample(self, x, self.spec.output_rate)
            samples = limit_samples(self, trajectory)
            worst = max((float(e.max()) for e in channel_excess(samples).values()), default=0.0)
            relative = relative_excess(samples)
            # Stop when inside, out of rounds, or when tightening no longer helps (progress is
            # judged on excess relative to each limit's range: the limits have different units).
            if worst <= 0 or rounds >= self.spec.limits.refinements or relative >= 0.99 * previous:
                if relative > previous:  # the last round made it worse: keep the round before
                    x, stats, worst = kept
                break
            previous, kept = relative, (x, stats, worst)
            tightening = self._tightening(x, trajectory.t, samples, tightening)
            x, solution, stats, seconds = self._run_ipopt(x, scale, tightening, solution)
            elapsed += seconds
            iterations += int(stats.get("iter_count", 0))
            rounds += 1
        return StartResult(
            index=index, x_initial=np.asarray(x0, dtype=float), x=x,
            criteria_initial=criteria(self.gramian(x0)), criteria=criteria(self.gramian(x)),
            status=str(stats.get("return_status", "unknown")), success=bool(stats.get("success", False)),
            iterations=iterations, solve_time_s=elapsed, node_violation=self.node_violation(x),
            refinements=rounds, dense_violation=worst)


def random_starts(problem: DesignProblem, count: int, seed: int) -> list[np.ndarray]:
    """``count`` random movements; start k depends only on (seed, k), not on the others."""
    return [problem.random_start(np.random.default_rng([seed, k])) for k in range(count)]


def design(spec: Spec, progress: Callable[[StartResult], None] | None = None,
           problem: DesignProblem | None = None) -> DesignResult:
    """Build the problem (unless given) and solve it from ``spec.multistart.starts`` random starts.

    The best start is the one with the best criterion among those that satisfy the margined
    limits at the nodes (to FEASIBILITY_TOLERANCE), those that also keep every limit on the
    dense trajectory first; raises :class:`InfeasibleDesignError` or
    :class:`SolverFailureError` with advice when none does.
    """
    problem = problem or DesignProblem(spec)
    starts = random_starts(problem, spec.multistart.starts, spec.multistart.seed)
    scale = problem.gramian_scale(starts)
    results = []
    for k, x0 in enumerate(starts):
        result = problem.solve(x0, scale, k)
        log.info("start %d: %s, criterion %.4g → %.4g in %.2f s", k, result.status,
                 criterion_value(spec.criterion, result.criteria_initial),
                 criterion_value(spec.criterion, result.criteria), result.solve_time_s)
        results.append(result)
        if progress:
            progress(result)
    feasible = [r for r in results if r.node_violation <= FEASIBILITY_TOLERANCE]
    if not feasible:
        statuses = sorted({r.status for r in results})
        if any("Infeasible" in s for s in statuses):
            raise InfeasibleDesignError(
                f"{spec.source}: no start reached a point that satisfies the limits (Ipopt: "
                f"{', '.join(statuses)}); relax limits.margin or limits.table_height, lengthen "
                "duration, or lower excitation.harmonics")
        raise SolverFailureError(
            f"{spec.source}: Ipopt ended every start away from a feasible point ({', '.join(statuses)}); "
            "raise solver.max_iter or solver.max_cpu_time, or add multistart.starts")
    # Prefer optima that keep every limit on the dense trajectory too, then converged ones.
    best = max(feasible, key=lambda r: (r.dense_violation <= 0, r.success,
                                        criterion_value(spec.criterion, r.criteria)))
    return DesignResult(spec=spec, best=best, starts=results, build_time_s=problem.build_time_s,
                        gramian=problem.gramian(best.x))

"""The task-space design NLP's pieces (the seed's problem): body angular velocity ω in segments.

The decision vector x holds the control points of ω (3 channels), bounded by ±omega_max; no
robot, no lifted states, no limit rows. For the com and inertia phases G depends on x only
through the node inputs (ω_k, ω̇_k), linear in x, so the exact derivatives are per-node blocks
summed by constant maps (:mod:`oed.design.node_maps`); the full phase also needs gravity in the body
frame, integrated on SO(3) from ω. Symbolic construction only.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from oed.design import node_maps
from oed.design.layout import Layout
from oed.design.limits import TASK_LIMITS, LimitBlock, LimitRows
from oed.design.nuisance import AugmentedInformation, needs_wrench
from oed.design.objective import CriterionSlack
from oed.model import wrench
from oed.model.excitation import AngularVelocitySegments
from oed.model.gramian import InformationTerm, unvech, vech
from oed.model.rotations import quaternion_to_rotation
from oed.spec import Spec
from oed.spec.enums import Phase


def so3_step() -> ca.Function:
    """``R_next = R exp(S(ω dt))`` for the orientation of the task-space problem."""
    R = ca.SX.sym("R", 3, 3)
    phi = ca.SX.sym("phi", 3)
    angle = ca.sqrt(ca.sumsqr(phi) + 1e-30)
    K = wrench.skew(phi)
    step = ca.DM.eye(3) + ca.sin(angle) / angle * K + (1 - ca.cos(angle)) / angle**2 * (K @ K)
    return ca.Function("so3_step", [R, phi], [R @ step])


class TaskSpace:
    """The NLP pieces of a task-space spec (see the module docstring).

    Attributes:
        excitation: the segments of ω; ``x = vec(C)``, C (n_basis, 3).
        x: the decision vector (n_x,); z: empty (no lifted states); lift: (0, n_x).
        G: the Gramian (n, n) at the nodes, an expression of x.
        limit_table: the ω box (:data:`oed.design.limits.TASK_LIMITS`), checked densely.
        limits: no rows (the ω box is a bound on x).
    """

    limit_table = TASK_LIMITS

    barrier = "monotone"
    # The task-space graph is small: expanded to SX, its derivatives run ~10x faster.
    expand = True
    robot = None
    proxy = None  # no arm, no collision proxy
    solver_options: dict = {}

    def __init__(self, spec: Spec, information: InformationTerm, nodes: np.ndarray,
                 weights: np.ndarray, augmented: AugmentedInformation | None = None) -> None:
        self.spec, self.information, self.nodes, self.weights = spec, information, nodes, weights
        self.augmented = augmented
        # The node inputs: ω, ω̇, and ω̈ when a nuisance effect reads the wrench's rate.
        self.orders = 3 if augmented is not None and augmented.needs_rates else 2
        # Gravity turns in the body frame: the full phase, and nuisance columns made of the
        # nominal wrench (delay, misalignment, scale), need the orientation integrated from ω.
        self.uses_gravity = spec.phase is Phase.FULL or (augmented is not None
                                                         and needs_wrench(augmented.names))
        ex = spec.excitation
        self.excitation = AngularVelocitySegments(ex.segments, spec.duration, ex.rest_to_rest)
        self.n_x = self.excitation.n_basis * self.excitation.n_channels
        self.x = ca.MX.sym("x", self.n_x)
        C = ca.reshape(self.x, self.excitation.n_basis, self.excitation.n_channels)
        basis = [ca.sparsify(ca.DM(self.excitation.basis(nodes, d))) for d in range(self.orders)]
        omega, domega = (basis[0] @ C).T, (basis[1] @ C).T
        n_nodes = len(nodes)
        acc = ca.DM.zeros(3, n_nodes)
        gravity = self._gravity(C) if self.uses_gravity else ca.DM.zeros(3, n_nodes)
        if augmented is None:
            self.G = information.gramian(omega, domega, acc, gravity, weights)
        else:
            ddomega = (basis[2] @ C).T if self.orders == 3 else ca.DM.zeros(3, n_nodes)
            # a − g = −g_body; its body-frame rate is d/dt(−Rᵀ g) = ω × (Rᵀ g) = −ω × (a − g).
            specific_force = -gravity
            rate = -ca.cross(omega, specific_force) if self.uses_gravity else ca.DM.zeros(3, n_nodes)
            terms = augmented.function.map(n_nodes)(omega, domega, ddomega, specific_force, rate,
                                                    ca.DM(nodes).T)
            self.G = unvech(terms @ ca.DM(weights), augmented.n_total)
        self.z = ca.MX.sym("z", 0)
        self.lift = ca.DM(0, self.n_x)
        self.limits = LimitRows(nodes)

    def _gravity(self, C: ca.MX) -> ca.MX:
        """Gravity in the body frame at the nodes (3, N), R integrated from ω(C)."""
        ex, nodes = self.excitation, self.nodes
        middles = 0.5 * (nodes[1:] + nodes[:-1])
        omega_mid = (ca.DM(ex.basis(middles, 0)) @ C).T  # (3, N-1)
        steps = omega_mid * ca.repmat(ca.DM(np.diff(nodes)).T, 3, 1)
        start = ca.DM(quaternion_to_rotation(self.spec.excitation.initial_orientation))
        rotations = so3_step().mapaccum(len(nodes) - 1)(start, steps)  # (3, 3(N-1))
        g_world = ca.DM(self.spec.gravity)
        columns = [start.T @ g_world]
        for k in range(len(nodes) - 1):
            columns.append(rotations[:, 3 * k: 3 * k + 3].T @ g_world)
        return ca.horzcat(*columns)

    def coefficient_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The ω box: every control point within ±omega_max."""
        bound = self.spec.excitation.omega_max
        return np.full(self.n_x, -bound), np.full(self.n_x, bound)

    def derivatives(self, slack: CriterionSlack, parameter: ca.MX, g: ca.MX, layout: Layout,
                    constraint_blocks: list[tuple[LimitBlock, ca.MX]], hessian: bool,
                    entry_factor: ca.MX | None = None) -> dict:
        """Ipopt's ``jac_g`` and ``hess_lag`` options for com and inertia with the exact Hessian,
        where G depends on the nodes' ω alone; none where gravity turns with the integrated
        orientation (CasADi differentiates the expanded graph itself). ``parameter``: the
        NLP's p (first entry the Gramian scale); ``layout``: where the blocks of w and g sit;
        ``entry_factor``: the nuisance scaling of vech G̃, or None."""
        if self.uses_gravity or not hessian:
            return {}
        jac_g, hess_lag = self._node_derivatives(slack, parameter, g, layout, entry_factor)
        return {"jac_g": jac_g, "hess_lag": hess_lag}

    def _node_information(self):
        """One node's inputs v_k = (ω, ω̇[, ω̈]) and time t_k (SX), and vech of its information term."""
        v, tk = ca.SX.sym("v", 3 * self.orders), ca.SX.sym("t_k")
        zero = ca.DM.zeros(3)
        if self.augmented is None:
            return v, tk, self.information.function(v[:3], v[3:6], zero, zero)
        ddomega = v[6:9] if self.orders == 3 else zero
        return v, tk, self.augmented.function(v[:3], v[3:6], ddomega, zero, zero, tk)

    def _node_derivatives(self, slack: CriterionSlack, parameter: ca.MX, g: ca.MX, layout: Layout,
                          entry_factor: ca.MX | None) -> tuple[ca.Function, ca.Function]:
        """Constraint Jacobian and Lagrangian Hessian of the task-space com/inertia NLP.

        The node inputs ``v_k = (ω_k, ω̇_k)`` (6,) are ``B_k x``; vech(Hᵀ R⁻¹ H) and its first
        and second derivatives in v_k are mapped over the nodes and summed into x by the
        constant maps of :mod:`oed.design.node_maps`. CasADi's generic Hessian of the same graph
        takes about ten times the instructions.
        """
        x, n_nodes, ex = self.x, len(self.nodes), self.excitation
        scale = parameter[0]
        n_tri = layout.n_tri
        width = 3 * self.orders
        lift = np.zeros((width * n_nodes, self.n_x))
        for order in range(self.orders):
            values = ex.basis(self.nodes, order)  # (N, n_basis)
            for axis in range(3):
                lift[order * 3 + axis::width, axis * ex.n_basis:(axis + 1) * ex.n_basis] = values
        v, tk, info = self._node_information()
        mu_node = ca.SX.sym("mu", n_tri)
        node_jacobian = ca.Function("node_jacobian", [v, tk], [ca.jacobian(info, v)])
        node_hessian = ca.Function("node_hessian", [v, tk, mu_node],
                                   [ca.hessian(ca.dot(mu_node, info), v)[0]])
        nodes_v = ca.reshape(ca.mtimes(ca.sparsify(ca.DM(lift)), x), width, n_nodes)
        times = ca.DM(self.nodes).T
        jacobian_map = node_maps.jacobian_assembly(lift, self.weights, n_tri)
        hessian_map = node_maps.hessian_assembly(lift, self.weights)
        variables, n_rows = slack.variables, layout.n_slack_rows
        info_jacobian = jacobian_map.apply(node_jacobian.map(n_nodes)(nodes_v, times))
        if entry_factor is not None:
            info_jacobian = info_jacobian * ca.repmat(entry_factor, 1, self.n_x)
        jacobian = ca.vertcat(
            ca.horzcat(info_jacobian / scale, -ca.jacobian(vech(slack.matrix), variables)),
            ca.horzcat(ca.MX(n_rows, self.n_x), ca.jacobian(slack.rows, variables)))
        w = ca.vertcat(x, variables)
        jac_g = ca.Function("nlp_jac_g", [w, parameter], [g, jacobian], ["x", "p"], ["g", "jac_g_x"])

        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", layout.n_g)
        mu = lam_g[layout.residual]
        weighted_mu = mu if entry_factor is None else mu * entry_factor
        blocks = node_hessian.map(n_nodes)(nodes_v, times, ca.repmat(weighted_mu, 1, n_nodes))
        slack_hessian = slack.lagrangian_hessian()(variables, lam_f, mu, lam_g[layout.slack_rows])
        hessian = ca.diagcat(hessian_map.apply(blocks) / scale, ca.triu(slack_hessian))
        hess_lag = ca.Function("nlp_hess_l", [w, parameter, lam_f, lam_g], [hessian],
                               ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        return jac_g.expand(), hess_lag

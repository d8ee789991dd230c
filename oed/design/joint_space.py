"""The joint-space design NLP's pieces: lifted node states, G(x), limit rows, exact derivatives.

The joint trajectory is linear in the decision vector x (Fourier or B-spline coefficients).
The joint states at the quadrature nodes are lifted into decision variables ``z = B x``, so
the nonlinear functions (kinematics, Newton–Euler torques) act on separate nodes and their
derivatives are block sparse: the constraint Jacobian and the Lagrangian Hessian are
assembled node by node from small SX functions. Symbolic construction only.
"""

from __future__ import annotations

import logging

import casadi as ca
import numpy as np

from oed.collision.proxy import proxy_for_spec
from oed.collision.rows import proxy_function
from oed.design.joint_derivatives import constraint_jacobian, lagrangian_hessian
from oed.design.layout import Layout
from oed.design.limits import JOINT_LIMITS, LimitBlock, LimitRows, NodeRows, NodeState
from oed.design.nuisance import AugmentedInformation
from oed.design.objective import CriterionSlack
from oed.design.validate import validate_against_robot
from oed.errors import SpecError
from oed.model.excitation import BSplineJoints, FourierJoints
from oed.model.gramian import InformationTerm, unvech
from oed.model.robot import PANDA_HOME, RobotModel, load_model
from oed.spec import Spec

log = logging.getLogger("oed")


class JointSpace:
    """The NLP pieces of a joint-space spec.

    Attributes:
        robot: the :class:`RobotModel` carrying the nominal object.
        excitation: Fourier or B-spline joints; ``x = vec(C)``, C (n_basis, nq).
        home: (nq,) rad, the centre of the random starts (and of the design with ``center: home``).
        torque_rate_rows: whether the torque rate is limited at the nodes too (it is always
            checked densely; see :meth:`oed.design.problem.DesignProblem.solve`).
        x, z: the decision vector (n_x,) and the lifted node states (orders nq N,), node-major
            ``z_k = [q_k, dq_k, ddq_k]``, and ``dddq_k`` too when the torque rate is limited or a
            nuisance effect needs the wrench's rate (``orders`` = 3 or 4).
        lift: the constant sparse map ``z = lift @ x``.
        G: the Gramian (n, n) at the nodes, an expression of z.
        limit_table: the limits a joint-space design can keep (:data:`oed.design.limits.JOINT_LIMITS`).
        limits: the limit rows at the nodes.
        proxy: the collision proxy's rows (:class:`oed.collision.proxy.ProxyRows`) kept above
            ``collision.margin`` at the nodes, or None (``collision.constrain`` off).
        proxy_function: ``q ↦`` those rows (rows,) m, or None.
    """

    limit_table = JOINT_LIMITS
    barrier = "adaptive"
    expand = False
    # MUMPS with QAMD ordering, which treats the criterion's rows (dense in the node states) as
    # quasi-dense: 1.6× faster per iteration on the full phase's 55 such rows, a little on com.
    solver_options = {"ipopt.mumps_pivot_order": 6}

    def __init__(self, spec: Spec, information: InformationTerm, nodes: np.ndarray, weights: np.ndarray,
                 object_parameters: np.ndarray, augmented: AugmentedInformation | None = None,
                 torque_rate_rows: bool = False) -> None:
        self.spec, self.information, self.nodes, self.weights = spec, information, nodes, weights
        self.augmented = augmented
        self.torque_rate_rows = torque_rate_rows and spec.limits.torque_rate is not None
        needs_jerk = self.torque_rate_rows or (augmented is not None and augmented.needs_rates)
        self.orders = 4 if needs_jerk else 3
        rs = spec.robot
        model = load_model(rs.model, rs.locked_joints)
        validate_against_robot(spec, model)
        self.robot = RobotModel(model, rs.sensor_frame, object_parameters, spec.gravity)
        self.proxy = proxy_for_spec(spec)
        self.proxy_function = None if self.proxy is None else proxy_function(self.robot, self.proxy)
        nq = self.robot.nq
        if spec.excitation.kind == "bspline":
            self.excitation = BSplineJoints(nq, spec.excitation.control_points, spec.duration)
        else:
            self.excitation = FourierJoints(nq, spec.excitation.harmonics, spec.duration)
        self.home = np.array(rs.home) if rs.home is not None else PANDA_HOME[:nq].copy()
        if self.proxy is not None:
            self._check_proxy_at_home()
        ex, n_nodes = self.excitation, len(nodes)
        self.n_x = ex.n_basis * ex.n_channels
        self.x = ca.MX.sym("x", self.n_x)
        C = ca.reshape(self.x, ex.n_basis, ex.n_channels)
        basis = [ca.sparsify(ca.DM(ex.basis(nodes, d))) for d in range(4)]
        orders = self.orders
        exact = [(basis[d] @ C).T for d in range(orders)]  # (nq, N) each
        # z is node-major: z_k = [q_k, dq_k, ddq_k(, dddq_k)], so the Hessian is block diagonal.
        self.lift = ca.sparsify(ca.DM(ca.Function("lift", [self.x], [ca.jacobian(
            ca.vec(ca.vertcat(*exact)), self.x)])(np.zeros(self.n_x))))
        self.z = ca.MX.sym("z", orders * nq * n_nodes)
        nodes_z = ca.reshape(self.z, orders * nq, n_nodes)
        joints = [nodes_z[d * nq:(d + 1) * nq, :] for d in range(orders)] + [(basis[d] @ C).T
                                                                              for d in range(orders, 4)]
        position, omega, domega, specific_force, tau = self.robot.node_function.map(n_nodes)(*joints[:3])
        if augmented is None:
            # The specific force a − g is the node function's; no separate gravity input.
            self.G = information.gramian(omega, domega, specific_force, ca.DM.zeros(3, n_nodes), weights)
        else:
            zk, tk, info, _ = self.node_outputs()
            terms = ca.Function("node_information", [zk, tk], [info]).map(n_nodes)(nodes_z, ca.DM(nodes).T)
            self.G = unvech(terms @ ca.DM(weights), augmented.n_total)
        self.limits = LimitRows(nodes)

        def mapped(name: str) -> ca.MX:
            zk, _, _, outputs = self.node_outputs()
            return ca.Function(name, [zk], [outputs[name]]).map(n_nodes)(nodes_z)

        self._add_limits(C, joints, NodeRows(self, joints, position, tau, mapped))

    def _check_proxy_at_home(self) -> None:
        """Where a proxy row is under the margin at home: an error when the trajectory is centred
        there (no design can keep it), a warning otherwise (the random starts search near home)."""
        spec = self.spec
        rows = np.asarray(self.proxy_function(self.home)).ravel()
        below = np.flatnonzero(rows < spec.collision.margin)
        if below.size == 0:
            return
        k = int(below[np.argmin(rows[below])])
        message = (f"at robot.home the collision proxy of {self.proxy.names[k]} is "
                   f"{rows[k] * 1e3:.1f} mm, under collision.margin {spec.collision.margin * 1e3:.0f} mm "
                   "(its capsules lie up to a few cm outside the meshes); move robot.home or the obstacles, "
                   "lower collision.margin, or set collision.constrain: false")
        if spec.excitation.center == "home":
            raise SpecError(spec.source, "collision", message)
        log.warning("%s: %s", spec.source, message)

    @property
    def node_limits(self) -> list:
        """The enabled limits whose rows enter the NLP (:attr:`oed.design.limits.Limit.at_nodes`)."""
        return [limit for limit in self.limit_table if limit.enabled(self) and limit.at_nodes(self)]

    def _add_limits(self, coefficients: ca.MX, joints: list, node_rows: NodeRows) -> None:
        margin = self.spec.limits.margin
        n_nodes, nq = len(self.nodes), self.robot.nq

        def lifted_indices(order: int) -> np.ndarray:
            """Indices in z of the order-th derivative at every node, as vec of (nq, N)."""
            return (np.arange(n_nodes)[:, None] * self.orders * nq + order * nq
                    + np.arange(nq)[None, :]).reshape(-1)

        def column(v):
            return np.asarray(v, dtype=float).reshape(-1, 1)

        # Position to jerk are linear in x: enforce them on a dense grid (cheap, constant
        # Jacobian) unless limits.grid is 0, then as bounds on the lifted node states.
        grid = self.spec.limits.grid
        times = np.linspace(0.0, self.spec.duration, grid) if grid else None

        def linear(order: int):
            if times is None:
                return joints[order], (lifted_indices(order) if order < self.orders else None)
            return (ca.sparsify(ca.DM(self.excitation.basis(times, order))) @ coefficients).T, None

        for limit in self.node_limits:
            lower, upper = (column(b) for b in limit.margined(*limit.bounds(self), margin))
            if limit.order is not None:
                expression, lifted = linear(limit.order)
                self.limits.add(limit.name, expression, lower, upper, lifted=lifted, times=times)
            else:
                self.limits.add(limit.name, limit.rows(node_rows), lower, upper, per_node=True)

    def coefficient_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Centres within the joint range (or fixed at home); the other coefficients free."""
        ex, limits = self.excitation, self.robot.limits
        lower = np.full((ex.n_basis, ex.n_channels), -np.inf)
        upper = np.full((ex.n_basis, ex.n_channels), np.inf)
        if self.spec.excitation.center == "home":
            lower[0] = upper[0] = self.home
        else:
            lower[0], upper[0] = limits.lower, limits.upper
        return lower.reshape(-1, order="F"), upper.reshape(-1, order="F")

    # --- one node's nonlinear functions, for the node-by-node derivatives -------------------

    def derivatives(self, slack: CriterionSlack, parameter: ca.MX, g: ca.MX, layout: Layout,
                    constraint_blocks: list[tuple[LimitBlock, ca.MX]], hessian: bool,
                    entry_factor: ca.MX | None = None) -> dict:
        """Ipopt's ``jac_g`` (and, when ``hessian``, ``hess_lag``) options, assembled node by node
        (:mod:`oed.design.joint_derivatives`).

        ``parameter``: the NLP's p (its first entry the Gramian scale s); ``layout``: where the
        blocks of w and g sit; ``entry_factor``: the nuisance scaling of each entry of vech G̃,
        an expression of p, or None."""
        options = {"jac_g": constraint_jacobian(self, slack, parameter, g, layout, constraint_blocks,
                                                entry_factor)}
        if hessian:
            options["hess_lag"] = lagrangian_hessian(self, slack, parameter, layout, constraint_blocks,
                                                     entry_factor)
        return options

    @property
    def node_function_options(self) -> dict:
        """With collision rows, common subexpressions are merged in the node derivative functions:
        their sphere terms share the forward kinematics, and a panda_com start took 15 % less
        (17.2 s against 20.1 s, same 185 iterations) for 3 s more build. Without them the build
        cost (1–5 s per problem) is not paid back."""
        return {"cse": True} if self.proxy is not None else {}

    def node_outputs(self):
        """One node's state z_k (SX, ``orders`` nq) and time t_k (SX), and what depends on them
        nonlinearly: vech of the node's information term, and the rows of each node limit
        (:attr:`node_limits` with a :attr:`~oed.design.limits.Limit.node`) by name."""
        nq = self.robot.nq
        zk, tk = ca.SX.sym("z_k", self.orders * nq), ca.SX.sym("t_k")
        state = zk[:3 * nq]
        position, omega, domega, specific_force, tau = self.robot.node_expressions(
            zk[:nq], zk[nq:2 * nq], zk[2 * nq:3 * nq])
        state_rate = zk[nq:] if self.orders == 4 else None
        node = NodeState(self, zk[:nq], state, state_rate, position, tau)
        outputs = {limit.name: limit.node(node) for limit in self.node_limits if limit.node is not None}
        if self.augmented is None:
            info = self.information.function(omega, domega, specific_force, ca.DM.zeros(3))
        else:
            if state_rate is not None:
                # d/dt of a function of (q, dq, ddq) is its directional derivative along (dq, ddq, dddq).
                ddomega = ca.jtimes(domega, state, state_rate)
                specific_force_rate = ca.jtimes(specific_force, state, state_rate)
            else:  # no effect reads the rates
                ddomega = specific_force_rate = ca.DM.zeros(3)
            info = self.augmented.function(omega, domega, ddomega, specific_force, specific_force_rate, tk)
        return zk, tk, info, outputs

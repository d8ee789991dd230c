"""The joint-space NLP's exact derivatives, assembled node by node.

The lifted node states make the nonlinear functions act on separate nodes, so the constraint
Jacobian and the Hessian of the Lagrangian are block sparse: small SX functions of one node
(:meth:`oed.design.joint_space.JointSpace.node_outputs`) differentiated once and mapped over
the nodes. CasADi's generic derivatives of the mapped graph are several times slower.
Symbolic construction only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from oed.design.layout import Layout
from oed.design.limits import LimitBlock
from oed.design.objective import CriterionSlack
from oed.model.gramian import vech

if TYPE_CHECKING:
    from oed.design.joint_space import JointSpace


def constraint_jacobian(space: JointSpace, slack: CriterionSlack, parameter: ca.MX, g: ca.MX, layout: Layout,
                         constraint_blocks: list[tuple[LimitBlock, ca.MX]],
                         entry_factor: ca.MX | None) -> ca.Function:
    """Jacobian of the constraints, assembled from per-node Jacobians.

    Rows: the criterion residual (per-node blocks of ∂vech(Hᵀ R⁻¹ H)/∂z_k, weighted),
    the slack rows, the lift ``z − B x`` (constant), rows linear in x (constant), and the
    torque and height rows (block diagonal in z). CasADi's generic Jacobian of the mapped
    graph is several times slower. ``parameter`` is the NLP's p, its first entry the
    Gramian scale s; ``entry_factor`` (n_tri,) the nuisance scaling of each entry of vech G,
    or None.
    """
    x, z = space.x, space.z
    scale = parameter[0]
    n_nodes = len(space.nodes)
    width = space.orders * space.robot.nq
    zk, tk, info, outputs = space.node_outputs()
    names = [block.name for block, _ in constraint_blocks if block.per_node]
    node_jacobian = ca.Function("node_jacobian", [zk, tk], [ca.jacobian(info, zk)] + [
        ca.jacobian(outputs[name], zk) for name in names], space.node_function_options)
    info_jac, *limit_jacs = node_jacobian.map(n_nodes)(ca.reshape(z, width, n_nodes), ca.DM(space.nodes).T)
    limit_jac = dict(zip(names, limit_jacs, strict=True))
    column_weights = ca.DM(np.repeat(space.weights, width)).T
    n_x, n_z, n_v, n_tri = layout.n_x, layout.n_z, layout.n_slack, layout.n_tri

    def per_node_rows(blocks: ca.MX, rows_per_node: int) -> ca.MX:
        return ca.horzcat(ca.MX(rows_per_node * n_nodes, n_x), ca.diagcat(*ca.horzsplit(blocks, width)),
                          ca.MX(rows_per_node * n_nodes, n_v))

    v = slack.variables
    weighted = info_jac * ca.repmat(column_weights, n_tri, 1)
    if entry_factor is not None:
        weighted = weighted * ca.repmat(entry_factor, 1, weighted.shape[1])
    parts = [
        ca.horzcat(ca.MX(n_tri, n_x), weighted / scale,
                   -ca.jacobian(vech(slack.matrix), v)),
        ca.horzcat(ca.MX(layout.n_slack_rows, n_x + n_z), ca.jacobian(slack.rows, v)),
        ca.horzcat(-space.lift, ca.DM.eye(n_z), ca.MX(n_z, n_v)),
    ]
    for block, expression in constraint_blocks:
        if block.name in limit_jac:
            parts.append(per_node_rows(limit_jac[block.name], block.channels))
        else:  # linear in x: a constant matrix
            constant = ca.Function("linear_rows", [x], [ca.jacobian(expression, x)])(np.zeros(n_x))
            parts.append(ca.horzcat(ca.DM(constant), ca.MX(constant.shape[0], n_z + n_v)))
    jacobian = ca.vertcat(*parts)
    w = ca.vertcat(x, z, v)
    return ca.Function("nlp_jac_g", [w, parameter], [g, jacobian], ["x", "p"], ["g", "jac_g_x"])

def lagrangian_hessian(space: JointSpace, slack: CriterionSlack, parameter: ca.MX, layout: Layout,
                        constraint_blocks: list[tuple[LimitBlock, ca.MX]],
                        entry_factor: ca.MX | None) -> ca.Function:
    """Exact Hessian of the Lagrangian, assembled node by node.

    The Lagrangian ``σ f + λᵀ g`` depends on the lifted node states only through
    ``Σ_k (w_k / s) μᵀ vech(Hᵀ R⁻¹ H)(z_k) + Σ_limits λ_kᵀ limit(z_k)`` (torque, torque
    rate, sensor height, collision proxy), so its Hessian in z is block diagonal with one
    block per node: a small SX Hessian mapped over the nodes. The criterion's slack
    variables add their own block (:meth:`~oed.design.objective.CriterionSlack.lagrangian_hessian`); x enters
    linearly. CasADi's generic Hessian of the same graph is several times slower.
    """
    n_nodes, width = len(space.nodes), space.orders * space.robot.nq
    zk, tk, info, outputs = space.node_outputs()
    names = [block.name for block, _ in constraint_blocks if block.per_node]
    channels = {block.name: block.channels for block, _ in constraint_blocks}
    info_weight = ca.SX.sym("c", layout.n_tri)
    multiplier_symbols = [ca.SX.sym(f"l_{name}", channels[name]) for name in names]
    lagrangian = ca.dot(info_weight, info) + sum(
        (ca.dot(lam, outputs[name]) for lam, name in zip(multiplier_symbols, names, strict=True)),
        ca.SX(0))
    node_hessian = ca.Function("node_hessian", [zk, tk, info_weight, *multiplier_symbols],
                               [ca.hessian(lagrangian, zk)[0]], space.node_function_options)
    w = ca.MX.sym("x", layout.n_w)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", layout.n_g)
    scale = parameter[0]
    mu = lam_g[layout.residual]

    def multipliers(name: str) -> ca.MX:
        return ca.reshape(lam_g[layout.limit(name)], channels[name], n_nodes)

    z = ca.reshape(w[layout.z], width, n_nodes)
    weighted_mu = mu if entry_factor is None else mu * entry_factor
    blocks = node_hessian.map(n_nodes)(z, ca.DM(space.nodes).T,
                                       weighted_mu @ ca.DM(space.weights).T / scale,
                                       *[multipliers(name) for name in names])
    hessian = ca.diagcat(ca.MX(layout.n_x, layout.n_x), *ca.horzsplit(blocks, width),
                         slack.lagrangian_hessian()(w[layout.slack], lam_f, mu, lam_g[layout.slack_rows]))
    return ca.Function("nlp_hess_l", [w, parameter, lam_f, lam_g], [ca.triu(hessian)],
                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])

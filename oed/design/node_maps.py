"""Constant sparse maps that assemble per-node derivative blocks into derivatives in x.

When a sum over quadrature nodes ``F(x) = Σ_k w_k f(v_k)`` depends on the decision vector
x only through node inputs ``v_k = B_k x`` (d,) that are linear in x, its derivatives are

    ∂F/∂x = Σ_k w_k J_k B_k,          ∇²(μᵀ F) = Σ_k w_k B_kᵀ Q_k B_k,

with ``J_k = ∂f/∂v (v_k)`` (m, d) and ``Q_k = ∇²_v μᵀ f (v_k)`` (d, d): small blocks that
one SX function mapped over the nodes computes. The sums are linear in the stacked blocks,
so each is one constant sparse matrix times their nonzeros. These helpers build those
matrices (numerics only, no CasADi graph); the design problem applies them in its graph.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class SparseAssembly:
    """``values = matrix @ vec(blocks)``: the nonzeros of a result with pattern ``sparsity``.

    Attributes:
        matrix: constant sparse DM (nnz, size of the stacked blocks).
        sparsity: pattern of the assembled result; ``values`` are its nonzeros in CasADi's
            column-major order.
    """

    matrix: ca.DM
    sparsity: ca.Sparsity

    def apply(self, blocks: ca.MX) -> ca.MX:
        """The assembled matrix (MX with ``sparsity``) from the stacked blocks (any shape)."""
        return ca.MX(self.sparsity, ca.mtimes(self.matrix, ca.vec(blocks)))


def _assemble(rows: np.ndarray, cols: np.ndarray, block_index: np.ndarray, values: np.ndarray,
              shape: tuple[int, int], n_blocks: int) -> SparseAssembly:
    """Sum ``values`` into entry (rows, cols) from stacked block nonzero ``block_index``."""
    keep = values != 0
    rows, cols, block_index, values = rows[keep], cols[keep], block_index[keep], values[keep]
    # CasADi stores nonzeros column by column, rows ascending within a column.
    keys, entry = np.unique(cols * shape[0] + rows, return_inverse=True)
    sparsity = ca.Sparsity.triplet(shape[0], shape[1], (keys % shape[0]).tolist(),
                                   (keys // shape[0]).tolist())
    n_entries = len(keys)
    pairs, where = np.unique(block_index * n_entries + entry, return_inverse=True)
    summed = np.bincount(where, weights=values, minlength=len(pairs))
    pattern = ca.Sparsity.triplet(n_entries, n_blocks, (pairs % n_entries).tolist(),
                                  (pairs // n_entries).tolist())
    return SparseAssembly(ca.DM(pattern, summed), sparsity)


def _node_columns(lift: np.ndarray, d: int):
    """Per node k: the node rows of the lift (d, n_x) and the columns they touch."""
    for k in range(lift.shape[0] // d):
        block = lift[k * d:(k + 1) * d]
        yield k, block, np.flatnonzero(np.any(block != 0, axis=0))


def jacobian_assembly(lift: np.ndarray, weights: np.ndarray, n_out: int) -> SparseAssembly:
    """``Σ_k w_k J_k B_k`` (n_out, n_x) from the blocks J stacked as (n_out, d N).

    Args:
        lift: B (d N, n_x), the node inputs ``v_k = B[k d:(k+1) d] x`` stacked node by node.
        weights: w (N,), the quadrature weights.
        n_out: m, the height of each J_k.
    """
    n_nodes = len(weights)
    d = lift.shape[0] // n_nodes
    rows, cols, index, values = [], [], [], []
    out = np.arange(n_out)
    for k, block, touched in _node_columns(lift, d):
        for s in range(d):
            coefficient = weights[k] * block[s, touched]  # (c,)
            rows.append(np.repeat(out, touched.size))
            cols.append(np.tile(touched, n_out))
            index.append(np.repeat(out + n_out * (k * d + s), touched.size))
            values.append(np.tile(coefficient, n_out))
    return _assemble(*(np.concatenate(a) for a in (rows, cols, index, values)),
                     (n_out, lift.shape[1]), n_out * d * n_nodes)


def hessian_assembly(lift: np.ndarray, weights: np.ndarray) -> SparseAssembly:
    """Upper triangle of ``Σ_k w_k B_kᵀ Q_k B_k`` (n_x, n_x) from Q stacked as (d, d N).

    Args:
        lift: B (d N, n_x), as in :func:`jacobian_assembly`.
        weights: w (N,), the quadrature weights.
    """
    n_nodes = len(weights)
    d = lift.shape[0] // n_nodes
    rows, cols, index, values = [], [], [], []
    for k, block, touched in _node_columns(lift, d):
        i, j = np.meshgrid(touched, touched, indexing="ij")
        upper = i <= j
        i, j = i[upper], j[upper]
        for r in range(d):
            for s in range(d):
                coefficient = weights[k] * block[r, i] * block[s, j]
                rows.append(i)
                cols.append(j)
                index.append(np.full(i.size, r + d * (k * d + s)))
                values.append(coefficient)
    n = lift.shape[1]
    return _assemble(*(np.concatenate(a) for a in (rows, cols, index, values)), (n, n), d * d * n_nodes)

"""The constant assembly maps against dense sums written out in numpy."""

from __future__ import annotations

import casadi as ca
import numpy as np

from oed.design.node_maps import hessian_assembly, jacobian_assembly


def _problem(seed: int = 0, n_nodes: int = 7, d: int = 3, n_x: int = 9):
    """A sparse random lift B (d N, n_x) with a few zeros per row, weights, blocks."""
    rng = np.random.default_rng(seed)
    lift = rng.normal(size=(d * n_nodes, n_x)) * (rng.uniform(size=(d * n_nodes, n_x)) < 0.4)
    return rng, lift, rng.uniform(0.1, 1.0, n_nodes)


def _evaluate(assembly, blocks: np.ndarray) -> np.ndarray:
    symbol = ca.MX.sym("b", *blocks.shape)
    return np.asarray(ca.densify(ca.Function("f", [symbol], [assembly.apply(symbol)])(blocks)))


def test_jacobian_assembly_equals_the_weighted_sum():
    rng, lift, weights = _problem()
    n_out, d = 4, 3
    blocks = rng.normal(size=(n_out, d * len(weights)))
    expected = sum(w * blocks[:, k * d:(k + 1) * d] @ lift[k * d:(k + 1) * d]
                   for k, w in enumerate(weights))
    np.testing.assert_allclose(_evaluate(jacobian_assembly(lift, weights, n_out), blocks), expected,
                               rtol=1e-12, atol=1e-12)


def test_hessian_assembly_equals_the_upper_triangle_of_the_weighted_sum():
    rng, lift, weights = _problem(seed=1)
    d = 3
    blocks = rng.normal(size=(d, d * len(weights)))
    blocks = blocks + np.hstack([blocks[:, k * d:(k + 1) * d].T for k in range(len(weights))])
    expected = sum(w * lift[k * d:(k + 1) * d].T @ blocks[:, k * d:(k + 1) * d] @ lift[k * d:(k + 1) * d]
                   for k, w in enumerate(weights))
    assembly = hessian_assembly(lift, weights)
    np.testing.assert_allclose(_evaluate(assembly, blocks), np.triu(expected), rtol=1e-12, atol=1e-12)
    # Only the upper triangle is stored.
    rows, cols = assembly.sparsity.get_triplet()
    assert all(r <= c for r, c in zip(rows, cols, strict=True))

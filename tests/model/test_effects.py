"""The effect registry: every effect's screening columns are the first-order change of its own
transform about "no effect", its design columns are the same derivative as the design sees it,
and the simulator's injected twins act in the registry's order."""

from __future__ import annotations

import numpy as np
import pytest

from oed.model.effects import ADDITIVE_ORDER, CHAIN, EFFECTS, MARGINALISABLE, TRANSFORM_ORDER, Context
from oed.model.effects.scale import scale_gauge
from oed.simulate.injected import INJECTED
from oed.spec.enums import Phase

RATE = 200.0
T = np.arange(0.0, 4.0, 1.0 / RATE) + 100.0  # a log that does not start at t = 0


def _prediction() -> np.ndarray:
    """A smooth wrench (M, 6): every axis a sum of two slow sines, none zero on average."""
    rng = np.random.default_rng(3)
    a, f, p = rng.uniform(0.5, 2, (2, 6)), rng.uniform(0.2, 1.5, (2, 6)), rng.uniform(0, 6, (2, 6))
    return 1.0 + sum(a[k] * np.sin(2 * np.pi * f[k] * T[:, None] + p[k]) for k in range(2))


NO_EFFECT = {"delay": np.zeros(1), "misalignment": np.zeros(3), "scale": np.zeros(6)}


@pytest.mark.parametrize("name", sorted(NO_EFFECT))
def test_screening_columns_are_central_differences_of_the_transform_at_no_effect(name):
    effect, ctx, p = EFFECTS[name], Context(T, RATE, T[0]), _prediction()
    columns = effect.screening_columns(p, ctx)
    h = 1e-5 if name != "delay" else 1e-5
    for k in range(effect.size):
        step = np.zeros(effect.size)
        step[k] = h
        difference = (effect.transform(NO_EFFECT[name] + step, p, ctx)
                      - effect.transform(NO_EFFECT[name] - step, p, ctx)) / (2 * h)
        inside = slice(5, -5)  # the delay's interpolation and the derivative's one-sided ends
        np.testing.assert_allclose(columns[inside, :, k], difference[inside], rtol=2e-3, atol=2e-3 * np.abs(p).max())


def test_additive_columns_are_offsets_from_the_logs_first_row():
    """Bias adds θ at every time; drift θ·(t − t₀), t₀ the log's first row (here 100 s, not 0)."""
    ctx = Context(T, RATE, T[0])
    theta = np.arange(1.0, 7.0)
    np.testing.assert_allclose(EFFECTS["bias"].columns(ctx) @ theta, np.tile(theta, (len(T), 1)))
    np.testing.assert_allclose(EFFECTS["drift"].columns(ctx) @ theta, np.outer(T - T[0], theta), atol=1e-12)


@pytest.mark.parametrize("phase", list(Phase))
@pytest.mark.parametrize("name", MARGINALISABLE)
def test_design_columns_equal_the_estimators_first_order_change(name, phase):
    """At one node: the design's H_n is the screening (or additive) column of the same effect on the
    phase's rows, through the gauge for scale (force gains with their geometric mean at 1)."""
    effect, ctx, p = EFFECTS[name], Context(T, RATE, 0.0), _prediction()
    rows = {Phase.COM: slice(0, 3), Phase.INERTIA: slice(3, 6), Phase.FULL: slice(0, 6)}[phase]
    k = 300
    rate = np.gradient(p, 1.0 / RATE, axis=0)
    n_out = rows.stop - rows.start
    design = np.asarray(effect.design_columns(phase, p[k, rows], rate[k, rows], T[k]), dtype=float).reshape(n_out, -1)
    if effect.linear:
        reference = effect.columns(ctx)[k][rows][:, rows]
    else:
        reference = effect.screening_columns(p, ctx)[k][rows]
        if name == "scale":
            reference = reference[:, rows] @ np.asarray(scale_gauge(phase))
        elif name == "delay":  # the screening's derivative is a smoothing stencil; the design's exact
            reference = -rate[k, rows][:, None]
    assert design.shape == (n_out, effect.design_size(phase))
    np.testing.assert_allclose(design, reference, rtol=1e-9, atol=1e-12)


def test_the_scale_gauge_keeps_the_force_gains_geometric_mean():
    """In the full phase the five directions move ln s with Σ ln s_force = 0; in com and inertia all three."""
    full = np.asarray(scale_gauge(Phase.FULL))
    np.testing.assert_allclose(full[:3].sum(axis=0), 0.0, atol=1e-15)
    assert np.linalg.matrix_rank(full) == 5 and np.linalg.matrix_rank(full[3:]) == 3
    np.testing.assert_array_equal(np.asarray(scale_gauge(Phase.COM)), np.eye(3))


def test_one_order_for_the_chain_the_estimator_and_the_simulator():
    assert tuple(e.name for e in CHAIN) == TRANSFORM_ORDER + ADDITIVE_ORDER
    assert list(INJECTED) == [e.name for e in CHAIN]  # the oracle's own statement of the order
    assert set(EFFECTS) == {e.name for e in CHAIN} and tuple(
        n for n in EFFECTS if n != "flexible") == MARGINALISABLE
    for effect in CHAIN:
        assert effect.cause and effect.units and effect.help_line().startswith(f"  {effect.name}")


def test_flexible_per_axis_screening_is_the_gain_derivative_of_a_fast_mode():
    """Several modes: ∂ logged_a / ∂ g_a at g = 0 is H ∗ p_a − p_a, which for a mode far above the
    motion is −p̈_a/ω² + 2ζ p⃛_a/ω³: the per-axis screening columns (2a, 2a + 1) with those
    coefficients, on axis a alone."""
    from oed.model.effects.flexible import theta_of

    effect, ctx, p = EFFECTS["flexible"], Context(T, RATE, T[0]), _prediction()
    columns = effect.screening_columns(p, ctx)
    f, zeta = 10.0, 0.1  # 7× the motion's fastest sine; the bilinear prewarping shifts 1/ω² by 1.7 %
    omega = 2 * np.pi * f
    for axis in (0, 4):
        gains = np.zeros(6)
        gains[axis] = 1.0
        difference = (effect.transform(theta_of([(f, zeta, gains)]), p, ctx)
                      - effect.transform(theta_of([(f, zeta, np.zeros(6))]), p, ctx))
        expected = columns[:, :, 2 * axis] / omega**2 + columns[:, :, 2 * axis + 1] * 2 * zeta / omega**3
        inside = slice(400, -10)  # past the mode's start-up ringing (12 time constants) and the ends
        np.testing.assert_allclose(difference[inside], expected[inside], atol=5e-2 * np.abs(expected).max())
        assert np.abs(np.delete(difference, axis, axis=1)).max() == 0.0


def test_flexible_one_mode_of_unit_gains_is_the_shared_mode():
    from oed.model.effects.flexible import theta_of, with_gains

    effect, ctx, p = EFFECTS["flexible"], Context(T, RATE, T[0]), _prediction()
    shared = np.array([np.log(3.0), np.log(0.05 / 0.95)])
    np.testing.assert_allclose(effect.transform(with_gains(shared), p, ctx), effect.transform(shared, p, ctx),
                               atol=1e-12)
    np.testing.assert_allclose(with_gains(shared), theta_of([(3.0, 0.05, np.ones(6))]))

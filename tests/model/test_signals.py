"""Signal tools against closed forms: fresh samples, resampling, zero-phase smoothing, shifts, the mode filter."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal as sps

from oed.model.signals import (
    derivative,
    flexible_filter,
    fresh_rows,
    lowpass,
    shift,
    signal_bandwidth,
    stream_on_grid,
    uniform_grid,
)


def test_fresh_rows_marks_sample_and_hold_repeats():
    values = np.array([[1, 2], [1, 2], [1, 3], [1, 3], [1, 3], [0, 0]], dtype=float)
    np.testing.assert_array_equal(fresh_rows(values), [True, False, True, False, False, True])


def test_stream_from_fresh_samples_has_no_lag():
    """A ramp held for 4 rows and put back on the grid from its fresh samples is the ramp itself:
    using the held values would lag it by 1.5 rows on average."""
    t = np.arange(400) / 100.0
    held = (t[(np.arange(400) // 4) * 4])[:, None]  # value of the last update, repeated
    on_grid, gap = stream_on_grid(t, held, t)
    interior = slice(0, 396)
    np.testing.assert_allclose(on_grid[interior, 0], t[interior], atol=1e-12)
    assert gap[interior].max() <= 0.02 + 1e-12  # half an update interval, between updates


def test_uniform_grid_from_uneven_rows():
    t = np.cumsum(np.r_[0.0, np.full(99, 0.01)])
    t = np.delete(t, [10, 11, 50])  # dropped rows
    grid = uniform_grid(t)
    np.testing.assert_allclose(np.diff(grid), 0.01, rtol=1e-9)
    assert grid[0] == t[0] and abs(grid[-1] - t[-1]) < 1e-9


def test_lowpass_is_zero_phase_and_differentiates_in_band():
    rate, f = 500.0, 1.5
    t = np.arange(5000) / rate
    x = np.sin(2 * np.pi * f * t) + 0.05 * np.random.default_rng(0).standard_normal(t.size)
    smooth = lowpass(x, rate, 10.0)
    inner = slice(500, -500)
    # the noise left in the 10 Hz band: 0.05 √(10 / 250) = 0.01 rms
    assert np.sqrt(np.mean((smooth - np.sin(2 * np.pi * f * t))[inner] ** 2)) < 0.015
    rate_of_change = derivative(smooth, rate)
    error = rate_of_change - 2 * np.pi * f * np.cos(2 * np.pi * f * t)
    assert np.sqrt(np.mean(error[inner] ** 2)) < 0.1 * 2 * np.pi * f
    # a delay would show as a phase: the cross-correlation peaks at lag 0
    lag = np.argmax(np.correlate(smooth[inner], np.sin(2 * np.pi * f * t)[inner], "full")) - (len(t[inner]) - 1)
    assert lag == 0


def test_signal_bandwidth_sees_the_motion_not_the_noise():
    rate = 1000.0
    t = np.arange(20000) / rate
    x = np.sin(2 * np.pi * 2.0 * t) + 1e-3 * np.random.default_rng(1).standard_normal(t.size)
    band = signal_bandwidth(x[:, None], rate)
    assert 2.0 <= band < 50.0


@pytest.mark.parametrize("frequency_fraction, tolerance", [(0.05, 1e-6), (0.1, 5e-5), (0.25, 2e-2)])
def test_fractional_shift_of_a_sinusoid(frequency_fraction, tolerance):
    """A sinusoid up to a quarter of the rate, shifted by 0.37 sample, against its closed form
    (linear interpolation would be off by 5 % at a tenth of the rate, 21 % at a quarter)."""
    rate = 10.0
    t = np.arange(400) / rate
    f = frequency_fraction * rate
    y = shift(np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t)]), 0.37)
    exact = np.column_stack([np.sin(2 * np.pi * f * (t - 0.037)), np.cos(2 * np.pi * f * (t - 0.037))])
    assert np.abs(y[20:-20] - exact[20:-20]).max() < tolerance


def test_whole_sample_shift_is_exact_and_constants_pass():
    x = np.random.default_rng(0).standard_normal((50, 3))
    np.testing.assert_array_equal(shift(x, 3.0)[3:], x[:-3])
    np.testing.assert_allclose(shift(np.full((50, 2), 2.5), 1.3), 2.5, rtol=1e-14)


def test_flexible_filter_against_continuous_simulation():
    """The bilinear mode filter against scipy's continuous-time lsim of H(s), and DC gain 1."""
    rate, f, zeta = 1000.0, 8.0, 0.1
    t = np.arange(4000) / rate
    x = (1.0 + np.sin(2 * np.pi * 3.0 * t) + 0.3 * np.sin(2 * np.pi * 11.0 * t))[:, None]
    y = flexible_filter(x, rate, f, zeta)
    omega = 2 * np.pi * f
    system = sps.lti([2 * zeta * omega, omega**2], [1, 2 * zeta * omega, omega**2]).to_ss()
    state = -np.linalg.solve(system.A, system.B[:, 0] * x[0, 0])
    _, reference, _ = sps.lsim(system, x[:, 0], t, X0=state)
    assert np.abs(y[:, 0] - reference).max() < 2e-3 * np.abs(reference - x[:, 0]).max() + 1e-3
    np.testing.assert_allclose(flexible_filter(np.full((500, 1), 3.0), rate, f, zeta), 3.0, atol=1e-12)


def test_lowpass_keeps_a_rest_at_the_ends():
    """A signal at rest at both ends low-passed far below its rate: the ends keep the rest value
    (the padding reflects the signal), where the filter's start-up would otherwise ring."""
    from oed.model.signals import lowpass

    rate, t = 100.0, np.arange(0.0, 10.0, 0.01)
    tau = np.clip((t - 2.0) / 6.0, 0.0, 1.0)
    x = 1.5 + 10 * tau**3 - 15 * tau**4 + 6 * tau**5  # at rest at 1.5 until 2 s, at 2.5 after 8 s
    y = lowpass(x[:, None], rate, 1.0)[:, 0]
    np.testing.assert_allclose(y[:100], 1.5, atol=1e-3)
    np.testing.assert_allclose(y[-100:], 2.5, atol=1e-3)

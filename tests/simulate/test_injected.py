"""The injected modes against the closed-form transfer function: a sinusoid through a hinge's mode
comes out, in steady state, scaled and shifted by 1 + g (H(jω) − 1), H(s) = (2ζω_n s + ω_n²)/(s² +
2ζω_n s + ω_n²); axes a hinge does not pass through are untouched."""

from __future__ import annotations

import numpy as np
import pytest

from oed.errors import SimulationError
from oed.simulate.injected import InjectedFlexible, InjectedModes, flexible_response, parse_effect

HINGES = (3.0, 0.05, 5.0, 0.1, 8.0, 0.2)


def _response(f_n, zeta, f):
    w, s = 2 * np.pi * f_n, 2j * np.pi * f
    return (2 * zeta * w * s + w * w) / (s * s + 2 * zeta * w * s + w * w)


def test_hinges_parse_to_three_modes_one_per_torque_axis():
    name, modes = parse_effect("hinges=" + ",".join(map(str, HINGES)))
    assert name == "flexible" and isinstance(modes, InjectedModes) and len(modes.modes) == 3
    for i, mode in enumerate(modes.modes):
        assert (mode.frequency_hz, mode.damping_ratio) == HINGES[2 * i:2 * i + 2]
        assert mode.gains == tuple(float(a == 3 + i) for a in range(6))
    _, same = parse_effect("flexible=" + ",".join(
        ",".join(map(str, (HINGES[2 * i], HINGES[2 * i + 1], *(float(a == 3 + i) for a in range(6)))))
        for i in range(3)))
    assert same == modes
    with pytest.raises(SimulationError, match="8 per mode"):
        parse_effect("flexible=3,0.1,1")


def test_a_sinusoid_through_the_hinges_follows_the_transfer_function():
    rate, f = 500.0, 4.0
    t = np.arange(0.0, 30.0, 1.0 / rate)
    wrench = np.tile(np.sin(2 * np.pi * f * t)[:, None], (1, 6))
    _, modes = parse_effect("hinges=" + ",".join(map(str, HINGES)))
    out = flexible_response(wrench, t, modes)
    late = t > 20.0  # the transients have decayed (ζω_n t ≥ 19)
    phasor = np.exp(2j * np.pi * f * t[late])
    for axis in range(6):
        measured = 2 * np.mean(out[late, axis] * np.conj(phasor))  # = -j × the complex gain of a sine
        expected = 1.0 if axis < 3 else _response(HINGES[2 * (axis - 3)], HINGES[2 * (axis - 3) + 1], f)
        assert measured * 1j == pytest.approx(expected, abs=2e-3)


def test_gains_scale_the_modes_share():
    rate = 400.0
    t = np.arange(0.0, 5.0, 1.0 / rate)
    wrench = np.column_stack([np.sin(2 * np.pi * 1.3 * t + k) + 0.5 for k in range(6)])
    gains = (0.0, 0.5, 1.0, 2.0, -1.0, 0.2)
    whole = flexible_response(wrench, t, InjectedFlexible(4.0, 0.1))
    part = flexible_response(wrench, t, InjectedFlexible(4.0, 0.1, gains))
    np.testing.assert_allclose(part, wrench + np.asarray(gains) * (whole - wrench), atol=1e-12)

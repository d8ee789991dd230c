"""Residual statistics against constructed residuals: colored noise passes the whiteness test, a model
error in the motion band fails it, a tone is a spectral peak, and r = −d ṗ gives back d."""

from __future__ import annotations

import numpy as np
from scipy import signal as sps

from oed.identify.residuals import cross_correlation, ljung_box, motion_band, spectral_peaks, whiteness

RATE = 500.0
SIGMA = np.ones(6)


def _noise(seed, n=10000, colored=False):
    e = np.random.default_rng(seed).standard_normal((n, 6))
    if colored:  # a sensor's own low-pass (2nd-order Butterworth at 60 Hz): correlated samples
        e = sps.lfilter(*sps.butter(2, 60.0, fs=RATE), e, axis=0)
        e /= e.std(axis=0)
    return e


def test_white_and_sensor_filtered_noise_pass():
    for seed in range(5):
        for colored in (False, True):
            assert whiteness(_noise(seed, colored=colored), SIGMA, RATE, 2.0).passed


def test_a_model_error_in_the_motion_band_fails():
    t = np.arange(10000) / RATE
    error = 0.2 * np.sin(2 * np.pi * 0.7 * t)[:, None] * np.ones(6)  # 0.2 σ: invisible by eye
    assert not whiteness(_noise(0, colored=True) + error, SIGMA, RATE, 2.0).passed


def test_ljung_box_on_the_thinned_residual_accepts_filtered_noise():
    noise = _noise(1, colored=True)
    assert ljung_box(noise[:, :1], kappa=1.0)[0] < 1e-6  # every sample: correlated
    result = whiteness(noise, SIGMA, RATE, 2.0)
    assert np.all(result.ljung_box_p > 1e-3)  # thinned to its effective sample size


def test_spectral_peak_of_a_tone():
    t = np.arange(10000) / RATE
    residual = _noise(2) + 0.3 * np.sin(2 * np.pi * 37.0 * t)[:, None]
    peaks = spectral_peaks(residual, SIGMA, RATE)
    assert abs(peaks[0]["frequency_hz"] - 37.0) < 0.2
    assert spectral_peaks(_noise(3), SIGMA, RATE) == []


def test_offset_from_the_correlation_with_the_rate_of_change():
    t = np.arange(10000) / RATE
    prediction = np.column_stack([np.sin(2 * np.pi * f * t) for f in (0.3, 0.5, 0.7, 1.1, 0.2, 0.9)])
    rate_of_change = np.gradient(prediction, 1 / RATE, axis=0)
    result = cross_correlation(-0.004 * rate_of_change, prediction, RATE)
    assert abs(result["offset_s"] - 0.004) < 1e-9


def test_motion_band_brackets_the_motion():
    t = np.arange(20000) / RATE
    wrench = np.column_stack([5 * np.sin(2 * np.pi * f * t) for f in (0.4, 0.8, 1.5, 0.5, 0.6, 0.7)])
    band = motion_band(wrench + 0.05 * _noise(4, 20000), np.full(6, 0.05), RATE)
    assert 1.5 <= band < 10.0

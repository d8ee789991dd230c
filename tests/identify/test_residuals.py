"""Residual statistics against constructed residuals: colored noise passes the whiteness test, a model
error in the motion band fails it, a tone is a spectral peak, and r = −d ṗ gives back d."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal as sps
from scipy import stats

from oed.identify.residuals import ALPHA, cross_correlation, ljung_box, motion_band, spectral_peaks, whiteness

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


def _reference_p_values(r, rate, f_motion, kappa):
    """The band test rebuilt from SciPy's periodogram: the motion band (0, f_m] against (f_m, 4 f_m],
    its mean ordinate F(2 n_m, 2 n_r), its largest ordinate Šidák over the n_m lines, the mean's
    z-test on N/κ samples, Bonferroni over the three."""
    freqs, power = sps.periodogram(r - r.mean(axis=0), fs=rate, axis=0)
    motion, reference = (freqs > 0) & (freqs <= f_motion), (freqs > f_motion) & (freqs <= 4 * f_motion)
    n_m, n_r = motion.sum(), reference.sum()
    floor = power[reference].mean(axis=0)
    ratio = power[motion].mean(axis=0) / floor
    p_band = stats.f.sf(ratio, 2 * n_m, 2 * n_r)
    p_line = 1.0 - (1.0 - stats.f.sf(power[motion].max(axis=0) / floor, 2, 2 * n_r)) ** n_m
    p_mean = 2 * stats.norm.sf(np.abs(r.mean(axis=0) / r.std(axis=0) * np.sqrt(len(r) / kappa)))
    return np.minimum(1.0, 3 * np.minimum(np.minimum(p_band, p_line), p_mean)), ratio


def test_the_whiteness_p_values_are_the_three_tests_bonferroni_corrected():
    t = np.arange(2000) / RATE
    for seed, tone in ((0, 0.0), (1, 0.0), (2, 0.06), (3, 0.1)):  # clean, and a borderline tone
        r = _noise(seed, 2000, colored=True) + tone * np.sin(2 * np.pi * 3.0 * t)[:, None] + 0.02
        result = whiteness(r, SIGMA, RATE, 5.0)
        expected, ratio = _reference_p_values(r, RATE, 5.0, result.kappa)
        assert result.reference_hz == 20.0
        np.testing.assert_allclose(result.power_ratio, ratio, rtol=1e-9)
        np.testing.assert_allclose(result.p_values, expected, rtol=1e-6, atol=1e-12)
        assert result.passed == bool(expected.min() >= ALPHA / 6)


def test_a_known_tone_gives_its_known_power_ratio():
    """A tone of amplitude A on a bin of the motion band puts A²/2 in one bin of width rate/N, an
    ordinate A² N / (2 rate) over white noise's 2 / rate: the band's mean ratio is 1 + A² N / (4 n_m)
    on average."""
    n, f_m = 4000, 5.0
    t = np.arange(n) / RATE
    n_m = int(np.floor(f_m * n / RATE))
    ratios = [whiteness(_noise(seed, n) + 0.3 * np.sin(2 * np.pi * 2.5 * t)[:, None], SIGMA, RATE, f_m).power_ratio
              for seed in range(4)]
    assert np.mean(ratios) == pytest.approx(1 + 0.3**2 * n / (4 * n_m), rel=0.1)


def test_the_false_alarm_rate_on_clean_colored_logs_is_within_the_level():
    """250 clean logs of colored noise: the test fires at most at ALPHA (Bonferroni over channels and
    parts is conservative), within the binomial band; each verdict is its six channels' smallest
    p-value against ALPHA / 6 (some of them fall between ALPHA / 6 and ALPHA)."""
    seeds, fired = 250, 0
    for seed in range(seeds):
        result = whiteness(_noise(seed, 512, colored=True), SIGMA, RATE, 8.0)
        assert result.passed == bool(result.p_values.min() >= ALPHA / 6)
        fired += not result.passed
    assert fired <= stats.binom.isf(1e-3, seeds, ALPHA), fired

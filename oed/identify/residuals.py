"""Residual analysis: whiteness, spectra, cross-correlations. Numeric only.

A residual is the measured minus the predicted wrench, (M, 6) on a uniform grid.
Real sensors low-pass filter their output, and resampled sample-and-hold streams
are smooth between updates, so even a perfect model leaves a residual whose
samples are correlated over a few periods. Two consequences:

* the plain Ljung–Box test on every sample rejects a perfect model; the decision here
  is instead a **band test**: model errors live where the motion lives, so the
  residual's mean periodogram ordinate in the motion band (0, f_m] is compared with
  the band just above it, (f_m, 4 f_m]. Under "only sensor noise" the spectrum is
  smooth across both, and the ratio of mean ordinates follows an F distribution with
  (2 n_m, 2 n_r) degrees of freedom; a model error puts power in the motion band. A
  periodic motion leaves its errors on a few spectral lines, so the largest ordinate of
  the motion band is tested too (each ordinate over the reference mean is F(2, 2 n_r)),
  and so is the residual's mean (zero for noise; a z-test with N/κ effective samples,
  since the spectrum leaves the mean out); the channel's p-value is three times the
  smallest of the three (Bonferroni);
  Ljung–Box is reported too, on the residual thinned to its effective sample size;
* covariances are inflated by the integrated autocorrelation time κ
  (:func:`integrated_autocorrelation_time`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal as sps
from scipy import stats

from oed.model.signals import band_power, derivative

#: Family-wise significance level of every test in the loop (whiteness, effect evidence).
ALPHA = 0.01
LJUNG_BOX_LAGS = 20
#: Share of the predicted wrench's variance (detrended) that the motion band holds.
MOTION_BAND_FRACTION = 0.999


def integrated_autocorrelation_time(x: np.ndarray, max_lag: int | None = None) -> float:
    """κ = 1 + 2 Σ ρ_k (samples), averaged over the channels of x (n, k); ≥ 1.

    The sum runs over the initial positive sequence of the autocorrelation ρ (it stops at
    the first lag where ρ turns negative), a standard truncation for noisy estimates.
    """
    x = np.asarray(x, dtype=float).reshape(len(x), -1)
    n = len(x)
    if n < 4:
        return 1.0
    max_lag = min(n // 4, 2000) if max_lag is None else max_lag
    acf = autocorrelation(x, max_lag)
    kappas = []
    for c in range(acf.shape[1]):
        rho = acf[1:, c]
        stop = np.argmax(rho <= 0) if np.any(rho <= 0) else len(rho)
        kappas.append(1.0 + 2.0 * rho[:stop].sum())
    return float(max(np.mean(kappas), 1.0))


def motion_band(prediction: np.ndarray, sigma: np.ndarray, rate: float) -> float:
    """f_m (Hz): the frequency below which the predicted wrench (M, 6), whitened by σ (6,), has
    :data:`MOTION_BAND_FRACTION` of the power of its variations: where the motion, and so any
    model error, lives. From the prediction, not the measured wrench, so the sensor's own
    (possibly colored) noise does not move it. At least two periodogram bins, at most 0.2 × rate."""
    # a Hann window: a motion that is not periodic in the window would leak power up the band
    freqs, power = sps.periodogram(sps.detrend(prediction / sigma, axis=0), fs=rate, axis=0, window="hann")
    cumulative = np.cumsum(power.sum(axis=1))
    resolution = rate / len(prediction)
    if cumulative[-1] <= 0:
        return float(2 * resolution)
    f = float(freqs[min(np.searchsorted(cumulative, MOTION_BAND_FRACTION * cumulative[-1]), len(freqs) - 1)])
    return float(np.clip(f, 2 * resolution, 0.2 * rate))


@dataclass(frozen=True)
class Whiteness:
    """The band test: p-value per channel (6,), the bands (Hz), and the verdict at :data:`ALPHA`."""

    p_values: np.ndarray
    power_ratio: np.ndarray
    motion_hz: float
    reference_hz: float
    passed: bool
    ljung_box_p: np.ndarray  # (6,) Ljung–Box on the thinned residual, for information
    kappa: float

    def as_dict(self) -> dict:
        return {"test": "zero mean and flat spectrum in the motion band (Bonferroni over three tests)",
                "passed": self.passed, "alpha": ALPHA,
                "p_values": self.p_values.tolist(), "power_ratio": self.power_ratio.tolist(),
                "motion_band_hz": self.motion_hz, "reference_band_hz": self.reference_hz,
                "ljung_box_p_thinned": self.ljung_box_p.tolist(), "autocorrelation_time_samples": self.kappa}


def whiteness(residual: np.ndarray, sigma: np.ndarray, rate: float, f_motion: float) -> Whiteness:
    """Band test of a residual (M, 6) whitened by σ (6,); see the module doc."""
    r = residual / sigma
    f_reference = min(4.0 * f_motion, 0.5 * rate)
    bands = band_power(r, rate, f_motion, f_reference)
    reference = np.maximum(bands.reference, 1e-300)
    ratio = bands.motion / reference
    dof_reference = 2 * max(bands.reference_bins, 1)
    p_band = stats.f.sf(ratio, 2 * bands.motion_bins, dof_reference)
    # the largest ordinate too: a periodic motion leaves its model errors on a few lines
    p_line = -np.expm1(bands.motion_bins * np.log1p(-stats.f.sf(bands.peak / reference, 2, dof_reference)))
    kappa = integrated_autocorrelation_time(r)
    # and the mean, which the spectrum leaves out: zero for noise, with N/κ effective samples
    z = r.mean(axis=0) / np.maximum(r.std(axis=0), 1e-300) * np.sqrt(len(r) / kappa)
    p_mean = 2.0 * stats.norm.sf(np.abs(z))
    p = np.minimum(1.0, 3.0 * np.minimum(np.minimum(p_band, p_line), p_mean))  # Bonferroni over three
    passed = bool(np.min(p) >= ALPHA / r.shape[1])
    return Whiteness(p_values=p, power_ratio=ratio, motion_hz=f_motion, reference_hz=f_reference,
                     passed=passed, ljung_box_p=ljung_box(r, kappa), kappa=kappa)


def ljung_box(x: np.ndarray, kappa: float, lags: int = LJUNG_BOX_LAGS) -> np.ndarray:
    """Ljung–Box p-values (k,) of x (n, k) thinned to every ⌈κ⌉-th sample (its effective sample size)."""
    step = max(int(np.ceil(kappa)), 1)
    y = x[::step] - x[::step].mean(axis=0)
    n = len(y)
    lags = min(lags, n // 4)
    if lags < 1:
        return np.ones(x.shape[1])
    denominator = np.sum(y * y, axis=0)
    q = np.zeros(x.shape[1])
    for k in range(1, lags + 1):
        rho = np.sum(y[k:] * y[:-k], axis=0) / np.maximum(denominator, 1e-300)
        q += rho**2 / (n - k)
    return stats.chi2.sf(n * (n + 2) * q, lags)


def spectral_peaks(residual: np.ndarray, sigma: np.ndarray, rate: float, count: int = 5) -> list[dict]:
    """Frequencies where the whitened residual's periodogram stands significantly above its background.

    The background is a running median over 31 bins; a peak is significant when the sum of
    the six channels' ordinates exceeds the Gamma(6) quantile at ALPHA / (number of bins).
    Returns up to ``count`` peaks, strongest first: {frequency_hz, ratio}.
    """
    r = residual / sigma
    freqs, power = sps.periodogram(r - r.mean(axis=0), fs=rate, axis=0)
    total = power.sum(axis=1)[1:]
    freqs = freqs[1:]
    if len(total) < 64:
        return []
    background = np.asarray(_running_median(total, 31))
    # median of Gamma(k, 1)/k for k channels, to turn the running median into a mean
    k = r.shape[1]
    background = background / (stats.gamma.median(k) / k)
    ratio = total / np.maximum(background, 1e-300)
    threshold = stats.gamma.isf(ALPHA / len(total), k) / k
    candidates, _ = sps.find_peaks(ratio, height=threshold)
    order = candidates[np.argsort(ratio[candidates])[::-1]][:count]
    return [{"frequency_hz": float(freqs[i]), "ratio": float(ratio[i])} for i in order]


def _running_median(x: np.ndarray, width: int) -> np.ndarray:
    from scipy.ndimage import median_filter

    return median_filter(x, size=width, mode="nearest")


def cross_correlation(residual: np.ndarray, prediction: np.ndarray, rate: float) -> dict:
    """Correlation of the residual with the predicted wrench and with its time derivative, per channel.

    A residual that correlates with ṗ is the signature of a time offset (r ≈ −d ṗ); with p
    itself, of a gain. ``offset_s`` is the offset that correlation implies, the least-squares
    ``d = −⟨r, ṗ⟩ / ⟨ṗ, ṗ⟩`` over all channels (positive when the wrench lags); a peak search
    over shifted copies is too flat on slow motions to be read to a millisecond.
    """
    rate_of_change = derivative(prediction, rate)

    def corr(a, b):
        a = a - a.mean(axis=0)
        b = b - b.mean(axis=0)
        return (np.sum(a * b, axis=0) / np.sqrt(np.maximum(np.sum(a * a, axis=0) * np.sum(b * b, axis=0),
                                                              1e-300))).tolist()

    centred = rate_of_change - rate_of_change.mean(axis=0)
    offset = -float(np.sum((residual - residual.mean(axis=0)) * centred) / max(np.sum(centred**2), 1e-300))
    return {"with_prediction": corr(residual, prediction),
            "with_rate_of_change": corr(residual, rate_of_change), "offset_s": offset}


def autocorrelation(x: np.ndarray, max_lag: int) -> np.ndarray:
    """Normalised autocorrelation (max_lag + 1, k) of x (n, k)."""
    x = np.asarray(x, dtype=float).reshape(len(x), -1)
    x = x - x.mean(axis=0)
    size = 1 << int(np.ceil(np.log2(2 * len(x))))
    spectrum = np.fft.rfft(x, size, axis=0)
    acf = np.fft.irfft(spectrum * np.conj(spectrum), size, axis=0)[:max_lag + 1]
    return acf / np.maximum(acf[:1], 1e-300)

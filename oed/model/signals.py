"""Numeric signal tools: fresh samples, a uniform grid, zero-phase smoothing, the mode filter.

Numeric only (numpy and scipy.signal); no symbols, no robot. Every filter here
is zero-phase (applied forwards and backwards), so it delays nothing; the one
causal filter, :func:`flexible_filter`, is a physical model, not a smoother.

Conventions: a signal is an array (N, ...) along time on a uniform grid of
``rate`` Hz unless the function says otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal as sps

#: Order of the Butterworth low-pass used (forwards and backwards) to smooth kinematics.
SMOOTHING_ORDER = 4
#: Frequency bins averaged to estimate a power spectral density from one periodogram.
SPECTRUM_BINS = 16
#: A smoothed PSD counts as signal where it exceeds the noise floor by this factor (20 dB).
#: With 16 bins averaged, the estimate's relative standard deviation is 1/4, so a floor
#: ordinate crossing 100× has negligible probability: the rule is about noise, not about
#: any particular simulator.
SIGNAL_OVER_FLOOR = 100.0
#: Length of the reflection that pads a zero-phase low-pass, in periods of its cutoff.
PAD_PERIODS = 3
#: Samples on each side of the Lagrange interpolation of :func:`shift`.
SHIFT_TAPS = 4


def fresh_rows(values: np.ndarray) -> np.ndarray:
    """Rows (N,) bool where a stream holds a new value rather than repeating the previous row.

    Real loggers that read streams from a key-value store write the last value again
    until the stream updates (sample-and-hold). A repeat is a row whose every column
    equals the previous row's exactly; the first row is always fresh.
    """
    values = np.asarray(values, dtype=float).reshape(len(values), -1)
    fresh = np.ones(len(values), dtype=bool)
    fresh[1:] = np.any(values[1:] != values[:-1], axis=1)
    return fresh


def uniform_grid(t: np.ndarray) -> np.ndarray:
    """A uniform time grid (M,) s over [t₀, t_end] at the median row interval of ``t``."""
    step = float(np.median(np.diff(t)))
    count = int(np.floor((t[-1] - t[0]) / step + 1e-9)) + 1
    return t[0] + step * np.arange(count)


def resample(t: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Linear interpolation of ``values`` (N, k) at times t (N,) onto ``grid`` (M,): (M, k).

    Linear interpolation is symmetric in time, so it adds no delay. Outside the span of
    ``t`` the end values are held. One sample gives a constant.
    """
    values = np.asarray(values, dtype=float).reshape(len(t), -1)
    if len(t) == 1:
        return np.repeat(values, len(grid), axis=0)
    return np.column_stack([np.interp(grid, t, values[:, j]) for j in range(values.shape[1])])


def stream_on_grid(t: np.ndarray, values: np.ndarray, grid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A log stream on the grid from its fresh samples only: (values (M, k), gap (M,) s).

    ``gap`` is the distance from each grid time to the nearest fresh sample, so that
    callers can leave out stretches where a stream was silent (dropped rows).
    """
    fresh = fresh_rows(values)
    times = t[fresh]
    on_grid = resample(times, np.asarray(values)[fresh], grid)
    index = np.clip(np.searchsorted(times, grid), 1, max(len(times) - 1, 1))
    after = times[np.minimum(index, len(times) - 1)]
    nearest = np.minimum(np.abs(grid - times[index - 1]), np.abs(after - grid))
    return on_grid, nearest


def smoothed_psd(x: np.ndarray, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """One-sided PSD of x (N, k), summed over channels, averaged over bins: (freqs (F,), psd (F,)).

    The mean and linear trend of each channel are removed and a Hann window applied;
    neighbouring periodogram ordinates are averaged in groups of :data:`SPECTRUM_BINS`.
    """
    x = np.asarray(x, dtype=float).reshape(len(x), -1)
    freqs, power = sps.periodogram(sps.detrend(x, axis=0), fs=rate, window="hann", axis=0)
    power = power.sum(axis=1)
    groups = max(len(freqs) // SPECTRUM_BINS, 1)
    used = groups * SPECTRUM_BINS if len(freqs) >= SPECTRUM_BINS else len(freqs)
    f = freqs[:used].reshape(groups, -1).mean(axis=1)
    p = power[:used].reshape(groups, -1).mean(axis=1)
    return f, p


def signal_bandwidth(x: np.ndarray, rate: float) -> float:
    """Highest frequency (Hz) at which x (N, k) stands clearly above its own noise floor.

    The floor is the median smoothed PSD over the upper half of the band (where a
    motion has no power left); the bandwidth is the highest frequency whose smoothed PSD
    exceeds :data:`SIGNAL_OVER_FLOOR` times that floor. A noise-free signal has a floor
    at rounding level and keeps (nearly) its whole band.
    """
    f, p = smoothed_psd(x, rate)
    if len(f) < 4 or not np.any(p > 0):
        return 0.5 * rate
    floor = float(np.median(p[len(p) // 2:]))
    above = np.nonzero(p > SIGNAL_OVER_FLOOR * max(floor, np.finfo(float).tiny))[0]
    if len(above) == 0:
        return float(f[1])
    return float(min(f[above[-1]] + (f[1] - f[0]), 0.5 * rate))


def noise_floor(x: np.ndarray, rate: float) -> float:
    """Noise PSD level (unit²/Hz, summed over channels) of x (N, k): the median over the upper half band."""
    f, p = smoothed_psd(x, rate)
    return float(np.median(p[len(p) // 2:])) if len(p) >= 2 else 0.0


def lowpass(x: np.ndarray, rate: float, cutoff: float, padtype: str = "odd") -> np.ndarray:
    """Zero-phase Butterworth low-pass of x (N, ...) along time; cutoff in Hz.

    No filtering when the cutoff is at or above 0.45 × rate (nothing to remove) or the
    signal is too short for the filter's padding. ``padtype``: ``odd`` (the default) or
    ``even`` reflection; where the two differ, the output depends on the padding
    (:func:`oed.identify.kinematics.log_motion` leaves such samples out).
    """
    x = np.asarray(x, dtype=float)
    if cutoff >= 0.45 * rate or len(x) < 3 * (SMOOTHING_ORDER + 1) * 2:
        return x.copy()
    sos = sps.butter(SMOOTHING_ORDER, cutoff, fs=rate, output="sos")
    # padded by an odd (point) reflection PAD_PERIODS periods of the cutoff long: it continues the
    # value and the slope at each end, so a log at rest at its ends is filtered as if the rest went
    # on, and the filter's start-up transient falls in the padding, not in the log
    padlen = int(min(len(x) - 1, max(PAD_PERIODS * np.ceil(rate / cutoff), 3 * (2 * len(sos) + 1))))
    return sps.sosfiltfilt(sos, x, axis=0, padtype=padtype, padlen=padlen)


def derivative(x: np.ndarray, rate: float) -> np.ndarray:
    """Time derivative of x (N, ...) on a uniform grid: second-order central differences."""
    return np.gradient(np.asarray(x, dtype=float), 1.0 / rate, axis=0)


def shift(x: np.ndarray, delay_samples: float) -> np.ndarray:
    """``y[i] = x(i − delay_samples)``: x (N, ...) delayed by a fractional number of samples.

    Lagrange interpolation through :data:`SHIFT_TAPS` samples a side (a degree 2·taps − 1
    polynomial: maximally flat at low frequency, error ~ (ωh)^(2·taps)), where linear
    interpolation would low-pass a 10 Hz log's motion by several percent. Integer shifts are
    exact. Samples beyond the ends repeat the end values.
    """
    x = np.asarray(x, dtype=float)
    n = len(x)
    if n <= 1:
        return x.copy()
    whole = int(np.floor(-delay_samples))  # y[i] = x(i + whole + u), 0 ≤ u < 1
    u = -delay_samples - whole
    index = np.arange(n) + whole
    if u == 0.0:
        return x[np.clip(index, 0, n - 1)].copy()
    taps = np.arange(-SHIFT_TAPS + 1, SHIFT_TAPS + 1)
    weights = np.array([np.prod([(u - k) / (j - k) for k in taps if k != j]) for j in taps])
    # the samples every tap reads, ends repeated, taken once: tap t of y[i] is extended[i + t]
    extended = x[np.clip(np.arange(n + len(taps) - 1) + whole + taps[0], 0, n - 1)]
    result = np.zeros_like(x)
    for t, weight in enumerate(weights):
        if weight != 0.0:
            result += weight * extended[t:t + n]
    return result


def flexible_filter(x: np.ndarray, rate: float, frequency_hz: float, damping_ratio: float,
                    initial_state: np.ndarray | None = None) -> np.ndarray:
    """The wrench transmitted by a spring–damper mount: x (N, ...) through a causal 2nd-order mode.

    ``H(s) = (2 ζ ω s + ω²) / (s² + 2 ζ ω s + ω²)``, ω = 2π f: the force that a spring and a
    damper in parallel (Kelvin–Voigt) pass to a mass whose rigid wrench is x. DC gain 1,
    so static loads pass unchanged; ``H − 1 ≈ −s²/ω²`` at low frequency, so unlike a
    sensor low-pass it does not look like a delay. Discretised by the bilinear transform,
    prewarped at ω, starting at rest in the steady state of the first sample, or from
    ``initial_state`` (2, ...): the filter's two (direct form II transposed) states.
    """
    x = np.asarray(x, dtype=float)
    frequency = min(frequency_hz, 0.49 * rate)
    omega = 2.0 * rate * np.tan(np.pi * frequency / rate)  # prewarped rad/s
    # bilinear transform s = K (1 − z⁻¹)/(1 + z⁻¹), K = 2·rate, of (b1 s + b0)/(s² + a1 s + a0)
    K = 2.0 * rate
    b1 = a1 = 2.0 * damping_ratio * omega
    b0 = a0 = omega**2
    b = np.array([b1 * K + b0, 2.0 * b0, b0 - b1 * K])
    a = np.array([K * K + a1 * K + a0, 2.0 * (a0 - K * K), K * K - a1 * K + a0])
    b, a = b / a[0], a / a[0]
    # steady state for a constant input x₀ (DC gain 1): direct form II transposed states
    if initial_state is None:
        zi = np.array([1.0 - b[0], b[2] - a[2]]).reshape((-1,) + (1,) * (x.ndim - 1)) * x[:1]
    else:
        zi = np.asarray(initial_state, dtype=float)
    y, _ = sps.lfilter(b, a, x, axis=0, zi=zi)
    return y


@dataclass(frozen=True)
class BandPower:
    """Periodogram ordinates of a residual in the motion band and in the band above it."""

    motion: np.ndarray  # (k,) mean ordinate per channel in (0, f_motion]
    peak: np.ndarray  # (k,) largest ordinate per channel in (0, f_motion]
    reference: np.ndarray  # (k,) mean ordinate per channel in (f_motion, f_reference]
    motion_bins: int
    reference_bins: int


def band_power(x: np.ndarray, rate: float, f_motion: float, f_reference: float) -> BandPower:
    """Mean periodogram ordinates of x (N, k) per channel in (0, f_motion] and (f_motion, f_reference]."""
    x = np.asarray(x, dtype=float).reshape(len(x), -1)
    freqs, power = sps.periodogram(x - x.mean(axis=0), fs=rate, window="boxcar", axis=0)
    motion = (freqs > 0) & (freqs <= f_motion)
    reference = (freqs > f_motion) & (freqs <= f_reference)
    return BandPower(power[motion].mean(axis=0), power[motion].max(axis=0), power[reference].mean(axis=0),
                     int(motion.sum()), int(reference.sum()))

"""Every figure of oed. matplotlib is imported lazily.

Figures are ``matplotlib.figure.Figure`` objects made without pyplot, so drawing one neither
switches the backend nor touches pyplot's global state: a notebook keeps its inline backend
and can show the returned figure. Each function writes its file(s) and returns the figure.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def _subplots(*args, figsize, **kwargs):
    """A pyplot-free ``Figure`` and its axes (as ``plt.subplots`` returns them)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*args, **kwargs)


def _line(**kwargs):
    from matplotlib.lines import Line2D

    return Line2D([], [], **kwargs)


def gramian_spectrum(path: Path, optimal: list[float], initial: list[float], names: list[str],
                     random_lambda_min: list[float]) -> Figure:
    """Eigenvalues of G, optimal vs its initial guess, and λ_min of every start (log scale)."""
    fig, (left, right) = _subplots(1, 2, figsize=(11, 4.2))
    index = np.arange(len(optimal))
    left.bar(index - 0.2, np.maximum(initial, 1e-300), 0.4, label="initial guess")
    left.bar(index + 0.2, optimal, 0.4, label="optimal")
    left.set_yscale("log")
    left.set_xticks(index, [f"λ{i + 1}" for i in index])
    left.set_ylabel("eigenvalue of G (whitened)")
    left.set_title("Gramian spectrum, ascending")
    positive = [v for v in (*initial, *optimal) if v > 0]
    if positive:  # room above the bars for the legend
        left.set_ylim(min(positive) / 3, max(positive) * 30)
    left.legend(loc="upper left", fontsize=8, ncol=2)
    starts = np.arange(len(random_lambda_min))
    right.scatter(starts, np.maximum(random_lambda_min, 1e-300), label="random start", marker="o")
    right.axhline(optimal[0], color="C1", label="optimal λ_min")
    right.set_yscale("log")
    values = [v for v in (*random_lambda_min, optimal[0]) if v > 0]
    if values:  # a log axis around every value, even with one start
        right.set_ylim(min(values) / 3, max(values) * 3)
    right.set_xticks(starts)
    right.set_xlabel("start")
    right.set_ylabel("λ_min(G)")
    right.set_title("λ_min: optimal vs each random start")
    right.legend(loc="center right", fontsize=8)
    fig.suptitle(f"parameters: {', '.join(names)}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return fig


def joint_trajectories(path: Path, t: np.ndarray, series: dict[str, np.ndarray],
                       limits: dict[str, tuple[np.ndarray, np.ndarray]],
                       margined: dict[str, tuple[np.ndarray, np.ndarray]] | None = None,
                       channels: list[str] | None = None) -> Figure:
    """One row per quantity (position, velocity, …), one column per channel (joint, or ωx, ωy, ωz):
    the limit dashed, the margined limit the design keeps dotted. A quantity with one channel
    (the sensor height) is drawn in the first column of its row."""
    margined = margined or {}
    rows = list(series)
    n_channels = max(values.shape[1] for values in series.values())
    channels = channels or [f"joint {j + 1}" for j in range(n_channels)]
    fig, axes = _subplots(len(rows), n_channels, figsize=(2.2 * n_channels, 1.8 * len(rows) + 0.5),
                             sharex=True, squeeze=False)
    for r, name in enumerate(rows):
        for j in range(n_channels):
            ax = axes[r, j]
            if j >= series[name].shape[1]:
                ax.axis("off")
                continue
            ax.plot(t, series[name][:, j], lw=1)
            for bounds, style in ((limits.get(name), "--"), (margined.get(name), ":")):
                if bounds is not None:
                    for bound in (bounds[0][j], bounds[1][j]):
                        if np.isfinite(bound):
                            ax.axhline(bound, color="k", ls=style, lw=0.8)
            if r == 0:
                ax.set_title(channels[j], fontsize=9)
            if j == 0:
                ax.set_ylabel(name, fontsize=9)
            ax.tick_params(labelsize=7)
    axes[-1, n_channels // 2].set_xlabel("t [s]")
    handles = [_line(color="k", ls="--", lw=0.8, label="limit")]
    if margined:
        handles.append(_line(color="k", ls=":", lw=0.8, label="limit with the design's margin"))
    fig.legend(handles=handles, loc="upper right", fontsize=8, ncol=len(handles))
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.savefig(path, dpi=100)
    return fig


def campaign_figure(paths: list[Path], random, optimal, threshold: float, unit: str,
                    convergence_medians: dict[str, float | None] | None = None) -> Figure:
    """The seed paper's Fig. 1: λ_max(P) over time, final error per axis, error norm over time.

    ``random``/``optimal``: lists of :class:`oed.simulate.compare.MovementOutcome`; lines are medians
    across movements and bands the interquartile range, as in summary.json.
    ``convergence_medians``: summary.json's median convergence times (None: never), drawn as
    vertical lines; a movement that never stays under the threshold counts as never.
    """
    fig, (left, middle, right) = _subplots(1, 3, figsize=(15, 4.2))
    colours = {"random": "C0", "optimal": "C1"}
    for name, outcomes in (("random", random), ("optimal", optimal)):
        t = outcomes[0].t
        for ax, field in ((left, "lambda_max_P"), (right, "error_norm")):
            series = np.array([getattr(o, field) for o in outcomes])
            low, high = np.percentile(series, [25, 75], axis=0)
            ax.plot(t, np.median(series, axis=0), color=colours[name], label=f"{name} (median, IQR)")
            ax.fill_between(t, low, high, color=colours[name], alpha=0.25)
        never = sum(o.convergence_time_s is None for o in outcomes)
        median = (convergence_medians or {}).get(name)
        suffix = f", {never} of {len(outcomes)} never" if never else ""
        if median is not None:
            right.axvline(median, color=colours[name], ls=":",
                          label=f"{name}: median time to stay < {threshold:g} {unit}: {median:.2f} s{suffix}")
        elif convergence_medians is not None:
            right.plot([], [], color=colours[name], ls=":",
                       label=f"{name}: the median movement never stays < {threshold:g} {unit}{suffix}")
    left.set_yscale("log")
    left.set_xlabel("t [s]")
    left.set_ylabel("λ_max(P)")
    left.set_title("largest posterior variance")
    left.legend(fontsize=8)
    errors = {name: np.array([o.error_final for o in outcomes]) for name, outcomes in
              (("random", random), ("optimal", optimal))}
    n_axes = errors["random"].shape[1]
    index = np.arange(n_axes)
    for offset, name in ((-0.2, "random"), (0.2, "optimal")):
        values = np.abs(errors[name])
        median = np.median(values, axis=0)
        low, high = np.percentile(values, [25, 75], axis=0)
        middle.bar(index + offset, median, 0.4, color=colours[name], label=name,
                   yerr=[np.maximum(median - low, 0), np.maximum(high - median, 0)], capsize=3)
    medians = np.r_[np.median(np.abs(errors["random"]), axis=0), np.median(np.abs(errors["optimal"]), axis=0)]
    positive = medians[medians > 0]
    if positive.size and positive.max() > 10 * positive.min():  # both designs' bars stay visible
        middle.set_yscale("log")
    labels = ["x", "y", "z"] if n_axes == 3 else [str(i + 1) for i in index]
    middle.set_xticks(index, labels)
    middle.set_ylabel(f"final |error| [{unit}]")
    middle.set_title("final error per axis (median, IQR)")
    middle.legend(fontsize=8)
    right.axhline(threshold, color="k", lw=0.8, label=f"threshold {threshold:g} {unit}")
    right.set_yscale("log")
    right.set_xlabel("t [s]")
    right.set_ylabel(f"‖error‖ [{unit}]")
    right.set_title("convergence")
    right.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=1)
    fig.tight_layout()
    for path in paths:
        fig.savefig(path, dpi=110)
    return fig


def diagnosis_residuals(path: Path, t: np.ndarray, before: np.ndarray, after: np.ndarray,
                        holdout_start: float) -> Figure:
    """Residual wrench (M, 6) over time, rigid body alone vs with the effects found; hold-out shaded."""
    # each panel on its own axes, limited to the 0.5–99.5 % quantiles (with a margin): a transient
    # of one model must not flatten every other residual to a line at 0
    fig, axes = _subplots(2, 2, figsize=(12, 6), sharex=True)
    labels = (("fx", "fy", "fz"), ("τx", "τy", "τz"))
    panels = ((before, "rigid body alone"), (after, "with the effects found"))
    for column, (residual, title) in enumerate(panels):
        for row, (block, unit) in enumerate(((slice(0, 3), "N"), (slice(3, 6), "N·m"))):
            ax = axes[row, column]
            for k, name in enumerate(labels[row]):
                ax.plot(t, residual[:, block][:, k], lw=0.6, label=name)
            ax.axvspan(holdout_start, t[-1], color="0.85", zorder=0, label="held out")
            ax.set_ylabel(f"residual [{unit}]")
            values = residual[:, block][np.isfinite(residual[:, block])]
            if values.size:
                low, high = np.quantile(values, [0.005, 0.995])
                margin = 0.1 * max(high - low, 1e-12)
                ax.set_ylim(low - margin, high + margin)
            if row == 0:
                ax.set_title(f"residual, {title}")
            if row == 1:
                ax.set_xlabel("t [s]")
            ax.legend(loc="upper right", fontsize=7, ncol=4)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return fig


def diagnosis_spectrum(path: Path, freqs: np.ndarray, before: np.ndarray, after: np.ndarray,
                       motion_band_hz: float) -> Figure:
    """PSD of the whitened residual (summed over the six axes), before vs after; the motion band marked."""
    fig, ax = _subplots(figsize=(8, 4))
    ax.loglog(freqs[1:], before[1:], lw=0.7, label="rigid body alone")
    ax.loglog(freqs[1:], after[1:], lw=0.7, label="with the effects found")
    ax.axvline(motion_band_hz, color="0.4", ls="--", label=f"motion band {motion_band_hz:.2g} Hz")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("PSD of residual / σ [1/Hz]")
    ax.set_title("Residual spectrum (white noise is flat)")
    ax.legend(loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return fig


def diagnosis_autocorrelation(path: Path, lags: np.ndarray, before: np.ndarray, after: np.ndarray,
                              samples: int) -> Figure:
    """Autocorrelation (L, 6) of the whitened residual per axis, before vs after, with the ±2/√N band."""
    fig, axes = _subplots(1, 2, figsize=(12, 3.8), sharey=True)
    names = ("fx", "fy", "fz", "τx", "τy", "τz")
    for ax, acf, title in ((axes[0], before, "rigid body alone"), (axes[1], after, "with the effects found")):
        for k, name in enumerate(names):
            ax.plot(lags, acf[:, k], lw=0.8, label=name)
        band = 2.0 / np.sqrt(max(samples, 1))
        ax.axhspan(-band, band, color="0.85", zorder=0, label="±2/√N (white)")
        ax.set_xlabel("lag [s]")
        ax.set_title(f"residual autocorrelation, {title}")
        ax.legend(fontsize=7, ncol=4, loc="upper right")
    axes[0].set_ylabel("autocorrelation")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return fig

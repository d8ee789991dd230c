"""Every figure of oed. matplotlib is imported lazily, with a file-only backend."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def gramian_spectrum(path: Path, optimal: list[float], initial: list[float], names: list[str],
                     random_lambda_min: list[float]) -> None:
    """Eigenvalues of G, optimal vs its initial guess, and λ_min of every start (log scale)."""
    plt = _pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    index = np.arange(len(optimal))
    left.bar(index - 0.2, initial, 0.4, label="initial guess")
    left.bar(index + 0.2, optimal, 0.4, label="optimal")
    left.set_yscale("log")
    left.set_xticks(index, [f"λ{i + 1}" for i in index])
    left.set_ylabel("eigenvalue of G (whitened)")
    left.set_title("Gramian spectrum, ascending")
    left.legend()
    right.scatter(np.arange(len(random_lambda_min)), random_lambda_min, label="random start", marker="o")
    right.axhline(optimal[0], color="C1", label="optimal λ_min")
    right.set_yscale("log")
    right.set_xlabel("start")
    right.set_ylabel("λ_min(G)")
    right.set_title(f"λ_min: optimal vs random starts ({', '.join(names)})")
    right.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def joint_trajectories(path: Path, t: np.ndarray, series: dict[str, np.ndarray],
                       limits: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    """One row per quantity (position, velocity, …), one column per joint, limits dashed."""
    plt = _pyplot()
    rows = list(series)
    n_joints = next(iter(series.values())).shape[1]
    fig, axes = plt.subplots(len(rows), n_joints, figsize=(2.2 * n_joints, 1.8 * len(rows)),
                             sharex=True, squeeze=False)
    for r, name in enumerate(rows):
        for j in range(n_joints):
            ax = axes[r, j]
            ax.plot(t, series[name][:, j], lw=1)
            if name in limits:
                lower, upper = limits[name]
                for bound in (lower[j], upper[j]):
                    ax.axhline(bound, color="k", ls="--", lw=0.8)
            if r == 0:
                ax.set_title(f"joint {j + 1}", fontsize=9)
            if j == 0:
                ax.set_ylabel(name, fontsize=9)
            ax.tick_params(labelsize=7)
        axes[-1, n_joints // 2].set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def campaign_figure(paths: list[Path], random, optimal, threshold: float, unit: str) -> None:
    """The seed paper's Fig. 1: λ_max(P) over time, final error per axis, error norm over time.

    ``random``/``optimal``: lists of :class:`oed.campaign.MovementOutcome`; bands are the
    interquartile range across movements, lines the mean.
    """
    plt = _pyplot()
    fig, (left, middle, right) = plt.subplots(1, 3, figsize=(15, 4.2))
    colours = {"random": "C0", "optimal": "C1"}
    for name, outcomes in (("random", random), ("optimal", optimal)):
        t = outcomes[0].t
        for ax, field in ((left, "lambda_max_P"), (right, "error_norm")):
            series = np.array([getattr(o, field) for o in outcomes])
            low, high = np.percentile(series, [25, 75], axis=0)
            ax.plot(t, series.mean(axis=0), color=colours[name], label=name)
            ax.fill_between(t, low, high, color=colours[name], alpha=0.25)
        times = [o.convergence_time_s for o in outcomes if o.convergence_time_s is not None]
        if times:
            right.axvline(float(np.median(times)), color=colours[name], ls=":",
                          label=f"{name}: median time to stay < {threshold:g} {unit}")
    left.set_yscale("log")
    left.set_xlabel("t [s]")
    left.set_ylabel("λ_max(P)")
    left.set_title("largest posterior variance")
    left.legend()
    errors = {name: np.array([o.error_final for o in outcomes]) for name, outcomes in
              (("random", random), ("optimal", optimal))}
    n_axes = errors["random"].shape[1]
    index = np.arange(n_axes)
    for offset, name in ((-0.2, "random"), (0.2, "optimal")):
        values = errors[name]
        mean = values.mean(axis=0)
        low, high = np.percentile(values, [25, 75], axis=0)
        middle.bar(index + offset, mean, 0.4, color=colours[name], label=name,
                   yerr=[np.maximum(mean - low, 0), np.maximum(high - mean, 0)], capsize=3)
    labels = ["x", "y", "z"] if n_axes == 3 else [str(i + 1) for i in index]
    middle.set_xticks(index, labels)
    middle.set_ylabel(f"final |error| [{unit}]")
    middle.set_title("final error per axis (mean, IQR)")
    middle.legend()
    right.axhline(threshold, color="k", lw=0.8)
    right.set_yscale("log")
    right.set_xlabel("t [s]")
    right.set_ylabel(f"‖error‖ [{unit}]")
    right.set_title("convergence")
    right.legend(fontsize=8)
    fig.tight_layout()
    for path in paths:
        fig.savefig(path, dpi=110)
    plt.close(fig)


def diagnosis_residuals(path: Path, t: np.ndarray, before: np.ndarray, after: np.ndarray,
                        holdout_start: float) -> None:
    """Residual wrench (M, 6) over time, rigid body alone vs with the effects found; hold-out shaded."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(12, 6), sharex=True, sharey="row")
    labels = (("fx", "fy", "fz"), ("τx", "τy", "τz"))
    panels = ((before, "rigid body alone"), (after, "with the effects found"))
    for column, (residual, title) in enumerate(panels):
        for row, (block, unit) in enumerate(((slice(0, 3), "N"), (slice(3, 6), "N·m"))):
            ax = axes[row, column]
            for k, name in enumerate(labels[row]):
                ax.plot(t, residual[:, block][:, k], lw=0.6, label=name)
            ax.axvspan(holdout_start, t[-1], color="0.85", zorder=0, label="held out")
            ax.set_ylabel(f"residual [{unit}]")
            if row == 0:
                ax.set_title(f"residual, {title}")
            if row == 1:
                ax.set_xlabel("t [s]")
            ax.legend(loc="upper right", fontsize=7, ncol=4)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def diagnosis_spectrum(path: Path, freqs: np.ndarray, before: np.ndarray, after: np.ndarray,
                       motion_band_hz: float) -> None:
    """PSD of the whitened residual (summed over the six axes), before vs after; the motion band marked."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.loglog(freqs[1:], before[1:], lw=0.7, label="rigid body alone")
    ax.loglog(freqs[1:], after[1:], lw=0.7, label="with the effects found")
    ax.axvline(motion_band_hz, color="0.4", ls="--", label=f"motion band {motion_band_hz:.2g} Hz")
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("PSD of residual / σ [1/Hz]")
    ax.set_title("Residual spectrum (white noise is flat)")
    ax.legend(loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def diagnosis_autocorrelation(path: Path, lags: np.ndarray, before: np.ndarray, after: np.ndarray,
                              samples: int) -> None:
    """Autocorrelation (L, 6) of the whitened residual per axis, before vs after, with the ±2/√N band."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8), sharey=True)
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
    plt.close(fig)

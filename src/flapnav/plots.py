"""Figures (matplotlib, headless Agg backend). Each function writes one PNG and returns its path."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

DPI = 120


def save_figure(fig, path: Path) -> Path:
    """Lay out, write at the project's DPI, close; return the path."""
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def current_spectrum(
    runs: Mapping[str, Mapping[str, np.ndarray]], frequency_hz: float, title: str, path: Path
) -> Path:
    """Welch power spectral density of each run's sensed currents (``samples`` of a stand
    run: ``t_s``, ``current_left_a``, ``current_right_a``), wingbeat harmonics marked."""
    from scipy.signal import welch

    fig, axes = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    styles = (("tab:blue", 0.9, 3), ("tab:grey", 0.9, 2))  # the first run drawn on top
    for (label, samples), (colour, width, order) in zip(runs.items(), styles, strict=False):
        rate_hz = 1.0 / float(np.median(np.diff(samples["t_s"])))
        for ax, side in zip(axes, ("left", "right"), strict=True):
            current = samples[f"current_{side}_a"]
            f, psd = welch(current - current.mean(), fs=rate_hz, nperseg=min(4096, len(current)))
            ax.loglog(f[1:], psd[1:], color=colour, lw=width, label=label, zorder=order)
    for ax, side in zip(axes, ("left", "right"), strict=True):
        for k in range(1, int(0.5 * rate_hz / frequency_hz) + 1):
            ax.axvline(k * frequency_hz, color="k", lw=0.3, alpha=0.25, zorder=1)
        ax.set_ylabel(f"{side} motor PSD (A²/Hz)")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(alpha=0.3, which="both")
    axes[0].set_title(title)
    axes[1].set_xlabel("frequency (Hz); wingbeat harmonics marked")
    return save_figure(fig, path)


def stand_wingbeat(trace: Mapping[str, np.ndarray], title: str, path: Path) -> Path:
    """Both sensed bus currents, drive voltages and stroke angles over one wingbeat."""
    phase = trace["phase"]
    order = np.argsort(phase)
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for side, colour in (("left", "tab:blue"), ("right", "tab:red")):
        axes[0].plot(phase[order], trace[f"current_{side}_a"][order], color=colour, label=side)
        axes[1].plot(phase[order], trace[f"voltage_{side}_v"][order], color=colour, label=side)
        axes[2].plot(
            phase[order], np.degrees(trace[f"stroke_{side}_rad"][order]), color=colour, label=side
        )
    for side, style in (("left", "--"), ("right", ":")):
        axes[2].plot(
            phase[order],
            np.degrees(trace[f"pitch_{side}_rad"][order]),
            "k" + style,
            lw=0.8,
            label=f"pitch {side}",
        )
    axes[0].set_ylabel("bus current (A)")
    axes[1].set_ylabel("drive voltage (V)")
    axes[2].set_ylabel("angle (deg)")
    axes[2].set_xlabel("wingbeat phase (0 = drive voltage peak)")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper right")
    axes[0].set_title(title)
    return save_figure(fig, path)

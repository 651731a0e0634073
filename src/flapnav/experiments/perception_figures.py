"""Figures of the calibrations and of ``flapnav sense`` (headless Agg, one PNG each)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from flapnav.flight.calibration import GroundCalibration, LinearFit, WallBounds
from flapnav.flight.events import CollisionEvent, Event, GroundEvent, GustEvent
from flapnav.flight.wingbeat import HalfStroke, Wing
from flapnav.plots import save_figure

if TYPE_CHECKING:
    from flapnav.experiments.calibration import StandPoint
    from flapnav.flight.perception import WingbeatRecord

import matplotlib.pyplot as plt


def _series(points: Sequence[StandPoint], voltage_v: float, name: str):
    col = sorted((p for p in points if p.voltage_v == voltage_v), key=lambda p: p.clearance_chords)
    return np.array([p.clearance_chords for p in col]), np.array([getattr(p, name) for p in col])


def ground_lift(points: Sequence[StandPoint], voltages_v: Sequence[float], path: Path) -> Path:
    """Lift (and wing drag) against clearance D/c̄, one curve per voltage."""
    fig, axes = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for v in voltages_v:
        h, lift = _series(points, v, "lift_n")
        axes[0].plot(h, 1e3 * lift, "o-", ms=3, label=f"{v:g} V")
        h, drag = _series(points, v, "wing_drag_n")
        axes[1].plot(h, 1e3 * drag, "o-", ms=3, label=f"{v:g} V")
    for ax, name in zip(axes, ("cycle-mean lift (mN)", "cycle-mean wing drag (mN)"), strict=True):
        ax.axvline(3.3, color="k", lw=0.8, ls="--")
        ax.axvline(2.3, color="k", lw=0.8, ls=":")
        ax.set_ylabel(name)
        ax.set_xscale("log")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8, ncol=2)
    axes[0].set_title("Stand: lift and wing drag against clearance (dashed 3.3 c̄, dotted 2.3 c̄)")
    axes[1].set_xlabel("clearance D/c̄")
    return save_figure(fig, path)


def ground_currents(
    points: Sequence[StandPoint],
    voltages_v: Sequence[float],
    left: LinearFit,
    right: LinearFit,
    path: Path,
) -> Path:
    """Both cycle-mean currents against clearance per voltage, with the 3.3 c̄ fit levels."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8), sharey=False)
    for ax, wing, fit in zip(axes, ("left", "right"), (left, right), strict=True):
        for k, v in enumerate(voltages_v):
            h, i = _series(points, v, f"current_{wing}_a")
            colour = f"C{k}"
            ax.plot(h, 1e3 * i, "o-", ms=3, color=colour, label=f"{v:g} V")
            ax.axhline(1e3 * fit(v), color=colour, lw=0.6, ls="--")
        ax.axvline(3.3, color="k", lw=0.8, ls="--")
        ax.set_xscale("log")
        ax.set_xlabel("clearance D/c̄")
        ax.set_ylabel(f"{wing} cycle-mean bus current (mA)")
        ax.set_title(
            f"{wing}: i = {1e3 * fit.slope_a_per_v:.1f} mA/V · V + {1e3 * fit.intercept_a:.0f} mA"
        )
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8, ncol=2)
    return save_figure(fig, path)


def wall_calibration(
    rows: Sequence[tuple[float, str, str, float, float]], bounds: WallBounds, path: Path
) -> Path:
    """Free and strike half-stroke currents against voltage, per wing and half-stroke."""
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5), sharex=True)
    for r, wing in enumerate(Wing):
        for c, half in enumerate(HalfStroke):
            ax = axes[r, c]
            sel = [row for row in rows if row[1] == wing.value and row[2] == half.value]
            v = np.array([row[0] for row in sel])
            ax.plot(v, 1e3 * np.array([row[3] for row in sel]), "ko", label="free")
            entry = bounds.half(wing, half)
            ax.plot(v, 1e3 * np.array([row[4] for row in sel]), "rs", label="strike")
            grid = np.linspace(v.min(), v.max(), 20)
            ax.plot(grid, 1e3 * np.array([entry.free_at_a(x) for x in grid]), "k-", lw=0.8)
            ax.plot(grid, 1e3 * np.array([entry.strike_at_a(x) for x in grid]), "r-", lw=0.8)
            ax.plot(
                grid,
                1e3 * np.array([bounds.bound_a(wing, half, x) for x in grid]),
                "b--",
                label="detection bound",
            )
            rise = 100.0 * np.mean([row[4] / row[3] - 1.0 for row in sel])
            ax.set_title(
                f"{wing.value} wing, {half.value} half-stroke: wall met in the "
                f"{entry.loaded_by.value} sweep (+{rise:.1f} %)",
                fontsize=9,
            )
            ax.set_ylabel("half-stroke mean current (mA)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("drive amplitude (V)")
    return save_figure(fig, path)


def _mark(ax, events: Sequence[Event]) -> None:
    styles = {CollisionEvent: ("r", "-"), GustEvent: ("tab:purple", "-."), GroundEvent: ("g", ":")}
    for event in events:
        colour, ls = styles[type(event)]
        ax.axvline(event.t_s, color=colour, ls=ls, lw=1.0)


def sense_currents(
    records: Sequence[WingbeatRecord],
    events: Sequence[Event],
    ground: GroundCalibration,
    bounds: WallBounds,
    path: Path,
) -> Path:
    """Per wing: cycle-mean current with its 3.3 c̄ threshold, half-stroke means with their
    strike bounds; events marked (red collision, purple gust, green ground)."""
    fig, axes = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    t = np.array([r.stats.t_s for r in records])
    for k, wing in enumerate(Wing):
        ws = [r.stats.wing(wing) for r in records]
        volts = [w.amplitude_v for w in ws]
        ax = axes[2 * k]
        ax.plot(t, 1e3 * np.array([w.mean_current_a for w in ws]), "k.-", ms=2, lw=0.6,
                label="cycle mean")  # fmt: skip
        ax.plot(t, 1e3 * np.array([ground.threshold_a(wing, v) for v in volts]), "g--",
                label="3.3 c̄ threshold")  # fmt: skip
        ax.set_ylabel(f"{wing.value} (mA)")
        ax.legend(fontsize=8, loc="upper right")
        ax = axes[2 * k + 1]
        for half, colour in ((HalfStroke.FORWARD, "tab:blue"), (HalfStroke.BACKWARD, "tab:red")):
            ax.plot(t, 1e3 * np.array([w.half(half).mean_current_a for w in ws]), ".-",
                    color=colour, ms=2, lw=0.6, label=f"{half.value} mean")  # fmt: skip
            ax.plot(t, 1e3 * np.array([bounds.bound_a(wing, half, v) for v in volts]), "--",
                    color=colour, lw=0.8, label=f"{half.value} strike bound")  # fmt: skip
        ax.set_ylabel(f"{wing.value} half-strokes (mA)")
        ax.legend(fontsize=8, loc="upper right", ncol=2)
    for ax in axes:
        _mark(ax, events)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title("Wing loading per wingbeat (red: collision, purple: gust, green: ground)")
    return save_figure(fig, path)


def sense_clearance(records: Sequence[WingbeatRecord], events: Sequence[Event], path: Path) -> Path:
    """The continuous clearance estimate (and its ambiguous alternative) over time."""
    fig, ax = plt.subplots(figsize=(10, 4))
    rows = [(r.stats.t_s, r.estimate) for r in records if r.estimate is not None]
    if rows:
        t = np.array([x[0] for x in rows])
        est = np.array(
            [np.nan if e.clearance_chords is None else e.clearance_chords for _, e in rows]
        )
        alt = np.array(
            [np.nan if e.alternative_chords is None else e.alternative_chords for _, e in rows]
        )
        ceiling = np.array([e.ceiling_chords for _, e in rows])
        ax.plot(t, est, "g.-", ms=2, lw=0.8, label="clearance estimate")
        ax.plot(t, alt, "y.", ms=2, label="alternative below the current minimum")
        ax.plot(t, ceiling, "k:", lw=0.8, label="ceiling (no estimate above)")
    _mark(ax, events)
    ax.axhline(3.3, color="k", lw=0.6, ls="--")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("clearance D/c̄")
    ax.grid(alpha=0.3)
    if rows:
        ax.legend(fontsize=8, loc="upper right")
    else:
        ax.set_title("no clearance estimate (no wingbeat free of strikes inside the calibration)")
    return save_figure(fig, path)

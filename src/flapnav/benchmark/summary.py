"""The benchmark's summary: rates with Wilson intervals, pooled errors, figures, its report.

Per group of flights (all, and each kind): success and crash rates with 95 % Wilson score
intervals, the pooled terrain RMSE over every terrain sample, the median and 90th percentile
of every strike point's obstacle error, false collisions per minute over the flights whose
world holds nothing to strike, unfounded strikes (no true touch in the second before) per
minute over every flight, and the share of first sensed strikes that named the wing(s)
and half-stroke of the first true touch, with its interval.
"""

from __future__ import annotations

import html
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from flapnav.benchmark.score import FlightScore, Outcome

Z_95 = 1.959963984540054  # the standard normal's 97.5th percentile
SUMMARY_KEYS = (
    "flights",
    "success_rate",
    "success_ci95",
    "crash_rate",
    "crash_ci95",
    "terrain_rmse_m",
    "obstacle_error_median_m",
    "obstacle_error_p90_m",
    "false_collisions_per_min",
    "unfounded_strikes_per_min",
    "strike_direction_accuracy",
    "strike_direction_ci95",
)


def wilson_interval(successes: int, n: int, z: float = Z_95) -> list[float] | None:
    """The Wilson score interval [low, high] of a proportion ``successes`` / ``n``."""
    if n <= 0:
        return None
    p = successes / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n)) / denominator
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return [low, high]


def _rate(k: int, n: int) -> float | None:
    return k / n if n else None


def group_summary(scores: Sequence[FlightScore]) -> dict[str, Any]:
    """The summary keys of one group of flights (module docstring), with their counts."""
    n = len(scores)
    successes = sum(s.success for s in scores)
    crashes = sum(s.crashed for s in scores)
    terrain = np.concatenate([np.asarray(s.terrain_errors_m, dtype=float) for s in scores] or [[]])
    obstacles = np.concatenate(
        [np.asarray(s.obstacle_errors_m, dtype=float) for s in scores] or [[]]
    )
    empty = [s for s in scores if not s.has_boxes and s.outcome != Outcome.NO_FLIGHT]
    empty_min = sum(s.flight_time_s for s in empty) / 60.0
    flown = [s for s in scores if s.outcome != Outcome.NO_FLIGHT]
    flown_min = sum(s.flight_time_s for s in flown) / 60.0
    judged = [s.strike_direction_right for s in scores if s.strike_direction_right is not None]
    right = sum(judged)
    touched = [s for s in scores if s.first_touch is not None]
    return {
        "flights": n,
        "successes": successes,
        "success_rate": _rate(successes, n),
        "success_ci95": wilson_interval(successes, n),
        "crashes": crashes,
        "crash_rate": _rate(crashes, n),
        "crash_ci95": wilson_interval(crashes, n),
        "terrain_rmse_m": float(np.sqrt(np.mean(terrain**2))) if terrain.size else None,
        "terrain_samples": int(terrain.size),
        "obstacle_error_median_m": float(np.median(obstacles)) if obstacles.size else None,
        "obstacle_error_p90_m": float(np.percentile(obstacles, 90)) if obstacles.size else None,
        "obstacle_points": int(obstacles.size),
        "false_collisions_per_min": (
            sum(s.sensed_strikes for s in empty) / empty_min if empty_min > 0 else None
        ),
        "false_collision_flights": len(empty),
        "false_collision_minutes": empty_min,
        "unfounded_strikes_per_min": (
            sum(s.unfounded_strikes for s in flown) / flown_min if flown_min > 0 else None
        ),
        "unfounded_strikes": sum(s.unfounded_strikes for s in flown),
        "strike_direction_accuracy": _rate(right, len(judged)),
        "strike_direction_ci95": wilson_interval(right, len(judged)),
        "strike_direction_flights": len(judged),
        "strike_direction_gear_founded": sum(
            s.sensed_by_gear for s in scores if s.strike_direction_right is not None
        ),
        "touched_flights": len(touched),
        "touched_flights_sensed": sum(s.sensed_strikes > 0 for s in touched),
        "outcomes": {o.value: sum(s.outcome == o for s in scores) for o in Outcome},
        "reported_reached_goal": sum(s.reported_status == "reached_goal" for s in scores),
        "disagreements_with_metrics": sum(
            s.success != (s.reported_status == "reached_goal") for s in scores
        ),
    }


def _flight_row(group: str, name: str, score: FlightScore, status: str) -> dict[str, Any]:
    obstacles = np.asarray(score.obstacle_errors_m)
    return {
        "kind": group,
        "world": name,
        "status": status,
        "outcome": score.outcome.value,
        "goal_distance_m": score.goal_distance_m,
        "flight_time_s": score.flight_time_s,
        "terrain_rmse_m": score.terrain_rmse_m,
        "terrain_samples": len(score.terrain_errors_m),
        "obstacle_error_median_m": float(np.median(obstacles)) if obstacles.size else None,
        "sensed_strikes": score.sensed_strikes,
        "unfounded_strikes": score.unfounded_strikes,
        "first_touch": score.first_touch.direction if score.first_touch else None,
        "first_touch_t_s": score.first_touch.t_s if score.first_touch else None,
        "first_sensed": score.first_sensed,
        "first_sensed_t_s": score.first_sensed_t_s,
        "sensed_touch": score.sensed_touch.direction if score.sensed_touch else None,
        "sensed_touch_t_s": score.sensed_touch.t_s if score.sensed_touch else None,
        "sensed_touch_beside": score.sensed_touch.beside if score.sensed_touch else None,
        "sensed_by_gear": score.sensed_by_gear,
        "strike_direction_right": score.strike_direction_right,
    }


def summarize(
    groups: Sequence[str],
    names: Sequence[str],
    scores: Sequence[FlightScore],
    statuses: Sequence[str],
    config: dict[str, Any],
) -> dict[str, Any]:
    """The ``summary.json`` object: the configuration, every summary key over all flights,
    the same under ``by_kind``, and the per-flight table."""
    by_kind = {}
    for group in dict.fromkeys(groups):
        by_kind[group] = group_summary(
            [s for g, s in zip(groups, scores, strict=True) if g == group]
        )
    return {
        **config,
        **group_summary(scores),
        "by_kind": by_kind,
        "per_flight": [
            _flight_row(*row) for row in zip(groups, names, scores, statuses, strict=True)
        ],
    }


def _bars(ax, labels, values, intervals, colour: str, ylabel: str) -> None:
    x = np.arange(len(labels))
    heights = [v if v is not None else 0.0 for v in values]
    ax.bar(x, heights, color=colour, alpha=0.8)
    for k, interval in enumerate(intervals):
        if interval is not None:
            ax.errorbar(
                x[k],
                heights[k],
                yerr=[[max(0.0, heights[k] - interval[0])], [max(0.0, interval[1] - heights[k])]],
                color="k",
                capsize=4,
            )
        if values[k] is None:
            ax.text(x[k], 0.02, "n/a", ha="center", fontsize=8)
    ax.set_xticks(x, labels, rotation=20)
    ax.set_ylabel(ylabel)
    ax.grid(axis="y", alpha=0.3)


def benchmark_figures(
    summary: dict[str, Any], worlds: Sequence, groups: Sequence[str], out_dir: Path
) -> list[Path]:
    """``benchmark_rates.png`` (success, crash and strike-direction rates per kind with
    their Wilson intervals), ``benchmark_errors.png`` (terrain RMSE, obstacle error median
    and p90 per kind), and ``worlds_<kind>.png`` (the first six worlds of each kind)."""
    from flapnav.benchmark.figures import gallery_figure, pyplot
    from flapnav.plots import DPI

    plt = pyplot()
    kinds = summary["by_kind"]
    labels = [*kinds, "all"]
    rows = [*kinds.values(), summary]
    n = [f"{label}\n(n={row['flights']})" for label, row in zip(labels, rows, strict=True)]
    paths = []
    fig, axes = plt.subplots(1, 3, figsize=(15, 4))
    for ax, key, colour, title in (
        (axes[0], "success", "tab:green", "success (truth: at the goal, not crashed)"),
        (axes[1], "crash", "tab:red", "crashes"),
        (axes[2], "strike_direction", "tab:purple", "first strike direction right"),
    ):
        value_key = f"{key}_rate" if key != "strike_direction" else "strike_direction_accuracy"
        labels_n = n
        if key == "strike_direction":
            labels_n = [
                f"{label}\n(n={row['strike_direction_flights']})"
                for label, row in zip(labels, rows, strict=True)
            ]
        values, intervals = [r[value_key] for r in rows], [r[f"{key}_ci95"] for r in rows]
        _bars(ax, labels_n, values, intervals, colour, "rate")
        ax.set_ylim(0.0, 1.05)
        ax.set_title(f"{title}, 95 % Wilson", fontsize=9)
    fig.suptitle(f"benchmark {summary.get('split')}: {summary['flights']} flights")
    fig.tight_layout()
    paths.append(out_dir / "benchmark_rates.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    _bars(axes[0], n, [r["terrain_rmse_m"] and 100 * r["terrain_rmse_m"] for r in rows],
          [None] * len(rows), "tab:brown", "terrain RMSE (cm)")  # fmt: skip
    x = np.arange(len(rows))
    for offset, key, colour in ((-0.2, "median", "tab:blue"), (0.2, "p90", "tab:orange")):
        values = [r[f"obstacle_error_{key}_m"] for r in rows]
        axes[1].bar(
            x + offset, [100 * v if v is not None else 0.0 for v in values], 0.4,
            color=colour, label=key,
        )  # fmt: skip
    axes[1].set_xticks(x, n, rotation=20)
    axes[1].set_ylabel("obstacle error (cm)")
    axes[1].legend(fontsize=8)
    axes[1].grid(axis="y", alpha=0.3)
    fig.tight_layout()
    paths.append(out_dir / "benchmark_errors.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)

    for kind in kinds:
        first = [w for w, g in zip(worlds, groups, strict=True) if g == kind][:6]
        paths.append(gallery_figure(first, f"{kind}: first worlds", out_dir / f"worlds_{kind}.png"))
    return paths


def is_benchmark(folder: Path) -> bool:
    """Whether ``folder`` holds a benchmark's summary."""
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(summary, dict) and summary.get("benchmark") is True


def _cell(value: Any) -> str:
    if value is None:
        text = "–"
    elif isinstance(value, bool):
        text = "yes" if value else "no"
    elif isinstance(value, float):
        text = f"{value:.4g}"
    elif isinstance(value, list) and all(isinstance(v, float) for v in value):
        text = "[" + ", ".join(f"{v:.3f}" for v in value) + "]"
    else:
        text = str(value)
    return f"<td>{html.escape(text)}</td>"


def benchmark_report_html(folder: Path) -> str:
    """The report page of a benchmark folder: the table per kind, figures, every flight."""
    import base64

    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    kinds = summary["by_kind"]
    head = "".join(f"<th>{html.escape(k)}</th>" for k in ("kind", *SUMMARY_KEYS))
    body = "".join(
        f"<tr><th>{html.escape(name)}</th>" + "".join(_cell(row.get(k)) for k in SUMMARY_KEYS)
        for name, row in [*kinds.items(), ("all", summary)]
    )
    columns = list(summary["per_flight"][0]) if summary["per_flight"] else []
    flights = "".join(
        "<tr>" + "".join(_cell(row.get(c)) for c in columns) + "</tr>"
        for row in summary["per_flight"]
    )
    figures = "".join(
        f'<figure><img src="data:image/png;base64,{base64.b64encode(p.read_bytes()).decode()}" '
        f'alt="{html.escape(p.name)}"><figcaption>{html.escape(p.name)}</figcaption></figure>'
        for p in sorted(folder.glob("*.png"))
    )
    title = f"flapnav benchmark: {summary.get('suite')} ({summary.get('split')} split)"
    setup = (
        f"<p>split {html.escape(str(summary.get('split')))}, seeds "
        f"{html.escape(str(summary.get('split_seeds')))}, {summary.get('per_kind')} per kind, "
        f"randomize {summary.get('randomize')}, version {html.escape(str(summary.get('version')))}"
        ". Thresholds, gains and fitted models are chosen on dev only; test is run to report, "
        "never to choose.</p>"
    )
    style = (
        "body{font-family:system-ui,sans-serif;margin:2em auto;max-width:1200px}"
        "table{border-collapse:collapse;font-size:0.85em}"
        "th,td{border:1px solid #ccc;padding:0.2em 0.5em}img{max-width:100%}"
    )
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{title}</title>'
        f"<style>{style}</style></head><body><h1>{html.escape(title)}</h1>{setup}"
        f"<h2>Results</h2><table><tr>{head}</tr>{body}</table><h2>Figures</h2>{figures}"
        f"<h2>Flights</h2><table><tr>{''.join(f'<th>{c}</th>' for c in columns)}</tr>"
        f"{flights}</table></body></html>\n"
    )

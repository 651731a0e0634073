"""``flapnav report``: one self-contained HTML page of a run folder or a sweep folder.

``RUN_DIR/report.html`` holds, with no external file (figures embedded as base64 PNG, styles
inline): for a flight's run folder its metrics table, its map's counts and every figure
(``*.png``); for a sweep folder (``summary.json``, :mod:`flapnav.experiments.sweep`) the
summary (success rate, counts by status, distributions), the summary figures and the
per-trial table (status, metrics, failure reasons).
"""

from __future__ import annotations

import base64
import html
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from flapnav.config import WHOLE_FILE, ConfigError, read_json
from flapnav.rundir import run_kind

REPORT_FILE = "report.html"
_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.2em; margin-top: 1.6em; }
table { border-collapse: collapse; margin: 0.5em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; }
th { background: #f2f2f2; } td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.error td { background: #fdecea; } tr.ok td { background: #edf7ed; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.85em; color: #555; }
.verdict { border-radius: 6px; padding: 0.8em 1.2em; margin: 1em 0; }
.verdict.good { background: #edf7ed; border: 1px solid #9ccc9c; }
.verdict.bad { background: #fdecea; border: 1px solid #e6a19a; }
.verdict .status { font-size: 1.6em; font-weight: 600; margin: 0 0 0.4em 0; }
.verdict .keys { display: flex; flex-wrap: wrap; gap: 0.6em 2em; }
.verdict .keys div { display: flex; flex-direction: column; }
.verdict .keys span { font-size: 0.8em; color: #555; } .verdict .keys b { font-size: 1.1em; }
p.error { color: #a11; }
"""


def _format(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        return f"{value:.4g}"
    if isinstance(value, (dict, list)):
        return json.dumps(value)
    return str(value)


def _cell(value: Any) -> str:
    numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
    klass = ' class="num"' if numeric else ""
    return f"<td{klass}>{html.escape(_format(value))}</td>"


def _key_value_table(items: Mapping[str, Any]) -> str:
    rows = "".join(f"<tr><th>{html.escape(str(k))}</th>{_cell(v)}</tr>" for k, v in items.items())
    return f"<table>{rows}</table>"


def _table(
    header: Sequence[str], rows: Iterable[Sequence[Any]], classes: Iterable[str] = ()
) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    classes = list(classes)
    body = []
    for k, row in enumerate(rows):
        klass = f' class="{classes[k]}"' if k < len(classes) and classes[k] else ""
        body.append(f"<tr{klass}>" + "".join(_cell(v) for v in row) + "</tr>")
    return f"<table><tr>{head}</tr>{''.join(body)}</table>"


def _figure(path: Path, caption: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return (
        f'<figure><img src="data:image/png;base64,{data}" alt="{html.escape(caption)}">'
        f"<figcaption>{html.escape(caption)}</figcaption></figure>"
    )


def _page(title: str, body: str) -> str:
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head>"
        f"<body><h1>{html.escape(title)}</h1>{body}</body></html>\n"
    )


UNITS = {
    "m": "m",
    "s": "s",
    "deg": "°",
    "rad": "rad",
    "a": "A",
    "v": "V",
    "hz": "Hz",
    "m_s": "m/s",
    "rad_s": "rad/s",
    "min": "per min",
    "g": "g",
}
VERDICT_KEYS = (
    "flight_time_s",
    "position_rms_m",
    "cross_track_rms_m",
    "max_roll_pitch_deg",
    "terrain_rmse_m",
    "obstacle_error_median_m",
    "collisions_true",
    "collisions_detected",
    "real_time_factor",
)
FIGURE_ORDER = ("trajectory", "altitude", "currents", "attitude", "voltages")
GOOD_STATUSES = frozenset({"reached_goal"})


def label(key: str) -> str:
    """A metric's key as a reader's label: ``terrain_rmse_m`` → ``terrain RMSE (m)``."""
    words = key.split("_")
    unit = ""
    for n in (2, 1):
        suffix = "_".join(words[-n:])
        if len(words) > n and suffix in UNITS:
            unit, words = f" ({UNITS[suffix]})", words[:-n]
            break
    text = " ".join("RMSE" if w == "rmse" else "RMS" if w == "rms" else w for w in words)
    return text + unit


def _verdict(status: str, items: Mapping[str, Any]) -> str:
    klass = "good" if status in GOOD_STATUSES else "bad"
    cells = "".join(
        f"<div><span>{html.escape(label(k))}</span><b>{html.escape(_format(v))}</b></div>"
        for k, v in items.items()
    )
    return (
        f'<div class="verdict {klass}"><p class="status">{html.escape(status)}</p>'
        f'<div class="keys">{cells}</div></div>'
    )


def _ordered_figures(folder: Path) -> str:
    """The folder's figures, the flight's own in reading order first, the rest by name."""
    paths = sorted(folder.glob("*.png"))
    rank = {name: k for k, name in enumerate(FIGURE_ORDER)}
    paths.sort(key=lambda p: (rank.get(p.stem, len(rank)), p.name))
    return "".join(_figure(p, label(p.stem)) for p in paths)


def run_report_html(run_dir: Path) -> str:
    """The report page of a flight's run folder: the verdict, the figures, then the tables."""
    metrics = read_json(run_dir / "metrics.json")
    status = str(metrics.get("status", "unknown"))
    verdict = {k: metrics[k] for k in VERDICT_KEYS if k in metrics}
    parts = [_verdict(status, verdict)]
    if metrics.get("error"):
        parts.append(f'<p class="error">{html.escape(str(metrics["error"]))}</p>')
    parts += ["<h2>Figures</h2>", _ordered_figures(run_dir)]
    map_path = run_dir / "map.json"
    if map_path.exists():
        flight_map = read_json(map_path)
        obstacles = flight_map.get("obstacles") or []
        parts += [
            "<h2>Map</h2>",
            _key_value_table(
                {
                    "terrain samples": len(flight_map.get("terrain") or []),
                    "obstacle points": len(obstacles),
                }
            ),
        ]
        if obstacles:
            parts.append(
                _table(
                    ["t (s)", "x (m)", "y (m)", "z (m)", "direction"],
                    ([o.get(k) for k in ("t", "x", "y", "z", "direction")] for o in obstacles),
                )
            )
    parts += ["<h2>All metrics</h2>", _key_value_table({label(k): v for k, v in metrics.items()})]
    title = f"flapnav flight: {metrics.get('world', run_dir.name)} (seed {metrics.get('seed')})"
    return _page(title, "".join(parts))


def folder_report_html(folder: Path, kind: str) -> str:
    """The report page of any other run folder (stand, strikes, calibrations, sense): its
    summary's numbers, then its figures."""
    summary_path = folder / "summary.json"
    summary = read_json(summary_path) if summary_path.exists() else {}
    flat = {
        label(k): v
        for k, v in summary.items()
        if not isinstance(v, (dict, list)) or len(json.dumps(v)) < 120
    }
    parts = [
        "<h2>Summary</h2>",
        _key_value_table(flat) if flat else "<p>no summary.json</p>",
        "<h2>Figures</h2>",
        _ordered_figures(folder),
    ]
    return _page(f"flapnav {kind}: {folder.name}", "".join(parts))


def sweep_report_html(sweep_dir: Path) -> str:
    """The report page of a sweep folder."""
    summary = read_json(sweep_dir / "summary.json")
    rate = summary.get("success_rate")
    overview = {
        "world": summary.get("world"),
        "trials": summary.get("trials"),
        "success rate": f"{100 * rate:.1f} %" if rate is not None else None,
        "backend": summary.get("backend"),
        "workers": summary.get("workers"),
        "base seed": summary.get("base_seed"),
        "sense": summary.get("sense"),
        "hover_s": summary.get("hover_s"),
        "run this time / resumed": f"{summary.get('ran')} / {summary.get('resumed')}",
        "wall time (s)": summary.get("wall_time_s"),
        "version": summary.get("version"),
    }
    distributions = summary.get("distributions") or {}
    stats = ("n", "mean", "median", "p90", "min", "max")
    per_trial = summary.get("per_trial") or []
    columns = [
        "trial",
        "seed",
        "status",
        "flight_time_s",
        "terrain_rmse_m",
        "obstacle_error_median_m",
        "collisions_detected",
        "error",
    ]
    classes = [
        "error" if t.get("status") == "error" else "ok" if t.get("status") == "reached_goal" else ""
        for t in per_trial
    ]
    parts = [
        "<h2>Summary</h2>",
        _key_value_table(overview),
        "<h2>Trials by status</h2>",
        _key_value_table(summary.get("status_counts") or {}),
        "<h2>Distributions</h2>",
        _table(
            ["metric", *stats],
            ([name, *(d.get(s) for s in stats)] for name, d in distributions.items()),
        ),
        "<h2>Figures</h2>",
        _ordered_figures(sweep_dir),
        "<h2>Trials</h2>",
        _table(columns, ([t.get(c) for c in columns] for t in per_trial), classes),
    ]
    return _page(f"flapnav sweep: {summary.get('world')}", "".join(parts))


def report(run_dir: str | Path) -> Path:
    """Write ``run_dir/report.html`` for a flight, sweep, benchmark or other run folder; its
    path. ConfigError when the folder holds no flapnav run."""
    from flapnav.benchmark.summary import benchmark_report_html, is_benchmark

    folder = Path(run_dir)
    kind = run_kind(folder)
    if is_benchmark(folder):
        page = benchmark_report_html(folder)
    elif kind == "sweep" or (kind is None and (folder / "sweep.json").exists()):
        page = sweep_report_html(folder)
    elif kind == "flight" or (kind is None and (folder / "metrics.json").exists()):
        page = run_report_html(folder)
    elif kind is not None:
        page = folder_report_html(folder, kind)
    else:
        raise ConfigError(str(folder), WHOLE_FILE, "holds no flapnav run (no .flapnav-run)")
    out = folder / REPORT_FILE
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(page, encoding="utf-8")
    tmp.replace(out)
    return out

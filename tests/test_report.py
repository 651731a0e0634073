"""HTML reports of a run folder and of a sweep folder: self-contained, metrics and figures."""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import pytest

from flapnav.cli import main
from flapnav.config import ConfigError
from flapnav.experiments.flight import FlightOptions, fly
from flapnav.experiments.report import report
from flapnav.experiments.sweep import sweep
from flapnav.world import load_world

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def _embedded_images(page: str) -> list[bytes]:
    return [base64.b64decode(m) for m in re.findall(r'src="data:image/png;base64,([^"]+)"', page)]


def _assert_self_contained(page: str) -> None:
    assert not re.search(r'(src|href)="(?!data:)', page)  # nothing fetched from elsewhere


def test_run_report_has_the_metrics_and_every_figure(tmp_path: Path) -> None:
    fly(load_world("hover"), tmp_path, FlightOptions(seed=1, hover_s=1.0, time_limit_s=1.0))
    figures = sorted(tmp_path.glob("*.png"))
    assert figures
    path = report(tmp_path)
    assert path == tmp_path / "report.html"
    page = path.read_text(encoding="utf-8")
    _assert_self_contained(page)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert f"<th>status</th><td>{metrics['status']}</td>" in page
    assert "<th>seed</th>" in page and "flight_time_s" in page
    images = _embedded_images(page)
    assert len(images) == len(figures)
    assert images == [p.read_bytes() for p in figures]
    assert all(image.startswith(PNG_SIGNATURE) for image in images)


def test_sweep_report_has_the_summary_and_the_trials(tmp_path: Path) -> None:
    options = {"sense": False, "hover_s": 1.0, "time_limit_s": 1.0, "figures": False}
    sweep("hover", 2, workers=1, out_dir=tmp_path, progress=False, **options)
    assert main(["report", str(tmp_path)]) == 0
    page = (tmp_path / "report.html").read_text(encoding="utf-8")
    _assert_self_contained(page)
    assert "success rate" in page and '<th>time_limit</th><td class="num">2</td>' in page
    assert "terrain_rmse_m" in page and "p90" in page
    summary = json.loads((tmp_path / "summary.json").read_text())
    for row in summary["per_trial"]:
        assert f'<td class="num">{row["seed"]}</td>' in page
    assert len(_embedded_images(page)) == 2  # sweep_status.png, sweep_metrics.png


def test_not_a_run_folder(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="neither a run folder"):
        report(tmp_path)
    assert main(["report", str(tmp_path)]) == 2

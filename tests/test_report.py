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
    # the verdict leads: the status before any figure, then every metric under its label
    assert page.index(f'<p class="status">{metrics["status"]}</p>') < page.index("<img")
    assert "<th>seed</th>" in page and "<th>flight time (s)</th>" in page
    images = _embedded_images(page)
    assert len(images) == len(figures)
    # the flight's own figures in reading order: where it went, then how high, then currents
    order = [p.stem for p in figures]
    first = ["trajectory", "altitude", "currents"]
    shown = sorted(order, key=lambda name: first.index(name) if name in first else len(first))
    assert images == [(tmp_path / f"{name}.png").read_bytes() for name in shown]
    assert all(image.startswith(PNG_SIGNATURE) for image in images)


def test_a_stand_folder_gets_its_own_page(tmp_path: Path) -> None:
    out = tmp_path / "stand"
    assert main(["stand", "--wingbeats", "6", "--out", str(out)]) == 0
    assert main(["report", str(out)]) == 0
    page = (out / "report.html").read_text(encoding="utf-8")
    assert "flapnav stand" in page and "sweep" not in page and "None" not in page
    assert len(_embedded_images(page)) == 2  # the wingbeat and the spectrum


def test_sweep_report_has_the_summary_and_the_trials(tmp_path: Path) -> None:
    options = {"sense": False, "hover_s": 1.0, "time_limit_s": 1.0, "figures": False}
    sweep("hover", 2, workers=1, out_dir=tmp_path, progress=False, **options)
    assert main(["report", str(tmp_path)]) == 0
    page = (tmp_path / "report.html").read_text(encoding="utf-8")
    _assert_self_contained(page)
    # a second is too short to take off: out of time on the pad
    assert "success rate" in page and '<th>no_takeoff</th><td class="num">2</td>' in page
    assert "terrain_rmse_m" in page and "p90" in page
    summary = json.loads((tmp_path / "summary.json").read_text())
    for row in summary["per_trial"]:
        assert f'<td class="num">{row["seed"]}</td>' in page
    assert len(_embedded_images(page)) == 2  # sweep_status.png, sweep_metrics.png


def test_not_a_run_folder(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="holds no flapnav run"):
        report(tmp_path)
    assert main(["report", str(tmp_path)]) == 2

"""The Python API mirrors the commands and is imported lazily by the package."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import flapnav
from flapnav.experiments.flight import FlightResult
from flapnav.experiments.sense import SenseResult
from flapnav.sim.rig import StandResult


def test_import_flapnav_stays_light() -> None:
    code = (
        "import sys, flapnav; "
        "print(all(m not in sys.modules for m in ('flapnav.api', 'mujoco', 'numba')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "True"


def test_api_functions_run_and_return_typed_results(tmp_path: Path) -> None:
    flight = flapnav.fly(
        "hover", tmp_path / "fly", hover_s=1.0, time_limit_s=2.0, sense=False, figures=False
    )
    assert isinstance(flight, FlightResult)
    assert flight.metrics["status"] == "time_limit"
    stand = flapnav.stand(tmp_path / "stand", wingbeats=6)
    assert isinstance(stand, StandResult)
    assert (tmp_path / "stand" / "summary.json").exists()
    sensed = flapnav.sense(tmp_path / "fly" / "log.parquet", tmp_path / "sense")
    assert isinstance(sensed, SenseResult)
    assert flapnav.report(tmp_path / "fly") == tmp_path / "fly" / "report.html"
    assert set(flapnav.api.__all__) <= set(dir(flapnav))

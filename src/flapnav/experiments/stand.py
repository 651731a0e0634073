"""`flapnav stand`: one test-stand experiment written to a folder."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from flapnav import plots
from flapnav.logs import write_json_atomic
from flapnav.params import RobotParams
from flapnav.params_check import check_params, check_seed, check_stand_config
from flapnav.rundir import claim_output_dir
from flapnav.sim.rig import STAND_COLUMNS, StandConfig, StandResult, run_stand


def write_stand(result: StandResult, out_dir: Path) -> list[Path]:
    """``stand.csv`` (one row per wingbeat), ``summary.json`` and the wingbeat figure."""
    out_dir.mkdir(parents=True, exist_ok=True)
    csv_path = out_dir / "stand.csv"
    tmp = csv_path.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(STAND_COLUMNS)
        for row in result.rows:
            writer.writerow([int(row[0]), *(f"{v:.9g}" for v in row[1:])])
    tmp.replace(csv_path)
    config = result.config
    summary = {
        **result.summary,
        "voltage_v": config.voltage_v,
        "clearance_chords": config.clearance_chords,
        "wall_side": config.wall_side,
        "wall_distance_m": config.wall_distance_m if config.wall_side else None,
        "wingbeats": config.wingbeats,
        "wingbeats_run": len(result.rows),
        "settle_wingbeats": config.settle(),
        "status": "interrupted" if result.interrupted else "complete",
    }
    where = (
        "far from ground"
        if config.clearance_chords is None
        else f"{config.clearance_chords:g} c̄ over ground"
    )
    wall = f", wall {config.wall_side} at {config.wall_distance_m:g} m" if config.wall_side else ""
    written = [csv_path]
    if len(result.trace["t_s"]) > 1:  # a run stopped within its first wingbeat has none
        written.append(
            plots.stand_wingbeat(
                result.trace,
                f"Stand: {config.voltage_v:g} V, {where}{wall} (last wingbeat)",
                out_dir / "stand_wingbeat.png",
            )
        )
    write_json_atomic(out_dir / "summary.json", summary)  # last: its presence means complete
    return [*written, out_dir / "summary.json"]


def stand(
    config: StandConfig, out_dir: Path, params: RobotParams | None = None, seed: int = 0
) -> StandResult:
    """Run the stand experiment and write its folder (inputs checked first). Stopped by a
    signal, the folder holds the wingbeats finished until then (``status`` ``interrupted``)
    and the stop goes on."""
    params = check_params(params or RobotParams(), "stand(params)")
    check_stand_config(config, params, "stand")
    check_seed(seed, "stand")
    out_dir = claim_output_dir(out_dir, "stand")
    result = run_stand(config, params, rng=np.random.default_rng(seed))
    write_stand(result, out_dir)
    if result.interrupted:
        raise KeyboardInterrupt("stand run stopped")
    return result


def summary_text(result: StandResult) -> str:
    return json.dumps({k: round(v, 6) for k, v in result.summary.items()}, indent=2)

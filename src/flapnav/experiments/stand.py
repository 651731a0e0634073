"""`flapnav stand`: one test-stand experiment written to a folder."""

from __future__ import annotations

import csv
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from flapnav import plots
from flapnav.logs import write_json_atomic
from flapnav.params import RobotParams
from flapnav.params_check import check_params, check_seed, check_stand_config
from flapnav.rundir import claim_output_dir
from flapnav.sim.rig import STAND_COLUMNS, StandConfig, StandResult, run_stand


def current_drift(result: StandResult) -> dict[str, float | None]:
    """Per motor, over the settled wingbeats: the cycle-mean current's drift (a line fitted
    through them, its change from first to last, A; the winding warming) and its
    wingbeat-to-wingbeat scatter about that line (relative standard deviation)."""
    settled = result.rows[result.rows[:, 0] >= result.config.settle()]
    out: dict[str, float | None] = {}
    for side in ("left", "right"):
        k = STAND_COLUMNS.index(f"current_{side}_a")
        if len(settled) < 3:
            out[f"drift_{side}_a"] = out[f"scatter_{side}"] = None
            continue
        beat, current = settled[:, 0], settled[:, k]
        slope, offset = np.polyfit(beat, current, 1)
        out[f"drift_{side}_a"] = float(slope * (beat[-1] - beat[0]))
        out[f"scatter_{side}"] = float(np.std(current - (slope * beat + offset)) / current.mean())
    return out


def write_stand(
    result: StandResult,
    out_dir: Path,
    clean: StandResult | None,
    flap_frequency_hz: float,
) -> list[Path]:
    """``stand.csv`` (one row per wingbeat), ``summary.json``, the wingbeat figure and the
    sensed currents' spectrum (``clean``: the same run without the current's disturbances,
    drawn beside it, or None; the robot's ``flap_frequency_hz`` marks the harmonics)."""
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
        **current_drift(result),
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
    if len(result.samples.get("t_s", ())) > 64:
        runs = {"disturbances on": result.samples}
        if clean is not None:
            runs["disturbances off"] = clean.samples
        written.append(
            plots.current_spectrum(
                runs,
                config.frequency_hz or flap_frequency_hz,
                f"Sensed current: {config.voltage_v:g} V, {where}{wall}",
                out_dir / "stand_spectrum.png",
            )
        )
    write_json_atomic(out_dir / "summary.json", summary)  # last: its presence means complete
    return [*written, out_dir / "summary.json"]


def stand(
    config: StandConfig,
    out_dir: Path,
    params: RobotParams | None = None,
    seed: int = 0,
    compare_clean: bool = False,
) -> StandResult:
    """Run the stand experiment and write its folder (inputs checked first); with
    ``compare_clean`` also the same run with the current's disturbances off, for the
    spectrum figure. Stopped by a signal, the folder holds the wingbeats finished until then
    (``status`` ``interrupted``) and the stop goes on."""
    params = check_params(params or RobotParams(), "stand(params)")
    check_stand_config(config, params, "stand")
    check_seed(seed, "stand")
    out_dir = claim_output_dir(out_dir, "stand")
    result = run_stand(config, params, rng=np.random.default_rng(seed))
    clean = None
    if compare_clean and not result.interrupted:
        quiet = replace(params, terms=replace(params.terms, disturbances=False))
        clean = run_stand(config, quiet, rng=np.random.default_rng(seed))
        result.interrupted = clean.interrupted
    write_stand(result, out_dir, clean, params.sim.flap_frequency_hz)
    if result.interrupted:
        raise KeyboardInterrupt("stand run stopped")
    return result


def summary_text(result: StandResult) -> str:
    return json.dumps({k: round(v, 6) for k, v in result.summary.items()}, indent=2)

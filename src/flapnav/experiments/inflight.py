"""``flapnav calibrate flight``: the in-flight current model, fitted on free flights.

It flies still-air sorties (:func:`sortie_world`) sensing without the in-flight model, or
reads recorded free flights, replays each through the perception
(:func:`~flapnav.experiments.sense.replay`) and fits the model's coefficients
(:func:`~flapnav.flight.inflight.fit_flight_model`) on the wingbeats that look free. Only
sensor columns are read. docs/cli.md (``flapnav calibrate flight``) gives the files written
and why the sorties fly in still air.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flapnav import __version__
from flapnav.config import ConfigError
from flapnav.experiments.executor import Task, run_tasks
from flapnav.experiments.flight import FlightOptions, fly
from flapnav.experiments.sense import replay
from flapnav.flight.calibration import GroundCalibration, WallBounds
from flapnav.flight.inflight import FEATURES, FREE_RISE, PAIRS, FlightModel, fit_flight_model
from flapnav.recorded import read_recording
from flapnav.rundir import claim_output_dir
from flapnav.world import World, parse_world

SORTIE_TIME_LIMIT_S = 45.0
# the first leg's terrain (centred on y = -0.05, 0.5 m wide, so the third leg at y = 0.35
# flies over the floor): even sorties a 20 degree ramp up to 0.104 m with a flat top and a
# drop, as the terrain scenario's; odd sorties three 1.5 cm steps up, as the stairs'
RAMP = """
[[box]]
name = "ramp"
center = [-0.055081, -0.05, 0.047425]
size = [0.3048, 0.5, 0.01]
euler_deg = [0.0, -20.0, 0.0]

[[box]]
name = "ramp-top"
center = [0.143209, -0.05, 0.052124]
size = [0.113582, 0.5, 0.104248]
"""
STAIRS = "".join(
    f"""
[[box]]
name = "step-{k + 1}"
center = [{x}, -0.05, {0.5 * h}]
size = [{w}, 0.5, {h}]
"""
    for k, (x, w, h) in enumerate(((-0.10, 0.10, 0.015), (0.0, 0.10, 0.03), (0.15, 0.20, 0.045)))
)


def sortie_world(index: int) -> World:
    """Sortie ``index``: out along +x over a ramp (even sorties) or steps (odd), across along
    +y, back along −x over the floor: flown forward, sideways and backward, in still air."""
    terrain = RAMP if index % 2 == 0 else STAIRS
    text = f"""
name = "flight-model-sortie-{index}"
description = "in-flight current model sortie {index}: terrain and open floor, still air"
floor = true
{terrain}
[mission]
start = [-0.35, 0.0]
goal = [-0.35, 0.35]
waypoints = [[0.35, 0.0], [0.35, 0.35]]
cruise_speed = 0.10
clearance_chords = 3.3
time_limit_s = {SORTIE_TIME_LIMIT_S}
"""
    return parse_world(text, f"<in-flight model sortie {index}>")


def fly_sortie(index: int, out_dir: str, *, seed: int) -> str:
    """Fly sortie ``index`` (a task); the path of its log."""
    folder = Path(out_dir) / f"sortie-{index}"
    options = FlightOptions(seed=seed, sense=True, in_flight_model=False, figures=False)
    fly(sortie_world(index), folder, options)
    return str(folder / "log.parquet")


def wingbeat_table(
    path: str | Path, ground: GroundCalibration, bounds: WallBounds
) -> tuple[np.ndarray, np.ndarray]:
    """(features, uncorrected rises) of every judged wingbeat of a recording."""
    perception = replay(read_recording(path), ground, bounds, FlightModel.none())
    rows = [r for r in perception.history or [] if r.rises and r.features is not None]
    values = np.array([r.features for r in rows], float).reshape(-1, len(FEATURES))
    rises = np.array([[r.rises[p] for p in PAIRS] for r in rows], float).reshape(-1, len(PAIRS))
    return values, rises


@dataclass(frozen=True)
class FlightModelFit:
    model: FlightModel
    recordings: list[str]
    values: np.ndarray  # wingbeats × FEATURES
    rises: np.ndarray  # wingbeats × PAIRS, uncorrected
    out_dir: Path


def calibrate_flight(
    out_dir: str | Path,
    flights: int = 8,
    *,
    logs: Sequence[str | Path] | None = None,
    workers: int | None = None,
    base_seed: int = 0,
    progress: bool = True,
) -> FlightModelFit:
    """Fly the sorties (or read ``logs``), fit the model, write the files (module docstring)."""
    out_dir = Path(out_dir)
    ground, bounds = GroundCalibration.default(), WallBounds.default()
    if logs:
        paths = [str(p) for p in logs]
        for p in paths:
            read_recording(p)  # every recording is checked before anything is written
        claim_output_dir(out_dir, "flight calibration")
        source = f"flapnav calibrate flight --logs ({len(paths)} recordings; flapnav {__version__})"
    else:
        claim_output_dir(out_dir, "flight calibration")
        tasks = [Task(fly_sortie, (k, str(out_dir)), label=f"sortie {k}") for k in range(flights)]
        paths = run_tasks(
            tasks, workers=workers, seed=base_seed, description="sorties", progress=progress
        )
        source = (
            f"flapnav calibrate flight --flights {flights} --seed {base_seed} "
            f"(flapnav {__version__}; simulated still-air sorties over a ramp or steps)"
        )
    tables = [wingbeat_table(p, ground, bounds) for p in paths]
    values = np.vstack([v for v, _ in tables])
    rises = np.vstack([r for _, r in tables])
    try:
        model = fit_flight_model(values, rises, source)
    except ValueError as err:
        raise ConfigError("command line", "--logs" if logs else "--flights", str(err)) from None
    model.save(out_dir / "flight_model.json")
    flight_model_figure(model, values, rises, out_dir / "flight_model.png")
    return FlightModelFit(model, paths, values, rises, out_dir)


def flight_model_figure(
    model: FlightModel, values: np.ndarray, rises: np.ndarray, path: Path
) -> None:
    """Per half-stroke, the rms rise before and after the model; and measured against
    predicted rise over the fitted wingbeats."""
    import matplotlib.pyplot as plt

    from flapnav.plots import save_figure

    names = [f"{w.value} {h.value}" for w, h in PAIRS]
    fig, (bars, scatter) = plt.subplots(1, 2, figsize=(11.0, 4.4))
    x = np.arange(len(PAIRS))
    bars.bar(x - 0.2, [model.free_rise[p] for p in PAIRS], 0.4, label="free current only")
    bars.bar(x + 0.2, [model.residual_rise[p] for p in PAIRS], 0.4, label="with the model")
    bars.set_xticks(x, names, rotation=20)
    bars.set_ylabel("rms rise ρ in free flight")
    bars.set_title(f"{model.wingbeats} free wingbeats")
    bars.legend(loc="lower center")
    free = np.all(np.abs(rises) < FREE_RISE, axis=1)
    for k, (pair, name) in enumerate(zip(PAIRS, names, strict=True)):
        predicted = values[free] @ np.array(model.coefficients[pair])
        measured = rises[free, k] - rises[free, k].mean()
        scatter.plot(predicted, measured, ".", ms=2, alpha=0.4, label=name)
    lim = FREE_RISE
    scatter.plot([-lim, lim], [-lim, lim], "k--", lw=0.8)
    scatter.set_xlim(-lim, lim)
    scatter.set_ylim(-lim, lim)
    scatter.set_xlabel("predicted rise ρ")
    scatter.set_ylabel("measured rise ρ (about its mean)")
    scatter.legend(markerscale=4, fontsize=8)
    fig.suptitle("in-flight current model: body rates and drive")
    save_figure(fig, path)

"""The Python API: one function per ``flapnav`` command, same defaults, typed results.

Every function is re-exported by the package (``flapnav.fly(...)``), imported only on first
use so that ``import flapnav`` stays fast. Robot parameters may be given as a
:class:`~flapnav.params.RobotParams` or as the path of a TOML override file, as ``--params``;
perception parameters likewise, as a
:class:`~flapnav.flight.perception_params.PerceptionParams` or a path, as ``--perception``.
docs/python-api.md lists each command's function and result, with examples.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from flapnav import API_FUNCTIONS

if TYPE_CHECKING:
    from flapnav.experiments.calibration import GroundSweep, WallCalibration
    from flapnav.experiments.flight import FlightResult
    from flapnav.experiments.inflight import FlightModelFit
    from flapnav.experiments.sense import SenseResult
    from flapnav.experiments.strikes import StrikeBattery
    from flapnav.experiments.sweep import SweepResult
    from flapnav.experiments.video import VideoResult
    from flapnav.flight.calibration import GroundCalibration, WallBounds
    from flapnav.flight.perception_params import PerceptionParams
    from flapnav.params import RobotParams
    from flapnav.sim.rig import StandResult
    from flapnav.world import World

__all__ = list(API_FUNCTIONS)

HOVER_DEFAULT_S = 20.0  # `flapnav fly hover` without --duration


def _params(params: RobotParams | str | Path | None) -> RobotParams:
    from flapnav.params import RobotParams, load_params

    if params is None or isinstance(params, RobotParams):
        return params or RobotParams()
    return load_params(params)


def _perception(params: PerceptionParams | str | Path | None) -> PerceptionParams:
    from flapnav.flight.perception_params import PerceptionParams, load_perception

    if params is None or isinstance(params, PerceptionParams):
        return params or PerceptionParams()
    return load_perception(params)


def _world_name(world: str | Path | World) -> str | None:
    return world if isinstance(world, str) else None


def fly(
    world: str | Path | World,
    out_dir: str | Path | None = None,
    *,
    seed: int = 0,
    hover_s: float | None = None,
    randomize: bool = False,
    sense: bool = True,
    time_limit_s: float | None = None,
    figures: bool = True,
    params: RobotParams | str | Path | None = None,
    perception: PerceptionParams | str | Path | None = None,
) -> FlightResult:
    """``flapnav fly``: fly a world once and write its run folder.

    As the command, the world ``"hover"`` hovers 20 s unless ``hover_s`` says otherwise; the
    run folder defaults to ``runs/NAME-seedN``.
    """
    from flapnav.experiments.flight import FlightOptions
    from flapnav.experiments.flight import fly as fly_world
    from flapnav.world import World, load_world

    if hover_s is None and _world_name(world) == "hover":
        hover_s = HOVER_DEFAULT_S
    loaded = world if isinstance(world, World) else load_world(world)
    out = Path(out_dir) if out_dir is not None else Path("runs") / f"{loaded.name}-seed{seed}"
    options = FlightOptions(
        seed=seed,
        hover_s=hover_s,
        randomize=randomize,
        sense=sense,
        time_limit_s=time_limit_s,
        figures=figures,
        perception=_perception(perception),
    )
    return fly_world(loaded, out, options, _params(params))


def stand(
    out_dir: str | Path,
    *,
    voltage_v: float = 12.0,
    clearance_chords: float | None = 3.3,
    wingbeats: int = 60,
    wall_side: str | None = None,
    wall_distance_m: float | None = None,
    frequency_hz: float | None = None,
    seed: int = 0,
    params: RobotParams | str | Path | None = None,
) -> StandResult:
    """``flapnav stand``: the force/torque stand; ``clearance_chords=None`` is ``--far``."""
    from flapnav.config import ConfigError
    from flapnav.experiments.stand import stand as run_stand
    from flapnav.sim.rig import StandConfig

    if wall_side is not None and wall_distance_m is None:
        raise ConfigError("arguments", "wall_distance_m", "required with wall_side")
    config = StandConfig(
        voltage_v=voltage_v,
        clearance_chords=clearance_chords,
        wingbeats=wingbeats,
        wall_side=wall_side,
        wall_distance_m=wall_distance_m or 0.0,
        frequency_hz=frequency_hz,
    )
    return run_stand(config, Path(out_dir), _params(params), seed=seed)


def calibrate_ground(
    out_dir: str | Path,
    workers: int | None = None,
    seed: int = 0,
    *,
    params: RobotParams | str | Path | None = None,
    **options: Any,
) -> GroundSweep:
    """``flapnav calibrate ground``; ``options`` as
    :func:`flapnav.experiments.calibration.calibrate_ground` (``voltages_v``, ...)."""
    from flapnav.experiments.calibration import calibrate_ground as run

    return run(out_dir, workers, seed, params=_params(params), **options)


def calibrate_wall(
    out_dir: str | Path,
    workers: int | None = None,
    seed: int = 0,
    *,
    params: RobotParams | str | Path | None = None,
    **options: Any,
) -> WallCalibration:
    """``flapnav calibrate wall``; ``options`` as
    :func:`flapnav.experiments.calibration.calibrate_wall` (``voltages_v``, ...)."""
    from flapnav.experiments.calibration import calibrate_wall as run

    return run(out_dir, workers, seed, params=_params(params), **options)


def calibrate_flight(
    out_dir: str | Path,
    flights: int = 8,
    *,
    logs: list[str | Path] | None = None,
    workers: int | None = None,
    seed: int = 0,
    progress: bool = True,
) -> FlightModelFit:
    """``flapnav calibrate flight``: fly ``flights`` still-air sorties (or read ``logs``) and
    fit the in-flight current model."""
    from flapnav.experiments.inflight import calibrate_flight as run

    return run(out_dir, flights, logs=logs, workers=workers, base_seed=seed, progress=progress)


def sweep(
    world: str | Path | World,
    trials: int,
    workers: int | None = None,
    backend: str = "local",
    out_dir: str | Path = "runs/sweep",
    base_seed: int = 0,
    sense: bool = True,
    *,
    hover_s: float | None = None,
    time_limit_s: float | None = None,
    figures: bool = True,
    params: RobotParams | str | Path | None = None,
    progress: bool = True,
) -> SweepResult:
    """``flapnav sweep``: Monte Carlo flights (:func:`flapnav.experiments.sweep.sweep`);
    ``"hover"`` hovers 20 s unless ``hover_s`` says otherwise, as the command."""
    from flapnav.experiments.sweep import sweep as run

    if hover_s is None and _world_name(world) == "hover":
        hover_s = HOVER_DEFAULT_S
    return run(
        world,
        trials,
        workers,
        backend,
        out_dir,
        base_seed,
        sense,
        hover_s=hover_s,
        time_limit_s=time_limit_s,
        figures=figures,
        params=_params(params) if params is not None else None,
        progress=progress,
    )


def sense(
    path: str | Path,
    out_dir: str | Path,
    *,
    ground_calibration: GroundCalibration | str | Path | None = None,
    wall_bounds: WallBounds | str | Path | None = None,
    mounted: bool = False,
    perception: PerceptionParams | str | Path | None = None,
) -> SenseResult:
    """``flapnav sense``: perception on a recorded CSV or a flight's ``log.parquet``
    (``mounted``: recorded on a test stand; ``perception``: its parameters)."""
    from flapnav.experiments.sense import sense as run
    from flapnav.flight.calibration import GroundCalibration, WallBounds

    if isinstance(ground_calibration, (str, Path)):
        ground_calibration = GroundCalibration.load(ground_calibration)
    if isinstance(wall_bounds, (str, Path)):
        wall_bounds = WallBounds.load(wall_bounds)
    params = _perception(perception)
    return run(
        path,
        out_dir,
        ground=ground_calibration,
        bounds=wall_bounds,
        mounted=mounted,
        params=params,
    )


def strikes(
    out_dir: str | Path,
    seeds: int = 5,
    *,
    workers: int | None = None,
    seed: int = 0,
    randomize: bool = False,
    payloads_g: tuple[float, ...] = (0.0,),
    progress: bool = True,
) -> StrikeBattery:
    """``flapnav strikes``: the free-flight strike battery (walls from six directions), one
    per payload (``--payload-g``)."""
    from flapnav.experiments.strikes import run_battery

    return run_battery(
        out_dir,
        seeds,
        workers=workers,
        base_seed=seed,
        randomize=randomize,
        payloads_g=payloads_g,
        progress=progress,
    )


def report(run_dir: str | Path) -> Path:
    """``flapnav report``: ``run_dir/report.html`` for a run or a sweep folder."""
    from flapnav.experiments.report import report as run

    return run(run_dir)


def video(
    run_dir: str | Path,
    out: str | Path | None = None,
    *,
    fps: float = 30.0,
    width: int = 640,
    height: int = 480,
) -> VideoResult:
    """``flapnav video``: an MP4 replay of a run folder (default ``run_dir/flight.mp4``)."""
    from flapnav.experiments.video import render_video

    return render_video(run_dir, out, fps, width, height)

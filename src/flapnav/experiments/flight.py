"""`flapnav fly`: one flight of the simulated robot with its flight software, and its run folder.

The loop (:class:`~flapnav.sim.runner.Runner`) is the design's onboard tick: plant.step
(sensors) → flight software (estimate, mission, control) → next drive voltages; every tick's
row (sensor samples, truth, estimates, commands) goes to the Parquet log. The flight stops
at the goal, the time limit, a crash (the torso touching the world, or the body tipped past
90°), numeric divergence, or Ctrl-C; whatever stops it, the run folder is completed:
metrics.json (with the status), log.parquet, map.json, world.toml, perception.toml (the
perception parameters flown with), figures.
"""

from __future__ import annotations

import enum
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import flapnav
from flapnav.argtypes import MAX_SIM_S
from flapnav.config import ConfigError
from flapnav.experiments.figures import flight_figures, merged_map_figure
from flapnav.experiments.mapping import merge_maps
from flapnav.experiments.scoring import obstacle_errors_m, terrain_errors_m
from flapnav.flight.calibration import GroundCalibration, WallBounds
from flapnav.flight.config import FlightParams
from flapnav.flight.direction import DirectionModel
from flapnav.flight.events import Direction
from flapnav.flight.inflight import FlightModel
from flapnav.flight.mission import Mission, MissionPlan, Phase
from flapnav.flight.navigation import contact_reach_m, side_reach_m
from flapnav.flight.perception import Perception
from flapnav.flight.perception_params import (
    PERCEPTION_FILE,
    PerceptionParams,
    check_perception,
    write_perception,
)
from flapnav.flight.reference import CarriedDepth, FlightReference
from flapnav.flight.software import FLIGHT_COLUMNS, FlightSoftware
from flapnav.frames import MotorCommand, SensorFrame
from flapnav.logs import LogWriter, write_json_atomic
from flapnav.params import RobotParams, rest_stroke_plane_height_m
from flapnav.params_check import check_params, check_seed
from flapnav.rundir import claim_output_dir
from flapnav.sim.plant import ROW_COLUMNS, Plant
from flapnav.sim.randomize import randomize
from flapnav.sim.runner import Runner
from flapnav.world import World

LOG_COLUMNS = ROW_COLUMNS + FLIGHT_COLUMNS
CHECKPOINT_ROWS = 60_000  # a killed run keeps all but the last ≤ 30 s of its log
SETTLE_AFTER_TAKEOFF_S = 2.0  # hover missions: settle (trims adapt) before the timed hover
SETTLE_AFTER_LANDING_S = 0.25  # motors off on the ground before the flight ends
CRASH_TILT_RAD = math.radians(90.0)  # past this the robot has lost its attitude: a crash


class Status(enum.StrEnum):
    """How a flight ended. The mission may believe it is done while the truth disagrees: the
    robot never left the ground (``no_takeoff``) or landed away from its goal
    (``missed_goal``); only a flight that truly flew to its goal is ``reached_goal``."""

    REACHED_GOAL = "reached_goal"
    NO_TAKEOFF = "no_takeoff"
    MISSED_GOAL = "missed_goal"
    TIME_LIMIT = "time_limit"
    CRASHED = "crashed"
    DIVERGED = "diverged"
    INTERRUPTED = "interrupted"


TAKEOFF_RISE_M = 0.01
"""Truth: the body rose this far above its rest height. A flight climbs to its mission
clearance (several centimetres); a robot that cannot lift itself shifts by a millimetre."""
TAKEOFF_AIRBORNE_S = 0.5
"""Truth: the landing gear was off every surface this long at a stretch (about 17 wingbeats):
a hop, a skid along a wall or the gear's contact flickering under the flapping is not a
flight."""
GOAL_TOLERANCE_M = 0.06
"""Truth: the body ended within the landing ring's radius (12 cm ring) of the goal, i.e.
the goal point lies under the ring."""


# a hover mission's time limit beyond its hover: take-off, the REFERENCE hovers, landing
HOVER_OVERHEAD_S = 16.0


@dataclass(frozen=True)
class FlightOptions:
    """How to fly a world. ``hover_s`` set: a hover mission at the start (take off, hover
    that long, land) instead of the world's route. ``perception``: what the wing-loading
    perception is tuned by (written to the run folder as ``perception.toml``)."""

    seed: int = 0
    hover_s: float | None = None
    randomize: bool = False
    sense: bool = False  # wing-loading perception drives altitude and wall avoidance
    in_flight_model: bool = True  # perception corrects by the in-flight current model
    time_limit_s: float | None = None  # default: the world's mission time limit
    figures: bool = True
    progress: bool = False  # a progress line on stderr (simulated seconds) while flying
    # points (x, y, m) the robot felt on earlier flights in this world: its map to start from
    felt_m: tuple[tuple[float, float], ...] = ()
    # the depth gain an earlier flight of this robot referenced: this one references only
    # its current scales, at the mission clearance over the pad
    carried_depth: CarriedDepth | None = None
    perception: PerceptionParams = field(default_factory=PerceptionParams)

    def __post_init__(self) -> None:
        check_seed(self.seed, "FlightOptions")
        check_perception(self.perception, "FlightOptions.perception")
        try:
            felt = np.asarray(self.felt_m, dtype=float).reshape(-1, 2)
        except (TypeError, ValueError):
            felt = None
        carried = self.carried_depth
        if carried is not None and not (
            isinstance(carried, CarriedDepth)
            and len(carried.depth_gain) == 2
            and all(math.isfinite(k) and k > 0.0 for k in carried.depth_gain)
            and carried.wingbeats > 0
        ):
            raise ConfigError(
                "FlightOptions",
                "carried_depth",
                f"must be a CarriedDepth with two positive gains, not {carried!r}",
            )
        if felt is None or not np.isfinite(felt).all():
            raise ConfigError(
                "FlightOptions", "felt_m", f"must be (x, y) points in m, not {self.felt_m!r}"
            )
        for key in ("hover_s", "time_limit_s"):
            value = getattr(self, key)
            if value is not None and not (
                isinstance(value, int | float) and 0.0 < value <= MAX_SIM_S
            ):
                raise ConfigError(
                    "FlightOptions",
                    key,
                    f"must be a duration in (0, {MAX_SIM_S:g}] s, not {value!r}",
                )


@dataclass
class FlightResult:
    status: Status
    metrics: dict
    out_dir: Path
    log: dict[str, np.ndarray] = field(repr=False, default_factory=dict)
    carried_depth: CarriedDepth | None = None  # what the flight's reference carries on


def mission_plan(world: World, options: FlightOptions) -> MissionPlan:
    """The flight plan from the world's mission and the robot's nominal design geometry."""
    design = RobotParams()
    mission = world.mission
    chord = design.wing.mean_chord_m
    geometry = {
        "cruise_speed_m_s": mission.cruise_speed_m_s,
        "clearance_m": mission.clearance_chords * chord,
        "rest_stroke_plane_m": rest_stroke_plane_height_m(design),
        "stroke_plane_offset_m": design.joints.stroke_plane_height_m,
        "chord_m": chord,
        "gear_reach_m": 0.5 * design.body.landing_ring_diameter_m
        + design.body.landing_ring_tube_radius_m,
        "ahead_reach_m": contact_reach_m(Direction.FRONT)[0],
        "side_reach_m": side_reach_m(),
        "sense_ground": options.sense,
        "avoid_walls": options.sense,
    }
    if options.hover_s is not None:
        start = tuple(mission.start_m)
        return MissionPlan(
            (start, start),
            hover_s=SETTLE_AFTER_TAKEOFF_S,
            final_hover_s=options.hover_s,
            **geometry,
        )
    route = tuple(tuple(p) for p in mission.route_m())
    # given only a goal, the robot finds its own way around what it feels
    return MissionPlan(
        route,
        replan=options.sense and len(route) == 2,
        felt_m=options.felt_m,
        depth_carried=options.sense and options.carried_depth is not None,
        **geometry,
    )


def fly(
    world: World,
    out_dir: Path,
    options: FlightOptions | None = None,
    params: RobotParams | None = None,
    flight_params: FlightParams | None = None,
) -> FlightResult:
    """Fly ``world`` once and write the run folder ``out_dir``."""
    options = options or FlightOptions()
    params = check_params(params or RobotParams(), "fly(params)")
    flight_params = flight_params or FlightParams()
    rng = np.random.default_rng(options.seed)
    if options.randomize:
        params = randomize(params, rng)
    out_dir = claim_output_dir(out_dir, "flight")
    world.write_copy(out_dir / "world.toml")
    write_perception(options.perception, out_dir / PERCEPTION_FILE)
    plan = mission_plan(world, options)
    mission = Mission(plan)
    perception = None
    if options.sense:
        ground, bounds = GroundCalibration.default(), WallBounds.default()
        perception = Perception(
            ground,
            bounds,
            reference=FlightReference(
                ground, bounds, options.perception.reference, options.carried_depth
            ),
            flight_model=None if options.in_flight_model else FlightModel.none(),
            direction_model=DirectionModel.default(),
            params=options.perception,
        )
    software = FlightSoftware(flight_params, mission, perception)
    time_limit = options.time_limit_s or (
        (options.hover_s + HOVER_OVERHEAD_S)
        if options.hover_s is not None
        else world.mission.time_limit_s
    )
    failure: Exception | None = None
    row = np.zeros(len(LOG_COLUMNS))
    n_plant = len(ROW_COLUMNS)
    wall_start = time.perf_counter()
    plant = Plant(world, params, rng=rng)
    log = LogWriter(out_dir / "log.parquet", LOG_COLUMNS, checkpoint_rows=CHECKPOINT_ROWS)
    runner = Runner(plant, software.step)
    bar = _FlightProgress(world.name, time_limit, plant.tick_dt_s, options.progress)
    plant_row, software_row, append = plant.row, software.row, log.append

    def after(frame: SensorFrame) -> Status | None:
        """Log the tick's row; how the flight ended if it did."""
        row[:n_plant] = plant_row
        row[n_plant:] = software_row
        append(row)
        if plant.diverged:
            return Status.DIVERGED
        if plant.contacts.torso or _tipped_over(plant_row):
            return Status.CRASHED
        if mission.done_for_s(frame.t_s) >= SETTLE_AFTER_LANDING_S:
            return Status.REACHED_GOAL if mission.reached_goal else Status.TIME_LIMIT
        return None

    try:
        max_ticks = math.ceil(time_limit / plant.tick_dt_s)
        ended = runner.run(MotorCommand(0.0, 0.0), max_ticks, after=after, progress=bar.update)
        status = Status.TIME_LIMIT if ended is None else ended
    except KeyboardInterrupt:
        status = Status.INTERRUPTED
    except Exception as error:  # a bug must not cost the run folder: record it, then raise
        status = Status.INTERRUPTED
        failure = error
    finally:
        bar.close()
        plant.close()
        table = log.to_table()
        log.close()
    wall = time.perf_counter() - wall_start
    flight_time = runner.ticks * plant.tick_dt_s
    columns = {name: table.column(name).to_numpy() for name in table.column_names}
    if status in (Status.REACHED_GOAL, Status.TIME_LIMIT):
        status = truthful_outcome(columns, plan, status)
    metrics = flight_metrics(columns, world, plan)
    metrics.update(
        {
            "status": status.value,
            "reached_goal": status == Status.REACHED_GOAL,
            "flight_time_s": flight_time,
            "sim_wall_time_s": wall,
            "real_time_factor": flight_time / wall if wall > 0 else None,
            "seed": options.seed,
            "world": world.name,
            "version": flapnav.__version__,
            "collisions_true": plant.contacts.wing_episodes,
            "collisions_detected": len(software.obstacles),
            "stalls": len(mission.blocked),  # held back with no collision event (on_blocked)
            "randomized": options.randomize,
            "sense": options.sense,
        }
    )
    if failure is not None:
        metrics["error"] = f"{type(failure).__name__}: {failure}"
    flight_map = build_map(mission, software)
    metrics.update(map_metrics(flight_map, world))
    write_json_atomic(out_dir / "map.json", flight_map)
    if options.figures:
        planned = mission.route_m if plan.replan else None
        flight_figures(columns, world, plan, out_dir, flight_map, planned)
    write_json_atomic(out_dir / "metrics.json", metrics)  # last: its presence means complete
    if failure is not None:
        raise failure
    carried = None if perception is None else CarriedDepth.of(perception.reference)
    return FlightResult(status, metrics, out_dir, columns, carried)


class _FlightProgress:
    """A progress line of simulated time on stderr (rich), or nothing."""

    def __init__(self, name: str, limit_s: float, tick_dt_s: float, show: bool) -> None:
        self._tick_dt_s = tick_dt_s
        self._bar = None
        if show:
            from rich.console import Console
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self._bar = Progress(
                TextColumn(f"fly {name}"),
                BarColumn(),
                TextColumn("{task.completed:.0f} / {task.total:.0f} s simulated"),
                TimeElapsedColumn(),
                console=Console(stderr=True),
                transient=True,
            )
            self._task = self._bar.add_task(name, total=limit_s)
            self._bar.start()

    def update(self, ticks: int) -> None:
        if self._bar is not None:
            self._bar.update(self._task, completed=ticks * self._tick_dt_s)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None


def _longest_run(flags: np.ndarray) -> int:
    """The length of the longest stretch of True in ``flags`` (the gear's contact flickers
    while the flapping shakes a robot that sits on the floor)."""
    edges = np.diff(np.concatenate(([0], flags.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return int((ends - starts).max()) if starts.size else 0


def truthful_outcome(log: dict[str, np.ndarray], plan: MissionPlan, claimed: Status) -> Status:
    """What a flight that ended ``claimed`` (the mission done, or out of time) truly did, from
    the log's truth (scoring only): ``no_takeoff`` if it never flew; a mission done is
    ``reached_goal`` only if it ended within GOAL_TOLERANCE_M of its goal."""
    z = log["z_m"]
    dt = float(np.median(np.diff(log["t_s"]))) if z.size > 1 else 0.0
    airborne_s = _longest_run(log["contact_gear"] == 0.0) * dt
    if z.size == 0 or z.max() - z[0] < TAKEOFF_RISE_M or airborne_s < TAKEOFF_AIRBORNE_S:
        return Status.NO_TAKEOFF
    if claimed != Status.REACHED_GOAL:
        return claimed
    goal = np.asarray(plan.route_m[-1], dtype=float)
    if math.hypot(log["x_m"][-1] - goal[0], log["y_m"][-1] - goal[1]) > GOAL_TOLERANCE_M:
        return Status.MISSED_GOAL
    return Status.REACHED_GOAL


_ROLL, _PITCH = ROW_COLUMNS.index("roll_rad"), ROW_COLUMNS.index("pitch_rad")
_COS_CRASH_TILT = math.cos(CRASH_TILT_RAD)


def _tipped_over(plant_row: np.ndarray) -> bool:
    """Whether the true tilt of the thrust axis from the vertical is past CRASH_TILT_RAD
    (scoring only); cos(tilt) = cos(roll)·cos(pitch), compared without an arccos each tick."""
    return math.cos(plant_row[_ROLL]) * math.cos(plant_row[_PITCH]) < _COS_CRASH_TILT


def fly_many(
    world: World,
    out_dir: Path,
    flights: int,
    options: FlightOptions | None = None,
    params: RobotParams | None = None,
) -> list[FlightResult]:
    """Several flights in one world (seeds seed, seed+1, ...), each in out_dir/flight-K/, each
    starting from the map of the ones before (their obstacle points: a robot given only a
    goal plans its route around them) and from the depth gain the first one referenced (so
    each later one references only its current scales, at its lower hover); their merged
    map (map.json), its figure
    (merged_map.png), each flight's time and strikes (metrics.json), the world and the
    perception parameters flown in out_dir."""
    from dataclasses import replace as _replace

    options = options or FlightOptions()
    out_dir = claim_output_dir(out_dir, "flights")
    results, maps = [], []
    carried = options.carried_depth
    for k in range(flights):
        felt = tuple((o["x"], o["y"]) for m in maps for o in m["obstacles"])
        flight_options = _replace(
            options, seed=options.seed + k, felt_m=options.felt_m + felt, carried_depth=carried
        )
        results.append(fly(world, out_dir / f"flight-{k}", flight_options, params))
        carried = results[-1].carried_depth or carried  # a flight that referenced nothing
        maps.append(json.loads((results[-1].out_dir / "map.json").read_text()))
        if results[-1].status == Status.INTERRUPTED:
            break  # a stop request ends the whole command, not just this flight
    merged = merge_maps(maps)
    write_json_atomic(out_dir / "map.json", merged)
    world.write_copy(out_dir / "world.toml")
    write_perception(options.perception, out_dir / PERCEPTION_FILE)
    merged_map_figure(world, maps, out_dir / "merged_map.png")
    write_json_atomic(
        out_dir / "metrics.json",
        {
            "flights": flights,
            "flown": len(results),
            "statuses": [r.status.value for r in results],
            "reached_goal": sum(r.status == Status.REACHED_GOAL for r in results),
            "flight_times_s": [r.metrics.get("flight_time_s") for r in results],
            "route_times_s": [r.metrics.get("main_phase_s") for r in results],
            "strikes": [len(m["obstacles"]) for m in maps],
            **map_metrics(merged, world),  # the merged map against the true geometry
            "world": world.name,
            "version": flapnav.__version__,
        },
    )
    return results


def build_map(mission: Mission, software: FlightSoftware) -> dict:
    """What the robot believes about its surroundings (spec/run-output.md ``map.json``)."""
    terrain = [[s.x_m, s.y_m, s.z_m] for s in mission.terrain.samples]
    obstacles = [
        {"t": o.t_s, "x": o.x_m, "y": o.y_m, "z": o.z_m, "direction": o.direction.value}
        for o in software.obstacles
    ]
    return {"frame": "world", "units": "m", "terrain": terrain, "obstacles": obstacles}


def map_metrics(flight_map: dict, world: World) -> dict:
    """Scoring of the map against the true geometry (truth is used here only)."""
    terrain = terrain_errors_m(flight_map["terrain"], world)
    obstacles = obstacle_errors_m(flight_map["obstacles"], world)
    return {
        "terrain_rmse_m": float(np.sqrt(np.mean(terrain**2))) if terrain.size else None,
        "terrain_samples": int(terrain.size),
        "obstacle_error_median_m": float(np.median(obstacles)) if obstacles.size else None,
        "obstacle_error_p90_m": float(np.percentile(obstacles, 90)) if obstacles.size else None,
    }


def flight_metrics(log: dict[str, np.ndarray], world: World, plan: MissionPlan) -> dict:
    """Scoring from the truth in the log (never seen by the flight software).

    ``position_rms_m`` and ``cross_track_rms_m`` are over the mission's main phase (the route,
    or the timed hover of a hover mission), after take-off and its settling; the take-off's
    worst excursion is reported on its own.
    """
    phase = log["phase"]
    main = phase == Phase.ROUTE
    airborne = main | (phase == Phase.HOVER) | (phase == Phase.TAKEOFF)
    if not main.any():
        return {"position_rms_m": None, "cross_track_rms_m": None}
    truth = np.column_stack((log["x_m"], log["y_m"], log["z_m"]))
    ref = np.column_stack((log["ref_x_m"], log["ref_y_m"], log["ref_z_m"]))
    error = np.linalg.norm(truth - ref, axis=1)
    route = np.array(plan.route_m)
    cross = np.array([Mission.cross_track_m(route, p[:2]) for p in truth[main][::20]])
    attitude = np.degrees(np.abs(np.column_stack((log["roll_rad"], log["pitch_rad"]))))
    estimate = np.column_stack((log["est_x_m"], log["est_y_m"]))
    horizontal_estimate_error = np.linalg.norm(estimate - truth[:, :2], axis=1)
    return {
        "position_rms_m": float(np.sqrt(np.mean(error[main] ** 2))),
        "position_max_m": float(error[main].max()),
        "cross_track_rms_m": float(np.sqrt(np.mean(cross**2))),
        "max_roll_pitch_deg": float(attitude[main].max()),
        "takeoff_max_error_m": float(error[airborne & ~main].max())
        if (airborne & ~main).any()
        else None,
        "estimate_error_max_m": float(np.nanmax(horizontal_estimate_error[airborne])),
        "main_phase_s": float(np.ptp(log["t_s"][main])),
    }

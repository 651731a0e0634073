"""``flapnav strikes``: the free-flight strike battery.

The robot flies into a wall from each of the six directions (``front``/``back``: a wall across
the route; the four sides: the wall's edge on the route, so only one wing reaches it), each
flight approaching its own way (:func:`draw_approach`). A flight is scored from its log's truth
(the first touch's wing(s) and sweep) against the first obstacle in its ``map.json``, and as
the benchmark scores it: against the true touch that founded that strike
(:mod:`flapnav.benchmark.score`), with Wilson 95 % intervals. A ``split`` (the benchmark's
dev or test seeds) keeps a battery that reports apart from the ones that fit.
docs/cli.md (``flapnav strikes``) gives the geometry, the scoring and the files written.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from flapnav import __version__
from flapnav.benchmark.run import SPLIT_SEEDS, Split
from flapnav.benchmark.score import first_touch_within, score_flight
from flapnav.benchmark.summary import wilson_interval
from flapnav.experiments.executor import Task, run_tasks
from flapnav.experiments.flight import FlightOptions, fly
from flapnav.flight.config import FlightParams
from flapnav.flight.events import Direction
from flapnav.flight.mission import Phase
from flapnav.logs import read_log, write_json_atomic
from flapnav.params import RobotParams, with_payload
from flapnav.rundir import claim_output_dir
from flapnav.world import World, parse_world

DIRECTIONS = tuple(d.value for d in Direction)
WALL_WIDTH_M = 0.30
WALL_THICKNESS_M = 0.02
WALL_HEIGHT_M = 0.6096
APPROACH_M = 0.15  # from the start to the wall's face (the middle of the drawn span)
APPROACH_SPREAD_M = 0.02  # the distance drawn in APPROACH_M ± this
LATERAL_SPREAD_M = 0.005  # the route's offset along y, drawn in ± this (the other wing's
# root lies 14 mm from the centre line: it stays clear of a wall edge there)
CRUISE_M_S = 0.10
CRUISE_SPREAD_M_S = 0.02  # the speed drawn in CRUISE_M_S ± this
TIME_LIMIT_S = 16.0
MAX_PAYLOAD_G = 9.0  # with 12 g hover needs about 17 V


@dataclass(frozen=True)
class Approach:
    """How one flight meets its wall: the route's start ``distance_m`` before the wall's
    face, offset ``lateral_m`` along y (+y: toward the left wing), flown at ``speed_m_s``."""

    distance_m: float = APPROACH_M
    lateral_m: float = 0.0
    speed_m_s: float = CRUISE_M_S


def draw_approach(rng: np.random.Generator) -> Approach:
    """An approach drawn uniformly within the spreads about the nominal one."""
    distance, lateral, speed = rng.uniform(-1.0, 1.0, size=3)
    return Approach(
        APPROACH_M + APPROACH_SPREAD_M * float(distance),
        LATERAL_SPREAD_M * float(lateral),
        CRUISE_M_S + CRUISE_SPREAD_M_S * float(speed),
    )


def battery_world(direction: str, approach: Approach = Approach()) -> World:
    """The world of one battery direction (module docstring), met by ``approach``."""
    if direction not in DIRECTIONS:
        raise ValueError(f"unknown direction {direction!r}")
    sign = 1.0 if direction.startswith("front") else -1.0
    face = 0.5 * WALL_THICKNESS_M
    start = -sign * (face + approach.distance_m)
    goal = sign * (face + APPROACH_M + 0.1)
    y = approach.lateral_m
    side = {"left": 1.0, "right": -1.0}.get(direction.rpartition("-")[2], 0.0)
    centre_y = side * 0.5 * WALL_WIDTH_M
    text = f"""
name = "strike-{direction}"
description = "free-flight strike battery: a wall struck {direction}"
floor = true

[[box]]
name = "wall"
center = [0.0, {centre_y}, {0.5 * WALL_HEIGHT_M}]
size = [{WALL_THICKNESS_M}, {WALL_WIDTH_M}, {WALL_HEIGHT_M}]

[mission]
start = [{start}, {y}]
goal = [{goal}, {y}]
cruise_speed = {approach.speed_m_s}
clearance_chords = 3.3
time_limit_s = {TIME_LIMIT_S}
"""
    return parse_world(text, f"<strike battery: {direction}>")


@dataclass(frozen=True)
class StrikeRow:
    direction: str  # the battery's direction (the wall's place)
    seed: int  # the flight's
    payload_g: float  # carried in the torso
    approach_m: float  # the drawn approach (Approach)
    lateral_m: float
    speed_m_s: float
    drive_v: float  # the median drive amplitude over the flight's route
    struck: str | None  # the first touch, from the truth in the log
    sensed: str | None  # the flight software's first obstacle (resolved)
    raw: str | None  # the perception's first collision event
    right: bool
    touch_t_s: float | None
    sensed_t_s: float | None
    founded_by: str | None  # the true touch that founded the first sensed strike ("gear":
    # the landing gear alone was touching then)
    founded_beside: bool | None  # that touch one wing's at mid-stroke (either half is right)
    right_by_touch: bool | None  # the benchmark's judgement (None: nothing sensed or touched)
    point_error_m: float | None  # the first strike's point from the nearest true surface


COLUMNS = tuple(f.name for f in fields(StrikeRow))  # of strike_battery.csv


def first_touch(log: dict[str, np.ndarray]) -> tuple[str | None, float | None]:
    """The first wing touch's direction and time on the route (the log's ``phase``: a robot
    carrying a payload can brush the floor with a wing as it takes off), from the truth
    columns of a flight log."""
    touch = first_touch_within(log, log["phase"] == float(Phase.ROUTE))
    return (None, None) if touch is None else (touch.direction, touch.t_s)


def fly_direction(
    direction: str,
    index: int,
    out_dir: str,
    randomize: bool,
    payload_g: float = 0.0,
    *,
    seed: int,
    flight_params: FlightParams | None = None,
) -> StrikeRow:
    """Flight ``index`` of a direction (a task: ``seed`` is the flight's), carrying
    ``payload_g``, with the flight software's ``flight_params`` (the defaults without).
    The approach is drawn from the seed's first child (the flight itself draws from the
    seed)."""
    name = f"{direction}-{index}" if payload_g == 0.0 else f"{direction}-{payload_g:g}g-{index}"
    folder = Path(out_dir) / name
    approach = draw_approach(np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0]))
    options = FlightOptions(seed=seed, sense=True, randomize=randomize, figures=False)
    world = battery_world(direction, approach)
    fly(world, folder, options, with_payload(RobotParams(), 1e-3 * payload_g), flight_params)
    columns = ["t_s", "contact_wing_left", "contact_wing_right", "stroke_left_rad", "phase"]
    log = read_log(
        folder / "log.parquet",
        [*columns, "stroke_right_rad", "event_collision", "cmd_amplitude_v"],
    )
    route = log["phase"] == float(Phase.ROUTE)
    drive = float(np.median(log["cmd_amplitude_v"][route])) if route.any() else math.nan
    struck, touch_t = first_touch(log)
    obstacles = json.loads((folder / "map.json").read_text())["obstacles"]
    sensed = obstacles[0]["direction"] if obstacles else None
    sensed_t = obstacles[0]["t"] if obstacles else None
    codes = np.flatnonzero(log["event_collision"])
    raw = list(Direction)[int(log["event_collision"][codes[0]]) - 1].value if codes.size else None
    score = score_flight(folder, world)
    founded = score.sensed_touch
    founded_by = founded.direction if founded else ("gear" if score.sensed_by_gear else None)
    return StrikeRow(
        direction,
        seed,
        payload_g,
        approach.distance_m,
        approach.lateral_m,
        approach.speed_m_s,
        drive,
        struck,
        sensed,
        raw,
        sensed == direction,
        touch_t,
        sensed_t,
        founded_by,
        None if founded is None else founded.beside,
        score.strike_direction_right,
        score.obstacle_errors_m[0] if score.obstacle_errors_m else None,
    )


def summarise(rows: Sequence[StrikeRow]) -> dict:
    """Rates overall and per direction (``right``: the first sensed strike's direction is
    the wall's; ``touched``: the flight touched the wall as the battery meant it to)."""

    def rates(subset: Sequence[StrikeRow]) -> dict:
        n = len(subset)
        judged = [r.right_by_touch for r in subset if r.right_by_touch is not None]
        errors = [r.point_error_m for r in subset if r.point_error_m is not None]
        return {
            "flights": n,
            "right": sum(r.right for r in subset),
            "right_rate": sum(r.right for r in subset) / n if n else None,
            "sensed": sum(r.sensed is not None for r in subset),
            "touched_as_meant": sum(r.struck == r.direction for r in subset),
            "raw_right": sum(r.raw == r.direction for r in subset),
            "judged_by_touch": len(judged),
            "founded_by_gear": sum(r.founded_by == "gear" for r in subset),
            "right_by_touch": sum(judged),
            "right_by_touch_rate": sum(judged) / len(judged) if judged else None,
            "right_by_touch_ci95": wilson_interval(sum(judged), len(judged)),
            "point_error_median_m": float(np.median(errors)) if errors else None,
            "point_error_p90_m": float(np.percentile(errors, 90)) if errors else None,
        }

    payloads = sorted({r.payload_g for r in rows})
    return {
        "version": __version__,
        "overall": rates(rows),
        "per_direction": {d: rates([r for r in rows if r.direction == d]) for d in DIRECTIONS},
        "per_payload": {
            f"{g:g}": {
                **rates([r for r in rows if r.payload_g == g]),
                "drive_v": float(np.nanmedian([r.drive_v for r in rows if r.payload_g == g])),
            }
            for g in payloads
        },
    }


@dataclass(frozen=True)
class StrikeBattery:
    rows: list[StrikeRow]
    summary: dict  # as summary.json
    out_dir: Path


def run_battery(
    out_dir: str | Path,
    seeds: int = 5,
    *,
    workers: int | None = None,
    base_seed: int = 0,
    randomize: bool = False,
    payloads_g: Sequence[float] = (0.0,),
    progress: bool = True,
    split: Split | str | None = None,
) -> StrikeBattery:
    """Fly ``seeds`` flights per direction and payload; write the CSV, summary and figure.
    With a ``split``, the flights' base seed is ``base_seed`` into that split's seeds."""
    if split is not None:
        base_seed += SPLIT_SEEDS[Split(split)].start
    out_dir = claim_output_dir(out_dir, "strikes")
    tasks = [
        Task(fly_direction, (d, k, str(out_dir), randomize, g), label=f"{d} {g:g} g #{k}")
        for g in payloads_g
        for d in DIRECTIONS
        for k in range(seeds)
    ]
    rows = run_tasks(
        tasks, workers=workers, seed=base_seed, description="strike battery", progress=progress
    )
    tmp = out_dir / "strike_battery.csv.tmp"
    with tmp.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow(asdict(row))
    tmp.replace(out_dir / "strike_battery.csv")
    summary = summarise(rows) | {
        "split": None if split is None else Split(split).value,
        "base_seed": base_seed,
        "randomize": randomize,
    }
    write_json_atomic(out_dir / "summary.json", summary)
    battery_figure(rows, out_dir / "strike_battery.png")
    return StrikeBattery(rows, summary, out_dir)


def battery_figure(rows: Sequence[StrikeRow], path: Path) -> None:
    """Counts of what was sensed (columns) for each wall direction (rows)."""
    import matplotlib.pyplot as plt

    from flapnav.plots import save_figure

    answers = [*DIRECTIONS, "none"]
    counts = np.zeros((len(DIRECTIONS), len(answers)), dtype=int)
    for r in rows:
        counts[DIRECTIONS.index(r.direction), answers.index(r.sensed or "none")] += 1
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    ax.imshow(counts, cmap="Blues", vmin=0, vmax=max(1, int(counts.max())))
    for i in range(counts.shape[0]):
        for j in range(counts.shape[1]):
            if counts[i, j]:  # white on the dark cells, black on the pale ones
                colour = "white" if counts[i, j] > 0.5 * counts.max() else "black"
                ax.text(j, i, str(counts[i, j]), ha="center", va="center", color=colour)
    ax.set_xticks(range(len(answers)), answers, rotation=45, ha="right")
    ax.set_yticks(range(len(DIRECTIONS)), DIRECTIONS)
    ax.set_xlabel("sensed (first strike)")
    ax.set_ylabel("wall")
    right = sum(r.right for r in rows)
    ax.set_title(f"free-flight strikes: {right}/{len(rows)} sensed from the right direction")
    save_figure(fig, path)

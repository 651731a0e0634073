"""The paper's calibration experiments on the simulated stand: ground effect and wall strikes.

Each stand point mounts the robot at a clearance (optionally beside a wall), drives both wings
with the pure cosine, and measures its currents with the flight software's own wingbeat
tracker, so a calibration holds exactly the statistic the detectors compare against.
:func:`calibrate_ground` sweeps clearance and voltage (and the drive bias at 3.3 c̄);
:func:`calibrate_wall` runs the four single-wing strike scenarios. docs/cli.md (``flapnav
calibrate``) lists the grids and the files written.
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flapnav import __version__
from flapnav.experiments import perception_figures as figures
from flapnav.experiments.executor import Task, run_tasks
from flapnav.flight.calibration import (
    DEFAULT_BAND_CHORDS,
    FIT_CLEARANCE_CHORDS,
    BiasResponse,
    GroundCalibration,
    HalfStrokeBound,
    LinearFit,
    WallBounds,
)
from flapnav.flight.waveform import WingKinematics
from flapnav.flight.wingbeat import HalfStroke, Wing, WingbeatTracker
from flapnav.frames import SensorFrame
from flapnav.logs import write_json_atomic
from flapnav.params import RobotParams
from flapnav.rundir import claim_output_dir
from flapnav.sim.kernel import COL
from flapnav.sim.rig import CosineDrive, StandConfig, stand_plant, tick_loads_n
from flapnav.sim.runner import Runner

GROUND_CLEARANCES_CHORDS = (
    15.0, 10.0, 7.0, 6.0, 5.5, 5.0, 4.75, 4.5, 4.25, 4.0, 3.8, 3.6, 3.5, 3.4, 3.3, 3.2, 3.1,
    3.0, 2.9, 2.8, 2.7, 2.6, 2.5, 2.4, 2.3, 2.2, 2.1, 2.0, 1.9, 1.8, 1.7, 1.6, 1.5,
)  # fmt: skip
CALIBRATION_VOLTAGES_V = (10.0, 11.0, 12.0, 13.0, 14.0, 15.0)
CALIBRATION_BIASES_V = (
    -3.0,
    -2.5,
    -2.0,
    -1.5,
    -1.0,
    -0.5,
    0.5,
    1.0,
    1.5,
    2.0,
    2.5,
    3.0,
)  # drive bias (pitch) response at 3.3 c̄
DATASETS = 20
WINGBEATS_PER_DATASET = 3
SETTLE_WINGBEATS = 6
WALL_DISTANCE_M = 0.062  # the stand's default: strikes near 60° of stroke


def default_wall_distance_m(voltage_v: float) -> float:
    """The wall of the strike calibration: the stand's 0.062 m from 12 V up (a strike near
    60° of the 70° stroke there); 3 mm nearer per volt below, where the stroke is shorter
    (10 V: 0.056 m for its 59°, 8 V: 0.050 m)."""
    return WALL_DISTANCE_M - 0.003 * max(0.0, 12.0 - voltage_v)


WALL_SCENARIOS = {  # wall side → (wing that strikes, sweep in which it meets the wall)
    "front-left": (Wing.LEFT, HalfStroke.FORWARD),
    "back-left": (Wing.LEFT, HalfStroke.BACKWARD),
    "front-right": (Wing.RIGHT, HalfStroke.FORWARD),
    "back-right": (Wing.RIGHT, HalfStroke.BACKWARD),
}
GROUND_SWEEP_COLUMNS = (
    "clearance_chords",
    "voltage_v",
    "lift_n",
    "wing_drag_n",
    "current_left_a",
    "current_right_a",
)
WALL_COLUMNS = ("voltage_v", "wing", "half_stroke", "current_free_a", "current_strike_a")
PAPER_FIT = {  # paper: i = slope·V + intercept at 3.3 c̄
    "left": {"slope_a_per_v": 0.015, "intercept_a": 0.062},
    "right": {"slope_a_per_v": 0.014, "intercept_a": 0.037},
}
HALF_KEYS = tuple(f"{w.value}_{h.value}" for w in Wing for h in HalfStroke)


@dataclass(frozen=True)
class StandPoint:
    """One stand point's means over its datasets (currents from the wingbeat tracker)."""

    voltage_v: float
    clearance_chords: float | None
    wall_side: str | None
    bias_v: float
    lift_n: float
    wing_drag_n: float
    current_left_a: float
    current_right_a: float
    half_current_a: dict[str, float]  # "left_forward" ... → half-stroke mean current
    dataset_std_a: tuple[float, float]  # scatter of the datasets' cycle means, left, right
    contact_fraction: tuple[float, float]  # truth: ticks with each wing touching the world
    wingbeats: int


def measure_point(
    voltage_v: float,
    clearance_chords: float | None,
    *,
    wall_side: str | None = None,
    wall_distance_m: float = WALL_DISTANCE_M,
    bias_v: float = 0.0,
    datasets: int = DATASETS,
    wingbeats_per_dataset: int = WINGBEATS_PER_DATASET,
    settle_wingbeats: int = SETTLE_WINGBEATS,
    params: RobotParams | None = None,
    seed: int = 0,
) -> StandPoint:
    """Run one stand point (see the module docstring)."""
    params = params or RobotParams()
    frequency = params.sim.flap_frequency_hz
    drive = CosineDrive(frequency, WingKinematics(voltage_v, bias_v=bias_v))
    config = StandConfig(
        voltage_v, clearance_chords, wall_side=wall_side, wall_distance_m=wall_distance_m
    )
    wanted = datasets * wingbeats_per_dataset
    tracker = WingbeatTracker()
    rows = []
    contacts = np.zeros(2)
    lift_sum = drag_sum = 0.0
    ticks_in_beat = recorded_ticks = 0
    with stand_plant(config, params, np.random.default_rng(seed)) as plant:
        row = plant.row
        c_left, c_right = COL["contact_wing_left"], COL["contact_wing_right"]
        max_ticks = math.ceil((wanted + settle_wingbeats + 4) / frequency / plant.tick_dt_s)

        def after(frame: SensorFrame) -> bool:
            """Sum the tick into its wingbeat; at a wingbeat's end keep its row; True once
            ``wanted`` rows are kept."""
            nonlocal contacts, lift_sum, drag_sum, ticks_in_beat, recorded_ticks
            lift, drag = tick_loads_n(plant)
            lift_sum += lift
            drag_sum += drag
            ticks_in_beat += 1
            stats = tracker.update_frame(frame)
            if tracker.wingbeats > settle_wingbeats:
                contacts += (row[c_left], row[c_right])
                recorded_ticks += 1
            if stats is None:
                return False
            if stats.index >= settle_wingbeats:
                halves = [stats.wing(w).half(h).mean_current_a for w in Wing for h in HalfStroke]
                rows.append(
                    (
                        lift_sum / ticks_in_beat,
                        drag_sum / ticks_in_beat,
                        stats.left.mean_current_a,
                        stats.right.mean_current_a,
                        *halves,
                    )
                )
            lift_sum = drag_sum = 0.0
            ticks_in_beat = 0
            return len(rows) >= wanted

        plant.aero.reset_accumulators()
        Runner(plant, drive).run(drive.at(plant.t_s), max_ticks, after=after)
    if len(rows) < wanted:
        raise RuntimeError(
            f"stand at {voltage_v:g} V, {clearance_chords} c̄, wall {wall_side}: "
            f"only {len(rows)} of {wanted} wingbeats measured"
        )
    table = np.array(rows[:wanted])
    per_dataset = table.reshape(datasets, wingbeats_per_dataset, -1).mean(axis=1)
    mean = per_dataset.mean(axis=0)
    std = per_dataset.std(axis=0, ddof=1) if datasets > 1 else np.zeros_like(mean)
    return StandPoint(
        voltage_v=voltage_v,
        clearance_chords=clearance_chords,
        wall_side=wall_side,
        bias_v=bias_v,
        lift_n=float(mean[0]),
        wing_drag_n=float(mean[1]),
        current_left_a=float(mean[2]),
        current_right_a=float(mean[3]),
        half_current_a={k: float(v) for k, v in zip(HALF_KEYS, mean[4:], strict=True)},
        dataset_std_a=(float(std[2]), float(std[3])),
        contact_fraction=tuple(float(c) for c in contacts / max(recorded_ticks, 1)),
        wingbeats=wanted,
    )


def _points(
    specs: Sequence[tuple[float, float | None, str | None, float]],
    *,
    workers: int | None,
    seed: int,
    description: str,
    progress: bool,
    **kwargs,
) -> list[StandPoint]:
    """Stand points (voltage, clearance, wall side, bias) in parallel, in order."""
    tasks = [
        Task(
            measure_point,
            (v, c),
            {"wall_side": side, "bias_v": bias, **kwargs},
            label=f"{v:g} V, {c} c̄, wall {side}, bias {bias:g} V",
        )
        for v, c, side, bias in specs
    ]
    return run_tasks(tasks, workers=workers, seed=seed, description=description, progress=progress)


def _write_csv(path: Path, header: Sequence[str], rows: Sequence[Sequence[object]]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        for row in rows:
            writer.writerow([f"{v:.9g}" if isinstance(v, float) else v for v in row])
    tmp.replace(path)


def _volts_text(voltages: Sequence[float]) -> str:
    return " ".join(f"{v:g}" for v in voltages)


def _extremum(x: np.ndarray, y: np.ndarray, largest: bool) -> float:
    """Where y peaks (or dips), refined by a parabola through the best grid point and its
    neighbours (x need not be uniform)."""
    order = np.argsort(x)
    x, y = x[order], y[order]
    k = int(np.argmax(y) if largest else np.argmin(y))
    if k == 0 or k == len(x) - 1:
        return float(x[k])
    a, b, _ = np.polyfit(x[k - 1 : k + 2], y[k - 1 : k + 2], 2)
    if a == 0.0:
        return float(x[k])
    return float(np.clip(-b / (2.0 * a), x[k - 1], x[k + 1]))


# --- ground ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class GroundSweep:
    """The ground sweep: points, fits and where the lift peaks / the drag dips per voltage."""

    points: list[StandPoint]
    calibration: GroundCalibration
    lift_peak_chords: dict[float, float]
    drag_minimum_chords: dict[float, float]
    current_minimum_chords: dict[float, tuple[float, float]]
    wall_time_s: float


def calibrate_ground(
    out_dir: str | Path,
    workers: int | None = None,
    seed: int = 0,
    *,
    clearances_chords: Sequence[float] = GROUND_CLEARANCES_CHORDS,
    voltages_v: Sequence[float] = CALIBRATION_VOLTAGES_V,
    biases_v: Sequence[float] = CALIBRATION_BIASES_V,
    datasets: int = DATASETS,
    wingbeats_per_dataset: int = WINGBEATS_PER_DATASET,
    settle_wingbeats: int = SETTLE_WINGBEATS,
    params: RobotParams | None = None,
    progress: bool = True,
) -> GroundSweep:
    """The paper's ground-effect sweep on the stand; writes its files into ``out_dir``."""
    start = time.perf_counter()
    clearances = sorted({float(c) for c in clearances_chords}, reverse=True)
    if FIT_CLEARANCE_CHORDS not in clearances:
        raise ValueError(f"the clearance grid must contain {FIT_CLEARANCE_CHORDS} c̄ (the fit)")
    voltages = sorted({float(v) for v in voltages_v})
    if len(voltages) < 2:
        raise ValueError("the ground sweep needs at least two voltages")
    params = params or RobotParams()
    specs = [(v, c, None, 0.0) for c in clearances for v in voltages]
    specs += [(v, FIT_CLEARANCE_CHORDS, None, b) for v in voltages for b in biases_v if b != 0.0]
    measured = _points(
        specs,
        workers=workers,
        seed=seed,
        description="ground sweep",
        progress=progress,
        datasets=datasets,
        wingbeats_per_dataset=wingbeats_per_dataset,
        settle_wingbeats=settle_wingbeats,
        params=params,
    )
    points = [p for p in measured if p.bias_v == 0.0]
    biased = [p for p in measured if p.bias_v != 0.0]
    out = Path(out_dir)
    claim_output_dir(out, "ground calibration")
    _write_csv(
        out / "ground_sweep.csv",
        GROUND_SWEEP_COLUMNS,
        [
            (p.clearance_chords, p.voltage_v, p.lift_n, p.wing_drag_n, p.current_left_a,
             p.current_right_a)
            for p in points
        ],
    )  # fmt: skip
    by = {(p.voltage_v, p.clearance_chords): p for p in points}
    at_fit = [by[v, FIT_CLEARANCE_CHORDS] for v in voltages]
    left = LinearFit.of(voltages, [p.current_left_a for p in at_fit])
    right = LinearFit.of(voltages, [p.current_right_a for p in at_fit])
    ascending = sorted(clearances)
    h = np.array(ascending)
    lift_peak, drag_min, current_min = {}, {}, {}
    for v in voltages:
        col = [by[v, c] for c in ascending]
        lift_peak[v] = _extremum(h, np.array([p.lift_n for p in col]), largest=True)
        drag_min[v] = _extremum(h, np.array([p.wing_drag_n for p in col]), largest=False)
        current_min[v] = tuple(
            float(h[np.argmin([getattr(p, f"current_{s}_a") for p in col])])
            for s in ("left", "right")
        )
    elapsed = time.perf_counter() - start
    source = (
        f"flapnav calibrate ground --seed {seed} --voltages {_volts_text(voltages)} "
        f"(flapnav {__version__}; simulated stand, "
        f"{len(clearances)} clearances {clearances[0]:g}-{clearances[-1]:g} c̄ × "
        f"{len(voltages)} voltages {voltages[0]:g}-{voltages[-1]:g} V, {datasets} datasets × "
        f"{wingbeats_per_dataset} wingbeats per point after {settle_wingbeats} settling; "
        f"bias response at {FIT_CLEARANCE_CHORDS} c̄ for biases {list(biases_v)} V)"
    )
    band = DEFAULT_BAND_CHORDS
    if not (ascending[0] <= band[0] and band[1] <= ascending[-1]):
        band = (ascending[0], ascending[-1])
    calibration = GroundCalibration(
        chord_m=params.wing.mean_chord_m,
        fit_clearance_chords=FIT_CLEARANCE_CHORDS,
        left=left,
        right=right,
        voltages_v=tuple(voltages),
        clearances_chords=tuple(ascending),
        current_left_a=tuple(tuple(by[v, c].current_left_a for c in ascending) for v in voltages),
        current_right_a=tuple(tuple(by[v, c].current_right_a for c in ascending) for v in voltages),
        band_chords=band,
        bias_response=_bias_response(biased, {v: by[v, FIT_CLEARANCE_CHORDS] for v in voltages}),
        source=source,
    )
    calibration.save(out / "ground_calibration.json")
    scatter = max(max(p.dataset_std_a) / min(p.current_left_a, p.current_right_a) for p in points)
    write_json_atomic(
        out / "ground_fit.json",
        {
            "clearance_chords": FIT_CLEARANCE_CHORDS,
            "left": left.as_json(),
            "right": right.as_json(),
            "at_12_v_a": {"left": left(12.0), "right": right(12.0)},
            "paper": PAPER_FIT,
            "lift_peak_chords": {f"{v:g}": lift_peak[v] for v in voltages},
            "drag_minimum_chords": {f"{v:g}": drag_min[v] for v in voltages},
            "current_minimum_chords": {f"{v:g}": list(current_min[v]) for v in voltages},
            "max_relative_dataset_scatter": scatter,
            "wall_time_s": elapsed,
            "source": source,
        },
    )
    figures.ground_lift(points, voltages, out / "ground_lift.png")
    figures.ground_currents(points, voltages, left, right, out / "ground_currents.png")
    return GroundSweep(points, calibration, lift_peak, drag_min, current_min, elapsed)


def _bias_response(
    biased: Sequence[StandPoint], unbiased: dict[float, StandPoint]
) -> BiasResponse | None:
    """The measured half-stroke shifts per wing, half-stroke, voltage and bias."""
    if not biased:
        return None
    voltages = sorted(unbiased)
    biases = sorted({p.bias_v for p in biased} | {0.0})
    at = {(p.voltage_v, p.bias_v): p for p in biased}
    shifts = {}
    for wing in Wing:
        for half in HalfStroke:
            key = f"{wing.value}_{half.value}"
            shifts[wing, half] = tuple(
                tuple(
                    0.0
                    if b == 0.0
                    else at[v, b].half_current_a[key] - unbiased[v].half_current_a[key]
                    for b in biases
                )
                for v in voltages
            )
    return BiasResponse(tuple(voltages), tuple(biases), shifts)


# --- wall ------------------------------------------------------------------------------------
def _distances_text(distances: dict[float, float]) -> str:
    values = sorted(set(distances.values()))
    if len(values) == 1:
        return f"{values[0]:g} m"
    return ", ".join(f"{d:g} m at {v:g} V" for v, d in sorted(distances.items()))


@dataclass(frozen=True)
class WallCalibration:
    """The wall calibration: free and strike points, and the bounds."""

    free: dict[float, StandPoint]
    strikes: dict[tuple[float, str], StandPoint]
    bounds: WallBounds
    rows: list[tuple[float, str, str, float, float]]
    wall_time_s: float


def calibrate_wall(
    out_dir: str | Path,
    workers: int | None = None,
    seed: int = 0,
    *,
    voltages_v: Sequence[float] = CALIBRATION_VOLTAGES_V,
    clearance_chords: float = FIT_CLEARANCE_CHORDS,
    wall_distance_m: float | None = None,
    bound_fraction: float = 0.5,
    datasets: int = DATASETS,
    wingbeats_per_dataset: int = WINGBEATS_PER_DATASET,
    settle_wingbeats: int = SETTLE_WINGBEATS,
    params: RobotParams | None = None,
    progress: bool = True,
) -> WallCalibration:
    """The four single-wing strike scenarios and the free stand; writes into ``out_dir``.

    ``wall_distance_m`` None: :func:`default_wall_distance_m` per voltage."""
    start = time.perf_counter()
    voltages = sorted({float(v) for v in voltages_v})
    if len(voltages) < 2:
        raise ValueError("the wall calibration needs at least two voltages")
    distances = {
        v: default_wall_distance_m(v) if wall_distance_m is None else wall_distance_m
        for v in voltages
    }
    sides = [None, *WALL_SCENARIOS]
    tasks = [
        Task(
            measure_point,
            (v, clearance_chords),
            {
                "wall_side": side,
                "wall_distance_m": distances[v],
                "datasets": datasets,
                "wingbeats_per_dataset": wingbeats_per_dataset,
                "settle_wingbeats": settle_wingbeats,
                "params": params,
            },
            label=f"{v:g} V, wall {side}",
        )
        for v in voltages
        for side in sides
    ]
    points = run_tasks(
        tasks, workers=workers, seed=seed, description="wall calibration", progress=progress
    )
    free = {p.voltage_v: p for p in points if p.wall_side is None}
    strikes = {(p.voltage_v, p.wall_side): p for p in points if p.wall_side is not None}
    for (v, side), p in strikes.items():
        wing, _ = WALL_SCENARIOS[side]
        k = 0 if wing is Wing.LEFT else 1
        if p.contact_fraction[k] <= 0.0 or p.contact_fraction[1 - k] > 0.0:
            raise RuntimeError(
                f"wall {side} at {distances[v]:g} m, {v:g} V: the {wing.value} wing alone "
                f"should strike (contact fractions {p.contact_fraction})"
            )
    entries: dict[tuple[Wing, HalfStroke], HalfStrokeBound] = {}
    rows = []
    for wing in Wing:
        scenarios = {s: side for side, (w, s) in WALL_SCENARIOS.items() if w is wing}
        for half in HalfStroke:
            key = f"{wing.value}_{half.value}"
            free_a = [free[v].half_current_a[key] for v in voltages]

            def rise(sweep: HalfStroke, key=key, free_a=free_a, scenarios=scenarios) -> float:
                ratios = [
                    strikes[v, scenarios[sweep]].half_current_a[key] / f
                    for v, f in zip(voltages, free_a, strict=True)
                ]
                return float(np.mean(ratios))

            loaded_by = max(HalfStroke, key=rise)
            strike_a = [strikes[v, scenarios[loaded_by]].half_current_a[key] for v in voltages]
            entries[wing, half] = HalfStrokeBound(
                tuple(voltages), tuple(free_a), tuple(strike_a), loaded_by
            )
            rows += [
                (v, wing.value, half.value, f, s)
                for v, f, s in zip(voltages, free_a, strike_a, strict=True)
            ]
    rows.sort(key=lambda r: (r[0], r[1], r[2]))
    elapsed = time.perf_counter() - start
    source = (
        f"flapnav calibrate wall --seed {seed} --voltages {_volts_text(voltages)} "
        f"(flapnav {__version__}; simulated stand at "
        f"{clearance_chords:g} c̄, wall {_distances_text(distances)} from the body axis, "
        f"{voltages[0]:g}-{voltages[-1]:g} V, {datasets} datasets × {wingbeats_per_dataset} "
        f"wingbeats per point after {settle_wingbeats} settling)"
    )
    bounds = WallBounds(
        entries[Wing.LEFT, HalfStroke.FORWARD],
        entries[Wing.LEFT, HalfStroke.BACKWARD],
        entries[Wing.RIGHT, HalfStroke.FORWARD],
        entries[Wing.RIGHT, HalfStroke.BACKWARD],
        bound_fraction=bound_fraction,
        clearance_chords=clearance_chords,
        wall_distances_m=tuple(distances[v] for v in voltages),
        source=source,
    )
    out = Path(out_dir)
    claim_output_dir(out, "wall calibration")
    _write_csv(out / "wall_calibration.csv", WALL_COLUMNS, rows)
    bounds.save(out / "wall_bounds.json")
    figures.wall_calibration(rows, bounds, out / "wall_calibration.png")
    return WallCalibration(free, strikes, bounds, rows, elapsed)

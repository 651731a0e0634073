"""`flapnav bench`: the cost of the simulation against bare MuJoCo stepping of the same model.

Measured for the same simulated time, in one process, as medians of interleaved repeats:
bare ``mj_step`` (also with contacts and with all constraints disabled), the plant with its
log, a closed-loop hover, a sensing flight of the world's mission, and a sweep's speed-up
from one worker to all cores. docs/cli.md (``flapnav bench``) gives the set-up of each.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

from flapnav.flight.waveform import WingKinematics, wing_voltages
from flapnav.frames import MotorCommand, SensorFrame
from flapnav.logs import LogWriter
from flapnav.params import RobotParams
from flapnav.sim.model import build_mjcf
from flapnav.sim.plant import ROW_COLUMNS, Plant
from flapnav.sim.runner import Runner
from flapnav.world import load_world

BENCH_VOLTAGE_V = 9.0
BENCH_ALTITUDE_M = 0.3


CONTACTS_OFF = int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
CONSTRAINTS_OFF = int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
LONG_SWEEP_WORLD = "corridor"  # the long trials: this world's route


@dataclass(frozen=True)
class BenchResult:
    world: str
    simulated_s: float
    physics_rate_hz: float
    bare_us_per_step: float
    contacts_off_us_per_step: float
    constraints_off_us_per_step: float
    plant_us_per_step: float
    closed_loop_us_per_step: float
    sensing_us_per_step: float

    @property
    def ratio(self) -> float:
        return self.plant_us_per_step / self.bare_us_per_step

    def real_time_factor(self, us_per_step: float) -> float:
        return 1e6 / (us_per_step * self.physics_rate_hz)

    def as_dict(self) -> dict[str, float | str]:
        return {
            "world": self.world,
            "simulated_s": self.simulated_s,
            "physics_rate_hz": self.physics_rate_hz,
            "bare_us_per_step": self.bare_us_per_step,
            "bare_real_time_factor": self.real_time_factor(self.bare_us_per_step),
            "contacts_off_us_per_step": self.contacts_off_us_per_step,
            "contacts_off_real_time_factor": self.real_time_factor(self.contacts_off_us_per_step),
            "bare_over_contacts_off": self.bare_us_per_step / self.contacts_off_us_per_step,
            "constraints_off_us_per_step": self.constraints_off_us_per_step,
            "constraints_off_real_time_factor": self.real_time_factor(
                self.constraints_off_us_per_step
            ),
            "bare_over_constraints_off": self.bare_us_per_step / self.constraints_off_us_per_step,
            "plant_us_per_step": self.plant_us_per_step,
            "plant_real_time_factor": self.real_time_factor(self.plant_us_per_step),
            "plant_over_bare": self.ratio,
            "closed_loop_us_per_step": self.closed_loop_us_per_step,
            "closed_loop_real_time_factor": self.real_time_factor(self.closed_loop_us_per_step),
            "closed_loop_over_bare": self.closed_loop_us_per_step / self.bare_us_per_step,
            "sensing_us_per_step": self.sensing_us_per_step,
            "sensing_real_time_factor": self.real_time_factor(self.sensing_us_per_step),
            "sensing_over_bare": self.sensing_us_per_step / self.bare_us_per_step,
        }


def _voltages(params: RobotParams, ticks: int, tick_dt_s: float) -> np.ndarray:
    kinematics = WingKinematics(BENCH_VOLTAGE_V)
    f = params.sim.flap_frequency_hz
    return np.array([wing_voltages(k * tick_dt_s, f, kinematics) for k in range(ticks)])


def _bare(xml: str, volts: np.ndarray, nstep: int, disable: int = 0) -> float:
    """Seconds to step the model through ``volts`` with MuJoCo alone, ``disable`` its
    ``mjtDisableBit`` flags."""
    if mujoco.get_mjcb_passive() is not None:
        raise RuntimeError("a passive callback is installed; bare stepping would not be bare")
    model = mujoco.MjModel.from_xml_string(xml)
    model.opt.disableflags |= disable
    data = mujoco.MjData(model)
    data.qpos[2] += BENCH_ALTITUDE_M
    ctrl = data.ctrl
    start = time.perf_counter()
    for vl, vr in volts:
        ctrl[0] = vl
        ctrl[1] = vr
        mujoco.mj_step(model, data, nstep=nstep)
    return time.perf_counter() - start


def _plant(world, params: RobotParams, volts: np.ndarray, log_dir: Path, seed: int) -> float:
    with (
        Plant(world, params, rng=np.random.default_rng(seed)) as plant,
        LogWriter(log_dir / "log.parquet", ROW_COLUMNS) as log,
    ):
        plant.data.qpos[2] += BENCH_ALTITUDE_M
        mujoco.mj_forward(plant.model, plant.data)
        append, row, following = log.append, plant.row, iter(volts[1:])

        def control(frame: SensorFrame) -> MotorCommand:
            vl, vr = next(following, (0.0, 0.0))
            return MotorCommand(vl, vr)

        def after(frame: SensorFrame) -> None:
            append(row)

        start = time.perf_counter()
        Runner(plant, control).run(MotorCommand(*volts[0]), len(volts), after=after)
        log.close()
        return time.perf_counter() - start


def _closed_loop(
    world, params: RobotParams, simulated_s: float, log_dir: Path, seed: int, sense: bool = False
):
    """A real flight (gravity on): plant + flight software + logging, µs per step. Without
    ``sense`` a hover of ``simulated_s``; with it the world's mission, sensing, cut there."""
    from flapnav.experiments.flight import FlightOptions, fly

    if sense:
        options = FlightOptions(seed=seed, sense=True, time_limit_s=simulated_s, figures=False)
    else:
        options = FlightOptions(seed=seed, hover_s=simulated_s, figures=False)
    result = fly(world, log_dir / "flight", options, params)
    steps = result.metrics["flight_time_s"] / params.sim.physics_dt_s
    return 1e6 * result.metrics["sim_wall_time_s"] / steps


def run_bench(
    world_name: str = "hover",
    simulated_s: float = 2.0,
    repeats: int = 3,
    params: RobotParams | None = None,
    seed: int = 0,
) -> BenchResult:
    flying = params or RobotParams()  # the closed loop flies with gravity
    params = replace(flying, terms=replace(flying.terms, gravity=False))
    world = load_world(world_name)
    xml = build_mjcf(params, world)
    nstep = params.sim.steps_per_tick
    tick_dt = nstep * params.sim.physics_dt_s
    ticks = round(simulated_s / tick_dt)
    volts = _voltages(params, ticks, tick_dt)
    steps = ticks * nstep
    bare, contacts_off, constraints_off, plant, closed, sensing = [], [], [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        _plant(world, params, volts[:200], Path(tmp), seed)  # warm-up: compile and caches
        _closed_loop(world, flying, 0.5, Path(tmp), seed)
        _closed_loop(world, flying, 0.5, Path(tmp), seed, sense=True)
        for _ in range(repeats):  # interleaved, so that a busy spell hits every measurement
            bare.append(_bare(xml, volts, nstep))
            contacts_off.append(_bare(xml, volts, nstep, CONTACTS_OFF))
            constraints_off.append(_bare(xml, volts, nstep, CONSTRAINTS_OFF))
            plant.append(_plant(world, params, volts, Path(tmp), seed))
            closed.append(_closed_loop(world, flying, simulated_s, Path(tmp), seed))
            sensing.append(_closed_loop(world, flying, simulated_s, Path(tmp), seed, sense=True))
    per_step = [1e6 * float(np.median(t)) / steps for t in (bare, contacts_off, constraints_off)]
    return BenchResult(
        world_name,
        simulated_s,
        1.0 / params.sim.physics_dt_s,
        *per_step,
        1e6 * float(np.median(plant)) / steps,
        float(np.median(closed)),
        float(np.median(sensing)),
    )


@dataclass(frozen=True)
class SweepThroughput:
    """A sweep's flights per minute on one worker and on ``workers`` workers, warm."""

    world: str
    trials: int
    workers: int
    hover_s: float | None  # None: the world's route
    pool_start_s: float  # the fork server's one-off start (0 if it was up)
    one_worker_s: float
    all_workers_s: float
    flight_time_s: float  # simulated, summed over the trials (the same on both runs)

    @property
    def speedup(self) -> float:
        return self.one_worker_s / self.all_workers_s

    def as_dict(self, prefix: str = "sweep_") -> dict[str, float | int | str | None]:
        """The bench's keys, each named with ``prefix``."""
        values = {
            "world": self.world,
            "trials": self.trials,
            "hover_s": self.hover_s,
            "workers": self.workers,
            "pool_start_s": self.pool_start_s,
            "mean_flight_time_s": self.flight_time_s / self.trials,
            "one_worker_flights_per_min": 60.0 * self.trials / self.one_worker_s,
            "all_workers_flights_per_min": 60.0 * self.trials / self.all_workers_s,
            "one_worker_real_time_factor": self.flight_time_s / self.one_worker_s,
            "all_workers_real_time_factor": self.flight_time_s / self.all_workers_s,
            "speedup": self.speedup,
        }
        return {prefix + key: value for key, value in values.items()}


def run_sweep_throughput(
    world_name: str = "hover",
    trials: int | None = None,
    hover_s: float | None = 2.0,
    seed: int = 0,
    workers: int | None = None,
    params: RobotParams | None = None,
    repeats: int = 1,
) -> SweepThroughput:
    """The same randomised sweep of sensing flights (hovers of ``hover_s``, or the world's
    route if None) of robots around ``params`` on one worker and on ``workers`` (default
    every core); ``trials`` defaults to four per worker. With ``repeats`` > 1 the two runs
    alternate (which goes first swaps each repeat) and the median times count.

    Both run warm, as a pool that stays up would: one worker runs the trials in this
    process (the executor's mode for one), after a warm-up flight here; the pool's workers
    are forked from the warm fork server, whose one-off start is timed apart
    (``pool_start_s``). The ratio is then what the cores buy for trials of this length.
    """
    import importlib
    import os

    from flapnav.experiments.executor import WARM_UP_MODULE, start_workers
    from flapnav.experiments.sweep import sweep

    workers = workers or os.cpu_count() or 1
    trials = trials or 4 * workers
    pool_start_s = start_workers()
    importlib.import_module(WARM_UP_MODULE)  # warms this process (on its first import)
    times: dict[int, list[float]] = {1: [], workers: []}
    with tempfile.TemporaryDirectory() as tmp:
        for repeat in range(repeats):
            for k in sorted({1, workers}, reverse=repeat % 2 == 1):
                start = time.perf_counter()
                result = sweep(
                    world_name,
                    trials,
                    workers=k,
                    out_dir=Path(tmp) / f"w{k}-{repeat}",
                    base_seed=seed,
                    hover_s=hover_s,
                    figures=False,
                    params=params,
                    progress=False,
                )
                times[k].append(time.perf_counter() - start)
    flight_s = sum((t.metrics or {}).get("flight_time_s", 0.0) for t in result.trials)
    one, all_ = (float(np.median(times[k])) for k in (1, workers))
    return SweepThroughput(world_name, trials, workers, hover_s, pool_start_s, one, all_, flight_s)

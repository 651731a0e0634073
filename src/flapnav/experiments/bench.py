"""`flapnav bench`: the cost of the simulation against bare MuJoCo stepping of the same model.

Both runs step the exported model of a world (default ``hover``) for the same simulated
time, the same drive waveform and the same physics rate, with the robot in free flight:
started 0.3 m above the floor with gravity switched off, so that open loop (no controller)
it neither falls nor lands, as in flight — the flapping wings, their joint limits, the free
body and the aerodynamics are live, no contacts.
(a) bare: set the motor voltages and ``mj_step(m, d, nstep)`` per onboard tick, nothing
else; (b) plant: ``Plant.step`` (aerodynamics with ground effect in the compiled callback,
ground ray casts, motor currents, ADC, IMU, motion capture, contact bookkeeping) plus
writing every tick's sensor and truth row to a Parquet log. Timings are medians over
repeats, wall clock, one process (one core). (c) closed loop: a real hover flight (gravity
on, take-off, hover, landing) with the flight software and the log, as `flapnav fly` runs it.
(d) sweep throughput: the same randomised sweep of sensing hovers on one worker and on all
cores (:func:`run_sweep_throughput`), flights per minute and the speed-up.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

import mujoco
import numpy as np

from flapnav.flight.waveform import WingKinematics, wing_voltages
from flapnav.frames import MotorCommand
from flapnav.logs import LogWriter
from flapnav.params import RobotParams
from flapnav.sim.model import build_mjcf
from flapnav.sim.plant import ROW_COLUMNS, Plant
from flapnav.world import load_world

BENCH_VOLTAGE_V = 9.0
BENCH_ALTITUDE_M = 0.3


@dataclass(frozen=True)
class BenchResult:
    world: str
    simulated_s: float
    physics_rate_hz: float
    bare_us_per_step: float
    plant_us_per_step: float
    closed_loop_us_per_step: float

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
            "plant_us_per_step": self.plant_us_per_step,
            "plant_real_time_factor": self.real_time_factor(self.plant_us_per_step),
            "plant_over_bare": self.ratio,
            "closed_loop_us_per_step": self.closed_loop_us_per_step,
            "closed_loop_real_time_factor": self.real_time_factor(self.closed_loop_us_per_step),
            "closed_loop_over_bare": self.closed_loop_us_per_step / self.bare_us_per_step,
        }


def _voltages(params: RobotParams, ticks: int, tick_dt_s: float) -> np.ndarray:
    kinematics = WingKinematics(BENCH_VOLTAGE_V)
    f = params.sim.flap_frequency_hz
    return np.array([wing_voltages(k * tick_dt_s, f, kinematics) for k in range(ticks)])


def _bare(xml: str, volts: np.ndarray, nstep: int) -> float:
    if mujoco.get_mjcb_passive() is not None:
        raise RuntimeError("a passive callback is installed; bare stepping would not be bare")
    model = mujoco.MjModel.from_xml_string(xml)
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
        step, append, row = plant.step, log.append, plant.row
        start = time.perf_counter()
        for vl, vr in volts:
            step(MotorCommand(vl, vr))
            append(row)
        log.close()
        return time.perf_counter() - start


def _closed_loop(world, params: RobotParams, simulated_s: float, log_dir: Path, seed: int):
    """A real hover flight (gravity on): plant + flight software + logging, µs per step."""
    from flapnav.experiments.flight import FlightOptions, fly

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
    bare, plant, closed = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        _plant(world, params, volts[:200], Path(tmp), seed)  # warm-up: compile and caches
        _closed_loop(world, flying, 0.5, Path(tmp), seed)
        for _ in range(repeats):
            bare.append(_bare(xml, volts, nstep))
            plant.append(_plant(world, params, volts, Path(tmp), seed))
            closed.append(_closed_loop(world, flying, simulated_s, Path(tmp), seed))
    return BenchResult(
        world_name,
        simulated_s,
        1.0 / params.sim.physics_dt_s,
        1e6 * float(np.median(bare)) / steps,
        1e6 * float(np.median(plant)) / steps,
        float(np.median(closed)),
    )


@dataclass(frozen=True)
class SweepThroughput:
    """A sweep's flights per minute on one worker and on ``workers`` workers."""

    world: str
    trials: int
    workers: int
    hover_s: float
    one_worker_s: float
    all_workers_s: float

    @property
    def speedup(self) -> float:
        return self.one_worker_s / self.all_workers_s

    def as_dict(self) -> dict[str, float | int | str]:
        return {
            "sweep_world": self.world,
            "sweep_trials": self.trials,
            "sweep_hover_s": self.hover_s,
            "sweep_workers": self.workers,
            "sweep_one_worker_flights_per_min": 60.0 * self.trials / self.one_worker_s,
            "sweep_all_workers_flights_per_min": 60.0 * self.trials / self.all_workers_s,
            "sweep_speedup": self.speedup,
        }


def run_sweep_throughput(
    world_name: str = "hover", trials: int | None = None, hover_s: float = 2.0, seed: int = 0
) -> SweepThroughput:
    """The same randomised sweep (sensing hovers of ``hover_s``) on one worker and on every
    core; ``trials`` defaults to four per core. One worker runs the trials in this process
    (the executor's mode for one), every core through the process pool with its start-up
    and transfer costs, so the ratio is what the cores buy after those costs."""
    import os

    from flapnav.experiments.sweep import sweep

    workers = os.cpu_count() or 1
    trials = trials or 4 * workers
    times = {}
    with tempfile.TemporaryDirectory() as tmp:
        for k in sorted({1, workers}):
            start = time.perf_counter()
            sweep(
                world_name,
                trials,
                workers=k,
                out_dir=Path(tmp) / f"w{k}",
                base_seed=seed,
                hover_s=hover_s,
                figures=False,
                progress=False,
            )
            times[k] = time.perf_counter() - start
    return SweepThroughput(world_name, trials, workers, hover_s, times[1], times[workers])

"""Perception trials on the simulated stand: the flight software's detectors on a mounted robot.

A :class:`StandTrial` mounts the robot at a clearance, optionally beside a wall and/or in a
wind that blows for a time window, drives the pure cosine at a voltage, and feeds every
sensor frame to a :class:`~flapnav.flight.perception.Perception` (the same objects that run
in flight). The result holds the events, what the truth says happened (wing contacts), and
optionally the frames themselves (for replaying them through ``flapnav sense``).

:func:`run_trials` runs many in parallel through the executor; the strike and the free/gust
batteries of the tests and of the closing measurements are lists of trials.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from flapnav.experiments.executor import Task, run_tasks
from flapnav.flight.calibration import GroundCalibration, WallBounds
from flapnav.flight.events import ClearanceEstimate, Event
from flapnav.flight.perception import Perception
from flapnav.flight.strike_model import FEATURES, FREE
from flapnav.flight.waveform import WingKinematics
from flapnav.frames import SENSOR_COLUMNS, SensorFrame, frame_to_row
from flapnav.params import RobotParams
from flapnav.sim.kernel import COL
from flapnav.sim.rig import CosineDrive, StandConfig, stand_plant
from flapnav.sim.runner import Runner

WIND_FROM = {  # side the wind blows from → air velocity direction (world = body on the stand)
    "front": (-1.0, 0.0, 0.0),
    "back": (1.0, 0.0, 0.0),
    "left": (0.0, -1.0, 0.0),
    "right": (0.0, 1.0, 0.0),
}


@dataclass(frozen=True)
class StandTrial:
    """One perception trial on the stand."""

    voltage_v: float = 12.0
    clearance_chords: float | None = 3.3
    wingbeats: int = 40
    wall_side: str | None = None
    wall_distance_m: float = 0.062
    wind_from: str | None = None
    wind_speed_m_s: float = 1.0
    wind_start_s: float = 1.0
    wind_duration_s: float = 1.0
    kinematics: WingKinematics | None = None  # default: WingKinematics(voltage_v)


@dataclass
class TrialResult:
    trial: StandTrial
    events: list[Event]
    wingbeats: int
    duration_s: float
    contact_ticks: tuple[int, int]  # truth: ticks with the left / right wing on the wall
    estimate: ClearanceEstimate | None  # the ground detector's last clearance estimate
    skipped_wingbeats: int  # outside the calibrated range
    rows: np.ndarray | None = field(default=None, repr=False)  # SENSOR_COLUMNS per tick
    # with ``labels``: each judged wingbeat's strike features and its label from the truth
    features: np.ndarray | None = field(default=None, repr=False)
    labels: list[str] | None = field(default=None, repr=False)


MIN_CONTACT_TICKS = 2
"""A wingbeat is labelled struck when its wing was on the wall at least this many onboard
ticks (1 ms, 3 % of a wingbeat): a shorter graze loads the motor by less than the ADC's noise."""


def run_stand_trial(
    trial: StandTrial,
    *,
    ground: GroundCalibration | None = None,
    bounds: WallBounds | None = None,
    params: RobotParams | None = None,
    keep_rows: bool = False,
    labels: bool = False,
    seed: int = 0,
) -> TrialResult:
    """Run one trial; perception sees only the sensor frames. ``labels``: judge strikes by
    the hand-set rules and keep each wingbeat's strike features with its truth label (the
    trial's wall side if its wing touched, else ``free``), for fitting the classifier."""
    params = params or RobotParams()
    frequency = params.sim.flap_frequency_hz
    kinematics = trial.kinematics or WingKinematics(trial.voltage_v)
    config = StandConfig(
        trial.voltage_v,
        trial.clearance_chords,
        wall_side=trial.wall_side,
        wall_distance_m=trial.wall_distance_m,
    )
    perception = Perception(ground, bounds, record=labels, mounted=not labels)
    wind = None
    if trial.wind_from is not None:
        wind = trial.wind_speed_m_s * np.array(WIND_FROM[trial.wind_from])
    contacts = [0, 0]
    rows = []
    touching: list[tuple[float, bool]] = []  # with labels: (t_s, a wing on the wall) per tick
    drive = CosineDrive(frequency, kinematics)
    with stand_plant(config, params, np.random.default_rng(seed)) as plant:
        ticks = math.ceil(trial.wingbeats / frequency / plant.tick_dt_s)
        c_left, c_right = COL["contact_wing_left"], COL["contact_wing_right"]
        blowing = False
        t = plant.t_s  # the start of the tick being stepped

        def blow() -> None:
            """The wind of the trial's window for the tick starting at ``t``."""
            nonlocal blowing
            if wind is not None:
                inside = trial.wind_start_s <= t < trial.wind_start_s + trial.wind_duration_s
                if inside != blowing:
                    plant.set_wind_m_s(wind if inside else np.zeros(3))
                    blowing = inside

        def after(frame: SensorFrame) -> None:
            """Count the truth's contacts, feed perception, keep the row; the next tick's wind."""
            nonlocal t
            contacts[0] += plant.row[c_left] > 0.5
            contacts[1] += plant.row[c_right] > 0.5
            if labels:
                touching.append((t, plant.row[c_left] > 0.5 or plant.row[c_right] > 0.5))
            perception.update_frame(frame)
            if keep_rows:
                row = np.empty(len(SENSOR_COLUMNS))
                frame_to_row(frame, row)
                rows.append(row)
            t = frame.t_s
            blow()

        blow()
        Runner(plant, drive).run(drive.at(t), ticks, after=after)
        duration = plant.t_s
    perception.flush()
    features, names = (_labelled(perception, trial, touching)) if labels else (None, None)
    return TrialResult(
        trial,
        list(perception.events),
        perception.tracker.wingbeats,
        duration,
        (int(contacts[0]), int(contacts[1])),
        perception.ground.estimate,
        perception.skipped_wingbeats,
        np.array(rows) if keep_rows else None,
        features,
        names,
    )


def _labelled(
    perception: Perception, trial: StandTrial, touching: list[tuple[float, bool]]
) -> tuple[np.ndarray, list[str]]:
    """The judged wingbeats' strike features and truth labels (see :func:`run_stand_trial`)."""
    t = np.array([x[0] for x in touching])
    on = np.array([x[1] for x in touching])
    features, names = [], []
    for record in perception.history or []:
        if record.strike_features is None:
            continue
        span = (t >= record.stats.left.t_start_s) & (t < record.stats.left.t_end_s)
        struck = trial.wall_side is not None and int(on[span].sum()) >= MIN_CONTACT_TICKS
        features.append(record.strike_features)
        names.append(trial.wall_side if struck else FREE)
    return np.array(features).reshape(-1, len(FEATURES)), names


def run_trials(
    trials: Sequence[StandTrial],
    *,
    workers: int | None = None,
    seed: int = 0,
    progress: bool = True,
    description: str = "stand trials",
    **kwargs,
) -> list[TrialResult]:
    """Run trials in parallel (results in order; seeds from ``seed``, see the executor)."""
    tasks = [
        Task(run_stand_trial, (t,), kwargs, label=f"{t.voltage_v:g} V {t.wall_side} {t.wind_from}")
        for t in trials
    ]
    return run_tasks(tasks, workers=workers, seed=seed, progress=progress, description=description)

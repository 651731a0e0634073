"""The test stand: the paper's rig, simulated.

The robot's torso is fixed (as on the 6-axis force/torque sensor) with its stroke plane at a
set clearance over a ground plane, optionally beside a wall, and driven open loop with a
pure cosine at a voltage amplitude for a number of wingbeats. Per wingbeat it records the
mean lift (the aerodynamic force along the body's thrust axis: over a periodic wingbeat the
wings' inertial loads on the sensor average to zero, so this is the sensor's cycle mean),
the mean wing drag (the aerodynamic force opposing each wing's motion, both wings summed),
both sensed bus currents and both stroke amplitudes.

Walls (``wall_side``), with D the distance from the body's vertical axis to the wall face:
``front`` / ``back``: a wall across the stroke at x = ±D that both wings strike at the end of
their forward / backward sweep; ``front-left`` / ``back-left`` / ``front-right`` /
``back-right``: the same face covering only that side (from the body's centre plane
outward), so only that wing strikes, in that sweep; ``left`` / ``right``: a wall alongside
at y = ±D, which the wing tip reaches near mid-stroke when D is inside its reach.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flapnav.flight.waveform import WingKinematics, wing_voltages
from flapnav.frames import MotorCommand, SensorFrame
from flapnav.params import RobotParams
from flapnav.sim.model import ExtraBox, StandMount
from flapnav.sim.plant import Plant
from flapnav.sim.runner import Runner

WALL_SIDES = (
    "front",
    "back",
    "left",
    "right",
    "front-left",
    "back-left",
    "front-right",
    "back-right",
)
WALL_THICKNESS_M = 0.05
WALL_EXTENT_M = 0.4
STAND_COLUMNS = (
    "wingbeat",
    "lift_n",
    "wing_drag_n",
    "current_left_a",
    "current_right_a",
    "stroke_amplitude_left_rad",
    "stroke_amplitude_right_rad",
)
FAR_FIELD_HEIGHT_M = 0.5  # mount height when there is no ground


@dataclass(frozen=True)
class StandConfig:
    """One stand experiment. ``clearance_chords`` None: no ground at all (far field)."""

    voltage_v: float = 12.0
    clearance_chords: float | None = 3.3
    wingbeats: int = 60
    wall_side: str | None = None
    wall_distance_m: float = 0.062  # strikes near 60° of a 68-91° stroke at 10-15 V
    frequency_hz: float | None = None  # default: the robot's flapping frequency
    settle_wingbeats: int | None = None  # default: a third of the run, at most 20

    def settle(self) -> int:
        if self.settle_wingbeats is not None:
            return self.settle_wingbeats
        return min(20, self.wingbeats // 3)


@dataclass
class StandResult:
    """Per-wingbeat rows (``STAND_COLUMNS``), their means after settling, one wingbeat's trace."""

    config: StandConfig
    rows: np.ndarray
    summary: dict[str, float]
    trace: dict[str, np.ndarray] = field(default_factory=dict)
    interrupted: bool = False  # stopped by a signal: the wingbeats finished until then
    # every onboard tick's sensed currents: t_s, current_left_a, current_right_a
    samples: dict[str, np.ndarray] = field(default_factory=dict)


def wall_box(side: str, distance_m: float, height_m: float) -> ExtraBox:
    """The wall of a stand experiment as a world box (see the module docstring)."""
    if side not in WALL_SIDES:
        raise ValueError(f"wall side must be one of {', '.join(WALL_SIDES)}, not {side!r}")
    t, e = WALL_THICKNESS_M, WALL_EXTENT_M
    offset = distance_m + 0.5 * t
    if side in ("left", "right"):
        y = offset if side == "left" else -offset
        return ExtraBox((0.0, y, height_m), (e, t, e), f"wall_{side}")
    x = offset if side.startswith("front") else -offset
    if side in ("front", "back"):
        return ExtraBox((x, 0.0, height_m), (t, e, e), f"wall_{side}")
    y = 0.25 * e if side.endswith("left") else -0.25 * e
    return ExtraBox((x, y, height_m), (t, 0.5 * e, e), f"wall_{side}")


def stand_plant(config: StandConfig, params: RobotParams, rng: np.random.Generator) -> Plant:
    """The robot mounted on the stand for ``config``."""
    joints = params.joints
    if config.clearance_chords is None:
        z = FAR_FIELD_HEIGHT_M
        floor = False
    else:
        z = config.clearance_chords * params.wing.mean_chord_m - joints.stroke_plane_height_m
        floor = True
    extra = ()
    if config.wall_side is not None:
        extra = (wall_box(config.wall_side, config.wall_distance_m, z),)
    return Plant(
        None, params, rng=rng, mount=StandMount((0.0, 0.0, z)), extra_boxes=extra, floor=floor
    )


@dataclass(frozen=True, slots=True)
class CosineDrive:
    """The stand's open-loop controller: each tick holds the cosine's voltages at the tick's
    start (a frame's time is the next tick's start)."""

    frequency_hz: float
    kinematics: WingKinematics

    def at(self, t_s: float) -> MotorCommand:
        """The command held through the tick that starts at ``t_s``."""
        return MotorCommand(*wing_voltages(t_s, self.frequency_hz, self.kinematics))

    def __call__(self, frame: SensorFrame) -> MotorCommand:
        return self.at(frame.t_s)


def tick_loads_n(plant: Plant) -> tuple[float, float]:
    """The last tick's mean lift and mean wing drag (both wings summed), N, then a fresh
    sum for the next tick (reset ``plant.aero``'s sums once before the first)."""
    aero = plant.aero
    lift, drag_l, drag_r, steps = aero.accumulated()
    aero.reset_accumulators()
    return lift / steps, (drag_l + drag_r) / steps


_TICK_COLUMNS = (
    "t_s",
    "lift_n",
    "drag_n",
    "current_left_a",
    "current_right_a",
    "voltage_left_v",
    "voltage_right_v",
    "stroke_left_rad",
    "stroke_right_rad",
    "pitch_left_rad",
    "pitch_right_rad",
)


class _StandRecorder:
    """The controller of a stand run: records the tick just stepped (``_TICK_COLUMNS``, the
    tick's start time and the voltages it held), then answers with the drive's next command.
    ``done``: the ticks recorded."""

    def __init__(self, plant: Plant, drive: CosineDrive, ticks: int) -> None:
        self.columns = {name: np.zeros(ticks) for name in _TICK_COLUMNS}
        self.done = 0
        self._plant, self._drive = plant, drive
        self._qpos, self._index = plant.data.qpos, plant.index
        self._t_s = plant.t_s  # the start of the tick being stepped
        self._command: MotorCommand | None = None  # and the command it holds

    def start(self) -> MotorCommand:
        """The first tick's command."""
        self._plant.aero.reset_accumulators()
        self._command = self._drive.at(self._t_s)
        return self._command

    def __call__(self, frame: SensorFrame) -> MotorCommand:
        columns, k, qpos, index = self.columns, self.done, self._qpos, self._index
        lift, drag = tick_loads_n(self._plant)
        columns["t_s"][k] = self._t_s
        columns["lift_n"][k] = lift
        columns["drag_n"][k] = drag
        columns["current_left_a"][k] = frame.current_left_a
        columns["current_right_a"][k] = frame.current_right_a
        columns["voltage_left_v"][k] = self._command.voltage_left_v
        columns["voltage_right_v"][k] = self._command.voltage_right_v
        columns["stroke_left_rad"][k] = qpos[index.stroke_qpos[0]]
        columns["stroke_right_rad"][k] = qpos[index.stroke_qpos[1]]
        columns["pitch_left_rad"][k] = qpos[index.pitch_qpos[0]]
        columns["pitch_right_rad"][k] = qpos[index.pitch_qpos[1]]
        self.done = k + 1
        self._t_s = frame.t_s
        self._command = self._drive(frame)
        return self._command


def run_stand(
    config: StandConfig, params: RobotParams | None = None, *, rng: np.random.Generator
) -> StandResult:
    """Drive the mounted robot open loop; per-wingbeat statistics and a one-wingbeat trace."""
    params = params or RobotParams()
    frequency = config.frequency_hz or params.sim.flap_frequency_hz
    drive = CosineDrive(frequency, WingKinematics(config.voltage_v))
    with stand_plant(config, params, rng) as plant:
        ticks_total = math.ceil(config.wingbeats / frequency / plant.tick_dt_s)
        recorder = _StandRecorder(plant, drive, ticks_total)
        try:
            Runner(plant, recorder).run(recorder.start(), ticks_total)
        except KeyboardInterrupt:  # a stop request: the finished wingbeats are kept
            interrupted = True
        else:
            interrupted = False
    done = recorder.done
    columns = {name: values[:done] for name, values in recorder.columns.items()}
    # each tick covers [t, t + dt); a wingbeat is not a whole number of ticks, so each
    # tick counts toward a wingbeat by the fraction of it inside that wingbeat
    dt = plant.tick_dt_s
    start = columns["t_s"]
    wingbeats = int(done * dt * frequency + 1e-9) if interrupted else config.wingbeats
    rows = []
    for w in range(wingbeats):
        weight = np.clip(
            np.minimum(start + dt, (w + 1) / frequency) - np.maximum(start, w / frequency),
            0.0,
            None,
        )
        if weight.sum() <= 0.0:
            continue
        sel = weight > 0.0
        sl, sr = columns["stroke_left_rad"][sel], columns["stroke_right_rad"][sel]

        def mean(name: str, weight=weight) -> float:
            return float(np.average(columns[name], weights=weight))

        rows.append(
            (
                w,
                mean("lift_n"),
                mean("drag_n"),
                mean("current_left_a"),
                mean("current_right_a"),
                0.5 * (sl.max() - sl.min()),
                0.5 * (sr.max() - sr.min()),
            )
        )
    table = np.array(rows).reshape(-1, len(STAND_COLUMNS))
    settled = table[table[:, 0] >= config.settle()]
    summary = {
        name: float(settled[:, i].mean()) if len(settled) else None
        for i, name in enumerate(STAND_COLUMNS)
    }
    summary.pop("wingbeat")
    summary["wingbeats_averaged"] = float(len(settled))
    beat = np.floor(start * frequency + 1e-9).astype(int)
    last = beat == wingbeats - 1
    trace = {name: values[last] for name, values in columns.items()}
    trace["phase"] = (trace["t_s"] * frequency) % 1.0
    samples = {name: columns[name] for name in ("t_s", "current_left_a", "current_right_a")}
    return StandResult(config, table, summary, trace, interrupted, samples)

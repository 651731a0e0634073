"""Tests of flapnav.sim.runner: the one stepping loop.

What they prove:

- Each tick holds the controller's answer to the previous frame (the given command first);
  the controller answers every frame, the last included, and then the ``after`` hook sees it.
- A true return of ``after`` ends the run at that tick and is returned; without one the run
  stops after ``ticks`` ticks (None), or never with ``ticks=None``.
- ``progress`` gets the tick number before every ``progress_ticks``-th tick.
- An exception (a stop signal) ends the run where it arose; ``Runner.ticks`` counts the
  interrupted tick.
- On the real plant, the runner gives the rows a hand-written loop gives, bit for bit.
"""

from __future__ import annotations

import numpy as np
import pytest

from flapnav.flight.waveform import WingKinematics
from flapnav.frames import MotorCommand, SensorFrame
from flapnav.params import RobotParams
from flapnav.sim.rig import CosineDrive, StandConfig, stand_plant
from flapnav.sim.runner import Runner


class FakePlant:
    """Returns a frame per tick whose time is the tick number; remembers what it held."""

    def __init__(self) -> None:
        self.held: list[float] = []

    def step(self, command: MotorCommand) -> SensorFrame:
        self.held.append(command.voltage_left_v)
        return SensorFrame(float(len(self.held)), command.voltage_left_v, 0.0, 0.0, 0.0)


def echo(frame: SensorFrame) -> MotorCommand:
    """Answer frame k with k volts."""
    return MotorCommand(frame.t_s, 0.0)


def test_the_controller_answers_each_frame_before_the_hook_sees_it() -> None:
    plant, seen = FakePlant(), []
    answered: list[float] = []

    def control(frame: SensorFrame) -> MotorCommand:
        answered.append(frame.t_s)
        return echo(frame)

    def after(frame: SensorFrame) -> None:
        assert answered[-1] == frame.t_s
        seen.append(frame.t_s)

    runner = Runner(plant, control)
    assert runner.run(MotorCommand(-1.0, 0.0), 5, after=after) is None
    assert plant.held == [-1.0, 1.0, 2.0, 3.0, 4.0]
    assert answered == seen == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert runner.ticks == 5


@pytest.mark.parametrize("ticks", [10, None])
def test_a_true_hook_return_ends_the_run_at_its_tick(ticks: int | None) -> None:
    plant, seen = FakePlant(), []

    def after(frame: SensorFrame) -> str | bool:
        seen.append(frame.t_s)
        return "done" if frame.t_s == 4.0 else False

    runner = Runner(plant, echo)
    assert runner.run(MotorCommand(0.0, 0.0), ticks, after=after) == "done"
    assert seen == [1.0, 2.0, 3.0, 4.0] and runner.ticks == 4 and len(plant.held) == 4


def test_progress_comes_before_every_nth_tick() -> None:
    plant, reports = FakePlant(), []
    runner = Runner(plant, echo)

    def progress(tick: int) -> None:
        reports.append((tick, len(plant.held)))

    runner.run(MotorCommand(0.0, 0.0), 10, progress=progress, progress_ticks=4)
    assert reports == [(4, 3), (8, 7)]


def test_an_interrupt_counts_the_tick_it_stopped() -> None:
    def control(frame: SensorFrame) -> MotorCommand:
        if frame.t_s == 3.0:
            raise KeyboardInterrupt
        return echo(frame)

    runner = Runner(FakePlant(), control)
    with pytest.raises(KeyboardInterrupt):
        runner.run(MotorCommand(0.0, 0.0), 10)
    assert runner.ticks == 3


def test_the_runner_steps_the_plant_as_a_hand_written_loop_does() -> None:
    params = RobotParams()
    config = StandConfig(12.0, 3.3, wall_side="front-left")
    drive = CosineDrive(params.sim.flap_frequency_hz, WingKinematics(12.0))
    ticks = 200

    with stand_plant(config, params, np.random.default_rng(3)) as plant:
        by_hand = []
        for _ in range(ticks):
            plant.step(drive.at(plant.t_s))
            by_hand.append(plant.row.copy())
    with stand_plant(config, params, np.random.default_rng(3)) as plant:
        rows = []
        Runner(plant, drive).run(
            drive.at(plant.t_s), ticks, after=lambda _: rows.append(plant.row.copy())
        )
    np.testing.assert_array_equal(np.array(rows), np.array(by_hand))

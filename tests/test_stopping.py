"""Stop signals and outcomes: SIGINT, SIGTERM and SIGHUP end a command the same way, leave
every finished piece complete and the unfinished one ``interrupted``, and exit 128 + N; a
flight is ``reached_goal`` only when the truth says it flew to its goal."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
import weakref

import pytest

from flapnav.cli import main
from flapnav.experiments.flight import FlightOptions, Status, fly
from flapnav.flight.software import FlightSoftware
from flapnav.params import RobotParams
from flapnav.world import load_world, parse_world

FIGURES = ("trajectory.png", "currents.png")


def _signal_at_tick(monkeypatch, signum: int, tick: int, flight: int = 0) -> None:
    """Send ``signum`` to this process from inside the ``tick``-th step of the flight
    software of the ``flight``-th flight (0: the first) this process flies."""
    original = FlightSoftware.step
    flights: list[weakref.ref] = []  # each flight's software (a freed one's id is reused)
    ticks = [0]  # steps of the latest flight's software

    def step(self, frame):
        if not flights or flights[-1]() is not self:
            flights.append(weakref.ref(self))
            ticks[0] = 0
        ticks[0] += 1
        if len(flights) - 1 == flight and ticks[0] == tick:
            os.kill(os.getpid(), signum)
        return original(self, frame)

    monkeypatch.setattr(FlightSoftware, "step", step)


@pytest.mark.parametrize(
    ("signum", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGHUP, 129)]
)
def test_a_signal_mid_flight_leaves_a_complete_interrupted_folder(
    tmp_path, monkeypatch, capsys, signum, code
):
    _signal_at_tick(monkeypatch, signum, 2000)
    out = tmp_path / "fly"
    assert main(["fly", "hover", "--duration", "3", "--no-sensing", "--out", str(out)]) == code
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "interrupted" and metrics["reached_goal"] is False
    assert metrics["flight_time_s"] == pytest.approx(1.0, abs=0.01)
    for name in ("log.parquet", "map.json", "world.toml", *FIGURES):
        assert (out / name).is_file(), name
    assert signal.Signals(signum).name in capsys.readouterr().err


def test_a_signal_mid_sweep_stops_the_sweep_and_resume_redoes_the_rest(tmp_path, monkeypatch):
    out = tmp_path / "sweep"
    argv = ["sweep", "hover", "--trials", "3", "--workers", "1", "--duration", "0.5"]
    argv += ["--no-figures", "--no-sensing", "--out", str(out)]
    _signal_at_tick(monkeypatch, signal.SIGTERM, 2000, flight=1)  # inside the second trial
    assert main(argv) == 143
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True
    statuses = [t["status"] for t in summary["per_trial"]]
    assert statuses[0] == "reached_goal" and statuses[1:] == ["interrupted", "not_run"]
    assert not (out / "trial-0002" / "metrics.json").exists()
    monkeypatch.undo()
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is False and summary["resumed"] == 1 and summary["ran"] == 2
    assert [t["status"] for t in summary["per_trial"]] == ["reached_goal"] * 3


@pytest.mark.slow
def test_sigterm_to_a_sweep_with_workers_stops_them_and_exits_143(tmp_path):
    out = tmp_path / "sweep"
    command = [sys.executable, "-m", "flapnav.cli", "sweep", "hover", "--trials", "6"]
    command += ["--workers", "2", "--duration", "4", "--no-figures", "--out", str(out)]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 240.0
    while not list(out.glob("trial-*/log.parquet")) and time.monotonic() < deadline:
        time.sleep(0.5)  # a trial's log appears once its flight is under way
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=240.0)
    assert process.returncode == 143, err.decode()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True
    by_status = {t["status"] for t in summary["per_trial"]}
    assert "interrupted" in by_status and by_status <= {"reached_goal", "interrupted", "not_run"}
    for trial in summary["per_trial"]:
        folder = out / trial["dir"]
        if trial["status"] == "interrupted":  # complete, and says so
            metrics = json.loads((folder / "metrics.json").read_text())
            assert metrics["status"] == "interrupted" and (folder / "map.json").is_file()


def _heavier(params: RobotParams, torso_kg: float) -> RobotParams:
    torso = dataclasses.replace(params.body.torso, mass_kg=torso_kg)
    return dataclasses.replace(params, body=dataclasses.replace(params.body, torso=torso))


def test_a_robot_too_heavy_to_lift_off_has_not_reached_its_goal(tmp_path):
    options = FlightOptions(seed=0, hover_s=1.0, figures=False)
    result = fly(load_world("hover"), tmp_path, options, _heavier(RobotParams(), 0.05))
    assert result.status == Status.NO_TAKEOFF
    assert result.metrics["reached_goal"] is False and result.metrics["status"] == "no_takeoff"


def test_a_hover_that_flies_reaches_its_goal(tmp_path):
    result = fly(load_world("hover"), tmp_path, FlightOptions(seed=1, hover_s=1.0, figures=False))
    assert result.status == Status.REACHED_GOAL


def test_a_robot_pinned_by_a_wall_through_its_wing_has_not_reached_its_goal(tmp_path):
    # a thin wall at y = 4 cm, through the left wing's stroke and the landing ring
    world = parse_world(
        'name = "pinned"\n[[box]]\ncenter = [0.0, 0.04, 0.1]\nsize = [0.4, 0.004, 0.2]\n'
        "[mission]\nstart = [0.0, 0.0]\ngoal = [0.0, 0.0]\n",
        "pinned.toml",
    )
    result = fly(world, tmp_path, FlightOptions(seed=0, hover_s=1.0, figures=False))
    assert result.metrics["collisions_true"] >= 1
    assert result.status != Status.REACHED_GOAL


def test_exit_status_of_fly_says_whether_the_goal_was_reached(tmp_path):
    heavy = tmp_path / "heavy.toml"
    heavy.write_text("[body.torso]\nmass_kg = 0.05\n")
    out = tmp_path / "fly"
    argv = ["fly", "hover", "--duration", "1", "--params", str(heavy), "--out", str(out)]
    # with sensing it waits for ground effect that never comes: out of time, never flown
    assert main(argv) == 1
    assert json.loads((out / "metrics.json").read_text())["status"] == "no_takeoff"


def test_a_run_folder_reused_is_emptied_and_one_of_another_kind_refused(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["fly", "hover", "--duration", "0.5", "--no-sensing", "--out", str(out)]
    assert main(argv) == 0
    (out / "flight-3").mkdir()  # left from an earlier multi-flight run
    (out / "stale.png").write_bytes(b"")
    assert main(argv) == 0
    assert not (out / "flight-3").exists() and not (out / "stale.png").exists()
    assert (out / "trajectory.png").is_file()
    capsys.readouterr()
    stand = ["stand", "--wingbeats", "4", "--out", str(out)]
    assert main(stand) == 2
    assert "holds a flight run" in capsys.readouterr().err
    assert (out / "metrics.json").is_file()  # untouched


def test_the_module_runs_as_the_command():
    done = subprocess.run(
        [sys.executable, "-m", "flapnav.cli", "--version"], capture_output=True, text=True
    )
    assert done.returncode == 0 and done.stdout.startswith("flapnav ")


def _parsers(parser):
    """The parser and every subcommand's parser below it, with their names."""
    yield parser.prog, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                yield from _parsers(child)


def test_every_option_of_every_command_says_what_it_is():
    from flapnav.cli import build_parser

    undocumented = [
        f"{prog} {action.option_strings or action.dest}"
        for prog, parser in _parsers(build_parser())
        for action in parser._actions
        if not action.help and not isinstance(action, argparse._SubParsersAction)
    ]
    assert undocumented == []


def test_a_signal_mid_stand_run_keeps_the_finished_wingbeats(tmp_path, monkeypatch):
    from flapnav.sim import rig

    original, calls = rig.wing_voltages, {"n": 0}

    def voltages(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 1000:  # half a second: 17 wingbeats at 34 Hz
            os.kill(os.getpid(), signal.SIGTERM)
        return original(*args, **kwargs)

    monkeypatch.setattr(rig, "wing_voltages", voltages)
    out = tmp_path / "stand"
    assert main(["stand", "--wingbeats", "40", "--out", str(out)]) == 143
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["wingbeats_run"] == 16
    assert len((out / "stand.csv").read_text().splitlines()) == 1 + 16
    assert (out / "stand_wingbeat.png").is_file()


def test_a_stopped_calibration_says_so_in_its_folder(tmp_path, monkeypatch):
    from flapnav.cli import calibrate

    def stopped(*args, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(1.0)  # the signal arrives here

    monkeypatch.setattr(calibrate, "calibrate_ground", stopped)
    out = tmp_path / "cal"
    assert main(["calibrate", "ground", "--voltages", "10", "12", "--out", str(out)]) == 130
    assert json.loads((out / "status.json").read_text())["status"] == "interrupted"

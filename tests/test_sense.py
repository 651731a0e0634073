"""``flapnav sense`` on recordings of stand runs gives the events the online detectors gave."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from flapnav.cli import main
from flapnav.experiments.sense import sense
from flapnav.experiments.trials import StandTrial, run_trials
from flapnav.flight.events import event_json
from flapnav.frames import SENSOR_COLUMNS
from flapnav.logs import LogWriter

WORKERS = min(2, os.cpu_count() or 1)
TRIALS = (
    StandTrial(12.0, 3.3, 24, wall_side="front-left"),
    StandTrial(10.0, 3.3, 70, wind_from="front", wind_start_s=1.0, wind_duration_s=0.8),
    StandTrial(12.0, 3.3, 24, wall_side="back"),
)


@pytest.fixture(scope="module")
def runs():
    return run_trials(list(TRIALS), workers=WORKERS, seed=21, progress=False, keep_rows=True)


def write_csv(path: Path, rows: np.ndarray, keep: np.ndarray | None = None) -> Path:
    """The recorded-CSV format: header, all sensor columns, absent samples as empty fields."""
    lines = [",".join(SENSOR_COLUMNS)]
    for k, row in enumerate(rows):
        if keep is not None and not keep[k]:
            continue
        lines.append(",".join("" if np.isnan(x) else repr(float(x)) for x in row))
    path.write_text("\n".join(lines) + "\n")
    return path


def test_online_events_are_what_the_stand_should_give(runs) -> None:
    kinds = [sorted({e.kind.value for e in r.events}) for r in runs]
    assert kinds == [["collision"], ["ground", "gust"], ["collision"]]
    assert runs[0].events[0].direction.value == "front-left"
    assert runs[2].events[0].direction.value == "back"


def test_sense_on_csv_equals_online(runs, tmp_path: Path) -> None:
    for k, r in enumerate(runs):
        path = write_csv(tmp_path / f"run{k}.csv", r.rows)
        result = sense(path, tmp_path / f"out{k}", mounted=True)  # stand recordings
        online = [event_json(e) for e in r.events]
        assert [event_json(e) for e in result.events] == online
        assert json.loads((tmp_path / f"out{k}" / "events.json").read_text()) == online
        for name in ("sense_currents.png", "sense_clearance.png"):
            assert (tmp_path / f"out{k}" / name).stat().st_size > 1000


def test_sense_on_a_flight_log_equals_online(runs, tmp_path: Path) -> None:
    r = runs[1]
    path = tmp_path / "log.parquet"
    columns = [*SENSOR_COLUMNS, "z_m"]
    with LogWriter(path, columns) as log:
        for row in r.rows:
            log.append(np.append(row, 0.05))
    result = sense(path, tmp_path / "out", mounted=True)
    assert [event_json(e) for e in result.events] == [event_json(e) for e in r.events]


def test_sense_on_a_non_uniform_recording(runs, tmp_path: Path) -> None:
    r = runs[0]
    keep = np.ones(len(r.rows), dtype=bool)
    keep[3::5] = False  # every fifth sample lost: 0.5 and 1 ms intervals
    result = sense(write_csv(tmp_path / "nu.csv", r.rows, keep), tmp_path / "out", mounted=True)
    online = r.events
    assert [e.direction for e in result.events] == [e.direction for e in online]
    # confirmed on the same wingbeat, or (a hit near its bound, read from other samples)
    # the next
    assert abs(result.events[0].t_s - online[0].t_s) < 1.2 / 34.0


def test_sense_command(runs, tmp_path: Path, capsys) -> None:
    path = write_csv(tmp_path / "run.csv", runs[2].rows)
    out = tmp_path / "out"
    assert main(["sense", str(path), "--out", str(out), "--mounted"]) == 0
    assert "collision" in capsys.readouterr().out
    events = json.loads((out / "events.json").read_text())
    assert events[0]["kind"] == "collision" and events[0]["direction"] == "back"
    assert set(events[0]) >= {"t", "kind", "direction"}
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    assert main(["sense", str(path), "--out", str(out), "--wall-bounds", str(bad)]) == 2


@pytest.mark.parametrize(
    ("world", "seed"),
    [
        ("wall", 0),
        # a strike battery flight whose first collision events go out between wingbeats
        ("strike:front-right", 1728043986249025357),
    ],
)
def test_sense_on_a_sensing_flights_log_gives_the_flights_events(
    world: str, seed: int, tmp_path: Path
) -> None:
    """The flight log carries the reference manoeuvre's known clearances, so the offline
    pass references the same way and confirms the same events at the same samples (a
    collision event is logged when it goes out, once the sensors cover the body's response:
    ``span_wingbeats`` after its first counted wingbeat, or at once if confirmed later)."""
    from flapnav.experiments.flight import FlightOptions, fly
    from flapnav.experiments.strikes import battery_world
    from flapnav.flight.direction import span_wingbeats
    from flapnav.flight.events import Direction
    from flapnav.flight.perception_params import DirectionParams
    from flapnav.logs import read_log
    from flapnav.world import load_world

    kind, _, side = world.partition(":")
    scene = battery_world(side) if kind == "strike" else load_world(kind)
    fly(scene, tmp_path / "run", FlightOptions(seed=seed, sense=True, time_limit_s=16))
    log = read_log(tmp_path / "run" / "log.parquet")
    directions = list(Direction)
    online = [
        (round(float(t), 4), directions[int(k) - 1].value)
        for t, k in zip(log["t_s"], log["event_collision"], strict=True)
        if k > 0
    ]
    assert online  # the wall was felt
    result = sense(tmp_path / "run" / "log.parquet", tmp_path / "out")
    collisions = [e for e in result.events if e.kind.value == "collision"]
    assert [d for _, d in online] == [e.direction.value for e in collisions]
    span = span_wingbeats(DirectionParams())
    for (t_logged, _), event in zip(online, collisions, strict=True):
        out = max(event.t_s, event.impact_t_s + span / 30.0)  # wingbeats of 30-36 Hz
        assert event.t_s - 1e-9 <= t_logged <= out + 1e-3
    ground = [round(e.t_s, 4) for e in result.events if e.kind.value == "ground"]
    assert ground == [round(float(t), 4) for t in log["t_s"][log["event_ground"] > 0]]


CSV_SEEDS = range(8)


@pytest.mark.slow
def test_sense_on_real_robot_style_csvs_of_wall_flights_gives_the_flights_collisions(
    tmp_path: Path,
) -> None:
    """CSVs with the robot's own sensors only (drive voltages, currents, IMU, motion
    capture: no known-clearance marks, nothing of flapnav's) reference themselves from
    their take-off over the pad and confirm about the flights' collisions: over eight
    randomised wall flights the total within a quarter, no flight off by more than three
    (a touch whose rise sits near the bound, or whose judge is unsure, may go either way
    when the reference is the recording's own)."""
    import csv

    from flapnav.experiments.flight import FlightOptions, fly
    from flapnav.logs import read_log
    from flapnav.world import load_world

    online, offline = [], []
    for seed in CSV_SEEDS:
        run = tmp_path / f"run-{seed}"
        fly(load_world("wall"), run, FlightOptions(seed=seed, sense=True, randomize=True))
        log = read_log(run / "log.parquet", [*SENSOR_COLUMNS, "event_collision"])
        online.append(int(np.sum(log["event_collision"] > 0)))
        path = tmp_path / f"robot-{seed}.csv"
        with path.open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(SENSOR_COLUMNS)
            for row in zip(*(log[name] for name in SENSOR_COLUMNS), strict=True):
                writer.writerow(["" if not np.isfinite(v) else f"{v:.7g}" for v in row])
        result = sense(path, tmp_path / f"out-{seed}")
        offline.append(sum(e.kind.value == "collision" for e in result.events))
    assert min(online) >= 1
    assert abs(sum(offline) - sum(online)) <= 0.25 * sum(online)
    assert max(abs(a - b) for a, b in zip(offline, online, strict=True)) <= 3


def test_pad_marks_know_the_clearance_of_a_steady_hover_over_the_pad_until_it_leaves() -> None:
    from flapnav.flight.reference import pad_marks

    t = np.arange(0.0, 4.0, 0.0005)
    drive = np.where(t < 0.5, 0.0, 10.0)
    z = np.interp(t, [0.0, 0.6, 1.2, 2.5, 4.0], [0.02, 0.02, 0.08, 0.08, 0.08])
    x = np.interp(t, [0.0, 2.5, 4.0], [0.0, 0.0, 0.5])
    mocap = np.column_stack((x, np.zeros_like(t), z))
    mocap[np.arange(t.size) % 10 != 0] = np.nan  # 200 Hz
    marks = pad_marks(t, drive, mocap, rest_stroke_plane_m=0.04, chord_m=0.02, lower_hold_s=1.0)
    assert np.all(np.isnan(marks[t < 0.49]))  # at rest: nothing yet
    assert np.all(marks[(t > 0.7) & (t < 1.2)] == 0.0)  # climbing: the manoeuvre
    steady = marks[(t > 1.6) & (t < 2.5)]
    assert steady == pytest.approx((0.08 - 0.02 + 0.04) / 0.02)  # 5 c̄ over the pad
    assert np.all(np.isnan(marks[t > 3.0]))  # away from the pad: sensing


def test_pad_marks_end_the_reference_a_hold_into_its_lower_hover() -> None:
    """The protocol's two hovers (far field, then 4 cm lower at the clearance): the marks
    know both and end ``lower_hold_s`` into the lower one, while the robot still hovers
    over the pad (the flight senses from there, as online)."""
    from flapnav.flight.reference import pad_marks

    t = np.arange(0.0, 8.0, 0.0005)
    drive = np.where(t < 0.5, 0.0, 10.0)
    z = np.interp(t, [0.0, 0.6, 1.4, 3.0, 6.3, 8.0], [0.02, 0.02, 0.10, 0.10, 0.06, 0.06])
    mocap = np.column_stack((np.zeros_like(t), np.zeros_like(t), z))
    mocap[np.arange(t.size) % 10 != 0] = np.nan  # 200 Hz
    marks = pad_marks(t, drive, mocap, rest_stroke_plane_m=0.04, chord_m=0.02, lower_hold_s=1.0)
    assert marks[(t > 2.0) & (t < 3.0)] == pytest.approx((0.10 - 0.02 + 0.04) / 0.02)
    assert np.all(marks[(t > 3.4) & (t < 6.3)] == 0.0)  # the descent: the manoeuvre
    lower = (t > 6.5) & (t < 7.3)
    assert marks[lower] == pytest.approx((0.06 - 0.02 + 0.04) / 0.02)
    assert np.all(np.isnan(marks[t > 7.45]))  # a second into the steady lower hover: sensing

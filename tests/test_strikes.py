"""The free-flight strike battery (``flapnav strikes``): walls from six directions.

One flight per direction here (about 20 s on two cores); ``flapnav strikes --seeds 5``
gives the rates over many.
"""

from __future__ import annotations

import csv
import json

import pytest

from flapnav.benchmark.run import SPLIT_SEEDS, Split
from flapnav.benchmark.summary import wilson_interval
from flapnav.cli import main
from flapnav.experiments.executor import task_seeds
from flapnav.experiments.strikes import (
    APPROACH_M,
    DIRECTIONS,
    Approach,
    battery_world,
    draw_approach,
    first_touch,
    fly_direction,
    summarise,
)
from flapnav.flight.config import ModelParams
from flapnav.flight.mission import Phase
from flapnav.world import surface_height_below


def test_battery_worlds_put_the_wall_where_only_the_meant_wings_reach():
    front = battery_world("front")
    (wall,) = front.boxes
    assert front.mission.start_m[0] < -0.1 < 0.1 < front.mission.goal_m[0]
    assert wall.size_m[1] == pytest.approx(0.30)
    left = battery_world("back-left").boxes[0]
    # the edge on the centre line, the wall on the left (+y); flown backward (toward -x)
    assert left.center_m[1] - 0.5 * left.size_m[1] == pytest.approx(0.0)
    assert battery_world("back-left").mission.goal_m[0] < 0.0
    assert surface_height_below(front, 0.0, 0.0) > 0.5  # the wall stands on the route


def test_each_flight_meets_its_wall_its_own_way_drawn_from_its_seed():
    import numpy as np

    drawn = [draw_approach(np.random.default_rng(seed)) for seed in range(200)]
    distance = np.array([a.distance_m for a in drawn])
    lateral = np.array([a.lateral_m for a in drawn])
    speed = np.array([a.speed_m_s for a in drawn])
    assert 0.13 <= distance.min() < 0.135 and 0.165 < distance.max() <= 0.17
    assert -0.005 <= lateral.min() < -0.004 and 0.004 < lateral.max() <= 0.005
    assert 0.08 <= speed.min() < 0.085 and 0.115 < speed.max() <= 0.12
    assert draw_approach(np.random.default_rng(7)) == draw_approach(np.random.default_rng(7))
    world = battery_world("back-right", Approach(0.14, -0.004, 0.09))
    (wall,) = world.boxes
    assert world.mission.start_m == pytest.approx((0.5 * wall.size_m[0] + 0.14, -0.004))
    assert world.mission.goal_m[1] == pytest.approx(-0.004)
    assert world.mission.cruise_speed_m_s == pytest.approx(0.09)
    # the wall does not move: its edge stays on the centre line, the route's start beyond it
    assert wall.center_m[1] + 0.5 * wall.size_m[1] == pytest.approx(0.0)
    assert battery_world("front").mission.start_m[0] == pytest.approx(-0.01 - APPROACH_M)


def test_first_touch_reads_wings_and_sweep_from_the_truth():
    import numpy as np

    t = np.arange(0.0, 1.0, 0.0005)
    left, right = np.zeros_like(t), np.zeros_like(t)
    left[1000:1010] = 1.0
    right[1040:1050] = 1.0  # 20 ms later: both wings
    log = {
        "t_s": t,
        "contact_wing_left": left,
        "contact_wing_right": right,
        "stroke_left_rad": np.full_like(t, -1.1),
        "stroke_right_rad": np.full_like(t, -1.1),
        "phase": np.full_like(t, float(Phase.ROUTE)),
    }
    assert first_touch(log) == ("back", pytest.approx(0.5))
    right[:] = 0.0
    log["stroke_left_rad"][:] = 1.1
    assert first_touch(log)[0] == "front-left"
    log["phase"][:1020] = float(Phase.REFERENCE)  # a touch before the route does not count
    left[1100:1110] = 1.0
    assert first_touch(log) == ("front-left", pytest.approx(0.55))


def test_strike_battery_one_flight_per_direction(tmp_path, capsys):
    out = tmp_path / "strikes"
    argv = ["strikes", "--seeds", "1", "--workers", "2", "--split", "dev", "--out", str(out)]
    assert main(argv) == 0
    rows = list(csv.DictReader((out / "strike_battery.csv").open()))
    assert [r["direction"] for r in rows] == list(DIRECTIONS)
    # the flights touched the walls as the battery meant them to (a wall ahead or behind,
    # met with the body a little yawed, may meet one wing more than the benchmark's two
    # wingbeats before the other: two of margin), each approached its own way
    assert sum(r["struck"] == r["direction"] for r in rows) >= 4
    assert len({r["approach_m"] for r in rows}) == 6 and len({r["speed_m_s"] for r in rows}) == 6
    summary = json.loads((out / "summary.json").read_text())
    assert summary["overall"]["flights"] == 6
    # the walls were felt (a touch is chaotic and another CPU's last bits may turn a flight:
    # two of margin); how often the direction is right is the direction classifier's report
    # (tests/test_direction_model.py) and the benchmark's, over many flights, not six
    assert summary["overall"]["sensed"] >= 4
    assert sum(r["sensed"] == r["raw"] for r in rows) >= 5  # the map takes the event's direction
    # each first strike is also judged as the benchmark judges it: by the touch that founded
    # it (a wing's, in a direction's words, or the landing gear's)
    assert {r["founded_by"] for r in rows} <= {*DIRECTIONS, "gear", ""}
    overall = summary["overall"]
    judged = [r["right_by_touch"] for r in rows if r["right_by_touch"]]
    assert overall["judged_by_touch"] == len(judged)
    assert overall["right_by_touch"] == judged.count("True")
    assert overall["right_by_touch_ci95"] == wilson_interval(judged.count("True"), len(judged))
    assert summary["split"] == "dev" and summary["base_seed"] == SPLIT_SEEDS[Split.DEV].start
    assert (out / "strike_battery.png").stat().st_size > 0
    assert "first strikes sensed from the right direction" in capsys.readouterr().out


def test_a_payload_flies_the_battery_at_a_higher_drive(tmp_path):
    row = fly_direction("front", 0, str(tmp_path), False, 4.0, seed=3)
    model = ModelParams()  # the firmware's thrust map: hover at m·g/K_u + V_0
    nominal_v = model.mass_kg * model.gravity_m_s2 / model.thrust_per_volt_n_per_v
    loaded_v = (model.mass_kg + 0.004) * model.gravity_m_s2 / model.thrust_per_volt_n_per_v
    assert row.payload_g == 4.0 and row.drive_v > nominal_v + model.thrust_offset_v + 1.0
    assert abs(row.drive_v - (loaded_v + model.thrust_offset_v)) < 1.0
    assert (tmp_path / "front-4g-0" / "log.parquet").exists()
    assert row.struck == "front"
    assert summarise([row])["per_payload"]["4"]["drive_v"] == row.drive_v


LOADED_SEEDS = task_seeds(9100, 3)  # fresh seeds, apart from the battery's base seeds


@pytest.mark.slow
def test_a_loaded_robot_senses_walls_ahead_and_on_one_wing_and_keeps_its_attitude(tmp_path):
    # 7 g: the drive near 13 V, where the stroke nears its stops. A wall ahead meets both
    # wings (pitching the body), one front-right meets one wing (rolling it); with attitude
    # before thrust neither touch may cost the robot its attitude
    rows, metrics = [], []
    for direction in ("front", "front-right"):
        for k, seed in enumerate(LOADED_SEEDS):
            rows.append(fly_direction(direction, k, str(tmp_path), False, 7.0, seed=seed))
            folder = tmp_path / f"{direction}-7g-{k}"
            metrics.append(json.loads((folder / "metrics.json").read_text()))
    assert all(r.struck == r.direction for r in rows)  # the battery's walls were met as meant
    # the sweep met (front or back) is read right; one of six may fail
    sweeps = [(r.sensed or "").split("-")[0] == r.direction.split("-")[0] for r in rows]
    assert sum(sweeps) >= len(rows) - 1
    crashed = [m for m in metrics if m["status"] == "crashed"]
    assert len(crashed) <= 1
    held = [m["max_roll_pitch_deg"] for m in metrics if m["status"] != "crashed"]
    assert max(held) < 40.0


@pytest.mark.parametrize(
    ("argv", "key"),
    [(["--seeds", "0"], "--seeds"), (["--payload-g", "12"], "--payload-g")],
)
def test_strike_battery_bad_arguments_exit_2(tmp_path, capsys, argv, key):
    assert main(["strikes", *argv, "--out", str(tmp_path / "x")]) == 2
    assert key in capsys.readouterr().err
    assert not (tmp_path / "x").exists()

"""The free-flight strike battery (``flapnav strikes``): walls from six directions.

One flight per direction here (about 20 s on two cores); ``flapnav strikes --seeds 5``
gives the rates quoted in the README.
"""

from __future__ import annotations

import csv
import json

import pytest

from flapnav.cli import main
from flapnav.experiments.strikes import DIRECTIONS, battery_world, first_touch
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
    }
    assert first_touch(log) == ("back", pytest.approx(0.5))
    right[:] = 0.0
    log["stroke_left_rad"][:] = 1.1
    assert first_touch(log)[0] == "front-left"


def test_strike_battery_one_flight_per_direction(tmp_path, capsys):
    out = tmp_path / "strikes"
    assert main(["strikes", "--seeds", "1", "--workers", "2", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "strike_battery.csv").open()))
    assert [r["direction"] for r in rows] == list(DIRECTIONS)
    # every flight touched the wall as the battery meant it to
    assert all(r["struck"] == r["direction"] for r in rows)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["overall"]["flights"] == 6
    # here 4 of 6 right (the raw reading 2); over 5 flights per direction 20 of 30 (raw 6).
    # The bound leaves one flight of margin: a touch is chaotic, and another CPU's last bits
    # may turn one flight
    assert summary["overall"]["right"] >= 3
    assert summary["overall"]["right"] >= summary["overall"]["raw_right"]
    assert (out / "strike_battery.png").stat().st_size > 0
    assert "first strikes sensed from the right direction" in capsys.readouterr().out


def test_strike_battery_bad_arguments_exit_2(tmp_path, capsys):
    assert main(["strikes", "--seeds", "0", "--out", str(tmp_path / "x")]) == 2
    assert "--seeds" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()

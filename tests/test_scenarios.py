"""Built-in scenarios flown end to end with wing-loading sensing (the ones that work today)."""

import json

import numpy as np
import pytest

from flapnav.experiments.flight import FlightOptions, Status, fly
from flapnav.world import load_world, surface_height_below


@pytest.mark.slow
def test_terrain_ramp_is_followed_and_mapped_within_a_centimetre(tmp_path):
    world = load_world("terrain")
    result = fly(world, tmp_path, FlightOptions(seed=0, sense=True))
    assert result.status == Status.REACHED_GOAL
    # 10 seeds: 0.1-0.2 cm; before the map left out readings shallow in ground effect and
    # the strike reference followed the sensed clearance, the drop's edge gave 1-2 cm
    assert result.metrics["terrain_rmse_m"] < 0.01
    assert result.metrics["collisions_true"] == 0
    # leaving ground effect at the drop is not a strike (10 seeds: none)
    assert result.metrics["collisions_detected"] == 0
    terrain = np.array(json.loads((tmp_path / "map.json").read_text())["terrain"])
    # the map climbs the ramp: samples above the plateau's height exist, and they are right
    high = terrain[terrain[:, 2] > 0.05]
    assert len(high) > 20
    errors = [z - surface_height_below(world, x, y) for x, y, z in high]
    assert np.abs(errors).max() < 0.02


@pytest.mark.slow
def test_gust_scenario_senses_ground_and_raises_no_collision(tmp_path):
    result = fly(load_world("gust"), tmp_path, FlightOptions(seed=0, sense=True))
    assert result.status == Status.REACHED_GOAL
    assert result.metrics["collisions_detected"] == 0
    assert result.metrics["terrain_rmse_m"] < 0.01


@pytest.mark.slow
def test_wall_is_felt_and_gone_round(tmp_path):
    result = fly(load_world("wall"), tmp_path, FlightOptions(seed=0, sense=True))
    assert result.status == Status.REACHED_GOAL
    m = result.metrics
    assert m["collisions_detected"] >= 2  # it had to feel the 0.30 m wide wall to get round it
    assert m["flight_time_s"] < 45.0  # 31-37 s over seeds 0-9 (the world's limit is 60 s)
    # seeds 0-9: obstacle points median 0.0-0.6 cm, 90th percentile 0.1-3.1 cm
    assert m["obstacle_error_median_m"] < 0.01
    assert m["obstacle_error_p90_m"] < 0.04
    obstacles = json.loads((tmp_path / "map.json").read_text())["obstacles"]
    # the wall's face is at x = -0.01: the strike points lie in front of it, near it
    xs = np.array([o["x"] for o in obstacles])
    assert np.all(xs < 0.02) and np.median(xs) > -0.03


@pytest.mark.slow
@pytest.mark.parametrize("name", ["corridor", "stairs"])
def test_corridor_and_stairs_are_flown_without_touching_and_mapped(tmp_path, name):
    world = load_world(name)
    result = fly(world, tmp_path, FlightOptions(seed=0, sense=True))
    assert result.status == Status.REACHED_GOAL
    assert result.metrics["collisions_true"] == 0
    # the hand-set in-flight strike rules on the realistic current may raise one false strike
    # in a 20 s flight
    assert result.metrics["collisions_detected"] <= 1
    assert result.metrics["terrain_rmse_m"] < 0.005
    terrain = np.array(json.loads((tmp_path / "map.json").read_text())["terrain"])
    assert terrain[:, 2].max() > 0.01  # the raised terrain (platform, steps) is in the map

"""Built-in scenarios flown end to end with wing-loading sensing (the ones that work today)."""

import json

import numpy as np
import pytest

from flapnav.experiments.flight import FlightOptions, Status, fly
from flapnav.world import load_world, surface_height_below


@pytest.mark.slow
def test_terrain_ramp_is_followed_and_mapped_within_a_centimetre(tmp_path):
    world = load_world("terrain")
    errors, detected = [], 0
    for seed in range(3):
        result = fly(world, tmp_path / f"s{seed}", FlightOptions(seed=seed, sense=True))
        assert result.status == Status.REACHED_GOAL
        assert result.metrics["collisions_true"] == 0
        # seeds 0-3: 0.5-2.6 cm (a robot that climbs early flies high over the ramp and maps
        # a few samples of the plateau past its drop)
        assert result.metrics["terrain_rmse_m"] < 0.03
        detected += result.metrics["collisions_detected"]
        terrain = np.array(json.loads((tmp_path / f"s{seed}" / "map.json").read_text())["terrain"])
        assert (terrain[:, 2] > 0.05).sum() > 20  # the map climbs the ramp
        errors += [z - surface_height_below(world, x, y) for x, y, z in terrain]
    # leaving ground effect at the drop is not a strike (seeds 0-3: none)
    assert detected <= 1
    # the map, pooled (seeds 0-3, each: median 0.2-0.4 cm, 90th percentile 0.8-1.0 cm)
    assert np.median(np.abs(errors)) < 0.005
    assert np.percentile(np.abs(errors), 90) < 0.015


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
    # it had to feel the 0.30 m wide wall to get round it: strikes, or stalls where it leant
    # on the wall unfelt
    assert m["collisions_detected"] + m["stalls"] >= 2
    assert m["flight_time_s"] < 45.0  # 24-26 s over seeds 0-3 (the world's limit is 60 s)
    # seeds 0-3: obstacle points median 1.3-2.7 cm, 90th percentile 2.1-2.8 cm (a strike
    # felt by one wing at the end of its sweep is placed at its tip, short of the face)
    assert m["obstacle_error_median_m"] < 0.035
    assert m["obstacle_error_p90_m"] < 0.04
    obstacles = json.loads((tmp_path / "map.json").read_text())["obstacles"]
    # the wall's face is at x = -0.01: the strike points lie in front of it, near it
    xs = np.array([o["x"] for o in obstacles])
    assert np.all(xs < 0.02) and np.median(xs) > -0.05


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


@pytest.mark.slow
def test_the_corridor_given_only_its_goal_is_found_by_touch(tmp_path):
    world = load_world("corridor-goal")
    assert world.mission.waypoints_m == ()  # the straight line to the goal crosses a wall
    reached = 0
    for seed in range(3):
        options = FlightOptions(seed=seed, sense=True, randomize=True)
        result = fly(world, tmp_path / f"s{seed}", options)
        assert result.status != Status.CRASHED
        reached += result.status == Status.REACHED_GOAL
        m = result.metrics
        assert m["collisions_detected"] + m["stalls"] >= 1  # it felt its way round
    # randomised robots, seeds 0-5: all six reached the goal, in 26.5-32.6 s
    assert reached >= 2

"""Closed-loop flights of the simulated robot with its flight software (issue: take-off,
hover, routes, disturbances, stop conditions). Numeric bounds are the project's
acceptance numbers; each flight takes a few seconds of wall time."""

import json

import numpy as np
import pytest

from flapnav.experiments.flight import FlightOptions, Status, fly
from flapnav.flight.software import FlightSoftware
from flapnav.logs import read_log
from flapnav.params import MotorParams, RobotParams
from flapnav.world import load_world, parse_world

RUN_FILES = ("metrics.json", "log.parquet", "map.json", "world.toml", "trajectory.png")


def world_of(text: str):
    return parse_world(text, "test.toml")


def assert_complete_run_folder(out):
    for name in RUN_FILES:
        assert (out / name).is_file(), name
    metrics = json.loads((out / "metrics.json").read_text())
    for key in (
        "status",
        "reached_goal",
        "flight_time_s",
        "sim_wall_time_s",
        "seed",
        "world",
        "version",
        "collisions_true",
        "collisions_detected",
        "real_time_factor",
    ):
        assert key in metrics
    log = read_log(out / "log.parquet")
    for column in (
        "t_s",
        "voltage_left_v",
        "voltage_right_v",
        "current_left_a",
        "current_right_a",
        "x_m",
        "y_m",
        "z_m",
        "roll_rad",
        "pitch_rad",
        "yaw_rad",
        "est_x_m",
        "est_y_m",
        "est_z_m",
    ):
        assert column in log
    return metrics, log


@pytest.mark.parametrize("seed", [3, 5])
def test_randomised_hover_holds_position_within_a_few_centimetres(tmp_path, seed):
    result = fly(
        load_world("hover"), tmp_path, FlightOptions(seed=seed, hover_s=8.0, randomize=True)
    )
    metrics, log = assert_complete_run_folder(tmp_path)
    assert result.status == Status.REACHED_GOAL
    # take-off, ground search and hover of a randomised robot whose current drifts and
    # ripples: the lateral loop follows each wingbeat's ±1 % thrust variation
    assert metrics["position_rms_m"] < 0.025
    assert metrics["max_roll_pitch_deg"] < 5.0
    assert metrics["main_phase_s"] == pytest.approx(8.0, abs=0.05)
    # it took off from the floor and landed again
    assert log["contact_gear"][:400].max() == 1.0 and log["contact_gear"][-1] == 1.0
    assert log["z_m"].max() > log["z_m"][0] + 0.015


def test_the_worst_built_robot_is_trimmed_inside_the_trim_bounds(tmp_path):
    """The corner of the fabrication tolerances that rolls hardest (left wing forces −4 %,
    torque constant +3 %, resistance +5 %, spring +2 %), 10 % heavier: it hovers with its
    learnt trims inside their bounds, not pinned on one."""
    from dataclasses import replace

    from flapnav.flight.config import FlightParams
    from flapnav.flight.mission import Phase
    from flapnav.sim.randomize import scaled

    params = RobotParams()
    body = params.body
    heavy = replace(
        body,
        torso=scaled(body.torso, 1.1),
        leading_edge=scaled(body.leading_edge, 1.1),
        wing=scaled(body.wing, 1.1),
    )
    fabrication = replace(
        params.fabrication,
        force_asymmetry=-0.04,
        torque_constant_asymmetry=0.03,
        resistance_asymmetry=0.05,
        spring_asymmetry=0.02,
    )
    robot = replace(params, body=heavy, fabrication=fabrication)
    options = FlightOptions(seed=0, hover_s=4.0, sense=False, figures=False)
    result = fly(load_world("hover"), tmp_path, options, robot)
    assert result.status == Status.REACHED_GOAL
    log = read_log(tmp_path / "log.parquet")
    hover = log["phase"] == Phase.ROUTE  # the timed hover
    bound = np.array(FlightParams().attitude.trim_bound_n_m)
    for axis, name in enumerate(("x", "y", "z")):
        trim = np.abs(log[f"arc_trim_{name}_n_m"][hover])
        assert trim.max() < 0.95 * bound[axis] and trim.mean() < 0.85 * bound[axis], name
    assert np.abs(log["arc_trim_x_n_m"][hover]).mean() > 0.7e-3  # it needs more than Flappy's


def test_route_is_followed_within_two_centimetres(tmp_path):
    world = world_of(
        'name = "route"\n[mission]\nstart = [-0.3, 0.0]\ngoal = [0.3, 0.0]\n'
        "cruise_speed = 0.1\ntime_limit_s = 20.0\n"
    )
    result = fly(world, tmp_path, FlightOptions(seed=1))
    assert result.status == Status.REACHED_GOAL
    assert result.metrics["cross_track_rms_m"] < 0.02
    log = result.log
    landed = np.hypot(log["x_m"][-1] - 0.3, log["y_m"][-1])
    assert landed < 0.05


def test_mocap_dropout_drift_stays_within_five_centimetres(tmp_path):
    world = world_of(
        'name = "dropout"\n[mission]\nstart = [0.0, 0.0]\ngoal = [0.0, 0.0]\n'
        "[[mocap_dropout]]\nstart_s = 6.0\nduration_s = 2.0\n"
    )
    result = fly(world, tmp_path, FlightOptions(seed=0, hover_s=6.0))
    assert result.status == Status.REACHED_GOAL
    log = result.log
    t = log["t_s"]
    window = (t >= 6.0) & (t < 8.05)
    drift = np.hypot(log["x_m"] - log["ref_x_m"], log["y_m"] - log["ref_y_m"])[window]
    assert drift.max() < 0.05
    # no mocap arrived in the window, and the reported uncertainty grew through it
    assert np.isnan(log["mocap_x_m"][(t > 6.001) & (t < 8.0)]).all()
    std = log["est_position_std_m"]
    assert std[np.searchsorted(t, 7.99)] > 10 * std[np.searchsorted(t, 5.99)]


def test_gust_is_survived(tmp_path):
    world = world_of(
        'name = "gusty"\n[mission]\nstart = [0.0, 0.0]\ngoal = [0.0, 0.0]\n'
        "[[gust]]\nstart_s = 5.0\nduration_s = 1.0\nvelocity = [1.0, 0.0, 0.0]\n"
    )
    result = fly(world, tmp_path, FlightOptions(seed=0, hover_s=6.0))
    assert result.status == Status.REACHED_GOAL
    log = result.log
    t = log["t_s"]
    blown = np.hypot(log["x_m"], log["y_m"])[(t > 5.0) & (t < 7.0)].max()
    assert 0.02 < blown < 0.4  # the gust pushed it, the controller brought it back
    assert abs(log["x_m"][t > 8.5][0]) < 0.03


def test_wing_strike_against_a_wall_is_survived(tmp_path):
    world = world_of(
        'name = "strike"\n[[box]]\ncenter = [0.085, 0.0, 0.15]\nsize = [0.04, 0.6, 0.3]\n'
        "[mission]\nstart = [0.0, 0.0]\ngoal = [0.0, 0.0]\n"
    )
    result = fly(world, tmp_path, FlightOptions(seed=0, hover_s=4.0))
    assert result.status == Status.REACHED_GOAL
    assert result.metrics["collisions_true"] >= 1  # the wings did hit the wall (x = 65 mm)
    assert result.log["contact_torso"].max() == 0.0


def test_diverging_simulation_stops_cleanly_with_a_complete_folder(tmp_path):
    params = RobotParams(motor=MotorParams(resistance_ohm=1e-6))
    result = fly(load_world("hover"), tmp_path, FlightOptions(seed=0, hover_s=2.0), params)
    metrics, _ = assert_complete_run_folder(tmp_path)
    assert result.status == Status.DIVERGED
    assert metrics["status"] == "diverged" and metrics["reached_goal"] is False


def test_interrupt_stops_cleanly_with_a_complete_folder(tmp_path, monkeypatch):
    original = FlightSoftware.step
    calls = {"n": 0}

    def interrupted(self, frame):
        calls["n"] += 1
        if calls["n"] == 3000:
            raise KeyboardInterrupt
        return original(self, frame)

    monkeypatch.setattr(FlightSoftware, "step", interrupted)
    result = fly(load_world("hover"), tmp_path, FlightOptions(seed=0, hover_s=5.0))
    metrics, log = assert_complete_run_folder(tmp_path)
    assert result.status == Status.INTERRUPTED
    assert metrics["status"] == "interrupted"
    assert len(log["t_s"]) == 2999
    assert metrics["flight_time_s"] == pytest.approx(1.5, abs=0.01)


def test_same_seed_same_flight(tmp_path):
    a = fly(
        load_world("hover"),
        tmp_path / "a",
        FlightOptions(seed=7, hover_s=1.0, randomize=True, figures=False),
    )
    b = fly(
        load_world("hover"),
        tmp_path / "b",
        FlightOptions(seed=7, hover_s=1.0, randomize=True, figures=False),
    )
    np.testing.assert_array_equal(a.log["x_m"], b.log["x_m"])
    np.testing.assert_array_equal(a.log["current_left_a"], b.log["current_left_a"])


def test_sensing_hover_finds_the_ground_from_the_currents(tmp_path):
    """Ground search and terrain following from wing loading alone, flat floor: the map's
    sensed ground matches the true floor, and no collision is raised without an obstacle."""
    result = fly(load_world("hover"), tmp_path, FlightOptions(seed=0, hover_s=4.0, sense=True))
    assert result.status == Status.REACHED_GOAL
    metrics = result.metrics
    assert metrics["terrain_samples"] > 100
    assert metrics["terrain_rmse_m"] < 0.005
    assert metrics["collisions_detected"] == 0
    flight_map = json.loads((tmp_path / "map.json").read_text())
    assert flight_map["frame"] == "world" and flight_map["obstacles"] == []
    assert len(flight_map["terrain"]) == metrics["terrain_samples"]


def _loaded_take_off(out, seed):
    """The first 3.5 s of a strike-battery flight carrying 7 g: the worst roll, the worst
    horizontal drift and the highest point."""
    from flapnav.experiments.strikes import battery_world, draw_approach
    from flapnav.params import with_payload

    world = battery_world("front-left", draw_approach(np.random.default_rng(seed)))
    options = FlightOptions(seed=seed, sense=True, figures=False, time_limit_s=3.5)
    fly(world, out, options, with_payload(RobotParams(), 7e-3))
    log = read_log(out / "log.parquet", ["roll_rad", "x_m", "y_m", "z_m"])
    drift = np.hypot(log["x_m"] - log["x_m"][0], log["y_m"] - log["y_m"][0])
    return float(np.abs(log["roll_rad"]).max()), float(drift.max()), float(log["z_m"].max())


@pytest.mark.slow
@pytest.mark.parametrize("seed", [6008, 6011, 6017])
def test_a_loaded_robot_takes_off_without_tipping_over(tmp_path, seed):
    # near its thrust limit the robot leaves its landing ring on the floor only when it
    # climbs decisively; a slow climb lets the ring tip on its edge and the robot skid
    roll, drift, top = _loaded_take_off(tmp_path, seed)
    assert roll < 0.2 and drift < 0.05 and top > 0.06  # climbed out of ground effect

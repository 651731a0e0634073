"""The benchmark: generated worlds are valid and deterministic, the scorer agrees with hand
computations, a benchmark resumes, and bad command lines are refused.

The flights here are cut to one simulated second (the rest calibration), which is all the
runner's bookkeeping needs; the scorer is checked on hand-built logs.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from flapnav.benchmark import flyable
from flapnav.benchmark.generate import RANGES, WorldKind, generate_world
from flapnav.benchmark.run import SPLIT_SEEDS, Split, benchmark, entries_for
from flapnav.benchmark.score import (
    BOTH_WINGS_S,
    GEAR_COLUMN,
    STRIKE_FOUNDED_S,
    TRUTH_COLUMNS,
    Outcome,
    distance_to_box_surface_m,
    obstacle_errors_m,
    score_flight,
    surface_below_m,
)
from flapnav.benchmark.summary import SUMMARY_KEYS, group_summary, wilson_interval
from flapnav.cli import main
from flapnav.config import ConfigError
from flapnav.experiments.report import report
from flapnav.experiments.sweep import TrialSpec, run_trial
from flapnav.world import Box, load_world, parse_world

WORLDS_PER_KIND = 50


@pytest.mark.parametrize("kind", list(WorldKind))
def test_generated_worlds_are_valid_and_in_their_ranges(kind: WorldKind) -> None:
    for seed in range(WORLDS_PER_KIND):
        world = generate_world(kind, seed)
        reparsed = parse_world(world.source_text, f"<{kind}-{seed}>")
        assert reparsed.name == f"{kind.value}-{seed}"
        assert flyable.problems(reparsed) == []
        assert reparsed.mission.waypoints_m == ()
        tops = [flyable.box_top_m(b) for b in reparsed.boxes]
        if kind == WorldKind.GUST:
            assert reparsed.boxes == () and 1 <= len(reparsed.gusts) <= 3
            assert all(np.linalg.norm(g.velocity_m_s) <= 1.0 + 1e-9 for g in reparsed.gusts)
        if kind == WorldKind.TERRAIN:
            assert all(top <= flyable.FLY_OVER_MAX_M for top in tops)
            pitches = [abs(b.euler_deg[1]) for b in reparsed.boxes]
            assert max(pitches) <= RANGES.terrain.ramp_slope_deg.high + 1e-3
        if kind in (WorldKind.WALL, WorldKind.CLUTTER):
            assert any(flyable.is_obstacle(b) for b in reparsed.boxes)
        if kind == WorldKind.CORRIDOR:
            walls = [b for b in reparsed.boxes if b.name.startswith("wall")]
            turns = {round(b.euler_deg[2]) % 180 for b in walls}
            assert turns <= {0, 90} and len(walls) >= 5
        if kind == WorldKind.MIXED:
            assert 1 <= len(reparsed.mocap_dropouts) <= 2
            assert all(d.duration_s <= 2.0 + 1e-9 for d in reparsed.mocap_dropouts)


def test_same_seed_same_file_and_seeds_differ(tmp_path: Path) -> None:
    assert generate_world("wall", 3).source_text == generate_world("wall", 3).source_text
    assert generate_world("wall", 3).source_text != generate_world("wall", 4).source_text
    for k in (1, 2):
        args = [
            "worlds",
            "generate",
            "corridor",
            "--seed",
            "11",
            "--out",
            str(tmp_path / f"{k}.toml"),
        ]
        assert main(args) == 0
    assert (tmp_path / "1.toml").read_bytes() == (tmp_path / "2.toml").read_bytes()
    assert load_world(tmp_path / "1.toml").source_text == generate_world("corridor", 11).source_text


def test_splits_are_disjoint_and_the_paper_suite_flies_the_built_ins() -> None:
    dev, test = SPLIT_SEEDS[Split.DEV], SPLIT_SEEDS[Split.TEST]
    assert dev.stop <= test.start
    entries = entries_for([WorldKind.GUST], 2, "test")
    assert [e.seed for e in entries] == [test.start, test.start + 1]
    paper = entries_for([], 1, "dev", suite="paper")
    assert [e.world.name for e in paper] == ["terrain", "wall", "corridor", "corridor-goal"]


def test_a_blocked_route_and_a_start_against_a_wall_are_not_flyable() -> None:
    text = """
name = "blocked"
[[box]]
center = [0.5, 0.0, 0.3]
size = [0.02, 4.0, 0.6]
[[box]]
center = [0.0, 0.1, 0.3]
size = [0.02, 0.1, 0.6]
[mission]
start = [0.0, 0.0]
goal = [1.0, 0.0]
time_limit_s = 5.0
"""
    found = flyable.problems(parse_world(text, "<blocked>"))
    assert any("no free path" in p for p in found)
    assert any("start lies" in p for p in found)


def test_a_ramp_met_from_its_high_edge_is_a_ledge_not_terrain() -> None:
    ramp = generate_world("terrain", 0).source_text.split("[mission]")[1]
    text = (
        """
name = "downhill"
[[box]]
name = "ramp"
center = [0.4, 0.0, 0.03]
size = [0.3, 0.4, 0.01]
euler_deg = [0.0, -20.0, 180.0]
[mission]
"""
        + ramp
    )
    world = parse_world(text, "<downhill>")
    # the plank's high edge faces the start: the line from the start meets first its lower
    # corner, 0.15 sin 20 - 0.005 cos 20 above the centre, then the steep end face up to the
    # upper corner, 0.005 cos 20 higher
    lower = 0.03 + 0.15 * math.sin(math.radians(20.0)) - 0.005 * math.cos(math.radians(20.0))
    assert lower <= flyable.largest_step_up_m(world) <= lower + 0.01 * math.cos(math.radians(20.0))
    assert any("rises" in p for p in flyable.problems(world))
    uphill = parse_world(text.replace("180.0]", "0.0]"), "<uphill>")
    assert flyable.largest_step_up_m(uphill) < 0.002


RAMP_WORLD = """
name = "hand"
[[box]]
name = "ramp"
center = [-0.055081, 0.0, 0.047425]
size = [0.3048, 0.6, 0.01]
euler_deg = [0.0, -20.0, 0.0]
[[box]]
name = "platform"
center = [0.5, 0.0, 0.01]
size = [0.2, 0.4, 0.02]
[[box]]
name = "wall"
center = [1.0, 0.0, 0.3]
size = [0.02, 0.3, 0.6]
[mission]
start = [-0.5, 0.0]
goal = [0.8, 0.0]
"""


def test_surface_below_by_hand() -> None:
    world = parse_world(RAMP_WORLD, "<hand>")
    points = np.array([[0.0, 0.0], [0.5, 0.1], [0.7, 0.0], [1.0, 0.0], [1.0, 0.0]])
    ceiling = np.array([1.0, 1.0, 1.0, 1.0, 0.1])
    # the ramp's top face rises from the floor at x = -0.2 at 20 degrees: 0.2 tan 20 at x = 0
    expected = [0.2 * math.tan(math.radians(20.0)), 0.02, 0.0, 0.6, 0.0]
    np.testing.assert_allclose(surface_below_m(world, points, ceiling), expected, atol=2e-6)


def test_obstacle_error_by_hand() -> None:
    wall = Box((1.0, 0.0, 0.3), (0.02, 0.3, 0.6))
    cases = {
        (0.97, 0.0, 0.1): 0.02,  # 2 cm before the face at x = 0.99
        (1.0, 0.2, 0.1): 0.05,  # 5 cm beyond the edge at y = 0.15
        (1.005, 0.0, 0.1): 0.005,  # inside: 5 mm from the face at x = 1.01
        (0.96, 0.19, 0.1): 0.05,  # off the corner (0.99, 0.15): 3-4-5
    }
    for point, distance in cases.items():
        assert distance_to_box_surface_m(np.array(point), wall) == pytest.approx(distance)
    world = parse_world(RAMP_WORLD, "<hand>")
    errors = obstacle_errors_m(world, [{"x": 0.97, "y": 0.0, "z": 0.3}])
    assert errors == pytest.approx([0.02])


def _write_flight(
    folder: Path, world_text: str, truth: dict, flight_map: dict, status: str = "reached_goal"
) -> None:
    folder.mkdir(parents=True)
    (folder / "world.toml").write_text(world_text)
    (folder / "map.json").write_text(json.dumps({"frame": "world", "units": "m", **flight_map}))
    (folder / "metrics.json").write_text(json.dumps({"status": status}))
    n = len(truth["t_s"])
    names = [*TRUTH_COLUMNS, *([GEAR_COLUMN] if GEAR_COLUMN in truth else [])]
    columns = {name: np.asarray(truth.get(name, np.zeros(n)), dtype=float) for name in names}
    pq.write_table(pa.table(columns), folder / "log.parquet")


def _straight_truth(end_x_m: float, n: int = 2001) -> dict:
    """A robot that rises from z = 0.02 to 0.1 in the first 0.5 s, then flies along y = 0
    from x = 0 to ``end_x_m`` at 0.1 m above the floor."""
    t = np.linspace(0.0, 20.0, n)
    x = np.clip((t - 0.5) / 19.5, 0.0, 1.0) * end_x_m
    z = np.where(t < 0.5, 0.02 + 0.16 * t, 0.1)
    return {"t_s": t, "x_m": x, "y_m": np.zeros(n), "z_m": z}


PLATFORM_WORLD = """
name = "platform"
[[box]]
center = [0.5, 0.0, 0.01]
size = [0.2, 0.4, 0.02]
[mission]
start = [0.0, 0.0]
goal = [1.0, 0.0]
"""


def test_scored_flight_by_hand(tmp_path: Path) -> None:
    truth = _straight_truth(0.97)
    terrain = [[0.2, 0.0, 0.01], [0.5, 0.0, 0.015], [0.7, 0.0, -0.005]]
    obstacles = [{"t": 9.0, "x": 0.5, "y": 0.25, "z": 0.01, "direction": "front-left"}]
    _write_flight(
        tmp_path / "a", PLATFORM_WORLD, truth, {"terrain": terrain, "obstacles": obstacles}
    )
    score = score_flight(tmp_path / "a")
    assert score.outcome == Outcome.SUCCESS and score.goal_distance_m == pytest.approx(0.03)
    # errors 0.01 - 0, 0.015 - 0.02, -0.005 - 0: RMSE sqrt((1e-4 + 2.5e-5 + 2.5e-5) / 3)
    assert score.terrain_rmse_m == pytest.approx(math.sqrt(5e-5))
    assert score.obstacle_errors_m == pytest.approx((0.05,))  # 5 cm beside the platform's side
    assert score.first_touch is None and score.strike_direction_right is None

    _write_flight(tmp_path / "b", PLATFORM_WORLD, _straight_truth(0.9), {"terrain": []})
    assert score_flight(tmp_path / "b").outcome == Outcome.SHORT  # 10 cm short of the goal


def test_crash_and_first_touch_by_hand(tmp_path: Path) -> None:
    n = 2001
    truth = _straight_truth(1.0, n)
    t = truth["t_s"]
    left, right = np.zeros(n), np.zeros(n)
    left[t < 0.05] = 1.0  # a wing brushing the floor before take-off: not a touch
    k = int(np.searchsorted(t, 5.0))
    left[k : k + 3] = 1.0
    truth |= {"contact_wing_left": left, "contact_wing_right": right}
    truth["stroke_left_rad"] = np.full(n, -0.4)  # behind: the back half-stroke
    sensed = {
        "terrain": [],
        "obstacles": [{"t": 5.2, "x": 0, "y": 0, "z": 0, "direction": "back-left"}],
    }
    _write_flight(tmp_path / "one", PLATFORM_WORLD, truth, sensed)
    score = score_flight(tmp_path / "one")
    assert score.first_touch.direction == "back-left" and score.first_touch.t_s == t[k]
    assert score.strike_direction_right is True and score.unfounded_strikes == 0
    late_strike = {"t": 5.0 + STRIKE_FOUNDED_S + 0.1, "x": 0, "y": 0, "z": 0, "direction": "front"}
    sensed_late = {"terrain": [], "obstacles": [*sensed["obstacles"], late_strike]}
    _write_flight(tmp_path / "late", PLATFORM_WORLD, truth, sensed_late)
    assert score_flight(tmp_path / "late").unfounded_strikes == 1

    both = dict(truth)
    both["contact_wing_right"] = right.copy()
    late = int(np.searchsorted(t, 5.0 + 0.8 * BOTH_WINGS_S))
    both["contact_wing_right"][late] = 1.0
    both["contact_torso"] = np.where(t > 15.0, 1.0, 0.0)
    _write_flight(tmp_path / "both", PLATFORM_WORLD, both, sensed)
    score = score_flight(tmp_path / "both")
    assert score.first_touch.direction == "back" and score.strike_direction_right is False
    assert score.crashed and score.outcome == Outcome.CRASHED

    # a touch at mid-stroke, a wall beside the robot: either half-stroke of that side
    beside = dict(truth)
    beside["stroke_left_rad"] = np.where(np.arange(n) % 2 == 0, 0.1, -0.05)
    for word, right_word in (("back-left", True), ("front-left", True), ("front", False)):
        strike = {**sensed["obstacles"][0], "direction": word}
        _write_flight(
            tmp_path / word, PLATFORM_WORLD, beside, {"terrain": [], "obstacles": [strike]}
        )
        score = score_flight(tmp_path / word)
        assert score.first_touch.beside and score.strike_direction_right is right_word, word

    # the first sensed strike is judged by the touch that founded it, not an earlier graze
    grazed = dict(truth)
    grazed["contact_wing_right"] = np.zeros(n)
    grazed["contact_wing_right"][int(np.searchsorted(t, 3.0))] = 1.0
    grazed["stroke_right_rad"] = np.full(n, 0.8)
    _write_flight(tmp_path / "grazed", PLATFORM_WORLD, grazed, sensed)
    score = score_flight(tmp_path / "grazed")
    assert score.first_touch.direction == "front-right"
    assert score.sensed_touch.direction == "back-left" and score.strike_direction_right is True
    unfounded = {**sensed["obstacles"][0], "t": 4.5}  # before the touch at 5 s
    _write_flight(
        tmp_path / "early", PLATFORM_WORLD, truth, {"terrain": [], "obstacles": [unfounded]}
    )
    score = score_flight(tmp_path / "early")
    assert score.sensed_touch is None and score.strike_direction_right is False
    assert not score.sensed_by_gear
    # the landing gear met something below the wings before the strike: still wrong, but
    # said so (a log without the gear's column has no gear touch)
    geared = dict(truth)
    geared[GEAR_COLUMN] = np.where((t > 4.0) & (t < 4.6), 1.0, 0.0)
    _write_flight(
        tmp_path / "geared", PLATFORM_WORLD, geared, {"terrain": [], "obstacles": [unfounded]}
    )
    score = score_flight(tmp_path / "geared")
    assert score.sensed_by_gear and score.strike_direction_right is False
    assert group_summary([score])["strike_direction_gear_founded"] == 1
    _write_flight(tmp_path / "founded", PLATFORM_WORLD, geared, sensed)
    assert not score_flight(tmp_path / "founded").sensed_by_gear  # a wing founded this one

    tipped = dict(truth)
    tipped["roll_rad"] = np.where(t > 19.0, 2.0, 0.0)
    _write_flight(tmp_path / "tipped", PLATFORM_WORLD, tipped, sensed)
    assert score_flight(tmp_path / "tipped").outcome == Outcome.CRASHED


def test_wilson_interval_and_rates_by_hand(tmp_path: Path) -> None:
    # 5 of 10: centre (0.5 + z²/20) / (1 + z²/10) = 0.5, half-width 0.2634
    assert wilson_interval(5, 10) == pytest.approx([0.2366, 0.7634], abs=1e-4)
    assert wilson_interval(0, 10) == pytest.approx([0.0, 0.2775], abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx([0.7225, 1.0], abs=1e-4)
    assert wilson_interval(0, 0) is None
    open_floor = PLATFORM_WORLD.replace(
        "[[box]]\ncenter = [0.5, 0.0, 0.01]\nsize = [0.2, 0.4, 0.02]\n", ""
    )
    strikes = [{"t": 1.0, "x": 0, "y": 0, "z": 0, "direction": "front"}] * 2
    _write_flight(
        tmp_path / "a", open_floor, _straight_truth(1.0), {"terrain": [], "obstacles": strikes}
    )
    _write_flight(tmp_path / "b", open_floor, _straight_truth(0.5), {"terrain": []}, "time_limit")
    rows = group_summary([score_flight(tmp_path / "a"), score_flight(tmp_path / "b")])
    assert rows["false_collisions_per_min"] == pytest.approx(2 / (40.0 / 60.0))  # 2 in 40 s
    assert rows["unfounded_strikes_per_min"] == pytest.approx(3.0)  # no touch at all
    assert rows["success_rate"] == 0.5 and rows["disagreements_with_metrics"] == 0
    assert rows["obstacle_error_median_m"] is None  # nothing to strike: no obstacle error


def short_trial(spec: TrialSpec) -> dict:
    """A flight cut to one simulated second, without figures."""
    options = dataclasses.replace(spec.options, time_limit_s=1.0, figures=False)
    return run_trial(dataclasses.replace(spec, options=options))


def test_benchmark_resumes_and_reports(tmp_path: Path) -> None:
    out = tmp_path / "bench"
    first = benchmark(["gust"], 2, "dev", out, workers=1, progress=False, trial_fn=short_trial)
    assert first.ran == 2
    summary = json.loads((out / "summary.json").read_text())
    assert set(SUMMARY_KEYS) <= set(summary) and set(SUMMARY_KEYS) <= set(
        summary["by_kind"]["gust"]
    )
    assert summary["flights"] == 2 and summary["success_rate"] == 0.0  # one second: no goal
    assert sorted(p.name for p in (out / "worlds").iterdir()) == ["gust-0.toml", "gust-1.toml"]
    assert (out / "benchmark_rates.png").exists() and (out / "worlds_gust.png").exists()
    again = benchmark(["gust"], 2, "dev", out, workers=1, progress=False, trial_fn=short_trial)
    assert again.ran == 0 and again.summary["resumed"] == 2
    (out / "flights" / "gust-1" / "metrics.json").unlink()
    third = benchmark(["gust"], 2, "dev", out, workers=1, progress=False, trial_fn=short_trial)
    assert third.ran == 1
    with pytest.raises(ConfigError, match="randomize"):
        benchmark(["gust"], 2, "dev", out, randomize=True, workers=1, trial_fn=short_trial)
    page = report(out).read_text()
    assert "flapnav benchmark" in page and "success_ci95" in page


@pytest.mark.parametrize(
    "args",
    [
        ["benchmark", "--kinds", "wall,pillars", "--per-kind", "2", "--split", "dev"],
        ["benchmark", "--kinds", "wall", "--per-kind", "0", "--split", "dev"],
        ["benchmark", "--kinds", "wall", "--per-kind", "2", "--split", "train"],
        ["benchmark", "--kinds", "wall", "--suite", "paper", "--per-kind", "2", "--split", "dev"],
        ["benchmark", "--per-kind", "2", "--split", "dev"],
        ["worlds", "generate", "cave", "--seed", "1"],
        ["worlds", "generate", "wall", "--seed", "-1"],
    ],
)
def test_bad_command_lines_write_nothing(tmp_path: Path, capsys, args: list[str]) -> None:
    out = tmp_path / "out"
    assert main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_ray_without_ray_writes_nothing(tmp_path: Path, capsys) -> None:
    if importlib.util.find_spec("ray") is not None:
        pytest.skip("Ray is installed here")
    out = tmp_path / "out"
    args = ["benchmark", "--kinds", "gust", "--per-kind", "1", "--split", "dev"]
    assert main([*args, "--backend", "ray", "--out", str(out)]) == 2
    assert "pip install" in capsys.readouterr().err and not out.exists()


def test_an_output_file_in_the_way_is_refused(tmp_path: Path, capsys) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    args = ["benchmark", "--kinds", "gust", "--per-kind", "1", "--split", "dev", "--out"]
    assert main([*args, str(blocker)]) == 2
    assert "file" in capsys.readouterr().err and blocker.read_text() == "not a folder"

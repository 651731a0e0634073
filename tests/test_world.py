"""Tests of flapnav.world: built-in scenarios, geometry, time windows and every loader rule."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from flapnav.config import ConfigError
from flapnav.world import (
    Box,
    Mission,
    World,
    builtin_worlds,
    load_world,
    parse_world,
    surface_height_below,
)

BUILTINS = ["corridor", "corridor-goal", "gust", "hover", "stairs", "terrain", "wall"]
SIN20 = math.sin(math.radians(20.0))
COS20 = math.cos(math.radians(20.0))
TAN20 = math.tan(math.radians(20.0))

BASE = """\
name = "test-world"
description = "for tests"

[[box]]
name = "b"
center = [0.0, 0.0, 0.05]
size = [0.1, 0.1, 0.1]
euler_deg = [0.0, 0.0, 0.0]

[mission]
start = [-0.3, 0.0]
goal = [0.3, 0.0]
time_limit_s = 30.0

[[gust]]
start_s = 1.0
duration_s = 1.0
velocity = [1.0, 0.0, 0.0]

[[mocap_dropout]]
start_s = 2.0
duration_s = 1.5
"""


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "world.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _variant(old: str, new: str) -> str:
    assert BASE.count(old) == 1, old
    return BASE.replace(old, new)


def _world(*boxes: Box, floor: bool = True) -> World:
    return World("w", "", floor, boxes, Mission((0.0, 0.0), (0.0, 0.0)))


# Built-in scenarios


def test_builtin_worlds_listed() -> None:
    assert builtin_worlds() == BUILTINS


@pytest.mark.parametrize("name", BUILTINS)
def test_builtin_world_loads_and_copies(name: str, tmp_path: Path) -> None:
    world = load_world(name)
    assert world.name == name
    assert world.description
    assert world.source_file.endswith(f"{name}.toml")
    assert world.mission.cruise_speed_m_s == 0.10
    assert world.mission.clearance_chords == 3.3
    for x_m, y_m in world.mission.route_m():
        assert 0.0 <= surface_height_below(world, x_m, y_m) < 0.15
    copy = tmp_path / "run" / "world.toml"
    world.write_copy(copy)
    assert copy.read_bytes() == world.source_text.encode("utf-8")
    reloaded = load_world(copy)
    assert dataclasses.replace(reloaded, source_file=world.source_file) == world


def test_hover_world() -> None:
    world = load_world("hover")
    assert world.floor and not world.boxes
    assert world.mission.start_m == world.mission.goal_m == (0.0, 0.0)
    assert world.mission.time_limit_s == 40.0


def test_terrain_world_has_a_one_foot_20_degree_ramp_rising_from_the_floor() -> None:
    world = load_world("terrain")
    ramp = next(box for box in world.boxes if box.name == "ramp")
    assert ramp.size_m[0] == pytest.approx(0.3048)
    assert ramp.euler_deg == (0.0, -20.0, 0.0)
    assert world.mission.route_m() == [(-0.35, 0.0), (0.35, 0.0)]
    assert surface_height_below(world, -0.21, 0.0) == 0.0
    assert surface_height_below(world, -0.10, 0.0) == pytest.approx(0.10 * TAN20, abs=1e-5)
    assert surface_height_below(world, 0.15, 0.0) == pytest.approx(0.3048 * SIN20, abs=1e-5)


def test_wall_world_bars_the_straight_route() -> None:
    world = load_world("wall")
    assert world.mission.route_m() == [(-0.35, 0.0), (0.35, 0.0)]
    assert surface_height_below(world, 0.0, 0.0) == pytest.approx(0.6096)
    assert surface_height_below(world, 0.0, 0.1) == pytest.approx(0.6096)
    assert surface_height_below(world, 0.0, 0.16) == 0.0
    assert surface_height_below(world, 0.02, 0.0) == 0.0


def test_corridor_world() -> None:
    world = load_world("corridor")
    route = np.array(world.mission.route_m())
    assert len(route) >= 3
    assert world.mission.time_limit_s == 90.0
    assert [d.duration_s for d in world.mocap_dropouts] == [2.0]
    legs = np.diff(route, axis=0)
    assert np.dot(legs[0], legs[1]) == pytest.approx(0.0)
    heights = []
    for (x0, y0), (dx, dy) in zip(route[:-1], legs, strict=True):
        length_m = math.hypot(dx, dy)
        side = np.array([-dy, dx]) / length_m
        for f in np.linspace(0.0, 1.0, 41):
            point = np.array([x0 + f * dx, y0 + f * dy])
            heights.append(surface_height_below(world, *point))
            if 0.18 < f * length_m < length_m - 0.18:  # walls on both sides away from the turn
                for sign in (-1.0, 1.0):
                    wall_x, wall_y = point + sign * 0.1624 * side
                    assert surface_height_below(world, wall_x, wall_y) > 0.3
                    in_x, in_y = point + sign * 0.14 * side
                    assert surface_height_below(world, in_x, in_y) < 0.05
    assert max(heights) == pytest.approx(0.015)  # the platform, under the ring's clearance
    assert min(heights) == 0.0


def test_stairs_world() -> None:
    world = load_world("stairs")
    profile = [surface_height_below(world, x, 0.0) for x in (-0.2, -0.1, 0.0, 0.1, 0.35)]
    assert profile == pytest.approx([0.0, 0.015, 0.03, 0.045, 0.045], abs=1e-12)


def test_gust_world() -> None:
    world = load_world("gust")
    start, goal = np.array(world.mission.route_m())
    assert np.linalg.norm(goal - start) == pytest.approx(0.6)
    assert len(world.gusts) == 2
    directions = [np.array(g.velocity_m_s) for g in world.gusts]
    assert [np.linalg.norm(d) for d in directions] == pytest.approx([1.0, 1.0])
    assert [g.duration_s for g in world.gusts] == [1.0, 1.0]
    assert abs(np.dot(*directions)) < 0.5


def test_gusty_hover_example_blows_from_eight_sides_for_ten_minutes() -> None:
    world = load_world(Path(__file__).parents[1] / "examples" / "gusty-hover.toml")
    assert not world.boxes and world.floor
    velocities = np.array([g.velocity_m_s for g in world.gusts])
    assert np.linalg.norm(velocities, axis=1) == pytest.approx(np.ones(len(velocities)), abs=1e-4)
    headings = np.degrees(np.arctan2(velocities[:, 1], velocities[:, 0])) % 360.0
    assert sorted(set(np.round(headings).astype(int))) == list(range(0, 360, 45))
    counts = np.bincount(np.round(headings / 45.0).astype(int) % 8, minlength=8)
    assert counts.min() >= 3  # every side, again and again
    starts = np.array([g.start_s for g in world.gusts])
    assert starts.min() < 60.0 and starts.max() > 540.0  # over the whole ten minutes


def test_load_world_by_path_string(tmp_path: Path) -> None:
    path = _write(tmp_path, BASE)
    world = load_world(str(path))
    assert world.source_file == str(path)
    assert world.source_text == BASE
    assert world.boxes[0] == Box((0.0, 0.0, 0.05), (0.1, 0.1, 0.1), (0.0, 0.0, 0.0), "b")


def test_defaults_and_ints(tmp_path: Path) -> None:
    text = 'name = "d"\n[[box]]\ncenter = [0, 0, 1]\nsize = [1, 2, 3]\n'
    text += "[mission]\nstart = [0, 0]\ngoal = [1, 0]\n"
    world = load_world(_write(tmp_path, text))
    assert world.floor is True
    assert world.description == ""
    assert world.gusts == () and world.mocap_dropouts == ()
    box = world.boxes[0]
    assert box.center_m == (0.0, 0.0, 1.0) and type(box.center_m[2]) is float
    assert box.euler_deg == (0.0, 0.0, 0.0)
    assert world.mission == Mission((0.0, 0.0), (1.0, 0.0))
    assert world.mission.cruise_speed_m_s == 0.10
    assert world.mission.clearance_chords == 3.3
    assert world.mission.time_limit_s == 60.0


def test_route() -> None:
    mission = Mission((0.0, 0.0), (1.0, 1.0), waypoints_m=((1.0, 0.0), (1.0, 0.5)))
    assert mission.route_m() == [(0.0, 0.0), (1.0, 0.0), (1.0, 0.5), (1.0, 1.0)]


# Rotation


def test_pitched_box_corner() -> None:
    box = Box((0.1, 0.2, 0.3), (0.4, 0.2, 0.02), (0.0, -20.0, 0.0))
    corner_box = np.array([0.2, 0.1, 0.01])
    corner_world = box.rotation_matrix() @ corner_box + np.array(box.center_m)
    expected = [0.1 + 0.2 * COS20 - 0.01 * SIN20, 0.3, 0.3 + 0.2 * SIN20 + 0.01 * COS20]
    np.testing.assert_allclose(corner_world, expected, rtol=0, atol=1e-12)
    quat = np.array(box.quaternion_wxyz())
    expected_quat = np.array([math.cos(math.radians(10.0)), 0.0, -math.sin(math.radians(10.0)), 0])
    assert min(np.abs(quat - expected_quat).max(), np.abs(quat + expected_quat).max()) < 1e-12


def _rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _quat_to_matrix(w: float, x: float, y: float, z: float) -> np.ndarray:
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def test_euler_order_is_rz_ry_rx() -> None:
    roll, pitch, yaw = 10.0, -20.0, 30.0
    box = Box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (roll, pitch, yaw))
    expected = _rz(math.radians(yaw)) @ _ry(math.radians(pitch)) @ _rx(math.radians(roll))
    np.testing.assert_allclose(box.rotation_matrix(), expected, atol=1e-12)
    quat = box.quaternion_wxyz()
    assert math.fsum(q * q for q in quat) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(_quat_to_matrix(*quat), expected, atol=1e-12)


def test_rotation_matrix_is_a_copy() -> None:
    box = Box((0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (0.0, -20.0, 0.0))
    box.rotation_matrix()[0, 0] = 5.0
    assert box.rotation_matrix()[0, 0] == pytest.approx(COS20)


# Surface below a point

PLANK = Box((0.0, 0.0, 0.0), (0.3, 0.4, 0.01), (0.0, -20.0, 0.0))


def test_surface_on_ramp_top_face() -> None:
    world = _world(PLANK, floor=False)
    for x_m in (-0.1, 0.0, 0.05, 0.12):
        expected = x_m * TAN20 + 0.005 / COS20
        assert abs(surface_height_below(world, x_m, 0.1) - expected) < 1e-9


def test_surface_on_ramp_end_face() -> None:
    world = _world(PLANK, floor=False)
    x_m = 0.141  # between the top edge (x = 0.13924) and the bottom edge (x = 0.14266)
    expected = (0.15 - x_m * COS20) / SIN20
    assert abs(surface_height_below(world, x_m, 0.0) - expected) < 1e-9


def test_surface_beside_ramp() -> None:
    world = _world(PLANK, floor=False)
    assert surface_height_below(world, 0.16, 0.0) == -math.inf
    assert surface_height_below(world, 0.0, 0.21) == -math.inf
    assert surface_height_below(_world(PLANK), 0.0, 0.21) == 0.0
    assert surface_height_below(_world(PLANK), -0.1, 0.0) == 0.0


def test_surface_on_yawed_ramp() -> None:
    ramp = dataclasses.replace(PLANK, euler_deg=(0.0, -20.0, 90.0))
    world = _world(ramp, floor=False)
    expected = 0.05 * TAN20 + 0.005 / COS20
    assert abs(surface_height_below(world, 0.0, 0.05) - expected) < 1e-9
    assert surface_height_below(world, 0.05, 0.16) == -math.inf


def test_surface_on_3cm_step() -> None:
    step = Box((0.1, 0.0, 0.015), (0.1, 0.6, 0.03))
    world = _world(step)
    assert abs(surface_height_below(world, 0.1, 0.0) - 0.03) < 1e-9
    assert abs(surface_height_below(world, 0.12, 0.25) - 0.03) < 1e-9
    assert surface_height_below(world, 0.2, 0.0) == 0.0
    assert surface_height_below(world, 0.1, 0.35) == 0.0


def test_surface_takes_the_highest_box() -> None:
    step = Box((0.0, 0.0, 0.015), (0.2, 0.2, 0.03))
    shelf = Box((0.0, 0.0, 0.5), (0.1, 0.1, 0.02))
    world = _world(step, shelf)
    assert abs(surface_height_below(world, 0.0, 0.0) - 0.51) < 1e-9
    assert abs(surface_height_below(world, 0.08, 0.0) - 0.03) < 1e-9


def test_nothing_below() -> None:
    assert surface_height_below(_world(floor=False), 0.0, 0.0) == -math.inf
    assert surface_height_below(_world(), 0.0, 0.0) == 0.0


# Time windows


def test_wind_and_mocap_windows(tmp_path: Path) -> None:
    text = _variant(
        "[[mocap_dropout]]",
        "[[gust]]\nstart_s = 1.5\nduration_s = 1.0\nvelocity = [0.0, 2.0, 0.0]\n\n"
        "[[mocap_dropout]]",
    )
    world = load_world(_write(tmp_path, text))
    cases = {
        0.99: [0, 0, 0],
        1.0: [1, 0, 0],
        1.5: [1, 2, 0],
        2.0: [0, 2, 0],
        2.49: [0, 2, 0],
        2.5: [0, 0, 0],
    }
    for t_s, wind in cases.items():
        np.testing.assert_array_equal(world.wind_m_s(t_s), wind)
    assert world.mocap_available(1.99)
    assert not world.mocap_available(2.0)
    assert not world.mocap_available(3.49)
    assert world.mocap_available(3.5)
    assert load_world("hover").mocap_available(5.0)
    np.testing.assert_array_equal(load_world("hover").wind_m_s(5.0), [0, 0, 0])


# Bad input: every rule of the spec

BAD_CASES = [
    pytest.param(_variant("[mission]", "[mission"), "-", "invalid TOML", id="syntax"),
    pytest.param(
        _variant('description = "for tests"', 'colour = "red"'),
        "colour",
        "unknown key",
        id="unknown-top-level",
    ),
    pytest.param(
        _variant('name = "b"', 'colour = "b"'), "box[0].colour", "unknown key", id="unknown-box"
    ),
    pytest.param(
        _variant("time_limit_s = 30.0", "time_limit = 30.0"),
        "mission.time_limit",
        "unknown key",
        id="unknown-mission",
    ),
    pytest.param(
        _variant("velocity = [1.0, 0.0, 0.0]", "speed = [1.0, 0.0, 0.0]"),
        "gust[0].speed",
        "unknown key",
        id="unknown-gust",
    ),
    pytest.param(
        _variant("duration_s = 1.5", "length_s = 1.5"),
        "mocap_dropout[0].length_s",
        "unknown key",
        id="unknown-dropout",
    ),
    pytest.param(_variant('name = "test-world"\n', ""), "name", "missing", id="missing-name"),
    pytest.param(
        _variant("center = [0.0, 0.0, 0.05]\n", ""), "box[0].center", "missing", id="missing-center"
    ),
    pytest.param(
        _variant("size = [0.1, 0.1, 0.1]\n", ""), "box[0].size", "missing", id="missing-size"
    ),
    pytest.param(
        _variant("start = [-0.3, 0.0]\n", ""), "mission.start", "missing", id="missing-start"
    ),
    pytest.param(_variant("goal = [0.3, 0.0]\n", ""), "mission.goal", "missing", id="missing-goal"),
    pytest.param(
        _variant("[mission]\nstart = [-0.3, 0.0]\ngoal = [0.3, 0.0]\ntime_limit_s = 30.0\n", ""),
        "mission",
        "missing",
        id="missing-mission",
    ),
    pytest.param(
        _variant("duration_s = 1.0\n", ""), "gust[0].duration_s", "missing", id="missing-duration"
    ),
    pytest.param(
        _variant("time_limit_s = 30.0", 'time_limit_s = "30"'),
        "mission.time_limit_s",
        "expected a number, got string",
        id="string-for-number",
    ),
    pytest.param(
        _variant("time_limit_s = 30.0", "time_limit_s = true"),
        "mission.time_limit_s",
        "expected a number, got boolean",
        id="bool-for-number",
    ),
    pytest.param(
        _variant("center = [0.0, 0.0, 0.05]", 'center = [0.0, "a", 0.05]'),
        "box[0].center[1]",
        "expected a number",
        id="string-in-vector",
    ),
    pytest.param(
        _variant("center = [0.0, 0.0, 0.05]", "center = 0.05"),
        "box[0].center",
        "expected an array",
        id="number-for-vector",
    ),
    pytest.param(
        _variant('name = "test-world"', "name = 3"), "name", "expected a string", id="name-type"
    ),
    pytest.param(
        _variant('description = "for tests"', 'floor = "yes"'),
        "floor",
        "expected a boolean",
        id="floor-type",
    ),
    pytest.param(_variant("[[box]]", "[box]"), "box", "array of tables", id="box-as-table"),
    pytest.param(
        'name = "x"\nmission = 3\n', "mission", "expected a table", id="mission-not-table"
    ),
    pytest.param(
        _variant("size = [0.1, 0.1, 0.1]", "size = [0.1, 0.1]"),
        "box[0].size",
        "3 values, got 2",
        id="size-length",
    ),
    pytest.param(
        _variant("start = [-0.3, 0.0]", "start = [-0.3, 0.0, 0.0]"),
        "mission.start",
        "2 values, got 3",
        id="start-length",
    ),
    pytest.param(
        _variant("goal = [0.3, 0.0]", "goal = [0.3, 0.0]\nwaypoints = [[0.0, 0.1], [0.1]]"),
        "mission.waypoints[1]",
        "2 values, got 1",
        id="waypoint-length",
    ),
    pytest.param(
        _variant("velocity = [1.0, 0.0, 0.0]", "velocity = [1.0, 0.0, 0.0, 0.0]"),
        "gust[0].velocity",
        "3 values, got 4",
        id="velocity-length",
    ),
    pytest.param(
        _variant("center = [0.0, 0.0, 0.05]", "center = [nan, 0.0, 0.05]"),
        "box[0].center[0]",
        "finite",
        id="nan",
    ),
    pytest.param(
        _variant("time_limit_s = 30.0", "time_limit_s = inf"),
        "mission.time_limit_s",
        "finite",
        id="inf",
    ),
    pytest.param(
        _variant("velocity = [1.0, 0.0, 0.0]", "velocity = [1.0, -inf, 0.0]"),
        "gust[0].velocity[1]",
        "finite",
        id="minus-inf",
    ),
    pytest.param(
        _variant("size = [0.1, 0.1, 0.1]", "size = [0.1, 0.0, 0.1]"),
        "box[0].size[1]",
        "must be > 0",
        id="zero-size",
    ),
    pytest.param(
        _variant("size = [0.1, 0.1, 0.1]", "size = [0.1, 0.1, -0.1]"),
        "box[0].size[2]",
        "must be > 0",
        id="negative-size",
    ),
    pytest.param(
        _variant("duration_s = 1.0", "duration_s = 0.0"),
        "gust[0].duration_s",
        "must be > 0",
        id="zero-gust-duration",
    ),
    pytest.param(
        _variant("duration_s = 1.5", "duration_s = -1.5"),
        "mocap_dropout[0].duration_s",
        "must be > 0",
        id="negative-dropout-duration",
    ),
    pytest.param(
        _variant("start_s = 2.0", "start_s = -2.0"),
        "mocap_dropout[0].start_s",
        "must be >= 0",
        id="negative-start-time",
    ),
    pytest.param(
        _variant("time_limit_s = 30.0", "time_limit_s = 0"),
        "mission.time_limit_s",
        "must be > 0",
        id="zero-time-limit",
    ),
    pytest.param(
        _variant("time_limit_s = 30.0", "time_limit_s = 30.0\ncruise_speed = 0.0"),
        "mission.cruise_speed",
        "must be > 0",
        id="zero-cruise-speed",
    ),
    pytest.param(
        _variant("time_limit_s = 30.0", "time_limit_s = 30.0\nclearance_chords = -1.0"),
        "mission.clearance_chords",
        "must be > 0",
        id="negative-clearance",
    ),
    pytest.param(
        _variant('name = "test-world"', 'name = "my world"'), "name", "folder", id="name-space"
    ),
    pytest.param(
        _variant('name = "test-world"', 'name = "a/b"'), "name", "folder", id="name-slash"
    ),
    pytest.param(_variant('name = "test-world"', 'name = ""'), "name", "folder", id="name-empty"),
    pytest.param(_variant('name = "test-world"', 'name = ".."'), "name", "folder", id="name-dots"),
]


@pytest.mark.parametrize(("text", "key", "reason"), BAD_CASES)
def test_bad_world_file(tmp_path: Path, text: str, key: str, reason: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_world(path)
    err = info.value
    assert err.file == str(path)
    assert err.key == key
    assert reason in err.reason
    assert str(err).startswith(f"{path}: {key}: ")


def test_base_text_is_valid() -> None:
    world = parse_world(BASE, "base.toml")
    assert world.name == "test-world"
    assert len(world.gusts) == len(world.mocap_dropouts) == 1


def test_missing_world_file(tmp_path: Path) -> None:
    path = tmp_path / "absent.toml"
    with pytest.raises(ConfigError) as info:
        load_world(path)
    assert (info.value.file, info.value.key) == (str(path), "-")
    assert "no such file" in info.value.reason
    with pytest.raises(ConfigError, match="built-in"):
        load_world("no-such-scenario")

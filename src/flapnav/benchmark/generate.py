"""Generated worlds of each benchmark kind, drawn from documented ranges.

``generate_world(kind, seed)`` builds a world from one NumPy Generator seeded by the kind and
the seed (``SeedSequence((kind code, seed))``): the same pair always gives the same TOML text.
A draw that cannot be flown in principle (:func:`flapnav.benchmark.flyable.problems`) is
drawn again from the same generator, so the result is still a function of the seed alone.
Every range below is listed in ``docs/benchmark.md``; lengths in m, angles in degrees,
speeds in m/s, times in s. The route runs along +x from the start, the frame of
``shared/spec/world-format.md``.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from flapnav.benchmark import flyable
from flapnav.world import Box, World, parse_world


class WorldKind(enum.StrEnum):
    """The kinds of generated world (issue 20)."""

    TERRAIN = "terrain"
    WALL = "wall"
    CLUTTER = "clutter"
    CORRIDOR = "corridor"
    GUST = "gust"
    MIXED = "mixed"


# a stable code per kind for the generator's seed (never reorder: it would change the worlds)
KIND_CODES = {kind: code for code, kind in enumerate(WorldKind, start=1)}


@dataclass(frozen=True)
class Span:
    """A uniform range [low, high]."""

    low: float
    high: float

    def draw(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(self.low, self.high))


@dataclass(frozen=True)
class Count:
    """A uniform whole number in [low, high]."""

    low: int
    high: int

    def draw(self, rng: np.random.Generator) -> int:
        return int(rng.integers(self.low, self.high + 1))


# the paper's mission: 0.10 m/s, 3.3 mean chords (7 cm) above the ground
CRUISE_SPEED_M_S = 0.10
CLEARANCE_CHORDS = 3.3
# the written time limit: 20 s for take-off, in-flight reference and landing (about 10 s in
# the built-in flights, doubled) plus four times the free path at cruise speed (the
# built-in wall flight needed 2.6 times its path to feel its way round)
TIME_OVERHEAD_S = 20.0
TIME_ROUTE_FACTOR = 4.0
WALL_THICKNESS_M = 0.02  # the paper's walls and corridor walls
MAX_ATTEMPTS = 200  # draws per world before generation gives up (a bug in the ranges)
# gusts and dropouts fall while the robot flies its route: after the take-off and the
# in-flight reference (about 10 s), and within the route's time at cruise speed
EVENTS_AFTER_S = 10.0


@dataclass(frozen=True)
class TerrainRanges:
    """Terrain features laid one after another along the route (each crossed by it)."""

    features: Count = Count(1, 3)
    lead_m: Span = Span(0.20, 0.30)  # start to the first feature, last feature to the goal
    gap_m: Span = Span(0.05, 0.20)  # between features
    lateral_m: Span = Span(-0.05, 0.05)  # a feature's centre off the route
    ramp_slope_deg: Span = Span(5.0, 25.0)
    ramp_heading_deg: Span = Span(0.0, 360.0)  # uphill direction from +x: any heading
    ramp_run_m: Span = Span(0.15, 0.30)  # along the slope; its high edge is a drop
    ramp_width_m: Span = Span(0.30, 0.60)
    plank_thickness_m: float = 0.01
    step_height_m: Span = Span(0.005, 0.03)  # every step up or down
    platform_length_m: Span = Span(0.15, 0.40)
    platform_width_m: Span = Span(0.40, 0.80)
    platform_yaw_deg: Span = Span(-30.0, 30.0)
    stair_steps: Count = Count(2, 3)  # up that many steps, then down as many
    stair_tread_m: Span = Span(0.08, 0.15)
    bump_height_m: Span = Span(0.005, 0.03)
    bump_length_m: Span = Span(0.03, 0.08)
    bump_width_m: Span = Span(0.30, 0.60)
    bump_yaw_deg: Span = Span(-45.0, 45.0)


@dataclass(frozen=True)
class WallRanges:
    """One wall across the route."""

    route_m: Span = Span(0.7, 1.2)
    width_m: Span = Span(0.2, 1.0)
    height_m: Span = Span(0.3048, 0.6096)  # 1 to 2 ft, the paper's wall is 2 ft
    crossing_m: Span = Span(-0.1, 0.1)  # where the route meets it, from the route's middle
    yaw_deg: Span = Span(-60.0, 60.0)  # 0: square across the route
    edge_margin_m: float = 0.03  # the route meets the wall at least this far from an end


@dataclass(frozen=True)
class ClutterRanges:
    """Boxes and pillars near the route."""

    route_m: Span = Span(0.8, 1.2)
    items: Count = Count(1, 3)
    side_m: Span = Span(0.04, 0.15)  # width and depth of each, drawn apart
    pillar_height_m: Span = Span(0.3048, 0.6096)
    block_height_m: Span = Span(0.20, 0.30)
    yaw_deg: Span = Span(0.0, 90.0)
    lateral_m: Span = Span(-0.15, 0.15)  # centre off the route: struck by one wing or none
    end_clear_m: float = 0.2  # along the route, from start and goal
    min_gap_m: float = 0.01  # between two items (closer is one item)


@dataclass(frozen=True)
class CorridorRanges:
    """A 1 ft corridor with ±90 degree turns; the mission gives only start and goal."""

    width_m: float = 0.3048  # inner width, 1 ft (the paper's)
    height_m: float = 0.3048
    turns: Count = Count(1, 3)
    first_leg_m: Span = Span(0.35, 0.60)  # start to the first corner (centre line)
    middle_leg_m: Span = Span(0.40, 0.60)  # corner to corner
    last_leg_m: Span = Span(0.30, 0.60)  # last corner to the goal
    behind_start_m: float = 0.20  # a closing wall this far behind the start
    beyond_goal_m: float = 0.20  # the corridor stays open this far past the goal
    step_probability: float = 0.5
    steps: Count = Count(1, 2)
    step_height_m: Span = Span(0.005, 0.03)
    step_length_m: Span = Span(0.08, 0.20)
    # a step keeps this far along its leg from the corners' centres: clear of the corner's
    # square (half the width, 0.152 m) and of the start's START_CLEAR_M
    step_corner_clear_m: float = 0.16


@dataclass(frozen=True)
class GustRanges:
    """Open floor, gusts from any side."""

    route_m: Span = Span(0.6, 1.2)
    gusts: Count = Count(1, 3)
    speed_m_s: Span = Span(0.2, 1.0)
    azimuth_deg: Span = Span(0.0, 360.0)  # the direction the air moves to, from +x
    duration_s: Span = Span(0.5, 2.0)


@dataclass(frozen=True)
class MixedRanges:
    """Terrain, then a wall or clutter, with gusts and motion-capture dropouts."""

    terrain_features: Count = Count(1, 2)
    obstacle_zone_m: Span = Span(0.5, 0.8)  # the route's length given to the obstacles
    wall_probability: float = 0.5
    wall_width_m: Span = Span(0.2, 0.6)  # narrower than the wall kind's: it fits its zone
    clutter_items: Count = Count(1, 3)
    clutter_after_m: float = 0.1  # clutter centres lie this far past the terrain, or more
    terrain_gap_m: float = 0.05  # an obstacle keeps this far from every terrain box
    gusts: Count = Count(0, 2)
    dropouts: Count = Count(1, 2)
    dropout_s: Span = Span(0.5, 2.0)
    lead_m: Span = Span(0.20, 0.30)  # the obstacle zone to the goal


@dataclass(frozen=True)
class Ranges:
    """Every kind's ranges (the documented defaults)."""

    terrain: TerrainRanges = field(default_factory=TerrainRanges)
    wall: WallRanges = field(default_factory=WallRanges)
    clutter: ClutterRanges = field(default_factory=ClutterRanges)
    corridor: CorridorRanges = field(default_factory=CorridorRanges)
    gust: GustRanges = field(default_factory=GustRanges)
    mixed: MixedRanges = field(default_factory=MixedRanges)


RANGES = Ranges()


@dataclass(frozen=True)
class GustSpec:
    start_s: float
    duration_s: float
    velocity_m_s: tuple[float, float, float]


@dataclass(frozen=True)
class Draft:
    """A drawn world before its time limit and its text: boxes, route ends, disturbances."""

    description: str
    boxes: tuple[Box, ...]
    start_m: tuple[float, float]
    goal_m: tuple[float, float]
    gusts: tuple[GustSpec, ...] = ()
    dropouts: tuple[tuple[float, float], ...] = ()  # (start_s, duration_s)


def _box(center, size, euler=(0.0, 0.0, 0.0), name: str = "") -> Box:
    return Box(
        tuple(float(v) for v in center),
        tuple(float(v) for v in size),
        tuple(float(v) for v in euler),
        name,
    )


def _x_extent_m(boxes: list[Box]) -> tuple[float, float]:
    xs = np.concatenate([flyable.footprint_m(b)[:, 0] for b in boxes])
    return float(xs.min()), float(xs.max())


def _shifted(boxes: list[Box], dx_m: float) -> list[Box]:
    return [
        _box((b.center_m[0] + dx_m, b.center_m[1], b.center_m[2]), b.size_m, b.euler_deg, b.name)
        for b in boxes
    ]


def _ramp(r: TerrainRanges, rng: np.random.Generator, name: str) -> list[Box]:
    """A plank pitched up from the floor at its low edge; its high edge drops off."""
    slope, heading = r.ramp_slope_deg.draw(rng), r.ramp_heading_deg.draw(rng)
    run, width = r.ramp_run_m.draw(rng), r.ramp_width_m.draw(rng)
    plank = _box((0, 0, 0), (run, width, r.plank_thickness_m), (0.0, -slope, heading), name)
    rotation = plank.rotation_matrix()
    top_centre = 0.5 * run * rotation[:, 0]  # the low edge's mid-point at the origin
    centre = top_centre - 0.5 * r.plank_thickness_m * rotation[:, 2]
    return [_box(centre, plank.size_m, plank.euler_deg, name)]


def _platform(r: TerrainRanges, rng: np.random.Generator, name: str) -> list[Box]:
    """A step up onto a flat platform and a step down off it."""
    height = r.step_height_m.draw(rng)
    size = (r.platform_length_m.draw(rng), r.platform_width_m.draw(rng), height)
    return [_box((0, 0, 0.5 * height), size, (0, 0, r.platform_yaw_deg.draw(rng)), name)]


def _stairs(r: TerrainRanges, rng: np.random.Generator, name: str) -> list[Box]:
    """Steps up and the same number down: nested boxes, each a riser above the last."""
    steps, tread = r.stair_steps.draw(rng), r.stair_tread_m.draw(rng)
    width = r.platform_width_m.draw(rng)
    boxes, top = [], 0.0
    for k in range(steps):
        top += r.step_height_m.draw(rng)
        length = (2 * (steps - k) - 1) * tread
        boxes.append(_box((0, 0, 0.5 * top), (length, width, top), name=f"{name}-{k}"))
    return boxes


def _bump(r: TerrainRanges, rng: np.random.Generator, name: str) -> list[Box]:
    """A low bar across the route, at an angle."""
    height = r.bump_height_m.draw(rng)
    size = (r.bump_length_m.draw(rng), r.bump_width_m.draw(rng), height)
    return [_box((0, 0, 0.5 * height), size, (0, 0, r.bump_yaw_deg.draw(rng)), name)]


_FEATURES: dict[str, Callable[[TerrainRanges, np.random.Generator, str], list[Box]]] = {
    "ramp": _ramp,
    "platform": _platform,
    "stairs": _stairs,
    "bump": _bump,
}


def _terrain_run(
    r: TerrainRanges, rng: np.random.Generator, features: int, x0_m: float
) -> tuple[list[Box], float, list[str]]:
    """``features`` terrain features laid along +x from ``x0_m``: boxes, end x, names."""
    boxes: list[Box] = []
    names = []
    cursor = x0_m
    for k in range(features):
        kind = str(rng.choice(list(_FEATURES)))
        names.append(kind)
        parts = _FEATURES[kind](r, rng, f"{kind}-{k}")
        lateral = r.lateral_m.draw(rng)
        parts = [
            _box(
                (b.center_m[0], b.center_m[1] + lateral, b.center_m[2]),
                b.size_m,
                b.euler_deg,
                b.name,
            )
            for b in parts
        ]
        low, high = _x_extent_m(parts)
        if k:
            cursor += r.gap_m.draw(rng)
        boxes += _shifted(parts, cursor - low)
        cursor += high - low
    return boxes, cursor, names


def _draw_terrain(ranges: Ranges, rng: np.random.Generator) -> Draft:
    r = ranges.terrain
    lead = r.lead_m.draw(rng)
    boxes, end, names = _terrain_run(r, rng, r.features.draw(rng), lead)
    goal = end + r.lead_m.draw(rng)
    return Draft(f"generated terrain: {', '.join(names)}", tuple(boxes), (0.0, 0.0), (goal, 0.0))


def _wall_box(
    crossing_x_m: float, width_m: float, height_m: float, yaw_deg: float, offset_m: float, name: str
) -> Box:
    """A wall whose face crosses the route (y = 0) at ``crossing_x_m``, turned ``yaw_deg``,
    its middle ``offset_m`` along its own width from the crossing."""
    yaw = math.radians(yaw_deg)
    along = np.array([-math.sin(yaw), math.cos(yaw)])
    centre = np.array([crossing_x_m, 0.0]) + offset_m * along
    return _box(
        (centre[0], centre[1], 0.5 * height_m),
        (WALL_THICKNESS_M, width_m, height_m),
        (0, 0, yaw_deg),
        name,
    )


def _draw_wall_at(r: WallRanges, rng: np.random.Generator, crossing_m: float, width: Span) -> Box:
    w = width.draw(rng)
    reach = 0.5 * w - r.edge_margin_m
    offset = float(rng.uniform(-reach, reach))
    return _wall_box(crossing_m, w, r.height_m.draw(rng), r.yaw_deg.draw(rng), offset, "wall")


def _draw_wall(ranges: Ranges, rng: np.random.Generator) -> Draft:
    r = ranges.wall
    length = r.route_m.draw(rng)
    wall = _draw_wall_at(r, rng, 0.5 * length + r.crossing_m.draw(rng), r.width_m)
    description = f"generated wall: {wall.size_m[1]:.2f} m wide, turned {wall.euler_deg[2]:.0f} deg"
    return Draft(description, (wall,), (0.0, 0.0), (length, 0.0))


def _clutter_items(
    r: ClutterRanges, rng: np.random.Generator, count: int, x_low_m: float, x_high_m: float
) -> list[Box]:
    items: list[Box] = []
    for _ in range(MAX_ATTEMPTS):
        if len(items) == count:
            return items
        pillar = bool(rng.random() < 0.5)
        height = (r.pillar_height_m if pillar else r.block_height_m).draw(rng)
        size = (r.side_m.draw(rng), r.side_m.draw(rng), height)
        centre = (float(rng.uniform(x_low_m, x_high_m)), r.lateral_m.draw(rng), 0.5 * height)
        name = f"{'pillar' if pillar else 'block'}-{len(items)}"
        item = _box(centre, size, (0, 0, r.yaw_deg.draw(rng)), name)
        outline = flyable.footprint_m(item)
        if all(
            flyable.distance_to_polygon_m(outline, flyable.footprint_m(other)).min() >= r.min_gap_m
            for other in items
        ):
            items.append(item)
    raise _Redraw("no room for the items")


def _draw_clutter(ranges: Ranges, rng: np.random.Generator) -> Draft:
    r = ranges.clutter
    length = r.route_m.draw(rng)
    items = _clutter_items(r, rng, r.items.draw(rng), r.end_clear_m, length - r.end_clear_m)
    names = ", ".join(b.name.split("-")[0] for b in items)
    return Draft(f"generated clutter: {names}", tuple(items), (0.0, 0.0), (length, 0.0))


def _segment_distance_m(a0, a1, b0, b1) -> float:
    """Shortest distance between two segments in the plane (m)."""

    def point_to_segment(p, s0, s1) -> float:
        d = s1 - s0
        t = np.clip(np.dot(p - s0, d) / np.dot(d, d), 0.0, 1.0)
        return float(np.linalg.norm(p - (s0 + t * d)))

    return min(
        point_to_segment(a0, b0, b1),
        point_to_segment(a1, b0, b1),
        point_to_segment(b0, a0, a1),
        point_to_segment(b1, a0, a1),
    )


def _corridor_walls(r: CorridorRanges, centre_line: np.ndarray) -> list[Box]:
    """Side walls along a centre line of right-angle legs, and a wall closing its start."""
    directions = np.diff(centre_line, axis=0)
    directions /= np.linalg.norm(directions, axis=1)[:, None]
    normals = np.column_stack((-directions[:, 1], directions[:, 0]))  # to the left
    offset = 0.5 * r.width_m + 0.5 * WALL_THICKNESS_M
    boxes = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        points = [centre_line[0] + sign * offset * normals[0]]
        for k in range(1, len(centre_line) - 1):
            points.append(centre_line[k] + sign * offset * (normals[k - 1] + normals[k]))
        points.append(centre_line[-1] + sign * offset * normals[-1])
        for k in range(len(points) - 1):
            a, b = points[k], points[k + 1]
            length = float(np.linalg.norm(b - a)) + WALL_THICKNESS_M
            middle = 0.5 * (a + b)
            yaw = math.degrees(math.atan2(b[1] - a[1], b[0] - a[0]))
            boxes.append(
                _box(
                    (middle[0], middle[1], 0.5 * r.height_m),
                    (length, WALL_THICKNESS_M, r.height_m),
                    (0, 0, yaw),
                    f"wall-{side}-{k}",
                )
            )
    back = centre_line[0] - 0.5 * WALL_THICKNESS_M * directions[0]
    yaw = math.degrees(math.atan2(directions[0, 1], directions[0, 0]))
    boxes.append(
        _box(
            (back[0], back[1], 0.5 * r.height_m),
            (WALL_THICKNESS_M, r.width_m + 2 * WALL_THICKNESS_M, r.height_m),
            (0, 0, yaw),
            "wall-back",
        )
    )
    return boxes


def _draw_corridor(ranges: Ranges, rng: np.random.Generator) -> Draft:
    r = ranges.corridor
    turns = r.turns.draw(rng)
    legs = [r.first_leg_m.draw(rng)]
    legs += [r.middle_leg_m.draw(rng) for _ in range(turns - 1)]
    legs.append(r.last_leg_m.draw(rng))
    signs = [float(rng.choice((-1.0, 1.0))) for _ in range(turns)]
    heading = 0.0
    corners = [np.zeros(2)]
    for k, leg in enumerate(legs):
        if k:
            heading += signs[k - 1] * 0.5 * math.pi
        corners.append(corners[-1] + leg * np.array([math.cos(heading), math.sin(heading)]))
    start, goal = corners[0], corners[-1]
    first = (corners[1] - start) / legs[0]
    last = (goal - corners[-2]) / legs[-1]
    line = np.array(
        [start - r.behind_start_m * first, *corners[1:-1], goal + r.beyond_goal_m * last]
    )
    spacing = r.width_m + 2 * WALL_THICKNESS_M + 2 * flyable.GRID_M
    for i in range(len(line) - 1):
        for j in range(i + 2, len(line) - 1):
            if _segment_distance_m(line[i], line[i + 1], line[j], line[j + 1]) < spacing:
                raise _Redraw("the corridor runs into itself")
    boxes = _corridor_walls(r, line)
    steps = []
    if rng.random() < r.step_probability:
        for k in range(r.steps.draw(rng)):
            length = r.step_length_m.draw(rng)
            room = [i for i, leg in enumerate(legs) if leg > 2 * r.step_corner_clear_m + length]
            if not room:
                break
            leg = room[int(rng.integers(len(room)))]
            a, b = corners[leg], corners[leg + 1]
            direction = (b - a) / legs[leg]
            lo = r.step_corner_clear_m + 0.5 * length
            middle = a + float(rng.uniform(lo, legs[leg] - lo)) * direction
            height = r.step_height_m.draw(rng)
            yaw = math.degrees(math.atan2(direction[1], direction[0]))
            steps.append(
                _box(
                    (middle[0], middle[1], 0.5 * height),
                    (length, r.width_m, height),
                    (0, 0, yaw),
                    f"step-{k}",
                )
            )
    turn_words = " ".join("left" if s > 0 else "right" for s in signs)
    description = f"generated corridor: {turns} turn(s) ({turn_words}), {len(steps)} step(s)"
    return Draft(
        description,
        tuple(boxes + steps),
        (float(start[0]), float(start[1])),
        (float(goal[0]), float(goal[1])),
    )


def _draw_gusts(
    r: GustRanges, rng: np.random.Generator, count: int, route_s: float
) -> list[GustSpec]:
    """``count`` gusts that do not overlap, during the route's first ``route_s`` seconds."""
    gusts: list[GustSpec] = []
    while len(gusts) < count:
        duration = r.duration_s.draw(rng)
        start = float(rng.uniform(EVENTS_AFTER_S, EVENTS_AFTER_S + max(route_s - duration, 0.0)))
        if any(start < g.start_s + g.duration_s and g.start_s < start + duration for g in gusts):
            raise _Redraw("overlapping gusts")
        azimuth, speed = math.radians(r.azimuth_deg.draw(rng)), r.speed_m_s.draw(rng)
        velocity = (speed * math.cos(azimuth), speed * math.sin(azimuth), 0.0)
        gusts.append(GustSpec(start, duration, velocity))
    return sorted(gusts, key=lambda g: g.start_s)


def _draw_gust(ranges: Ranges, rng: np.random.Generator) -> Draft:
    r = ranges.gust
    length = r.route_m.draw(rng)
    gusts = _draw_gusts(r, rng, r.gusts.draw(rng), length / CRUISE_SPEED_M_S)
    return Draft(
        f"generated gusts: {len(gusts)} on open floor", (), (0.0, 0.0), (length, 0.0), tuple(gusts)
    )


def _draw_mixed(ranges: Ranges, rng: np.random.Generator) -> Draft:
    m = ranges.mixed
    terrain, end, names = _terrain_run(
        ranges.terrain, rng, m.terrain_features.draw(rng), ranges.terrain.lead_m.draw(rng)
    )
    zone = m.obstacle_zone_m.draw(rng)
    if rng.random() < m.wall_probability:
        obstacles = [_draw_wall_at(ranges.wall, rng, end + 0.5 * zone, m.wall_width_m)]
        names.append("wall")
    else:
        items = _clutter_items(
            ranges.clutter, rng, m.clutter_items.draw(rng), end + m.clutter_after_m, end + zone
        )
        obstacles = items
        names.append("clutter")
    for obstacle in obstacles:
        outline = flyable.footprint_m(obstacle)
        for box in terrain:
            if (
                flyable.distance_to_polygon_m(outline, flyable.footprint_m(box)).min()
                < m.terrain_gap_m
            ):
                raise _Redraw("an obstacle on the terrain")
    goal = end + zone + m.lead_m.draw(rng)
    route_s = goal / CRUISE_SPEED_M_S
    gusts = _draw_gusts(ranges.gust, rng, m.gusts.draw(rng), route_s)
    dropouts = []
    for _ in range(m.dropouts.draw(rng)):
        duration = m.dropout_s.draw(rng)
        dropouts.append((float(rng.uniform(EVENTS_AFTER_S, EVENTS_AFTER_S + route_s)), duration))
    dropouts.sort()
    description = (
        f"generated mix: {', '.join(names)}, {len(gusts)} gust(s), {len(dropouts)} dropout(s)"
    )
    return Draft(
        description,
        tuple(terrain + obstacles),
        (0.0, 0.0),
        (goal, 0.0),
        tuple(gusts),
        tuple(dropouts),
    )


class _Redraw(Exception):
    """This draw breaks a rule of its kind: draw again."""


_DRAW: dict[WorldKind, Callable[[Ranges, np.random.Generator], Draft]] = {
    WorldKind.TERRAIN: _draw_terrain,
    WorldKind.WALL: _draw_wall,
    WorldKind.CLUTTER: _draw_clutter,
    WorldKind.CORRIDOR: _draw_corridor,
    WorldKind.GUST: _draw_gust,
    WorldKind.MIXED: _draw_mixed,
}


def _number(value: float) -> str:
    """A float for the TOML text, to 5 decimals (10 µm, 10 µs, 1e-5 degrees: plenty)."""
    text = f"{round(value, 5):.5f}".rstrip("0")
    text = text + "0" if text.endswith(".") else text
    return "0.0" if text in ("-0.0", "0.0") else text


def _vector(values) -> str:
    return "[" + ", ".join(_number(v) for v in values) + "]"


def world_toml(name: str, draft: Draft, time_limit_s: float) -> str:
    """The world file text of a draft (shared/spec/world-format.md)."""
    lines = [f'name = "{name}"', f'description = "{draft.description}"', "floor = true", ""]
    for box in draft.boxes:
        lines += [
            "[[box]]",
            f'name = "{box.name}"',
            f"center = {_vector(box.center_m)}",
            f"size = {_vector(box.size_m)}",
            f"euler_deg = {_vector(box.euler_deg)}",
            "",
        ]
    lines += [
        "[mission]",
        f"start = {_vector(draft.start_m)}",
        f"goal = {_vector(draft.goal_m)}",
        f"cruise_speed = {_number(CRUISE_SPEED_M_S)}",
        f"clearance_chords = {_number(CLEARANCE_CHORDS)}",
        f"time_limit_s = {_number(time_limit_s)}",
        "",
    ]
    for gust in draft.gusts:
        lines += [
            "[[gust]]",
            f"start_s = {_number(gust.start_s)}",
            f"duration_s = {_number(gust.duration_s)}",
            f"velocity = {_vector(gust.velocity_m_s)}",
            "",
        ]
    for start, duration in draft.dropouts:
        lines += [
            "[[mocap_dropout]]",
            f"start_s = {_number(start)}",
            f"duration_s = {_number(duration)}",
            "",
        ]
    return "\n".join(lines)


def world_rng(kind: WorldKind, seed: int) -> np.random.Generator:
    """The one generator a world of ``kind`` and ``seed`` is drawn from."""
    return np.random.default_rng(np.random.SeedSequence((KIND_CODES[kind], seed)))


def generate_world(kind: WorldKind | str, seed: int, ranges: Ranges = RANGES) -> World:
    """A world of ``kind`` drawn from ``ranges`` with ``seed`` (a non-negative integer); its
    text is ``world.source_text``. Same kind and seed, same text."""
    kind = WorldKind(kind)
    if seed < 0:
        raise ValueError(f"seed must be a non-negative integer, not {seed}")
    rng = world_rng(kind, seed)
    name = f"{kind.value}-{seed}"
    last = ""
    for _ in range(MAX_ATTEMPTS):
        try:
            draft = _DRAW[kind](ranges, rng)
        except _Redraw as why:
            last = str(why)
            continue
        draft_world = parse_world(world_toml(name, draft, 1e6), f"<{name}>")
        path = flyable.free_path(draft_world)
        if not path.exists:
            last = "no free path"
            continue
        time_limit = math.ceil(
            TIME_OVERHEAD_S + TIME_ROUTE_FACTOR * path.length_m / CRUISE_SPEED_M_S
        )
        world = parse_world(world_toml(name, draft, time_limit), f"<{name}>")
        found = flyable.problems(world, path)  # the time limit does not move the path
        if not found:
            return world
        last = found[0]
    raise RuntimeError(f"no flyable {kind.value} world in {MAX_ATTEMPTS} draws (last: {last})")

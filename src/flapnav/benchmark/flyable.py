"""Whether a world can be flown in principle: start clear, a free path, a sensible time limit.

The check looks at the world's geometry only (never at the flight software). Boxes whose top
lies at most :data:`FLY_OVER_MAX_M` above the floor are terrain, flown over; taller boxes are
obstacles, flown around. A free path is a chain of grid cells from start to goal every one of
which keeps the robot's half wingspan (plus a margin) from every obstacle's footprint; its
length sets the time limit the generator writes and the check accepts.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import ConvexHull

from flapnav.params import RobotParams
from flapnav.world import Box, World

_DESIGN = RobotParams()
# wing tip to the body axis: the shoulder's half width plus the wing (17 cm span in all)
HALF_SPAN_M = _DESIGN.joints.shoulder_half_width_m + _DESIGN.wing.length_m
# the free path keeps this far from obstacles: the half span plus 1 cm for the wing's flex
# and the controller's sway about the path
PATH_CLEARANCE_M = HALF_SPAN_M + 0.01
# start and goal this far from every box: the half span plus 3.5 cm, twice the 1.7 cm the
# take-off drifted in the built-in wall flight; the landing ring (6 cm radius) then also
# rests on flat floor
START_CLEAR_M = HALF_SPAN_M + 0.035
# terrain is a box whose top is at most this high: the robot flies 3.3 chords (7 cm) above
# the ground and climbs only gradual terrain (the highest generated is a 30 cm plank at 25
# degrees, 12.7 cm); every generated wall, pillar and block is at least 20 cm tall
FLY_OVER_MAX_M = 0.15
GRID_M = 0.02  # the free-path grid's cell: under a quarter of the corridor's free width
GRID_MARGIN_M = 0.4  # the grid reaches this far beyond the start, the goal and every box
# take-off, in-flight reference hovers, ground search and landing: about 10 s in the
# built-in flights; a world must allow at least this plus the free path at cruise speed
MIN_OVERHEAD_S = 10.0
MIN_ROUTE_SLACK = 1.5
# along the straight line from start to goal the terrain may rise by at most this at once:
# the benchmark's steps (issue 20: up to 3 cm); a taller ledge (a ramp met from its high
# edge, or from its side high up) stands at the torso's height, 5 cm above the ground
MAX_STEP_UP_M = 0.03
PROFILE_STEP_M = 0.002  # the profile's spacing: a 25 degree slope rises 0.9 mm in it
MAX_GUST_M_S = 1.0  # the benchmark's range (issue 20): gusts up to 1 m/s
MAX_DROPOUT_S = 2.0  # motion-capture dropouts up to 2 s
_RANGE_TOLERANCE = 1e-4  # the world files' 5 decimals, with room


def box_corners_m(box: Box) -> np.ndarray:
    """The 8 corners (8×3, world frame, m) of a box."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    local = 0.5 * signs * np.asarray(box.size_m)
    return np.asarray(box.center_m) + local @ box.rotation_matrix().T


def box_top_m(box: Box) -> float:
    """The highest point of a box (m)."""
    return float(box_corners_m(box)[:, 2].max())


def is_obstacle(box: Box) -> bool:
    """Whether the robot must fly around the box (it is taller than terrain)."""
    return box_top_m(box) > FLY_OVER_MAX_M


def footprint_m(box: Box) -> np.ndarray:
    """The box's shadow on the floor: a convex polygon (K×2, counter-clockwise, m)."""
    points = box_corners_m(box)[:, :2]
    hull = ConvexHull(points)
    return points[hull.vertices]


def distance_to_polygon_m(points_m: np.ndarray, polygon_m: np.ndarray) -> np.ndarray:
    """Distance (m) from each of the N×2 points to a convex counter-clockwise polygon; 0
    inside."""
    points = np.atleast_2d(points_m)
    start = polygon_m
    edge = np.roll(polygon_m, -1, axis=0) - start
    rel = points[:, None, :] - start[None, :, :]
    cross = edge[None, :, 0] * rel[..., 1] - edge[None, :, 1] * rel[..., 0]
    inside = np.all(cross >= 0.0, axis=1)
    along = np.clip(np.sum(rel * edge[None], axis=2) / np.sum(edge**2, axis=1)[None], 0.0, 1.0)
    nearest = start[None] + along[..., None] * edge[None]
    distance = np.linalg.norm(points[:, None, :] - nearest, axis=2).min(axis=1)
    return np.where(inside, 0.0, distance)


@dataclass(frozen=True)
class FreePath:
    """The shortest free path on the grid: its length (m; inf when there is none)."""

    length_m: float

    @property
    def exists(self) -> bool:
        return math.isfinite(self.length_m)


def obstacle_clearance_m(
    world: World, points_m: np.ndarray, within_m: float = math.inf
) -> np.ndarray:
    """Distance (m) from each point to the nearest obstacle footprint; inf where none lies
    within ``within_m`` (points farther than that from a footprint's bounding box are not
    measured against it)."""
    points = np.atleast_2d(np.asarray(points_m, dtype=float))
    best = np.full(len(points), math.inf)
    for box in world.boxes:
        if not is_obstacle(box):
            continue
        outline = footprint_m(box)
        near = np.all(
            (points >= outline.min(axis=0) - within_m) & (points <= outline.max(axis=0) + within_m),
            axis=1,
        )
        best[near] = np.minimum(best[near], distance_to_polygon_m(points[near], outline))
    return best


def free_path(world: World) -> FreePath:
    """The shortest path from start to goal keeping PATH_CLEARANCE_M from every obstacle."""
    mission = world.mission
    anchors = [np.array([mission.start_m, mission.goal_m])]
    anchors += [footprint_m(b) for b in world.boxes if is_obstacle(b)]
    every = np.vstack(anchors)
    low = every.min(axis=0) - GRID_MARGIN_M
    high = every.max(axis=0) + GRID_MARGIN_M
    nx, ny = (np.ceil((high - low) / GRID_M).astype(int) + 1).tolist()
    gx, gy = np.meshgrid(low[0] + GRID_M * np.arange(nx), low[1] + GRID_M * np.arange(ny))
    cells = np.column_stack((gx.ravel(), gy.ravel()))
    free = obstacle_clearance_m(world, cells, within_m=PATH_CLEARANCE_M) >= PATH_CLEARANCE_M
    index = np.arange(nx * ny).reshape(ny, nx)
    rows, cols, weights = [], [], []
    for dy, dx in ((0, 1), (1, 0), (1, 1), (1, -1)):
        a = index[: ny - dy, max(0, -dx) : nx - max(0, dx)].ravel()
        b = index[dy:, max(0, dx) : nx - max(0, -dx)].ravel()
        keep = free[a] & free[b]
        rows.append(a[keep])
        cols.append(b[keep])
        weights.append(np.full(int(keep.sum()), GRID_M * math.hypot(dx, dy)))
    graph = coo_matrix(
        (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
        shape=(nx * ny, nx * ny),
    ).tocsr()

    def nearest_cell(point: tuple[float, float]) -> int:
        i, j = np.rint((np.asarray(point) - low) / GRID_M).astype(int)
        return int(index[j, i])

    source, target = nearest_cell(mission.start_m), nearest_cell(mission.goal_m)
    if not (free[source] and free[target]):
        return FreePath(math.inf)
    distance = dijkstra(graph, directed=False, indices=source)
    return FreePath(float(distance[target]))


def largest_step_up_m(world: World) -> float:
    """The largest rise (m) of the terrain (boxes that are not obstacles, and the floor)
    between neighbouring points PROFILE_STEP_M apart on the line from start to goal."""
    from flapnav.benchmark.score import surface_below_m

    terrain = dataclasses.replace(world, boxes=tuple(b for b in world.boxes if not is_obstacle(b)))
    start, goal = np.asarray(world.mission.start_m), np.asarray(world.mission.goal_m)
    count = max(2, int(np.ceil(np.linalg.norm(goal - start) / PROFILE_STEP_M)) + 1)
    points = start + np.linspace(0.0, 1.0, count)[:, None] * (goal - start)
    height = surface_below_m(terrain, points, np.full(count, np.inf))
    return float(np.max(np.diff(height), initial=0.0))


def _box_distance_m(box: Box, point: tuple[float, float]) -> float:
    return float(distance_to_polygon_m(np.array([point]), footprint_m(box))[0])


def problems(world: World, path: FreePath | None = None) -> list[str]:
    """Why the world cannot be flown in principle, or lies outside the benchmark's ranges
    (an empty list: it can, and does not). ``path``: the world's free path, if known."""
    found = []
    mission = world.mission
    if not world.floor:
        found.append("no floor: the robot would have nothing to take off from")
    for name, point in (("start", mission.start_m), ("goal", mission.goal_m)):
        for box in world.boxes:
            distance = _box_distance_m(box, point)
            if distance < START_CLEAR_M:
                found.append(
                    f"the {name} lies {distance:.3f} m from box {box.name or '?'}, "
                    f"under the {START_CLEAR_M:.3f} m it needs clear"
                )
    path = path or free_path(world)
    if not path.exists:
        found.append("no free path from start to goal keeps the half wingspan clear")
    else:
        needed = MIN_OVERHEAD_S + MIN_ROUTE_SLACK * path.length_m / mission.cruise_speed_m_s
        if mission.time_limit_s < needed:
            found.append(
                f"time limit {mission.time_limit_s:g} s is under the {needed:.1f} s a "
                f"{path.length_m:.2f} m free path needs"
            )
    rise = largest_step_up_m(world)
    if rise > MAX_STEP_UP_M + _RANGE_TOLERANCE:
        found.append(
            f"the terrain rises {100 * rise:.1f} cm at once on the way to the goal, over "
            f"{100 * MAX_STEP_UP_M:.0f} cm"
        )
    for k, gust in enumerate(world.gusts):
        speed = float(np.linalg.norm(gust.velocity_m_s))
        if speed > MAX_GUST_M_S + _RANGE_TOLERANCE:
            found.append(f"gust[{k}] blows {speed:.2f} m/s, over {MAX_GUST_M_S} m/s")
    for k, dropout in enumerate(world.mocap_dropouts):
        if dropout.duration_s > MAX_DROPOUT_S + _RANGE_TOLERANCE:
            found.append(f"mocap_dropout[{k}] lasts {dropout.duration_s:g} s, over 2 s")
    return found

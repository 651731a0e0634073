"""A route to the goal around what the robot has felt (flight software).

Every strike the robot felt is a point of some surface (its map's obstacle point). Points
nearer each other than the robot could pass between are one surface: a wall through them in
order (:func:`felt_contours`), which goes on past its last points (walls are long against
the robot; the robot would otherwise probe along them one touch at a time).
:func:`plan_route` finds the cheapest 8-connected path on a grid from the robot to the goal,
taking every cell it has not felt as free (it knows nothing there), keeping the robot's
half-span clear of every felt wall and preferring cells a little farther from them, and
simplifies it to waypoints. Each strike adds a point and the route is planned again, so the
robot never tries the same way twice; points felt on earlier flights can be given at the
start. The reasons are in docs/model.md (Missions and
behaviours).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PlannerParams:
    """The grid and the clearances, m."""

    cell_m: float = 0.02
    # the body axis to a wing tip (14 mm shoulder, 70 mm wing) and 1 cm: no closer to a wall
    clear_m: float = 0.095
    # the least clearance tried when nothing wider leads to the goal (a felt point's error)
    min_clear_m: float = 0.06
    # within this much beyond the clearance a cell costs more, up to prefer_cost cells more
    # at the clearance: keep off the walls by a felt point's error
    prefer_m: float = 0.04
    prefer_cost: float = 1.0
    margin_m: float = 0.8  # the grid reaches this far beyond the start, goal and felt points
    # felt points this near are one surface: twice the clearance, a gap no robot passes
    join_m: float = 0.19
    # a felt wall goes on this far past its last points: about the robot's span
    extend_m: float = 0.10
    # waypoints: a straight leg may leave the grid's path by no more than this
    simplify_m: float = 0.02


def felt_contours(points_m: np.ndarray, join_m: float) -> list[np.ndarray]:
    """Polylines (x, y) through the clusters of felt points (single linkage at ``join_m``),
    each ordered along its cluster's principal direction; a lone point is its own."""
    from scipy.cluster.hierarchy import fcluster, linkage

    points = np.asarray(points_m, dtype=float).reshape(-1, 2)
    if len(points) < 2:
        return [p[None, :] for p in points]
    labels = fcluster(linkage(points, method="single"), join_m, criterion="distance")
    contours = []
    for label in np.unique(labels):
        cluster = points[labels == label]
        centred = cluster - cluster.mean(axis=0)
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        contours.append(cluster[np.argsort(centred @ vt[0])])
    return contours


def felt_segments(points_m: np.ndarray, params: PlannerParams) -> list[tuple]:
    """The felt walls as segments (a, b): each contour's legs, and ``extend_m`` past both
    of its ends along its end legs (a lone point: itself)."""
    segments = []
    for contour in felt_contours(points_m, params.join_m):
        if len(contour) == 1:
            segments.append((contour[0], contour[0]))
            continue
        segments += list(itertools.pairwise(contour))
        for end, inner in ((contour[0], contour[1]), (contour[-1], contour[-2])):
            leg = end - inner
            length = float(np.linalg.norm(leg))
            if length > 0.0:
                segments.append((end, end + params.extend_m * leg / length))
    return segments


def _distance_to_segments(cells: np.ndarray, segments: Sequence[tuple]) -> np.ndarray:
    """Per cell centre (N × 2), the distance to the nearest segment."""
    best = np.full(len(cells), np.inf)
    for a, b in segments:
        ab = b - a
        t = np.clip(((cells - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(cells - (a + t[:, None] * ab), axis=1))
    return best


def _simplify(path: np.ndarray, tolerance_m: float) -> np.ndarray:
    """Ramer-Douglas-Peucker: the fewest of the path's points within ``tolerance_m``."""
    if len(path) <= 2:
        return path
    a, b = path[0], path[-1]
    ab = b - a
    length = float(np.linalg.norm(ab))
    if length == 0.0:
        distances = np.linalg.norm(path - a, axis=1)
    else:
        distances = np.abs(ab[0] * (path[:, 1] - a[1]) - ab[1] * (path[:, 0] - a[0])) / length
    k = int(np.argmax(distances))
    if distances[k] <= tolerance_m:
        return np.array([a, b])
    left = _simplify(path[: k + 1], tolerance_m)
    return np.concatenate((left[:-1], _simplify(path[k:], tolerance_m)))


def plan_route(
    start_m: Sequence[float],
    goal_m: Sequence[float],
    felt_m: Sequence[Sequence[float]],
    params: PlannerParams = PlannerParams(),
) -> np.ndarray | None:
    """Waypoints (K × 2, start first, goal last) of the cheapest path around the ``felt_m``
    points (x, y; module docstring), the clearance narrowed down to ``min_clear_m`` where
    nothing wider leads there; None when no path does."""
    start, goal = np.asarray(start_m, dtype=float), np.asarray(goal_m, dtype=float)
    if len(felt_m) == 0:
        return np.array([start, goal])
    felt = np.asarray(felt_m, dtype=float).reshape(-1, 2)
    segments = felt_segments(felt, params)
    ends = np.vstack((start, goal, *(p for segment in segments for p in segment)))
    low, high = ends.min(axis=0) - params.margin_m, ends.max(axis=0) + params.margin_m
    shape = tuple(math.ceil(n) + 1 for n in (high - low) / params.cell_m)
    ix, iy = np.meshgrid(np.arange(shape[0]), np.arange(shape[1]), indexing="ij")
    centres = low + params.cell_m * np.column_stack((ix.ravel(), iy.ravel()))
    distance = _distance_to_segments(centres, segments)

    def cell(xy: np.ndarray) -> int:
        i, j = np.clip(np.round((xy - low) / params.cell_m).astype(int), 0, np.array(shape) - 1)
        return int(i * shape[1] + j)

    neighbours = _neighbour_pairs(shape, params.cell_m)
    target, origin = cell(goal), cell(start)
    clear = params.clear_m
    while clear >= params.min_clear_m - 1e-9:
        path = _cheapest_path(distance, clear, neighbours, origin, target, centres, start, params)
        if path is not None:
            points = np.array([start, *centres[path[1:-1]], goal])
            return _simplify(points, params.simplify_m)
        clear -= params.cell_m
    return None


def _neighbour_pairs(shape: tuple[int, int], cell_m: float) -> list[tuple]:
    """The grid's 8-connected edges, each once: (cells a, cells b, length m) per direction."""
    index = np.arange(shape[0] * shape[1]).reshape(shape)
    pairs = []
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        j0, j1 = max(0, -dj), shape[1] - max(0, dj)
        a = index[0 : shape[0] - di, j0:j1].ravel()
        b = index[di:, j0 + dj : j1 + dj].ravel()
        pairs.append((a, b, math.hypot(di, dj) * cell_m))
    return pairs


def _cheapest_path(
    distance: np.ndarray,
    clear_m: float,
    neighbours: list[tuple],
    origin: int,
    target: int,
    centres: np.ndarray,
    start: np.ndarray,
    params: PlannerParams,
) -> list[int] | None:
    """The cells of the cheapest path from ``origin`` (or, nearer a wall than ``clear_m``,
    the free cell nearest ``start``) to ``target`` through cells ``clear_m`` from every felt
    wall; None when there is none."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    free = distance >= clear_m
    sources = np.flatnonzero(free)
    if not free[target] or not sources.size:
        return None
    cost = 1.0 + params.prefer_cost * np.clip(1.0 - (distance - clear_m) / params.prefer_m, 0, 1)
    rows, cols, weights = [], [], []
    for a, b, length in neighbours:
        ok = free[a] & free[b]
        rows.append(a[ok])
        cols.append(b[ok])
        weights.append(length * 0.5 * (cost[a[ok]] + cost[b[ok]]))
    n = free.size
    r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
    graph = coo_matrix((w, (r, c)), shape=(n, n)).tocsr()
    if not free[origin]:  # the robot is nearer a wall than the clearance: leave it
        origin = int(sources[np.argmin(np.linalg.norm(centres[sources] - start, axis=1))])
    dist, previous = dijkstra(graph, directed=False, indices=target, return_predecessors=True)
    if not np.isfinite(dist[origin]):
        return None
    path = [origin]
    while path[-1] != target:
        path.append(int(previous[path[-1]]))
    return path

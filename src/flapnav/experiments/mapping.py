"""Maps of several flights: merging, and contours outlined by strike points."""

from __future__ import annotations

import numpy as np

from flapnav.flight.planner import felt_contours

CLUSTER_DISTANCE_M = 0.08  # strike points closer than this belong to one surface


def merge_maps(maps: list[dict]) -> dict:
    """One map with every flight's terrain samples and obstacle points."""
    return {
        "frame": "world",
        "units": "m",
        "terrain": [p for m in maps for p in m.get("terrain", [])],
        "obstacles": [o for m in maps for o in m.get("obstacles", [])],
        "flights": len(maps),
    }


def obstacle_contours(obstacles: list[dict]) -> list[np.ndarray]:
    """Polylines (x, y) through clusters of strike points (of two or more), ordered along
    each cluster's principal direction: the walls as the wings felt them."""
    xy = np.array([[o["x"], o["y"]] for o in obstacles]).reshape(-1, 2)
    return [c for c in felt_contours(xy, CLUSTER_DISTANCE_M) if len(c) >= 2]

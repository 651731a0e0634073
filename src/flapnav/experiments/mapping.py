"""Maps of several flights: merging, and contours outlined by strike points."""

from __future__ import annotations

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage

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
    """Polylines (x, y) through clusters of strike points, ordered along each cluster's
    principal direction: the walls as the wings felt them."""
    if len(obstacles) < 2:
        return []
    xy = np.array([[o["x"], o["y"]] for o in obstacles])
    labels = fcluster(linkage(xy, method="single"), CLUSTER_DISTANCE_M, criterion="distance")
    contours = []
    for label in np.unique(labels):
        cluster = xy[labels == label]
        if len(cluster) < 2:
            continue
        centred = cluster - cluster.mean(axis=0)
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        order = np.argsort(centred @ vt[0])
        contours.append(cluster[order])
    return contours

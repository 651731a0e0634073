"""Scoring a flight's map against the world's true geometry (truth is allowed here only)."""

from __future__ import annotations

import numpy as np

from flapnav.world import Box, World, surface_height_below


def terrain_errors_m(terrain: list[list[float]], world: World) -> np.ndarray:
    """Believed ground height minus the true surface height below each terrain sample."""
    errors = [z - surface_height_below(world, x, y) for x, y, z in terrain]
    return np.array([e for e in errors if np.isfinite(e)])


def distance_to_box_m(point: np.ndarray, box: Box) -> float:
    """Euclidean distance from a point to a (rotated) box; 0 inside."""
    local = box.rotation_matrix().T @ (point - np.array(box.center_m))
    outside = np.maximum(np.abs(local) - 0.5 * np.array(box.size_m), 0.0)
    return float(np.linalg.norm(outside))


def obstacle_errors_m(obstacles: list[dict], world: World) -> np.ndarray:
    """Distance from each believed strike point to the nearest true surface (boxes, floor)."""
    errors = []
    for o in obstacles:
        point = np.array([o["x"], o["y"], o["z"]])
        distances = [distance_to_box_m(point, box) for box in world.boxes]
        if world.floor:
            distances.append(abs(point[2]))
        errors.append(min(distances) if distances else np.inf)
    return np.array(errors)

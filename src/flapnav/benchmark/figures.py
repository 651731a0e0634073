"""Figures of generated worlds: a top view (footprints shaded by height) and a side view
(the surface height along the straight line from start to goal)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from flapnav.benchmark.flyable import box_top_m, footprint_m, is_obstacle
from flapnav.benchmark.score import surface_below_m
from flapnav.world import World

TERRAIN_SCALE_M = 0.13  # the colour scale's top: the highest generated terrain (12.7 cm)
PROFILE_POINTS = 400
MIN_TOP_SPAN_M = 0.4  # a top view shows at least this much sideways (an open-floor route)


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def draw_top(ax, world: World) -> None:
    """The world from above: obstacles dark, terrain shaded by its top's height, gusts as
    arrows at the start, start (green) and goal (red) with the straight line between."""
    plt = pyplot()
    cmap = plt.get_cmap("YlOrBr")
    for box in sorted(world.boxes, key=box_top_m):
        outline = footprint_m(box)
        if is_obstacle(box):
            face, edge = "0.25", "k"
        else:
            face, edge = cmap(0.2 + 0.8 * min(box_top_m(box) / TERRAIN_SCALE_M, 1.0)), "0.4"
        ax.fill(outline[:, 0], outline[:, 1], facecolor=face, edgecolor=edge, lw=0.6)
    start, goal = np.asarray(world.mission.start_m), np.asarray(world.mission.goal_m)
    route = np.array(world.mission.route_m())
    ax.plot(route[:, 0], route[:, 1], ls="--", color="tab:blue", lw=0.8)
    ax.plot(*start, "o", color="tab:green", ms=5)
    ax.plot(*goal, "*", color="tab:red", ms=9)
    ax.add_patch(plt.Circle(start, 0.085, fill=False, color="tab:green", lw=0.6))
    for gust in world.gusts:
        v = np.asarray(gust.velocity_m_s)
        ax.annotate(
            "",
            xy=start + 0.15 * v[:2],
            xytext=start,
            arrowprops={"arrowstyle": "->", "color": "tab:cyan"},
        )
    low, high = ax.get_ylim()
    if high - low < MIN_TOP_SPAN_M:
        middle = 0.5 * (low + high)
        ax.set_ylim(middle - 0.5 * MIN_TOP_SPAN_M, middle + 0.5 * MIN_TOP_SPAN_M)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_title(world.name, fontsize=9)


def draw_side(ax, world: World) -> None:
    """The surface height (cm) along the straight line from start to goal."""
    start, goal = np.asarray(world.mission.start_m), np.asarray(world.mission.goal_m)
    s = np.linspace(0.0, 1.0, PROFILE_POINTS)
    points = start + s[:, None] * (goal - start)
    distance = s * np.linalg.norm(goal - start)
    height = surface_below_m(world, points, np.full(len(points), np.inf))
    ax.fill_between(distance, 0.0, 100 * height, color="tab:brown", alpha=0.6, step="mid")
    ax.set_xlabel("along the start-goal line (m)")
    ax.set_ylabel("surface (cm)")
    ax.grid(alpha=0.3)


def world_figure(world: World, path: Path) -> Path:
    """A top view above a side view of one world, written to ``path``."""
    plt = pyplot()
    from flapnav.plots import DPI

    fig, (top, side) = plt.subplots(2, 1, figsize=(6, 6.5), gridspec_kw={"height_ratios": (3, 1)})
    draw_top(top, world)
    draw_side(side, world)
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    fig.suptitle(world.description, fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def gallery_figure(worlds: Sequence[World], title: str, path: Path, columns: int = 3) -> Path:
    """Several worlds from above (and their side views), in a grid, written to ``path``."""
    plt = pyplot()
    from flapnav.plots import DPI

    rows = max(1, -(-len(worlds) // columns))
    fig, axes = plt.subplots(
        2 * rows,
        columns,
        figsize=(4 * columns, 4.4 * rows),
        gridspec_kw={"height_ratios": [3, 1] * rows},
        squeeze=False,
    )
    for k in range(rows * columns):
        top, side = axes[2 * (k // columns), k % columns], axes[2 * (k // columns) + 1, k % columns]
        if k < len(worlds):
            draw_top(top, worlds[k])
            draw_side(side, worlds[k])
        else:
            top.axis("off")
            side.axis("off")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path

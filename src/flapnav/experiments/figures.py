"""Figures of a flight: trajectory over the true geometry, attitude, currents, voltages."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from flapnav.flight.mission import MissionPlan
from flapnav.plots import save_figure
from flapnav.world import Box, World


def _box_outline(box: Box, view: str) -> np.ndarray:
    """The box's 8 corners projected on a view ("top": x-y, "side": x-z), as a hull path."""
    half = 0.5 * np.array(box.size_m)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
    points = corners @ box.rotation_matrix().T + np.array(box.center_m)
    axes = (0, 1) if view == "top" else (0, 2)
    projected = points[:, axes]
    centre = projected.mean(axis=0)
    angles = np.arctan2(projected[:, 1] - centre[1], projected[:, 0] - centre[0])
    hull = projected[np.argsort(angles)]
    return np.vstack([hull, hull[:1]])


def draw_world(ax, world: World, view: str) -> None:
    for box in world.boxes:
        outline = _box_outline(box, view)
        ax.fill(outline[:, 0], outline[:, 1], color="0.75", alpha=0.6, lw=0.5, ec="0.4")
    if view == "side" and world.floor:
        ax.axhline(0.0, color="0.4", lw=1.0)


def draw_map(top, side, flight_map: dict | None, label: bool = True) -> None:
    """The robot's beliefs: sensed terrain samples and strike points (top and side views)."""
    if not flight_map:
        return
    terrain = np.array(flight_map.get("terrain") or np.zeros((0, 3)))
    if len(terrain):
        top.scatter(
            terrain[:, 0],
            terrain[:, 1],
            s=3,
            c="tab:green",
            alpha=0.5,
            label="sensed terrain" if label else None,
        )
        if side is not None:
            side.scatter(
                terrain[:, 0],
                terrain[:, 2],
                s=3,
                c="tab:green",
                alpha=0.6,
                label="sensed ground" if label else None,
            )
    obstacles = flight_map.get("obstacles") or []
    if obstacles:
        xy = np.array([[o["x"], o["y"], o["z"]] for o in obstacles])
        top.scatter(
            xy[:, 0],
            xy[:, 1],
            s=28,
            marker="x",
            c="tab:red",
            zorder=5,
            label="strike points" if label else None,
        )
        if side is not None:
            side.scatter(xy[:, 0], xy[:, 2], s=28, marker="x", c="tab:red", zorder=5)


# truth wide and pale beneath, the estimate thin on top: where they agree both stay visible
TRUTH_STYLE = {"color": "tab:blue", "lw": 3.0, "alpha": 0.45, "zorder": 2}
ESTIMATE_STYLE = {"color": "tab:orange", "lw": 0.8, "zorder": 3}


def flight_figures(
    log: dict[str, np.ndarray],
    world: World,
    plan: MissionPlan,
    out: Path,
    flight_map: dict | None = None,
    planned_m: np.ndarray | None = None,
):
    """Write trajectory.png (with the map and ``planned_m``, the last route the robot
    planned), attitude.png, currents.png, voltages.png and altitude.png; return their
    paths."""
    t = log["t_s"]
    paths = []
    fig, (top, side) = plt.subplots(2, 1, figsize=(8, 8))
    draw_world(top, world, "top")
    route = np.array(plan.route_m)
    top.plot(route[:, 0], route[:, 1], "k--", lw=1, label="route")
    if planned_m is not None and len(planned_m) > 2:
        top.plot(planned_m[:, 0], planned_m[:, 1], ":", color="tab:purple", lw=1.2,
                 label="last planned route")  # fmt: skip
    top.plot(log["x_m"], log["y_m"], **TRUTH_STYLE, label="truth")
    top.plot(log["est_x_m"], log["est_y_m"], **ESTIMATE_STYLE, label="estimate")
    top.set_aspect("equal", adjustable="datalim")
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    top.set_title(f"{world.name}: top view")
    top.legend(fontsize=8)
    draw_world(side, world, "side")
    side.plot(log["x_m"], log["z_m"], **TRUTH_STYLE, label="truth")
    side.plot(log["est_x_m"], log["est_z_m"], **ESTIMATE_STYLE, label="estimate")
    side.plot(log["ref_x_m"], log["ref_z_m"], "k--", lw=0.8, label="reference")
    draw_map(top, side, flight_map)
    side.set_xlabel("x (m)")
    side.set_ylabel("z (m)")
    side.set_title("side view")
    side.legend(fontsize=8)
    top.legend(fontsize=8)
    for ax in (top, side):
        ax.grid(alpha=0.3)
    paths.append(save_figure(fig, out / "trajectory.png"))
    paths.append(altitude_figure(log, world, out / "altitude.png"))

    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for name, colour in (("roll", "tab:blue"), ("pitch", "tab:red"), ("yaw", "tab:green")):
        axes[0].plot(t, np.degrees(log[f"{name}_rad"]), colour, lw=0.6, label=name)
    axes[0].set_ylabel("attitude, truth (deg)")
    axes[0].legend(fontsize=8)
    for axis, colour in (("x", "tab:blue"), ("y", "tab:red"), ("z", "tab:green")):
        axes[1].plot(t, log[f"{axis}_m"] - log[f"ref_{axis}_m"], colour, lw=0.8, label=axis)
    axes[1].set_ylabel("position error (m)")
    axes[1].set_xlabel("t (s)")
    axes[1].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    paths.append(save_figure(fig, out / "attitude.png"))

    fig, ax = plt.subplots(figsize=(9, 4))
    for side_name, colour in (("left", "tab:blue"), ("right", "tab:red")):
        ax.plot(t, log[f"current_{side_name}_a"], colour, lw=0.3, alpha=0.5)
        ax.plot(
            t,
            _wingbeat_mean(t, log[f"current_{side_name}_a"]),
            colour,
            lw=1.2,
            label=f"{side_name} (wingbeat mean)",
        )
    for column, colour, name in (
        ("event_collision", "tab:red", "collision"),
        ("event_ground", "tab:green", "ground"),
        ("event_gust", "tab:purple", "gust"),
    ):
        if column in log:
            times = t[log[column] > 0]
            for k, when in enumerate(times):
                ax.axvline(when, color=colour, lw=0.8, alpha=0.7, label=name if k == 0 else None)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("sensed bus current (A)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    paths.append(save_figure(fig, out / "currents.png"))

    fig, axes = plt.subplots(2, 1, figsize=(9, 5), sharex=True)
    axes[0].plot(t, log["voltage_left_v"], "tab:blue", lw=0.3, label="left")
    axes[0].plot(t, log["voltage_right_v"], "tab:red", lw=0.3, label="right")
    axes[0].set_ylabel("drive voltage (V)")
    axes[0].legend(fontsize=8)
    axes[1].plot(t, log["cmd_amplitude_v"], label="V_s (V)")
    axes[1].plot(t, log["cmd_differential_v"], label="δV (V)")
    axes[1].plot(t, log["cmd_bias_v"], label="V_b (V)")
    axes[1].plot(t, 10 * log["cmd_split"], label="10·σ")
    axes[1].set_xlabel("t (s)")
    axes[1].legend(fontsize=8, ncol=4)
    for ax in axes:
        ax.grid(alpha=0.3)
    paths.append(save_figure(fig, out / "voltages.png"))
    return paths


def altitude_figure(log: dict[str, np.ndarray], world: World, path: Path) -> Path:
    """Stroke-plane altitude, believed ground and true ground below the robot over time."""
    from flapnav.world import surface_height_below

    t = log["t_s"]
    step = max(1, len(t) // 2000)
    true_ground = np.array(
        [
            surface_height_below(world, x, y)
            for x, y in zip(log["x_m"][::step], log["y_m"][::step], strict=True)
        ]
    )
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(t, log["z_m"], **TRUTH_STYLE, label="body height (truth)")
    ax.plot(t, log["est_z_m"], **ESTIMATE_STYLE, label="body height (estimate)")
    ax.plot(
        t[::step],
        np.where(np.isfinite(true_ground), true_ground, np.nan),
        "k",
        lw=1.2,
        label="true ground below",
    )
    if "believed_ground_z_m" in log:
        ax.plot(t, log["believed_ground_z_m"], "tab:green", lw=1.0, label="believed ground")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("z (m)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def merged_map_figure(world: World, maps: list[dict], path: Path) -> Path:
    """Several flights' maps over the true geometry, and the contour they outline."""
    from flapnav.experiments.mapping import obstacle_contours

    fig, ax = plt.subplots(figsize=(8, 7))
    draw_world(ax, world, "top")
    for k, flight_map in enumerate(maps):
        draw_map(ax, None, flight_map, label=k == 0)
    points = [o for m in maps for o in m.get("obstacles", [])]
    for k, contour in enumerate(obstacle_contours(points)):
        ax.plot(
            contour[:, 0],
            contour[:, 1],
            "tab:red",
            lw=2.0,
            label="mapped contour" if k == 0 else None,
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{world.name}: {len(maps)} flights merged")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return save_figure(fig, path)


def _wingbeat_mean(t: np.ndarray, values: np.ndarray, period_s: float = 1 / 34.0) -> np.ndarray:
    if len(t) < 3:
        return values
    n = max(1, round(period_s / float(np.median(np.diff(t)))))
    kernel = np.ones(n) / n
    return np.convolve(values, kernel, mode="same")

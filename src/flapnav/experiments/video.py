"""``flapnav video``: an MP4 replay of a flight from its run folder, rendered offscreen.

The flight's ``log.parquet`` holds the truth pose of the torso (``x_m`` … ``yaw_rad``, ZYX
Euler angles) and of the four wing hinges (``stroke_*_rad``, ``pitch_*_rad``) at 2 kHz, not
MuJoCo's ``qpos``: each video frame takes the log row nearest its time, writes those
columns into the free joint and the hinges of the exported model of the run's world
(:func:`~flapnav.sim.model.build_mjcf`, nominal robot) and runs MuJoCo's kinematics. The
replay never steps physics, so it is exact at the logged samples whatever the flight was.

Drawn into the scene as user geoms: the true trajectory of the last seconds (blue line),
the terrain samples of ``map.json`` (green dots, each shown once the robot's estimated path
has passed over it) and the sensed wing-strike points (red spheres, from the time of their
collision event). The camera follows the robot (smoothed).

Rendering is offscreen through :class:`mujoco.Renderer` with a headless OpenGL backend:
``MUJOCO_GL`` if set (``egl`` or ``osmesa``), else EGL, else OSMesa — MuJoCo fixes its GL
backend when first imported, which flapnav does long before a video is made, so the
backend is chosen here and handed to the renderer. With Mesa both run on the CPU (no GPU
or display needed); ``scripts/setup-render.sh`` installs the system libraries. MP4 files
are written with imageio and imageio-ffmpeg (the optional extra ``flapnav[video]``).
"""

from __future__ import annotations

import functools
import importlib
import itertools
import math
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from flapnav.logs import read_log
from flapnav.params import RobotParams
from flapnav.sim.model import ModelIndex, build_mjcf
from flapnav.world import World, load_world

HEADLESS_BACKENDS = ("egl", "osmesa")
TRAIL_S = 4.0  # seconds of trajectory drawn behind the robot
TRAIL_POINTS_PER_S = 20
TERRAIN_REVEAL_RADIUS_M = 0.02
CAMERA_DISTANCE_M = 0.6
CAMERA_AZIMUTH_DEG = -20.0  # MuJoCo's: 0 looks along +x; from behind, a little to the left
CAMERA_ELEVATION_DEG = -65.0  # steep, to see down between corridor walls
CAMERA_SMOOTHING_S = 0.1  # time constant of the camera's look-at point
STRIKE_RGBA = np.array([0.9, 0.1, 0.1, 1.0], dtype=np.float32)
TERRAIN_RGBA = np.array([0.1, 0.7, 0.2, 1.0], dtype=np.float32)
TRAIL_RGBA = np.array([0.15, 0.35, 0.9, 0.9], dtype=np.float32)
POSE_COLUMNS = (
    "t_s",
    "x_m",
    "y_m",
    "z_m",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "stroke_left_rad",
    "stroke_right_rad",
    "pitch_left_rad",
    "pitch_right_rad",
)


class RenderUnavailableError(RuntimeError):
    """No headless OpenGL backend works here (see scripts/setup-render.sh)."""


@dataclass(frozen=True)
class VideoResult:
    """A written video: its file, frame count and the time spent rendering."""

    path: Path
    frames: int
    fps: float
    width: int
    height: int
    backend: str
    render_s: float  # scene update + offscreen render, all frames
    total_s: float  # including reading the log and encoding

    @property
    def render_ms_per_frame(self) -> float:
        return 1e3 * self.render_s / self.frames if self.frames else math.nan


@functools.cache
def _gl_context_class() -> tuple[str, type]:
    """The first headless GL backend that makes a context here, and its context class."""
    requested = os.environ.get("MUJOCO_GL", "").lower().strip()
    candidates = ([requested] if requested in ("egl", "osmesa", "glfw") else []) + [
        b for b in HEADLESS_BACKENDS if b != requested
    ]
    errors = []
    for name in candidates:
        try:
            cls = importlib.import_module(f"mujoco.{name}").GLContext
            context = cls(16, 16)
            context.make_current()
            context.free()
        except Exception as err:
            errors.append(f"{name}: {type(err).__name__}: {err}")
            continue
        return name, cls
    raise RenderUnavailableError(
        "no headless OpenGL backend works (" + "; ".join(errors) + "); install the system "
        "libraries with scripts/setup-render.sh, or set MUJOCO_GL=egl or osmesa"
    )


def gl_backend() -> str:
    """The name of the headless backend in use (``"egl"`` or ``"osmesa"``); raises
    :class:`RenderUnavailableError` when none works."""
    return _gl_context_class()[0]


def offscreen_renderer(
    model: mujoco.MjModel, width: int, height: int, samples: int = 0
) -> mujoco.Renderer:
    """A :class:`mujoco.Renderer` on the headless backend, its framebuffer made large enough.

    ``samples``: multisample anti-aliasing of the offscreen buffer (0: none; software GL
    pays about 2x the render time for 4).
    """
    from mujoco.rendering.classic import gl_context

    _, cls = _gl_context_class()
    visual = model.vis.global_
    visual.offwidth = max(int(visual.offwidth), width)
    visual.offheight = max(int(visual.offheight), height)
    model.vis.quality.offsamples = samples
    previous = getattr(gl_context, "GLContext", None)
    gl_context.GLContext = cls
    try:
        return mujoco.Renderer(model, height=height, width=width)
    finally:
        gl_context.GLContext = previous


def follow_camera(
    look_at_m: np.ndarray, camera: mujoco.MjvCamera | None = None
) -> mujoco.MjvCamera:
    """A free camera looking at ``look_at_m`` from behind, above (``CAMERA_*``)."""
    if camera is None:
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        camera.distance = CAMERA_DISTANCE_M
        camera.azimuth = CAMERA_AZIMUTH_DEG
        camera.elevation = CAMERA_ELEVATION_DEG
    camera.lookat[:] = look_at_m
    return camera


def fast_scene(scene: mujoco.MjvScene) -> None:
    """Switch off shadows and reflections (a third of the render time on software GL)."""
    scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
    scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0


def euler_to_quat_wxyz(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """Unit quaternion of R = Rz(yaw)·Ry(pitch)·Rx(roll) (the log's Euler convention)."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def set_pose(model: mujoco.MjModel, data: mujoco.MjData, index: ModelIndex, row: Any) -> None:
    """Write one log row's truth pose into ``data.qpos`` and update the kinematics.

    ``row`` maps the :data:`POSE_COLUMNS` to values. Only kinematics is computed
    (``mj_kinematics``): all that drawing needs, and no force callbacks run.
    """
    free = model.jnt_qposadr[model.body_jntadr[index.torso_body]]
    data.qpos[free : free + 3] = (row["x_m"], row["y_m"], row["z_m"])
    data.qpos[free + 3 : free + 7] = euler_to_quat_wxyz(
        row["roll_rad"], row["pitch_rad"], row["yaw_rad"]
    )
    for side, name in enumerate(("left", "right")):
        data.qpos[index.stroke_qpos[side]] = row[f"stroke_{name}_rad"]
        data.qpos[index.pitch_qpos[side]] = row[f"pitch_{name}_rad"]
    mujoco.mj_kinematics(model, data)
    mujoco.mj_camlight(model, data)


def _add_sphere(scene: mujoco.MjvScene, position_m, radius_m: float, rgba: np.ndarray) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    mujoco.mjv_initGeom(
        scene.geoms[scene.ngeom],
        mujoco.mjtGeom.mjGEOM_SPHERE,
        np.array([radius_m, 0.0, 0.0]),
        np.asarray(position_m, dtype=float),
        np.eye(3).ravel(),
        rgba,
    )
    scene.ngeom += 1


def _add_segment(scene: mujoco.MjvScene, a_m, b_m, width_px: float, rgba: np.ndarray) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba
    )
    mujoco.mjv_connector(
        geom,
        mujoco.mjtGeom.mjGEOM_LINE,
        width_px,
        np.asarray(a_m, dtype=float),
        np.asarray(b_m, dtype=float),
    )
    scene.ngeom += 1


def _reveal_times_s(
    samples_m: np.ndarray, t_s: np.ndarray, path_xy_m: np.ndarray, radius_m: float
) -> np.ndarray:
    """When the path first passes within ``radius_m`` (horizontally) of each sample."""
    from scipy.spatial import cKDTree

    reveal = np.full(len(samples_m), t_s[-1] if len(t_s) else 0.0)
    finite = np.all(np.isfinite(path_xy_m), axis=1)
    if not len(samples_m) or not finite.any():
        return reveal
    tree = cKDTree(path_xy_m[finite])
    times = t_s[finite]
    for k, hits in enumerate(tree.query_ball_point(samples_m[:, :2], radius_m)):
        if hits:
            reveal[k] = times[min(hits)]
    return reveal


@dataclass(frozen=True)
class _Markers:
    strikes_m: np.ndarray  # (n, 3)
    strike_t_s: np.ndarray
    terrain_m: np.ndarray  # (m, 3)
    terrain_t_s: np.ndarray


def _markers(flight_map: dict | None, log: dict[str, np.ndarray]) -> _Markers:
    flight_map = flight_map or {}
    obstacles = flight_map.get("obstacles") or []
    strikes = np.array([[o["x"], o["y"], o["z"]] for o in obstacles], dtype=float).reshape(-1, 3)
    strike_t = np.array([o["t"] for o in obstacles], dtype=float)
    terrain = np.array(flight_map.get("terrain") or [], dtype=float).reshape(-1, 3)
    t = log["t_s"]
    if "est_x_m" in log and "est_y_m" in log:
        path = np.column_stack((log["est_x_m"], log["est_y_m"]))[::10]
    else:
        path = np.column_stack((log["x_m"], log["y_m"]))[::10]
    terrain_t = _reveal_times_s(terrain, t[::10], path, TERRAIN_REVEAL_RADIUS_M)
    return _Markers(strikes, strike_t, terrain, terrain_t)


MIN_SIZE_PX = 16  # the smallest frame side the encoder takes


def _even(value: int) -> int:
    return max(MIN_SIZE_PX, int(value) // 2 * 2)


def render_video(
    run_dir: str | Path | None = None,
    out_mp4: str | Path | None = None,
    fps: float = 30.0,
    width: int = 640,
    height: int = 480,
    *,
    log: str | Path | dict[str, np.ndarray] | None = None,
    world: str | Path | World | None = None,
    flight_map: str | Path | dict | None = None,
    params: RobotParams | None = None,
    snapshot_times_s: tuple[float, ...] = (),
    progress: bool = False,
) -> VideoResult:
    """Render a flight's replay to ``out_mp4`` (default ``RUN_DIR/flight.mp4``).

    Args:
        run_dir: a run folder (log.parquet, world.toml, map.json); or give ``log`` and
            ``world`` (and optionally ``flight_map``) instead.
        out_mp4: the MP4 file to write (replaced atomically).
        fps: frames per second of flight time (the video plays in real time).
        width, height: pixels (rounded down to even numbers for the H.264 encoder).
        params: the robot whose geometry is drawn (default: nominal).
        snapshot_times_s: flight times whose frames are also saved as PNG next to the video
            (``<stem>-<t>s.png``).
        progress: show a progress bar on stderr.
    """
    import imageio.v2 as imageio

    start = time.perf_counter()
    if run_dir is not None:
        run = Path(run_dir)
        log = run / "log.parquet" if log is None else log
        world = run / "world.toml" if world is None else world
        if flight_map is None and (run / "map.json").exists():
            flight_map = run / "map.json"
        out_mp4 = run / "flight.mp4" if out_mp4 is None else out_mp4
    if log is None or world is None or out_mp4 is None:
        raise ValueError("render_video needs a run folder, or a log, a world and out_mp4")
    world = world if isinstance(world, World) else load_world(Path(world))
    columns = (*POSE_COLUMNS, "est_x_m", "est_y_m")
    if not isinstance(log, dict):
        available = _log_columns(Path(log))
        log = read_log(Path(log), [c for c in columns if c in available])
    missing = [c for c in POSE_COLUMNS if c not in log]
    if missing:
        raise ValueError(f"the log lacks the truth columns {', '.join(missing)}")
    if isinstance(flight_map, (str, Path)):
        import json

        flight_map = json.loads(Path(flight_map).read_text(encoding="utf-8"))
    markers = _markers(flight_map, log)
    width, height = _even(width), _even(height)
    model = mujoco.MjModel.from_xml_string(build_mjcf(params or RobotParams(), world))
    data = mujoco.MjData(model)
    index = ModelIndex.of(model)
    renderer = offscreen_renderer(model, width, height)
    backend = gl_backend()
    t_log = log["t_s"]
    position = np.column_stack((log["x_m"], log["y_m"], log["z_m"]))
    n_frames = max(1, math.floor((t_log[-1] - t_log[0]) * fps) + 1) if len(t_log) else 0
    out = Path(out_mp4)
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.with_name(out.stem + ".partial" + out.suffix)
    snapshots = sorted(snapshot_times_s)
    render_s = 0.0
    camera = None
    look_at = position[0].copy() if len(t_log) else np.zeros(3)
    alpha = 1.0 - math.exp(-1.0 / (fps * CAMERA_SMOOTHING_S))
    log_dt_s = float(np.median(np.diff(t_log))) if len(t_log) > 1 else 1.0
    trail_step = max(1, round(1.0 / (TRAIL_POINTS_PER_S * log_dt_s)))
    trail_rows = int(TRAIL_S * TRAIL_POINTS_PER_S)
    writer = imageio.get_writer(
        str(partial), format="FFMPEG", mode="I", fps=fps, codec="libx264", macro_block_size=2
    )
    from rich.progress import Progress

    try:
        with Progress(disable=not progress, transient=True) as bar:
            tick = bar.add_task("rendering", total=n_frames)
            for k in range(n_frames):
                t = t_log[0] + k / fps
                i = min(int(np.searchsorted(t_log, t)), len(t_log) - 1)
                row = {c: log[c][i] for c in POSE_COLUMNS}
                set_pose(model, data, index, row)
                if np.all(np.isfinite(position[i])):
                    look_at += alpha * (position[i] - look_at)
                frame_start = time.perf_counter()
                camera = follow_camera(look_at, camera)
                renderer.update_scene(data, camera)
                scene = renderer.scene
                fast_scene(scene)
                trail = position[max(0, i - trail_rows * trail_step) : i + 1 : trail_step]
                for a, b in itertools.pairwise(trail):
                    _add_segment(scene, a, b, 3.0, TRAIL_RGBA)
                for p in markers.terrain_m[markers.terrain_t_s <= t]:
                    _add_sphere(scene, p, 0.003, TERRAIN_RGBA)
                for p in markers.strikes_m[markers.strike_t_s <= t]:
                    _add_sphere(scene, p, 0.006, STRIKE_RGBA)
                pixels = renderer.render()
                render_s += time.perf_counter() - frame_start
                writer.append_data(pixels)
                while snapshots and snapshots[0] <= t + 0.5 / fps:
                    imageio.imwrite(
                        out.with_name(f"{out.stem}-{snapshots.pop(0):.1f}s.png"), pixels
                    )
                bar.advance(tick)
    finally:
        writer.close()
        renderer.close()
    partial.replace(out)
    return VideoResult(
        out, n_frames, fps, width, height, backend, render_s, time.perf_counter() - start
    )


def _log_columns(path: Path) -> set[str]:
    import pyarrow.parquet as pq

    return set(pq.read_schema(path).names)

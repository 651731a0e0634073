"""Flight replays: the logged truth pose put back into the model, and a tiny MP4."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from flapnav.experiments.flight import FlightOptions, fly
from flapnav.experiments.video import (
    POSE_COLUMNS,
    RenderUnavailableError,
    euler_to_quat_wxyz,
    gl_backend,
    render_video,
    set_pose,
)
from flapnav.logs import read_log
from flapnav.params import RobotParams
from flapnav.sim.kernel import _euler
from flapnav.sim.model import ModelIndex, build_mjcf
from flapnav.world import load_world


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 1.5 s hover flight (rest, then the take-off starts), no figures."""
    out = tmp_path_factory.mktemp("run")
    fly(
        load_world("hover"),
        out,
        FlightOptions(seed=2, hover_s=1.0, time_limit_s=1.5, figures=False),
    )
    return out


def _backend_or_skip() -> str:
    pytest.importorskip("imageio", reason="the video extra is not installed")
    pytest.importorskip("imageio_ffmpeg", reason="the video extra is not installed")
    try:
        return gl_backend()
    except RenderUnavailableError as err:
        pytest.skip(f"no headless OpenGL backend: {err}")


def test_euler_round_trip() -> None:
    rng = np.random.default_rng(0)
    for roll, pitch, yaw in rng.uniform(-1.4, 1.4, size=(20, 3)):
        q = euler_to_quat_wxyz(roll, pitch, yaw)
        assert np.linalg.norm(q) == pytest.approx(1.0)
        np.testing.assert_allclose(_euler(*q), (roll, pitch, yaw), atol=1e-12)


def test_replayed_pose_matches_the_logged_truth(run_dir: Path) -> None:
    log = read_log(run_dir / "log.parquet", POSE_COLUMNS)
    model = mujoco.MjModel.from_xml_string(build_mjcf(RobotParams(), load_world("hover")))
    data = mujoco.MjData(model)
    index = ModelIndex.of(model)
    for i in (0, len(log["t_s"]) // 2, len(log["t_s"]) - 1):
        row = {c: log[c][i] for c in POSE_COLUMNS}
        set_pose(model, data, index, row)
        torso = index.torso_body
        np.testing.assert_allclose(data.xpos[torso], [row["x_m"], row["y_m"], row["z_m"]])
        euler = [row["roll_rad"], row["pitch_rad"], row["yaw_rad"]]
        np.testing.assert_allclose(_euler(*data.xquat[torso]), euler, atol=1e-9)
        assert data.qpos[index.stroke_qpos[0]] == row["stroke_left_rad"]
        assert data.qpos[index.pitch_qpos[1]] == row["pitch_right_rad"]


def test_a_tiny_video_renders(run_dir: Path, tmp_path: Path) -> None:
    _backend_or_skip()
    import imageio.v2 as imageio

    # the strike marker 2 cm ahead of the robot at the snapshot, at its height (the camera
    # follows the robot)
    log = read_log(run_dir / "log.parquet", ["t_s", "x_m", "y_m", "z_m"])
    k = int(np.searchsorted(log["t_s"], 1.0))
    x, y, z = (float(log[c][k]) for c in ("x_m", "y_m", "z_m"))
    strike = {"t": 0.1, "x": x + 0.02, "y": y, "z": z, "direction": "front"}
    flight_map = {"terrain": [[0.0, 0.0, 0.0]], "obstacles": [strike]}
    out = tmp_path / "tiny.mp4"
    result = render_video(
        run_dir, out, fps=10, width=96, height=72, flight_map=flight_map, snapshot_times_s=(1.0,)
    )
    assert result.path == out and out.stat().st_size > 0
    assert result.frames == 15  # 1.5 s at 10 frames per second
    assert result.render_ms_per_frame > 0
    reader = imageio.get_reader(str(out))
    try:
        frames = [frame for frame in reader]
    finally:
        reader.close()
    assert len(frames) == result.frames
    assert frames[0].shape == (72, 96, 3)
    snapshot = imageio.imread(tmp_path / "tiny-1.0s.png")
    assert snapshot.shape == (72, 96, 3)
    assert snapshot.std() > 5.0  # a scene, not a blank frame
    red = (snapshot[..., 0] > 150) & (snapshot[..., 1] < 80) & (snapshot[..., 2] < 80)
    assert red.any()  # the strike marker is drawn


def test_a_run_folder_is_needed(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="run folder"):
        render_video(None, tmp_path / "x.mp4")


def test_fly_with_video_leaves_the_mp4_in_the_run_folder(tmp_path: Path) -> None:
    _backend_or_skip()
    from flapnav.cli import main

    out = tmp_path / "run"
    assert (
        main(["fly", "hover", "--duration", "0.3", "--no-sensing", "--video", "--out", str(out)])
        == 0
    )
    assert (out / "flight.mp4").stat().st_size > 1000
    assert (out / "metrics.json").is_file()

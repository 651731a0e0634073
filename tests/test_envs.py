"""The Gymnasium environments: API conformance, reproducibility, termination."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import flapnav
from flapnav.envs import (
    ACTION_HIGH,
    ACTION_LOW,
    CorridorEnv,
    HoverEnv,
    action_to_kinematics,
    kinematics_to_action,
)
from flapnav.flight.waveform import WingKinematics


def _rollout(env: gymnasium.Env, seed: int, steps: int) -> tuple[np.ndarray, list[float]]:
    obs, _ = env.reset(seed=seed)
    actions = np.random.default_rng(seed).uniform(-1.0, 1.0, size=(steps, 4)).astype(np.float32)
    observations, rewards = [obs], []
    for action in actions:
        obs, reward, terminated, truncated, _ = env.step(action)
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            break
    return np.array(observations), rewards


def test_registered_on_import() -> None:
    for env_id in flapnav.GYM_ENVS:
        assert env_id in gymnasium.registry
    env = gymnasium.make("flapnav/Corridor-v0")
    try:
        assert isinstance(env.unwrapped, CorridorEnv)
    finally:
        env.close()


def test_env_checker_passes() -> None:
    env = HoverEnv()
    try:
        check_env(env, skip_render_check=True)
    finally:
        env.close()


def test_random_policy_rollout_stays_in_the_spaces() -> None:
    env = gymnasium.make("flapnav/Hover-v0")
    env.action_space.seed(1)
    try:
        obs, info = env.reset(seed=1)
        assert obs.shape == (15,) and obs.dtype == np.float32
        assert env.observation_space.contains(obs)
        assert info["t_s"] == 0.0
        for _ in range(100):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert env.observation_space.contains(obs)
            assert math.isfinite(reward)
            if terminated or truncated:
                break
        assert info["t_s"] > 0.0
    finally:
        env.close()


def test_reset_with_a_seed_replays_exactly() -> None:
    a, b = HoverEnv(randomize=True), HoverEnv(randomize=True)
    try:
        obs_a, rewards_a = _rollout(a, seed=7, steps=60)
        obs_b, rewards_b = _rollout(b, seed=7, steps=60)
        np.testing.assert_array_equal(obs_a, obs_b)
        assert rewards_a == rewards_b
        again, _ = a.reset(seed=7)
        np.testing.assert_array_equal(again, obs_a[0])
        other, _ = a.reset(seed=8)
        assert not np.array_equal(other, obs_a[0])  # sensor noise and biases differ
    finally:
        a.close()
        b.close()


def test_first_observation_is_the_estimate_at_rest() -> None:
    env = HoverEnv()
    try:
        obs, _ = env.reset(seed=0)
        # resting on the gear below the hover point, level, still
        assert abs(obs[0]) < 1e-3 and abs(obs[1]) < 1e-3
        assert -0.05 < obs[2] < -0.01
        assert np.abs(obs[3:6]).max() < 0.05
        assert obs[6] == pytest.approx(1.0, abs=1e-3)
        assert 0.0 < obs[13] < 0.2 and 0.0 < obs[14] < 0.2  # quiescent bus currents, A
    finally:
        env.close()


def test_action_scaling_covers_the_waveform_ranges() -> None:
    low, high = action_to_kinematics(-np.ones(4)), action_to_kinematics(np.ones(4) * 5.0)
    assert (low.amplitude_v, low.differential_v, low.bias_v, low.split) == tuple(ACTION_LOW)
    assert (high.amplitude_v, high.differential_v, high.bias_v, high.split) == tuple(ACTION_HIGH)
    kinematics = WingKinematics(12.0, 0.5, -1.0, 0.05)
    back = action_to_kinematics(kinematics_to_action(kinematics))
    assert back.amplitude_v == pytest.approx(12.0, abs=1e-5)
    assert back.split == pytest.approx(0.05, abs=1e-6)


def test_open_loop_flapping_tips_over_and_terminates() -> None:
    env = HoverEnv()
    try:
        env.reset(seed=0)
        action = kinematics_to_action(WingKinematics(12.0))
        for _ in range(1000):
            _, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
        assert terminated and not truncated
        assert info["tilted"] or info["out_of_box"] or info["crashed"]
    finally:
        env.close()


def test_time_limit_truncates_and_close_releases_the_plant() -> None:
    env = HoverEnv(time_limit_s=0.01)
    env.reset(seed=0)
    action = kinematics_to_action(WingKinematics(0.0))
    results = [env.step(action) for _ in range(5)]
    assert [r[3] for r in results] == [False] * 4 + [True]
    assert not any(r[2] for r in results)
    env.close()
    assert env.plant is None
    env.close()  # idempotent


def test_corridor_target_follows_the_route() -> None:
    env = CorridorEnv()
    try:
        start = env.target_m(0.0)
        assert tuple(start[:2]) == (0.0, 0.0)
        speed = env.world.mission.cruise_speed_m_s
        np.testing.assert_allclose(env.target_m(env.hold_s + 3.0)[:2], (3.0 * speed, 0.0))
        np.testing.assert_allclose(env.target_m(1e3)[:2], env.world.mission.goal_m)
        assert env.time_limit_s > env.hold_s + 1.2 / speed
    finally:
        env.close()


def test_rgb_array_rendering() -> None:
    from flapnav.experiments.video import RenderUnavailableError, gl_backend

    try:
        gl_backend()
    except RenderUnavailableError as err:
        pytest.skip(f"no headless OpenGL backend: {err}")
    env = HoverEnv(render_mode="rgb_array", render_width=64, render_height=48)
    try:
        assert env.render() is None  # nothing to draw before reset
        env.reset(seed=0)
        frame = env.render()
        assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8
        assert frame.std() > 5.0
    finally:
        env.close()

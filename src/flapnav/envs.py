"""Gymnasium environments: the simulated robot flown directly by a learning policy.

``flapnav/Hover-v0`` (:class:`HoverEnv`) and ``flapnav/Corridor-v0`` (:class:`CorridorEnv`),
both :class:`FlapnavEnv`, registered on ``import flapnav``. Observations come only from the
robot's sensors through the project's estimator; the reward and the termination use the
truth, for training only. docs/extending.md (A learning controller) gives the observation,
action, reward and termination, with an example.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from flapnav.flight.config import FlightParams
from flapnav.flight.estimator import Estimator
from flapnav.flight.filters import wingbeat_rejection
from flapnav.flight.waveform import (
    AMPLITUDE_RANGE_V,
    BIAS_RANGE_V,
    DIFFERENTIAL_RANGE_V,
    SPLIT_RANGE,
    WingKinematics,
    wing_voltages,
)
from flapnav.frames import MotorCommand, SensorFrame
from flapnav.params import RobotParams
from flapnav.sim.kernel import COL
from flapnav.sim.plant import Plant
from flapnav.sim.randomize import randomize as randomize_params
from flapnav.sim.runner import Runner
from flapnav.world import World, load_world, surface_height_below

ACTION_LOW = np.array(
    [AMPLITUDE_RANGE_V[0], DIFFERENTIAL_RANGE_V[0], BIAS_RANGE_V[0], SPLIT_RANGE[0]]
)
ACTION_HIGH = np.array(
    [AMPLITUDE_RANGE_V[1], DIFFERENTIAL_RANGE_V[1], BIAS_RANGE_V[1], SPLIT_RANGE[1]]
)
# generous bounds of each observation (values beyond are clipped): m, m/s, 1, rad/s, A
OBSERVATION_BOUND = np.array(
    [5.0] * 3 + [50.0] * 3 + [1.0] * 4 + [200.0] * 3 + [2.0] * 2, dtype=np.float32
)
OBSERVATION_SIZE = len(OBSERVATION_BOUND)
TICKS_PER_ACTION = 4  # 2 ms control period at the 2 kHz onboard rate
_TRUTH_POSITION = slice(COL["x_m"], COL["z_m"] + 1)


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the training reward (module docstring); tilt is the angle between the
    body's thrust axis and the vertical, and the action rate is in normalised units."""

    alive: float = 1.0
    position_per_m: float = 10.0
    attitude_per_rad: float = 1.0
    action_rate: float = 0.1


def action_to_kinematics(action: np.ndarray) -> WingKinematics:
    """(V_s, δV, V_b, σ) from a normalised action in [−1, 1]⁴ (clipped)."""
    a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
    values = ACTION_LOW + 0.5 * (a + 1.0) * (ACTION_HIGH - ACTION_LOW)
    return WingKinematics(*(float(v) for v in values))


def kinematics_to_action(kinematics: WingKinematics) -> np.ndarray:
    """The normalised action of wing kinematics (the inverse of :func:`action_to_kinematics`)."""
    values = np.array(
        [kinematics.amplitude_v, kinematics.differential_v, kinematics.bias_v, kinematics.split]
    )
    return (2.0 * (values - ACTION_LOW) / (ACTION_HIGH - ACTION_LOW) - 1.0).astype(np.float32)


def _tilt_rad(roll_rad: float, pitch_rad: float) -> float:
    """Angle between the body z axis and the world vertical, for ZYX Euler angles."""
    return math.acos(min(1.0, max(-1.0, math.cos(roll_rad) * math.cos(pitch_rad))))


class FlapnavEnv(gym.Env[np.ndarray, np.ndarray]):
    """The robot in ``world``, flown by the agent's wing kinematics (module docstring).

    Args:
        world: a built-in world name, a world TOML path, or a World.
        follow_route: the target moves along the world's route after ``hold_s`` (else it
            stays over the start).
        time_limit_s: episode length before truncation (default: 5 s, or the route's
            duration + 3 s when following the route).
        hold_s: with ``follow_route``, seconds the target holds over the start first.
        randomize: draw the robot's parameters per episode (:mod:`flapnav.sim.randomize`).
        params: the simulated robot (nominal unless randomised around).
        flight_params: the flight software's estimator, rates and nominal model.
        box_half_width_m: the termination box around the target.
        max_tilt_deg: the termination tilt.
        reward_weights: see :class:`RewardWeights`.
        render_mode: None or ``"rgb_array"`` (offscreen, camera following the robot).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        world: str | Path | World = "hover",
        *,
        follow_route: bool = False,
        time_limit_s: float | None = None,
        hold_s: float = 1.0,
        randomize: bool = False,
        params: RobotParams | None = None,
        flight_params: FlightParams | None = None,
        box_half_width_m: float = 0.5,
        max_tilt_deg: float = 60.0,
        reward_weights: RewardWeights | None = None,
        render_mode: str | None = None,
        render_width: int = 480,
        render_height: int = 360,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', not {render_mode!r}")
        self.world = world if isinstance(world, World) else load_world(world)
        self.nominal_params = params or RobotParams()
        self.flight_params = flight_params or FlightParams()
        self.randomize = randomize
        self.follow_route = follow_route
        self.hold_s = hold_s
        self.box_half_width_m = box_half_width_m
        self.max_tilt_rad = math.radians(max_tilt_deg)
        self.weights = reward_weights or RewardWeights()
        self.render_mode = render_mode
        self._render_size = (render_width, render_height)
        mission = self.world.mission
        self._route = np.array(mission.route_m(), dtype=float)
        self._legs_m = np.linalg.norm(np.diff(self._route, axis=0), axis=1)
        self._speed_m_s = mission.cruise_speed_m_s
        route_s = float(self._legs_m.sum()) / self._speed_m_s
        if time_limit_s is None:
            time_limit_s = hold_s + route_s + 3.0 if follow_route else 5.0
        self.time_limit_s = time_limit_s
        design = self.nominal_params
        clearance_m = mission.clearance_chords * design.wing.mean_chord_m
        ground_m = surface_height_below(self.world, *mission.start_m)
        ground_m = ground_m if math.isfinite(ground_m) else 0.0
        self.target_z_m = ground_m + clearance_m - design.joints.stroke_plane_height_m
        rates = self.flight_params.rates
        self._tick_dt_s = 1.0 / rates.onboard_hz
        self._flap_hz = self.flight_params.model.flap_frequency_hz
        self._wingbeat_ticks = max(1, round(rates.onboard_hz / self._flap_hz))
        self.observation_space = spaces.Box(-OBSERVATION_BOUND, OBSERVATION_BOUND, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(4,), dtype=np.float32)
        self.plant: Plant | None = None
        self.estimator: Estimator | None = None
        self._runner: Runner | None = None
        self._kinematics = WingKinematics(0.0)  # the last action's
        self._renderer = None
        self._camera = None
        self._t0_s = 0.0

    # --- the target ---------------------------------------------------------------------
    def target_m(self, t_s: float) -> np.ndarray:
        """The target position (world frame, m) ``t_s`` seconds into the episode."""
        start = self._route[0]
        if not self.follow_route or t_s <= self.hold_s or self._legs_m.sum() <= 0.0:
            return np.array([start[0], start[1], self.target_z_m])
        distance = (t_s - self.hold_s) * self._speed_m_s
        for k, leg in enumerate(self._legs_m):
            if distance <= leg or k == len(self._legs_m) - 1:
                fraction = min(distance / leg, 1.0) if leg > 0 else 1.0
                xy = self._route[k] + fraction * (self._route[k + 1] - self._route[k])
                return np.array([xy[0], xy[1], self.target_z_m])
            distance -= leg
        return np.array([*self._route[-1], self.target_z_m])

    # --- gymnasium API --------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._close_plant()
        rng = self.np_random
        params = (
            randomize_params(self.nominal_params, rng) if self.randomize else self.nominal_params
        )
        self.plant = Plant(self.world, params, rng=rng)
        fp = self.flight_params
        self.estimator = Estimator(fp.estimator, gravity=fp.model.gravity_m_s2)
        self._gyro_filter = wingbeat_rejection(
            self._flap_hz, fp.rates.onboard_hz / 2, 3, fp.rates.rate_filter_hz
        )
        self._omega_body = np.zeros(3)
        self._currents = np.zeros((self._wingbeat_ticks, 2))
        self._current_head = 0
        self._last_t_s = 0.0
        self._previous_action = kinematics_to_action(WingKinematics(0.0)).astype(float)
        self._t0_s = 0.0
        rest: list[tuple[np.ndarray, np.ndarray]] = []
        off = MotorCommand(0.0, 0.0)

        def at_rest(frame: SensorFrame) -> bool:
            """Sense the motionless robot; True once the rest calibration's time is up."""
            self._sense(frame)
            if frame.gyro_rad_s is not None and self.estimator.ready:
                rest.append((frame.gyro_rad_s, frame.accel_m_s2))
            return frame.t_s >= fp.estimator.rest_calibration_s - 1e-9 and bool(rest)

        Runner(self.plant, lambda frame: off).run(off, after=at_rest)
        self._runner = Runner(self.plant, self._drive)
        gyro = np.mean([g for g, _ in rest], axis=0)
        accel = np.mean([a for _, a in rest], axis=0)
        self.estimator.calibrate_at_rest(gyro, accel)
        self._t0_s = self.plant.t_s
        return self._observation(), self._info(False, False, False, False)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.plant is None:
            raise RuntimeError("call reset() before step()")
        plant = self.plant
        a = np.asarray(action, dtype=float)
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
            raise ValueError(
                f"action must be {self.action_space.shape[0]} finite numbers in [-1, 1], "
                f"not {action!r}"
            )
        a = np.clip(a, -1.0, 1.0)
        self._kinematics = action_to_kinematics(a)
        first = self._command_after(self._last_t_s)
        self._runner.run(first, TICKS_PER_ACTION, after=self._after_tick)
        t_s = plant.t_s - self._t0_s
        row = plant.row
        error_m = row[_TRUTH_POSITION] - self.target_m(t_s)
        tilt = _tilt_rad(row[COL["roll_rad"]], row[COL["pitch_rad"]])
        crashed = bool(plant.contacts.torso)
        diverged = bool(plant.diverged or not np.all(np.isfinite(error_m)))
        tilted = not diverged and tilt > self.max_tilt_rad
        out_of_box = not diverged and bool(np.any(np.abs(error_m) > self.box_half_width_m))
        terminated = crashed or diverged or tilted or out_of_box
        truncated = not terminated and t_s >= self.time_limit_s - 1e-9
        w = self.weights
        distance = float(np.linalg.norm(error_m)) if not diverged else self.box_half_width_m
        reward = (
            w.alive
            - w.position_per_m * distance
            - w.attitude_per_rad * (tilt if math.isfinite(tilt) else math.pi)
            - w.action_rate * float(np.sum((a - self._previous_action) ** 2))
        )
        self._previous_action = a
        info = self._info(crashed, diverged, tilted, out_of_box)
        info["position_error_m"] = distance
        info["tilt_rad"] = tilt
        return self._observation(), float(reward), terminated, truncated, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array" or self.plant is None:
            return None
        from flapnav.experiments.video import (
            fast_scene,
            follow_camera,
            offscreen_renderer,
        )

        width, height = self._render_size
        if self._renderer is None:
            self._renderer = offscreen_renderer(self.plant.model, width, height)
        self._camera = follow_camera(self.plant.row[_TRUTH_POSITION], self._camera)
        self._renderer.update_scene(self.plant.data, self._camera)
        fast_scene(self._renderer.scene)
        return self._renderer.render()

    def close(self) -> None:
        """Release the plant (its MuJoCo callback slot) and the renderer."""
        self._close_plant()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --- internals ------------------------------------------------------------------------
    def _close_plant(self) -> None:
        if self.plant is not None:
            self.plant.close()
            self.plant = None
            self._runner = None
            if self._renderer is not None:
                self._renderer.close()
                self._renderer = None

    def _command_after(self, t_s: float) -> MotorCommand:
        """The agent's wing kinematics for the tick after the frame of time ``t_s``."""
        left, right = wing_voltages(
            t_s + self._tick_dt_s, self._flap_hz, self._kinematics, clip=False
        )
        return MotorCommand(left, right)

    def _drive(self, frame: SensorFrame) -> MotorCommand:
        """The runner's controller: the agent's kinematics held on."""
        return self._command_after(frame.t_s)

    def _after_tick(self, frame: SensorFrame) -> bool:
        """Sense the frame; True once the plant diverged or the torso touched the world."""
        self._sense(frame)
        plant = self.plant
        return plant.diverged or plant.contacts.torso

    def _sense(self, frame: SensorFrame) -> None:
        """What the flight software does with a frame: estimator, gyro filter, currents."""
        est = self.estimator
        imu, _ = est.on_frame(frame)
        if imu:
            self._omega_body = self._gyro_filter.step(frame.gyro_rad_s - est.x[10:13])
        self._currents[self._current_head] = (frame.current_left_a, frame.current_right_a)
        self._current_head = (self._current_head + 1) % self._wingbeat_ticks
        self._last_t_s = frame.t_s

    def _observation(self) -> np.ndarray:
        x = self.estimator.x
        t_s = self.plant.t_s - self._t0_s
        obs = np.concatenate(
            (
                x[0:3] - self.target_m(t_s),
                x[3:6],
                x[6:10],
                self._omega_body,
                self._currents.mean(axis=0),
            )
        )
        obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0).astype(np.float32)
        return np.clip(obs, -OBSERVATION_BOUND, OBSERVATION_BOUND)

    def _info(self, crashed: bool, diverged: bool, tilted: bool, out_of_box: bool) -> dict:
        plant = self.plant
        return {
            "t_s": plant.t_s - self._t0_s,
            "crashed": crashed,
            "diverged": diverged,
            "tilted": tilted,
            "out_of_box": out_of_box,
        }


class HoverEnv(FlapnavEnv):
    """``flapnav/Hover-v0``: take off and hold the mission clearance over the start."""

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault("world", "hover")
        super().__init__(**kwargs)


class CorridorEnv(FlapnavEnv):
    """``flapnav/Corridor-v0``: follow the corridor's route (target moving at cruise speed)."""

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault("world", "corridor")
        kwargs.setdefault("follow_route", True)
        super().__init__(**kwargs)

"""The plant: the simulated robot in its world, stepped at the onboard rate.

``Plant.step(command) -> SensorFrame`` holds the commanded drive voltages for one onboard
tick (2 kHz), advances the physics (10 kHz MuJoCo steps, wing aerodynamics computed inside
each step by the compiled callback), and returns what the robot's own sensors saw. Truth
(pose, velocities, wing states, contacts) is available separately through ``truth()`` and
``truth_row()`` for logs and scoring only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from flapnav.frames import MotorCommand, SensorFrame
from flapnav.params import RobotParams
from flapnav.sim.aero import AeroCallback
from flapnav.sim.model import ExtraBox, ModelIndex, StandMount, build_mjcf
from flapnav.sim.motor import armature_current_a, bus_current_a
from flapnav.sim.sensors import N_CURRENT, CurrentAdc, Imu, Mocap, NoiseBank
from flapnav.world import World

WORLD_RAY_GROUPS = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)  # world geoms only
RUNAWAY_SPEED_M_S = 50.0  # a torso faster than this has left physics behind

TRUTH_COLUMNS = (
    "x_m",
    "y_m",
    "z_m",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "vx_m_s",
    "vy_m_s",
    "vz_m_s",
    "wx_rad_s",
    "wy_rad_s",
    "wz_rad_s",
    "stroke_left_rad",
    "stroke_right_rad",
    "pitch_left_rad",
    "pitch_right_rad",
    "armature_current_left_a",
    "armature_current_right_a",
    "bus_current_left_a",
    "bus_current_right_a",
    "aero_lift_n",
    "clearance_left_m",
    "clearance_right_m",
    "contact_wing_left",
    "contact_wing_right",
    "contact_torso",
    "contact_gear",
    "wind_x_m_s",
    "wind_y_m_s",
    "wind_z_m_s",
)


def quat_to_euler(q: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of a (w, x, y, z) quaternion, R = Rz(yaw)·Ry(pitch)·Rx(roll)."""
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


@dataclass
class ContactState:
    """Which robot parts touch the world now, and how many wing-contact episodes so far."""

    wing: list[bool] = field(default_factory=lambda: [False, False])
    torso: bool = False
    gear: bool = False
    wing_episodes: int = 0


class Plant:
    """The robot in a world (free flight), or on the test stand when ``mount`` is given."""

    def __init__(
        self,
        world: World | None,
        params: RobotParams | None = None,
        *,
        rng: np.random.Generator,
        mount: StandMount | None = None,
        extra_boxes: tuple[ExtraBox, ...] = (),
        floor: bool = True,
    ) -> None:
        self.params = params or RobotParams()
        self.world = world
        self.mjcf = build_mjcf(
            self.params, world, mount=mount, extra_boxes=extra_boxes, floor=floor
        )
        self.model = mujoco.MjModel.from_xml_string(self.mjcf)
        self.data = mujoco.MjData(self.model)
        self.index = ModelIndex.of(self.model)
        p = self.params
        self.steps_per_tick = p.sim.steps_per_tick
        self.tick_dt_s = self.steps_per_tick * p.sim.physics_dt_s
        self.tick = 0
        self.aero = AeroCallback(
            self.model, self.data, p, self.index.torso_body, self.index.wing_body
        )
        self._noise = NoiseBank(rng, p.terms.sensor_noise)
        self._adc = CurrentAdc(p.current_sense)
        self._imu = Imu(p.imu, rng, p.terms.sensor_noise)
        self._imu_period_ticks = max(1, round(p.sim.onboard_rate_hz / p.imu.rate_hz))
        self._mocap = Mocap(p.mocap, p.sim.onboard_rate_hz)
        self._back_emf = p.motor.torque_constant_n_m_per_a * p.motor.gear_ratio
        self._limit_v = p.motor.driver_limit_v
        # views kept once: fetching MjData fields anew each tick costs time
        d = self.data
        self._qpos, self._qvel, self._ctrl = d.qpos, d.qvel, d.ctrl
        self._xpos, self._xmat, self._xquat = d.xpos, d.xmat, d.xquat
        self._voltage = np.zeros(2)
        self._armature_a = np.zeros(2)
        self._bus_a = np.zeros(2)
        self._clearance = self.aero.fctx[3:5]
        self._wind = self.aero.fctx[0:3]
        self._r_cp = p.wing.center_of_pressure_span_m
        self._ray_geom = np.zeros(1, dtype=np.int32)
        self._ray_dir = np.array([0.0, 0.0, -1.0])
        self._ray_from = np.zeros(3)
        self._ray_max = p.ground_effect.max_ray_m
        self._prev_velocity = np.zeros(3)
        self._gust_times = self._gust_change_times()
        self.contacts = ContactState()
        self.diverged = False
        mujoco.mj_forward(self.model, self.data)
        self._update_clearances()
        self._update_wind()

    # --- stepping -----------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        return self.tick * self.tick_dt_s

    def step(self, command: MotorCommand) -> SensorFrame:
        """Hold ``command`` for one onboard tick; return the sensors' frame at its end."""
        limit = self._limit_v
        vl = min(max(command.voltage_left_v, -limit), limit)
        vr = min(max(command.voltage_right_v, -limit), limit)
        ctrl = self._ctrl
        ctrl[0] = vl
        ctrl[1] = vr
        self._voltage[0] = vl
        self._voltage[1] = vr
        if self._gust_times and self.t_s >= self._gust_times[0]:
            self._update_wind()
        mujoco.mj_step(self.model, self.data, nstep=self.steps_per_tick)
        self.tick += 1
        self._update_clearances()
        return self._sense(vl, vr)

    def _sense(self, vl: float, vr: float) -> SensorFrame:
        noise = self._noise.next_row()
        qvel = self._qvel
        index = self.index
        cs = self.params.current_sense
        currents = [0.0, 0.0]
        for side, volt in ((0, vl), (1, vr)):
            rate = qvel[index.stroke_dof[side]]
            i_a = armature_current_a(volt, rate, self._back_emf, self.params.motor.resistance_ohm)
            i_bus = bus_current_a(volt, i_a, cs.bus_voltage_v)
            self._armature_a[side] = i_a
            self._bus_a[side] = i_bus
            currents[side] = self._adc.read_a(side, i_bus, noise[N_CURRENT + side])
        frame = SensorFrame(self.t_s, vl, vr, currents[0], currents[1])
        tick = self.tick
        if tick % self._imu_period_ticks == 0:
            frame.gyro_rad_s, frame.accel_m_s2 = self._imu.sample(
                self._omega_body(), self._specific_force_body(), noise
            )
        if index.free:
            if tick % self._mocap.period_ticks == 0:
                torso = index.torso_body
                self._mocap.capture(tick, self._xpos[torso], self._xquat[torso], noise)
            sample = self._mocap.deliver(tick)
            if sample is not None and (self.world is None or self.world.mocap_available(self.t_s)):
                frame.mocap_position_m, frame.mocap_quat_wxyz = sample
        if self.data.ncon:
            self._classify_contacts()
        elif any(self.contacts.wing) or self.contacts.torso or self.contacts.gear:
            self.contacts.wing = [False, False]
            self.contacts.torso = self.contacts.gear = False
        self._check_divergence()
        return frame

    def _omega_body(self) -> np.ndarray:
        if not self.index.free:
            return np.zeros(3)
        return self._qvel[3:6].copy()

    def _specific_force_body(self) -> np.ndarray:
        """Mean acceleration over the last IMU period minus gravity, body frame."""
        if not self.index.free:
            accel_world = np.zeros(3)
        else:
            velocity = self._qvel[0:3]
            period = self._imu_period_ticks * self.tick_dt_s
            accel_world = (velocity - self._prev_velocity) / period
            self._prev_velocity = velocity.copy()
        gravity = self.model.opt.gravity
        rotation = self._xmat[self.index.torso_body].reshape(3, 3)
        return rotation.T @ (accel_world - gravity)

    def _update_clearances(self) -> None:
        """Ray-cast from each wing's hinge line (at the spanwise centre of pressure) down."""
        xpos, xmat = self._xpos, self._xmat
        origin = self._ray_from
        for side in (0, 1):
            body = self.index.wing_body[side]
            sign = 1.0 if side == 0 else -1.0
            origin[0] = xpos[body, 0] + sign * self._r_cp * xmat[body, 1]
            origin[1] = xpos[body, 1] + sign * self._r_cp * xmat[body, 4]
            origin[2] = xpos[body, 2] + sign * self._r_cp * xmat[body, 7]
            distance = mujoco.mj_ray(
                self.model,
                self.data,
                origin,
                self._ray_dir,
                WORLD_RAY_GROUPS,
                1,
                -1,
                self._ray_geom,
            )
            self._clearance[side] = distance if 0.0 <= distance <= self._ray_max else math.inf

    def _gust_change_times(self) -> list[float]:
        if self.world is None or not self.params.terms.gusts:
            return []
        times = set()
        for gust in self.world.gusts:
            times.update((gust.start_s, gust.start_s + gust.duration_s))
        return sorted(times)

    def _update_wind(self) -> None:
        now = self.t_s
        while self._gust_times and self._gust_times[0] <= now + 1e-12:
            self._gust_times.pop(0)
        if self.world is not None and self.params.terms.gusts:
            self._wind[:] = self.world.wind_m_s(now)

    def _classify_contacts(self) -> None:
        index = self.index
        wing = [False, False]
        torso = gear = False
        for contact in self.data.contact[: self.data.ncon]:
            g1, g2 = int(contact.geom1), int(contact.geom2)
            robot = g2 if g1 in index.world_geoms else g1
            if robot in index.wing_geoms[0]:
                wing[0] = True
            elif robot in index.wing_geoms[1]:
                wing[1] = True
            elif robot == index.torso_geom:
                torso = True
            elif robot in index.gear_geoms:
                gear = True
        state = self.contacts
        state.wing_episodes += sum(1 for s in (0, 1) if wing[s] and not state.wing[s])
        state.wing, state.torso, state.gear = wing, torso, gear

    def _check_divergence(self) -> None:
        qpos = self._qpos
        bad = self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > 0
        if bad or not all(math.isfinite(v) for v in qpos[:3]):
            self.diverged = True
        elif self.index.free and float(np.dot(self._qvel[:3], self._qvel[:3])) > (
            RUNAWAY_SPEED_M_S**2
        ):
            self.diverged = True

    # --- truth (logs and scoring only) ---------------------------------------------------
    def truth_row(self, out: np.ndarray) -> None:
        """Fill ``out`` (len(TRUTH_COLUMNS)) with the present truth."""
        torso = self.index.torso_body
        out[0:3] = self._xpos[torso]
        out[3:6] = quat_to_euler(self._xquat[torso])
        if self.index.free:
            out[6:9] = self._qvel[0:3]
            out[9:12] = self._qvel[3:6]
        else:
            out[6:12] = 0.0
        qpos, index = self._qpos, self.index
        out[12] = qpos[index.stroke_qpos[0]]
        out[13] = qpos[index.stroke_qpos[1]]
        out[14] = qpos[index.pitch_qpos[0]]
        out[15] = qpos[index.pitch_qpos[1]]
        out[16:18] = self._armature_a
        out[18:20] = self._bus_a
        out[20] = self.aero.force_of(0)[6] + self.aero.force_of(1)[6]
        out[21:23] = self._clearance
        c = self.contacts
        out[23], out[24], out[25], out[26] = c.wing[0], c.wing[1], c.torso, c.gear
        out[27:30] = self._wind

    def truth(self) -> dict[str, float]:
        row = np.zeros(len(TRUTH_COLUMNS))
        self.truth_row(row)
        return dict(zip(TRUTH_COLUMNS, row.tolist(), strict=True))

    def close(self) -> None:
        self.aero.close()

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

"""The plant: the simulated robot in its world, stepped at the onboard rate.

``Plant.step(command) -> SensorFrame`` holds the commanded drive voltages (saturated at the
driver's limit) for one onboard tick (2 kHz), advances the physics (10 kHz MuJoCo steps,
wing aerodynamics inside each step), and returns what the robot's own sensors saw. Truth is
kept separately in ``row`` (the flight log's layout: sensor columns then truth columns) and
``truth()``, for logs and scoring only — the flight software never receives it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from flapnav.frames import MotorCommand, SensorFrame
from flapnav.params import RobotParams
from flapnav.sim import kernel as K
from flapnav.sim.aero import AeroCallback, wing_force_scales
from flapnav.sim.model import ExtraBox, ModelIndex, StandMount, build_mjcf
from flapnav.sim.sensors import NOISE_BLOCK_ROWS, NoiseBank, draw_imu_biases
from flapnav.world import World

RUNAWAY_SPEED_M_S = 50.0  # a torso faster than this has left physics behind
WORLD_RAY_GROUPS = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)  # rays see world geoms only
TRUTH_COLUMNS = K.TRUTH_COLUMNS
ROW_COLUMNS = K.ROW_COLUMNS


@dataclass
class ContactState:
    """Which robot parts touch the world now, and how many wing-contact episodes so far."""

    wing: list[bool] = field(default_factory=lambda: [False, False])
    torso: bool = False
    gear: bool = False
    wing_episodes: int = 0

    @property
    def any(self) -> bool:
        return self.wing[0] or self.wing[1] or self.torso or self.gear


def motor_windings(params: RobotParams) -> tuple[tuple[float, float], tuple[float, float]]:
    """((R_25 Ω, K N·m/A) left, (...) right): the nominal winding with the robot's
    fabrication asymmetry (left ×(1 + x), right ×(1 − x)) when that disturbance is on."""
    motor, fab = params.motor, params.fabrication
    r, k = motor.resistance_ohm, motor.torque_constant_n_m_per_a
    if not (fab.enabled and params.terms.disturbances):
        return (r, k), (r, k)
    dr, dk = fab.resistance_asymmetry, fab.torque_constant_asymmetry
    return (r * (1.0 + dr), k * (1.0 + dk)), (r * (1.0 - dr), k * (1.0 - dk))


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
        self.params = p = params or RobotParams()
        self.world = world
        self.mjcf = build_mjcf(p, world, mount=mount, extra_boxes=extra_boxes, floor=floor)
        self.model = mujoco.MjModel.from_xml_string(self.mjcf)
        self.data = mujoco.MjData(self.model)
        self.index = index = ModelIndex.of(self.model)
        self.steps_per_tick = p.sim.steps_per_tick
        self.tick_dt_s = self.steps_per_tick * p.sim.physics_dt_s
        self.aero = AeroCallback(
            self.model, self.data, p, index.torso_body, index.wing_body, index.stroke_dof
        )
        self._noise = NoiseBank(
            rng, p.terms.sensor_noise, p.aero_variability.enabled and p.terms.disturbances
        )
        gyro_bias, accel_bias = draw_imu_biases(p.imu, rng, p.terms.sensor_noise)
        self._limit_v = p.motor.driver_limit_v
        self.row = np.full(len(ROW_COLUMNS), np.nan)
        self.row[K.CONTACT_COLUMN : K.CONTACT_COLUMN + 4] = 0.0
        self._geomid = np.zeros(1, dtype=np.int32)
        self._ic = self._int_context()
        self._fc = self._float_context(gyro_bias, accel_bias)
        self._ic[K.K_SELF] = self._fc.ctypes.data
        self._gust_events, self._mocap_events = self._event_times()
        self.contacts = ContactState()
        self.diverged = False
        mujoco.mj_forward(self.model, self.data)
        self._apply_gusts()
        self._apply_mocap_availability()

    def _int_context(self) -> np.ndarray:
        d, m, index, p = self.data, self.model, self.index, self.params
        ic = np.zeros(K.K_SIZE, dtype=np.int64)
        ic[K.K_MODEL] = m._address
        ic[K.K_DATA] = d._address
        ic[K.K_CTRL] = d.ctrl.ctypes.data
        ic[K.K_QPOS] = d.qpos.ctypes.data
        ic[K.K_QVEL] = d.qvel.ctypes.data
        ic[K.K_XPOS] = d.xpos.ctypes.data
        ic[K.K_XMAT] = d.xmat.ctypes.data
        ic[K.K_XQUAT] = d.xquat.ctypes.data
        ic[K.K_AERO] = self.aero.fctx.ctypes.data
        ic[K.K_NSTEP] = self.steps_per_tick
        ic[K.K_TORSO] = index.torso_body
        ic[K.K_FREE] = 1 if index.free else 0
        ic[K.K_WING : K.K_WING + 2] = index.wing_body
        ic[K.K_STROKE_DOF : K.K_STROKE_DOF + 2] = index.stroke_dof
        ic[K.K_STROKE_QPOS : K.K_STROKE_QPOS + 2] = index.stroke_qpos
        ic[K.K_PITCH_QPOS : K.K_PITCH_QPOS + 2] = index.pitch_qpos
        rate = p.sim.onboard_rate_hz
        ic[K.K_IMU_PERIOD] = max(1, round(rate / p.imu.rate_hz))
        ic[K.K_MOCAP_PERIOD] = max(1, round(rate / p.mocap.rate_hz))
        ic[K.K_MOCAP_DELAY] = round(p.mocap.delay_s * rate)
        ic[K.K_NOISE] = self._noise.block.ctypes.data
        ic[K.K_NOISE_ROWS] = NOISE_BLOCK_ROWS
        ic[K.K_GROUPS] = WORLD_RAY_GROUPS.ctypes.data
        ic[K.K_GEOMID] = self._geomid.ctypes.data
        ic[K.K_NQ], ic[K.K_NV], ic[K.K_NBODY] = m.nq, m.nv, m.nbody
        ic[K.K_GAINPRM] = m.actuator_gainprm.ctypes.data
        ic[K.K_BIASPRM] = m.actuator_biasprm.ctypes.data
        return ic

    def _float_context(self, gyro_bias: np.ndarray, accel_bias: np.ndarray) -> np.ndarray:
        p = self.params
        cs, motor = p.current_sense, p.motor
        on = p.terms.disturbances
        fc = np.zeros(K.P_SIZE)
        for side, (resistance, torque_constant) in enumerate(motor_windings(p)):
            fc[K.P_BACK_EMF + side] = torque_constant * motor.gear_ratio
            fc[K.P_R_REF + side] = resistance
            fc[K.P_RESISTANCE + side] = resistance
            fc[K.P_TORQUE_GAIN + side] = (
                motor.gearbox_efficiency * motor.gear_ratio * torque_constant
            )
        fc[K.P_GEAR] = motor.gear_ratio
        fc[K.P_LOGIC] = cs.logic_supply_left_a
        fc[K.P_BUS_READING] = 1.0 if cs.bus_reading else 0.0
        fc[K.P_CURRENT_NOISE] = cs.noise_rms_a
        fc[K.P_VOLTS_PER_AMP] = cs.shunt_ohm * cs.amplifier_gain
        fc[K.P_LSB_V] = cs.adc_reference_v / 2**cs.adc_bits
        fc[K.P_ADC_BITS] = cs.adc_bits
        fc[K.P_AA_CORNER] = cs.anti_alias_corner_hz
        ripple = p.ripple
        fc[K.P_RIPPLE_ON] = 1.0 if ripple.enabled and on else 0.0
        fc[K.P_RIPPLE_N] = ripple.pulses_per_turn
        fc[K.P_RIPPLE_AMP] = ripple.relative_amplitude
        fc[K.P_RIPPLE_PHASE] = ripple.phase_rad
        th = p.thermal
        fc[K.P_THERMAL_ON] = 1.0 if th.enabled and on else 0.0
        fc[K.P_WINDING_C : K.P_WINDING_C + 2] = th.ambient_c
        fc[K.P_HOUSING_C : K.P_HOUSING_C + 2] = th.ambient_c
        fc[K.P_AMBIENT_C] = th.ambient_c
        fc[K.P_ALPHA_CU] = th.copper_coefficient_per_k
        fc[K.P_T_REF] = th.reference_temperature_c
        fc[K.P_RTH_WH] = th.winding_to_housing_k_per_w
        fc[K.P_RTH_HA] = th.housing_to_ambient_k_per_w
        fc[K.P_C_W] = th.winding_time_constant_s / th.winding_to_housing_k_per_w
        fc[K.P_C_H] = th.housing_time_constant_s / th.housing_to_ambient_k_per_w
        supply = p.supply
        fc[K.P_SUPPLY_ON] = 1.0 if supply.enabled and on else 0.0
        fc[K.P_BUS_NOMINAL] = supply.bus_voltage_v
        fc[K.P_BUS_OPEN] = supply.bus_voltage_v
        fc[K.P_BUS_NOW] = supply.bus_voltage_v
        fc[K.P_SOURCE_R] = supply.source_resistance_ohm
        fc[K.P_DISCHARGE] = supply.discharge_v_per_c
        var = p.aero_variability
        fc[K.P_VAR_ON] = 1.0 if var.enabled and on else 0.0
        fc[K.P_VAR_STD] = var.force_std
        fc[K.P_VAR_RHO] = math.exp(-self.tick_dt_s / var.correlation_time_s)
        fc[K.P_FAB_SCALE : K.P_FAB_SCALE + 2] = wing_force_scales(p)
        ge = p.ground_effect
        lag = ge.wake_lag_enabled and ge.wake_lag_s > 0.0
        fc[K.P_WAKE_ALPHA] = min(1.0, self.tick_dt_s / ge.wake_lag_s) if lag else 1.0
        fc[K.P_GE_FAR_M] = 2.0 * ge.fade_end_chords * p.wing.mean_chord_m
        fc[K.P_CLEARANCE_TRUE : K.P_CLEARANCE_TRUE + 2] = math.inf
        fc[K.P_TICK_DT] = self.tick_dt_s
        fc[K.P_GYRO_NOISE] = p.imu.gyro_noise_rad_s
        fc[K.P_ACCEL_NOISE] = p.imu.accel_noise_m_s2
        fc[K.P_GYRO_BIAS : K.P_GYRO_BIAS + 3] = gyro_bias
        fc[K.P_ACCEL_BIAS : K.P_ACCEL_BIAS + 3] = accel_bias
        fc[K.P_MOCAP_POS_NOISE] = p.mocap.position_noise_m
        fc[K.P_MOCAP_ATT_NOISE] = p.mocap.attitude_noise_rad
        fc[K.P_GRAVITY : K.P_GRAVITY + 3] = self.model.opt.gravity
        fc[K.P_R_CP] = p.wing.center_of_pressure_span_m
        fc[K.P_RAY_MAX] = p.ground_effect.max_ray_m
        fc[K.P_RUNAWAY_SPEED] = RUNAWAY_SPEED_M_S
        fc[K.P_MOCAP_ON] = 1.0
        fc[K.P_IMU_DT] = self._ic[K.K_IMU_PERIOD] * self.tick_dt_s
        fc[K.P_RAY_DIR : K.P_RAY_DIR + 3] = (0.0, 0.0, -1.0)
        return fc

    # --- stepping -----------------------------------------------------------------------
    @property
    def tick(self) -> int:
        return int(self._ic[K.K_TICK])

    @property
    def t_s(self) -> float:
        return self.tick * self.tick_dt_s

    def step(self, command: MotorCommand) -> SensorFrame:
        """Hold ``command`` for one onboard tick; return the sensors' frame at its end."""
        limit = self._limit_v
        vl = min(max(command.voltage_left_v, -limit), limit)
        vr = min(max(command.voltage_right_v, -limit), limit)
        ic, row = self._ic, self.row
        if self._gust_events and self.t_s >= self._gust_events[0] - 1e-12:
            self._apply_gusts()
        if self._mocap_events and self.t_s + self.tick_dt_s >= self._mocap_events[0] - 1e-12:
            self._apply_mocap_availability()
        if ic[K.K_NOISE_ROW] >= NOISE_BLOCK_ROWS:
            self._noise.refill()
            ic[K.K_NOISE_ROW] = 0
        K.plant_tick(ic, self._fc, row, vl, vr)
        t = self.t_s
        row[0] = t
        frame = SensorFrame(t, vl, vr, row[3], row[4])
        if row[5] == row[5]:  # not NaN: an IMU sample is due
            frame.gyro_rad_s = row[5:8].copy()
            frame.accel_m_s2 = row[8:11].copy()
        if row[11] == row[11]:
            frame.mocap_position_m = row[11:14].copy()
            frame.mocap_quat_wxyz = row[14:18].copy()
        if self.data.ncon:
            self._classify_contacts()
        elif self.contacts.any:
            self._set_contacts([False, False], False, False)
        # MuJoCo resets an unstable simulation by itself (its clock restarts): that is
        # divergence too, caught on the tick it happens
        if self._fc[K.P_DIVERGED] or abs(self.data.time - t) > 0.5 * self.tick_dt_s:
            self.diverged = True
        return frame

    def _event_times(self) -> tuple[list[float], list[float]]:
        """Times at which the wind and the motion-capture availability change."""
        if self.world is None:
            return [], []
        gusts: set[float] = set()
        if self.params.terms.gusts:
            for gust in self.world.gusts:
                gusts.update((gust.start_s, gust.start_s + gust.duration_s))
        mocap: set[float] = set()
        for window in self.world.mocap_dropouts:
            mocap.update((window.start_s, window.start_s + window.duration_s))
        return sorted(gusts), sorted(mocap)

    def _apply_gusts(self) -> None:
        """The air velocity over the tick about to run (from its start)."""
        now = self.t_s
        while self._gust_events and self._gust_events[0] <= now + 1e-12:
            self._gust_events.pop(0)
        if self.world is not None and self.params.terms.gusts:
            self.aero.fctx[0:3] = self.world.wind_m_s(now)

    def _apply_mocap_availability(self) -> None:
        """Motion capture for the tick about to run (judged at its end, when its samples are
        stamped)."""
        now = self.t_s + self.tick_dt_s
        while self._mocap_events and self._mocap_events[0] <= now + 1e-12:
            self._mocap_events.pop(0)
        if self.world is not None:
            self._fc[K.P_MOCAP_ON] = 1.0 if self.world.mocap_available(now) else 0.0

    def set_wind_m_s(self, velocity_m_s) -> None:
        """Impose an air velocity (world frame) until the world's next gust event; for rigs."""
        self.aero.fctx[0:3] = velocity_m_s

    def _classify_contacts(self) -> None:
        index = self.index
        wing = [False, False]
        torso = gear = False
        geoms = self.data.contact.geom[: self.data.ncon]
        for g1, g2 in geoms:
            robot = g2 if g1 in index.world_geoms else g1
            if robot == index.wing_geoms[0]:
                wing[0] = True
            elif robot == index.wing_geoms[1]:
                wing[1] = True
            elif robot == index.torso_geom:
                torso = True
            elif robot == index.gear_geom:
                gear = True
        self._set_contacts(wing, torso, gear)

    def _set_contacts(self, wing: list[bool], torso: bool, gear: bool) -> None:
        state = self.contacts
        state.wing_episodes += sum(1 for s in (0, 1) if wing[s] and not state.wing[s])
        state.wing, state.torso, state.gear = wing, torso, gear
        c = K.CONTACT_COLUMN
        self.row[c : c + 4] = (wing[0], wing[1], torso, gear)

    # --- truth (logs and scoring only) ---------------------------------------------------
    def truth(self) -> dict[str, float]:
        """The present truth by column name (``TRUTH_COLUMNS``)."""
        values = self.row[K.T0 :]
        return dict(zip(TRUTH_COLUMNS, values.tolist(), strict=True))

    def close(self) -> None:
        self.aero.close()

    def __enter__(self) -> Plant:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

"""The plant's onboard tick, compiled: physics steps, ground rays and every sensor sample.

One call of `plant_tick` applies the drive voltages through the supply bus, sets each motor's
actuator gain from its winding's present resistance and each wing's force factor, runs the
tick's MuJoCo steps (calling ``mj_step`` in libmujoco directly, with the aerodynamics callback
firing inside each), casts each wing's clearance ray (``mj_ray``), samples the shunts, steps
the winding temperatures and the bus, and writes one row: the sensor samples as the robot
sees them (``SENSOR_COLUMNS``: the shunt currents through the ADC, IMU and delayed motion
capture when due, NaN otherwise) followed by the truth (``TRUTH_COLUMNS``). Python then only
wraps the row in a `SensorFrame`. The row layout is the flight log's, so logging is one copy.

The two C functions are declared from the installed MuJoCo's own header, checked at import.
"""

from __future__ import annotations

import ctypes
import math
from pathlib import Path

import mujoco
import numba
import numpy as np
from numba import carray

from flapnav.frames import SENSOR_COLUMNS
from flapnav.sim.aero import (
    F_CLEARANCE,
    F_FORCE_SCALE,
    F_GROUND_NORMAL,
    F_OUT,
    F_OUT_STRIDE,
    F_SIZE,
    F_WIND,
    _as_pointer,
)
from flapnav.sim.motor import (
    armature_current_a,
    bus_current_a,
    on_time_current_a,
    ripple_factor,
    thermal_step,
    winding_resistance_ohm,
)
from flapnav.sim.sensors import (
    N_ACCEL,
    N_AERO,
    N_CURRENT,
    N_GYRO,
    N_MOCAP_ATT,
    N_MOCAP_POS,
    NOISE_WIDTH,
)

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
    "winding_temperature_left_c",
    "winding_temperature_right_c",
    "bus_voltage_v",
)
ROW_COLUMNS = SENSOR_COLUMNS + TRUTH_COLUMNS
T0 = len(SENSOR_COLUMNS)
COL = {name: i for i, name in enumerate(ROW_COLUMNS)}
CONTACT_COLUMN = COL["contact_wing_left"]


def _load_mujoco_c():
    package = Path(mujoco.__file__).parent
    header = (package / "include" / "mujoco" / "mujoco.h").read_text()
    expected = (
        "MJAPI void mj_step(const mjModel* m, mjData* d);",
        "const mjtByte* geomgroup, mjtBool flg_static, int bodyexclude,\n"
        "                    int geomid[1], mjtNum normal[3]);",
    )
    for signature in expected:
        if signature not in header:
            raise ImportError(
                f"the installed MuJoCo {mujoco.__version__} declares mj_step/mj_ray differently "
                "from what flapnav's compiled tick calls; install the pinned version"
            )
    library = sorted(package.glob("libmujoco.so*")) or sorted(package.glob("libmujoco*.dylib"))
    if not library:
        raise ImportError(f"no libmujoco shared library in {package}")
    lib = ctypes.CDLL(str(library[0]))
    step = lib.mj_step
    step.argtypes = (ctypes.c_void_p, ctypes.c_void_p)
    step.restype = None
    ray = lib.mj_ray
    ray.argtypes = (
        ctypes.c_void_p,
        ctypes.c_void_p,
        ctypes.c_void_p,
        ctypes.c_void_p,
        ctypes.c_void_p,
        ctypes.c_ubyte,
        ctypes.c_int,
        ctypes.c_void_p,
        ctypes.c_void_p,
    )
    ray.restype = ctypes.c_double
    return step, ray


_mj_step, _mj_ray = _load_mujoco_c()

# --- int context -------------------------------------------------------------------------
K_MODEL, K_DATA, K_CTRL, K_QPOS, K_QVEL, K_XPOS, K_XMAT, K_XQUAT, K_AERO = range(9)
K_NSTEP, K_TICK, K_TORSO, K_FREE = 9, 10, 11, 12
K_WING = 13  # 2
K_STROKE_DOF = 15  # 2
K_STROKE_QPOS = 17  # 2
K_PITCH_QPOS = 19  # 2
K_IMU_PERIOD, K_MOCAP_PERIOD, K_MOCAP_DELAY = 21, 22, 23
K_NOISE, K_NOISE_ROW, K_NOISE_ROWS = 24, 25, 26
K_RING_HEAD, K_RING_COUNT = 27, 28
K_GROUPS, K_GEOMID = 29, 30
K_NQ, K_NV, K_NBODY = 31, 32, 33
K_SELF = 34  # address of the float context itself (ray origin and direction live there)
K_GAINPRM, K_BIASPRM = 35, 36  # the actuators' gain and bias parameters (mjNGAIN = mjNBIAS)
K_SIZE = 37
N_ACTUATOR_PRM = 10  # mjNGAIN, mjNBIAS

# --- float context -----------------------------------------------------------------------
P_BACK_EMF, P_RESISTANCE, P_R_REF, P_TORQUE_GAIN = 0, 2, 4, 6  # 2 each, per motor
P_CURRENT_NOISE, P_VOLTS_PER_AMP, P_LSB_V, P_ADC_BITS = 8, 9, 10, 11
P_GYRO_NOISE, P_ACCEL_NOISE = 12, 13
P_GYRO_BIAS, P_ACCEL_BIAS = 14, 17  # 3 each
P_MOCAP_POS_NOISE, P_MOCAP_ATT_NOISE = 20, 21
P_GRAVITY = 22  # 3
P_R_CP, P_RAY_MAX, P_RUNAWAY_SPEED, P_MOCAP_ON, P_IMU_DT = 25, 26, 27, 28, 29
P_PREV_VELOCITY = 30  # 3
P_RAY_FROM, P_RAY_DIR = 33, 36  # 3 each
P_ARMATURE, P_BUS = 39, 41  # 2 each
P_DIVERGED = 43
P_ACCEL_WORLD = 44  # 3, scratch
P_RAY_NORMAL = 47  # 3, the surface normal mj_ray returns
P_LOGIC, P_BUS_READING, P_GEAR = 50, 51, 52
P_RIPPLE_ON, P_RIPPLE_N, P_RIPPLE_AMP, P_RIPPLE_PHASE, P_AA_CORNER = 53, 54, 55, 56, 57
P_THERMAL_ON = 58
P_WINDING_C, P_HOUSING_C = 59, 61  # 2 each
P_AMBIENT_C, P_ALPHA_CU, P_T_REF, P_RTH_WH, P_RTH_HA, P_C_W, P_C_H = range(63, 70)
P_SUPPLY_ON, P_BUS_NOMINAL, P_BUS_OPEN, P_SOURCE_R, P_DISCHARGE = 70, 71, 72, 73, 74
P_BUS_NOW, P_CHARGE = 75, 76
P_VAR_ON, P_VAR_STD, P_VAR_RHO = 77, 78, 79
P_VAR_STATE, P_FAB_SCALE = 80, 82  # 2 each
P_WAKE_ALPHA, P_GE_STARTED, P_GE_FAR_M, P_TICK_DT = 84, 85, 86, 87
P_CLEARANCE_TRUE = 88  # 2: geometric clearance along the surface normal (truth)
P_RING = 96
RING_SLOTS, RING_STRIDE = 16, 8  # release tick, position 3, quaternion 4
P_SIZE = P_RING + RING_SLOTS * RING_STRIDE


@numba.njit(cache=True)
def _adc(current_a: float, f: np.ndarray) -> float:
    bits = int(f[P_ADC_BITS])
    mid = 2 ** (bits - 1)
    code = math.floor(current_a * f[P_VOLTS_PER_AMP] / f[P_LSB_V] + 0.5) + mid
    code = min(max(code, 0), 2**bits - 1)
    return (code - mid) * f[P_LSB_V] / f[P_VOLTS_PER_AMP]


@numba.njit(cache=True)
def _euler(qw: float, qx: float, qy: float, qz: float) -> tuple[float, float, float]:
    roll = math.atan2(2.0 * (qw * qx + qy * qz), 1.0 - 2.0 * (qx * qx + qy * qy))
    s = 2.0 * (qw * qy - qz * qx)
    pitch = math.asin(min(1.0, max(-1.0, s)))
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return roll, pitch, yaw


@numba.njit(cache=False)  # calls libmujoco through ctypes: not cacheable
def plant_tick(
    ic: np.ndarray, f: np.ndarray, out: np.ndarray, voltage_left_v: float, voltage_right_v: float
) -> None:
    """One onboard tick (see the module docstring); ``out`` receives the row."""
    model = _as_pointer(ic[K_MODEL])
    data = _as_pointer(ic[K_DATA])
    nq, nv, nbody = ic[K_NQ], ic[K_NV], ic[K_NBODY]
    ctrl = carray(_as_pointer(ic[K_CTRL]), (2,), np.float64)
    qpos = carray(_as_pointer(ic[K_QPOS]), (nq,), np.float64)
    qvel = carray(_as_pointer(ic[K_QVEL]), (nv,), np.float64)
    xpos = carray(_as_pointer(ic[K_XPOS]), (nbody, 3), np.float64)
    xmat = carray(_as_pointer(ic[K_XMAT]), (nbody, 9), np.float64)
    xquat = carray(_as_pointer(ic[K_XQUAT]), (nbody, 4), np.float64)
    aero = carray(_as_pointer(ic[K_AERO]), (F_SIZE,), np.float64)
    gainprm = carray(_as_pointer(ic[K_GAINPRM]), (2 * N_ACTUATOR_PRM,), np.float64)
    biasprm = carray(_as_pointer(ic[K_BIASPRM]), (2 * N_ACTUATOR_PRM,), np.float64)
    rows = ic[K_NOISE_ROWS]
    noise_block = carray(_as_pointer(ic[K_NOISE]), (rows, NOISE_WIDTH), np.float64)
    noise = noise_block[ic[K_NOISE_ROW]]
    ic[K_NOISE_ROW] += 1

    # the drive through a sagging bus, the winding at its temperature, the wings' variability
    commanded = (voltage_left_v, voltage_right_v)
    bus_scale = f[P_BUS_NOW] / f[P_BUS_NOMINAL] if f[P_SUPPLY_ON] != 0.0 else 1.0
    for side in range(2):
        ctrl[side] = commanded[side] * bus_scale
        resistance = f[P_R_REF + side]
        if f[P_THERMAL_ON] != 0.0:
            resistance = winding_resistance_ohm(
                resistance, f[P_ALPHA_CU], f[P_WINDING_C + side], f[P_T_REF]
            )
        f[P_RESISTANCE + side] = resistance
        gainprm[side * N_ACTUATOR_PRM] = f[P_TORQUE_GAIN + side] / resistance
        biasprm[side * N_ACTUATOR_PRM + 2] = (
            -f[P_TORQUE_GAIN + side] * f[P_BACK_EMF + side] / resistance
        )
        scale = f[P_FAB_SCALE + side]
        if f[P_VAR_ON] != 0.0:
            rho = f[P_VAR_RHO]
            state = rho * f[P_VAR_STATE + side] + math.sqrt(1.0 - rho * rho) * noise[N_AERO + side]
            f[P_VAR_STATE + side] = state
            scale *= 1.0 + f[P_VAR_STD] * state
        aero[F_FORCE_SCALE + side] = scale
    for _ in range(ic[K_NSTEP]):
        _mj_step(model, data)
    tick = ic[K_TICK] + 1
    ic[K_TICK] = tick
    torso = ic[K_TORSO]
    free = ic[K_FREE] == 1

    # clearance below each wing's hinge line at its spanwise centre of pressure, measured
    # along the normal of the surface the downward ray meets; the wake feels it with a lag
    ray_from = f[P_RAY_FROM : P_RAY_FROM + 3]
    for side in range(2):
        body = ic[K_WING + side]
        sign = 1.0 if side == 0 else -1.0
        for k in range(3):
            ray_from[k] = xpos[body, k] + sign * f[P_R_CP] * xmat[body, 3 * k + 1]
        distance = _mj_ray(
            model,
            data,
            _as_pointer(ic[K_SELF] + 8 * P_RAY_FROM),
            _as_pointer(ic[K_SELF] + 8 * P_RAY_DIR),
            _as_pointer(ic[K_GROUPS]),
            1,
            -1,
            _as_pointer(ic[K_GEOMID]),
            _as_pointer(ic[K_SELF] + 8 * P_RAY_NORMAL),
        )
        clearance = math.inf
        target = f[P_GE_FAR_M]
        if 0.0 <= distance <= f[P_RAY_MAX]:
            up = -(
                f[P_RAY_NORMAL] * f[P_RAY_DIR]
                + f[P_RAY_NORMAL + 1] * f[P_RAY_DIR + 1]
                + f[P_RAY_NORMAL + 2] * f[P_RAY_DIR + 2]
            )
            flip = 1.0 if up >= 0.0 else -1.0
            clearance = distance * abs(up)
            target = min(clearance, target)
            for k in range(3):
                aero[F_GROUND_NORMAL + 3 * side + k] = flip * f[P_RAY_NORMAL + k]
        f[P_CLEARANCE_TRUE + side] = clearance
        lagged = aero[F_CLEARANCE + side]
        if f[P_GE_STARTED] == 0.0 or not math.isfinite(lagged):
            lagged = target
        else:
            lagged += f[P_WAKE_ALPHA] * (target - lagged)
        aero[F_CLEARANCE + side] = lagged if lagged < f[P_GE_FAR_M] else math.inf
    f[P_GE_STARTED] = 1.0

    # the shunts, sampled in the PWM on-time (or the bus current), through RC and ADC
    draw = f[P_LOGIC]
    for side in range(2):
        volt = ctrl[side]
        rate = qvel[ic[K_STROKE_DOF + side]]
        resistance = f[P_RESISTANCE + side]
        armature = armature_current_a(volt, rate, f[P_BACK_EMF + side], resistance)
        bus = bus_current_a(commanded[side], armature, f[P_BUS_NOMINAL])
        f[P_ARMATURE + side] = armature
        f[P_BUS + side] = bus
        draw += bus
        reading = bus if f[P_BUS_READING] != 0.0 else on_time_current_a(volt, armature)
        if f[P_RIPPLE_ON] != 0.0:
            reading *= ripple_factor(
                f[P_GEAR] * qpos[ic[K_STROKE_QPOS + side]],
                f[P_GEAR] * rate,
                f[P_RIPPLE_N],
                f[P_RIPPLE_AMP],
                f[P_RIPPLE_PHASE],
                f[P_AA_CORNER],
            )
        if side == 0:
            reading += f[P_LOGIC]
        sensed = reading + f[P_CURRENT_NOISE] * noise[N_CURRENT + side]
        out[1 + side] = commanded[side]
        out[3 + side] = _adc(sensed, f)
        if f[P_THERMAL_ON] != 0.0:
            winding, housing = thermal_step(
                f[P_WINDING_C + side],
                f[P_HOUSING_C + side],
                armature * armature * resistance,
                f[P_AMBIENT_C],
                f[P_RTH_WH],
                f[P_RTH_HA],
                f[P_C_W],
                f[P_C_H],
                f[P_TICK_DT],
            )
            f[P_WINDING_C + side] = winding
            f[P_HOUSING_C + side] = housing
    if f[P_SUPPLY_ON] != 0.0:
        f[P_CHARGE] += draw * f[P_TICK_DT]
        f[P_BUS_NOW] = f[P_BUS_OPEN] - f[P_DISCHARGE] * f[P_CHARGE] - f[P_SOURCE_R] * draw

    # IMU: body rates and specific force (mean acceleration over the IMU period − gravity)
    if tick % ic[K_IMU_PERIOD] == 0:
        for k in range(3):
            rate = qvel[3 + k] if free else 0.0
            out[5 + k] = rate + f[P_GYRO_BIAS + k] + f[P_GYRO_NOISE] * noise[N_GYRO + k]
        accel_world = f[P_ACCEL_WORLD : P_ACCEL_WORLD + 3]
        for k in range(3):
            velocity = qvel[k] if free else 0.0
            accel_world[k] = (velocity - f[P_PREV_VELOCITY + k]) / f[P_IMU_DT] - f[P_GRAVITY + k]
            f[P_PREV_VELOCITY + k] = velocity
        for k in range(3):
            specific = (
                xmat[torso, k] * accel_world[0]
                + xmat[torso, 3 + k] * accel_world[1]
                + xmat[torso, 6 + k] * accel_world[2]
            )
            out[8 + k] = specific + f[P_ACCEL_BIAS + k] + f[P_ACCEL_NOISE] * noise[N_ACCEL + k]
    else:
        out[5:11] = math.nan

    # motion capture: capture at its rate, deliver after the delay (if not dropped out)
    out[11:18] = math.nan
    if free:
        if tick % ic[K_MOCAP_PERIOD] == 0 and ic[K_RING_COUNT] < RING_SLOTS:
            slot = (ic[K_RING_HEAD] + ic[K_RING_COUNT]) % RING_SLOTS
            base = P_RING + slot * RING_STRIDE
            f[base] = tick + ic[K_MOCAP_DELAY]
            for k in range(3):
                f[base + 1 + k] = xpos[torso, k] + f[P_MOCAP_POS_NOISE] * noise[N_MOCAP_POS + k]
            # attitude noise: the true quaternion times a small random rotation
            rx = 0.5 * f[P_MOCAP_ATT_NOISE] * noise[N_MOCAP_ATT]
            ry = 0.5 * f[P_MOCAP_ATT_NOISE] * noise[N_MOCAP_ATT + 1]
            rz = 0.5 * f[P_MOCAP_ATT_NOISE] * noise[N_MOCAP_ATT + 2]
            bw = math.sqrt(max(0.0, 1.0 - rx * rx - ry * ry - rz * rz))
            aw, ax, ay, az = xquat[torso, 0], xquat[torso, 1], xquat[torso, 2], xquat[torso, 3]
            qw = aw * bw - ax * rx - ay * ry - az * rz
            qx = aw * rx + ax * bw + ay * rz - az * ry
            qy = aw * ry - ax * rz + ay * bw + az * rx
            qz = aw * rz + ax * ry - ay * rx + az * bw
            norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
            f[base + 4] = qw / norm
            f[base + 5] = qx / norm
            f[base + 6] = qy / norm
            f[base + 7] = qz / norm
            ic[K_RING_COUNT] += 1
        while ic[K_RING_COUNT] > 0:
            base = P_RING + ic[K_RING_HEAD] * RING_STRIDE
            if f[base] > tick:
                break
            if f[P_MOCAP_ON] != 0.0:
                for k in range(7):
                    out[11 + k] = f[base + 1 + k]
            ic[K_RING_HEAD] = (ic[K_RING_HEAD] + 1) % RING_SLOTS
            ic[K_RING_COUNT] -= 1

    # truth
    t = T0
    for k in range(3):
        out[t + k] = xpos[torso, k]
    roll, pitch, yaw = _euler(xquat[torso, 0], xquat[torso, 1], xquat[torso, 2], xquat[torso, 3])
    out[t + 3], out[t + 4], out[t + 5] = roll, pitch, yaw
    for k in range(6):
        out[t + 6 + k] = qvel[k] if free else 0.0
    for side in range(2):
        out[t + 12 + side] = qpos[ic[K_STROKE_QPOS + side]]
        out[t + 14 + side] = qpos[ic[K_PITCH_QPOS + side]]
        out[t + 16 + side] = f[P_ARMATURE + side]
        out[t + 18 + side] = f[P_BUS + side]
        out[t + 21 + side] = f[P_CLEARANCE_TRUE + side]
        out[t + 30 + side] = f[P_WINDING_C + side]
    out[t + 20] = aero[F_OUT + 6] + aero[F_OUT + F_OUT_STRIDE + 6]
    for k in range(3):
        out[t + 27 + k] = aero[F_WIND + k]
    out[t + 32] = f[P_BUS_NOW]

    # divergence: non-finite state or a runaway torso
    speed2 = 0.0
    diverged = False
    for k in range(3):
        if not math.isfinite(qpos[k]):
            diverged = True
        if free:
            speed2 += qvel[k] * qvel[k]
    if speed2 > f[P_RUNAWAY_SPEED] ** 2:
        diverged = True
    f[P_DIVERGED] = 1.0 if diverged else 0.0

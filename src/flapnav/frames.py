"""What crosses the plant / flight-software boundary (the only types both sides share).

The flight software receives `SensorFrame`s at the onboard rate (2 kHz) and returns
`MotorCommand`s. A frame holds exactly what the robot's microcontroller sees: the drive
voltages it applied, the sampled bus currents, and the IMU and motion-capture samples that
arrived during the tick (``None`` when none did). Simulator truth never appears here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(slots=True)
class MotorCommand:
    """Drive voltages for the next onboard tick, V (held for the tick, as the driver does)."""

    voltage_left_v: float
    voltage_right_v: float


@dataclass(slots=True)
class SensorFrame:
    """One onboard tick's sensor data. Body frame: x head, y left, z thrust axis."""

    t_s: float
    voltage_left_v: float
    voltage_right_v: float
    current_left_a: float
    current_right_a: float
    gyro_rad_s: np.ndarray | None = None  # body angular rate
    accel_m_s2: np.ndarray | None = None  # specific force (reads +g up at rest)
    mocap_position_m: np.ndarray | None = None  # world frame, ~30 ms old
    mocap_quat_wxyz: np.ndarray | None = None  # body → world, ~30 ms old


SENSOR_COLUMNS = (
    "t_s",
    "voltage_left_v",
    "voltage_right_v",
    "current_left_a",
    "current_right_a",
    "gyro_x_rad_s",
    "gyro_y_rad_s",
    "gyro_z_rad_s",
    "accel_x_m_s2",
    "accel_y_m_s2",
    "accel_z_m_s2",
    "mocap_x_m",
    "mocap_y_m",
    "mocap_z_m",
    "mocap_qw",
    "mocap_qx",
    "mocap_qy",
    "mocap_qz",
)


def frame_to_row(frame: SensorFrame, out: np.ndarray) -> None:
    """Write ``frame`` into ``out`` (len(SENSOR_COLUMNS)); absent samples become NaN."""
    out[0] = frame.t_s
    out[1] = frame.voltage_left_v
    out[2] = frame.voltage_right_v
    out[3] = frame.current_left_a
    out[4] = frame.current_right_a
    if frame.gyro_rad_s is None:
        out[5:11] = np.nan
    else:
        out[5:8] = frame.gyro_rad_s
        out[8:11] = frame.accel_m_s2
    if frame.mocap_position_m is None:
        out[11:18] = np.nan
    else:
        out[11:14] = frame.mocap_position_m
        out[14:18] = frame.mocap_quat_wxyz

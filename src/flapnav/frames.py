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

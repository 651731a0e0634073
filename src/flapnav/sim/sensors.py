"""Sensor noise: one seeded generator, drawn in blocks, one row per onboard tick.

The sensor models themselves (ADC, IMU, delayed motion capture) run in the compiled tick
(`flapnav.sim.kernel`); this module owns their randomness so the sequence is reproducible:
the same seed gives the same noise, bias and therefore the same flight.
"""

from __future__ import annotations

import numpy as np

from flapnav.params import ImuParams

NOISE_WIDTH = 16  # per tick: current ×2, gyro ×3, accel ×3, mocap position ×3, attitude ×3,
# wing force variability ×2
N_CURRENT, N_GYRO, N_ACCEL, N_MOCAP_POS, N_MOCAP_ATT, N_AERO = 0, 2, 5, 8, 11, 14
NOISE_BLOCK_ROWS = 4096


class NoiseBank:
    """A block of standard-normal draws, refilled when used up: the sensor columns are zero
    when sensor noise is off, the wing-variability columns when that disturbance is off."""

    def __init__(
        self, rng: np.random.Generator, sensor_noise: bool, aero_variability: bool
    ) -> None:
        self._rng = rng
        self._mask = np.zeros(NOISE_WIDTH)
        self._mask[:N_AERO] = 1.0 if sensor_noise else 0.0
        self._mask[N_AERO:] = 1.0 if aero_variability else 0.0
        self.block = np.zeros((NOISE_BLOCK_ROWS, NOISE_WIDTH))
        self.refill()

    def refill(self) -> None:
        """Draw the next block in place (its address stays valid for the compiled tick)."""
        if self._mask.any():
            self.block[:] = self._rng.standard_normal(self.block.shape) * self._mask


def draw_imu_biases(
    params: ImuParams, rng: np.random.Generator, enabled: bool
) -> tuple[np.ndarray, np.ndarray]:
    """(gyro bias rad/s, accelerometer bias m/s²) of one flight's IMU."""
    gyro = rng.normal(0.0, params.gyro_bias_std_rad_s)
    accel = rng.normal(0.0, params.accel_bias_std_m_s2)
    if not enabled:
        return np.zeros(3), np.zeros(3)
    return gyro, accel

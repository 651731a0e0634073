"""Sensor noise: one seeded generator, drawn in blocks, one row per onboard tick.

The sensor models themselves (ADC, IMU, delayed motion capture) run in the compiled tick
(`flapnav.sim.kernel`); this module owns their randomness so the sequence is reproducible:
the same seed gives the same noise, bias and therefore the same flight.
"""

from __future__ import annotations

import numpy as np

from flapnav.params import ImuParams

NOISE_WIDTH = 14  # per tick: current ×2, gyro ×3, accel ×3, mocap position ×3, attitude ×3
N_CURRENT, N_GYRO, N_ACCEL, N_MOCAP_POS, N_MOCAP_ATT = 0, 2, 5, 8, 11
NOISE_BLOCK_ROWS = 4096


class NoiseBank:
    """A block of standard-normal draws (zeros when noise is off), refilled when used up."""

    def __init__(self, rng: np.random.Generator, enabled: bool) -> None:
        self._rng = rng
        self._enabled = enabled
        self.block = np.zeros((NOISE_BLOCK_ROWS, NOISE_WIDTH))
        self.refill()

    def refill(self) -> None:
        """Draw the next block in place (its address stays valid for the compiled tick)."""
        if self._enabled:
            self.block[:] = self._rng.standard_normal(self.block.shape)


def draw_imu_biases(
    params: ImuParams, rng: np.random.Generator, enabled: bool
) -> tuple[np.ndarray, np.ndarray]:
    """(gyro bias rad/s, accelerometer bias m/s²) of one flight's IMU."""
    gyro = rng.normal(0.0, params.gyro_bias_std_rad_s)
    accel = rng.normal(0.0, params.accel_bias_std_m_s2)
    if not enabled:
        return np.zeros(3), np.zeros(3)
    return gyro, accel

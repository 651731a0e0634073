"""Sensor models: bus-current ADC (2 kHz), IMU (1 kHz), motion capture (200 Hz, delayed).

All randomness comes from the plant's one seeded generator, drawn in blocks (`NoiseBank`)
so the per-tick cost stays small and the sequence is reproducible.
"""

from __future__ import annotations

import math
from collections import deque

import numba
import numpy as np

from flapnav.params import CurrentSenseParams, ImuParams, MocapParams

NOISE_WIDTH = 14  # per tick: current ×2, gyro ×3, accel ×3, mocap position ×3, attitude ×3
N_CURRENT, N_GYRO, N_ACCEL, N_MOCAP_POS, N_MOCAP_ATT = 0, 2, 5, 8, 11


class NoiseBank:
    """Standard-normal draws from one generator, handed out one row per tick."""

    def __init__(self, rng: np.random.Generator, enabled: bool, block_rows: int = 4096) -> None:
        self._rng = rng
        self._enabled = enabled
        self._block_rows = block_rows
        self._block = np.zeros((block_rows, NOISE_WIDTH))
        self._row = block_rows

    def next_row(self) -> np.ndarray:
        if self._row >= self._block_rows:
            if self._enabled:
                self._block = self._rng.standard_normal((self._block_rows, NOISE_WIDTH))
            self._row = 0
        row = self._block[self._row]
        self._row += 1
        return row


@numba.njit(cache=True)
def adc_read_a(
    current_a: float,
    noise_a: float,
    gain: float,
    volts_per_amp: float,
    lsb_v: float,
    bits: int,
) -> float:
    """A bus current as the 12-bit ADC reports it: amplified, offset to mid-scale, quantised,
    clipped to the converter's range, converted back to amperes."""
    mid = 2 ** (bits - 1)
    code = math.floor((gain * current_a + noise_a) * volts_per_amp / lsb_v + 0.5) + mid
    if code < 0:
        code = 0
    elif code > 2**bits - 1:
        code = 2**bits - 1
    return (code - mid) * lsb_v / volts_per_amp


class CurrentAdc:
    """Both channels' sense chain: gain error, noise, amplifier and ADC."""

    def __init__(self, params: CurrentSenseParams) -> None:
        self.params = params
        self._volts_per_amp = params.shunt_ohm * params.amplifier_gain
        self._lsb_v = params.adc_reference_v / 2**params.adc_bits
        self._gains = (params.gain_left, params.gain_right)

    def read_a(self, side: int, current_a: float, unit_noise: float) -> float:
        p = self.params
        return adc_read_a(
            current_a,
            p.noise_rms_a * unit_noise,
            self._gains[side],
            self._volts_per_amp,
            self._lsb_v,
            p.adc_bits,
        )


class Imu:
    """Gyro and accelerometer in the body frame; biases drawn once per flight."""

    def __init__(self, params: ImuParams, rng: np.random.Generator, noise: bool) -> None:
        self.params = params
        scale = 1.0 if noise else 0.0
        self.gyro_bias_rad_s = scale * rng.normal(0.0, params.gyro_bias_std_rad_s)
        self.accel_bias_m_s2 = scale * rng.normal(0.0, params.accel_bias_std_m_s2)

    def sample(
        self,
        omega_body_rad_s: np.ndarray,
        specific_force_body_m_s2: np.ndarray,
        unit_noise: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        p = self.params
        gyro = (
            omega_body_rad_s
            + self.gyro_bias_rad_s
            + p.gyro_noise_rad_s * unit_noise[N_GYRO:N_ACCEL]
        )
        accel = (
            specific_force_body_m_s2
            + self.accel_bias_m_s2
            + p.accel_noise_m_s2 * unit_noise[N_ACCEL:N_MOCAP_POS]
        )
        return gyro, accel


def _small_rotation_quat(rotvec: np.ndarray) -> np.ndarray:
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return np.array([1.0, 0.5 * rotvec[0], 0.5 * rotvec[1], 0.5 * rotvec[2]])
    axis = rotvec / angle
    s = math.sin(0.5 * angle)
    return np.array([math.cos(0.5 * angle), axis[0] * s, axis[1] * s, axis[2] * s])


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b of (w, x, y, z) quaternions."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


class Mocap:
    """Torso pose captured at ``rate_hz`` with noise, delivered ``delay_s`` later.

    Capture and delivery are counted in onboard ticks so the delay is exact and the stream
    reproducible. During a dropout window nothing is delivered.
    """

    def __init__(self, params: MocapParams, onboard_rate_hz: float) -> None:
        self.params = params
        self.period_ticks = max(1, round(onboard_rate_hz / params.rate_hz))
        self.delay_ticks = round(params.delay_s * onboard_rate_hz)
        self._queue: deque[tuple[int, np.ndarray, np.ndarray]] = deque()

    def capture(
        self, tick: int, position_m: np.ndarray, quat_wxyz: np.ndarray, unit_noise: np.ndarray
    ) -> None:
        p = self.params
        position = position_m + p.position_noise_m * unit_noise[N_MOCAP_POS:N_MOCAP_ATT]
        tilt = _small_rotation_quat(p.attitude_noise_rad * unit_noise[N_MOCAP_ATT:NOISE_WIDTH])
        quat = quat_multiply(quat_wxyz, tilt)
        self._queue.append((tick + self.delay_ticks, position, quat / np.linalg.norm(quat)))

    def deliver(self, tick: int) -> tuple[np.ndarray, np.ndarray] | None:
        """The sample due at ``tick``, if any (older ones are dropped)."""
        sample = None
        while self._queue and self._queue[0][0] <= tick:
            _, position, quat = self._queue.popleft()
            sample = (position, quat)
        return sample

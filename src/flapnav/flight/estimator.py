"""State estimation from the robot's own sensors: IMU (1 kHz) and motion capture (200 Hz).

A complementary estimator: the IMU (less its estimated biases) predicts attitude, velocity
and position; each motion-capture pose, ``mocap_delay_s`` old, is compared with the
estimate of that time (a short history) and the innovation corrects the present state
(position, velocity and accelerometer bias through a third-order observer, attitude and
gyro bias through a second-order one). Through a dropout it dead-reckons and reports a
growing position uncertainty. The arithmetic is compiled (numba). See docs/model.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from flapnav.flight.config import EstimatorParams

HISTORY = 64  # IMU samples of history (64 ms at 1 kHz), more than the mocap delay
X_P, X_V, X_Q, X_BG, X_BA = 0, 3, 6, 10, 13
X_T_IMU, X_T_MOCAP, X_READY = 16, 17, 18
X_SIZE = 19


@numba.njit(cache=True)
def _rotate(q: np.ndarray, v0: float, v1: float, v2: float) -> tuple[float, float, float]:
    """R(q)·v for a unit quaternion (w, x, y, z)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    tx = 2.0 * (y * v2 - z * v1)
    ty = 2.0 * (z * v0 - x * v2)
    tz = 2.0 * (x * v1 - y * v0)
    return (
        v0 + w * tx + y * tz - z * ty,
        v1 + w * ty + z * tx - x * tz,
        v2 + w * tz + x * ty - y * tx,
    )


@numba.njit(cache=True)
def _mul(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3]
    x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2]
    y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1]
    z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0]
    n = math.sqrt(w * w + x * x + y * y + z * z)
    out[0], out[1], out[2], out[3] = w / n, x / n, y / n, z / n


@numba.njit(cache=True)
def _small_rotation(rx: float, ry: float, rz: float, out: np.ndarray) -> None:
    angle = math.sqrt(rx * rx + ry * ry + rz * rz)
    if angle < 1e-12:
        out[0], out[1], out[2], out[3] = 1.0, 0.5 * rx, 0.5 * ry, 0.5 * rz
        return
    s = math.sin(0.5 * angle) / angle
    out[0], out[1], out[2], out[3] = math.cos(0.5 * angle), rx * s, ry * s, rz * s


@numba.njit(cache=True)
def imu_predict(
    x: np.ndarray,
    history: np.ndarray,
    head: np.ndarray,
    t_s: float,
    gyro: np.ndarray,
    accel: np.ndarray,
    gravity: float,
) -> None:
    """Propagate the state to ``t_s`` with one IMU sample; record it in the history."""
    dt = t_s - x[X_T_IMU]
    x[X_T_IMU] = t_s
    if dt <= 0.0 or dt > 0.05:
        dt = 0.0
    dq = np.empty(4)
    _small_rotation(
        (gyro[0] - x[X_BG]) * dt, (gyro[1] - x[X_BG + 1]) * dt, (gyro[2] - x[X_BG + 2]) * dt, dq
    )
    q = x[X_Q : X_Q + 4]
    _mul(q, dq, q)
    ax, ay, az = _rotate(q, accel[0] - x[X_BA], accel[1] - x[X_BA + 1], accel[2] - x[X_BA + 2])
    az -= gravity
    for k, a in enumerate((ax, ay, az)):
        x[X_P + k] += x[X_V + k] * dt + 0.5 * a * dt * dt
        x[X_V + k] += a * dt
    i = (head[0] + 1) % history.shape[0]
    head[0] = i
    history[i, 0] = t_s
    history[i, 1:11] = x[0:10]


@numba.njit(cache=True)
def mocap_correct(
    x: np.ndarray,
    history: np.ndarray,
    t_measured_s: float,
    position: np.ndarray,
    quat: np.ndarray,
    gains: np.ndarray,
) -> None:
    """Correct the present state with a pose measured at ``t_measured_s`` (in the past).

    ``gains`` = (k_p, k_v, k_ba, k_att, k_bg), per sample.
    """
    best = -1
    best_gap = 1e9
    for i in range(history.shape[0]):
        gap = abs(history[i, 0] - t_measured_s)
        if history[i, 0] > 0.0 and gap < best_gap:
            best, best_gap = i, gap
    if best < 0 or best_gap > 0.01:
        past = x[0:10].copy()
    else:
        past = history[best, 1:11].copy()
    q_past = past[6:10]
    # position: third-order observer on the innovation
    ex = position[0] - past[0]
    ey = position[1] - past[1]
    ez = position[2] - past[2]
    bx, by, bz = _rotate(np.array([q_past[0], -q_past[1], -q_past[2], -q_past[3]]), ex, ey, ez)
    for k, e in enumerate((ex, ey, ez)):
        x[X_P + k] += gains[0] * e
        x[X_V + k] += gains[1] * e
    x[X_BA] -= gains[2] * bx
    x[X_BA + 1] -= gains[2] * by
    x[X_BA + 2] -= gains[2] * bz
    # attitude: rotation from the past estimate to the measurement, world frame
    inv = np.array([q_past[0], -q_past[1], -q_past[2], -q_past[3]])
    err = np.empty(4)
    _mul(quat, inv, err)
    if err[0] < 0.0:
        err = -err
    half = math.sqrt(err[1] ** 2 + err[2] ** 2 + err[3] ** 2)
    scale = 2.0 * math.atan2(half, err[0]) / half if half > 1e-12 else 2.0
    rx, ry, rz = scale * err[1], scale * err[2], scale * err[3]
    corr = np.empty(4)
    _small_rotation(gains[3] * rx, gains[3] * ry, gains[3] * rz, corr)
    q = x[X_Q : X_Q + 4]
    _mul(corr, q, q)
    cx, cy, cz = _rotate(inv, rx, ry, rz)  # into the body frame
    x[X_BG] -= gains[4] * cx
    x[X_BG + 1] -= gains[4] * cy
    x[X_BG + 2] -= gains[4] * cz


@dataclass
class Estimate:
    """What the flight software believes about its own state (world frame, SI)."""

    t_s: float
    position_m: np.ndarray
    velocity_m_s: np.ndarray
    quat_wxyz: np.ndarray
    position_std_m: float  # horizontal 1-σ uncertainty (grows in motion-capture dropouts)
    mocap_age_s: float


class Estimator:
    """Feed it every SensorFrame's IMU and mocap samples; read ``state``/``estimate()``."""

    def __init__(self, params: EstimatorParams, mocap_rate_hz: float = 200.0, gravity=9.81):
        self.params = params
        self.gravity = gravity
        self.x = np.zeros(X_SIZE)
        self.x[X_Q] = 1.0
        self.history = np.zeros((HISTORY, 11))
        self.head = np.zeros(1, dtype=np.int64)
        dt = 1.0 / mocap_rate_hz
        w = params.position_bandwidth_rad_s
        wa = params.attitude_bandwidth_rad_s
        self.gains = np.array(
            [3 * w * dt, 3 * w * w * dt, w**3 * dt, wa * dt, params.gyro_bias_gain_per_s2 * dt]
        )

    @property
    def ready(self) -> bool:
        """True once a motion-capture pose has initialised the estimate."""
        return self.x[X_READY] > 0.0

    def on_imu(self, t_s: float, gyro: np.ndarray, accel: np.ndarray) -> None:
        if not self.ready:
            self.x[X_T_IMU] = t_s
            return
        imu_predict(self.x, self.history, self.head, t_s, gyro, accel, self.gravity)

    def on_mocap(self, t_s: float, position: np.ndarray, quat: np.ndarray) -> None:
        measured = t_s - self.params.mocap_delay_s
        if not self.ready:
            self.x[X_P : X_P + 3] = position
            self.x[X_V : X_V + 3] = 0.0
            self.x[X_Q : X_Q + 4] = quat
            self.x[X_READY] = 1.0
        else:
            mocap_correct(self.x, self.history, measured, position, quat, self.gains)
        self.x[X_T_MOCAP] = t_s

    def on_frame(self, frame) -> tuple[bool, bool]:
        """Take a SensorFrame's IMU and motion-capture samples, if it has them; returns
        (had an IMU sample, had a mocap sample)."""
        imu = frame.gyro_rad_s is not None
        mocap = frame.mocap_position_m is not None
        if imu:
            self.on_imu(frame.t_s, frame.gyro_rad_s, frame.accel_m_s2)
        if mocap:
            self.on_mocap(frame.t_s, frame.mocap_position_m, frame.mocap_quat_wxyz)
        return imu, mocap

    def calibrate_at_rest(self, gyro_mean: np.ndarray, accel_mean: np.ndarray) -> None:
        """Initial IMU biases from averages taken while the robot stands still: the gyro
        should read zero, the accelerometer gravity in the body frame (attitude from mocap)."""
        x = self.x
        x[X_BG : X_BG + 3] = gyro_mean
        q = x[X_Q : X_Q + 4]
        conj = np.array([q[0], -q[1], -q[2], -q[3]])
        up_body = _rotate(conj, 0.0, 0.0, self.gravity)
        x[X_BA : X_BA + 3] = accel_mean - np.array(up_body)

    def position_std_m(self, t_s: float) -> float:
        age = t_s - self.x[X_T_MOCAP] if self.ready else math.inf
        p = self.params
        return 1e-4 + p.velocity_std_m_s * age + 0.5 * p.accel_bias_std_m_s2 * age * age

    def estimate(self, t_s: float) -> Estimate:
        x = self.x
        return Estimate(
            t_s,
            x[X_P : X_P + 3].copy(),
            x[X_V : X_V + 3].copy(),
            x[X_Q : X_Q + 4].copy(),
            self.position_std_m(t_s),
            t_s - x[X_T_MOCAP],
        )

"""The estimator against synthetic data: a known trajectory, its exact IMU readings (with
bias and noise) and its motion capture 30 ms late — the estimate must track the truth,
find the biases, compensate the delay and dead-reckon through a dropout."""

import math

import numpy as np
import pytest

from flapnav.flight.config import EstimatorParams
from flapnav.flight.estimator import X_BA, X_BG, Estimator

G = 9.81
DELAY_S = 0.030


def trajectory(t):
    """Position, velocity, acceleration (world) and yaw of a slow figure; level attitude."""
    w = 0.8
    p = np.array([0.1 * math.sin(w * t), 0.05 * math.sin(2 * w * t), 0.05 + 0.01 * math.sin(w * t)])
    v = np.array(
        [0.1 * w * math.cos(w * t), 0.1 * w * math.cos(2 * w * t), 0.01 * w * math.cos(w * t)]
    )
    a = np.array(
        [
            -0.1 * w * w * math.sin(w * t),
            -0.2 * w * w * math.sin(2 * w * t),
            -0.01 * w * w * math.sin(w * t),
        ]
    )
    return p, v, a


def run(
    duration_s,
    dropout=None,
    gyro_bias=(0.01, -0.02, 0.015),
    accel_bias=(0.05, -0.03, 0.02),
    seed=0,
    calibrate=True,
):
    rng = np.random.default_rng(seed)
    est = Estimator(EstimatorParams())
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    gyro_bias, accel_bias = np.array(gyro_bias), np.array(accel_bias)
    errors = []
    mocap_queue = []
    for k in range(int(duration_s * 1000)):
        t = (k + 1) * 1e-3
        p, _, a = trajectory(t)
        if k % 5 == 0:  # 200 Hz capture, delivered 30 ms later
            mocap_queue.append((t + DELAY_S, p + rng.normal(0, 1e-4, 3)))
        while mocap_queue and mocap_queue[0][0] <= t + 1e-9:
            _, measured = mocap_queue.pop(0)
            if dropout is None or not dropout[0] <= t < dropout[1]:
                est.on_mocap(t, measured, quat)
        gyro = gyro_bias + rng.normal(0, 0.003, 3)
        accel = a + np.array([0.0, 0.0, G]) + accel_bias + rng.normal(0, 0.05, 3)
        est.on_imu(t, gyro, accel)
        if calibrate and k == 200:
            est.calibrate_at_rest(gyro_bias, trajectory(t)[2] + np.array([0, 0, G]) + accel_bias)
        errors.append((t, np.linalg.norm(est.x[0:3] - p), est.position_std_m(t)))
    return est, np.array(errors)


def test_estimate_tracks_a_moving_robot_with_delayed_mocap():
    est, errors = run(10.0)
    settled = errors[errors[:, 0] > 2.0]
    assert settled[:, 1].max() < 1e-3  # the 30 ms delay is compensated (else ~3 mm lag)
    np.testing.assert_allclose(est.x[X_BG : X_BG + 3], [0.01, -0.02, 0.015], atol=2e-3)
    np.testing.assert_allclose(est.x[X_BA : X_BA + 3], [0.05, -0.03, 0.02], atol=0.02)


def test_biases_are_learnt_in_flight_without_the_rest_calibration():
    est, errors = run(20.0, calibrate=False)
    assert errors[errors[:, 0] > 15.0][:, 1].max() < 3e-3
    np.testing.assert_allclose(est.x[X_BG : X_BG + 3], [0.01, -0.02, 0.015], atol=4e-3)


def test_dead_reckoning_through_a_two_second_dropout():
    _, errors = run(10.0, dropout=(6.0, 8.0))
    inside = errors[(errors[:, 0] >= 6.0) & (errors[:, 0] < 8.0)]
    assert inside[:, 1].max() < 0.05
    # the reported uncertainty grows through the dropout and bounds the error
    assert inside[-1, 2] > 10 * inside[0, 2]
    assert np.all(inside[:, 1] < 3 * inside[:, 2] + 1e-3)
    after = errors[errors[:, 0] > 9.0]
    assert after[:, 1].max() < 3e-3  # recovered once mocap returned


def test_estimate_waits_for_a_pose():
    est = Estimator(EstimatorParams())
    est.on_imu(0.001, np.zeros(3), np.array([0, 0, G]))
    assert not est.ready
    est.on_mocap(0.035, np.array([0.1, 0.2, 0.3]), np.array([1.0, 0, 0, 0]))
    assert est.ready
    np.testing.assert_allclose(est.x[0:3], [0.1, 0.2, 0.3])
    assert est.position_std_m(0.035) == pytest.approx(1e-4)


@pytest.mark.parametrize("seed", range(4))
def test_over_seeds_the_estimate_tracks_and_bounds_its_error_through_a_dropout(seed):
    draw = np.random.default_rng(5000 + seed)
    gyro_bias, accel_bias = draw.uniform(-0.03, 0.03, 3), draw.uniform(-0.1, 0.1, 3)
    est, errors = run(10.0, (6.0, 8.0), tuple(gyro_bias), tuple(accel_bias), seed=seed)
    t, error, std = errors[:, 0], errors[:, 1], errors[:, 2]
    assert error[(t > 2.0) & (t < 6.0)].max() < 1.5e-3
    inside = (t >= 6.0) & (t < 8.0)
    assert error[inside].max() < 0.05
    assert np.all(error[inside] < 3.0 * std[inside] + 1e-3)  # the uncertainty it reports holds
    assert error[t > 9.0].max() < 3e-3
    np.testing.assert_allclose(est.x[X_BG : X_BG + 3], gyro_bias, atol=3e-3)

"""The adaptive robust controller's math: robust term, projection, sliding surfaces, and its
closed-loop behaviour on a simple model (no simulator)."""

import dataclasses

import numpy as np
import pytest

from flapnav.flight.config import FlightParams
from flapnav.flight.control import (
    AdaptiveRobustController,
    Reference,
    project,
    quat_to_matrix,
    robust_term,
)
from flapnav.flight.waveform import AMPLITUDE_RANGE_V

LEVEL = np.array([1.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("s", [-0.3, -1e-3, 1e-3, 0.7])
def test_robust_term_always_opposes_the_sliding_variable(s):
    value = robust_term(s, 0.12, 0.15)
    assert value * s < 0
    assert value == pytest.approx(-(0.12**2) * s / (4 * 0.15))


def test_projection_keeps_parameters_in_their_bounds():
    rng = np.random.default_rng(0)
    for value in rng.normal(0.0, 10.0, 100):
        assert 0.011 <= project(value, 0.011, 0.018) <= 0.018
    assert project(0.012, 0.011, 0.018) == 0.012


def test_adapted_parameters_stay_in_bounds_under_a_persistent_error():
    params = FlightParams()
    controller = AdaptiveRobustController(params)
    reference = Reference(np.array([0.0, 0.0, 1.0]))
    for _ in range(20000):  # 40 s of a robot stuck 1 m below its reference
        controller.update(reference, np.zeros(3), np.zeros(3), LEVEL, np.zeros(3))
    theta = controller.state.theta_z
    alt = params.altitude
    assert np.all(theta >= np.array(alt.theta_min) - 1e-12)
    assert np.all(theta <= np.array(alt.theta_max) + 1e-12)
    assert np.all(np.abs(controller.state.trims_n_m) <= np.array(params.attitude.trim_bound_n_m))
    # a robot that stays below its reference looks pulled down: the disturbance estimate is
    # driven to its lower bound, and no further
    assert theta[2] == pytest.approx(alt.theta_min[2])


def test_altitude_sliding_surface_and_thrust_direction():
    params = FlightParams()
    controller = AdaptiveRobustController(params)
    reference = Reference(np.array([0.0, 0.0, 0.1]))
    low = controller.update(reference, np.array([0.0, 0.0, 0.05]), np.zeros(3), LEVEL, np.zeros(3))
    # s_z = ż − (ż_r − k·e_z) = k·(z − z_r) < 0: more thrust than the hover amplitude
    assert controller.state.s_z == pytest.approx(params.altitude.k_surface_per_s * -0.05)
    controller2 = AdaptiveRobustController(params)
    high = controller2.update(
        reference, np.array([0.0, 0.0, 0.15]), np.zeros(3), LEVEL, np.zeros(3)
    )
    assert low.amplitude_v > high.amplitude_v
    m = params.model
    hover_v = m.mass_kg * m.gravity_m_s2 / m.thrust_per_volt_n_per_v + m.thrust_offset_v
    assert high.amplitude_v < hover_v < low.amplitude_v
    assert AMPLITUDE_RANGE_V[0] <= high.amplitude_v <= AMPLITUDE_RANGE_V[1]


def test_lateral_error_tilts_the_thrust_the_right_way():
    params = FlightParams()
    reference = Reference(np.array([0.1, 0.0, 0.0]))  # the target is ahead (+x)
    controller = AdaptiveRobustController(params)
    for _ in range(10):
        k = controller.update(reference, np.zeros(3), np.zeros(3), LEVEL, np.zeros(3))
    # nose down toward +x: pitch torque K_θ·V_b must be positive about +y
    assert params.model.pitch_torque_n_m_per_v * k.bias_v > 0
    reference = Reference(np.array([0.0, 0.1, 0.0]))  # the target is to the left (+y)
    controller = AdaptiveRobustController(params)
    for _ in range(10):
        k = controller.update(reference, np.zeros(3), np.zeros(3), LEVEL, np.zeros(3))
    # roll toward +y is a negative rotation about +x
    assert params.model.roll_torque_n_m_per_v * k.differential_v < 0


def _simulate_rigid_body(
    params: FlightParams,
    true_mass_kg: float,
    trim_n_m: np.ndarray,
    target_m: tuple[float, float, float] = (0.02, -0.01, 0.05),
    tilts: list[float] | None = None,
):
    """A point-mass-and-rotor model of the robot using the controller's own maps, with a
    different mass and an unknown trim torque: ARC must still hold its reference."""
    m = params.model
    controller = AdaptiveRobustController(params)
    dt = controller.dt
    inertia = np.array(m.inertia_kg_m2)
    k_omega = controller.k_omega
    p, v, w = np.zeros(3), np.zeros(3), np.zeros(3)
    q = LEVEL.copy()
    reference = Reference(np.array(target_m))
    for _ in range(int(8.0 / dt)):
        k = controller.update(reference, p, v, q, w)
        rotation = quat_to_matrix(q)
        thrust = m.thrust_per_volt_n_per_v * (k.amplitude_v - m.thrust_offset_v)
        a = rotation[:, 2] * thrust / true_mass_kg - np.array([0.0, 0.0, m.gravity_m_s2])
        torque = k_omega * np.array([k.differential_v, k.bias_v, k.split]) + trim_n_m
        w = w + dt * (torque - np.cross(w, inertia * w)) / inertia
        v = v + dt * a
        p = p + dt * v
        half = 0.5 * dt * w
        dq = np.array([1.0, *half])
        w0, x0, y0, z0 = q
        q = np.array(
            [
                w0 * dq[0] - x0 * dq[1] - y0 * dq[2] - z0 * dq[3],
                w0 * dq[1] + x0 * dq[0] + y0 * dq[3] - z0 * dq[2],
                w0 * dq[2] - x0 * dq[3] + y0 * dq[0] + z0 * dq[1],
                w0 * dq[3] + x0 * dq[2] - y0 * dq[1] + z0 * dq[0],
            ]
        )
        q /= np.linalg.norm(q)
        if tilts is not None:
            tilts.append(float(np.arccos(np.clip(quat_to_matrix(q)[2, 2], -1.0, 1.0))))
    return p, controller


def test_closed_loop_holds_the_reference_despite_wrong_mass_and_trim():
    params = FlightParams()
    trim = np.array([2e-4, -1.5e-4, 5e-5])
    p, controller = _simulate_rigid_body(params, 1.12 * params.model.mass_kg, trim)
    np.testing.assert_allclose(p, [0.02, -0.01, 0.05], atol=3e-3)
    # the trims were identified in flight (the model compensation −τ̂₀ cancels them)
    np.testing.assert_allclose(controller.state.trims_n_m, trim, atol=0.3 * np.abs(trim).max())


def test_gains_live_in_parameters():
    params = FlightParams()
    slower = dataclasses.replace(
        params, position=dataclasses.replace(params.position, k_position_per_s2=(1.0, 1.0, 0.0))
    )
    a = AdaptiveRobustController(params).update(
        Reference(np.array([0.1, 0.0, 0.0])), np.zeros(3), np.zeros(3), LEVEL, np.zeros(3)
    )
    b = AdaptiveRobustController(slower).update(
        Reference(np.array([0.1, 0.0, 0.0])), np.zeros(3), np.zeros(3), LEVEL, np.zeros(3)
    )
    assert abs(b.bias_v) < abs(a.bias_v)


@pytest.mark.parametrize("seed", range(5))
def test_over_seeds_arc_holds_any_reference_with_any_mass_and_trim_it_was_not_told(seed):
    # the robot it flies is not the one it was designed for: mass off by -15..+20 %, trim
    # torques up to 3e-4 N·m on each axis, a reference a few centimetres away
    draw = np.random.default_rng(7000 + seed)
    params = FlightParams()
    mass = draw.uniform(0.85, 1.2) * params.model.mass_kg
    trim = draw.uniform(-3e-4, 3e-4, 3)
    target = (*draw.uniform(-0.03, 0.03, 2), draw.uniform(0.03, 0.07))
    tilts: list[float] = []
    p, controller = _simulate_rigid_body(params, mass, trim, target, tilts)
    np.testing.assert_allclose(p, target, atol=3e-3)
    assert max(tilts) < np.radians(30.0)  # it got there without losing its attitude
    np.testing.assert_allclose(controller.state.trims_n_m, trim, atol=0.35 * np.abs(trim).max())

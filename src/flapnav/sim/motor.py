"""DC motor, H-bridge driver, shunt reading, winding temperature and supply bus (pure, SI).

The motor's mechanical side (torque per volt, back-EMF damping, rotor inertia, friction) is
in the MuJoCo model as the stroke actuator and hinge properties (see ``sim.model``); the
compiled tick (``sim.kernel``) rewrites each actuator's gain from the winding's present
resistance every tick and uses these functions for the electrical side.
"""

from __future__ import annotations

import math

import numba


@numba.njit(cache=True)
def armature_current_a(
    voltage_v: float, stroke_rate_rad_s: float, back_emf_v_s_per_rad: float, resistance_ohm: float
) -> float:
    """i = (V − K·N·ψ̇)/R: the electrical equation with no inductance."""
    return (voltage_v - back_emf_v_s_per_rad * stroke_rate_rad_s) / resistance_ohm


@numba.njit(cache=True)
def bus_current_a(voltage_v: float, armature_a: float, bus_voltage_v: float) -> float:
    """The driver's DC-bus current: duty × armature current, duty = V/V_bus in [−1, 1]."""
    duty = voltage_v / bus_voltage_v
    if duty > 1.0:
        duty = 1.0
    elif duty < -1.0:
        duty = -1.0
    return duty * armature_a


@numba.njit(cache=True)
def on_time_current_a(voltage_v: float, armature_a: float) -> float:
    """The low-side shunt sampled in the PWM on-time: the winding current as the bridge
    conducts it, sgn(V)·i (≈ |i|; negative while the winding pushes against the drive)."""
    if voltage_v > 0.0:
        return armature_a
    if voltage_v < 0.0:
        return -armature_a
    return 0.0


@numba.njit(cache=True)
def winding_resistance_ohm(
    resistance_ref_ohm: float, coefficient_per_k: float, temperature_c: float, ref_c: float
) -> float:
    """Copper: R(T) = R_ref·(1 + α·(T − T_ref))."""
    return resistance_ref_ohm * (1.0 + coefficient_per_k * (temperature_c - ref_c))


@numba.njit(cache=True)
def thermal_step(
    winding_c: float,
    housing_c: float,
    loss_w: float,
    ambient_c: float,
    r_wh_k_per_w: float,
    r_ha_k_per_w: float,
    c_w_j_per_k: float,
    c_h_j_per_k: float,
    dt_s: float,
) -> tuple[float, float]:
    """One explicit step of the two-node model (winding, housing) in °C."""
    to_housing_w = (winding_c - housing_c) / r_wh_k_per_w
    to_air_w = (housing_c - ambient_c) / r_ha_k_per_w
    winding = winding_c + dt_s * (loss_w - to_housing_w) / c_w_j_per_k
    housing = housing_c + dt_s * (to_housing_w - to_air_w) / c_h_j_per_k
    return winding, housing


@numba.njit(cache=True)
def ripple_factor(
    rotor_angle_rad: float,
    rotor_rate_rad_s: float,
    pulses_per_turn: float,
    amplitude: float,
    phase_rad: float,
    corner_hz: float,
) -> float:
    """1 + a·|H(f)|·cos(n·θ + φ − ∠H(f)): commutation ripple as the ADC sees it through the
    first-order anti-alias RC at the ripple's instantaneous frequency f = n·|θ̇|/2π."""
    f_hz = pulses_per_turn * abs(rotor_rate_rad_s) / (2.0 * math.pi)
    ratio = f_hz / corner_hz
    gain = 1.0 / math.sqrt(1.0 + ratio * ratio)
    lag = math.atan(ratio)
    return 1.0 + amplitude * gain * math.cos(pulses_per_turn * rotor_angle_rad + phase_rad - lag)

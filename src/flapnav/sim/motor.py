"""DC motor, H-bridge driver and bus-current shunt (pure functions, SI units).

The motor's mechanical side (torque per volt, back-EMF damping, rotor inertia, friction) is
in the MuJoCo model as the stroke actuator and hinge properties (see ``sim.model``); these
functions give its electrical side, which the plant samples.
"""

from __future__ import annotations

import numba
import numpy as np

from flapnav.params import MotorParams


def driver_output_v(command_v: float, motor: MotorParams) -> float:
    """The voltage the driver can apply: the command saturated at ±``driver_limit_v``."""
    return float(np.clip(command_v, -motor.driver_limit_v, motor.driver_limit_v))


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


def hinge_torque_n_m(voltage_v: float, stroke_rate_rad_s: float, motor: MotorParams) -> float:
    """Electromagnetic torque at the stroke hinge, η·N·K·i (before friction and inertia)."""
    back_emf = motor.torque_constant_n_m_per_a * motor.gear_ratio
    current = armature_current_a(voltage_v, stroke_rate_rad_s, back_emf, motor.resistance_ohm)
    return motor.gearbox_efficiency * motor.gear_ratio * motor.torque_constant_n_m_per_a * current

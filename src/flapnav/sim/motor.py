"""DC motor, H-bridge driver and bus-current shunt (pure functions, SI units).

The motor's mechanical side (torque per volt, back-EMF damping, rotor inertia, friction) is
in the MuJoCo model as the stroke actuator and hinge properties (see ``sim.model``); these
functions give its electrical side, which the compiled tick (``sim.kernel``) samples.
"""

from __future__ import annotations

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

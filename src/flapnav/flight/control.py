"""The adaptive robust controller (ARC) of the paper, through wing kinematics only.

Two channels, each a sliding surface with model compensation, a linear stabilising term, the
robust term −h²·s/(4ε) and parameter adaptation projected onto known bounds:

altitude   m·ṡ_z = K_z·V_s + Φ_zᵀ·Θ_z,  s_z = ż − ż_eq,  ż_eq = ż_r − k_sz·(z − z_r),
           K_z = K_u·cosφ·cosθ,  Φ_z = [−(g + z̈_eq), −K_z, 1],  Θ_z = [m, V_0, d_z];
attitude   I·ṡ_ω = K_ω·u_ω + τ_0 + d − ω×Iω − I·ω̇_eq,  s_ω = ω − ω_eq,
           ω_eq = −k_R·e_R (e_R the attitude error from the desired thrust direction and
           heading), u_ω = (δV, V_b, σ), τ_0 the trims, adapted in flight.

The desired thrust direction comes from an outer position loop (desired acceleration from
position and velocity error plus the reference's feed-forward). With V = ½m·s² + ½θ̃ᵀΓ⁻¹θ̃
the adaptation θ̂̇ = Proj(Γ·Φ·s) cancels the parameter-error term and the linear and robust
terms make V̇ ≤ −k·s² + ε (Yao's ARC): the robust term alone guarantees the transient and
final accuracy with the parameters anywhere in their bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flapnav.flight.config import FlightParams
from flapnav.flight.filters import wingbeat_rejection
from flapnav.flight.waveform import WingKinematics


def project(value: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Projection onto the box of known parameter bounds."""
    return np.minimum(np.maximum(value, lower), upper)


def robust_term(s: float | np.ndarray, h: float | np.ndarray, epsilon: float | np.ndarray):
    """−h²·s/(4ε): the smooth robust feedback of ARC (always opposes s)."""
    return -(np.asarray(h) ** 2) * s / (4.0 * np.asarray(epsilon))


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@dataclass
class Reference:
    """What the mission asks of the controller now (world frame)."""

    position_m: np.ndarray
    velocity_m_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    accel_m_s2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw_rad: float = 0.0


@dataclass
class ControlState:
    """Adapted parameters and the sliding variables (for logs and tests)."""

    theta_z: np.ndarray
    trims_n_m: np.ndarray
    s_z: float = 0.0
    s_w: np.ndarray = field(default_factory=lambda: np.zeros(3))


class AdaptiveRobustController:
    """ARC for altitude and attitude/lateral/heading; call `update` at the control rate."""

    def __init__(self, params: FlightParams) -> None:
        self.params = params
        m, alt, att = params.model, params.altitude, params.attitude
        self.dt = 1.0 / params.rates.control_hz
        self.inertia = np.array(m.inertia_kg_m2)
        self.k_omega = np.array(
            [m.roll_torque_n_m_per_v, m.pitch_torque_n_m_per_v, m.yaw_torque_n_m_per_split]
        )
        self.theta_min = np.array(alt.theta_min)
        self.theta_max = np.array(alt.theta_max)
        self.trim_bound = np.array(att.trim_bound_n_m)
        self.state = ControlState(
            theta_z=np.array([m.mass_kg, m.thrust_offset_v, 0.0]), trims_n_m=np.zeros(3)
        )
        # the body rocks at the wingbeat: its velocity and attitude error are filtered
        # (notches at the wingbeat frequency and its harmonic, then a low-pass)
        rate = params.rates
        self._velocity_filter = wingbeat_rejection(
            m.flap_frequency_hz, rate.control_hz, 3, rate.rate_filter_hz
        )
        self._attitude_filter = wingbeat_rejection(
            m.flap_frequency_hz, rate.control_hz, 3, rate.rate_filter_hz
        )
        self._omega_eq_prev: np.ndarray | None = None
        self._omega_eq_dot = np.zeros(3)
        self.adapting = True
        self.adapting_altitude = True

    def update(
        self,
        reference: Reference,
        position_m: np.ndarray,
        velocity_m_s: np.ndarray,
        quat_wxyz: np.ndarray,
        omega_body_rad_s: np.ndarray,
    ) -> WingKinematics:
        p = self.params
        m, alt, att, pos = p.model, p.altitude, p.attitude, p.position
        g = m.gravity_m_s2
        rotation = quat_to_matrix(quat_wxyz)
        velocity_m_s = self._velocity_filter.step(velocity_m_s)

        # outer loop: desired acceleration → desired thrust direction
        e_p = reference.position_m - position_m
        e_v = reference.velocity_m_s - velocity_m_s
        accel = reference.accel_m_s2 + np.array(pos.k_position_per_s2) * e_p
        accel += np.array(pos.k_velocity_per_s) * e_v
        horizontal = math.hypot(accel[0], accel[1])
        if horizontal > pos.max_accel_m_s2:
            accel[:2] *= pos.max_accel_m_s2 / horizontal
        thrust_dir = np.array([accel[0], accel[1], g])
        thrust_dir /= np.linalg.norm(thrust_dir)
        tilt = math.acos(min(1.0, thrust_dir[2]))
        if tilt > att.max_tilt_rad:
            horizontal_dir = thrust_dir[:2] / max(1e-9, math.hypot(*thrust_dir[:2]))
            thrust_dir = np.array(
                [
                    *(math.sin(att.max_tilt_rad) * horizontal_dir),
                    math.cos(att.max_tilt_rad),
                ]
            )

        # altitude ARC
        e_z = position_m[2] - reference.position_m[2]
        e_zdot = velocity_m_s[2] - reference.velocity_m_s[2]
        k_s = alt.k_surface_per_s
        z_dot_eq = reference.velocity_m_s[2] - k_s * e_z
        z_ddot_eq = reference.accel_m_s2[2] - k_s * e_zdot
        s_z = velocity_m_s[2] - z_dot_eq
        cos_tilt = max(0.3, rotation[2, 2])
        k_z = m.thrust_per_volt_n_per_v * cos_tilt
        phi_z = np.array([-(g + z_ddot_eq), -k_z, 1.0])
        theta = self.state.theta_z
        u_z = -phi_z @ theta - alt.k_linear_n_s_per_m * s_z
        u_z += robust_term(s_z, alt.h_bound_n, alt.epsilon_n_m_s)
        amplitude_v = u_z / k_z
        if self.adapting and self.adapting_altitude:
            theta = project(
                theta + self.dt * np.array(alt.gamma) * phi_z * s_z,
                self.theta_min,
                self.theta_max,
            )
            self.state.theta_z = theta

        # attitude ARC
        yaw = reference.yaw_rad
        heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        b2 = np.cross(thrust_dir, heading)
        b2 /= np.linalg.norm(b2)
        b1 = np.cross(b2, thrust_dir)
        desired = np.column_stack((b1, b2, thrust_dir))
        error_matrix = desired.T @ rotation - rotation.T @ desired
        e_r = 0.5 * np.array([error_matrix[2, 1], error_matrix[0, 2], error_matrix[1, 0]])
        e_r = self._attitude_filter.step(e_r)
        omega_eq = -np.array(att.k_attitude_per_s) * e_r
        if self._omega_eq_prev is not None:
            raw = (omega_eq - self._omega_eq_prev) / self.dt
            self._omega_eq_dot += 0.2 * (raw - self._omega_eq_dot)
        self._omega_eq_prev = omega_eq
        s_w = omega_body_rad_s - omega_eq
        inertia = self.inertia
        torque = inertia * self._omega_eq_dot + np.cross(
            omega_body_rad_s, inertia * omega_body_rad_s
        )
        torque -= self.state.trims_n_m
        torque -= np.array(att.k_linear_n_m_s) * s_w
        torque += robust_term(s_w, np.array(att.h_bound_n_m), np.array(att.epsilon_n_m_s))
        inputs = torque / self.k_omega
        if self.adapting:
            self.state.trims_n_m = project(
                self.state.trims_n_m + self.dt * np.array(att.gamma) * s_w,
                -self.trim_bound,
                self.trim_bound,
            )
        self.state.s_z = s_z
        self.state.s_w = s_w
        return WingKinematics(amplitude_v, inputs[0], inputs[1], inputs[2]).clipped()

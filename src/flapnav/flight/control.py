"""The adaptive robust controller (ARC) of the paper, through wing kinematics only.

An outer position loop gives the desired thrust direction. Two channels, altitude (the
collective V_s, adapting mass, thrust offset and disturbance) and attitude (a rate loop on
the differential, bias and split, adapting the trims), each combine model compensation, a
linear stabilising term, the robust term −h²·s/(4ε) and adaptation projected onto known
bounds. In flight, attitude comes before thrust (``attitude_first``): no wing is driven
beyond ``stroke_stop_v``. The reasons are in docs/model.md (Controller).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numba
import numpy as np

from flapnav.flight.config import FlightParams
from flapnav.flight.filters import _cascade_step, wingbeat_rejection
from flapnav.flight.waveform import WingKinematics


@numba.njit(cache=True)
def project(value: float, lower: float, upper: float) -> float:
    """Projection of an adapted parameter onto its known bounds."""
    return min(max(value, lower), upper)


@numba.njit(cache=True)
def robust_term(s: float, h: float, epsilon: float) -> float:
    """−h²·s/(4ε): the smooth robust feedback of ARC (always opposes s)."""
    return -h * h * s / (4.0 * epsilon)


@numba.njit(cache=True)
def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """The rotation matrix (body to world) of the unit quaternion ``q`` = (w, x, y, z)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    r = np.empty((3, 3))
    r[0, 0] = 1 - 2 * (y * y + z * z)
    r[0, 1] = 2 * (x * y - w * z)
    r[0, 2] = 2 * (x * z + w * y)
    r[1, 0] = 2 * (x * y + w * z)
    r[1, 1] = 1 - 2 * (x * x + z * z)
    r[1, 2] = 2 * (y * z - w * x)
    r[2, 0] = 2 * (x * z - w * y)
    r[2, 1] = 2 * (y * z + w * x)
    r[2, 2] = 1 - 2 * (x * x + y * y)
    return r


@dataclass
class Reference:
    """What the mission asks of the controller now (world frame)."""

    position_m: np.ndarray
    velocity_m_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    accel_m_s2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw_rad: float = 0.0
    settle: bool = False  # hold this point exactly: integrate a steady horizontal offset


@dataclass
class ControlState:
    """Adapted parameters and the sliding variables (for logs and tests)."""

    theta_z: np.ndarray
    trims_n_m: np.ndarray
    s_z: float = 0.0
    s_w: np.ndarray = field(default_factory=lambda: np.zeros(3))


# packed parameters of the compiled control law
(
    P_G,
    P_KU,
    P_I,
    P_KW,
    P_KP,
    P_KV,
    P_AMAX,
    P_TILT,
    P_KS,
    P_KLZ,
    P_HZ,
    P_EZ,
    P_GZ,
    P_THMIN,
    P_THMAX,
    P_KATT,
    P_KLW,
    P_HW,
    P_EW,
    P_GW,
    P_TRIM,
    P_DT,
    P_V0,
    P_KI,
    P_AIMAX,
    P_EIMAX,
) = (
    0,
    1,
    2,
    5,
    8,
    11,
    14,
    15,
    16,
    17,
    18,
    19,
    20,
    23,
    26,
    29,
    32,
    35,
    38,
    41,
    44,
    47,
    48,
    49,
    50,
    51,
)
P_SIZE = 52
INTEGRAL_FADE_S = 1.0  # the position integral's fade time while the reference moves
# controller memory
M_THETA, M_TRIM, M_WPREV, M_WDOT, M_HAS_PREV, M_SZ, M_SW, M_AINT = 0, 3, 6, 9, 12, 13, 14, 17
M_SIZE = 19


@numba.njit(cache=True)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@numba.njit(cache=True)
def arc_update(
    P: np.ndarray,
    M: np.ndarray,
    ref: np.ndarray,
    position: np.ndarray,
    velocity_raw: np.ndarray,
    q: np.ndarray,
    omega: np.ndarray,
    v_sos: np.ndarray,
    v_state: np.ndarray,
    e_sos: np.ndarray,
    e_state: np.ndarray,
    adapt: bool,
    adapt_altitude: bool,
    out: np.ndarray,
) -> None:
    """The control law; ``out`` = (V_s, δV, V_b, σ) unclipped.

    ``ref`` = (position 3, velocity 3, acceleration 3, yaw, settle). Altitude:
    m·ṡ_z = K_z·V_s + Φ_zᵀ·Θ_z, s_z = ż − ż_eq, ż_eq = ż_r − k_sz·(z − z_r),
    K_z = K_u·cosφ·cosθ, Φ_z = [−(g + z̈_eq), −K_z, 1], Θ_z = [m, V_0, d_z]. Attitude:
    s_ω = ω − ω_eq, ω_eq = −k_R·e_R, e_R the error from the desired thrust direction and
    heading."""
    g = P[P_G]
    velocity = np.empty(3)
    _cascade_step(v_sos, v_state, velocity_raw, velocity)
    r = quat_to_matrix(q)

    # outer loop: desired acceleration → desired thrust direction; the integral of the
    # position error (as an acceleration, bounded) takes out a steady offset the trims leave;
    # it integrates only where the mission asks to settle on a point (the goal) and the
    # robot is near it, and fades elsewhere (the route, manoeuvres and the take-off phases
    # neither wind it up nor leave it stale)
    if adapt:
        settling = ref[10] > 0.5
        for k in range(2):
            error = ref[k] - position[k]
            if not settling:
                M[M_AINT + k] *= 1.0 - P[P_DT] / INTEGRAL_FADE_S
            elif abs(error) < P[P_EIMAX]:
                value = M[M_AINT + k] + P[P_DT] * P[P_KI] * error
                M[M_AINT + k] = min(max(value, -P[P_AIMAX]), P[P_AIMAX])
    ax = ref[6] + P[P_KP] * (ref[0] - position[0]) + P[P_KV] * (ref[3] - velocity[0])
    ay = ref[7] + P[P_KP + 1] * (ref[1] - position[1]) + P[P_KV + 1] * (ref[4] - velocity[1])
    ax += M[M_AINT]
    ay += M[M_AINT + 1]
    horizontal = math.hypot(ax, ay)
    if horizontal > P[P_AMAX]:
        ax *= P[P_AMAX] / horizontal
        ay *= P[P_AMAX] / horizontal
    norm = math.sqrt(ax * ax + ay * ay + g * g)
    t0, t1, t2 = ax / norm, ay / norm, g / norm
    if math.acos(min(1.0, t2)) > P[P_TILT]:
        h = max(1e-9, math.hypot(t0, t1))
        t0 = math.sin(P[P_TILT]) * t0 / h
        t1 = math.sin(P[P_TILT]) * t1 / h
        t2 = math.cos(P[P_TILT])

    # altitude ARC: m·ṡ_z = K_z·V_s + Φᵀ·(m, V_0, d)
    k_s = P[P_KS]
    e_z = position[2] - ref[2]
    e_zdot = velocity[2] - ref[5]
    s_z = velocity[2] - (ref[5] - k_s * e_z)
    z_ddot_eq = ref[8] - k_s * e_zdot
    k_z = P[P_KU] * max(0.3, r[2, 2])
    phi0, phi1, phi2 = -(g + z_ddot_eq), -k_z, 1.0
    theta = M[M_THETA : M_THETA + 3]
    u_z = -(phi0 * theta[0] + phi1 * theta[1] + phi2 * theta[2]) - P[P_KLZ] * s_z
    u_z += robust_term(s_z, P[P_HZ], P[P_EZ])
    out[0] = u_z / k_z
    if adapt and adapt_altitude:
        for k, phi in enumerate((phi0, phi1, phi2)):
            value = theta[k] + P[P_DT] * P[P_GZ + k] * phi * s_z
            theta[k] = project(value, P[P_THMIN + k], P[P_THMAX + k])
    M[M_SZ] = s_z

    # attitude ARC: desired frame (thrust direction, heading), error e_R, rate loop on s_ω
    yaw = ref[9]
    b20, b21, b22 = _cross(t0, t1, t2, math.cos(yaw), math.sin(yaw), 0.0)
    n = math.sqrt(b20 * b20 + b21 * b21 + b22 * b22)
    b20, b21, b22 = b20 / n, b21 / n, b22 / n
    b10, b11, b12 = _cross(b20, b21, b22, t0, t1, t2)
    d = np.empty((3, 3))
    d[0, 0], d[1, 0], d[2, 0] = b10, b11, b12
    d[0, 1], d[1, 1], d[2, 1] = b20, b21, b22
    d[0, 2], d[1, 2], d[2, 2] = t0, t1, t2
    e_mat = d.T @ r - r.T @ d
    e_raw = np.empty(3)
    e_raw[0] = 0.5 * e_mat[2, 1]
    e_raw[1] = 0.5 * e_mat[0, 2]
    e_raw[2] = 0.5 * e_mat[1, 0]
    e_r = np.empty(3)
    _cascade_step(e_sos, e_state, e_raw, e_r)
    inertia = P[P_I : P_I + 3]
    iw0, iw1, iw2 = inertia[0] * omega[0], inertia[1] * omega[1], inertia[2] * omega[2]
    gyro0, gyro1, gyro2 = _cross(omega[0], omega[1], omega[2], iw0, iw1, iw2)
    gyroscopic = (gyro0, gyro1, gyro2)
    for k in range(3):
        omega_eq = -P[P_KATT + k] * e_r[k]
        if M[M_HAS_PREV] > 0.0:
            raw = (omega_eq - M[M_WPREV + k]) / P[P_DT]
            M[M_WDOT + k] += 0.2 * (raw - M[M_WDOT + k])
        M[M_WPREV + k] = omega_eq
        s_w = omega[k] - omega_eq
        torque = inertia[k] * M[M_WDOT + k] + gyroscopic[k] - M[M_TRIM + k]
        torque += robust_term(s_w, P[P_HW + k], P[P_EW + k]) - P[P_KLW + k] * s_w
        out[1 + k] = torque / P[P_KW + k]
        if adapt:
            value = M[M_TRIM + k] + P[P_DT] * P[P_GW + k] * s_w
            M[M_TRIM + k] = project(value, -P[P_TRIM + k], P[P_TRIM + k])
        M[M_SW + k] = s_w
    M[M_HAS_PREV] = 1.0


def pack_controller_params(params: FlightParams) -> np.ndarray:
    m, alt, att, pos = params.model, params.altitude, params.attitude, params.position
    P = np.zeros(P_SIZE)
    P[P_G] = m.gravity_m_s2
    P[P_KU] = m.thrust_per_volt_n_per_v
    P[P_V0] = m.thrust_offset_v
    P[P_I : P_I + 3] = m.inertia_kg_m2
    P[P_KW : P_KW + 3] = (
        m.roll_torque_n_m_per_v,
        m.pitch_torque_n_m_per_v,
        m.yaw_torque_n_m_per_split,
    )
    P[P_KP : P_KP + 3] = pos.k_position_per_s2
    P[P_KV : P_KV + 3] = pos.k_velocity_per_s
    P[P_AMAX] = pos.max_accel_m_s2
    P[P_KI] = pos.k_integral_per_s3
    P[P_AIMAX] = pos.max_integral_accel_m_s2
    P[P_EIMAX] = pos.integral_band_m
    P[P_TILT] = att.max_tilt_rad
    P[P_KS] = alt.k_surface_per_s
    P[P_KLZ] = alt.k_linear_n_s_per_m
    P[P_HZ] = alt.h_bound_n
    P[P_EZ] = alt.epsilon_n_m_s
    P[P_GZ : P_GZ + 3] = alt.gamma
    P[P_THMIN : P_THMIN + 3] = alt.theta_min
    P[P_THMAX : P_THMAX + 3] = alt.theta_max
    P[P_KATT : P_KATT + 3] = att.k_attitude_per_s
    P[P_KLW : P_KLW + 3] = att.k_linear_n_m_s
    P[P_HW : P_HW + 3] = att.h_bound_n_m
    P[P_EW : P_EW + 3] = att.epsilon_n_m_s
    P[P_GW : P_GW + 3] = att.gamma
    P[P_TRIM : P_TRIM + 3] = att.trim_bound_n_m
    P[P_DT] = 1.0 / params.rates.control_hz
    return P


class AdaptiveRobustController:
    """ARC for altitude and attitude/lateral/heading; call `update` at the control rate."""

    def __init__(self, params: FlightParams) -> None:
        self.params = params
        m = params.model
        self.dt = 1.0 / params.rates.control_hz
        self.k_omega = np.array(
            [m.roll_torque_n_m_per_v, m.pitch_torque_n_m_per_v, m.yaw_torque_n_m_per_split]
        )
        self._P = pack_controller_params(params)
        self._M = np.zeros(M_SIZE)
        self._M[M_THETA : M_THETA + 3] = (m.mass_kg, m.thrust_offset_v, 0.0)
        # the body rocks at the wingbeat: its velocity and attitude error are filtered
        # (notches at the wingbeat frequency and its harmonic, then a low-pass)
        rate = params.rates
        self._velocity_filter = wingbeat_rejection(
            m.flap_frequency_hz, rate.control_hz, 3, rate.rate_filter_hz
        )
        self._attitude_filter = wingbeat_rejection(
            m.flap_frequency_hz, rate.control_hz, 3, rate.rate_filter_hz
        )
        self._ref = np.zeros(11)
        self._out = np.zeros(4)
        self.adapting = True
        self.adapting_altitude = True
        self.attitude_first = False

    @property
    def state(self) -> ControlState:
        M = self._M
        return ControlState(
            theta_z=M[M_THETA : M_THETA + 3].copy(),
            trims_n_m=M[M_TRIM : M_TRIM + 3].copy(),
            s_z=float(M[M_SZ]),
            s_w=M[M_SW : M_SW + 3].copy(),
        )

    @property
    def memory(self) -> np.ndarray:
        """Adapted parameters (m, V_0, d, trims) as a live array, for logging."""
        return self._M

    def update(
        self,
        reference: Reference,
        position_m: np.ndarray,
        velocity_m_s: np.ndarray,
        quat_wxyz: np.ndarray,
        omega_body_rad_s: np.ndarray,
    ) -> WingKinematics:
        ref = self._ref
        ref[0:3] = reference.position_m
        ref[3:6] = reference.velocity_m_s
        ref[6:9] = reference.accel_m_s2
        ref[9] = reference.yaw_rad
        ref[10] = 1.0 if reference.settle else 0.0
        for f in (self._velocity_filter, self._attitude_filter):
            f.prime(np.asarray(velocity_m_s) if f is self._velocity_filter else np.zeros(3))
        arc_update(
            self._P,
            self._M,
            ref,
            np.asarray(position_m, dtype=float),
            np.asarray(velocity_m_s, dtype=float),
            np.asarray(quat_wxyz, dtype=float),
            np.asarray(omega_body_rad_s, dtype=float),
            self._velocity_filter.sos,
            self._velocity_filter.state,
            self._attitude_filter.sos,
            self._attitude_filter.state,
            self.adapting,
            self.adapting_altitude,
            self._out,
        )
        o = self._out
        kinematics = WingKinematics(o[0], o[1], o[2], o[3]).clipped()
        # attitude before thrust: no wing driven beyond the stroke's stops (docs/model.md)
        most_v = self.params.model.stroke_stop_v - abs(kinematics.differential_v)
        if self.attitude_first and kinematics.amplitude_v > most_v:
            kinematics = replace(kinematics, amplitude_v=max(most_v, 0.0))
        return kinematics

"""The flight software's own parameters: what the robot's firmware knows and how it is tuned.

These are not the simulator's truth (``flapnav.params``): they are the nominal model the
controller and estimator carry, as on the real robot, with the source of each number. A
simulated robot with randomised masses, springs or motors flies with these same values;
the adaptive controller takes up the difference. Overridable from TOML like the robot's.
"""

from __future__ import annotations

from dataclasses import dataclass, field

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class ModelParams:
    """Nominal rigid-body and wing-kinematics model (identified on the simulated stand with
    ``tests/test_flight_model.py``, which re-measures each map and checks it within 20 %)."""

    mass_kg: float = 0.01245  # flappy URDF total
    inertia_kg_m2: Vec3 = (5.2e-6, 4.3e-6, 3.2e-6)  # about the centre of mass, body axes
    thrust_per_volt_n_per_v: float = 0.0215  # F_z = K_u·(V_s − V_0), stand, 10-11 V
    thrust_offset_v: float = 5.2  # V_0
    roll_torque_n_m_per_v: float = 1.19e-3  # K_φ: per volt of δV (flappy: 0.91e-3)
    pitch_torque_n_m_per_v: float = -1.4e-3  # K_θ: per volt of V_b (nose up for V_b > 0)
    yaw_torque_n_m_per_split: float = -3.1e-3  # K_ψ: per unit of σ
    flap_frequency_hz: float = 34.0
    gravity_m_s2: float = 9.81
    # the wing drive from which the stroke meets its stops and more drive lifts no more
    # (the simulated stand: 13.5 V at 2 c̄ over the ground, 15 V at 3.3 c̄; `flapnav stand`)
    stroke_stop_v: float = 14.0
    # wing geometry: the leading-edge spar from the shoulder (the stroke hinge, beside the
    # body axis) to the tip, in the stroke plane (flappy URDF: 70 mm wing, 13.95 mm shoulder)
    wing_length_m: float = 0.070
    shoulder_half_width_m: float = 13.95e-3
    # stroke amplitude (half of peak to peak) per volt of a wing's drive amplitude: the
    # resonant stroke is close to proportional (`flapnav stand --far --voltage 8..13`:
    # 47-75°, 5.8-5.9 °/V)
    stroke_amplitude_rad_per_v: float = 0.1025

    @property
    def hover_drive_v(self) -> float:
        """The drive amplitude whose thrust carries the weight (the thrust map), V."""
        return (
            self.thrust_offset_v + self.mass_kg * self.gravity_m_s2 / self.thrust_per_volt_n_per_v
        )


@dataclass(frozen=True)
class AltitudeGains:
    """Altitude ARC (the paper's, docs/model.md). Bounds: mass 11-18 g as flappy; V_0 and the
    disturbance force (ground effect, gusts, model error) bounded by the thrust map's spread."""

    k_surface_per_s: float = 4.0  # k_sz: ż_eq = ż_r − k·e_z
    k_linear_n_s_per_m: float = 0.60  # linear stabilising gain on s_z
    h_bound_n: float = 0.12  # h: bound on |Φᵀθ̃ + d|
    epsilon_n_m_s: float = 0.15  # ε: the robust term −h²·s/(4ε)
    gamma: Vec3 = (2e-4, 40.0, 2.0)  # adaptation rates for (m, V_0, d)
    theta_min: Vec3 = (0.011, 3.0, -0.05)
    theta_max: Vec3 = (0.018, 7.5, 0.05)


@dataclass(frozen=True)
class AttitudeGains:
    """Attitude / lateral / heading ARC: a rate loop on s_ω = ω − ω_eq with adaptive trims."""

    # The wings answer a change of kinematics only over a few wingbeats (a resonant
    # actuator), so the rate loop stays near 4 Hz and the attitude loop near 1.3 Hz.
    k_attitude_per_s: Vec3 = (8.0, 8.0, 4.0)  # ω_eq = −k·e_R
    k_linear_n_m_s: Vec3 = (2.2e-4, 1.3e-4, 0.3e-4)
    h_bound_n_m: Vec3 = (6e-4, 6e-4, 4e-4)
    epsilon_n_m_s: Vec3 = (0.1, 0.1, 0.1)
    # trim adaptation rates, N·m/(rad/s)/s: the trims are learnt in about k_linear/gamma
    # (0.07-0.09 s in roll and pitch) after the take-off; faster in pitch is a limit cycle
    gamma: Vec3 = (3e-3, 1.5e-3, 1e-3)
    # flappy's ±0.7/±0.25/±0.1 N·mm, widened: in roll, the fabrication tolerances' worst
    # corner (docs/plant.md) on a 10 % heavier robot needs about 1 N·mm at hover
    trim_bound_n_m: Vec3 = (1.2e-3, 0.6e-3, 0.4e-3)
    max_tilt_rad: float = 0.35


@dataclass(frozen=True)
class PositionGains:
    """Outer loop: desired acceleration from position and velocity error (and its integral)."""

    # 3 rad/s, damping 0.92: a third of the attitude loop's 8 rad/s
    k_position_per_s2: Vec3 = (9.0, 9.0, 0.0)
    k_velocity_per_s: Vec3 = (5.5, 5.5, 0.0)
    max_accel_m_s2: float = 2.0
    # integral of the horizontal position error where the mission settles on a point (the
    # goal): a steady offset (a heading error the yaw input cannot take out, out of ground
    # effect) is gone in about k_position / k_integral
    k_integral_per_s3: float = 1.0
    max_integral_accel_m_s2: float = 0.4
    integral_band_m: float = 0.15  # it integrates only errors smaller than this


@dataclass(frozen=True)
class EstimatorParams:
    """Complementary estimator: IMU prediction, delayed motion-capture correction."""

    mocap_delay_s: float = 0.030  # the motion-capture system's known latency
    position_bandwidth_rad_s: float = 8.0  # pole of the (p, v, accel-bias) observer
    attitude_bandwidth_rad_s: float = 3.0  # attitude correction toward the mocap pose
    # integral gain of the gyro-bias estimate, 1/s²: slow, so that motion-capture attitude
    # noise does not wander the bias (a wrong bias tilts the dead reckoning in a dropout)
    gyro_bias_gain_per_s2: float = 2.0
    rest_calibration_s: float = 0.5  # IMU biases from samples at rest before take-off
    accel_bias_std_m_s2: float = 0.02  # after in-flight estimation, for the uncertainty
    velocity_std_m_s: float = 0.01


@dataclass(frozen=True)
class RateParams:
    control_hz: float = 500.0  # paper / flappy
    onboard_hz: float = 2000.0
    rate_filter_hz: float = 25.0  # low-pass after the wingbeat notches


@dataclass(frozen=True)
class FlightParams:
    model: ModelParams = field(default_factory=ModelParams)
    altitude: AltitudeGains = field(default_factory=AltitudeGains)
    attitude: AttitudeGains = field(default_factory=AttitudeGains)
    position: PositionGains = field(default_factory=PositionGains)
    estimator: EstimatorParams = field(default_factory=EstimatorParams)
    rates: RateParams = field(default_factory=RateParams)

"""Robot and simulation parameters: frozen dataclasses with Purdue Hummingbird defaults.

Every number the simulator or the flight software uses lives here once. SI units inside
(metres, seconds, kilograms, radians, volts, amperes); the unit is in each field's name.
Sources: ``flappy`` = the Flappy simulator's configuration of the same robot (URDF and JSON
facts in ``shared/reference/flappy-facts.md``); ``paper`` = Tu et al., ICRA 2019; ``lit`` =
``shared/reference/literature-facts.md``; ``calibrated`` = chosen here so that the simulated
robot lands on the paper's measurements (each says which).

A TOML file overrides any subset: its tables and keys mirror the dataclass fields, e.g.

    [motor]
    resistance_ohm = 13.0

    [ground_effect]
    enabled = false
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from flapnav.params_check import check_params

Vec3 = tuple[float, float, float]
Inertia6 = tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class MassProperties:
    """Mass properties of one rigid link, in the link frame (left-side link for wings).

    ``inertia_kg_m2`` is (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) about the centre of mass.
    """

    mass_kg: float
    com_m: Vec3
    inertia_kg_m2: Inertia6


@dataclass(frozen=True)
class BodyParams:
    """Rigid links of the robot (flappy URDF ``flapper_sc_nominal``; total 12.45 g)."""

    torso: MassProperties = MassProperties(
        10.9067e-3,
        (0.1797e-3, 0.0008e-3, -1.3998e-3),
        (4238.1285e-9, 3970.1646e-9, 2440.9505e-9, -76.8896e-9, 16.5500e-9, 0.3011e-9),
    )
    leading_edge: MassProperties = MassProperties(
        0.7081e-3,
        (-0.2837e-3, 3.3023e-3, -6.3984e-3),
        (132.8411e-9, 47.7258e-9, 90.6904e-9, -0.0416e-9, -0.4990e-9, 12.5149e-9),
    )
    wing: MassProperties = MassProperties(
        0.0626e-3,
        (0.0024e-3, 37.3242e-3, -9.8917e-3),
        (21.4402e-9, 2.2204e-9, 19.2209e-9, 0.0, -0.0001e-9, 0.1968e-9),
    )
    # Collision shape of the torso: a box around the electronics and gearboxes.
    torso_half_size_m: Vec3 = (0.012, 0.010, 0.014)
    torso_center_m: Vec3 = (0.0, 0.0, -0.002)
    # Landing gear: a ring under the torso (paper: 12 cm), made of capsule segments.
    landing_ring_diameter_m: float = 0.12
    landing_ring_height_m: float = -0.020  # ring plane below the body origin
    landing_ring_tube_radius_m: float = 0.0015
    landing_ring_segments: int = 12
    landing_strut_count: int = 4

    @property
    def total_mass_kg(self) -> float:
        return self.torso.mass_kg + 2.0 * (self.leading_edge.mass_kg + self.wing.mass_kg)

    @property
    def gear_drop_m(self) -> float:
        """From the body origin down to the bottom of the landing ring."""
        return -self.landing_ring_height_m + self.landing_ring_tube_radius_m


@dataclass(frozen=True)
class WingParams:
    """Wing planform and the quasi-steady blade-element coefficients (flappy ``Wing``).

    Span moments are area-normalised: the integral of c(r)·r^k over the span equals
    ``mean_chord_m · length_m^(k+1) · r_kk``; the ``z_cp*`` moments weight the chordwise
    centre of pressure, ``z_rd`` the rotational damping.
    """

    length_m: float = 0.070
    mean_chord_m: float = 0.0212  # paper: c̄ = 21.2 mm
    thickness_m: float = 0.0008  # membrane (drawn only)
    spar_radius_m: float = 0.001  # leading-edge spar, the wing's collision shape
    r00: float = 0.999407407407407
    r11: float = 0.450820740740741
    r22: float = 0.284203623407408
    r33: float = 0.205833311654341
    z_cp0: float = 1.028078968449933
    z_cp1: float = 0.415846717980795
    z_cp2: float = 0.246352600140835
    z_rd: float = 1.174547978303502

    @property
    def center_of_pressure_span_m(self) -> float:
        """Spanwise centre of pressure from the wing hinge, R·r33/r22 (50.7 mm)."""
        return self.length_m * self.r33 / self.r22


@dataclass(frozen=True)
class AeroParams:
    """Quasi-steady coefficients (flappy ``Wing.cpp``, a robofly-type fit)."""

    air_density_kg_m3: float = 1.18009482370369
    # C_N(α) = a·sin2α·cosα + b·sinα + c·cos2α·sinα
    normal_coeff: Vec3 = (1.8, 1.95, -1.5)
    # chordwise CoP fraction d_cp(α) = p0 + p1·cosα + p3·cos3α + p5·cos5α
    cop_coeff: tuple[float, float, float, float] = (0.46, -0.332, -0.037, -0.013)
    rotational_damping_coeff: float = 5.0


@dataclass(frozen=True)
class GroundEffectParams:
    """Empirical in-ground-effect factors on the wing force (lit §2, shaped to the paper).

    With h̃ = clearance / c̄ (clearance from the wing's hinge line down to the surface below
    it, by ray cast): lift (the force component along the body's thrust axis) is scaled by
    1 + lift_gain·b((h̃ − lift_peak)/lift_width) − lift_reduction·b((h̃ −
    lift_reduction_center)/lift_reduction_width) and the in-stroke-plane component (drag,
    hence stroke load, hence motor current) by 1 − drag_reduction·b((h̃ − drag_trough) /
    drag_width), b(x) = exp(−x²/2), both tapered smoothly to nothing between
    ``fade_start_chords`` and ``fade_end_chords``. The paper's flights need the cycle-averaged
    current near 2.3 c̄ to sit well below its 3.3 c̄ value; through this motor at resonance a
    drag dip lowers the current only by raising the stroke amplitude, and so the lift (the
    35 % dip alone would raise the lift by 36 % at 2.3 c̄ at constant voltage). The lift
    reduction regime of flapping-wing ground effect (lit §2: enhancement, reduction,
    recovery) is centred on the drag trough with the trough's width and takes that back, so
    what remains is the lift enhancement the literature puts at +5-10 % near 3.3 c̄: on the
    stand the lift peaks at 3.3 c̄ (+8.5 % over far field at 10-12 V) and falls gently below
    it (+2-3 % at 1.9-2.3 c̄), the drag dips at 2.3 c̄, and the current falls ~3 % from far
    field to 3.3 c̄ and ~5 % more to 2.3 c̄ (README, "Ground effect"). The lift's gradient
    with clearance below the peak is what a roll near the ground feels as a negative
    stiffness (the lower wing loses lift), so it is kept as gentle as the peak allows.
    """

    enabled: bool = True
    lift_gain: float = 0.07  # calibrated: lift peak +8.5 % at 3.3 c̄ on the stand (lit: 5-10 %)
    lift_peak_chords: float = 3.3  # paper
    lift_width_chords: float = 0.45
    drag_reduction: float = 0.35  # calibrated: the current signature (docstring)
    drag_trough_chords: float = 2.3  # paper
    drag_width_chords: float = 0.75
    # the "reduction" regime of flapping-wing ground effect (Lu et al. 2016: enhancement,
    # reduction, recovery as the wing nears the ground): less lift below the 3.3 c̄ peak
    lift_reduction: float = 0.25  # calibrated: cancels the drag dip's stroke-driven lift
    lift_reduction_center_chords: float = 2.3  # on the drag trough, with its width
    lift_reduction_width_chords: float = 0.75
    fade_start_chords: float = 4.5
    fade_end_chords: float = 5.5  # lit: no effect beyond ~5 c̄ (1.5 R)
    max_ray_m: float = 1.0  # rays longer than this see no ground


@dataclass(frozen=True)
class JointParams:
    """Stroke and passive-pitch hinges (flappy URDF and ``mav_config_list``)."""

    shoulder_half_width_m: float = 13.95e-3
    stroke_plane_height_m: float = 18.9913e-3
    stroke_spring_n_m_per_rad: float = 0.013384289
    stroke_mid_rad: float = 0.0
    stroke_limit_rad: float = 1.63
    pitch_limit_rad: float = math.radians(45.0)
    pitch_damping_n_m_s_per_rad: float = 1e-9
    # Constraint time constant of the pitch stops and stroke limits. MuJoCo's default
    # (0.02 s) lets the wing overshoot its ±45° stops to >100° at 34 Hz; 0.5 ms holds it.
    limit_time_constant_s: float = 5e-4
    limit_damping_ratio: float = 1.0


@dataclass(frozen=True)
class MotorParams:
    """Brushed DC motor + gearbox per wing (flappy ``Actuator``).

    Electrical: V − i·R = K·N·ψ̇ (no inductance); shaft: N·η·(K·i) drives the stroke, with the
    reflected rotor inertia η·J·N², viscous η·b·N² and Coulomb η·f·N losses on the hinge.
    """

    resistance_ohm: float = 12.4
    torque_constant_n_m_per_a: float = 1.75e-3
    gear_ratio: float = 10.0
    gearbox_efficiency: float = 0.9
    coulomb_friction_n_m: float = 2e-5
    viscous_damping_n_m_s_per_rad: float = 9.74e-9
    rotor_inertia_kg_m2: float = 7.03e-10
    driver_limit_v: float = 18.0  # flappy clamps each motor to ±18 V

    @property
    def torque_per_volt(self) -> float:
        """Hinge torque per volt at zero stroke rate, N·m/V."""
        return (
            self.gearbox_efficiency
            * self.gear_ratio
            * self.torque_constant_n_m_per_a
            / (self.resistance_ohm)
        )

    @property
    def back_emf_damping_n_m_s(self) -> float:
        """Hinge torque per stroke rate from back-EMF, N·m·s/rad."""
        k = self.torque_constant_n_m_per_a
        return self.gearbox_efficiency * self.gear_ratio**2 * k * k / self.resistance_ohm


@dataclass(frozen=True)
class CurrentSenseParams:
    """The sensed current: each driver's DC-bus current through its shunt, ADC-sampled.

    An H-bridge chops a supply bus of ``bus_voltage_v`` at duty d = V/V_bus; the bus current,
    averaged over a PWM period by the sense filter, is d·i_armature (negative while the
    resonant wing returns energy). The driver's own supply current (``quiescent_*_a``) flows
    through the same shunt. The shunt voltage is amplified and read by a 12-bit ADC with a
    mid-scale offset (bidirectional). Chosen values (README, "The sensed current"): an 18 V
    bus, the driver's ±18 V limit; quiescent currents calibrated so that the cycle-averaged
    currents at 3.3 c̄, 12 V land on the paper's fits (0.242 A left, 0.205 A right) — the
    paper's intercepts (0.062 A, 0.037 A) also say a constant current rides on each shunt,
    larger on the left (there the logic supply shares the shunt).
    """

    bus_voltage_v: float = 18.0
    quiescent_left_a: float = 0.057  # calibrated
    quiescent_right_a: float = 0.020  # calibrated
    shunt_ohm: float = 0.4  # paper
    amplifier_gain: float = 4.0  # ±1.03 A full scale, 0.5 mA per LSB
    adc_bits: int = 12
    adc_reference_v: float = 3.3
    noise_rms_a: float = 2e-3  # lit §5: ~3 mA rms raw, ENOB ≈ 10
    sample_rate_hz: float = 2000.0  # paper

    @property
    def full_scale_a(self) -> float:
        """Largest current magnitude the ADC represents (either sign)."""
        return 0.5 * self.adc_reference_v / (self.shunt_ohm * self.amplifier_gain)

    @property
    def lsb_a(self) -> float:
        return self.adc_reference_v / (2**self.adc_bits) / (self.shunt_ohm * self.amplifier_gain)


@dataclass(frozen=True)
class ImuParams:
    """IMU (gyro + accelerometer, body frame). White noise at the MPU-9250 datasheet's level
    over its ~184 Hz bandwidth (lit §5: 0.17 °/s, 0.05 m/s²) — not flappy's 3 °/s and
    0.5 m/s², which stood in for the flapping vibration that here comes from the physics.
    Per-flight biases as flappy draws them."""

    rate_hz: float = 1000.0
    gyro_noise_rad_s: float = math.radians(0.17)
    gyro_bias_std_rad_s: Vec3 = (0.02, 0.03, 0.015)
    accel_noise_m_s2: float = 0.05
    accel_bias_std_m_s2: Vec3 = (0.05, 0.05, 0.05)


@dataclass(frozen=True)
class MocapParams:
    """Motion capture of the torso pose (flappy ``sensor.py``; lit §5)."""

    rate_hz: float = 200.0
    delay_s: float = 0.030
    position_noise_m: float = 1e-4
    attitude_noise_rad: float = 0.005


@dataclass(frozen=True)
class ContactParams:
    """Contacts of the robot with world geometry (MuJoCo soft constraints).

    Wings: the leading-edge spar is the wing's collision shape (a capsule), and its contact is
    compliant and critically damped (1 ms time constant): the real wings are flexible
    membranes on thin carbon spars that bend around what they meet, so a strike loads the
    motor in the half-stroke that meets the wall and gives the body only a small push. A
    stiff, springy stop instead acts as a pole vault: at 60-80° of stroke the spar points at
    a wall ahead, the stroke has little leverage on the wall normal, and the stop throws the
    12 g body back at metres per second. Spar on wall friction 0.2. Landing gear and torso:
    critically damped, 2 ms, friction 0.3. Impedance (MuJoCo solimp d0, d_width, width): with
    the default 0.9-0.95 a tenth of the motor's drive leaks through the contact and the wing
    spears into the wall. World geoms carry a tiny ``solmix`` and the lowest friction so the
    robot part's parameters govern each contact (MuJoCo takes the larger friction of two
    geoms).
    """

    wing_time_constant_s: float = 1e-3
    wing_damping_ratio: float = 1.0
    wing_friction: float = 0.2
    body_time_constant_s: float = 2e-3
    body_damping_ratio: float = 1.0
    impedance: Vec3 = (0.99, 0.999, 0.001)
    friction: float = 0.3
    margin_m: float = 0.0


@dataclass(frozen=True)
class Terms:
    """Switches for every physics term (ablations). All on is the faithful robot."""

    aerodynamics: bool = True
    rotational_damping: bool = True
    wing_contact: bool = True
    gusts: bool = True
    sensor_noise: bool = True
    gravity: bool = True


@dataclass(frozen=True)
class SimParams:
    """Rates and the flapping frequency."""

    physics_dt_s: float = 1e-4  # 10 kHz, as flappy
    onboard_rate_hz: float = 2000.0  # the STM32 loop and current sampling (paper)
    flap_frequency_hz: float = 34.0  # paper
    gravity_m_s2: float = 9.81

    @property
    def steps_per_tick(self) -> int:
        return round(1.0 / (self.physics_dt_s * self.onboard_rate_hz))


@dataclass(frozen=True)
class RobotParams:
    """Everything the plant needs to know about the robot."""

    body: BodyParams = field(default_factory=BodyParams)
    wing: WingParams = field(default_factory=WingParams)
    aero: AeroParams = field(default_factory=AeroParams)
    ground_effect: GroundEffectParams = field(default_factory=GroundEffectParams)
    joints: JointParams = field(default_factory=JointParams)
    motor: MotorParams = field(default_factory=MotorParams)
    current_sense: CurrentSenseParams = field(default_factory=CurrentSenseParams)
    imu: ImuParams = field(default_factory=ImuParams)
    mocap: MocapParams = field(default_factory=MocapParams)
    contact: ContactParams = field(default_factory=ContactParams)
    terms: Terms = field(default_factory=Terms)
    sim: SimParams = field(default_factory=SimParams)


def with_payload(params: RobotParams, payload_kg: float) -> RobotParams:
    """The robot carrying ``payload_kg`` more in its torso (at the torso's centre of mass, its
    inertia scaled with the mass): hover then needs more drive (nominal about 9.2 V; about
    11 V with 4 g, 12.7-13.7 V with 8 g)."""
    torso = params.body.torso
    scale = (torso.mass_kg + payload_kg) / torso.mass_kg
    heavier = replace(
        torso,
        mass_kg=torso.mass_kg + payload_kg,
        inertia_kg_m2=tuple(v * scale for v in torso.inertia_kg_m2),
    )
    return replace(params, body=replace(params.body, torso=heavier))


def rest_stroke_plane_height_m(params: RobotParams) -> float:
    """Height of the stroke plane above the ground when the robot stands on its gear."""
    return params.body.gear_drop_m + params.joints.stroke_plane_height_m


def load_params(path: str | Path | None = None) -> RobotParams:
    """Defaults, overridden by the TOML file at ``path`` if given (validated, see config)."""
    from flapnav.config import override_dataclass, read_toml

    params = RobotParams()
    if path is None:
        return params
    table = read_toml(path)
    return check_params(override_dataclass(params, table, file=str(path)), str(path))

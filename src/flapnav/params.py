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

import functools
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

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
    # Landing gear: a ring under the torso (paper: 12 cm); it collides as one cylinder, its
    # convex hull, and is drawn as a polygonal torus of landing_ring_segments sides with struts.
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
    """Ground effect: fitted factors on each wing's force, along the normal of the surface below.

    With h̃ = clearance / c̄ (the perpendicular distance from the wing's ray origin — hinge
    line at the spanwise centre of pressure — to the surface straight below it, so a ramp or a
    step edge counts), the wing's force component along that surface's normal is scaled by
    k_n(h̃) and the rest (in the surface plane: the stroke's drag, hence the motor's load) by
    k_t(h̃), each 1 + taper(h̃)·Σ_j a_j·b((h̃ − c_j)/w), b(x) = exp(−x²/2), centres c_j =
    ``basis_first_chords`` + j·``basis_spacing_chords``, tapered smoothly to exactly 1 between
    ``fade_start_chords`` and ``fade_end_chords``. The weights a_j are fitted at fixed wing
    kinematics (independent of the motor) by ``flapnav calibrate ground-effect`` to the
    tabulated targets ``flapnav/data/ground_effect_targets.csv`` (sources in that file and
    docs/plant.md) and shipped in ``flapnav/data/ground_effect_fit.json``, which these defaults
    read. The clearance the wake feels lags the geometric one by ``wake_lag_s`` (first order;
    the wake needs about a wingbeat to reach the ground and come back) when
    ``wake_lag_enabled``.
    """

    enabled: bool = True
    normal_weights: tuple[float, ...] = field(default_factory=lambda: _ge_fit("normal_weights"))
    tangential_weights: tuple[float, ...] = field(
        default_factory=lambda: _ge_fit("tangential_weights")
    )
    basis_first_chords: float = field(default_factory=lambda: _ge_fit("basis_first_chords"))
    basis_spacing_chords: float = field(default_factory=lambda: _ge_fit("basis_spacing_chords"))
    basis_width_chords: float = field(default_factory=lambda: _ge_fit("basis_width_chords"))
    fade_start_chords: float = field(default_factory=lambda: _ge_fit("fade_start_chords"))
    fade_end_chords: float = field(default_factory=lambda: _ge_fit("fade_end_chords"))
    wake_lag_enabled: bool = True
    wake_lag_s: float = 1.0 / 34.0  # one wingbeat (lit: the wake's round trip, ~1 wingbeat)
    max_ray_m: float = 1.0  # rays longer than this see no ground


@functools.cache
def _ge_fit_table() -> dict:
    """The shipped ground-effect fit (``flapnav/data/ground_effect_fit.json``), read once."""
    import json
    from importlib import resources

    text = resources.files("flapnav").joinpath("data/ground_effect_fit.json").read_text()
    return json.loads(text)


def _ge_fit(key: str):
    """A value of the shipped ground-effect fit (``flapnav/data/ground_effect_fit.json``)."""
    value = _ge_fit_table()[key]
    return tuple(float(v) for v in value) if isinstance(value, list) else float(value)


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
    """Brushed DC motor + gearbox per wing: the winding re-identified from the paper's currents.

    Electrical: V − i·R(T) = K·N·ψ̇ (no inductance: its time constant, ~L/R ≈ 20 µs, is far
    below a wingbeat); shaft: N·η·(K·i) drives the stroke, with the reflected rotor inertia
    η·J·N², viscous η·b·N² and Coulomb η·f·N losses on the hinge. Flappy's winding (1.75
    mN·m/A, 12.4 Ω) draws a mean |i| of 0.36 A at 12 V, half again the paper's 0.24 A, and its
    slope is 2.4× the paper's: ``calibrated`` here is the winding (K, R at 25 °C) and the
    no-load friction f, found by ``docs/plant.md``'s grid (rotor inertia and gear as flappy, so
    the 34 Hz resonance stays) so that the on-time shunt reading at 3.3 c̄ lands on the paper's
    fits at 10-15 V with the far-field lift on Flappy's map. f = 2.25e-4 N·m is a no-load
    current f/K ≈ 64 mA, within the 30-80 mA of 8-10 mm coreless gearmotors.
    """

    resistance_ohm: float = 8.0  # calibrated, at the thermal model's reference 25 °C
    torque_constant_n_m_per_a: float = 3.5e-3  # calibrated
    gear_ratio: float = 10.0  # flappy
    gearbox_efficiency: float = 0.9  # flappy
    coulomb_friction_n_m: float = 2.25e-4  # calibrated (no-load current 64 mA)
    viscous_damping_n_m_s_per_rad: float = 9.74e-9  # flappy
    rotor_inertia_kg_m2: float = 7.03e-10  # flappy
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
class ThermalParams:
    """Two-node thermal model of each motor: winding → housing → ambient.

    Copper loss i²·R heats the winding (capacity C_w = τ_w/R_w-h) that passes it to the
    housing (C_h = τ_h/R_h-a) and on to the air; R(T) = R_25·(1 + α·(T_w − 25 °C)), copper α =
    0.393 %/K (IEC 60028). Thermal resistances and time constants: typical of 8-10 mm coreless
    motors (maker datasheets, e.g. Maxon RE 10: winding-housing ~15 K/W, housing-ambient
    ~45 K/W, τ ~4 s / ~110 s; recalled, not verified). At ~0.3 W of copper loss per motor the
    winding settles ~20 K above ambient: R +8 %.
    """

    enabled: bool = True
    ambient_c: float = 25.0
    copper_coefficient_per_k: float = 0.00393
    reference_temperature_c: float = 25.0
    winding_to_housing_k_per_w: float = 15.0
    housing_to_ambient_k_per_w: float = 45.0
    winding_time_constant_s: float = 4.0
    housing_time_constant_s: float = 110.0


@dataclass(frozen=True)
class RippleParams:
    """Brush commutation ripple in the winding current.

    A brushed motor with n commutator segments (odd) makes 2n current pulses per rotor turn:
    i·(1 + a·cos(2n·θ_rotor + φ)), θ_rotor = N·ψ. Small coreless motors have 3-5 segments and
    5-15 % ripple (the range that ripple-counting position sensing relies on; lit). At 12 V the
    rotor peaks near 3000 rad/s: ripple up to ~2.9 kHz, swept through 0 twice a wingbeat; the
    2 kHz ADC folds the part above 1 kHz back into 0-1 kHz (after the anti-alias RC of
    ``CurrentSenseParams``). The torque ripple is not fed back (the wing's inertia filters a
    kHz torque to nothing).
    """

    enabled: bool = True
    pulses_per_turn: int = 6  # 3 segments
    relative_amplitude: float = 0.08
    phase_rad: float = 0.0  # the commutator's angle at zero stroke (per robot)


@dataclass(frozen=True)
class SupplyParams:
    """The drivers' bus: a battery seen through its converter, with internal resistance.

    The firmware sets each H-bridge's duty for the nominal ``bus_voltage_v``, so a sagging
    bus scales the drive: V_applied = V_cmd·V_bus/V_nominal. V_bus = V_open − R_src·I_bus,
    with I_bus the drivers' and logic's draw; V_open falls with the charge drawn. Defaults: a
    1S LiPo (3.7 V, 300 mAh, ~50 mΩ) through a fixed-ratio ×4.9 converter to 18 V: bus-side
    source resistance 0.05·4.9² ≈ 1.2 Ω (a 3 % sag at the wingbeat's peak draw); 0.5 V of
    cell over its useful 1080 C → 2.45 V of bus over 220 C, 0.011 V per bus coulomb.
    """

    enabled: bool = True
    bus_voltage_v: float = 18.0  # nominal (the driver's ±18 V limit)
    source_resistance_ohm: float = 1.2
    discharge_v_per_c: float = 0.011


@dataclass(frozen=True)
class AeroVariabilityParams:
    """Cycle-to-cycle aerodynamic variability: each wing's force × (1 + σ·x(t)).

    x is an Ornstein-Uhlenbeck process of unit variance and correlation time ~one wingbeat
    (unsteady wake and flexible-wing variability). σ = 2 % of force gives ~1 % of cycle-mean
    current, the 0.5-1 % that lit §5 puts on real wingbeats.
    """

    enabled: bool = True
    force_std: float = 0.02
    correlation_time_s: float = 1.0 / 34.0


@dataclass(frozen=True)
class FabricationParams:
    """One robot's fabrication asymmetry between wings and half-strokes (paper: it calibrates
    each wing and half-stroke). Each *_asymmetry x makes the left value ×(1 + x) and the right
    ×(1 − x). Defaults: a robot built like flappy's identified "trim" one (resistances 14.78
    / 13.76 Ω: ±3.6 %; springs 0.01336 / 0.01330: ±0.2 %; stroke mid-points 0.03-0.04 rad)
    with the left wing the stronger as the paper's; pitch stops glued 0.5° off (Flappy's yaw
    trim, 0.1 N·mm); wing forces
    ±2 % (hand-cut membranes)."""

    enabled: bool = True
    resistance_asymmetry: float = -0.036
    torque_constant_asymmetry: float = 0.0
    spring_asymmetry: float = 0.002
    force_asymmetry: float = 0.02
    stroke_mid_left_rad: float = 0.035
    stroke_mid_right_rad: float = 0.03
    pitch_stop_mid_left_rad: float = -0.0085
    pitch_stop_mid_right_rad: float = 0.0085


@dataclass(frozen=True)
class CurrentSenseParams:
    """The sensed current: each driver's shunt, sampled in the PWM on-time, through the ADC.

    Hypothesis (docs/plant.md): each H-bridge's low-side shunt carries the winding current
    during the on-time; the STM32 samples it there (centre-aligned PWM, the usual practice on
    small motor drivers), so it reads sgn(V)·i — about |i|: negative only while the winding
    pushes against the drive. ``bus_reading`` True instead reads the DC-bus current, the
    PWM-averaged duty·i (on a 18 V bus its slope with voltage cannot match the paper's). The
    logic (STM32, IMU, radio) draws ``logic_supply_left_a`` through the left shunt: the
    paper's intercepts differ by 25 mA and its lines by 35-40 mA at 10-15 V (STM32F4 at full
    speed 30-40 mA). A first-order RC at ``anti_alias_corner_hz`` sits before the ADC: the
    usual anti-alias design for a 2 kHz sampler puts it at half the Nyquist frequency, where it
    still passes the half-stroke currents' harmonics (≤ 200 Hz) within 7 %; a corner above
    Nyquist (a PWM-edge filter alone, 3 kHz) lets the 1-3 kHz commutation ripple alias into
    ±3 % swings of the cycle-mean current, beating at 2000/34 Hz's fractional part (every
    5.6 wingbeats), three times the 0.5-1 % lit §5 puts on real wingbeats. The shunt voltage
    is amplified and read by a 12-bit ADC with a mid-scale offset (bidirectional).
    """

    bus_reading: bool = False
    logic_supply_left_a: float = 0.037  # calibrated within the physical 25-40 mA (paper)
    anti_alias_corner_hz: float = 500.0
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
    # The spar's tip yields along the span when pressed end-on (it bows): a light tip
    # segment on a sprung slide. Mass, kg: the outer spar, taken out of the leading-edge
    # link so the stroke's inertia is unchanged; stiffness, N/m: a 1 mm carbon spar's tip in
    # bending, 3EI/L³ (E 135 GPa, L 70 mm); travel, m: how far it bows before it buckles.
    spar_tip_mass_kg: float = 2e-5
    spar_yield_stiffness_n_per_m: float = 60.0
    spar_yield_m: float = 0.015
    wing_friction: float = 0.2
    body_time_constant_s: float = 2e-3
    body_damping_ratio: float = 1.0
    impedance: Vec3 = (0.99, 0.999, 0.001)
    friction: float = 0.3
    margin_m: float = 0.0


@dataclass(frozen=True)
class Terms:
    """Switches for every physics term (ablations). All on is the faithful robot. The
    disturbances of the sensed current switch in their own tables (``thermal``, ``ripple``,
    ``supply``, ``aero_variability``, ``fabrication``: ``enabled``); ``disturbances`` False
    turns them all off at once."""

    aerodynamics: bool = True
    rotational_damping: bool = True
    wing_contact: bool = True
    gusts: bool = True
    sensor_noise: bool = True
    gravity: bool = True
    disturbances: bool = True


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


def _offset_inertia(mass_kg: float, com_m) -> np.ndarray:
    """What a point mass at ``com_m`` adds to an inertia about the origin (parallel axes)."""
    c = np.asarray(com_m, dtype=float)
    return mass_kg * (c @ c * np.eye(3) - np.outer(c, c))


def _about_origin(props: MassProperties) -> np.ndarray:
    """The inertia matrix of a link about its frame's origin."""
    ixx, iyy, izz, ixy, ixz, iyz = props.inertia_kg_m2
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    return inertia + _offset_inertia(props.mass_kg, props.com_m)


def without(link: MassProperties, part: MassProperties) -> MassProperties:
    """What is left of ``link`` once ``part`` (same frame) is taken out of it."""
    mass = link.mass_kg - part.mass_kg
    if mass <= 0.0:
        raise ValueError("the part is not inside the link: no mass or inertia left")
    c = (link.mass_kg * np.asarray(link.com_m) - part.mass_kg * np.asarray(part.com_m)) / mass
    left = _about_origin(link) - _about_origin(part) - _offset_inertia(mass, c)
    if np.linalg.eigvalsh(left).min() <= 0.0:
        raise ValueError("the part is not inside the link: no mass or inertia left")
    inertia = (left[0, 0], left[1, 1], left[2, 2], left[0, 1], left[0, 2], left[1, 2])
    return MassProperties(mass, tuple(float(v) for v in c), tuple(float(v) for v in inertia))


def spar_tip(params: RobotParams) -> MassProperties:
    """The spar's tip segment (left wing's frame): a thin rod along the span."""
    m, length, r = params.contact.spar_tip_mass_kg, params.wing.length_m, params.wing.spar_radius_m
    across = m * length * length / 12.0
    return MassProperties(m, (0.0, 0.5 * length, 0.0), (across, 0.5 * m * r * r, across, 0, 0, 0))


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
    thermal: ThermalParams = field(default_factory=ThermalParams)
    ripple: RippleParams = field(default_factory=RippleParams)
    supply: SupplyParams = field(default_factory=SupplyParams)
    aero_variability: AeroVariabilityParams = field(default_factory=AeroVariabilityParams)
    fabrication: FabricationParams = field(default_factory=FabricationParams)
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

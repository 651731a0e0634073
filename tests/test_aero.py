"""Tests of flapnav.sim.aero: the quasi-steady wing force and the ground-effect factors.

What they prove:

- ``wing_force`` integrates ½·ρ·c(r)·C_N(α)·|v(r)|² over the span in closed form: for a wing
  swept about its stroke axis the normal force is ½·ρ·c̄·C_N(90°)·ω²·R³·r22, for a translating
  wing ½·ρ·c̄·C_N(α)·V²·R·r00; it opposes the normal velocity, acts at the spanwise centre of
  pressure R·r33/r22 and d_cp(α)·c̄ (z_cp-weighted) behind the leading edge; it vanishes for
  flow along the chord (α = 0) and grows with the square of the speed; the wing drag is the
  force against the motion of the centre of pressure; the rotational damping moment opposes
  the pitch rate, quadratically.
- Ground effect scales the force's component along the surface normal by k_normal and the
  rest by k_tangent (over a 20° ramp as over flat ground), and each wing's force by its
  factor; ``ground_effect_factors`` (the shipped fit) has its normal factor's peak at
  3.3 ± 0.1 c̄ (+7.3 %), its tangential minimum at 2.3 c̄ (−25 %), is exactly neutral from
  ``fade_end_chords`` on, for an infinite clearance and when disabled, and is the fit of the
  shipped target table (``flapnav calibrate ground-effect`` regenerates the shipped JSON).
- Through the plant, switching the aerodynamics off removes lift and wing drag on the stand.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from flapnav.params import GroundEffectParams, RobotParams, Terms
from flapnav.sim.aero import F_OUT_STRIDE, ground_effect_factors, pack_params, wing_force
from flapnav.sim.ground_fit import factor_of, fit_ground_effect, read_targets
from flapnav.sim.rig import StandConfig

PARAMS = RobotParams()
WING = PARAMS.wing
AERO = PARAMS.aero
RHO_KG_M3 = AERO.air_density_kg_m3
CHORD_M = WING.mean_chord_m
LENGTH_M = WING.length_m
R_CP_M = LENGTH_M * WING.r33 / WING.r22
THRUST_AXIS = np.array([0.0, 0.0, 1.0])


def normal_coefficient(alpha_rad: float) -> float:
    """C_N(α) = a·sin2α·cosα + b·sinα + c·cos2α·sinα (params.AeroParams)."""
    a, b, c = AERO.normal_coeff
    return (
        a * math.sin(2 * alpha_rad) * math.cos(alpha_rad)
        + b * math.sin(alpha_rad)
        + c * math.cos(2 * alpha_rad) * math.sin(alpha_rad)
    )


def chordwise_cop(alpha_rad: float) -> float:
    """d_cp(α) = p0 + p1·cosα + p3·cos3α + p5·cos5α (fraction of the chord behind the LE)."""
    p0, p1, p3, p5 = AERO.cop_coeff
    return (
        p0 + p1 * math.cos(alpha_rad) + p3 * math.cos(3 * alpha_rad) + p5 * math.cos(5 * alpha_rad)
    )


def left_wing_frame(pitch_rad: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(e_span, e_normal, e_chord) of the left wing at mid-stroke, pitched about its span."""
    c, s = math.cos(pitch_rad), math.sin(pitch_rad)
    return np.array([0.0, 1.0, 0.0]), np.array([c, 0.0, -s]), np.array([s, 0.0, c])


def call_wing_force(
    *,
    pitch_rad: float = 0.0,
    omega_rad_s=(0.0, 0.0, 0.0),
    v_hinge_m_s=(0.0, 0.0, 0.0),
    k_normal: float = 1.0,
    k_tangent: float = 1.0,
    ground_normal=(0.0, 0.0, 1.0),
    scale: float = 1.0,
    params: RobotParams = PARAMS,
) -> tuple[np.ndarray, float]:
    """``wing_force`` for the left wing hinged at the origin: (out[10], damping N·m)."""
    e_span, e_normal, e_chord = left_wing_frame(pitch_rad)
    out = np.zeros(F_OUT_STRIDE)
    damping = wing_force(
        np.zeros(3),
        e_span,
        e_normal,
        e_chord,
        np.asarray(omega_rad_s, dtype=float),
        np.asarray(v_hinge_m_s, dtype=float),
        THRUST_AXIS,
        np.asarray(ground_normal, dtype=float),
        k_normal,
        k_tangent,
        scale,
        pack_params(params),
        out,
    )
    return out, damping


# --- wing_force --------------------------------------------------------------------------


def test_wing_at_rest_in_still_air_feels_nothing() -> None:
    out, damping = call_wing_force()
    np.testing.assert_array_equal(out[0:3], 0.0)
    assert out[6] == 0.0 and out[7] == 0.0
    assert damping == 0.0


def test_swept_wing_normal_force_is_the_closed_form_span_integral() -> None:
    """Stroke at ω about −z (toward the head): α = 90°, F = ½ρc̄·C_N(90°)·ω²·R³·r22, along −x."""
    omega_rad_s = 300.0
    out, damping = call_wing_force(omega_rad_s=(0.0, 0.0, -omega_rad_s))
    dynamic_n_per_cn = 0.5 * RHO_KG_M3 * CHORD_M * omega_rad_s**2 * LENGTH_M**3 * WING.r22
    expected_n = dynamic_n_per_cn * normal_coefficient(math.pi / 2)
    force_n = out[0:3]
    assert force_n[0] == pytest.approx(-expected_n, rel=1e-9)
    assert abs(force_n[1]) < 1e-12 * expected_n and abs(force_n[2]) < 1e-12 * expected_n
    # the wing plane is vertical: no lift; the whole force resists the stroke
    assert abs(out[6]) < 1e-12
    assert out[7] == pytest.approx(expected_n, rel=1e-9)
    assert damping == 0.0  # no pitch rate


def test_swept_wing_force_acts_at_the_centre_of_pressure() -> None:
    out, _ = call_wing_force(omega_rad_s=(0.0, 0.0, -300.0))
    chordwise_m = CHORD_M * chordwise_cop(math.pi / 2) * WING.z_cp2 / WING.r22
    np.testing.assert_allclose(out[3:6], [0.0, R_CP_M, -chordwise_m], atol=1e-12)
    assert R_CP_M == pytest.approx(0.0507, abs=2e-4)  # params: 50.7 mm from the hinge
    assert 0.25 * CHORD_M < chordwise_m < 0.6 * CHORD_M


def test_force_is_quadratic_in_speed_and_opposes_the_motion() -> None:
    slow, _ = call_wing_force(omega_rad_s=(0.0, 0.0, -100.0))
    fast, _ = call_wing_force(omega_rad_s=(0.0, 0.0, -200.0))
    back, _ = call_wing_force(omega_rad_s=(0.0, 0.0, 200.0))
    np.testing.assert_allclose(fast[0:3], 4.0 * slow[0:3], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(back[0:3], -fast[0:3], rtol=1e-12, atol=1e-15)
    assert fast[7] > 0.0 and back[7] > 0.0  # drag resists the stroke either way


@pytest.mark.parametrize("pitch_deg", [10.0, 30.0, 45.0])
def test_translating_pitched_wing(pitch_deg: float) -> None:
    """Uniform flow over a wing pitched θ: α = 90° − θ, F = ½ρc̄·C_N(α)·V²·R·r00, with lift."""
    speed_m_s = 3.0
    pitch = math.radians(pitch_deg)
    out, _ = call_wing_force(pitch_rad=pitch, v_hinge_m_s=(speed_m_s, 0.0, 0.0))
    alpha = math.pi / 2 - pitch
    magnitude_n = (
        0.5 * RHO_KG_M3 * CHORD_M * normal_coefficient(alpha) * speed_m_s**2 * LENGTH_M * WING.r00
    )
    _, e_normal, _ = left_wing_frame(pitch)
    np.testing.assert_allclose(out[0:3], -magnitude_n * e_normal, rtol=1e-9, atol=1e-15)
    # the wing, leading edge up-and-forward, is pushed up: lift = F·thrust axis > 0
    assert out[6] == pytest.approx(magnitude_n * math.sin(pitch), rel=1e-9)
    assert out[6] > 0.0
    # drag = the force component against the flow
    assert out[7] == pytest.approx(magnitude_n * math.cos(pitch), rel=1e-9)


def test_flow_along_the_chord_gives_no_force() -> None:
    out, _ = call_wing_force(v_hinge_m_s=(0.0, 0.0, 2.0))
    np.testing.assert_allclose(out[0:3], 0.0, atol=1e-15)


@pytest.mark.parametrize("ramp_deg", [0.0, 20.0])
def test_ground_effect_scales_the_components_along_and_across_the_surface_normal(
    ramp_deg: float,
) -> None:
    pitch = math.radians(30.0)
    flow = (3.0, 0.0, 0.0)
    ramp = math.radians(ramp_deg)
    normal = np.array([-math.sin(ramp), 0.0, math.cos(ramp)])
    plain, _ = call_wing_force(pitch_rad=pitch, v_hinge_m_s=flow)
    scaled, _ = call_wing_force(
        pitch_rad=pitch, v_hinge_m_s=flow, k_normal=1.2, k_tangent=0.8, ground_normal=normal
    )
    along_plain = plain[0:3] @ normal
    np.testing.assert_allclose(scaled[0:3] @ normal, 1.2 * along_plain, rtol=1e-12)
    across_plain = plain[0:3] - along_plain * normal
    across_scaled = scaled[0:3] - (scaled[0:3] @ normal) * normal
    np.testing.assert_allclose(across_scaled, 0.8 * across_plain, rtol=1e-12, atol=1e-15)
    assert scaled[6] == pytest.approx(scaled[0:3] @ THRUST_AXIS, rel=1e-12)  # lift: body axis
    assert scaled[7] < plain[7]


def test_wing_force_scale_multiplies_the_whole_force() -> None:
    flow = (3.0, 0.0, 0.0)
    plain, _ = call_wing_force(pitch_rad=0.5, v_hinge_m_s=flow)
    scaled, _ = call_wing_force(pitch_rad=0.5, v_hinge_m_s=flow, scale=1.03)
    np.testing.assert_allclose(scaled[0:3], 1.03 * plain[0:3], rtol=1e-12)
    np.testing.assert_allclose(scaled[3:6], plain[3:6], rtol=1e-12)


def test_rotational_damping_opposes_the_pitch_rate_quadratically() -> None:
    _, slow = call_wing_force(omega_rad_s=(0.0, 500.0, 0.0))  # pitch rate about +span
    _, fast = call_wing_force(omega_rad_s=(0.0, 1000.0, 0.0))
    _, reverse = call_wing_force(omega_rad_s=(0.0, -1000.0, 0.0))
    assert slow < 0.0
    assert fast == pytest.approx(4.0 * slow, rel=1e-12)
    assert reverse == pytest.approx(-fast, rel=1e-12)


# --- ground_effect_factors -----------------------------------------------------------------

GE = GroundEffectParams()
CONTEXT = pack_params(RobotParams())


def factors_over(clearances_chords: np.ndarray, context: np.ndarray = CONTEXT) -> np.ndarray:
    return np.array([ground_effect_factors(h * CHORD_M, context) for h in clearances_chords])


def test_normal_factor_peaks_at_3_3_chords_tangential_factor_bottoms_at_2_3() -> None:
    clearances = np.arange(0.5, 7.0, 0.01)
    factors = factors_over(clearances)
    normal, tangential = factors[:, 0], factors[:, 1]
    assert clearances[np.argmax(normal)] == pytest.approx(3.3, abs=0.1)
    assert normal.max() == pytest.approx(1.073, abs=0.005)  # lit: +5-10 % near 3.3 c̄
    assert clearances[np.argmin(tangential)] == pytest.approx(2.3, abs=0.05)
    assert tangential.min() == pytest.approx(0.75, abs=0.005)
    # reduction regime below the peak: back to about far field at the drag minimum
    assert normal[np.argmin(np.abs(clearances - 2.3))] == pytest.approx(0.97, abs=0.01)
    # in the stand's range the in-plane force falls near the ground (the fit rings by < 0.5 %)
    inside = clearances >= 1.5
    assert (tangential[inside] <= 1.005).all()


def test_the_shipped_factors_are_the_fit_of_the_shipped_targets() -> None:
    from importlib import resources

    data = resources.files("flapnav").joinpath("data")
    table = data.joinpath("ground_effect_targets.csv")
    fit = fit_ground_effect(str(table), "test")
    np.testing.assert_allclose(GE.normal_weights, fit["normal_weights"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(
        GE.tangential_weights, fit["tangential_weights"], rtol=1e-9, atol=1e-12
    )
    targets = read_targets(str(table))
    assert "Tu et al. ICRA 2019" in targets.source
    for weights, wanted in (
        (fit["normal_weights"], targets.normal_factor),
        (fit["tangential_weights"], targets.tangential_factor),
    ):
        np.testing.assert_allclose(factor_of(weights, targets.clearance_chords), wanted, atol=5e-3)
    kernel = factors_over(targets.clearance_chords)
    np.testing.assert_allclose(kernel[:, 0], factor_of(fit["normal_weights"],
                               targets.clearance_chords), rtol=1e-12)  # fmt: skip


def test_factors_are_neutral_far_from_ground() -> None:
    for h in (GE.fade_end_chords, GE.fade_end_chords + 1e-6, 7.0, 20.0, 1e6):
        assert ground_effect_factors(h * CHORD_M, CONTEXT) == (1.0, 1.0)
    assert ground_effect_factors(math.inf, CONTEXT) == (1.0, 1.0)


def test_factors_fade_smoothly_to_neutral() -> None:
    clearances = np.linspace(GE.fade_start_chords - 0.5, GE.fade_end_chords + 0.5, 400)
    factors = factors_over(clearances)
    step = np.abs(np.diff(factors, axis=0)).max()
    assert step < 2e-3  # no jump across the taper
    beyond = clearances >= GE.fade_end_chords
    np.testing.assert_array_equal(factors[beyond], 1.0)


def test_disabled_ground_effect_is_neutral_everywhere() -> None:
    off = pack_params(RobotParams(ground_effect=GroundEffectParams(enabled=False)))
    factors = factors_over(np.linspace(0.0, 8.0, 81), off)
    np.testing.assert_array_equal(factors, 1.0)


def test_factors_follow_their_parameters() -> None:
    count = len(GE.normal_weights)
    weights = [0.0] * count
    weights[4] = 0.1  # one bump at 1.0 + 4 × 0.5 = 3.0 c̄
    moved = dataclasses.replace(
        GE, normal_weights=tuple(weights), tangential_weights=tuple(-w for w in weights)
    )
    context = pack_params(RobotParams(ground_effect=moved))
    clearances = np.arange(0.5, 7.0, 0.01)
    factors = factors_over(clearances, context)
    assert clearances[np.argmax(factors[:, 0])] == pytest.approx(3.0, abs=0.011)
    assert clearances[np.argmin(factors[:, 1])] == pytest.approx(3.0, abs=0.011)
    assert factors[:, 0].max() == pytest.approx(1.1, rel=1e-3)


# --- through the plant (the passive-force callback) -----------------------------------------


def test_no_aerodynamics_means_no_lift_and_a_freer_stroke(stand_run) -> None:
    config = StandConfig(12.0, None, 40)
    with_aero = stand_run(config).summary
    params = dataclasses.replace(RobotParams(), terms=Terms(aerodynamics=False))
    without = stand_run(config, params).summary
    assert with_aero["lift_n"] > 0.1
    assert without["lift_n"] == 0.0
    assert without["wing_drag_n"] == 0.0
    # only back-EMF and friction damp the resonance: the stroke runs much wider
    assert without["stroke_amplitude_left_rad"] > 1.15 * with_aero["stroke_amplitude_left_rad"]

"""Domain randomisation of the simulated robot (the flight software keeps its nominal model).

Documented ranges (uniform). After Flappy's randomisation of the same robot: every link's mass
and inertia ×[0.9, 1.1], stroke springs ×[0.93, 1.07], motor resistance ×[1.0, 1.1] (wear and
heat only raise it), stroke mid-point ±0.05 rad. The disturbances of the sensed current
(docs/plant.md): ambient 15-35 °C and thermal resistances ×[0.8, 1.25]; commutation ripple
3-12 % at any commutator angle; wing-force variability 1-3 %; bus source resistance 0.6-2.4 Ω
(cells of 25-100 mΩ); fabrication asymmetry of resistance and torque constant ±5 % / ±3 %,
springs ±2 %, wing forces ±4 %, each wing's stroke mid-point ±0.05 rad and pitch-stop
mid-point ±0.02 rad (a yaw trim within ±0.25 N·mm, Flappy's ±0.1 N·mm widened). Each
draw comes from the generator passed in, in a fixed order (same seed, same robot).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from flapnav.params import MassProperties, RobotParams


@dataclass(frozen=True)
class RandomizationRanges:
    mass_scale: tuple[float, float] = (0.9, 1.1)
    spring_scale: tuple[float, float] = (0.93, 1.07)
    resistance_scale: tuple[float, float] = (1.0, 1.1)
    stroke_mid_rad: tuple[float, float] = (-0.05, 0.05)
    ambient_c: tuple[float, float] = (15.0, 35.0)
    thermal_resistance_scale: tuple[float, float] = (0.8, 1.25)
    ripple_amplitude: tuple[float, float] = (0.03, 0.12)
    force_std: tuple[float, float] = (0.01, 0.03)
    source_resistance_ohm: tuple[float, float] = (0.6, 2.4)
    resistance_asymmetry: tuple[float, float] = (-0.05, 0.05)
    torque_constant_asymmetry: tuple[float, float] = (-0.03, 0.03)
    spring_asymmetry: tuple[float, float] = (-0.02, 0.02)
    force_asymmetry: tuple[float, float] = (-0.04, 0.04)
    wing_mid_rad: tuple[float, float] = (-0.05, 0.05)
    pitch_stop_mid_rad: tuple[float, float] = (-0.02, 0.02)


def scaled(props: MassProperties, scale: float) -> MassProperties:
    """``props`` with its mass and inertia scaled by ``scale`` (its centre kept)."""
    return MassProperties(
        props.mass_kg * scale, props.com_m, tuple(v * scale for v in props.inertia_kg_m2)
    )


def randomize(
    params: RobotParams, rng: np.random.Generator, ranges: RandomizationRanges | None = None
) -> RobotParams:
    """A randomised copy of ``params``."""
    r = ranges or RandomizationRanges()
    body = params.body
    body = replace(
        body,
        torso=scaled(body.torso, rng.uniform(*r.mass_scale)),
        leading_edge=scaled(body.leading_edge, rng.uniform(*r.mass_scale)),
        wing=scaled(body.wing, rng.uniform(*r.mass_scale)),
    )
    joints = replace(
        params.joints,
        stroke_spring_n_m_per_rad=params.joints.stroke_spring_n_m_per_rad
        * rng.uniform(*r.spring_scale),
        stroke_mid_rad=params.joints.stroke_mid_rad + rng.uniform(*r.stroke_mid_rad),
    )
    motor = replace(
        params.motor,
        resistance_ohm=params.motor.resistance_ohm * rng.uniform(*r.resistance_scale),
    )
    thermal_scale = rng.uniform(*r.thermal_resistance_scale)
    thermal = replace(
        params.thermal,
        ambient_c=rng.uniform(*r.ambient_c),
        winding_to_housing_k_per_w=params.thermal.winding_to_housing_k_per_w * thermal_scale,
        housing_to_ambient_k_per_w=params.thermal.housing_to_ambient_k_per_w * thermal_scale,
    )
    ripple = replace(
        params.ripple,
        relative_amplitude=rng.uniform(*r.ripple_amplitude),
        phase_rad=rng.uniform(0.0, 2.0 * math.pi),
    )
    variability = replace(params.aero_variability, force_std=rng.uniform(*r.force_std))
    supply = replace(params.supply, source_resistance_ohm=rng.uniform(*r.source_resistance_ohm))
    fabrication = replace(
        params.fabrication,
        resistance_asymmetry=rng.uniform(*r.resistance_asymmetry),
        torque_constant_asymmetry=rng.uniform(*r.torque_constant_asymmetry),
        spring_asymmetry=rng.uniform(*r.spring_asymmetry),
        force_asymmetry=rng.uniform(*r.force_asymmetry),
        stroke_mid_left_rad=rng.uniform(*r.wing_mid_rad),
        stroke_mid_right_rad=rng.uniform(*r.wing_mid_rad),
        pitch_stop_mid_left_rad=rng.uniform(*r.pitch_stop_mid_rad),
        pitch_stop_mid_right_rad=rng.uniform(*r.pitch_stop_mid_rad),
    )
    return replace(
        params,
        body=body,
        joints=joints,
        motor=motor,
        thermal=thermal,
        ripple=ripple,
        aero_variability=variability,
        supply=supply,
        fabrication=fabrication,
    )

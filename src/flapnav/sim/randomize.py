"""Domain randomisation of the simulated robot (the flight software keeps its nominal model).

Documented ranges (uniform), after Flappy's randomisation of the same robot: every link's mass
and inertia ×[0.9, 1.1], stroke springs ×[0.93, 1.07], motor resistance ×[1.0, 1.1] (wear and
heat only raise it), stroke mid-point ±0.05 rad. Each draw comes from the generator passed in.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from flapnav.params import MassProperties, RobotParams


@dataclass(frozen=True)
class RandomizationRanges:
    mass_scale: tuple[float, float] = (0.9, 1.1)
    spring_scale: tuple[float, float] = (0.93, 1.07)
    resistance_scale: tuple[float, float] = (1.0, 1.1)
    stroke_mid_rad: tuple[float, float] = (-0.05, 0.05)


def _scaled(props: MassProperties, scale: float) -> MassProperties:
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
        torso=_scaled(body.torso, rng.uniform(*r.mass_scale)),
        leading_edge=_scaled(body.leading_edge, rng.uniform(*r.mass_scale)),
        wing=_scaled(body.wing, rng.uniform(*r.mass_scale)),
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
    return replace(params, body=body, joints=joints, motor=motor)

"""A spar pressed end-on against a wall bows instead of throwing the body back.

The wings flap open loop (12 V, no gravity, so the body floats) beside a wall a few
millimetres inside the left tip's reach at mid-stroke, where the spar points at the wall:
over the first strokes the wall may change the body's velocity by a few centimetres per
second; a spar that cannot bow throws it back at more than half a metre per second.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from flapnav.frames import MotorCommand
from flapnav.params import RobotParams, spar_tip, without
from flapnav.sim.plant import Plant
from flapnav.world import parse_world

DRIVE_V = 12.0
FLAP_HZ = 34.0
INTERFERENCE_M = 0.003


def _world(params: RobotParams) -> str:
    reach_m = params.joints.shoulder_half_width_m + params.wing.length_m
    face_m = reach_m - INTERFERENCE_M
    return f"""
name = "side-wall"
floor = false
[[box]]
name = "wall"
center = [0.0, {face_m + 0.01:.5f}, 0.0]
size = [0.4, 0.02, 0.4]
[mission]
start = [0.0, 0.0]
goal = [0.1, 0.0]
"""


def _side_velocities_m_s(params: RobotParams, seconds: float = 0.025) -> np.ndarray:
    """The body's sideways velocity each onboard tick, the spar's contact ticks counted."""
    world = parse_world(_world(params), "side-wall")
    velocities = []
    with Plant(world, params, rng=np.random.default_rng(0)) as plant:
        dt_s = 1.0 / params.sim.onboard_rate_hz
        for k in range(int(seconds / dt_s)):
            v = DRIVE_V * math.cos(2.0 * math.pi * FLAP_HZ * k * dt_s)
            plant.step(MotorCommand(v, v))
            velocities.append((plant.truth()["vy_m_s"], plant.truth()["contact_wing_left"]))
    return np.array(velocities)


def _push_m_s(params: RobotParams) -> float:
    """How much the wall changed the body's sideways velocity over the first strokes (the
    same robot with wings that pass through walls is the reference): before the body,
    uncontrolled, rolls away."""
    touched = _side_velocities_m_s(params)
    free = _side_velocities_m_s(replace(params, terms=replace(params.terms, wing_contact=False)))
    assert touched[:, 1].sum() >= 3  # the spar met the wall
    return float(np.abs(touched[:, 0] - free[:, 0]).max())


@pytest.fixture(scope="module")
def floating() -> RobotParams:
    params = RobotParams()
    return replace(params, terms=replace(params.terms, gravity=False, disturbances=False))


def test_the_spar_end_on_gives_the_body_only_a_small_push(floating: RobotParams) -> None:
    assert _push_m_s(floating) < 0.1
    rigid = replace(floating, contact=replace(floating.contact, spar_yield_m=1e-9))
    assert _push_m_s(rigid) > 0.4  # a spar that cannot bow throws the body back


def test_the_tip_segment_leaves_the_links_mass_and_inertia_unchanged() -> None:
    params = RobotParams()
    link, tip = params.body.leading_edge, spar_tip(params)
    rest = without(link, tip)
    assert rest.mass_kg + tip.mass_kg == pytest.approx(link.mass_kg)
    com = (rest.mass_kg * np.array(rest.com_m) + tip.mass_kg * np.array(tip.com_m)) / link.mass_kg
    np.testing.assert_allclose(com, link.com_m, atol=1e-12)
    with pytest.raises(ValueError, match="not inside the link"):
        without(link, replace(tip, mass_kg=2 * link.mass_kg))

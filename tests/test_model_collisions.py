"""Collision filtering and geoms of the model: only pairs that can touch are tested.

What they prove: in every built-in world and on the stand, the only geoms MuJoCo's filters
let collide are the wing spars, the landing gear's cylinder and the torso, each against every
world geom and never against another robot geom, and no two world geoms pair; everything
else is drawn only (no contacts, no mass), and the drawn landing gear is one closed mesh
(outward faces) lying on the ring and the struts, inside the gear's collision cylinder. The
filtering still lets the physics touch: on the stand a wing strikes the wall it is meant to
strike and only that one, and on the pad the gear rests on the floor.
"""

from __future__ import annotations

import itertools

import mujoco
import numpy as np
import pytest

from flapnav.experiments.trials import StandTrial, run_stand_trial
from flapnav.params import RobotParams
from flapnav.sim.model import StandMount, build_mjcf, landing_gear_mesh
from flapnav.sim.plant import Plant
from flapnav.world import load_world

PARAMS = RobotParams()
WORLDS = ("hover", "terrain", "wall", "corridor", "stairs", "gust")
COLLIDERS = {"wing_left", "wing_right", "gear", "torso"}


def _model(world: str | None) -> mujoco.MjModel:
    if world is None:  # the stand, with a floor
        return mujoco.MjModel.from_xml_string(
            build_mjcf(PARAMS, None, mount=StandMount((0.0, 0.0, 0.1)))
        )
    return mujoco.MjModel.from_xml_string(build_mjcf(PARAMS, load_world(world)))


def _pairs_that_can_collide(model: mujoco.MjModel) -> set[tuple[str, str]]:
    """Geom pairs (by name, world geom second) that pass MuJoCo's contype/conaffinity test."""
    ct, ca = model.geom_contype, model.geom_conaffinity
    pairs = set()
    for g1, g2 in itertools.combinations(range(model.ngeom), 2):
        if (ct[g1] & ca[g2]) or (ct[g2] & ca[g1]):
            names = sorted((model.geom(g1).name, model.geom(g2).name), key=lambda n: n in COLLIDERS)
            pairs.add((names[1], names[0]))
    return pairs


@pytest.mark.parametrize("world", [*WORLDS, None], ids=[*WORLDS, "stand"])
def test_only_robot_colliders_against_world_geoms_pass_the_filter(world) -> None:
    model = _model(world)
    world_geoms = {model.geom(g).name for g in range(model.ngeom) if model.geom_bodyid[g] == 0}
    assert world_geoms, "every model here has a floor"
    expected = {(robot, w) for robot in COLLIDERS for w in world_geoms}
    assert _pairs_that_can_collide(model) == expected
    assert model.npair == 0 and model.nexclude == 0  # the bits do it all


def test_every_other_geom_is_drawn_only() -> None:
    model = _model("corridor")
    drawn = [g for g in range(model.ngeom) if model.geom(g).name not in COLLIDERS]
    drawn = [g for g in drawn if model.geom_bodyid[g] != 0]
    assert sorted(model.geom(g).name for g in drawn) == [
        "landing_gear",
        "membrane_left",
        "membrane_right",
    ]
    for g in drawn:
        assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0
        assert model.geom_group[g] == 2


def test_the_drawn_landing_gear_is_one_closed_outward_mesh_on_the_ring() -> None:
    vertices, faces = landing_gear_mesh(PARAMS)
    edges: dict[tuple[int, int], int] = {}
    for a, b, c in faces:
        for edge in ((a, b), (b, c), (c, a)):
            edges[edge] = edges.get(edge, 0) + 1
    # closed and consistently wound: every directed edge once, and its reverse once
    assert all(n == 1 and edges.get((b, a)) == 1 for (a, b), n in edges.items())
    tri = vertices[faces]
    volume_m3 = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    body = PARAMS.body
    radius = 0.5 * body.landing_ring_diameter_m
    tube = body.landing_ring_tube_radius_m
    assert volume_m3 > 0.5 * 2.0 * np.pi**2 * radius * tube**2  # outward, at least the torus
    # nothing drawn lies outside the gear's collision cylinder
    assert np.hypot(vertices[:, 0], vertices[:, 1]).max() <= radius + tube + 1e-12
    ring_z = body.landing_ring_height_m
    below = ring_z - tube - 1e-12
    assert vertices[:, 2].min() >= below
    assert vertices[:, 2].max() <= body.torso_center_m[2] - body.torso_half_size_m[2] + tube


def test_a_wing_strikes_the_wall_it_is_meant_to_and_only_that_one() -> None:
    trial = StandTrial(voltage_v=12.0, wingbeats=8, wall_side="front-left", wall_distance_m=0.062)
    left, right = run_stand_trial(trial, params=PARAMS).contact_ticks
    assert left > 0 and right == 0


def test_the_gear_rests_on_the_floor_and_nothing_else_touches() -> None:
    with Plant(load_world("hover"), PARAMS, rng=np.random.default_rng(0)) as plant:
        for _ in range(400):  # 0.2 s, motors off: the robot settles on its ring
            mujoco.mj_step(plant.model, plant.data, nstep=plant.steps_per_tick)
        data, index = plant.data, plant.index
        touching = {int(g) for pair in data.contact.geom[: data.ncon] for g in pair}
        assert index.gear_geom in touching
        assert touching <= {index.gear_geom, *index.world_geoms}

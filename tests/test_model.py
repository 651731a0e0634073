"""Tests of flapnav.sim.model: the MJCF that build_mjcf writes and what MuJoCo makes of it.

What they prove: the exported model loads; it has a free joint in flight and none on the
stand (the torso is welded there); it steps at 1e-4 s; it has two motor actuators limited to
the driver's ±18 V; its mass is the robot's 12.45 g and gravity follows ``Terms``; the
shoulders sit where the parameters put them and positive voltage sweeps both wings toward
the head; robot geoms never collide with each other (not when a wing plate is pushed into
the torso, nor while flapping hard on the stand) but do collide with the world; and the
torso starts resting on the highest surface below the mission start.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from flapnav.frames import MotorCommand
from flapnav.params import RobotParams, Terms
from flapnav.sim.model import (
    LANDING_CLEARANCE_M,
    ROBOT_GROUP,
    WORLD_GROUP,
    ModelIndex,
    StandMount,
    build_mjcf,
    start_position_m,
)
from flapnav.sim.plant import Plant
from flapnav.sim.rig import StandConfig, stand_plant
from flapnav.world import load_world

PARAMS = RobotParams()


def compile_mjcf(xml: str) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(xml)
    return model, mujoco.MjData(model)


@pytest.fixture(scope="module")
def flight_model() -> mujoco.MjModel:
    return compile_mjcf(build_mjcf(PARAMS, load_world("hover")))[0]


@pytest.fixture(scope="module")
def stand_model() -> mujoco.MjModel:
    mount = StandMount((0.0, 0.0, 0.5))
    return compile_mjcf(build_mjcf(PARAMS, None, mount=mount, floor=False))[0]


def free_joints(model: mujoco.MjModel) -> int:
    return int(np.sum(model.jnt_type == mujoco.mjtJoint.mjJNT_FREE))


def test_flight_model_has_one_free_joint_the_stand_none(flight_model, stand_model) -> None:
    assert free_joints(flight_model) == 1
    # the free body, each wing's stroke and pitch hinges and its spar's yield
    assert flight_model.nq == 7 + 4 + 2 and flight_model.nv == 6 + 4 + 2
    torso = ModelIndex.of(flight_model).torso_body
    assert flight_model.jnt_type[flight_model.body_jntadr[torso]] == mujoco.mjtJoint.mjJNT_FREE
    assert ModelIndex.of(flight_model).free
    assert free_joints(stand_model) == 0
    assert stand_model.nq == 4 + 2  # stroke and pitch hinges and spar yields of the wings
    assert not ModelIndex.of(stand_model).free


def test_timestep_integrator_and_gravity(flight_model) -> None:
    assert flight_model.opt.timestep == pytest.approx(1e-4, rel=1e-12)
    np.testing.assert_allclose(flight_model.opt.gravity, [0.0, 0.0, -9.81])
    no_gravity = dataclasses.replace(PARAMS, terms=Terms(gravity=False))
    model, _ = compile_mjcf(build_mjcf(no_gravity, load_world("hover")))
    np.testing.assert_array_equal(model.opt.gravity, 0.0)


def test_two_motor_actuators_limited_to_18_v(flight_model) -> None:
    assert flight_model.nu == 2
    names = [flight_model.actuator(i).name for i in range(flight_model.nu)]
    assert names == ["motor_left", "motor_right"]
    np.testing.assert_array_equal(flight_model.actuator_ctrllimited, [1, 1])
    np.testing.assert_allclose(flight_model.actuator_ctrlrange, [[-18.0, 18.0], [-18.0, 18.0]])
    index = ModelIndex.of(flight_model)
    targets = flight_model.actuator_trnid[:, 0]
    stroke_joints = [flight_model.joint(f"stroke_{s}").id for s in ("left", "right")]
    np.testing.assert_array_equal(targets, stroke_joints)
    assert index.stroke_dof[0] != index.stroke_dof[1]


def test_model_mass_is_the_robots(flight_model) -> None:
    assert float(flight_model.body_mass.sum()) == pytest.approx(12.45e-3, abs=0.01e-3)
    assert PARAMS.body.total_mass_kg == pytest.approx(12.45e-3, abs=0.01e-3)


def test_shoulders_sit_at_the_stroke_plane(stand_model) -> None:
    data = mujoco.MjData(stand_model)
    mujoco.mj_forward(stand_model, data)
    index = ModelIndex.of(stand_model)
    joints = PARAMS.joints
    torso = data.xpos[index.torso_body]
    for side, sign in ((0, 1.0), (1, -1.0)):
        np.testing.assert_allclose(
            data.xpos[index.wing_body[side]] - torso,
            [0.0, sign * joints.shoulder_half_width_m, joints.stroke_plane_height_m],
            atol=1e-12,
        )


def test_positive_voltage_sweeps_both_wings_toward_the_head() -> None:
    config = StandConfig(12.0, None, 1)
    with stand_plant(config, PARAMS, np.random.default_rng(0)) as plant:
        for _ in range(10):  # 5 ms at +6 V from rest
            plant.step(MotorCommand(6.0, 6.0))
        index, data = plant.index, plant.data
        r_cp_m = PARAMS.wing.center_of_pressure_span_m
        for side, sign in ((0, 1.0), (1, -1.0)):
            body = index.wing_body[side]
            point = data.xpos[body] + sign * r_cp_m * data.xmat[body].reshape(3, 3)[:, 1]
            assert point[0] > 0.005  # toward +x, the head
            assert data.qpos[index.stroke_qpos[side]] > 0.1


def test_exported_xml_round_trips(flight_model) -> None:
    xml = build_mjcf(PARAMS, load_world("stairs"))
    model, data = compile_mjcf(xml)
    mujoco.mj_step(model, data, nstep=10)
    assert np.isfinite(data.qpos).all()
    # three step boxes and the floor are world geoms
    world = [g for g in range(model.ngeom) if model.geom_group[g] == WORLD_GROUP]
    assert len(world) == 4
    assert model.ngeom == flight_model.ngeom + 3


# --- collisions ---------------------------------------------------------------------------


def collides(model: mujoco.MjModel, g1: int, g2: int) -> bool:
    """MuJoCo's contype/conaffinity filter for the pair (g1, g2)."""
    ct, ca = model.geom_contype, model.geom_conaffinity
    return bool((ct[g1] & ca[g2]) or (ct[g2] & ca[g1]))


def test_collision_filter_robot_never_self_always_world() -> None:
    model, _ = compile_mjcf(build_mjcf(PARAMS, load_world("stairs")))
    index = ModelIndex.of(model)
    robot = [g for g in range(model.ngeom) if model.geom_group[g] == ROBOT_GROUP]
    assert set(robot) == {index.torso_geom, index.gear_geom, *index.wing_geoms}
    for i, g1 in enumerate(robot):
        for g2 in robot[i + 1 :]:
            assert not collides(model, g1, g2)
        for w in index.world_geoms:
            assert collides(model, g1, w)
    # visual-only geoms (ring capsules, struts, spars) never collide with anything
    for g in range(model.ngeom):
        if model.geom_group[g] not in (WORLD_GROUP, ROBOT_GROUP):
            assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0


def test_robot_geoms_never_collide_with_each_other(stand_model) -> None:
    """No pair of colliding robot geoms passes MuJoCo's contype/conaffinity filter, so the
    wings, gear and torso can overlap (stroke at its limit, wing roots clapping) freely."""
    index = ModelIndex.of(stand_model)
    robot = [
        g
        for g in range(stand_model.ngeom)
        if g not in index.world_geoms
        and (stand_model.geom_contype[g] or stand_model.geom_conaffinity[g])
    ]
    assert set(index.wing_geoms) | {index.torso_geom, index.gear_geom} <= set(robot)
    for i in robot:
        for j in robot:
            assert not stand_model.geom_contype[i] & stand_model.geom_conaffinity[j]


def test_hard_flapping_near_ground_has_no_robot_robot_contact() -> None:
    """18 V at resonance (stroke into its limits) 1.5 c̄ over the floor beside a wall."""
    config = StandConfig(18.0, 1.5, 1, wall_side="front", wall_distance_m=0.04)
    frequency_hz = PARAMS.sim.flap_frequency_hz
    with stand_plant(config, PARAMS, np.random.default_rng(0)) as plant:
        index, data = plant.index, plant.data
        world = index.world_geoms
        contacts = 0
        max_stroke_rad = 0.0
        for k in range(400):
            phase = 2 * np.pi * frequency_hz * k * plant.tick_dt_s
            volts = 18.0 * np.cos(phase)
            plant.step(MotorCommand(volts, volts))
            geoms = data.contact.geom[: data.ncon]
            for g1, g2 in geoms:
                assert (g1 in world) != (g2 in world), (g1, g2)
            contacts += data.ncon
            max_stroke_rad = max(max_stroke_rad, abs(data.qpos[index.stroke_qpos[0]]))
        assert contacts > 0  # the wings do strike the wall (and the ring sits on the floor)
        assert max_stroke_rad > 1.0
        assert plant.contacts.wing_episodes > 0
        assert not plant.diverged


# --- start pose ---------------------------------------------------------------------------


def test_start_rests_on_the_highest_surface_below_the_start(make_world) -> None:
    world = make_world(
        """
[[box]]
name = "plinth"
center = [0.2, 0.1, 0.025]
size = [0.3, 0.3, 0.05]
[[box]]
name = "tower"
center = [0.8, 0.1, 0.25]
size = [0.1, 0.1, 0.5]
[mission]
start = [0.2, 0.1]
goal = [1.0, 0.1]
"""
    )
    body = PARAMS.body
    x, y, z = start_position_m(PARAMS, world)
    assert (x, y) == (0.2, 0.1)
    gear_bottom_m = z + body.landing_ring_height_m - body.landing_ring_tube_radius_m
    assert gear_bottom_m == pytest.approx(0.05 + LANDING_CLEARANCE_M, abs=1e-9)
    with Plant(world, PARAMS, rng=np.random.default_rng(0)) as plant:
        np.testing.assert_allclose(plant.data.qpos[0:3], (x, y, z), atol=1e-12)
        for _ in range(400):  # 0.2 s, motors off: it settles on the plinth, not through it
            plant.step(MotorCommand(0.0, 0.0))
        truth = plant.truth()
        assert truth["z_m"] == pytest.approx(z, abs=1e-3)
        assert truth["contact_gear"] == 1.0
        assert truth["contact_torso"] == 0.0
        assert abs(truth["roll_rad"]) < 1e-3 and abs(truth["pitch_rad"]) < 1e-3


def test_start_on_the_floor_without_boxes() -> None:
    world = load_world("hover")
    body = PARAMS.body
    z = start_position_m(PARAMS, world)[2]
    gear_bottom_m = z + body.landing_ring_height_m - body.landing_ring_tube_radius_m
    assert gear_bottom_m == pytest.approx(LANDING_CLEARANCE_M, abs=1e-12)

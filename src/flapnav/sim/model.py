"""The MuJoCo model of the robot in its world, built in code from parameters and a world.

Frames: world x forward, y left, z up. Body frame of the torso likewise (x toward the head,
z the thrust axis). Each wing is two links: a stroke link on a motor-driven hinge about the
body z axis at the shoulder (±13.95 mm, 19 mm above the body origin), carrying a spring to the
stroke mid-point, and the wing plate on a passive pitch hinge along the span with ±45° stops.
Positive stroke angle sweeps the wing toward the head on both sides (left axis −z, right +z).

Collision filtering: robot geoms have contype 2 / conaffinity 1, world geoms 1 / 2, so the
robot touches the world and never itself (MuJoCo's parent-child filter does not cover a torso
welded to the world on the test stand). Robot collision geoms sit in geom group 1, visual-only
parts in group 2 (no collisions) and world geoms in group 0, so rays against group 0 see
only the world. The motor's Coulomb friction and the wing aerodynamics are not in the MJCF:
the plant adds them each physics step through its compiled passive-force callback.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np

from flapnav.params import MassProperties, RobotParams, spar_tip, without
from flapnav.world import World, surface_height_below

WORLD_GROUP = 0
ROBOT_GROUP = 1
SIDES = ("left", "right")
LANDING_CLEARANCE_M = 1e-4  # gap left under the landing ring at the start
WORLD_SOLMIX = 1e-6  # world geoms defer to the robot part's contact parameters


@dataclass(frozen=True)
class StandMount:
    """The torso welded to the world (the force/torque test stand) at a pose."""

    position_m: tuple[float, float, float]
    yaw_rad: float = 0.0


@dataclass(frozen=True)
class ExtraBox:
    """A box added to the world for a rig (e.g. the stand's wall), world frame."""

    center_m: tuple[float, float, float]
    size_m: tuple[float, float, float]
    name: str


def _fmt(values) -> str:
    return " ".join(f"{float(v):.10g}" for v in values)


def _friction(sliding: float) -> str:
    """MuJoCo's friction triple: sliding, torsional, rolling."""
    return f"{sliding:.6g} 0.005 0.0001"


def _mirror(props: MassProperties, side: str) -> MassProperties:
    """Mass properties of a right-side link, the mirror image (y → −y) of the left one."""
    if side == "left":
        return props
    cx, cy, cz = props.com_m
    ixx, iyy, izz, ixy, ixz, iyz = props.inertia_kg_m2
    return MassProperties(props.mass_kg, (cx, -cy, cz), (ixx, iyy, izz, -ixy, ixz, -iyz))


def _inertial(parent: ET.Element, props: MassProperties) -> None:
    ET.SubElement(
        parent,
        "inertial",
        pos=_fmt(props.com_m),
        mass=f"{props.mass_kg:.10g}",
        fullinertia=_fmt(props.inertia_kg_m2),
    )


def start_position_m(params: RobotParams, world: World) -> tuple[float, float, float]:
    """Torso position resting on the highest surface below the mission start."""
    x, y = world.mission.start_m
    ground = surface_height_below(world, x, y)
    if not math.isfinite(ground):
        ground = 0.0
    return (x, y, ground + params.body.gear_drop_m + LANDING_CLEARANCE_M)


def _world_geoms(
    worldbody: ET.Element,
    world: World | None,
    extra: tuple[ExtraBox, ...],
    floor: bool,
    params: RobotParams,
) -> None:
    contact = params.contact
    common = {
        "group": str(WORLD_GROUP),
        "contype": "1",
        "conaffinity": "2",
        "rgba": "0.75 0.72 0.65 1",
        # MuJoCo mixes the two geoms' solref/solimp by solmix: the robot part's govern
        "solmix": f"{WORLD_SOLMIX:g}",
        "solref": _fmt((contact.body_time_constant_s, contact.body_damping_ratio)),
        "solimp": _fmt(contact.impedance),
        # MuJoCo takes the larger of two geoms' friction: the world's must not override
        "friction": _friction(min(contact.friction, contact.wing_friction)),
    }
    if (world is None and floor) or (world is not None and world.floor):
        ET.SubElement(
            worldbody,
            "geom",
            name="floor",
            type="plane",
            size="5 5 0.05",
            material="floor",
            **{k: v for k, v in common.items() if k != "rgba"},
        )
    boxes = () if world is None else world.boxes
    for index, box in enumerate(boxes):
        ET.SubElement(
            worldbody,
            "geom",
            name=f"box{index}_{box.name}" if box.name else f"box{index}",
            type="box",
            pos=_fmt(box.center_m),
            quat=_fmt(box.quaternion_wxyz()),
            size=_fmt(0.5 * np.asarray(box.size_m)),
            **common,
        )
    for box in extra:
        ET.SubElement(
            worldbody,
            "geom",
            name=box.name,
            type="box",
            pos=_fmt(box.center_m),
            size=_fmt(0.5 * np.asarray(box.size_m)),
            **common,
        )


RING_TUBE_SIDES = 8  # polygon of the drawn ring's tube cross-section
STRUT_SIDES = 6  # polygon of a drawn strut's cross-section


def _tube_mesh(
    path_m: np.ndarray, radius_m: float, sides: int, closed: bool
) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and outward triangles of a polygonal tube of ``radius_m`` along ``path_m``
    (points, n × 3): a closed loop (``closed``), else a straight run with flat end caps."""
    n = len(path_m)
    if closed:
        tangents = np.roll(path_m, -1, axis=0) - np.roll(path_m, 1, axis=0)
    else:
        tangents = np.repeat([path_m[-1] - path_m[0]], n, axis=0)
    tangents /= np.linalg.norm(tangents, axis=1, keepdims=True)
    helper = np.where(abs(tangents[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    u = np.cross(tangents, helper)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(tangents, u)
    phi = 2.0 * np.pi * np.arange(sides) / sides
    ring = np.cos(phi)[None, :, None] * u[:, None, :] + np.sin(phi)[None, :, None] * v[:, None, :]
    vertices = (path_m[:, None, :] + radius_m * ring).reshape(-1, 3)
    faces = []
    for i in range(n if closed else n - 1):
        i2 = (i + 1) % n
        for j in range(sides):
            j2 = (j + 1) % sides
            a, b, c, d = i * sides + j, i * sides + j2, i2 * sides + j2, i2 * sides + j
            faces += [(a, b, c), (a, c, d)]
    if not closed:  # end caps: the first ring faces back, the last forward
        for j in range(1, sides - 1):
            faces.append((0, j + 1, j))
            last = (n - 1) * sides
            faces.append((last, last + j, last + j + 1))
    return vertices, np.array(faces)


def landing_gear_mesh(params: RobotParams) -> tuple[np.ndarray, np.ndarray]:
    """The drawn landing gear in the torso frame: the ring (a polygonal torus of
    ``landing_ring_segments`` sides) and its struts, as one closed triangle mesh (m, indices).

    One visual geom in place of a capsule per segment and strut: every geom costs MuJoCo
    kinematics and broad-phase work each step, even one that never collides.
    """
    body = params.body
    radius = 0.5 * body.landing_ring_diameter_m
    z = body.landing_ring_height_m
    tube = body.landing_ring_tube_radius_m
    theta = 2.0 * np.pi * np.arange(body.landing_ring_segments) / body.landing_ring_segments
    loop = np.column_stack((radius * np.cos(theta), radius * np.sin(theta), np.full_like(theta, z)))
    parts = [_tube_mesh(loop, tube, RING_TUBE_SIDES, closed=True)]
    bottom = body.torso_center_m[2] - body.torso_half_size_m[2]
    for k in range(body.landing_strut_count):
        angle = 2 * math.pi * (k + 0.5) / body.landing_strut_count
        run = np.array(
            [(0.0, 0.0, bottom), (radius * math.cos(angle), radius * math.sin(angle), z)]
        )
        parts.append(_tube_mesh(run, 0.6 * tube, STRUT_SIDES, closed=False))
    vertices, faces, offset = [], [], 0
    for v, f in parts:
        vertices.append(v)
        faces.append(f + offset)
        offset += len(v)
    return np.concatenate(vertices), np.concatenate(faces)


def _landing_gear(torso: ET.Element, asset: ET.Element, params: RobotParams) -> None:
    """The ring under the torso: one cylinder (the ring's convex hull) collides, a mesh shows.

    A single convex geom keeps collision detection cheap every step; against the floor, steps
    and walls it touches where the ring would. The drawn ring and struts are one mesh
    (:func:`landing_gear_mesh`).
    """
    body = params.body
    radius = 0.5 * body.landing_ring_diameter_m
    tube = body.landing_ring_tube_radius_m
    ET.SubElement(
        torso,
        "geom",
        name="gear",
        type="cylinder",
        pos=_fmt((0.0, 0.0, body.landing_ring_height_m)),
        size=_fmt((radius + tube, tube)),
        rgba="0 0 0 0",
        **{"class": "gear"},
    )
    vertices, faces = landing_gear_mesh(params)
    ET.SubElement(
        asset,
        "mesh",
        name="landing_gear",
        vertex=_fmt(vertices.ravel()),
        face=" ".join(map(str, faces.ravel())),
    )
    ET.SubElement(
        torso, "geom", name="landing_gear", type="mesh", mesh="landing_gear", **{"class": "visual"}
    )


def side_fabrication(params: RobotParams, side: str) -> tuple[float, float, float]:
    """(spring factor, stroke mid-point offset rad, pitch-stop mid-point offset rad) of one
    wing from ``FabricationParams`` (1, 0, 0 when fabrication asymmetry is off)."""
    fab = params.fabrication
    if not (fab.enabled and params.terms.disturbances):
        return 1.0, 0.0, 0.0
    if side == "left":
        return 1.0 + fab.spring_asymmetry, fab.stroke_mid_left_rad, fab.pitch_stop_mid_left_rad
    return 1.0 - fab.spring_asymmetry, fab.stroke_mid_right_rad, fab.pitch_stop_mid_right_rad


def _wing(torso: ET.Element, params: RobotParams, side: str) -> None:
    joints, wing, motor = params.joints, params.wing, params.motor
    sign = 1.0 if side == "left" else -1.0
    spring_scale, mid_rad, pitch_mid_rad = side_fabrication(params, side)
    stroke = ET.SubElement(
        torso,
        "body",
        name=f"stroke_{side}",
        pos=_fmt((0.0, sign * joints.shoulder_half_width_m, joints.stroke_plane_height_m)),
    )
    tip = spar_tip(params)
    _inertial(stroke, _mirror(without(params.body.leading_edge, tip), side))
    eta, n = motor.gearbox_efficiency, motor.gear_ratio
    ET.SubElement(
        stroke,
        "joint",
        name=f"stroke_{side}",
        type="hinge",
        axis=_fmt((0.0, 0.0, -sign)),
        stiffness=f"{joints.stroke_spring_n_m_per_rad * spring_scale:.10g}",
        springref=f"{joints.stroke_mid_rad + mid_rad:.10g}",
        damping=f"{eta * motor.viscous_damping_n_m_s_per_rad * n * n:.10g}",
        armature=f"{eta * motor.rotor_inertia_kg_m2 * n * n:.10g}",
        range=_fmt((-joints.stroke_limit_rad, joints.stroke_limit_rad)),
        **{"class": "limit"},
    )
    contact = params.contact
    spar = ET.SubElement(stroke, "body", name=f"spar_{side}")
    _inertial(spar, _mirror(tip, side))
    yield_damping = 2.0 * math.sqrt(contact.spar_yield_stiffness_n_per_m * tip.mass_kg)
    ET.SubElement(
        spar,
        "joint",
        name=f"spar_{side}",
        type="slide",
        axis=_fmt((0.0, sign, 0.0)),
        stiffness=f"{contact.spar_yield_stiffness_n_per_m:.10g}",
        damping=f"{yield_damping:.10g}",
        range=_fmt((-contact.spar_yield_m, 0.0)),
        **{"class": "limit"},
    )
    ET.SubElement(
        spar,
        "geom",
        name=f"wing_{side}",
        type="capsule",
        fromto=_fmt((0.0, 0.0, 0.0, 0.0, sign * wing.length_m, 0.0)),
        size=_fmt((wing.spar_radius_m,)),
        **{"class": "wing"},
    )
    plate = ET.SubElement(stroke, "body", name=f"wing_{side}")
    _inertial(plate, _mirror(params.body.wing, side))
    ET.SubElement(
        plate,
        "joint",
        name=f"pitch_{side}",
        type="hinge",
        axis="0 1 0",
        damping=f"{joints.pitch_damping_n_m_s_per_rad:.10g}",
        range=_fmt(
            (pitch_mid_rad - joints.pitch_limit_rad, pitch_mid_rad + joints.pitch_limit_rad)
        ),
        **{"class": "limit"},
    )
    ET.SubElement(
        plate,
        "geom",
        name=f"membrane_{side}",
        type="box",
        pos=_fmt((0.0, sign * 0.5 * wing.length_m, -0.5 * wing.mean_chord_m)),
        size=_fmt((0.5 * wing.thickness_m, 0.5 * wing.length_m, 0.5 * wing.mean_chord_m)),
        rgba="0.85 0.85 0.95 0.8",
        **{"class": "visual"},
    )


def build_mjcf(
    params: RobotParams,
    world: World | None,
    *,
    mount: StandMount | None = None,
    extra_boxes: tuple[ExtraBox, ...] = (),
    floor: bool = True,
) -> str:
    """MJCF text of the robot in ``world`` (free flight), or fixed on a stand if ``mount``.

    With no world (the stand), ``floor`` says whether there is a ground plane at z = 0.
    """
    sim, contact, joints = params.sim, params.contact, params.joints
    root = ET.Element("mujoco", model=f"flapnav-{world.name if world else 'stand'}")
    ET.SubElement(root, "compiler", angle="radian", autolimits="true")
    gravity = sim.gravity_m_s2 if params.terms.gravity else 0.0
    ET.SubElement(
        root,
        "option",
        timestep=f"{sim.physics_dt_s:.10g}",
        integrator="implicitfast",
        gravity=_fmt((0.0, 0.0, -gravity)),
        cone="elliptic",
    )
    visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "global", offwidth="1280", offheight="720")
    ET.SubElement(visual, "headlight", ambient="0.45 0.45 0.45", diffuse="0.6 0.6 0.6")
    asset = ET.SubElement(root, "asset")
    ET.SubElement(
        asset,
        "texture",
        name="grid",
        type="2d",
        builtin="checker",
        rgb1="0.82 0.82 0.80",
        rgb2="0.70 0.70 0.68",
        width="256",
        height="256",
        mark="edge",
        markrgb="0.5 0.5 0.5",
    )
    ET.SubElement(asset, "material", name="floor", texture="grid", texrepeat="50 50")

    solref_limit = _fmt((joints.limit_time_constant_s, joints.limit_damping_ratio))
    default = ET.SubElement(root, "default")
    robot_contact = {
        "group": str(ROBOT_GROUP),
        "contype": "2",
        "conaffinity": "1",
        "solimp": _fmt(contact.impedance),
        "friction": _friction(contact.friction),
        "margin": f"{contact.margin_m:.6g}",
        "mass": "0",
    }
    wing_solref = _fmt((contact.wing_time_constant_s, contact.wing_damping_ratio))
    body_solref = _fmt((contact.body_time_constant_s, contact.body_damping_ratio))
    wing_default = ET.SubElement(default, "default", **{"class": "wing"})
    wing_contact = dict(robot_contact, friction=_friction(contact.wing_friction))
    if not params.terms.wing_contact:  # ablation: wings pass through the world
        wing_contact.update(contype="0", conaffinity="0")
    ET.SubElement(wing_default, "geom", rgba="0.3 0.3 0.3 1", solref=wing_solref, **wing_contact)
    gear_default = ET.SubElement(default, "default", **{"class": "gear"})
    ET.SubElement(gear_default, "geom", rgba="0.2 0.2 0.2 1", solref=body_solref, **robot_contact)
    torso_default = ET.SubElement(default, "default", **{"class": "torso"})
    ET.SubElement(
        torso_default, "geom", rgba="0.25 0.35 0.6 1", solref=body_solref, **robot_contact
    )
    visual_default = ET.SubElement(default, "default", **{"class": "visual"})
    ET.SubElement(
        visual_default,
        "geom",
        group="2",
        contype="0",
        conaffinity="0",
        mass="0",
        rgba="0.2 0.2 0.2 1",
    )
    limit_default = ET.SubElement(default, "default", **{"class": "limit"})
    ET.SubElement(limit_default, "joint", solreflimit=solref_limit, limited="true")

    worldbody = ET.SubElement(root, "worldbody")
    ET.SubElement(worldbody, "light", pos="0 0 2", dir="0 0 -1", diffuse="0.5 0.5 0.5")
    _world_geoms(worldbody, world, extra_boxes, floor, params)

    if mount is not None:
        pos = mount.position_m
        yaw = mount.yaw_rad
    else:
        assert world is not None, "free flight needs a world"
        pos = start_position_m(params, world)
        yaw = 0.0
    quat = (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))
    torso = ET.SubElement(worldbody, "body", name="torso", pos=_fmt(pos), quat=_fmt(quat))
    if mount is None:
        ET.SubElement(torso, "freejoint", name="root")
    _inertial(torso, params.body.torso)
    ET.SubElement(
        torso,
        "geom",
        name="torso",
        type="box",
        pos=_fmt(params.body.torso_center_m),
        size=_fmt(params.body.torso_half_size_m),
        **{"class": "torso"},
    )
    ET.SubElement(torso, "site", name="imu", pos="0 0 0", size="0.002")
    _landing_gear(torso, asset, params)
    for side in SIDES:
        _wing(torso, params, side)

    actuator = ET.SubElement(root, "actuator")
    motor = params.motor
    for side in SIDES:
        ET.SubElement(
            actuator,
            "general",
            name=f"motor_{side}",
            joint=f"stroke_{side}",
            gainprm=f"{motor.torque_per_volt:.10g}",
            biastype="affine",
            biasprm=_fmt((0.0, 0.0, -motor.back_emf_damping_n_m_s)),
            ctrlrange=_fmt((-motor.driver_limit_v, motor.driver_limit_v)),
            ctrllimited="true",
        )
    ET.indent(root)
    return ET.tostring(root, encoding="unicode")


@dataclass(frozen=True)
class ModelIndex:
    """Ids and addresses in a compiled model that the plant reads every tick."""

    torso_body: int
    wing_body: tuple[int, int]
    stroke_qpos: tuple[int, int]
    stroke_dof: tuple[int, int]
    pitch_qpos: tuple[int, int]
    pitch_dof: tuple[int, int]
    wing_geoms: tuple[int, int]
    torso_geom: int
    gear_geom: int
    world_geoms: frozenset[int]
    free: bool

    @staticmethod
    def of(model: mujoco.MjModel) -> ModelIndex:
        def jid(name: str) -> int:
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

        def bid(name: str) -> int:
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

        def gid(name: str) -> int:
            return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)

        stroke = [jid(f"stroke_{s}") for s in SIDES]
        pitch = [jid(f"pitch_{s}") for s in SIDES]
        torso = bid("torso")
        world = frozenset(g for g in range(model.ngeom) if model.geom_group[g] == WORLD_GROUP)
        return ModelIndex(
            torso_body=torso,
            wing_body=(bid("wing_left"), bid("wing_right")),
            stroke_qpos=tuple(int(model.jnt_qposadr[j]) for j in stroke),
            stroke_dof=tuple(int(model.jnt_dofadr[j]) for j in stroke),
            pitch_qpos=tuple(int(model.jnt_qposadr[j]) for j in pitch),
            pitch_dof=tuple(int(model.jnt_dofadr[j]) for j in pitch),
            wing_geoms=(gid("wing_left"), gid("wing_right")),
            torso_geom=gid("torso"),
            gear_geom=gid("gear"),
            world_geoms=world,
            free=model.body_jntnum[torso] > 0,
        )

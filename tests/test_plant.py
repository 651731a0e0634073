"""Tests of flapnav.sim.plant and the compiled onboard tick (flapnav.sim.kernel).

What they prove:

- ``Plant.step`` holds the command saturated at the driver's ±18 V; a healthy run is not
  flagged, while a runaway torso, a state MuJoCo finds unstable and absurd motor parameters
  all set ``Plant.diverged``.
- Sensors: the sensed currents are ADC codes (whole LSBs of ``CurrentSenseParams.lsb_a``
  about mid-scale) of the winding current as the shunt sees it in the PWM on-time, sgn(V)·i,
  plus the logic supply on the left shunt (or, as the documented option, the bus current
  duty·i); the winding warms, and its resistance with it, and a battery bus sags; IMU samples come
  on every 2nd tick (1 kHz), motion capture on every 10th (200 Hz) 30 ms (60 ticks) after
  the pose it reports, with 1e-4 m noise, and never inside a ``[[mocap_dropout]]`` window;
  at rest on the floor the accelerometer reads +9.81 m/s² along body z.
- Determinism: without sensor noise and disturbances the seed is irrelevant; with them the
  same seed reproduces a run exactly and different seeds differ.
- Two plants alive in one process keep their aerodynamics apart (stepped alternately they
  give the rows each gives alone) and the process-wide callback goes away with the last one.
- The clearance rays look straight down (world −z) from each wing's ray origin (hinge + r_cp
  along the span) and measure the distance along the normal of the surface they meet: over
  a 20° ramp (vertical × cos 20°), a 3 cm step, a tilted body; nothing below (or farther
  than ``max_ray_m``) reads inf.
- A world's gust shows in the truth wind columns exactly while it blows.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from flapnav.frames import SENSOR_COLUMNS, MotorCommand, SensorFrame
from flapnav.params import MotorParams, RobotParams, Terms
from flapnav.sim import kernel as K
from flapnav.sim.plant import TRUTH_COLUMNS, Plant
from flapnav.sim.rig import StandConfig, stand_plant
from flapnav.world import World, load_world

PARAMS = RobotParams()
QUIET = dataclasses.replace(PARAMS, terms=Terms(sensor_noise=False, disturbances=False))
LSB_A = PARAMS.current_sense.lsb_a
MOCAP_DELAY_TICKS = 60
TICK_S = 5e-4
NSENSOR = len(SENSOR_COLUMNS)
POS = slice(K.COL["x_m"], K.COL["z_m"] + 1)
CONTACT_COLUMNS = ("contact_wing_left", "contact_wing_right", "contact_torso", "contact_gear")
STATE_COLUMNS = [K.COL[c] for c in TRUTH_COLUMNS if c not in CONTACT_COLUMNS]

DROPOUT_WORLD = """
[[mocap_dropout]]
start_s = 0.1
duration_s = 0.1
"""


def run_plant(
    world: World | None,
    params: RobotParams,
    ticks: int,
    volts: float = 0.0,
    seed: int = 0,
    **plant_kwargs,
) -> tuple[list[SensorFrame], np.ndarray]:
    """Step a fresh plant ``ticks`` times at a constant voltage: (frames, rows)."""
    frames, rows = [], np.zeros((ticks, len(K.ROW_COLUMNS)))
    with Plant(world, params, rng=np.random.default_rng(seed), **plant_kwargs) as plant:
        for k in range(ticks):
            frames.append(plant.step(MotorCommand(volts, volts)))
            rows[k] = plant.row
    return frames, rows


@pytest.fixture(scope="module")
def noisy_run(make_world) -> tuple[World, list[SensorFrame], np.ndarray]:
    """0.3 s on the floor, flapping at 8 V (below take-off), noise on, a mocap dropout."""
    world = make_world(DROPOUT_WORLD, name="dropout")
    frames, rows = run_plant(world, PARAMS, 600, volts=8.0)
    return world, frames, rows


@pytest.fixture(scope="module")
def quiet_runs() -> dict[int, tuple[list[SensorFrame], np.ndarray]]:
    """Noise and disturbances off, 4 V on the floor (a stalled stroke draws 0.5 A, inside the
    ADC's ±1.03 A), seeds 1 and 2."""
    world = load_world("hover")
    return {seed: run_plant(world, QUIET, 300, volts=4.0, seed=seed) for seed in (1, 2)}


# --- commands and divergence ---------------------------------------------------------------


def test_commands_saturate_at_the_driver_limit() -> None:
    with Plant(load_world("hover"), PARAMS, rng=np.random.default_rng(0)) as plant:
        frame = plant.step(MotorCommand(30.0, -25.0))
        assert (frame.voltage_left_v, frame.voltage_right_v) == (18.0, -18.0)
        np.testing.assert_array_equal(plant.data.ctrl, [18.0, -18.0])
        frame = plant.step(MotorCommand(-1e9, 7.5))
        assert (frame.voltage_left_v, frame.voltage_right_v) == (-18.0, 7.5)
        assert plant.tick == 2
        assert frame.t_s == pytest.approx(2 * TICK_S, abs=1e-12)


def test_healthy_flapping_is_not_flagged(noisy_run) -> None:
    _, _, rows = noisy_run
    assert np.isfinite(rows[:, STATE_COLUMNS]).all()
    with Plant(load_world("hover"), PARAMS, rng=np.random.default_rng(0)) as plant:
        for _ in range(100):
            plant.step(MotorCommand(12.0, 12.0))
        assert not plant.diverged


def test_runaway_torso_is_flagged_at_once(make_world) -> None:
    world = make_world("floor = false")
    with Plant(world, PARAMS, rng=np.random.default_rng(0)) as plant:
        plant.step(MotorCommand(0.0, 0.0))
        assert not plant.diverged
        plant.data.qvel[0:3] = (100.0, 0.0, 0.0)
        plant.step(MotorCommand(0.0, 0.0))
        assert plant.diverged


def steps_until_diverged(plant: Plant, volts: float, limit: int) -> int | None:
    for k in range(limit):
        plant.step(MotorCommand(volts, volts))
        if plant.diverged:
            return k + 1
    return None


def test_absurd_motor_resistance_diverges() -> None:
    params = dataclasses.replace(PARAMS, motor=MotorParams(resistance_ohm=1e-6))
    with Plant(load_world("hover"), params, rng=np.random.default_rng(0)) as plant:
        assert steps_until_diverged(plant, 12.0, 100) is not None


def test_huge_velocity_into_the_floor_diverges() -> None:
    with Plant(load_world("hover"), PARAMS, rng=np.random.default_rng(0)) as plant:
        plant.step(MotorCommand(0.0, 0.0))
        plant.data.qvel[0:3] = 1e3
        assert steps_until_diverged(plant, 0.0, 100) is not None


# --- sensed currents -------------------------------------------------------------------------


def test_currents_are_adc_codes_about_mid_scale(noisy_run) -> None:
    _, frames, _ = noisy_run
    bits = PARAMS.current_sense.adc_bits
    for side in ("left", "right"):
        currents_a = np.array([getattr(f, f"current_{side}_a") for f in frames])
        codes = currents_a / LSB_A
        np.testing.assert_allclose(codes, np.round(codes), atol=1e-6)
        assert codes.min() >= -(2 ** (bits - 1)) and codes.max() <= 2 ** (bits - 1) - 1
        assert len(np.unique(codes)) > 20  # a live signal, not a stuck code
    assert LSB_A == pytest.approx(3.3 / 4096 / (0.4 * 4.0), rel=1e-12)


def test_sensed_current_is_the_on_time_winding_current_plus_logic(quiet_runs) -> None:
    frames, rows = quiet_runs[1]
    cs = PARAMS.current_sense
    for side, logic_a in (("left", cs.logic_supply_left_a), ("right", 0.0)):
        sensed_a = rows[:, K.COL[f"current_{side}_a"]]
        armature_a = rows[:, K.COL[f"armature_current_{side}_a"]]
        # 4 V > 0 throughout: the on-time shunt sees the winding current itself
        assert np.abs(sensed_a - (armature_a + logic_a)).max() <= 0.5 * LSB_A + 1e-12
        bus_a = rows[:, K.COL[f"bus_current_{side}_a"]]
        np.testing.assert_allclose(bus_a, 4.0 / PARAMS.supply.bus_voltage_v * armature_a)
        assert np.ptp(armature_a) > 0.1  # the wing really moves onto its stop
    assert [f.current_left_a for f in frames] == list(rows[:, K.COL["current_left_a"]])


def test_bus_reading_option_reads_duty_times_winding_current() -> None:
    sense = dataclasses.replace(QUIET.current_sense, bus_reading=True)
    params = dataclasses.replace(QUIET, current_sense=sense)
    _, rows = run_plant(load_world("hover"), params, 200, volts=4.0)
    for side, logic_a in (("left", sense.logic_supply_left_a), ("right", 0.0)):
        sensed_a = rows[:, K.COL[f"current_{side}_a"]]
        bus_a = rows[:, K.COL[f"bus_current_{side}_a"]]
        assert np.abs(sensed_a - (bus_a + logic_a)).max() <= 0.5 * LSB_A + 1e-12


def test_the_sign_of_the_drive_sets_the_sign_the_shunt_sees() -> None:
    _, rows = run_plant(load_world("hover"), QUIET, 200, volts=-4.0)
    sensed_a = rows[:, K.COL["current_right_a"]]
    armature_a = rows[:, K.COL["armature_current_right_a"]]
    assert np.abs(sensed_a + armature_a).max() <= 0.5 * LSB_A + 1e-12


def test_winding_warms_raising_its_resistance_and_the_bus_sags() -> None:
    """4 V on the floor for 1 s, the stroke stalled on its stop: the copper loss i²·R (~2 W)
    heats the winding at up to P/C_w (C_w = τ_w / R_w-h), less what leaks to the housing;
    the current falls as the resistance rises; the bus sags under the load."""
    params = dataclasses.replace(PARAMS, terms=Terms(sensor_noise=False))
    _, rows = run_plant(load_world("hover"), params, 2000, volts=4.0)
    th = PARAMS.thermal
    capacity_j_per_k = th.winding_time_constant_s / th.winding_to_housing_k_per_w
    for side in ("left", "right"):
        temperature_c = rows[:, K.COL[f"winding_temperature_{side}_c"]]
        current_a = rows[:, K.COL[f"armature_current_{side}_a"]]
        loss_w = current_a[-1] ** 2 * 4.0 / current_a[-1]  # V·i at stall
        bound_k = loss_w * 1.0 / capacity_j_per_k
        assert temperature_c[0] == pytest.approx(th.ambient_c, abs=0.05)
        assert 0.5 * bound_k < temperature_c[-1] - temperature_c[0] < 1.1 * bound_k
        assert (np.diff(temperature_c[200:]) > -1e-6).all()
        alpha = th.copper_coefficient_per_k
        rise = temperature_c[-1] - temperature_c[200]
        assert current_a[-1] == pytest.approx(current_a[200] / (1 + alpha * rise), rel=0.02)
    bus_v = rows[:, K.COL["bus_voltage_v"]]
    nominal_v = PARAMS.supply.bus_voltage_v
    assert nominal_v - 1.5 < bus_v.min() < bus_v.max() < nominal_v
    cold = dataclasses.replace(params, thermal=dataclasses.replace(params.thermal, enabled=False))
    _, still = run_plant(load_world("hover"), cold, 10, volts=12.0)
    assert still[-1, K.COL["winding_temperature_left_c"]] == PARAMS.thermal.ambient_c


# --- IMU and motion capture --------------------------------------------------------------


def ticks_with(frames: list[SensorFrame], attribute: str) -> np.ndarray:
    """1-based tick numbers of the frames carrying ``attribute``."""
    return np.array([k + 1 for k, f in enumerate(frames) if getattr(f, attribute) is not None])


def test_imu_arrives_every_second_tick(noisy_run) -> None:
    _, frames, rows = noisy_run
    imu = ticks_with(frames, "gyro_rad_s")
    np.testing.assert_array_equal(imu, np.arange(2, len(frames) + 1, 2))
    for k in imu:
        assert frames[k - 1].accel_m_s2 is not None and frames[k - 1].gyro_rad_s.shape == (3,)
    # ticks without a sample carry NaN in the row
    assert np.isnan(rows[0, K.COL["gyro_x_rad_s"] : K.COL["accel_z_m_s2"] + 1]).all()


def test_mocap_every_tenth_tick_after_the_delay_except_in_dropout(noisy_run) -> None:
    world, frames, _ = noisy_run
    delivered = ticks_with(frames, "mocap_position_m")
    t_s = delivered * TICK_S
    dropout = world.mocap_dropouts[0]
    end_s = dropout.start_s + dropout.duration_s
    expected = [
        k
        for k in range(10 + MOCAP_DELAY_TICKS, len(frames) + 1, 10)
        if not dropout.start_s - 1e-9 <= k * TICK_S <= end_s + 1e-9
    ]
    inside = (t_s > dropout.start_s + 1e-9) & (t_s < end_s - 1e-9)
    assert not inside.any()
    # apart from the window's two boundary ticks, every delivery is exactly the expected one
    boundary = np.isclose(t_s, dropout.start_s) | np.isclose(t_s, end_s)
    np.testing.assert_array_equal(delivered[~boundary], expected)
    assert delivered.min() == 10 + MOCAP_DELAY_TICKS


def test_mocap_reports_the_pose_of_60_ticks_before_with_its_noise(noisy_run) -> None:
    _, frames, rows = noisy_run
    delivered = ticks_with(frames, "mocap_position_m")
    errors_m = np.array(
        [frames[k - 1].mocap_position_m - rows[k - 1 - MOCAP_DELAY_TICKS, POS] for k in delivered]
    )
    sigma_m = PARAMS.mocap.position_noise_m
    assert 0.6 * sigma_m < errors_m.std() < 1.5 * sigma_m
    assert np.abs(errors_m).max() < 5 * sigma_m
    for k in delivered:
        quat = frames[k - 1].mocap_quat_wxyz
        assert np.linalg.norm(quat) == pytest.approx(1.0, abs=1e-12)
        assert abs(quat[0]) > 0.999  # the robot sits level: near the identity


def test_mocap_delay_is_exactly_60_ticks_on_a_moving_body(make_world) -> None:
    """No floor, no gravity, no noise: the torso drifts at 1 m/s (0.5 mm per tick)."""
    world = make_world("floor = false")
    params = dataclasses.replace(PARAMS, terms=Terms(sensor_noise=False, gravity=False))
    with Plant(world, params, rng=np.random.default_rng(0)) as plant:
        plant.data.qvel[0] = 1.0
        frames, rows = [], []
        for _ in range(200):
            frames.append(plant.step(MotorCommand(0.0, 0.0)))
            rows.append(plant.row.copy())
    rows = np.array(rows)
    delivered = ticks_with(frames, "mocap_position_m")
    assert len(delivered) == (200 - MOCAP_DELAY_TICKS) // 10
    for k in delivered:
        reported = frames[k - 1].mocap_position_m
        np.testing.assert_allclose(reported, rows[k - 1 - MOCAP_DELAY_TICKS, POS], atol=1e-12)
        assert abs(reported[0] - rows[k - 2 - MOCAP_DELAY_TICKS, POS][0]) > 4e-4
        assert abs(reported[0] - rows[k - MOCAP_DELAY_TICKS, POS][0]) > 4e-4


def test_accelerometer_reads_plus_g_at_rest_on_the_floor() -> None:
    frames, rows = run_plant(load_world("hover"), QUIET, 500)
    settled = [f for f in frames[200:] if f.accel_m_s2 is not None]
    accel = np.array([f.accel_m_s2 for f in settled])
    gyro = np.array([f.gyro_rad_s for f in settled])
    np.testing.assert_allclose(accel.mean(axis=0), [0.0, 0.0, 9.81], atol=0.02)
    assert np.abs(accel - [0.0, 0.0, 9.81]).max() < 0.1
    assert np.abs(gyro).max() < 1e-2
    assert rows[-1, K.COL["contact_gear"]] == 1.0


def test_accelerometer_with_noise_averages_to_plus_g() -> None:
    frames, _ = run_plant(load_world("hover"), PARAMS, 1000, seed=3)
    accel = np.array([f.accel_m_s2 for f in frames[200:] if f.accel_m_s2 is not None])
    np.testing.assert_allclose(accel.mean(axis=0), [0.0, 0.0, 9.81], atol=0.25)
    noise = PARAMS.imu.accel_noise_m_s2
    assert 0.6 * noise < accel[:, 0].std() < 1.6 * noise


# --- determinism -------------------------------------------------------------------------


def test_without_noise_the_seed_does_not_matter(quiet_runs) -> None:
    (frames_1, rows_1), (frames_2, rows_2) = quiet_runs[1], quiet_runs[2]
    np.testing.assert_array_equal(rows_1, rows_2)
    assert len(frames_1) == len(frames_2)


def test_with_noise_same_seed_same_run_other_seed_other_run(noisy_run) -> None:
    world, _, rows = noisy_run
    _, again = run_plant(world, PARAMS, 600, volts=8.0, seed=0)
    np.testing.assert_array_equal(again, rows)
    _, other = run_plant(world, PARAMS, 600, volts=8.0, seed=1)
    sensors = slice(1, NSENSOR)
    assert not np.array_equal(np.nan_to_num(other[:, sensors]), np.nan_to_num(rows[:, sensors]))
    differing = np.mean(other[:, K.COL["current_left_a"]] != rows[:, K.COL["current_left_a"]])
    assert differing > 0.5


# --- several plants in one process -------------------------------------------------------

WINDY_PLINTH = """
floor = false
[[box]]
center = [0.0, 0.0, 0.02]
size = [0.3, 0.3, 0.04]
[[gust]]
start_s = 0.0
duration_s = 1.0
velocity = [0.8, -0.3, 0.0]
"""


def test_two_plants_stepped_alternately_match_each_alone(make_world) -> None:
    worlds = (load_world("hover"), make_world(WINDY_PLINTH, name="windy"))
    ticks = 300
    alone = [run_plant(w, PARAMS, ticks, volts=12.0)[1] for w in worlds]
    assert not np.allclose(alone[0][:, NSENSOR:], alone[1][:, NSENSOR:])
    together = [np.zeros_like(alone[0]), np.zeros_like(alone[1])]
    plants = [Plant(w, PARAMS, rng=np.random.default_rng(0)) for w in worlds]
    try:
        for k in range(ticks):
            for i in (0, 1):
                if plants[i] is not None:
                    plants[i].step(MotorCommand(12.0, 12.0))
                    together[i][k] = plants[i].row
            if k == 2 * ticks // 3:  # one plant leaving must not disturb the other
                plants[0].close()
                plants[0] = None
                together[0][k + 1 :] = alone[0][k + 1 :]
    finally:
        for plant in plants:
            if plant is not None:
                plant.close()
    for i in (0, 1):
        np.testing.assert_array_equal(together[i], alone[i])


def test_passive_callback_is_removed_with_the_last_plant() -> None:
    before = mujoco.get_mjcb_passive()
    world = load_world("hover")
    first = Plant(world, PARAMS, rng=np.random.default_rng(0))
    second = Plant(world, PARAMS, rng=np.random.default_rng(0))
    assert mujoco.get_mjcb_passive() is not None
    first.close()
    assert mujoco.get_mjcb_passive() is not None
    second.step(MotorCommand(10.0, 10.0))
    assert second.truth()["aero_lift_n"] != 0.0
    second.close()
    second.close()  # idempotent
    assert mujoco.get_mjcb_passive() == before


# --- clearance rays ----------------------------------------------------------------------

RAMP_PITCH_DEG = 20.0
RAMP_AND_STEP = """
[[box]]
name = "ramp"
center = [0.0, 0.0, 0.05]
size = [0.6, 0.6, 0.01]
euler_deg = [0.0, -20.0, 0.0]
[[box]]
name = "step-left"
center = [1.0, 0.2, 0.015]
size = [0.4, 0.4, 0.03]
[[box]]
name = "step-across"
center = [2.0, 0.0, 0.015]
size = [0.4, 0.6, 0.03]
[mission]
start = [-1.0, 0.0]
goal = [2.0, 0.0]
"""


def surface_below_m(x_m: float, y_m: float) -> float:
    """Analytic height of RAMP_AND_STEP's surface under (x, y): ramp plane, steps, floor."""
    if abs(x_m) < 0.25 and abs(y_m) < 0.3:  # well inside the ramp's top face
        pitch = math.radians(RAMP_PITCH_DEG)
        normal = np.array([-math.sin(pitch), 0.0, math.cos(pitch)])  # box z axis, world
        on_face = np.array([0.0, 0.0, 0.05]) + 0.005 * normal
        return float(on_face[2] - (normal[0] * (x_m - on_face[0])) / normal[2])
    if 0.8 < x_m < 1.2 and 0.0 < y_m < 0.4:
        return 0.03
    if 1.8 < x_m < 2.2 and abs(y_m) < 0.3:
        return 0.03
    return 0.0


def ray_origins_m(plant: Plant) -> list[np.ndarray]:
    """Each wing's ray origin from the state in ``plant.data``: hinge + r_cp along the span."""
    r_cp_m = plant.params.wing.center_of_pressure_span_m
    origins = []
    for side, sign in ((0, 1.0), (1, -1.0)):
        body = plant.index.wing_body[side]
        span = sign * plant.data.xmat[body].reshape(3, 3)[:, 1]
        origins.append(plant.data.xpos[body] + r_cp_m * span)
    return origins


def quat_wxyz(roll_deg: float, pitch_deg: float) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_euler2Quat(quat, np.radians([roll_deg, pitch_deg, 0.0]), "xyz")
    return quat


@pytest.mark.parametrize(
    ("position_m", "roll_deg", "pitch_deg", "volts"),
    [
        ((0.0, 0.0, 0.20), 0.0, 0.0, 10.0),  # over the ramp's middle
        ((0.1, 0.05, 0.16), 0.0, 0.0, 0.0),  # up the ramp, off-centre
        ((-0.12, 0.0, 0.14), 15.0, -10.0, 12.0),  # low on the ramp, body tilted
        ((1.0, 0.0, 0.12), 0.0, 0.0, 10.0),  # left wing over the step, right over the floor
        ((2.0, 0.0, 0.10), 0.0, 0.0, 10.0),  # both wings over the step
        ((1.0, 0.0, 0.10), -20.0, 0.0, 0.0),  # straddling the step edge, rolled
    ],
)
def test_clearance_is_measured_along_the_normal_of_the_surface_below(
    make_world, position_m, roll_deg, pitch_deg, volts
) -> None:
    world = make_world(RAMP_AND_STEP, name="ramp-and-step")
    with Plant(world, PARAMS, rng=np.random.default_rng(0)) as plant:
        plant.data.qpos[0:3] = position_m
        plant.data.qpos[3:7] = quat_wxyz(roll_deg, pitch_deg)
        plant.data.qvel[:] = 0.0
        mujoco.mj_forward(plant.model, plant.data)
        plant.step(MotorCommand(volts, volts))
        for side, origin in zip(("left", "right"), ray_origins_m(plant), strict=True):
            expected_m = origin[2] - surface_below_m(origin[0], origin[1])
            if abs(origin[0]) < 0.25 and abs(origin[1]) < 0.3:  # over the ramp
                expected_m *= math.cos(math.radians(RAMP_PITCH_DEG))
            measured_m = plant.row[K.COL[f"clearance_{side}_m"]]
            assert measured_m == pytest.approx(expected_m, abs=1e-3)
            assert 0.03 < measured_m < 0.25


def test_step_edge_splits_the_two_clearances(make_world) -> None:
    world = make_world(RAMP_AND_STEP, name="ramp-and-step")
    with Plant(world, PARAMS, rng=np.random.default_rng(0)) as plant:
        plant.data.qpos[0:3] = (1.0, 0.0, 0.12)
        mujoco.mj_forward(plant.model, plant.data)
        plant.step(MotorCommand(0.0, 0.0))
        truth = plant.truth()
        assert truth["clearance_right_m"] - truth["clearance_left_m"] == pytest.approx(
            0.03, abs=1e-3
        )


def test_nothing_below_reads_infinite_clearance(make_world) -> None:
    with Plant(make_world("floor = false"), PARAMS, rng=np.random.default_rng(0)) as plant:
        plant.step(MotorCommand(0.0, 0.0))
        assert plant.truth()["clearance_left_m"] == math.inf
        assert plant.truth()["clearance_right_m"] == math.inf
    with Plant(load_world("hover"), PARAMS, rng=np.random.default_rng(0)) as plant:
        plant.data.qpos[2] = 1.5 * PARAMS.ground_effect.max_ray_m
        mujoco.mj_forward(plant.model, plant.data)
        plant.step(MotorCommand(0.0, 0.0))
        assert plant.truth()["clearance_left_m"] == math.inf


def test_stand_clearance_is_the_set_height() -> None:
    chord_m = PARAMS.wing.mean_chord_m
    with stand_plant(StandConfig(12.0, 3.3, 1), PARAMS, np.random.default_rng(0)) as plant:
        for _ in range(20):
            plant.step(MotorCommand(12.0, 12.0))
        truth = plant.truth()
    assert truth["clearance_left_m"] == pytest.approx(3.3 * chord_m, abs=1e-9)
    assert truth["clearance_right_m"] == pytest.approx(3.3 * chord_m, abs=1e-9)


# --- gusts and truth -----------------------------------------------------------------------


def test_gust_blows_in_its_window_only(make_world) -> None:
    world = make_world(
        """
[[gust]]
start_s = 0.05
duration_s = 0.05
velocity = [1.0, 2.0, -0.5]
"""
    )
    wind = slice(K.COL["wind_x_m_s"], K.COL["wind_z_m_s"] + 1)
    _, rows = run_plant(world, PARAMS, 300)
    start_tick = round(0.05 / TICK_S)  # the tick that starts at 0.05 s is the first in wind
    end_tick = round(0.10 / TICK_S)
    np.testing.assert_array_equal(rows[:start_tick, wind], 0.0)
    np.testing.assert_array_equal(rows[start_tick:end_tick, wind], [[1.0, 2.0, -0.5]] * 100)
    np.testing.assert_array_equal(rows[end_tick:, wind], 0.0)
    still = dataclasses.replace(PARAMS, terms=Terms(gusts=False))
    _, calm = run_plant(world, still, 300)
    np.testing.assert_array_equal(calm[:, wind], 0.0)


def test_truth_has_every_column() -> None:
    with Plant(load_world("hover"), PARAMS, rng=np.random.default_rng(0)) as plant:
        plant.step(MotorCommand(5.0, 5.0))
        truth = plant.truth()
    assert tuple(truth) == TRUTH_COLUMNS
    assert all(math.isfinite(v) for name, v in truth.items() if name not in CONTACT_COLUMNS)

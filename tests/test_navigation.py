"""Navigation behaviours in isolation: the terrain follower's ground belief, the wall
avoider's manoeuvre, the mission's ground search and route progress, maps and scoring."""

import math

import numpy as np
import pytest

from flapnav.experiments.mapping import merge_maps, obstacle_contours
from flapnav.experiments.scoring import obstacle_errors_m, terrain_errors_m
from flapnav.flight.config import ModelParams
from flapnav.flight.events import ClearanceEstimate, ClearanceState, CollisionEvent, Direction
from flapnav.flight.mission import Mission, MissionPlan, Phase
from flapnav.flight.navigation import (
    TerrainFollower,
    TerrainParams,
    WallAvoider,
    contact_reach_m,
)
from flapnav.flight.waveform import WingKinematics
from flapnav.flight.wingbeat import HalfStroke
from flapnav.world import parse_world

CHORD = 0.0212


def estimate(clearance_chords, state=ClearanceState.IN_BAND, uncertainty=0.05, alternative=None):
    return ClearanceEstimate(
        t_s=1.0,
        state=state,
        clearance_chords=clearance_chords,
        clearance_m=None if clearance_chords is None else clearance_chords * CHORD,
        alternative_chords=alternative,
        uncertainty_chords=uncertainty,
        minimum_chords=2.3,
        ceiling_chords=4.1,
        relative_current=1.0,
        left_chords=clearance_chords,
        right_chords=clearance_chords,
    )


def test_terrain_belief_converges_to_the_sensed_ground_and_maps_it():
    follower = TerrainFollower(TerrainParams(), CHORD)
    stroke_plane_z = 0.10
    for _ in range(40):  # ground 3 c̄ below the stroke plane: at 0.10 − 0.0636 m
        follower.on_wingbeat(estimate(3.0), stroke_plane_z, np.array([0.2, 0.1]))
    assert follower.confirmed
    assert follower.ground_z == pytest.approx(0.10 - 3.0 * CHORD, abs=1e-6)
    assert len(follower.samples) == 40
    assert follower.samples[-1].x_m == 0.2 and follower.samples[-1].z_m == pytest.approx(0.0364)


def test_uncertain_or_ambiguous_readings_do_not_move_the_belief_toward_them():
    follower = TerrainFollower(TerrainParams(), CHORD)
    for _ in range(10):
        follower.on_wingbeat(estimate(3.3), 0.1, np.zeros(2))
    before = follower.ground_z
    follower.on_wingbeat(estimate(2.5, uncertainty=2.0), 0.1, np.zeros(2))
    assert follower.ground_z == before
    # closer than the drag minimum: the belief is pushed up (the ground is nearer)
    follower.on_wingbeat(estimate(2.3, ClearanceState.TOO_LOW, alternative=1.8), 0.1, np.zeros(2))
    assert follower.ground_z > before
    # no ground effect at all: the ground is at least the ceiling below
    follower = TerrainFollower(TerrainParams(), CHORD)
    follower.on_wingbeat(estimate(3.3), 0.1, np.zeros(2))
    follower.on_wingbeat(estimate(None, ClearanceState.TOO_HIGH), 0.1, np.zeros(2))
    assert 0.1 - follower.ground_z > 3.3 * CHORD


def test_reference_altitude_is_slew_limited():
    follower = TerrainFollower(TerrainParams(slew_m_s=0.04), CHORD)
    follower.reset_reference(0.05)
    z = [follower.reference_z(0.002, 0.15) for _ in range(500)]
    assert np.diff(z).max() <= 0.04 * 0.002 + 1e-12
    assert z[-1] == pytest.approx(0.09)


def strike(direction, t=5.0, balance=None):
    return CollisionEvent(t, direction, 1.5, HalfStroke.FORWARD, 10, balance=balance)


def test_head_on_strike_retreats_and_shifts_then_rejoins_past_the_wall():
    avoider = WallAvoider()
    travel = np.array([1.0, 0.0])
    obstacle = avoider.on_collision(
        strike(Direction.FRONT), np.array([-0.08, 0.0, 0.05]), travel, 0.27
    )
    assert obstacle.x_m == pytest.approx(-0.08 + contact_reach_m(Direction.FRONT)[0])
    assert obstacle.direction is Direction.FRONT
    assert avoider.retreating(5.5) and not avoider.retreating(6.1)
    np.testing.assert_allclose(avoider.retreat_target(), [-0.12, 0.0])
    assert avoider.offset_m == pytest.approx(0.08)  # shifted to one side
    # struck head-on again shortly: one episode; later, again: shift further the same way
    avoider.on_collision(strike(Direction.FRONT, 5.3), np.array([-0.08, 0.08, 0.05]), travel, 0.27)
    assert avoider.offset_m == pytest.approx(0.08)
    avoider.on_collision(strike(Direction.FRONT, 8.0), np.array([-0.08, 0.08, 0.05]), travel, 0.27)
    assert avoider.offset_m == pytest.approx(0.16)
    avoider.update_offset(1.0, 0.30)  # not yet past the strike point: keep the offset
    assert avoider.offset_m == pytest.approx(0.16)
    for _ in range(20):
        avoider.update_offset(1.0, 0.60)
    assert avoider.offset_m == 0.0


@pytest.mark.parametrize(
    ("direction", "sign"), [(Direction.FRONT_LEFT, -1), (Direction.BACK_RIGHT, 1)]
)
def test_side_strike_shifts_away_from_the_struck_side(direction, sign):
    avoider = WallAvoider()
    avoider.on_collision(strike(direction), np.zeros(3), np.array([1.0, 0.0]), 0.0)
    assert np.sign(avoider.offset_m) == sign


def test_head_on_strikes_keep_going_round_and_one_wing_strikes_shift_away_from_that_side():
    avoider = WallAvoider()
    travel = np.array([1.0, 0.0])
    position = np.array([-0.08, 0.0, 0.05])
    offsets = []
    for k, direction in enumerate(
        [Direction.FRONT_LEFT, Direction.FRONT, Direction.BACK, Direction.FRONT]
    ):
        avoider.on_collision(strike(direction, 5.0 + 3 * k), position, travel, 0.27)
        offsets.append(avoider.offset_m)
    # the left wing sends it right; head-on strikes (whichever sweep was sensed) further right
    assert offsets == pytest.approx([-0.08, -0.16, -0.24, -0.32])
    # one right-wing strike would turn the shift back: it keeps going (the struck wing is
    # read wrong as often as right in free flight); a second in a row turns it back left
    avoider.on_collision(strike(Direction.FRONT_RIGHT, 20.0), position, travel, 0.27)
    assert avoider.offset_m == pytest.approx(-0.40)
    avoider.on_collision(strike(Direction.FRONT_RIGHT, 23.0), position, travel, 0.27)
    assert avoider.offset_m == pytest.approx(-0.32)
    # head-on strikes keep going that way (left)
    for t in (26.0, 29.0):
        avoider.on_collision(strike(Direction.FRONT, t), position, travel, 0.27)
    assert avoider.offset_m == pytest.approx(-0.16)


def test_at_the_largest_offset_a_head_on_strike_turns_round_for_good():
    avoider = WallAvoider()
    travel, position = np.array([1.0, 0.0]), np.array([-0.08, 0.0, 0.05])
    offsets = []
    for k in range(7):
        avoider.on_collision(strike(Direction.FRONT, 5.0 + 3 * k), position, travel, 0.27)
        offsets.append(avoider.offset_m)
    assert offsets == pytest.approx([0.08, 0.16, 0.24, 0.32, 0.40, 0.32, 0.24])


def test_a_strike_is_placed_at_the_closest_approach_since_its_first_hit():
    avoider = WallAvoider()
    travel = np.array([1.0, 0.0])
    # touched at x = -0.075, pushed back to -0.10 by the time the strike is confirmed
    path = np.array([[-0.09, 0, 0.05], [-0.075, 0.01, 0.05], [-0.085, 0, 0.05], [-0.1, 0, 0.05]])
    obstacle = avoider.on_collision(strike(Direction.FRONT, balance=0.3), path, travel, 0.27)
    assert obstacle.direction is Direction.FRONT  # perception's direction, as it was sensed
    assert obstacle.x_m == pytest.approx(-0.075 + contact_reach_m(Direction.FRONT)[0])
    assert obstacle.y_m == pytest.approx(0.01)


def test_the_contact_point_is_the_struck_spar_tip():
    """One wing: its tip at half its stroke amplitude in the struck sweep; both: between
    the tips at the sweep's end (shoulder 13.95 mm, wing 70 mm, 0.1025 rad/V)."""
    kinematics = WingKinematics(11.0, differential_v=0.5)
    length, shoulder = 0.070, 13.95e-3
    half_left = 0.5 * 0.1025 * 11.5  # left wing: V_s + δV = 11.5 V, 67.5° amplitude
    x, y = contact_reach_m(Direction.FRONT_LEFT, kinematics)
    assert (x, y) == pytest.approx(
        (length * math.sin(half_left), shoulder + length * math.cos(half_left)), abs=1e-9
    )
    assert math.hypot(x, y - shoulder) == pytest.approx(length)  # on the tip's arc
    half_right = 0.5 * 0.1025 * 10.5
    x, y = contact_reach_m(Direction.BACK_RIGHT, kinematics)
    assert (x, y) == pytest.approx(
        (-length * math.sin(half_right), -shoulder - length * math.cos(half_right)), abs=1e-9
    )
    assert contact_reach_m(Direction.FRONT, kinematics) == pytest.approx(
        (length * math.sin(0.1025 * 11.0), 0.0)
    )
    # no command given: the hover drive of the nominal thrust map (10.9 V)
    hover = WingKinematics(ModelParams().hover_drive_v)
    assert contact_reach_m(Direction.BACK) == pytest.approx(contact_reach_m(Direction.BACK, hover))


@pytest.mark.parametrize("stroke_deg", [0.0, 20.0, 40.0, 60.0])
def test_a_pillar_met_anywhere_on_the_tip_arc_maps_within_its_bound(stroke_deg):
    """A pillar's edge touched by the left tip at any stroke angle of the forward sweep (0:
    beside the robot, 60°: near the sweep's end at 11 V) is mapped within 2·L·sin(A/4) of it
    (2.3 cm at 11 V's 64.6°), wherever the robot stands."""
    kinematics = WingKinematics(11.0)
    length, shoulder, amplitude = 0.070, 13.95e-3, 0.1025 * 11.0
    body = np.array([0.31, -0.12, 0.05])
    stroke = math.radians(stroke_deg)
    edge = body[:2] + np.array([length * math.sin(stroke), shoulder + length * math.cos(stroke)])
    reach = contact_reach_m(Direction.FRONT_LEFT, kinematics)
    obstacle = WallAvoider().on_collision(
        strike(Direction.FRONT_LEFT), body, np.array([1.0, 0.0]), 0.27, reach
    )
    miss = math.hypot(obstacle.x_m - edge[0], obstacle.y_m - edge[1])
    assert miss <= 2.0 * length * math.sin(amplitude / 4.0) + 1e-9


def test_an_offset_taken_near_the_goal_is_given_back_at_the_goal():
    avoider = WallAvoider()
    avoider.on_collision(strike(Direction.FRONT), np.zeros(3), np.array([1.0, 0.0]), 0.65)
    for _ in range(20):
        avoider.update_offset(1.0, 0.70, at_route_end=False)
    assert avoider.offset_m != 0.0  # the strike point is not passed yet
    for _ in range(20):
        avoider.update_offset(1.0, 0.70, at_route_end=True)
    assert avoider.offset_m == 0.0


def plan(**kw):
    base = dict(
        route_m=((0.0, 0.0), (0.3, 0.0)),
        cruise_speed_m_s=0.1,
        clearance_m=3.3 * CHORD,
        rest_stroke_plane_m=0.0405,
        stroke_plane_offset_m=0.019,
        chord_m=CHORD,
    )
    base.update(kw)
    return MissionPlan(**base)


def test_ground_search_climbs_out_of_ground_effect_then_descends_and_holds_until_confirmed():
    p = plan(sense_ground=True)
    mission = Mission(p)
    z0 = 0.0215  # resting: the pad is at z0 + offset − rest stroke-plane height
    pad = z0 + p.stroke_plane_offset_m - p.rest_stroke_plane_m
    bottom = pad + p.clearance_m - p.stroke_plane_offset_m
    t, z = 0.0, z0
    phases, search_z = [], []
    for _ in range(8000):
        ref = mission.update(t, np.array([0.0, 0.0, z]))
        z = ref.position_m[2]
        phases.append(mission.phase)
        t += 0.002
        if mission.phase == Phase.GROUND_SEARCH:
            search_z.append(z)
            if 500 < len(search_z) < 1000:  # a second without readings first: it only holds
                clearance = (z + p.stroke_plane_offset_m - pad) / CHORD
                for _ in range(6):
                    mission.on_wingbeat(estimate(clearance))
    assert Phase.REFERENCE in phases and Phase.GROUND_SEARCH in phases
    assert phases.index(Phase.REFERENCE) < phases.index(Phase.GROUND_SEARCH)
    assert np.allclose(search_z, bottom, atol=1e-9)  # held at the clearance over the pad
    assert mission.phase in (Phase.HOVER, Phase.ROUTE)
    assert mission.terrain.confirmed


def test_route_reference_never_runs_far_ahead_of_a_held_back_robot():
    mission = Mission(plan(hover_s=0.0))
    t = 0.0
    position = np.array([0.0, 0.0, 0.0215])
    for _ in range(3000):
        ref = mission.update(t, position)
        if mission.phase != Phase.ROUTE:
            position = ref.position_m.copy()
        t += 0.002
    assert mission.phase == Phase.ROUTE
    assert mission.progress_m <= mission.along_track_m(position[:2]) + mission.plan.max_lead_m


WORLD = parse_world(
    'name = "w"\n[[box]]\ncenter = [0.0, 0.0, 0.15]\nsize = [0.02, 0.3, 0.3]\n'
    "[[box]]\ncenter = [0.5, 0.0, 0.01]\nsize = [0.2, 0.3, 0.02]\n"
    "[mission]\nstart = [-0.3, 0.0]\ngoal = [0.3, 0.0]\n",
    "w.toml",
)


def test_scoring_against_the_true_geometry():
    terrain = [[0.5, 0.0, 0.021], [-0.2, 0.0, -0.003]]
    np.testing.assert_allclose(terrain_errors_m(terrain, WORLD), [0.001, -0.003], atol=1e-9)
    obstacles = [{"x": -0.03, "y": 0.0, "z": 0.05}, {"x": 0.0, "y": 0.2, "z": 0.05}]
    np.testing.assert_allclose(obstacle_errors_m(obstacles, WORLD), [0.02, 0.05], atol=1e-9)


def test_strike_points_outline_the_wall_and_maps_merge():
    points = [{"x": -0.02, "y": y, "z": 0.05} for y in np.linspace(-0.14, 0.14, 8)]
    contours = obstacle_contours([*points, {"x": 0.5, "y": 0.5, "z": 0.05}])
    assert len(contours) == 1 and len(contours[0]) == 8
    assert np.ptp(contours[0][:, 1]) == pytest.approx(0.28)
    merged = merge_maps(
        [
            {"terrain": [[0, 0, 0]], "obstacles": points[:2]},
            {"terrain": [[1, 0, 0]], "obstacles": []},
        ]
    )
    assert merged["flights"] == 2 and len(merged["terrain"]) == 2 and len(merged["obstacles"]) == 2


def test_ground_search_without_a_usable_reading_takes_the_known_pad_after_its_timeout():
    p = plan(sense_ground=True)
    mission = Mission(p)
    z0 = 0.0215
    t, z, entered = 0.0, z0, None
    for _ in range(10000):
        z = mission.update(t, np.array([0.0, 0.0, z])).position_m[2]
        if mission.phase == Phase.GROUND_SEARCH and entered is None:
            entered = t
        if mission.phase in (Phase.HOVER, Phase.ROUTE):
            break
        t += 0.002
    assert entered is not None and mission.phase in (Phase.HOVER, Phase.ROUTE)
    assert t - entered == pytest.approx(p.terrain.search_timeout_s, abs=0.01)
    assert mission.ground_z() == pytest.approx(z0 + p.stroke_plane_offset_m - p.rest_stroke_plane_m)


def _reading(t_s, clearance_chords):
    from dataclasses import replace

    return replace(estimate(clearance_chords), t_s=t_s)


def test_a_rising_slope_raises_the_clearance_by_ring_reach_times_slope():
    follower = TerrainFollower(TerrainParams(), CHORD)
    slope, clearance = math.tan(math.radians(20.0)), 3.3 * CHORD
    for k in range(40):  # along a 20-degree ramp at 3 mm per wingbeat, at the clearance
        x = 0.003 * k
        follower.on_wingbeat(_reading(k / 34, 3.3), slope * x + clearance, np.array([x, 0.0]))
    assert follower.slope() == pytest.approx(slope, rel=0.05)
    assert follower.slope_margin_m(0.0615) == pytest.approx(0.0615 * slope, rel=0.05)
    # falling ground and hovering in place measure no slope
    down = TerrainFollower(TerrainParams(), CHORD)
    still = TerrainFollower(TerrainParams(), CHORD)
    for k in range(40):
        x = 0.003 * k
        down.on_wingbeat(_reading(k / 34, 3.3), -slope * x + clearance, np.array([x, 0.0]))
        still.on_wingbeat(_reading(k / 34, 3.3), clearance + 1e-4 * k, np.array([1e-4 * k, 0.0]))
    assert down.slope() == 0.0 and still.slope() == 0.0


def test_a_reading_that_climbs_with_the_robot_cannot_carry_the_ground_up():
    follower = TerrainFollower(TerrainParams(), CHORD)
    for k in range(300):  # in place, the stroke plane rising 1 mm per wingbeat, "3.3 c̄" below
        follower.on_wingbeat(_reading(k / 34, 3.3), 0.07 + 0.001 * k, np.array([0.0, 0.0]))
    assert follower.ground_z <= 0.07 - 3.3 * CHORD + TerrainParams().max_step_m + 1e-9


def test_a_route_that_folds_back_on_itself_is_flown_to_its_end():
    # out and back twice: each leg passes over the last; with the first of the nearest route
    # points, the reference stuck 5 cm past the first turn
    legs = ((0.0, 0.0), (0.3, 0.0), (-0.3, 0.0), (0.3, 0.0), (-0.3, 0.0))
    mission = Mission(plan(route_m=legs, hover_s=0.0))
    t, position = 0.0, np.array([0.0, 0.0, 0.0215])
    turns = []
    for _ in range(20000):
        ref = mission.update(t, position)
        position = ref.position_m.copy()  # a robot that follows its reference exactly
        turns.append(position[0])
        t += 0.002
        if mission.reached_goal:
            break
    assert mission.reached_goal and t < 30.0  # 2.1 m at 0.1 m/s after the take-off
    x = np.array(turns)
    assert x.max() > 0.29 and x.min() < -0.29
    # x = 0.25 lies on every leg: 0.25, 0.35, 1.45 and 1.55 m along the route
    point = np.array([0.25, 0.002])
    assert mission.along_track_m(point) == pytest.approx(0.25)  # the first of the nearest
    assert mission.along_track_m(point, 0.4) == pytest.approx(0.35)
    assert mission.along_track_m(point, 1.0) == pytest.approx(1.45)
    assert mission.along_track_m(point, 1.6) == pytest.approx(1.55)
    assert mission.along_track_m(np.array([0.25, 0.2]), 1.6) == pytest.approx(1.55)

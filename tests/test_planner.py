"""Goal-only navigation: the route planned around what the robot felt, and the mission that
plans again after each strike and starts from an earlier flight's map."""

import itertools
import json

import numpy as np
import pytest

from flapnav.config import ConfigError
from flapnav.experiments.flight import FlightOptions
from flapnav.flight.events import CollisionEvent, Direction
from flapnav.flight.mission import Mission, MissionPlan, Phase
from flapnav.flight.planner import PlannerParams, plan_route
from flapnav.flight.wingbeat import HalfStroke

CHORD = 0.0212
CLEAR = PlannerParams().clear_m


def _clearance(route: np.ndarray, felt: np.ndarray) -> float:
    """The least distance from the route's legs (sampled every 5 mm) to a felt point."""
    points = np.array(
        [
            a + t * (b - a)
            for a, b in itertools.pairwise(route)
            for t in np.linspace(0.0, 1.0, max(2, int(np.linalg.norm(b - a) / 0.005)))
        ]
    )
    return float(np.min(np.linalg.norm(points[:, None, :] - felt[None, :, :], axis=2)))


def test_felt_points_near_each_other_are_one_wall_that_goes_on_past_them():
    wall = np.array([(0.5, 0.0), (0.5, 0.1)])
    # the way round passes the wall's ends extended by extend_m, not the points' discs alone
    route = plan_route((0, 0.05), (1, 0.05), wall)
    reach = 0.1 + PlannerParams().extend_m + CLEAR
    assert route[:, 1].max() >= reach - 0.03 or route[:, 1].min() <= -(reach - 0.1) + 0.03
    assert _clearance(route, np.array([(0.5, 0.1 + PlannerParams().extend_m)])) >= CLEAR - 0.03


def test_nothing_felt_goes_straight_and_a_felt_wall_is_gone_round():
    assert plan_route((0, 0), (1, 0), []).tolist() == [[0, 0], [1, 0]]
    wall = np.array([(0.5, y) for y in np.arange(-0.2, 0.21, 0.05)])
    route = plan_route((0, 0), (1, 0), wall)
    assert route[0].tolist() == [0, 0] and route[-1].tolist() == [1, 0]
    assert _clearance(route, wall) >= CLEAR - 0.02  # the grid's cell
    assert np.abs(route[:, 1]).max() > 0.2 + CLEAR - 0.03  # round the wall's end
    length = np.sum(np.linalg.norm(np.diff(route, axis=0), axis=1))
    assert length < 1.0 + 2 * 0.35  # not a long way round


def test_a_felt_corridor_is_flown_down_its_middle():
    felt = np.array([(x, s * 0.1424) for x in np.arange(0.0, 0.61, 0.05) for s in (1, -1)])
    route = plan_route((0.0, 0.03), (0.6, 0.0), felt)
    assert _clearance(route, felt) >= 0.1424 - 0.035  # within 3.5 cm of the middle


def test_a_gap_narrower_than_the_span_is_not_flown_and_no_way_is_none():
    # a wall with a 10 cm gap: narrower than the robot's span, so the way round
    wall = np.array(
        [(0.5, y) for y in (*np.arange(-0.6, -0.04, 0.04), *np.arange(0.06, 0.6, 0.04))]
    )
    route = plan_route((0, 0), (1, 0), wall)
    assert route is None or _clearance(route, wall) >= PlannerParams().min_clear_m - 0.02
    walled_in = np.array([(1.0 + 0.05 * np.cos(a), 0.05 * np.sin(a)) for a in range(6)])
    assert plan_route((0, 0), (1, 0), walled_in) is None  # the goal lies inside a felt wall


def _plan(**kw) -> MissionPlan:
    return MissionPlan(
        route_m=((0.0, 0.0), (1.0, 0.0)),
        cruise_speed_m_s=0.1,
        clearance_m=3.3 * CHORD,
        rest_stroke_plane_m=0.0405,
        stroke_plane_offset_m=0.019,
        chord_m=CHORD,
        hover_s=0.0,
        avoid_walls=True,
        **kw,
    )


def _fly_to_route(mission: Mission, x: float = 0.0) -> float:
    t = 0.0
    while mission.phase != Phase.ROUTE:
        mission.update(t, np.array([x, 0.0, 0.03]))
        t += 0.002
    return t


def test_a_strike_replans_the_route_round_every_point_felt():
    mission = Mission(_plan(replan=True))
    t = _fly_to_route(mission)
    position = np.array([0.43, 0.0, 0.05])
    mission.update(t, position)
    event = CollisionEvent(t, Direction.FRONT, 1.5, HalfStroke.FORWARD, 10, t - 0.05)
    obstacle = mission.on_collision(event)
    assert mission.felt_m == [(obstacle.x_m, obstacle.y_m)] and mission.replans == 1
    route = mission._route
    assert route[-1].tolist() == [1.0, 0.0]  # the goal stays
    assert np.linalg.norm(route[0] - position[:2]) < 1e-9
    assert _clearance(route[1:], np.array(mission.felt_m)) >= CLEAR - 0.03
    assert mission.avoider.offset_m == 0.0  # the route moves, not an offset from it


def test_a_strike_is_placed_where_the_robot_was_at_impact_not_where_it_slid_to():
    from flapnav.flight.navigation import contact_reach_m

    mission = Mission(_plan())
    t = _fly_to_route(mission)
    impact = t
    for _ in range(400):  # sliding 8 cm along the wall in the 0.8 s before confirmation
        mission.update(t, np.array([0.3 + 0.1 * (t - impact), 0.0, 0.05]))
        t += 0.002
    event = CollisionEvent(t, Direction.FRONT_LEFT, 1.5, HalfStroke.FORWARD, 10, impact)
    obstacle = mission.on_collision(event)
    reach = contact_reach_m(Direction.FRONT_LEFT)
    assert obstacle.x_m == pytest.approx(0.3 + reach[0], abs=0.006)  # within its wingbeat
    assert obstacle.y_m == pytest.approx(reach[1])


def test_a_given_route_is_shifted_not_replanned_and_an_earlier_map_is_planned_round():
    mission = Mission(_plan())
    t = _fly_to_route(mission)
    event = CollisionEvent(t, Direction.FRONT, 1.5, HalfStroke.FORWARD, 10, t - 0.05)
    mission.on_collision(event)
    assert mission.replans == 0 and mission.avoider.offset_m != 0.0
    wall = tuple((0.5, y) for y in np.arange(-0.1, 0.11, 0.05))
    mission = Mission(_plan(replan=True, felt_m=wall))
    _fly_to_route(mission)
    assert mission.replans == 1 and len(mission._route) > 2


def test_flight_options_check_the_map_points():
    FlightOptions(felt_m=((0.1, 0.2),))
    for bad in (((0.1,),), ((0.1, float("nan")),), "map"):
        with pytest.raises(ConfigError, match="felt_m"):
            FlightOptions(felt_m=bad)


def test_flight_options_check_the_carried_depth_gain():
    from flapnav.flight.reference import CarriedDepth

    FlightOptions(carried_depth=CarriedDepth((1.1, 0.9), 60))
    for bad in (CarriedDepth((1.1, float("nan")), 60), CarriedDepth((1.1, -1.0), 60), (1.0, 1.0)):
        with pytest.raises(ConfigError, match="carried_depth"):
            FlightOptions(carried_depth=bad)


def _hold(mission: Mission, t: float, x: float, seconds: float) -> float:
    """The robot held at ``x`` on the route (0.03 m up) for ``seconds``."""
    for _ in range(int(seconds / 0.002)):
        mission.update(t, np.array([x, 0.0, 0.03]))
        t += 0.002
    return t


@pytest.mark.parametrize("replan", [True, False])
def test_a_robot_held_back_without_a_strike_avoids_what_holds_it(replan: bool):
    stall_s = MissionPlan.__dataclass_fields__["avoid"].default_factory().stall_s
    mission = Mission(_plan(replan=replan, ahead_reach_m=0.06))
    t = _fly_to_route(mission)
    lead_s = 0.5 * mission.plan.max_lead_m / mission.plan.cruise_speed_m_s  # carrot ahead
    t = _hold(mission, t, 0.0, lead_s + stall_s - 0.1)
    assert mission.blocked == []  # not yet: a gust or a slow start holds it as long
    t = _hold(mission, t, 0.0, 0.2)
    assert len(mission.blocked) == 1
    blocked = mission.blocked[0]
    assert (blocked.x_m, blocked.y_m) == pytest.approx((0.06, 0.0))  # the wing tips ahead
    assert blocked.direction is Direction.FRONT
    reference = mission.update(t, np.array([0.0, 0.0, 0.03]))
    assert reference.position_m[0] < 0.0  # backing off
    if replan:
        assert mission.felt_m == [(blocked.x_m, blocked.y_m)] and mission.replans == 1
    else:
        assert mission.avoider.offset_m != 0.0


def test_a_robot_that_advances_is_not_held_back():
    mission = Mission(_plan(replan=True, ahead_reach_m=0.06))
    t = _fly_to_route(mission)
    x = 0.0
    for _ in range(int(5.0 / 0.002)):  # 5 s at 4 cm/s, under the cruise speed
        mission.update(t, np.array([x, 0.0, 0.03]))
        t, x = t + 0.002, x + 0.04 * 0.002
    assert mission.blocked == []


def _advance_beside(mission: Mission, t: float, offset_m: float, seconds: float) -> float:
    """The robot advancing at the cruise speed, held ``offset_m`` to the right of its route."""
    x = mission._position[0]
    for _ in range(int(seconds / 0.002)):
        mission.update(t, np.array([x, -offset_m, 0.03]))
        t, x = t + 0.002, x + mission.plan.cruise_speed_m_s * 0.002
    return t


def test_a_robot_held_beside_its_route_avoids_what_it_leans_on():
    avoid = MissionPlan.__dataclass_fields__["avoid"].default_factory()
    mission = Mission(_plan(replan=True, ahead_reach_m=0.06, side_reach_m=0.084))
    t = _fly_to_route(mission)
    # advancing, but held to the right of its reference by more than a free robot strays
    t = _advance_beside(mission, t, avoid.hold_lateral_m + 0.01, avoid.stall_s - 0.1)
    assert mission.blocked == []  # not yet: a gust pushes it aside as long
    position = mission._position.copy()
    t = _advance_beside(mission, t, avoid.hold_lateral_m + 0.01, 0.2)
    assert len(mission.blocked) == 1
    blocked = mission.blocked[0]
    assert blocked.direction in (Direction.FRONT_LEFT, Direction.BACK_LEFT)
    # where its left wing tip reaches, beside where it was held
    assert blocked.y_m == pytest.approx(position[1] + 0.084, abs=1e-9)
    assert blocked.x_m == pytest.approx(position[0], abs=0.2 * mission.plan.cruise_speed_m_s)
    assert mission.felt_m == [(blocked.x_m, blocked.y_m)] and mission.replans == 1


def test_a_robot_near_its_route_or_swaying_across_it_is_not_held_sideways():
    avoid = MissionPlan.__dataclass_fields__["avoid"].default_factory()
    mission = Mission(_plan(replan=True, ahead_reach_m=0.06, side_reach_m=0.084))
    t = _fly_to_route(mission)
    t = _advance_beside(mission, t, avoid.hold_lateral_m - 0.01, 3 * avoid.stall_s)
    for _ in range(4):  # swaying past the threshold from side to side
        t = _advance_beside(mission, t, avoid.hold_lateral_m + 0.01, 0.6 * avoid.stall_s)
        t = _advance_beside(mission, t, -avoid.hold_lateral_m - 0.01, 0.6 * avoid.stall_s)
    assert mission.blocked == []


@pytest.mark.slow
def test_flights_in_one_world_start_from_the_map_of_the_ones_before(tmp_path):
    """Two flights in a goal-only wall world of the dev split (randomised robots): the
    second starts from the first's points, and the merged map is scored against the walls."""
    from flapnav.benchmark.generate import generate_world
    from flapnav.experiments.flight import fly_many

    world = generate_world("wall", 1)
    options = FlightOptions(seed=3, randomize=True, sense=True, figures=False)
    results = fly_many(world, tmp_path / "run", 2, options)
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    merged = json.loads((tmp_path / "run" / "map.json").read_text())
    first = json.loads((tmp_path / "run" / "flight-0" / "map.json").read_text())
    assert [r.status.value for r in results] == metrics["statuses"]
    assert metrics["flights"] == metrics["flown"] == 2 and len(metrics["flight_times_s"]) == 2
    assert metrics["strikes"][0] == len(first["obstacles"]) > 0  # the wall was felt
    assert len(merged["obstacles"]) == sum(metrics["strikes"])
    assert metrics["obstacle_error_median_m"] < 0.05  # the felt points lie on the wall
    assert (tmp_path / "run" / "merged_map.png").stat().st_size > 1000

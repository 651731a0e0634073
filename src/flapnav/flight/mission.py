"""The mission state machine: take off, (search the ground), hover, follow the route, land.

It produces the controller's `Reference` from the estimate and composes the navigation
behaviours (`flapnav.flight.navigation`): with ``sense_ground`` the altitude comes from the
terrain follower, after the REFERENCE manoeuvre over the pad and the ground search, else
from the height the robot rested at; with ``avoid_walls`` confirmed strikes make the wall
avoider retreat and shift the route. The robot flies its stroke plane, whose height on its
gear it knows, at the mission's clearance. Reasons: docs/model.md (Missions and behaviours).
"""

from __future__ import annotations

import collections
import enum
import math
from dataclasses import dataclass, field, replace

import numba
import numpy as np

from flapnav.flight.control import Reference
from flapnav.flight.events import ClearanceEstimate, CollisionEvent
from flapnav.flight.navigation import (
    AvoidParams,
    Obstacle,
    TerrainFollower,
    TerrainParams,
    WallAvoider,
)
from flapnav.flight.planner import PlannerParams, plan_route

TOUCHDOWN_MARGIN_M = 0.003  # back within this of the resting height: landed
HELD_UP_M = 0.015  # this far above a descending reference, the robot is standing on something
LAND_SEARCH_M = 0.08  # how far below the believed resting height a landing goes looking
# a strike is placed at the robot's closest approach, in the sensed direction, over its first
# counted wingbeat (± this: the wingbeat's own span), where the spar met the obstacle; later
# positions are the robot's response (pressing into the yielding spar, sliding along a wall)
IMPACT_MARGIN_S = 0.05


class Phase(enum.IntEnum):
    WAIT = 0  # no pose yet
    TAKEOFF = 1
    HOVER = 2
    ROUTE = 3
    LAND = 4
    DONE = 5
    GROUND_SEARCH = 6
    REFERENCE = 7  # over the pad at known clearances: the calibrations referenced in flight


@dataclass(frozen=True)
class MissionPlan:
    """A flight plan in the world frame (metres, seconds)."""

    route_m: tuple[tuple[float, float], ...]  # start, waypoints..., goal
    cruise_speed_m_s: float
    clearance_m: float  # stroke plane above the ground
    rest_stroke_plane_m: float  # the robot's geometry: stroke plane above the ground at rest
    stroke_plane_offset_m: float  # the robot's geometry: stroke plane above the body origin
    chord_m: float
    gear_reach_m: float = 0.0  # the robot's geometry: the landing ring's reach from the axis
    ahead_reach_m: float = 0.0  # the robot's geometry: the wing tips' reach ahead at hover
    side_reach_m: float = 0.0  # the robot's geometry: a wing tip's reach sideways
    hover_s: float = 1.0  # hover after take-off (or ground search) before moving on
    final_hover_s: float = 0.0  # hover at the goal (hover missions: their duration)
    land: bool = True
    # the take-off climbs decisively: a slow climb leaves the landing ring on the floor
    # while the thrust barely carries the weight, and a loaded robot then tips on the ring's
    # edge and skids sideways (dynamic rollover)
    climb_speed_m_s: float = 0.10
    descent_speed_m_s: float = 0.05  # the landing's
    goal_tolerance_m: float = 0.03
    max_lead_m: float = 0.05  # how far the route reference may run ahead of the robot
    # route points this much farther from the robot than the nearest count as near: of
    # those, the one nearest along the route to the reference is the robot's (a route that
    # folds back on itself passes the robot more than once: a leg already flown or one
    # still to come lies as near)
    track_tie_m: float = 0.01
    sense_ground: bool = False
    avoid_walls: bool = False
    terrain: TerrainParams = field(default_factory=TerrainParams)
    avoid: AvoidParams = field(default_factory=AvoidParams)
    # given only the goal: after each strike the route is planned again around every point
    # felt (flapnav.flight.planner), in place of shifting the given route sideways
    replan: bool = False
    planner: PlannerParams = field(default_factory=PlannerParams)
    felt_m: tuple[tuple[float, float], ...] = ()  # points felt before this flight (its map)
    # an earlier flight's reference fitted the depth gain (the robot's geometry): this one
    # references only its current scales, at the lower hover (no far-field hover, no descent)
    depth_carried: bool = False


class Mission:
    """Reference generator: ``update(t, estimated position)`` → Reference, at the control
    rate; ``on_wingbeat`` / ``on_collision`` take perception's reports."""

    def __init__(self, plan: MissionPlan) -> None:
        self.plan = plan
        self.phase = Phase.WAIT
        self._t_phase = 0.0
        self._t_last = 0.0
        self._z_start = 0.0
        self._start_ground_z = 0.0
        self._t_bottom: float | None = None  # when the REFERENCE descent reached its bottom
        self._hold_xy = np.array(plan.route_m[0], dtype=float)
        self._set_route(np.array(plan.route_m, dtype=float))
        self.reached_goal = False
        self._t_goal = 0.0
        self.terrain = TerrainFollower(plan.terrain, plan.chord_m)
        self.avoider = WallAvoider(replace(plan.avoid, shift_m=0.0) if plan.replan else plan.avoid)
        self.felt_m: list[tuple[float, float]] = list(plan.felt_m)
        self.replans = 0
        self.blocked: list[Obstacle] = []  # where progress stalled (on_blocked)
        self._position = np.zeros(3)
        # the last 1.6 s of estimated positions (control ticks), for placing strikes
        self._track: collections.deque[tuple[float, np.ndarray]] = collections.deque(maxlen=800)

    # --- perception's reports -------------------------------------------------------------
    def on_wingbeat(self, estimate: ClearanceEstimate | None) -> None:
        skip = (Phase.WAIT, Phase.TAKEOFF, Phase.REFERENCE, Phase.DONE)
        if self.plan.sense_ground and self.phase not in skip:
            stroke_plane_z = self._position[2] + self.plan.stroke_plane_offset_m
            self.terrain.on_wingbeat(estimate, stroke_plane_z, self._position[:2])

    def on_collision(
        self, event: CollisionEvent, reach_m: tuple[float, float] | None = None
    ) -> Obstacle | None:
        """``reach_m``: where the struck spar met the obstacle (WallAvoider.on_collision)."""
        if not self.plan.avoid_walls or self.phase not in (Phase.ROUTE, Phase.HOVER):
            return None
        _, travel = self._point(self.progress_m)
        margin = 0.0 if event.impact_t_s is None else IMPACT_MARGIN_S
        onset = event.onset_t_s
        path = [p for t, p in self._track if abs(t - onset) <= margin] or [self._position]
        obstacle = self.avoider.on_collision(
            event, np.array(path), travel, self.progress_m, reach_m
        )
        if self.phase == Phase.ROUTE:
            self._replan_round(obstacle)
        return obstacle

    def _replan_round(self, obstacle: Obstacle) -> None:
        """Given only the goal: remember the point felt and plan again from here round it."""
        if self.plan.replan:
            self.felt_m.append((obstacle.x_m, obstacle.y_m))
            self._plan_from(self._position[:2])

    def _plan_from(self, xy: np.ndarray) -> None:
        """Plan the route from ``xy`` to the goal around every point felt (kept when no
        route is found)."""
        route = plan_route(xy, self._route[-1], self.felt_m, self.plan.planner)
        if route is not None:
            self._set_route(route)
            self.replans += 1

    @property
    def route_m(self) -> np.ndarray:
        """The route followed now (start or replanning point, waypoints…, goal)."""
        return self._route.copy()

    def _set_route(self, route_m: np.ndarray) -> None:
        self._route = np.asarray(route_m, dtype=float)
        self._cumulative = cumulative_m(self._route)
        self.progress_m = 0.0
        self._stall = None  # (since when, along-track there): reset by a new route
        self._sideways = None  # (since when, which side) the reference has stood off

    # --- geometry -------------------------------------------------------------------------
    def _point(self, distance_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and unit direction on the route at a distance along it."""
        total = self._cumulative[-1]
        d = min(max(distance_m, 0.0), total)
        if total <= 0.0:
            return self._route[0].copy(), np.array([1.0, 0.0])
        k = int(np.searchsorted(self._cumulative, d, side="right") - 1)
        k = min(k, len(self._route) - 2)
        seg = self._route[k + 1] - self._route[k]
        length = np.linalg.norm(seg)
        direction = seg / length if length > 0 else np.array([1.0, 0.0])
        return self._route[k] + direction * (d - self._cumulative[k]), direction

    def ground_z(self) -> float:
        """The believed ground height below the robot (world z)."""
        if self.plan.sense_ground and self.terrain.ground_z is not None:
            return self.terrain.ground_z
        return self._start_ground_z

    def _pad_bottom_z(self) -> float:
        """Body-origin height of the reference's lower hover: the mission clearance over
        the take-off pad."""
        plan = self.plan
        return self._start_ground_z + plan.clearance_m - plan.stroke_plane_offset_m

    def _cruise_z(self) -> float:
        """Body-origin height that puts the stroke plane at the clearance above the ground
        (plus, over a sensed slope, what keeps the landing ring's edge as clear)."""
        plan = self.plan
        margin = self.terrain.slope_margin_m(plan.gear_reach_m) if plan.sense_ground else 0.0
        return self.ground_z() + plan.clearance_m + margin - plan.stroke_plane_offset_m

    def _enter(self, phase: Phase, t_s: float) -> None:
        self.phase = phase
        self._t_phase = t_s

    # --- the state machine ----------------------------------------------------------------
    def update(self, t_s: float, position_m: np.ndarray) -> Reference:
        plan = self.plan
        dt = max(0.0, t_s - self._t_last)
        self._t_last = t_s
        self._position = np.asarray(position_m, dtype=float).copy()
        self._track.append((t_s, self._position))
        if self.phase == Phase.WAIT:
            self._z_start = float(position_m[2])
            self._start_ground_z = (
                self._z_start + plan.stroke_plane_offset_m - plan.rest_stroke_plane_m
            )
            self._hold_xy = position_m[:2].copy()
            self._enter(Phase.TAKEOFF, t_s)
        tau = t_s - self._t_phase
        if self.phase == Phase.TAKEOFF:
            if plan.sense_ground and plan.depth_carried:
                top = self._pad_bottom_z()  # the reference's lower hover alone
            elif plan.sense_ground:
                top = (
                    self._start_ground_z
                    + plan.terrain.search_clearance_chords * plan.chord_m
                    - plan.stroke_plane_offset_m
                )
            else:
                top = self._cruise_z()
            climbed = plan.climb_speed_m_s * tau >= top - self._z_start
            z = top if climbed else self._z_start + plan.climb_speed_m_s * tau
            vz = 0.0 if climbed else plan.climb_speed_m_s
            if climbed and tau > 0.5:
                self.terrain.reset_reference(top)
                self._enter(Phase.REFERENCE if plan.sense_ground else Phase.HOVER, t_s)
                if plan.depth_carried:
                    self._t_bottom = t_s  # already at the clearance: no descent to it
            return self._reference(self._hold_xy, z, vz=vz)
        if self.phase == Phase.REFERENCE:
            # hover out of ground effect, descend to the clearance over the pad, hover there
            if tau < plan.terrain.reference_s:
                return self._reference(self._hold_xy, self.terrain.reference_z(dt, -math.inf))
            bottom = self._pad_bottom_z()
            if self._t_bottom is None:
                z = self.terrain.descend(dt, plan.terrain.reference_descent_m_s, bottom)
                if z <= bottom:
                    self._t_bottom = t_s
                return self._reference(self._hold_xy, z, vz=-plan.terrain.reference_descent_m_s)
            if t_s - self._t_bottom >= plan.terrain.reference_s:
                self._enter(Phase.GROUND_SEARCH, t_s)
            return self._reference(self._hold_xy, bottom)
        if self.phase == Phase.GROUND_SEARCH:
            # the REFERENCE descent brought the robot to the clearance over the pad: hold
            # there until the ground detector confirms the ground (descending further would
            # take it below the current curve's minimum, where readings are ambiguous), or
            # for at most search_timeout_s, then take the pad's known height
            z = self.terrain.reference_z(dt, -math.inf)
            if not self.terrain.confirmed and tau >= plan.terrain.search_timeout_s:
                self.terrain.assume_ground(self._start_ground_z)
            if self.terrain.confirmed:
                self.terrain.reset_reference(z)
                self._enter(Phase.HOVER, t_s)
            return self._reference(self._hold_xy, z)
        if self.phase == Phase.HOVER:
            if tau >= plan.hover_s:
                self._enter(Phase.ROUTE, t_s)
                if plan.replan and self.felt_m:  # the map of earlier flights
                    self._plan_from(self._hold_xy)
            return self._reference(self._hold_xy, self._z_reference(dt))
        if self.phase == Phase.ROUTE:
            return self._route_reference(t_s, dt, position_m)
        if self.phase == Phase.LAND:
            # descend through the believed resting height, by as much as LAND_SEARCH_M (the
            # believed ground may be too high: out of ground effect the robot only knows a
            # bound); the ground is reached when the robot rests at the believed height or
            # stops following the descending reference (the gear holds it up)
            rest_z = self.ground_z() + plan.rest_stroke_plane_m - plan.stroke_plane_offset_m
            z = max(self._cruise_z() - plan.descent_speed_m_s * tau, rest_z - LAND_SEARCH_M)
            held_up = position_m[2] - z >= HELD_UP_M
            given_up = z <= rest_z - LAND_SEARCH_M
            if position_m[2] <= rest_z + TOUCHDOWN_MARGIN_M or held_up or given_up:
                self._enter(Phase.DONE, t_s)  # on the gear again: motors off
            return self._reference(self._hold_xy, z, vz=-plan.descent_speed_m_s)
        return self._reference(self._hold_xy, float(position_m[2]) - 0.01)

    def _z_reference(self, dt: float) -> float:
        if self.plan.sense_ground:
            return self.terrain.reference_z(dt, self._cruise_z())
        return self._cruise_z()

    def _route_reference(self, t_s: float, dt: float, position_m: np.ndarray) -> Reference:
        plan = self.plan
        avoider = self.avoider
        z = self._z_reference(dt)
        if avoider.retreating(t_s) and avoider.retreat_target() is not None:
            self._stall = self._sideways = None  # backing off is not being held
            return self._reference(avoider.retreat_target(), z)
        total = self._cumulative[-1]
        # the carrot leads the robot by at most max_lead_m: a robot held back (by a wall, a
        # gust) is not dragged toward a reference running away from it
        along_m = self.along_track_m(position_m[:2], self.progress_m)
        lead_limit = along_m + plan.max_lead_m
        self.progress_m = min(total, self.progress_m + plan.cruise_speed_m_s * dt, lead_limit)
        self.progress_m = max(self.progress_m, 0.0)
        ahead = self.progress_m - along_m >= 0.5 * plan.max_lead_m  # the carrot waits ahead
        if self._held_back(t_s, along_m, held=ahead and self.progress_m < total):
            self._on_blocked(t_s, None, self.plan.ahead_reach_m)  # backs off or replans
            return self._route_reference(t_s, 0.0, position_m)
        avoider.update_offset(dt, self.progress_m, self.progress_m >= total)
        point, direction = self._point(self.progress_m)
        left = np.array([-direction[1], direction[0]])
        point = point + avoider.offset_m * left
        lateral_m = float((point - position_m[:2]) @ left)
        if self._held_sideways(t_s, lateral_m):
            self._on_blocked(t_s, math.copysign(1.0, lateral_m) * left, self.plan.side_reach_m)
            return self._route_reference(t_s, 0.0, position_m)
        speed = plan.cruise_speed_m_s if self.progress_m < total else 0.0
        goal = self._route[-1]
        on_goal = self.progress_m >= total and avoider.offset_m == 0.0  # the carrot is there
        at_goal = on_goal and np.linalg.norm(position_m[:2] - goal) < plan.goal_tolerance_m
        if at_goal and not self.reached_goal:
            self.reached_goal = True
            self._t_goal = t_s
        if self.reached_goal and t_s - self._t_goal >= plan.final_hover_s:
            self._hold_xy = goal.copy()
            self._enter(Phase.LAND if plan.land else Phase.DONE, t_s)
        return self._reference(point, z, velocity_xy=speed * direction, settle=on_goal)

    def _held_back(self, t_s: float, along_m: float, held: bool) -> bool:
        """Whether the robot has been held back (AvoidParams.stall_s): its reference
        waiting ahead of it (``held``: at least half the lead limit) and its progress along
        the route stalled."""
        p = self.plan.avoid
        if not held or self._stall is None or along_m - self._stall[1] > p.stall_progress_m:
            self._stall = (t_s, along_m)
            return False
        if t_s - self._stall[0] < p.stall_s:
            return False
        self._stall = (t_s, along_m)
        return True

    def _held_sideways(self, t_s: float, lateral_m: float) -> bool:
        """Whether the robot has stood off its reference to one side by
        AvoidParams.hold_lateral_m or more for AvoidParams.stall_s: something it leans on
        beside it holds it there."""
        p = self.plan.avoid
        if abs(lateral_m) < p.hold_lateral_m:
            self._sideways = None
            return False
        side = math.copysign(1.0, lateral_m)
        if self._sideways is None or self._sideways[1] != side:
            self._sideways = (t_s, side)
            return False
        if t_s - self._sideways[0] < p.stall_s:
            return False
        self._sideways = None
        return True

    def _on_blocked(self, t_s: float, toward: np.ndarray | None, reach_m: float) -> None:
        """Held back: something lies ``reach_m`` from the robot ``toward`` (a unit vector;
        None: along the route)."""
        _, travel = self._point(self.progress_m)
        obstacle = self.avoider.on_blocked(
            t_s,
            self._position,
            travel if toward is None else toward,
            travel,
            self.progress_m,
            reach_m,
        )
        self.blocked.append(obstacle)
        self._replan_round(obstacle)

    @staticmethod
    def _reference(
        xy, z: float, vz: float = 0.0, velocity_xy=(0.0, 0.0), settle: bool = False
    ) -> Reference:
        return Reference(
            np.array([xy[0], xy[1], z]),
            np.array([velocity_xy[0], velocity_xy[1], vz]),
            yaw_rad=0.0,  # the robot keeps its heading: wall sensing is body-relative
            settle=settle,  # integrate a steady offset only where it settles on the goal
        )

    def reference_clearance_chords(self, t_s: float) -> float:
        """The stroke plane's known clearance while the robot references its calibrations
        (c̄): in the REFERENCE phase's two hovers once settled (the lower one alone where
        the depth gain is carried), over the take-off pad whose
        height it knows from standing on it, at the estimated height; 0 in the rest of the
        REFERENCE phase (the climb's transient, the descent between the hovers, whose inflow
        loads the wings: neither referenced nor sensed); NaN outside it (sensing)."""
        plan = self.plan
        if self.phase != Phase.REFERENCE:
            return math.nan
        settle, hold = plan.terrain.settle_s, plan.terrain.reference_s
        in_top = settle <= t_s - self._t_phase < hold
        in_bottom = self._t_bottom is not None and t_s - self._t_bottom >= settle
        if not (in_top or in_bottom):
            return 0.0
        stroke_plane_z = self._position[2] + plan.stroke_plane_offset_m
        return (stroke_plane_z - self._start_ground_z) / plan.chord_m

    @property
    def phase_start_s(self) -> float:
        return self._t_phase

    @property
    def motors_off(self) -> bool:
        return self.phase in (Phase.WAIT, Phase.DONE)

    def done_for_s(self, t_s: float) -> float:
        """How long the mission has been over (0 while it is not)."""
        return t_s - self._t_phase if self.phase == Phase.DONE else 0.0

    def along_track_m(self, xy: np.ndarray, around_m: float | None = None) -> float:
        """Distance along the route of the route point nearest to ``xy``; with ``around_m``,
        of the route points within ``track_tie_m`` of the nearest distance, the one nearest
        along the route to ``around_m``."""
        distance, along = route_points(self._route, xy, self._cumulative)
        around = math.nan if around_m is None else float(around_m)
        return _along_track(distance, along, around, self.plan.track_tie_m)

    @staticmethod
    def cross_track_m(route: np.ndarray, xy: np.ndarray) -> float:
        """Distance from a point to the nearest segment of a polyline."""
        return float(route_points(route, xy)[0].min())


def route_points(
    route: np.ndarray, xy: np.ndarray, points_along_m: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Per segment of the polyline ``route`` (``points_along_m``: :func:`cumulative_m` of
    it, if known), the distance from ``xy`` of the segment's point nearest to it and that
    point's distance along the route."""
    route = np.asarray(route, dtype=float)
    along = cumulative_m(route) if points_along_m is None else points_along_m
    return _route_points(route, along, float(xy[0]), float(xy[1]))


def cumulative_m(route: np.ndarray) -> np.ndarray:
    """The distance along the polyline ``route`` of each of its points."""
    lengths = np.linalg.norm(np.diff(route, axis=0), axis=1)
    return np.concatenate(([0.0], np.cumsum(lengths)))


@numba.njit(cache=True)
def _route_points(
    route: np.ndarray, cumulative_m: np.ndarray, x: float, y: float
) -> tuple[np.ndarray, np.ndarray]:
    n = route.shape[0] - 1
    distance, along = np.empty(n), np.empty(n)
    for k in range(n):
        ax, ay = route[k, 0], route[k, 1]
        sx, sy = route[k + 1, 0] - ax, route[k + 1, 1] - ay
        length = math.sqrt(sx * sx + sy * sy)
        t = (
            0.0
            if length == 0.0
            else min(1.0, max(0.0, ((x - ax) * sx + (y - ay) * sy) / length**2))
        )
        gx, gy = x - (ax + t * sx), y - (ay + t * sy)
        distance[k] = math.sqrt(gx * gx + gy * gy)
        along[k] = cumulative_m[k] + t * length
    return distance, along


@numba.njit(cache=True)
def _along_track(distance: np.ndarray, along: np.ndarray, around_m: float, tie_m: float) -> float:
    """Mission.along_track_m's choice among the segments' nearest points (``around_m`` NaN:
    the nearest, the first along the route on a tie)."""
    best = distance.min()
    chosen = math.inf
    if around_m != around_m:
        for k in range(distance.shape[0]):
            if distance[k] == best and along[k] < chosen:
                chosen = along[k]
        return chosen
    gap = math.inf
    for k in range(distance.shape[0]):
        if distance[k] <= best + tie_m and abs(along[k] - around_m) < gap:
            gap, chosen = abs(along[k] - around_m), along[k]
    return chosen

"""Missions the controller flies: take off, hover, follow a route of waypoints, land.

A small state machine produces the controller's `Reference` from the estimate and the
mission. Heights are relative to where the robot rested at the start: the firmware knows its
own geometry (the stroke plane's height above the ground when standing on its landing gear)
and flies its stroke plane at the mission's clearance above that ground.
"""

from __future__ import annotations

import enum
import itertools
import math
from dataclasses import dataclass

import numpy as np

from flapnav.flight.control import Reference


TOUCHDOWN_MARGIN_M = 0.003  # back within this of the resting height: landed


class Phase(enum.IntEnum):
    WAIT = 0  # no pose yet
    TAKEOFF = 1
    HOVER = 2
    ROUTE = 3
    LAND = 4
    DONE = 5


@dataclass(frozen=True)
class MissionPlan:
    """A flight plan in the world frame (metres, seconds)."""

    route_m: tuple[tuple[float, float], ...]  # start, waypoints..., goal
    cruise_speed_m_s: float
    clearance_m: float  # stroke plane above the ground
    rest_stroke_plane_m: float  # the robot's geometry: stroke plane above the ground at rest
    hover_s: float = 1.0  # hover after take-off before moving on
    final_hover_s: float = 0.0  # hover at the goal (hover missions: their duration)
    land: bool = True
    climb_speed_m_s: float = 0.05
    goal_tolerance_m: float = 0.03


class Mission:
    """Reference generator. ``update(t, estimate position)`` → Reference."""

    def __init__(self, plan: MissionPlan) -> None:
        self.plan = plan
        self.phase = Phase.WAIT
        self._t_phase = 0.0
        self._ground_z: float | None = None
        self._z_start = 0.0
        self._route = np.array(plan.route_m, dtype=float)
        lengths = np.linalg.norm(np.diff(self._route, axis=0), axis=1)
        self._cumulative = np.concatenate(([0.0], np.cumsum(lengths)))
        self._route_s0 = 0.0
        self.reached_goal = False

    @property
    def cruise_z(self) -> float:
        assert self._ground_z is not None
        return self._ground_z + self.plan.clearance_m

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

    def _enter(self, phase: Phase, t_s: float) -> None:
        self.phase = phase
        self._t_phase = t_s

    def update(self, t_s: float, position_m: np.ndarray) -> Reference:
        plan = self.plan
        if self.phase == Phase.WAIT:
            # the body frame's height above the ground at rest, from firmware geometry
            self._z_start = float(position_m[2])
            self._ground_z = self._z_start - plan.rest_stroke_plane_m
            self._hold_xy = position_m[:2].copy()
            self._enter(Phase.TAKEOFF, t_s)
        tau = t_s - self._t_phase
        yaw = self._yaw()
        if self.phase == Phase.TAKEOFF:
            rise = self.cruise_z - self._z_start
            z = self._z_start + min(rise, plan.climb_speed_m_s * tau)
            vz = plan.climb_speed_m_s if z < self.cruise_z else 0.0
            if z >= self.cruise_z and tau > 0.5:
                self._enter(Phase.HOVER, t_s)
            return Reference(np.array([*self._hold_xy, z]), np.array([0.0, 0.0, vz]), yaw_rad=yaw)
        if self.phase == Phase.HOVER:
            if tau >= plan.hover_s:
                self._enter(Phase.ROUTE, t_s)
            return Reference(np.array([*self._hold_xy, self.cruise_z]), yaw_rad=yaw)
        if self.phase == Phase.ROUTE:
            total = self._cumulative[-1]
            distance = plan.cruise_speed_m_s * tau
            point, direction = self._point(distance)
            speed = plan.cruise_speed_m_s if distance < total else 0.0
            goal = self._route[-1]
            at_goal = distance >= total and np.linalg.norm(position_m[:2] - goal) < (
                plan.goal_tolerance_m
            )
            if at_goal and not self.reached_goal:
                self.reached_goal = True
                self._t_goal = t_s
            if self.reached_goal and t_s - self._t_goal >= plan.final_hover_s:
                self._hold_xy = goal.copy()
                self._enter(Phase.LAND if plan.land else Phase.DONE, t_s)
            return Reference(
                np.array([*point, self.cruise_z]),
                np.array([*(speed * direction), 0.0]),
                yaw_rad=yaw,
            )
        if self.phase == Phase.LAND:
            z = self.cruise_z - plan.climb_speed_m_s * tau
            touchdown = self._z_start - 0.01
            if position_m[2] <= self._z_start + TOUCHDOWN_MARGIN_M or z <= touchdown - 0.02:
                self._enter(Phase.DONE, t_s)  # on the gear again (or pressing down): motors off
            return Reference(
                np.array([*self._hold_xy, max(z, touchdown)]),
                np.array([0.0, 0.0, -plan.climb_speed_m_s]),
                yaw_rad=yaw,
            )
        return Reference(np.array([*self._hold_xy, self._z_start - 0.01]), yaw_rad=yaw)

    def _yaw(self) -> float:
        """The robot keeps the heading it started with (wall sensing is body-relative)."""
        return 0.0

    @property
    def motors_off(self) -> bool:
        return self.phase in (Phase.WAIT, Phase.DONE)

    def done_for_s(self, t_s: float) -> float:
        """How long the mission has been over (0 while it is not)."""
        return t_s - self._t_phase if self.phase == Phase.DONE else 0.0

    def route_distance_m(self) -> float:
        return float(self._cumulative[-1])

    @staticmethod
    def cross_track_m(route: np.ndarray, xy: np.ndarray) -> float:
        """Distance from a point to the nearest segment of a polyline."""
        best = math.inf
        for a, b in itertools.pairwise(route):
            seg = b - a
            length2 = float(seg @ seg)
            t = 0.0 if length2 == 0 else min(1.0, max(0.0, float((xy - a) @ seg) / length2))
            best = min(best, float(np.linalg.norm(xy - (a + t * seg))))
        return best

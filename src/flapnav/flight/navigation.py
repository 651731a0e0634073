"""Navigation behaviours from wing loading alone: terrain following and wall avoidance.

Each behaviour is fed what perception reports once per wingbeat and gives the mission its
share of the reference. :class:`TerrainFollower` keeps a belief of the ground height below
the robot (the only source of altitude over unknown terrain) and gives a slew-limited
altitude reference; :class:`WallAvoider` answers a confirmed strike by retreating, shifting
the route sideways and rejoining it past the strike. The robot keeps its heading, so a
sensed direction is a world direction. Reasons: docs/model.md (Missions and behaviours).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flapnav.flight.config import ModelParams
from flapnav.flight.events import ClearanceEstimate, ClearanceState, CollisionEvent, Direction
from flapnav.flight.waveform import WingKinematics
from flapnav.flight.wingbeat import HalfStroke, Wing

# Which way a strike's obstacle lies from the body (body x-y, before normalising): by the
# struck wing(s) and sweep; it orders the retreat and the route's shift.
STRIKE_BEARING: dict[Direction, tuple[float, float]] = {
    Direction.FRONT: (1.0, 0.0),
    Direction.BACK: (-1.0, 0.0),
    Direction.FRONT_LEFT: (0.06, 0.05),
    Direction.BACK_LEFT: (-0.06, 0.05),
    Direction.FRONT_RIGHT: (0.06, -0.05),
    Direction.BACK_RIGHT: (-0.06, -0.05),
}


def direction_vector(direction: Direction) -> np.ndarray:
    """Unit vector (body x-y) toward the sensed obstacle."""
    bearing = np.array(STRIKE_BEARING[direction])
    return bearing / np.linalg.norm(bearing)


def contact_reach_m(
    direction: Direction,
    kinematics: WingKinematics | None = None,
    model: ModelParams | None = None,
) -> tuple[float, float]:
    """Where the struck spar met the obstacle, from the body origin (body x-y, m).

    A wing's tip sweeps an arc about its shoulder, out to the stroke amplitude of its drive
    (``kinematics``, the flight software's own command; None: the hover drive). A one-wing
    strike met its obstacle somewhere on that arc in the struck sweep, between mid-stroke
    (a wall beside the robot) and the sweep's end (a wall ahead): the point is the tip at
    half the amplitude, within L·(1 − cos(A/2)) of the plane of any wall met on that arc
    and 2·L·sin(A/4) of any edge (1.1 and 2.2 cm at 65°). Both wings struck: a wall ahead
    or behind, met by both tips at the sweep's end: the point between them."""
    model = model or ModelParams()
    sweep = 1.0 if direction.sweep is HalfStroke.FORWARD else -1.0
    length, shoulder = model.wing_length_m, model.shoulder_half_width_m
    amplitude_v = model.hover_drive_v if kinematics is None else kinematics.amplitude_v
    if len(direction.wings) == 2:
        stroke = model.stroke_amplitude_rad_per_v * amplitude_v
        return (sweep * length * math.sin(stroke), 0.0)
    side = 1.0 if Wing.LEFT in direction.wings else -1.0
    if kinematics is not None:
        amplitude_v += side * kinematics.differential_v  # left: V_s + δV (waveform.py)
    stroke = 0.5 * model.stroke_amplitude_rad_per_v * max(amplitude_v, 0.0)
    return (sweep * length * math.sin(stroke), side * (shoulder + length * math.cos(stroke)))


def side_reach_m(model: ModelParams | None = None) -> float:
    """How far beside the body origin a wing's tip reaches, at mid-stroke (m): where a wall
    alongside the robot meets it."""
    model = model or ModelParams()
    return model.shoulder_half_width_m + model.wing_length_m


@dataclass(frozen=True)
class TerrainParams:
    """Terrain following (per wingbeat unless said otherwise)."""

    filter_gain: float = 0.2  # weight of a new unambiguous reading in the ground belief
    max_uncertainty_chords: float = 0.5  # readings less certain than this are not used
    # nor readings above this: the curve flattens toward its ceiling, and a current a few
    # tenths of a per cent off (drive changes, referencing) reads as ground there
    max_reading_chords: float = 4.2
    # the map takes only readings deeper in ground effect (a quarter of its depth left): in
    # flight, out of ground effect, the current reads as 3.6-4.0 c̄ (a forward or sinking
    # robot draws a little less than the stand's far field)
    map_max_chords: float = 3.5
    confirm_readings: int = 6  # consecutive good readings that confirm the ground
    search_clearance_chords: float = 5.5  # ground search starts out of ground effect
    reference_s: float = 1.5  # hold there (far field), then descend to the clearance (reference)
    settle_s: float = 0.5  # of which the first part lets the climb's transient pass
    reference_descent_m_s: float = 0.012
    search_timeout_s: float = 3.0  # no confirmation by then: the ground is the known pad
    max_step_m: float = 0.03  # the largest riser the ground belief may climb in place
    max_slope: float = 1.0  # and the steepest slope it may follow (45°)
    anchor_spacing_m: float = 0.02  # travel after which the plausibility anchor moves on
    slope_window_m: float = 0.05  # ground readings over this much travel give the slope
    max_slope_margin_m: float = 0.03  # the most the slope raises the clearance
    slope_age_s: float = 0.5  # a slope needs a ground reading at least this fresh
    slew_m_s: float = 0.04  # the altitude reference moves no faster than this
    push_fraction: float = 0.5  # how far a too-high / too-low reading moves the belief


@dataclass(frozen=True)
class TerrainSample:
    """One reading of the ground below the robot (world frame, m)."""

    t_s: float
    x_m: float
    y_m: float
    z_m: float
    uncertainty_m: float


class TerrainFollower:
    """The ground-height belief and the altitude reference it gives.

    An unambiguous, precise clearance estimate puts the ground at the stroke plane's height
    minus the clearance; a reading of "no ground effect" or "closer than the drag minimum"
    pushes the belief just far enough to agree. Samples (the map, the slope) are readings
    deeper than ``map_max_chords`` that the plausibility limit left as they were."""

    def __init__(self, params: TerrainParams, chord_m: float) -> None:
        self.params = params
        self.chord_m = chord_m
        self.ground_z: float | None = None
        self.good_readings = 0
        self.confirmed = False
        self.samples: list[TerrainSample] = []
        self._z_ref: float | None = None
        self._anchor: tuple[np.ndarray, float] | None = None  # (xy, ground) of the last move
        self._t_last = -math.inf  # the latest reading's time
        self._slope_key: tuple[int, float] | None = None
        self._slope = 0.0

    def _plausible(self, ground_z: float, xy_m: np.ndarray) -> float:
        """``ground_z`` limited to what the terrain can do since the robot last moved on:
        within max_step_m (a riser) plus max_slope × the distance travelled from the anchor.
        Without it, a reading that stays put while the robot climbs (a far-field current
        misread as ground effect) would carry the ground, and the robot, up for ever."""
        p = self.params
        if self._anchor is None:
            self._anchor = (np.array(xy_m, dtype=float), ground_z)
            return ground_z
        anchor_xy, anchor_z = self._anchor
        moved = float(np.hypot(*(np.asarray(xy_m) - anchor_xy)))
        reach = p.max_step_m + p.max_slope * moved
        limited = min(max(ground_z, anchor_z - reach), anchor_z + reach)
        if moved >= p.anchor_spacing_m:
            self._anchor = (np.array(xy_m, dtype=float), limited)
        return limited

    def on_wingbeat(
        self, estimate: ClearanceEstimate | None, stroke_plane_z_m: float, xy_m: np.ndarray
    ) -> None:
        if estimate is None:
            return
        self._t_last = estimate.t_s
        p, c = self.params, self.chord_m
        usable = (
            estimate.clearance_m is not None
            and not estimate.ambiguous
            and estimate.uncertainty_chords <= p.max_uncertainty_chords
            and estimate.clearance_chords <= p.max_reading_chords
        )
        if usable:
            reading = stroke_plane_z_m - estimate.clearance_m
            ground = self._plausible(reading, xy_m)
            if self.ground_z is None:
                self.ground_z = ground
            else:
                self.ground_z += p.filter_gain * (ground - self.ground_z)
            self.good_readings += 1
            if self.good_readings >= p.confirm_readings:
                self.confirmed = True
            if estimate.clearance_chords <= p.map_max_chords and ground == reading:
                self.samples.append(
                    TerrainSample(
                        estimate.t_s,
                        float(xy_m[0]),
                        float(xy_m[1]),
                        ground,
                        estimate.uncertainty_chords * c,
                    )
                )
            return
        self.good_readings = 0
        if self.ground_z is None:
            return
        believed = stroke_plane_z_m - self.ground_z
        if estimate.state == ClearanceState.TOO_HIGH and estimate.clearance_m is None:
            # no ground effect: the ground is at least the ceiling below
            ceiling = estimate.ceiling_chords * c
            if believed < ceiling:
                self.ground_z -= p.push_fraction * (ceiling - believed)
        elif estimate.state == ClearanceState.TOO_LOW or estimate.ambiguous:
            # closer than the drag minimum: the ground is higher than believed
            minimum = estimate.minimum_chords * c
            if believed > minimum:
                self.ground_z += p.push_fraction * (believed - minimum)

    def slope(self) -> float:
        """How steeply the ground rose toward the newest reading (d ground / d distance, 0
        where it fell or was flat), over the readings taken within ``slope_window_m`` of it
        (0 unless they reach half that far: hovering in place measures no slope): a
        least-squares line through height against the distance from the newest reading.
        Only a rise counts: ground falling away ahead leaves the ring's leading edge clear."""
        key = (len(self.samples), self._t_last)  # asked every control tick: once per reading
        if self._slope_key != key:
            self._slope_key, self._slope = key, self._fit_slope()
        return self._slope

    def _fit_slope(self) -> float:
        window = self.params.slope_window_m
        if len(self.samples) < 4 or self._t_last - self.samples[-1].t_s > self.params.slope_age_s:
            return 0.0  # no fresh ground readings (out of ground effect): no slope either
        newest = self.samples[-1]
        dist, z = [], []
        for sample in reversed(self.samples):
            d = math.hypot(sample.x_m - newest.x_m, sample.y_m - newest.y_m)
            if d > window:
                break
            dist.append(d)
            z.append(sample.z_m)
        if len(dist) < 4 or max(dist) < 0.5 * window:
            return 0.0
        return max(0.0, -float(np.polyfit(dist, z, 1)[0]))

    def slope_margin_m(self, reach_m: float) -> float:
        """Extra clearance so that what reaches ``reach_m`` ahead of the body (the landing
        ring) clears a rising slope as the body does: reach × slope, at most
        max_slope_margin_m."""
        return min(reach_m * self.slope(), self.params.max_slope_margin_m)

    def reference_z(self, dt_s: float, target_z: float) -> float:
        """Slew-limited step of the altitude reference toward ``target_z``."""
        if self._z_ref is None:
            self._z_ref = target_z
        step = self.params.slew_m_s * dt_s
        if math.isfinite(target_z):
            self._z_ref += min(step, max(-step, target_z - self._z_ref))
        return self._z_ref

    def descend(self, dt_s: float, rate_m_s: float, lowest_z: float) -> float:
        """Lower the altitude reference at ``rate_m_s`` (the ground search), not below."""
        assert self._z_ref is not None, "reset_reference first"
        self._z_ref = max(lowest_z, self._z_ref - rate_m_s * dt_s)
        return self._z_ref

    def assume_ground(self, ground_z_m: float) -> None:
        """Take a ground height known otherwise (the take-off pad) as confirmed, when the
        readings did not confirm one (they may be ambiguous or too uncertain here)."""
        if self.ground_z is None:
            self.ground_z = ground_z_m
        self.confirmed = True

    def reset_reference(self, z_m: float) -> None:
        self._z_ref = z_m


@dataclass(frozen=True)
class AvoidParams:
    """Wall avoidance after a confirmed strike."""

    retreat_m: float = 0.04
    retreat_s: float = 1.0  # time to back off and steady before moving on
    shift_m: float = 0.08  # sideways shift of the route per strike
    max_offset_m: float = 0.40
    pass_margin_m: float = 0.12  # past the strike point by this much: rejoin the route
    rejoin_speed_m_s: float = 0.03
    min_interval_s: float = 0.8  # strikes closer in time than this are one episode
    # held back: along its route the robot gained less than stall_progress_m in stall_s
    # while its reference waited half its lead or more ahead (at cruise speed it would have
    # gone 15 cm, a third of that is not progress; a held robot rocks by ±1-2 cm):
    # something it leans on holds it, felt or not
    stall_s: float = 1.5
    stall_progress_m: float = 0.05
    # held sideways: the reference stood this far or more to one side of the robot for
    # stall_s (the position loop, at 3 rad/s, closes a free robot's lateral error to under
    # 2 cm within a second): something beside it holds it, a wall its wing leans on
    hold_lateral_m: float = 0.04


@dataclass
class Obstacle:
    """One strike: when, where the robot believes it was, and the sensed direction."""

    t_s: float
    x_m: float
    y_m: float
    z_m: float
    direction: Direction


@dataclass
class WallAvoider:
    params: AvoidParams = field(default_factory=AvoidParams)
    offset_m: float = 0.0  # sideways from the route, + to the left of travel
    obstacles: list[Obstacle] = field(default_factory=list)
    _retreat_until_s: float = -math.inf
    _retreat_target: np.ndarray | None = None
    _pass_progress_m: float = -math.inf
    _last_strike_s: float = -math.inf
    _preferred_side: float = 1.0
    _contrary_strikes: int = 0  # one-wing strikes in a row that would turn the shift back

    def on_collision(
        self,
        event: CollisionEvent,
        path_m: np.ndarray,
        travel: np.ndarray,
        progress_m: float,
        reach_m: tuple[float, float] | None = None,
    ) -> Obstacle:
        """Record the strike and start the avoidance manoeuvre.

        ``path_m``: the believed positions (N × 3, or one position) over the strike's first
        counted wingbeat; ``reach_m``: where the struck spar met the obstacle from the body
        (:func:`contact_reach_m`; None: at the hover drive). The strike is placed at that
        reach from the path's position farthest toward it, the closest approach. The route
        shifts away from a one-wing strike; a head-on one keeps the way it shifts, turning
        at the largest offset; turning an ongoing shift back takes two one-wing strikes in
        a row."""
        direction = event.direction
        reach = np.array(contact_reach_m(direction) if reach_m is None else reach_m)
        path = np.atleast_2d(np.asarray(path_m, dtype=float))
        position_m = path[int(np.argmax(path[:, :2] @ (reach / np.linalg.norm(reach))))]
        toward = direction_vector(direction)
        return self._avoid(event.t_s, position_m, reach, toward, direction, travel, progress_m)

    def on_blocked(
        self,
        t_s: float,
        position_m: np.ndarray,
        toward: np.ndarray,
        travel: np.ndarray,
        progress_m: float,
        reach_m: float,
    ) -> Obstacle:
        """The robot cannot move ``toward`` (a unit vector: along its ``travel`` when its
        progress stalled, or to one side when it stood off its reference there): something
        it leans on lies at the wings' reach that way (``reach_m``). Recorded and avoided as
        a strike there."""
        toward = np.asarray(toward, dtype=float)
        direction = max(Direction, key=lambda d: float(direction_vector(d) @ toward))
        position_m = np.asarray(position_m, dtype=float)
        travel = np.asarray(travel, dtype=float)
        return self._avoid(t_s, position_m, reach_m * toward, toward, direction, travel, progress_m)

    def _avoid(
        self,
        t_s: float,
        position_m: np.ndarray,
        reach: np.ndarray,
        toward: np.ndarray,
        direction: Direction,
        travel: np.ndarray,
        progress_m: float,
    ) -> Obstacle:
        """Record an obstacle ``reach`` from ``position_m`` and start the manoeuvre away
        from ``toward`` (the side it lies on) unless it is part of the last episode."""
        obstacle = Obstacle(
            t_s,
            float(position_m[0] + reach[0]),
            float(position_m[1] + reach[1]),
            float(position_m[2]),
            direction,
        )
        self.obstacles.append(obstacle)
        if t_s - self._last_strike_s < self.params.min_interval_s:
            return obstacle
        self._last_strike_s = t_s
        self._retreat_target = position_m[:2] - self.params.retreat_m * toward
        self._retreat_until_s = t_s + self.params.retreat_s
        left = np.array([-travel[1], travel[0]])
        lateral = float(toward @ left)  # > 0: the obstacle is to the left of travel
        limit = self.params.max_offset_m
        away = -math.copysign(1.0, lateral)
        one_wing = abs(lateral) > 0.3
        turning_back = self.offset_m != 0.0 and away != self._preferred_side
        self._contrary_strikes = self._contrary_strikes + 1 if one_wing and turning_back else 0
        if one_wing and (not turning_back or self._contrary_strikes >= 2):
            self._preferred_side = away  # one wing struck: away from that side
            self._contrary_strikes = 0
        elif abs(self.offset_m) >= limit - 1e-9:
            self._preferred_side = -math.copysign(1.0, self.offset_m)  # no way round there
        # otherwise keep going round the way it goes
        side = self._preferred_side
        self.offset_m = float(np.clip(self.offset_m + side * self.params.shift_m, -limit, limit))
        self._pass_progress_m = progress_m + float(toward @ travel) * 0.065
        self._pass_progress_m += self.params.pass_margin_m
        return obstacle

    def retreating(self, t_s: float) -> bool:
        return t_s < self._retreat_until_s

    def retreat_target(self) -> np.ndarray | None:
        return self._retreat_target

    def update_offset(self, dt_s: float, progress_m: float, at_route_end: bool = False) -> None:
        """Past the strike point (or at the route's end, the goal: nothing lies beyond it
        to pass): ease back onto the route."""
        passed = progress_m > self._pass_progress_m or at_route_end
        if passed and self.offset_m != 0.0:
            step = self.params.rejoin_speed_m_s * dt_s
            self.offset_m -= math.copysign(min(step, abs(self.offset_m)), self.offset_m)

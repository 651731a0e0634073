"""The benchmark's own scorer: one flight, from its run folder, against the world's geometry.

It reads only the world file, ``map.json`` (what the robot believed) and the truth columns
of ``log.parquet`` (what happened); it shares no code with the flight software or with the
flight's own ``metrics.json`` scoring. Its definitions (``docs/benchmark.md``):

- success: the robot's true position at the end of the flight lies within
  :data:`GOAL_TOLERANCE_M` of the goal (horizontally) and the flight never crashed;
- crash: the torso touched the world, the body tipped past 90 degrees, or the truth stopped
  being finite;
- terrain error: believed ground height minus the true height of the highest surface below
  the sample that lies under the robot's true body there (walls beside it do not count);
- obstacle error: distance from a believed strike point to the nearest box surface;
- unfounded strike: a sensed strike with no true wing touch in the second before it;
- the first true touch: the first wing contact once airborne, by one wing or both (the other
  within :data:`BOTH_WINGS_S`), in the front or back half-stroke (the mean stroke angle of
  the touching wings' contacts over those two wingbeats: positive ahead); one wing's touch
  whose tip lies within a chord of mid-stroke there is *beside* the robot, where either
  half-stroke's name of that side is right;
- the first sensed strike's direction is right when it names the touch that founded it
  (the last to begin before it of those touching in the :data:`STRIKE_FOUNDED_S` before it).
"""

from __future__ import annotations

import enum
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
from scipy.spatial import cKDTree

from flapnav.logs import read_json_if_any
from flapnav.params import RobotParams
from flapnav.world import Box, World, load_world

_DESIGN = RobotParams()
# a touch within a chord of mid-stroke is beside the robot: the wing's own chord spans
# more than the fore-and-aft offset of its tip there
BESIDE_STROKE_RAD = math.asin(_DESIGN.wing.mean_chord_m / _DESIGN.wing.length_m)
# at the goal: the goal point lies inside the robot's landing ring (6 cm radius)
GOAL_TOLERANCE_M = 0.5 * _DESIGN.body.landing_ring_diameter_m
WINGBEAT_S = 1.0 / 34.0  # the Hummingbird flaps at about 34 Hz
# a wall met squarely is reached by the second wing within two wingbeats of the first
BOTH_WINGS_S = 2.0 * WINGBEAT_S
AIRBORNE_RISE_M = 0.01  # truly airborne once the body is 1 cm above where it rested
# a sensed strike is founded when a wing truly touched within this long before it: the
# detector judges a touch over about six wingbeats and navigation confirms it within a few
# more; 1 s is 34 wingbeats
STRIKE_FOUNDED_S = 1.0
TRUTH_COLUMNS = (
    "t_s",
    "x_m",
    "y_m",
    "z_m",
    "roll_rad",
    "pitch_rad",
    "contact_wing_left",
    "contact_wing_right",
    "contact_torso",
    "stroke_left_rad",
    "stroke_right_rad",
)
GEAR_COLUMN = "contact_gear"  # the landing ring's contact (an obstacle met below the wings)
_TRUTH_STRIDE = 4  # the truth path for terrain ceilings at 500 Hz (2 mm apart at 0.1 m/s)


class Outcome(enum.StrEnum):
    """How a flight ended, by the truth in its log."""

    SUCCESS = "success"
    CRASHED = "crashed"
    SHORT = "short"  # ended elsewhere, not crashed (time limit, stopped short, diverged off)
    NO_FLIGHT = "no_flight"  # no readable log (the flight errored before flying)


@dataclass(frozen=True)
class Touch:
    """A true wing touch: its direction word (map.json's) and time (s) of its first contact."""

    direction: str
    t_s: float
    beside: bool = False  # one wing at mid-stroke: either half-stroke's name is right

    def named_by(self, word: str) -> bool:
        """Whether the sensed direction ``word`` is right for this touch."""
        if self.beside:
            side = self.direction.split("-", 1)[1]
            return word in (f"front-{side}", f"back-{side}")
        return word == self.direction


@dataclass(frozen=True)
class TouchEpisode:
    """A run of wing contacts no more than :data:`BOTH_WINGS_S` apart: the touch that began
    it and the time of its last contact (s)."""

    touch: Touch
    end_t_s: float


@dataclass(frozen=True)
class FlightScore:
    """One flight's score; errors in m, times in s."""

    outcome: Outcome
    crashed: bool
    goal_distance_m: float | None
    flight_time_s: float
    terrain_errors_m: tuple[float, ...]
    obstacle_errors_m: tuple[float, ...]
    sensed_strikes: int
    unfounded_strikes: int  # sensed with no true wing touch in the STRIKE_FOUNDED_S before
    first_touch: Touch | None
    first_sensed: str | None
    first_sensed_t_s: float | None
    sensed_touch: Touch | None  # the true touch that founded the first sensed strike
    has_boxes: bool
    reported_status: str | None
    # no wing founded the first sensed strike, but the landing gear was touching then
    sensed_by_gear: bool = False

    @property
    def success(self) -> bool:
        return self.outcome == Outcome.SUCCESS

    @property
    def terrain_rmse_m(self) -> float | None:
        errors = np.asarray(self.terrain_errors_m)
        return float(np.sqrt(np.mean(errors**2))) if errors.size else None

    @property
    def strike_direction_right(self) -> bool | None:
        """Whether the first sensed strike named the touch that founded it (False: no touch
        founded it; None: no sensed strike, or no true touch in the flight)."""
        if self.first_touch is None or self.first_sensed is None:
            return None
        return self.sensed_touch is not None and self.sensed_touch.named_by(self.first_sensed)

    def as_dict(self) -> dict[str, Any]:
        record = asdict(self)
        record["outcome"] = self.outcome.value
        record["terrain_rmse_m"] = self.terrain_rmse_m
        record["strike_direction_right"] = self.strike_direction_right
        return record


def _box_frame(box: Box) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centre, rotation (columns: the box's axes in the world) and half sizes of a box."""
    return np.asarray(box.center_m), box.rotation_matrix(), 0.5 * np.asarray(box.size_m)


def upward_faces_at_m(box: Box, xy_m: np.ndarray) -> np.ndarray:
    """For each of the N×2 points, the height (m) of every upward-facing face of ``box``
    straight above or below it (N×3; NaN where the vertical line misses that face)."""
    centre, rotation, half = _box_frame(box)
    heights = np.full((len(xy_m), 3), np.nan)
    for axis in range(3):
        normal = rotation[:, axis]
        if abs(normal[2]) < 1e-9:
            continue
        sign = 1.0 if normal[2] > 0 else -1.0  # the face whose outward normal points up
        face_centre = centre + sign * half[axis] * normal
        # the face's plane: normal · (p - face_centre) = 0, solved for z on each vertical
        dx = xy_m - face_centre[:2]
        z = face_centre[2] - (normal[0] * dx[:, 0] + normal[1] * dx[:, 1]) / normal[2]
        points = np.column_stack((xy_m, z)) - face_centre
        local = points @ rotation
        others = [k for k in range(3) if k != axis]
        inside = np.all(np.abs(local[:, others]) <= half[others] + 1e-9, axis=1)
        heights[inside, axis] = z[inside]
    return heights


def surface_below_m(world: World, xy_m: np.ndarray, ceiling_m: np.ndarray) -> np.ndarray:
    """Height (m) of the highest surface (floor or box top) at each point that lies at or
    below that point's ceiling (m); -inf where none does."""
    xy = np.atleast_2d(np.asarray(xy_m, dtype=float))
    ceiling = np.broadcast_to(np.asarray(ceiling_m, dtype=float), (len(xy),))
    best = np.where(world.floor & (ceiling >= 0.0), 0.0, -np.inf)
    for box in world.boxes:
        faces = upward_faces_at_m(box, xy)
        faces = np.where(faces <= ceiling[:, None], faces, np.nan)
        top = np.nanmax(np.where(np.isnan(faces), -np.inf, faces), axis=1)
        best = np.maximum(best, top)
    return best


def distance_to_box_surface_m(point_m: np.ndarray, box: Box) -> float:
    """Distance (m) from a point to the surface of a box, inside or out."""
    centre, rotation, half = _box_frame(box)
    local = (np.asarray(point_m, dtype=float) - centre) @ rotation
    closest = np.clip(local, -half, half)
    if np.any(closest != local):
        return float(np.linalg.norm(local - closest))
    return float(np.min(half - np.abs(local)))


def obstacle_errors_m(world: World, obstacles: list[dict]) -> list[float]:
    """For each believed strike point, the distance (m) to the nearest box surface."""
    if not world.boxes:
        return []
    return [
        min(distance_to_box_surface_m(np.array([o["x"], o["y"], o["z"]]), b) for b in world.boxes)
        for o in obstacles
    ]


def terrain_errors_m(world: World, terrain: list[list[float]], truth: dict) -> list[float]:
    """Believed minus true ground height (m) for each terrain sample (module docstring)."""
    if not terrain or truth["t_s"].size == 0:
        return []
    samples = np.asarray(terrain, dtype=float)
    path_xy = np.column_stack((truth["x_m"], truth["y_m"]))[::_TRUTH_STRIDE]
    path_z = truth["z_m"][::_TRUTH_STRIDE]
    finite = np.isfinite(path_xy).all(axis=1) & np.isfinite(path_z)
    if not finite.any():
        return []
    _, nearest = cKDTree(path_xy[finite]).query(samples[:, :2])
    ceiling = path_z[finite][nearest]
    true_z = surface_below_m(world, samples[:, :2], ceiling)
    errors = samples[:, 2] - true_z
    return [float(e) for e in errors if math.isfinite(e)]


def crashed(truth: dict) -> bool:
    """The torso touched, the body tipped past 90 degrees, or the truth went non-finite."""
    if truth["t_s"].size == 0:
        return False
    position = np.column_stack((truth["x_m"], truth["y_m"], truth["z_m"]))
    if not np.isfinite(position).all():
        return True
    tilt_cos = np.cos(truth["roll_rad"]) * np.cos(truth["pitch_rad"])
    return bool(np.any(truth["contact_torso"] > 0.5) or np.any(tilt_cos < 0.0))


def touch_at(truth: dict, k: int, airborne: np.ndarray | None = None) -> Touch:
    """The wing touch whose first contact sample is ``k`` (module docstring): by one wing or
    both (the other within :data:`BOTH_WINGS_S`), in the touching wing's half-stroke."""
    t = truth["t_s"]
    mask = np.ones(t.size, dtype=bool) if airborne is None else airborne
    left = (truth["contact_wing_left"] > 0.5) & mask
    right = (truth["contact_wing_right"] > 0.5) & mask
    window = slice(k, int(np.searchsorted(t, t[k] + BOTH_WINGS_S, side="right")))
    both = bool(left[window].any() and right[window].any())
    wing_left = bool(left[k])
    strokes = []
    if both or wing_left:
        strokes.append(truth["stroke_left_rad"][window][left[window]])
    if both or not wing_left:
        strokes.append(truth["stroke_right_rad"][window][right[window]])
    stroke = float(np.mean(np.concatenate(strokes)))
    half = "front" if stroke > 0.0 else "back"
    side = "" if both else ("-left" if wing_left else "-right")
    return Touch(half + side, float(t[k]), not both and abs(stroke) < BESIDE_STROKE_RAD)


def first_touch(truth: dict) -> Touch | None:
    """The first wing contact once the robot is airborne (module docstring)."""
    t, z = truth["t_s"], truth["z_m"]
    if t.size == 0:
        return None
    risen = z > z[0] + AIRBORNE_RISE_M
    if not risen.any():
        return None
    return first_touch_within(truth, np.arange(t.size) >= int(np.argmax(risen)))


def first_touch_within(truth: dict, mask: np.ndarray) -> Touch | None:
    """The first wing touch among the samples ``mask`` keeps (None: none)."""
    touching = ((truth["contact_wing_left"] > 0.5) | (truth["contact_wing_right"] > 0.5)) & mask
    if not touching.any():
        return None
    return touch_at(truth, int(np.argmax(touching)), mask)


def touch_episodes(truth: dict) -> list[TouchEpisode]:
    """Every wing touch of a flight log's truth, as contact episodes (:class:`TouchEpisode`)."""
    t = truth["t_s"]
    touching = np.flatnonzero(
        (truth["contact_wing_left"] > 0.5) | (truth["contact_wing_right"] > 0.5)
    )
    if touching.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(t[touching]) > BOTH_WINGS_S)
    starts = touching[np.concatenate(([0], breaks + 1))]
    ends = touching[np.concatenate((breaks, [touching.size - 1]))]
    return [
        TouchEpisode(touch_at(truth, int(a)), float(t[b]))
        for a, b in zip(starts, ends, strict=True)
    ]


def founding_touch(episodes: list[TouchEpisode], t_s: float) -> Touch | None:
    """The touch that founded a strike sensed at ``t_s``: the last to begin before it of
    those still touching in the :data:`STRIKE_FOUNDED_S` before it (None: none was)."""
    begun = [
        e.touch for e in episodes if e.touch.t_s <= t_s and e.end_t_s >= t_s - STRIKE_FOUNDED_S
    ]
    return begun[-1] if begun else None


def unfounded_strikes(truth: dict, obstacles: list[dict]) -> int:
    """How many sensed strikes had no true wing touch in the STRIKE_FOUNDED_S before them."""
    t = truth["t_s"]
    touching = (truth["contact_wing_left"] > 0.5) | (truth["contact_wing_right"] > 0.5)
    touch_t = t[touching]
    count = 0
    for obstacle in obstacles:
        k = np.searchsorted(touch_t, float(obstacle["t"]), side="right")
        if k == 0 or float(obstacle["t"]) - touch_t[k - 1] > STRIKE_FOUNDED_S:
            count += 1
    return count


def gear_touching(truth: dict, t_s: float) -> bool:
    """Whether the landing gear touched something in the :data:`STRIKE_FOUNDED_S` up to
    ``t_s`` (False for a log without the gear's contact column)."""
    gear = truth.get(GEAR_COLUMN)
    if gear is None:
        return False
    t = truth["t_s"]
    window = (t >= t_s - STRIKE_FOUNDED_S) & (t <= t_s)
    return bool(np.any(gear[window] > 0.5))


def read_truth(log_path: Path) -> dict[str, np.ndarray]:
    """The truth columns of a flight log (``TRUTH_COLUMNS``, and the gear's contact where
    the log has it) as arrays."""
    names = list(TRUTH_COLUMNS)
    if GEAR_COLUMN in pq.read_schema(log_path).names:
        names.append(GEAR_COLUMN)
    table = pq.read_table(log_path, columns=names)
    return {name: table.column(name).to_numpy() for name in names}


def score_flight(run_dir: Path, world: World | None = None) -> FlightScore:
    """Score the flight in ``run_dir`` (its world: ``world``, else the folder's world.toml)."""
    world = world or load_world(run_dir / "world.toml")
    metrics = read_json_if_any(run_dir / "metrics.json")
    reported = metrics.get("status") if isinstance(metrics, dict) else None
    flight_map = read_json_if_any(run_dir / "map.json") or {}
    obstacles = flight_map.get("obstacles") or []
    has_boxes = bool(world.boxes)
    try:
        truth = read_truth(run_dir / "log.parquet")
    except (OSError, ValueError, KeyError):
        truth = None
    if truth is None or truth["t_s"].size == 0:
        return FlightScore(
            Outcome.NO_FLIGHT, False, None, 0.0, (), (), len(obstacles), 0, None, None, None,
            None, has_boxes, reported,
        )  # fmt: skip
    did_crash = crashed(truth)
    sensed_touch = (
        founding_touch(touch_episodes(truth), float(obstacles[0]["t"])) if obstacles else None
    )
    goal = np.asarray(world.mission.goal_m)
    end = np.array([truth["x_m"][-1], truth["y_m"][-1]])
    distance = float(np.linalg.norm(end - goal)) if np.isfinite(end).all() else None
    if did_crash:
        outcome = Outcome.CRASHED
    elif distance is not None and distance <= GOAL_TOLERANCE_M:
        outcome = Outcome.SUCCESS
    else:
        outcome = Outcome.SHORT
    return FlightScore(
        outcome=outcome,
        crashed=did_crash,
        goal_distance_m=distance,
        flight_time_s=float(truth["t_s"][-1]),
        terrain_errors_m=tuple(terrain_errors_m(world, flight_map.get("terrain") or [], truth)),
        obstacle_errors_m=tuple(obstacle_errors_m(world, obstacles)),
        sensed_strikes=len(obstacles),
        unfounded_strikes=unfounded_strikes(truth, obstacles),
        first_touch=first_touch(truth),
        first_sensed=obstacles[0]["direction"] if obstacles else None,
        first_sensed_t_s=float(obstacles[0]["t"]) if obstacles else None,
        sensed_touch=sensed_touch,
        has_boxes=has_boxes,
        reported_status=reported,
        sensed_by_gear=bool(obstacles)
        and sensed_touch is None
        and gear_touching(truth, float(obstacles[0]["t"])),
    )

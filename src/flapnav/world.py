"""World files (TOML) → validated frozen dataclasses (``shared/spec/world-format.md``).

A world is a flight arena (an optional floor plane at z = 0 plus rigid boxes) and a mission
(a route in the horizontal plane), with optional gusts and motion-capture dropouts. Units:
metres, seconds, and degrees for box rotations; frame: world, x forward along the default
route, y left, z up. Built-in scenarios ship as ``flapnav/scenarios/*.toml``.

Every rule of the spec is checked by :func:`parse_world`; any violation is a
:class:`~flapnav.config.ConfigError` naming the file, the key (``box[2].size``, 0-based
indices) and the reason. The type checks are :mod:`flapnav.config`'s.
"""

from __future__ import annotations

import functools
import math
import re
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np
from scipy.spatial.transform import Rotation

from flapnav.config import (
    WHOLE_FILE,
    ConfigError,
    check_array_of_tables,
    check_keys,
    check_positive,
    check_table,
    check_value,
    join_key,
    parse_toml,
    read_text,
)
from flapnav.params import Vec3

Vec2 = tuple[float, float]
_T = TypeVar("_T")


@functools.lru_cache(maxsize=1024)
def _rotation(euler_deg: Vec3) -> np.ndarray:
    """Read-only R = Rz(yaw) @ Ry(pitch) @ Rx(roll) for (roll, pitch, yaw) in degrees."""
    # scipy's lowercase "xyz" is extrinsic: x first, then y, then z about fixed axes.
    matrix = Rotation.from_euler("xyz", euler_deg, degrees=True).as_matrix()
    matrix.setflags(write=False)
    return matrix


@dataclass(frozen=True)
class Box:
    """A static rigid box: centre and full edge lengths (m) along its own axes, rotation.

    ``euler_deg`` = (roll, pitch, yaw) in degrees; the box's axes in the world frame are the
    columns of R = Rz(yaw) @ Ry(pitch) @ Rx(roll). A ramp rising towards +x has a negative
    pitch. ``name`` is an optional label.
    """

    center_m: Vec3
    size_m: Vec3
    euler_deg: Vec3 = (0.0, 0.0, 0.0)
    name: str = ""

    def rotation_matrix(self) -> np.ndarray:
        """3×3 rotation from the box frame to the world frame (a fresh array)."""
        return _rotation(self.euler_deg).copy()

    def quaternion_wxyz(self) -> tuple[float, float, float, float]:
        """The same rotation as a unit quaternion (w, x, y, z), MuJoCo's order."""
        x, y, z, w = Rotation.from_euler("xyz", self.euler_deg, degrees=True).as_quat()
        return (float(w), float(x), float(y), float(z))


@dataclass(frozen=True)
class Gust:
    """Uniform air velocity ``velocity_m_s`` (world frame, m/s) during [start, start+duration)."""

    start_s: float
    duration_s: float
    velocity_m_s: Vec3

    def active(self, t_s: float) -> bool:
        """Whether the gust blows at time ``t_s`` (s)."""
        return self.start_s <= t_s < self.start_s + self.duration_s


@dataclass(frozen=True)
class MocapDropout:
    """The motion-capture position feed is absent during [start, start+duration) (s)."""

    start_s: float
    duration_s: float

    def active(self, t_s: float) -> bool:
        """Whether the feed is absent at time ``t_s`` (s)."""
        return self.start_s <= t_s < self.start_s + self.duration_s


@dataclass(frozen=True)
class Mission:
    """A route in the horizontal plane: take off at ``start_m``, pass the waypoints, reach
    ``goal_m`` (x, y in m) at ``cruise_speed_m_s`` (m/s), flying ``clearance_chords`` mean
    chords above the ground, within ``time_limit_s`` (s)."""

    start_m: Vec2
    goal_m: Vec2
    waypoints_m: tuple[Vec2, ...] = ()
    cruise_speed_m_s: float = 0.10
    clearance_chords: float = 3.3
    time_limit_s: float = 60.0

    def route_m(self) -> list[Vec2]:
        """Start, waypoints…, goal: the corners of the default route (x, y in m)."""
        return [self.start_m, *self.waypoints_m, self.goal_m]


@dataclass(frozen=True)
class World:
    """A validated world file: arena, mission, disturbances, and the file it came from.

    ``floor``: an infinite ground plane at z = 0. ``source_file`` names the file (for
    messages), ``source_text`` is its exact text (copied into run folders).
    """

    name: str
    description: str
    floor: bool
    boxes: tuple[Box, ...]
    mission: Mission
    gusts: tuple[Gust, ...] = ()
    mocap_dropouts: tuple[MocapDropout, ...] = ()
    source_file: str = ""
    source_text: str = field(default="", repr=False)

    def wind_m_s(self, t_s: float) -> np.ndarray:
        """Air velocity (world frame, m/s) at time ``t_s`` (s): the sum of the active gusts."""
        wind = np.zeros(3)
        for gust in self.gusts:
            if gust.active(t_s):
                wind += gust.velocity_m_s
        return wind

    def mocap_available(self, t_s: float) -> bool:
        """Whether the motion-capture position feed is present at time ``t_s`` (s)."""
        return not any(dropout.active(t_s) for dropout in self.mocap_dropouts)

    def write_copy(self, path: str | Path) -> None:
        """Write the world file's text, verbatim, to ``path`` (parent folders are created)."""
        target = Path(path)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(self.source_text, encoding="utf-8", newline="")


@dataclass(frozen=True)
class _Key:
    """How one key of a table maps onto a dataclass field, and its extra rule."""

    attr: str
    required: bool = False
    sign: str | None = None  # "> 0" or ">= 0" for the number (every element of a tuple)


_BOX_KEYS = {
    "center": _Key("center_m", required=True),
    "size": _Key("size_m", required=True, sign="> 0"),
    "euler_deg": _Key("euler_deg"),
    "name": _Key("name"),
}
_MISSION_KEYS = {
    "start": _Key("start_m", required=True),
    "goal": _Key("goal_m", required=True),
    "waypoints": _Key("waypoints_m"),
    "cruise_speed": _Key("cruise_speed_m_s", sign="> 0"),
    "clearance_chords": _Key("clearance_chords", sign="> 0"),
    "time_limit_s": _Key("time_limit_s", sign="> 0"),
}
_GUST_KEYS = {
    "start_s": _Key("start_s", required=True, sign=">= 0"),
    "duration_s": _Key("duration_s", required=True, sign="> 0"),
    "velocity": _Key("velocity_m_s", required=True),
}
_DROPOUT_KEYS = {
    "start_s": _Key("start_s", required=True, sign=">= 0"),
    "duration_s": _Key("duration_s", required=True, sign="> 0"),
}
_TOP_KEYS = ("name", "description", "floor", "box", "mission", "gust", "mocap_dropout")
_NAME_PATTERN = re.compile(r"[A-Za-z0-9._-]+")


def _build(cls: type[_T], table: Any, keys: Mapping[str, _Key], file: str, prefix: str) -> _T:
    """An instance of the dataclass ``cls`` from one TOML table, every value checked."""
    table = check_table(table, file, prefix)
    check_keys(table, keys, [name for name, key in keys.items() if key.required], file, prefix)
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    for name, raw in table.items():
        spec = keys[name]
        key = join_key(prefix, name)
        value = check_value(raw, hints[spec.attr], file, key)
        if spec.sign is not None:
            check_positive(value, file, key, allow_zero=spec.sign == ">= 0")
        values[spec.attr] = value
    return cls(**values)


def _check_name(value: Any, file: str) -> str:
    name = check_value(value, str, file, "name")
    if not _NAME_PATTERN.fullmatch(name) or set(name) == {"."}:
        raise ConfigError(
            file,
            "name",
            "must be a non-empty folder-name-safe string (letters, digits, '-', '_', '.'), "
            f"got {name!r}",
        )
    return name


def parse_world(text: str, file: str) -> World:
    """The validated :class:`World` described by the TOML ``text`` read from ``file``."""
    data = parse_toml(text, file)
    check_keys(data, _TOP_KEYS, ("name", "mission"), file, "")
    boxes = check_array_of_tables(data.get("box", []), file, "box")
    gusts = check_array_of_tables(data.get("gust", []), file, "gust")
    dropouts = check_array_of_tables(data.get("mocap_dropout", []), file, "mocap_dropout")
    return World(
        name=_check_name(data["name"], file),
        description=check_value(data.get("description", ""), str, file, "description"),
        floor=check_value(data.get("floor", True), bool, file, "floor"),
        boxes=tuple(_build(Box, t, _BOX_KEYS, file, f"box[{i}]") for i, t in enumerate(boxes)),
        mission=_build(Mission, data["mission"], _MISSION_KEYS, file, "mission"),
        gusts=tuple(_build(Gust, t, _GUST_KEYS, file, f"gust[{i}]") for i, t in enumerate(gusts)),
        mocap_dropouts=tuple(
            _build(MocapDropout, t, _DROPOUT_KEYS, file, f"mocap_dropout[{i}]")
            for i, t in enumerate(dropouts)
        ),
        source_file=file,
        source_text=text,
    )


def _scenarios() -> Traversable:
    return resources.files("flapnav") / "scenarios"


def builtin_worlds() -> list[str]:
    """Names of the built-in scenarios (``flapnav/scenarios/<name>.toml``), sorted."""
    return sorted(
        entry.name.removesuffix(".toml")
        for entry in _scenarios().iterdir()
        if entry.name.endswith(".toml") and entry.is_file()
    )


def load_world(name_or_path: str | Path) -> World:
    """Load a built-in scenario by name (a ``str`` such as ``"terrain"``), else a world file.

    A :class:`~pathlib.Path` is always taken as a path. Raises ConfigError for an unreadable
    or invalid file.
    """
    if isinstance(name_or_path, str) and name_or_path in builtin_worlds():
        resource = _scenarios() / f"{name_or_path}.toml"
        return parse_world(resource.read_bytes().decode("utf-8"), str(resource))
    path = Path(name_or_path)
    if not path.exists():
        raise ConfigError(
            str(path),
            WHOLE_FILE,
            f"no such file, nor a built-in world (built-ins: {', '.join(builtin_worlds())})",
        )
    return parse_world(read_text(path), str(path))


def _box_top_m(box: Box, x_m: float, y_m: float) -> float | None:
    """Highest z (m) where the vertical line through (x, y) meets ``box``; None if it misses.

    The line p(z) = (x, y, z) in the box frame is q(z) = Rᵀ((x, y, 0) − c) + z·Rᵀe_z; it is
    clipped against the three slabs |q_i| ≤ size_i / 2 and the upper end of the surviving
    interval of z is where a body coming down from above first touches the box.
    """
    rotation = _rotation(box.euler_deg)
    half = 0.5 * np.asarray(box.size_m)
    origin = rotation.T @ (np.array([x_m, y_m, 0.0]) - np.asarray(box.center_m))
    direction = rotation[2, :]
    z_low, z_high = -math.inf, math.inf
    for i in range(3):
        if abs(direction[i]) < 1e-12:
            if abs(origin[i]) > half[i]:
                return None
            continue
        z1 = (-half[i] - origin[i]) / direction[i]
        z2 = (half[i] - origin[i]) / direction[i]
        z_low = max(z_low, min(z1, z2))
        z_high = min(z_high, max(z1, z2))
    if z_low > z_high:
        return None
    return float(z_high)


def surface_height_below(world: World, x_m: float, y_m: float) -> float:
    """Height (m) of the highest surface below (x, y): the floor (0) or the top of a box.

    Exact for rotated boxes (slab clipping, see :func:`_box_top_m`); ``-inf`` when nothing is
    below (no floor and no box there). This is where the robot rests before take-off.
    """
    best = 0.0 if world.floor else -math.inf
    for box in world.boxes:
        top = _box_top_m(box, x_m, y_m)
        if top is not None and top > best:
            best = top
    return best


__all__ = [
    "Box",
    "Gust",
    "Mission",
    "MocapDropout",
    "Vec2",
    "World",
    "builtin_worlds",
    "load_world",
    "parse_world",
    "surface_height_below",
]

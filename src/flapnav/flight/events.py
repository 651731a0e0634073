"""What the perception detectors report, and the one interface they share.

A detector is a small streaming object fed one :class:`~flapnav.flight.wingbeat.WingbeatStats`
per completed wingbeat::

    class Detector(Protocol):
        def update(self, stats: WingbeatStats) -> list[Event]: ...

It returns the events that wingbeat confirmed (usually none). Events are frozen dataclasses
with enums; :func:`event_json` turns one into the ``events.json`` entry of
``flapnav sense`` (``{"t": .., "kind": "collision" | "ground" | "gust", ...}``).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Any, Protocol

from flapnav.flight.wingbeat import HalfStroke, Wing, WingbeatStats


class EventKind(enum.Enum):
    COLLISION = "collision"
    GROUND = "ground"
    GUST = "gust"


class Direction(enum.Enum):
    """Where a wing strike came from (body frame): by wing(s) and the sweep that struck."""

    FRONT = "front"
    BACK = "back"
    FRONT_LEFT = "front-left"
    BACK_LEFT = "back-left"
    FRONT_RIGHT = "front-right"
    BACK_RIGHT = "back-right"

    @classmethod
    def of(cls, wings: frozenset[Wing], sweep: HalfStroke) -> Direction:
        """Both wings: front / back; one wing: that side's front / back, by the struck sweep."""
        forward = sweep is HalfStroke.FORWARD
        if wings == frozenset(Wing):
            return cls.FRONT if forward else cls.BACK
        if wings == frozenset((Wing.LEFT,)):
            return cls.FRONT_LEFT if forward else cls.BACK_LEFT
        if wings == frozenset((Wing.RIGHT,)):
            return cls.FRONT_RIGHT if forward else cls.BACK_RIGHT
        raise ValueError(f"a strike needs one or two wings, not {sorted(w.value for w in wings)}")

    @property
    def wings(self) -> frozenset[Wing]:
        if self in (Direction.FRONT, Direction.BACK):
            return frozenset(Wing)
        return frozenset((Wing.LEFT,) if self.value.endswith("left") else (Wing.RIGHT,))

    @property
    def sweep(self) -> HalfStroke:
        """The sweep in which the wing(s) met the obstacle."""
        return HalfStroke.FORWARD if self.value.startswith("front") else HalfStroke.BACKWARD


class ClearanceState(enum.Enum):
    """Where the robot is against the ground-effect band around the 3.3 c̄ threshold."""

    TOO_HIGH = "too_high"
    IN_BAND = "in_band"
    TOO_LOW = "too_low"


class WindSide(enum.Enum):
    """The side a gust blows from (body frame)."""

    FRONT = "front"
    BACK = "back"
    LEFT = "left"
    RIGHT = "right"


@dataclass(frozen=True, slots=True)
class CollisionEvent:
    """A confirmed wing strike. ``strength``: the largest rise over the detection bound (1 =
    at the bound); ``half_stroke``: the half-stroke whose current rose (see collision.py);
    ``impact_t_s``: the end of the first wingbeat that counted toward the confirmation, the
    likeliest moment of contact (confirmation comes later, when the robot may have bounced
    away and the wingbeats after an impact load the half-strokes too); ``balance``: that
    wingbeat's :func:`~flapnav.flight.collision.balance`; ``direction_features``: the touch
    as the direction classifier reads it
    (:func:`~flapnav.flight.direction.direction_features`) and ``direction_probability`` the
    probability it gave ``direction`` (None: the detector's own direction stands)."""

    t_s: float
    direction: Direction
    strength: float
    half_stroke: HalfStroke
    wingbeat: int
    impact_t_s: float | None = None
    balance: float | None = None
    direction_features: tuple[float, ...] | None = None
    direction_probability: float | None = None

    kind = EventKind.COLLISION

    @property
    def onset_t_s(self) -> float:
        """The likeliest moment of contact: ``impact_t_s``, or the confirmation without one."""
        return self.t_s if self.impact_t_s is None else self.impact_t_s


@dataclass(frozen=True, slots=True)
class ClearanceEstimate:
    """Clearance below the robot read from the wing loading at one wingbeat.

    ``clearance_chords`` is on the branch of the current-vs-clearance curve above its minimum
    (``minimum_chords``), None when the current is at the far-field level (out of ground
    effect: higher than ``ceiling_chords``). ``alternative_chords``: the solution below the
    minimum when the current matches one there too (the reading is then ambiguous).
    ``uncertainty_chords``: one standard deviation from the current's scatter and the
    curve's local slope.
    """

    t_s: float
    state: ClearanceState
    clearance_chords: float | None
    clearance_m: float | None
    alternative_chords: float | None
    uncertainty_chords: float
    minimum_chords: float
    ceiling_chords: float
    relative_current: float  # cycle-mean current over the 3.3 c̄ threshold, both wings' mean
    left_chords: float | None
    right_chords: float | None

    @property
    def ambiguous(self) -> bool:
        return self.alternative_chords is not None


@dataclass(frozen=True, slots=True)
class GroundEvent:
    """The confirmed clearance state changed (the first confirmed state included)."""

    t_s: float
    state: ClearanceState
    previous: ClearanceState | None
    estimate: ClearanceEstimate
    wingbeat: int

    kind = EventKind.GROUND


@dataclass(frozen=True, slots=True)
class GustEvent:
    """A sustained, smooth change of the wing loading on both wings: wind from ``side``.
    ``strength``: the smoothed signature over its detection threshold (1 = at it)."""

    t_s: float
    side: WindSide
    strength: float
    wingbeat: int

    kind = EventKind.GUST


Event = CollisionEvent | GroundEvent | GustEvent


class Detector(Protocol):
    """The shape of every perception detector."""

    def update(self, stats: WingbeatStats) -> list[Event]: ...


def _round(value: float | None, digits: int = 6) -> float | None:
    return None if value is None else round(float(value), digits)


def event_json(event: Event) -> dict[str, Any]:
    """The ``events.json`` entry for one event."""
    base: dict[str, Any] = {"t": round(event.t_s, 6), "kind": event.kind.value}
    if isinstance(event, CollisionEvent):
        base.update(
            direction=event.direction.value,
            half_stroke=event.half_stroke.value,
            strength=_round(event.strength, 3),
            impact_t=None if event.impact_t_s is None else _round(event.impact_t_s, 4),
            balance=_round(event.balance, 3),
            direction_probability=_round(event.direction_probability, 3),
            wingbeat=event.wingbeat,
        )
    elif isinstance(event, GroundEvent):
        est = event.estimate
        base.update(
            state=event.state.value,
            previous=None if event.previous is None else event.previous.value,
            clearance_chords=_round(est.clearance_chords, 3),
            clearance_m=_round(est.clearance_m, 5),
            alternative_chords=_round(est.alternative_chords, 3),
            uncertainty_chords=_round(est.uncertainty_chords, 3),
            ambiguous=est.ambiguous,
            relative_current=_round(est.relative_current, 5),
            wingbeat=event.wingbeat,
        )
    else:
        base.update(
            side=event.side.value, strength=_round(event.strength, 3), wingbeat=event.wingbeat
        )
    return base

"""Gust sensing: a sustained, smooth change of both wings' loading (flight software).

``GustDetector(bounds).update(stats)`` judges one completed wingbeat and returns the gust
events it confirmed, with the side the wind blows from. A gust changes the air over both
wings smoothly for many wingbeats, where a strike lifts one half-stroke at once: the
detector looks in the smoothed excess currents for wind along the body axis and wind from
the side. The reasons are in docs/model.md (Perception).
"""

from __future__ import annotations

from collections import deque

from flapnav.flight.calibration import WallBounds
from flapnav.flight.collision import PAIRS, FreeReference, strike_like
from flapnav.flight.events import GustEvent, WindSide
from flapnav.flight.wingbeat import HalfStroke, Wing, WingbeatStats

F, B = HalfStroke.FORWARD, HalfStroke.BACKWARD
L, R = Wing.LEFT, Wing.RIGHT


class GustDetector:
    """Gust events with the side the wind blows from.

    Per wing and half-stroke the excess over the free current (A, with its own slow
    baseline) is averaged over ``smoothing_wingbeats``. Axial wind: both wings' forward minus
    backward excess of one sign; side wind: one wing's excess up, the other's down. Each is
    compared with ``axial_threshold`` / ``side_threshold`` times the mean free current (at
    least the ``*_floor_a``) and must hold ``confirm_wingbeats`` in a row with no strike-like
    rise (``strike_rise``); an episode ends after ``clear_wingbeats`` under half of it."""

    def __init__(
        self,
        bounds: WallBounds | None = None,
        *,
        smoothing_wingbeats: int = 5,
        confirm_wingbeats: int = 4,
        clear_wingbeats: int = 10,
        axial_threshold: float = 0.004,
        side_threshold: float = 0.006,
        axial_floor_a: float = 0.0006,
        side_floor_a: float = 0.0009,
        strike_rise: float = 0.75,
        baseline_wingbeats: float = 20.0,
        baseline_limit: float = 0.15,
        warmup_wingbeats: int = 10,
        learn_delay_wingbeats: int = 6,
    ) -> None:
        self.bounds = bounds or WallBounds.default()
        self.reference = FreeReference(self.bounds, baseline_wingbeats, baseline_limit)
        self._window: deque[dict[tuple[Wing, HalfStroke], float]] = deque(
            maxlen=smoothing_wingbeats
        )
        self._confirm = confirm_wingbeats
        self._clear = clear_wingbeats
        self._axial = axial_threshold
        self._side = side_threshold
        self._axial_floor = axial_floor_a
        self._side_floor = side_floor_a
        self._strike_rise = strike_rise
        self._warmup = warmup_wingbeats
        self._pending: deque[WingbeatStats] = deque()
        self._delay = learn_delay_wingbeats
        self._candidate: WindSide | None = None
        self._count = 0
        self._active: WindSide | None = None
        self._quiet = 0
        self.signature: tuple[float, float] = (0.0, 0.0)  # (axial, side), over threshold

    def update(self, stats: WingbeatStats) -> list[GustEvent]:
        rises = self.reference.rise(stats)
        if strike_like(rises, self._strike_rise):  # an impact, not a gust
            self._window.clear()
            self._candidate, self._count = None, 0
            return []
        self._window.append(self.reference.excess_a(stats))
        if len(self._window) < self._window.maxlen:
            return []
        free = self.reference.free_a(stats)
        scale = sum(free.values()) / len(free)
        axial_a = max(self._axial * scale, self._axial_floor)
        side_a = max(self._side * scale, self._side_floor)
        n = len(self._window)
        d = {p: sum(x[p] for x in self._window) / n for p in PAIRS}
        axial_left = (d[L, F] - d[L, B]) / axial_a
        axial_right = (d[R, F] - d[R, B]) / axial_a
        both = axial_left * axial_right > 0.0 and min(abs(axial_left), abs(axial_right)) >= 0.5
        axial = 0.5 * (axial_left + axial_right) if both else 0.0
        left = 0.5 * (d[L, F] + d[L, B])
        right = 0.5 * (d[R, F] + d[R, B])
        opposite = left * right < 0.0 and min(abs(left), abs(right)) >= 0.2 * max(
            abs(left), abs(right)
        )
        side = (right - left) / side_a if opposite else 0.0
        self.signature = (axial, side)
        if abs(axial) >= abs(side):
            strength = abs(axial)
            candidate = WindSide.FRONT if axial > 0 else WindSide.BACK
        else:
            strength = abs(side)
            candidate = WindSide.LEFT if side > 0 else WindSide.RIGHT
        events: list[GustEvent] = []
        if self.reference.adapted_wingbeats < self._warmup:  # the baseline is being learnt
            self.reference.adapt(stats)
            return events
        self._pending.append(stats)
        if strength >= 0.5 or self._active is not None:
            self._pending.clear()  # never learn from a wingbeat near a gust
        elif len(self._pending) > self._delay:
            self.reference.adapt(self._pending.popleft())
        if strength >= 1.0:
            if candidate is self._candidate:
                self._count += 1
            else:
                self._candidate, self._count = candidate, 1
            if self._count >= self._confirm and candidate is not self._active:
                self._active = candidate
                events.append(GustEvent(stats.t_s, candidate, strength, stats.index))
        else:
            self._candidate, self._count = None, 0
        if strength < 0.5:
            self._quiet += 1
            if self._active is not None and self._quiet >= self._clear:
                self._active = None
        else:
            self._quiet = 0
        return events

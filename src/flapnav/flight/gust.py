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
from flapnav.flight.collision import PAIRS, SHAPE, FreeReference, strike_like
from flapnav.flight.events import GustEvent, WindSide
from flapnav.flight.perception_params import GustParams, StrikeShapeParams
from flapnav.flight.wingbeat import HalfStroke, Wing, WingbeatStats

F, B = HalfStroke.FORWARD, HalfStroke.BACKWARD
L, R = Wing.LEFT, Wing.RIGHT


class GustDetector:
    """Gust events with the side the wind blows from.

    Per wing and half-stroke the excess over the free current (A, with its own slow
    baseline) is averaged over ``smoothing_wingbeats``. Axial wind: both wings' forward minus
    backward excess of one sign; side wind: one wing's excess up, the other's down. Each is
    compared with ``axial_threshold`` / ``side_threshold`` times the mean free current (at
    least the ``*_floor_a``) and must hold ``confirm_wingbeats`` in a row with no rise of the
    strike ``shape`` (``strike_rise``); an episode ends after ``clear_wingbeats`` under
    ``calm_fraction`` of it (``params``: :class:`~flapnav.flight.perception_params.GustParams`)."""

    def __init__(
        self,
        bounds: WallBounds | None = None,
        *,
        params: GustParams | None = None,
        shape: StrikeShapeParams = SHAPE,
    ) -> None:
        p = params or GustParams()
        self.params, self.shape = p, shape
        self.bounds = bounds or WallBounds.default()
        self.reference = FreeReference(self.bounds, p.baseline_wingbeats, p.baseline_limit)
        self._window: deque[dict[tuple[Wing, HalfStroke], float]] = deque(
            maxlen=p.smoothing_wingbeats
        )
        self._pending: deque[WingbeatStats] = deque()
        self._candidate: WindSide | None = None
        self._count = 0
        self._active: WindSide | None = None
        self._quiet = 0
        self.signature: tuple[float, float] = (0.0, 0.0)  # (axial, side), over threshold

    def update(self, stats: WingbeatStats) -> list[GustEvent]:
        p = self.params
        rises = self.reference.rise(stats)
        if strike_like(rises, p.strike_rise, self.shape):  # an impact, not a gust
            self._window.clear()
            self._candidate, self._count = None, 0
            return []
        self._window.append(self.reference.excess_a(stats))
        if len(self._window) < self._window.maxlen:
            return []
        free = self.reference.free_a(stats)
        scale = sum(free.values()) / len(free)
        axial_a = max(p.axial_threshold * scale, p.axial_floor_a)
        side_a = max(p.side_threshold * scale, p.side_floor_a)
        n = len(self._window)
        d = {p: sum(x[p] for x in self._window) / n for p in PAIRS}
        axial_left = (d[L, F] - d[L, B]) / axial_a
        axial_right = (d[R, F] - d[R, B]) / axial_a
        agree = min(abs(axial_left), abs(axial_right)) >= p.axial_agreement
        both = axial_left * axial_right > 0.0 and agree
        axial = 0.5 * (axial_left + axial_right) if both else 0.0
        left = 0.5 * (d[L, F] + d[L, B])
        right = 0.5 * (d[R, F] + d[R, B])
        balanced = min(abs(left), abs(right)) >= p.side_balance * max(abs(left), abs(right))
        opposite = left * right < 0.0 and balanced
        side = (right - left) / side_a if opposite else 0.0
        self.signature = (axial, side)
        if abs(axial) >= abs(side):
            strength = abs(axial)
            candidate = WindSide.FRONT if axial > 0 else WindSide.BACK
        else:
            strength = abs(side)
            candidate = WindSide.LEFT if side > 0 else WindSide.RIGHT
        events: list[GustEvent] = []
        if self.reference.adapted_wingbeats < p.warmup_wingbeats:  # the baseline is being learnt
            self.reference.adapt(stats)
            return events
        self._pending.append(stats)
        if strength >= p.calm_fraction or self._active is not None:
            self._pending.clear()  # never learn from a wingbeat near a gust
        elif len(self._pending) > p.learn_delay_wingbeats:
            self.reference.adapt(self._pending.popleft())
        if strength >= 1.0:
            if candidate is self._candidate:
                self._count += 1
            else:
                self._candidate, self._count = candidate, 1
            if self._count >= p.confirm_wingbeats and candidate is not self._active:
                self._active = candidate
                events.append(GustEvent(stats.t_s, candidate, strength, stats.index))
        else:
            self._candidate, self._count = None, 0
        if strength < p.calm_fraction:
            self._quiet += 1
            if self._active is not None and self._quiet >= p.clear_wingbeats:
                self._active = None
        else:
            self._quiet = 0
        return events

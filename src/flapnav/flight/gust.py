"""Gust sensing: a sustained, smooth change of both wings' loading (flight software).

Interface: ``GustDetector(bounds).update(stats: WingbeatStats) -> list[GustEvent]``, once per
completed wingbeat.

A gust changes the air speed over the wings smoothly and for many wingbeats; a strike is an
impact that lifts one half-stroke's current far above its free value. Per wing and
half-stroke, the excess δ = i_h − free_h(V) − o over the calibrated free current
(:class:`~flapnav.flight.collision.FreeReference`, with its own baseline offset o, which
follows slow common changes — clearance, far field — over ``baseline_wingbeats`` while all
is quiet), in amperes (not each wing's relative change: a change of the aerodynamic load
moves both wings' currents by the same amperes, whatever the constant current each shunt
also carries), is averaged over ``smoothing_wingbeats``. The signatures below are compared
with ``axial_threshold`` / ``side_threshold`` times the four free currents' mean ī, but at
least ``axial_floor_a`` / ``side_floor_a`` (at low voltage the ADC's noise decides). Two
signatures, measured on the simulated stand (1 m/s, 8-15 V; in units of ī):

- wind along the body axis: a head wind loads both wings' forward sweep and unloads their
  backward sweep (δ_fwd − δ_bwd ≈ +0.8 to +1.2 %), a tail wind the reverse; each wing must
  show at least half the threshold, with the same sign ("a rise on both wings");
- wind from the side: the downwind wing's current rises, the upwind wing's falls
  (δ_right − δ_left ≈ +1.3 % for wind from the left); the two must have opposite signs,
  the smaller at least a fifth of the larger (one wing grazing a wall moves only its own).

A change common to all four half-strokes (ground effect, a voltage change) is neither. The
larger signature, over its threshold, names the side the wind blows from; it must hold for
``confirm_wingbeats`` wingbeats in a row, with no half-stroke rising beyond
``strike_rise`` of its strike bound in a strike's shape (the strike detector's signature, and
resets the count), to raise a :class:`GustEvent`. The episode then lasts until the signature
has been under half its threshold for ``clear_wingbeats``. The baseline learns each
wingbeat only ``learn_delay_wingbeats`` later, and only if the signature stayed under half
its threshold and no episode ran meanwhile: it must not learn the onset of a gust (whose
end would then look like a gust the other way). It first learns from ``warmup_wingbeats``
wingbeats without raising events (a third of a second; the robot takes off first).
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
    """Gust events with the side the wind blows from (see the module docstring)."""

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

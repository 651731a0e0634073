"""Wall-strike sensing from the half-stroke currents (flight software).

``StrikeDetector(bounds, model=...).update(stats, rates)`` judges one completed wingbeat and
returns the collision events it confirmed. Per wing and half-stroke, the rise ρ places the
mean current between the calibrated free current (0) and strike bound (1), less a slow
baseline and the in-flight model's prediction (:mod:`flapnav.flight.inflight`). A strike is
a sudden, lopsided rise of one half-stroke; hits in two wingbeats a few apart confirm an
event. The reasons are in docs/model.md (Perception).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from flapnav.flight.calibration import WallBounds
from flapnav.flight.events import CollisionEvent, Direction
from flapnav.flight.inflight import FlightModel, features
from flapnav.flight.perception_params import StrikeParams, StrikeShapeParams
from flapnav.flight.strike_model import FREE, StrikeModel, strike_features
from flapnav.flight.wingbeat import PAIRS, HalfStroke, Wing, WingbeatStats

SHAPE = StrikeShapeParams()  # the default strike shape


def strike_shaped(
    rise_forward: float,
    rise_backward: float,
    level: float = 1.0,
    recoil: bool = False,
    shape: StrikeShapeParams = SHAPE,
) -> bool:
    """Whether one wing's half-stroke rises ρ are a strike's at ``level``: the loaded half at
    the level, ``shape.lopsided`` above the other, the other above its floor (``recoil``: in
    free flight, where that floor follows the loaded half's rise)."""
    top, other = max(rise_forward, rise_backward), min(rise_forward, rise_backward)
    floor = shape.recoil_rise * max(level, top) if recoil else shape.other_rise * level
    return top >= level and top - other >= shape.lopsided * level and other >= floor


def struck_in_flight(
    rises: dict[tuple[Wing, HalfStroke], float],
    wing: Wing,
    level: float = 1.0,
    recoil: bool = False,
    shape: StrikeShapeParams = SHAPE,
) -> bool:
    """Whether ``wing`` counts as struck at ``level`` in this wingbeat: a strike's shape
    with the other wing's larger rise at least ``shape.other_wing_floor`` · level, or, in
    flight, a touch of this wing alone: its loaded half at the level and lopsided, and the
    other wing rocked up in the opposite half (then this wing's other half may fall as far
    as it does). ``recoil``: the body is free (a gyro measured it), see
    :func:`strike_shaped`."""
    f, b = HalfStroke.FORWARD, HalfStroke.BACKWARD
    other = Wing.RIGHT if wing is Wing.LEFT else Wing.LEFT
    fwd, bwd = rises[wing, f], rises[wing, b]
    partner_fwd, partner_bwd = rises[other, f], rises[other, b]
    if max(partner_fwd, partner_bwd) < shape.other_wing_floor * level:
        return False
    if strike_shaped(fwd, bwd, level, recoil, shape):
        return True
    top, bottom = max(fwd, bwd), min(fwd, bwd)
    mirrored = (partner_bwd - partner_fwd) * (bwd - fwd) < 0.0
    partner_lopsided = abs(partner_bwd - partner_fwd) >= shape.lopsided * level
    lopsided = top - bottom >= shape.lopsided * level
    return top >= level and lopsided and mirrored and partner_lopsided


def balance(rises: dict[tuple[Wing, HalfStroke], float]) -> float:
    """(ρ_backward − ρ_forward) of the left wing minus that of the right: which wing a touch
    in free flight was."""
    f, b = HalfStroke.FORWARD, HalfStroke.BACKWARD
    return (rises[Wing.LEFT, b] - rises[Wing.LEFT, f]) - (
        rises[Wing.RIGHT, b] - rises[Wing.RIGHT, f]
    )


def strike_like(
    rises: dict[tuple[Wing, HalfStroke], float], level: float, shape: StrikeShapeParams = SHAPE
) -> bool:
    """Whether some wing counts as struck at ``level`` of its bound (:func:`struck_in_flight`)."""
    return any(struck_in_flight(rises, wing, level, shape=shape) for wing in Wing)


@dataclass(frozen=True, slots=True)
class Hit:
    """A wingbeat in which some wing counted as struck: per (wing, sweep) struck, its rise
    and the half-stroke that rose."""

    index: int
    t_s: float
    balance: float
    pairs: dict[tuple[Wing, HalfStroke], tuple[float, HalfStroke]]


class FreeReference:
    """The free half-stroke currents per wing, calibrated and slowly re-baselined.

    ``excess_a(stats)`` gives i_h − free_h(V) − offset per (wing, half-stroke), A; ``rise``
    the same over the calibrated margin (ρ: 0 free, 1 at the bound); ``adapt`` moves the
    offsets toward this wingbeat's i_h − free_h(V) (call it only on wingbeats that look
    free): a running mean over the first ``baseline_wingbeats`` calls, an exponential
    average over that many afterwards. Offsets stay within ``baseline_limit`` of the free
    current.
    """

    def __init__(
        self,
        bounds: WallBounds,
        baseline_wingbeats: float = 100.0,
        baseline_limit: float = 0.15,
        model: FlightModel | None = None,
    ) -> None:
        self.bounds = bounds
        self.model = model or FlightModel.none()
        self._alpha = 1.0 / baseline_wingbeats
        self._limit = baseline_limit
        self._adapted = dict.fromkeys(Wing, 0)
        self._cached: WingbeatStats | None = None
        self._cached_levels: tuple[dict, dict] = ({}, {})
        self.offset_a = dict.fromkeys(PAIRS, 0.0)
        # per wing, the free current's ratio to the calibration's (3.3 c̄): set by the caller
        # from the sensed clearance, so that leaving ground effect is not a rise
        self.ground_ratio = dict.fromkeys(Wing, 1.0)

    @property
    def adapted_wingbeats(self) -> int:
        """Wingbeats the baseline has learnt from (the fewer of the two wings')."""
        return min(self._adapted.values())

    def _levels(self, stats: WingbeatStats):
        """(free current, bound − free) per pair at this wingbeat's amplitudes (cached)."""
        if self._cached is not stats:
            fraction = self.bounds.bound_fraction
            free, margin = {}, {}
            for wing, half in PAIRS:
                entry = self.bounds.half(wing, half)
                volts, ratio = stats.wing(wing).amplitude_v, self.ground_ratio[wing]
                free[wing, half] = ratio * entry.free_at_a(volts)
                margin[wing, half] = ratio * entry.margin_a(volts, fraction)
            self._cached, self._cached_levels = stats, (free, margin)
        return self._cached_levels

    def free_a(self, stats: WingbeatStats) -> dict[tuple[Wing, HalfStroke], float]:
        """The calibrated free current per (wing, half-stroke) at the wings' amplitudes."""
        return self._levels(stats)[0]

    def expected_a(
        self, stats: WingbeatStats, values: Sequence[float] | None = None
    ) -> dict[tuple[Wing, HalfStroke], float]:
        """The free current per (wing, half-stroke) this wingbeat is judged against: the
        calibrated one, moved by the in-flight model for the wingbeat's ``features``
        (:mod:`flapnav.flight.inflight`; none when ``values`` is None)."""
        free, margin = self._levels(stats)
        if values is None:
            return free
        predicted = self.model.predicted_rise(values)
        return {pair: free[pair] + predicted[pair] * margin[pair] for pair in PAIRS}

    def excess_a(
        self, stats: WingbeatStats, values: Sequence[float] | None = None
    ) -> dict[tuple[Wing, HalfStroke], float]:
        expected = self.expected_a(stats, values)
        return {
            (wing, half): stats.wing(wing).half(half).mean_current_a
            - expected[wing, half]
            - self.offset_a[wing, half]
            for wing, half in PAIRS
        }

    def rise(
        self, stats: WingbeatStats, values: Sequence[float] | None = None
    ) -> dict[tuple[Wing, HalfStroke], float]:
        margin = self._levels(stats)[1]
        return {pair: x / margin[pair] for pair, x in self.excess_a(stats, values).items()}

    def adapt(
        self,
        stats: WingbeatStats,
        wings: tuple[Wing, ...] = tuple(Wing),
        values: Sequence[float] | None = None,
    ) -> None:
        free = self.free_a(stats)
        expected = self.expected_a(stats, values)
        for wing in wings:
            self._adapted[wing] += 1
        for wing, half in PAIRS:
            if wing in wings:
                target = stats.wing(wing).half(half).mean_current_a - expected[wing, half]
                o = self.offset_a[wing, half]
                o += max(self._alpha, 1.0 / self._adapted[wing]) * (target - o)
                lim = self._limit * free[wing, half]
                self.offset_a[wing, half] = min(max(o, -lim), lim)


class StrikeDetector:
    """Collision events with one of six directions, judged once per wingbeat.

    A wing counts as struck when :func:`struck_in_flight` holds (for the strike ``shape``)
    and, in flight, its loaded half rose suddenly (:meth:`_sudden`). Hits in
    ``confirm_wingbeats`` of the last ``window_wingbeats``, at least ``min_span_wingbeats``
    apart, confirm an event; the wings then raise none until free for ``clear_wingbeats``.
    Wingbeats with the wings more than ``max_differential_v`` apart twice in a row are not
    judged (``params``: :class:`~flapnav.flight.perception_params.StrikeParams`). With a
    ``strike_model``, a wingbeat is judged by that fitted classifier instead: the wings and
    the sweep of the direction it finds most probable."""

    def __init__(
        self,
        bounds: WallBounds | None = None,
        *,
        model: FlightModel | None = None,
        strike_model: StrikeModel | None = None,
        params: StrikeParams | None = None,
        shape: StrikeShapeParams = SHAPE,
    ) -> None:
        p = params or StrikeParams()
        self.params, self.shape = p, shape
        self.bounds = bounds or WallBounds.default()
        self.strike_model = strike_model
        # the rises of the last judged wingbeats: each half-stroke's plateau
        self._judged: deque[dict[tuple[Wing, HalfStroke], float]] = deque(
            maxlen=p.plateau_wingbeats
        )
        self._apart = False
        self._previous: WingbeatStats | None = None
        self.reference = FreeReference(self.bounds, p.baseline_wingbeats, p.baseline_limit, model)
        # the last window_wingbeats wingbeats fed: a Hit, or None without one
        self._hits: deque[Hit | None] = deque(maxlen=p.window_wingbeats)
        self._quiet = dict.fromkeys(Wing, 0)
        self._active = dict.fromkeys(Wing, False)
        self.last_rises: dict[tuple[Wing, HalfStroke], float] = {}
        self.last_features: tuple[float, ...] | None = None

    def rises(
        self, stats: WingbeatStats, values: Sequence[float] | None = None
    ) -> dict[tuple[Wing, HalfStroke], float]:
        """ρ per (wing, half-stroke) for this wingbeat, against the present baseline (and
        the in-flight model, given the wingbeat's ``features``)."""
        return self.reference.rise(stats, values)

    def update(
        self, stats: WingbeatStats, rates: tuple[Sequence[float], Sequence[float]] | None = None
    ) -> list[CollisionEvent]:
        """Judge one wingbeat; ``rates``: its and the previous wingbeat's mean body rates
        (:meth:`~flapnav.flight.body.BodyRates.wingbeat_rates`), None without a gyro."""
        values = features(stats, self._previous, rates)
        self.last_features = values
        rises = self.rises(stats, values)
        self.last_rises = rises
        self._previous = stats
        struck: dict[tuple[Wing, HalfStroke], tuple[float, HalfStroke]] = {}
        calm_wings = []
        # a steady differential (this wingbeat and the one before) is not judged
        was_apart = self._apart
        differential = abs(stats.left.amplitude_v - stats.right.amplitude_v)
        self._apart = differential > self.params.max_differential_v
        steady_apart = self._apart and was_apart
        in_flight = rates is not None
        fitted = self.strike_model is not None
        found = None
        if fitted:
            label, _ = self.strike_model.classify(self.last_strike_features())
            found = None if label == FREE else Direction(label)
        for wing in Wing:
            if steady_apart:
                continue
            fwd, bwd = rises[wing, HalfStroke.FORWARD], rises[wing, HalfStroke.BACKWARD]
            half = HalfStroke.FORWARD if fwd >= bwd else HalfStroke.BACKWARD  # the one that rose
            top = max(fwd, bwd)
            if fitted:
                struck_now = found is not None and wing in found.wings
                sweep = found.sweep if found is not None else None
            else:
                struck_now = struck_in_flight(rises, wing, recoil=in_flight, shape=self.shape)
                sweep = self.bounds.half(wing, half).loaded_by
            if struck_now and (not in_flight or self._sudden(wing, half, top)):
                self._quiet[wing] = 0
                if not self._active[wing]:  # an episode spends its hits
                    struck[wing, sweep] = (top, half)
            else:
                self._quiet[wing] += 1
                if self._active[wing] and self._quiet[wing] >= self.params.clear_wingbeats:
                    self._active[wing] = False
            calm = not strike_shaped(fwd, bwd, self.params.freeze_rise, shape=self.shape)
            if calm and not self._active[wing]:
                calm_wings.append(wing)
        if not steady_apart:
            self._judged.append(rises)
        if calm_wings:
            self.reference.adapt(stats, tuple(calm_wings), values)
        self._hits.append(Hit(stats.index, stats.t_s, balance(rises), struck) if struck else None)
        return self._confirmation(stats)

    def last_strike_features(self) -> np.ndarray | None:
        """The last judged wingbeat's strike features (``strike_model.FEATURES``), None
        before the first."""
        if self._previous is None:
            return None
        stats = self._previous
        return strike_features(stats, self.last_rises, self.reference.free_a(stats))

    def _sudden(self, wing: Wing, half: HalfStroke, top: float) -> bool:
        """Whether ``wing``'s loaded ``half`` (its rise ρ ``top``) rose suddenly, not onto a
        plateau as in a gust: beyond ``sustained_rise``, or ``min_jump`` above its median
        over the last judged wingbeats (a median below 0 counts as 0)."""
        if top >= self.params.sustained_rise or not self._judged:
            return True
        plateau = float(np.median([r[wing, half] for r in self._judged]))
        return top - max(plateau, 0.0) >= self.params.min_jump

    def _confirmation(self, stats: WingbeatStats) -> list[CollisionEvent]:
        """An event once ``confirm_wingbeats`` wingbeats of the window held a hit, of any
        wing and sweep (the recoil spreads one touch's hits over both)."""
        hits = [h for h in self._hits if h is not None]
        p = self.params
        if len(hits) < p.confirm_wingbeats or hits[-1].index - hits[0].index < p.min_span_wingbeats:
            return []
        counts = {pair: sum(pair in h.pairs for h in hits) for pair in PAIRS}
        # the sweep struck most often (the later hit's on a tie), the wings struck in it
        last = hits[-1]

        def weight(sweep: HalfStroke) -> tuple[int, bool]:
            return max(counts[w, sweep] for w in Wing), any(p[1] is sweep for p in last.pairs)

        sweep = max(HalfStroke, key=weight)
        wings = frozenset(w for w in Wing if counts[w, sweep] > 0)
        strongest = max(
            ((h.pairs[p], p) for h in hits for p in h.pairs if p[1] is sweep),
            key=lambda x: x[0][0],
        )
        (strength, half), _ = strongest
        first = hits[0]
        for wing in Wing:
            self._active[wing] = True
            self._quiet[wing] = 0
        self._hits.clear()  # these hits are spent on this event
        return [
            CollisionEvent(
                stats.t_s,
                Direction.of(wings, sweep),
                strength,
                half,
                stats.index,
                first.t_s,
                first.balance,
            )
        ]

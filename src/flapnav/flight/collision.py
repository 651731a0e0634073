"""Wall-strike sensing from the half-stroke currents (flight software).

Interface: ``StrikeDetector(bounds).update(stats: WingbeatStats) -> list[CollisionEvent]``,
once per completed wingbeat; :meth:`StrikeDetector.rises` gives one wingbeat's normalised
rises (for figures and the gust detector).

Per wing w and half-stroke h, at the wing's own drive amplitude V, the rise
ρ = (i_h − free_h(V) − o) / (bound_h(V) − free_h(V)) measures the half-stroke mean current
against the calibrated bounds (:class:`~flapnav.flight.calibration.WallBounds`): 0 free,
1 at the bound. o is a slow baseline offset per wing and half-stroke (the free current
drifts with clearance, temperature, battery), an average of i_h − free_h(V) over
``baseline_wingbeats``, frozen while anything looks like a strike and held within
±``baseline_limit`` of the free current. A wing is struck in a wingbeat when one of its
half-strokes rises above its bound (ρ ≥ 1); the half-stroke with the larger rise says which
sweep met the wall, through the calibration's ``loaded_by``: on the simulated stand a wall
met at the end of a sweep raises the current of the half-stroke that follows the impact
most (the wing rebounds and the next sweep starts loaded), so it is measured, not assumed.
A strike has a shape (:func:`strike_shaped`). On the stand it raises the struck wing's other
half-stroke too, but less (+6.4 % against +2.6 % at 10 V, +13 % against +10 % in a deep
strike at 13 V). In free flight the body recoils from the touch, and in the touching
wingbeat the other half-stroke falls (flown into a wall, median ρ: loaded half +1.0, other
−0.4). A change of ground clearance raises both halves alike (the reference follows the
sensed clearance, :attr:`FreeReference.ground_ratio`, so leaving ground effect is no rise);
a 1 m/s head or tail wind raises one half and lowers the other by about 0.3. So a wing counts
as struck at level L (1 for a strike, less for "strike-like") only when its loaded
half-stroke rises to L, exceeds the other's rise by ``LOPSIDED`` · L and the other is not
below ``OTHER_RISE`` · L (in ρ, where the stand's strikes give 0.3-1 for the difference and
0.8-2 for the other half, the noise about 0.04 on the stand and 0.15 in flight). For a
strike, the other wing must not fall on both half-strokes (its larger rise at least
``OTHER_WING_FLOOR``): a wing that touches leaves the other wing at rest on the stand and
rocks it up in one half-stroke in flight (in the touching wingbeat of 150 wall touches,
never below 0), but a gust from the side that loads one wing unloads the other (ρ −0.3 to
−2 on both halves). A touch of one wing flown backward drops that wing's other half further
(to −1.1 to −1.4): when the other wing is rocked up in its opposite half-stroke, lopsided by
``LOPSIDED`` · L (the mirrored pattern of a one-wing recoil; pitch inputs load both wings the
same way), the loaded half at L and lopsided is enough (:func:`struck_in_flight`).

Wingbeats in which the drive itself changes a lot are not judged (no hit, no learning): the
two wings' amplitudes more than ``max_differential_v`` apart or the bias moved by more than
``max_bias_step_v`` since the last wingbeat. The controller reacts so to a touch, and the
reaction moves current between the half-strokes by more than the touch did (flown into a
wall: in the touching wingbeat the amplitudes differ by 0.05 V, the bias moves by 0.08 V
(medians); in the next half second by up to 1.3 and 0.6 V (90th percentiles), and those
wingbeats raised most of the confirmations, long after the touch and with the wrong wing).

Which wing touched, in flight (:func:`balance`): the touching wingbeat's (ρ_backward −
ρ_forward) of the left wing minus that of the right. Flown into walls from six directions
(``flapnav strikes``), a touch of the left wing alone gives about +2 to +6, of the right
alone −2 to −6, whatever the sweep; both wings mostly within ±1.9, though a head-on touch
in which one wing leads can reach ±4. Each event carries the balance of its first counted
wingbeat; the flight software turns it into the wing(s), and the sweep it takes from its
travel (:func:`~flapnav.flight.navigation.resolve_direction`). The event's own direction
stays the stand's reading.

Confirmation against false positives (the paper allows several strikes at a spot): a
(wing, sweep) pair must be struck in ``confirm_wingbeats`` of the last ``window_wingbeats``
wingbeats. In free flight a touch is one wingbeat long (the wall pushes the robot back, and
the next touch comes some 20 wingbeats later as the controller brings it in again), so the
window spans repeated touches rather than consecutive wingbeats. When it confirms, the event
is two-winged (``front``/``back``) if the other wing is struck in the same sweep in at least
half that many, else one-winged
(``front-left`` ...). Each wing struck then stays in its episode, raising no new event
(whichever sweep), until it has been free for ``clear_wingbeats`` wingbeats in a row.
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace

from flapnav.flight.calibration import WallBounds
from flapnav.flight.events import CollisionEvent, Direction
from flapnav.flight.wingbeat import HalfStroke, Wing, WingbeatStats

PAIRS = tuple((wing, sweep) for wing in Wing for sweep in HalfStroke)
LOPSIDED = 0.2  # the loaded half-stroke's rise above the other's, per unit of level
OTHER_RISE = -0.5  # the lowest the other half-stroke may go, per unit of level
OTHER_WING_FLOOR = -0.2  # the lowest the other wing's larger rise may be in a strike


def strike_shaped(rise_forward: float, rise_backward: float, level: float = 1.0) -> bool:
    """Whether one wing's half-stroke rises ρ are a strike's at ``level`` (module docstring)."""
    top, other = max(rise_forward, rise_backward), min(rise_forward, rise_backward)
    return top >= level and top - other >= LOPSIDED * level and other >= OTHER_RISE * level


def struck_in_flight(
    rises: dict[tuple[Wing, HalfStroke], float], wing: Wing, level: float = 1.0
) -> bool:
    """Whether ``wing`` counts as struck at ``level`` in this wingbeat (module docstring): a
    strike's shape with the other wing not falling on both halves, or, in flight, a touch of
    this wing alone: its loaded half at the level and lopsided, and the other wing rocked up
    in the opposite half (then this wing's other half may fall as far as it does)."""
    f, b = HalfStroke.FORWARD, HalfStroke.BACKWARD
    other = Wing.RIGHT if wing is Wing.LEFT else Wing.LEFT
    fwd, bwd = rises[wing, f], rises[wing, b]
    partner_fwd, partner_bwd = rises[other, f], rises[other, b]
    if max(partner_fwd, partner_bwd) < OTHER_WING_FLOOR * level:
        return False
    if strike_shaped(fwd, bwd, level):
        return True
    top, bottom = max(fwd, bwd), min(fwd, bwd)
    mirrored = (partner_bwd - partner_fwd) * (bwd - fwd) < 0.0
    partner_lopsided = abs(partner_bwd - partner_fwd) >= LOPSIDED * level
    return top >= level and top - bottom >= LOPSIDED * level and mirrored and partner_lopsided


def balance(rises: dict[tuple[Wing, HalfStroke], float]) -> float:
    """(ρ_backward − ρ_forward) of the left wing minus that of the right: which wing a touch
    in free flight was (see the module docstring)."""
    f, b = HalfStroke.FORWARD, HalfStroke.BACKWARD
    return (rises[Wing.LEFT, b] - rises[Wing.LEFT, f]) - (
        rises[Wing.RIGHT, b] - rises[Wing.RIGHT, f]
    )


def strike_like(rises: dict[tuple[Wing, HalfStroke], float], level: float) -> bool:
    """Whether some wing counts as struck at ``level`` of its bound (:func:`struck_in_flight`)."""
    return any(struck_in_flight(rises, wing, level) for wing in Wing)


class RollRecoil:
    """The body's roll-rate recoil from a touch, from the gyro where there is one.

    A wing that touches alone rolls the body: within a wingbeat of the touching wingbeat's
    end the roll rate departs by 1.4-4.7 rad/s (negative for the left wing, positive for the
    right), where a touch of both wings moves it by under about 1.1 rad/s (flown into walls
    from six directions, ``flapnav strikes``). ``add(t_s, roll_rate_rad_s)`` takes each gyro
    sample; ``annotate(event)`` returns the collision event with ``recoil_rad_s``: the
    largest departure of the roll rate over ``window_s`` around its first counted
    wingbeat's end from its mean over ``baseline_s`` before (None when the samples do not
    cover both, e.g. a recording without gyro columns).
    """

    def __init__(
        self,
        window_s: tuple[float, float] = (-0.04, 0.02),
        baseline_s: tuple[float, float] = (-0.08, -0.04),
        history: int = 2000,
    ) -> None:
        self.window_s = window_s
        self.baseline_s = baseline_s
        self._samples: deque[tuple[float, float]] = deque(maxlen=history)

    def add(self, t_s: float, roll_rate_rad_s: float) -> None:
        self._samples.append((t_s, roll_rate_rad_s))

    def recoil_rad_s(self, impact_t_s: float) -> float | None:
        samples = self._samples
        if not samples or samples[0][0] > impact_t_s + self.baseline_s[0]:
            return None
        if samples[-1][0] < impact_t_s + self.window_s[1]:
            return None
        b0, b1 = (impact_t_s + x for x in self.baseline_s)
        w0, w1 = (impact_t_s + x for x in self.window_s)
        base = [r for t, r in samples if b0 <= t < b1]
        window = [r for t, r in samples if w0 <= t <= w1]
        if not base or not window:
            return None
        mean = sum(base) / len(base)
        return max((r - mean for r in window), key=abs)

    def annotate(self, event: CollisionEvent) -> CollisionEvent:
        if event.impact_t_s is None:
            return event
        return replace(event, recoil_rad_s=self.recoil_rad_s(event.impact_t_s))


class FreeReference:
    """The free half-stroke currents per wing, calibrated and slowly re-baselined.

    ``excess_a(stats)`` gives i_h − free_h(V) − offset per (wing, half-stroke), A; ``rise``
    the same over the calibrated margin (ρ, see the module docstring); ``adapt`` moves the
    offsets toward this wingbeat's i_h − free_h(V) (call it only on wingbeats that look
    free): a running mean over the first ``baseline_wingbeats`` calls, an exponential
    average over that many afterwards. Offsets stay within ``baseline_limit`` of the free
    current.
    """

    def __init__(
        self, bounds: WallBounds, baseline_wingbeats: float = 100.0, baseline_limit: float = 0.15
    ) -> None:
        self.bounds = bounds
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

    def excess_a(self, stats: WingbeatStats) -> dict[tuple[Wing, HalfStroke], float]:
        free = self.free_a(stats)
        return {
            (wing, half): stats.wing(wing).half(half).mean_current_a
            - free[wing, half]
            - self.offset_a[wing, half]
            for wing, half in PAIRS
        }

    def rise(self, stats: WingbeatStats) -> dict[tuple[Wing, HalfStroke], float]:
        margin = self._levels(stats)[1]
        return {pair: x / margin[pair] for pair, x in self.excess_a(stats).items()}

    def adapt(self, stats: WingbeatStats, wings: tuple[Wing, ...] = tuple(Wing)) -> None:
        free = self.free_a(stats)
        for wing in wings:
            self._adapted[wing] += 1
        for wing, half in PAIRS:
            if wing in wings:
                target = stats.wing(wing).half(half).mean_current_a - free[wing, half]
                o = self.offset_a[wing, half]
                o += max(self._alpha, 1.0 / self._adapted[wing]) * (target - o)
                lim = self._limit * free[wing, half]
                self.offset_a[wing, half] = min(max(o, -lim), lim)


class StrikeDetector:
    """Collision events with one of six directions (see the module docstring)."""

    def __init__(
        self,
        bounds: WallBounds | None = None,
        *,
        window_wingbeats: int = 40,
        confirm_wingbeats: int = 2,
        clear_wingbeats: int = 6,
        baseline_wingbeats: float = 100.0,
        baseline_limit: float = 0.15,
        freeze_rise: float = 0.5,
        max_differential_v: float = 0.25,
        max_bias_step_v: float = 0.45,
    ) -> None:
        self.bounds = bounds or WallBounds.default()
        self._max_differential = max_differential_v
        self._max_bias_step = max_bias_step_v
        self._previous: WingbeatStats | None = None
        self.reference = FreeReference(self.bounds, baseline_wingbeats, baseline_limit)
        self._confirm = confirm_wingbeats
        self._clear = clear_wingbeats
        self._freeze = freeze_rise
        # per pair, the last window_wingbeats wingbeats fed: (index, time, balance) of a hit,
        # or None
        self._window = window_wingbeats
        self._hits: dict[tuple[Wing, HalfStroke], deque[tuple[int, float, float] | None]] = {
            pair: deque(maxlen=window_wingbeats) for pair in PAIRS
        }
        self._quiet = dict.fromkeys(Wing, 0)
        self._active = dict.fromkeys(Wing, False)
        self._strength = {pair: 0.0 for pair in PAIRS}
        self._sensed = {pair: HalfStroke.FORWARD for pair in PAIRS}
        self.last_rises: dict[tuple[Wing, HalfStroke], float] = {}

    def rises(self, stats: WingbeatStats) -> dict[tuple[Wing, HalfStroke], float]:
        """ρ per (wing, half-stroke) for this wingbeat, against the present baseline."""
        return self.reference.rise(stats)

    def steady_drive(self, stats: WingbeatStats) -> bool:
        """Whether the drive changed little enough in this wingbeat to judge it."""
        previous = self._previous
        step = 0.0 if previous is None else abs(stats.left.bias_v - previous.left.bias_v)
        differential = abs(stats.left.amplitude_v - stats.right.amplitude_v)
        return differential <= self._max_differential and step <= self._max_bias_step

    def update(self, stats: WingbeatStats) -> list[CollisionEvent]:
        rises = self.rises(stats)
        self.last_rises = rises
        steady = self.steady_drive(stats)
        self._previous = stats
        struck: dict[tuple[Wing, HalfStroke], float] = {}
        calm_wings = []
        for wing in Wing:
            fwd, bwd = rises[wing, HalfStroke.FORWARD], rises[wing, HalfStroke.BACKWARD]
            half = HalfStroke.FORWARD if fwd >= bwd else HalfStroke.BACKWARD
            top = max(fwd, bwd)
            sweep = self.bounds.half(wing, half).loaded_by
            if not steady:
                continue
            if struck_in_flight(rises, wing):
                struck[wing, sweep] = top
                self._sensed[wing, sweep] = half
            if not strike_shaped(fwd, bwd, self._freeze) and not self._active[wing]:
                calm_wings.append(wing)
        if calm_wings:
            self.reference.adapt(stats, tuple(calm_wings))
        for pair in PAIRS:
            hit = pair in struck and not self._active[pair[0]]  # an episode spends its hits
            self._hits[pair].append((stats.index, stats.t_s, balance(rises)) if hit else None)
            if hit:
                self._strength[pair] = max(self._strength[pair], struck[pair])
        for wing in Wing:
            if any((wing, s) in struck for s in HalfStroke):
                self._quiet[wing] = 0
            else:
                self._quiet[wing] += 1
                if self._active[wing] and self._quiet[wing] >= self._clear:
                    self._active[wing] = False
                    for s in HalfStroke:
                        self._strength[wing, s] = 0.0
        return self._confirmations(stats)

    def _count(self, wing: Wing, sweep: HalfStroke) -> int:
        """Hits of (wing, sweep) in the window."""
        return sum(h is not None for h in self._hits[wing, sweep])

    def _confirmations(self, stats: WingbeatStats) -> list[CollisionEvent]:
        events = []
        half_confirm = (self._confirm + 1) // 2
        for sweep in HalfStroke:
            ready = [
                wing
                for wing in Wing
                if not self._active[wing] and self._count(wing, sweep) >= self._confirm
            ]
            if not ready:
                continue
            if len(ready) == 1:
                other = Wing.RIGHT if ready[0] is Wing.LEFT else Wing.LEFT
                if not self._active[other] and self._count(other, sweep) >= half_confirm:
                    ready.append(other)
            events.append(self._event(stats, frozenset(ready), sweep))
        return events

    def _event(
        self, stats: WingbeatStats, wings: frozenset[Wing], sweep: HalfStroke
    ) -> CollisionEvent:
        """The event of ``wings`` struck in ``sweep``; their hits are spent and their
        episodes begin."""
        pairs = [(w, sweep) for w in wings]
        strongest = max(pairs, key=lambda p: self._strength[p])
        # the first counted wingbeat of the pairs within the window's span of wingbeats:
        # the likeliest moment of contact
        oldest = stats.index - self._window
        first = min(
            (h for p in pairs for h in self._hits[p] if h is not None and h[0] > oldest),
            key=lambda h: h[1],
            default=(stats.index, stats.t_s, balance(self.last_rises)),
        )
        for wing in wings:
            self._active[wing] = True
        for pair in pairs:
            self._hits[pair].clear()  # these hits are spent on this event
        return CollisionEvent(
            stats.t_s,
            Direction.of(wings, sweep),
            self._strength[strongest],
            self._sensed[strongest],
            stats.index,
            first[1],
            first[2],
        )

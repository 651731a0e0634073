"""In-flight referencing of the stand's calibrations (flight software).

The stand holds the nominal robot still; a flying robot rocks, which loads its backward
half-strokes, and is never the nominal one, so its current scale and ground-effect depth
differ. Over wingbeats flown at known clearances h (over the take-off pad), each wing's
cycle-mean current is fitted as i = s·(c_far − k·(c_far − c(h))), c the stand's curve, and
each half-stroke gets a scale; later wingbeats are corrected into what the stand would have
measured. The reasons are in docs/model.md (Perception).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from flapnav.flight.calibration import FIT_CLEARANCE_CHORDS, GroundCalibration, WallBounds
from flapnav.flight.perception_params import ReferenceParams
from flapnav.flight.wingbeat import HalfStroke, Wing, WingbeatStats


@dataclass(frozen=True)
class CarriedDepth:
    """A depth gain k per wing (left, right) fitted by an earlier flight's reference of
    ``wingbeats`` wingbeats."""

    depth_gain: tuple[float, float]
    wingbeats: int

    @classmethod
    def of(cls, reference: FlightReference) -> CarriedDepth | None:
        """What ``reference`` carries to the next flight: the depth gain it fitted, or the
        one it was carried itself (a lower hover alone does not measure it); None before it
        has a wingbeat."""
        if reference.carried is not None:
            return reference.carried
        if reference.wingbeats == 0:
            return None
        left, right = (float(k) for k in reference.depth_gain)
        return cls((left, right), reference.wingbeats)


class FlightReference:
    """Accumulates the reference wingbeats (known clearances); then corrects wingbeats.

    (s, s·k) per wing is a linear least-squares fit with a weak prior k = 1, worth
    ``prior_wingbeats`` wingbeats at 3.3 c̄, so that a reference made far from the ground
    alone gives k = 1; k is held within [``min_depth_gain``, ``max_depth_gain``]
    (:class:`~flapnav.flight.perception_params.ReferenceParams`). Each half-stroke's scale
    is against the stand's free half-stroke current at that clearance. ``carried``: the
    depth gain an earlier flight of this robot fitted (the wings' ground effect is the
    robot's geometry), the prior in place of k = 1, worth that flight's reference
    wingbeats; the scales (current level, which drifts) are fitted afresh."""

    def __init__(
        self,
        ground: GroundCalibration,
        bounds: WallBounds,
        params: ReferenceParams | None = None,
        carried: CarriedDepth | None = None,
    ) -> None:
        self.ground = ground
        self.bounds = bounds
        self.params = params or ReferenceParams()
        self.carried = carried
        self._far = max(ground.clearances_chords)
        # per wing: normal equations of i = a·c_far − b·(c_far − c(h)) (a = s, b = s·k)
        self._normal = np.zeros((2, 2, 2))
        self._rhs = np.zeros((2, 2))
        self._depth_sum = np.zeros(2)
        # per wing and half: Σ flight half mean, Σ stand free half mean at that clearance
        self._half_sums = np.zeros((2, 2, 2))
        self.wingbeats = 0
        self.cycle_scale = np.ones(2)
        self.depth_gain = np.ones(2)
        self.half_scale = np.ones((2, 2))

    def add(self, stats: WingbeatStats, clearance_chords: float) -> None:
        """One reference wingbeat, flown with the stroke plane ``clearance_chords`` up."""
        h = min(max(clearance_chords, min(self.ground.clearances_chords)), self._far)
        for w, wing in enumerate(Wing):
            s = stats.wing(wing)
            volts = s.amplitude_v
            far = self.ground.current_at_a(wing, volts, self._far)
            here = self.ground.current_at_a(wing, volts, h)
            x = np.array([far, -(far - here)])
            self._normal[w] += np.outer(x, x)
            self._rhs[w] += x * s.mean_current_a
            at_fit = self.ground.current_at_a(wing, volts, FIT_CLEARANCE_CHORDS)
            self._depth_sum[w] += far - at_fit
            for k, half in enumerate(HalfStroke):
                free = self.bounds.half(wing, half).free_at_a(volts) * here / at_fit
                self._half_sums[w, k] += (s.half(half).mean_current_a, free)
        self.wingbeats += 1
        self._solve()

    def _solve(self) -> None:
        carried = self.carried
        for w in range(2):
            # the prior b = k·a (k = 1, or carried), weighted as that many wingbeats at 3.3 c̄
            depth = self._depth_sum[w] / self.wingbeats
            k, wingbeats = (
                (1.0, self.params.prior_wingbeats)
                if carried is None
                else (carried.depth_gain[w], carried.wingbeats)
            )
            prior = wingbeats * depth * depth * np.array([[k * k, -k], [-k, 1.0]])
            a, b = np.linalg.solve(self._normal[w] + prior, self._rhs[w])
            self.cycle_scale[w] = a
            low, high = self.params.min_depth_gain, self.params.max_depth_gain
            self.depth_gain[w] = min(max(b / a, low), high)
        self.half_scale = self._half_sums[:, :, 0] / self._half_sums[:, :, 1]

    def correct(self, stats: WingbeatStats) -> WingbeatStats:
        """The wingbeat as the stand would have measured it: the cycle mean
        c_far − (c_far − i/s)/k, the half-strokes divided by their scales."""
        wings = []
        for w, wing in enumerate(Wing):
            s = stats.wing(wing)
            halves = {}
            for k, half in enumerate(HalfStroke):
                part = s.half(half)
                scale = self.half_scale[w, k]
                halves[half] = replace(
                    part,
                    mean_current_a=part.mean_current_a / scale,
                    peak_current_a=part.peak_current_a / scale,
                )
            far = self.ground.current_at_a(wing, s.amplitude_v, self._far)
            mean = far - (far - s.mean_current_a / self.cycle_scale[w]) / self.depth_gain[w]
            wings.append(
                replace(
                    s,
                    mean_current_a=mean,
                    forward=halves[HalfStroke.FORWARD],
                    backward=halves[HalfStroke.BACKWARD],
                )
            )
        return replace(stats, left=wings[0], right=wings[1])


def pad_marks(
    t_s: np.ndarray,
    drive_v: np.ndarray,
    mocap_m: np.ndarray,
    rest_stroke_plane_m: float,
    chord_m: float,
    lower_hold_s: float,
    params: ReferenceParams | None = None,
) -> np.ndarray:
    """Known-clearance marks (``reference_clearance_chords``) for a recording without them,
    from its motion capture (N × 3, NaN where no sample arrived): from take-off, a height
    held within ``pad_steady_m`` for ``pad_steady_s`` is a known clearance over the floor
    it rested on (the stroke plane ``rest_stroke_plane_m`` above it at rest), the rest is
    marked 0 (the manoeuvre); the marks end (NaN after) once a hover ``pad_descent_m``
    below an earlier one has stayed steady for ``lower_hold_s`` (the reference's second
    hover, as the robot's own protocol ends it), or where the robot first goes
    ``pad_radius_m`` from where it rested."""
    params = params or ReferenceParams()
    marks = np.full(len(t_s), np.nan)
    arrived = np.flatnonzero(np.isfinite(mocap_m[:, 0]))
    off = np.abs(drive_v) < params.pad_drive_off_v
    resting = arrived[off[arrived] & (np.cumsum(~off)[arrived] == 0)]
    if arrived.size == 0 or resting.size == 0:
        return marks
    rest = np.median(mocap_m[resting], axis=0)
    start = int(resting[-1]) + 1
    history: deque[tuple[float, float]] = deque()
    highest, lower_since = -math.inf, math.nan
    following = arrived[arrived >= start]
    marks[start : following[0] if following.size else len(t_s)] = 0.0  # the drive starting
    for i, k in enumerate(following):
        x, y, z = mocap_m[k]
        if np.hypot(x - rest[0], y - rest[1]) > params.pad_radius_m:
            break  # left the pad: sensing from here on
        history.append((float(t_s[k]), float(z)))
        while history[0][0] < t_s[k] - params.pad_steady_s:
            history.popleft()
        heights = [h for _, h in history]
        steady = history[-1][0] - history[0][0] >= 0.9 * params.pad_steady_s and (
            max(heights) - min(heights) <= params.pad_steady_m
        )
        risen = z - rest[2] > params.pad_steady_m
        if not (steady and risen):
            lower_since = math.nan  # the lower hover's hold counts while it stays steady
        else:
            highest = max(highest, z)
            if math.isnan(lower_since) and z < highest - params.pad_descent_m:
                lower_since = float(t_s[k])
        if t_s[k] - lower_since >= lower_hold_s:
            break  # the reference is over: sensing from here on
        mark = (z - rest[2] + rest_stroke_plane_m) / chord_m if steady and risen else 0.0
        marks[k : following[i + 1] if i + 1 < following.size else len(t_s)] = mark
    return marks
